/* img_check and img_name_parse: rule findings on generated and constructed images. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <math.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "gen.h"
#include "img_check.h"
#include "img_scan.h"

#define PNG IMG_FORMAT_PNG
#define JPEG IMG_FORMAT_JPEG
#define WEBP IMG_FORMAT_WEBP

struct name_case {
    const char *name;
    enum img_name_fault want;
    enum img_map map;
    enum img_res res;
    enum img_format format;
};

static void
test_name_parse(void **state)
{
    const struct name_case cases[] = {
        {"diffuse_std.jpg", IMG_NAME_OK, IMG_MAP_DIFFUSE, IMG_RES_STD, JPEG},
        {"diffuse_low.jpeg", IMG_NAME_OK, IMG_MAP_DIFFUSE, IMG_RES_LOW, JPEG},
        {"diffuse_delta_high.png", IMG_NAME_OK, IMG_MAP_DIFFUSE_DELTA, IMG_RES_HIGH, PNG},
        {"roughness_delta_std.webp", IMG_NAME_OK, IMG_MAP_ROUGHNESS_DELTA, IMG_RES_STD, WEBP},
        {"metalness_std.png", IMG_NAME_OK, IMG_MAP_METALNESS, IMG_RES_STD, PNG},
        {"normals_std.jpg", IMG_NAME_OK, IMG_MAP_NORMALS, IMG_RES_STD, JPEG},
        {"roughness_low.webp", IMG_NAME_OK, IMG_MAP_ROUGHNESS, IMG_RES_LOW, WEBP},
        {"sheen_std.png", IMG_NAME_OK, IMG_MAP_SHEEN, IMG_RES_STD, PNG},
        {"alpha_high.png", IMG_NAME_OK, IMG_MAP_ALPHA, IMG_RES_HIGH, PNG},
        {"Diffuse_STD.JPG", IMG_NAME_OK, IMG_MAP_DIFFUSE, IMG_RES_STD, JPEG},
        {"diffuse_std.gif", IMG_NAME_BAD_EXT},
        {"diffuse_std.", IMG_NAME_BAD_EXT},
        {"diffuse_std.jpg.png", IMG_NAME_BAD_RES}, /* the last dot starts the extension */
        {"diffuse_medium.png", IMG_NAME_BAD_RES},
        {"diffuse_.png", IMG_NAME_BAD_RES},
        {"normal_std.png", IMG_NAME_BAD_MAP},
        {"standard.jpeg", IMG_NAME_BAD_SHAPE}, /* the older OpenConfiguration name */
        {"normals_standard.png", IMG_NAME_BAD_RES},
        {"_std.png", IMG_NAME_BAD_SHAPE},
        {"diffuse_std", IMG_NAME_BAD_SHAPE},
        {"../diffuse_std.png", IMG_NAME_BAD_SHAPE},
        {"", IMG_NAME_BAD_SHAPE},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct name_case *c = &cases[i];
        struct img_name n = {IMG_MAP_ALPHA, IMG_RES_HIGH, IMG_FORMAT_UNKNOWN};
        enum img_name_fault got = img_name_parse(c->name, strlen(c->name), &n);
        if (got != c->want)
            fail_msg("\"%s\": got fault %d (%s), want %d", c->name, got,
                     img_name_fault_message(got), c->want);
        if (got == IMG_NAME_OK && (n.map != c->map || n.res != c->res || n.format != c->format))
            fail_msg("\"%s\": map %d res %d format %d", c->name, n.map, n.res, n.format);
        if (got != IMG_NAME_OK && strcmp(img_name_fault_rule(got), "R-TEX-5") != 0)
            fail_msg("\"%s\": rule %s", c->name, img_name_fault_rule(got));
    }
    assert_int_equal(img_name_parse("sheen_low.png\0.jpg", 18, &(struct img_name){0}),
                     IMG_NAME_BAD_SHAPE);
    /* the spec's spelling of what was parsed: lower case, jpg for JPEG */
    const char *spellings[][2] = {
        {"Diffuse_std.jpg", "diffuse_std.jpg"},
        {"diffuse_STD.JPG", "diffuse_std.jpg"},
        {"diffuse_std.jpeg", "diffuse_std.jpg"},
        {"Roughness_Delta_High.WEBP", "roughness_delta_high.webp"},
        {"normals_low.png", "normals_low.png"},
    };
    for (size_t i = 0; i < sizeof spellings / sizeof spellings[0]; i++) {
        struct img_name n;
        char buf[64];
        assert_int_equal(img_name_parse(spellings[i][0], strlen(spellings[i][0]), &n), IMG_NAME_OK);
        assert_int_equal(img_name_print(&n, buf, sizeof buf), (int)strlen(spellings[i][1]));
        assert_string_equal(buf, spellings[i][1]);
    }
    assert_int_equal(
        img_name_print(&(struct img_name){IMG_MAP_DIFFUSE, IMG_RES_STD, IMG_FORMAT_UNKNOWN},
                       (char[32]){0}, 32),
        -1);
    assert_string_equal(img_map_name(IMG_MAP_ROUGHNESS_DELTA), "roughness_delta");
    assert_string_equal(img_res_name(IMG_RES_HIGH), "high");
    assert_null(img_map_name((enum img_map)99));
}

/* The findings as "E:R-PAR-1 W:R-TEX-2", in report order. */
static void
findings_string(const struct img_report *rep, char *buf, size_t len)
{
    buf[0] = '\0';
    for (unsigned i = 0; i < rep->nfindings; i++) {
        size_t used = strlen(buf);
        snprintf(buf + used, len - used, "%s%c:%s", i ? " " : "",
                 rep->findings[i].severity == IMG_SEVERITY_ERROR ? 'E' : 'W',
                 rep->findings[i].rule);
    }
}

/* Whether img_scan_upload reads this file at 1/8 in the DCT: a JPEG of a map checked by its
 * mean alone. */
static bool
scanned_by_block_means(const struct img_info *info, const struct img_name *name)
{
    return info->format == IMG_FORMAT_JPEG && !img_check_per_pixel(name);
}

/* b, the scan's report, is a's, the full decode's: the same findings; the same means, or within
 * a level of 255 when the scan took block means (then grey_diff is over blocks, not pixels). */
static void
assert_same_report(const char *what, const struct img_report *a, const struct img_report *b,
                   bool block_means)
{
    char sa[256], sb[256];
    findings_string(a, sa, sizeof sa);
    findings_string(b, sb, sizeof sb);
    if (strcmp(sa, sb) != 0 || a->channels != b->channels ||
        (!block_means && a->grey_diff != b->grey_diff) || a->errors != b->errors)
        fail_msg("%s: report \"%s\" (%u ch, grey diff %u), want \"%s\" (%u ch, grey diff %u)", what,
                 sb, b->channels, b->grey_diff, sa, a->channels, a->grey_diff);
    for (unsigned c = 0; c < a->channels; c++)
        if (block_means ? fabs(a->mean[c] - b->mean[c]) > 1.0 : a->mean[c] != b->mean[c])
            fail_msg("%s: mean[%u] %f, want %f", what, c, b->mean[c], a->mean[c]);
}

/* img_check_acc fed in uneven bands is img_check of the whole image, for every channel
 * count and pattern. */
static void
test_check_bands(void **state)
{
    const enum gen_pattern patterns[] = {GEN_COLOUR, GEN_GREY, GEN_NEAR_GREY, GEN_NORMAL_FLAT};
    const struct img_info info = {.format = IMG_FORMAT_PNG};
    const struct img_name name = {IMG_MAP_ROUGHNESS, IMG_RES_LOW, IMG_FORMAT_PNG};
    for (unsigned ch = 1; ch <= 4; ch++)
        for (size_t p = 0; p < sizeof patterns / sizeof patterns[0]; p++) {
            struct img_pixels px;
            gen_pattern(&px, 300, 77, ch, patterns[p]);
            struct img_report whole, bands;
            assert_int_equal(img_check(&info, &px, &name, &whole), IMG_OK);
            struct img_check_acc acc;
            img_check_begin(&acc, px.width, px.channels);
            const size_t stride = (size_t)px.width * ch;
            for (uint32_t y = 0, n = 1; y < px.height; y += n, n = n % 7 + 1) {
                if (n > px.height - y)
                    n = px.height - y;
                img_check_rows(&acc, px.data + stride * y, n);
            }
            assert_int_equal(img_check_end(&acc, &info, &name, &bands), IMG_OK);
            char what[64];
            snprintf(what, sizeof what, "%u channels, pattern %zu", ch, p);
            assert_same_report(what, &whole, &bands, false);
            img_pixels_cleanup(&px);
        }
}

/* Files with profiles: stripped ones are scanned row by row, a converted one whole; the
 * report is that of the pixels stored, as decode + img_icc_apply + img_check make it. */
static void
test_scan_profiles(void **state)
{
    const struct {
        struct gen_recipe recipe;
        enum img_icc_mode mode;
        enum img_icc_action want;
    } cases[] = {
        {{JPEG, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_SRGB}, IMG_ICC_CONVERT, IMG_ICC_STRIPPED},
        {{PNG, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_ADOBE}, IMG_ICC_CONVERT, IMG_ICC_CONVERTED},
        {{JPEG, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_ADOBE},
         IMG_ICC_STRIP,
         IMG_ICC_STRIPPED_NON_SRGB},
        {{JPEG, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_GARBAGE},
         IMG_ICC_CONVERT,
         IMG_ICC_STRIPPED_UNUSABLE},
        {{WEBP, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_ADOBE}, IMG_ICC_CONVERT, IMG_ICC_CONVERTED},
        {{PNG, 256, 256, 3, GEN_COLOUR, .png = {.interlace = true}}, IMG_ICC_CONVERT, IMG_ICC_NONE},
    };
    const struct img_name name = {IMG_MAP_DIFFUSE, IMG_RES_LOW, IMG_FORMAT_UNKNOWN};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct gen_buf file;
        gen_make(&cases[i].recipe, &file, NULL);
        int fd = gen_fd(&file);
        struct img_info info;
        struct img_pixels px;
        struct img_icc_outcome oc;
        struct img_report rep;
        char path_a[] = "/tmp/idmat-scan-a-XXXXXX", path_b[] = "/tmp/idmat-scan-b-XXXXXX";
        int out_a = mkstemp(path_a), out_b = mkstemp(path_b);
        assert_true(out_a >= 0 && out_b >= 0);
        unlink(path_a);
        unlink(path_b);
        assert_int_equal(img_decode_fd(fd, NULL, NULL, &info, &px), IMG_OK);
        assert_int_equal(img_icc_apply(fd, &info, &px, cases[i].mode, out_a, &oc), IMG_OK);
        assert_int_equal(img_check(&info, &px, &name, &rep), IMG_OK);
        struct img_scan_out so;
        assert_int_equal(img_scan_upload(fd, NULL, &name, cases[i].mode, out_b, &so), IMG_OK);
        assert_int_equal(so.icc.action, cases[i].want);
        assert_int_equal(oc.action, cases[i].want);
        char what[32];
        snprintf(what, sizeof what, "profile case %zu", i);
        assert_same_report(what, &rep, &so.report, scanned_by_block_means(&info, &name));
        /* the same file to store */
        assert_int_equal(lseek(out_a, 0, SEEK_END), lseek(out_b, 0, SEEK_END));
        close(out_a);
        close(out_b);
        close(fd);
        img_pixels_cleanup(&px);
        gen_buf_free(&file);
    }
}

struct file_case {
    const char *name; /* the spec file name it is uploaded as */
    struct gen_recipe recipe;
    const char *want; /* findings_string */
};

/* 512 x 512 files uploaded as `<map>_low.<ext>`: no size findings, only the map's rules. */
static void
test_check_files(void **state)
{
    const struct file_case cases[] = {
        {"roughness_low.png", {PNG, 512, 512, 1, GEN_GREY}, ""},
        {"roughness_low.png", {PNG, 512, 512, 3, GEN_GREY}, ""},
        {"roughness_low.png", {PNG, 512, 512, 3, GEN_NEAR_GREY}, "E:R-PAR-1"},
        {"roughness_low.jpg", {JPEG, 512, 512, 3, GEN_NEAR_GREY}, ""},
        {"roughness_low.webp", {WEBP, 512, 512, 3, GEN_NEAR_GREY}, ""},
        {"roughness_low.webp",
         {WEBP, 512, 512, 3, GEN_NEAR_GREY, .webp = {.lossless = true}},
         "E:R-PAR-1"},
        {"metalness_low.jpg", {JPEG, 512, 512, 3, GEN_COLOUR}, "E:R-PAR-1"},
        {"alpha_low.png", {PNG, 512, 512, 4, GEN_COLOUR}, "E:R-PAR-1"},
        {"roughness_delta_low.png", {PNG, 512, 512, 2, GEN_GREY}, ""},
        {"sheen_low.png", {PNG, 512, 512, 3, GEN_COLOUR}, "E:R-PAR-1"},
        {"sheen_low.jpg", {JPEG, 512, 512, 3, GEN_COLOUR}, "E:R-PAR-1"},
        {"sheen_low.png", {PNG, 512, 512, 4, GEN_COLOUR}, ""},
        {"sheen_low.webp", {WEBP, 512, 512, 4, GEN_COLOUR}, ""},
        {"sheen_low.png", {PNG, 512, 512, 2, GEN_GREY}, ""},
        {"diffuse_low.jpg", {JPEG, 512, 512, 3, GEN_COLOUR}, ""},
        {"diffuse_delta_low.webp", {WEBP, 512, 512, 3, GEN_COLOUR}, ""},
        {"normals_low.jpg", {JPEG, 512, 512, 3, GEN_NORMAL_FLAT}, ""},
        {"normals_low.webp", {WEBP, 512, 512, 3, GEN_NORMAL_FLAT}, ""},
        {"normals_low.png", {PNG, 512, 512, 3, GEN_NORMAL_FLAT}, "W:R-TEX-4"},
        {"normals_low.webp",
         {WEBP, 512, 512, 3, GEN_NORMAL_FLAT, .webp = {.lossless = true}},
         "W:R-TEX-4"},
        {"normals_low.jpg", {JPEG, 512, 512, 3, GEN_GREY}, "W:R-PAR-1"},
        {"normals_low.jpg", {JPEG, 512, 512, 3, GEN_COLOUR}, "W:R-PAR-1"},
        /* wrong extension: content decides the format (R-TEX-1), the name must not lie */
        {"diffuse_low.png", {JPEG, 512, 512, 3, GEN_COLOUR}, "E:R-TEX-1"},
        {"diffuse_low.webp", {PNG, 512, 512, 3, GEN_COLOUR}, "E:R-TEX-1"},
        {"roughness_low.jpeg", {PNG, 512, 512, 3, GEN_COLOUR}, "E:R-TEX-1 E:R-PAR-1"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct file_case *c = &cases[i];
        struct img_name name;
        assert_int_equal(img_name_parse(c->name, strlen(c->name), &name), IMG_NAME_OK);
        struct gen_buf file;
        struct img_pixels px;
        struct img_info info;
        struct img_report rep;
        char got[256];
        gen_make(&c->recipe, &file, NULL);
        int fd = gen_fd(&file);
        assert_int_equal(img_decode_fd(fd, NULL, NULL, &info, &px), IMG_OK);
        assert_int_equal(img_check(&info, &px, &name, &rep), IMG_OK);
        findings_string(&rep, got, sizeof got);
        if (strcmp(got, c->want) != 0)
            fail_msg("%s (%s, %u channels): findings \"%s\", want \"%s\" (grey diff %u)", c->name,
                     img_format_name(c->recipe.format), c->recipe.ch, got, c->want, rep.grey_diff);
        unsigned errors = 0;
        for (unsigned k = 0; k < rep.nfindings; k++)
            errors += rep.findings[k].severity == IMG_SEVERITY_ERROR;
        assert_int_equal(rep.errors, errors);
        /* the upload's pass (rows into the checks) reports the same */
        struct img_scan_out so;
        assert_int_equal(img_scan_upload(fd, NULL, &name, IMG_ICC_CONVERT, -1, &so), IMG_OK);
        assert_same_report(c->name, &rep, &so.report, scanned_by_block_means(&info, &name));
        assert_int_equal(so.channels, px.channels);
        assert_int_equal(so.icc.action, IMG_ICC_NONE);
        close(fd);
        img_pixels_cleanup(&px);
        gen_buf_free(&file);
    }
}

/* A JPEG checked by its mean is scanned at 1/8 in the DCT: the size rules still judge the
 * image's own size (odd sizes, not multiples of 8, same messages as a full decode), the mean
 * stays within a level, and a file cut short in its entropy data is still refused. */
static void
test_scan_block_means(void **state)
{
    const struct file_case cases[] = {
        /* want: unused, the full decode's report is the reference */
        {"diffuse_std.jpg", {JPEG, 1000, 600, 3, GEN_COLOUR}, NULL},
        {"normals_low.jpg", {JPEG, 333, 517, 3, GEN_NORMAL_FLAT}, NULL},
        {"diffuse_delta_high.jpg", {JPEG, 4100, 20, 1, GEN_GREY}, NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct file_case *c = &cases[i];
        struct img_name name;
        assert_int_equal(img_name_parse(c->name, strlen(c->name), &name), IMG_NAME_OK);
        assert_false(img_check_per_pixel(&name));
        struct gen_buf file;
        gen_make(&c->recipe, &file, NULL);
        int fd = gen_fd(&file);
        struct img_pixels px;
        struct img_info info;
        struct img_report whole;
        assert_int_equal(img_decode_fd(fd, NULL, NULL, &info, &px), IMG_OK);
        assert_int_equal(img_check(&info, &px, &name, &whole), IMG_OK);
        struct img_scan_out so;
        assert_int_equal(img_scan_upload(fd, NULL, &name, IMG_ICC_STRIP, -1, &so), IMG_OK);
        assert_same_report(c->name, &whole, &so.report, true);
        for (unsigned k = 0; k < whole.nfindings; k++)
            assert_string_equal(so.report.findings[k].message, whole.findings[k].message);
        struct gen_recipe cut = c->recipe;
        cut.cut = -(long)(file.len / 3); /* a third of the scan data gone */
        close(fd);
        img_pixels_cleanup(&px);
        gen_buf_free(&file);

        gen_make(&cut, &file, NULL);
        fd = gen_fd(&file);
        enum img_result r = img_scan_upload(fd, NULL, &name, IMG_ICC_STRIP, -1, &so);
        if (r == IMG_OK)
            fail_msg("%s cut short: the scan accepted it", c->name);
        close(fd);
        gen_buf_free(&file);
    }
}

/* One pixel of a 4 x 4 grey image given R = G + d. */
struct grey_case {
    int d;
    bool lossy;
    bool error;
};

static void
test_check_grey_tolerance(void **state)
{
    const struct grey_case cases[] = {
        {0, false, false}, {1, false, true},  {-1, false, true}, {0, true, false},
        {8, true, false},  {-8, true, false}, {9, true, true},   {-9, true, true},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        unsigned char data[4 * 4 * 3];
        memset(data, 100, sizeof data);
        data[3 * 5] = (unsigned char)(100 + cases[i].d);
        const struct img_pixels px = {data, 4, 4, 3};
        const struct img_info info = {.format = cases[i].lossy ? JPEG : PNG,
                                      .lossy = cases[i].lossy};
        const struct img_name name = {IMG_MAP_METALNESS, IMG_RES_LOW, IMG_FORMAT_UNKNOWN};
        struct img_report rep;
        assert_int_equal(img_check(&info, &px, &name, &rep), IMG_OK);
        if ((rep.errors != 0) != cases[i].error)
            fail_msg("d %d lossy %d: %u errors", cases[i].d, cases[i].lossy, rep.errors);
        assert_int_equal(rep.grey_diff, (unsigned)abs(cases[i].d));
        if (cases[i].error)
            assert_string_equal(rep.findings[0].rule, "R-PAR-1");
    }
}

struct size_case {
    uint32_t w, h;
    enum img_res res;
    const char *want;
};

static void
test_check_sizes(void **state)
{
    const struct size_case cases[] = {
        {1024, 1024, IMG_RES_STD, ""},
        {2048, 2048, IMG_RES_STD, ""}, /* large fabric patterns */
        {1024, 512, IMG_RES_STD, "W:R-TEX-2"},
        {600, 600, IMG_RES_STD, "W:R-TEX-2 W:R-TEX-2 W:R-TEX-6"}, /* real-world data */
        {1000, 1000, IMG_RES_STD, "W:R-TEX-2 W:R-TEX-2"},         /* near 1K */
        {512, 512, IMG_RES_STD, "W:R-TEX-6"},
        {4096, 4096, IMG_RES_STD, "W:R-TEX-6"},
        {512, 512, IMG_RES_LOW, ""},
        {256, 256, IMG_RES_LOW, "W:R-TEX-6"},
        {1024, 1024, IMG_RES_LOW, "W:R-TEX-6"},
        {2048, 2048, IMG_RES_HIGH, ""},
        {4096, 4096, IMG_RES_HIGH, ""},
        {1024, 1024, IMG_RES_HIGH, "W:R-TEX-6"},
        {3200, 2048, IMG_RES_HIGH, "W:R-TEX-2 W:R-TEX-2"},           /* near 4K */
        {3000, 2048, IMG_RES_HIGH, "W:R-TEX-2 W:R-TEX-2 W:R-TEX-6"}, /* between 2K and 4K */
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct size_case *c = &cases[i];
        static unsigned char data[4096 * 4096];
        const struct img_pixels px = {data, c->w, c->h, 1};
        const struct img_info info = {.format = PNG};
        const struct img_name name = {IMG_MAP_ROUGHNESS, c->res, PNG};
        struct img_report rep;
        char got[256];
        assert_int_equal(img_check(&info, &px, &name, &rep), IMG_OK);
        findings_string(&rep, got, sizeof got);
        if (strcmp(got, c->want) != 0)
            fail_msg("%ux%u %s: \"%s\", want \"%s\"", c->w, c->h, img_res_name(c->res), got,
                     c->want);
        assert_int_equal(rep.errors, 0);
    }
}

/* The spec's own example (R-TEX-8): (127, 244, 124) is 0.498, 0.957, 0.486. */
static void
test_check_mean(void **state)
{
    struct img_pixels src = {0}, px;
    struct gen_buf file;
    struct img_info info;
    struct img_report rep;
    gen_pattern(&src, 16, 8, 3, GEN_COLOUR);
    for (size_t i = 0; i < 16 * 8; i++)
        memcpy(src.data + 3 * i, (const unsigned char[]){127, 244, 124}, 3);
    gen_png(&src, &(struct gen_png){0}, &file);
    int fd = gen_fd(&file);
    assert_int_equal(img_decode_fd(fd, NULL, NULL, &info, &px), IMG_OK);
    const struct img_name name = {IMG_MAP_DIFFUSE, IMG_RES_LOW, PNG};
    assert_int_equal(img_check(&info, &px, &name, &rep), IMG_OK);
    assert_int_equal(rep.channels, 3);
    assert_float_equal(rep.mean[0], 127, 1e-9);
    assert_float_equal(rep.mean[1], 244, 1e-9);
    assert_float_equal(rep.mean[2], 124, 1e-9);
    assert_float_equal(rep.mean_unit[0], 0.498, 0.0005);
    assert_float_equal(rep.mean_unit[1], 0.957, 0.0005);
    assert_float_equal(rep.mean_unit[2], 0.486, 0.0005);
    close(fd);
    img_pixels_cleanup(&px);
    img_pixels_cleanup(&src);
    gen_buf_free(&file);

    /* 2 x 2 RGBA with four different pixels: the mean of each channel. */
    unsigned char data[16] = {0, 0, 0, 255, 255, 255, 255, 0, 10, 20, 30, 40, 50, 60, 70, 80};
    const struct img_pixels four = {data, 2, 2, 4};
    assert_int_equal(img_check(&info, &four, &name, &rep), IMG_OK);
    assert_float_equal(rep.mean[0], 78.75, 1e-9);
    assert_float_equal(rep.mean[1], 83.75, 1e-9);
    assert_float_equal(rep.mean[2], 88.75, 1e-9);
    assert_float_equal(rep.mean[3], 93.75, 1e-9);
}

static void
test_check_invalid(void **state)
{
    unsigned char data[4] = {0};
    const struct img_pixels px = {data, 2, 2, 1}, empty = {0};
    const struct img_info info = {.format = PNG};
    const struct img_name name = {IMG_MAP_DIFFUSE, IMG_RES_LOW, PNG};
    const struct img_name bad = {(enum img_map)42, IMG_RES_LOW, PNG};
    struct img_report rep;
    assert_int_equal(img_check(NULL, &px, &name, &rep), IMG_INVALID);
    assert_int_equal(img_check(&info, &empty, &name, &rep), IMG_INVALID);
    assert_int_equal(img_check(&info, &px, &bad, &rep), IMG_INVALID);
    assert_int_equal(img_check(&info, &px, &name, NULL), IMG_INVALID);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_name_parse),           cmocka_unit_test(test_check_files),
        cmocka_unit_test(test_check_grey_tolerance), cmocka_unit_test(test_check_sizes),
        cmocka_unit_test(test_check_mean),           cmocka_unit_test(test_check_invalid),
        cmocka_unit_test(test_check_bands),          cmocka_unit_test(test_scan_profiles),
        cmocka_unit_test(test_scan_block_means),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
