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
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/mount.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "fixtures.h"
#include "harness.h"

static struct th_server server;

/* What RSS may grow by where nothing is kept. Under AddressSanitizer freed memory sits in its
 * quarantine for a while (a leak is LeakSanitizer's to find there). */
#if defined(__SANITIZE_ADDRESS__)
#define RSS_SLACK_KB (64 * 1024)
#else
#define RSS_SLACK_KB 4096
#endif

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    tf_project(&server, "Hostile");
    return 0;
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
        char *answer = th_raw_exchange(&server, raw, len, 5000, &closed);
        if (strncmp(answer, "HTTP/1.1 414", 12) != 0 ||
            strstr(answer, "application/problem+json") == NULL ||
            strstr(answer, "R-API-URI-LENGTH") == NULL)
            fail_msg("request %d: want a 414 problem, got: %.300s", i, answer);
        free(answer);
        if (i == 19) /* after the first few, so that pools and caches are warm */
            rss_before = th_proc_kb(server.pid, "VmRSS");
    }
    long rss_after = th_proc_kb(server.pid, "VmRSS");
    free(raw);
    if (rss_after - rss_before > RSS_SLACK_KB)
        fail_msg("RSS grew by %ld kB over 480 refused requests", rss_after - rss_before);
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
        char *answer = th_raw_exchange(&server, cases[i].raw, strlen(cases[i].raw), 5000, &closed);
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
    char *answer = th_raw_exchange(&server, plus, sizeof plus - 1, 5000, &closed);
    assert_true(strncmp(answer, "HTTP/1.1 400", 12) == 0);
    free(answer);
    /* HTTP/1.0 needs no Host */
    static const char v10[] = "GET /healthz HTTP/1.0\r\n\r\n";
    answer = th_raw_exchange(&server, v10, sizeof v10 - 1, 5000, &closed);
    assert_true(strncmp(answer, "HTTP/1.1 200", 12) == 0 ||
                strncmp(answer, "HTTP/1.0 200", 12) == 0);
    free(answer);
    assert_serving();
}

/* Deliver 2: whatever will be refused is refused from the headers: the answer comes although
 * not a byte of the (400 MB) body is sent, and the connection is closed. */
static void
test_refused_from_headers(void **state)
{
    tf_project(&server, "Heads");
    char auth[200];
    snprintf(auth, sizeof auth, "Authorization: Bearer %s\r\n", server.token);
    static const struct {
        const char *method;
        const char *target;
        bool token;
        const char *type;
        const char *status;
        const char *rule;
    } cases[] = {
        {"PUT", "/v1/projects/bad.name/textures/T/images/diffuse_std.jpg", false, "image/jpeg",
         "404", "R-NAME-1"},
        {"PUT", "/v1/projects/NoSuch/textures/T/images/diffuse_std.jpg", false, "image/jpeg", "404",
         "R-API-NOT-FOUND"},
        {"PUT", "/v1/projects/Heads/textures/T/images/diffuse_std.jpg", false, "image/jpeg", "401",
         NULL},
        {"PUT", "/v1/projects/Heads/textures/T/images/diffuse_medium.jpg", true, "image/jpeg",
         "422", "R-TEX-5"},
        {"PUT", "/v1/projects/Heads/materials/Eiche.Natur", true, "application/json", "422",
         "R-NAME-1"},
        {"PUT", "/v1/projects/Heads/materials/Oak", true, "text/plain", "415", "R-API-MEDIA-TYPE"},
        {"PUT", "/v1/projects/Heads/index", true, "application/x-www-form-urlencoded", "415",
         "R-API-MEDIA-TYPE"},
        {"PUT", "/v1/projects/Heads/nothing/here", true, "application/json", "404", "R-API-ROUTE"},
        {"PATCH", "/v1/projects/Heads", true, "application/json", "413", "R-API-BODY-SIZE"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char head[1024];
        int n = snprintf(
            head, sizeof head,
            "%s %s HTTP/1.1\r\nHost: x\r\n%sContent-Type: %s\r\n"
            "Content-Length: %s\r\n\r\n",
            cases[i].method, cases[i].target, cases[i].token ? auth : "", cases[i].type,
            /* within the route's limit, except where 413 is the answer */
            strstr(cases[i].type, "image") || strcmp(cases[i].status, "413") == 0 ? "400000000"
                                                                                  : "1000000");
        bool closed;
        char *answer = th_raw_exchange(&server, head, (size_t)n, 10000, &closed);
        char status[16], rule[64];
        snprintf(status, sizeof status, "HTTP/1.1 %s", cases[i].status);
        snprintf(rule, sizeof rule, "\"rule\":\"%s\"", cases[i].rule ? cases[i].rule : "");
        if (strncmp(answer, status, strlen(status)) != 0 ||
            (cases[i].rule != NULL && strstr(answer, rule) == NULL) || !closed)
            fail_msg("case %zu (%s): want %s %s from the headers alone and the connection "
                     "closed (closed: %d); got: %.300s",
                     i, cases[i].target, cases[i].status, cases[i].rule ? cases[i].rule : "",
                     closed, answer);
        free(answer);
    }
    assert_serving();
}

/* Deliver 2: a chunked body is refused the moment it passes its limit, not after its last
 * chunk: the client cannot even send the rest. */
static void
test_chunked_cut_at_the_limit(void **state)
{
    struct th_server small;
    const char *extra[] = {"--max-json-bytes", "65536", NULL};
    th_server_start(&small, NULL, extra);
    tf_project(&small, "Chunks");
    int fd = th_connect(&small);
    assert_true(fd >= 0);
    char head[512];
    int n = snprintf(head, sizeof head,
                     "PUT /v1/projects/Chunks/materials/M HTTP/1.1\r\nHost: x\r\n"
                     "Authorization: Bearer %s\r\nContent-Type: application/json\r\n"
                     "Transfer-Encoding: chunked\r\n\r\n",
                     small.token);
    assert_int_equal(send(fd, head, (size_t)n, MSG_NOSIGNAL), n);
    static char chunk[16384 + 16];
    int clen = sprintf(chunk, "4000\r\n");
    memset(chunk + clen, ' ', 16384);
    memcpy(chunk + clen + 16384, "\r\n", 2);
    clen += 16384 + 2;
    /* 48 MB offered; the server must stop taking them just past 64 KiB */
    size_t sent = 0;
    for (int i = 0; i < 3000; i++) {
        ssize_t w = send(fd, chunk, (size_t)clen, MSG_NOSIGNAL);
        if (w <= 0)
            break;
        sent += (size_t)w;
    }
    char answer[4096] = "";
    ssize_t got = recv(fd, answer, sizeof answer - 1, 0);
    close(fd);
    if (sent >= (size_t)3000 * (size_t)clen)
        fail_msg("the server took all %zu bytes of a body over its 64 KiB limit", sent);
    if (got > 0 && strncmp(answer, "HTTP/1.1 413", 12) != 0)
        fail_msg("want 413, got: %.300s", answer);
    assert_true(th_log_wait(&small, "\"path\":\"/v1/projects/Chunks/materials/M\",\"status\":413",
                            "\"method\":\"PUT\"", 5000));
    struct th_response r;
    assert_int_equal(th_request(&small, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&small), 0);
    th_server_cleanup(&small);
}

/* Deliver 3: slow clients from several addresses fill every slot, trickling their heads a
 * byte at a time (so an idle timeout never fires): a fresh client is still served, the slow
 * ones are closed by --header-timeout, and a body below --min-body-rate is cut. */
static void
test_slowloris(void **state)
{
    struct th_server s;
    const char *extra[] = {"--max-connections",
                           "32",
                           "--max-connections-per-ip",
                           "8",
                           "--header-timeout",
                           "2",
                           "--min-body-rate",
                           "4096",
                           "--connection-timeout",
                           "60",
                           NULL};
    th_server_start(&s, NULL, extra);
    tf_project(&s, "Slow");
    enum { ADDRS = 4, PER = 8 };
    int fds[ADDRS * PER];
    static const char head[] = "GET /v1 HTTP/1.1\r\nHost: x\r\nX-Slow: ";
    for (int a = 0; a < ADDRS; a++) {
        char src[32];
        snprintf(src, sizeof src, "127.0.0.%d", a + 2);
        for (int i = 0; i < PER; i++) {
            /* a slot may still be held for a moment by the set-up's own connection, which
             * the server has not seen closed yet: then this one is refused; try again */
            int fd = -1;
            for (int tries = 0; fd < 0 && tries < 50; tries++) {
                fd = th_connect_from(&s, src);
                if (fd >= 0 && send(fd, head, 1, MSG_NOSIGNAL) == 1) {
                    usleep(20 * 1000);
                    if (!th_closed_by_server(fd))
                        break;
                }
                if (fd >= 0)
                    close(fd);
                fd = -1;
            }
            assert_true(fd >= 0);
            fds[a * PER + i] = fd;
        }
    }
    /* every slot is taken by a slow head that has been at it a while (the guard does not
     * close a head younger than 100 ms for a newcomer): a fresh client gets in all the same */
    usleep(300 * 1000);
    for (int i = 0; i < ADDRS * PER; i++)
        if (send(fds[i], head + 1, 1, MSG_NOSIGNAL) != 1) {
            th_dump_log(&s);
            fail_msg("slow connection %d was closed early", i);
        }
    struct th_response r;
    assert_int_equal(th_request_as(&s, NULL, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);

    /* a slow body on a connection of its own */
    int body_fd = th_connect_from(&s, "127.0.0.9");
    assert_true(body_fd >= 0);
    char put[512];
    int n = snprintf(put, sizeof put,
                     "PUT /v1/projects/Slow/textures/T/images/diffuse_std.png HTTP/1.1\r\n"
                     "Host: x\r\nAuthorization: Bearer %s\r\nContent-Length: 1000000\r\n\r\n",
                     s.token);
    tf_call(&s, "PUT", "/v1/projects/Slow/textures/T", "{}", NULL, 201, NULL);
    assert_int_equal(send(body_fd, put, (size_t)n, MSG_NOSIGNAL), n);

    /* trickle: a byte a head and 100 bytes of body every 200 ms, until the server has closed
     * all of them (bounded: 150 rounds) */
    int open_heads = ADDRS * PER;
    bool body_open = true;
    static const char filler[100] = {0};
    for (int round = 0; round < 150 && (open_heads > 0 || body_open); round++) {
        usleep(200 * 1000);
        open_heads = 0;
        for (int i = 0; i < ADDRS * PER; i++) {
            if (fds[i] < 0)
                continue;
            if (th_closed_by_server(fds[i]) || send(fds[i], "a", 1, MSG_NOSIGNAL) != 1) {
                close(fds[i]);
                fds[i] = -1;
            } else {
                open_heads++;
            }
        }
        if (body_open && (th_closed_by_server(body_fd) ||
                          send(body_fd, filler, sizeof filler, MSG_NOSIGNAL) != sizeof filler))
            body_open = false;
    }
    for (int i = 0; i < ADDRS * PER; i++)
        if (fds[i] >= 0)
            close(fds[i]);
    close(body_fd);
    if (open_heads > 0 || body_open)
        fail_msg("%d slow heads and %s slow body still open", open_heads, body_open ? "the" : "no");
    assert_true(th_log_wait(&s, "closed slow connections", "head past --header-timeout", 5000));
    assert_true(th_log_wait(&s, "body below --min-body-rate", NULL, 0));
    /* and the server goes on serving */
    assert_int_equal(th_request_as(&s, NULL, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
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

    assert_true(
        th_log_wait(&server, "\"request_id\":\"redact-query\"", "token=idmat_REDACTED&x=1", 5000));
    assert_true(th_log_wait(&server, "\"request_id\":\"redact-path\"",
                            "/v1/projects/idmat_REDACTED", 5000));
    assert_true(th_log_wait(&server, "\"request_id\":\"redact-ua\"", "idmat_REDACTED)", 5000));
    assert_false(th_log_wait(&server, secret + 6, NULL, 0));
}

/* Deliver 7: a full disk answers JSON writes 507 (not 500), reads go on, and writes succeed
 * again once space is freed, without a restart. The data directory is a small tmpfs; the
 * test is skipped where mounting one is not permitted. */
static void
test_disk_full_is_507(void **state)
{
    th_require_local_store("fills the disk of the SQLite database; PostgreSQL's is elsewhere");
    char dir[64];
    tf_tmpfs_mount("6m", dir, sizeof dir);
    struct th_server full;
    th_server_start(&full, dir, NULL);
    tf_project(&full, "Full");
    struct th_response r;
    tf_call(&full, "PUT", "/v1/projects/Full/materials/Kept", "{\"Shininess\":2}", NULL, 201, &r);
    th_response_free(&r);

    char ballast[300];
    tf_fill_disk(dir, 0, ballast, sizeof ballast);

    /* a write big enough to need new pages: refused with 507, never 500 */
    char *doc = tf_padded("{\"Shininess\":2,\"Extensions\":{\"pad\":\"", 200000, "\"}}");
    tf_put_until_full(&full, "Full", doc);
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
    tf_tmpfs_unmount(dir);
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
        cmocka_unit_test(test_query_flood),
        cmocka_unit_test(test_strict_framing),
        cmocka_unit_test(test_opaque_etags),
        cmocka_unit_test(test_tokens_never_logged),
        cmocka_unit_test(test_disk_full_is_507),
        cmocka_unit_test(test_refused_from_headers),
        cmocka_unit_test(test_chunked_cut_at_the_limit),
        cmocka_unit_test(test_slowloris),
    };
    return th_run_group_tests(tests, start, stop);
}
