/*
 * Group commit (db.c): writes of many threads at once share one transaction and one COMMIT,
 * each keeps its own result and revision, a failing write undoes only itself, a failed COMMIT
 * fails every write of its group and keeps none, a full database in the middle of a group
 * leaves no half of it, and no write is answered (nor visible to a reader) before its group's
 * COMMIT.
 *
 * A group is made deterministic by holding the writer (db_writer_lock) until every thread of
 * the test waits for it: released, they run one after the other, each finding the next still
 * waiting, and the last one commits all of them.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "db_changes.h"
#include "db_store.h"
#include "db_test.h"

static char dir[64];
static struct db *db;
static struct db_project project;

static int
setup(void **state)
{
    return dt_open_project(dir, sizeof dir, "idmat-grouptest", &db, "acme", &project);
}

static int
teardown(void **state)
{
    db_commit_fault = NULL;
    return dt_close_project(dir, &db, &project);
}

/* One thread's write: an entity PUT, or (raw_sql) that statement as a write of its own. */
struct writer {
    pthread_t thread;
    char name[32];
    const char *doc; /* NULL: a small one */
    enum db_kind kind;
    int64_t if_revision;
    const struct db_ref *refs;
    size_t n_refs;
    const char *raw_sql;
    int rounds; /* PUTs one after the other (names name_0, name_1, ...); 0 = one, of name */
    enum db_result result;
    int64_t revision; /* of the (last) entity written */
    int64_t revisions[32];
};

static atomic_int returned; /* writers whose write returned */

static enum db_result
put_one(struct writer *w, const char *name, int64_t *revision)
{
    struct db_entity e;
    struct db_conflict c;
    bool created;
    enum db_result r =
        db_entity_put(db, project.id, w->kind, name, w->doc ? w->doc : "{\"Shininess\":8}", NULL,
                      w->refs, w->n_refs, w->if_revision, &e, &created, &c);
    if (r == DB_OK) {
        *revision = e.revision;
        db_entity_cleanup(&e);
    }
    return r;
}

static void *
write_one(void *arg)
{
    struct writer *w = arg;
    if (w->raw_sql != NULL) {
        struct dbc *conn = db_write_begin(db, &w->result);
        if (conn != NULL)
            w->result = db_write_end(db, conn, db_exec(conn, w->raw_sql));
    } else if (w->rounds == 0) {
        w->result = put_one(w, w->name, &w->revision);
    } else {
        for (int i = 0; i < w->rounds; i++) {
            char name[48];
            snprintf(name, sizeof name, "%s_%d", w->name, i);
            w->result = put_one(w, name, &w->revisions[i]);
            if (w->result != DB_OK)
                break;
        }
    }
    atomic_fetch_add(&returned, 1);
    return NULL;
}

/* Runs the writers at once; with gate, as one group (see the top of the file), after sql (NULL:
 * none) was run on the writer. */
static void
run_writers_after(struct writer *w, size_t n, bool gate, const char *sql)
{
    atomic_store(&returned, 0);
    if (gate) {
        struct dbc *conn = db_writer_lock(db);
        if (sql != NULL)
            assert_int_equal(dbc_exec(conn, sql, NULL, NULL, NULL), SQLITE_OK);
    }
    for (size_t i = 0; i < n; i++)
        assert_int_equal(pthread_create(&w[i].thread, NULL, write_one, &w[i]), 0);
    if (gate) {
        while (db_writers_waiting(db) < n)
            usleep(1000);
        db_writer_unlock(db);
    }
    for (size_t i = 0; i < n; i++)
        assert_int_equal(pthread_join(w[i].thread, NULL), 0);
}

static void
run_writers(struct writer *w, size_t n, bool gate)
{
    run_writers_after(w, n, gate, NULL);
}

static long long
entities(void)
{
    char sql[128];
    snprintf(sql, sizeof sql, "SELECT count(*) FROM entities WHERE project_id = %lld",
             (long long)project.id);
    return dt_query_int(db, sql);
}

static int64_t
project_revision(void)
{
    struct db_project p;
    assert_int_equal(db_project_lookup(db, "acme", &p), DB_OK);
    int64_t rev = p.revision;
    db_project_cleanup(&p);
    return rev;
}

/* What the COMMIT hook saw: writers returned and entities a reader saw, just before COMMIT. */
static atomic_int seen_returned = -1;
static atomic_llong seen_entities = -1;

static int
observe_commit(void *arg)
{
    (void)arg;
    atomic_store(&seen_returned, atomic_load(&returned));
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    struct dbq *st = NULL;
    long long n = -2;
    if (c != NULL && dbq_prepare_v2(c, "SELECT count(*) FROM entities WHERE project_id = ?1", -1,
                                    &st, NULL) == SQLITE_OK) {
        dbq_bind_int64(st, 1, project.id);
        if (dbq_step(st) == SQLITE_ROW)
            n = dbq_column_int64(st, 0);
    }
    dbq_finalize(st);
    db_reader_release(db, c);
    atomic_store(&seen_entities, n);
    return SQLITE_OK;
}

static int
cmp_int64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

struct feed {
    int64_t revisions[64];
    size_t n;
};

static void
on_change(void *arg, const struct db_change *c)
{
    struct feed *f = arg;
    if (f->n < 64)
        f->revisions[f->n] = c->revision;
    f->n++;
}

/* 32 writers at once: one COMMIT for all, none answered nor visible before it, each its own
 * revision, in order in the change feed. */
static void
test_writes_at_once_share_one_commit(void **state)
{
    enum { N = 32 };
    struct writer w[N];
    memset(w, 0, sizeof w);
    for (int i = 0; i < N; i++)
        snprintf(w[i].name, sizeof w[i].name, "M%02d", i);
    struct db_write_stats before, after;
    db_write_stats(db, &before);
    int64_t rev0 = project_revision();
    db_commit_fault = observe_commit;
    run_writers(w, N, true);
    db_commit_fault = NULL;
    db_write_stats(db, &after);

    int64_t revs[N];
    for (int i = 0; i < N; i++) {
        assert_int_equal(w[i].result, DB_OK);
        revs[i] = w[i].revision;
    }
    assert_int_equal(after.groups - before.groups, 1);
    assert_int_equal(after.writes - before.writes, N);
    assert_int_equal(after.largest_group, N);
    assert_int_equal(after.failed_groups, before.failed_groups);
    /* at the COMMIT no writer had its answer and no reader saw any of the writes */
    assert_int_equal(atomic_load(&seen_returned), 0);
    assert_int_equal(atomic_load(&seen_entities), 0);
    assert_int_equal(entities(), N);
    /* each write its own revision: rev0+1 .. rev0+N, and the project at the last */
    qsort(revs, N, sizeof revs[0], cmp_int64);
    for (int i = 0; i < N; i++)
        assert_int_equal(revs[i], rev0 + 1 + i);
    assert_int_equal(project_revision(), rev0 + N);
    struct feed f = {0};
    bool more;
    int64_t revision, floor;
    assert_int_equal(db_changes_list(db, project.id, rev0, (struct db_change_pos){0, 0}, 100,
                                     on_change, &f, &more, &revision, &floor),
                     DB_OK);
    assert_int_equal(f.n, N);
    for (int i = 0; i < N; i++)
        assert_int_equal(f.revisions[i], rev0 + 1 + i);
}

/* 32 threads writing 25 entities each, as they come: every write acknowledged is there, with a
 * revision of its own, and the commits were fewer than the writes or as many, never more. */
static void
test_many_writers_lose_nothing(void **state)
{
    enum { N = 32, ROUNDS = 25 };
    struct writer *w = calloc(N, sizeof *w);
    assert_non_null(w);
    for (int i = 0; i < N; i++) {
        snprintf(w[i].name, sizeof w[i].name, "T%02d", i);
        w[i].rounds = ROUNDS;
    }
    struct db_write_stats before, after;
    db_write_stats(db, &before);
    int64_t rev0 = project_revision();
    run_writers(w, N, false);
    db_write_stats(db, &after);
    int64_t *revs = calloc(N * ROUNDS, sizeof *revs);
    assert_non_null(revs);
    for (int i = 0; i < N; i++) {
        assert_int_equal(w[i].result, DB_OK);
        memcpy(revs + i * ROUNDS, w[i].revisions, ROUNDS * sizeof *revs);
    }
    assert_int_equal(entities(), N * ROUNDS);
    assert_int_equal(after.writes - before.writes, N * ROUNDS);
    assert_true(after.groups - before.groups <= N * ROUNDS);
    assert_true(after.groups > before.groups);
    qsort(revs, N * ROUNDS, sizeof *revs, cmp_int64);
    for (int i = 0; i < N * ROUNDS; i++)
        assert_int_equal(revs[i], rev0 + 1 + i);
    assert_int_equal(project_revision(), rev0 + N * ROUNDS);
    /* each entity has the revision its writer was answered with */
    for (int i = 0; i < N; i += 7) {
        char name[48];
        snprintf(name, sizeof name, "T%02d_%d", i, ROUNDS - 1);
        struct db_entity e;
        assert_int_equal(db_entity_get(db, project.id, name, &e), DB_OK);
        assert_int_equal(e.revision, w[i].revisions[ROUNDS - 1]);
        db_entity_cleanup(&e);
    }
    free(revs);
    free(w);
}

static int64_t
put_now(enum db_kind kind, const char *name)
{
    struct writer w = {.kind = kind};
    int64_t rev = 0;
    assert_int_equal(put_one(&w, name, &rev), DB_OK);
    return rev;
}

/* In one group: a 412, a name taken by another kind, a dangling reference (checked at once),
 * a deferred foreign key left violated (checked at the write's end), and of two If-Match
 * writes of one revision the second; each fails alone, the other writes commit. */
static void
test_failing_writes_fail_alone(void **state)
{
    int64_t old_rev = put_now(DB_MATERIAL, "Old");
    put_now(DB_TEXTURE, "Tex");
    long long before_entities = entities();
    static const struct db_ref dangling[] = {{"DiffuseMap", "Nowhere", DB_TEXTURE}};
    char raw[160];
    snprintf(raw, sizeof raw,
             "INSERT INTO refs (project_id, from_id, role, to_id) SELECT %lld, id, 'NormalMap', "
             "999999 FROM entities WHERE name = 'Old'",
             (long long)project.id);
    enum { N = 10 };
    struct writer w[N];
    memset(w, 0, sizeof w);
    for (int i = 0; i < N; i++)
        snprintf(w[i].name, sizeof w[i].name, "Good%d", i);
    /* w[0..4] good; then the failing ones and the If-Match race */
    snprintf(w[5].name, sizeof w[5].name, "Old");
    w[5].if_revision = old_rev + 1000;            /* 412 */
    snprintf(w[6].name, sizeof w[6].name, "tex"); /* a material named as the texture */
    w[7].refs = dangling;
    w[7].n_refs = 1;
    snprintf(w[7].name, sizeof w[7].name, "Dangling");
    w[8].raw_sql = raw;
    snprintf(w[9].name, sizeof w[9].name, "Old");
    w[9].if_revision = old_rev;
    struct writer race = w[9];
    struct writer all[N + 1];
    memcpy(all, w, sizeof w);
    all[N] = race;

    struct db_write_stats before, after;
    db_write_stats(db, &before);
    run_writers(all, N + 1, true);
    db_write_stats(db, &after);

    for (int i = 0; i < 5; i++)
        assert_int_equal(all[i].result, DB_OK);
    assert_int_equal(all[5].result, DB_PRECONDITION);
    assert_int_equal(all[6].result, DB_CONFLICT);
    assert_int_equal(all[7].result, DB_DANGLING);
    assert_int_equal(all[8].result, DB_DANGLING);
    /* the If-Match race: exactly one of the two wins, the other is a 412 */
    bool first = all[9].result == DB_OK, second = all[10].result == DB_OK;
    assert_true(first != second);
    assert_int_equal(first ? all[10].result : all[9].result, DB_PRECONDITION);
    /* one COMMIT of the six that succeeded */
    assert_int_equal(after.groups - before.groups, 1);
    assert_int_equal(after.writes - before.writes, 6);
    assert_int_equal(entities(), before_entities + 5);
    struct db_entity e;
    assert_int_equal(db_entity_get(db, project.id, "Dangling", &e), DB_NOT_FOUND);
    assert_int_equal(db_entity_get(db, project.id, "Old", &e), DB_OK);
    assert_int_equal(e.revision, first ? all[9].revision : all[10].revision);
    db_entity_cleanup(&e);
    assert_int_equal(db_entity_get(db, project.id, "Tex", &e), DB_OK);
    assert_int_equal(e.kind, DB_TEXTURE);
    db_entity_cleanup(&e);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM refs WHERE to_id = 999999"), 0);
}

static int
fail_commit(void *arg)
{
    (void)arg;
    return SQLITE_IOERR_FSYNC;
}

/* A COMMIT that fails fails every write of its group, keeps none of them (nor their revisions),
 * and the next write succeeds. */
static void
test_failed_commit_fails_the_group(void **state)
{
    put_now(DB_MATERIAL, "Kept");
    long long before_entities = entities();
    int64_t rev0 = project_revision();
    enum { N = 8 };
    struct writer w[N];
    memset(w, 0, sizeof w);
    for (int i = 0; i < N; i++)
        snprintf(w[i].name, sizeof w[i].name, "Lost%d", i);
    snprintf(w[N - 1].name, sizeof w[N - 1].name, "Kept");
    w[N - 1].if_revision = 12345; /* fails by itself: keeps its own answer */
    struct db_write_stats before, after;
    db_write_stats(db, &before);
    db_commit_fault = fail_commit;
    run_writers(w, N, true);
    db_commit_fault = NULL;
    db_write_stats(db, &after);
    for (int i = 0; i < N - 1; i++)
        assert_int_equal(w[i].result, DB_IO);
    assert_int_equal(w[N - 1].result, DB_PRECONDITION);
    assert_int_equal(after.failed_groups - before.failed_groups, 1);
    assert_int_equal(after.groups, before.groups);
    assert_int_equal(after.writes, before.writes);
    assert_int_equal(entities(), before_entities);
    assert_int_equal(project_revision(), rev0);
    /* the writer goes on */
    assert_int_equal(put_now(DB_MATERIAL, "After"), rev0 + 1);
    assert_int_equal(entities(), before_entities + 1);
}

/* A write that meets a full database in the middle of a group (SQLITE_FULL may take the whole
 * transaction with it): whatever SQLite undid, every write answered DB_OK is there and every
 * other one is not, nothing half; and writing goes on once there is room. */
static void
test_full_database_leaves_no_half_group(void **state)
{
    enum { N = 8, BIG = 2 * 1024 * 1024 };
    char *big = malloc(BIG + 32);
    assert_non_null(big);
    int len = snprintf(big, 32, "{\"Extensions\":{\"x\":\"");
    memset(big + len, 'a', BIG);
    strcpy(big + len + BIG, "\"}}");
    struct writer w[N];
    memset(w, 0, sizeof w);
    for (int i = 0; i < N; i++)
        snprintf(w[i].name, sizeof w[i].name, "Full%d", i);
    w[3].doc = big;
    long long pages = dt_query_int(db, "PRAGMA page_count");
    char sql[96];
    snprintf(sql, sizeof sql, "PRAGMA max_page_count = %lld", pages + 64);
    run_writers_after(w, N, true, sql);
    assert_int_equal(w[3].result, DB_FULL);
    int ok = 0;
    for (int i = 0; i < N; i++) {
        struct db_entity e;
        enum db_result r = db_entity_get(db, project.id, w[i].name, &e);
        if (w[i].result == DB_OK) {
            assert_int_equal(r, DB_OK);
            assert_int_equal(e.revision, w[i].revision);
            db_entity_cleanup(&e);
            ok++;
        } else {
            assert_int_equal(r, DB_NOT_FOUND);
        }
    }
    assert_int_equal(entities(), ok);
    print_message("%d of %d writes committed around the one that met a full database\n", ok, N - 1);
    /* room again: the writer goes on */
    struct dbc *conn = db_writer_lock(db);
    assert_int_equal(dbc_exec(conn, "PRAGMA max_page_count = 1073741823", NULL, NULL, NULL),
                     SQLITE_OK);
    db_writer_unlock(db);
    put_now(DB_MATERIAL, "Room");
    assert_int_equal(entities(), ok + 1);
    free(big);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_writes_at_once_share_one_commit, setup, teardown),
        cmocka_unit_test_setup_teardown(test_many_writers_lose_nothing, setup, teardown),
        cmocka_unit_test_setup_teardown(test_failing_writes_fail_alone, setup, teardown),
        cmocka_unit_test_setup_teardown(test_failed_commit_fails_the_group, setup, teardown),
        cmocka_unit_test_setup_teardown(test_full_database_leaves_no_half_group, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
