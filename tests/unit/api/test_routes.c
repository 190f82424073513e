/* The route table: matching, parameters, 404 against 405 with Allow, and that
 * openapi/openapi.yaml documents exactly the routes that exist. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <ctype.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "api.h"

struct match_case {
    const char *method;
    const char *path;
    enum api_match_result want;
    const char *pattern; /* for API_MATCH_OK */
    const char *allow;   /* for API_MATCH_BAD_METHOD */
};

static void
test_match_table(void **state)
{
    const struct match_case cases[] = {
        {"GET", "/healthz", API_MATCH_OK, "/healthz", NULL},
        {"HEAD", "/healthz", API_MATCH_OK, "/healthz", NULL},
        {"GET", "/v1", API_MATCH_OK, "/v1", NULL},
        {"POST", "/v1", API_MATCH_BAD_METHOD, NULL, "GET, HEAD, OPTIONS"},
        {"BREW", "/v1", API_MATCH_BAD_METHOD, NULL, "GET, HEAD, OPTIONS"},
        {"GET", "/v1/", API_MATCH_NOT_FOUND, NULL, NULL},
        {"GET", "/", API_MATCH_OK, "/", NULL}, /* the web catalog */
        {"GET", "/catalog/app.js", API_MATCH_OK, "/catalog/{asset}", NULL},
        {"GET", "/catalog/", API_MATCH_NOT_FOUND, NULL, NULL},
        {"GET", "/catalog/a/b", API_MATCH_NOT_FOUND, NULL, NULL},
        {"PUT", "/catalog/app.js", API_MATCH_BAD_METHOD, NULL, "GET, HEAD, OPTIONS"},
        {"GET", "", API_MATCH_NOT_FOUND, NULL, NULL},
        {"GET", "healthz", API_MATCH_NOT_FOUND, NULL, NULL},
        {"GET", "/healthz/", API_MATCH_NOT_FOUND, NULL, NULL},
        {"GET", "/HEALTHZ", API_MATCH_NOT_FOUND, NULL, NULL},
        {"GET", "/a/b/c/d/e/f/g/h/i/j/k/l/m/n/o/p/q/r/s", API_MATCH_NOT_FOUND, NULL, NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char path[256];
        snprintf(path, sizeof path, "%s", cases[i].path);
        struct api_match m;
        enum api_match_result got = api_route_match(api_method_of(cases[i].method), path, &m);
        if (got != cases[i].want)
            fail_msg("%s %s: got %d, want %d", cases[i].method, cases[i].path, got, cases[i].want);
        if (got == API_MATCH_OK)
            assert_string_equal(m.route->pattern, cases[i].pattern);
        if (got == API_MATCH_BAD_METHOD)
            assert_string_equal(m.allow, cases[i].allow);
    }
}

static char *
read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        fail_msg("cannot open %s", path);
    fseek(f, 0, SEEK_END);
    long len = ftell(f);
    rewind(f);
    char *text = calloc(1, (size_t)len + 1);
    if (fread(text, 1, (size_t)len, f) != (size_t)len)
        fail_msg("cannot read %s", path);
    fclose(f);
    return text;
}

/* Finds the operation `method` of path `pattern` under `paths:` of the OpenAPI text. The
 * document is indented by two spaces per level, which redocly's lint keeps honest. */
static bool
documented(const char *yaml, const char *pattern, const char *method)
{
    char key[256];
    snprintf(key, sizeof key, "\n  %s:\n", pattern);
    const char *at = strstr(yaml, key);
    if (at == NULL)
        return false;
    at += strlen(key);
    char op[32];
    snprintf(op, sizeof op, "    %s:", method);
    for (const char *line = at; *line != '\0';) {
        bool blank = line[0] == '\n'; /* inside a block scalar */
        if (!blank && (strncmp(line, "  ", 2) != 0 || (line[2] != ' ' && line[2] != '\n')))
            return false; /* the next path, or the end of paths */
        if (strncmp(line, op, strlen(op)) == 0)
            return true;
        const char *nl = strchr(line, '\n');
        if (nl == NULL)
            break;
        line = nl + 1;
    }
    return false;
}

static void
test_openapi_documents_every_route(void **state)
{
    const char *file = getenv("IDMAT_OPENAPI");
    assert_non_null(file);
    char *yaml = read_file(file);
    static const char *const lower[] = {"get", "head", "post", "put", "patch", "delete", "options"};
    size_t n;
    const struct api_route *routes = api_routes(&n);
    assert_true(n > 0);
    for (size_t i = 0; i < n; i++)
        if (!documented(yaml, routes[i].pattern, lower[routes[i].method]))
            fail_msg("openapi.yaml does not document %s %s", lower[routes[i].method],
                     routes[i].pattern);

    /* and documents nothing that does not exist */
    const char *paths = strstr(yaml, "\npaths:\n");
    assert_non_null(paths);
    for (const char *line = paths + 8; *line != '\0' && (line[0] == ' ' || line[0] == '\n');) {
        if (strncmp(line, "  /", 3) == 0) {
            char pattern[256];
            size_t len = strcspn(line + 2, ":\n");
            snprintf(pattern, sizeof pattern, "%.*s", (int)len, line + 2);
            bool exists = false;
            for (size_t i = 0; i < n; i++)
                exists = exists || strcmp(routes[i].pattern, pattern) == 0;
            if (!exists)
                fail_msg("openapi.yaml documents %s, which is not in the route table", pattern);
        }
        const char *nl = strchr(line, '\n');
        if (nl == NULL)
            break;
        line = nl + 1;
    }
    free(yaml);
}

static void
test_method_tokens(void **state)
{
    assert_int_equal(api_method_of("GET"), API_GET);
    assert_int_equal(api_method_of("PATCH"), API_PATCH);
    assert_int_equal(api_method_of("get"), API_METHOD_OTHER); /* methods are case-sensitive */
    assert_int_equal(api_method_of("TRACE"), API_METHOD_OTHER);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_match_table),
        cmocka_unit_test(test_openapi_documents_every_route),
        cmocka_unit_test(test_method_tokens),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
