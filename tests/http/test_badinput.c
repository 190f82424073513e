/*
 * The bad-input suite (ctest labels http, hostile): every route of api/routes.c times every
 * hostile input that applies to it — names that climb out of their directory or are not UTF-8,
 * %00 in the path and the query, overlong targets and headers, a body where the route takes
 * none or one larger than its limit, malformed and deeply nested JSON, 10 MB strings,
 * duplicate members, invalid UTF-8, numbers past a double, NaN and Infinity, wrong content
 * types (a charset other than UTF-8, a Content-Encoding), the image bombs of gen.c and the
 * hostile archives of dataset_util.h, a bad value of each route's own query parameters and
 * headers (If-Match, Range). Every answer must be the 4xx problem named in the table
 * (status, Content-Type application/problem+json, a JSON body whose `status` is the HTTP
 * status, with `type`, and the rule and where it is), and the server must answer normal
 * requests after each route's group. The bound on time is the client's: a request that gets
 * no answer within the harness's 60 s fails. The bound on memory is the daemon's peak RSS
 * (VmHWM) after the whole table.
 *
 * The table has one row per route; test_every_route_has_a_row compares it with api_routes(),
 * so a route added without a row fails here.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "api.h" /* api_routes(): only to check that the table has a row for every route */
#include "dataset_util.h"
#include "gen.h"
#include "harness.h"

#define PROJ "/v1/projects/B"

/* The limits the server runs with: a 10 MB string fits in a JSON body, 13 MB do not; the
 * archive limits are those the hostile archives of dataset_util.h are built against. */
#define MAX_JSON_NODES 100000L
static const char *const server_args[] = {"--max-json-bytes",
                                          "12582912",
                                          "--max-json-nodes",
                                          "100000",
                                          "--max-archive-entries",
                                          "50",
                                          "--max-archive-bytes",
                                          "30000000",
                                          NULL};

/* The daemon's peak RSS after the whole table, in KiB. The largest bodies are 10 MB strings
 * and a 31 MB archive (streamed to a file); the design's goal is 8 x a body plus a constant.
 * Measured: 70 to 100 MiB (glibc's per-thread arenas keep what the JSON workers freed), 330 MiB
 * under AddressSanitizer, where freed memory waits in its quarantine and every byte has a
 * shadow. */
#if defined(__SANITIZE_ADDRESS__)
#define MAX_HWM_KIB (512L * 1024)
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MAX_HWM_KIB (512L * 1024)
#endif
#endif
#ifndef MAX_HWM_KIB
#define MAX_HWM_KIB (160L * 1024)
#endif

static struct th_server server;

/* ---- the route table -------------------------------------------------------------------- */

/* A query of the route's own that is bad, and the parameter the 400 must name. */
struct bad_query {
    const char *query; /* "limit=NaN": appended with ? */
    long status;
    const char *rule;
    const char *param;
};

/* What a large string does to a JSON route: the member it is put in and the answer. */
struct big_string {
    const char *doc; /* the document; the 10 MB string goes where its "@" is */
    long status;
    const char *rule;
    const char *pointer;
};

/* A header of the route's own with a value that cannot be met, and the answer. */
struct bad_header {
    const char *header; /* "Range: ..." */
    long status;
    const char *rule;
    const char *name; /* the header the problem names */
};

enum stream { S_NONE, S_IMAGE, S_ARCHIVE };

struct route_row {
    const char *method;
    const char *pattern; /* exactly as api/routes.c has it */
    const char *path;    /* a concrete path of it on the fixtures */
    /* The answer to a name that is not one (the last {param} of the path replaced by "..",
     * then by invalid UTF-8): where a PUT would create it, 422; elsewhere 404. */
    long name_status;
    const char *name_rule;
    struct bad_query query;   /* .query NULL: the route takes no query of its own */
    struct big_string big;    /* JSON routes */
    enum stream stream;       /* streamed-body routes */
    struct bad_header header; /* .header NULL: none */
};

#define NAME404 404, "R-NAME-1"
#define NAME422 422, "R-NAME-1"
#define NOTFOUND 404, "R-API-NOT-FOUND"
#define NOPARAM 0, NULL
#define IF_MATCH_BAD                                                                               \
    {                                                                                              \
        "If-Match: \"%FF\", W/\"\", garbage", 412, "R-API-PRECONDITION", "If-Match"                \
    }
#define LIMIT_NAN                                                                                  \
    {                                                                                              \
        "limit=NaN", 400, "R-API-QUERY", "limit"                                                   \
    }
#define CURSOR_BAD                                                                                 \
    {                                                                                              \
        "cursor=%FF%FE", 400, "R-API-QUERY", "cursor"                                              \
    }
#define ENTITY_BIG                                                                                 \
    {                                                                                              \
        "{\"Extensions\":{\"com.example\":\"@\"}}", 413, "R-API-ENTITY-SIZE", ""                   \
    }

/* clang-format off */
#define ENTITY_ROWS(kind, name)                                                                    \
    {"GET", "/v1/projects/{project}/" kind, PROJ "/" kind, NAME404, CURSOR_BAD},                   \
    {"GET", "/v1/projects/{project}/" kind "/{name}", PROJ "/" kind "/" name, NAME404},            \
    {"PUT", "/v1/projects/{project}/" kind "/{name}", PROJ "/" kind "/" name, NAME422,             \
     .big = ENTITY_BIG, .header = IF_MATCH_BAD},                                                    \
    {"PATCH", "/v1/projects/{project}/" kind "/{name}", PROJ "/" kind "/" name, NAME404,           \
     .big = ENTITY_BIG, .header = IF_MATCH_BAD},                                                    \
    {"DELETE", "/v1/projects/{project}/" kind "/{name}", PROJ "/" kind "/" name, NAME404,          \
     .header = IF_MATCH_BAD}

static const struct route_row rows[] = {
    {"GET", "/healthz", "/healthz", NOPARAM},
    {"GET", "/openapi.yaml", "/openapi.yaml", NOPARAM},
    {"GET", "/material-index.schema.json", "/material-index.schema.json", NOPARAM},
    {"GET", "/v1", "/v1", NOPARAM},
    {"GET", "/", "/", NOPARAM},
    {"GET", "/catalog/{asset}", "/catalog/app.js", NOPARAM},
    {"GET", "/metrics", "/metrics", NOPARAM},
    {"GET", "/v1/projects", "/v1/projects", NOPARAM, LIMIT_NAN},
    {"GET", "/v1/materials", "/v1/materials", NOPARAM,
     {"rou_max=Infinity", 400, "R-API-QUERY", "rou_max"}},
    {"POST", "/v1/projects", "/v1/projects", NOPARAM,
     .big = {"{\"Name\":\"Big\",\"Title\":\"@\"}", 422, "R-API-SCHEMA", "/Title"}},
    {"GET", "/v1/projects/{project}", PROJ, NAME404},
    {"PATCH", "/v1/projects/{project}", PROJ, NAME404,
     .big = {"{\"Title\":\"@\"}", 422, "R-API-SCHEMA", "/Title"}},
    {"DELETE", "/v1/projects/{project}", "/v1/projects/Doomed", NAME404},
    {"GET", "/v1/projects/{project}/index", PROJ "/index", NAME404},
    {"PUT", "/v1/projects/{project}/index", PROJ "/index", NAME404,
     .big = {"{\"Version\":\"1.2\",\"Extensions\":{\"com.example\":\"@\"}}", 413,
             "R-API-ENTITY-SIZE", "/Extensions"}},
    {"GET", "/v1/projects/{project}/changes", PROJ "/changes", NAME404,
     {"since=NaN", 400, "R-API-QUERY", "since"}},
    {"GET", "/v1/projects/{project}/dataset", PROJ "/dataset", NAME404,
     {"res=..%2F..%2Fetc", 400, "R-API-QUERY", "res"}},
    {"PUT", "/v1/projects/{project}/dataset", PROJ "/dataset", NAME404,
     {"mode=..%2F", 400, "R-API-QUERY", "mode"}, .stream = S_ARCHIVE},
    {"GET", "/v1/projects/{project}/imports/{id}", PROJ "/imports/1", NOTFOUND},
    {"GET", "/v1/tokens", "/v1/tokens", NOPARAM},
    {"POST", "/v1/tokens", "/v1/tokens", NOPARAM,
     .big = {"{\"scope\":\"read\",\"name\":\"@\"}", 422, "R-API-SCHEMA", "/name"}},
    {"GET", "/v1/tokens/{id}", "/v1/tokens/1", NOTFOUND},
    {"DELETE", "/v1/tokens/{id}", "/v1/tokens/2", NOTFOUND},
    {"GET", "/v1/projects/{project}/textures/{name}/images", PROJ "/textures/Grain/images",
     NAME404},
    {"GET", "/v1/projects/{project}/textures/{name}/images/{file}",
     PROJ "/textures/Grain/images/diffuse_std.png", 404, "R-TEX-5",
     {"v=%FF", 404, "R-API-VERSION", "v"},
     .header = {"Range: bytes=99999999999999999999-", 416, "R-API-RANGE", "Range"}},
    {"PUT", "/v1/projects/{project}/textures/{name}/images/{file}",
     PROJ "/textures/Grain/images/diffuse_std.png", 422, "R-TEX-5", .stream = S_IMAGE},
    {"DELETE", "/v1/projects/{project}/textures/{name}/images/{file}",
     PROJ "/textures/Grain/images/diffuse_high.png", 404, "R-TEX-5"},
    ENTITY_ROWS("materials", "Oak"),
    {"GET", "/v1/projects/{project}/materials/{name}/resolved", PROJ "/materials/Oak/resolved",
     NAME404, {"res=..%2F", 400, "R-API-QUERY", "res"}},
    {"GET", "/v1/projects/{project}/materials/{name}/gltf", PROJ "/materials/Oak/gltf", NAME404,
     {"patch=NaN,Infinity", 400, "R-API-QUERY", "patch"}},
    {"GET", "/v1/projects/{project}/materials/{name}/images/{image}",
     PROJ "/materials/Oak/images/diffuse_alpha_std.png", 404, "R-API-NOT-FOUND",
     {"res=1e999", 400, "R-API-QUERY", "res"}},
    ENTITY_ROWS("metamaterials", "Wood"),
    ENTITY_ROWS("mappings", "Plank"),
    ENTITY_ROWS("textures", "Grain"),
};
/* clang-format on */
#define N_ROWS (sizeof rows / sizeof rows[0])

/* The route of api/routes.c a row stands for; fails the test when there is none. */
static const struct api_route *
route_of(const struct route_row *row)
{
    size_t n;
    const struct api_route *routes = api_routes(&n);
    for (size_t i = 0; i < n; i++)
        if (strcmp(api_method_name(routes[i].method), row->method) == 0 &&
            strcmp(routes[i].pattern, row->pattern) == 0)
            return &routes[i];
    fail_msg("the table's %s %s is no route of api/routes.c", row->method, row->pattern);
    return NULL;
}

/* ---- requests and what every answer must be ----------------------------------------------- */

/* Asserts that r is the problem want: status, media type, a JSON body with type and the same
 * status, and (rule not NULL) an error of rule at location = where (location NULL: anywhere). */
static void
expect(const char *what, const struct th_response *r, long status, const char *rule,
       const char *location, const char *where)
{
    if (r->status < 400 || r->status > 499 || r->status != status)
        fail_msg("%s: %ld, want %ld %s: %.400s", what, r->status, status, rule ? rule : "",
                 r->body);
    th_assert_problem(r, status, rule, location, where);
}

/* One request through the harness (recorded for the contract check); the answer into *r. A
 * request that gets no answer within the client's timeout fails here. */
static void
ask(const char *what, const char *method, const char *path, const char *const *headers,
    const char *body, size_t len, struct th_response *r)
{
    if (th_request(&server, method, path, headers, body, len, r) != 0)
        fail_msg("%s: %s %.200s: no answer within the client's timeout", what, method, path);
}

/* A request written to the socket as it is (what libcurl would not send: a head declaring a
 * body that never comes); the answer up to the server's close, or 60 s (600 under a daemon
 * wrapper, as the harness's own requests), parsed into *r. */
static void
ask_raw(const char *what, const char *raw, size_t len, struct th_response *r)
{
    bool closed;
    char *answer = th_raw_exchange(&server, raw, len, th_wrapped() ? 600000 : 60000, &closed);
    if (strncmp(answer, "HTTP/1.", 7) != 0)
        fail_msg("%s: no HTTP answer within the client's timeout: %.200s", what, answer);
    th_raw_response(answer, r);
    free(answer);
}

/* The server still serves: the health check and a read of the fixture project. */
static void
assert_serving(const char *after)
{
    static const char *const paths[] = {"/healthz", PROJ "/materials/Oak"};
    for (size_t i = 0; i < sizeof paths / sizeof paths[0]; i++) {
        struct th_response r;
        if (th_request(&server, "GET", paths[i], NULL, NULL, 0, &r) != 0 || r.status != 200)
            fail_msg("after %s: GET %s is %ld, not 200", after, paths[i], r.status);
        th_response_free(&r);
    }
}

/* The path with its last {param} segment replaced by seg (malloc'd). */
static char *
with_last_param(const struct route_row *row, const char *seg)
{
    /* the index of the pattern's last {param} segment is that of the path's */
    int idx = -1, n = 0;
    for (const char *p = row->pattern; (p = strchr(p, '/')) != NULL; p++, n++)
        if (p[1] == '{')
            idx = n;
    if (idx < 0)
        return NULL;
    char *out = malloc(strlen(row->path) + strlen(seg) + 1);
    assert_non_null(out);
    const char *p = row->path;
    for (int i = 0; i <= idx; i++)
        p = strchr(p + (i ? 1 : 0), '/');
    size_t head = (size_t)(p - row->path) + 1;
    memcpy(out, row->path, head);
    const char *tail = strchr(p + 1, '/');
    sprintf(out + head, "%s%s", seg, tail ? tail : "");
    return out;
}

/* ---- the hostile inputs ------------------------------------------------------------------- */

static char *big_string; /* 10 MB of 'a' */

static char *
repeat(const char *unit, size_t times, const char *prefix, const char *suffix)
{
    size_t u = strlen(unit), pl = strlen(prefix), sl = strlen(suffix);
    char *out = malloc(pl + u * times + sl + 1);
    assert_non_null(out);
    memcpy(out, prefix, pl);
    for (size_t i = 0; i < times; i++)
        memcpy(out + pl + i * u, unit, u);
    memcpy(out + pl + u * times, suffix, sl + 1);
    return out;
}

/* The row's request with suffix appended to its path (a query, %00), expecting a problem. */
static void
target_case(const struct route_row *row, const char *suffix, const char *label, long status,
            const char *rule, const char *location, const char *where)
{
    char what[256];
    struct th_response r;
    char *path = malloc(strlen(row->path) + strlen(suffix) + 1);
    assert_non_null(path);
    sprintf(path, "%s%s", row->path, suffix);
    snprintf(what, sizeof what, "%s %s: %s", row->method, row->pattern, label);
    ask(what, row->method, path, NULL, NULL, 0, &r);
    expect(what, &r, status, rule, location, where);
    th_response_free(&r);
    free(path);
}

/* Faults of the request target and head, for every route. */
static void
target_faults(const struct route_row *row)
{
    char what[256], *path;
    struct th_response r;
    const char *m = row->method;

    /* %00 in the path would cut a name at the NUL; in a query argument, even one the route
     * does not read, it is refused too */
    target_case(row, "%00", "%00 in the path", 400, "R-API-PATH", "path", NULL);
    target_case(row, "?x=a%00b", "%00 in the query", 400, "R-API-QUERY", "query", "x");

    /* a target over 8 KiB, and one of 66 query arguments */
    char *pad = repeat("a", 9000, "?pad=", "");
    target_case(row, pad, "a 9 KB target", 414, "R-API-URI-LENGTH", "path", "");
    free(pad);
    pad = repeat("&a=b", 65, "?z=1", "");
    target_case(row, pad, "66 query arguments", 414, "R-API-URI-LENGTH", "path", "");
    free(pad);

    /* a 20 KB header, and 400 of 100 bytes (47 KB of head) */
    char *big = repeat("a", 20000, "X-Filler: ", "");
    const char *one[] = {big, NULL};
    snprintf(what, sizeof what, "%s %s: a 20 KB header", m, row->pattern);
    ask(what, m, row->path, one, NULL, 0, &r);
    expect(what, &r, 431, "R-API-HEADER-SIZE", "header", "X-Filler");
    th_response_free(&r);
    free(big);
    static char many_store[400][128];
    static const char *many[401];
    for (int i = 0; i < 400; i++) {
        snprintf(many_store[i], sizeof many_store[i], "X-Filler-%04d: %0100d", i, 0);
        many[i] = many_store[i];
    }
    many[400] = NULL;
    snprintf(what, sizeof what, "%s %s: 400 headers", m, row->pattern);
    ask(what, m, row->path, many, NULL, 0, &r);
    expect(what, &r, 431, "R-API-HEADER-SIZE", "header", NULL);
    th_response_free(&r);

    /* names that are none: a climb out of the directory, "..", invalid UTF-8 */
    if (row->name_rule != NULL) {
        static const char *const segs[] = {"..%2F..%2Fetc%2Fpasswd", "%2e%2e", "%FF%FE"};
        for (size_t i = 0; i < sizeof segs / sizeof segs[0]; i++) {
            path = with_last_param(row, segs[i]);
            assert_non_null(path);
            snprintf(what, sizeof what, "%s %s: name %s", m, row->pattern, segs[i]);
            const char *json[] = {"Content-Type: application/json", NULL};
            bool body = strcmp(m, "PUT") == 0 || strcmp(m, "PATCH") == 0;
            ask(what, m, path, body && row->stream == S_NONE ? json : NULL, body ? "{}" : NULL,
                body ? 2 : 0, &r);
            if (i == 0) /* the %2F are path separators once decoded: no route has so many */
                expect(what, &r, 404, "R-API-ROUTE", "path", NULL);
            else
                expect(what, &r, row->name_status, row->name_rule, "path", NULL);
            th_response_free(&r);
            free(path);
        }
    }

    /* a bad value of the route's own query parameter */
    if (row->query.query != NULL) {
        path = malloc(strlen(row->path) + strlen(row->query.query) + 2);
        sprintf(path, "%s?%s", row->path, row->query.query);
        snprintf(what, sizeof what, "%s %s: ?%s", m, row->pattern, row->query.query);
        ask(what, m, path, NULL, strcmp(m, "PUT") == 0 ? "x" : NULL, strcmp(m, "PUT") == 0, &r);
        expect(what, &r, row->query.status, row->query.rule, "query", row->query.param);
        th_response_free(&r);
        free(path);
    }
}

/* A header value of the route's own that cannot be met (the request otherwise a good one). */
static void
header_fault(const struct route_row *row)
{
    char what[256];
    struct th_response r;
    const char *h[] = {row->header.header, "Content-Type: application/json", NULL};
    bool body = strcmp(row->method, "PUT") == 0 || strcmp(row->method, "PATCH") == 0;
    snprintf(what, sizeof what, "%s %s: %s", row->method, row->pattern, row->header.header);
    ask(what, row->method, row->path, h, body ? "{}" : NULL, body ? 2 : 0, &r);
    expect(what, &r, row->header.status, row->header.rule, "header", row->header.name);
    th_response_free(&r);
}

/* A body where the route takes none: refused from Content-Length. */
static void
no_body_faults(const struct route_row *row)
{
    char what[256];
    struct th_response r;
    const char *text[] = {"Content-Type: text/plain", NULL};
    snprintf(what, sizeof what, "%s %s: a body", row->method, row->pattern);
    ask(what, row->method, row->path, text, "hello", 5, &r);
    expect(what, &r, 413, "R-API-BODY-SIZE", "header", "Content-Length");
    th_response_free(&r);
}

/* A body in a content coding, which no route decodes: refused from the header. */
static void
encoded_body_fault(const struct route_row *row, const char *type, const char *body, size_t len)
{
    char what[256], ct[128];
    struct th_response r;
    snprintf(ct, sizeof ct, "Content-Type: %s", type);
    const char *h[] = {ct, "Content-Encoding: gzip", NULL};
    snprintf(what, sizeof what, "%s %s: Content-Encoding: gzip", row->method, row->pattern);
    ask(what, row->method, row->path, h, body, len, &r);
    expect(what, &r, 415, "R-API-MEDIA-TYPE", "header", "Content-Encoding");
    th_response_free(&r);
}

/* A body larger than the route's limit, declared in the head and never sent. */
static void
over_limit_fault(const struct route_row *row, const char *type)
{
    char what[256], raw[1024];
    struct th_response r;
    int n = snprintf(raw, sizeof raw,
                     "%s %s HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer %s\r\n"
                     "Content-Type: %s\r\nContent-Length: 999999999999\r\n\r\n",
                     row->method, row->path, server.token, type);
    snprintf(what, sizeof what, "%s %s: a 1 TB body", row->method, row->pattern);
    ask_raw(what, raw, (size_t)n, &r);
    expect(what, &r, 413, "R-API-BODY-SIZE", "header", "Content-Length");
    th_response_free(&r);
}

struct json_fault {
    const char *what;
    const char *body; /* NULL: made below */
    long status;
    const char *rule;
    const char *pointer; /* NULL: not checked */
};

static const struct json_fault json_faults[] = {
    {"malformed", "{\"Title\":", 400, "R-API-JSON", "/Title"},
    {"cut in a string", "{\"Title\":\"abc", 400, "R-API-JSON", "/Title"},
    {"NaN", "{\"Title\":NaN}", 400, "R-API-JSON", "/Title"},
    {"Infinity", "{\"Title\":-Infinity}", 400, "R-API-JSON", "/Title"},
    {"a number past a double", "{\"Title\":1e999}", 422, "R-API-JSON-NUMBER", "/Title"},
    {"a 400-digit number", NULL, 422, "R-API-JSON-NUMBER", "/Title"},
    {"a member twice", "{\"Title\":\"x\",\"Title\":\"y\"}", 422, "R-API-JSON-DUPLICATE", "/Title"},
    {"invalid UTF-8", "{\"Title\":\"\xff\xfe\"}", 400, "R-API-JSON-UTF8", "/Title"},
    {"an overlong UTF-8 form", "{\"Title\":\"\xc0\xaf\"}", 400, "R-API-JSON-UTF8", "/Title"},
    {"a lone surrogate", "{\"Title\":\"\\ud800\"}", 400, "R-API-JSON-UTF8", "/Title"},
    {"a NUL", "{\"Title\":\"a\\u0000b\"}", 422, "R-API-JSON-NUL", "/Title"},
    {"100000 levels of arrays", NULL, 422, "R-API-JSON-DEPTH", NULL},
    {"100000 levels of objects", NULL, 422, "R-API-JSON-DEPTH", NULL},
    {"more values than --max-json-nodes", NULL, 413, "R-API-JSON-NODES", NULL},
    {"no body", "", 400, "R-API-JSON", ""},
};

static char *
json_fault_body(size_t i)
{
    switch (i) {
    case 5:
        return repeat("9", 400, "{\"Title\":", "}");
    case 11:
        return repeat("[", 100000, "", "");
    case 12:
        return repeat("{\"a\":", 100000, "", "");
    case 13:
        return repeat("0,", (size_t)MAX_JSON_NODES + 10, "[", "0]");
    default:
        return strdup(json_faults[i].body);
    }
}

static void
json_body_faults(const struct route_row *row)
{
    char what[256];
    struct th_response r;
    const char *json[] = {"Content-Type: application/json", NULL};
    for (size_t i = 0; i < sizeof json_faults / sizeof json_faults[0]; i++) {
        const struct json_fault *f = &json_faults[i];
        char *body = json_fault_body(i);
        snprintf(what, sizeof what, "%s %s: %s", row->method, row->pattern, f->what);
        ask(what, row->method, row->path, json, body, strlen(body), &r);
        expect(what, &r, f->status, f->rule, f->pointer ? "pointer" : NULL, f->pointer);
        th_response_free(&r);
        free(body);
    }

    /* a 10 MB string where the route reads one */
    const char *at = strchr(row->big.doc, '@');
    assert_non_null(at);
    size_t head = (size_t)(at - row->big.doc);
    char *body = malloc(strlen(row->big.doc) + strlen(big_string));
    assert_non_null(body);
    memcpy(body, row->big.doc, head);
    sprintf(body + head, "%s%s", big_string, at + 1);
    snprintf(what, sizeof what, "%s %s: a 10 MB string", row->method, row->pattern);
    ask(what, row->method, row->path, json, body, strlen(body), &r);
    expect(what, &r, row->big.status, row->big.rule, "pointer", row->big.pointer);
    th_response_free(&r);
    free(body);

    /* content types that are not JSON */
    static const char *const types[] = {"Content-Type: text/html",
                                        "Content-Type: application/x-www-form-urlencoded",
                                        "Content-Type: multipart/form-data; boundary=x",
                                        "Content-Type: application/jsonx",
                                        "Content-Type: application/json; charset=iso-8859-1",
                                        NULL};
    for (size_t i = 0; types[i] != NULL; i++) {
        const char *h[] = {types[i], NULL};
        snprintf(what, sizeof what, "%s %s: %s", row->method, row->pattern, types[i]);
        ask(what, row->method, row->path, h, "{}", 2, &r);
        expect(what, &r, 415, "R-API-MEDIA-TYPE", "header", "Content-Type");
        th_response_free(&r);
    }
    encoded_body_fault(row, "application/json", "{}", 2);
    over_limit_fault(row, "application/json");
}

/* The image bombs of gen.c that are refused (the accepted ones are test_hostile_images'). */
static void
image_faults(const struct route_row *row)
{
    static const struct {
        const char *what;
        const char *file;
        long status;
        const char *rule;
    } bombs[] = {
        {"PNG with 5000 tEXt chunks", "diffuse_std.png", 422, "R-API-IMAGE-METADATA"},
        {"PNG whose IDAT stream goes on for 64 MB", "diffuse_std.png", 422, "R-TEX-1"},
        {"PNG header claiming 100000 x 100000", "diffuse_std.png", 422, "R-API-IMAGE-SIZE"},
        {"JPEG with 3000 APP2 segments", "diffuse_std.jpg", 422, "R-API-IMAGE-METADATA"},
        {"WebP whose VP8L header claims 8000 x 8000", "diffuse_std.webp", 422, "R-TEX-1"},
        {"a JSON document as a PNG", "diffuse_std.png", 415, "R-TEX-1"},
        {"a PNG cut after its header", "diffuse_std.png", 422, "R-TEX-1"},
    };
    char what[256];
    struct th_response r;
    for (size_t i = 0; i < sizeof bombs / sizeof bombs[0]; i++) {
        struct gen_buf b = {0};
        switch (i) {
        case 0:
            gen_png_extra(64, 64, &(struct gen_png_extra){.text_before = 5000}, &b);
            break;
        case 1:
            gen_png_extra(64, 64, &(struct gen_png_extra){.idat_bomb = true}, &b);
            break;
        case 2:
            gen_png_header(100000, 100000, &b);
            break;
        case 3:
            gen_jpeg_extra(64, 64, &(struct gen_jpeg_extra){.app_before = 3000, .app_bytes = 100},
                           &b);
            break;
        case 4:
            gen_webp_extra(64, 64, &(struct gen_webp_extra){.claim_w = 8000, .claim_h = 8000}, &b);
            break;
        case 5:
            b.data = (unsigned char *)strdup("{\"Name\":\"x\"}");
            b.len = strlen((char *)b.data);
            break;
        case 6:
            gen_png_extra(64, 64, &(struct gen_png_extra){0}, &b);
            b.len = 40;
            break;
        }
        char *path = with_last_param(row, bombs[i].file);
        snprintf(what, sizeof what, "%s %s: %s", row->method, row->pattern, bombs[i].what);
        ask(what, row->method, path, NULL, (const char *)b.data, b.len, &r);
        expect(what, &r, bombs[i].status, bombs[i].rule, NULL, NULL);
        th_response_free(&r);
        gen_buf_free(&b);
        free(path);
    }
    struct gen_buf png;
    gen_png_extra(64, 64, &(struct gen_png_extra){0}, &png);
    encoded_body_fault(row, "image/png", (const char *)png.data, png.len);
    gen_buf_free(&png);
    over_limit_fault(row, "image/png");
}

/* The hostile archives of dataset_util.h, and what is no archive at all. */
static void
archive_faults(const struct route_row *row)
{
    char what[256];
    struct th_response r;
    for (size_t i = 0; i < DU_N_HOSTILE; i++) {
        const struct du_hostile *c = &du_hostile_cases[i];
        struct gen_buf b;
        du_hostile_build(c->build, &b);
        snprintf(what, sizeof what, "%s %s: %s", row->method, row->pattern, c->what);
        ask(what, row->method, row->path, NULL, (const char *)b.data, b.len, &r);
        expect(what, &r, c->status, c->rule, c->entry ? "entry" : NULL, c->entry);
        th_response_free(&r);
        gen_buf_free(&b);
    }
    const char *json[] = {"Content-Type: application/json", NULL};
    snprintf(what, sizeof what, "%s %s: a JSON body", row->method, row->pattern);
    ask(what, row->method, row->path, json, "{\"Version\":\"1.2\"}", 17, &r);
    expect(what, &r, 422, "R-API-ARCHIVE-FORMAT", NULL, NULL);
    th_response_free(&r);
    encoded_body_fault(row, "application/zip", "PK\3\4", 4);
    over_limit_fault(row, "application/zip");
}

/* ---- the tests ---------------------------------------------------------------------------- */

static void
put_json(const char *method, const char *path, const char *json, long want)
{
    struct th_response r;
    assert_int_equal(th_json_request(&server, method, path, json, &r), 0);
    if (r.status != want)
        fail_msg("fixture %s %s: %ld, want %ld: %s", method, path, r.status, want, r.body);
    th_response_free(&r);
}

static int
start(void **state)
{
    th_group_start(state, &server, server_args);
    put_json("POST", "/v1/projects", "{\"Name\":\"B\",\"Visibility\":\"public\"}", 201);
    put_json("POST", "/v1/projects", "{\"Name\":\"Doomed\"}", 201);
    put_json("PUT", PROJ "/mappings/Plank", "{\"ScaleS\":2}", 201);
    put_json("PUT", PROJ "/textures/Grain", "{\"Mapping\":\"Plank\"}", 201);
    put_json("PUT", PROJ "/metamaterials/Wood", "{\"Taxonomy\":{\"mat\":\"oak\"}}", 201);
    put_json("PUT", PROJ "/materials/Oak",
             "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3},\"DiffuseMap\":\"Grain\","
             "\"Metamaterial\":\"Wood\"}",
             201);
    put_json("POST", "/v1/tokens", "{\"scope\":\"read\",\"name\":\"badinput\"}", 201);
    big_string = repeat("a", 10u << 20, "", "");
    return 0;
}

static int
stop(void **state)
{
    free(big_string);
    big_string = NULL;
    return th_group_stop(state);
}

static void
test_every_route_has_a_row(void **state)
{
    (void)state;
    size_t n;
    const struct api_route *routes = api_routes(&n);
    for (size_t i = 0; i < n; i++) {
        size_t found = 0;
        for (size_t j = 0; j < N_ROWS; j++)
            found += strcmp(api_method_name(routes[i].method), rows[j].method) == 0 &&
                     strcmp(routes[i].pattern, rows[j].pattern) == 0;
        if (found != 1)
            fail_msg("%s %s has %zu rows in the bad-input table, want 1",
                     api_method_name(routes[i].method), routes[i].pattern, found);
    }
    for (size_t j = 0; j < N_ROWS; j++) {
        route_of(&rows[j]);
        /* a row's path is a path of its route: the route table matches it */
        char *path = strdup(rows[j].path);
        struct api_match m;
        enum api_match_result mr = api_route_match(api_method_of(rows[j].method), path, &m);
        if (mr != API_MATCH_OK || strcmp(m.route->pattern, rows[j].pattern) != 0)
            fail_msg("%s %s is not a path of %s", rows[j].method, rows[j].path, rows[j].pattern);
        free(path);
    }
}

static void
test_every_route_refuses_bad_input(void **state)
{
    (void)state;
    /* an image for the GET of an image to find */
    struct gen_buf png;
    gen_png_extra(64, 64, &(struct gen_png_extra){0}, &png);
    struct th_response r;
    ask("fixture image", "PUT", PROJ "/textures/Grain/images/diffuse_std.png", NULL,
        (const char *)png.data, png.len, &r);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    gen_buf_free(&png);

    for (size_t i = 0; i < N_ROWS; i++) {
        const struct route_row *row = &rows[i];
        const struct api_route *route = route_of(row);
        print_message("%s %s\n", row->method, row->pattern);
        target_faults(row);
        if (row->header.header != NULL)
            header_fault(row);
        if (route->body == API_BODY_NONE)
            no_body_faults(row);
        else if (route->body == API_BODY_JSON)
            json_body_faults(row);
        else if (row->stream == S_IMAGE)
            image_faults(row);
        else if (row->stream == S_ARCHIVE)
            archive_faults(row);
        else
            fail_msg("%s %s streams a body the table has no faults for", row->method, row->pattern);
        char after[256];
        snprintf(after, sizeof after, "the faults of %s %s", row->method, row->pattern);
        assert_serving(after);
    }
    long hwm = th_proc_kb(server.pid, "VmHWM");
    print_message("peak RSS of the daemon after the table: %ld KiB (bound %ld KiB)\n", hwm,
                  MAX_HWM_KIB);
    if (th_wrapped()) /* valgrind's, not idmatd's */
        print_message("(not checked: the daemon runs under $IDMAT_DAEMON_WRAPPER)\n");
    else if (hwm > MAX_HWM_KIB)
        fail_msg("the daemon's peak RSS reached %ld KiB, over the bound of %ld KiB", hwm,
                 MAX_HWM_KIB);
}

/* What libmicrohttpd refuses before idmatd sees the request: a head larger than the
 * connection's memory (--connection-memory) and a Content-Length past 64 bits. Its answers
 * are 4xx with its own HTML body; the connection is closed and the server serves on. */
static void
test_library_refusals(void **state)
{
    (void)state;
    struct th_response r;
    char *raw = repeat("a", 200000, "GET /healthz HTTP/1.1\r\nHost: x\r\nX-Filler: ", "\r\n\r\n");
    ask_raw("a 200 KB header", raw, strlen(raw), &r);
    assert_int_equal(r.status, 431);
    th_response_free(&r);
    free(raw);
    raw = repeat("a", 200000, "GET /", " HTTP/1.1\r\nHost: x\r\n\r\n");
    ask_raw("a 200 KB request line", raw, strlen(raw), &r);
    assert_int_equal(r.status, 414);
    th_response_free(&r);
    free(raw);
    static const char overflow[] = "PUT " PROJ "/materials/Oak HTTP/1.1\r\nHost: x\r\n"
                                   "Content-Length: 99999999999999999999999\r\n\r\n";
    ask_raw("a Content-Length past 64 bits", overflow, sizeof overflow - 1, &r);
    assert_int_equal(r.status, 413);
    th_response_free(&r);
    assert_serving("what libmicrohttpd refuses");
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_route_has_a_row),
        cmocka_unit_test(test_every_route_refuses_bad_input),
        cmocka_unit_test(test_library_refusals),
    };
    return th_run_group_tests(tests, start, stop);
}
