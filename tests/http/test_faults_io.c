/*
 * Injected I/O faults (label fault): idmatd_faults (idmatd with the test-only shim of
 * fault_inject.c) fails SQLite's writes, syncs and truncations, and the blob store's writes,
 * fsyncs and renames, with EIO, ENOSPC or short writes, on the command written to
 * $IDMAT_FAULT_FILE. Every write met by a fault answers a problem, 507 for no space and 503
 * with Retry-After for another failure, never 500 and never a crash; reads go on meanwhile;
 * nothing of the failed write is visible (the project reads as before); once the fault is
 * gone the same write succeeds on the same server, and `idmatd check` finds the store sound.
 * A fault at the WAL's sync is a failure inside COMMIT: the writer connection must come back
 * from it (rolled back) for the next write to succeed. An asynchronous import so met ends
 * failed with the problem in its record.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "dataset_util.h"
#include "fixtures.h"
#include "kill_writes.h"

static struct th_server server;
static char fault_file[64];

/* Puts command in force: written beside and renamed over, so the shim reads it whole. */
static void
arm(const char *command)
{
    char tmp[80];
    snprintf(tmp, sizeof tmp, "%s.new", fault_file);
    FILE *f = fopen(tmp, "w");
    assert_non_null(f);
    fprintf(f, "%s\n", command);
    assert_int_equal(fclose(f), 0);
    assert_int_equal(rename(tmp, fault_file), 0);
}

static void
disarm(void)
{
    unlink(fault_file);
}

/* r is the problem of an I/O fault: want (507 or 503), with Retry-After. */
static void
assert_fault(const struct th_response *r, long want, const char *what, const char *command)
{
    if (r->status != want)
        fail_msg("%s under '%s': %ld, want %ld: %.300s", what, command, r->status, want, r->body);
    th_assert_problem(r, want, NULL, NULL, NULL);
    char ra[32];
    if (th_header(r, "Retry-After", ra, sizeof ra) == NULL)
        fail_msg("%s under '%s': %ld without Retry-After", what, command, r->status);
}

/* A distinct small JPEG for round i. */
static void
jpeg(struct gen_buf *out, unsigned i)
{
    du_jpeg(out, 256 + 8 * i, 256, 0);
}

static long
put_image(const char *project, const char *file, const struct gen_buf *b, struct th_response *r)
{
    char path[256];
    snprintf(path, sizeof path, "/v1/projects/%s/textures/Oak/images/%s", project, file);
    if (th_request(&server, "PUT", path, NULL, (const char *)b->data, b->len, r) != 0)
        fail_msg("PUT %s: no answer (the server died?)", path);
    return r->status;
}

/* The image reads back byte for byte. */
static void
assert_image(const char *project, const char *file, const struct gen_buf *b)
{
    char path[256];
    snprintf(path, sizeof path, "/v1/projects/%s/textures/Oak/images/%s", project, file);
    struct th_response r;
    du_get(&server, path, &r);
    if (r.body_len != b->len || memcmp(r.body, b->data, b->len) != 0)
        fail_msg("%s reads back %zu bytes, not the %zu uploaded", path, r.body_len, b->len);
    th_response_free(&r);
}

static int
start(void **state)
{
    snprintf(fault_file, sizeof fault_file, "/tmp/idmat-fault-XXXXXX");
    int fd = mkstemp(fault_file);
    assert_true(fd >= 0);
    close(fd);
    unlink(fault_file);
    setenv("IDMAT_FAULT_FILE", fault_file, 1);
    th_group_start(state, &server, NULL);
    tf_project(&server, "f");
    tf_project(&server, "ix");
    tf_project(&server, "ds");
    tf_call(&server, "PUT", "/v1/projects/f/textures/Oak", "{}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/f/materials/Kept", "{\"Shininess\":7}", NULL, 201, NULL);
    return 0;
}

static int
stop(void **state)
{
    disarm();
    unsetenv("IDMAT_FAULT_FILE");
    return th_group_stop(state);
}

/* The faults SQLite meets below its pager: a failed or torn page write, a failed sync (at
 * COMMIT: the WAL is synced there) and all three at once. Each hits a JSON write, an index
 * replacement and an image upload (whose blob is stored before its row fails). */
static void
test_sqlite_faults(void **state)
{
    (void)state;
    static const struct {
        const char *command;
        long want;
    } cases[] = {
        {"sqlite-write eio", 503}, {"sqlite-write enospc", 507}, {"sqlite-write short", 507},
        {"sqlite-sync eio", 503},  {"sqlite-sync enospc", 507},  {"sqlite eio", 503},
        {"sqlite enospc", 507},
    };
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const char *cmd = cases[i].command;
        char path[128], doc[128], failed[128], index[256];
        snprintf(path, sizeof path, "/v1/projects/f/materials/New%u", i);
        snprintf(doc, sizeof doc, "{\"Shininess\":%u,\"Extensions\":{\"round\":\"r%u\"}}", i + 1,
                 i);
        snprintf(failed, sizeof failed, "{\"Shininess\":%u,\"Extensions\":{\"round\":\"x\"}}",
                 i + 1);
        snprintf(index, sizeof index,
                 "{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"R%u\",\"Shininess\":%u}]}", i,
                 i + 1);
        char *ix_before = du_snapshot(&server, "ix");
        char *f_before = du_snapshot(&server, "f");
        struct gen_buf img;
        jpeg(&img, i);

        arm(cmd);
        struct th_response r;
        assert_int_equal(th_json_request(&server, "PUT", path, failed, &r), 0);
        assert_fault(&r, cases[i].want, "PUT material", cmd);
        th_response_free(&r);
        assert_int_equal(th_json_request(&server, "PUT", "/v1/projects/ix/index", index, &r), 0);
        assert_fault(&r, cases[i].want, "PUT index", cmd);
        th_response_free(&r);
        put_image("f", "diffuse_low.jpg", &img, &r);
        assert_fault(&r, cases[i].want, "PUT image", cmd);
        th_response_free(&r);
        /* reads go on while the disk fails */
        tf_call(&server, "GET", "/v1/projects/f/materials/Kept", NULL, NULL, 200, NULL);
        assert_true(th_log_wait(&server, "fault-inject: sqlite", NULL, 2000));

        /* nothing of the failed writes is there */
        disarm();
        tf_call(&server, "GET", path, NULL, NULL, 404, NULL);
        char *ix_after = du_snapshot(&server, "ix"), *f_after = du_snapshot(&server, "f");
        assert_string_equal(ix_before, ix_after);
        assert_string_equal(f_before, f_after);
        free(ix_before);
        free(ix_after);
        free(f_before);
        free(f_after);

        /* the fault gone, the same writes succeed on the same server */
        tf_call(&server, "PUT", path, doc, NULL, 201, NULL);
        cJSON *got = tf_get_json(&server, path, NULL);
        const cJSON *ext = tf_member(tf_member(got, "document"), "Extensions");
        char want_round[16];
        snprintf(want_round, sizeof want_round, "r%u", i);
        assert_string_equal(tf_str(ext, "round"), want_round);
        cJSON_Delete(got);
        tf_put_index(&server, "ix", index, 200);
        cJSON *ix = tf_get_json(&server, "/v1/projects/ix/materials", NULL);
        const cJSON *items = tf_member(ix, "items");
        assert_int_equal(cJSON_GetArraySize(items), 1);
        cJSON_Delete(ix);
        long st = put_image("f", "diffuse_low.jpg", &img, &r);
        if (st != 201 && st != 200)
            fail_msg("upload after '%s' was cleared: %ld %s", cmd, st, r.body);
        th_response_free(&r);
        assert_image("f", "diffuse_low.jpg", &img);
        gen_buf_free(&img);
    }
}

#define WEBP "/v1/projects/f/textures/Oak/images/diffuse_std.webp"

/* The faults of the blob store: a failed write of the streamed body or of an import's file, a
 * failed fsync (of the file, the directory, or the import's syncfs), a failed rename into
 * place. Each hits an image upload, a data-set import and a derivative to be made. */
static void
test_blob_faults(void **state)
{
    (void)state;
    static const struct {
        const char *command;
        long want;
    } cases[] = {
        {"blob-write eio", 503},    {"blob-write enospc", 507}, {"blob-fsync eio", 503},
        {"blob-fsync enospc", 507}, {"blob-rename eio", 503},   {"blob-rename enospc", 507},
    };
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const char *cmd = cases[i].command;
        struct gen_buf img, set;
        jpeg(&img, 20 + i);
        char name[16];
        snprintf(name, sizeof name, "D%u", i);
        du_one_texture(&set, name, &img);
        char *f_before = du_snapshot(&server, "f");
        char *ds_before = du_snapshot(&server, "ds");

        arm(cmd);
        struct th_response r;
        put_image("f", "diffuse_std.jpg", &img, &r);
        assert_fault(&r, cases[i].want, "PUT image", cmd);
        th_response_free(&r);
        du_put(&server, "ds", "", &set, &r);
        assert_fault(&r, cases[i].want, "PUT dataset", cmd);
        th_response_free(&r);
        tf_call(&server, "GET", "/v1/projects/f/materials/Kept", NULL, NULL, 200, NULL);
        /* a derivative not made yet (its source came last round) cannot be stored: 503,
         * whatever the fault, since a GET is not refused for want of space */
        assert_int_equal(th_request(&server, "GET", WEBP, NULL, NULL, 0, &r), 0);
        assert_fault(&r, 503, "GET of a new derivative", cmd);
        th_response_free(&r);
        assert_true(th_log_wait(&server, "fault-inject: blob", NULL, 2000));

        disarm();
        char *f_after = du_snapshot(&server, "f"), *ds_after = du_snapshot(&server, "ds");
        assert_string_equal(f_before, f_after);
        assert_string_equal(ds_before, ds_after);
        free(f_before);
        free(f_after);
        free(ds_before);
        free(ds_after);

        long st = put_image("f", "diffuse_std.jpg", &img, &r);
        if (st != 201 && st != 200)
            fail_msg("upload after '%s' was cleared: %ld %s", cmd, st, r.body);
        th_response_free(&r);
        assert_image("f", "diffuse_std.jpg", &img);
        /* another derivative of the new source: made and stored now (WEBP of it is left for
         * the next round's fault) */
        tf_call(&server, "GET", "/v1/projects/f/textures/Oak/images/diffuse_std.png", NULL, NULL,
                200, NULL);
        du_put(&server, "ds", "", &set, &r);
        if (r.status != 200)
            fail_msg("import after '%s' was cleared: %ld %s", cmd, r.status, r.body);
        th_response_free(&r);
        char path[128];
        snprintf(path, sizeof path, "/v1/projects/ds/materials/%s", name);
        tf_call(&server, "GET", path, NULL, NULL, 200, NULL);
        assert_image("ds", "diffuse_low.jpg", &img);
        gen_buf_free(&img);
        gen_buf_free(&set);
    }
}

/* Short writes (each write takes half of what it is given) are no fault: the body is written
 * whole, and reads back byte for byte. */
static void
test_short_blob_writes_are_retried(void **state)
{
    (void)state;
    struct gen_buf img, set;
    du_jpeg(&img, 512, 512, 0);
    du_one_texture(&set, "Short", &img);
    arm("blob-write short");
    struct th_response r;
    long st = put_image("f", "diffuse_high.jpg", &img, &r);
    if (st != 201 && st != 200)
        fail_msg("upload under short writes: %ld %s", st, r.body);
    th_response_free(&r);
    du_put(&server, "ds", "", &set, &r);
    if (r.status != 200)
        fail_msg("import under short writes: %ld %s", r.status, r.body);
    th_response_free(&r);
    assert_true(th_log_wait(&server, "fault-inject: blob-write short", NULL, 2000));
    disarm();
    assert_image("f", "diffuse_high.jpg", &img);
    assert_image("ds", "diffuse_low.jpg", &img);
    gen_buf_free(&img);
    gen_buf_free(&set);
}

/* PUT .../dataset?async=1 of set, then the import's record once it is over. */
static cJSON *
import_async(const struct gen_buf *set)
{
    struct th_response r;
    du_put(&server, "ds", "?async=1", set, &r);
    if (r.status != 202)
        fail_msg("async import: %ld %s", r.status, r.body);
    char location[300];
    assert_non_null(th_header(&r, "Location", location, sizeof location));
    th_response_free(&r);
    cJSON *rec = NULL;
    for (int i = 0; i < 6000; i++) { /* at most a minute */
        cJSON_Delete(rec);
        rec = tf_get_json(&server, location, NULL);
        const char *st = tf_str(rec, "state");
        if (strcmp(st, "done") == 0 || strcmp(st, "failed") == 0)
            return rec;
        struct timespec ts = {0, 10 * 1000000L};
        nanosleep(&ts, NULL);
    }
    fail_msg("the async import did not end within a minute");
    return NULL;
}

/* An asynchronous import met by a fault after its 202 (a write of the streamed body fails the
 * PUT itself, as above) ends failed, its record holding the problem (503 for an I/O error,
 * 507 for a full disk), the project as it was; once the fault is gone the same import is
 * done. */
static void
test_async_import_faults(void **state)
{
    (void)state;
    static const struct {
        const char *command;
        int want;
    } cases[] = {{"sqlite-write eio", 503}, {"blob-fsync enospc", 507}, {"blob-rename eio", 503}};
    for (unsigned i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct gen_buf img, set;
        jpeg(&img, 40 + i);
        char name[16];
        snprintf(name, sizeof name, "A%u", i);
        du_one_texture(&set, name, &img);
        char *before = du_snapshot(&server, "ds");
        arm(cases[i].command);
        cJSON *rec = import_async(&set);
        disarm();
        if (strcmp(tf_str(rec, "state"), "failed") != 0)
            fail_msg("an async import under '%s' ended %s", cases[i].command, tf_str(rec, "state"));
        assert_int_equal((int)du_num(tf_member(rec, "problem"), "status"), cases[i].want);
        cJSON_Delete(rec);
        char *after = du_snapshot(&server, "ds");
        assert_string_equal(before, after);
        free(before);
        free(after);
        rec = import_async(&set);
        assert_string_equal(tf_str(rec, "state"), "done");
        cJSON_Delete(rec);
        assert_image("ds", "diffuse_low.jpg", &img);
        gen_buf_free(&img);
        gen_buf_free(&set);
    }
}

/* After all of the above, the store is sound: `idmatd check` (while the server runs; SQLite's
 * WAL lets it read) finds no fault. Then a SIGKILL, and a restart: what the writes that
 * followed each fault stored is what comes back, not what a failed write had sent (its WAL
 * frames, left behind a failed COMMIT, were overwritten by the next write). */
static void
test_check_is_clean(void **state)
{
    (void)state;
    kw_check_clean(server.data_dir, "after the faults");
    char *f = du_snapshot(&server, "f"), *ix = du_snapshot(&server, "ix");
    char *ds = du_snapshot(&server, "ds");
    assert_int_equal(th_server_kill(&server), 137);
    kw_check_clean(server.data_dir, "after the kill");
    char dir[sizeof server.data_dir];
    snprintf(dir, sizeof dir, "%s", server.data_dir);
    th_server_start(&server, dir, NULL);
    server.own_dir = true; /* the group's teardown removes it */
    char *f2 = du_snapshot(&server, "f"), *ix2 = du_snapshot(&server, "ix");
    char *ds2 = du_snapshot(&server, "ds");
    assert_string_equal(f, f2);
    assert_string_equal(ix, ix2);
    assert_string_equal(ds, ds2);
    assert_null(strstr(f2, "\"round\":\"x\""));
    free(f);
    free(f2);
    free(ix);
    free(ix2);
    free(ds);
    free(ds2);
}

int
main(void)
{
    th_require_local_store("the faults are injected into SQLite's file system calls and the "
                           "blob files' writes");
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sqlite_faults),
        cmocka_unit_test(test_blob_faults),
        cmocka_unit_test(test_short_blob_writes_are_retried),
        cmocka_unit_test(test_async_import_faults),
        cmocka_unit_test(test_check_is_clean),
    };
    return th_run_group_tests(tests, start, stop);
}
