/* The HTTP plumbing as a client sees it: problem answers, 404/405, 413, HEAD, request ids. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "harness.h"

static struct th_server server;

static int
start(void **state)
{
    return th_group_start(state, &server, NULL);
}

static void
test_healthz_ok(void **state)
{
    struct th_response r;
    assert_int_equal(th_request(&server, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    cJSON *doc = th_json(&r);
    assert_string_equal(cJSON_GetObjectItem(doc, "status")->valuestring, "ok");
    cJSON_Delete(doc);
    char buf[64];
    assert_non_null(th_header(&r, "X-Request-Id", buf, sizeof buf));
    th_response_free(&r);
}

static void
test_root_links(void **state)
{
    struct th_response r;
    assert_int_equal(th_request(&server, "GET", "/v1", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    cJSON *doc = th_json(&r);
    cJSON *links = cJSON_GetObjectItem(doc, "links");
    assert_string_equal(cJSON_GetObjectItem(links, "openapi")->valuestring, "/openapi.yaml");
    cJSON_Delete(doc);
    th_response_free(&r);
}

static void
test_unknown_path_is_404_problem(void **state)
{
    const char *paths[] = {"/nothing", "/v1/", "/v1/nope/deeper", "//", "/healthz/x"};
    for (size_t i = 0; i < sizeof paths / sizeof paths[0]; i++) {
        struct th_response r;
        assert_int_equal(th_request(&server, "GET", paths[i], NULL, NULL, 0, &r), 0);
        th_assert_problem(&r, 404, "R-API-ROUTE", NULL, NULL);
        th_response_free(&r);
    }
}

static void
test_wrong_method_is_405_with_allow(void **state)
{
    const char *methods[] = {"POST", "DELETE", "PUT", "PATCH", "BREW"};
    for (size_t i = 0; i < sizeof methods / sizeof methods[0]; i++) {
        struct th_response r;
        assert_int_equal(th_request(&server, methods[i], "/healthz", NULL, NULL, 0, &r), 0);
        th_assert_problem(&r, 405, "R-API-METHOD", "method", methods[i]);
        char allow[128];
        assert_non_null(th_header(&r, "Allow", allow, sizeof allow));
        assert_string_equal(allow, "GET, HEAD, OPTIONS");
        th_response_free(&r);
    }
}

static void
test_options_lists_methods(void **state)
{
    struct th_response r;
    assert_int_equal(th_request(&server, "OPTIONS", "/v1", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 204);
    char allow[128];
    assert_non_null(th_header(&r, "Allow", allow, sizeof allow));
    assert_string_equal(allow, "GET, HEAD, OPTIONS");
    th_response_free(&r);
}

static void
test_head_matches_get(void **state)
{
    const char *paths[] = {"/healthz", "/v1", "/openapi.yaml"};
    for (size_t i = 0; i < sizeof paths / sizeof paths[0]; i++) {
        struct th_response g, h;
        assert_int_equal(th_request(&server, "GET", paths[i], NULL, NULL, 0, &g), 0);
        assert_int_equal(th_request(&server, "HEAD", paths[i], NULL, NULL, 0, &h), 0);
        assert_int_equal(g.status, 200);
        assert_int_equal(h.status, 200);
        assert_int_equal(h.body_len, 0);
        char gl[32], hl[32], gt[64], ht[64];
        assert_non_null(th_header(&h, "Content-Length", hl, sizeof hl));
        assert_non_null(th_header(&g, "Content-Length", gl, sizeof gl));
        assert_string_equal(gl, hl);
        assert_int_equal(strtoul(hl, NULL, 10), g.body_len);
        assert_string_equal(th_header(&g, "Content-Type", gt, sizeof gt),
                            th_header(&h, "Content-Type", ht, sizeof ht));
        th_response_free(&g);
        th_response_free(&h);
    }
}

static void
test_body_on_bodyless_route_is_413(void **state)
{
    struct th_response r;
    char body[100];
    memset(body, 'x', sizeof body);
    assert_int_equal(th_request(&server, "GET", "/healthz", NULL, body, sizeof body, &r), 0);
    th_assert_problem(&r, 413, "R-API-BODY-SIZE", "header", "Content-Length");
    th_response_free(&r);
}

static void
test_oversized_content_length_refused_before_body(void **state)
{
    /* Only the headers are sent: the server must answer without waiting for the 10 GB. */
    const char *hdrs[] = {"Content-Length: 10000000000", NULL};
    struct th_response r;
    assert_int_equal(th_request(&server, "GET", "/v1", hdrs, NULL, 0, &r), 0);
    th_assert_problem(&r, 413, "R-API-BODY-SIZE", "header", "Content-Length");
    th_response_free(&r);
}

static void
test_request_id_echoed_or_generated(void **state)
{
    const char *mine[] = {"X-Request-Id: trace-42.a_b", NULL};
    const char *bad[] = {"X-Request-Id: two words\"", NULL};
    struct th_response r;
    char id[80];
    assert_int_equal(th_request(&server, "GET", "/healthz", mine, NULL, 0, &r), 0);
    assert_string_equal(th_header(&r, "X-Request-Id", id, sizeof id), "trace-42.a_b");
    th_response_free(&r);

    assert_int_equal(th_request(&server, "GET", "/nope", bad, NULL, 0, &r), 0);
    assert_non_null(th_header(&r, "X-Request-Id", id, sizeof id));
    assert_string_not_equal(id, "two words\"");
    cJSON *doc = th_json(&r);
    assert_string_equal(cJSON_GetObjectItem(doc, "request_id")->valuestring, id);
    cJSON_Delete(doc);
    th_response_free(&r);

    /* Two requests never share a generated id. */
    char first[80];
    assert_int_equal(th_request(&server, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    th_header(&r, "X-Request-Id", first, sizeof first);
    th_response_free(&r);
    assert_int_equal(th_request(&server, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    th_header(&r, "X-Request-Id", id, sizeof id);
    assert_string_not_equal(first, id);
    th_response_free(&r);
}

/* GET path answers the file rel of the source tree byte for byte, with content type ct. */
static void
assert_serves_file(const char *path, const char *rel, const char *ct_want)
{
    struct th_response r;
    assert_int_equal(th_request(&server, "GET", path, NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    char ct[64];
    assert_string_equal(th_header(&r, "Content-Type", ct, sizeof ct), ct_want);
    char file[1024];
    snprintf(file, sizeof file, "%s/%s", getenv("IDMAT_SOURCE_DIR"), rel);
    FILE *f = fopen(file, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    long len = ftell(f);
    rewind(f);
    char *want = calloc(1, (size_t)len + 1);
    assert_int_equal(fread(want, 1, (size_t)len, f), (size_t)len);
    fclose(f);
    assert_int_equal(r.body_len, (size_t)len);
    assert_memory_equal(r.body, want, (size_t)len);
    free(want);
    th_response_free(&r);
}

static void
test_openapi_served(void **state)
{
    assert_serves_file("/openapi.yaml", "openapi/openapi.yaml", "application/yaml");
    /* the schema the OpenAPI document's $refs point at, relative to /openapi.yaml */
    assert_serves_file("/material-index.schema.json", "openapi/material-index.schema.json",
                       "application/schema+json");
}

static void
test_access_log_has_request_id(void **state)
{
    const char *mine[] = {"X-Request-Id: find-me-in-the-log", NULL};
    struct th_response r;
    assert_int_equal(th_request(&server, "GET", "/v1?x=1", mine, NULL, 0, &r), 0);
    th_response_free(&r);
    bool found = th_log_wait(&server, "\"request_id\":\"find-me-in-the-log\"",
                             "\"path\":\"/v1?x=1\",\"status\":200", 5000);
    if (!found)
        th_dump_log(&server);
    assert_true(found);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_healthz_ok),
        cmocka_unit_test(test_root_links),
        cmocka_unit_test(test_unknown_path_is_404_problem),
        cmocka_unit_test(test_wrong_method_is_405_with_allow),
        cmocka_unit_test(test_options_lists_methods),
        cmocka_unit_test(test_head_matches_get),
        cmocka_unit_test(test_body_on_bodyless_route_is_413),
        cmocka_unit_test(test_oversized_content_length_refused_before_body),
        cmocka_unit_test(test_request_id_echoed_or_generated),
        cmocka_unit_test(test_openapi_served),
        cmocka_unit_test(test_access_log_has_request_id),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
