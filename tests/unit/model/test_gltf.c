/*
 * idm_gltf: the IDM mapping -> KHR_texture_transform conversion checked on points against a
 * reference implementation of the IDM rule (R-MAP-1..3) and the extension's formula; the
 * extension's own worked example; the material asset (factors, colour space, alpha mode,
 * textures, sheen, warnings); the .glb container byte by byte.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "model_test.h"
#include "render_fixture.h"
#include "idm_gltf.h"
#include "idm_json.h"

/* ---- references ------------------------------------------------------------------------ */

struct idm_mapping_values {
    double ts, tt, rot, ss, st;
};

/*
 * The IDM rule, written out independently of gltf.c: in IDM's frame (S right, T up, origin at
 * the texture's bottom-left) the geometry's coordinate p is 1. translated (the texture moves
 * by +T: look up p - T), 2. scaled (the texture grows by the factor: look up p / S), 3. rotated
 * (the texture turns clockwise by Rotation degrees: look up p turned counter-clockwise, in the
 * T-up frame). uv and the result are glTF's (u, v) = (s, 1 - t).
 */
static void
idm_reference(const struct idm_mapping_values *m, const double uv[2], double out[2])
{
    double s = uv[0], t = 1 - uv[1];
    s -= m->ts;
    t -= m->tt;
    s /= m->ss;
    t /= m->st;
    double a = m->rot * M_PI / 180, c = cos(a), n = sin(a);
    double s2 = c * s - n * t, t2 = n * s + c * t; /* counter-clockwise, T up */
    out[0] = s2;
    out[1] = 1 - t2;
}

/* KHR_texture_transform: uv' = T(offset) * R(rotation) * S(scale) * uv, with R acting on
 * column vectors (u, v) as [[cos, sin], [-sin, cos]]. */
static void
gltf_formula(const struct idm_gltf_transform *t, const double uv[2], double out[2])
{
    double u = t->scale[0] * uv[0], v = t->scale[1] * uv[1];
    double c = cos(t->rotation), s = sin(t->rotation);
    out[0] = c * u + s * v + t->offset[0];
    out[1] = -s * u + c * v + t->offset[1];
}

static cJSON *
mapping_json(const struct idm_mapping_values *m)
{
    cJSON *o = cJSON_CreateObject();
    cJSON_AddNumberToObject(o, "TranslationS", m->ts);
    cJSON_AddNumberToObject(o, "TranslationT", m->tt);
    cJSON_AddNumberToObject(o, "Rotation", m->rot);
    cJSON_AddNumberToObject(o, "ScaleS", m->ss);
    cJSON_AddNumberToObject(o, "ScaleT", m->st);
    return o;
}

/* ---- the conversion on points ---------------------------------------------------------- */

static const struct idm_mapping_values transform_cases[] = {
    {0, 0, 0, 1, 1},            /* identity */
    {0.25, 0, 0, 1, 1},         /* pure translation along S */
    {0, 0.3, 0, 1, 1},          /* along T, which is up: the frame flip matters */
    {-0.4, 1.7, 0, 1, 1},       /* both, beyond one patch */
    {0, 0, 0, 2, 2},            /* uniform scale: the material twice the patch */
    {0, 0, 0, 2, 0.5},          /* non-uniform */
    {0, 0, 90, 1, 1},           /* quarter turn clockwise */
    {0, 0, 30, 1, 1},           /* 30 degrees */
    {0, 0, -45, 1, 1},          /* counter-clockwise */
    {0, 0, 370, 1, 1},          /* past a full turn */
    {0.1, -0.2, 30, 1.5, 0.75}, /* everything, non-uniform scale with rotation */
    {0, 0, 0, -1, 1},           /* mirrored in S */
    {0.3, 0.2, 60, -2, 0.5},    /* mirrored, scaled, turned, moved */
    {0, 0, 135, 0.25, -3},      /* mirrored in T */
};

static const double sample_points[][2] = {
    {0, 0}, {1, 0}, {0, 1}, {1, 1}, {0.5, 0.5}, {0.25, 0.8}, {-1.3, 2.6}, {3.7, -0.45},
};

static void
transform_on_points(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof transform_cases / sizeof transform_cases[0]; i++) {
        cJSON *m = mapping_json(&transform_cases[i]);
        struct idm_gltf_transform t;
        idm_gltf_transform(m, &t);
        for (size_t p = 0; p < sizeof sample_points / sizeof sample_points[0]; p++) {
            double want[2], got[2];
            idm_reference(&transform_cases[i], sample_points[p], want);
            gltf_formula(&t, sample_points[p], got);
            if (fabs(want[0] - got[0]) > 1e-9 || fabs(want[1] - got[1]) > 1e-9)
                fail_msg("case %zu point (%g, %g): IDM (%.12g, %.12g), glTF (%.12g, %.12g)", i,
                         sample_points[p][0], sample_points[p][1], want[0], want[1], got[0],
                         got[1]);
        }
        cJSON_Delete(m);
    }
}

/* Hand-computed parameters, from offset = R(a) (-dS / kS, (dT - 1) / kT) + (0, 1). */
static void
transform_by_hand(void **state)
{
    (void)state;
    struct {
        const char *mapping_q;
        double offset[2], rotation, scale[2];
    } cases[] = {
        {"{}", {0, 0}, 0, {1, 1}},
        /* R(0) (-0.25, -1) + (0, 1) = (-0.25, 0): uv - 0.25 moves the texture +0.25 */
        {"{'TranslationS': 0.25}", {-0.25, 0}, 0, {1, 1}},
        /* (0, 0.25 - 1) + (0, 1) = (0, 0.25): v + 0.25, the texture moves up */
        {"{'TranslationT': 0.25}", {0, 0.25}, 0, {1, 1}},
        /* scale 1/2; (0, -1/2) + (0, 1) = (0, 0.5): scaled about (0, 1), IDM's origin */
        {"{'ScaleS': 2, 'ScaleT': 2}", {0, 0.5}, 0, {0.5, 0.5}},
        /* R(pi/2) (0, -1) = (cos*0 + sin*(-1), -sin*0 + cos*(-1)) = (-1, 0); + (0, 1) */
        {"{'Rotation': 90}", {-1, 1}, M_PI / 2, {1, 1}},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cJSON *m = parse_q(cases[i].mapping_q);
        struct idm_gltf_transform t;
        idm_gltf_transform(m, &t);
        print_message("case %zu: offset (%g, %g) rotation %g scale (%g, %g)\n", i, t.offset[0],
                      t.offset[1], t.rotation, t.scale[0], t.scale[1]);
        assert_true(fabs(t.offset[0] - cases[i].offset[0]) < 1e-12);
        assert_true(fabs(t.offset[1] - cases[i].offset[1]) < 1e-12);
        assert_true(fabs(t.rotation - cases[i].rotation) < 1e-12);
        assert_true(fabs(t.scale[0] - cases[i].scale[0]) < 1e-12);
        assert_true(fabs(t.scale[1] - cases[i].scale[1]) < 1e-12);
        assert_int_equal(idm_gltf_transform_is_identity(&t), i == 0);
        cJSON_Delete(m);
    }
}

/* The extension's example "only the lower left quadrant of the source image, rotated clockwise
 * 90 degrees": offset (0, 1), rotation pi/2, scale 0.5. Under gltf_formula the geometry's
 * top-left (0, 0) shows the quadrant's bottom-left (0, 1), its top-right (1, 0) the quadrant's
 * top-left (0, 0.5): a clockwise turn. This pins the sign of R used above. */
static void
extension_example(void **state)
{
    (void)state;
    struct idm_gltf_transform t = {{0, 1}, M_PI / 2, {0.5, 0.5}};
    const double in[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
    const double want[4][2] = {{0, 1}, {0, 0.5}, {0.5, 0.5}, {0.5, 1}};
    for (int i = 0; i < 4; i++) {
        double got[2];
        gltf_formula(&t, in[i], got);
        assert_true(fabs(got[0] - want[i][0]) < 1e-12 && fabs(got[1] - want[i][1]) < 1e-12);
    }
}

/* ---- the asset ------------------------------------------------------------------------- */

static char *
name_uri(void *ctx, const struct idm_gltf_image *image)
{
    (void)ctx;
    char buf[256];
    snprintf(buf, sizeof buf, "%s/%s/%s", image->texture ? image->texture : "-",
             image->texture2 ? image->texture2 : "-", image->image);
    char *s = malloc(strlen(buf) + 1);
    if (s)
        strcpy(s, buf);
    return s;
}

static const cJSON *
at(const cJSON *root, const char *path)
{
    /* a JSON pointer with array indices, enough for the tests */
    char buf[256];
    snprintf(buf, sizeof buf, "%s", path);
    const cJSON *v = root;
    for (char *seg = strtok(buf, "/"); seg && v; seg = strtok(NULL, "/"))
        v = cJSON_IsArray(v) ? cJSON_GetArrayItem(v, atoi(seg))
                             : cJSON_GetObjectItemCaseSensitive(v, seg);
    if (!v)
        fail_msg("no %s", path);
    return v;
}

static void
want_number(const cJSON *root, const char *path, double want)
{
    const cJSON *v = at(root, path);
    if (!cJSON_IsNumber(v) || fabs(v->valuedouble - want) > 1e-9)
        fail_msg("%s: want %.12g, got %.12g", path, want, cJSON_IsNumber(v) ? v->valuedouble : NAN);
}

static void
want_string(const cJSON *root, const char *path, const char *want)
{
    const cJSON *v = at(root, path);
    if (!cJSON_IsString(v) || strcmp(v->valuestring, want) != 0)
        fail_msg("%s: want \"%s\", got \"%s\"", path, want,
                 cJSON_IsString(v) ? v->valuestring : "(not a string)");
}

struct built {
    struct fixture f;
    cJSON *eff;
    struct idm_gltf_asset asset;
    struct idm_report report;
};

static void
build(struct built *b, const char *material_q, const char *meta_q)
{
    fixture_init(&b->f);
    struct idm_render_lookup lookup = fixture_lookup(&b->f);
    cJSON *material = parse_q(material_q), *meta = meta_q ? parse_q(meta_q) : NULL;
    idm_report_init(&b->report, 0);
    assert_int_equal(idm_material_effective(material, meta, &lookup, NULL, &b->eff, &b->report),
                     IDM_OK);
    idm_report_cleanup(&b->report);
    idm_report_init(&b->report, 0);
    struct idm_gltf_options opt = {name_uri, NULL};
    assert_int_equal(idm_gltf_material_asset(b->eff, &opt, &b->asset, &b->report), IDM_OK);
    cJSON_Delete(material);
    cJSON_Delete(meta);
}

static void
unbuild(struct built *b)
{
    idm_gltf_asset_cleanup(&b->asset);
    idm_report_cleanup(&b->report);
    cJSON_Delete(b->eff);
    fixture_cleanup(&b->f);
}

/* sRGB-encoded 0.5 -> ((0.5 + 0.055) / 1.055)^2.4 = 0.214041140482232; 0.25 -> 0.050876088;
 * 1 -> 1; 0.02 <= 0.04045 -> 0.02 / 12.92 = 0.00154798761609907. */
static void
plain_material(void **state)
{
    (void)state;
    struct built b;
    build(&b,
          "{'Name': 'Plain', 'Diffuse': {'Red': 0.5, 'Green': 0.25, 'Blue': 1}, "
          "'Emission': {'Red': 0.02, 'Green': 0, 'Blue': 0}, 'Shininess': 14}",
          NULL);
    const cJSON *j = b.asset.json;
    want_string(j, "asset/version", "2.0");
    want_string(j, "asset/generator", "idmatd");
    want_string(j, "materials/0/name", "Plain");
    want_number(j, "materials/0/pbrMetallicRoughness/baseColorFactor/0", 0.214041140482232);
    want_number(j, "materials/0/pbrMetallicRoughness/baseColorFactor/1", 0.0508760887);
    want_number(j, "materials/0/pbrMetallicRoughness/baseColorFactor/2", 1);
    want_number(j, "materials/0/pbrMetallicRoughness/baseColorFactor/3", 1);
    want_number(j, "materials/0/emissiveFactor/0", 0.00154798761609907);
    /* Shininess 14 stated: (2 / (14 + 2))^(1/4) = 0.125^0.25 = 0.594603557501361 */
    want_number(j, "materials/0/pbrMetallicRoughness/roughnessFactor", 0.594603557501361);
    want_number(j, "materials/0/pbrMetallicRoughness/metallicFactor", 0);
    want_string(j, "materials/0/alphaMode", "OPAQUE");
    assert_null(cJSON_GetObjectItemCaseSensitive(j, "images"));
    assert_null(cJSON_GetObjectItemCaseSensitive(j, "extensionsUsed"));
    assert_int_equal(b.asset.image_count, 0);
    /* the sphere: 17 x 33 vertices, 960 triangles, one primitive with the material */
    want_number(j, "accessors/0/count", 561);
    want_number(j, "accessors/4/count", 2880);
    want_number(j, "meshes/0/primitives/0/material", 0);
    want_number(j, "buffers/0/byteLength", (double)b.asset.bin_len);
    assert_int_equal(b.asset.bin_len, 561 * 12 * 2 + 561 * 16 + 561 * 8 + 2880 * 2);
    assert_int_equal(
        strncmp(at(j, "buffers/0/uri")->valuestring, "data:application/octet-stream;base64,", 37),
        0);
    assert_int_equal(b.report.count, 0);
    unbuild(&b);
}

/* Alpha below 1 without a map blends; the taxonomy's rou wins over Shininess for roughness. */
static void
blend_and_taxonomy(void **state)
{
    (void)state;
    struct built b;
    build(&b, "{'Diffuse': {'Red': 1, 'Green': 1, 'Blue': 1}, 'Alpha': 0.4, 'Shininess': 14}",
          "{'Taxonomy': {'mat': 'glass', 'rou': 0.2}}");
    want_string(b.asset.json, "materials/0/alphaMode", "BLEND");
    want_number(b.asset.json, "materials/0/pbrMetallicRoughness/baseColorFactor/3", 0.4);
    want_number(b.asset.json, "materials/0/pbrMetallicRoughness/roughnessFactor", 0.2);
    unbuild(&b);
}

static void
every_map(void **state)
{
    (void)state;
    struct built b;
    build(&b,
          "{'DiffuseMap': 'Oak', 'RoughnessMap': 'Oak', 'MetalnessMap': 'Oak', 'NormalMap': "
          "'Sheen', 'SheenMap': 'Sheen', 'AlphaMap': 'Sheen', 'Overlay': true, "
          "'DiffuseDeltaMap': 'Delta', 'Mapping': {'ScaleS': 2, 'ScaleT': 2}}",
          "{'SheenMapping': 'SheenMap1'}");
    const cJSON *j = b.asset.json;
    const char *pbr = "materials/0/pbrMetallicRoughness";
    char path[256];
    /* a DiffuseMap replaces Diffuse: white factor */
    snprintf(path, sizeof path, "%s/baseColorFactor/0", pbr);
    want_number(j, path, 1);
    want_string(j, "materials/0/alphaMode", "MASK");
    want_number(j, "materials/0/alphaCutoff", 0.5);
    want_number(j, "materials/0/pbrMetallicRoughness/metallicFactor", 1);
    want_number(j, "materials/0/pbrMetallicRoughness/roughnessFactor", 1);
    /* images in order: base colour, metallic-roughness, normals, sheen */
    assert_int_equal(b.asset.image_count, 4);
    want_string(j, "images/0/uri", "Oak/Sheen/diffuse_alpha");
    want_string(j, "images/1/uri", "Oak/Oak/metallic_roughness");
    want_string(j, "images/2/uri", "Sheen/-/normals");
    want_string(j, "images/3/uri", "Sheen/-/sheen");
    want_number(j, "materials/0/pbrMetallicRoughness/baseColorTexture/index", 0);
    want_number(j, "materials/0/pbrMetallicRoughness/metallicRoughnessTexture/index", 1);
    want_number(j, "materials/0/normalTexture/index", 2);
    want_number(j, "materials/0/extensions/KHR_materials_sheen/sheenColorTexture/index", 3);
    want_number(j, "materials/0/extensions/KHR_materials_sheen/sheenRoughnessTexture/index", 3);
    want_number(j, "textures/3/source", 3);
    want_number(j, "samplers/0/wrapS", 10497);
    /* the material's Mapping ScaleS = ScaleT = 2 on the diffuse map: scale 0.5, offset
     * (0, 0.5); the sheen map's SheenMapping Rotation 45 (R-META-3) */
    want_number(j,
                "materials/0/pbrMetallicRoughness/baseColorTexture/extensions/"
                "KHR_texture_transform/scale/0",
                0.5);
    want_number(j,
                "materials/0/pbrMetallicRoughness/baseColorTexture/extensions/"
                "KHR_texture_transform/offset/1",
                0.5);
    want_number(j,
                "materials/0/extensions/KHR_materials_sheen/sheenColorTexture/extensions/"
                "KHR_texture_transform/rotation",
                M_PI / 4);
    want_string(j, "extensionsUsed/0", "KHR_materials_sheen");
    want_string(j, "extensionsUsed/1", "KHR_texture_transform");
    /* the delta map has no glTF counterpart: a warning */
    assert_non_null(find_issue(&b.report, IDM_WARNING, "R-API-GLTF", "/DiffuseDeltaMap"));
    assert_int_equal(b.report.count, 1);
    unbuild(&b);
}

/* An alpha map with a mapping other than the diffuse map's cannot share its texture. */
static void
alpha_mapping_differs(void **state)
{
    (void)state;
    struct built b;
    build(&b, "{'DiffuseMap': 'OakMapped', 'AlphaMap': 'Sheen', 'Overlay': true}", NULL);
    expect_single(&b.report, "alpha", IDM_WARNING, "R-API-GLTF", "/AlphaMap");
    unbuild(&b);
    /* without a DiffuseMap the alpha map alone makes the base colour texture */
    build(&b,
          "{'Diffuse': {'Red': 0.5, 'Green': 0.5, 'Blue': 0.5}, 'AlphaMap': 'Sheen', "
          "'Overlay': true}",
          NULL);
    want_string(b.asset.json, "images/0/uri", "Sheen/-/alpha");
    want_number(b.asset.json, "materials/0/pbrMetallicRoughness/baseColorFactor/0",
                0.214041140482232);
    unbuild(&b);
}

/* ---- .glb ------------------------------------------------------------------------------ */

static uint32_t
le32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static void
glb_container(void **state)
{
    (void)state;
    struct built b;
    build(&b, "{'DiffuseMap': 'Oak', 'NormalMap': 'Oak'}", NULL);
    const unsigned char img0[5] = {1, 2, 3, 4, 5}, img1[3] = {9, 8, 7};
    struct idm_glb_image images[2] = {{img0, 5, "image/png"}, {img1, 3, "image/jpeg"}};
    unsigned char *glb;
    size_t len;
    assert_int_equal(idm_glb_pack(&b.asset, images, 1, &glb, &len), IDM_BADARG);
    assert_int_equal(idm_glb_pack(&b.asset, images, 2, &glb, &len), IDM_OK);
    /* header: magic, version 2, total length */
    assert_memory_equal(glb, "glTF", 4);
    assert_int_equal(le32(glb + 4), 2);
    assert_int_equal(le32(glb + 8), len);
    uint32_t json_len = le32(glb + 12);
    assert_memory_equal(glb + 16, "JSON", 4);
    assert_int_equal(json_len % 4, 0);
    const unsigned char *bin = glb + 20 + json_len;
    uint32_t bin_len = le32(bin);
    assert_memory_equal(bin + 4, "BIN\0", 4);
    assert_int_equal(bin_len % 4, 0);
    assert_int_equal(20 + json_len + 8 + bin_len, len);
    /* the mesh (561 * (12 + 12 + 16 + 8) + 2880 * 2 = 32688 bytes), then image 0 at 32688,
     * image 1 at pad4(32693) = 32696 */
    assert_int_equal(bin_len, 32688 + 8 + 4);
    assert_memory_equal(bin + 8, b.asset.bin, b.asset.bin_len);
    cJSON *json = NULL;
    assert_int_equal(idm_json_parse((const char *)glb + 20, json_len, NULL, &json, NULL),
                     IDM_JSON_OK);
    assert_null(cJSON_GetObjectItemCaseSensitive(at(json, "buffers/0"), "uri"));
    want_number(json, "buffers/0/byteLength", bin_len);
    want_number(json, "images/0/bufferView", 5);
    want_number(json, "images/1/bufferView", 6);
    want_string(json, "images/1/mimeType", "image/jpeg");
    assert_null(cJSON_GetObjectItemCaseSensitive(at(json, "images/0"), "uri"));
    want_number(json, "bufferViews/5/byteOffset", 32688);
    want_number(json, "bufferViews/6/byteOffset", 32696);
    want_number(json, "bufferViews/6/byteLength", 3);
    assert_memory_equal(bin + 8 + 32688, img0, 5);
    assert_memory_equal(bin + 8 + 32696, img1, 3);
    /* padding: zeros in BIN, spaces after the JSON */
    assert_int_equal(bin[8 + 32693], 0);
    const cJSON *uri = cJSON_GetObjectItemCaseSensitive(at(b.asset.json, "images/0"), "uri");
    assert_non_null(uri); /* the asset itself is not changed */
    cJSON_Delete(json);
    free(glb);
    unbuild(&b);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(transform_on_points),   cmocka_unit_test(transform_by_hand),
        cmocka_unit_test(extension_example),     cmocka_unit_test(plain_material),
        cmocka_unit_test(blend_and_taxonomy),    cmocka_unit_test(every_map),
        cmocka_unit_test(alpha_mapping_differs), cmocka_unit_test(glb_container),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
