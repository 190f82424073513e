/*
 * test_pg: the throwaway PostgreSQL of scripts/test-postgres.sh (label pg) is what the
 * PostgreSQL backend will be tested on: reachable through libpq at the URL the script prints,
 * version 15, writable (a table, a parameterised insert, a transaction that rolls back), and a
 * database that is not there is a clear connection error, not a hang.
 */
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
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
