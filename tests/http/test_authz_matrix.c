/*
 * The authorization matrix: every route of api/routes.c, on objects of a public project A and
 * a private project B, called with each kind of credential (none, bad tokens of four sorts,
 * tokens of each scope bound to A, to B or to all, a metrics token), against a table of
 * expected statuses written out below from the access rules of issue 4 and the metrics scope,
 * not computed from the server's code.
 *
 * Allowed calls hit real fixtures and must answer their real success status; every denied
 * call that would change something is checked to have changed nothing (the resource read back
 * as admin is byte for byte what it was). Deletes work on fresh objects made for the cell, and
 * project deletes run last, since the tokens bound to a project die with it. Every
 * mismatching cell is printed before the test fails. The table must have rows for every route
 * the server has (api_routes()), so that a new route cannot go untested.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "api.h" /* api_routes(): only to check that the table has a row for every route */
#include "harness.h"

/* The credentials, in the columns of the table. */
enum tok {
    T_NONE,    /* no Authorization header */
    T_MAL,     /* "Bearer" and something that is not a token */
    T_UNK,     /* well-formed, never issued */
    T_REV,     /* admin for all, revoked */
    T_EXP,     /* admin for all, expired */
    T_READ_A,  /* read, bound to A */
    T_WRITE_A, /* write, bound to A */
    T_ADMIN_A, /* admin, bound to A */
    T_READ_B,  /* read, bound to B */
    T_WRITE_B, /* write, bound to B */
    T_ADMIN,   /* admin for all projects (the server's admin.token) */
    T_METRICS, /* metrics (for a scraper): /metrics, and otherwise no more than none */
    N_TOK
};

static const char *const tok_names[N_TOK] = {
    "none",    "malformed", "unknown", "revoked", "expired", "read-A",
    "write-A", "admin-A",   "read-B",  "write-B", "admin",   "metrics",
};

/*
 * Expected statuses, one column per credential:
 *   none mal  unk  rev  exp  rdA  wrA  adA  rdB  wrB  admin metrics
 * Bad credentials are 401 everywhere, public routes included (RFC 6750 3.1: invalid_token).
 * Server-wide administration needs an admin token for all projects: a project-bound admin is
 * 403. A is public: anyone reads it; writing needs write on A. B is private: whoever may not
 * read it gets 404, as for a project that does not exist; read-B may read and is 403 on
 * writes. Deleting a project needs admin on it. A metrics token reads /metrics (as admin does);
 * everywhere else it is answered as a request without a token, except 403 where that gets
 * 401 (it is a token, without the scope). `ok` is the route's success status.
 * (Every class takes `ok`, so that the names can be handed through the row macros below.)
 */
/* clang-format off */
#define PUBLIC(ok)       {ok,  401, 401, 401, 401, ok,  ok,  ok,  ok,  ok,  ok,  ok }
#define SERVER_ADMIN(ok) {401, 401, 401, 401, 401, 403, 403, 403, 403, 403, ok,  403}
#define METRICS(ok)      {401, 401, 401, 401, 401, 403, 403, 403, 403, 403, ok,  ok }
#define A_READ(ok)       {ok,  401, 401, 401, 401, ok,  ok,  ok,  ok,  ok,  ok,  ok }
#define A_WRITE(ok)      {401, 401, 401, 401, 401, 403, ok,  ok,  403, 403, ok,  403}
#define A_ADMIN(ok)      {401, 401, 401, 401, 401, 403, 403, ok,  403, 403, ok,  403}
#define B_READ(ok)       {404, 401, 401, 401, 401, 404, 404, 404, ok,  ok,  ok,  404}
#define B_WRITE(ok)      {404, 401, 401, 401, 401, 404, 404, 404, 403, ok,  ok,  404}
#define B_ADMIN(ok)      {404, 401, 401, 401, 401, 404, 404, 404, 403, 403, ok,  404}
/* clang-format on */

enum op {
    OP_PLAIN,          /* the request as written */
    OP_POST_PROJECT,   /* POST /v1/projects with a fresh name per cell */
    OP_TOKEN_DELETE,   /* DELETE of a token made for the cell */
    OP_ENTITY_DELETE,  /* path is the collection; an entity made for the cell is deleted */
    OP_IMAGE_DELETE,   /* "{fresh}": a texture made for the cell, with the image of the path */
    OP_PROJECT_DELETE, /* run last: denied cells first, then the allowed ones */
};

struct row {
    const char *method;
    const char *path; /* "{tok}" stands for the id of the read-A token */
    const char *body; /* JSON, or PNG for the image below; for OP_ENTITY_DELETE the document
                         the fresh entity is made of */
    const char *content_type;
    enum op op;
    int want[N_TOK];
};

#define JSON "application/json"
#define MERGE "application/merge-patch+json"

#define MAT_DOC "{\"Diffuse\":{\"Red\":0.1,\"Green\":0.2,\"Blue\":0.3}}"
#define META_DOC "{\"Taxonomy\":{\"mat\":\"oak\"}}"
#define MAP_DOC "{\"ScaleS\":2}"
#define TEX_DOC "{\"StdEdge\":1024}"

/* 4 x 4 grey RGB PNGs: the fixtures' images are FIXTURE_PNG, PUTs send PNG (another grey), so
 * that a denied PUT that went through would show. */
#define PNG "<png>"
static const unsigned char fixture_png[] = {
    0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44,
    0x52, 0x00, 0x00, 0x00, 0x04, 0x00, 0x00, 0x00, 0x04, 0x08, 0x02, 0x00, 0x00, 0x00, 0x26,
    0x93, 0x09, 0x29, 0x00, 0x00, 0x00, 0x0e, 0x49, 0x44, 0x41, 0x54, 0x78, 0xda, 0x63, 0x68,
    0x40, 0x02, 0x0c, 0xc4, 0x71, 0x00, 0x70, 0x52, 0x18, 0x01, 0x9e, 0xae, 0xbe, 0x6f, 0x00,
    0x00, 0x00, 0x00, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82};
static const unsigned char put_png[] = {
    0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44,
    0x52, 0x00, 0x00, 0x00, 0x04, 0x00, 0x00, 0x00, 0x04, 0x08, 0x02, 0x00, 0x00, 0x00, 0x26,
    0x93, 0x09, 0x29, 0x00, 0x00, 0x00, 0x0e, 0x49, 0x44, 0x41, 0x54, 0x78, 0xda, 0x63, 0x48,
    0x40, 0x02, 0x0c, 0xc4, 0x71, 0x00, 0xd4, 0x43, 0x12, 0x01, 0x3d, 0x30, 0x9e, 0x27, 0x00,
    0x00, 0x00, 0x00, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82};

/* clang-format off */
/* The five entity routes of one kind in one project. */
#define ENTITY_ROWS(proj, kind, name, doc, patch, READ, WRITE)                                    \
    {"GET",    "/v1/projects/" proj "/" kind,            NULL,  NULL,  OP_PLAIN, READ(200)},     \
    {"GET",    "/v1/projects/" proj "/" kind "/" name,   NULL,  NULL,  OP_PLAIN, READ(200)},     \
    {"PUT",    "/v1/projects/" proj "/" kind "/" name,   doc,   JSON,  OP_PLAIN, WRITE(200)},    \
    {"PATCH",  "/v1/projects/" proj "/" kind "/" name,   patch, MERGE, OP_PLAIN, WRITE(200)},    \
    {"DELETE", "/v1/projects/" proj "/" kind,            doc,   NULL,  OP_ENTITY_DELETE, WRITE(204)}

/* The images of the fixture texture. */
#define IMG(proj) "/v1/projects/" proj "/textures/Tex/images"

/* The routes of one project, but for its DELETE. */
#define PROJECT_ROWS(proj, READ, WRITE)                                                           \
    {"GET",    IMG(proj),                      NULL, NULL, OP_PLAIN, READ(200)},                 \
    {"GET",    IMG(proj) "/diffuse_low.png",   NULL, NULL, OP_PLAIN, READ(200)},                 \
    {"PUT",    IMG(proj) "/diffuse_std.png",   PNG, "image/png", OP_PLAIN, WRITE(200)},          \
    {"DELETE", "/v1/projects/" proj "/textures/{fresh}/images/diffuse_low.png", NULL, NULL,      \
     OP_IMAGE_DELETE, WRITE(204)},                                                                \
    {"GET",   "/v1/projects/" proj,            NULL, NULL, OP_PLAIN, READ(200)},                 \
    {"PATCH", "/v1/projects/" proj,            "{\"Title\":\"changed by a cell\"}", MERGE,       \
     OP_PLAIN, WRITE(200)},                                                                       \
    {"GET",   "/v1/projects/" proj "/index",   NULL, NULL, OP_PLAIN, READ(200)},                 \
    {"GET",   "/v1/projects/" proj "/changes", NULL, NULL, OP_PLAIN, READ(200)},                 \
    {"PUT",   "/v1/projects/" proj "/index",   "INDEX-" proj, JSON, OP_PLAIN, WRITE(200)},       \
    {"GET",   "/v1/projects/" proj "/dataset", NULL, NULL, OP_PLAIN, READ(200)},                 \
    {"PUT",   "/v1/projects/" proj "/dataset", "DATASET-" proj, "application/zip", OP_PLAIN,    \
     WRITE(200)},                                                                                 \
    /* no import of that id: 404 where the project may be read, the denial otherwise */        \
    {"GET",   "/v1/projects/" proj "/imports/1", NULL, NULL, OP_PLAIN, READ(404)},               \
    ENTITY_ROWS(proj, "materials", "Mat", MAT_DOC, "{\"Shininess\":2}", READ, WRITE),            \
    {"GET",   "/v1/projects/" proj "/materials/Mat/resolved", NULL, NULL, OP_PLAIN, READ(200)},  \
    {"GET",   "/v1/projects/" proj "/materials/Lit/gltf", NULL, NULL, OP_PLAIN, READ(200)},      \
    {"GET",   "/v1/projects/" proj "/materials/Lit/images/diffuse_alpha_std.png", NULL, NULL,    \
     OP_PLAIN, READ(200)},                                                                        \
    ENTITY_ROWS(proj, "metamaterials", "Meta", META_DOC, "{\"Overlay\":true}", READ, WRITE),     \
    ENTITY_ROWS(proj, "mappings", "Map", MAP_DOC, "{\"Rotation\":45}", READ, WRITE),             \
    ENTITY_ROWS(proj, "textures", "Tex", TEX_DOC,                                                \
                "{\"PatchSize\":{\"Width\":0.4,\"Height\":0.5}}", READ, WRITE)

static const struct row rows[] = {
    {"GET",    "/healthz",         NULL, NULL, OP_PLAIN,          PUBLIC(200)},
    {"GET",    "/openapi.yaml",    NULL, NULL, OP_PLAIN,          PUBLIC(200)},
    {"GET",    "/material-index.schema.json", NULL, NULL, OP_PLAIN, PUBLIC(200)},
    {"GET",    "/v1",              NULL, NULL, OP_PLAIN,          PUBLIC(200)},
    {"GET",    "/",                NULL, NULL, OP_PLAIN,          PUBLIC(200)},
    {"GET",    "/catalog/app.js",  NULL, NULL, OP_PLAIN,          PUBLIC(200)},
    {"GET",    "/metrics",         NULL, NULL, OP_PLAIN,          METRICS(200)},
    {"GET",    "/v1/projects",     NULL, NULL, OP_PLAIN,          PUBLIC(200)},
    {"GET",    "/v1/materials",    NULL, NULL, OP_PLAIN,          PUBLIC(200)},
    {"POST",   "/v1/projects",     NULL, JSON, OP_POST_PROJECT,   SERVER_ADMIN(201)},
    {"GET",    "/v1/tokens",       NULL, NULL, OP_PLAIN,          SERVER_ADMIN(200)},
    {"POST",   "/v1/tokens",       "{\"scope\":\"read\",\"project\":\"A\",\"name\":\"cell\"}", JSON,
     OP_PLAIN, SERVER_ADMIN(201)},
    {"GET",    "/v1/tokens/{tok}", NULL, NULL, OP_PLAIN,          SERVER_ADMIN(200)},
    {"DELETE", "/v1/tokens",       NULL, NULL, OP_TOKEN_DELETE,   SERVER_ADMIN(204)},
    PROJECT_ROWS("A", A_READ, A_WRITE),
    PROJECT_ROWS("B", B_READ, B_WRITE),
    {"DELETE", "/v1/projects/A",   NULL, NULL, OP_PROJECT_DELETE, A_ADMIN(204)},
    {"DELETE", "/v1/projects/B",   NULL, NULL, OP_PROJECT_DELETE, B_ADMIN(204)},
};
/* clang-format on */
#define N_ROWS (sizeof rows / sizeof rows[0])

static struct th_server server;
static char secrets[N_TOK][128];
static char admin[128];
static long read_a_id;
static char *index_body[2]; /* PUT bodies of the index rows of A and B */
static int fresh;           /* counter for the names of fresh objects */

/* The mismatches found so far, printed all at once. */
static char *report;
static size_t report_len;
static int mismatches, cells, bad_cells;

static void
mismatch(const char *fmt, ...)
{
    char line[1024];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    if (n < 0)
        return;
    char *grown = realloc(report, report_len + strlen(line) + 2);
    assert_non_null(grown);
    report = grown;
    memcpy(report + report_len, line, strlen(line));
    report_len += strlen(line);
    report[report_len++] = '\n';
    report[report_len] = '\0';
    mismatches++;
}

/* A request as the admin; fails the test unless it answers want. Returns the body (caller
 * frees) when out_body is not NULL. */
static void
admin_call(const char *method, const char *path, const char *body, long want, char **out_body)
{
    struct th_response r;
    const char *hdrs[] = {body ? "Content-Type: application/json" : NULL, NULL};
    assert_int_equal(
        th_request_as(&server, admin, method, path, hdrs, body, body ? strlen(body) : 0, &r), 0);
    if (r.status != want)
        fail_msg("setup: %s %s as admin: %ld, want %ld: %.400s", method, path, r.status, want,
                 r.body);
    if (out_body != NULL) {
        *out_body = r.body;
        r.body = NULL;
    }
    th_response_free(&r);
}

/* Uploads the fixture image as file of texture tex in proj, as admin. */
static void
admin_upload(const char *proj, const char *tex, const char *file, long want)
{
    char path[300];
    snprintf(path, sizeof path, "/v1/projects/%s/textures/%s/images/%s", proj, tex, file);
    const char *hdrs[] = {"Content-Type: image/png", NULL};
    struct th_response r;
    assert_int_equal(th_request_as(&server, admin, "PUT", path, hdrs, (const char *)fixture_png,
                                   sizeof fixture_png, &r),
                     0);
    if (r.status != want)
        fail_msg("setup: PUT %s as admin: %ld, want %ld: %.400s", path, r.status, want, r.body);
    th_response_free(&r);
}

/* What GET path answers the admin, "<status> <body>" (bytes, image files too), to compare
 * before and after. */
struct snap {
    char *text;
    size_t len;
};

static struct snap
snapshot(const char *path)
{
    struct th_response r;
    assert_int_equal(th_request_as(&server, admin, "GET", path, NULL, NULL, 0, &r), 0);
    struct snap s = {malloc(r.body_len + 32), 0};
    assert_non_null(s.text);
    s.len = (size_t)snprintf(s.text, 32, "%ld ", r.status);
    memcpy(s.text + s.len, r.body, r.body_len);
    s.len += r.body_len;
    s.text[s.len] = '\0';
    th_response_free(&r);
    return s;
}

static bool
snap_equal(const struct snap *a, const struct snap *b)
{
    return a->len == b->len && memcmp(a->text, b->text, a->len) == 0;
}

static long
snapshot_status(const char *path)
{
    struct th_response r;
    assert_int_equal(th_request_as(&server, admin, "GET", path, NULL, NULL, 0, &r), 0);
    long st = r.status;
    th_response_free(&r);
    return st;
}

/* Makes a token through /v1/tokens; returns its id, the secret into secret. */
static long
make_token(const char *body, char *secret, size_t n)
{
    char *out;
    admin_call("POST", "/v1/tokens", body, 201, &out);
    cJSON *doc = cJSON_Parse(out);
    assert_non_null(doc);
    cJSON *t = cJSON_GetObjectItemCaseSensitive(doc, "token");
    cJSON *id = cJSON_GetObjectItemCaseSensitive(doc, "id");
    assert_true(cJSON_IsString(t) && cJSON_IsNumber(id));
    if (secret != NULL)
        snprintf(secret, n, "%s", t->valuestring);
    long v = (long)id->valuedouble;
    cJSON_Delete(doc);
    free(out);
    return v;
}

static const char *
secret_of(enum tok t)
{
    return t == T_NONE ? NULL : secrets[t];
}

static void
make_project(const char *name, bool is_private)
{
    char body[200];
    snprintf(body, sizeof body, "{\"Name\":\"%s\",\"Title\":\"%s\",\"Visibility\":\"%s\"}", name,
             name, is_private ? "private" : "public");
    admin_call("POST", "/v1/projects", body, 201, NULL);
}

static void
make_fixtures(const char *proj, bool is_private)
{
    static const char *const ents[][2] = {{"materials/Mat", MAT_DOC},
                                          {"metamaterials/Meta", META_DOC},
                                          {"mappings/Map", MAP_DOC},
                                          {"textures/Tex", TEX_DOC}};
    char path[200];
    make_project(proj, is_private);
    for (size_t i = 0; i < sizeof ents / sizeof ents[0]; i++) {
        snprintf(path, sizeof path, "/v1/projects/%s/%s", proj, ents[i][0]);
        admin_call("PUT", path, ents[i][1], 201, NULL);
    }
    admin_upload(proj, "Tex", "diffuse_low.png", 201);
    admin_upload(proj, "Tex", "diffuse_std.png", 201); /* the PUT cells replace it: 200 */
    snprintf(path, sizeof path, "/v1/projects/%s/materials/Lit", proj); /* a material with a map */
    admin_call("PUT", path, "{\"DiffuseMap\":\"Tex\"}", 201, NULL);
}

/* The index of proj as it is, plus one material: a PUT of it changes the project. */
static char *
index_put_body(const char *proj)
{
    char path[200], *text;
    snprintf(path, sizeof path, "/v1/projects/%s/index", proj);
    admin_call("GET", path, NULL, 200, &text);
    cJSON *doc = cJSON_Parse(text);
    free(text);
    assert_non_null(doc);
    cJSON *mats = cJSON_GetObjectItemCaseSensitive(doc, "Materials");
    assert_true(cJSON_IsArray(mats));
    cJSON *extra = cJSON_Parse("{\"Name\":\"IdxExtra\",\"Diffuse\":{\"Red\":1,\"Green\":1,"
                               "\"Blue\":1}}");
    cJSON_AddItemToArray(mats, extra);
    char *out = cJSON_PrintUnformatted(doc);
    cJSON_Delete(doc);
    return out;
}

/* Stops the server, moves the expiry of token id into the past in its database, starts the
 * server again on the same data directory. */
static void
expire_token_offline(long id)
{
    char dir[256], lite[200], pg[200];
    snprintf(dir, sizeof dir, "%s", server.data_dir);
    assert_int_equal(th_server_stop(&server), 0);
    /* the token must be there: an expiry of no row would leave it valid, and the matrix wrong */
    snprintf(lite, sizeof lite,
             "UPDATE tokens SET expires_at = CAST(strftime('%%s', 'now') AS INTEGER) - 3600 "
             "WHERE id = %ld RETURNING id",
             id);
    snprintf(pg, sizeof pg,
             "UPDATE tokens SET expires_at = extract(epoch FROM now())::bigint - 3600 "
             "WHERE id = %ld RETURNING id",
             id);
    assert_int_equal(th_store_exec(dir, lite, pg), 1);
    th_server_start(&server, dir, NULL);
    server.own_dir = true; /* the first start made it: cleanup removes it */
}

static int
setup(void **state)
{
    th_group_start(state, &server, NULL);
    if (server.token[0] == '\0')
        fail_msg("the server wrote no admin.token");
    snprintf(admin, sizeof admin, "%s", server.token);
    make_fixtures("A", false);
    make_fixtures("B", true);

    snprintf(secrets[T_MAL], sizeof secrets[T_MAL], "idmat_%%%%not*base64%%%%");
    snprintf(secrets[T_UNK], sizeof secrets[T_UNK], "idmat_0123456789abcdefghijABCDEFGHIJ-_");
    long rev = make_token("{\"scope\":\"admin\",\"name\":\"to revoke\"}", secrets[T_REV],
                          sizeof secrets[T_REV]);
    char path[64];
    snprintf(path, sizeof path, "/v1/tokens/%ld", rev);
    admin_call("DELETE", path, NULL, 204, NULL);
    long exp = make_token("{\"scope\":\"admin\",\"name\":\"to expire\",\"expires_days\":1}",
                          secrets[T_EXP], sizeof secrets[T_EXP]);
    read_a_id = make_token("{\"scope\":\"read\",\"project\":\"A\"}", secrets[T_READ_A],
                           sizeof secrets[T_READ_A]);
    make_token("{\"scope\":\"write\",\"project\":\"A\"}", secrets[T_WRITE_A],
               sizeof secrets[T_WRITE_A]);
    make_token("{\"scope\":\"admin\",\"project\":\"A\"}", secrets[T_ADMIN_A],
               sizeof secrets[T_ADMIN_A]);
    make_token("{\"scope\":\"read\",\"project\":\"B\"}", secrets[T_READ_B],
               sizeof secrets[T_READ_B]);
    make_token("{\"scope\":\"write\",\"project\":\"B\"}", secrets[T_WRITE_B],
               sizeof secrets[T_WRITE_B]);
    snprintf(secrets[T_ADMIN], sizeof secrets[T_ADMIN], "%s", admin);
    make_token("{\"scope\":\"metrics\",\"name\":\"scraper\"}", secrets[T_METRICS],
               sizeof secrets[T_METRICS]);

    /* The expired token was good until now; it must stop being so. */
    struct th_response r;
    assert_int_equal(th_request_as(&server, secrets[T_EXP], "GET", "/v1/tokens", NULL, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    expire_token_offline(exp);

    index_body[0] = index_put_body("A");
    index_body[1] = index_put_body("B");
    return 0;
}

static int
teardown(void **state)
{
    free(index_body[0]);
    free(index_body[1]);
    free(report);
    return th_group_stop(state);
}

/* The project a path is in, NULL for server-wide routes. */
static const char *
project_of(const char *path)
{
    if (strncmp(path, "/v1/projects/A", 14) == 0)
        return "A";
    if (strncmp(path, "/v1/projects/B", 14) == 0)
        return "B";
    return NULL;
}

/* Runs one cell; records a mismatch when the status is not the table's or a denied call
 * changed something. */
static void
run_cell(const struct row *row, enum tok t)
{
    char path[300], body_buf[256], probe[300];
    const char *body = row->body;
    size_t body_len = body ? strlen(body) : 0;
    int want = row->want[t];
    bool allowed = want >= 200 && want < 300;
    int found_before = mismatches;
    cells++;

    snprintf(path, sizeof path, "%s", row->path);
    if (strstr(path, "{tok}") != NULL)
        snprintf(path, sizeof path, "/v1/tokens/%ld", read_a_id);
    if (body != NULL && strncmp(body, "INDEX-", 6) == 0) {
        body = index_body[body[6] == 'A' ? 0 : 1];
        body_len = strlen(body);
    } else if (body != NULL && strncmp(body, "DATASET-", 8) == 0) {
        /* the project's own data set as it is now: an import of it changes nothing */
        static struct th_response zip;
        th_response_free(&zip);
        snprintf(probe, sizeof probe, "/v1/projects/%c/dataset", body[8]);
        assert_int_equal(th_request_as(&server, admin, "GET", probe, NULL, NULL, 0, &zip), 0);
        assert_int_equal(zip.status, 200);
        body = zip.body;
        body_len = zip.body_len;
    } else if (body != NULL && strcmp(body, PNG) == 0) {
        body = (const char *)put_png;
        body_len = sizeof put_png;
    }

    switch (row->op) {
    case OP_PLAIN:
    case OP_PROJECT_DELETE:
        break;
    case OP_POST_PROJECT:
        snprintf(body_buf, sizeof body_buf,
                 "{\"Name\":\"New%d\",\"Title\":\"made by a cell\",\"Visibility\":\"public\"}",
                 ++fresh);
        body = body_buf;
        body_len = strlen(body);
        break;
    case OP_TOKEN_DELETE: {
        long id = make_token("{\"scope\":\"read\",\"name\":\"to delete\"}", NULL, 0);
        snprintf(path, sizeof path, "/v1/tokens/%ld", id);
        break;
    }
    case OP_ENTITY_DELETE:
        snprintf(path, sizeof path, "%s/Del%d", row->path, ++fresh);
        admin_call("PUT", path, body, 201, NULL);
        body = NULL;
        break;
    case OP_IMAGE_DELETE: {
        char tex[32], texpath[300];
        const char *proj = project_of(row->path);
        snprintf(tex, sizeof tex, "DelTex%d", ++fresh);
        snprintf(texpath, sizeof texpath, "/v1/projects/%s/textures/%s", proj, tex);
        admin_call("PUT", texpath, TEX_DOC, 201, NULL);
        admin_upload(proj, tex, "diffuse_low.png", 201);
        snprintf(path, sizeof path, "/v1/projects/%s/textures/%s/images/diffuse_low.png", proj,
                 tex);
        break;
    }
    }

    /* What the call must not change when it is denied. */
    snprintf(probe, sizeof probe, "%s", path);
    bool probed = strcmp(row->method, "GET") != 0;
    struct snap before = {0};
    if (probed)
        before = snapshot(probe);

    char ct[100];
    snprintf(ct, sizeof ct, "Content-Type: %s", row->content_type ? row->content_type : JSON);
    const char *hdrs[] = {body ? ct : NULL, NULL};
    struct th_response r;
    if (th_request_as(&server, secret_of(t), row->method, path, hdrs, body, body_len, &r) != 0)
        r.status = 0;
    if (r.status != want)
        mismatch("  %-6s %-42s %-9s got %3ld want %3d   %.160s", row->method, path, tok_names[t],
                 r.status, want, r.body);
    th_response_free(&r);

    if (probed) {
        struct snap after = snapshot(probe);
        if (!allowed && !snap_equal(&before, &after))
            mismatch("  %-6s %-42s %-9s denied (%d) but changed %s:\n    before: %.200s\n    "
                     "after:  %.200s",
                     row->method, path, tok_names[t], want, probe, before.text, after.text);
        bool gone = strncmp(probe, "/v1/tokens/", 11) == 0
                        ? strstr(after.text, "\"revoked\":true") != NULL
                        : strncmp(after.text, "404 ", 4) == 0;
        if (allowed && strcmp(row->method, "DELETE") == 0 && !gone)
            mismatch("  %-6s %-42s %-9s allowed but %s is still there: %.200s", row->method, path,
                     tok_names[t], probe, after.text);
        free(after.text);
        free(before.text);
    }
    if (mismatches > found_before)
        bad_cells++;
}

static void
test_matrix(void **state)
{
    /* Everything but the project deletes, row by row. */
    for (size_t i = 0; i < N_ROWS; i++)
        if (rows[i].op != OP_PROJECT_DELETE)
            for (int t = 0; t < N_TOK; t++)
                run_cell(&rows[i], (enum tok)t);

    /* Project deletes: the denied cells first, while every token still lives. */
    for (size_t i = 0; i < N_ROWS; i++)
        if (rows[i].op == OP_PROJECT_DELETE)
            for (int t = 0; t < N_TOK; t++)
                if (rows[i].want[t] >= 300)
                    run_cell(&rows[i], (enum tok)t);
    /* Then the allowed ones, project-bound tokens before the admin for all; a project deleted
     * by an earlier cell is made again (as admin) for the next. */
    for (size_t i = 0; i < N_ROWS; i++)
        if (rows[i].op == OP_PROJECT_DELETE)
            for (int t = 0; t < N_TOK; t++)
                if (rows[i].want[t] < 300) {
                    const char *proj = project_of(rows[i].path);
                    if (snapshot_status(rows[i].path) == 404)
                        make_project(proj, strcmp(proj, "B") == 0);
                    run_cell(&rows[i], (enum tok)t);
                }

    /* The tokens bound to A died with it (A was made again, but that is another project). */
    for (enum tok t = T_READ_A; t <= T_ADMIN_A; t++) {
        struct th_response r;
        assert_int_equal(
            th_request_as(&server, secrets[t], "GET", "/v1/projects", NULL, NULL, 0, &r), 0);
        if (r.status != 401)
            mismatch("  GET    /v1/projects after DELETE A as %s: got %ld want 401", tok_names[t],
                     r.status);
        th_response_free(&r);
    }

    size_t n_routes;
    api_routes(&n_routes);
    fprintf(stderr,
            "authorization matrix: %zu rows (%zu routes, per-project ones in A and B) x %d "
            "credentials = %d cells, %d mismatching\n",
            N_ROWS, n_routes, N_TOK, cells, bad_cells);
    if (mismatches > 0) {
        fputs(report, stderr);
        fail_msg("%d cell(s) of the authorization matrix do not match the table (%d finding(s))",
                 bad_cells, mismatches);
    }
}

/* The route pattern a row exercises ("/v1/projects/{project}/materials/{name}"); *proj gets
 * the project ('A', 'B') or 0. */
static void
row_pattern(const struct row *row, char *out, size_t n, char *proj)
{
    char path[300];
    snprintf(path, sizeof path, "%s%s", row->path, row->op == OP_ENTITY_DELETE ? "/{name}" : "");
    if (row->op == OP_TOKEN_DELETE || strstr(path, "{tok}") != NULL)
        snprintf(path, sizeof path, "/v1/tokens/{id}");
    if (strncmp(path, "/catalog/", 9) == 0)
        snprintf(path, sizeof path, "/catalog/{asset}");
    *proj = 0;
    const char *p = project_of(path);
    if (p != NULL && (path[14] == '/' || path[14] == '\0')) {
        *proj = p[0];
        char rest[200];
        snprintf(rest, sizeof rest, "%.180s", path + 14);
        /* /kind/Name[/images/file]: the parameters {name} and {file} ({image} of a material);
         * /imports/{id} */
        char pattern[200] = "";
        int seg = 0;
        bool material = strncmp(rest, "/materials/", 11) == 0;
        for (char *save = NULL, *t = strtok_r(rest, "/", &save); t != NULL;
             t = strtok_r(NULL, "/", &save), seg++) {
            size_t used = strlen(pattern);
            bool import = seg == 1 && strncmp(path + 14, "/imports/", 9) == 0;
            snprintf(pattern + used, sizeof pattern - used, "/%.60s",
                     import     ? "{id}"
                     : seg == 1 ? "{name}"
                     : seg == 3 ? (material ? "{image}" : "{file}")
                                : t);
        }
        snprintf(path, sizeof path, "/v1/projects/{project}%.180s", pattern);
    }
    snprintf(out, n, "%s", path);
}

static void
test_every_route_has_rows(void **state)
{
    static const char *const methods[API_METHOD_COUNT] = {
        [API_GET] = "GET",         [API_HEAD] = "HEAD",   [API_POST] = "POST",
        [API_PUT] = "PUT",         [API_PATCH] = "PATCH", [API_DELETE] = "DELETE",
        [API_OPTIONS] = "OPTIONS",
    };
    size_t n_routes;
    const struct api_route *routes = api_routes(&n_routes);
    int missing = 0;
    bool row_used[N_ROWS] = {false};
    for (size_t i = 0; i < n_routes; i++) {
        bool per_project = strncmp(routes[i].pattern, "/v1/projects/{project}", 22) == 0;
        bool seen_a = false, seen_b = false, seen = false;
        for (size_t k = 0; k < N_ROWS; k++) {
            char pattern[300], proj;
            row_pattern(&rows[k], pattern, sizeof pattern, &proj);
            if (strcmp(rows[k].method, methods[routes[i].method]) != 0 ||
                strcmp(pattern, routes[i].pattern) != 0)
                continue;
            row_used[k] = true;
            seen = true;
            seen_a |= proj == 'A';
            seen_b |= proj == 'B';
        }
        if (per_project ? !(seen_a && seen_b) : !seen) {
            fprintf(stderr, "  route %s %s has no row%s in the authorization matrix: add %s\n",
                    methods[routes[i].method], routes[i].pattern, per_project ? "s" : "",
                    per_project ? "one for project A and one for B" : "one");
            missing++;
        }
    }
    for (size_t k = 0; k < N_ROWS; k++)
        if (!row_used[k]) {
            fprintf(stderr, "  matrix row %s %s is no route of the server\n", rows[k].method,
                    rows[k].path);
            missing++;
        }
    if (missing > 0)
        fail_msg("the authorization matrix and the route table disagree (%d)", missing);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_route_has_rows),
        cmocka_unit_test(test_matrix),
    };
    return th_run_group_tests(tests, setup, teardown);
}
