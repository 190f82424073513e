/* Leases (db_lease.h): one holder at a time, renewal by the holder only, an expired lease taken
 * over, release by the holder only, and the keeper renewing what it holds past its time to live.
 * Two handles on one store are two nodes, as two `idmatd serve` on one store are: one data
 * directory (SQLite), or, run as test_lease_pg (label pg) with $IDMAT_PG_ENV naming the
 * throwaway PostgreSQL's environment, one PostgreSQL database. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "db_lease.h"
#include "db_test.h"
#include "env_file.h"

static char dir[64];
static struct db *a, *b; /* two nodes on one database */
static struct db_options options;

static int
setup(void **state)
{
    if (dt_make_dir(dir, sizeof dir, "idmat-lease") != 0)
        return -1;
    char err[256];
    if (db_open(dir, &options, &a, err, sizeof err) != DB_OK ||
        db_open(dir, &options, &b, err, sizeof err) != DB_OK) {
        fprintf(stderr, "db_open: %s\n", err);
        return -1;
    }
    /* a database that outlives the test (PostgreSQL's): no lease of an earlier test left */
    static const char *const names[] = {"gc", "derive:k", "derive:slow"};
    const char *const holders[] = {"node-a", "node-b", db_lease_node()};
    for (size_t i = 0; i < 3; i++)
        for (size_t j = 0; j < 3; j++)
            if (db_lease_release(a, names[i], holders[j]) != DB_OK)
                return -1;
    return 0;
}

static int
teardown(void **state)
{
    db_close(&a);
    db_close(&b);
    return dt_remove_dir(dir);
}

static bool
acquire(struct db *db, const char *holder, int64_t ttl, int64_t now)
{
    bool held = true;
    assert_int_equal(db_lease_acquire_at(db, "gc", holder, ttl, now, &held), DB_OK);
    return held;
}

static void
test_one_holder_until_expiry(void **state)
{
    int64_t t = 1000000;
    assert_true(acquire(a, "node-a", 1000, t));
    assert_false(acquire(b, "node-b", 1000, t + 10)); /* held */
    assert_true(acquire(a, "node-a", 1000, t + 900)); /* renewed: now until t + 1900 */
    assert_false(acquire(b, "node-b", 1000, t + 1500));
    char who[DB_LEASE_NODE_MAX];
    int64_t until = 0;
    assert_int_equal(db_lease_holder(b, "gc", who, sizeof who, &until), DB_OK);
    assert_string_equal(who, "node-a");
    assert_int_equal(until, t + 1900);
    /* expired: taken over, and the old holder's renewal no longer wins it back */
    assert_true(acquire(b, "node-b", 1000, t + 1900));
    assert_false(acquire(a, "node-a", 1000, t + 1950));
    assert_int_equal(db_lease_holder(a, "gc", who, sizeof who, NULL), DB_OK);
    assert_string_equal(who, "node-b");
}

static void
test_release_by_the_holder_only(void **state)
{
    int64_t t = db_lease_now_ms();
    assert_true(acquire(a, "node-a", 60000, t));
    assert_int_equal(db_lease_release(b, "gc", "node-b"), DB_OK); /* not b's: nothing */
    assert_false(acquire(b, "node-b", 60000, t + 1));
    assert_int_equal(db_lease_release(a, "gc", "node-a"), DB_OK);
    char who[DB_LEASE_NODE_MAX];
    assert_int_equal(db_lease_holder(a, "gc", who, sizeof who, NULL), DB_NOT_FOUND);
    assert_true(acquire(b, "node-b", 60000, t + 2));
    /* names are independent */
    bool held = false;
    assert_int_equal(db_lease_acquire(a, "derive:k", "node-a", 60000, &held), DB_OK);
    assert_true(held);
}

static void
test_node_id_names_the_process(void **state)
{
    const char *id = db_lease_node();
    assert_true(strlen(id) > 17);
    assert_int_equal(strspn(id, "0123456789abcdef"), 16);
    char pid[32];
    snprintf(pid, sizeof pid, ":%ld", (long)getpid());
    assert_non_null(strstr(id, pid));
    assert_ptr_equal(db_lease_node(), id);
}

/* A lease kept by the keeper outlives its time to live while kept; dropped, it is gone. */
static void
test_keeper_renews_until_dropped(void **state)
{
    struct db_lease_keeper *k = db_lease_keeper_new(a, 300);
    assert_non_null(k);
    bool held = false;
    assert_int_equal(db_lease_take(k, "derive:slow", &held), DB_OK);
    assert_true(held);
    struct db_lease_stats st;
    db_lease_keeper_stats(k, &st);
    assert_int_equal(st.held, 1);
    struct timespec nap = {0, 100 * 1000000};
    for (int i = 0; i < 10; i++) { /* a second: more than three times the time to live */
        nanosleep(&nap, NULL);
        assert_int_equal(db_lease_acquire(b, "derive:slow", "node-b", 300, &held), DB_OK);
        assert_false(held);
    }
    db_lease_drop(k, "derive:slow");
    db_lease_keeper_stats(k, &st);
    assert_int_equal(st.held, 0);
    assert_int_equal(st.lost, 0);
    assert_int_equal(db_lease_acquire(b, "derive:slow", "node-b", 300, &held), DB_OK);
    assert_true(held);
    /* one kept at the end is released by the keeper's free */
    assert_int_equal(db_lease_take(k, "gc", &held), DB_OK);
    assert_true(held);
    db_lease_keeper_free(&k);
    assert_null(k);
    char who[DB_LEASE_NODE_MAX];
    assert_int_equal(db_lease_holder(b, "gc", who, sizeof who, NULL), DB_NOT_FOUND);
}

int
main(void)
{
    const char *env = getenv("IDMAT_PG_ENV");
    if (env != NULL) {
        if (env_file_load(env) < 1 || getenv("IDMATD_DATABASE") == NULL) {
            fprintf(stderr, "test_lease: no PostgreSQL environment at %s\n", env);
            return 1;
        }
        options.database = getenv("IDMATD_DATABASE");
    }
#define T(name) cmocka_unit_test_setup_teardown(name, setup, teardown)
    const struct CMUnitTest tests[] = {
        T(test_one_holder_until_expiry),
        T(test_release_by_the_holder_only),
        T(test_node_id_names_the_process),
        T(test_keeper_renews_until_dropped),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
