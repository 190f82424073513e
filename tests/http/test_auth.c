/*
 * Authentication as a client and an operator see it: the WWW-Authenticate challenge of each
 * refusal (RFC 6750) and the problem answer naming the header or query at fault; a private
 * project indistinguishable from a missing one; listings filtered per token; the token
 * commands of idmatd and /v1/tokens; the first-start admin.token; and that no token's secret
 * is ever at rest, in the database or in the log, not even one sent in a query string.
 */
#define _GNU_SOURCE /* memmem */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <ftw.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "harness.h"

#define CHALLENGE "Bearer realm=\"idmatd\""
#define INVALID_TOKEN CHALLENGE ", error=\"invalid_token\""

static struct th_server server;
static char data_dir[256];
static char admin[128];

/* Every secret this test has seen, for the scan of what the server keeps at rest. */
static char secrets[32][128];
static size_t n_secrets;

/* Tokens made in setup (Apub and Mpub are public, Secret and Zpriv private). */
static char read_a[128], write_a[128], admin_a[128], read_b[128], write_b[128], write_all[128],
    revoked[128];

static void
remember(const char *secret)
{
    assert_true(n_secrets < sizeof secrets / sizeof secrets[0]);
    snprintf(secrets[n_secrets++], sizeof secrets[0], "%s", secret);
}

/* ^idmat_[A-Za-z0-9_-]{32}$ */
static bool
token_shaped(const char *s, size_t len)
{
    if (len != 38 || strncmp(s, "idmat_", 6) != 0)
        return false;
    for (size_t i = 6; i < len; i++) {
        char c = s[i];
        if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
              c == '_' || c == '-'))
            return false;
    }
    return true;
}

static void
call(const char *token, const char *method, const char *path, const char *body, long want,
     struct th_response *r)
{
    const char *hdrs[] = {body ? "Content-Type: application/json" : NULL, NULL};
    assert_int_equal(
        th_request_as(&server, token, method, path, hdrs, body, body ? strlen(body) : 0, r), 0);
    if (r->status != want)
        fail_msg("%s %s: %ld, want %ld: %.400s", method, path, r->status, want, r->body);
}

static void
call_free(const char *token, const char *method, const char *path, const char *body, long want)
{
    struct th_response r;
    call(token, method, path, body, want, &r);
    th_response_free(&r);
}

/* POST /v1/tokens as admin; the secret into out, returns the id. */
static long
make_token(const char *body, char out[128])
{
    struct th_response r;
    call(admin, "POST", "/v1/tokens", body, 201, &r);
    cJSON *doc = th_json(&r);
    const cJSON *t = cJSON_GetObjectItemCaseSensitive(doc, "token");
    assert_true(cJSON_IsString(t));
    snprintf(out, 128, "%s", t->valuestring);
    remember(out);
    long id = (long)cJSON_GetObjectItemCaseSensitive(doc, "id")->valuedouble;
    cJSON_Delete(doc);
    th_response_free(&r);
    return id;
}

static int
setup(void **state)
{
    th_server_start(&server, NULL, NULL);
    snprintf(data_dir, sizeof data_dir, "%s", server.data_dir);
    snprintf(admin, sizeof admin, "%s", server.token);
    assert_true(token_shaped(admin, strlen(admin)));
    remember(admin);
    call_free(admin, "POST", "/v1/projects", "{\"Name\":\"Apub\",\"Visibility\":\"public\"}", 201);
    call_free(admin, "POST", "/v1/projects", "{\"Name\":\"Mpub\"}", 201);
    call_free(admin, "POST", "/v1/projects", "{\"Name\":\"Secret\",\"Visibility\":\"private\"}",
              201);
    call_free(admin, "POST", "/v1/projects", "{\"Name\":\"Zpriv\",\"Visibility\":\"private\"}",
              201);
    call_free(admin, "PUT", "/v1/projects/Secret/materials/Mat",
              "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5}}", 201);
    make_token("{\"scope\":\"read\",\"project\":\"Apub\"}", read_a);
    make_token("{\"scope\":\"write\",\"project\":\"Apub\"}", write_a);
    make_token("{\"scope\":\"admin\",\"project\":\"Apub\"}", admin_a);
    make_token("{\"scope\":\"read\",\"project\":\"Secret\"}", read_b);
    make_token("{\"scope\":\"write\",\"project\":\"Secret\"}", write_b);
    make_token("{\"scope\":\"write\",\"project\":null}", write_all);
    long id = make_token("{\"scope\":\"admin\",\"name\":\"revoked at once\"}", revoked);
    char path[64];
    snprintf(path, sizeof path, "/v1/tokens/%ld", id);
    call_free(admin, "DELETE", path, NULL, 204);
    return 0;
}

static int
teardown(void **state)
{
    int rc = server.pid > 0 ? th_server_stop(&server) : 0;
    server.own_dir = true;
    th_server_cleanup(&server);
    return rc == 0 ? 0 : -1;
}

static void
test_admin_token_file(void **state)
{
    char path[300];
    snprintf(path, sizeof path, "%s/admin.token", data_dir);
    struct stat sb;
    assert_int_equal(stat(path, &sb), 0);
    assert_true(S_ISREG(sb.st_mode));
    if ((sb.st_mode & 07777) != 0600)
        fail_msg("admin.token has mode %04o, want 0600", (unsigned)(sb.st_mode & 07777));
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    char text[200] = {0};
    size_t n = fread(text, 1, sizeof text - 1, f);
    fclose(f);
    assert_true(n == 39 && text[38] == '\n' && token_shaped(text, 38));
    call_free(admin, "GET", "/v1/tokens", NULL, 200); /* it is an admin token for all */
}

struct challenge_case {
    const char *what;
    const char *token;  /* sent as Bearer; NULL: none */
    const char *header; /* another Authorization header, or NULL */
    const char *method, *path, *body;
    long status;
    const char *www_authenticate; /* exact; NULL: must be absent */
    const char *rule, *location, *where;
};

static void
test_challenges(void **state)
{
    const struct challenge_case cases[] = {
        {"anonymous write", NULL, NULL, "PATCH", "/v1/projects/Apub", "{\"Title\":\"x\"}", 401,
         CHALLENGE, "R-API-AUTH", "header", "Authorization"},
        {"anonymous project create", NULL, NULL, "POST", "/v1/projects", "{\"Name\":\"X\"}", 401,
         CHALLENGE, "R-API-AUTH", "header", "Authorization"},
        {"anonymous token list", NULL, NULL, "GET", "/v1/tokens", NULL, 401, CHALLENGE,
         "R-API-AUTH", "header", "Authorization"},
        {"Basic scheme", NULL, "Authorization: Basic YWRtaW46YWRtaW4=", "GET", "/v1", NULL, 401,
         CHALLENGE, "R-API-AUTH", "header", "Authorization"},
        {"Digest scheme", NULL, "Authorization: Digest username=\"a\"", "GET", "/v1/projects/Apub",
         NULL, 401, CHALLENGE, "R-API-AUTH", "header", "Authorization"},
        {"unknown token", "idmat_AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA", NULL, "GET", "/v1", NULL, 401,
         INVALID_TOKEN, "R-API-AUTH", "header", "Authorization"},
        {"malformed token", "idmat_not-long-enough?", NULL, "GET", "/v1/projects", NULL, 401,
         INVALID_TOKEN, "R-API-AUTH", "header", "Authorization"},
        {"not ours at all", "eyJhbGciOiJIUzI1NiJ9.e30.x", NULL, "GET", "/v1", NULL, 401,
         INVALID_TOKEN, "R-API-AUTH", "header", "Authorization"},
        {"revoked token", revoked, NULL, "GET", "/v1/tokens", NULL, 401, INVALID_TOKEN,
         "R-API-AUTH", "header", "Authorization"},
        {"read token writes", read_a, NULL, "PATCH", "/v1/projects/Apub", "{\"Title\":\"x\"}", 403,
         CHALLENGE ", error=\"insufficient_scope\", scope=\"write\"", "R-API-SCOPE", "header",
         "Authorization"},
        {"write token of another project", write_b, NULL, "PUT", "/v1/projects/Apub/mappings/M",
         "{}", 403, CHALLENGE ", error=\"insufficient_scope\", scope=\"write\"", "R-API-SCOPE",
         "header", "Authorization"},
        {"write token deletes its project", write_a, NULL, "DELETE", "/v1/projects/Apub", NULL, 403,
         CHALLENGE ", error=\"insufficient_scope\", scope=\"admin\"", "R-API-SCOPE", "header",
         "Authorization"},
        {"write-all token creates a project", write_all, NULL, "POST", "/v1/projects",
         "{\"Name\":\"X\"}", 403, CHALLENGE ", error=\"insufficient_scope\", scope=\"admin\"",
         "R-API-SCOPE", "header", "Authorization"},
        {"project admin lists tokens", admin_a, NULL, "GET", "/v1/tokens", NULL, 403,
         CHALLENGE ", error=\"insufficient_scope\", scope=\"admin\"", "R-API-SCOPE", "header",
         "Authorization"},
        {"token in the query", NULL, NULL, "GET", "/v1/projects?access_token=idmat_x", NULL, 400,
         CHALLENGE ", error=\"invalid_request\"", "R-API-AUTH", "query", "access_token"},
        {"token in the query, and a good header", admin, NULL, "GET",
         "/v1/projects/Apub?access_token=whatever", NULL, 400,
         CHALLENGE ", error=\"invalid_request\"", "R-API-AUTH", "query", "access_token"},
        {"private project, anonymous", NULL, NULL, "GET", "/v1/projects/Secret", NULL, 404, NULL,
         "R-API-NOT-FOUND", NULL, NULL},
        {"private project, token of another", write_a, NULL, "PUT",
         "/v1/projects/Secret/materials/Mat", "{}", 404, NULL, "R-API-NOT-FOUND", NULL, NULL},
        {"allowed read", read_b, NULL, "GET", "/v1/projects/Secret", NULL, 200, NULL, NULL, NULL,
         NULL},
        {"scheme is case-insensitive", NULL, NULL, "GET", "/v1/tokens", NULL, 200, NULL, NULL, NULL,
         NULL},
    };
    char lower[200];
    snprintf(lower, sizeof lower, "Authorization: bEARER %s", admin);
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct challenge_case *c = &cases[i];
        const char *header = c->header;
        if (strcmp(c->what, "scheme is case-insensitive") == 0)
            header = lower;
        const char *hdrs[] = {"Content-Type: application/json", header, NULL};
        struct th_response r;
        assert_int_equal(th_request_as(&server, c->token, c->method, c->path, hdrs, c->body,
                                       c->body ? strlen(c->body) : 0, &r),
                         0);
        char got[300];
        const char *wa = th_header(&r, "WWW-Authenticate", got, sizeof got);
        if (r.status != c->status)
            fail_msg("%s: %s %s: status %ld, want %ld: %.300s", c->what, c->method, c->path,
                     r.status, c->status, r.body);
        if (c->www_authenticate == NULL && wa != NULL)
            fail_msg("%s: unexpected WWW-Authenticate: %s", c->what, wa);
        if (c->www_authenticate != NULL && (wa == NULL || strcmp(wa, c->www_authenticate) != 0))
            fail_msg("%s: WWW-Authenticate is [%s], want [%s]", c->what, wa ? wa : "(none)",
                     c->www_authenticate);
        if (c->status >= 400)
            th_assert_problem(&r, c->status, c->rule, c->location, c->where);
        th_response_free(&r);
    }
}

/* The response with what differs from request to request blanked: the request id and Date;
 * `from` replaced by `to` (names of the same length). Caller frees. */
static char *
normalized(const struct th_response *r, const char *from, const char *to)
{
    size_t n = strlen(r->headers) + strlen(r->body) + 8;
    char *out = calloc(1, n);
    assert_non_null(out);
    for (const char *line = r->headers; *line;) {
        const char *eol = strstr(line, "\r\n");
        size_t len = eol ? (size_t)(eol - line) + 2 : strlen(line);
        if (strncasecmp(line, "Date:", 5) != 0 && strncasecmp(line, "X-Request-Id:", 13) != 0)
            strncat(out, line, len);
        line += len;
    }
    cJSON *doc = th_json(r);
    cJSON_DeleteItemFromObjectCaseSensitive(doc, "request_id");
    char *body = cJSON_PrintUnformatted(doc);
    cJSON_Delete(doc);
    strcat(out, body);
    free(body);
    for (char *p = out; (p = strstr(p, from)) != NULL; p += strlen(to))
        memcpy(p, to, strlen(to));
    return out;
}

static void
test_private_is_404_as_missing(void **state)
{
    static const struct {
        const char *method, *suffix, *body;
    } reqs[] = {
        {"GET", "", NULL},
        {"PATCH", "", "{\"Title\":\"x\"}"},
        {"DELETE", "", NULL},
        {"GET", "/index", NULL},
        {"PUT", "/index", "{\"Version\":\"1.2\"}"},
        {"GET", "/materials", NULL},
        {"GET", "/materials/Mat", NULL},
        {"GET", "/textures/Nope", NULL},
        {"PUT", "/materials/Mat", "{}"},
        {"PATCH", "/materials/Mat", "{}"},
        {"DELETE", "/materials/Mat", NULL},
        {"PUT", "/mappings/New", "not even JSON"},
        {"GET", "/textures/Tex/images", NULL},
        {"GET", "/textures/Tex/images/diffuse_low.png", NULL},
        {"PUT", "/textures/Tex/images/diffuse_low.png", "not an image"},
        {"DELETE", "/textures/Tex/images/diffuse_low.png", NULL},
    };
    const char *tokens[] = {NULL, read_a, write_a, admin_a};
    const char *names[][2] = {{"Secret", "Absent"}, {"secret", "absent"}, {"SECRET", "ABSENT"}};
    for (size_t t = 0; t < sizeof tokens / sizeof tokens[0]; t++)
        for (size_t k = 0; k < sizeof names / sizeof names[0]; k++)
            for (size_t i = 0; i < sizeof reqs / sizeof reqs[0]; i++) {
                char priv[200], missing[200], detail[100];
                snprintf(priv, sizeof priv, "/v1/projects/%s%s", names[k][0], reqs[i].suffix);
                snprintf(missing, sizeof missing, "/v1/projects/%s%s", names[k][1], reqs[i].suffix);
                struct th_response a, b;
                const char *hdrs[] = {"Content-Type: application/json", NULL};
                size_t blen = reqs[i].body ? strlen(reqs[i].body) : 0;
                assert_int_equal(th_request_as(&server, tokens[t], reqs[i].method, priv, hdrs,
                                               reqs[i].body, blen, &a),
                                 0);
                assert_int_equal(th_request_as(&server, tokens[t], reqs[i].method, missing, hdrs,
                                               reqs[i].body, blen, &b),
                                 0);
                th_assert_problem(&a, 404, "R-API-NOT-FOUND", NULL, NULL);
                cJSON *doc = th_json(&a);
                snprintf(detail, sizeof detail, "no project named '%s'", names[k][0]);
                assert_string_equal(cJSON_GetObjectItem(doc, "detail")->valuestring, detail);
                cJSON_Delete(doc);
                char *na = normalized(&a, names[k][0], "@@@@@@");
                char *nb = normalized(&b, names[k][1], "@@@@@@");
                if (strcmp(na, nb) != 0)
                    fail_msg("%s %s as token #%zu differs from a missing project:\n%s\n----\n%s",
                             reqs[i].method, priv, t, na, nb);
                free(na);
                free(nb);
                th_response_free(&a);
                th_response_free(&b);
            }
}

/* The names GET /v1/projects lists for token, following `next` with limit. */
static void
listed(const char *token, int limit, char *out, size_t n)
{
    char path[600];
    snprintf(path, sizeof path, "/v1/projects?limit=%d", limit);
    out[0] = '\0';
    for (int pages = 0; pages < 20; pages++) {
        struct th_response r;
        call(token, "GET", path, NULL, 200, &r);
        cJSON *doc = th_json(&r);
        const cJSON *p;
        cJSON_ArrayForEach(p, cJSON_GetObjectItem(doc, "items"))
        {
            size_t used = strlen(out);
            snprintf(out + used, n - used, "%s%s", used ? " " : "",
                     cJSON_GetObjectItem(p, "Name")->valuestring);
        }
        const cJSON *next = cJSON_GetObjectItem(doc, "next");
        bool more = cJSON_IsString(next);
        if (more)
            snprintf(path, sizeof path, "%s", next->valuestring);
        cJSON_Delete(doc);
        th_response_free(&r);
        if (!more)
            return;
    }
    fail_msg("GET /v1/projects does not end");
}

static void
test_listing_filtered(void **state)
{
    const struct {
        const char *who, *token, *want;
    } cases[] = {
        {"anonymous", NULL, "Apub Mpub"},
        {"read-A", read_a, "Apub Mpub"},
        {"admin-A", admin_a, "Apub Mpub"},
        {"read-B", read_b, "Apub Mpub Secret"},
        {"write-B", write_b, "Apub Mpub Secret"},
        {"write for all", write_all, "Apub Mpub Secret Zpriv"},
        {"admin", admin, "Apub Mpub Secret Zpriv"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        for (int limit = 1; limit <= 100; limit += 99) {
            char got[300];
            listed(cases[i].token, limit, got, sizeof got);
            if (strcmp(got, cases[i].want) != 0)
                fail_msg("GET /v1/projects?limit=%d as %s lists [%s], want [%s]", limit,
                         cases[i].who, got, cases[i].want);
        }
}

static void
expect_invalid_token(const char *token)
{
    struct th_response r;
    call(token, "GET", "/v1", NULL, 401, &r);
    char wa[200];
    assert_non_null(th_header(&r, "WWW-Authenticate", wa, sizeof wa));
    assert_string_equal(wa, INVALID_TOKEN);
    th_response_free(&r);
}

static void
test_cli_tokens(void **state)
{
    char *out = NULL, *err = NULL;
    const char *create[] = {"token",     "create",    "--data-dir", data_dir, "--scope",
                            "read",      "--project", "Secret",     "--name", "cli-made",
                            "--expires", "30",        NULL};
    assert_int_equal(th_run_split(create, &out, &err), 0);
    /* stdout: the token and a newline, nothing else */
    size_t len = strlen(out);
    if (!(len == 39 && out[38] == '\n' && token_shaped(out, 38)))
        fail_msg("token create printed [%s] on stdout, want one line idmat_ + 32 characters", out);
    char secret[128];
    snprintf(secret, sizeof secret, "%.38s", out);
    remember(secret);
    long long id = 0;
    const char *said = strstr(err, "created token ");
    assert_non_null(said);
    assert_int_equal(sscanf(said, "created token %lld", &id), 1);
    assert_null(strstr(err, secret));
    free(out);
    free(err);

    /* the running server takes it at once */
    call_free(secret, "GET", "/v1/projects/Secret/materials/Mat", NULL, 200);
    call_free(secret, "PATCH", "/v1/projects/Secret", "{\"Title\":\"x\"}", 403);

    const char *list[] = {"token", "list", "--data-dir", data_dir, NULL};
    assert_int_equal(th_run_split(list, &out, &err), 0);
    char idtext[32];
    snprintf(idtext, sizeof idtext, "%lld ", id);
    const char *line = strstr(out, "cli-made");
    if (line == NULL || strstr(out, idtext) == NULL || strstr(out, "Secret") == NULL)
        fail_msg("token list does not show token %lld:\n%s", id, out);
    for (size_t i = 0; i < n_secrets; i++)
        if (strstr(out, secrets[i]) != NULL || strstr(err, secrets[i]) != NULL)
            fail_msg("token list shows a secret:\n%s", out);
    free(out);
    free(err);

    char idarg[32];
    snprintf(idarg, sizeof idarg, "%lld", id);
    const char *revoke[] = {"token", "revoke", "--data-dir", data_dir, idarg, NULL};
    assert_int_equal(th_run_split(revoke, &out, &err), 0);
    free(out);
    free(err);
    expect_invalid_token(secret);
    assert_int_equal(th_run_split(list, &out, &err), 0);
    line = strstr(out, "cli-made");
    assert_non_null(line);
    const char *eol = strchr(line, '\n');
    const char *rev = strstr(line, "revoked");
    assert_true(rev != NULL && (eol == NULL || rev < eol));
    free(out);
    free(err);

    /* refusals: exit 2, nothing on stdout */
    const char *bad[][12] = {
        {"token", "create", "--data-dir", data_dir, "--scope", "read", "--project", "nosuch", NULL},
        {"token", "create", "--data-dir", data_dir, "--scope", "root", NULL},
        {"token", "create", "--data-dir", data_dir, "--scope", "Read", NULL},
        {"token", "create", "--data-dir", data_dir, NULL},
        {"token", "create", "--data-dir", data_dir, "--scope", "read", "--expires", "0", NULL},
        {"token", "revoke", "--data-dir", data_dir, "999999", NULL},
        {"token", "revoke", "--data-dir", data_dir, "12x", NULL},
        {"token", "frobnicate", "--data-dir", data_dir, NULL},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        int rc = th_run_split(bad[i], &out, &err);
        if (rc != 2 || out[0] != '\0' || err[0] == '\0')
            fail_msg("idmatd %s %s ... %s: exit %d, stdout [%s], stderr [%s]; want 2, nothing, "
                     "a message",
                     bad[i][0], bad[i][1], bad[i][5] ? bad[i][5] : "", rc, out, err);
        free(out);
        free(err);
    }
}

static bool
has_member(const cJSON *o, const char *name)
{
    return cJSON_GetObjectItemCaseSensitive(o, name) != NULL;
}

static void
assert_no_secret(const char *what, const char *text)
{
    for (size_t i = 0; i < n_secrets; i++)
        if (strstr(text, secrets[i]) != NULL)
            fail_msg("%s contains the secret of a token: %.300s", what, text);
}

static void
test_tokens_api(void **state)
{
    struct th_response r;
    call(admin, "POST", "/v1/tokens",
         "{\"scope\":\"write\",\"project\":\"Apub\",\"name\":\"api-made\",\"expires_days\":7}", 201,
         &r);
    char cc[100], loc[100];
    assert_non_null(th_header(&r, "Cache-Control", cc, sizeof cc));
    assert_string_equal(cc, "no-store");
    assert_non_null(th_header(&r, "Location", loc, sizeof loc));
    cJSON *doc = th_json(&r);
    const cJSON *tok = cJSON_GetObjectItemCaseSensitive(doc, "token");
    assert_true(cJSON_IsString(tok) && token_shaped(tok->valuestring, strlen(tok->valuestring)));
    char secret[128], want_loc[64];
    snprintf(secret, sizeof secret, "%s", tok->valuestring);
    remember(secret);
    long id = (long)cJSON_GetObjectItemCaseSensitive(doc, "id")->valuedouble;
    snprintf(want_loc, sizeof want_loc, "/v1/tokens/%ld", id);
    assert_string_equal(loc, want_loc);
    assert_string_equal(cJSON_GetObjectItem(doc, "scope")->valuestring, "write");
    assert_string_equal(cJSON_GetObjectItem(doc, "project")->valuestring, "Apub");
    assert_true(cJSON_IsString(cJSON_GetObjectItem(doc, "expires_at")));
    cJSON_Delete(doc);
    th_response_free(&r);

    call_free(secret, "PATCH", "/v1/projects/Apub", "{\"Title\":\"by the api token\"}", 200);

    /* listed and shown, never with a secret */
    call(admin, "GET", "/v1/tokens", NULL, 200, &r);
    assert_no_secret("GET /v1/tokens", r.body);
    doc = th_json(&r);
    bool found = false;
    const cJSON *t;
    cJSON_ArrayForEach(t, cJSON_GetObjectItem(doc, "items"))
    {
        assert_false(has_member(t, "token"));
        assert_false(has_member(t, "hash"));
        if ((long)cJSON_GetObjectItem(t, "id")->valuedouble == id)
            found = true;
    }
    assert_true(found);
    cJSON_Delete(doc);
    th_response_free(&r);
    call(admin, "GET", loc, NULL, 200, &r);
    assert_no_secret(loc, r.body);
    doc = th_json(&r);
    assert_false(has_member(doc, "token"));
    assert_false(cJSON_IsTrue(cJSON_GetObjectItem(doc, "revoked")));
    cJSON_Delete(doc);
    th_response_free(&r);

    /* only an admin for all projects manages tokens */
    const char *not_admins[] = {read_a, write_a, admin_a, read_b, write_all};
    for (size_t i = 0; i < sizeof not_admins / sizeof not_admins[0]; i++) {
        call(not_admins[i], "POST", "/v1/tokens", "{\"scope\":\"admin\"}", 403, &r);
        th_assert_problem(&r, 403, "R-API-SCOPE", "header", "Authorization");
        th_response_free(&r);
        call_free(not_admins[i], "GET", "/v1/tokens", NULL, 403);
        call_free(not_admins[i], "GET", loc, NULL, 403);
        call_free(not_admins[i], "DELETE", loc, NULL, 403);
    }
    call_free(secret, "PATCH", "/v1/projects/Apub", "{\"Title\":\"still good\"}", 200);

    /* bad requests */
    call(admin, "POST", "/v1/tokens", "{\"scope\":\"root\"}", 422, &r);
    th_assert_problem(&r, 422, "R-API-SCHEMA", "pointer", "/scope");
    th_response_free(&r);
    call(admin, "POST", "/v1/tokens", "{\"scope\":\"read\",\"project\":\"nosuch\"}", 422, &r);
    th_assert_problem(&r, 422, "R-API-NOT-FOUND", "pointer", "/project");
    th_response_free(&r);
    call_free(admin, "GET", "/v1/tokens/999999", NULL, 404);
    call_free(admin, "DELETE", "/v1/tokens/999999", NULL, 404);
    call_free(admin, "GET", "/v1/tokens/abc", NULL, 404);

    /* revocation takes effect at once, and is shown */
    call_free(admin, "DELETE", loc, NULL, 204);
    expect_invalid_token(secret);
    call(admin, "GET", loc, NULL, 200, &r);
    doc = th_json(&r);
    assert_true(cJSON_IsTrue(cJSON_GetObjectItem(doc, "revoked")));
    cJSON_Delete(doc);
    th_response_free(&r);
    call_free(admin, "DELETE", loc, NULL, 204); /* idempotent */
}

static void
test_query_token_refused_and_redacted(void **state)
{
    static const char *const forms[][2] = {
        {"/v1/projects?access_token=", ""},
        {"/v1/projects/Apub?limit=5&access_token=", "&x=1"},
        {"/v1?Access_Token=", ""},
        {"/v1?access%5Ftoken=", ""},
        {"/v1/projects/Secret?access_token=", ""},
    };
    for (size_t i = 0; i < sizeof forms / sizeof forms[0]; i++) {
        char path[300], rid[64], rid_hdr[100];
        snprintf(path, sizeof path, "%s%s%s", forms[i][0], write_b, forms[i][1]);
        snprintf(rid, sizeof rid, "query-token-%zu", i);
        snprintf(rid_hdr, sizeof rid_hdr, "X-Request-Id: %s", rid);
        const char *hdrs[] = {rid_hdr, NULL};
        struct th_response r;
        assert_int_equal(th_request_as(&server, NULL, "GET", path, hdrs, NULL, 0, &r), 0);
        th_assert_problem(&r, 400, "R-API-AUTH", "query", "access_token");
        char wa[200];
        assert_non_null(th_header(&r, "WWW-Authenticate", wa, sizeof wa));
        assert_string_equal(wa, CHALLENGE ", error=\"invalid_request\"");
        th_response_free(&r);
        char needle[80];
        snprintf(needle, sizeof needle, "\"request_id\":\"%s\"", rid);
        if (!th_log_wait(&server, needle, "=REDACTED", 5000)) {
            th_dump_log(&server);
            fail_msg("the access line of %s... does not show the token as REDACTED", forms[i][0]);
        }
    }
    /* a short value is redacted as a whole too */
    const char *hdrs[] = {"X-Request-Id: query-token-short", NULL};
    struct th_response r;
    assert_int_equal(th_request_as(&server, NULL, "GET", "/v1?access_token=ab", hdrs, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 400);
    th_response_free(&r);
    if (!th_log_wait(&server, "\"request_id\":\"query-token-short\"", "access_token=REDACTED",
                     5000)) {
        th_dump_log(&server);
        fail_msg("the access line of ?access_token=ab does not say REDACTED");
    }
}

static void
file_stat(const char *path, struct stat *sb)
{
    if (stat(path, sb) != 0)
        fail_msg("%s is missing", path);
}

static void
test_admin_token_not_recreated(void **state)
{
    char path[300];
    snprintf(path, sizeof path, "%s/admin.token", data_dir);
    struct stat before, after;
    file_stat(path, &before);

    assert_int_equal(th_server_stop(&server), 0);
    th_server_start(&server, data_dir, NULL);
    file_stat(path, &after);
    assert_int_equal(before.st_ino, after.st_ino);
    assert_int_equal(before.st_size, after.st_size);
    assert_true(before.st_mtim.tv_sec == after.st_mtim.tv_sec &&
                before.st_mtim.tv_nsec == after.st_mtim.tv_nsec);
    assert_string_equal(server.token, admin);
    call_free(admin, "GET", "/v1/tokens", NULL, 200);

    /* the operator stored it elsewhere and removed the file, as the log advises */
    assert_int_equal(unlink(path), 0);
    assert_int_equal(th_server_stop(&server), 0);
    th_server_start(&server, data_dir, NULL);
    if (access(path, F_OK) == 0)
        fail_msg("a second start made a new admin.token");
    assert_string_equal(server.token, "");
    call_free(admin, "GET", "/v1/tokens", NULL, 200);
}

static const char *scan_label; /* a token label that must be found, proving the scan reads */
static bool label_seen;

static int
scan_file(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    if (flag != FTW_F)
        return 0;
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        fail_msg("cannot read %s", path);
    char *data = malloc((size_t)sb->st_size + 1);
    assert_non_null(data);
    size_t n = fread(data, 1, (size_t)sb->st_size, f);
    fclose(f);
    data[n] = '\0';
    bool is_admin_file = strcmp(path + strlen(path) - 12, "/admin.token") == 0;
    for (size_t i = 0; i < n_secrets; i++) {
        if (is_admin_file && strcmp(secrets[i], admin) == 0)
            continue; /* that file is where the admin token is meant to be */
        if (memmem(data, n, secrets[i], strlen(secrets[i])) != NULL)
            fail_msg("%s contains the secret of token #%zu in plain text", path, i);
    }
    if (memmem(data, n, scan_label, strlen(scan_label)) != NULL)
        label_seen = true;
    free(data);
    return 0;
}

static void
test_no_secret_at_rest(void **state)
{
    assert_true(n_secrets >= 10);
    /* stopped: the WAL is checkpointed into idmat.db; on PostgreSQL, the database is dumped
     * into the data directory to be scanned with it */
    assert_int_equal(th_server_stop(&server), 0);
    char dump[400];
    snprintf(dump, sizeof dump, "%s/database.sql", data_dir);
    bool dumped = th_store_dump(data_dir, dump);
    scan_label = "api-made";
    label_seen = false;
    assert_int_equal(nftw(data_dir, scan_file, 16, FTW_PHYS), 0);
    assert_true(label_seen);
    if (dumped)
        unlink(dump);
    struct stat sb;
    file_stat(server.log_path, &sb);
    scan_label = "REDACTED";
    label_seen = false;
    scan_file(server.log_path, &sb, FTW_F, NULL);
    assert_true(label_seen);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_admin_token_file),
        cmocka_unit_test(test_challenges),
        cmocka_unit_test(test_private_is_404_as_missing),
        cmocka_unit_test(test_listing_filtered),
        cmocka_unit_test(test_cli_tokens),
        cmocka_unit_test(test_tokens_api),
        cmocka_unit_test(test_query_token_refused_and_redacted),
        cmocka_unit_test(test_admin_token_not_recreated),
        cmocka_unit_test(test_no_secret_at_rest),
    };
    return th_run_group_tests(tests, setup, teardown);
}
