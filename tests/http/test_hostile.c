/*
 * Hostile clients (ctest label `hostile`): requests built to cost the server memory, slots or
 * secrets. Each case asserts the answer, that the server still serves others afterwards, and
 * where it matters the memory bound (VmHWM of the daemon, from /proc) — never a time.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <errno.h>
#include <poll.h>
#include <regex.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mount.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "fixtures.h"
#include "harness.h"

static struct th_server server;

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    tf_project(&server, "Hostile");
    return 0;
}

/* A /proc/<pid>/status field in kB ("VmHWM", "VmRSS"); fails the test when absent. */
static long
proc_kb(pid_t pid, const char *field)
{
    char path[64], line[256];
    snprintf(path, sizeof path, "/proc/%d/status", (int)pid);
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    long kb = -1;
    size_t n = strlen(field);
    while (fgets(line, sizeof line, f) != NULL)
        if (strncmp(line, field, n) == 0 && line[n] == ':')
            kb = strtol(line + n + 1, NULL, 10);
    fclose(f);
    assert_true(kb >= 0);
    return kb;
}

/* Sends raw on a fresh connection and reads the answer until the server closes the connection
 * or timeout_ms passes without data; returns the bytes read (malloc'd, NUL-terminated). */
static char *
raw_exchange(const char *raw, size_t len, int timeout_ms, bool *closed)
{
    int fd = th_connect(&server);
    assert_true(fd >= 0);
    size_t off = 0;
    while (off < len) {
        ssize_t n = send(fd, raw + off, len - off, MSG_NOSIGNAL);
        if (n <= 0)
            break; /* the server may answer and close before it has all of it */
        off += (size_t)n;
    }
    size_t cap = 65536, used = 0;
    char *out = malloc(cap + 1);
    assert_non_null(out);
    *closed = false;
    for (;;) {
        struct pollfd p = {.fd = fd, .events = POLLIN};
        if (poll(&p, 1, timeout_ms) <= 0)
            break;
        ssize_t n = recv(fd, out + used, cap - used, 0);
        if (n <= 0) {
            *closed = true;
            break;
        }
        used += (size_t)n;
        if (used == cap) {
            cap *= 2;
            out = realloc(out, cap + 1);
            assert_non_null(out);
        }
    }
    out[used] = '\0';
    close(fd);
    return out;
}

static void
assert_serving(void)
{
    struct th_response r;
    assert_int_equal(th_request_as(&server, NULL, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
}

/* Deliver 1: a query of thousands of arguments used to exhaust libmicrohttpd's per-connection
 * pool: no answer, no completion callback, the request record leaked and a later shutdown
 * waited for it. Now: 414 problem+json, nothing kept, and SIGTERM finds nothing in flight. */
static void
test_query_flood(void **state)
{
    size_t args = 4500;
    char *raw = malloc(args * 4 + 128);
    assert_non_null(raw);
    size_t len = (size_t)sprintf(raw, "GET /v1?");
    for (size_t i = 0; i < args; i++)
        len += (size_t)sprintf(raw + len, "%sa=b", i ? "&" : "");
    len += (size_t)sprintf(raw + len, " HTTP/1.1\r\nHost: x\r\n\r\n");

    long rss_before = 0;
    for (int i = 0; i < 500; i++) {
        bool closed;
        char *answer = raw_exchange(raw, len, 5000, &closed);
        if (strncmp(answer, "HTTP/1.1 414", 12) != 0 ||
            strstr(answer, "application/problem+json") == NULL ||
            strstr(answer, "R-API-URI-LENGTH") == NULL)
            fail_msg("request %d: want a 414 problem, got: %.300s", i, answer);
        free(answer);
        if (i == 19) /* after the first few, so that pools and caches are warm */
            rss_before = proc_kb(server.pid, "VmRSS");
    }
    long rss_after = proc_kb(server.pid, "VmRSS");
    free(raw);
#ifndef __SANITIZE_ADDRESS__
    /* Under AddressSanitizer freed memory waits in its quarantine, so RSS grows whatever the
     * server does; there LeakSanitizer, judged by the harness when the server stops, checks
     * that nothing of the refused requests is kept. */
    if (rss_after - rss_before > 4096)
        fail_msg("RSS grew by %ld kB over 480 refused requests", rss_after - rss_before);
#else
    (void)rss_before;
    (void)rss_after;
#endif
    assert_serving();
}

/* Deliver 6: framing two parties could read differently is refused with 400 and the
 * connection closed, before any body is read. */
static void
test_strict_framing(void **state)
{
    static const struct {
        const char *raw;
        const char *header; /* the header the problem names */
    } cases[] = {
        {"POST /v1/projects HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nTransfer-Encoding: "
         "chunked\r\n\r\n5\r\nhello\r\n0\r\n\r\n",
         "Transfer-Encoding"},
        {"POST /v1/projects HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nContent-Length: 6\r\n\r\n"
         "hello!",
         "Content-Length"},
        {"POST /v1/projects HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: gzip\r\n\r\nxxxx",
         "Transfer-Encoding"},
        {"GET /v1 HTTP/1.1\r\nAccept: */*\r\n\r\n", "Host"},
        {"GET /v1 HTTP/1.1\r\nHost: x\r\nHost: y\r\n\r\n", "Host"},
        {"GET /v1 HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer a\r\nAuthorization: Bearer b\r\n"
         "\r\n",
         "Authorization"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        bool closed;
        char *answer = raw_exchange(cases[i].raw, strlen(cases[i].raw), 5000, &closed);
        char want[96];
        snprintf(want, sizeof want, "\"header\":\"%s\",\"rule\":\"R-API-FRAMING\"",
                 cases[i].header);
        if (strncmp(answer, "HTTP/1.1 400", 12) != 0 || strstr(answer, want) == NULL || !closed)
            fail_msg("case %zu: want 400 naming %s and a closed connection (closed: %d), got: "
                     "%.400s",
                     i, cases[i].header, closed, answer);
        free(answer);
    }
    /* a malformed Content-Length is refused by libmicrohttpd itself, with 400 */
    bool closed;
    static const char plus[] =
        "POST /v1/projects HTTP/1.1\r\nHost: x\r\nContent-Length: +5\r\n\r\nhello";
    char *answer = raw_exchange(plus, sizeof plus - 1, 5000, &closed);
    assert_true(strncmp(answer, "HTTP/1.1 400", 12) == 0);
    free(answer);
    /* HTTP/1.0 needs no Host */
    static const char v10[] = "GET /healthz HTTP/1.0\r\n\r\n";
    answer = raw_exchange(v10, sizeof v10 - 1, 5000, &closed);
    assert_true(strncmp(answer, "HTTP/1.1 200", 12) == 0 ||
                strncmp(answer, "HTTP/1.0 200", 12) == 0);
    free(answer);
    assert_serving();
}

/* Deliver 8: ETags are opaque — no project id or revision in them — and still work for
 * If-Match and If-None-Match, in their own project only. */
static void
test_opaque_etags(void **state)
{
    tf_project(&server, "EtagA");
    tf_project(&server, "EtagB");
    char ea[128], eb[128], ea2[128];
    struct th_response r;
    tf_call(&server, "PUT", "/v1/projects/EtagA/materials/M", "{\"Shininess\":2}", NULL, 201, &r);
    tf_etag(&r, ea, sizeof ea);
    th_response_free(&r);
    tf_call(&server, "PUT", "/v1/projects/EtagB/materials/M", "{\"Shininess\":2}", NULL, 201, &r);
    tf_etag(&r, eb, sizeof eb);
    th_response_free(&r);
    tf_call(&server, "PUT", "/v1/projects/EtagA/materials/M", "{\"Shininess\":3}", NULL, 200, &r);
    tf_etag(&r, ea2, sizeof ea2);
    th_response_free(&r);

    regex_t re;
    assert_int_equal(regcomp(&re, "^\"[A-Za-z0-9_-]{22}\"$", REG_EXTENDED | REG_NOSUB), 0);
    const char *tags[] = {ea, eb, ea2};
    for (size_t i = 0; i < 3; i++)
        if (regexec(&re, tags[i], 0, NULL, 0) != 0)
            fail_msg("ETag %s is not 22 opaque characters", tags[i]);
    regfree(&re);
    assert_string_not_equal(ea, eb);
    assert_string_not_equal(ea, ea2);

    char hdr[200];
    /* the old revision's tag no longer matches; the current one does */
    snprintf(hdr, sizeof hdr, "If-Match: %s", ea);
    tf_call(&server, "PUT", "/v1/projects/EtagA/materials/M", "{\"Shininess\":4}", hdr, 412, NULL);
    /* a tag of project B does not match in project A, even for the same revision number */
    snprintf(hdr, sizeof hdr, "If-Match: %s", eb);
    tf_call(&server, "PUT", "/v1/projects/EtagA/materials/M", "{\"Shininess\":4}", hdr, 412, NULL);
    snprintf(hdr, sizeof hdr, "If-Match: %s", ea2);
    tf_call(&server, "PUT", "/v1/projects/EtagA/materials/M", "{\"Shininess\":4}", hdr, 200, NULL);
    /* a forged tag of the old shape is not understood */
    tf_call(&server, "PUT", "/v1/projects/EtagA/materials/M", "{\"Shininess\":5}",
            "If-Match: \"1.1\"", 412, NULL);
}

/* Deliver 8: nothing shaped like a token reaches the log, wherever the client put it. */
static void
test_tokens_never_logged(void **state)
{
    static const char secret[] = "idmat_QmFkVG9rZW5JbkFRdWVyeVN0cmluZzEyMzQ1";
    char path[200];
    struct th_response r;
    snprintf(path, sizeof path, "/v1?token=%s&x=1", secret);
    const char *hdrs[] = {"X-Request-Id: redact-query", NULL};
    assert_int_equal(th_request_as(&server, NULL, "GET", path, hdrs, NULL, 0, &r), 0);
    th_response_free(&r);
    snprintf(path, sizeof path, "/v1/projects/%s", secret);
    const char *hdrs2[] = {"X-Request-Id: redact-path", NULL};
    assert_int_equal(th_request_as(&server, NULL, "GET", path, hdrs2, NULL, 0, &r), 0);
    th_response_free(&r);
    char ua[200];
    snprintf(ua, sizeof ua, "User-Agent: sync/1 (key idmat%%5f%s)", secret + 6);
    const char *hdrs3[] = {"X-Request-Id: redact-ua", ua, NULL};
    assert_int_equal(th_request_as(&server, NULL, "GET", "/v1", hdrs3, NULL, 0, &r), 0);
    th_response_free(&r);

    assert_true(th_log_wait(&server, "id=redact-query", "token=idmat_REDACTED&x=1", 5000));
    assert_true(th_log_wait(&server, "id=redact-path", "/v1/projects/idmat_REDACTED", 5000));
    assert_true(th_log_wait(&server, "id=redact-ua", "idmat_REDACTED)", 5000));
    assert_false(th_log_wait(&server, secret + 6, NULL, 0));
}

/* Deliver 7: a full disk answers JSON writes 507 (not 500), reads go on, and writes succeed
 * again once space is freed, without a restart. The data directory is a small tmpfs; the
 * test is skipped where mounting one is not permitted. */
static void
test_disk_full_is_507(void **state)
{
    char dir[] = "/tmp/idmat-full-XXXXXX";
    assert_non_null(mkdtemp(dir));
    if (mount("tmpfs", dir, "tmpfs", 0, "size=6m") != 0) {
        rmdir(dir);
        print_message("cannot mount a tmpfs here (%s): skipped\n", strerror(errno));
        skip();
    }
    struct th_server full;
    th_server_start(&full, dir, NULL);
    tf_project(&full, "Full");
    struct th_response r;
    tf_call(&full, "PUT", "/v1/projects/Full/materials/Kept", "{\"Shininess\":2}", NULL, 201, &r);
    th_response_free(&r);

    /* fill what is left of the file system */
    char ballast[300];
    snprintf(ballast, sizeof ballast, "%s/ballast", dir);
    FILE *f = fopen(ballast, "w");
    assert_non_null(f);
    static char block[65536];
    memset(block, 'x', sizeof block);
    while (fwrite(block, 1, sizeof block, f) == sizeof block && fflush(f) == 0)
        ;
    fclose(f);

    /* a write big enough to need new pages: refused with 507, never 500 */
    size_t n = 200000;
    char *doc = malloc(n + 64);
    assert_non_null(doc);
    int len = sprintf(doc, "{\"Shininess\":2,\"Extensions\":{\"pad\":\"");
    memset(doc + len, 'p', n);
    strcpy(doc + len + n, "\"}}");
    long status = 0;
    for (int i = 0; i < 8 && status != 507; i++) {
        char path[96];
        snprintf(path, sizeof path, "/v1/projects/Full/materials/Big%d", i);
        assert_int_equal(th_json_request(&full, "PUT", path, doc, &r), 0);
        status = r.status;
        if (status != 507 && status != 201)
            fail_msg("a write on a full disk answered %ld: %s", status, r.body);
        if (status == 507)
            th_assert_problem(&r, 507, NULL, NULL, NULL);
        th_response_free(&r);
    }
    assert_int_equal(status, 507);
    /* reads go on */
    tf_call(&full, "GET", "/v1/projects/Full/materials/Kept", NULL, NULL, 200, &r);
    th_response_free(&r);
    /* space back: the same write succeeds, no restart */
    unlink(ballast);
    assert_int_equal(th_json_request(&full, "PUT", "/v1/projects/Full/materials/After", doc, &r),
                     0);
    if (r.status != 201)
        fail_msg("after space was freed the write answered %ld: %s", r.status, r.body);
    th_response_free(&r);
    free(doc);
    assert_int_equal(th_server_stop(&full), 0);
    th_server_cleanup(&full);
    umount2(dir, MNT_DETACH);
    rmdir(dir);
}

/* Deliver 1, last part: after all of the above, a SIGTERM finds no request in flight (a leaked
 * request record would make it wait for --shutdown-timeout). */
static int
stop(void **state)
{
    int status = th_server_stop(&server);
    bool waited = th_log_wait(&server, "in flight", NULL, 0);
    if (waited) {
        print_error("the shutdown waited for requests that were no longer there\n");
        th_dump_log(&server);
    }
    th_server_cleanup(&server);
    return status == 0 && !waited ? 0 : -1;
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_query_flood),      cmocka_unit_test(test_strict_framing),
        cmocka_unit_test(test_opaque_etags),     cmocka_unit_test(test_tokens_never_logged),
        cmocka_unit_test(test_disk_full_is_507),
    };
    return th_run_group_tests(tests, start, stop);
}
