/* The web catalog's static files (api/catalog.c): what a browser gets at / and /catalog/{asset}
 * from the binary: types, strong ETags and 304s, the Content-Security-Policy, and 404 for any
 * name the bundle does not have (never a file of the disk). */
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

/* GET path anonymously (a browser loading the page sends no token), asserting 200 and type. */
static void
get_asset(const char *path, const char *type, struct th_response *r)
{
    assert_int_equal(th_request_as(&server, NULL, "GET", path, NULL, NULL, 0, r), 0);
    if (r->status != 200)
        fail_msg("GET %s: %ld %s", path, r->status, r->body);
    char buf[128];
    assert_non_null(th_header(r, "Content-Type", buf, sizeof buf));
    assert_string_equal(buf, type);
    assert_true(r->body_len > 0);
}

static void
test_page_loads_only_its_own_scripts(void **state)
{
    struct th_response r;
    get_asset("/", "text/html; charset=utf-8", &r);
    assert_non_null(strstr(r.body, "<script type=\"module\" src=\"/catalog/app.js\">"));
    /* no inline script: every <script carries a src */
    for (const char *p = strstr(r.body, "<script"); p != NULL; p = strstr(p + 1, "<script")) {
        const char *end = strchr(p, '>');
        assert_non_null(end);
        char tag[256];
        snprintf(tag, sizeof tag, "%.*s", (int)(end - p), p);
        assert_non_null(strstr(tag, " src=\"/catalog/"));
    }
    char csp[512], buf[128];
    assert_non_null(th_header(&r, "Content-Security-Policy", csp, sizeof csp));
    assert_non_null(strstr(csp, "default-src 'self'"));
    assert_non_null(strstr(csp, "script-src 'self'"));
    assert_null(strstr(csp, "unsafe"));
    assert_null(strstr(csp, "http"));
    assert_string_equal(th_header(&r, "X-Content-Type-Options", buf, sizeof buf), "nosniff");
    assert_non_null(th_header(&r, "Cache-Control", buf, sizeof buf));
    assert_non_null(strstr(buf, "no-cache"));
    th_response_free(&r);
}

static void
test_assets_have_their_types(void **state)
{
    struct th_response r;
    get_asset("/catalog/app.js", "text/javascript; charset=utf-8", &r);
    /* the bundle carries three.js's glTF loader, with the extensions the export writes */
    assert_non_null(strstr(r.body, "KHR_texture_transform"));
    assert_non_null(strstr(r.body, "KHR_materials_sheen"));
    th_response_free(&r);
    get_asset("/catalog/app.css", "text/css; charset=utf-8", &r);
    th_response_free(&r);
    get_asset("/catalog/favicon.svg", "image/svg+xml", &r);
    assert_non_null(strstr(r.body, "<svg"));
    th_response_free(&r);
}

static void
test_strong_etag_revalidates_with_304(void **state)
{
    struct th_response r;
    get_asset("/catalog/app.js", "text/javascript; charset=utf-8", &r);
    char etag[128], line[160];
    assert_non_null(th_header(&r, "ETag", etag, sizeof etag));
    assert_true(etag[0] == '"'); /* strong: no W/ */
    size_t len = r.body_len;
    th_response_free(&r);

    snprintf(line, sizeof line, "If-None-Match: %s", etag);
    const char *hdrs[] = {line, NULL};
    assert_int_equal(th_request_as(&server, NULL, "GET", "/catalog/app.js", hdrs, NULL, 0, &r), 0);
    assert_int_equal(r.status, 304);
    assert_int_equal(r.body_len, 0);
    char again[128];
    assert_string_equal(th_header(&r, "ETag", again, sizeof again), etag);
    th_response_free(&r);

    const char *other[] = {"If-None-Match: \"something-else\"", NULL};
    assert_int_equal(th_request_as(&server, NULL, "GET", "/catalog/app.js", other, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    assert_int_equal(r.body_len, len);
    th_response_free(&r);

    /* another file has another tag */
    get_asset("/catalog/app.css", "text/css; charset=utf-8", &r);
    assert_string_not_equal(th_header(&r, "ETag", again, sizeof again), etag);
    th_response_free(&r);
}

static void
test_unknown_names_are_404_never_a_file(void **state)
{
    const char *paths[] = {"/catalog/nope.js", "/catalog/..%2Fopenapi.yaml",
                           "/catalog/%2e%2e",  "/catalog/app.js%2F..%2F..%2Fetc%2Fpasswd",
                           "/catalog/APP.JS",  "/catalog/",
                           "/catalog",         "/index.html"};
    for (size_t i = 0; i < sizeof paths / sizeof paths[0]; i++) {
        struct th_response r;
        assert_int_equal(th_request_as(&server, NULL, "GET", paths[i], NULL, NULL, 0, &r), 0);
        if (r.status != 404)
            fail_msg("GET %s: %ld, want 404", paths[i], r.status);
        th_assert_problem(&r, 404, "R-API-ROUTE", NULL, NULL);
        th_response_free(&r);
    }
}

static void
test_catalog_takes_no_writes(void **state)
{
    struct th_response r;
    assert_int_equal(th_request(&server, "PUT", "/catalog/app.js", NULL, "x", 1, &r), 0);
    assert_int_equal(r.status, 405);
    char allow[64];
    assert_string_equal(th_header(&r, "Allow", allow, sizeof allow), "GET, HEAD, OPTIONS");
    th_response_free(&r);
    /* HEAD: the headers of the GET, no body */
    assert_int_equal(th_request_as(&server, NULL, "HEAD", "/", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    assert_int_equal(r.body_len, 0);
    assert_non_null(th_header(&r, "ETag", allow, sizeof allow));
    th_response_free(&r);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_page_loads_only_its_own_scripts),
        cmocka_unit_test(test_assets_have_their_types),
        cmocka_unit_test(test_strong_etag_revalidates_with_304),
        cmocka_unit_test(test_unknown_names_are_404_never_a_file),
        cmocka_unit_test(test_catalog_takes_no_writes),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
