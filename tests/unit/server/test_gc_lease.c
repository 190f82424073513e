/* The periodic gc of two nodes on one store (srv_gc.h): while another node holds the lease "gc",
 * a node skips its passes and collects nothing; once the lease is released, its next pass
 * collects. Two handles on one data directory are the two nodes. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <fcntl.h>
#include <ftw.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "db.h"
#include "db_lease.h"
#include "srv_gc.h"

static int
remove_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    return remove(path);
}

static void
nap_ms(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

/* Waits up to 20 s for the gc's passes (or skipped passes) to reach want. */
static void
wait_for(struct srv_gc *gc, bool skipped, uint64_t want)
{
    for (int i = 0; i < 2000; i++) {
        uint64_t p, s;
        srv_gc_passes(gc, &p, &s);
        if ((skipped ? s : p) >= want)
            return;
        nap_ms(10);
    }
    fail_msg("no %s gc pass within 20 s", skipped ? "skipped" : "");
}

static void
test_one_node_collects_at_a_time(void **state)
{
    (void)state;
    char dir[] = "/tmp/idmat-gclease-XXXXXX";
    assert_non_null(mkdtemp(dir));
    char err[256];
    struct db *a = NULL, *b = NULL;
    assert_int_equal(db_open(dir, NULL, &a, err, sizeof err), DB_OK);
    assert_int_equal(db_open(dir, NULL, &b, err, sizeof err), DB_OK);

    /* a blob file no row names: what a pass collects */
    char path[512], hex[65];
    memset(hex, 'a', 64);
    hex[64] = '\0';
    snprintf(path, sizeof path, "%s/blobs/aa", dir);
    mkdir(path, 0750);
    snprintf(path, sizeof path, "%s/blobs/aa/aa", dir);
    mkdir(path, 0750);
    snprintf(path, sizeof path, "%s/blobs/aa/aa/%s", dir, hex);
    int fd = open(path, O_WRONLY | O_CREAT | O_EXCL, 0640);
    assert_true(fd >= 0);
    assert_int_equal(write(fd, "x", 1), 1);
    close(fd);

    /* node A holds the gc lease (its pass is running, say); node B's gc skips its turns */
    bool held = false;
    assert_int_equal(db_lease_acquire(a, "gc", "node-a", 600000, &held), DB_OK);
    assert_true(held);
    struct db_lease_keeper *keeper = db_lease_keeper_new(b, 600000);
    assert_non_null(keeper);
    struct srv_gc *gc = NULL;
    assert_int_equal(srv_gc_start(b, 1, 0, 0, 90, keeper, &gc), 0);
    wait_for(gc, true, 1);
    uint64_t passes, skipped;
    srv_gc_passes(gc, &passes, &skipped);
    assert_int_equal(passes, 0);
    assert_int_equal(access(path, F_OK), 0); /* nothing collected */

    /* released: B's next pass takes the lease and collects, then gives it back */
    assert_int_equal(db_lease_release(a, "gc", "node-a"), DB_OK);
    wait_for(gc, false, 1);
    assert_int_equal(access(path, F_OK), -1);
    srv_gc_stop(&gc);
    char who[DB_LEASE_NODE_MAX];
    assert_int_equal(db_lease_holder(a, "gc", who, sizeof who, NULL), DB_NOT_FOUND);

    db_lease_keeper_free(&keeper);
    db_close(&a);
    db_close(&b);
    nftw(dir, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_one_node_collects_at_a_time),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
