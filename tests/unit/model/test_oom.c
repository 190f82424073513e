/*
 * Out of memory, injected: every allocation of each model operation is made to fail in turn
 * (malloc, calloc and realloc are wrapped at link time, cJSON's through its hooks). Each run
 * must return IDM_NOMEM or the very result of a run without faults, never crash and never
 * leak (run under ASan or valgrind for the last).
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "model_test.h"
#include "idm_index.h"
#include "idm_json.h"
#include "idm_openconfig.h"
#include "idm_patch.h"
#include "idm_gltf.h"
#include "render_fixture.h"

void *__real_malloc(size_t size);
void *__real_calloc(size_t n, size_t size);
void *__real_realloc(void *p, size_t size);
void *__wrap_malloc(size_t size);
void *__wrap_calloc(size_t n, size_t size);
void *__wrap_realloc(void *p, size_t size);

static long countdown = -1; /* allocations left before the one that fails; -1: none fails */
static bool injected;

static bool
fail_now(void)
{
    if (countdown < 0)
        return false;
    if (countdown-- > 0)
        return false;
    injected = true;
    return true;
}

void *
__wrap_malloc(size_t size)
{
    return fail_now() ? NULL : __real_malloc(size);
}

void *
__wrap_calloc(size_t n, size_t size)
{
    return fail_now() ? NULL : __real_calloc(n, size);
}

void *
__wrap_realloc(void *p, size_t size)
{
    return fail_now() ? NULL : __real_realloc(p, size);
}

/* Faults are injected only into the operation under test, not into setting it up. */
static long
pause_faults(void)
{
    long left = countdown;
    countdown = -1;
    return left;
}

/* One operation: runs on fixed input, describes its outcome as text for comparison. */
typedef enum idm_result (*op_fn)(char **outcome);

static char *
describe(enum idm_result res, const struct idm_report *r, const cJSON *doc, const char *extra)
{
    char *json = doc ? cJSON_PrintUnformatted(doc) : NULL;
    size_t len = 64 + (json ? strlen(json) : 0) + strlen(extra);
    for (size_t i = 0; r && i < r->count; i++)
        len += strlen(r->issues[i].pointer) + strlen(r->issues[i].message) + 24;
    char *s = __real_malloc(len);
    assert_non_null(s);
    int n = snprintf(s, len, "%d %s %s|", res, json ? json : "", extra);
    for (size_t i = 0; r && i < r->count; i++)
        n += snprintf(s + n, len - (size_t)n, "%s %s %s;", r->issues[i].rule, r->issues[i].pointer,
                      r->issues[i].message);
    cJSON_free(json);
    return s;
}

static const char *const material =
    "{'Name': 'a b', 'Shininess': 0, 'Foo/~': 1, 'Mapping': {'ScaleS': 0}, "
    "'Emission': {'Red': 1, 'Green': 0, 'Blue': 0}, 'DiffuseMap': 'T', 'NormalMap': 'N'}";
static const char *const index_text =
    "{'Version': '1.1', 'Bar': 1, 'Materials': [{'Name': 'Oak', 'DiffuseMap': 'oak', "
    "'Metamaterial': 'W', 'Alpha': 2, 'AlphaMap': 'oak'}], 'Metamaterials': [{'Name': 'W', "
    "'Taxonomy': "
    "{'mat': 'oak', 'fre': 1}, 'DeltaMapping': 'none'}], 'Textures': [{'Name': 'oak'}]}";

/* Runs check on text parsed without faults and describes the report it fills. */
static enum idm_result
run_report_op(char **outcome, const char *text,
              enum idm_result (*check)(const cJSON *doc, struct idm_report *r))
{
    long left = pause_faults();
    cJSON *doc = parse_q(text);
    struct idm_report r;
    idm_report_init(&r, 0);
    countdown = left;
    enum idm_result res = check(doc, &r);
    pause_faults();
    *outcome = describe(res, &r, NULL, "");
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
    return res;
}

static enum idm_result
check_material(const cJSON *doc, struct idm_report *r)
{
    return idm_entity_validate(IDM_MATERIAL, doc, true, "/Materials/0", r);
}

static enum idm_result
op_validate(char **outcome)
{
    return run_report_op(outcome, material, check_material);
}

static enum idm_result
op_index(char **outcome)
{
    return run_report_op(outcome, index_text, idm_index_validate);
}

static enum idm_result
op_refs(char **outcome)
{
    long left = pause_faults();
    cJSON *doc = parse_q(material);
    countdown = left;
    struct idm_refs refs;
    enum idm_result res = idm_entity_refs(IDM_MATERIAL, doc, "/Materials/0", &refs);
    pause_faults();
    char text[256] = "";
    for (size_t i = 0; i < refs.count; i++)
        snprintf(text + strlen(text), sizeof text - strlen(text), "%s %s %s;", refs.items[i].role,
                 refs.items[i].target, refs.items[i].pointer);
    if (res != IDM_OK)
        assert_int_equal(refs.count, 0);
    *outcome = describe(res, NULL, NULL, text);
    idm_refs_cleanup(&refs);
    cJSON_Delete(doc);
    return res;
}

/* The rules across entities: a material with its metamaterial, the metamaterial with one of
 * its materials, and the read-time image hints. */
static const char *const seam = "{'AlphaMap': 'Stitch', 'Diffuse': {'Red': 0.5, 'Green': 0.5, "
                                "'Blue': 0.5}, 'DiffuseMap': 'D', 'NormalMap': 'N'}";
static const char *const flat = "{'Overlay': false, 'AlphaMap': 'Other'}";

static enum idm_result
check_across(const cJSON *doc, struct idm_report *r)
{
    long left = pause_faults();
    cJSON *meta = parse_q(flat);
    countdown = left;
    enum idm_result res = idm_material_check(doc, meta, "/Materials/0", r);
    if (res != IDM_NOMEM)
        res = idm_metamaterial_check_referrer(meta, doc, "Seam", "/Metamaterials/1", r);
    left = pause_faults();
    cJSON_Delete(meta);
    countdown = left;
    return res;
}

static enum idm_result
op_across(char **outcome)
{
    return run_report_op(outcome, seam, check_across);
}

static enum idm_result
check_hints(const cJSON *doc, struct idm_report *r)
{
    const struct idm_map_fact facts[] = {
        {.param = "NormalMap", .texture = "N"},
        {.param = "DiffuseMap",
         .texture = "D",
         .has_image = true,
         .has_mean = true,
         .mean = {0.1, 0.5, 0.5},
         .file = "diffuse_std.png"},
    };
    return idm_image_hints(doc, facts, 2, "/Materials/0", r);
}

static enum idm_result
op_hints(char **outcome)
{
    return run_report_op(outcome, seam, check_hints);
}

/* Runs make on inputs parsed without faults; only make itself sees them. */
static enum idm_result
run_doc_op(char **outcome, const char *a_text, const char *b_text,
           enum idm_result (*make)(const cJSON *a, const cJSON *b, cJSON **out))
{
    long left = pause_faults();
    cJSON *a = a_text ? parse_q(a_text) : NULL, *b = b_text ? parse_q(b_text) : NULL;
    cJSON *out = NULL;
    countdown = left;
    enum idm_result res = make(a, b, &out);
    pause_faults();
    if (res != IDM_OK)
        assert_null(out);
    *outcome = describe(res, NULL, out, "");
    cJSON_Delete(out);
    cJSON_Delete(a);
    cJSON_Delete(b);
    return res;
}

static enum idm_result
make_patch(const cJSON *a, const cJSON *b, cJSON **out)
{
    return idm_merge_patch(a, b, out);
}

static enum idm_result
op_patch(char **outcome)
{
    return run_doc_op(outcome, "{'a': {'b': 1, 'c': [1, 2]}, 'd': 'x', 'e': null}",
                      "{'a': {'b': null, 'n': {'m': {'k': null, 'j': 1}}}, 'd': [1], 'f': 'y'}",
                      make_patch);
}

static enum idm_result
op_resolve(char **outcome)
{
    return run_doc_op(outcome, "{'Name': 'Oak', 'NormalMap': 'N', 'Metamaterial': 'W'}",
                      "{'Name': 'W', 'RoughnessMap': 'R', 'Overlay': true, 'Taxonomy': "
                      "{'mat': 'oak', 'rou': 0.2}, 'NormalMap': 'X'}",
                      idm_material_resolve);
}

static enum idm_result
make_taxonomy(const cJSON *a, const cJSON *b, cJSON **out)
{
    return idm_taxonomy_resolve(a, out);
}

static enum idm_result
op_taxonomy(char **outcome)
{
    return run_doc_op(outcome, "{'mat': 'alu', 'coa': 'an', 'rou': '0.25'}", NULL, make_taxonomy);
}

static enum idm_result
make_build(const cJSON *a, const cJSON *b, cJSON **out)
{
    const struct idm_index_entry entries[] = {
        {IDM_MATERIAL, "Zeta", a}, {IDM_TEXTURE, "b", b}, {IDM_MATERIAL, "alpha", b}};
    return idm_index_build("Demo", entries, 3, out);
}

static enum idm_result
op_build(char **outcome)
{
    return run_doc_op(outcome, "{'Name': 'x', 'Shininess': 4, 'Mapping': {'ScaleS': 2}}",
                      "{'Extensions': {'v': [1, {'w': 2}]}}", make_build);
}

/* The strict reader then the writer, faults injected into both: a tree, a printed text and,
 * for a faulty text, the fault and its pointer, or IDM_NOMEM. */
static enum idm_result
run_json_op(char **outcome, const char *text)
{
    cJSON *doc = NULL;
    struct idm_json_error err;
    struct idm_json_limits lim = {64, 1000};
    enum idm_json_fault f = idm_json_parse(text, strlen(text), &lim, &doc, &err);
    char *printed = f == IDM_JSON_OK ? idm_json_print(doc, NULL) : NULL;
    bool nomem = f == IDM_JSON_NOMEM || (f == IDM_JSON_OK && printed == NULL) ||
                 (f != IDM_JSON_OK && err.pointer == NULL);
    pause_faults();
    char extra[600];
    snprintf(extra, sizeof extra, "%d %s %s", f, printed ? printed : "",
             f != IDM_JSON_OK && err.pointer ? err.pointer : "");
    *outcome = describe(nomem ? IDM_NOMEM : IDM_OK, NULL, NULL, extra);
    if (f != IDM_JSON_OK)
        idm_json_error_cleanup(&err);
    free(printed);
    cJSON_Delete(doc);
    return nomem ? IDM_NOMEM : IDM_OK;
}

static enum idm_result
op_json(char **outcome)
{
    return run_json_op(outcome, "{\"a\":[1,-0,0.30000000000000004,\"\\u00e4\\uD83D\\uDE00\\n\"],"
                                "\"b\":{\"k1\":1,\"k2\":2,\"k3\":3,\"k4\":4,\"k5\":5,\"k6\":6,"
                                "\"k7\":7,\"k8\":8,\"k9\":9,\"k10\":10,\"k11\":11,\"k12\":12,"
                                "\"k13\":13,\"k14\":14,\"k15\":15,\"k16\":16,\"k17\":17},"
                                "\"c\":[[[[[[[[[[[[[[[[[[[[true]]]]]]]]]]]]]]]]]]],\"d\":null}");
}

static enum idm_result
op_json_fault(char **outcome)
{
    return run_json_op(outcome, "{\"x/y\":{\"z\":[1,{\"a\":1,\"a\":2}]}}");
}

static char *
gltf_uri(void *ctx, const struct idm_gltf_image *image)
{
    char *s = malloc(strlen(image->image) + 5);
    if (s)
        snprintf(s, strlen(image->image) + 5, "%s.png", image->image);
    return s;
}

/* The effective material (idm_render.h) and its glTF asset and .glb (idm_gltf.h). */
static const char *const render_material =
    "{'Name': 'Full', 'DiffuseMap': 'Oak', 'RoughnessMap': 'Oak', 'NormalMap': 'Missing', "
    "'SheenMap': 'Sheen', 'AlphaMap': 'Sheen', 'Overlay': true, 'DiffuseDeltaMap': 'Delta', "
    "'MetalnessMap': 'OakMapped', 'Mapping': 'MatMap', 'Metamaterial': 'W'}";
static const char *const render_meta =
    "{'DeltaMapping': 'DeltaMap', 'Taxonomy': {'mat': 'velv'}, 'Size': {'Width': 1, 'Height': "
    "2}, 'Emission': {'Red': 0.1, 'Green': 0, 'Blue': 0}, 'SheenMapping': 'Nope'}";

static enum idm_result
run_effective(char **outcome, enum idm_profile profile, bool gltf)
{
    long left = pause_faults();
    struct fixture f;
    fixture_init(&f);
    struct idm_render_lookup lookup = fixture_lookup(&f);
    struct idm_render_options opt = {profile, true, {0.5, 0.5}};
    cJSON *m = parse_q(render_material), *meta = parse_q(render_meta), *out = NULL;
    struct idm_report r;
    idm_report_init(&r, 0);
    if (gltf)
        assert_int_equal(idm_material_effective(m, meta, &lookup, &opt, &out, &r), IDM_OK);
    countdown = left;
    enum idm_result res = IDM_OK;
    char extra[64] = "";
    cJSON *shown = out;
    struct idm_gltf_asset asset = {0};
    if (!gltf) {
        res = idm_material_effective(m, meta, &lookup, &opt, &out, &r);
        if (res != IDM_OK)
            assert_null(out);
        shown = out;
    } else {
        struct idm_gltf_options gopt = {gltf_uri, NULL};
        res = idm_gltf_material_asset(out, &gopt, &asset, &r);
        if (res == IDM_OK) {
            const unsigned char png[4] = {1, 2, 3, 4};
            struct idm_glb_image images[8];
            for (size_t i = 0; i < asset.image_count && i < 8; i++)
                images[i] = (struct idm_glb_image){png, 4, "image/png"};
            unsigned char *glb = NULL;
            size_t len = 0;
            res = idm_glb_pack(&asset, images, asset.image_count, &glb, &len);
            snprintf(extra, sizeof extra, "glb %zu", len);
            free(glb);
        } else {
            assert_null(asset.json);
        }
        shown = asset.json;
    }
    pause_faults();
    *outcome = describe(res, &r, res == IDM_OK ? shown : NULL, extra);
    idm_gltf_asset_cleanup(&asset);
    idm_report_cleanup(&r);
    cJSON_Delete(out);
    cJSON_Delete(m);
    cJSON_Delete(meta);
    fixture_cleanup(&f);
    return res;
}

static enum idm_result
op_effective(char **outcome)
{
    return run_effective(outcome, IDM_PROFILE_ALL, false);
}

static enum idm_result
op_effective_phong(char **outcome)
{
    return run_effective(outcome, IDM_PROFILE_PHONG, false);
}

static enum idm_result
op_gltf(char **outcome)
{
    return run_effective(outcome, IDM_PROFILE_ALL, true);
}

/* OpenConfiguration import: names mapped and suffixed, a texture, a metamaterial, the flat form,
 * warnings, images. */
static const char *const openconfig =
    "{'materials': {'A.b': {'ig': {'diffuse': {'color': {'red': 0.5, 'green': 0.5, 'blue': 0.5}, "
    "'map': {'map': 'X/A.tex/standard.jpeg'}}, 'shininess': 0, 'normal': {'map': "
    "'X/A.tex/normals_standard.png'}, 'taxonomy': {'mat': 'oak', 'coa': 'oi'}, 'parameters': "
    "{'Overlay': true}, 'mapping': {'scaleS': 2, 'scaleT': 0}, 'foo': 1}}, 'A_b': {'ig': "
    "{'alpha': {'value': 0.5, 'map': 'Y/A.tex/alpha_low.png'}}}, 'Flat': {'diffuseR': 0.1, "
    "'diffuseG': 0.2, 'diffuseB': 0.3, 'transparency': 0.5, 'ambient': {'color': {'red': 1, "
    "'green': 1, 'blue': 1}}}}}";

static enum idm_result
op_openconfig(char **outcome)
{
    long left = pause_faults();
    cJSON *doc = parse_q(openconfig);
    const char *reserved[] = {"flat"};
    struct idm_oc_options opt = {.project = "P", .reserved = reserved, .reserved_count = 1};
    struct idm_report r;
    idm_report_init(&r, 0);
    countdown = left;
    struct idm_oc_result out;
    enum idm_result res = idm_oc_convert(doc, &opt, &out, &r);
    pause_faults();
    char images[1024] = "";
    for (size_t i = 0; i < out.image_count; i++)
        snprintf(images + strlen(images), sizeof images - strlen(images), "%s %s %s %s;",
                 out.images[i].path, out.images[i].pointer, out.images[i].texture,
                 out.images[i].file);
    if (res != IDM_OK)
        assert_null(out.index);
    *outcome = describe(res, &r, out.index, images);
    idm_oc_result_cleanup(&out);
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
    return res;
}

static void
check_op(op_fn op)
{
    char *reference = NULL;
    countdown = -1;
    enum idm_result want = op(&reference);
    assert_true(want == IDM_OK || want == IDM_INVALID);
    long nomem = 0;
    for (long n = 0; n < 100000; n++) {
        char *outcome = NULL;
        injected = false;
        countdown = n;
        enum idm_result res = op(&outcome);
        countdown = -1;
        nomem += res == IDM_NOMEM;
        if (res != IDM_NOMEM && strcmp(outcome, reference) != 0)
            fail_msg("allocation %ld failed: got\n  %s\nwant\n  %s", n, outcome, reference);
        free(outcome);
        if (!injected)
            break;
    }
    free(reference);
    assert_true(nomem > 0); /* the operation allocates, and says so when it cannot */
}

static void
test_oom_validate(void **state)
{
    check_op(op_validate);
}

static void
test_oom_index(void **state)
{
    check_op(op_index);
}

static void
test_oom_across(void **state)
{
    check_op(op_across);
    check_op(op_hints);
}

static void
test_oom_patch(void **state)
{
    check_op(op_patch);
}

static void
test_oom_resolve(void **state)
{
    check_op(op_resolve);
    check_op(op_taxonomy);
}

static void
test_oom_build(void **state)
{
    check_op(op_build);
}

static void
test_oom_refs(void **state)
{
    check_op(op_refs);
}

static void
test_oom_render(void **state)
{
    check_op(op_effective);
    check_op(op_effective_phong);
    check_op(op_gltf);
}

static void
test_oom_openconfig(void **state)
{
    check_op(op_openconfig);
}

static void
test_oom_json(void **state)
{
    check_op(op_json);
    check_op(op_json_fault);
}

int
main(void)
{
    cJSON_Hooks hooks = {__wrap_malloc, free};
    cJSON_InitHooks(&hooks);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_oom_validate), cmocka_unit_test(test_oom_index),
        cmocka_unit_test(test_oom_across),   cmocka_unit_test(test_oom_patch),
        cmocka_unit_test(test_oom_resolve),  cmocka_unit_test(test_oom_build),
        cmocka_unit_test(test_oom_refs),     cmocka_unit_test(test_oom_render),
        cmocka_unit_test(test_oom_json),     cmocka_unit_test(test_oom_openconfig),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
