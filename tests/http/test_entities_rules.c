/*
 * The material rules that span entities and images, over REST (issue 9): a metamaterial
 * carrying every material component, validated and merged into ?resolved=true; every map
 * parameter warning on read while its texture lacks the image of that map, and the warning
 * gone once the image is uploaded (also in listings, with the ETag following); Diffuse against
 * the mean of the diffuse image (std, else the largest) within 0.05; AlphaMap refused without
 * Overlay on the material's PUT and PATCH and on the metamaterial's, listing the materials;
 * the should-warnings on Alpha and AlphaMap; negative scales; the name length rule. The images
 * are made at run time by the imaging tests' generator.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "fixtures.h"
#include "gen.h"
#include "harness.h"

static struct th_server server;

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    const char *projects[] = {"Maps", "Mean", "Meta", "Seam", "Scale"};
    for (size_t i = 0; i < sizeof projects / sizeof projects[0]; i++)
        tf_project(&server, projects[i]);
    return 0;
}

#define GREY_D "\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5}"

/* The warnings of an envelope that cite rule at pointer. */
static int
count_warnings(const cJSON *env, const char *rule, const char *pointer)
{
    int n = 0;
    const cJSON *w;
    cJSON_ArrayForEach(w, tf_member(env, "warnings"))
    {
        if (strcmp(tf_str(w, "rule"), rule) == 0 && strcmp(tf_str(w, "pointer"), pointer) == 0)
            n++;
    }
    return n;
}

/* The message of the one warning citing rule at pointer; fails the test when there is none. */
static const char *
warning_message(const cJSON *env, const char *rule, const char *pointer)
{
    const cJSON *w;
    cJSON_ArrayForEach(w, tf_member(env, "warnings"))
    {
        if (strcmp(tf_str(w, "rule"), rule) == 0 && strcmp(tf_str(w, "pointer"), pointer) == 0)
            return tf_str(w, "message");
    }
    char *text = cJSON_PrintUnformatted(env);
    fail_msg("no warning %s at %s in %s", rule, pointer, text);
    return NULL;
}

/* A w x h PNG of one colour (ch 1, 3 or 4 channels), so that its mean is exactly known. */
static void
flat_png(uint32_t w, uint32_t h, unsigned ch, const unsigned char rgba[4], struct gen_buf *out)
{
    struct img_pixels px = {.width = w, .height = h, .channels = ch};
    px.data = malloc((size_t)w * h * ch);
    assert_non_null(px.data);
    for (size_t i = 0; i < (size_t)w * h; i++)
        memcpy(px.data + i * ch, rgba, ch);
    struct gen_png opts = {0};
    gen_png(&px, &opts, out);
    img_pixels_cleanup(&px);
}

/* A file of the right kind for map, as a conforming upload: grey maps grey, sheen RGBA,
 * normals tangent-space blue in JPEG. */
static void
image_for(const char *map, struct gen_buf *out, const char **ext)
{
    struct gen_recipe r = {.format = IMG_FORMAT_PNG, .w = 64, .h = 64, .ch = 3};
    if (strcmp(map, "normals") == 0) {
        r.format = IMG_FORMAT_JPEG;
        r.pattern = GEN_NORMAL_FLAT;
    } else if (strcmp(map, "sheen") == 0) {
        r.ch = 4;
        r.pattern = GEN_COLOUR;
    } else if (strcmp(map, "diffuse") == 0 || strcmp(map, "diffuse_delta") == 0) {
        r.pattern = GEN_COLOUR;
    } else {
        r.pattern = GEN_GREY;
    }
    *ext = r.format == IMG_FORMAT_JPEG ? "jpg" : "png";
    gen_make(&r, out, NULL);
}

static void
upload(const char *project, const char *texture, const char *file, const struct gen_buf *b)
{
    char *path = tf_printf("/v1/projects/%s/textures/%s/images/%s", project, texture, file);
    struct th_response r;
    assert_int_equal(th_request(&server, "PUT", path, NULL, (const char *)b->data, b->len, &r), 0);
    if (r.status != 201 && r.status != 200)
        fail_msg("PUT %s: %ld %s", path, r.status, r.body);
    th_response_free(&r);
    free(path);
}

static const char *const params[] = {"DiffuseMap",      "RoughnessMap",     "MetalnessMap",
                                     "NormalMap",       "SheenMap",         "AlphaMap",
                                     "DiffuseDeltaMap", "RoughnessDeltaMap"};
static const char *const maps[] = {"diffuse", "roughness", "metalness",     "normals",
                                   "sheen",   "alpha",     "diffuse_delta", "roughness_delta"};
#define N_MAPS (sizeof params / sizeof params[0])

/* The listing's envelope of name. */
static const cJSON *
listed(const cJSON *page, const char *name)
{
    const cJSON *e;
    cJSON_ArrayForEach(e, tf_member(page, "items"))
    {
        if (strcmp(tf_str(e, "name"), name) == 0)
            return e;
    }
    fail_msg("%s is not listed", name);
    return NULL;
}

/* R-TEX-5: each map parameter names the map of that kind within its texture. */
static void
test_every_map_warns_until_its_image_arrives(void **state)
{
    /* one texture per map; the material and the metamaterial name them all */
    char mat[1024] = "{" GREY_D ",\"Overlay\":true", meta[1024] = "{\"Overlay\":true";
    for (size_t i = 0; i < N_MAPS; i++) {
        char *url = tf_printf("/v1/projects/Maps/textures/Tex_%s", maps[i]);
        tf_call(&server, "PUT", url, "{}", NULL, 201, NULL);
        free(url);
        char ref[80];
        snprintf(ref, sizeof ref, ",\"%s\":\"tex_%s\"", params[i], maps[i]); /* any spelling */
        strcat(mat, ref);
        strcat(meta, ref);
    }
    strcat(mat, "}");
    strcat(meta, "}");
    tf_call(&server, "PUT", "/v1/projects/Maps/materials/All", mat, NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Maps/metamaterials/AllMeta", meta, NULL, 201, NULL);
    /* a NormalMap that names a texture holding only a diffuse image */
    tf_call(&server, "PUT", "/v1/projects/Maps/materials/Wrong",
            "{" GREY_D ",\"NormalMap\":\"Tex_diffuse\"}", NULL, 201, NULL);

    char etag[64];
    cJSON *env = tf_get_json(&server, "/v1/projects/Maps/materials/All", etag);
    for (size_t i = 0; i < N_MAPS; i++) {
        char pointer[40];
        snprintf(pointer, sizeof pointer, "/%s", params[i]);
        const char *msg = warning_message(env, "R-TEX-5", pointer);
        char *texture = tf_printf("'Tex_%s'", maps[i]); /* the stored spelling */
        char *map = tf_printf("%s image", maps[i]);
        if (strstr(msg, texture) == NULL || strstr(msg, map) == NULL)
            fail_msg("%s: the warning names neither %s nor the %s map: %s", params[i], texture,
                     maps[i], msg);
        free(texture);
        free(map);
    }
    cJSON_Delete(env);

    for (size_t i = 0; i < N_MAPS; i++) {
        struct gen_buf b;
        const char *ext;
        image_for(maps[i], &b, &ext);
        char *texture = tf_printf("Tex_%s", maps[i]);
        char *file = tf_printf("%s_std.%s", maps[i], ext);
        upload("Maps", texture, file, &b);
        gen_buf_free(&b);
        free(file);
        free(texture);

        /* the old ETag no longer matches: the warnings changed */
        char *inm = tf_printf("If-None-Match: %s", etag);
        struct th_response r;
        tf_call(&server, "GET", "/v1/projects/Maps/materials/All", NULL, inm, 200, &r);
        free(inm);
        tf_etag(&r, etag, sizeof etag);
        env = th_json(&r);
        th_response_free(&r);
        cJSON *meta_env = tf_get_json(&server, "/v1/projects/Maps/metamaterials/AllMeta", NULL);
        cJSON *page = tf_get_json(&server, "/v1/projects/Maps/materials", NULL);
        for (size_t k = 0; k < N_MAPS; k++) {
            char pointer[40];
            snprintf(pointer, sizeof pointer, "/%s", params[k]);
            int want = k <= i ? 0 : 1;
            if (count_warnings(env, "R-TEX-5", pointer) != want ||
                count_warnings(meta_env, "R-TEX-5", pointer) != want ||
                count_warnings(listed(page, "All"), "R-TEX-5", pointer) != want)
                fail_msg("after the %s upload: %s should %swarn", maps[i], params[k],
                         want ? "" : "not ");
        }
        cJSON_Delete(page);
        cJSON_Delete(meta_env);
        cJSON_Delete(env);
    }
    /* the ETag of the last read still holds while nothing changes */
    char *inm = tf_printf("If-None-Match: %s", etag);
    tf_call(&server, "GET", "/v1/projects/Maps/materials/all", NULL, inm, 304, NULL);
    free(inm);
    /* and If-Match takes it: the document is still that revision */
    char *im = tf_printf("If-Match: %s", etag);
    tf_call(&server, "PATCH", "/v1/projects/Maps/materials/All", "{\"Alpha\":1}", im, 200, NULL);
    free(im);

    /* a diffuse image is no normal map */
    env = tf_get_json(&server, "/v1/projects/Maps/materials/Wrong", NULL);
    assert_int_equal(count_warnings(env, "R-TEX-5", "/NormalMap"), 1);
    assert_non_null(strstr(warning_message(env, "R-TEX-5", "/NormalMap"), "normals"));
    cJSON_Delete(env);
}

/* R-PAR-1 should: Diffuse equals the mean of the diffuse texture, 0.05 per channel; the mean
 * is the std image's, else the largest image's. */
static void
test_diffuse_against_the_mean(void **state)
{
    static const unsigned char a[4] = {128, 64, 32, 255};   /* 0.502, 0.251, 0.125 */
    static const unsigned char b[4] = {230, 230, 230, 255}; /* 0.902 */
    tf_call(&server, "PUT", "/v1/projects/Mean/textures/Flat", "{}", NULL, 201, NULL);
    static const struct {
        const char *name, *diffuse;
        bool near_a;
    } mats[] = {
        {"Same", "{\"Red\":0.502,\"Green\":0.251,\"Blue\":0.125}", true},
        {"Within", "{\"Red\":0.547,\"Green\":0.206,\"Blue\":0.170}", true},
        {"Beyond", "{\"Red\":0.502,\"Green\":0.251,\"Blue\":0.185}", false},
        {"Far", "{\"Red\":0.1,\"Green\":0.9,\"Blue\":0.5}", false},
    };
    for (size_t i = 0; i < sizeof mats / sizeof mats[0]; i++) {
        char *url = tf_printf("/v1/projects/Mean/materials/%s", mats[i].name);
        char *doc = tf_printf("{\"Diffuse\":%s,\"DiffuseMap\":\"Flat\"}", mats[i].diffuse);
        tf_call(&server, "PUT", url, doc, NULL, 201, NULL);
        free(doc);
        free(url);
    }
    struct gen_buf img;
    /* stage 0: low only (colour a): the largest; 1: high (colour b) is larger; 2: std (a) wins */
    for (int stage = 0; stage < 3; stage++) {
        if (stage == 0) {
            flat_png(64, 64, 3, a, &img);
            upload("Mean", "Flat", "diffuse_low.png", &img);
        } else if (stage == 1) {
            flat_png(128, 128, 3, b, &img);
            upload("Mean", "Flat", "diffuse_high.png", &img);
        } else {
            flat_png(96, 96, 3, a, &img);
            upload("Mean", "Flat", "diffuse_std.png", &img);
        }
        gen_buf_free(&img);
        for (size_t i = 0; i < sizeof mats / sizeof mats[0]; i++) {
            char *url = tf_printf("/v1/projects/Mean/materials/%s", mats[i].name);
            cJSON *env = tf_get_json(&server, url, NULL);
            int want = stage == 1 || !mats[i].near_a ? 1 : 0;
            if (count_warnings(env, "R-PAR-1", "/Diffuse") != want) {
                char *text = cJSON_PrintUnformatted(env);
                fail_msg("stage %d, %s: want %d Diffuse warning(s): %s", stage, mats[i].name, want,
                         text);
            }
            if (want && stage == 2)
                assert_non_null(strstr(warning_message(env, "R-PAR-1", "/Diffuse"), "Flat"));
            assert_int_equal(count_warnings(env, "R-TEX-5", "/DiffuseMap"), 0);
            cJSON_Delete(env);
            free(url);
        }
    }
    /* a grey image's mean is its grey level in every channel */
    static const unsigned char g[4] = {128, 0, 0, 0};
    tf_call(&server, "PUT", "/v1/projects/Mean/textures/GreyTex", "{}", NULL, 201, NULL);
    flat_png(64, 64, 1, g, &img);
    upload("Mean", "GreyTex", "diffuse_std.png", &img);
    gen_buf_free(&img);
    tf_call(&server, "PUT", "/v1/projects/Mean/materials/OnGrey",
            "{" GREY_D ",\"DiffuseMap\":\"GreyTex\"}", NULL, 201, NULL);
    cJSON *env = tf_get_json(&server, "/v1/projects/Mean/materials/OnGrey", NULL);
    assert_int_equal(count_warnings(env, "R-PAR-1", "/Diffuse"), 0);
    cJSON_Delete(env);
    tf_call(&server, "PATCH", "/v1/projects/Mean/materials/OnGrey",
            "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.6}}", NULL, 200, NULL);
    env = tf_get_json(&server, "/v1/projects/Mean/materials/OnGrey", NULL);
    assert_int_equal(count_warnings(env, "R-PAR-1", "/Diffuse"), 1);
    cJSON_Delete(env);
}

/* R-META: a metamaterial carries every material component, checked alike and merged into
 * each material that names it, the material's own values winning (R-META-1). */
static void
test_metamaterial_carries_every_component(void **state)
{
    tf_put_index(&server, "Meta",
                 "{\"Version\":\"1.2\",\"Textures\":[{\"Name\":\"D\"},{\"Name\":\"R\"},{\"Name\":"
                 "\"Mt\"},{\"Name\":\"N\"},{\"Name\":\"S\"},{\"Name\":\"A\"},{\"Name\":\"DD\"},"
                 "{\"Name\":\"RD\"},{\"Name\":\"Own\"}],\"Mappings\":[{\"Name\":\"Mp\","
                 "\"ScaleS\":-1}]}",
                 200);
    const char *meta =
        "{\"Ambient\":0.3,\"Diffuse\":{\"Red\":0.3,\"Green\":0.3,\"Blue\":0.3},\"Specular\":"
        "{\"Red\":1,\"Green\":1,\"Blue\":1},\"Shininess\":40,\"Emission\":{\"Red\":0,\"Green\":0,"
        "\"Blue\":0},\"Alpha\":1,\"DiffuseMap\":\"D\",\"RoughnessMap\":\"R\",\"MetalnessMap\":"
        "\"Mt\",\"NormalMap\":\"N\",\"SheenMap\":\"S\",\"AlphaMap\":\"A\",\"DiffuseDeltaMap\":"
        "\"DD\",\"RoughnessDeltaMap\":\"RD\",\"Mapping\":\"Mp\",\"Size\":{\"Width\":0.4,"
        "\"Height\":0.5},\"Overlay\":true,\"DoNotRescale\":true,\"Taxonomy\":{\"mat\":\"velv\"}}";
    struct th_response r;
    tf_call(&server, "PUT", "/v1/projects/Meta/metamaterials/Every", meta, NULL, 201, &r);
    cJSON *env = th_json(&r);
    /* the should-rule on its own AlphaMap */
    assert_int_equal(count_warnings(env, "R-PAR-1", "/AlphaMap"), 1);
    cJSON_Delete(env);
    th_response_free(&r);
    tf_call(&server, "PUT", "/v1/projects/Meta/materials/Chair",
            "{\"Metamaterial\":\"every\",\"Diffuse\":{\"Red\":0.6,\"Green\":0.6,\"Blue\":0.6},"
            "\"NormalMap\":\"Own\",\"Shininess\":2}",
            NULL, 201, NULL);
    env = tf_get_json(&server, "/v1/projects/Meta/materials/Chair?resolved=true", NULL);
    cJSON *want = cJSON_Parse(meta);
    cJSON_ReplaceItemInObject(want, "Diffuse",
                              cJSON_Parse("{\"Red\":0.6,\"Green\":0.6,\"Blue\":0.6}"));
    cJSON_ReplaceItemInObject(want, "NormalMap", cJSON_CreateString("Own"));
    cJSON_ReplaceItemInObject(want, "Shininess", cJSON_CreateNumber(2));
    cJSON_AddStringToObject(want, "Metamaterial", "every");
    cJSON_AddStringToObject(want, "Name", "Chair");
    tf_assert_json_equal(tf_member(env, "resolved"), want, "the resolved chair");
    cJSON_Delete(want);
    cJSON_Delete(env);

    /* the same checks as on a material, each at its pointer */
    static const struct {
        const char *doc, *rule, *pointer;
    } bad[] = {
        {"{\"Shininess\":0.5}", "R-PAR-1", "/Shininess"},
        {"{\"Diffuse\":{\"Red\":1.5,\"Green\":0,\"Blue\":0}}", "R-PAR-1", "/Diffuse/Red"},
        {"{\"Alpha\":-0.5}", "R-PAR-1", "/Alpha"},
        {"{\"Ambient\":\"0.3\"}", "R-IDX-1", "/Ambient"},
        {"{\"Mapping\":{\"ScaleT\":0}}", "R-MAP-1", "/Mapping/ScaleT"},
        {"{\"Size\":{\"Width\":0.4}}", "R-IDX-1", "/Size/Height"},
        {"{\"MetalnessMap\":\"Nowhere\"}", "R-ENT-2", "/MetalnessMap"},
        {"{\"Mapping\":\"D\"}", "R-ENT-2", "/Mapping"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        tf_call(&server, "PUT", "/v1/projects/Meta/metamaterials/Bad", bad[i].doc, NULL, 422, &r);
        th_assert_problem(&r, 422, bad[i].rule, "pointer", bad[i].pointer);
        th_response_free(&r);
    }
    /* should-rules warn on a metamaterial's own values too */
    tf_call(&server, "PUT", "/v1/projects/Meta/metamaterials/Glow",
            "{\"Emission\":{\"Red\":1,\"Green\":0,\"Blue\":0},\"Alpha\":0.5}", NULL, 201, &r);
    env = th_json(&r);
    assert_int_equal(count_warnings(env, "R-PAR-1", "/Emission"), 1);
    assert_int_equal(count_warnings(env, "R-PAR-1", "/Alpha"), 1);
    assert_int_equal(count_warnings(env, "R-PAR-1", "/Diffuse"), 0);
    cJSON_Delete(env);
    th_response_free(&r);
}

/* The materials a 422 for a metamaterial names, in errors[].name, in name order. */
static void
assert_listed(const struct th_response *r, const char *const *names, size_t n)
{
    th_assert_problem(r, 422, "R-PAR-1", NULL, NULL);
    cJSON *doc = th_json(r);
    const cJSON *errors = tf_member(doc, "errors");
    if ((size_t)cJSON_GetArraySize(errors) != n)
        fail_msg("want %zu materials listed: %s", n, r->body);
    for (size_t i = 0; i < n; i++)
        assert_string_equal(tf_str(cJSON_GetArrayItem(errors, (int)i), "name"), names[i]);
    cJSON_Delete(doc);
}

/* R-PAR-1 must: an effective AlphaMap needs an effective Overlay of true. */
static void
test_alpha_map_needs_overlay(void **state)
{
    tf_put_index(&server, "Seam",
                 "{\"Version\":\"1.2\",\"Textures\":[{\"Name\":\"Stitch\"}],\"Metamaterials\":["
                 "{\"Name\":\"Raised\",\"Overlay\":true},{\"Name\":\"Flat\"}]}",
                 200);
    struct th_response r;
    /* the material alone */
    tf_call(&server, "PUT", "/v1/projects/Seam/materials/S0",
            "{" GREY_D ",\"AlphaMap\":\"Stitch\"}", NULL, 422, &r);
    th_assert_problem(&r, 422, "R-PAR-1", "pointer", "/Overlay");
    th_response_free(&r);
    tf_call(&server, "PUT", "/v1/projects/Seam/materials/S0",
            "{" GREY_D ",\"AlphaMap\":\"Stitch\",\"Overlay\":false}", NULL, 422, &r);
    th_assert_problem(&r, 422, "R-PAR-1", "pointer", "/Overlay");
    th_response_free(&r);
    tf_call(&server, "GET", "/v1/projects/Seam/materials/S0", NULL, NULL, 404, NULL);
    tf_call(&server, "PUT", "/v1/projects/Seam/materials/S0",
            "{" GREY_D ",\"AlphaMap\":\"Stitch\",\"Overlay\":true,\"Alpha\":0.8}", NULL, 201, &r);
    cJSON *env = th_json(&r);
    /* "only in exceptional cases", for both */
    assert_int_equal(count_warnings(env, "R-PAR-1", "/AlphaMap"), 1);
    assert_int_equal(count_warnings(env, "R-PAR-1", "/Alpha"), 1);
    cJSON_Delete(env);
    th_response_free(&r);
    /* PATCH cannot take Overlay away, by false or by removing it */
    tf_call(&server, "PATCH", "/v1/projects/Seam/materials/S0", "{\"Overlay\":false}", NULL, 422,
            &r);
    th_assert_problem(&r, 422, "R-PAR-1", "pointer", "/Overlay");
    th_response_free(&r);
    tf_call(&server, "PATCH", "/v1/projects/Seam/materials/S0", "{\"Overlay\":null}", NULL, 422,
            NULL);
    env = tf_get_json(&server, "/v1/projects/Seam/materials/S0", NULL);
    assert_true(cJSON_IsTrue(tf_member(tf_member(env, "document"), "Overlay")));
    cJSON_Delete(env);

    /* Overlay from the metamaterial */
    tf_call(&server, "PUT", "/v1/projects/Seam/materials/S1",
            "{" GREY_D ",\"AlphaMap\":\"Stitch\",\"Metamaterial\":\"Raised\"}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Seam/materials/S2",
            "{" GREY_D ",\"AlphaMap\":\"Stitch\",\"Metamaterial\":\"raised\"}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Seam/materials/S3",
            "{" GREY_D ",\"AlphaMap\":\"Stitch\",\"Metamaterial\":\"Raised\",\"Overlay\":true}",
            NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Seam/materials/S4",
            "{" GREY_D ",\"AlphaMap\":\"Stitch\",\"Metamaterial\":\"Flat\"}", NULL, 422, &r);
    th_assert_problem(&r, 422, "R-PAR-1", "pointer", "/Overlay");
    th_response_free(&r);
    /* a PATCH that moves a material to a metamaterial without Overlay */
    tf_call(&server, "PATCH", "/v1/projects/Seam/materials/S1", "{\"Metamaterial\":\"Flat\"}", NULL,
            422, NULL);

    /* the metamaterial cannot leave S1 and S2 (not S3, which has its own) without it */
    static const char *const s12[] = {"S1", "S2"};
    tf_call(&server, "PUT", "/v1/projects/Seam/metamaterials/Raised", "{}", NULL, 422, &r);
    assert_listed(&r, s12, 2);
    th_response_free(&r);
    tf_call(&server, "PATCH", "/v1/projects/Seam/metamaterials/raised", "{\"Overlay\":false}", NULL,
            422, &r);
    assert_listed(&r, s12, 2);
    th_assert_problem(&r, 422, "R-PAR-1", "pointer", "/Overlay");
    th_response_free(&r);
    env = tf_get_json(&server, "/v1/projects/Seam/metamaterials/Raised", NULL);
    assert_true(cJSON_IsTrue(tf_member(tf_member(env, "document"), "Overlay")));
    cJSON_Delete(env);
    tf_call(&server, "PATCH", "/v1/projects/Seam/metamaterials/Raised", "{\"Shininess\":3}", NULL,
            200, NULL);

    /* a metamaterial that brings the AlphaMap to a material without Overlay */
    tf_call(&server, "PUT", "/v1/projects/Seam/materials/Plain",
            "{" GREY_D ",\"Metamaterial\":"
            "\"Flat\"}",
            NULL, 201, NULL);
    tf_call(&server, "PATCH", "/v1/projects/Seam/metamaterials/Flat", "{\"AlphaMap\":\"Stitch\"}",
            NULL, 422, &r);
    static const char *const plain[] = {"Plain"};
    assert_listed(&r, plain, 1);
    th_assert_problem(&r, 422, "R-PAR-1", "pointer", "/AlphaMap");
    th_response_free(&r);
    /* with Overlay in the same metamaterial it is taken */
    tf_call(&server, "PATCH", "/v1/projects/Seam/metamaterials/Flat",
            "{\"AlphaMap\":\"Stitch\",\"Overlay\":true}", NULL, 200, NULL);
    env = tf_get_json(&server, "/v1/projects/Seam/materials/Plain?resolved=true", NULL);
    assert_string_equal(tf_str(tf_member(env, "resolved"), "AlphaMap"), "Stitch");
    cJSON_Delete(env);

    /* and in an index, with the index's own metamaterial */
    tf_put_index(&server, "Seam",
                 "{\"Version\":\"1.2\",\"Textures\":[{\"Name\":\"Stitch\"}],\"Metamaterials\":["
                 "{\"Name\":\"Flat\"}],\"Materials\":[{\"Name\":\"S1\",\"AlphaMap\":\"Stitch\","
                 "\"Metamaterial\":\"Flat\"}]}",
                 422);
}

/* R-MAP-1: a negative scale mirrors; 0 is refused. The 128-character limit on names is the
 * server's own rule, R-API-NAME-LENGTH. */
static void
test_scales_and_name_length(void **state)
{
    struct th_response r;
    tf_call(&server, "PUT", "/v1/projects/Scale/mappings/Mirror", "{\"ScaleS\":-1,\"ScaleT\":-2.5}",
            NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Scale/materials/Mirrored",
            "{" GREY_D ",\"Mapping\":{\"ScaleS\":-0.5}}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Scale/textures/Flipped", "{\"Mapping\":{\"ScaleT\":-1}}",
            NULL, 201, NULL);
    static const struct {
        const char *path, *doc, *pointer;
    } zero[] = {
        {"/v1/projects/Scale/mappings/Zero", "{\"ScaleS\":0}", "/ScaleS"},
        {"/v1/projects/Scale/mappings/Zero", "{\"ScaleT\":-0.0}", "/ScaleT"},
        {"/v1/projects/Scale/materials/Zero", "{" GREY_D ",\"Mapping\":{\"ScaleT\":0}}",
         "/Mapping/ScaleT"},
        {"/v1/projects/Scale/metamaterials/Zero", "{\"Mapping\":{\"ScaleS\":0.0}}",
         "/Mapping/ScaleS"},
        {"/v1/projects/Scale/textures/Zero", "{\"Mapping\":{\"ScaleS\":0}}", "/Mapping/ScaleS"},
    };
    for (size_t i = 0; i < sizeof zero / sizeof zero[0]; i++) {
        tf_call(&server, "PUT", zero[i].path, zero[i].doc, NULL, 422, &r);
        th_assert_problem(&r, 422, "R-MAP-1", "pointer", zero[i].pointer);
        th_response_free(&r);
    }
    tf_call(&server, "PATCH", "/v1/projects/Scale/mappings/Mirror", "{\"ScaleS\":0}", NULL, 422,
            NULL);

    char name[130];
    memset(name, 'n', 129);
    name[129] = '\0';
    char *doc = tf_printf("{\"Name\":\"%s\"}", name);
    tf_call(&server, "PUT", "/v1/projects/Scale/textures/T", doc, NULL, 422, &r);
    th_assert_problem(&r, 422, "R-API-NAME-LENGTH", "pointer", "/Name");
    th_response_free(&r);
    free(doc);
    doc = tf_printf("{" GREY_D ",\"NormalMap\":\"%s\"}", name);
    tf_call(&server, "PUT", "/v1/projects/Scale/materials/Long", doc, NULL, 422, &r);
    th_assert_problem(&r, 422, "R-API-NAME-LENGTH", "pointer", "/NormalMap");
    th_response_free(&r);
    free(doc);
    char *path = tf_printf("/v1/projects/Scale/materials/%s", name);
    tf_call(&server, "GET", path, NULL, NULL, 404, &r);
    th_assert_problem(&r, 404, "R-API-NAME-LENGTH", NULL, NULL);
    th_response_free(&r);
    free(path);
    /* 128 is fine */
    name[128] = '\0';
    path = tf_printf("/v1/projects/Scale/textures/%s", name);
    tf_call(&server, "PUT", path, "{}", NULL, 201, NULL);
    free(path);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_map_warns_until_its_image_arrives),
        cmocka_unit_test(test_diffuse_against_the_mean),
        cmocka_unit_test(test_metamaterial_carries_every_component),
        cmocka_unit_test(test_alpha_map_needs_overlay),
        cmocka_unit_test(test_scales_and_name_length),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
