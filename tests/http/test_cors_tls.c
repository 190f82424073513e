/*
 * CORS and TLS as browsers and operators meet them: --cors-origin lets the listed origins (and
 * only those) read answers and pass preflights; without it there are no CORS headers at all.
 * --tls-cert/--tls-key serve HTTPS with that certificate (generated here with the openssl
 * command, which this test needs: it fails, not skips, without it); plain HTTP on that port
 * gets no answer, and a missing, unreadable or mismatched certificate or key ends start-up
 * with exit status 2 and a message.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "harness.h"

#define DEALER "https://dealer.example"
#define OTHER "https://b.example"

/* The server of the running test; stopped by stop_server() when a test fails half-way. */
static struct th_server srv;

static int
stop_server(void **state)
{
    if (srv.pid > 0)
        th_server_stop(&srv);
    th_server_cleanup(&srv);
    memset(&srv, 0, sizeof srv);
    return 0;
}

/* True when some header line `name` of r has token among its comma-separated values. */
static bool
header_has(const struct th_response *r, const char *name, const char *token)
{
    size_t nl = strlen(name);
    for (const char *line = r->headers; line && *line;) {
        const char *eol = strstr(line, "\r\n");
        size_t len = eol ? (size_t)(eol - line) : strlen(line);
        if (len > nl && line[nl] == ':' && strncasecmp(line, name, nl) == 0) {
            char value[1024];
            snprintf(value, sizeof value, "%.*s", (int)(len - nl - 1), line + nl + 1);
            for (char *save = NULL, *t = strtok_r(value, ",", &save); t;
                 t = strtok_r(NULL, ",", &save)) {
                while (*t == ' ')
                    t++;
                size_t tl = strlen(t);
                while (tl > 0 && t[tl - 1] == ' ')
                    t[--tl] = '\0';
                if (strcasecmp(t, token) == 0)
                    return true;
            }
        }
        line = eol ? eol + 2 : NULL;
    }
    return false;
}

static bool
has_cors_header(const struct th_response *r)
{
    for (const char *line = r->headers; line && *line;) {
        if (strncasecmp(line, "Access-Control-", 15) == 0)
            return true;
        const char *eol = strstr(line, "\r\n");
        line = eol ? eol + 2 : NULL;
    }
    return false;
}

static void
get_with_origin(const struct th_server *s, const char *token, const char *method, const char *path,
                const char *origin, const char *request_method, struct th_response *r)
{
    char o[200], m[100];
    snprintf(o, sizeof o, "Origin: %s", origin);
    snprintf(m, sizeof m, "Access-Control-Request-Method: %s",
             request_method ? request_method : "");
    const char *hdrs[] = {o, request_method ? m : NULL,
                          request_method ? "Access-Control-Request-Headers: authorization, "
                                           "content-type, if-match"
                                         : NULL,
                          NULL};
    assert_int_equal(th_request_as(s, token, method, path, hdrs, NULL, 0, r), 0);
}

static void
test_cors_listed_origins(void **state)
{
    const char *extra[] = {"--cors-origin", DEALER, "--cors-origin", OTHER, NULL};
    th_server_start(&srv, NULL, extra);
    char v[300];
    struct th_response r;

    const char *allowed[] = {DEALER, OTHER};
    for (size_t i = 0; i < 2; i++) {
        get_with_origin(&srv, NULL, "GET", "/v1/projects", allowed[i], NULL, &r);
        assert_int_equal(r.status, 200);
        assert_non_null(th_header(&r, "Access-Control-Allow-Origin", v, sizeof v));
        assert_string_equal(v, allowed[i]);
        assert_true(header_has(&r, "Vary", "Origin"));
        th_response_free(&r);
    }

    /* an error answer is readable by the page too, challenge included */
    const char *patch_hdrs[] = {"Origin: " DEALER, "Content-Type: application/json", NULL};
    assert_int_equal(th_request_as(&srv, NULL, "PATCH", "/v1/projects/A", patch_hdrs, "{}", 2, &r),
                     0);
    assert_true(r.status == 401 || r.status == 404);
    assert_non_null(th_header(&r, "Access-Control-Allow-Origin", v, sizeof v));
    assert_string_equal(v, DEALER);
    assert_true(header_has(&r, "Access-Control-Expose-Headers", "WWW-Authenticate"));
    assert_true(header_has(&r, "Access-Control-Expose-Headers", "ETag"));
    /* a mirror needs the index revision, a viewer the real size of a derivative */
    assert_true(header_has(&r, "Access-Control-Expose-Headers", "Idmat-Revision"));
    assert_true(header_has(&r, "Access-Control-Expose-Headers", "X-Image-Width"));
    th_response_free(&r);

    /* anything else is not allowed, however close */
    const char *refused[] = {"https://evil.example",
                             "https://dealer.example.evil.example",
                             "https://dealer.exampl",
                             "http://dealer.example",
                             "null",
                             DEALER ", " OTHER};
    for (size_t i = 0; i < sizeof refused / sizeof refused[0]; i++) {
        get_with_origin(&srv, NULL, "GET", "/v1/projects", refused[i], NULL, &r);
        assert_int_equal(r.status, 200);
        if (th_header(&r, "Access-Control-Allow-Origin", v, sizeof v) != NULL)
            fail_msg("Origin %s got Access-Control-Allow-Origin: %s", refused[i], v);
        assert_true(header_has(&r, "Vary", "Origin")); /* caches keep the answers apart */
        th_response_free(&r);
    }

    /* no Origin: a plain request, no CORS answer */
    assert_int_equal(th_request_as(&srv, NULL, "GET", "/v1", NULL, NULL, 0, &r), 0);
    assert_null(th_header(&r, "Access-Control-Allow-Origin", v, sizeof v));
    th_response_free(&r);

    assert_int_equal(th_server_stop(&srv), 0);
    th_server_cleanup(&srv);
}

static void
test_cors_preflight(void **state)
{
    const char *extra[] = {"--cors-origin", DEALER, "--cors-origin", OTHER, NULL};
    th_server_start(&srv, NULL, extra);
    char v[300];
    struct th_response r;

    /* a browser's preflight carries no credentials; the project need not exist */
    get_with_origin(&srv, NULL, "OPTIONS", "/v1/projects/A/materials/X", DEALER, "PUT", &r);
    assert_int_equal(r.status, 204);
    assert_non_null(th_header(&r, "Access-Control-Allow-Origin", v, sizeof v));
    assert_string_equal(v, DEALER);
    assert_true(header_has(&r, "Access-Control-Allow-Methods", "PUT"));
    assert_true(header_has(&r, "Access-Control-Allow-Methods", "PATCH"));
    assert_true(header_has(&r, "Access-Control-Allow-Methods", "DELETE"));
    assert_true(header_has(&r, "Access-Control-Allow-Headers", "Authorization"));
    assert_true(header_has(&r, "Access-Control-Allow-Headers", "Content-Type"));
    assert_true(header_has(&r, "Access-Control-Allow-Headers", "If-Match"));
    assert_non_null(th_header(&r, "Access-Control-Max-Age", v, sizeof v));
    assert_true(atol(v) > 0);
    assert_true(header_has(&r, "Vary", "Origin"));
    th_response_free(&r);

    get_with_origin(&srv, NULL, "OPTIONS", "/v1/projects", OTHER, "POST", &r);
    assert_int_equal(r.status, 204);
    assert_true(header_has(&r, "Access-Control-Allow-Methods", "POST"));
    th_response_free(&r);

    /* an unlisted origin's preflight gets nothing that would let the browser go on */
    get_with_origin(&srv, NULL, "OPTIONS", "/v1/projects/A/materials/X", "https://evil.example",
                    "PUT", &r);
    assert_null(th_header(&r, "Access-Control-Allow-Origin", v, sizeof v));
    assert_null(th_header(&r, "Access-Control-Allow-Methods", v, sizeof v));
    assert_null(th_header(&r, "Access-Control-Allow-Headers", v, sizeof v));
    th_response_free(&r);

    assert_int_equal(th_server_stop(&srv), 0);
    th_server_cleanup(&srv);
}

static void
test_cors_comma_separated_and_env(void **state)
{
    char v[300];
    struct th_response r;
    /* one flag with a list; the variable with a list written with spaces */
    const char *extra[] = {"--cors-origin", "https://x.example,https://y.example", NULL};
    th_server_start(&srv, NULL, extra);
    get_with_origin(&srv, NULL, "GET", "/v1", "https://y.example", NULL, &r);
    assert_non_null(th_header(&r, "Access-Control-Allow-Origin", v, sizeof v));
    assert_string_equal(v, "https://y.example");
    th_response_free(&r);
    assert_int_equal(th_server_stop(&srv), 0);
    th_server_cleanup(&srv);

    setenv("IDMATD_CORS_ORIGIN", "https://x.example, https://y.example", 1);
    th_server_start(&srv, NULL, NULL);
    unsetenv("IDMATD_CORS_ORIGIN");
    const char *origins[] = {"https://x.example", "https://y.example"};
    for (size_t i = 0; i < 2; i++) {
        get_with_origin(&srv, NULL, "GET", "/v1", origins[i], NULL, &r);
        if (th_header(&r, "Access-Control-Allow-Origin", v, sizeof v) == NULL ||
            strcmp(v, origins[i]) != 0)
            fail_msg("IDMATD_CORS_ORIGIN=\"https://x.example, https://y.example\" does not allow "
                     "%s",
                     origins[i]);
        th_response_free(&r);
    }
    assert_int_equal(th_server_stop(&srv), 0);
    th_server_cleanup(&srv);
}

static void
test_no_cors_by_default(void **state)
{
    th_server_start(&srv, NULL, NULL);
    struct th_response r;
    const char *methods[] = {"GET", "OPTIONS"};
    for (size_t i = 0; i < 2; i++) {
        get_with_origin(&srv, NULL, methods[i], "/v1/projects/A/materials/X", DEALER,
                        i == 1 ? "PUT" : NULL, &r);
        if (has_cors_header(&r) || header_has(&r, "Vary", "Origin"))
            fail_msg("%s without --cors-origin answered CORS headers:\n%s", methods[i], r.headers);
        th_response_free(&r);
    }
    get_with_origin(&srv, NULL, "GET", "/v1/projects", DEALER, NULL, &r);
    assert_int_equal(r.status, 200);
    assert_false(has_cors_header(&r));
    th_response_free(&r);
    assert_int_equal(th_server_stop(&srv), 0);
    th_server_cleanup(&srv);
}

/* ---- TLS ----------------------------------------------------------------------------------- */

static char tls_dir[256];
static char cert[300], key[300], other_key[300], garbage[300], empty[300], lsan_supp[300];

static void
shell(const char *cmd)
{
    int rc = system(cmd);
    if (rc != 0)
        fail_msg("`%s` failed (status %d)", cmd, rc);
}

static int
tls_setup(void **state)
{
    if (system("openssl version >/dev/null 2>&1") != 0)
        fail_msg("the openssl command is not installed: this test makes its certificates with "
                 "it (Debian: apt-get install openssl)");
    const char *tmp = getenv("TMPDIR");
    snprintf(tls_dir, sizeof tls_dir, "%s/idmatd-tls-XXXXXX", tmp ? tmp : "/tmp");
    if (mkdtemp(tls_dir) == NULL)
        fail_msg("mkdtemp: %s", strerror(errno));
    snprintf(cert, sizeof cert, "%s/cert.pem", tls_dir);
    snprintf(key, sizeof key, "%s/key.pem", tls_dir);
    snprintf(other_key, sizeof other_key, "%s/other-key.pem", tls_dir);
    snprintf(garbage, sizeof garbage, "%s/garbage.pem", tls_dir);
    snprintf(empty, sizeof empty, "%s/empty.pem", tls_dir);
    char cmd[2048];
    snprintf(cmd, sizeof cmd,
             "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes "
             "-keyout '%s' -out '%s' -days 2 -subj /CN=127.0.0.1 "
             "-addext subjectAltName=IP:127.0.0.1 >/dev/null 2>&1",
             key, cert);
    shell(cmd);
    snprintf(cmd, sizeof cmd,
             "openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out '%s' "
             ">/dev/null 2>&1",
             other_key);
    shell(cmd);
    FILE *f = fopen(garbage, "w");
    assert_non_null(f);
    fputs("-----BEGIN CERTIFICATE-----\nnot base64 at all\n-----END CERTIFICATE-----\n", f);
    fclose(f);
    f = fopen(empty, "w");
    assert_non_null(f);
    fclose(f);
    /* GnuTLS keeps what it parsed of a bad certificate when libmicrohttpd gives up on it: not
     * ours to fix, and the process is exiting; LeakSanitizer is told to look past it only. */
    snprintf(lsan_supp, sizeof lsan_supp, "%s/lsan.supp", tls_dir);
    f = fopen(lsan_supp, "w");
    assert_non_null(f);
    fputs("leak:libgnutls.so\nleak:libtasn1.so\n", f);
    fclose(f);
    return 0;
}

static int
remove_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    return remove(path);
}

static int
tls_teardown(void **state)
{
    if (tls_dir[0])
        nftw(tls_dir, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
    return 0;
}

static void
test_https_serves(void **state)
{
    const char *extra[] = {"--tls-cert", cert, "--tls-key", key, NULL};
    th_server_start(&srv, NULL, extra);
    char url[200];
    struct th_response r;

    snprintf(url, sizeof url, "https://127.0.0.1:%d/healthz", srv.port);
    if (th_request_url(url, NULL, cert, "GET", NULL, NULL, 0, &r) != 0) {
        th_dump_log(&srv);
        fail_msg("no HTTPS answer from %s (certificate %s)", url, cert);
    }
    assert_int_equal(r.status, 200);
    assert_non_null(strstr(r.body, "ok"));
    th_response_free(&r);

    /* the API works over it, tokens included */
    snprintf(url, sizeof url, "https://127.0.0.1:%d/v1/tokens", srv.port);
    assert_int_equal(th_request_url(url, srv.token, cert, "GET", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);

    /* the certificate served is that one: without trusting it, verification fails */
    snprintf(url, sizeof url, "https://127.0.0.1:%d/healthz", srv.port);
    assert_int_equal(th_request_url(url, NULL, NULL, "GET", NULL, NULL, 0, &r), -1);
    th_response_free(&r);

    /* plain HTTP to the TLS port gets no HTTP answer */
    snprintf(url, sizeof url, "http://127.0.0.1:%d/healthz", srv.port);
    int rc = th_request_url(url, NULL, NULL, "GET", NULL, NULL, 0, &r);
    if (rc == 0)
        fail_msg("plain HTTP on the TLS port was answered %ld", r.status);
    th_response_free(&r);

    /* and the server is still fine after that */
    snprintf(url, sizeof url, "https://127.0.0.1:%d/healthz", srv.port);
    assert_int_equal(th_request_url(url, NULL, cert, "GET", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);

    assert_int_equal(th_server_stop(&srv), 0);
    th_server_cleanup(&srv);
}

/* Runs `idmatd serve` with args on a fresh data directory, expecting it to give up: returns
 * its exit status and its output (caller frees). Fails the test if it starts serving. */
static int
serve_expecting_exit(const char *const *args, char **output)
{
    char dir[300], out_path[320];
    snprintf(dir, sizeof dir, "%s/data-XXXXXX", tls_dir);
    if (mkdtemp(dir) == NULL)
        fail_msg("mkdtemp: %s", strerror(errno));
    snprintf(out_path, sizeof out_path, "%s.out", dir);
    const char *argv[32] = {"serve", "--port", "0", "--data-dir", dir, "--threads", "1"};
    size_t n = 7;
    for (size_t i = 0; args[i] != NULL && n < 31; i++)
        argv[n++] = args[i];
    argv[n] = NULL;
    char lsan[1024];
    const char *was = getenv("LSAN_OPTIONS");
    snprintf(lsan, sizeof lsan, "LSAN_OPTIONS=%s%ssuppressions=%s", was ? was : "",
             was && *was ? ":" : "", lsan_supp);
    const char *env[] = {lsan, NULL};
    int fd = open(out_path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    assert_true(fd >= 0);
    pid_t pid = th_spawn(argv, env, fd, fd);
    close(fd);
    int status = 0;
    bool exited = false;
    for (int waited = 0; waited < 10000 && !exited; waited += 10) {
        exited = waitpid(pid, &status, WNOHANG) == pid;
        if (!exited)
            nanosleep(&(struct timespec){0, 10 * 1000 * 1000}, NULL);
    }
    if (!exited) {
        kill(pid, SIGKILL);
        waitpid(pid, &status, 0);
        fail_msg("idmatd serve %s %s ... started instead of refusing", args[0],
                 args[1] ? args[1] : "");
    }
    FILE *f = fopen(out_path, "r");
    assert_non_null(f);
    char *text = calloc(1, 8192);
    assert_non_null(text);
    size_t got = fread(text, 1, 8191, f);
    text[got] = '\0';
    fclose(f);
    *output = text;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

static void
test_tls_refusals(void **state)
{
    const struct {
        const char *what;
        const char *args[5];
        const char *says; /* a part of the message */
    } cases[] = {
        {"certificate without key", {"--tls-cert", cert, NULL}, "--tls-key"},
        {"key without certificate", {"--tls-key", key, NULL}, "--tls-cert"},
        {"key of another certificate", {"--tls-cert", cert, "--tls-key", other_key}, cert},
        {"certificate file missing",
         {"--tls-cert", "/nonexistent/cert.pem", "--tls-key", key},
         "/nonexistent/cert.pem"},
        {"key file missing",
         {"--tls-cert", cert, "--tls-key", "/nonexistent/key.pem"},
         "/nonexistent/key.pem"},
        {"certificate file empty", {"--tls-cert", empty, "--tls-key", key}, empty},
        {"certificate not PEM", {"--tls-cert", garbage, "--tls-key", key}, garbage},
        {"key is a directory", {"--tls-cert", cert, "--tls-key", tls_dir}, tls_dir},
        {"certificate and key swapped", {"--tls-cert", key, "--tls-key", cert}, key},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char *out = NULL;
        int rc = serve_expecting_exit(cases[i].args, &out);
        bool ok = rc == 2 && strstr(out, cases[i].says) != NULL;
        if (!ok)
            fprintf(stderr, "%s: exit %d, want 2 with a message naming %s; output:\n%s\n",
                    cases[i].what, rc, cases[i].says, out);
        free(out);
        if (!ok)
            fail_msg("idmatd serve did not refuse the TLS settings of \"%s\" as it should",
                     cases[i].what);
    }
}

int
main(void)
{
    const struct CMUnitTest cors[] = {
        cmocka_unit_test_teardown(test_cors_listed_origins, stop_server),
        cmocka_unit_test_teardown(test_cors_preflight, stop_server),
        cmocka_unit_test_teardown(test_cors_comma_separated_and_env, stop_server),
        cmocka_unit_test_teardown(test_no_cors_by_default, stop_server),
    };
    const struct CMUnitTest tls[] = {
        cmocka_unit_test_teardown(test_https_serves, stop_server),
        cmocka_unit_test_teardown(test_tls_refusals, stop_server),
    };
    int failed = th_run_group_tests_name("cors", cors, NULL, NULL);
    failed += th_run_group_tests_name("tls", tls, tls_setup, tls_teardown);
    return failed;
}
