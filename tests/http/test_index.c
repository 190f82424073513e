/*
 * The material index over REST: a PUT then GET round trip; the published JSON Schema checked
 * with a real validator (ajv, through tests/tools/validate-schema.mjs) against what the server
 * emits, and against a table of documents on which schema and server must agree; atomicity of
 * a 500-entity replacement with one dangling reference; unchanged entities keeping their
 * revisions across a replacement; preconditions and request faults.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "fixtures.h"
#include "harness.h"

static struct th_server server;

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    const char *projects[] = {"Trip", "Agree", "Atom", "Keep", "Cond"};
    for (size_t i = 0; i < sizeof projects / sizeof projects[0]; i++)
        tf_project(&server, projects[i]);
    return 0;
}

/* Every member the spec knows, arrays out of name order, references in other spellings. */
static const char rich_index[] =
    "{\"Version\":\"1.2\","
    "\"Materials\":["
    "{\"Name\":\"Walnut\",\"Ambient\":0.35,\"Diffuse\":{\"Red\":0.45,\"Green\":0.3,\"Blue\":0.2},"
    "\"Specular\":{\"Red\":0.1,\"Green\":0.1,\"Blue\":0.1},\"Shininess\":12.5,"
    "\"Emission\":{\"Red\":0,\"Green\":0,\"Blue\":0},\"Alpha\":1,\"DiffuseMap\":\"walnut-diffuse\","
    "\"RoughnessMap\":\"Grey\",\"MetalnessMap\":\"GREY\",\"NormalMap\":\"Normals\","
    "\"SheenMap\":\"Sheen\",\"AlphaMap\":\"grey\",\"DiffuseDeltaMap\":\"Delta\","
    "\"RoughnessDeltaMap\":\"delta\",\"Mapping\":\"plank\",\"Size\":{\"Width\":2.5,\"Height\":0.2},"
    "\"Metamaterial\":\"WOODMETA\",\"Extensions\":{\"acme\":{\"sku\":\"W-1\",\"tags\":[1,2]}}},"
    "{\"Name\":\"alu-brushed\",\"Diffuse\":{\"Red\":0.8,\"Green\":0.8,\"Blue\":0.82},"
    "\"Mapping\":{\"TranslationS\":0.25,\"TranslationT\":-0.5,\"Rotation\":-30,\"ScaleS\":0.5,"
    "\"ScaleT\":4}},"
    "{\"Name\":\"Felt\",\"Diffuse\":{\"Red\":0.3,\"Green\":0.3,\"Blue\":0.3},\"Metamaterial\":"
    "\"FeltMeta\"}],"
    "\"Metamaterials\":["
    "{\"Name\":\"WoodMeta\",\"AlphaMap\":\"Grey\",\"DiffuseDeltaMap\":\"Delta\",\"NormalMap\":"
    "\"Normals\",\"RoughnessDeltaMap\":\"Delta\",\"RoughnessMap\":\"Grey\",\"SheenMap\":\"Sheen\","
    "\"DeltaMapping\":\"Plank\",\"SheenMapping\":\"Sheen-Map\",\"DoNotRescale\":false,"
    "\"Overlay\":true,\"Taxonomy\":{\"mat\":\"oak\",\"coa\":\"oi\",\"rou\":\"0.4\",\"bri\":0.6,"
    "\"con\":\"1\"}},"
    "{\"Name\":\"FeltMeta\",\"Taxonomy\":{\"mat\":\"fabri\",\"rou\":0.9,\"fre\":\"1.5\"}}],"
    "\"Mappings\":[{\"Name\":\"Sheen-Map\",\"ScaleS\":3},{\"Name\":\"Plank\",\"ScaleS\":2,"
    "\"ScaleT\":0.5,\"Rotation\":90,\"Extensions\":{\"x\":true}}],"
    "\"Textures\":[{\"Name\":\"Walnut-Diffuse\",\"Mapping\":\"PLANK\",\"PatchSize\":{\"Width\":"
    "0.5,\"Height\":0.5},\"StdEdge\":2048},{\"Name\":\"Grey\"},{\"Name\":\"Normals\",\"Mapping\":"
    "{\"ScaleS\":2}},{\"Name\":\"Sheen\",\"StdEdge\":1024},{\"Name\":\"Delta\"}],"
    "\"Extensions\":{\"publisher\":{\"name\":\"ACME\",\"year\":2026}}}";

static void
test_round_trip(void **state)
{
    struct th_response r;
    tf_call(&server, "PUT", "/v1/projects/trip/index", rich_index, NULL, 200, &r);
    char put_etag[64], etag[64];
    tf_etag(&r, put_etag, sizeof put_etag);
    cJSON *result = th_json(&r);
    assert_string_equal(tf_member(result, "project")->valuestring, "Trip");
    const cJSON *counts = tf_member(result, "counts");
    assert_int_equal(tf_member(counts, "materials")->valueint, 3);
    assert_int_equal(tf_member(counts, "metamaterials")->valueint, 2);
    assert_int_equal(tf_member(counts, "mappings")->valueint, 2);
    assert_int_equal(tf_member(counts, "textures")->valueint, 5);
    assert_true(cJSON_IsArray(tf_member(result, "warnings")));
    cJSON_Delete(result);
    th_response_free(&r);

    /* what comes back is what went in, with Project, each array in name order */
    tf_call(&server, "GET", "/v1/projects/TRIP/index", NULL, NULL, 200, &r);
    assert_string_equal(tf_etag(&r, etag, sizeof etag), put_etag);
    cJSON *got = th_json(&r);
    cJSON *want = cJSON_Parse(rich_index);
    cJSON_AddStringToObject(want, "Project", "Trip");
    tf_index_sort(want);
    tf_assert_json_equal(got, want, "the index read back");

    /* the server's own output passes the published schema */
    char path[300];
    tf_write_temp(r.body, r.body_len, path, sizeof path);
    char *out = NULL;
    int rc = tf_validate_index_file(path, &out);
    unlink(path);
    if (rc != 0)
        fail_msg("GET …/index does not pass material-index.schema.json:\n%s", out);
    free(out);
    th_response_free(&r);

    char *inm = tf_printf("If-None-Match: %s", etag);
    tf_call(&server, "GET", "/v1/projects/Trip/index", NULL, inm, 304, NULL);
    free(inm);

    /* an entity of the index reads the same on its own */
    cJSON *walnut = tf_get_json(&server, "/v1/projects/Trip/materials/walnut", NULL);
    tf_assert_json_equal(tf_member(walnut, "document"),
                         cJSON_GetArrayItem(tf_member(want, "Materials"), 2), "Walnut");
    cJSON_Delete(walnut);

    /* and the GET body PUT back changes nothing in it */
    char *body = cJSON_PrintUnformatted(got);
    tf_put_index(&server, "Trip", body, 200);
    free(body);
    cJSON *again = tf_get_json(&server, "/v1/projects/Trip/index", NULL);
    tf_assert_json_equal(again, want, "the index after a second round");
    cJSON_Delete(again);
    cJSON_Delete(want);
    cJSON_Delete(got);

    /* an index without Extensions removes them */
    tf_put_index(&server, "Trip", "{\"Version\":\"1.2\",\"Project\":\"trip\"}", 200);
    cJSON *empty = tf_get_json(&server, "/v1/projects/Trip/index", NULL);
    want = cJSON_Parse("{\"Version\":\"1.2\",\"Project\":\"Trip\",\"Materials\":[],"
                       "\"Metamaterials\":[],\"Mappings\":[],\"Textures\":[]}");
    tf_assert_json_equal(empty, want, "the emptied index");
    cJSON_Delete(want);
    cJSON_Delete(empty);
}

/* A document, whether the schema takes it, what the server answers and, on 422, one rule it
 * must name and where. */
struct agree_case {
    const char *doc;
    bool schema_valid;
    long status;
    const char *rule, *pointer;
};

#define V "{\"Version\":\"1.2\","
#define MAT(x) V "\"Materials\":[{\"Name\":\"M\"," x "}]}"
#define META(x) V "\"Metamaterials\":[{\"Name\":\"MM\"," x "}]}"
#define TAX(x) META("\"Taxonomy\":{" x "}")
#define N16 "abcdefghijklmnop"
#define N129 N16 N16 N16 N16 N16 N16 N16 N16 "x"

static const struct agree_case agree[] = {
    /* valid */
    {"{\"Version\":\"1.2\"}", true, 200, NULL, NULL},
    {rich_index, true, 200, NULL, NULL},
    {TAX("\"mat\":\"brass\",\"coa\":\"an\",\"col\":\"0.5, 0.5, 0.6\",\"rou\":\"1\",\"bri\":0"),
     true, 200, NULL, NULL},
    {TAX("\"mat\":\"glass\",\"ref\":\"0.01\",\"rou\":\" .5 \""), true, 200, NULL, NULL},
    {TAX("\"mat\":\"paper\",\"coa\":\"sh\""), true, 200, NULL, NULL},
    {TAX("\"mat\":\"concr\""), true, 200, NULL, NULL},
    {MAT("\"Shininess\":1,\"Alpha\":0,\"Mapping\":{}"), true, 200, NULL, NULL},
    /* negative scales mirror (R-MAP-1) */
    {MAT("\"Mapping\":{\"ScaleS\":-1,\"ScaleT\":-0.25}"), true, 200, NULL, NULL},
    {V "\"Mappings\":[{\"Name\":\"Mirror\",\"ScaleS\":-2}]}", true, 200, NULL, NULL},
    /* a metamaterial carries every material component (R-META) */
    {META("\"Ambient\":0.3,\"Diffuse\":{\"Red\":0.3,\"Green\":0.3,\"Blue\":0.3},"
          "\"Specular\":{\"Red\":1,\"Green\":1,\"Blue\":1},\"Shininess\":30,"
          "\"Emission\":{\"Red\":0,\"Green\":0,\"Blue\":0},\"Alpha\":1,"
          "\"Mapping\":{\"ScaleS\":-1},\"Size\":{\"Width\":0.5,\"Height\":0.5},"
          "\"Overlay\":true"),
     true, 200, NULL, NULL},
    {V "\"Metamaterials\":[{\"Name\":\"MM\",\"DiffuseMap\":\"T\",\"MetalnessMap\":\"T\","
       "\"Mapping\":\"Mp\"}],\"Textures\":[{\"Name\":\"T\"}],\"Mappings\":[{\"Name\":\"Mp\"}]}",
     true, 200, NULL, NULL},
    /* AlphaMap with Overlay (R-PAR-1), the material's own or its metamaterial's */
    {V "\"Materials\":[{\"Name\":\"M\",\"AlphaMap\":\"T\",\"Overlay\":true}],"
       "\"Textures\":[{\"Name\":\"T\"}]}",
     true, 200, NULL, NULL},
    {V "\"Materials\":[{\"Name\":\"M\",\"AlphaMap\":\"T\",\"Metamaterial\":\"MM\"}],"
       "\"Metamaterials\":[{\"Name\":\"MM\",\"Overlay\":true}],\"Textures\":[{\"Name\":\"T\"}]}",
     true, 200, NULL, NULL},
    {V "\"Mappings\":[{\"Name\":\"Mp\",\"Rotation\":-720.5}],\"Textures\":[{\"Name\":\"T\","
       "\"StdEdge\":8192,\"Mapping\":\"mp\"}]}",
     true, 200, NULL, NULL},
    /* invalid, and both say so */
    {"{}", false, 422, "R-IDX-1", "/Version"},
    {"{\"Version\":\"1.1\"}", false, 422, "R-IDX-1", "/Version"},
    {"{\"Version\":1.2}", false, 422, "R-IDX-1", "/Version"},
    {V "\"Foo\":[]}", false, 422, "R-IDX-1", "/Foo"},
    {V "\"Project\":\"a b\"}", false, 422, "R-NAME-1", "/Project"},
    {V "\"Extensions\":[]}", false, 422, "R-IDX-1", "/Extensions"},
    {V "\"Materials\":{}}", false, 422, "R-IDX-1", "/Materials"},
    {V "\"Materials\":[{\"Alpha\":1}]}", false, 422, "R-IDX-1", "/Materials/0/Name"},
    {V "\"Textures\":[{\"Name\":\"a b\"}]}", false, 422, "R-NAME-1", "/Textures/0/Name"},
    {MAT("\"Alpha\":1.5"), false, 422, "R-PAR-1", "/Materials/0/Alpha"},
    {MAT("\"Ambient\":-0.1"), false, 422, "R-PAR-1", "/Materials/0/Ambient"},
    {MAT("\"Shininess\":0"), false, 422, "R-PAR-1", "/Materials/0/Shininess"},
    {MAT("\"Diffuse\":{\"Red\":0.5,\"Green\":0.5}"), false, 422, "R-IDX-1",
     "/Materials/0/Diffuse/Blue"},
    {MAT("\"Specular\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":1.01}"), false, 422, "R-PAR-1",
     "/Materials/0/Specular/Blue"},
    {MAT("\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5,\"Alpha\":1}"), false, 422, "R-IDX-1",
     "/Materials/0/Diffuse/Alpha"},
    {MAT("\"Colour\":\"red\""), false, 422, "R-IDX-1", "/Materials/0/Colour"},
    {MAT("\"DiffuseMap\":7"), false, 422, "R-IDX-1", "/Materials/0/DiffuseMap"},
    {MAT("\"Mapping\":{\"Name\":\"X\"}"), false, 422, "R-IDX-1", "/Materials/0/Mapping/Name"},
    {MAT("\"Mapping\":{\"ScaleT\":0}"), false, 422, "R-MAP-1", "/Materials/0/Mapping/ScaleT"},
    {MAT("\"Mapping\":{\"ScaleT\":-0.0}"), false, 422, "R-MAP-1", "/Materials/0/Mapping/ScaleT"},
    {MAT("\"Size\":{\"Width\":1}"), false, 422, "R-IDX-1", "/Materials/0/Size/Height"},
    {MAT("\"Size\":{\"Width\":0,\"Height\":1}"), false, 422, "R-SIZE-1", "/Materials/0/Size/Width"},
    {MAT("\"Extensions\":\"x\""), false, 422, "R-IDX-1", "/Materials/0/Extensions"},
    {V "\"Mappings\":[{\"Name\":\"Mp\",\"ScaleS\":0}]}", false, 422, "R-MAP-1",
     "/Mappings/0/ScaleS"},
    {V "\"Mappings\":[{\"Name\":\"Mp\",\"Skew\":1}]}", false, 422, "R-IDX-1", "/Mappings/0/Skew"},
    {V "\"Textures\":[{\"Name\":\"T\",\"StdEdge\":300}]}", false, 422, "R-TEX-2",
     "/Textures/0/StdEdge"},
    {V "\"Textures\":[{\"Name\":\"T\",\"StdEdge\":16384}]}", false, 422, "R-TEX-2",
     "/Textures/0/StdEdge"},
    {V "\"Textures\":[{\"Name\":\"T\",\"PatchSize\":{\"Width\":1,\"Height\":0}}]}", false, 422,
     "R-TEX-7", "/Textures/0/PatchSize/Height"},
    {META("\"DoNotRescale\":\"yes\""), false, 422, "R-IDX-1", "/Metamaterials/0/DoNotRescale"},
    {META("\"Diffuse\":{\"Red\":0,\"Green\":2,\"Blue\":0}"), false, 422, "R-PAR-1",
     "/Metamaterials/0/Diffuse/Green"},
    {META("\"Shininess\":0.5"), false, 422, "R-PAR-1", "/Metamaterials/0/Shininess"},
    {META("\"Alpha\":2"), false, 422, "R-PAR-1", "/Metamaterials/0/Alpha"},
    {META("\"Mapping\":{\"ScaleS\":0}"), false, 422, "R-MAP-1", "/Metamaterials/0/Mapping/ScaleS"},
    {META("\"Size\":{\"Width\":-1,\"Height\":1}"), false, 422, "R-SIZE-1",
     "/Metamaterials/0/Size/Width"},
    {META("\"Metamaterial\":\"Other\""), false, 422, "R-IDX-1", "/Metamaterials/0/Metamaterial"},
    /* Overlay is a material parameter too; DoNotRescale and Taxonomy are not */
    {MAT("\"Overlay\":\"yes\""), false, 422, "R-IDX-1", "/Materials/0/Overlay"},
    {MAT("\"DoNotRescale\":true"), false, 422, "R-IDX-1", "/Materials/0/DoNotRescale"},
    {MAT("\"Taxonomy\":{\"mat\":\"oak\"}"), false, 422, "R-IDX-1", "/Materials/0/Taxonomy"},
    /* AlphaMap without Overlay: the schema sees it where the metamaterial cannot help */
    {V "\"Materials\":[{\"Name\":\"M\",\"AlphaMap\":\"T\"}],\"Textures\":[{\"Name\":\"T\"}]}",
     false, 422, "R-PAR-1", "/Materials/0/Overlay"},
    {V "\"Materials\":[{\"Name\":\"M\",\"AlphaMap\":\"T\",\"Overlay\":false,"
       "\"Metamaterial\":\"MM\"}],\"Metamaterials\":[{\"Name\":\"MM\",\"Overlay\":true}],"
       "\"Textures\":[{\"Name\":\"T\"}]}",
     false, 422, "R-PAR-1", "/Materials/0/Overlay"},
    /* the name limit is the server's own rule */
    {V "\"Textures\":[{\"Name\":\"" N129 "\"}]}", false, 422, "R-API-NAME-LENGTH",
     "/Textures/0/Name"},
    {TAX("\"rou\":0.5"), false, 422, "R-TAX-1", "/Metamaterials/0/Taxonomy/mat"},
    {TAX("\"mat\":\"wat\""), false, 422, "R-TAX-1", "/Metamaterials/0/Taxonomy/mat"},
    {TAX("\"mat\":\"Oak\""), false, 422, "R-TAX-1", "/Metamaterials/0/Taxonomy/mat"},
    {TAX("\"mat\":\"pvc\",\"coa\":\"nc\""), false, 422, "R-TAX-1", "/Metamaterials/0/Taxonomy/coa"},
    {TAX("\"mat\":\"alu\",\"coa\":\"wa\""), false, 422, "R-TAX-1", "/Metamaterials/0/Taxonomy/coa"},
    {TAX("\"mat\":\"oak\",\"col\":\"1,1,1\""), false, 422, "R-TAX-1",
     "/Metamaterials/0/Taxonomy/col"},
    {TAX("\"mat\":\"ceram\",\"rou\":0.5"), false, 422, "R-TAX-1", "/Metamaterials/0/Taxonomy/rou"},
    {TAX("\"mat\":\"oak\",\"rou\":\"1.5\""), false, 422, "R-TAX-1",
     "/Metamaterials/0/Taxonomy/rou"},
    {TAX("\"mat\":\"oak\",\"rou\":\"1e-1\""), false, 422, "R-TAX-1",
     "/Metamaterials/0/Taxonomy/rou"},
    {TAX("\"mat\":\"oak\",\"bri\":true"), false, 422, "R-TAX-1", "/Metamaterials/0/Taxonomy/bri"},
    {TAX("\"mat\":\"alu\",\"col\":\"0.5, 0.5\""), false, 422, "R-TAX-1",
     "/Metamaterials/0/Taxonomy/col"},
    {TAX("\"mat\":\"velv\",\"fre\":2.5"), false, 422, "R-TAX-1", "/Metamaterials/0/Taxonomy/fre"},
    {TAX("\"mat\":\"glass\",\"ref\":\"0.001\""), false, 422, "R-TAX-1",
     "/Metamaterials/0/Taxonomy/ref"},
    /* what JSON Schema cannot see: the server alone refuses these (R-NAME-2, R-ENT-2, and
     * an AlphaMap whose Overlay is missing in the material and in its metamaterial) */
    {V "\"Materials\":[{\"Name\":\"M\",\"AlphaMap\":\"T\",\"Metamaterial\":\"MM\"}],"
       "\"Metamaterials\":[{\"Name\":\"MM\"}],\"Textures\":[{\"Name\":\"T\"}]}",
     true, 422, "R-PAR-1", "/Materials/0/Overlay"},
    {V "\"Materials\":[{\"Name\":\"M\",\"Metamaterial\":\"MM\"}],"
       "\"Metamaterials\":[{\"Name\":\"MM\",\"AlphaMap\":\"T\"}],\"Textures\":[{\"Name\":\"T\"}]}",
     true, 422, "R-PAR-1", "/Materials/0/Overlay"},
    {V "\"Materials\":[{\"Name\":\"Oak\"}],\"Textures\":[{\"Name\":\"oak\"}]}", true, 422,
     "R-NAME-2", "/Textures/0/Name"},
    {MAT("\"DiffuseMap\":\"Nowhere\""), true, 422, "R-ENT-2", "/Materials/0/DiffuseMap"},
    {V "\"Materials\":[{\"Name\":\"M\",\"Metamaterial\":\"T\"}],\"Textures\":[{\"Name\":\"T\"}]}",
     true, 422, "R-ENT-2", "/Materials/0/Metamaterial"},
};

static void
test_schema_agrees_with_server(void **state)
{
    enum { N = sizeof agree / sizeof agree[0] };
    char paths[N][300];
    const char *files[N];
    bool valid[N];
    for (size_t i = 0; i < N; i++) {
        tf_write_temp(agree[i].doc, strlen(agree[i].doc), paths[i], sizeof paths[i]);
        files[i] = paths[i];
    }
    char *out = NULL;
    tf_validate_index_files(files, N, valid, &out);
    int failures = 0;
    for (size_t i = 0; i < N; i++) {
        unlink(paths[i]);
        if (valid[i] != agree[i].schema_valid) {
            fprintf(stderr, "case %zu: the schema %s %s\n", i, valid[i] ? "accepts" : "refuses",
                    agree[i].doc);
            failures++;
        }
    }
    if (failures > 0)
        fprintf(stderr, "the validator said:\n%s\n", out);
    free(out);
    /* the validator really validates: a broken document fails it on its own too */
    size_t broken = 0;
    while (agree[broken].schema_valid)
        broken++;
    char path[300];
    tf_write_temp(agree[broken].doc, strlen(agree[broken].doc), path, sizeof path);
    assert_int_equal(tf_validate_index_file(path, NULL), 1);
    unlink(path);

    for (size_t i = 0; i < N; i++) {
        struct th_response r;
        tf_call(&server, "PUT", "/v1/projects/Agree/index", agree[i].doc, NULL, agree[i].status,
                &r);
        if (agree[i].rule != NULL)
            th_assert_problem(&r, 422, agree[i].rule, "pointer", agree[i].pointer);
        th_response_free(&r);
    }
    if (failures > 0)
        fail_msg("the schema disagrees on %d document(s)", failures);
}

/* A project of n_mat materials, each using one of n_tex textures and of n_map mappings;
 * material `dangling` (or none, when negative) names a texture that does not exist. */
static char *
big_index(int n_mat, int n_tex, int n_map, int dangling)
{
    size_t cap = (size_t)(n_mat + n_tex + n_map) * 200 + 256, len = 0;
    char *doc = malloc(cap);
    len += (size_t)snprintf(doc + len, cap - len, "{\"Version\":\"1.2\",\"Mappings\":[");
    for (int i = 0; i < n_map; i++)
        len += (size_t)snprintf(doc + len, cap - len, "%s{\"Name\":\"Map%02d\",\"ScaleS\":%d}",
                                i ? "," : "", i, i + 1);
    len += (size_t)snprintf(doc + len, cap - len, "],\"Textures\":[");
    for (int i = 0; i < n_tex; i++)
        len += (size_t)snprintf(doc + len, cap - len,
                                "%s{\"Name\":\"Tex%03d\",\"Mapping\":\"map%02d\"}", i ? "," : "", i,
                                i % n_map);
    len += (size_t)snprintf(doc + len, cap - len, "],\"Materials\":[");
    for (int i = 0; i < n_mat; i++) {
        char tex[16] = "Missing";
        if (i != dangling)
            snprintf(tex, sizeof tex, "TEX%03d", i % n_tex);
        len += (size_t)snprintf(doc + len, cap - len,
                                "%s{\"Name\":\"Mat%03d\",\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,"
                                "\"Blue\":0.5},\"DiffuseMap\":\"%s\",\"Mapping\":\"Map%02d\"}",
                                i ? "," : "", i, tex, i % n_map);
    }
    snprintf(doc + len, cap - len, "]}");
    return doc;
}

static void
test_atomic_replacement(void **state)
{
    /* the project as it was: a small index */
    char *before_doc = big_index(3, 2, 1, -1);
    tf_put_index(&server, "Atom", before_doc, 200);
    free(before_doc);
    struct th_response before;
    tf_call(&server, "GET", "/v1/projects/Atom/index", NULL, NULL, 200, &before);
    char before_etag[64], after_etag[64];
    tf_etag(&before, before_etag, sizeof before_etag);

    /* 500 entities, one reference dangling: refused as a whole, with that one pointer */
    char *doc = big_index(450, 40, 10, 417);
    struct th_response r;
    tf_call(&server, "PUT", "/v1/projects/Atom/index", doc, NULL, 422, &r);
    th_assert_problem(&r, 422, "R-ENT-2", "pointer", "/Materials/417/DiffuseMap");
    cJSON *p = th_json(&r);
    assert_int_equal(cJSON_GetArraySize(tf_member(p, "errors")), 1);
    assert_non_null(strstr(tf_member(p, "detail")->valuestring, "nothing was changed"));
    cJSON_Delete(p);
    th_response_free(&r);
    free(doc);

    struct th_response after;
    tf_call(&server, "GET", "/v1/projects/Atom/index", NULL, NULL, 200, &after);
    assert_string_equal(tf_etag(&after, after_etag, sizeof after_etag), before_etag);
    assert_int_equal(after.body_len, before.body_len);
    assert_memory_equal(after.body, before.body, before.body_len);
    th_response_free(&after);
    tf_call(&server, "GET", "/v1/projects/Atom/materials/Mat417", NULL, NULL, 404, NULL);
    tf_call(&server, "GET", "/v1/projects/Atom/textures/Tex039", NULL, NULL, 404, NULL);

    /* every error at once, none changing anything either */
    doc = big_index(450, 40, 10, -1);
    cJSON *bad = cJSON_Parse(doc);
    free(doc);
    cJSON *texs = cJSON_GetObjectItemCaseSensitive(bad, "Textures");
    cJSON *mats = cJSON_GetObjectItemCaseSensitive(bad, "Materials");
    cJSON_ReplaceItemInObjectCaseSensitive(cJSON_GetArrayItem(texs, 5), "Mapping",
                                           cJSON_CreateString("Nowhere")); /* dangling */
    cJSON_ReplaceItemInObjectCaseSensitive(cJSON_GetArrayItem(mats, 3), "Mapping",
                                           cJSON_CreateString("Tex003")); /* not a mapping */
    cJSON_ReplaceItemInObjectCaseSensitive(cJSON_GetArrayItem(mats, 200), "Name",
                                           cJSON_CreateString("tex010")); /* taken */
    cJSON_ReplaceItemInObjectCaseSensitive(
        cJSON_GetObjectItemCaseSensitive(cJSON_GetArrayItem(mats, 300), "Diffuse"), "Red",
        cJSON_CreateNumber(7.5)); /* > 1 */
    doc = cJSON_PrintUnformatted(bad);
    cJSON_Delete(bad);
    tf_call(&server, "PUT", "/v1/projects/Atom/index", doc, NULL, 422, &r);
    th_assert_problem(&r, 422, "R-ENT-2", "pointer", "/Textures/5/Mapping");
    th_assert_problem(&r, 422, "R-ENT-2", "pointer", "/Materials/3/Mapping");
    th_assert_problem(&r, 422, "R-NAME-2", "pointer", "/Materials/200/Name");
    th_assert_problem(&r, 422, "R-PAR-1", "pointer", "/Materials/300/Diffuse/Red");
    p = th_json(&r);
    assert_int_equal(cJSON_GetArraySize(tf_member(p, "errors")), 4);
    cJSON_Delete(p);
    th_response_free(&r);
    free(doc);
    tf_call(&server, "GET", "/v1/projects/Atom/index", NULL, NULL, 200, &after);
    assert_string_equal(tf_etag(&after, after_etag, sizeof after_etag), before_etag);
    assert_memory_equal(after.body, before.body, before.body_len);
    th_response_free(&after);
    th_response_free(&before);

    /* without the fault it goes in, all of it */
    doc = big_index(450, 40, 10, -1);
    tf_call(&server, "PUT", "/v1/projects/Atom/index", doc, NULL, 200, &r);
    p = th_json(&r);
    const cJSON *counts = tf_member(p, "counts");
    assert_int_equal(tf_member(counts, "materials")->valueint, 450);
    assert_int_equal(tf_member(counts, "textures")->valueint, 40);
    assert_int_equal(tf_member(counts, "mappings")->valueint, 10);
    assert_int_equal(tf_member(counts, "metamaterials")->valueint, 0);
    cJSON_Delete(p);
    th_response_free(&r);
    free(doc);
    cJSON *project = tf_get_json(&server, "/v1/projects/Atom", NULL);
    assert_int_equal(tf_member(tf_member(project, "counts"), "materials")->valueint, 450);
    cJSON_Delete(project);
    cJSON *mat = tf_get_json(&server, "/v1/projects/Atom/materials/mat417", NULL);
    assert_string_equal(tf_member(tf_member(mat, "document"), "DiffuseMap")->valuestring, "TEX017");
    cJSON_Delete(mat);
}

struct version {
    const char *path;
    char etag[64];
    double revision;
    char updated_at[32];
};

static void
read_version(struct version *v)
{
    cJSON *env = tf_get_json(&server, v->path, v->etag);
    v->revision = tf_member(env, "revision")->valuedouble;
    snprintf(v->updated_at, sizeof v->updated_at, "%s", tf_member(env, "updated_at")->valuestring);
    cJSON_Delete(env);
}

static void
test_replace_keeps_unchanged_versions(void **state)
{
    tf_put_index(
        &server, "Keep",
        "{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"K1\",\"Alpha\":1},{\"Name\":"
        "\"K2\",\"Alpha\":1},{\"Name\":\"K3\"}],\"Textures\":[{\"Name\":\"T1\",\"Mapping\":"
        "\"M1\"}],\"Mappings\":[{\"Name\":\"M1\",\"ScaleS\":2}]}",
        200);
    struct version kept[] = {{.path = "/v1/projects/Keep/materials/K1"},
                             {.path = "/v1/projects/Keep/textures/T1"},
                             {.path = "/v1/projects/Keep/mappings/M1"}};
    struct version changed = {.path = "/v1/projects/Keep/materials/K2"};
    for (size_t i = 0; i < 3; i++)
        read_version(&kept[i]);
    read_version(&changed);
    char index_etag[64];
    cJSON_Delete(tf_get_json(&server, "/v1/projects/Keep/index", index_etag));

    /* K1 in another spelling and its members in another order; K2 changed; K3 gone; K4 new */
    tf_put_index(&server, "Keep",
                 "{\"Version\":\"1.2\",\"Project\":\"KEEP\",\"Mappings\":[{\"Name\":\"m1\","
                 "\"ScaleS\":2}],\"Materials\":[{\"Alpha\":1,\"Name\":\"k1\"},{\"Name\":\"K2\","
                 "\"Alpha\":0.5},{\"Name\":\"K4\"}],\"Textures\":[{\"Name\":\"T1\",\"Mapping\":"
                 "\"M1\"}]}",
                 200);
    for (size_t i = 0; i < 3; i++) {
        struct version now = {.path = kept[i].path};
        read_version(&now);
        assert_string_equal(now.etag, kept[i].etag);
        assert_true(now.revision == kept[i].revision);
        assert_string_equal(now.updated_at, kept[i].updated_at);
    }
    struct version now = {.path = changed.path};
    read_version(&now);
    assert_string_not_equal(now.etag, changed.etag);
    assert_true(now.revision > changed.revision);
    tf_call(&server, "GET", "/v1/projects/Keep/materials/K3", NULL, NULL, 404, NULL);
    tf_call(&server, "GET", "/v1/projects/Keep/materials/K4", NULL, NULL, 200, NULL);
    char etag[64];
    cJSON *index = tf_get_json(&server, "/v1/projects/Keep/index", etag);
    assert_string_not_equal(etag, index_etag);
    /* the stored spellings stay */
    assert_string_equal(
        tf_member(cJSON_GetArrayItem(tf_member(index, "Materials"), 0), "Name")->valuestring, "K1");
    assert_string_equal(
        tf_member(cJSON_GetArrayItem(tf_member(index, "Mappings"), 0), "Name")->valuestring, "M1");
    cJSON_Delete(index);
}

static void
test_preconditions_and_faults(void **state)
{
    tf_put_index(&server, "Cond", "{\"Version\":\"1.2\",\"Textures\":[{\"Name\":\"T\"}]}", 200);
    char etag[64];
    cJSON_Delete(tf_get_json(&server, "/v1/projects/Cond/index", etag));
    char *match = tf_printf("If-Match: %s", etag);
    const char *doc = "{\"Version\":\"1.2\",\"Textures\":[{\"Name\":\"T\"},{\"Name\":\"U\"}]}";
    tf_call(&server, "PUT", "/v1/projects/Cond/index", doc, "If-None-Match: *", 412, NULL);
    tf_call(&server, "PUT", "/v1/projects/Cond/index", doc, "If-Match: \"999999.1\"", 412, NULL);
    /* any write in the project moves the index on */
    tf_call(&server, "PUT", "/v1/projects/Cond/mappings/Mx", "{}", NULL, 201, NULL);
    struct th_response r;
    tf_call(&server, "PUT", "/v1/projects/Cond/index", doc, match, 412, &r);
    th_assert_problem(&r, 412, "R-API-PRECONDITION", "header", "If-Match");
    th_response_free(&r);
    tf_call(&server, "GET", "/v1/projects/Cond/textures/U", NULL, NULL, 404, NULL);
    free(match);
    cJSON_Delete(tf_get_json(&server, "/v1/projects/Cond/index", etag));
    match = tf_printf("If-Match: %s", etag);
    tf_call(&server, "PUT", "/v1/projects/Cond/index", doc, match, 200, &r);
    char new_etag[64];
    tf_etag(&r, new_etag, sizeof new_etag);
    th_response_free(&r);
    free(match);
    char *inm = tf_printf("If-None-Match: %s", new_etag);
    tf_call(&server, "GET", "/v1/projects/Cond/index", NULL, inm, 304, NULL);
    free(inm);

    const struct {
        const char *path, *content_type, *body;
        long status;
        const char *rule, *location, *where;
    } cases[] = {
        {"/v1/projects/Cond/index", "application/json",
         "{\"Version\":\"1.2\",\"Project\":\"Other\"}", 422, "R-IDX-1", "pointer", "/Project"},
        {"/v1/projects/Cond/index", "application/json", "[]", 422, "R-IDX-1", "pointer", ""},
        {"/v1/projects/Cond/index", "application/json", "{\"Version\":", 400, "R-API-JSON",
         "pointer", "/Version"},
        {"/v1/projects/Cond/index", "text/csv", "{\"Version\":\"1.2\"}", 415, "R-API-MEDIA-TYPE",
         "header", "Content-Type"},
        {"/v1/projects/NoSuch/index", "application/json", "{\"Version\":\"1.2\"}", 404,
         "R-API-NOT-FOUND", NULL, NULL},
        {"/v1/projects/no.such/index", "application/json", "{\"Version\":\"1.2\"}", 404, "R-NAME-1",
         NULL, NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char ct[96];
        snprintf(ct, sizeof ct, "Content-Type: %s", cases[i].content_type);
        const char *hdrs[] = {ct, NULL};
        assert_int_equal(th_request(&server, "PUT", cases[i].path, hdrs, cases[i].body,
                                    strlen(cases[i].body), &r),
                         0);
        th_assert_problem(&r, cases[i].status, cases[i].rule, cases[i].location, cases[i].where);
        th_response_free(&r);
    }
    /* none of that changed the index */
    char etag2[64];
    cJSON_Delete(tf_get_json(&server, "/v1/projects/Cond/index", etag2));
    assert_string_equal(etag2, new_etag);
    tf_call(&server, "GET", "/v1/projects/NoSuch/index", NULL, NULL, 404, NULL);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip),
        cmocka_unit_test(test_schema_agrees_with_server),
        cmocka_unit_test(test_atomic_replacement),
        cmocka_unit_test(test_replace_keeps_unchanged_versions),
        cmocka_unit_test(test_preconditions_and_faults),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
