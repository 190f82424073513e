/* img_icc on generated files: sRGB measured, lossless strip, conversion, rejection. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include <lcms2.h>

#include "gen.h"
#include "img_icc.h"

#define PNG IMG_FORMAT_PNG
#define JPEG IMG_FORMAT_JPEG
#define WEBP IMG_FORMAT_WEBP
#define STRIP IMG_ICC_STRIP
#define CONVERT IMG_ICC_CONVERT
#define REJECT IMG_ICC_REJECT
#define SR GEN_PROFILE_SRGB
#define SRT GEN_PROFILE_SRGB_TABLE
#define BIG GEN_PROFILE_SRGB_BIG
#define G18 GEN_PROFILE_GAMMA18
#define ADOBE GEN_PROFILE_ADOBE
#define GREY GEN_PROFILE_GREY_SRGB
#define JUNK GEN_PROFILE_GARBAGE

struct srgb_case {
    enum gen_profile profile;
    unsigned channels;
    enum img_result want;
    bool srgb;
};

static void
test_icc_is_srgb(void **state)
{
    const struct srgb_case cases[] = {
        {GEN_PROFILE_SRGB, 3, IMG_OK, true},
        {GEN_PROFILE_SRGB, 4, IMG_OK, true},
        {GEN_PROFILE_SRGB_TABLE, 3, IMG_OK, true}, /* judged by what it does, not its name */
        {GEN_PROFILE_SRGB_BIG, 3, IMG_OK, true},
        {GEN_PROFILE_GAMMA18, 3, IMG_OK, false},
        {GEN_PROFILE_ADOBE, 4, IMG_OK, false},
        {GEN_PROFILE_GREY_SRGB, 1, IMG_OK, true},
        {GEN_PROFILE_GREY_SRGB, 2, IMG_OK, true},
        {GEN_PROFILE_GREY_SRGB, 3, IMG_CORRUPT}, /* a grey profile does not fit RGB pixels */
        {GEN_PROFILE_SRGB, 1, IMG_CORRUPT},
        {GEN_PROFILE_GARBAGE, 3, IMG_CORRUPT},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct gen_buf icc;
        bool srgb = !cases[i].srgb;
        gen_profile(cases[i].profile, &icc);
        enum img_result r = img_icc_is_srgb(icc.data, icc.len, cases[i].channels, &srgb);
        if (r != cases[i].want || (r == IMG_OK && srgb != cases[i].srgb))
            fail_msg("profile %d, %u channels: %s, srgb %d", cases[i].profile, cases[i].channels,
                     img_result_message(r), srgb);
        gen_buf_free(&icc);
    }
    bool srgb;
    assert_int_equal(img_icc_is_srgb(NULL, 0, 3, &srgb), IMG_INVALID);
}

/* What convert should give: the source pixels through lcms2 from the recipe's colour space to
 * sRGB, computed here independently of imaging/. */
static void
expected_convert(const struct gen_recipe *r, const struct img_pixels *src, struct img_pixels *out)
{
    static const cmsUInt32Number types[5] = {0, TYPE_GRAY_8, TYPE_GRAYA_8, TYPE_RGB_8, TYPE_RGBA_8};
    static const cmsFloat64Number srgb_params[5] = {2.4, 1 / 1.055, 0.055 / 1.055, 1 / 12.92,
                                                    0.04045};
    const unsigned ch = src->channels;
    cmsHPROFILE from, to;
    if (r->profile != GEN_PROFILE_NONE) {
        struct gen_buf icc;
        gen_profile(r->profile, &icc);
        from = cmsOpenProfileFromMem(icc.data, (cmsUInt32Number)icc.len);
        gen_buf_free(&icc);
    } else { /* PNG gAMA, and cHRM or the sRGB primaries */
        cmsToneCurve *g = cmsBuildGamma(NULL, 1e5 / r->png.gama);
        cmsCIExyY d65 = {0.3127, 0.3290, 1.0};
        cmsCIExyYTRIPLE prim = {{0.64, 0.33, 1.0}, {0.30, 0.60, 1.0}, {0.15, 0.06, 1.0}};
        const double *c = r->png.chrm;
        if (c != NULL) {
            d65 = (cmsCIExyY){c[0], c[1], 1.0};
            prim = (cmsCIExyYTRIPLE){{c[2], c[3], 1.0}, {c[4], c[5], 1.0}, {c[6], c[7], 1.0}};
        }
        from = ch >= 3 ? cmsCreateRGBProfile(&d65, &prim, (cmsToneCurve *[3]){g, g, g})
                       : cmsCreateGrayProfile(&d65, g);
        cmsFreeToneCurve(g);
    }
    if (ch >= 3) {
        to = cmsCreate_sRGBProfile();
    } else {
        cmsToneCurve *c = cmsBuildParametricToneCurve(NULL, 4, srgb_params);
        to = cmsCreateGrayProfile(cmsD50_xyY(), c);
        cmsFreeToneCurve(c);
    }
    cmsHTRANSFORM t =
        cmsCreateTransform(from, types[ch], to, types[ch], INTENT_RELATIVE_COLORIMETRIC,
                           ch % 2 == 0 ? cmsFLAGS_COPY_ALPHA : 0);
    assert_non_null(t);
    *out = *src;
    size_t n = (size_t)src->width * src->height * ch;
    out->data = malloc(n);
    out->icc = NULL;
    memcpy(out->data, src->data, n); /* COPY_ALPHA copies alpha; colour is overwritten */
    cmsDoTransform(t, src->data, out->data, src->width * src->height);
    cmsDeleteTransform(t);
    cmsCloseProfile(from);
    cmsCloseProfile(to);
}

struct icc_case {
    const char *what;
    struct gen_recipe recipe;
    enum img_icc_mode mode;
    enum img_result want;
    enum img_icc_action action;
};

/* The stripped file must be the very file the encoder writes without the metadata: lossless
 * means byte for byte. (WebP is not compared this way: libwebp writes no VP8X without ICC.) */
static void
check_bytes_without_metadata(const struct icc_case *c, const struct gen_buf *stripped)
{
    struct gen_recipe bare = c->recipe;
    bare.profile = GEN_PROFILE_NONE;
    bare.png.srgb = false;
    bare.png.gama = 0;
    bare.png.chrm = NULL;
    struct gen_buf want;
    gen_make(&bare, &want, NULL);
    if (stripped->len != want.len || memcmp(stripped->data, want.data, want.len) != 0)
        fail_msg("%s: stripped file (%zu bytes) is not the file without metadata (%zu bytes)",
                 c->what, stripped->len, want.len);
    gen_buf_free(&want);
}

static void
check_webp_container(const struct icc_case *c, const struct gen_buf *out)
{
    const unsigned char *d = out->data;
    uint32_t riff =
        (uint32_t)d[4] | (uint32_t)d[5] << 8 | (uint32_t)d[6] << 16 | (uint32_t)d[7] << 24;
    if (riff + 8 != out->len)
        fail_msg("%s: RIFF size %u in a %zu-byte file", c->what, riff, out->len);
    if (memcmp(d + 12, "VP8X", 4) == 0 && (d[20] & 0x20))
        fail_msg("%s: VP8X still says ICC", c->what);
}

static void
run_icc_case(const struct icc_case *c)
{
    struct gen_buf file, out;
    struct img_pixels src, px, before, again;
    struct img_info info, out_info;
    struct img_icc_outcome oc;
    gen_make(&c->recipe, &file, &src);
    int in_fd = gen_fd(&file), out_fd = gen_fd(NULL);
    assert_int_equal(img_decode_fd(in_fd, NULL, NULL, &info, &px), IMG_OK);
    before = px;
    before.data = malloc((size_t)px.width * px.height * px.channels);
    before.icc = NULL;
    memcpy(before.data, px.data, (size_t)px.width * px.height * px.channels);

    enum img_result r = img_icc_apply(in_fd, &info, &px, c->mode, out_fd, &oc);
    if (r != c->want || oc.action != c->action)
        fail_msg("%s: %s, action %d (%s); want %s, action %d", c->what, img_result_message(r),
                 oc.action, oc.message, img_result_message(c->want), c->action);
    if (oc.message[0] == '\0')
        fail_msg("%s: no message", c->what);
    gen_slurp(out_fd, &out);

    if (c->action == IMG_ICC_NONE || c->action == IMG_ICC_REJECTED) {
        if (out.len != 0)
            fail_msg("%s: %zu bytes written", c->what, out.len);
        goto done;
    }
    /* Whatever was done, the new file carries no colour metadata and decodes. */
    assert_int_equal(img_probe_fd(out_fd, NULL, &out_info), IMG_OK);
    if (out_info.colour != 0 || out_info.format != info.format || out_info.width != info.width ||
        out_info.height != info.height)
        fail_msg("%s: output %s %ux%u colour %#x", c->what, img_format_name(out_info.format),
                 out_info.width, out_info.height, out_info.colour);
    assert_int_equal(img_decode_fd(out_fd, NULL, NULL, &out_info, &again), IMG_OK);
    assert_null(again.icc);
    if (info.format == WEBP)
        check_webp_container(c, &out);

    if (c->action == IMG_ICC_CONVERTED) {
        struct img_pixels want;
        expected_convert(&c->recipe, &before, &want);
        if (gen_mean_abs_diff(&before, &want) < 1)
            fail_msg("%s: the test profile hardly changes these pixels", c->what);
        if (memcmp(px.data, want.data, (size_t)px.width * px.height * px.channels) != 0)
            fail_msg("%s: converted pixels in memory are not the lcms2 result", c->what);
        double d = gen_mean_abs_diff(&again, &want);
        if (info.lossy ? d > 2 : d != 0)
            fail_msg("%s: re-encoded file is %.2f off the converted pixels", c->what, d);
        if (out_info.lossy != info.lossy)
            fail_msg("%s: re-encoded lossy %d, source lossy %d", c->what, out_info.lossy,
                     info.lossy);
        img_pixels_cleanup(&want);
    } else { /* stripped: pixels untouched, in memory and in the file */
        size_t n = (size_t)px.width * px.height * px.channels;
        if (memcmp(px.data, before.data, n) != 0 || memcmp(again.data, before.data, n) != 0)
            fail_msg("%s: stripping changed pixels", c->what);
        if (out.len >= file.len)
            fail_msg("%s: stripped file not smaller (%zu >= %zu)", c->what, out.len, file.len);
        if (info.format != WEBP)
            check_bytes_without_metadata(c, &out);
    }
    img_pixels_cleanup(&again);
done:
    close(in_fd);
    close(out_fd);
    img_pixels_cleanup(&px);
    img_pixels_cleanup(&before);
    img_pixels_cleanup(&src);
    gen_buf_free(&file);
    gen_buf_free(&out);
}

static void
test_icc_apply(void **state)
{
    static const double adobe[8] = {0.3127, 0.329, 0.64, 0.33, 0.21, 0.71, 0.15, 0.06};
    static const double srgb[8] = {0.3127, 0.329, 0.64, 0.33, 0.30, 0.60, 0.15, 0.06};
    const struct icc_case cases[] = {
        {"png no metadata", {PNG, 32, 24, 3, GEN_COLOUR}, REJECT, IMG_OK, IMG_ICC_NONE},
        {"png srgb strip", {PNG, 32, 24, 3, GEN_COLOUR, SR}, STRIP, IMG_OK, IMG_ICC_STRIPPED},
        {"png srgb convert", {PNG, 32, 24, 3, GEN_COLOUR, SR}, CONVERT, IMG_OK, IMG_ICC_STRIPPED},
        {"png srgb-like convert",
         {PNG, 32, 24, 3, GEN_COLOUR, SRT},
         CONVERT,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"png srgb reject",
         {PNG, 32, 24, 3, GEN_COLOUR, SR},
         REJECT,
         IMG_PROFILE,
         IMG_ICC_REJECTED},
        {"png gamma 1.8 strip",
         {PNG, 32, 24, 3, GEN_COLOUR, G18},
         STRIP,
         IMG_OK,
         IMG_ICC_STRIPPED_NON_SRGB},
        {"png gamma 1.8 convert",
         {PNG, 32, 24, 3, GEN_COLOUR, G18},
         CONVERT,
         IMG_OK,
         IMG_ICC_CONVERTED},
        {"png adobe rgba convert",
         {PNG, 32, 24, 4, GEN_COLOUR, ADOBE},
         CONVERT,
         IMG_OK,
         IMG_ICC_CONVERTED},
        {"png 16-bit srgb strip",
         {PNG, 32, 24, 3, GEN_COLOUR, SR, .png = {.bit_depth = 16}},
         STRIP,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"png palette srgb strip",
         {PNG, 32, 24, 4, GEN_FEW_COLOURS, SR, .png = {.palette = true}},
         STRIP,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"png grey, grey srgb",
         {PNG, 32, 24, 1, GEN_GREY, GREY},
         CONVERT,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"png sRGB chunk",
         {PNG, 32, 24, 3, GEN_COLOUR, .png = {.srgb = true}},
         CONVERT,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"png sRGB chunk reject",
         {PNG, 32, 24, 3, GEN_COLOUR, .png = {.srgb = true}},
         REJECT,
         IMG_PROFILE,
         IMG_ICC_REJECTED},
        {"png gAMA 1/2.2",
         {PNG, 32, 24, 3, GEN_COLOUR, .png = {.gama = 45455}},
         CONVERT,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"png gAMA 1.0 convert",
         {PNG, 32, 24, 3, GEN_COLOUR, .png = {.gama = 100000}},
         CONVERT,
         IMG_OK,
         IMG_ICC_CONVERTED},
        {"png gAMA 1.0 strip",
         {PNG, 32, 24, 3, GEN_COLOUR, .png = {.gama = 100000}},
         STRIP,
         IMG_OK,
         IMG_ICC_STRIPPED_NON_SRGB},
        {"png gAMA 1/2.2, cHRM adobe",
         {PNG, 32, 24, 3, GEN_COLOUR, .png = {.gama = 45455, .chrm = adobe}},
         CONVERT,
         IMG_OK,
         IMG_ICC_CONVERTED},
        {"png gAMA 1/2.2, cHRM srgb",
         {PNG, 32, 24, 3, GEN_COLOUR, .png = {.gama = 45455, .chrm = srgb}},
         CONVERT,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"png grey gAMA 1.0 convert",
         {PNG, 32, 24, 2, GEN_GREY, .png = {.gama = 100000}},
         CONVERT,
         IMG_OK,
         IMG_ICC_CONVERTED},
        {"jpeg srgb strip", {JPEG, 48, 32, 3, GEN_COLOUR, SR}, STRIP, IMG_OK, IMG_ICC_STRIPPED},
        {"jpeg 150 kB srgb strip",
         {JPEG, 48, 32, 3, GEN_COLOUR, BIG},
         STRIP,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"jpeg progressive srgb convert",
         {JPEG, 48, 32, 3, GEN_COLOUR, SR, .jpeg = {.progressive = true}},
         CONVERT,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"jpeg adobe convert",
         {JPEG, 48, 32, 3, GEN_COLOUR, ADOBE},
         CONVERT,
         IMG_OK,
         IMG_ICC_CONVERTED},
        {"jpeg gamma 1.8 strip",
         {JPEG, 48, 32, 3, GEN_COLOUR, G18},
         STRIP,
         IMG_OK,
         IMG_ICC_STRIPPED_NON_SRGB},
        {"jpeg garbage profile",
         {JPEG, 48, 32, 3, GEN_COLOUR, JUNK},
         CONVERT,
         IMG_OK,
         IMG_ICC_STRIPPED_UNUSABLE},
        {"jpeg grey, rgb profile",
         {JPEG, 48, 32, 1, GEN_GREY, SR},
         CONVERT,
         IMG_OK,
         IMG_ICC_STRIPPED_UNUSABLE},
        {"jpeg grey, grey srgb",
         {JPEG, 48, 32, 1, GEN_GREY, GREY},
         CONVERT,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"jpeg srgb reject",
         {JPEG, 48, 32, 3, GEN_COLOUR, SR},
         REJECT,
         IMG_PROFILE,
         IMG_ICC_REJECTED},
        {"webp lossy srgb strip",
         {WEBP, 48, 32, 3, GEN_COLOUR, SR},
         STRIP,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"webp lossless rgba srgb strip",
         {WEBP, 48, 32, 4, GEN_COLOUR, SR, .webp = {.lossless = true}},
         STRIP,
         IMG_OK,
         IMG_ICC_STRIPPED},
        {"webp lossless adobe convert",
         {WEBP, 48, 32, 3, GEN_COLOUR, ADOBE, .webp = {.lossless = true}},
         CONVERT,
         IMG_OK,
         IMG_ICC_CONVERTED},
        {"webp lossy gamma 1.8 convert",
         {WEBP, 48, 32, 3, GEN_COLOUR, G18},
         CONVERT,
         IMG_OK,
         IMG_ICC_CONVERTED},
        {"webp srgb reject",
         {WEBP, 48, 32, 3, GEN_COLOUR, SR},
         REJECT,
         IMG_PROFILE,
         IMG_ICC_REJECTED},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        run_icc_case(&cases[i]);
}

static void
test_icc_invalid(void **state)
{
    struct img_icc_outcome oc;
    struct img_info info = {.format = PNG, .colour = IMG_TAG_SRGB};
    struct img_pixels empty = {0};
    assert_int_equal(img_icc_apply(0, &info, &empty, STRIP, 1, &oc), IMG_INVALID);
    assert_int_equal(img_icc_apply(0, &info, &empty, STRIP, 1, NULL), IMG_INVALID);
    unsigned char data[3] = {0};
    struct img_pixels px = {data, 1, 1, 3};
    int p[2];
    assert_int_equal(pipe(p), 0);
    assert_int_equal(img_icc_apply(p[0], &info, &px, STRIP, p[1], &oc), IMG_IO);
    close(p[0]);
    close(p[1]);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_icc_is_srgb),
        cmocka_unit_test(test_icc_apply),
        cmocka_unit_test(test_icc_invalid),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
