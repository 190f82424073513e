/* `idmatd check` and `idmatd gc` as an operator runs them, on a data directory made by a real
 * server, and the server's periodic gc: exit codes, what they print, what they remove. The
 * damage is done directly (files, and SQL on the stopped server's database). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <fcntl.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "harness.h"

/* SHA-256 of "abc" (FIPS 180-2, appendix B.1). */
#define ABC_SHA256 "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
#define ORPHAN_OLD "00aa000000000000000000000000000000000000000000000000000000000001"
#define ORPHAN_NEW "00aa000000000000000000000000000000000000000000000000000000000002"
#define DAY 86400

static struct th_server server;

/* Every test gets a data directory that a server created and left. */
static int
setup(void **state)
{
    th_server_start(&server, NULL, NULL);
    return th_server_stop(&server) == 0 ? 0 : -1;
}

static int
teardown(void **state)
{
    th_server_cleanup(&server);
    return 0;
}

static void path_in(char *buf, size_t len, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static void
path_in(char *buf, size_t len, const char *fmt, ...)
{
    int n = snprintf(buf, len, "%s/", server.data_dir);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf + n, len - (size_t)n, fmt, ap);
    va_end(ap);
}

static void
write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "wb");
    if (f == NULL)
        fail_msg("cannot write %s", path);
    fputs(text, f);
    fclose(f);
}

/* Writes text to path and sets its modification time to age seconds ago. */
static void
write_aged(const char *path, const char *text, int age)
{
    write_file(path, text);
    struct timespec t[2] = {{.tv_sec = time(NULL) - age}, {.tv_sec = time(NULL) - age}};
    assert_int_equal(utimensat(AT_FDCWD, path, t, 0), 0);
}

/* A blob file at its place (the directories made as needed), aged age seconds. */
static void
plant_blob(const char *hex, const char *text, int age, char *path, size_t len)
{
    path_in(path, len, "blobs/%.2s", hex);
    mkdir(path, 0750);
    path_in(path, len, "blobs/%.2s/%.2s", hex, hex + 2);
    mkdir(path, 0750);
    path_in(path, len, "blobs/%.2s/%.2s/%s", hex, hex + 2, hex);
    write_aged(path, text, age);
}

static void
sql(const char *stmt)
{
    char path[512];
    path_in(path, sizeof path, "idmat.db");
    sqlite3 *db = NULL;
    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READWRITE, NULL), SQLITE_OK);
    char *msg = NULL;
    if (sqlite3_exec(db, stmt, NULL, NULL, &msg) != SQLITE_OK)
        fail_msg("%s: %s", stmt, msg);
    sqlite3_close(db);
}

static bool
exists(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0;
}

/* Runs idmatd with args and expects status and (when not NULL) a line containing says. */
static void
expect_run(const char *const *args, int status, const char *says)
{
    char *out = NULL;
    int rc = th_run(args, &out);
    if (rc != status || (says != NULL && strstr(out, says) == NULL))
        fail_msg("idmatd %s %s: exit %d (want %d), output:\n%s", args[0], args[1] ? args[1] : "",
                 rc, status, out);
    free(out);
}

static void
test_check_of_a_fresh_store_is_clean(void **state)
{
    const char *check[] = {"check", "--data-dir", server.data_dir, NULL};
    expect_run(check, 0, "0 faults");
    const char *gc[] = {"gc", "--data-dir", server.data_dir, NULL};
    expect_run(gc, 0, "removed 0 blob files");
}

/* The files the server makes at start-up are new files it made itself: a symlink planted at
 * the port file's or the admin token's path is replaced, its target left alone. */
static void
test_start_files_not_followed(void **state)
{
    char dir[] = "/tmp/idmatd-plant-XXXXXX", victim[] = "/tmp/idmatd-victim-XXXXXX";
    assert_non_null(mkdtemp(dir));
    int vfd = mkstemp(victim);
    assert_true(vfd >= 0);
    assert_int_equal(write(vfd, "precious\n", 9), 9);
    close(vfd);
    char token_path[300], port_path[300];
    snprintf(token_path, sizeof token_path, "%s/admin.token", dir);
    snprintf(port_path, sizeof port_path, "%s/port", dir);
    assert_int_equal(symlink(victim, token_path), 0);
    assert_int_equal(symlink(victim, port_path), 0);

    struct th_server s;
    const char *extra[] = {NULL};
    th_server_start(&s, dir, extra);
    char text[64] = {0};
    FILE *f = fopen(victim, "r");
    assert_non_null(f);
    assert_true(fread(text, 1, sizeof text - 1, f) == 9);
    fclose(f);
    assert_string_equal(text, "precious\n");
    struct stat sb;
    assert_int_equal(lstat(token_path, &sb), 0);
    assert_true(S_ISREG(sb.st_mode));
    assert_int_equal(sb.st_mode & 07777, 0600);
    assert_true(s.token[0] != '\0'); /* and it holds the token the harness uses */
    struct th_response r;
    assert_int_equal(th_request(&s, "GET", "/v1/tokens", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);

    /* the port file: a server of its own, since the harness names its port file itself */
    const char *serve[] = {"serve",   "--port",     "0", "--port-file",
                           port_path, "--data-dir", dir, NULL};
    pid_t pid = th_spawn(serve, NULL, -1, -1);
    bool regular = false;
    for (int i = 0; i < 1000 && !regular; i++) { /* until it has written the file (10 s) */
        regular = lstat(port_path, &sb) == 0 && S_ISREG(sb.st_mode);
        if (!regular)
            usleep(10000);
    }
    kill(pid, SIGTERM);
    int status = 0;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    assert_true(regular);
    assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    f = fopen(victim, "r");
    assert_non_null(f);
    memset(text, 0, sizeof text);
    assert_true(fread(text, 1, sizeof text - 1, f) == 9);
    fclose(f);
    assert_string_equal(text, "precious\n");
    unlink(token_path);
    unlink(port_path);
    char db[300];
    snprintf(db, sizeof db, "rm -rf '%s'", dir);
    assert_int_equal(system(db), 0);
    unlink(victim);
}

static void
test_bad_usage_exits_2(void **state)
{
    char empty[] = "/tmp/idmatd-empty-XXXXXX";
    assert_non_null(mkdtemp(empty));
    const char *const cases[][5] = {
        {"check", "--bogus", NULL},
        {"check", "--data-dir", NULL},
        {"check", "--data-dir", "/nonexistent/idmatd", NULL},
        {"check", "--data-dir", empty, NULL},
        {"gc", "--grace", "-1", NULL},
        /* below the server's floor: a running server may be about to commit a younger blob */
        {"gc", "--grace", "0", NULL},
        {"gc", "--grace", "59", NULL},
        {"gc", "--grace", "soon", NULL},
        {"gc", "--data-dir", empty, NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        expect_run(cases[i], 2, NULL);
    /* neither command makes a database where there was none */
    char db[64];
    snprintf(db, sizeof db, "%s/idmat.db", empty);
    assert_false(exists(db));
    rmdir(empty);
}

static void
test_check_reports_a_damaged_blob_and_exits_1(void **state)
{
    th_require_local_store("damages blob files on the data directory's disk");
    char path[512];
    plant_blob(ABC_SHA256, "abc", 0, path, sizeof path);
    sql("INSERT INTO blobs (sha256, bytes, created_at) VALUES ('" ABC_SHA256 "', 3, 0)");
    const char *check[] = {"check", "--data-dir", server.data_dir, NULL};
    expect_run(check, 0, "checked 1 blobs (3 bytes)");

    write_file(path, "abd");
    expect_run(check, 1, "fault: blob " ABC_SHA256 " is damaged");
    write_file(path, "ab");
    expect_run(check, 1, "is 2 bytes long, the database says 3");
    unlink(path);
    expect_run(check, 1, "fault: blob " ABC_SHA256 " is missing");
    expect_run(check, 1, "1 faults");
}

static void
test_check_of_a_damaged_database_exits_1(void **state)
{
    th_require_local_store("overwrites the SQLite file");
    char path[512];
    path_in(path, sizeof path, "idmat.db");
    write_file(path, "this is not an SQLite database, not even its header, and it is long enough");
    const char *check[] = {"check", "--data-dir", server.data_dir, NULL};
    expect_run(check, 1, NULL);
}

static void
test_gc_collects_old_garbage_only(void **state)
{
    th_require_local_store("plants aged blob files on the data directory's disk");
    char old_orphan[512], new_orphan[512], old_row[512], old_tmp[512], new_tmp[512];
    plant_blob(ORPHAN_OLD, "orphan", 2 * DAY, old_orphan, sizeof old_orphan);
    plant_blob(ORPHAN_NEW, "fresh", 0, new_orphan, sizeof new_orphan);
    plant_blob(ABC_SHA256, "abc", 2 * DAY, old_row, sizeof old_row);
    sql("INSERT INTO blobs (sha256, bytes, created_at) VALUES ('" ABC_SHA256
        "', 3, strftime('%s', 'now') - 172800)");
    path_in(old_tmp, sizeof old_tmp, "blobs/tmp/interrupted");
    path_in(new_tmp, sizeof new_tmp, "blobs/tmp/in-progress");
    write_aged(old_tmp, "half of an upl", 2 * DAY);
    write_file(new_tmp, "an upload");

    const char *check[] = {"check", "--data-dir", server.data_dir, NULL};
    expect_run(check, 0, "2 files without a row (11 bytes) and 2 temporary files");
    const char *gc[] = {"gc", "--data-dir", server.data_dir, "--grace", "3600", NULL};
    expect_run(gc, 0,
               "removed 2 blob files (9 bytes), 1 blob rows, 0 derivatives of replaced images and "
               "1 temporary files (14 bytes)");
    assert_false(exists(old_orphan));
    assert_false(exists(old_row));
    assert_false(exists(old_tmp));
    assert_true(exists(new_orphan));
    assert_true(exists(new_tmp));
    expect_run(check, 0, "0 faults");
}

/* The server collects by itself every --gc-interval, logs it, and stops at once on SIGTERM
 * whether a pass is due soon or in an hour. */
static void
test_server_collects_periodically_and_stops_promptly(void **state)
{
    char old_tmp[512];
    path_in(old_tmp, sizeof old_tmp, "blobs/tmp/interrupted");
    write_aged(old_tmp, "half of an upl", 2 * DAY);

    const char *const fast[] = {"--gc-interval", "1", "--gc-grace", "60", NULL};
    const char *const slow[] = {NULL}; /* the default: an hour */
    const char *const *extras[] = {fast, slow};
    for (int i = 0; i < 2; i++) {
        struct th_server s;
        th_server_start(&s, server.data_dir, extras[i]);
        if (i == 0 && !th_log_wait(&s, "gc: removed", "1 temporary files", 10000)) {
            th_dump_log(&s);
            fail_msg("no gc pass was logged");
        }
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        assert_int_equal(th_server_stop(&s), 0);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        assert_true(t1.tv_sec - t0.tv_sec < 5);
    }
    assert_false(exists(old_tmp));
}

int
main(void)
{
#define T(name) cmocka_unit_test_setup_teardown(name, setup, teardown)
    const struct CMUnitTest tests[] = {
        T(test_check_of_a_fresh_store_is_clean),
        T(test_bad_usage_exits_2),
        cmocka_unit_test(test_start_files_not_followed),
        T(test_check_reports_a_damaged_blob_and_exits_1),
        T(test_check_of_a_damaged_database_exits_1),
        T(test_gc_collects_old_garbage_only),
        T(test_server_collects_periodically_and_stops_promptly),
    };
#undef T
    return th_run_group_tests(tests, NULL, NULL);
}
