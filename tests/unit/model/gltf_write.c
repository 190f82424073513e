/*
 * Writes glTF assets made by idm_gltf_material_asset into the directory given as argv[1], for
 * the Khronos glTF-Validator (tests/tools/validate-gltf.mjs, ctest test gltf_validator): a
 * plain material; a Phong one with a generated mapping; one with every map glTF can carry
 * (diffuse with alpha map, roughness + metalness, normals, sheen) and texture transforms, as
 * .gltf with its PNG images beside it and as one self-contained .glb. The PNGs are made here
 * (2 x 2 RGBA, stored deflate), not by imaging/.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "model_test.h"
#include "render_fixture.h"
#include "idm_gltf.h"
#include "idm_json.h"

static const char *dir;

/* ---- a tiny PNG ------------------------------------------------------------------------ */

static uint32_t
crc32_png(const unsigned char *p, size_t n)
{
    uint32_t c = 0xffffffffu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int k = 0; k < 8; k++)
            c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1)));
    }
    return c ^ 0xffffffffu;
}

static void
be32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

/* A chunk at p: length, type, data, CRC over type and data; returns its size. */
static size_t
chunk(unsigned char *p, const char *type, const unsigned char *data, size_t n)
{
    be32(p, (uint32_t)n);
    memcpy(p + 4, type, 4);
    if (n)
        memcpy(p + 8, data, n);
    be32(p + 8 + n, crc32_png(p + 4, n + 4));
    return 12 + n;
}

/* A 2 x 2 RGBA PNG of one colour into buf (>= 128 bytes); returns its length. */
static size_t
tiny_png(unsigned char *buf, const unsigned char rgba[4])
{
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    unsigned char ihdr[13] = {0, 0, 0, 2, 0, 0, 0, 2, 8, 6, 0, 0, 0}; /* 8-bit RGBA */
    unsigned char raw[2 * (1 + 2 * 4)];                               /* filter byte + row */
    for (int y = 0; y < 2; y++) {
        raw[y * 9] = 0;
        for (int x = 0; x < 2; x++)
            memcpy(raw + y * 9 + 1 + 4 * x, rgba, 4);
    }
    /* zlib: header, one stored block (BFINAL, LEN, NLEN), Adler-32 */
    unsigned char z[2 + 5 + sizeof raw + 4];
    size_t n = sizeof raw;
    z[0] = 0x78, z[1] = 0x01;
    z[2] = 1, z[3] = (unsigned char)n, z[4] = 0, z[5] = (unsigned char)~n, z[6] = 0xff;
    memcpy(z + 7, raw, n);
    uint32_t a = 1, b = 0;
    for (size_t i = 0; i < n; i++)
        a = (a + raw[i]) % 65521, b = (b + a) % 65521;
    be32(z + 7 + n, (b << 16) | a);
    size_t len = 0;
    memcpy(buf, sig, 8);
    len += 8;
    len += chunk(buf + len, "IHDR", ihdr, sizeof ihdr);
    len += chunk(buf + len, "IDAT", z, sizeof z);
    len += chunk(buf + len, "IEND", NULL, 0);
    return len;
}

/* ---- writing --------------------------------------------------------------------------- */

static void
write_file(const char *name, const void *data, size_t len)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(data, 1, len, f), len);
    assert_int_equal(fclose(f), 0);
}

static char *
dup(const char *s)
{
    char *d = malloc(strlen(s) + 1);
    if (d)
        memcpy(d, s, strlen(s) + 1);
    return d;
}

/* File names <stem>-<n>-<image>.png, one per image. */
static char *
file_uri(void *ctx, const struct idm_gltf_image *image)
{
    static int n;
    char name[256];
    snprintf(name, sizeof name, "%s-%d-%s.png", (const char *)ctx, n++, image->image);
    return dup(name);
}

static void
one_pixel_colour(const char *image, unsigned char rgba[4])
{
    /* normals light blue, roughness/metalness packed grey-ish, sheen with roughness in A */
    const unsigned char normal[4] = {128, 128, 255, 255}, mr[4] = {255, 128, 0, 255},
                        sheen[4] = {200, 200, 220, 128}, other[4] = {150, 100, 50, 200};
    memcpy(rgba,
           strcmp(image, "normals") == 0              ? normal
           : strcmp(image, "metallic_roughness") == 0 ? mr
           : strcmp(image, "sheen") == 0              ? sheen
                                                      : other,
           4);
}

static void
write_asset(const char *stem, const char *material_q, const char *meta_q, bool patch, bool glb)
{
    struct fixture f;
    fixture_init(&f);
    struct idm_render_lookup lookup = fixture_lookup(&f);
    struct idm_render_options opt = {IDM_PROFILE_ALL, patch, {0.5, 0.5}};
    cJSON *material = parse_q(material_q), *meta = meta_q ? parse_q(meta_q) : NULL, *eff = NULL;
    struct idm_report report;
    idm_report_init(&report, 0);
    assert_int_equal(idm_material_effective(material, meta, &lookup, &opt, &eff, &report), IDM_OK);
    struct idm_gltf_options gopt = {file_uri, (void *)stem};
    struct idm_gltf_asset asset;
    assert_int_equal(idm_gltf_material_asset(eff, &gopt, &asset, &report), IDM_OK);
    dump_report(&report);

    char name[256];
    if (!glb) {
        size_t len;
        char *text = idm_json_print(asset.json, &len);
        assert_non_null(text);
        snprintf(name, sizeof name, "%s.gltf", stem);
        write_file(name, text, len);
        free(text);
    }
    unsigned char png[16][128];
    struct idm_glb_image images[16];
    assert_true(asset.image_count <= 16);
    cJSON *json_images = cJSON_GetObjectItemCaseSensitive(asset.json, "images");
    for (size_t i = 0; i < asset.image_count; i++) {
        unsigned char rgba[4];
        one_pixel_colour(asset.images[i].image, rgba);
        images[i] = (struct idm_glb_image){png[i], tiny_png(png[i], rgba), "image/png"};
        if (!glb)
            write_file(cJSON_GetArrayItem(json_images, (int)i)->child->valuestring, png[i],
                       images[i].len);
    }
    if (glb) {
        unsigned char *bytes;
        size_t len;
        assert_int_equal(idm_glb_pack(&asset, images, asset.image_count, &bytes, &len), IDM_OK);
        snprintf(name, sizeof name, "%s.glb", stem);
        write_file(name, bytes, len);
        free(bytes);
    }
    idm_gltf_asset_cleanup(&asset);
    idm_report_cleanup(&report);
    cJSON_Delete(eff);
    cJSON_Delete(material);
    cJSON_Delete(meta);
    fixture_cleanup(&f);
}

#define FULL_MATERIAL                                                                              \
    "{'Name': 'Full', 'DiffuseMap': 'Oak', 'RoughnessMap': 'Oak', 'MetalnessMap': 'Oak', "         \
    "'NormalMap': 'Sheen', 'SheenMap': 'Sheen', 'AlphaMap': 'Sheen', 'Overlay': true, "            \
    "'DiffuseDeltaMap': 'Delta', 'Mapping': {'TranslationS': 0.1, 'TranslationT': -0.2, "          \
    "'Rotation': 30, 'ScaleS': 1.5, 'ScaleT': 0.75}, 'Alpha': 0.9, "                               \
    "'Emission': {'Red': 0.1, 'Green': 0, 'Blue': 0}}"
#define FULL_META "{'SheenMapping': 'SheenMap1', 'DeltaMapping': 'DeltaMap'}"

static void
write_all(void **state)
{
    (void)state;
    write_asset("plain", "{'Name': 'Plain', 'Diffuse': {'Red': 0.5, 'Green': 0.25, 'Blue': 1}}",
                NULL, false, false);
    write_asset("phong", "{'DiffuseMap': 'Oak', 'Size': {'Width': 1, 'Height': 0.25}}", NULL, true,
                false);
    write_asset("full", FULL_MATERIAL, FULL_META, false, false);
    write_asset("full", FULL_MATERIAL, FULL_META, false, true);
    write_asset("mirrored", "{'DiffuseMap': 'Oak', 'Mapping': {'ScaleS': -1, 'Rotation': 90}}",
                NULL, false, true);
}

int
main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s DIR\n", argv[0]);
        return 2;
    }
    dir = argv[1];
    const struct CMUnitTest tests[] = {cmocka_unit_test(write_all)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
