/*
 * test_pg: the throwaway PostgreSQL of scripts/test-postgres.sh (label pg) is what the
 * PostgreSQL backend will be tested on: reachable through libpq at the URL the script prints,
 * version 15, writable (a table, a parameterised insert, a transaction that rolls back), and a
 * database that is not there is a clear connection error, not a hang. And the PostgreSQL
 * migrations (migrations/postgres/, IDMAT_PG_MIGRATIONS), one per SQLite migration
 * (IDMAT_MIGRATIONS) of the same name, apply in order, each in a transaction, to a fresh
 * database, and keep the rules a user would notice: names unique across the four kinds per
 * project whatever their case, references that cannot dangle, token scopes, the change feed,
 * the documents' byte count, the full-text search and the leases of 0008.
 */
#include <dirent.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>
#include <libpq-fe.h>

#include "env_file.h"

static PGconn *
connect_or_fail(const char *url)
{
    PGconn *c = PQconnectdb(url);
    if (PQstatus(c) != CONNECTION_OK) {
        fail_msg("connecting to %s: %s", url, PQerrorMessage(c));
    }
    return c;
}

static void
exec_ok(PGconn *c, const char *sql, ExecStatusType want)
{
    PGresult *r = PQexec(c, sql);
    if (PQresultStatus(r) != want) {
        fail_msg("%s: %s", sql, PQerrorMessage(c));
    }
    PQclear(r);
}

static void
test_connect_write_read(void **state)
{
    const char *url = getenv("IDMATD_DATABASE");
    assert_non_null(url);
    PGconn *c = connect_or_fail(url);
    assert_true(PQserverVersion(c) >= 150000);

    exec_ok(c, "DROP TABLE IF EXISTS pg_smoke", PGRES_COMMAND_OK);
    exec_ok(c, "CREATE TABLE pg_smoke (name text PRIMARY KEY, n integer NOT NULL)",
            PGRES_COMMAND_OK);
    const char *params[2] = {"Oak'; DROP TABLE pg_smoke; --", "42"};
    PGresult *r = PQexecParams(c, "INSERT INTO pg_smoke VALUES ($1, $2::integer)", 2, NULL, params,
                               NULL, NULL, 0);
    assert_int_equal(PQresultStatus(r), PGRES_COMMAND_OK);
    PQclear(r);

    /* A rolled-back insert leaves nothing behind. */
    exec_ok(c, "BEGIN", PGRES_COMMAND_OK);
    exec_ok(c, "INSERT INTO pg_smoke VALUES ('Beech', 7)", PGRES_COMMAND_OK);
    exec_ok(c, "ROLLBACK", PGRES_COMMAND_OK);

    r = PQexec(c, "SELECT name, n FROM pg_smoke ORDER BY name");
    assert_int_equal(PQresultStatus(r), PGRES_TUPLES_OK);
    assert_int_equal(PQntuples(r), 1);
    assert_string_equal(PQgetvalue(r, 0, 0), params[0]);
    assert_string_equal(PQgetvalue(r, 0, 1), "42");
    PQclear(r);
    exec_ok(c, "DROP TABLE pg_smoke", PGRES_COMMAND_OK);
    PQfinish(c);
}

/* The library's URL with another database name; returns a static buffer. */
static const char *
url_of_database(const char *name)
{
    static char buf[1024];
    const char *url = getenv("IDMATD_DATABASE");
    const char *q = url != NULL ? strchr(url, '?') : NULL;
    if (q == NULL) {
        fail_msg("IDMATD_DATABASE is not a postgresql:///db?host=... URL: %s", url);
    }
    snprintf(buf, sizeof(buf), "postgresql:///%s%s", name, q);
    return buf;
}

static int
is_sql(const struct dirent *d)
{
    size_t n = strlen(d->d_name);
    return n > 4 && strcmp(d->d_name + n - 4, ".sql") == 0;
}

/* The *.sql names of dir in order, and their number in *n; free each and the array. */
static struct dirent **
sql_files(const char *dir, int *n)
{
    struct dirent **names = NULL;
    *n = scandir(dir, &names, is_sql, alphasort);
    if (*n < 1) {
        fail_msg("no migrations in %s", dir);
    }
    return names;
}

static char *
read_file(const char *dir, const char *name)
{
    char path[1024];
    snprintf(path, sizeof(path), "%s/%s", dir, name);
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fail_msg("cannot open %s", path);
    }
    fseek(f, 0, SEEK_END);
    long len = ftell(f);
    rewind(f);
    char *text = malloc((size_t)len + 1);
    assert_non_null(text);
    assert_int_equal(fread(text, 1, (size_t)len, f), (size_t)len);
    text[len] = '\0';
    fclose(f);
    return text;
}

#define MIG_DB "idmat_pg_migrations"

/* The fixture's own database, quiet about the drops of what is not there. */
static PGconn *
connect_admin(void)
{
    PGconn *c = connect_or_fail(getenv("IDMATD_DATABASE"));
    exec_ok(c, "SET client_min_messages = warning", PGRES_COMMAND_OK);
    return c;
}

/* Makes the database MIG_DB anew and applies every PostgreSQL migration to it in order, each
 * in a transaction of its own; *state is the connection to it. */
static int
migrated_setup(void **state)
{
    PGconn *admin = connect_admin();
    exec_ok(admin, "DROP DATABASE IF EXISTS " MIG_DB " WITH (FORCE)", PGRES_COMMAND_OK);
    exec_ok(admin, "CREATE DATABASE " MIG_DB, PGRES_COMMAND_OK);
    PQfinish(admin);

    PGconn *c = connect_or_fail(url_of_database(MIG_DB));
    exec_ok(c, "SET client_min_messages = warning", PGRES_COMMAND_OK);
    const char *dir = getenv("IDMAT_PG_MIGRATIONS");
    assert_non_null(dir);
    int n;
    struct dirent **names = sql_files(dir, &n);
    for (int i = 0; i < n; i++) {
        char *sql = read_file(dir, names[i]->d_name);
        exec_ok(c, "BEGIN", PGRES_COMMAND_OK);
        PGresult *r = PQexec(c, sql);
        if (PQresultStatus(r) != PGRES_COMMAND_OK && PQresultStatus(r) != PGRES_TUPLES_OK) {
            fail_msg("%s: %s", names[i]->d_name, PQerrorMessage(c));
        }
        PQclear(r);
        exec_ok(c, "COMMIT", PGRES_COMMAND_OK);
        free(sql);
        free(names[i]);
    }
    free(names);
    *state = c;
    return 0;
}

static int
migrated_teardown(void **state)
{
    PQfinish(*state);
    PGconn *admin = connect_admin();
    exec_ok(admin, "DROP DATABASE IF EXISTS " MIG_DB " WITH (FORCE)", PGRES_COMMAND_OK);
    PQfinish(admin);
    return 0;
}

/* Runs sql (an INSERT, a COMMIT ...) and checks that it fails with SQLSTATE want. */
static void
refused(PGconn *c, const char *sql, const char *want)
{
    PGresult *r = PQexec(c, sql);
    const char *got = PQresultErrorField(r, PG_DIAG_SQLSTATE);
    if (PQresultStatus(r) != PGRES_FATAL_ERROR || got == NULL || strcmp(got, want) != 0) {
        fail_msg("%s: wanted SQLSTATE %s, got %s (%s)", sql, want, got ? got : "success",
                 PQresultErrorMessage(r));
    }
    PQclear(r);
}

/* The first column of the first row of a query that must give one row. */
static char *
one_value(PGconn *c, const char *sql)
{
    static char buf[256];
    PGresult *r = PQexec(c, sql);
    if (PQresultStatus(r) != PGRES_TUPLES_OK || PQntuples(r) != 1) {
        fail_msg("%s: wanted one row, got %d (%s)", sql, PQntuples(r), PQerrorMessage(c));
    }
    snprintf(buf, sizeof(buf), "%s", PQgetvalue(r, 0, 0));
    PQclear(r);
    return buf;
}

/* Two projects a (id 1) and b (id 2), the material a/Oak (id 10), the texture a/Bark (11). */
static void
two_projects(PGconn *c)
{
    exec_ok(c,
            "INSERT INTO projects (id, name, created_at, updated_at) "
            "VALUES (1, 'a', 0, 0), (2, 'b', 0, 0)",
            PGRES_COMMAND_OK);
    exec_ok(c,
            "INSERT INTO entities (id, project_id, kind, name, doc, created_at, updated_at) "
            "VALUES (10, 1, 'material', 'Oak', '{\"Name\":\"Oak\"}', 0, 0), "
            "(11, 1, 'texture', 'Bark', '{\"Name\":\"Bark\"}', 0, 0)",
            PGRES_COMMAND_OK);
}

/* Every SQLite migration has its PostgreSQL namesake, and the other way round. */
static void
test_migrations_pair_up(void **state)
{
    int n, m;
    struct dirent **lite = sql_files(getenv("IDMAT_MIGRATIONS"), &n);
    struct dirent **pg = sql_files(getenv("IDMAT_PG_MIGRATIONS"), &m);
    assert_int_equal(n, m);
    for (int i = 0; i < n; i++) {
        assert_string_equal(lite[i]->d_name, pg[i]->d_name);
        free(lite[i]);
        free(pg[i]);
    }
    free(lite);
    free(pg);
}

/* R-NAME-2: "Oak" and "oak" of two kinds clash in one project, not in two. */
static void
test_names_unique_across_kinds_ignoring_case(void **state)
{
    PGconn *c = *state;
    two_projects(c);
    refused(c,
            "INSERT INTO entities (id, project_id, kind, name, doc, created_at, updated_at) "
            "VALUES (12, 1, 'texture', 'oak', '{}', 0, 0)",
            "23505");
    refused(c,
            "INSERT INTO entities (id, project_id, kind, name, doc, created_at, updated_at) "
            "VALUES (13, 1, 'mapping', 'OAK', '{}', 0, 0)",
            "23505");
    exec_ok(c,
            "INSERT INTO entities (id, project_id, kind, name, doc, created_at, updated_at) "
            "VALUES (14, 2, 'texture', 'oak', '{}', 0, 0)",
            PGRES_COMMAND_OK);
    assert_string_equal(one_value(c, "SELECT count(*) FROM entities WHERE lower(name) = 'oak'"),
                        "2");
    refused(c, "INSERT INTO projects (id, name, created_at, updated_at) VALUES (3, 'A', 0, 0)",
            "23505");
}

/* R-ENT-2: a reference to a missing entity or into another project fails at COMMIT, and so
 * does deleting what is referenced; deleting both ends in one transaction does not. */
static void
test_references_cannot_dangle(void **state)
{
    PGconn *c = *state;
    two_projects(c);
    exec_ok(c, "BEGIN", PGRES_COMMAND_OK);
    exec_ok(c, "INSERT INTO refs VALUES (1, 10, 'DiffuseMap', 999)", PGRES_COMMAND_OK);
    refused(c, "COMMIT", "23503");
    exec_ok(c,
            "INSERT INTO entities (id, project_id, kind, name, doc, created_at, updated_at) "
            "VALUES (20, 2, 'texture', 'Bark', '{}', 0, 0)",
            PGRES_COMMAND_OK);
    refused(c, "INSERT INTO refs VALUES (1, 10, 'DiffuseMap', 20)", "23503");

    exec_ok(c, "INSERT INTO refs VALUES (1, 10, 'DiffuseMap', 11)", PGRES_COMMAND_OK);
    exec_ok(c, "BEGIN", PGRES_COMMAND_OK);
    exec_ok(c, "DELETE FROM entities WHERE id = 11", PGRES_COMMAND_OK);
    refused(c, "COMMIT", "23503");
    assert_string_equal(one_value(c, "SELECT count(*) FROM entities WHERE id = 11"), "1");

    /* The target first: a RESTRICT (checked at once) would refuse this. */
    exec_ok(c, "BEGIN", PGRES_COMMAND_OK);
    exec_ok(c, "DELETE FROM entities WHERE id = 11", PGRES_COMMAND_OK);
    exec_ok(c, "DELETE FROM entities WHERE id = 10", PGRES_COMMAND_OK);
    exec_ok(c, "COMMIT", PGRES_COMMAND_OK);
    assert_string_equal(one_value(c, "SELECT count(*) FROM refs"), "0");
}

/* 0007: the metrics scope exists and names no project; an unknown scope is refused. */
static void
test_token_scopes(void **state)
{
    PGconn *c = *state;
    two_projects(c);
    refused(c,
            "INSERT INTO tokens (hash, scope, created_at) "
            "VALUES (sha256('t1'), 'owner', 0)",
            "23514");
    refused(c,
            "INSERT INTO tokens (hash, scope, project_id, created_at) "
            "VALUES (sha256('t2'), 'metrics', 1, 0)",
            "23514");
    refused(c, "INSERT INTO tokens (hash, scope, created_at) VALUES ('short', 'read', 0)", "23514");
    exec_ok(c,
            "INSERT INTO tokens (hash, scope, created_at) VALUES (sha256('t3'), 'metrics', 0), "
            "(sha256('t4'), 'read', 0)",
            PGRES_COMMAND_OK);
    exec_ok(c,
            "INSERT INTO tokens (hash, scope, project_id, created_at) "
            "VALUES (sha256('t5'), 'write', 1, 0)",
            PGRES_COMMAND_OK);
    assert_string_equal(one_value(c, "SELECT string_agg(scope, ',' ORDER BY id) FROM tokens"),
                        "metrics,read,write");
}

/* 0004 and 0005: a project's document bytes follow its entities; every write leaves one row
 * per thing in the change log, a deletion a tombstone at the project's revision. */
static void
test_change_feed_and_bytes(void **state)
{
    PGconn *c = *state;
    two_projects(c);
    /* {"Name":"Oak"} and {"Name":"Bark"}: 14 + 15 bytes. */
    assert_string_equal(one_value(c, "SELECT doc_bytes + (SELECT coalesce(sum(delta), 0) FROM "
                                     "project_bytes_delta WHERE project_id = 1) FROM projects "
                                     "WHERE id = 1"),
                        "29");
    assert_string_equal(one_value(c, "SELECT string_agg(name || ':' || op, ',' ORDER BY name) "
                                     "FROM changes WHERE project_id = 1"),
                        "Bark:created,Oak:created");
    exec_ok(c, "INSERT INTO blobs VALUES (repeat('a', 64), 1, 0)", PGRES_COMMAND_OK);
    exec_ok(c,
            "INSERT INTO images (entity_id, map, res, file_name, format, sha256, bytes, width, "
            "height, channels, created_at) VALUES (11, 'diffuse', 'std', 'diffuse_std.jpg', "
            "'jpeg', repeat('a', 64), 1, 1, 1, 3, 0)",
            PGRES_COMMAND_OK);
    /* The same map under another file name: the old file's deletion, the new one's creation. */
    exec_ok(c, "UPDATE images SET file_name = 'diffuse_std.png', format = 'png'", PGRES_COMMAND_OK);
    /* A file deleted by itself: its row becomes a tombstone. */
    exec_ok(c,
            "INSERT INTO images (entity_id, map, res, file_name, format, sha256, bytes, width, "
            "height, channels, created_at) VALUES (11, 'normal', 'std', 'normal_std.png', "
            "'png', repeat('a', 64), 1, 1, 1, 3, 0)",
            PGRES_COMMAND_OK);
    exec_ok(c, "DELETE FROM images WHERE map = 'normal'", PGRES_COMMAND_OK);
    assert_string_equal(one_value(c, "SELECT string_agg(op, ',') FROM changes "
                                     "WHERE file = 'normal_std.png'"),
                        "deleted");
    exec_ok(c, "UPDATE projects SET revision = 2 WHERE id = 1", PGRES_COMMAND_OK);
    exec_ok(c, "UPDATE entities SET revision = 2, doc = '{}' WHERE id = 10", PGRES_COMMAND_OK);
    /* Not a change: the revision stays. */
    exec_ok(c, "UPDATE entities SET revision = 2, updated_at = 99 WHERE id = 10", PGRES_COMMAND_OK);
    assert_string_equal(one_value(c, "SELECT at FROM changes WHERE name = 'Oak'"), "0");
    exec_ok(c, "UPDATE projects SET revision = 3 WHERE id = 1", PGRES_COMMAND_OK);
    exec_ok(c, "DELETE FROM entities WHERE id = 11", PGRES_COMMAND_OK);
    assert_string_equal(one_value(c, "SELECT doc_bytes + (SELECT coalesce(sum(delta), 0) FROM "
                                     "project_bytes_delta WHERE project_id = 1) FROM projects "
                                     "WHERE id = 1"),
                        "2");
    assert_string_equal(
        one_value(c, "SELECT string_agg(name || '/' || file || ':' || op || '@' || revision, ',' "
                     "ORDER BY name, file) FROM changes WHERE project_id = 1"),
        "Bark/:deleted@3,Bark/diffuse_std.jpg:deleted@1,Bark/diffuse_std.png:deleted@3,"
        "Bark/normal_std.png:deleted@1,Oak/:replaced@2");
    /* A project's own deletion writes no tombstones. */
    exec_ok(c, "DELETE FROM projects WHERE id = 1", PGRES_COMMAND_OK);
    assert_string_equal(one_value(c, "SELECT count(*) FROM changes WHERE op = 'deleted'"), "4");
}

/* 0006: a material is found by a word of its document's name, whatever its case or accents,
 * by a prefix, and by its project's title, through the GIN index; other words find nothing. */
static void
test_full_text_search(void **state)
{
    PGconn *c = *state;
    two_projects(c);
    exec_ok(c,
            "INSERT INTO entities (id, project_id, kind, name, doc, created_at, updated_at) "
            "VALUES (12, 1, 'material', 'WeatheredOak_2', "
            "'{\"Name\":\"WeatheredOak_2\"}', 0, 0)",
            PGRES_COMMAND_OK);
    /* The words as the server splits them (db_search_facts_fn): camelCase, letters, digits. */
    exec_ok(c,
            "INSERT INTO material_words (entity_id, words, project) "
            "VALUES (12, 'Weathered Oak_2', 'a Scierie Côté-Jardin-7 Bois/Pierre'), "
            "(10, 'Oak', 'a')",
            PGRES_COMMAND_OK);
    static const struct {
        const char *query, *hits;
    } cases[] = {
        {"weathered", "12"},     {"WEATH:*", "12"}, {"oak", "10,12"}, {"oak & weathered", "12"},
        {"cote & jardin", "12"}, {"2", "12"},       {"7", "12"},      {"pierre", "12"},
        {"walnut", ""},
    };
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
        const char *params[1] = {cases[i].query};
        PGresult *r = PQexecParams(c,
                                   "SELECT coalesce(string_agg(entity_id::text, ',' ORDER BY "
                                   "entity_id), '') FROM material_words "
                                   "WHERE tsv @@ to_tsquery('idmat_words', $1)",
                                   1, NULL, params, NULL, NULL, 0);
        assert_int_equal(PQresultStatus(r), PGRES_TUPLES_OK);
        if (strcmp(PQgetvalue(r, 0, 0), cases[i].hits) != 0) {
            fail_msg("%s: wanted [%s], got [%s]", cases[i].query, cases[i].hits,
                     PQgetvalue(r, 0, 0));
        }
        PQclear(r);
    }
    /* The words go with their material. */
    exec_ok(c, "DELETE FROM entities WHERE id = 12", PGRES_COMMAND_OK);
    assert_string_equal(one_value(c, "SELECT count(*) FROM material_words"), "1");

    exec_ok(c, "SET enable_seqscan = off", PGRES_COMMAND_OK);
    PGresult *r = PQexec(c, "EXPLAIN SELECT entity_id FROM material_words "
                            "WHERE tsv @@ to_tsquery('idmat_words', 'oak')");
    assert_int_equal(PQresultStatus(r), PGRES_TUPLES_OK);
    int indexed = 0;
    for (int i = 0; i < PQntuples(r); i++) {
        indexed |= strstr(PQgetvalue(r, i, 0), "material_words_tsv") != NULL;
    }
    PQclear(r);
    assert_true(indexed);
}

static void
test_missing_database_is_an_error(void **state)
{
    const char *url = getenv("IDMATD_DATABASE");
    assert_non_null(url);
    const char *q = strchr(url, '?');
    assert_non_null(q);
    char bad[1024];
    snprintf(bad, sizeof(bad), "postgresql:///no_such_database%s&connect_timeout=5", q);
    PGconn *c = PQconnectdb(bad);
    assert_int_equal(PQstatus(c), CONNECTION_BAD);
    assert_non_null(strstr(PQerrorMessage(c), "no_such_database"));
    PQfinish(c);
}

/* 0008: the statement db/lease.c acquires and renews a lease with on PostgreSQL, by the
 * database's clock: a new lease is ours, another holder's unexpired one is not, its holder
 * renews it (keeping when it took it), an expired one is taken over (a renewal with a negative
 * time to live expires it at once); one row comes back exactly when the lease is ours. */
static int
acquire(PGconn *c, const char *holder, const char *ttl_ms)
{
    const char *params[3] = {"gc", holder, ttl_ms};
    PGresult *r = PQexecParams(
        c,
        "INSERT INTO leases (name, holder, expires_at, acquired_at) VALUES ($1, $2, "
        "CAST(EXTRACT(EPOCH FROM statement_timestamp()) * 1000 AS bigint) + $3::bigint, "
        "CAST(EXTRACT(EPOCH FROM statement_timestamp()) * 1000 AS bigint)) "
        "ON CONFLICT (name) DO UPDATE SET holder = excluded.holder, "
        "expires_at = excluded.expires_at, acquired_at = CASE WHEN leases.holder = "
        "excluded.holder THEN leases.acquired_at ELSE excluded.acquired_at END "
        "WHERE leases.holder = excluded.holder OR leases.expires_at <= excluded.acquired_at "
        "RETURNING holder",
        3, NULL, params, NULL, NULL, 0);
    if (PQresultStatus(r) != PGRES_TUPLES_OK) {
        fail_msg("acquire: %s", PQerrorMessage(c));
    }
    int n = PQntuples(r);
    PQclear(r);
    return n;
}

static void
test_leases(void **state)
{
    PGconn *c = *state;
    assert_int_equal(acquire(c, "node-a", "60000"), 1);
    char first[64];
    snprintf(first, sizeof(first), "%s", one_value(c, "SELECT acquired_at FROM leases"));
    assert_int_equal(acquire(c, "node-b", "60000"), 0);
    assert_int_equal(acquire(c, "node-a", "60000"), 1); /* renewed */
    assert_string_equal(one_value(c, "SELECT acquired_at FROM leases"), first);
    assert_string_equal(one_value(c, "SELECT expires_at - acquired_at >= 60000 FROM leases"), "t");
    assert_int_equal(acquire(c, "node-a", "-1000"), 1); /* expired now */
    assert_int_equal(acquire(c, "node-b", "60000"), 1); /* taken over */
    assert_string_equal(one_value(c, "SELECT holder FROM leases"), "node-b");
    assert_int_equal(acquire(c, "node-a", "60000"), 0);
    exec_ok(c, "DELETE FROM leases WHERE name = 'gc' AND holder = 'node-a'", PGRES_COMMAND_OK);
    assert_string_equal(one_value(c, "SELECT count(*) FROM leases"), "1");
    refused(c, "INSERT INTO leases (name, holder, expires_at) VALUES ('x', 'n', 1)", "23502");
}

int
main(void)
{
    const char *env = getenv("IDMAT_PG_ENV");
    if (env == NULL || env_file_load(env) < 1) {
        fprintf(stderr, "test_pg: no environment at %s: did pg_server_start run?\n",
                env ? env : "(IDMAT_PG_ENV unset)");
        return 1;
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_connect_write_read),
        cmocka_unit_test(test_missing_database_is_an_error),
        cmocka_unit_test(test_migrations_pair_up),
        cmocka_unit_test_setup_teardown(test_names_unique_across_kinds_ignoring_case,
                                        migrated_setup, migrated_teardown),
        cmocka_unit_test_setup_teardown(test_references_cannot_dangle, migrated_setup,
                                        migrated_teardown),
        cmocka_unit_test_setup_teardown(test_token_scopes, migrated_setup, migrated_teardown),
        cmocka_unit_test_setup_teardown(test_change_feed_and_bytes, migrated_setup,
                                        migrated_teardown),
        cmocka_unit_test_setup_teardown(test_full_text_search, migrated_setup, migrated_teardown),
        cmocka_unit_test_setup_teardown(test_leases, migrated_setup, migrated_teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
