/* Packed derivatives for glTF (imaging/img_pack.h): the channels of each kind, a missing source
 * white, sources of different sizes brought to the smaller, names, settings and refusals. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "gen.h"
#include "img_pack.h"

/* A descriptor of a w x h PNG of one colour (ch channels). */
static int
flat(uint32_t w, uint32_t h, unsigned ch, unsigned char r, unsigned char g, unsigned char b)
{
    struct img_pixels px = {.width = w, .height = h, .channels = ch};
    px.data = malloc((size_t)w * h * ch);
    assert_non_null(px.data);
    const unsigned char v[4] = {r, g, b, 255};
    for (size_t i = 0; i < (size_t)w * h; i++)
        memcpy(px.data + i * ch, v, ch);
    struct gen_buf buf = {0};
    struct gen_png opts = {0};
    gen_png(&px, &opts, &buf);
    img_pixels_cleanup(&px);
    int fd = gen_fd(&buf);
    gen_buf_free(&buf);
    return fd;
}

/* Packs and decodes the result into *px. */
static void
pack(enum img_pack kind, int a, int b, uint32_t edge, struct img_pixels *px,
     struct img_derive_out *out)
{
    struct img_derive_opts opts = {.format = IMG_FORMAT_PNG};
    int fd = gen_fd(NULL);
    assert_int_equal(img_pack_fd(kind, a, b, edge, &opts, fd, out), IMG_OK);
    assert_true(out->bytes > 0);
    struct img_info info;
    struct img_decode_opts dopts = {.scale_denom = 1};
    assert_int_equal(img_decode_fd(fd, NULL, &dopts, &info, px), IMG_OK);
    assert_int_equal(info.format, IMG_FORMAT_PNG);
    close(fd);
}

static void
test_kinds(void **state)
{
    static const struct {
        enum img_pack kind;
        bool a, b;
        unsigned channels;
        unsigned char want[4];
    } cases[] = {
        /* roughness 64 in G, metalness 192 in B, R white */
        {IMG_PACK_METALLIC_ROUGHNESS, true, true, 3, {255, 64, 192}},
        {IMG_PACK_METALLIC_ROUGHNESS, true, false, 3, {255, 64, 255}},
        {IMG_PACK_METALLIC_ROUGHNESS, false, true, 3, {255, 255, 192}},
        /* diffuse (10, 20, 30) with alpha 192 in A */
        {IMG_PACK_DIFFUSE_ALPHA, true, true, 4, {10, 20, 30, 192}},
        {IMG_PACK_DIFFUSE_ALPHA, true, false, 4, {10, 20, 30, 255}},
        {IMG_PACK_ALPHA, true, true, 4, {255, 255, 255, 192}},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        bool mr = cases[i].kind == IMG_PACK_METALLIC_ROUGHNESS;
        int a = !cases[i].a ? -1 : mr ? flat(8, 8, 1, 64, 64, 64) : flat(8, 8, 3, 10, 20, 30);
        int b = cases[i].b ? flat(8, 8, 1, 192, 192, 192) : -1;
        struct img_pixels px;
        struct img_derive_out out;
        pack(cases[i].kind, a, b, 0, &px, &out);
        assert_int_equal(out.channels, cases[i].channels);
        assert_int_equal(px.channels, cases[i].channels);
        for (size_t p = 0; p < 64; p += 9)
            assert_memory_equal(px.data + p * px.channels, cases[i].want, px.channels);
        img_pixels_cleanup(&px);
        if (a >= 0)
            close(a);
        if (b >= 0)
            close(b);
    }
}

/* Sources of different sizes: each to the target edge, then both to the smaller size. */
static void
test_sizes(void **state)
{
    int a = flat(64, 64, 1, 100, 100, 100), b = flat(32, 16, 1, 50, 50, 50);
    struct img_pixels px;
    struct img_derive_out out;
    pack(IMG_PACK_METALLIC_ROUGHNESS, a, b, 0, &px, &out);
    assert_int_equal(px.width, 32);
    assert_int_equal(px.height, 16);
    assert_int_equal(px.data[1], 100);
    assert_int_equal(px.data[2], 50);
    img_pixels_cleanup(&px);
    pack(IMG_PACK_METALLIC_ROUGHNESS, a, b, 16, &px, &out); /* 16 x 16 and 16 x 8 */
    assert_int_equal(out.width, 16);
    assert_int_equal(out.height, 8);
    img_pixels_cleanup(&px);
    close(a);
    close(b);
}

static void
test_names_and_refusals(void **state)
{
    assert_string_equal(img_pack_name(IMG_PACK_METALLIC_ROUGHNESS), "metallic_roughness");
    assert_int_equal(img_pack_of("diffuse_alpha"), IMG_PACK_DIFFUSE_ALPHA);
    assert_int_equal(img_pack_of("alpha"), IMG_PACK_ALPHA);
    assert_int_equal(img_pack_of("roughness"), IMG_PACK_NONE);
    assert_null(img_pack_name(IMG_PACK_NONE));
    char buf[64];
    struct img_derive_opts png = {.format = IMG_FORMAT_PNG}, jpeg = {.format = IMG_FORMAT_JPEG};
    assert_true(img_pack_settings(IMG_PACK_ALPHA, &png, buf, sizeof buf) > 0);
    assert_string_equal(buf, "pack/1 png z2");
    assert_int_equal(img_pack_settings(IMG_PACK_ALPHA, &jpeg, buf, sizeof buf), -1);
    struct img_derive_out out;
    int out_fd = gen_fd(NULL), a = flat(4, 4, 1, 1, 1, 1);
    assert_int_equal(img_pack_fd(IMG_PACK_METALLIC_ROUGHNESS, -1, -1, 0, &png, out_fd, &out),
                     IMG_INVALID); /* nothing to pack */
    assert_int_equal(img_pack_fd(IMG_PACK_ALPHA, a, -1, 0, &png, out_fd, &out), IMG_INVALID);
    assert_int_equal(img_pack_fd(IMG_PACK_METALLIC_ROUGHNESS, a, -1, 0, &jpeg, out_fd, &out),
                     IMG_INVALID); /* PNG only */
    close(a);
    close(out_fd);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_kinds),
        cmocka_unit_test(test_sizes),
        cmocka_unit_test(test_names_and_refusals),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
