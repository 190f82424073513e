/*
 * The four kinds of entity over REST, as a client sees them: create, read, replace, patch and
 * delete of each kind; case-tolerant look-ups answering the stored spelling; names unique
 * across kinds; references closed within the project for every kind of reference; deletes
 * refused while referenced; validation reporting every fault at once; ETags, If-Match and
 * If-None-Match; lists walked page by page and filtered by q; the resolved material view.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <cmocka.h>

#include "fixtures.h"
#include "harness.h"

static struct th_server server;

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    const char *projects[] = {"Ents", "Uniq", "Closed", "Refd", "Checks", "Paged", "Res"};
    for (size_t i = 0; i < sizeof projects / sizeof projects[0]; i++)
        tf_project(&server, projects[i]);
    return 0;
}

static char *
lower(const char *s)
{
    char *out = strdup(s);
    for (char *p = out; *p; p++)
        *p = (char)tolower((unsigned char)*p);
    return out;
}

static char *
upper(const char *s)
{
    char *out = strdup(s);
    for (char *p = out; *p; p++)
        *p = (char)toupper((unsigned char)*p);
    return out;
}

/* Checks an envelope: kind, the stored name, the document equal to want_doc (JSON text). */
static void
assert_envelope(const struct th_response *r, const char *kind, const char *name,
                const char *want_doc)
{
    cJSON *env = th_json(r);
    assert_string_equal(tf_str(env, "kind"), kind);
    assert_string_equal(tf_str(env, "name"), name);
    assert_true(cJSON_IsNumber(tf_member(env, "revision")));
    assert_true(cJSON_IsString(tf_member(env, "created_at")));
    assert_true(cJSON_IsString(tf_member(env, "updated_at")));
    assert_true(cJSON_IsArray(tf_member(env, "warnings")));
    assert_non_null(strstr(tf_str(tf_member(env, "links"), "self"), name));
    cJSON *want = cJSON_Parse(want_doc);
    assert_non_null(want);
    tf_assert_json_equal(tf_member(env, "document"), want, "document");
    cJSON_Delete(want);
    cJSON_Delete(env);
}

struct kind_case {
    const char *path, *kind, *name;
    const char *doc, *want_doc;   /* PUT body and the document answered */
    const char *doc2, *want_doc2; /* the replacement */
    const char *patch, *want_patched;
};

static const struct kind_case kinds[] = {
    {"materials", "material", "Walnut-Veneer_01",
     "{\"Diffuse\":{\"Red\":0.2,\"Green\":0.3,\"Blue\":0.4},\"Ambient\":0.28,\"Shininess\":8}",
     "{\"Name\":\"Walnut-Veneer_01\",\"Diffuse\":{\"Red\":0.2,\"Green\":0.3,\"Blue\":0.4},"
     "\"Ambient\":0.28,\"Shininess\":8}",
     "{\"Name\":\"WALNUT-veneer_01\",\"Diffuse\":{\"Red\":1,\"Green\":1,\"Blue\":1},\"Alpha\":0.5,"
     "\"Size\":{\"Width\":0.5,\"Height\":0.25},\"Mapping\":{\"ScaleS\":2,\"Rotation\":90}}",
     "{\"Name\":\"Walnut-Veneer_01\",\"Diffuse\":{\"Red\":1,\"Green\":1,\"Blue\":1},\"Alpha\":0.5,"
     "\"Size\":{\"Width\":0.5,\"Height\":0.25},\"Mapping\":{\"ScaleS\":2,\"Rotation\":90}}",
     "{\"Alpha\":null,\"Specular\":{\"Red\":1,\"Green\":1,\"Blue\":1},\"Diffuse\":{\"Red\":0.5}}",
     "{\"Name\":\"Walnut-Veneer_01\",\"Diffuse\":{\"Red\":0.5,\"Green\":1,\"Blue\":1},"
     "\"Size\":{\"Width\":0.5,\"Height\":0.25},\"Mapping\":{\"ScaleS\":2,\"Rotation\":90},"
     "\"Specular\":{\"Red\":1,\"Green\":1,\"Blue\":1}}"},
    {"metamaterials", "metamaterial", "WoodBase",
     "{\"DoNotRescale\":true,\"Taxonomy\":{\"mat\":\"oak\",\"coa\":\"oi\",\"rou\":\"0.4\"}}",
     "{\"Name\":\"WoodBase\",\"DoNotRescale\":true,\"Taxonomy\":{\"mat\":\"oak\",\"coa\":\"oi\","
     "\"rou\":\"0.4\"}}",
     "{\"Overlay\":true,\"Taxonomy\":{\"mat\":\"velv\",\"fre\":1.5}}",
     "{\"Name\":\"WoodBase\",\"Overlay\":true,\"Taxonomy\":{\"mat\":\"velv\",\"fre\":1.5}}",
     "{\"Overlay\":null,\"DoNotRescale\":false,\"Taxonomy\":{\"rou\":0.2}}",
     "{\"Name\":\"WoodBase\",\"Taxonomy\":{\"mat\":\"velv\",\"fre\":1.5,\"rou\":0.2},"
     "\"DoNotRescale\":false}"},
    {"mappings", "mapping", "Plank-x2", "{\"ScaleS\":2,\"ScaleT\":2}",
     "{\"Name\":\"Plank-x2\",\"ScaleS\":2,\"ScaleT\":2}", "{\"TranslationS\":0.5,\"Rotation\":45}",
     "{\"Name\":\"Plank-x2\",\"TranslationS\":0.5,\"Rotation\":45}",
     "{\"Rotation\":null,\"ScaleT\":3}",
     "{\"Name\":\"Plank-x2\",\"TranslationS\":0.5,\"ScaleT\":3}"},
    {"textures", "texture", "OakGrain",
     "{\"PatchSize\":{\"Width\":0.4,\"Height\":0.5},\"StdEdge\":2048}",
     "{\"Name\":\"OakGrain\",\"PatchSize\":{\"Width\":0.4,\"Height\":0.5},\"StdEdge\":2048}",
     "{\"StdEdge\":1024,\"Mapping\":{\"ScaleS\":0.5}}",
     "{\"Name\":\"OakGrain\",\"StdEdge\":1024,\"Mapping\":{\"ScaleS\":0.5}}",
     "{\"Mapping\":{\"ScaleT\":0.5},\"Extensions\":{\"acme\":{\"id\":7}}}",
     "{\"Name\":\"OakGrain\",\"StdEdge\":1024,\"Mapping\":{\"ScaleS\":0.5,\"ScaleT\":0.5},"
     "\"Extensions\":{\"acme\":{\"id\":7}}}"},
};

static char *
if_header(const char *name, const char *etag)
{
    return tf_printf("%s: %s", name, etag);
}

/* How many entities the kind's list holds. */
static int
list_count(const char *project, const char *path)
{
    char *url = tf_printf("/v1/projects/%s/%s?limit=1000", project, path);
    cJSON *page = tf_get_json(&server, url, NULL);
    int n = cJSON_GetArraySize(tf_member(page, "items"));
    cJSON_Delete(page);
    free(url);
    return n;
}

static void
test_lifecycle_of_each_kind(void **state)
{
    for (size_t i = 0; i < sizeof kinds / sizeof kinds[0]; i++) {
        const struct kind_case *k = &kinds[i];
        char *lo = lower(k->name), *up = upper(k->name);
        char *url = tf_printf("/v1/projects/Ents/%s/%s", k->path, k->name);
        char *url_lo = tf_printf("/v1/projects/ents/%s/%s", k->path, lo);
        char *url_up = tf_printf("/v1/projects/ENTS/%s/%s", k->path, up);
        char etag1[64], etag2[64], etag3[64], got[64], loc[256];
        struct th_response r;

        /* create: 201, Location and ETag, the document as given */
        tf_call(&server, "PUT", url, k->doc, NULL, 201, &r);
        assert_non_null(th_header(&r, "Location", loc, sizeof loc));
        char *want_loc = tf_printf("/v1/projects/Ents/%s/%s", k->path, k->name);
        assert_string_equal(loc, want_loc);
        free(want_loc);
        tf_etag(&r, etag1, sizeof etag1);
        assert_envelope(&r, k->kind, k->name, k->want_doc);
        th_response_free(&r);

        /* read in another spelling: the stored one comes back, the same version */
        tf_call(&server, "GET", url_lo, NULL, NULL, 200, &r);
        assert_envelope(&r, k->kind, k->name, k->want_doc);
        assert_string_equal(tf_etag(&r, got, sizeof got), etag1);
        th_response_free(&r);
        char *inm = if_header("If-None-Match", etag1);
        tf_call(&server, "GET", url_up, NULL, inm, 304, &r);
        assert_int_equal(r.body_len, 0);
        assert_string_equal(tf_etag(&r, got, sizeof got), etag1);
        th_response_free(&r);
        tf_call(&server, "HEAD", url_up, NULL, NULL, 200, NULL);

        /* replace through another spelling: 200, no Location, the name's spelling kept */
        tf_call(&server, "PUT", url_up, k->doc2, NULL, 200, &r);
        assert_false(th_header(&r, "Location", loc, sizeof loc) != NULL);
        tf_etag(&r, etag2, sizeof etag2);
        assert_string_not_equal(etag1, etag2);
        assert_envelope(&r, k->kind, k->name, k->want_doc2);
        th_response_free(&r);
        tf_call(&server, "GET", url, NULL, inm, 200, NULL); /* the old ETag is stale */
        free(inm);

        /* idempotent: the same PUT again changes nothing a client sees, there is still one */
        tf_call(&server, "PUT", url_lo, k->doc2, NULL, 200, &r);
        assert_envelope(&r, k->kind, k->name, k->want_doc2);
        tf_etag(&r, etag2, sizeof etag2);
        th_response_free(&r);
        assert_int_equal(list_count("Ents", k->path), 1);

        /* preconditions that fail change nothing */
        char *stale = if_header("If-Match", etag1);
        tf_call(&server, "PUT", url, k->doc, "If-None-Match: *", 412, &r);
        th_assert_problem(&r, 412, "R-API-PRECONDITION", "header", "If-None-Match");
        th_response_free(&r);
        tf_call(&server, "PUT", url, k->doc, stale, 412, &r);
        th_assert_problem(&r, 412, "R-API-PRECONDITION", "header", "If-Match");
        th_response_free(&r);
        tf_call(&server, "PATCH", url, k->patch, stale, 412, NULL);
        tf_call(&server, "DELETE", url, NULL, stale, 412, NULL);
        tf_call(&server, "DELETE", url, NULL, "If-None-Match: *", 412, NULL);
        tf_call(&server, "GET", url, NULL, NULL, 200, &r);
        assert_string_equal(tf_etag(&r, got, sizeof got), etag2);
        assert_envelope(&r, k->kind, k->name, k->want_doc2);
        th_response_free(&r);
        free(stale);

        /* a merge patch under the current ETag */
        char *current = if_header("If-Match", etag2);
        tf_call(&server, "PATCH", url_lo, k->patch, current, 200, &r);
        tf_etag(&r, etag3, sizeof etag3);
        assert_string_not_equal(etag3, etag2);
        assert_envelope(&r, k->kind, k->name, k->want_patched);
        th_response_free(&r);
        tf_call(&server, "PATCH", url, k->patch, current, 412, NULL); /* now stale itself */
        free(current);

        /* delete under the current ETag; then it is gone */
        current = if_header("If-Match", etag3);
        tf_call(&server, "DELETE", url_up, NULL, current, 204, &r);
        assert_int_equal(r.body_len, 0);
        th_response_free(&r);
        free(current);
        tf_call(&server, "GET", url, NULL, NULL, 404, &r);
        th_assert_problem(&r, 404, "R-API-NOT-FOUND", "path", url);
        th_response_free(&r);
        tf_call(&server, "DELETE", url, NULL, NULL, 404, NULL);
        tf_call(&server, "PATCH", url, k->patch, NULL, 404, NULL);
        assert_int_equal(list_count("Ents", k->path), 0);

        /* If-Match: * needs it to exist; If-None-Match: * creates */
        tf_call(&server, "PUT", url, k->doc, "If-Match: *", 412, NULL);
        tf_call(&server, "GET", url, NULL, NULL, 404, NULL);
        tf_call(&server, "PUT", url_lo, k->doc, "If-None-Match: *", 201, &r);
        cJSON *env = th_json(&r);
        assert_string_equal(tf_str(env, "name"), lo); /* a new entity: the new spelling */
        cJSON_Delete(env);
        th_response_free(&r);
        tf_call(&server, "PUT", url, k->doc2, "If-Match: *", 200, NULL);
        tf_call(&server, "DELETE", url, NULL, NULL, 204, NULL);

        free(url);
        free(url_lo);
        free(url_up);
        free(lo);
        free(up);
    }
}

static void
test_names_unique_across_kinds(void **state)
{
    tf_call(&server, "PUT", "/v1/projects/Uniq/materials/Oak",
            "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3}}", NULL, 201, NULL);
    const char *clashes[] = {
        "/v1/projects/Uniq/textures/oak",      "/v1/projects/Uniq/textures/OAK",
        "/v1/projects/Uniq/mappings/Oak",      "/v1/projects/Uniq/metamaterials/oAk",
        "/v1/projects/uniq/metamaterials/OAK",
    };
    for (size_t i = 0; i < sizeof clashes / sizeof clashes[0]; i++) {
        struct th_response r;
        tf_call(&server, "PUT", clashes[i], "{}", NULL, 409, &r);
        th_assert_problem(&r, 409, "R-NAME-2", "path", clashes[i]);
        assert_non_null(strstr(r.body, "material 'Oak'"));
        th_response_free(&r);
    }
    /* looked up under another kind it does not exist, and cannot be changed from there */
    const char *methods[] = {"GET", "DELETE"};
    for (size_t i = 0; i < 2; i++) {
        struct th_response r;
        tf_call(&server, methods[i], "/v1/projects/Uniq/textures/oak", NULL, NULL, 404, &r);
        th_assert_problem(&r, 404, "R-API-NOT-FOUND", NULL, NULL);
        th_response_free(&r);
    }
    tf_call(&server, "PATCH", "/v1/projects/Uniq/mappings/OAK", "{\"ScaleS\":2}", NULL, 404, NULL);
    /* the same kind in another spelling is the same entity, spelled as created */
    struct th_response r;
    tf_call(&server, "PUT", "/v1/projects/Uniq/materials/OAK", "{\"Name\":\"oak\",\"Alpha\":1}",
            NULL, 200, &r);
    cJSON *env = th_json(&r);
    assert_string_equal(tf_str(env, "name"), "Oak");
    assert_string_equal(tf_str(tf_member(env, "document"), "Name"), "Oak");
    cJSON_Delete(env);
    th_response_free(&r);
    assert_int_equal(list_count("Uniq", "materials"), 1);
    const char *kinds_paths[] = {"textures", "mappings", "metamaterials"};
    for (size_t i = 0; i < 3; i++)
        assert_int_equal(list_count("Uniq", kinds_paths[i]), 0);
    /* a Name in the body that is another name is refused */
    tf_call(&server, "PUT", "/v1/projects/Uniq/materials/Oak", "{\"Name\":\"Beech\"}", NULL, 422,
            &r);
    th_assert_problem(&r, 422, "R-NAME-1", "pointer", "/Name");
    th_response_free(&r);
    tf_call(&server, "GET", "/v1/projects/Uniq/materials/Beech", NULL, NULL, 404, NULL);
}

/* Every kind of reference: the kind that refers, the member, and the kind it must name. */
struct ref_case {
    const char *path, *role, *target_kind;
};

static const struct ref_case refs[] = {
    {"materials", "DiffuseMap", "texture"},
    {"materials", "RoughnessMap", "texture"},
    {"materials", "MetalnessMap", "texture"},
    {"materials", "NormalMap", "texture"},
    {"materials", "SheenMap", "texture"},
    {"materials", "AlphaMap", "texture"},
    {"materials", "DiffuseDeltaMap", "texture"},
    {"materials", "RoughnessDeltaMap", "texture"},
    {"materials", "Mapping", "mapping"},
    {"materials", "Metamaterial", "metamaterial"},
    {"metamaterials", "AlphaMap", "texture"},
    {"metamaterials", "DiffuseDeltaMap", "texture"},
    {"metamaterials", "NormalMap", "texture"},
    {"metamaterials", "RoughnessDeltaMap", "texture"},
    {"metamaterials", "RoughnessMap", "texture"},
    {"metamaterials", "SheenMap", "texture"},
    {"metamaterials", "DeltaMapping", "mapping"},
    {"metamaterials", "SheenMapping", "mapping"},
    /* a metamaterial may carry every material parameter (R-META), references included */
    {"metamaterials", "DiffuseMap", "texture"},
    {"metamaterials", "MetalnessMap", "texture"},
    {"metamaterials", "Mapping", "mapping"},
    {"textures", "Mapping", "mapping"},
};

/* The fixture of the given kind in project Closed, and one of another kind. */
static const char *
right_target(const char *kind)
{
    return strcmp(kind, "texture") == 0 ? "Tex" : strcmp(kind, "mapping") == 0 ? "Map" : "Meta";
}

static const char *
wrong_target(const char *kind)
{
    return strcmp(kind, "texture") == 0 ? "Map" : strcmp(kind, "mapping") == 0 ? "Tex" : "Mat";
}

static const char *
right_path(const char *kind)
{
    return strcmp(kind, "texture") == 0   ? "textures"
           : strcmp(kind, "mapping") == 0 ? "mappings"
                                          : "metamaterials";
}

static void
test_references_stay_in_the_project(void **state)
{
    tf_call(&server, "PUT", "/v1/projects/Closed/textures/Tex", "{}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Closed/mappings/Map", "{}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Closed/metamaterials/Meta", "{}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Closed/materials/Mat", "{}", NULL, 201, NULL);
    /* the same names in another project do not count */
    tf_call(&server, "PUT", "/v1/projects/Ents/textures/Elsewhere", "{}", NULL, 201, NULL);

    for (size_t i = 0; i < sizeof refs / sizeof refs[0]; i++) {
        const struct ref_case *c = &refs[i];
        char *url = tf_printf("/v1/projects/Closed/%s/Probe%zu", c->path, i);
        char *pointer = tf_printf("/%s", c->role);
        const char *targets[] = {"Nowhere", wrong_target(c->target_kind), "Elsewhere"};
        /* a material's AlphaMap needs Overlay (R-PAR-1), or that would be the error */
        const char *extra = strcmp(c->path, "materials") == 0 && strcmp(c->role, "AlphaMap") == 0
                                ? ",\"Overlay\":true"
                                : "";
        for (size_t t = 0; t < 3; t++) {
            char *doc = tf_printf("{\"%s\":\"%s\"%s}", c->role, targets[t], extra);
            struct th_response r;
            tf_call(&server, "PUT", url, doc, NULL, 422, &r);
            th_assert_problem(&r, 422, "R-ENT-2", "pointer", pointer);
            if (t == 1 && strstr(r.body, c->target_kind) == NULL)
                fail_msg("%s %s: the problem does not say a %s is needed: %s", c->path, c->role,
                         c->target_kind, r.body);
            th_response_free(&r);
            tf_call(&server, "GET", url, NULL, NULL, 404, NULL); /* nothing was stored */
            free(doc);
        }
        /* the right kind, in another spelling, is taken and holds the target */
        char *target = lower(right_target(c->target_kind));
        char *doc = tf_printf("{\"%s\":\"%s\"%s}", c->role, target, extra);
        tf_call(&server, "PUT", url, doc, NULL, 201, NULL);
        char *target_url = tf_printf("/v1/projects/Closed/%s/%s", right_path(c->target_kind),
                                     right_target(c->target_kind));
        struct th_response r;
        tf_call(&server, "DELETE", target_url, NULL, NULL, 409, &r);
        char *probe = tf_printf("\"name\":\"Probe%zu\",\"role\":\"%s\"", i, c->role);
        if (strstr(r.body, probe) == NULL)
            fail_msg("%s: the referrers do not name Probe%zu as %s: %s", target_url, i, c->role,
                     r.body);
        th_response_free(&r);
        /* a patch cannot make it dangle either */
        char *patch = tf_printf("{\"%s\":\"Nowhere\"}", c->role);
        tf_call(&server, "PATCH", url, patch, NULL, 422, &r);
        th_assert_problem(&r, 422, "R-ENT-2", "pointer", pointer);
        th_response_free(&r);
        tf_call(&server, "DELETE", url, NULL, NULL, 204, NULL);
        free(patch);
        free(probe);
        free(target_url);
        free(doc);
        free(target);
        free(pointer);
        free(url);
    }
    /* an inline mapping is no reference */
    tf_call(&server, "PUT", "/v1/projects/Closed/materials/Inline", "{\"Mapping\":{\"ScaleS\":2}}",
            NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Closed/textures/InlineTex",
            "{\"Mapping\":{\"Rotation\":9}}", NULL, 201, NULL);
    /* with every probe gone, the targets can go */
    tf_call(&server, "DELETE", "/v1/projects/Closed/textures/Tex", NULL, NULL, 204, NULL);
    tf_call(&server, "DELETE", "/v1/projects/Closed/mappings/Map", NULL, NULL, 204, NULL);
    tf_call(&server, "DELETE", "/v1/projects/Closed/metamaterials/Meta", NULL, NULL, 204, NULL);
}

static void
test_delete_refused_while_referenced(void **state)
{
    tf_call(&server, "PUT", "/v1/projects/Refd/mappings/Tile", "{\"ScaleS\":4}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Refd/textures/Shared", "{\"Mapping\":\"Tile\"}", NULL,
            201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Refd/materials/UsesA", "{\"DiffuseMap\":\"Shared\"}",
            NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Refd/metamaterials/UsesB",
            "{\"NormalMap\":\"shared\",\"DeltaMapping\":\"tile\"}", NULL, 201, NULL);

    struct th_response r;
    tf_call(&server, "DELETE", "/v1/projects/Refd/textures/SHARED", NULL, NULL, 409, &r);
    th_assert_problem(&r, 409, "R-ENT-2", NULL, NULL);
    cJSON *p = th_json(&r);
    const cJSON *referrers = tf_member(p, "referrers");
    assert_int_equal(cJSON_GetArraySize(referrers), 2);
    const struct {
        const char *kind, *name, *role, *href;
    } want[] = {
        {"material", "UsesA", "DiffuseMap", "/v1/projects/Refd/materials/UsesA"},
        {"metamaterial", "UsesB", "NormalMap", "/v1/projects/Refd/metamaterials/UsesB"},
    };
    for (int i = 0; i < 2; i++) {
        const cJSON *ref = cJSON_GetArrayItem(referrers, i);
        assert_string_equal(tf_str(ref, "kind"), want[i].kind);
        assert_string_equal(tf_str(ref, "name"), want[i].name);
        assert_string_equal(tf_str(ref, "role"), want[i].role);
        assert_string_equal(tf_str(ref, "href"), want[i].href);
    }
    cJSON_Delete(p);
    th_response_free(&r);
    tf_call(&server, "GET", "/v1/projects/Refd/textures/Shared", NULL, NULL, 200, NULL);

    tf_call(&server, "DELETE", "/v1/projects/Refd/mappings/Tile", NULL, NULL, 409, &r);
    assert_int_equal(cJSON_GetArraySize(tf_member(p = th_json(&r), "referrers")), 2);
    cJSON_Delete(p);
    th_response_free(&r);

    /* take the references away one by one */
    tf_call(&server, "PATCH", "/v1/projects/Refd/materials/usesa", "{\"DiffuseMap\":null}", NULL,
            200, NULL);
    tf_call(&server, "DELETE", "/v1/projects/Refd/textures/Shared", NULL, NULL, 409, &r);
    assert_int_equal(cJSON_GetArraySize(tf_member(p = th_json(&r), "referrers")), 1);
    cJSON_Delete(p);
    th_response_free(&r);
    tf_call(&server, "PUT", "/v1/projects/Refd/metamaterials/UsesB", "{\"DeltaMapping\":\"Tile\"}",
            NULL, 200, NULL);
    tf_call(&server, "DELETE", "/v1/projects/Refd/textures/Shared", NULL, NULL, 204, NULL);
    tf_call(&server, "DELETE", "/v1/projects/Refd/mappings/Tile", NULL, NULL, 409, NULL);
    tf_call(&server, "DELETE", "/v1/projects/Refd/metamaterials/UsesB", NULL, NULL, 204, NULL);
    tf_call(&server, "DELETE", "/v1/projects/Refd/mappings/Tile", NULL, NULL, 204, NULL);
}

static void
test_validation_reports_every_fault(void **state)
{
    struct th_response r;
    tf_call(
        &server, "PUT", "/v1/projects/Checks/materials/Bad",
        "{\"Shininess\":0.5,\"Alpha\":2,\"Foo\":1,\"Diffuse\":{\"Red\":2,\"Green\":0,\"Blue\":0},"
        "\"Emission\":{\"Red\":1,\"Green\":0,\"Blue\":0},\"DiffuseMap\":\"bad name\"}",
        NULL, 422, &r);
    const struct {
        const char *pointer, *rule;
    } errors[] = {
        {"/Shininess", "R-PAR-1"},   {"/Alpha", "R-PAR-1"},       {"/Foo", "R-IDX-1"},
        {"/Diffuse/Red", "R-PAR-1"}, {"/DiffuseMap", "R-NAME-1"},
    };
    for (size_t i = 0; i < sizeof errors / sizeof errors[0]; i++)
        th_assert_problem(&r, 422, errors[i].rule, "pointer", errors[i].pointer);
    cJSON *p = th_json(&r);
    assert_int_equal(cJSON_GetArraySize(tf_member(p, "errors")), 5);
    const cJSON *w = cJSON_GetArrayItem(tf_member(p, "warnings"), 0);
    assert_non_null(w);
    assert_string_equal(tf_str(w, "pointer"), "/Emission");
    assert_string_equal(tf_str(w, "rule"), "R-PAR-1");
    cJSON_Delete(p);
    th_response_free(&r);
    tf_call(&server, "GET", "/v1/projects/Checks/materials/Bad", NULL, NULL, 404, NULL);

    /* should-rules are warnings: the document is kept, and so are they */
    tf_call(&server, "PUT", "/v1/projects/Checks/materials/Dark",
            "{\"Ambient\":0.9,\"Diffuse\":{\"Red\":0,\"Green\":0,\"Blue\":0}}", NULL, 201, &r);
    th_response_free(&r);
    tf_call(&server, "GET", "/v1/projects/Checks/materials/dark", NULL, NULL, 200, &r);
    p = th_json(&r);
    const cJSON *warnings = tf_member(p, "warnings");
    assert_int_equal(cJSON_GetArraySize(warnings), 1);
    assert_string_equal(tf_str(cJSON_GetArrayItem(warnings, 0), "pointer"), "/Ambient");
    assert_string_equal(tf_str(cJSON_GetArrayItem(warnings, 0), "rule"), "R-PAR-1");
    cJSON_Delete(p);
    th_response_free(&r);

    /* a patch whose result is invalid changes nothing */
    char etag[64], got[64];
    cJSON_Delete(tf_get_json(&server, "/v1/projects/Checks/materials/Dark", etag));
    tf_call(&server, "PATCH", "/v1/projects/Checks/materials/Dark", "{\"Alpha\":-1}", NULL, 422,
            &r);
    th_assert_problem(&r, 422, "R-PAR-1", "pointer", "/Alpha");
    th_response_free(&r);
    tf_call(&server, "PATCH", "/v1/projects/Checks/materials/Dark", "{\"Name\":\"Light\"}", NULL,
            422, &r);
    th_assert_problem(&r, 422, "R-NAME-1", "pointer", "/Name");
    th_response_free(&r);
    cJSON_Delete(tf_get_json(&server, "/v1/projects/Checks/materials/Dark", got));
    assert_string_equal(etag, got);
}

/* A PUT to a name R-NAME-1 forbids is the client's error, 422, for every kind; reading,
 * patching or deleting it is 404 (nothing by that name can exist; a PATCH never creates). An
 * invalid project name stays 404: no PUT creates a project. */
static void
test_invalid_name_put_is_422(void **state)
{
    for (size_t i = 0; i < sizeof kinds / sizeof kinds[0]; i++) {
        char path[160];
        snprintf(path, sizeof path, "/v1/projects/Checks/%s/Eiche.Natur", kinds[i].path);
        struct th_response r;
        tf_call(&server, "PUT", path, kinds[i].doc, NULL, 422, &r);
        th_assert_problem(&r, 422, "R-NAME-1", "path", path);
        assert_non_null(strstr(r.body, "Eiche.Natur"));
        th_response_free(&r);
        const char *reads[] = {"GET", "HEAD", "PATCH", "DELETE"};
        for (size_t m = 0; m < sizeof reads / sizeof reads[0]; m++) {
            bool patch = strcmp(reads[m], "PATCH") == 0;
            tf_call(&server, reads[m], path, patch ? kinds[i].patch : NULL, NULL, 404, &r);
            if (strcmp(reads[m], "HEAD") != 0)
                th_assert_problem(&r, 404, "R-NAME-1", "path", path);
            th_response_free(&r);
        }
        /* the same document under a valid name is fine: the name was the only fault */
        snprintf(path, sizeof path, "/v1/projects/Checks/%s/Eiche_Natur%zu", kinds[i].path, i);
        tf_call(&server, "PUT", path, kinds[i].doc, NULL, 201, NULL);
    }
    struct th_response r;
    tf_call(&server, "PUT", "/v1/projects/Eiche.Natur/materials/Oak",
            "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5}}", NULL, 404, &r);
    th_assert_problem(&r, 404, "R-NAME-1", NULL, NULL);
    th_response_free(&r);
}

static void
test_bad_requests(void **state)
{
    char deep[400] = "{\"Extensions\":";
    for (int i = 0; i < 40; i++)
        strcat(deep, "{\"a\":");
    strcat(deep, "1");
    for (int i = 0; i < 41; i++)
        strcat(deep, "}");
    /* the first value deeper than --max-json-depth (32): the body is level 1 */
    char deep_at[200] = "/Extensions";
    for (int i = 0; i < 31; i++)
        strcat(deep_at, "/a");
    char long_name[200] = "/v1/projects/Checks/textures/";
    memset(long_name + strlen(long_name), 'x', 129);
    const struct {
        const char *method, *path, *content_type, *body;
        long status;
        const char *rule, *location, *where;
    } cases[] = {
        {"PUT", "/v1/projects/Checks/textures/T", "application/json", "{\"StdEdge\":", 400,
         "R-API-JSON", "pointer", "/StdEdge"},
        {"PUT", "/v1/projects/Checks/textures/T", "application/json", "{} {}", 400, "R-API-JSON",
         "pointer", ""},
        {"PUT", "/v1/projects/Checks/textures/T", "application/json", "", 400, "R-API-JSON",
         "pointer", ""},
        {"PUT", "/v1/projects/Checks/textures/T", "text/plain", "{}", 415, "R-API-MEDIA-TYPE",
         "header", "Content-Type"},
        {"PUT", "/v1/projects/Checks/textures/T", "application/x-www-form-urlencoded", "{}", 415,
         "R-API-MEDIA-TYPE", "header", "Content-Type"},
        {"PATCH", "/v1/projects/Checks/materials/Dark", "application/xml", "{}", 415,
         "R-API-MEDIA-TYPE", "header", "Content-Type"},
        {"PUT", "/v1/projects/Checks/textures/T", "application/json", deep, 422, "R-API-JSON-DEPTH",
         "pointer", deep_at},
        {"PUT", "/v1/projects/Checks/textures/T", "application/json", "[]", 422, "R-IDX-1",
         "pointer", ""},
        {"PUT", "/v1/projects/Checks/textures/T", "application/json", "{\"StdEdge\":300}", 422,
         "R-TEX-2", "pointer", "/StdEdge"},
        {"PUT", "/v1/projects/Checks/textures/bad.name", "application/json", "{}", 422, "R-NAME-1",
         "path", "/v1/projects/Checks/textures/bad.name"},
        {"GET", "/v1/projects/Checks/materials/b%20c", NULL, NULL, 404, "R-NAME-1", NULL, NULL},
        /* 129 characters: the length limit is the server's own rule, not R-NAME-1 */
        {"PUT", long_name, "application/json", "{}", 422, "R-API-NAME-LENGTH", NULL, NULL},
        {"PUT", "/v1/projects/NoSuch/textures/T", "application/json", "{}", 404, "R-API-NOT-FOUND",
         NULL, NULL},
        {"GET", "/v1/projects/Checks/textures?q=a.b", NULL, NULL, 400, "R-API-QUERY", "query", "q"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char ct[128];
        const char *hdrs[2] = {NULL, NULL};
        if (cases[i].content_type != NULL) {
            snprintf(ct, sizeof ct, "Content-Type: %s", cases[i].content_type);
            hdrs[0] = ct;
        }
        struct th_response r;
        assert_int_equal(th_request(&server, cases[i].method, cases[i].path, hdrs, cases[i].body,
                                    cases[i].body ? strlen(cases[i].body) : 0, &r),
                         0);
        th_assert_problem(&r, cases[i].status, cases[i].rule, cases[i].location, cases[i].where);
        th_response_free(&r);
    }
    tf_call(&server, "GET", "/v1/projects/Checks/textures/T", NULL, NULL, 404, NULL);
    /* +json types are JSON */
    const char *merge[] = {"Content-Type: application/merge-patch+json", NULL};
    struct th_response r;
    assert_int_equal(th_request(&server, "PATCH", "/v1/projects/Checks/materials/Dark", merge,
                                "{\"Alpha\":1}", 11, &r),
                     0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
}

/* Walks a list page by page from path; checks order and page sizes; returns the names seen,
 * comma-separated (malloc'd). */
static char *
walk(const char *path, int limit)
{
    size_t cap = 65536, len = 0;
    char *names = calloc(1, cap), last[160] = "";
    char *next = tf_printf("%s%slimit=%d", path, strchr(path, '?') ? "&" : "?", limit);
    for (int pages = 0; next != NULL; pages++) {
        if (pages > 1000)
            fail_msg("the pages of %s do not end", path);
        cJSON *page = tf_get_json(&server, next, NULL);
        free(next);
        next = NULL;
        const cJSON *items = tf_member(page, "items"), *e;
        assert_true(cJSON_GetArraySize(items) <= limit);
        cJSON_ArrayForEach(e, items)
        {
            const char *name = tf_str(e, "name");
            if (strcasecmp(last, name) >= 0)
                fail_msg("%s: '%s' after '%s': out of order, or twice", path, name, last);
            snprintf(last, sizeof last, "%s", name);
            len += (size_t)snprintf(names + len, cap - len, "%s%s", len ? "," : "", name);
        }
        const cJSON *n = tf_member(page, "next");
        if (cJSON_IsString(n)) {
            assert_int_equal(cJSON_GetArraySize(items), limit); /* only the last page is short */
            next = strdup(n->valuestring);
        } else {
            assert_true(cJSON_IsNull(n));
        }
        cJSON_Delete(page);
    }
    return names;
}

static void
test_lists_page_and_filter(void **state)
{
    enum { N = 57 };
    /* one index, materials in shuffled order and mixed case, a few textures */
    size_t cap = 16384, len = 0;
    char *index = calloc(1, cap);
    len += (size_t)snprintf(index + len, cap - len, "{\"Version\":\"1.2\",\"Materials\":[");
    for (int i = 0; i < N; i++) {
        int n = (i * 23) % N; /* a permutation: 23 and 57 are coprime */
        char name[32];
        if (n % 3)
            snprintf(name, sizeof name, "Pine%02d", n);
        else
            snprintf(name, sizeof name, n % 2 ? "OAK%02d" : "oak%02d", n);
        len += (size_t)snprintf(index + len, cap - len, "%s{\"Name\":\"%s\"}", i ? "," : "", name);
    }
    snprintf(index + len, cap - len,
             "],\"Textures\":[{\"Name\":\"OakTex\"},{\"Name\":\"PineTex\"}]}");
    tf_put_index(&server, "Paged", index, 200);
    free(index);

    char *all_by_one = walk("/v1/projects/Paged/materials", 1);
    const int limits[] = {7, 10, 56, 57, 58, 1000};
    for (size_t i = 0; i < sizeof limits / sizeof limits[0]; i++) {
        char *names = walk("/v1/projects/Paged/materials", limits[i]);
        assert_string_equal(names, all_by_one);
        free(names);
    }
    int count = 1;
    for (const char *c = all_by_one; *c; c++)
        count += *c == ',';
    assert_int_equal(count, N);
    free(all_by_one);

    /* q: part of the name, any case; the next links keep it */
    const char *queries[] = {"oak", "OAK", "Ak", "ak0"};
    char *oaks = walk("/v1/projects/Paged/materials?q=oak", 1000);
    int n_oak = 0;
    for (char *tok = oaks; tok && *tok; tok = strchr(tok, ',') ? strchr(tok, ',') + 1 : NULL) {
        assert_int_equal(strncasecmp(tok, "oak", 3), 0);
        n_oak++;
    }
    assert_int_equal(n_oak, (N + 2) / 3);
    for (size_t i = 0; i < 3; i++) {
        char *path = tf_printf("/v1/projects/Paged/materials?q=%s", queries[i]);
        char *names = walk(path, 4);
        assert_string_equal(names, oaks);
        free(names);
        free(path);
    }
    char *some = walk("/v1/projects/Paged/materials?q=ak0", 2);
    assert_string_equal(some, "oak00,OAK03,oak06,OAK09");
    free(some);
    free(oaks);
    char *none = walk("/v1/projects/Paged/materials?q=birch", 5);
    assert_string_equal(none, "");
    free(none);
    char *tex = walk("/v1/projects/Paged/textures?q=oak", 5);
    assert_string_equal(tex, "OakTex");
    free(tex);

    const char *bad[] = {"q=", "q=a%20b", "q=%C3%A4", "limit=0", "limit=-1", "cursor=%21%21"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char *path = tf_printf("/v1/projects/Paged/materials?%s", bad[i]);
        char param[16];
        snprintf(param, sizeof param, "%.*s", (int)strcspn(bad[i], "="), bad[i]);
        struct th_response r;
        tf_call(&server, "GET", path, NULL, NULL, 400, &r);
        th_assert_problem(&r, 400, "R-API-QUERY", "query", param);
        th_response_free(&r);
        free(path);
    }
}

static void
test_resolved_material(void **state)
{
    tf_put_index(&server, "Res",
                 "{\"Version\":\"1.2\",\"Textures\":[{\"Name\":\"N1\"},{\"Name\":\"N2\"},"
                 "{\"Name\":\"R1\"}],\"Metamaterials\":[{\"Name\":\"Base\",\"NormalMap\":\"N1\","
                 "\"RoughnessMap\":\"R1\",\"DoNotRescale\":true,\"Taxonomy\":{\"mat\":\"fabri\"},"
                 "\"Extensions\":{\"meta\":1}}],"
                 "\"Materials\":[{\"Name\":\"Sofa\",\"Metamaterial\":\"base\",\"NormalMap\":\"N2\","
                 "\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5}},{\"Name\":\"Plain\"}]}",
                 200);
    char plain[64], resolved[64], got[64];
    cJSON *env = tf_get_json(&server, "/v1/projects/Res/materials/sofa", plain);
    assert_null(cJSON_GetObjectItemCaseSensitive(env, "resolved"));
    cJSON_Delete(env);

    env = tf_get_json(&server, "/v1/projects/Res/materials/sofa?resolved=true", resolved);
    assert_string_not_equal(plain, resolved);
    cJSON *want_doc = cJSON_Parse("{\"Name\":\"Sofa\",\"Metamaterial\":\"base\",\"NormalMap\":"
                                  "\"N2\",\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5}}");
    cJSON *want_view = cJSON_Parse(
        "{\"Name\":\"Sofa\",\"Metamaterial\":\"base\",\"NormalMap\":\"N2\",\"Diffuse\":{\"Red\":"
        "0.5,\"Green\":0.5,\"Blue\":0.5},\"RoughnessMap\":\"R1\",\"DoNotRescale\":true,"
        "\"Taxonomy\":{\"mat\":\"fabri\"}}");
    tf_assert_json_equal(tf_member(env, "document"), want_doc, "document");
    tf_assert_json_equal(tf_member(env, "resolved"), want_view, "resolved view");
    cJSON_Delete(want_doc);
    cJSON_Delete(want_view);
    cJSON_Delete(env);

    char *inm = if_header("If-None-Match", resolved);
    tf_call(&server, "GET", "/v1/projects/Res/materials/Sofa?resolved=1", NULL, inm, 304, NULL);
    /* the view follows the metamaterial: its change makes the old view stale */
    tf_call(&server, "PATCH", "/v1/projects/Res/metamaterials/Base", "{\"DoNotRescale\":false}",
            NULL, 200, NULL);
    struct th_response r;
    tf_call(&server, "GET", "/v1/projects/Res/materials/Sofa?resolved=true", NULL, inm, 200, &r);
    assert_string_not_equal(tf_etag(&r, got, sizeof got), resolved);
    env = th_json(&r);
    assert_true(cJSON_IsFalse(tf_member(tf_member(env, "resolved"), "DoNotRescale")));
    cJSON_Delete(env);
    th_response_free(&r);
    free(inm);
    /* the plain envelope did not change with it */
    cJSON_Delete(tf_get_json(&server, "/v1/projects/Res/materials/Sofa", got));
    assert_string_equal(got, plain);

    /* without a metamaterial the view is the document */
    env = tf_get_json(&server, "/v1/projects/Res/materials/Plain?resolved=true", NULL);
    tf_assert_json_equal(tf_member(env, "resolved"), tf_member(env, "document"), "resolved view");
    cJSON_Delete(env);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lifecycle_of_each_kind),
        cmocka_unit_test(test_names_unique_across_kinds),
        cmocka_unit_test(test_references_stay_in_the_project),
        cmocka_unit_test(test_delete_refused_while_referenced),
        cmocka_unit_test(test_validation_reports_every_fault),
        cmocka_unit_test(test_bad_requests),
        cmocka_unit_test(test_invalid_name_put_is_422),
        cmocka_unit_test(test_lists_page_and_filter),
        cmocka_unit_test(test_resolved_material),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
