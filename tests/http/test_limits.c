/*
 * Limits a client runs into on the JSON routes: --max-json-bytes (413 before the body is read
 * when Content-Length declares too much, 413 once a chunked body grows past it; a body at the
 * limit is taken), and a database that stays locked past --busy-timeout (503 with Retry-After,
 * reads unaffected). The lock is taken with SQLite directly, as another process would.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include <sqlite3.h>

#include "fixtures.h"
#include "harness.h"

#define LIMIT 2048

static struct th_server server;

static int
start(void **state)
{
    const char *extra[] = {"--max-json-bytes", "2048", "--busy-timeout", "50", NULL};
    th_group_start(state, &server, extra);
    tf_project(&server, "Lim");
    return 0;
}

/* A valid material document of exactly size bytes: white space pads it. */
static char *
material_of_size(size_t size)
{
    const char *doc = "{\"Alpha\":0.5}";
    char *out = malloc(size + 1);
    memset(out, ' ', size);
    memcpy(out, doc, strlen(doc));
    out[size] = '\0';
    return out;
}

static long
put(const char *path, const char *body, bool chunked, struct th_response *r)
{
    const char *hdrs[] = {"Content-Type: application/json",
                          chunked ? "Transfer-Encoding: chunked" : NULL, NULL};
    assert_int_equal(th_request(&server, "PUT", path, hdrs, body, strlen(body), r), 0);
    return r->status;
}

static void
test_json_body_limit(void **state)
{
    const struct {
        size_t size;
        bool chunked;
        long status;
        const char *header; /* the header the 413 names */
    } cases[] = {
        {5000, false, 413, "Content-Length"},
        {LIMIT + 1, false, 413, "Content-Length"},
        {5000, true, 413, "Transfer-Encoding"},
        {LIMIT + 1, true, 413, "Transfer-Encoding"},
        {LIMIT, false, 201, NULL},
        {LIMIT, true, 201, NULL},
        {100, true, 201, NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char path[96];
        snprintf(path, sizeof path, "/v1/projects/Lim/materials/Body%zu", i);
        char *body = material_of_size(cases[i].size);
        struct th_response r;
        if (put(path, body, cases[i].chunked, &r) != cases[i].status)
            fail_msg("case %zu: %zu bytes%s: status %ld, want %ld: %s", i, cases[i].size,
                     cases[i].chunked ? " chunked" : "", r.status, cases[i].status, r.body);
        if (cases[i].header != NULL) {
            th_assert_problem(&r, 413, "R-API-BODY-SIZE", "header", cases[i].header);
            th_response_free(&r);
            tf_call(&server, "GET", path, NULL, NULL, 404, NULL); /* nothing was stored */
        } else {
            th_response_free(&r);
            tf_call(&server, "GET", path, NULL, NULL, 200, NULL);
        }
        free(body);
    }
    /* every JSON route has the limit; a route without a body takes none at all */
    char *big = material_of_size(5000);
    const char *routes[][2] = {{"POST", "/v1/projects"},
                               {"PATCH", "/v1/projects/Lim"},
                               {"PUT", "/v1/projects/Lim/index"},
                               {"PATCH", "/v1/projects/Lim/materials/Body4"},
                               {"DELETE", "/v1/projects/Lim/materials/Body4"}};
    const char *hdrs[] = {"Content-Type: application/json", NULL};
    for (size_t i = 0; i < sizeof routes / sizeof routes[0]; i++) {
        struct th_response r;
        assert_int_equal(th_request(&server, routes[i][0], routes[i][1], hdrs, big, 5000, &r), 0);
        th_assert_problem(&r, 413, "R-API-BODY-SIZE", "header", "Content-Length");
        th_response_free(&r);
    }
    free(big);
    tf_call(&server, "GET", "/v1/projects/Lim/materials/Body4", NULL, NULL, 200, NULL);
    /* and the server goes on answering */
    tf_call(&server, "GET", "/healthz", NULL, NULL, 200, NULL);
}

static void
test_busy_database_is_503_with_retry_after(void **state)
{
    th_require_local_store("holds SQLite's write lock from outside the server");
    char path[320];
    snprintf(path, sizeof path, "%s/idmat.db", server.data_dir);
    sqlite3 *db = NULL;
    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READWRITE, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_exec(db, "BEGIN IMMEDIATE", NULL, NULL, NULL), SQLITE_OK);

    struct th_response r;
    tf_call(&server, "PUT", "/v1/projects/Lim/textures/Locked", "{}", NULL, 503, &r);
    th_assert_problem(&r, 503, NULL, NULL, NULL);
    char retry[16];
    assert_non_null(th_header(&r, "Retry-After", retry, sizeof retry));
    assert_true(atoi(retry) >= 1);
    th_response_free(&r);
    /* reads do not wait for the writer */
    tf_call(&server, "GET", "/v1/projects/Lim", NULL, NULL, 200, NULL);
    tf_call(&server, "GET", "/v1/projects/Lim/index", NULL, NULL, 200, NULL);

    assert_int_equal(sqlite3_exec(db, "ROLLBACK", NULL, NULL, NULL), SQLITE_OK);
    sqlite3_close(db);
    tf_call(&server, "PUT", "/v1/projects/Lim/textures/Locked", "{}", NULL, 201, NULL);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_json_body_limit),
        cmocka_unit_test(test_busy_database_is_503_with_retry_after),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
