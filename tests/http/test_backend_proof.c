/*
 * The proof of the harness's backend mode (harness.h, "Backend mode"; label harness), run
 * against fake_idmatd.sh, which only logs how it was run ($IDMAT_FAKE_LOG), twice: without
 * IDMAT_TEST_BACKEND (harness_backend_local: no store flags ever, nothing skipped) and with
 * IDMAT_TEST_BACKEND=pgs3 on the real engines' fixtures (harness_backend_pgs3): every data
 * directory a daemon starts on gets a database of its own that exists on the test cluster and a
 * key prefix of its own; a restart and the commands on that directory get the same ones; a
 * command naming its own store, or a directory no daemon ran on, gets none; the S3 keys reach
 * the daemons but IDMATD_DATABASE is not left in the tests' environment; the databases are
 * dropped when the harness removes their directory and at exit; a second node of a store
 * (th_server_start_peer) shares it from a directory of its own; th_require_local_store()
 * skips a test, or the whole program with exit status 77.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmocka.h>
#ifdef IDMAT_TEST_HAVE_PQ
#include <libpq-fe.h>
#endif

#include "harness.h"

static char fake_log[300];

/* The lines the fake logged since the last call (malloc'd; the caller frees); empties it. */
static char *
take_log(void)
{
    FILE *f = fopen(fake_log, "r");
    char *text = calloc(1, 65536);
    assert_non_null(text);
    if (f != NULL) {
        size_t got = fread(text, 1, 65535, f);
        text[got] = '\0';
        fclose(f);
    }
    unlink(fake_log);
    return text;
}

/* Forgets what the fake logged so far. */
static void
clear_log(void)
{
    unlink(fake_log);
}

/* The value of "key=" in the line of log that starts with command and names data-dir dir
 * (the last such line), copied into buf; fails the test when there is none. */
static const char *
logged(const char *log, const char *command, const char *dir, const char *key, char *buf, size_t n)
{
    char head[400];
    snprintf(head, sizeof head, "%s data-dir=%s ", command, dir);
    const char *line = NULL;
    for (const char *p = log; (p = strstr(p, head)) != NULL; p++)
        if (p == log || p[-1] == '\n')
            line = p;
    if (line == NULL)
        fail_msg("no \"%s\" line in:\n%s", head, log);
    char pat[40];
    snprintf(pat, sizeof pat, " %s=", key);
    const char *v = strstr(line, pat);
    const char *eol = line + strcspn(line, "\n");
    if (v == NULL || v > eol)
        fail_msg("no %s in: %.*s", key, (int)(eol - line), line);
    v += strlen(pat);
    size_t len = strcspn(v, " \n");
    snprintf(buf, n, "%.*s", (int)len, v);
    return buf;
}

/* Whether the database of URL exists on the cluster (a connection to it succeeds). */
static bool
database_exists(const char *url)
{
#ifdef IDMAT_TEST_HAVE_PQ
    PGconn *c = PQconnectdb(url);
    bool ok = PQstatus(c) == CONNECTION_OK;
    if (!ok && strstr(PQerrorMessage(c), "does not exist") == NULL)
        fail_msg("the test cluster did not answer: %s", PQerrorMessage(c));
    PQfinish(c);
    return ok;
#else
    fail_msg("built without libpq: cannot look at %s", url);
    return false;
#endif
}

static void
test_daemons_and_commands_share_a_store(void **state)
{
    (void)state;
    clear_log();
    struct th_server a, b;
    th_server_start(&a, NULL, NULL);
    th_server_start(&b, NULL, NULL);
    const char *check[] = {"check", "--data-dir", a.data_dir, NULL};
    assert_int_equal(th_run(check, NULL), 0);
    assert_int_equal(th_server_stop(&a), 0);
    struct th_server again; /* a restart on the same data directory */
    th_server_start(&again, a.data_dir, NULL);
    const char *own[] = {"gc", "--data-dir", a.data_dir, "--database", "postgres://mine/x", NULL};
    assert_int_equal(th_run(own, NULL), 0);
    char elsewhere[] = "/tmp/idmatd-nodaemon-XXXXXX";
    assert_non_null(mkdtemp(elsewhere));
    const char *stranger[] = {"check", "--data-dir", elsewhere, NULL};
    assert_int_equal(th_run(stranger, NULL), 0);
    rmdir(elsewhere);

    char *log = take_log();
    char db_a[1024], db_a2[1024], db_check[1024], db_b[1024], bl_a[1024], bl_a2[1024],
        bl_check[1024], bl_b[1024], v[1024];
    logged(log, "serve", b.data_dir, "database", db_b, sizeof db_b);
    logged(log, "serve", b.data_dir, "blobs", bl_b, sizeof bl_b);
    logged(log, "serve", a.data_dir, "database", db_a2, sizeof db_a2); /* the restart's */
    logged(log, "serve", a.data_dir, "blobs", bl_a2, sizeof bl_a2);
    logged(log, "check", a.data_dir, "database", db_check, sizeof db_check);
    logged(log, "check", a.data_dir, "blobs", bl_check, sizeof bl_check);
    snprintf(db_a, sizeof db_a, "%s", db_check);
    snprintf(bl_a, sizeof bl_a, "%s", bl_check);
    assert_string_equal(logged(log, "gc", a.data_dir, "database", v, sizeof v),
                        "postgres://mine/x");
    assert_string_equal(logged(log, "gc", a.data_dir, "blobs", v, sizeof v), "-");
    assert_string_equal(logged(log, "check", elsewhere, "database", v, sizeof v), "-");
    assert_string_equal(logged(log, "check", elsewhere, "blobs", v, sizeof v), "-");

    if (!th_backend_pgs3()) {
        const char *all[] = {db_a, db_a2, db_b, bl_a, bl_a2, bl_b};
        for (size_t i = 0; i < sizeof all / sizeof all[0]; i++)
            assert_string_equal(all[i], "-");
        assert_null(th_store_database(a.data_dir));
    } else {
        /* the same store for the restart and the command, another for b */
        assert_string_equal(db_a, db_a2);
        assert_string_equal(bl_a, bl_a2);
        assert_string_not_equal(db_a, db_b);
        assert_string_not_equal(bl_a, bl_b);
        assert_true(strncmp(db_a, "postgresql://", 13) == 0 ||
                    strncmp(db_a, "postgres://", 11) == 0);
        assert_true(strncmp(bl_a, "s3://", 5) == 0 && strstr(bl_a, "prefix=") != NULL);
        assert_string_equal(th_store_database(a.data_dir), db_a);
        assert_true(database_exists(db_a));
        assert_true(database_exists(db_b));
        assert_string_equal(logged(log, "serve", a.data_dir, "s3-key", v, sizeof v), "yes");
        assert_null(getenv("IDMATD_DATABASE"));
        assert_null(getenv("IDMATD_BLOBS"));
    }
    free(log);
    /* removing a data directory a daemon still runs on keeps its database (until the exit) */
    th_server_cleanup(&a);
    if (th_backend_pgs3())
        assert_true(database_exists(db_a));
    assert_int_equal(th_server_stop(&again), 0);
    /* the harness made b's: removing it drops its database */
    th_server_cleanup(&b);
    if (th_backend_pgs3())
        assert_false(database_exists(db_b));
    assert_null(th_store_database(b.data_dir));
}

/* th_store_copy(): the copy has the files and, in backend mode, a database of its own with the
 * original's rows, on the same key prefix; th_store_dump() writes that database as SQL. */
static void
test_store_copy(void **state)
{
    (void)state;
    clear_log();
    struct th_server a, b;
    th_server_start(&a, NULL, NULL);
    char file[400];
    snprintf(file, sizeof file, "%s/kept", a.data_dir);
    FILE *f = fopen(file, "w");
    assert_non_null(f);
    fclose(f);
    if (th_backend_pgs3())
        th_store_exec(a.data_dir, "", "CREATE TABLE kept (n int); INSERT INTO kept VALUES (7)");
    assert_int_equal(th_server_stop(&a), 0);
    char to[] = "/tmp/idmatd-copy-XXXXXX";
    assert_non_null(mkdtemp(to));
    th_store_copy(a.data_dir, to);
    snprintf(file, sizeof file, "%s/kept", to);
    assert_int_equal(access(file, F_OK), 0);
    th_server_start(&b, to, NULL);
    char *log = take_log();
    char db_a[1024], db_b[1024], bl_a[1024], bl_b[1024];
    logged(log, "serve", a.data_dir, "database", db_a, sizeof db_a);
    logged(log, "serve", to, "database", db_b, sizeof db_b);
    logged(log, "serve", a.data_dir, "blobs", bl_a, sizeof bl_a);
    logged(log, "serve", to, "blobs", bl_b, sizeof bl_b);
    free(log);
    char dump[400];
    snprintf(dump, sizeof dump, "%s/dump.sql", to);
    assert_int_equal(th_store_dump(to, dump), th_backend_pgs3());
    if (th_backend_pgs3()) {
        /* the dump is the database's SQL: the table and its row are in it */
        f = fopen(dump, "r");
        assert_non_null(f);
        char text[8192];
        size_t got = fread(text, 1, sizeof text - 1, f);
        text[got] = '\0';
        fclose(f);
        unlink(dump);
        assert_non_null(strstr(text, "CREATE TABLE public.kept"));
        assert_non_null(strstr(text, "\n7\n"));
        assert_string_not_equal(db_a, db_b);
        assert_string_equal(bl_a, bl_b);
        assert_int_equal(th_store_exec(to, "", "SELECT n FROM kept WHERE n = 7"), 1);
        /* the copy is apart: a change to it is not the original's */
        th_store_exec(to, "", "DELETE FROM kept");
        assert_int_equal(th_store_exec(a.data_dir, "", "SELECT n FROM kept"), 1);
    } else {
        assert_string_equal(db_b, "-");
    }
    assert_int_equal(th_server_stop(&b), 0);
    b.own_dir = true; /* removed, its database dropped */
    th_server_cleanup(&b);
    th_server_cleanup(&a);
}

/* th_server_start_peer(): a second node of a's store. In backend mode it has a data directory
 * of its own and a's database and prefix, and its removal leaves them to a; else it runs on a's
 * data directory. */
static void
test_peer(void **state)
{
    (void)state;
    clear_log();
    struct th_server a, b;
    th_server_start(&a, NULL, NULL);
    th_server_start_peer(&b, &a, 1, NULL);
    char *log = take_log();
    char db_a[1024], db_b[1024], bl_a[1024], bl_b[1024];
    logged(log, "serve", a.data_dir, "database", db_a, sizeof db_a);
    logged(log, "serve", a.data_dir, "blobs", bl_a, sizeof bl_a);
    logged(log, "serve", b.data_dir, "database", db_b, sizeof db_b);
    logged(log, "serve", b.data_dir, "blobs", bl_b, sizeof bl_b);
    free(log);
    assert_string_equal(db_a, db_b);
    assert_string_equal(bl_a, bl_b);
    if (th_backend_pgs3()) {
        assert_string_not_equal(a.data_dir, b.data_dir);
        /* a removed while b runs: the store stays for b */
        th_server_cleanup(&a);
        assert_true(database_exists(db_b));
        th_server_cleanup(&b);
        assert_int_not_equal(access(b.data_dir, F_OK), 0);
    } else {
        assert_string_equal(a.data_dir, b.data_dir);
        assert_string_equal(db_a, "-");
        th_server_cleanup(&b);
        assert_int_equal(access(a.data_dir, F_OK), 0); /* a's, not b's to remove */
        th_server_cleanup(&a);
    }
}

/* Runs this program again as `ARGS...` (a program of its own, with its own exit), its stdout
 * and stderr into out; returns its exit status, -1 when it did not exit. */
static int
run_self(const char *const *args, char *out, size_t n)
{
    char path[] = "/tmp/idmatd-self-XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        dup2(fd, STDOUT_FILENO);
        dup2(fd, STDERR_FILENO);
        const char *argv[8] = {"/proc/self/exe"};
        for (size_t i = 0; args[i] != NULL && i < 6; i++)
            argv[i + 1] = args[i];
        execv(argv[0], (char *const *)argv);
        _exit(127);
    }
    int status = 0;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    ssize_t got = pread(fd, out, n - 1, 0);
    out[got > 0 ? got : 0] = '\0';
    close(fd);
    unlink(path);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/* `test_backend_proof leave DIR`: a program that leaves its server and its store to the exit,
 * which stops the one, then drops the other. Prints the store's database ("-": none). */
static int
leave_store(const char *dir)
{
    struct th_server s;
    th_server_start(&s, dir, NULL); /* not the harness's directory: kept until the exit */
    const char *db = th_store_database(dir);
    printf("%s", db != NULL ? db : "-");
    fflush(stdout);
    return 0;
}

static void
test_exit_drops_the_databases(void **state)
{
    (void)state;
    char dir[] = "/tmp/idmatd-leftover-XXXXXX";
    assert_non_null(mkdtemp(dir));
    char db[1024];
    const char *args[] = {"leave", dir, NULL};
    assert_int_equal(run_self(args, db, sizeof db), 0);
    if (th_backend_pgs3()) {
        assert_true(strncmp(db, "postgres", 8) == 0);
        assert_false(database_exists(db));
    } else {
        assert_string_equal(db, "-");
    }
    char path[400];
    snprintf(path, sizeof path, "%s.log", dir);
    unlink(path);
    rmdir(dir);
    clear_log();
}

static bool reached_after_skip;

static void
test_skipped_on_pgs3(void **state)
{
    (void)state;
    th_require_local_store("the proof of the skip path");
    reached_after_skip = true;
}

/* th_require_local_store() outside a test (`test_backend_proof skip`): the program ends with
 * 77 and says why. */
static void
test_program_skip(void **state)
{
    (void)state;
    char text[1024];
    const char *args[] = {"skip", NULL};
    int status = run_self(args, text, sizeof text);
    if (th_backend_pgs3()) {
        assert_int_equal(status, 77);
        assert_non_null(strstr(text, "skipped on PostgreSQL + S3"));
        assert_non_null(strstr(text, "the proof of the program's skip"));
    } else {
        assert_int_equal(status, 0);
        assert_string_equal(text, "");
    }
}

int
main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "leave") == 0)
        return leave_store(argv[2]);
    if (argc == 2 && strcmp(argv[1], "skip") == 0) {
        th_require_local_store("the proof of the program's skip");
        return 0;
    }
    const char *tmp = getenv("TMPDIR");
    snprintf(fake_log, sizeof fake_log, "%s/idmatd-fake-%ld.log", tmp ? tmp : "/tmp",
             (long)getpid());
    setenv("IDMAT_FAKE_LOG", fake_log, 1);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_daemons_and_commands_share_a_store),
        cmocka_unit_test(test_store_copy),
        cmocka_unit_test(test_peer),
        cmocka_unit_test(test_exit_drops_the_databases),
        cmocka_unit_test(test_skipped_on_pgs3),
        cmocka_unit_test(test_program_skip),
    };
    int failed = th_run_group_tests(tests, NULL, NULL);
    /* skipped in backend mode, run otherwise */
    if (reached_after_skip == th_backend_pgs3()) {
        fprintf(stderr, "th_require_local_store() %s\n",
                reached_after_skip ? "did not skip the test" : "skipped outside backend mode");
        failed++;
    }
    unlink(fake_log);
    return failed;
}
