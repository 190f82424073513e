/* img_resample and img_derive: linear light, vectors, plain values, unpremultiplied sheen,
 * grey kept grey, sizes, never upscale, the JPEG DCT pre-shrink, streaming strictness, the
 * encoders' settings (no metadata, 4:4:4 normal maps, lossless grey WebP when smaller). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <unistd.h>
#include <cmocka.h>

#include "gen.h"
#include "img_derive.h"
#include "img_resample.h"

#define PNG IMG_FORMAT_PNG
#define JPEG IMG_FORMAT_JPEG
#define WEBP IMG_FORMAT_WEBP

static void
blank(struct img_pixels *px, uint32_t w, uint32_t h, unsigned ch)
{
    memset(px, 0, sizeof *px);
    px->width = w;
    px->height = h;
    px->channels = ch;
    if ((px->data = calloc((size_t)w * h, ch)) == NULL)
        fail_msg("out of memory");
}

static unsigned char *
at(const struct img_pixels *px, uint32_t x, uint32_t y)
{
    return px->data + ((size_t)y * px->width + x) * px->channels;
}

static double
mean_channel(const struct img_pixels *px, unsigned c)
{
    double sum = 0;
    size_t n = (size_t)px->width * px->height;
    for (size_t i = 0; i < n; i++)
        sum += px->data[i * px->channels + c];
    return sum / (double)n;
}

/* A repeatable pseudo-random sequence (no dependence on rand()'s implementation). */
static uint32_t
next_rand(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;
    return *s >> 8;
}

/* --- sizes --- */

struct size_case {
    uint32_t w, h, target;
    uint32_t want_w, want_h;
};

static void
test_resample_size(void **state)
{
    const struct size_case cases[] = {
        {4096, 2048, 1024, 1024, 512}, {2048, 4096, 1024, 512, 1024}, {1000, 3, 512, 512, 2},
        {3, 1000, 512, 2, 512},        {1000, 1, 10, 10, 1},          {1, 1, 512, 1, 1},
        {512, 512, 512, 512, 512},     {300, 200, 1024, 300, 200},    {4096, 4096, 0, 4096, 4096},
        {600, 600, 512, 512, 512},     {1023, 767, 512, 512, 384},    {5, 3, 4, 4, 2},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct size_case *c = &cases[i];
        uint32_t w, h;
        img_resample_size(c->w, c->h, c->target, &w, &h);
        if (w != c->want_w || h != c->want_h)
            fail_msg("%ux%u at %u: %ux%u, want %ux%u", c->w, c->h, c->target, w, h, c->want_w,
                     c->want_h);
    }
}

/* Real buffers of those shapes come out at that size, with their channel count. */
static void
test_resample_shapes(void **state)
{
    const struct size_case cases[] = {
        {4096, 2048, 1024, 1024, 512},
        {1000, 3, 512, 512, 2},
        {3, 1000, 512, 2, 512},
        {1, 1, 512, 1, 1},
        {7, 5, 3, 3, 2},
        {1000, 1, 10, 10, 1},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        for (unsigned ch = 1; ch <= 4; ch++) {
            const struct size_case *c = &cases[i];
            if (ch > 1 && (uint64_t)c->w * c->h > 100000)
                continue; /* the big one once, in grey */
            struct img_pixels src, dst;
            gen_pattern(&src, c->w, c->h, ch, ch == 1 ? GEN_GREY : GEN_COLOUR);
            enum img_map map = ch >= 3 ? IMG_MAP_DIFFUSE : IMG_MAP_ROUGHNESS;
            assert_int_equal(img_resample(&src, map, c->target, &dst), IMG_OK);
            if (dst.width != c->want_w || dst.height != c->want_h || dst.channels != ch)
                fail_msg("%ux%ux%u at %u: %ux%ux%u", c->w, c->h, ch, c->target, dst.width,
                         dst.height, dst.channels);
            img_pixels_cleanup(&dst);
            img_pixels_cleanup(&src);
        }
}

static void
test_resample_invalid(void **state)
{
    struct img_pixels src, dst;
    gen_pattern(&src, 16, 8, 3, GEN_COLOUR);
    assert_int_equal(img_resample_to(&src, IMG_MAP_DIFFUSE, 17, 8, &dst), IMG_INVALID);
    assert_null(dst.data);
    assert_int_equal(img_resample_to(&src, IMG_MAP_DIFFUSE, 0, 8, &dst), IMG_INVALID);
    assert_int_equal(img_resample_to(NULL, IMG_MAP_DIFFUSE, 8, 8, &dst), IMG_INVALID);
    struct img_resampler *rs;
    assert_int_equal(img_resampler_new(16, 8, 3, IMG_MAP_DIFFUSE, 8, 4, &rs), IMG_OK);
    assert_int_equal(img_resampler_finish(rs, &dst), IMG_INVALID); /* no rows yet */
    for (int y = 0; y < 8; y++)
        assert_int_equal(img_resampler_push(rs, src.data + (size_t)y * 16 * 3), IMG_OK);
    assert_int_equal(img_resampler_push(rs, src.data), IMG_INVALID); /* one too many */
    assert_int_equal(img_resampler_finish(rs, &dst), IMG_OK);
    assert_int_equal(dst.width, 8);
    img_pixels_cleanup(&dst);
    img_resampler_free(&rs);
    assert_null(rs);
    img_resampler_free(&rs); /* safe on NULL */
    img_pixels_cleanup(&src);
}

/* Never upscale: a target at or above the size returns the same pixels. */
static void
test_resample_no_upscale(void **state)
{
    const uint32_t targets[] = {300, 301, 4096, 0};
    for (size_t i = 0; i < sizeof targets / sizeof targets[0]; i++) {
        struct img_pixels src, dst;
        gen_pattern(&src, 300, 200, 4, GEN_COLOUR);
        assert_int_equal(img_resample(&src, IMG_MAP_SHEEN, targets[i], &dst), IMG_OK);
        assert_int_equal(dst.width, 300);
        assert_int_equal(dst.height, 200);
        assert_memory_equal(dst.data, src.data, (size_t)300 * 200 * 4);
        img_pixels_cleanup(&dst);
        img_pixels_cleanup(&src);
    }
}

/* --- what the pixels mean --- */

/* A 1-pixel black/white checkerboard averages to linear 0.5 as colour: sRGB 188 (0.7354 * 255
 * = 187.5), not 128; as a plain value it is 127.5, which rounds to 128. */
struct checker_case {
    enum img_map map;
    unsigned ch;
    double want;
};

static void
test_resample_checkerboard(void **state)
{
    const struct checker_case cases[] = {
        {IMG_MAP_DIFFUSE, 3, 188},       {IMG_MAP_DIFFUSE, 1, 188},         {IMG_MAP_SHEEN, 4, 188},
        {IMG_MAP_ROUGHNESS, 1, 128},     {IMG_MAP_METALNESS, 1, 128},       {IMG_MAP_ALPHA, 1, 128},
        {IMG_MAP_DIFFUSE_DELTA, 3, 128}, {IMG_MAP_ROUGHNESS_DELTA, 1, 128},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct checker_case *c = &cases[i];
        struct img_pixels src, dst;
        blank(&src, 1024, 1024, c->ch);
        for (uint32_t y = 0; y < 1024; y++)
            for (uint32_t x = 0; x < 1024; x++)
                memset(at(&src, x, y), (x + y) % 2 ? 255 : 0, c->ch == 4 ? 3 : c->ch);
        assert_int_equal(img_resample(&src, c->map, 256, &dst), IMG_OK);
        assert_int_equal(dst.width, 256);
        double m = mean_channel(&dst, 0);
        if (fabs(m - c->want) > 1.0)
            fail_msg("%s %u channels: mean %.2f, want %.0f", img_map_name(c->map), c->ch, m,
                     c->want);
        /* Away from the clamped edges every pixel is the mean (a plain 127.5 may round
         * either way by float noise). */
        for (uint32_t y = 4; y < 252; y++)
            for (uint32_t x = 4; x < 252; x++)
                if (abs(at(&dst, x, y)[0] - (int)c->want) > 1)
                    fail_msg("%s: pixel (%u, %u) is %u", img_map_name(c->map), x, y,
                             at(&dst, x, y)[0]);
        img_pixels_cleanup(&dst);
        img_pixels_cleanup(&src);
    }
}

/* Every code 0..255 survives sRGB decode, filtering and the table-driven encode exactly:
 * columns of constant value, shrunk vertically only. */
static void
test_resample_srgb_roundtrip(void **state)
{
    struct img_pixels src, dst;
    blank(&src, 256, 64, 1);
    for (uint32_t y = 0; y < 64; y++)
        for (uint32_t x = 0; x < 256; x++)
            at(&src, x, y)[0] = (unsigned char)x;
    assert_int_equal(img_resample_to(&src, IMG_MAP_DIFFUSE, 256, 13, &dst), IMG_OK);
    for (uint32_t y = 0; y < 13; y++)
        for (uint32_t x = 0; x < 256; x++)
            if (at(&dst, x, y)[0] != x)
                fail_msg("code %u came back as %u", x, at(&dst, x, y)[0]);
    img_pixels_cleanup(&dst);
    img_pixels_cleanup(&src);
}

/* Decoded normal of an 8-bit pixel. */
static double
normal_len(const unsigned char *p)
{
    double x = p[0] / 255.0 * 2 - 1, y = p[1] / 255.0 * 2 - 1, z = p[2] / 255.0 * 2 - 1;
    return sqrt(x * x + y * y + z * z);
}

static void
make_normals(struct img_pixels *px, uint32_t w, uint32_t h, unsigned ch, bool noisy)
{
    uint32_t seed = 7;
    blank(px, w, h, ch);
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            double nx, ny, nz;
            if (noisy) { /* random directions in the upper hemisphere, neighbours unrelated */
                nx = (next_rand(&seed) % 2001) / 1000.0 - 1;
                ny = (next_rand(&seed) % 2001) / 1000.0 - 1;
                nz = (next_rand(&seed) % 1001) / 1000.0 + 0.05;
            } else { /* a bumpy surface: h = 6 sin(x / 7) cos(y / 5) */
                nx = -6.0 / 7 * cos(x / 7.0) * cos(y / 5.0);
                ny = 6.0 / 5 * sin(x / 7.0) * sin(y / 5.0);
                nz = 1;
            }
            double len = sqrt(nx * nx + ny * ny + nz * nz);
            unsigned char *p = at(px, x, y);
            p[0] = (unsigned char)lround((nx / len + 1) * 127.5);
            p[1] = (unsigned char)lround((ny / len + 1) * 127.5);
            p[2] = (unsigned char)lround((nz / len + 1) * 127.5);
            if (ch == 4)
                p[3] = (unsigned char)(x * 255 / w);
        }
}

/* Every pixel of a downscaled normal map is a unit vector (within the 8-bit quantisation:
 * 0.5 / 127.5 per component), where filtering the bytes as plain values is not. */
static void
test_resample_normals_unit(void **state)
{
    const struct {
        bool noisy;
        unsigned ch;
        uint32_t target;
    } cases[] = {{false, 3, 128}, {true, 3, 128}, {true, 3, 100}, {true, 4, 77}, {false, 4, 200}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct img_pixels src, dst, plain;
        make_normals(&src, 512, 384, cases[i].ch, cases[i].noisy);
        assert_int_equal(img_resample(&src, IMG_MAP_NORMALS, cases[i].target, &dst), IMG_OK);
        assert_int_equal(dst.channels, cases[i].ch);
        double worst = 0;
        for (uint32_t y = 0; y < dst.height; y++)
            for (uint32_t x = 0; x < dst.width; x++) {
                double d = fabs(normal_len(at(&dst, x, y)) - 1);
                worst = d > worst ? d : worst;
            }
        if (worst > 0.01)
            fail_msg("case %zu: a normal is %.4f off unit length", i, worst);
        if (cases[i].noisy) { /* the test would notice plain filtering */
            assert_int_equal(img_resample(&src, IMG_MAP_ROUGHNESS, cases[i].target, &plain),
                             IMG_OK);
            double shortest = 1;
            for (uint32_t y = 0; y < plain.height; y++)
                for (uint32_t x = 0; x < plain.width; x++) {
                    double l = normal_len(at(&plain, x, y));
                    shortest = l < shortest ? l : shortest;
                }
            assert_true(shortest < 0.9);
            img_pixels_cleanup(&plain);
        }
        img_pixels_cleanup(&dst);
        img_pixels_cleanup(&src);
    }
}

/* Opposite normals cancel: the result is the flat normal, not a direction made of rounding
 * noise. */
static void
test_resample_normals_cancel(void **state)
{
    struct img_pixels src, dst;
    blank(&src, 64, 64, 3);
    for (uint32_t y = 0; y < 64; y++)
        for (uint32_t x = 0; x < 64; x++) {
            unsigned char *p = at(&src, x, y);
            bool left = (x + y) % 2 == 0; /* (-1, 0, 0) and (1, 0, 0) alternate */
            p[0] = left ? 0 : 255;
            p[1] = 127;
            p[2] = 127;
        }
    assert_int_equal(img_resample(&src, IMG_MAP_NORMALS, 16, &dst), IMG_OK);
    for (uint32_t y = 2; y < 14; y++)
        for (uint32_t x = 2; x < 14; x++) {
            const unsigned char *p = at(&dst, x, y);
            if (p[0] != 128 || p[1] != 128 || p[2] != 255)
                fail_msg("(%u, %u): %u %u %u, want the flat normal", x, y, p[0], p[1], p[2]);
        }
    img_pixels_cleanup(&dst);
    img_pixels_cleanup(&src);
}

/* Sheen alpha is sheen roughness, not coverage: uniform RGB stays exactly the same whatever
 * the alpha does, alpha is averaged as a plain value, and RGB does not depend on alpha. */
static void
test_resample_sheen_unpremultiplied(void **state)
{
    struct img_pixels src, dst, src2, dst2;
    uint32_t seed = 1;
    blank(&src, 256, 256, 4);
    blank(&src2, 256, 256, 4);
    for (uint32_t y = 0; y < 256; y++)
        for (uint32_t x = 0; x < 256; x++) {
            unsigned char *p = at(&src, x, y), *q = at(&src2, x, y);
            p[0] = 200;
            p[1] = 120;
            p[2] = 40;
            p[3] = (unsigned char)(next_rand(&seed) & 255);
            q[0] = (unsigned char)(x ^ y); /* varying RGB, two different alphas */
            q[1] = (unsigned char)(x * 3);
            q[2] = (unsigned char)y;
            q[3] = p[3];
        }
    assert_int_equal(img_resample(&src, IMG_MAP_SHEEN, 64, &dst), IMG_OK);
    for (uint32_t y = 0; y < 64; y++)
        for (uint32_t x = 0; x < 64; x++) {
            unsigned char *p = at(&dst, x, y);
            if (p[0] != 200 || p[1] != 120 || p[2] != 40)
                fail_msg("(%u, %u): RGB %u %u %u", x, y, p[0], p[1], p[2]);
        }
    assert_true(fabs(mean_channel(&dst, 3) - mean_channel(&src, 3)) < 1.0);
    img_pixels_cleanup(&dst);

    assert_int_equal(img_resample(&src2, IMG_MAP_SHEEN, 64, &dst), IMG_OK);
    for (uint32_t y = 0; y < 256; y++)
        for (uint32_t x = 0; x < 256; x++)
            at(&src2, x, y)[3] = (unsigned char)(255 - at(&src2, x, y)[3]);
    assert_int_equal(img_resample(&src2, IMG_MAP_SHEEN, 64, &dst2), IMG_OK);
    for (size_t i = 0; i < (size_t)64 * 64; i++)
        assert_memory_equal(dst.data + 4 * i, dst2.data + 4 * i, 3);
    img_pixels_cleanup(&dst);
    img_pixels_cleanup(&dst2);
    img_pixels_cleanup(&src);
    img_pixels_cleanup(&src2);
}

static void
test_pixels_to_grey(void **state)
{
    struct img_pixels px;
    blank(&px, 3, 1, 4);
    const unsigned char in[12] = {200, 100, 0, 9, 7, 7, 7, 255, 255, 255, 254, 1};
    memcpy(px.data, in, sizeof in);
    img_pixels_to_grey(&px);
    assert_int_equal(px.channels, 2);
    const unsigned char want[6] = {100, 9, 7, 255, 255, 1};
    assert_memory_equal(px.data, want, sizeof want);
    img_pixels_drop_alpha(&px);
    assert_int_equal(px.channels, 1);
    const unsigned char want1[3] = {100, 7, 255};
    assert_memory_equal(px.data, want1, sizeof want1);
    img_pixels_cleanup(&px);
}

/* --- the derivative pipeline --- */

static enum img_result
derive_buf(const struct gen_buf *file, enum img_map map, uint32_t edge,
           const struct img_derive_opts *opts, struct gen_buf *out, struct img_derive_out *made)
{
    int in = gen_fd(file), o = gen_fd(NULL);
    enum img_result r = img_derive_fd(in, map, edge, opts, o, made);
    if (out != NULL)
        gen_slurp(o, out);
    close(in);
    close(o);
    return r;
}

static enum img_result
derive_pixels_buf(const struct gen_buf *file, enum img_map map, uint32_t edge,
                  const struct img_derive_opts *opts, struct img_pixels *px,
                  struct img_derive_out *made)
{
    int in = gen_fd(file);
    enum img_result r = img_derive_pixels(in, map, edge, opts, px, made);
    close(in);
    return r;
}

static void
decode_gen(const struct gen_buf *file, struct img_info *info, struct img_pixels *px)
{
    int fd = gen_fd(file);
    enum img_result r = img_decode_fd(fd, NULL, NULL, info, px);
    close(fd);
    if (r != IMG_OK)
        fail_msg("decode of the derivative: %s", img_result_message(r));
}

/* A JPEG source goes through the DCT pre-shrink and matches the full decode closely. */
static void
test_derive_jpeg_preshrink(void **state)
{
    const struct {
        enum img_map map;
        unsigned ch;
        enum gen_pattern pattern;
        uint32_t w, h, edge;
        unsigned want_denom;
    } cases[] = {
        {IMG_MAP_DIFFUSE, 3, GEN_COLOUR, 1024, 1024, 256, 2},
        {IMG_MAP_DIFFUSE, 3, GEN_COLOUR, 1024, 768, 128, 4},
        {IMG_MAP_ROUGHNESS, 1, GEN_GREY, 1024, 1024, 128, 4},
        {IMG_MAP_NORMALS, 3, GEN_NORMAL_FLAT /* make_normals */, 2048, 1024, 256, 4},
        {IMG_MAP_DIFFUSE, 3, GEN_COLOUR, 640, 480, 512, 1},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct gen_buf file;
        struct img_pixels fast, exact;
        struct img_derive_out made_fast, made_exact;
        if (cases[i].map == IMG_MAP_NORMALS) {
            struct img_pixels n;
            make_normals(&n, cases[i].w, cases[i].h, 3, false);
            gen_jpeg(&n, &(struct gen_jpeg){.quality = 95}, &file);
            img_pixels_cleanup(&n);
        } else {
            gen_make(&(struct gen_recipe){JPEG, cases[i].w, cases[i].h, cases[i].ch,
                                          cases[i].pattern, .jpeg = {.quality = 95}},
                     &file, NULL);
        }
        struct img_derive_opts o = {.format = PNG};
        assert_int_equal(
            derive_pixels_buf(&file, cases[i].map, cases[i].edge, &o, &fast, &made_fast), IMG_OK);
        o.exact = true;
        assert_int_equal(
            derive_pixels_buf(&file, cases[i].map, cases[i].edge, &o, &exact, &made_exact), IMG_OK);
        assert_int_equal(made_fast.scale_denom, cases[i].want_denom);
        assert_int_equal(made_exact.scale_denom, 1);
        assert_int_equal(fast.width, exact.width);
        assert_int_equal(fast.height, exact.height);
        assert_int_equal(made_fast.width, fast.width);
        double d = gen_mean_abs_diff(&fast, &exact);
        if (d > 1.0)
            fail_msg("case %zu: pre-shrunk differs from exact by %.2f on average", i, d);
        img_pixels_cleanup(&fast);
        img_pixels_cleanup(&exact);
        gen_buf_free(&file);
    }
}

/* The size the pipeline reports is what was encoded, from sources of every format. */
static void
test_derive_sizes(void **state)
{
    const struct {
        struct gen_recipe recipe;
        enum img_map map;
        uint32_t edge;
        enum img_format out;
        uint32_t want_w, want_h;
        unsigned want_ch; /* of the decoded output */
    } cases[] = {
        {{JPEG, 1024, 512, 3, GEN_COLOUR}, IMG_MAP_DIFFUSE, 256, JPEG, 256, 128, 3},
        {{PNG, 1000, 3, 1, GEN_GREY}, IMG_MAP_ROUGHNESS, 512, PNG, 512, 2, 1},
        {{PNG, 1, 1, 3, GEN_COLOUR}, IMG_MAP_DIFFUSE, 512, JPEG, 1, 1, 3},
        {{WEBP, 300, 600, 4, GEN_COLOUR}, IMG_MAP_SHEEN, 100, WEBP, 50, 100, 4},
        {{PNG, 64, 64, 4, GEN_COLOUR, .png = {.interlace = true}},
         IMG_MAP_DIFFUSE,
         32,
         PNG,
         32,
         32,
         4},
        {{PNG, 64, 64, 4, GEN_COLOUR}, IMG_MAP_DIFFUSE, 32, JPEG, 32, 32, 3}, /* alpha dropped */
        {{PNG, 64, 48, 3, GEN_GREY}, IMG_MAP_METALNESS, 32, PNG, 32, 24, 1},  /* RGB grey -> 1 */
        {{JPEG, 64, 48, 3, GEN_GREY}, IMG_MAP_ALPHA, 32, JPEG, 32, 24, 1},
        {{PNG, 64, 48, 4, GEN_GREY}, IMG_MAP_ROUGHNESS_DELTA, 32, PNG, 32, 24, 2},
        {{PNG, 64, 48, 3, GEN_COLOUR}, IMG_MAP_DIFFUSE_DELTA, 16, PNG, 16, 12, 3},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct gen_buf file, out;
        struct img_derive_out made;
        gen_make(&cases[i].recipe, &file, NULL);
        struct img_derive_opts o = {.format = cases[i].out};
        enum img_result r = derive_buf(&file, cases[i].map, cases[i].edge, &o, &out, &made);
        if (r != IMG_OK)
            fail_msg("case %zu: %s", i, img_result_message(r));
        struct img_info info;
        struct img_pixels px;
        decode_gen(&out, &info, &px);
        if (px.width != cases[i].want_w || px.height != cases[i].want_h ||
            px.channels != cases[i].want_ch || made.width != px.width || made.height != px.height ||
            made.channels != px.channels || made.bytes != out.len || info.format != cases[i].out)
            fail_msg("case %zu: %ux%ux%u (reported %ux%ux%u, %llu bytes of %zu)", i, px.width,
                     px.height, px.channels, made.width, made.height, made.channels,
                     (unsigned long long)made.bytes, out.len);
        assert_int_equal(made.source.width, cases[i].recipe.w);
        img_pixels_cleanup(&px);
        gen_buf_free(&out);
        gen_buf_free(&file);
    }
}

/* Grey in, grey out: a grey JPEG stays single-channel through the derivative. */
static void
test_derive_grey_stays_grey(void **state)
{
    const enum img_map maps[] = {IMG_MAP_ROUGHNESS, IMG_MAP_METALNESS, IMG_MAP_ALPHA,
                                 IMG_MAP_ROUGHNESS_DELTA};
    struct gen_buf file;
    gen_make(&(struct gen_recipe){JPEG, 256, 256, 1, GEN_GREY}, &file, NULL);
    for (size_t i = 0; i < sizeof maps / sizeof maps[0]; i++) {
        struct img_pixels px;
        struct img_derive_out made;
        struct img_derive_opts o = {.format = JPEG};
        assert_int_equal(derive_pixels_buf(&file, maps[i], 64, &o, &px, &made), IMG_OK);
        assert_int_equal(px.channels, 1);
        img_pixels_cleanup(&px);
    }
    gen_buf_free(&file);
}

/* Sheen alpha cannot go into a JPEG; diffuse alpha is simply dropped. */
static void
test_derive_sheen_jpeg(void **state)
{
    struct gen_buf file, out;
    struct img_derive_out made;
    gen_make(&(struct gen_recipe){PNG, 64, 64, 4, GEN_COLOUR}, &file, NULL);
    struct img_derive_opts o = {.format = JPEG};
    assert_int_equal(derive_buf(&file, IMG_MAP_SHEEN, 32, &o, NULL, &made), IMG_UNSUPPORTED);
    o.format = WEBP;
    assert_int_equal(derive_buf(&file, IMG_MAP_SHEEN, 32, &o, &out, &made), IMG_OK);
    assert_int_equal(made.channels, 4);
    gen_buf_free(&out);
    gen_buf_free(&file);
}

/* A damaged file is refused even though its rows are streamed into the resampler. */
static void
test_derive_damaged(void **state)
{
    const struct gen_recipe cases[] = {
        {JPEG, 256, 256, 3, GEN_COLOUR, .cut = -600},
        {JPEG, 256, 256, 3, GEN_COLOUR, .cut = -2},
        {PNG, 256, 256, 3, GEN_COLOUR, .cut = -60},
        {PNG, 256, 256, 3, GEN_COLOUR, .cut = -12},
        {PNG, 256, 256, 3, GEN_COLOUR, .png = {.interlace = true}, .cut = -60},
        {WEBP, 256, 256, 3, GEN_COLOUR, .cut = -100},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct gen_buf file;
        struct img_derive_out made;
        gen_make(&cases[i], &file, NULL);
        struct img_derive_opts o = {.format = JPEG};
        enum img_result r = derive_buf(&file, IMG_MAP_DIFFUSE, 64, &o, NULL, &made);
        if (r != IMG_CORRUPT)
            fail_msg("case %zu: %s, want corrupt", i, img_result_message(r));
        gen_buf_free(&file);
    }
    struct gen_buf text = {(unsigned char *)"not an image at all", 19};
    struct img_derive_out made;
    struct img_derive_opts o = {.format = PNG};
    assert_int_equal(derive_buf(&text, IMG_MAP_DIFFUSE, 64, &o, NULL, &made), IMG_UNSUPPORTED);
}

/* A full disk half-way through a streamed encode is IMG_IO, with everything freed. */
static void
test_derive_write_error(void **state)
{
    const enum img_format outs[] = {JPEG, PNG, WEBP};
    struct gen_buf file;
    gen_make(&(struct gen_recipe){JPEG, 512, 512, 3, GEN_COLOUR}, &file, NULL);
    int in = gen_fd(&file);
    for (size_t i = 0; i < 3; i++) {
        int full = open("/dev/full", O_WRONLY);
        if (full < 0)
            skip();
        struct img_derive_out made;
        struct img_derive_opts o = {.format = outs[i], .png_level = 1};
        assert_int_equal(img_derive_fd(in, IMG_MAP_DIFFUSE, 400, &o, full, &made), IMG_IO);
        o.format = WEBP; /* the grey path, which encodes into memory first */
        assert_int_equal(img_derive_fd(in, IMG_MAP_ROUGHNESS, 400, &o, full, &made), IMG_IO);
        close(full);
    }
    close(in);
    gen_buf_free(&file);
}

/* The marker segments of a JPEG before its first scan. */
struct jpeg_markers {
    bool app[16];
    unsigned ncomp;
    unsigned samp[4]; /* h << 4 | v per component, from the SOF */
};

static void
jpeg_scan(const struct gen_buf *b, struct jpeg_markers *m)
{
    memset(m, 0, sizeof *m);
    size_t off = 2;
    while (off + 4 <= b->len && b->data[off] == 0xff) {
        unsigned marker = b->data[off + 1];
        size_t len = (size_t)b->data[off + 2] << 8 | b->data[off + 3];
        if (marker >= 0xe0 && marker <= 0xef)
            m->app[marker - 0xe0] = true;
        if (marker == 0xc0 || marker == 0xc1 || marker == 0xc2) {
            m->ncomp = b->data[off + 9];
            for (unsigned c = 0; c < m->ncomp && c < 4; c++)
                m->samp[c] = b->data[off + 11 + 3 * c];
        }
        if (marker == 0xda)
            break;
        off += 2 + len;
    }
}

static bool
png_has_chunk(const struct gen_buf *b, const char *type)
{
    size_t off = 8;
    while (off + 8 <= b->len) {
        size_t len = (size_t)b->data[off] << 24 | (size_t)b->data[off + 1] << 16 |
                     (size_t)b->data[off + 2] << 8 | b->data[off + 3];
        if (memcmp(b->data + off + 4, type, 4) == 0)
            return true;
        off += 12 + len;
    }
    return false;
}

static bool
webp_has_chunk(const struct gen_buf *b, const char *type)
{
    size_t off = 12;
    while (off + 8 <= b->len) {
        size_t len = (size_t)b->data[off + 4] | (size_t)b->data[off + 5] << 8 |
                     (size_t)b->data[off + 6] << 16 | (size_t)b->data[off + 7] << 24;
        if (memcmp(b->data + off, type, 4) == 0)
            return true;
        off += 8 + len + (len & 1);
    }
    return false;
}

/* No colour metadata and no EXIF in any output, also from sources that carry a profile. */
static void
test_derive_no_metadata(void **state)
{
    const enum img_format ins[] = {JPEG, PNG, WEBP}, outs[] = {JPEG, PNG, WEBP};
    for (size_t i = 0; i < 3; i++)
        for (size_t k = 0; k < 3; k++) {
            struct gen_buf file, out;
            struct img_derive_out made;
            gen_make(
                &(struct gen_recipe){ins[i], 128, 128, 3, GEN_COLOUR, .profile = GEN_PROFILE_SRGB},
                &file, NULL);
            struct img_derive_opts o = {.format = outs[k]};
            assert_int_equal(derive_buf(&file, IMG_MAP_DIFFUSE, 64, &o, &out, &made), IMG_OK);
            int fd = gen_fd(&out);
            struct img_info info;
            assert_int_equal(img_probe_fd(fd, NULL, &info), IMG_OK);
            close(fd);
            if (info.colour != 0)
                fail_msg("%s to %s: colour tags %#x", img_format_name(ins[i]),
                         img_format_name(outs[k]), info.colour);
            if (outs[k] == JPEG) {
                struct jpeg_markers m;
                jpeg_scan(&out, &m);
                for (int a = 1; a < 16; a++) /* APP0 (JFIF) only: no EXIF, ICC, XMP, Adobe */
                    if (m.app[a])
                        fail_msg("JPEG output has an APP%d segment", a);
            } else if (outs[k] == PNG) {
                const char *banned[] = {"iCCP", "sRGB", "gAMA", "cHRM", "eXIf",
                                        "tEXt", "zTXt", "iTXt", "pHYs"};
                for (size_t c = 0; c < sizeof banned / sizeof banned[0]; c++)
                    if (png_has_chunk(&out, banned[c]))
                        fail_msg("PNG output has %s", banned[c]);
            } else {
                assert_false(webp_has_chunk(&out, "ICCP"));
                assert_false(webp_has_chunk(&out, "EXIF"));
                assert_false(webp_has_chunk(&out, "XMP "));
            }
            gen_buf_free(&out);
            gen_buf_free(&file);
        }
}

/* Normal maps in JPEG are 4:4:4; other colour maps 4:2:0 (luma 2x2, chroma 1x1). */
static void
test_derive_jpeg_subsampling(void **state)
{
    const struct {
        enum img_map map;
        unsigned luma;
    } cases[] = {{IMG_MAP_NORMALS, 0x11}, {IMG_MAP_DIFFUSE, 0x22}, {IMG_MAP_DIFFUSE_DELTA, 0x22}};
    struct gen_buf file;
    struct img_pixels normals;
    make_normals(&normals, 256, 256, 3, false);
    gen_png(&normals, &(struct gen_png){0}, &file);
    img_pixels_cleanup(&normals);
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct gen_buf out;
        struct img_derive_out made;
        struct img_derive_opts o = {.format = JPEG};
        assert_int_equal(derive_buf(&file, cases[i].map, 128, &o, &out, &made), IMG_OK);
        struct jpeg_markers m;
        jpeg_scan(&out, &m);
        assert_int_equal(m.ncomp, 3);
        assert_int_equal(m.samp[0], cases[i].luma);
        assert_int_equal(m.samp[1], 0x11);
        assert_int_equal(m.samp[2], 0x11);
        gen_buf_free(&out);
    }
    gen_buf_free(&file);
}

/* WebP of a grey map: lossless when that is smaller (flat synthetic data), lossy otherwise. */
static void
test_derive_webp_grey_choice(void **state)
{
    struct img_pixels flat, noisy;
    uint32_t seed = 3;
    blank(&flat, 512, 512, 1);
    blank(&noisy, 512, 512, 1);
    for (uint32_t y = 0; y < 512; y++)
        for (uint32_t x = 0; x < 512; x++) {
            at(&flat, x, y)[0] = (unsigned char)((x / 128 + y / 128) % 2 ? 200 : 60);
            at(&noisy, x, y)[0] = (unsigned char)(next_rand(&seed) & 255);
        }
    struct {
        struct img_pixels *px;
        bool want_lossless;
    } cases[] = {{&flat, true}, {&noisy, false}};
    for (size_t i = 0; i < 2; i++) {
        struct gen_buf file, out;
        struct img_derive_out made;
        gen_png(cases[i].px, &(struct gen_png){0}, &file);
        struct img_derive_opts o = {.format = WEBP};
        assert_int_equal(derive_buf(&file, IMG_MAP_ROUGHNESS, 256, &o, &out, &made), IMG_OK);
        assert_int_equal(made.lossless, cases[i].want_lossless);
        assert_int_equal(made.bytes, out.len);
        struct img_info info;
        struct img_pixels px, want;
        decode_gen(&out, &info, &px);
        assert_int_equal(info.lossy, !cases[i].want_lossless);
        assert_int_equal(px.width, 256);
        if (cases[i].want_lossless) { /* exactly the resampled pixels, as grey RGB */
            struct img_derive_out m2;
            assert_int_equal(derive_pixels_buf(&file, IMG_MAP_ROUGHNESS, 256, &o, &want, &m2),
                             IMG_OK);
            for (size_t p = 0; p < (size_t)256 * 256; p++)
                assert_int_equal(px.data[p * px.channels], want.data[p]);
            img_pixels_cleanup(&want);
        }
        img_pixels_cleanup(&px);
        gen_buf_free(&out);
        gen_buf_free(&file);
    }
    /* A colour map is never lossless. */
    struct gen_buf file, out;
    struct img_derive_out made;
    gen_make(&(struct gen_recipe){PNG, 256, 256, 3, GEN_FEW_COLOURS}, &file, NULL);
    assert_int_equal(derive_buf(&file, IMG_MAP_DIFFUSE, 128,
                                &(struct img_derive_opts){.format = WEBP}, &out, &made),
                     IMG_OK);
    assert_false(made.lossless);
    gen_buf_free(&out);
    gen_buf_free(&file);
    img_pixels_cleanup(&flat);
    img_pixels_cleanup(&noisy);
}

/* The encoder settings and pipeline id for the cache key. */
static void
test_derive_settings(void **state)
{
    const struct {
        enum img_map map;
        struct img_derive_opts opts;
        const char *want;
    } cases[] = {
        {IMG_MAP_DIFFUSE, {.format = JPEG}, "jpeg q90 420"},
        {IMG_MAP_DIFFUSE, {.format = JPEG, .quality = 90}, "jpeg q90 420"},
        {IMG_MAP_DIFFUSE, {.format = JPEG, .quality = 75}, "jpeg q75 420"},
        {IMG_MAP_NORMALS, {.format = JPEG}, "jpeg q90 444"},
        {IMG_MAP_SHEEN, {.format = PNG}, "png z2"},
        {IMG_MAP_ROUGHNESS, {.format = PNG, .png_level = 6}, "png z6"},
        {IMG_MAP_ROUGHNESS, {.format = WEBP}, "webp q90 m4 ll-auto"},
        {IMG_MAP_DIFFUSE, {.format = WEBP, .webp_method = 2}, "webp q90 m2"},
        {IMG_MAP_DIFFUSE, {.format = JPEG, .exact = true}, "jpeg q90 420 exact"},
    };
    char buf[64];
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        int n = img_derive_settings(cases[i].map, &cases[i].opts, buf, sizeof buf);
        assert_int_equal(n, (int)strlen(cases[i].want));
        assert_string_equal(buf, cases[i].want);
    }
    assert_int_equal(img_derive_settings(IMG_MAP_DIFFUSE,
                                         &(struct img_derive_opts){.format = IMG_FORMAT_UNKNOWN},
                                         buf, sizeof buf),
                     -1);
    assert_int_equal(img_derive_settings(IMG_MAP_DIFFUSE,
                                         &(struct img_derive_opts){.format = JPEG, .quality = 101},
                                         buf, sizeof buf),
                     -1);
    int n = img_derive_pipeline_id(buf, sizeof buf);
    assert_true(n > 0 && (size_t)n < sizeof buf);
    char want[32];
    snprintf(want, sizeof want, "derive/%d ", IMG_DERIVE_PIPELINE_VERSION);
    assert_memory_equal(buf, want, strlen(want));
    assert_non_null(strstr(buf, "jpeg-turbo/"));
    assert_non_null(strstr(buf, "webp/"));

    assert_int_equal(img_derive_edge(IMG_RES_LOW, 0), 512);
    assert_int_equal(img_derive_edge(IMG_RES_STD, 0), 1024);
    assert_int_equal(img_derive_edge(IMG_RES_HIGH, 0), 2048);
    assert_int_equal(img_derive_edge(IMG_RES_STD, 2048), 2048);
    assert_int_equal(img_derive_edge(IMG_RES_HIGH, 2048), 4096);
    assert_int_equal(img_derive_edge(IMG_RES_LOW, 2048), 512);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_resample_size),
        cmocka_unit_test(test_resample_shapes),
        cmocka_unit_test(test_resample_invalid),
        cmocka_unit_test(test_resample_no_upscale),
        cmocka_unit_test(test_resample_checkerboard),
        cmocka_unit_test(test_resample_srgb_roundtrip),
        cmocka_unit_test(test_resample_normals_unit),
        cmocka_unit_test(test_resample_normals_cancel),
        cmocka_unit_test(test_resample_sheen_unpremultiplied),
        cmocka_unit_test(test_pixels_to_grey),
        cmocka_unit_test(test_derive_jpeg_preshrink),
        cmocka_unit_test(test_derive_sizes),
        cmocka_unit_test(test_derive_grey_stays_grey),
        cmocka_unit_test(test_derive_sheen_jpeg),
        cmocka_unit_test(test_derive_damaged),
        cmocka_unit_test(test_derive_write_error),
        cmocka_unit_test(test_derive_no_metadata),
        cmocka_unit_test(test_derive_jpeg_subsampling),
        cmocka_unit_test(test_derive_webp_grey_choice),
        cmocka_unit_test(test_derive_settings),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
