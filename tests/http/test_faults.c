/*
 * Crashes and a failing disk, against the real idmatd (label fault):
 *   - SIGKILL at a random moment while uploads, material writes, index replacements and
 *     data-set imports run at once, many rounds on one data directory: after every restart
 *     `idmatd check` is clean and every write answered 2xx reads back unchanged (the bytes of
 *     an image, the tag of a document), unless a later write to the same place was in flight
 *     at the kill, which may then have landed instead; a write answered otherwise left
 *     nothing. The seed is printed; IDMAT_KILL_SEED=<seed> replays a run and
 *     IDMAT_KILL_ROUNDS=<n> sets the number of rounds (default 24).
 *   - a full disk (the data directory on a small tmpfs): every kind of write answers 507 with
 *     Retry-After, reads go on, the project reads as before, and once space is back the same
 *     writes succeed on the same server; `idmatd check` is clean.
 *   - a read-only data directory (a read-only tmpfs) at start: exit 2 with a message naming it.
 * Mounting needs root (or CAP_SYS_ADMIN): the two tmpfs cases run as `test_faults disk`
 * (ctest test_http_faults_disk), which exits 77, a skip, where mounting is refused.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <sys/mount.h>
#include <time.h>

#include "dataset_util.h"
#include "fixtures.h"
#include "kill_writes.h"

static void
rm_rf(const char *dir)
{
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
}

/* ---- SIGKILL rounds -------------------------------------------------------------------------- */

static void
test_sigkill_rounds(void **state)
{
    (void)state;
    unsigned seed = kw_seed();
    int n_rounds = 24;
    const char *env = getenv("IDMAT_KILL_ROUNDS");
    if (env != NULL && atoi(env) > 0)
        n_rounds = atoi(env);
    print_message("SIGKILL rounds: %d, seed %u (replay: IDMAT_KILL_SEED=%u)\n", n_rounds, seed,
                  seed);

    char dir[] = "/tmp/idmat_kill_XXXXXX";
    assert_non_null(mkdtemp(dir));
    struct th_server s;
    static struct kill_writes w;
    kw_init(&w, &s);

    th_server_start(&s, dir, NULL);
    kw_create_projects(&s);
    for (int round = 0; round < n_rounds; round++) {
        unsigned r = seed + (unsigned)round * 7919u;
        kw_start(&w, round, r);
        unsigned delay = 20 + (unsigned)(rand_r(&r) % 280);
        kw_pause_ms(delay);
        assert_int_equal(th_server_kill(&s), 137);
        kw_stop(&w);

        char when[64];
        snprintf(when, sizeof when, "after the kill of round %d (seed %u)", round, seed);
        kw_check_clean(dir, when);
        th_server_start(&s, dir, NULL);
        kw_verify(&w, &s);
    }
    print_message("%u writes acknowledged (%zu new materials) and read back; %u images, "
                  "indexes and imports in flight at a kill, %u of them found applied\n",
                  atomic_load(&w.acked), w.n_created, w.cut, w.landed);
    assert_int_equal(th_server_stop(&s), 0);
    kw_check_clean(dir, "at the end");
    th_server_cleanup(&s);
    rm_rf(dir);
    kw_cleanup(&w);
}

/* ---- a full disk ----------------------------------------------------------------------------- */

static void
expect_507(const struct th_response *r, const char *what)
{
    if (r->status != 507)
        fail_msg("%s on a full disk: %ld, want 507: %.300s", what, r->status, r->body);
    th_assert_problem(r, 507, NULL, NULL, NULL);
    char ra[32];
    if (th_header(r, "Retry-After", ra, sizeof ra) == NULL)
        fail_msg("%s on a full disk: 507 without Retry-After", what);
}

static void
test_disk_full(void **state)
{
    (void)state;
    char dir[64];
    tf_tmpfs_mount("16m", dir, sizeof dir);
    struct th_server s;
    th_server_start(&s, dir, NULL);
    tf_project(&s, "f");
    tf_project(&s, "ds");
    tf_call(&s, "PUT", "/v1/projects/f/textures/Oak", "{}", NULL, 201, NULL);
    tf_call(&s, "PUT", "/v1/projects/f/materials/Kept", "{\"Shininess\":2}", NULL, 201, NULL);
    struct gen_buf small, big, set, set2;
    du_jpeg(&small, 256, 256, 0);
    du_jpeg(&big, 1024, 1024, 0);
    kw_variant(&set, 0, &small);
    kw_variant(&set2, 1, &big);
    struct th_response r;
    assert_int_equal(th_request(&s, "PUT", "/v1/projects/f/textures/Oak/images/diffuse_low.jpg",
                                NULL, (const char *)small.data, small.len, &r),
                     0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    du_put(&s, "ds", "", &set, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    char *f_before = du_snapshot(&s, "f"), *ds_before = du_snapshot(&s, "ds");

    char ballast[300];
    tf_fill_disk(dir, 0, ballast, sizeof ballast);

    /* JSON writes: SQLite may still have free pages for the first ones, never a 500 */
    char *doc = tf_padded("{\"Shininess\":2,\"Extensions\":{\"pad\":\"", 200000, "\"}}");
    tf_put_until_full(&s, "f", doc);
    free(f_before);
    f_before = du_snapshot(&s, "f"); /* what did fit stays */
    char *index =
        tf_padded("{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"Kept\",\"Shininess\":2,"
                  "\"Extensions\":{\"pad\":\"",
                  400000, "\"}}]}");
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/ds/index", index, &r), 0);
    expect_507(&r, "PUT index");
    th_response_free(&r);
    assert_int_equal(th_request(&s, "PUT", "/v1/projects/f/textures/Oak/images/diffuse_std.jpg",
                                NULL, (const char *)big.data, big.len, &r),
                     0);
    expect_507(&r, "PUT image");
    th_response_free(&r);
    du_put(&s, "ds", "", &set2, &r);
    expect_507(&r, "PUT dataset");
    th_response_free(&r);

    /* reads go on, and nothing changed */
    struct th_response img;
    du_get(&s, "/v1/projects/f/textures/Oak/images/diffuse_low.jpg", &img);
    assert_int_equal(img.body_len, small.len);
    assert_memory_equal(img.body, small.data, small.len);
    th_response_free(&img);
    char *f_full = du_snapshot(&s, "f"), *ds_full = du_snapshot(&s, "ds");
    assert_string_equal(f_before, f_full);
    assert_string_equal(ds_before, ds_full);

    /* space back: the same writes succeed, no restart */
    unlink(ballast);
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/f/materials/After", doc, &r), 0);
    if (r.status != 201)
        fail_msg("after space was freed the write answered %ld: %s", r.status, r.body);
    th_response_free(&r);
    assert_int_equal(th_request(&s, "PUT", "/v1/projects/f/textures/Oak/images/diffuse_std.jpg",
                                NULL, (const char *)big.data, big.len, &r),
                     0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    du_put(&s, "ds", "", &set2, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    tf_call(&s, "GET", "/v1/projects/ds/materials/V1", NULL, NULL, 200, NULL);
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/ds/index", index, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&s), 0);
    kw_check_clean(dir, "after the disk was full");
    th_server_cleanup(&s);
    free(doc);
    free(index);
    free(f_before);
    free(ds_before);
    free(f_full);
    free(ds_full);
    gen_buf_free(&small);
    gen_buf_free(&big);
    gen_buf_free(&set);
    gen_buf_free(&set2);
    tf_tmpfs_unmount(dir);
}

/* ---- a read-only data directory at start ----------------------------------------------------- */

static void
test_read_only_data_dir(void **state)
{
    (void)state;
    char dir[64];
    tf_tmpfs_mount("4m", dir, sizeof dir);
    char data[128], fresh[128];
    snprintf(data, sizeof data, "%s/data", dir);
    snprintf(fresh, sizeof fresh, "%s/fresh", dir);
    struct th_server s;
    th_server_start(&s, data, NULL); /* a store made once, then the disk turned read-only */
    tf_project(&s, "p");
    assert_int_equal(th_server_stop(&s), 0);
    if (mount(NULL, dir, NULL, MS_REMOUNT | MS_RDONLY, NULL) != 0) {
        int saved = errno;
        tf_tmpfs_unmount(dir);
        print_message("cannot remount the tmpfs read-only (%s): skipped\n", strerror(saved));
        skip();
    }
    const char *dirs[] = {data, fresh};
    for (int i = 0; i < 2; i++) {
        const char *const args[] = {"serve", "--port", "0", "--data-dir", dirs[i], NULL};
        char *out = NULL;
        int rc = th_run(args, &out);
        if (rc != 2 || out == NULL || strstr(out, dirs[i]) == NULL ||
            strstr(out, "Read-only file system") == NULL)
            fail_msg("serve on the read-only %s: exit %d, want 2 with a message naming it and "
                     "the cause:\n%s",
                     dirs[i], rc, out ? out : "");
        free(out);
    }
    tf_tmpfs_unmount(dir);
}

/* Whether a tmpfs may be mounted here (root, or CAP_SYS_ADMIN). */
static bool
can_mount(void)
{
    char dir[] = "/tmp/idmat-mount-probe-XXXXXX";
    if (mkdtemp(dir) == NULL)
        return false;
    bool ok = mount("tmpfs", dir, "tmpfs", 0, "size=1m") == 0;
    if (ok)
        umount2(dir, MNT_DETACH);
    else
        print_message("cannot mount a tmpfs here (%s): the disk cases are skipped\n",
                      strerror(errno));
    rmdir(dir);
    return ok;
}

/* `test_faults` runs the SIGKILL rounds; `test_faults disk` the cases on a tmpfs, exiting 77
 * (ctest's SKIP_RETURN_CODE) where no tmpfs may be mounted. */
int
main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "disk") == 0) {
        th_require_local_store("the full or read-only tmpfs is the disk of the SQLite database "
                               "and the blob files");
        if (!can_mount())
            return 77;
        const struct CMUnitTest disk[] = {
            cmocka_unit_test(test_disk_full),
            cmocka_unit_test(test_read_only_data_dir),
        };
        return th_run_group_tests(disk, NULL, NULL);
    }
    const struct CMUnitTest kill[] = {
        cmocka_unit_test(test_sigkill_rounds),
    };
    return th_run_group_tests(kill, NULL, NULL);
}
