/* Projects as a client sees them: create, read, list page by page, patch, delete with
 * everything in it; names case-tolerant and unique ignoring case; ETags and preconditions. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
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
    return th_group_start(state, &server, NULL);
}

static void
test_create_then_read_in_any_case(void **state)
{
    struct th_response r;
    tf_call(&server, "POST", "/v1/projects",
            "{\"Name\":\"Acme-Fabrics\",\"Title\":\"ACME fabrics\",\"Visibility\":\"private\"}",
            NULL, 201, &r);
    char loc[128], etag[64];
    assert_non_null(th_header(&r, "Location", loc, sizeof loc));
    assert_string_equal(loc, "/v1/projects/Acme-Fabrics");
    tf_etag(&r, etag, sizeof etag);
    cJSON *doc = th_json(&r);
    assert_string_equal(tf_str(doc, "Name"), "Acme-Fabrics");
    assert_string_equal(tf_str(doc, "Title"), "ACME fabrics");
    assert_string_equal(tf_str(doc, "Visibility"), "private");
    cJSON *counts = cJSON_GetObjectItemCaseSensitive(doc, "counts");
    assert_int_equal(cJSON_GetObjectItemCaseSensitive(counts, "materials")->valueint, 0);
    assert_string_equal(tf_str(cJSON_GetObjectItemCaseSensitive(doc, "links"), "index"),
                        "/v1/projects/Acme-Fabrics/index");
    cJSON_Delete(doc);
    th_response_free(&r);

    /* any spelling finds it; the answer uses the stored one and the same version */
    const char *spellings[] = {"/v1/projects/acme-fabrics", "/v1/projects/ACME-FABRICS"};
    for (size_t i = 0; i < 2; i++) {
        char got[64];
        cJSON *p = tf_get_json(&server, spellings[i], got);
        assert_string_equal(tf_str(p, "Name"), "Acme-Fabrics");
        assert_string_equal(got, etag);
        cJSON_Delete(p);
    }
    char inm[96];
    snprintf(inm, sizeof inm, "If-None-Match: %s", etag);
    tf_call(&server, "GET", "/v1/projects/acme-fabrics", NULL, inm, 304, &r);
    assert_int_equal(r.body_len, 0);
    th_response_free(&r);
}

static void
test_name_taken_ignoring_case_is_409(void **state)
{
    tf_project(&server, "Taken");
    const char *bodies[] = {"{\"Name\":\"Taken\"}", "{\"Name\":\"taken\"}", "{\"Name\":\"TAKEN\"}"};
    for (size_t i = 0; i < 3; i++) {
        struct th_response r;
        tf_call(&server, "POST", "/v1/projects", bodies[i], NULL, 409, &r);
        th_assert_problem(&r, 409, "R-NAME-2", "pointer", "/Name");
        th_response_free(&r);
    }
}

#define N16 "abcdefghijklmnop"

static void
test_bad_project_bodies(void **state)
{
    const struct {
        const char *body;
        long status;
        const char *rule, *pointer;
    } cases[] = {
        {"{\"Name\":\"Ok1\",\"Colour\":\"red\"}", 422, "R-API-SCHEMA", "/Colour"},
        {"{\"Name\":\"has space\"}", 422, "R-NAME-1", "/Name"},
        {"{\"Name\":\"\"}", 422, "R-NAME-1", "/Name"},
        /* 129 characters: the length limit is the server's own rule */
        {"{\"Name\":\"" N16 N16 N16 N16 N16 N16 N16 N16 "x\"}", 422, "R-API-NAME-LENGTH", "/Name"},
        {"{\"Name\":42}", 422, "R-NAME-1", "/Name"},
        {"{\"Title\":\"no name\"}", 422, "R-NAME-1", "/Name"},
        {"{\"Name\":\"Ok2\",\"Visibility\":\"secret\"}", 422, "R-API-SCHEMA", "/Visibility"},
        {"{\"Name\":\"Ok3\",\"Title\":7}", 422, "R-API-SCHEMA", "/Title"},
        {"[\"Ok4\"]", 422, "R-API-SCHEMA", ""},
        {"{\"Name\":\"Ok5\",", 400, "R-API-JSON", ""},
        {"", 400, "R-API-JSON", ""},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct th_response r;
        const char *hdrs[] = {"Content-Type: application/json", NULL};
        assert_int_equal(th_request(&server, "POST", "/v1/projects", hdrs, cases[i].body,
                                    strlen(cases[i].body), &r),
                         0);
        th_assert_problem(&r, cases[i].status, cases[i].rule, "pointer", cases[i].pointer);
        th_response_free(&r);
    }
    /* every fault at once */
    struct th_response r;
    tf_call(&server, "POST", "/v1/projects",
            "{\"Name\":\"bad name\",\"Visibility\":1,\"Extra\":true}", NULL, 422, &r);
    th_assert_problem(&r, 422, "R-NAME-1", "pointer", "/Name");
    th_assert_problem(&r, 422, "R-API-SCHEMA", "pointer", "/Visibility");
    th_assert_problem(&r, 422, "R-API-SCHEMA", "pointer", "/Extra");
    th_response_free(&r);
    /* none of them was created */
    tf_call(&server, "GET", "/v1/projects/Ok1", NULL, NULL, 404, NULL);
    tf_call(&server, "GET", "/v1/projects/Ok4", NULL, NULL, 404, NULL);

    const char *text[] = {"Content-Type: text/plain", NULL};
    assert_int_equal(th_request(&server, "POST", "/v1/projects", text, "{\"Name\":\"T1\"}", 13, &r),
                     0);
    th_assert_problem(&r, 415, "R-API-MEDIA-TYPE", "header", "Content-Type");
    th_response_free(&r);
}

static void
test_unknown_or_invalid_project_is_404(void **state)
{
    const struct {
        const char *path, *rule;
    } cases[] = {
        {"/v1/projects/NoSuchProject", "R-API-NOT-FOUND"},
        {"/v1/projects/NoSuchProject/index", "R-API-NOT-FOUND"},
        {"/v1/projects/NoSuchProject/materials", "R-API-NOT-FOUND"},
        {"/v1/projects/NoSuchProject/textures/Oak", "R-API-NOT-FOUND"},
        {"/v1/projects/bad.name", "R-NAME-1"},
        {"/v1/projects/bad.name/mappings", "R-NAME-1"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct th_response r;
        assert_int_equal(th_request(&server, "GET", cases[i].path, NULL, NULL, 0, &r), 0);
        th_assert_problem(&r, 404, cases[i].rule, NULL, NULL);
        th_response_free(&r);
    }
}

/* Walks /v1/projects page by page, `limit` a page; returns how many names starting with
 * "page" (any case) it saw. Fails on a page too long, a name twice or out of order. */
static size_t
walk_projects(size_t limit)
{
    char *path = tf_printf("/v1/projects?limit=%zu", limit);
    char last[160] = "";
    size_t seen = 0, pages = 0;
    while (path != NULL) {
        cJSON *page = tf_get_json(&server, path, NULL);
        free(path);
        path = NULL;
        cJSON *items = cJSON_GetObjectItemCaseSensitive(page, "items");
        assert_true(cJSON_GetArraySize(items) <= (int)limit);
        const cJSON *p;
        cJSON_ArrayForEach(p, items)
        {
            const char *name = tf_str(p, "Name");
            if (strcasecmp(last, name) >= 0)
                fail_msg("'%s' after '%s': out of order, or twice", name, last);
            snprintf(last, sizeof last, "%s", name);
            seen += strncasecmp(name, "page", 4) == 0;
        }
        const cJSON *next = cJSON_GetObjectItemCaseSensitive(page, "next");
        if (cJSON_IsString(next))
            path = strdup(next->valuestring);
        else
            assert_true(cJSON_IsNull(next));
        cJSON_Delete(page);
        if (++pages > 1000)
            fail_msg("the pages do not end");
    }
    return seen;
}

static void
test_list_pages_cover_all_once(void **state)
{
    enum { N = 23 };
    /* mixed case, so that the order must ignore case */
    for (int i = 0; i < N; i++) {
        char name[32];
        snprintf(name, sizeof name, i % 2 ? "Page%02d" : "pAGE%02d", i);
        tf_project(&server, name);
    }
    const size_t limits[] = {1, 4, 7, 23, 1000};
    for (size_t i = 0; i < sizeof limits / sizeof limits[0]; i++)
        assert_int_equal(walk_projects(limits[i]), N);
    /* the last cursor is Page01's ("UGFnZTAx") with a spare character that adds no byte */
    const char *bad[] = {"?limit=0",    "?limit=1001", "?limit=ten",       "?limit=",
                         "?cursor=***", "?cursor=",    "?cursor=UGFnZTAxA"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char path[64];
        snprintf(path, sizeof path, "/v1/projects%s", bad[i]);
        struct th_response r;
        assert_int_equal(th_request(&server, "GET", path, NULL, NULL, 0, &r), 0);
        th_assert_problem(&r, 400, "R-API-QUERY", "query",
                          strncmp(bad[i], "?limit", 6) == 0 ? "limit" : "cursor");
        th_response_free(&r);
    }
}

static void
test_patch_title_and_visibility(void **state)
{
    tf_project(&server, "Patchy");
    char etag[64], etag2[64];
    cJSON *p = tf_get_json(&server, "/v1/projects/patchy", etag);
    cJSON_Delete(p);

    char stale[96], current[96];
    snprintf(stale, sizeof stale, "If-Match: \"%s\"", "999999.1");
    tf_call(&server, "PATCH", "/v1/projects/patchy", "{\"Title\":\"lost\"}", stale, 412, NULL);

    snprintf(current, sizeof current, "If-Match: %s", etag);
    struct th_response r;
    tf_call(&server, "PATCH", "/v1/projects/PATCHY",
            "{\"Title\":\"Renamed title\",\"Visibility\":\"private\"}", current, 200, &r);
    tf_etag(&r, etag2, sizeof etag2);
    assert_string_not_equal(etag, etag2);
    p = th_json(&r);
    assert_string_equal(tf_str(p, "Name"), "Patchy");
    assert_string_equal(tf_str(p, "Title"), "Renamed title");
    assert_string_equal(tf_str(p, "Visibility"), "private");
    cJSON_Delete(p);
    th_response_free(&r);

    /* the old ETag no longer matches: neither for writes nor for 304 */
    tf_call(&server, "PATCH", "/v1/projects/patchy", "{\"Title\":\"lost\"}", current, 412, NULL);
    char inm[96];
    snprintf(inm, sizeof inm, "If-None-Match: %s", etag);
    tf_call(&server, "GET", "/v1/projects/patchy", NULL, inm, 200, NULL);

    const struct {
        const char *patch, *rule, *pointer;
    } bad[] = {
        {"{\"Name\":\"Other\"}", "R-API-SCHEMA", "/Name"},
        {"{\"Visibility\":\"hidden\"}", "R-API-SCHEMA", "/Visibility"},
        {"{\"Owner\":\"me\"}", "R-API-SCHEMA", "/Owner"},
        {"[]", "R-API-SCHEMA", ""},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        tf_call(&server, "PATCH", "/v1/projects/patchy", bad[i].patch, NULL, 422, &r);
        th_assert_problem(&r, 422, bad[i].rule, "pointer", bad[i].pointer);
        th_response_free(&r);
    }
    /* nothing of that changed it */
    p = tf_get_json(&server, "/v1/projects/patchy", etag);
    assert_string_equal(etag, etag2);
    assert_string_equal(tf_str(p, "Title"), "Renamed title");
    cJSON_Delete(p);
    tf_call(&server, "PATCH", "/v1/projects/NoSuch", "{\"Title\":\"x\"}", NULL, 404, NULL);
}

static void
test_delete_removes_everything(void **state)
{
    tf_project(&server, "Doomed");
    tf_put_index(&server, "Doomed",
                 "{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"M1\",\"DiffuseMap\":\"T1\","
                 "\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5}}],"
                 "\"Textures\":[{\"Name\":\"T1\",\"Mapping\":\"Map1\"}],"
                 "\"Mappings\":[{\"Name\":\"Map1\"}],\"Metamaterials\":[{\"Name\":\"Meta1\"}],"
                 "\"Extensions\":{\"vendor\":1}}",
                 200);
    char etag[64], stale[96];
    cJSON_Delete(tf_get_json(&server, "/v1/projects/Doomed", etag));
    snprintf(stale, sizeof stale, "If-Match: \"%s\"", "999999.1");
    tf_call(&server, "DELETE", "/v1/projects/doomed", NULL, stale, 412, NULL);
    tf_call(&server, "GET", "/v1/projects/Doomed/materials/M1", NULL, NULL, 200, NULL);

    char match[96];
    snprintf(match, sizeof match, "If-Match: %s", etag);
    tf_call(&server, "DELETE", "/v1/projects/DOOMED", NULL, match, 204, NULL);
    const char *gone[] = {"/v1/projects/Doomed", "/v1/projects/Doomed/index",
                          "/v1/projects/Doomed/materials/M1", "/v1/projects/Doomed/textures/T1",
                          "/v1/projects/Doomed/mappings"};
    for (size_t i = 0; i < sizeof gone / sizeof gone[0]; i++)
        tf_call(&server, "GET", gone[i], NULL, NULL, 404, NULL);
    tf_call(&server, "DELETE", "/v1/projects/Doomed", NULL, NULL, 404, NULL);

    /* a new project of that name starts empty: nothing of the old one is left over */
    tf_project(&server, "doomed");
    cJSON *index = tf_get_json(&server, "/v1/projects/doomed/index", NULL);
    const char *keys[] = {"Materials", "Metamaterials", "Mappings", "Textures"};
    for (size_t k = 0; k < 4; k++)
        assert_int_equal(cJSON_GetArraySize(cJSON_GetObjectItemCaseSensitive(index, keys[k])), 0);
    assert_null(cJSON_GetObjectItemCaseSensitive(index, "Extensions"));
    assert_string_equal(tf_str(index, "Project"), "doomed");
    cJSON_Delete(index);
    tf_call(&server, "PUT", "/v1/projects/doomed/textures/T1", "{}", NULL, 201, NULL);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_create_then_read_in_any_case),
        cmocka_unit_test(test_name_taken_ignoring_case_is_409),
        cmocka_unit_test(test_bad_project_bodies),
        cmocka_unit_test(test_unknown_or_invalid_project_is_404),
        cmocka_unit_test(test_list_pages_cover_all_once),
        cmocka_unit_test(test_patch_title_and_visibility),
        cmocka_unit_test(test_delete_removes_everything),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
