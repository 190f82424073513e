/* The daemon's life: start-up errors, restarts on the same data, refusal of a newer database,
 * and a graceful shutdown that lets a request in flight finish. */
#define _GNU_SOURCE
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cmocka.h>

#include "harness.h"

/* PRAGMA user_version lives at byte 60 of an SQLite file, big-endian. */
static unsigned
file_user_version(const char *data_dir)
{
    char path[512];
    snprintf(path, sizeof path, "%s/idmat.db", data_dir);
    int fd = open(path, O_RDONLY);
    assert_true(fd >= 0);
    unsigned char b[4];
    assert_int_equal(pread(fd, b, 4, 60), 4);
    close(fd);
    return (unsigned)b[0] << 24 | (unsigned)b[1] << 16 | (unsigned)b[2] << 8 | b[3];
}

static void
set_file_user_version(const char *data_dir, unsigned v)
{
    char path[512];
    snprintf(path, sizeof path, "%s/idmat.db", data_dir);
    int fd = open(path, O_WRONLY);
    assert_true(fd >= 0);
    unsigned char b[4] = {(unsigned char)(v >> 24), (unsigned char)(v >> 16),
                          (unsigned char)(v >> 8), (unsigned char)v};
    assert_int_equal(pwrite(fd, b, 4, 60), 4);
    close(fd);
}

static void
test_bad_flags_exit_2(void **state)
{
    const char *cases[][4] = {
        {"serve", "--port", "70000", NULL},
        {"serve", "--no-such-flag", NULL},
        {"serve", "--threads", "many", NULL},
        {"serve", "--connection-timeout", "0", NULL},
        {"serve", "--log-format", "xml", NULL},
        {"serve", "--port", NULL},
        {"frobnicate", NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char *out = NULL;
        int rc = th_run(cases[i], &out);
        if (rc != 2 || strstr(out, "idmatd") == NULL)
            fail_msg("idmatd %s %s: exit %d, output: %s", cases[i][0],
                     cases[i][1] ? cases[i][1] : "", rc, out);
        free(out);
    }
}

static void
test_help_documents_every_flag(void **state)
{
    const char *args[] = {"serve", "--help", NULL};
    char *out = NULL;
    assert_int_equal(th_run(args, &out), 0);
    const char *flags[] = {"--listen",
                           "--port",
                           "--port-file",
                           "--data-dir",
                           "--threads",
                           "--log-format",
                           "--max-connections",
                           "--max-connections-per-ip",
                           "--connection-timeout",
                           "--connection-memory",
                           "--max-json-bytes",
                           "IDMATD_PORT",
                           "IDMATD_DATA_DIR"};
    for (size_t i = 0; i < sizeof flags / sizeof flags[0]; i++)
        if (strstr(out, flags[i]) == NULL)
            fail_msg("serve --help does not mention %s", flags[i]);
    free(out);
    const char *top[] = {"--help", NULL};
    assert_int_equal(th_run(top, &out), 0);
    assert_non_null(strstr(out, "serve"));
    free(out);
}

static void
test_unusable_data_dir_exit_2(void **state)
{
    char file[] = "/tmp/idmatd-notadir-XXXXXX";
    int fd = mkstemp(file);
    assert_true(fd >= 0);
    close(fd);
    const char *args[] = {"serve", "--port", "0", "--data-dir", file, NULL};
    char *out = NULL;
    assert_int_equal(th_run(args, &out), 2);
    assert_non_null(strstr(out, "data directory"));
    free(out);
    unlink(file);
}

static void
test_environment_sets_flags(void **state)
{
    setenv("IDMATD_PORT", "notanumber", 1);
    const char *args[] = {"serve", "--data-dir", "/tmp", NULL};
    char *out = NULL;
    assert_int_equal(th_run(args, &out), 2);
    assert_non_null(strstr(out, "IDMATD_PORT"));
    free(out);
    unsetenv("IDMATD_PORT");
}

static void
test_restart_keeps_schema_and_refuses_newer(void **state)
{
    th_require_local_store("reads and writes the schema version in the SQLite file's header");
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    assert_int_equal(th_server_stop(&s), 0);
    unsigned v = file_user_version(s.data_dir);
    assert_true(v >= 1);
    assert_true(th_log_wait(&s, "schema version", NULL, 0));

    /* A second start on the same data applies nothing and serves. */
    struct th_server again;
    th_server_start(&again, s.data_dir, NULL);
    struct th_response r;
    assert_int_equal(th_request(&again, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    char port[16];
    snprintf(port, sizeof port, "%d", again.port);
    const char *hc[] = {"healthcheck", "--port", port, NULL};
    assert_int_equal(th_run(hc, NULL), 0);
    assert_int_equal(th_server_stop(&again), 0);
    assert_int_equal(th_run(hc, NULL), 1); /* nobody answers any more */
    assert_int_equal(file_user_version(s.data_dir), v);

    /* A database from a newer idmatd is refused, and left as it was. */
    set_file_user_version(s.data_dir, v + 1);
    const char *args[] = {"serve", "--port", "0", "--data-dir", s.data_dir, NULL};
    char *out = NULL;
    assert_int_equal(th_run(args, &out), 2);
    if (strstr(out, "newer") == NULL)
        fail_msg("no clear message for a newer database: %s", out);
    free(out);
    assert_int_equal(file_user_version(s.data_dir), v + 1);
    th_server_cleanup(&s);
}

static void
test_graceful_shutdown_finishes_request_in_flight(void **state)
{
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    int fd = th_connect(&s);
    assert_true(fd >= 0);
    /* The request line and part of the headers: the request is in flight. */
    static const char part1[] = "GET /healthz HTTP/1.1\r\nHost: test\r\n";
    assert_int_equal(write(fd, part1, sizeof part1 - 1), (ssize_t)(sizeof part1 - 1));
    /* wait until the server has it (the gauge counts the GET /metrics too): bounded */
    bool begun = false;
    for (int i = 0; i < 500 && !(begun = th_metric(&s, "idmatd_http_requests_in_flight") >= 2); i++)
        usleep(10 * 1000);
    assert_true(begun);
    kill(s.pid, SIGTERM);
    /* (the GET /metrics above may still count, its completion a moment after its answer) */
    assert_true(th_log_wait(&s, "request(s) in flight", NULL, 10000));

    /* Still running, waiting for the request; but no longer accepting. */
    assert_int_equal(th_server_wait(&s, 0), -1);
    int fd2 = th_connect(&s);
    if (fd2 >= 0)
        close(fd2);
    assert_true(fd2 < 0);

    static const char part2[] = "User-Agent: slow\r\n\r\n";
    assert_int_equal(write(fd, part2, sizeof part2 - 1), (ssize_t)(sizeof part2 - 1));
    char buf[2048] = {0};
    size_t got = 0;
    ssize_t n;
    while (got < sizeof buf - 1 && (n = read(fd, buf + got, sizeof buf - 1 - got)) > 0)
        got += (size_t)n;
    close(fd);
    if (strncmp(buf, "HTTP/1.1 200", 12) != 0)
        fail_msg("the request in flight got: %s", buf);
    assert_non_null(strstr(buf, "{\"status\":\"ok\"}"));
    assert_non_null(strcasestr(buf, "Connection: close"));

    assert_int_equal(th_server_wait(&s, 30000), 0);
    assert_true(th_log_wait(&s, "stopped cleanly", NULL, 0));
    /* A clean close checkpoints the WAL: nothing is left for recovery. */
    char wal[512];
    snprintf(wal, sizeof wal, "%s/idmat.db-wal", s.data_dir);
    assert_int_not_equal(access(wal, F_OK), 0);
    th_server_cleanup(&s);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_flags_exit_2),
        cmocka_unit_test(test_help_documents_every_flag),
        cmocka_unit_test(test_unusable_data_dir_exit_2),
        cmocka_unit_test(test_environment_sets_flags),
        cmocka_unit_test(test_restart_keeps_schema_and_refuses_newer),
        cmocka_unit_test(test_graceful_shutdown_finishes_request_in_flight),
    };
    return th_run_group_tests(tests, NULL, NULL);
}
