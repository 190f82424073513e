/* db_open(): settings of the connection, migrations applied once, in order, atomically, and
 * refusal of a newer schema. White-box where it must look inside (db_internal.h). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "db_internal.h"
#include "db_test.h"

static char dir[64];

static int
setup(void **state)
{
    return dt_make_dir(dir, sizeof dir, "idmat-dbtest");
}

static int
teardown(void **state)
{
    return dt_remove_dir(dir);
}

static void
test_embedded_schema_and_settings(void **state)
{
    struct db *db = NULL;
    char err[256];
    assert_int_equal(db_open(dir, NULL, &db, err, sizeof err), DB_OK);
    assert_int_equal(db_schema_version(db), (int)db_embedded_migrations_count);
    assert_int_equal(dt_query_int(db, "PRAGMA user_version"),
                     (long long)db_embedded_migrations_count);
    char buf[32];
    assert_string_equal(dt_query_text(db, "PRAGMA journal_mode", buf, sizeof buf), "wal");
    assert_int_equal(dt_query_int(db, "PRAGMA synchronous"), 2); /* FULL */
    assert_int_equal(dt_query_int(db, "PRAGMA foreign_keys"), 1);
    const char *tables[] = {"projects", "entities",    "refs",  "blobs",
                            "images",   "derivatives", "tokens"};
    for (size_t i = 0; i < sizeof tables / sizeof tables[0]; i++) {
        char sql[128];
        snprintf(sql, sizeof sql, "SELECT count(*) FROM sqlite_schema WHERE name = '%s'",
                 tables[i]);
        if (dt_query_int(db, sql) != 1)
            fail_msg("table %s missing", tables[i]);
    }
    assert_int_equal(db_ping(db), DB_OK);
    db_close(&db);
    assert_null(db);
}

/* R-NAME-2 is the schema's job: two entities of a project may not differ only in case, whatever
 * their kinds; other projects are independent. */
static void
test_schema_enforces_case_insensitive_uniqueness(void **state)
{
    struct db *db = NULL;
    char err[256];
    assert_int_equal(db_open(dir, NULL, &db, err, sizeof err), DB_OK);
    struct dbc *w = db_writer_lock(db);
    assert_int_equal(dbc_exec(w,
                              "INSERT INTO projects (id, name, created_at, updated_at) "
                              "VALUES (1, 'acme', 0, 0), (2, 'other', 0, 0);"
                              "INSERT INTO entities (project_id, kind, name, doc, created_at, "
                              "updated_at) VALUES (1, 'material', 'Oak', '{}', 0, 0);",
                              NULL, NULL, NULL),
                     SQLITE_OK);
    int rc = dbc_exec(w,
                      "INSERT INTO entities (project_id, kind, name, doc, created_at, "
                      "updated_at) VALUES (1, 'texture', 'oak', '{}', 0, 0)",
                      NULL, NULL, NULL);
    assert_int_equal(db_result_of(rc), DB_CONFLICT);
    rc = dbc_exec(w,
                  "INSERT INTO entities (project_id, kind, name, doc, created_at, updated_at) "
                  "VALUES (2, 'texture', 'OAK', '{}', 0, 0)",
                  NULL, NULL, NULL);
    assert_int_equal(rc, SQLITE_OK);
    /* a project name is unique case-insensitively too */
    rc = dbc_exec(w, "INSERT INTO projects (name, created_at, updated_at) VALUES ('ACME',0,0)",
                  NULL, NULL, NULL);
    assert_int_equal(db_result_of(rc), DB_CONFLICT);
    db_writer_unlock(db);
    db_close(&db);
}

/* A reference must stay inside its project, and the referenced entity cannot go while the
 * reference exists; deleting the project removes both at once. */
static void
test_schema_enforces_closure(void **state)
{
    struct db *db = NULL;
    char err[256];
    assert_int_equal(db_open(dir, NULL, &db, err, sizeof err), DB_OK);
    struct dbc *w = db_writer_lock(db);
    assert_int_equal(
        dbc_exec(w,
                 "INSERT INTO projects (id, name, created_at, updated_at) VALUES (1, 'a', 0, "
                 "0), (2, 'b', 0, 0);"
                 "INSERT INTO entities (id, project_id, kind, name, doc, created_at, "
                 "updated_at) VALUES (10, 1, 'material', 'M', '{}', 0, 0), (11, 1, "
                 "'texture', 'T', '{}', 0, 0), (20, 2, 'texture', 'T', '{}', 0, 0);"
                 "INSERT INTO refs (project_id, from_id, role, to_id) VALUES (1, 10, "
                 "'DiffuseMap', 11);",
                 NULL, NULL, NULL),
        SQLITE_OK);
    /* into another project: refused at commit */
    int rc = dbc_exec(w,
                      "INSERT INTO refs (project_id, from_id, role, to_id) "
                      "VALUES (1, 10, 'NormalMap', 20)",
                      NULL, NULL, NULL);
    assert_int_equal(db_result_of(rc), DB_CONFLICT);
    /* deleting what is referenced: refused */
    rc = dbc_exec(w, "DELETE FROM entities WHERE id = 11", NULL, NULL, NULL);
    assert_int_equal(db_result_of(rc), DB_CONFLICT);
    /* deleting the project: everything goes */
    assert_int_equal(dbc_exec(w, "DELETE FROM projects WHERE id = 1", NULL, NULL, NULL), SQLITE_OK);
    db_writer_unlock(db);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM entities WHERE project_id = 1"), 0);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM refs"), 0);
    db_close(&db);
}

static const struct db_migration three[] = {
    {1, "create", "CREATE TABLE t (x INTEGER);"},
    {2, "fill", "INSERT INTO t VALUES (1);"},
    {3, "more", "INSERT INTO t VALUES (2);"},
};

static void
test_migrations_once_in_order(void **state)
{
    struct db_options opt = {.migrations = three, .n_migrations = 2};
    struct db *db = NULL;
    char err[256];
    assert_int_equal(db_open(dir, &opt, &db, err, sizeof err), DB_OK);
    assert_int_equal(db_schema_version(db), 2);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM t"), 1);
    db_close(&db);

    /* reopening applies nothing again */
    assert_int_equal(db_open(dir, &opt, &db, err, sizeof err), DB_OK);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM t"), 1);
    db_close(&db);

    /* a newer binary applies only what is new */
    opt.n_migrations = 3;
    assert_int_equal(db_open(dir, &opt, &db, err, sizeof err), DB_OK);
    assert_int_equal(db_schema_version(db), 3);
    assert_int_equal(dt_query_int(db, "SELECT sum(x) FROM t"), 3);
    db_close(&db);

    /* an older binary refuses the newer database */
    opt.n_migrations = 2;
    assert_int_equal(db_open(dir, &opt, &db, err, sizeof err), DB_TOO_NEW);
    assert_null(db);
    assert_non_null(strstr(err, "newer"));
    assert_non_null(strstr(err, "version 3"));
}

static void
test_failed_migration_leaves_nothing(void **state)
{
    static const struct db_migration broken[] = {
        {1, "create", "CREATE TABLE t (x INTEGER);"},
        {2, "half", "INSERT INTO t VALUES (1); INSERT INTO no_such_table VALUES (2);"},
    };
    struct db_options opt = {.migrations = broken, .n_migrations = 2};
    struct db *db = NULL;
    char err[256];
    assert_int_not_equal(db_open(dir, &opt, &db, err, sizeof err), DB_OK);
    assert_null(db);
    assert_non_null(strstr(err, "0002_half"));

    /* version 1 stays applied, nothing of version 2 is */
    opt.n_migrations = 1;
    assert_int_equal(db_open(dir, &opt, &db, err, sizeof err), DB_OK);
    assert_int_equal(db_schema_version(db), 1);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM t"), 0);
    db_close(&db);
}

static void
test_missing_data_dir(void **state)
{
    struct db *db = NULL;
    char err[256];
    assert_int_equal(db_open("/nonexistent/idmat", NULL, &db, err, sizeof err), DB_IO);
    assert_null(db);
    assert_non_null(strstr(err, "/nonexistent/idmat"));
}

static void
test_readers_are_separate_connections(void **state)
{
    struct db *db = NULL;
    char err[256];
    assert_int_equal(db_open(dir, NULL, &db, err, sizeof err), DB_OK);
    enum db_result r;
    struct dbc *a = db_reader_acquire(db, &r);
    struct dbc *b = db_reader_acquire(db, &r);
    assert_non_null(a);
    assert_non_null(b);
    assert_ptr_not_equal(a, b);
    db_reader_release(db, a);
    struct dbc *c = db_reader_acquire(db, &r);
    assert_ptr_equal(c, a); /* the pool hands back an idle connection */
    db_reader_release(db, b);
    db_reader_release(db, c);
    db_close(&db);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_embedded_schema_and_settings, setup, teardown),
        cmocka_unit_test_setup_teardown(test_schema_enforces_case_insensitive_uniqueness, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_schema_enforces_closure, setup, teardown),
        cmocka_unit_test_setup_teardown(test_migrations_once_in_order, setup, teardown),
        cmocka_unit_test_setup_teardown(test_failed_migration_leaves_nothing, setup, teardown),
        cmocka_unit_test_setup_teardown(test_missing_data_dir, setup, teardown),
        cmocka_unit_test_setup_teardown(test_readers_are_separate_connections, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
