/*
 * test_dbq_pg: db/dbq.h on the PostgreSQL of scripts/test-postgres.sh (label pg). A statement
 * prepared for one use (dbq_prepare_v2, then dbq_finalize) leaves nothing on the server
 * session: a long-running node that finalizes thousands of them (an upload's blob row, every
 * search) keeps as many server-side statements as it keeps in its cache, not one more per
 * request. Two such statements in use at once, and a plain dbc_exec between their steps, still
 * give each its own answer. And a write on PostgreSQL whose reference dangles (a deferred
 * foreign key, checked when the write ends) is refused as DB_DANGLING and leaves nothing, while
 * the writes before and after it are kept.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include <cmocka.h>

#include "db.h"
#include "db_internal.h"
#include "db_store.h"
#include "db_test.h"
#include "dbq.h"
#include "env_file.h"

static struct dbc *
open_or_fail(void)
{
    struct dbc *c = NULL;
    char err[256] = "";
    if (dbc_open_pg(getenv("IDMATD_DATABASE"), &c, err, sizeof err) != SQLITE_OK)
        fail_msg("dbc_open_pg: %s", err);
    return c;
}

/* The named prepared statements of c's session (pg_prepared_statements; the unnamed one, which
 * the next one-off statement replaces, aside), through count, a kept statement that counts
 * itself. */
static int64_t
server_statements(struct dbq *count)
{
    assert_int_equal(dbq_step(count), SQLITE_ROW);
    int64_t n = dbq_column_int64(count, 0);
    dbq_reset(count);
    return n;
}

/* ?1 + ?2 through a statement prepared for this one use. */
static int64_t
sum_once(struct dbc *c, int64_t a, int64_t b)
{
    struct dbq *st = NULL;
    assert_int_equal(dbq_prepare_v2(c, "SELECT ?1 + ?2", -1, &st, NULL), SQLITE_OK);
    dbq_bind_int64(st, 1, a);
    dbq_bind_int64(st, 2, b);
    assert_int_equal(dbq_step(st), SQLITE_ROW);
    int64_t v = dbq_column_int64(st, 0);
    assert_int_equal(dbq_step(st), SQLITE_DONE);
    dbq_finalize(st);
    return v;
}

static void
test_finalized_statements_leave_nothing_on_the_server(void **state)
{
    (void)state;
    struct dbc *c = open_or_fail();
    struct dbq *count = NULL;
    assert_int_equal(
        dbq_prepare_kept(c, "SELECT count(*) FROM pg_prepared_statements WHERE name <> ''", &count),
        SQLITE_OK);
    int64_t before = server_statements(count);
    for (int i = 0; i < 200; i++)
        assert_int_equal(sum_once(c, i, 1000), i + 1000);
    assert_int_equal(server_statements(count), before);
    dbc_close(c);
}

static void
test_one_off_statements_in_turn_keep_their_own_answers(void **state)
{
    (void)state;
    struct dbc *c = open_or_fail();
    struct dbq *add = NULL, *mul = NULL;
    assert_int_equal(dbq_prepare_v2(c, "SELECT ?1 + 1", -1, &add, NULL), SQLITE_OK);
    assert_int_equal(dbq_prepare_v2(c, "SELECT ?1 * 10", -1, &mul, NULL), SQLITE_OK);
    for (int i = 0; i < 5; i++) {
        dbq_bind_int64(add, 1, i);
        assert_int_equal(dbq_step(add), SQLITE_ROW);
        assert_int_equal(dbq_column_int64(add, 0), i + 1);
        dbq_reset(add);
        /* a plain statement between two executions */
        assert_int_equal(dbc_exec(c, "SELECT 1", NULL, NULL, NULL), SQLITE_OK);
        dbq_bind_int64(mul, 1, i);
        assert_int_equal(dbq_step(mul), SQLITE_ROW);
        assert_int_equal(dbq_column_int64(mul, 0), i * 10);
        dbq_reset(mul);
    }
    /* inside a transaction, and after one that failed and rolled back */
    assert_int_equal(dbc_exec(c, "BEGIN", NULL, NULL, NULL), SQLITE_OK);
    dbq_bind_int64(add, 1, 41);
    assert_int_equal(dbq_step(add), SQLITE_ROW);
    assert_int_equal(dbq_column_int64(add, 0), 42);
    dbq_reset(add);
    assert_int_not_equal(dbc_exec(c, "SELECT 1 / 0", NULL, NULL, NULL), SQLITE_OK);
    assert_int_equal(dbc_exec(c, "ROLLBACK", NULL, NULL, NULL), SQLITE_OK);
    dbq_bind_int64(mul, 1, 7);
    assert_int_equal(dbq_step(mul), SQLITE_ROW);
    assert_int_equal(dbq_column_int64(mul, 0), 70);
    dbq_finalize(add);
    dbq_finalize(mul);
    dbc_close(c);
}

/* A raw statement as a write of its own (db_write_begin .. db_write_end). */
static enum db_result
raw_write(struct db *db, const char *sql)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    return db_write_end(db, w, db_exec(w, sql));
}

static void
test_dangling_reference_is_refused_and_undone(void **state)
{
    (void)state;
    char dir[64], err[256] = "", name[64], sql[512];
    assert_int_equal(dt_make_dir(dir, sizeof dir, "idmat-dbq-pg"), 0);
    struct db_options options = {.database = getenv("IDMATD_DATABASE")};
    struct db *db = NULL;
    if (db_open(dir, &options, &db, err, sizeof err) != DB_OK)
        fail_msg("db_open: %s", err);
    snprintf(name, sizeof name, "dangling%ld", (long)getpid());
    struct db_project p;
    assert_int_equal(db_project_create(db, name, "", false, &p), DB_OK);
    struct db_entity e;
    bool created;
    struct db_conflict c;
    assert_int_equal(
        db_entity_put(db, p.id, DB_MATERIAL, "Before", "{}", NULL, NULL, 0, 0, &e, &created, &c),
        DB_OK);
    db_entity_cleanup(&e);
    snprintf(sql, sizeof sql,
             "INSERT INTO refs (project_id, from_id, role, to_id) SELECT %lld, id, 'NormalMap', "
             "999999999 FROM entities WHERE project_id = %lld AND name = 'Before'",
             (long long)p.id, (long long)p.id);
    assert_int_equal(raw_write(db, sql), DB_DANGLING);
    assert_int_equal(
        db_entity_put(db, p.id, DB_MATERIAL, "After", "{}", NULL, NULL, 0, 0, &e, &created, &c),
        DB_OK);
    db_entity_cleanup(&e);
    snprintf(sql, sizeof sql, "SELECT count(*) FROM refs WHERE project_id = %lld", (long long)p.id);
    assert_int_equal(dt_query_int(db, sql), 0); /* the dangling row is gone */
    snprintf(sql, sizeof sql, "SELECT count(*) FROM entities WHERE project_id = %lld",
             (long long)p.id);
    assert_int_equal(dt_query_int(db, sql), 2); /* Before and After */
    assert_int_equal(db_project_delete(db, name, 0), DB_OK);
    db_project_cleanup(&p);
    db_close(&db);
    dt_remove_dir(dir);
}

int
main(void)
{
    const char *env = getenv("IDMAT_PG_ENV");
    if (env == NULL || env_file_load(env) < 1 || getenv("IDMATD_DATABASE") == NULL) {
        fprintf(stderr, "test_dbq_pg: no PostgreSQL environment at %s\n", env ? env : "(unset)");
        return 1;
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_finalized_statements_leave_nothing_on_the_server),
        cmocka_unit_test(test_one_off_statements_in_turn_keep_their_own_answers),
        cmocka_unit_test(test_dangling_reference_is_refused_and_undone),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
