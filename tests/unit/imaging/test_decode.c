/* img_decode on generated files: pixels as written, every damaged file refused, scan cap,
 * CMYK, DCT pre-shrink. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "gen.h"
#include "img_decode.h"

#define PNG IMG_FORMAT_PNG
#define JPEG IMG_FORMAT_JPEG
#define WEBP IMG_FORMAT_WEBP

static enum img_result
decode_buf(const struct gen_buf *file, const struct img_limits *limits,
           const struct img_decode_opts *opts, struct img_info *info, struct img_pixels *px)
{
    int fd = gen_fd(file);
    enum img_result r = img_decode_fd(fd, limits, opts, info, px);
    close(fd);
    return r;
}

struct decode_case {
    const char *what;
    struct gen_recipe recipe;
    double max_diff; /* mean absolute difference allowed against the source; 0: identical */
};

static void
test_decode_pixels(void **state)
{
    const struct decode_case cases[] = {
        {"png grey", {PNG, 31, 17, 1, GEN_GREY}, 0},
        {"png grey+alpha", {PNG, 31, 17, 2, GEN_GREY}, 0},
        {"png rgb", {PNG, 31, 17, 3, GEN_COLOUR}, 0},
        {"png rgba", {PNG, 31, 17, 4, GEN_COLOUR}, 0},
        {"png 16-bit rgba", {PNG, 31, 17, 4, GEN_COLOUR, .png = {.bit_depth = 16}}, 0},
        {"png 16-bit grey", {PNG, 31, 17, 1, GEN_GREY, .png = {.bit_depth = 16}}, 0},
        {"png palette", {PNG, 31, 17, 3, GEN_FEW_COLOURS, .png = {.palette = true}}, 0},
        {"png palette+tRNS", {PNG, 31, 17, 4, GEN_FEW_COLOURS, .png = {.palette = true}}, 0},
        {"png interlaced", {PNG, 31, 17, 4, GEN_COLOUR, .png = {.interlace = true}}, 0},
        {"jpeg grey", {JPEG, 48, 40, 1, GEN_GREY, .jpeg = {.quality = 95}}, 3},
        {"jpeg rgb", {JPEG, 48, 40, 3, GEN_COLOUR, .jpeg = {.quality = 95}}, 3},
        {"jpeg progressive",
         {JPEG, 48, 40, 3, GEN_COLOUR, .jpeg = {.quality = 95, .progressive = true}},
         3},
        {"webp lossy", {WEBP, 48, 40, 3, GEN_COLOUR, .webp = {.quality = 95}}, 3},
        {"webp lossy alpha", {WEBP, 48, 40, 4, GEN_COLOUR, .webp = {.quality = 95}}, 3},
        {"webp lossless", {WEBP, 48, 40, 3, GEN_COLOUR, .webp = {.lossless = true}}, 0},
        {"webp lossless alpha", {WEBP, 48, 40, 4, GEN_COLOUR, .webp = {.lossless = true}}, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct decode_case *c = &cases[i];
        struct gen_buf file;
        struct img_pixels src, px;
        struct img_info info;
        gen_make(&c->recipe, &file, &src);
        enum img_result r = decode_buf(&file, NULL, NULL, &info, &px);
        if (r != IMG_OK)
            fail_msg("%s: %s", c->what, img_result_message(r));
        if (px.width != src.width || px.height != src.height || px.channels != src.channels)
            fail_msg("%s: %ux%ux%u, want %ux%ux%u", c->what, px.width, px.height, px.channels,
                     src.width, src.height, src.channels);
        double d = gen_mean_abs_diff(&px, &src);
        if (c->max_diff == 0 ? d != 0 : d > c->max_diff)
            fail_msg("%s: pixels differ by %.2f on average", c->what, d);
        img_pixels_cleanup(&px);
        img_pixels_cleanup(&src);
        gen_buf_free(&file);
    }
}

static void
test_decode_one_bit(void **state)
{
    struct gen_buf file;
    struct img_pixels src, px;
    struct img_info info;
    gen_make(&(struct gen_recipe){PNG, 21, 9, 1, GEN_GREY, .png = {.bit_depth = 1}}, &file, &src);
    assert_int_equal(decode_buf(&file, NULL, NULL, &info, &px), IMG_OK);
    for (size_t i = 0; i < (size_t)21 * 9; i++)
        assert_int_equal(px.data[i], src.data[i] >= 128 ? 255 : 0);
    img_pixels_cleanup(&px);
    img_pixels_cleanup(&src);
    gen_buf_free(&file);
}

/* Damages the middle of the file: PNG IDAT bytes (the CRC no longer matches); a JPEG marker
 * inside the entropy-coded data (flipped bits there often decode silently: JPEG has no
 * checksum, so "corrupt" can only mean what libjpeg notices). */
static void
smash(struct gen_buf *b, enum img_format format)
{
    unsigned char *mid = b->data + b->len / 2;
    if (format == IMG_FORMAT_JPEG) {
        size_t sos = 2;
        while (sos + 4 < b->len && !(b->data[sos] == 0xff && b->data[sos + 1] == 0xda))
            sos++;
        sos += 2 + (size_t)(b->data[sos + 2] << 8 | b->data[sos + 3]);
        mid = b->data + sos + (b->len - 2 - sos) / 2;
        mid[0] = 0xff;
        mid[1] = 0xd9;
    } else {
        memset(mid, 0x5a, 8);
    }
}

struct damage_case {
    const char *what;
    struct gen_recipe recipe;
    int damage; /* 0: recipe's cut only; 1: smash(); 2: gen_webp_shorten() */
    enum img_result want;
};

static void
test_decode_damaged(void **state)
{
    const struct damage_case cases[] = {
        {"png without IEND", {PNG, 64, 64, 3, GEN_COLOUR, .cut = -12}, 0, IMG_CORRUPT},
        {"png cut in IDAT", {PNG, 64, 64, 3, GEN_COLOUR, .cut = -60}, 0, IMG_CORRUPT},
        {"png cut interlaced",
         {PNG, 64, 64, 3, GEN_COLOUR, .png = {.interlace = true}, .cut = -60},
         0,
         IMG_CORRUPT},
        {"png bad IDAT CRC", {PNG, 64, 64, 3, GEN_COLOUR}, 1, IMG_CORRUPT},
        {"jpeg without EOI", {JPEG, 64, 64, 3, GEN_COLOUR, .cut = -2}, 0, IMG_CORRUPT},
        {"jpeg cut in half", {JPEG, 64, 64, 3, GEN_COLOUR, .cut = -600}, 0, IMG_CORRUPT},
        {"jpeg progressive cut",
         {JPEG, 64, 64, 3, GEN_COLOUR, .jpeg = {.progressive = true}, .cut = -400},
         0,
         IMG_CORRUPT},
        {"jpeg smashed", {JPEG, 64, 64, 3, GEN_COLOUR}, 1, IMG_CORRUPT},
        {"webp lossy short bitstream", {WEBP, 64, 64, 3, GEN_COLOUR}, 2, IMG_CORRUPT},
        {"webp lossless short bitstream",
         {WEBP, 64, 64, 3, GEN_COLOUR, .webp = {.lossless = true}},
         2,
         IMG_CORRUPT},
        {"webp cut (RIFF size)", {WEBP, 64, 64, 3, GEN_COLOUR, .cut = -30}, 0, IMG_CORRUPT},
        {"jpeg cmyk", {JPEG, 32, 32, 4, GEN_COLOUR, .jpeg = {.cmyk = true}}, 0, IMG_CMYK},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct damage_case *c = &cases[i];
        struct gen_buf file;
        struct img_pixels px;
        struct img_info info;
        gen_make(&c->recipe, &file, NULL);
        if (c->damage == 1)
            smash(&file, c->recipe.format);
        else if (c->damage == 2)
            gen_webp_shorten(&file, file.len / 3);
        enum img_result r = decode_buf(&file, NULL, NULL, &info, &px);
        if (r != c->want)
            fail_msg("%s: got %s, want %s", c->what, img_result_message(r),
                     img_result_message(c->want));
        if (px.data != NULL || px.icc != NULL)
            fail_msg("%s: failed decode left pixels behind", c->what);
        gen_buf_free(&file);
    }
}

/* A legal progressive JPEG of 190 scans (one per AC coefficient and component): over the
 * default cap of 100, fine when the caller allows 200. */
static void
test_decode_scan_cap(void **state)
{
    struct gen_buf file;
    struct img_pixels px;
    struct img_info info;
    gen_make(&(struct gen_recipe){JPEG, 64, 64, 3, GEN_COLOUR, .jpeg = {.spectral_scans = 1}},
             &file, NULL);
    assert_int_equal(decode_buf(&file, NULL, NULL, &info, &px), IMG_TOO_COMPLEX);
    assert_true(info.progressive);
    assert_null(px.data);
    const struct img_limits generous = {.max_scans = 200};
    assert_int_equal(decode_buf(&file, &generous, NULL, &info, &px), IMG_OK);
    assert_int_equal(px.width, 64);
    img_pixels_cleanup(&px);
    const struct img_limits tight = {.max_scans = 189};
    assert_int_equal(decode_buf(&file, &tight, NULL, &info, &px), IMG_TOO_COMPLEX);
    gen_buf_free(&file);
}

static void
test_decode_refusals(void **state)
{
    struct gen_buf file;
    struct img_pixels px;
    struct img_info info;
    gen_webp_animated(&file);
    assert_int_equal(decode_buf(&file, NULL, NULL, &info, &px), IMG_ANIMATED);
    gen_buf_free(&file);

    gen_png_header(100000, 100000, &file);
    assert_int_equal(decode_buf(&file, NULL, NULL, &info, &px), IMG_TOO_LARGE);
    assert_null(px.data);
    gen_buf_free(&file);

    /* A header within the limits but no pixel data behind it. */
    gen_png_header(4000, 4000, &file);
    assert_int_equal(decode_buf(&file, NULL, NULL, &info, &px), IMG_CORRUPT);
    gen_buf_free(&file);
}

struct scale_case {
    enum img_format format;
    unsigned denom;
    enum img_result want;
    uint32_t w, h;
};

static void
test_decode_scale(void **state)
{
    const struct scale_case cases[] = {
        {JPEG, 1, IMG_OK, 64, 48}, {JPEG, 2, IMG_OK, 32, 24}, {JPEG, 4, IMG_OK, 16, 12},
        {JPEG, 8, IMG_OK, 8, 6},   {JPEG, 3, IMG_INVALID},    {JPEG, 16, IMG_INVALID},
        {PNG, 4, IMG_OK, 64, 48},  {WEBP, 8, IMG_OK, 64, 48},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct scale_case *c = &cases[i];
        struct gen_buf file;
        struct img_pixels px;
        struct img_info info;
        gen_make(&(struct gen_recipe){c->format, 64, 48, 3, GEN_COLOUR}, &file, NULL);
        const struct img_decode_opts opts = {.scale_denom = c->denom};
        enum img_result r = decode_buf(&file, NULL, &opts, &info, &px);
        if (r != c->want || (r == IMG_OK && (px.width != c->w || px.height != c->h)))
            fail_msg("%s 1/%u: %s %ux%u", img_format_name(c->format), c->denom,
                     img_result_message(r), px.width, px.height);
        img_pixels_cleanup(&px);
        gen_buf_free(&file);
    }
}

static void
test_jpeg_scale_denom(void **state)
{
    const struct {
        uint32_t w, h, target;
        unsigned want;
    } cases[] =
        {
            {8192, 8192, 512, 8},  {8192, 4096, 1024, 4}, {4096, 4096, 1024, 2},
            {2048, 2048, 1024, 1}, {1000, 1000, 1024, 1}, {4100, 100, 512, 4},
            {4095, 4095, 512, 4}, /* 4095 / 8 rounds up to 512 < 1024 */
        };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        unsigned got = img_jpeg_scale_denom(cases[i].w, cases[i].h, cases[i].target);
        if (got != cases[i].want)
            fail_msg("%ux%u to %u: got 1/%u, want 1/%u", cases[i].w, cases[i].h, cases[i].target,
                     got, cases[i].want);
    }
}

/* The ICC profile comes back with the pixels, byte for byte. */
static void
test_decode_icc_bytes(void **state)
{
    const enum img_format formats[] = {PNG, JPEG, WEBP};
    struct gen_buf icc;
    gen_profile(GEN_PROFILE_ADOBE, &icc);
    for (size_t i = 0; i < sizeof formats / sizeof formats[0]; i++) {
        struct gen_buf file;
        struct img_pixels px;
        struct img_info info;
        gen_make(&(struct gen_recipe){formats[i], 16, 16, 3, GEN_COLOUR, GEN_PROFILE_ADOBE}, &file,
                 NULL);
        assert_int_equal(decode_buf(&file, NULL, NULL, &info, &px), IMG_OK);
        assert_int_equal(px.icc_len, icc.len);
        assert_memory_equal(px.icc, icc.data, icc.len);
        img_pixels_cleanup(&px);
        gen_buf_free(&file);
    }
    gen_buf_free(&icc);
}

static void
test_decode_path(void **state)
{
    struct gen_buf file;
    struct img_pixels px;
    struct img_info info;
    char path[64];
    gen_make(&(struct gen_recipe){PNG, 10, 10, 3, GEN_COLOUR}, &file, NULL);
    int fd = gen_fd(&file);
    snprintf(path, sizeof path, "/proc/self/fd/%d", fd);
    assert_int_equal(img_decode_path(path, NULL, NULL, &info, &px), IMG_OK);
    assert_int_equal(px.width, 10);
    img_pixels_cleanup(&px);
    img_pixels_cleanup(&px); /* cleanup twice is harmless */
    assert_int_equal(img_decode_path("/nonexistent", NULL, NULL, &info, &px), IMG_IO);
    close(fd);
    gen_buf_free(&file);
}

/* Decoders share nothing: threads decoding the same descriptors at once get what one thread
 * gets (and ASan/valgrind see no races on library state). */
#define THREADS 4
struct thread_job {
    const int *fds;
    size_t nfds;
    unsigned long sums[8];
    enum img_result results[8];
};

static void *
decode_thread(void *arg)
{
    struct thread_job *job = arg;
    for (int round = 0; round < 5; round++)
        for (size_t i = 0; i < job->nfds; i++) {
            struct img_pixels px;
            struct img_info info;
            job->results[i] = img_decode_fd(job->fds[i], NULL, NULL, &info, &px);
            unsigned long sum = 0;
            for (size_t k = 0; px.data != NULL && k < (size_t)px.width * px.height * px.channels;
                 k++)
                sum = sum * 31 + px.data[k];
            job->sums[i] = sum;
            img_pixels_cleanup(&px);
        }
    return NULL;
}

static void
test_decode_threads(void **state)
{
    const struct gen_recipe recipes[] = {
        {PNG, 64, 64, 4, GEN_COLOUR, GEN_PROFILE_SRGB},
        {JPEG, 64, 64, 3, GEN_COLOUR, .jpeg = {.progressive = true}},
        {JPEG, 64, 64, 3, GEN_COLOUR, .cut = -100}, /* errors take the longjmp path */
        {WEBP, 64, 64, 4, GEN_COLOUR},
    };
    enum { N = sizeof recipes / sizeof recipes[0] };
    int fds[N];
    for (size_t i = 0; i < N; i++) {
        struct gen_buf file;
        gen_make(&recipes[i], &file, NULL);
        fds[i] = gen_fd(&file);
        gen_buf_free(&file);
    }
    struct thread_job one = {fds, N}, jobs[THREADS];
    pthread_t t[THREADS];
    decode_thread(&one);
    for (int i = 0; i < THREADS; i++) {
        jobs[i] = (struct thread_job){fds, N};
        assert_int_equal(pthread_create(&t[i], NULL, decode_thread, &jobs[i]), 0);
    }
    for (int i = 0; i < THREADS; i++) {
        assert_int_equal(pthread_join(t[i], NULL), 0);
        assert_memory_equal(jobs[i].results, one.results, sizeof one.results);
        assert_memory_equal(jobs[i].sums, one.sums, sizeof one.sums);
    }
    assert_int_equal(one.results[0], IMG_OK);
    assert_int_equal(one.results[2], IMG_CORRUPT);
    for (size_t i = 0; i < N; i++)
        close(fds[i]);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_decode_pixels),    cmocka_unit_test(test_decode_one_bit),
        cmocka_unit_test(test_decode_damaged),   cmocka_unit_test(test_decode_scan_cap),
        cmocka_unit_test(test_decode_refusals),  cmocka_unit_test(test_decode_scale),
        cmocka_unit_test(test_jpeg_scale_denom), cmocka_unit_test(test_decode_icc_bytes),
        cmocka_unit_test(test_decode_path),      cmocka_unit_test(test_decode_threads),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
