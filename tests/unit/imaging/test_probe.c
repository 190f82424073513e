/* img_probe on generated files: format, size, channels, flags, limits and failures. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "gen.h"
#include "img_probe.h"

#define PNG IMG_FORMAT_PNG
#define JPEG IMG_FORMAT_JPEG
#define WEBP IMG_FORMAT_WEBP

struct probe_case {
    const char *what;
    struct gen_recipe recipe;
    enum img_result want;
    unsigned channels; /* checked on IMG_OK */
    unsigned depth;
    bool progressive, lossy, interlaced, palette;
    unsigned colour;
};

static void
test_probe_table(void **state)
{
    static const double adobe[8] = {0.3127, 0.329, 0.64, 0.33, 0.21, 0.71, 0.15, 0.06};
    const struct probe_case cases[] = {
        {"png grey", {PNG, 33, 17, 1, GEN_GREY}, IMG_OK, 1, 8},
        {"png grey+alpha", {PNG, 33, 17, 2, GEN_GREY}, IMG_OK, 2, 8},
        {"png rgb", {PNG, 33, 17, 3, GEN_COLOUR}, IMG_OK, 3, 8},
        {"png rgba", {PNG, 33, 17, 4, GEN_COLOUR}, IMG_OK, 4, 8},
        {"png 16-bit", {PNG, 33, 17, 3, GEN_COLOUR, .png = {.bit_depth = 16}}, IMG_OK, 3, 16},
        {"png 1-bit grey", {PNG, 33, 17, 1, GEN_GREY, .png = {.bit_depth = 1}}, IMG_OK, 1, 1},
        {"png palette",
         {PNG, 33, 17, 3, GEN_FEW_COLOURS, .png = {.palette = true}},
         IMG_OK,
         3,
         8,
         .palette = true},
        {"png palette+tRNS",
         {PNG, 33, 17, 4, GEN_FEW_COLOURS, .png = {.palette = true}},
         IMG_OK,
         4,
         8,
         .palette = true},
        {"png interlaced",
         {PNG, 33, 17, 3, GEN_COLOUR, .png = {.interlace = true}},
         IMG_OK,
         3,
         8,
         .interlaced = true},
        {"png iCCP",
         {PNG, 16, 16, 3, GEN_COLOUR, GEN_PROFILE_SRGB},
         IMG_OK,
         3,
         8,
         .colour = IMG_TAG_ICC},
        {"png sRGB+gAMA",
         {PNG, 16, 16, 3, GEN_COLOUR, .png = {.srgb = true, .gama = 45455}},
         IMG_OK,
         3,
         8,
         .colour = IMG_TAG_SRGB | IMG_TAG_GAMA},
        {"png gAMA+cHRM",
         {PNG, 16, 16, 3, GEN_COLOUR, .png = {.gama = 45455, .chrm = adobe}},
         IMG_OK,
         3,
         8,
         .colour = IMG_TAG_GAMA | IMG_TAG_CHRM},
        {"apng", {PNG, 16, 16, 3, GEN_COLOUR, .png = {.actl = true}}, IMG_ANIMATED},
        {"jpeg grey", {JPEG, 40, 24, 1, GEN_GREY}, IMG_OK, 1, 8, .lossy = true},
        {"jpeg rgb", {JPEG, 40, 24, 3, GEN_COLOUR}, IMG_OK, 3, 8, .lossy = true},
        {"jpeg progressive",
         {JPEG, 40, 24, 3, GEN_COLOUR, .jpeg = {.progressive = true}},
         IMG_OK,
         3,
         8,
         .progressive = true,
         .lossy = true},
        {"jpeg icc",
         {JPEG, 40, 24, 3, GEN_COLOUR, GEN_PROFILE_ADOBE},
         IMG_OK,
         3,
         8,
         .lossy = true,
         .colour = IMG_TAG_ICC},
        {"jpeg cmyk", {JPEG, 40, 24, 4, GEN_COLOUR, .jpeg = {.cmyk = true}}, IMG_CMYK},
        {"webp lossy", {WEBP, 40, 24, 3, GEN_COLOUR}, IMG_OK, 3, 8, .lossy = true},
        {"webp lossy alpha", {WEBP, 40, 24, 4, GEN_COLOUR}, IMG_OK, 4, 8, .lossy = true},
        {"webp lossless", {WEBP, 40, 24, 3, GEN_COLOUR, .webp = {.lossless = true}}, IMG_OK, 3, 8},
        {"webp lossless alpha",
         {WEBP, 40, 24, 4, GEN_COLOUR, .webp = {.lossless = true}},
         IMG_OK,
         4,
         8},
        {"webp icc",
         {WEBP, 40, 24, 3, GEN_COLOUR, GEN_PROFILE_SRGB},
         IMG_OK,
         3,
         8,
         .lossy = true,
         .colour = IMG_TAG_ICC},
        {"png cut in IHDR", {PNG, 16, 16, 3, GEN_COLOUR, .cut = 20}, IMG_CORRUPT},
        {"png cut before IDAT",
         {PNG, 16, 16, 3, GEN_COLOUR, GEN_PROFILE_SRGB, .cut = 60},
         IMG_CORRUPT},
        {"jpeg cut before SOS", {JPEG, 16, 16, 3, GEN_COLOUR, .cut = 100}, IMG_CORRUPT},
        {"webp cut", {WEBP, 16, 16, 3, GEN_COLOUR, .cut = -10}, IMG_CORRUPT},
        {"png 7 bytes", {PNG, 16, 16, 3, GEN_COLOUR, .cut = 7}, IMG_UNSUPPORTED},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct probe_case *c = &cases[i];
        struct gen_buf file;
        gen_make(&c->recipe, &file, NULL);
        int fd = gen_fd(&file);
        struct img_info info;
        enum img_result got = img_probe_fd(fd, NULL, &info);
        close(fd);
        if (got != c->want)
            fail_msg("%s: got %s, want %s", c->what, img_result_message(got),
                     img_result_message(c->want));
        if (got == IMG_OK) {
            if (info.format != c->recipe.format || info.width != c->recipe.w ||
                info.height != c->recipe.h || info.file_size != file.len)
                fail_msg("%s: %s %ux%u, %llu bytes", c->what, img_format_name(info.format),
                         info.width, info.height, (unsigned long long)info.file_size);
            if (info.channels != c->channels || info.bit_depth != c->depth ||
                info.progressive != c->progressive || info.lossy != c->lossy ||
                info.interlaced != c->interlaced || info.palette != c->palette ||
                info.colour != c->colour)
                fail_msg("%s: channels %u depth %u progressive %d lossy %d interlaced %d palette "
                         "%d colour %#x",
                         c->what, info.channels, info.bit_depth, info.progressive, info.lossy,
                         info.interlaced, info.palette, info.colour);
        }
        if (got == IMG_OK && (c->colour & IMG_TAG_CHRM) &&
            (info.png_gama != 45455 || info.png_chrm[0] != 31270 || info.png_chrm[5] != 71000))
            fail_msg("%s: gAMA %u, cHRM %u .. %u", c->what, info.png_gama, info.png_chrm[0],
                     info.png_chrm[5]);
        gen_buf_free(&file);
    }
}

static void
test_probe_icc_size(void **state)
{
    struct gen_buf file, icc;
    gen_profile(GEN_PROFILE_ADOBE, &icc);
    gen_make(&(struct gen_recipe){JPEG, 8, 8, 3, GEN_COLOUR, GEN_PROFILE_ADOBE}, &file, NULL);
    int fd = gen_fd(&file);
    struct img_info info;
    assert_int_equal(img_probe_fd(fd, NULL, &info), IMG_OK);
    assert_int_equal(info.icc_size, icc.len);
    close(fd);
    gen_buf_free(&file);
    gen_buf_free(&icc);
}

/* A header claiming 100000 x 100000 is refused from the header alone: the probe reads a few
 * dozen bytes and allocates nothing, whatever the claimed size. */
static void
test_probe_huge_header(void **state)
{
    struct gen_buf file;
    gen_png_header(100000, 100000, &file);
    int fd = gen_fd(&file);
    struct img_info info;
    assert_int_equal(img_probe_fd(fd, NULL, &info), IMG_TOO_LARGE);
    assert_int_equal(info.width, 100000);
    assert_int_equal(info.height, 100000);
    close(fd);
    gen_buf_free(&file);
}

struct limit_case {
    uint32_t w, h;
    struct img_limits limits;
    enum img_result want;
};

static void
test_probe_limits(void **state)
{
    const struct limit_case cases[] = {
        {16384, 16, {0}, IMG_OK},        /* the default edge */
        {16385, 16, {0}, IMG_TOO_LARGE}, /* one past it */
        {16, 16385, {0}, IMG_TOO_LARGE},
        {8192, 8192, {0}, IMG_OK},        /* exactly 64 MP */
        {8193, 8192, {0}, IMG_TOO_LARGE}, /* 64 MP + 8192 */
        {100, 100, {.max_pixels = 10000}, IMG_OK},
        {101, 100, {.max_pixels = 10000}, IMG_TOO_LARGE},
        {300, 10, {.max_edge = 256}, IMG_TOO_LARGE},
        {0x7fffffff, 1, {0}, IMG_TOO_LARGE},
        {0, 10, {0}, IMG_CORRUPT},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct gen_buf file;
        gen_png_header(cases[i].w, cases[i].h, &file);
        int fd = gen_fd(&file);
        struct img_info info;
        enum img_result got = img_probe_fd(fd, &cases[i].limits, &info);
        if (got != cases[i].want)
            fail_msg("%ux%u: got %s, want %s", cases[i].w, cases[i].h, img_result_message(got),
                     img_result_message(cases[i].want));
        close(fd);
        gen_buf_free(&file);
    }
}

static void
test_probe_animated(void **state)
{
    struct gen_buf file;
    gen_webp_animated(&file);
    int fd = gen_fd(&file);
    struct img_info info;
    assert_int_equal(img_probe_fd(fd, NULL, &info), IMG_ANIMATED);
    assert_true(info.animated);
    close(fd);
    gen_buf_free(&file);
}

/* Not an image by its bytes, whatever it would be called (R-TEX-1). */
static void
test_probe_unsupported(void **state)
{
    static const char *const contents[] = {
        "GIF89a\x01\x00\x01\x00\x00\x00\x00;",
        "BM this is a bitmap header",
        "<svg xmlns='http://www.w3.org/2000/svg'/>",
        "RIFF\x10\x00\x00\x00WAVEfmt ",
        "",
    };
    for (size_t i = 0; i < sizeof contents / sizeof contents[0]; i++) {
        struct gen_buf b = {(unsigned char *)contents[i], strlen(contents[i])};
        int fd = gen_fd(&b);
        struct img_info info;
        assert_int_equal(img_probe_fd(fd, NULL, &info), IMG_UNSUPPORTED);
        assert_int_equal(info.format, IMG_FORMAT_UNKNOWN);
        close(fd);
    }
}

static void
test_probe_not_a_file(void **state)
{
    int p[2];
    struct img_info info;
    assert_int_equal(pipe(p), 0);
    assert_int_equal(img_probe_fd(p[0], NULL, &info), IMG_IO);
    assert_int_equal(img_probe_fd(-1, NULL, &info), IMG_IO);
    assert_int_equal(img_probe_path("/nonexistent/diffuse_std.png", NULL, &info), IMG_IO);
    close(p[0]);
    close(p[1]);
}

/* pread leaves the caller's offset alone: a server can probe the fd it is writing. */
static void
test_probe_keeps_offset(void **state)
{
    struct gen_buf file;
    gen_make(&(struct gen_recipe){PNG, 8, 8, 3, GEN_COLOUR}, &file, NULL);
    int fd = gen_fd(&file);
    assert_int_equal(lseek(fd, 5, SEEK_SET), 5);
    struct img_info info;
    assert_int_equal(img_probe_fd(fd, NULL, &info), IMG_OK);
    assert_int_equal(lseek(fd, 0, SEEK_CUR), 5);
    close(fd);
    gen_buf_free(&file);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_probe_table),       cmocka_unit_test(test_probe_icc_size),
        cmocka_unit_test(test_probe_huge_header), cmocka_unit_test(test_probe_limits),
        cmocka_unit_test(test_probe_animated),    cmocka_unit_test(test_probe_unsupported),
        cmocka_unit_test(test_probe_not_a_file),  cmocka_unit_test(test_probe_keeps_offset),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
