/*
 * test_migrate: `idmatd migrate` moves a single-node installation (SQLite and local blobs, built
 * by the real daemon: projects, documents with references, images, a derivative, tokens, a
 * deletion in the change log) into PostgreSQL and S3 (the fixtures pg_server and s3_server;
 * labels pg and s3). A daemon on the target, with a data directory of its own, answers every GET
 * with the same body and ETag, serves the images byte for byte and the derivative without
 * computing it, accepts the old tokens and takes new writes; idmatd check is clean on both
 * stores; a second migration into the same database refuses; a migration killed while storing
 * blobs and again inside its row transaction leaves the database empty, and a run after that
 * finishes it, storing nothing twice; a source with a damaged blob or a table this idmatd does
 * not know is refused, the database left empty.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <ftw.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>
#include <libpq-fe.h>
#include <sqlite3.h>

#include "db.h"
#include "db_migrate.h"
#include "env_file.h"
#include "gen.h"
#include "harness.h"

static char g_database[1200]; /* the fixture's database URL (the admin connection) */
static char g_blobs[1400];    /* the fixture's bucket */
static char g_source[256];    /* the installation every test migrates */
static char g_token[128];     /* its admin token */
static char g_reader[128];    /* a read token of project hidden */

/* The GETs whose answers must be the same after the move. */
static const char *const paths[] = {
    "/v1/projects",
    "/v1/projects/acme",
    "/v1/projects/acme/index",
    "/v1/projects/acme/materials/Oak",
    "/v1/projects/acme/textures/OakTex",
    "/v1/projects/acme/changes?since=0",
    "/v1/projects/hidden/index",
    "/v1/materials?q=oak",
    "/v1/projects/acme/textures/OakTex/images/diffuse_std.png",
    "/v1/projects/acme/textures/Spare/images/diffuse_std.jpg",
    "/v1/projects/acme/textures/OakTex/images/diffuse_low.webp", /* the derivative */
};
#define N_PATHS (sizeof paths / sizeof paths[0])

struct answer {
    long status;
    char etag[128];
    char *body;
    size_t len;
};
static struct answer g_before[N_PATHS];

static const char index_doc[] =
    "{\"Version\":\"1.2\","
    "\"Materials\":[{\"Name\":\"Oak\",\"Diffuse\":{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3},"
    "\"DiffuseMap\":\"OakTex\",\"Metamaterial\":\"Wood\"},"
    "{\"Name\":\"Steel\",\"Diffuse\":{\"Red\":0.7,\"Green\":0.7,\"Blue\":0.7}},"
    "{\"Name\":\"Felt\",\"Diffuse\":{\"Red\":0.2,\"Green\":0.2,\"Blue\":0.2}}],"
    "\"Metamaterials\":[{\"Name\":\"Wood\",\"Taxonomy\":{\"mat\":\"oak\"}}],"
    "\"Mappings\":[{\"Name\":\"Plank\",\"ScaleS\":2}],"
    "\"Textures\":[{\"Name\":\"OakTex\",\"Mapping\":\"Plank\"},{\"Name\":\"Spare\"}]}";

static void
call(const struct th_server *s, const char *method, const char *path, const char *body,
     const char *type, size_t len, long want, struct th_response *out)
{
    char ct[80];
    snprintf(ct, sizeof ct, "Content-Type: %s", type ? type : "application/json");
    const char *headers[] = {ct, NULL};
    struct th_response r;
    assert_int_equal(th_request(s, method, path, body ? headers : NULL, body,
                                body ? (len ? len : strlen(body)) : 0, &r),
                     0);
    if (r.status != want)
        fail_msg("%s %s: %ld, want %ld: %s", method, path, r.status, want, r.body);
    if (out != NULL)
        *out = r;
    else
        th_response_free(&r);
}

static void
upload(const struct th_server *s, const char *path, enum img_format format)
{
    struct gen_buf b;
    struct gen_recipe rec = {.format = format, .w = 256, .h = 256, .ch = 3, .pattern = GEN_COLOUR};
    gen_make(&rec, &b, NULL);
    call(s, "PUT", path, (const char *)b.data, "application/octet-stream", b.len, 201, NULL);
    gen_buf_free(&b);
}

static void
get_answer(const struct th_server *s, const char *path, struct answer *a)
{
    struct th_response r;
    assert_int_equal(th_request(s, "GET", path, NULL, NULL, 0, &r), 0);
    a->status = r.status;
    if (th_header(&r, "ETag", a->etag, sizeof a->etag) == NULL)
        a->etag[0] = '\0';
    a->len = r.body_len;
    a->body = malloc(r.body_len + 1);
    assert_non_null(a->body);
    memcpy(a->body, r.body, r.body_len + 1);
    th_response_free(&r);
}

/* A new empty database called name on the fixture's cluster; its URL into url. */
static void
fresh_database(const char *name, char *url, size_t n)
{
    PGconn *c = PQconnectdb(g_database);
    if (PQstatus(c) != CONNECTION_OK)
        fail_msg("cannot connect to the fixture's database: %s", PQerrorMessage(c));
    char sql[200];
    PQclear(PQexec(c, "SET client_min_messages = warning"));
    snprintf(sql, sizeof sql, "DROP DATABASE IF EXISTS %s WITH (FORCE)", name);
    PGresult *r = PQexec(c, sql);
    assert_int_equal(PQresultStatus(r), PGRES_COMMAND_OK);
    PQclear(r);
    snprintf(sql, sizeof sql, "CREATE DATABASE %s", name);
    r = PQexec(c, sql);
    assert_int_equal(PQresultStatus(r), PGRES_COMMAND_OK);
    PQclear(r);
    PQfinish(c);
    const char *q = strchr(g_database, '?');
    assert_non_null(q);
    snprintf(url, n, "postgresql:///%s%s", name, q);
}

/* The integer that sql answers in the database at url (-1: an error). */
static long
query_long(const char *url, const char *sql)
{
    PGconn *c = PQconnectdb(url);
    assert_int_equal(PQstatus(c), CONNECTION_OK);
    PGresult *r = PQexec(c, sql);
    long n = PQresultStatus(r) == PGRES_TUPLES_OK ? atol(PQgetvalue(r, 0, 0)) : -1;
    PQclear(r);
    PQfinish(c);
    return n;
}

static long
count_rows(const char *url, const char *table)
{
    char sql[100];
    snprintf(sql, sizeof sql, "SELECT count(*) FROM %s", table);
    return query_long(url, sql);
}

/* The source installation, built through the SQLite daemon, and the answers it gives. */
static int
group_setup(void **state)
{
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    call(&s, "POST", "/v1/projects", "{\"Name\":\"acme\",\"Visibility\":\"public\"}", NULL, 0, 201,
         NULL);
    call(&s, "POST", "/v1/projects", "{\"Name\":\"hidden\",\"Visibility\":\"private\"}", NULL, 0,
         201, NULL);
    /* a project id that only SQLite's AUTOINCREMENT remembers */
    call(&s, "POST", "/v1/projects", "{\"Name\":\"gone\"}", NULL, 0, 201, NULL);
    call(&s, "DELETE", "/v1/projects/gone", NULL, NULL, 0, 204, NULL);
    call(&s, "PUT", "/v1/projects/acme/index", index_doc, NULL, 0, 200, NULL);
    call(&s, "PUT", "/v1/projects/hidden/index", index_doc, NULL, 0, 200, NULL);
    upload(&s, "/v1/projects/acme/textures/OakTex/images/diffuse_std.png", IMG_FORMAT_PNG);
    upload(&s, "/v1/projects/acme/textures/Spare/images/diffuse_std.jpg", IMG_FORMAT_JPEG);
    call(&s, "DELETE", "/v1/projects/acme/materials/Felt", NULL, NULL, 0, 204, NULL);
    struct th_response r;
    call(&s, "POST", "/v1/tokens", "{\"scope\":\"read\",\"project\":\"hidden\"}", NULL, 0, 201, &r);
    cJSON *doc = th_json(&r);
    snprintf(g_reader, sizeof g_reader, "%s",
             cJSON_GetObjectItemCaseSensitive(doc, "token")->valuestring);
    cJSON_Delete(doc);
    th_response_free(&r);
    for (size_t i = 0; i < N_PATHS; i++) {
        get_answer(&s, paths[i], &g_before[i]);
        if (g_before[i].status != 200)
            fail_msg("GET %s on the source: %ld %s", paths[i], g_before[i].status,
                     g_before[i].body);
    }
    assert_int_equal(th_metric(&s, "idmatd_derive_computed_total"), 1);
    snprintf(g_source, sizeof g_source, "%s", s.data_dir);
    snprintf(g_token, sizeof g_token, "%s", s.token);
    assert_int_equal(th_server_stop(&s), 0);
    *state = NULL;
    return 0;
}

static int
remove_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    return remove(path);
}

static int
group_teardown(void **state)
{
    for (size_t i = 0; i < N_PATHS; i++)
        free(g_before[i].body);
    nftw(g_source, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
    return 0;
}

/* `idmatd migrate` from the source into database url and bucket prefix blobs; the output into
 * *out (caller frees). */
static int
migrate(const char *url, const char *blobs, char **out)
{
    char scratch[] = "/tmp/idmat-migrate-XXXXXX";
    assert_non_null(mkdtemp(scratch));
    const char *args[] = {"migrate",    "--from", g_source,  "--data-dir", scratch,
                          "--database", url,      "--blobs", blobs,        NULL};
    int rc = th_run(args, out);
    nftw(scratch, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
    return rc;
}

static void
check_clean(const char *dir, const char *url, const char *blobs)
{
    const char *args[] = {"check", "--data-dir", dir, "--database", url, "--blobs", blobs, NULL};
    const char *sqlite[] = {"check", "--data-dir", dir, NULL};
    char *out = NULL;
    int rc = th_run(url ? args : sqlite, &out);
    if (rc != 0 || strstr(out, " 0 faults") == NULL)
        fail_msg("idmatd check %s: %d: %s", url ? "on the target" : "on the source", rc, out);
    free(out);
}

/* A daemon on the target answers as the source did, serves the derivative without computing
 * it, accepts the old tokens and takes new writes. */
static void
verify_target(const char *url, const char *blobs)
{
    const char *extra[] = {"--database", url, "--blobs", blobs, NULL};
    struct th_server t;
    th_server_start(&t, NULL, extra);
    snprintf(t.token, sizeof t.token, "%s", g_token); /* the source's admin token */
    for (size_t i = 0; i < N_PATHS; i++) {
        struct answer a;
        get_answer(&t, paths[i], &a);
        if (a.status != 200 || a.len != g_before[i].len ||
            memcmp(a.body, g_before[i].body, a.len) != 0)
            fail_msg("GET %s on the target: %ld, %zu bytes, want 200 and the source's %zu: %.300s",
                     paths[i], a.status, a.len, g_before[i].len, a.body);
        if (strcmp(a.etag, g_before[i].etag) != 0)
            fail_msg("GET %s: ETag %s on the target, %s on the source", paths[i], a.etag,
                     g_before[i].etag);
        free(a.body);
    }
    assert_int_equal(th_metric(&t, "idmatd_derive_computed_total"), 0);
    struct th_response r;
    assert_int_equal(
        th_request_as(&t, g_reader, "GET", "/v1/projects/hidden/index", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_request_as(&t, NULL, "GET", "/v1/projects/hidden/index", NULL, NULL, 0, &r),
                     0);
    assert_int_not_equal(r.status, 200);
    th_response_free(&r);
    /* new ids come after the copied ones (a duplicate key would be a 500) */
    call(&t, "POST", "/v1/projects", "{\"Name\":\"fresh\"}", NULL, 0, 201, NULL);
    call(&t, "PUT", "/v1/projects/acme/materials/Brass",
         "{\"Diffuse\":{\"Red\":0.8,\"Green\":0.6,\"Blue\":0.2}}", NULL, 0, 201, NULL);
    call(&t, "POST", "/v1/tokens", "{\"scope\":\"read\",\"project\":\"acme\"}", NULL, 0, 201, NULL);
    call(&t, "GET", "/v1/projects/acme/changes?since=0", NULL, NULL, 0, 200, &r);
    assert_non_null(strstr(r.body, "\"Brass\""));
    assert_non_null(strstr(r.body, "\"Felt\"")); /* the tombstone */
    th_response_free(&r);
    assert_int_equal(th_server_stop(&t), 0);
    th_server_cleanup(&t);
}

static void
test_migrate_then_serve(void **state)
{
    char url[1300], blobs[1500];
    fresh_database("idmat_migrate_a", url, sizeof url);
    snprintf(blobs, sizeof blobs, "%s&prefix=migrate-a-%ld-%d", g_blobs, (long)time(NULL),
             (int)getpid());
    char *out = NULL;
    int rc = migrate(url, blobs, &out);
    if (rc != 0 || strstr(out, "migrated 3 blobs") == NULL || strstr(out, "3 stored") == NULL ||
        strstr(out, "projects 2,") == NULL)
        fail_msg("idmatd migrate: %d: %s", rc, out);
    free(out);
    /* past the id of the deleted project "gone" (3), which SQLite never hands out again */
    assert_int_equal(query_long(url, "SELECT last_value FROM projects_id_seq"), 3);
    check_clean(g_source, NULL, NULL);
    char scratch[] = "/tmp/idmat-migrate-check-XXXXXX";
    assert_non_null(mkdtemp(scratch));
    check_clean(scratch, url, blobs);
    nftw(scratch, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
    verify_target(url, blobs);

    /* into the same database again: refused, nothing changed */
    long projects = count_rows(url, "projects");
    rc = migrate(url, blobs, &out);
    if (rc != 2 || strstr(out, "holds data already") == NULL)
        fail_msg("a second idmatd migrate: %d: %s", rc, out);
    free(out);
    assert_int_equal(count_rows(url, "projects"), projects);
}

/* The child's progress: SIGKILL once `at` of the phase is done. */
struct kill_at {
    enum db_migrate_phase phase;
    uint64_t at;
};

static void
kill_when(void *arg, enum db_migrate_phase phase, const char *table, uint64_t done, uint64_t total)
{
    const struct kill_at *k = arg;
    if (phase == k->phase && done >= k->at)
        raise(SIGKILL);
}

/* db_migrate in a child process killed by SIGKILL at k. */
static void
migrate_killed(const char *url, const char *blobs, struct kill_at k)
{
    char scratch[] = "/tmp/idmat-migrate-kill-XXXXXX"; /* the child's data directory */
    assert_non_null(mkdtemp(scratch));
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        struct db *source = NULL, *target = NULL;
        char err[1024];
        struct db_options so = {0}, to = {.database = url, .blobs = blobs};
        if (db_open(g_source, &so, &source, err, sizeof err) != DB_OK ||
            db_open(scratch, &to, &target, err, sizeof err) != DB_OK)
            _exit(3);
        db_migrate(source, target, kill_when, &k, NULL, err, sizeof err);
        _exit(4); /* not killed: the test fails */
    }
    int status = 0;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    nftw(scratch, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
    if (!WIFSIGNALED(status) || WTERMSIG(status) != SIGKILL)
        fail_msg("the migration was not killed: status %d", status);
}

static void
test_killed_then_resumed(void **state)
{
    char url[1300], blobs[1500];
    fresh_database("idmat_migrate_b", url, sizeof url);
    snprintf(blobs, sizeof blobs, "%s&prefix=migrate-b-%ld-%d", g_blobs, (long)time(NULL),
             (int)getpid());
    /* after the first blob's PUT */
    migrate_killed(url, blobs, (struct kill_at){DB_MIGRATE_BLOBS, 1});
    assert_int_equal(count_rows(url, "projects"), 0);
    /* in the middle of the rows' transaction: past the projects, among the entities */
    migrate_killed(url, blobs, (struct kill_at){DB_MIGRATE_ROWS, 6});
    const char *tables[] = {"projects", "entities", "secrets", "blobs", "tokens", "changes"};
    for (size_t i = 0; i < sizeof tables / sizeof tables[0]; i++)
        if (count_rows(url, tables[i]) != 0)
            fail_msg("table %s has rows after the killed run", tables[i]);
    char *out = NULL;
    int rc = migrate(url, blobs, &out);
    if (rc != 0 || strstr(out, "0 stored (0 bytes), 3 already there") == NULL)
        fail_msg("idmatd migrate after the kills: %d: %s", rc, out);
    free(out);
    char scratch[] = "/tmp/idmat-migrate-check-XXXXXX";
    assert_non_null(mkdtemp(scratch));
    check_clean(scratch, url, blobs);
    nftw(scratch, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
    verify_target(url, blobs);
}

/* A copy of the source (cp -a) into a new directory, whose path goes to dir (size n). */
static void
copy_source(char *dir, size_t n)
{
    snprintf(dir, n, "/tmp/idmat-migrate-copy-XXXXXX");
    assert_non_null(mkdtemp(dir));
    char cmd[700];
    snprintf(cmd, sizeof cmd, "cp -a '%s'/. '%s'/", g_source, dir);
    assert_int_equal(system(cmd), 0);
}

/* A source the migration cannot copy faithfully is refused, naming why, and the database stays
 * empty: a blob file that is not its name's bytes, a table this idmatd does not know. */
static void
test_refuses_a_damaged_source(void **state)
{
    char url[1300], blobs[1500], dir[256];
    fresh_database("idmat_migrate_c", url, sizeof url);
    snprintf(blobs, sizeof blobs, "%s&prefix=migrate-c-%ld-%d", g_blobs, (long)time(NULL),
             (int)getpid());
    char saved[256];
    snprintf(saved, sizeof saved, "%s", g_source);

    copy_source(dir, sizeof dir);
    char cmd[700];
    /* one byte of the PNG changed (the largest blob file: an upload, not a derivative) */
    snprintf(cmd, sizeof cmd,
             "f=$(find '%s/blobs' -path '*/cache' -prune -o -type f -size +1k -print | head -1); "
             "printf 'X' | dd of=\"$f\" bs=1 seek=100 conv=notrunc status=none",
             dir);
    assert_int_equal(system(cmd), 0);
    snprintf(g_source, sizeof g_source, "%s", dir);
    char *out = NULL;
    int rc = migrate(url, blobs, &out);
    if (rc != 1 || strstr(out, "another hash than its name") == NULL)
        fail_msg("idmatd migrate of a damaged blob: %d: %s", rc, out);
    free(out);
    assert_int_equal(count_rows(url, "projects"), 0);
    nftw(dir, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
    snprintf(g_source, sizeof g_source, "%s", saved);

    copy_source(dir, sizeof dir);
    snprintf(cmd, sizeof cmd, "%s/idmat.db", dir);
    sqlite3 *lite = NULL;
    assert_int_equal(sqlite3_open(cmd, &lite), SQLITE_OK);
    assert_int_equal(sqlite3_exec(lite, "CREATE TABLE extra (x INTEGER)", NULL, NULL, NULL),
                     SQLITE_OK);
    sqlite3_close(lite);
    snprintf(g_source, sizeof g_source, "%s", dir);
    rc = migrate(url, blobs, &out);
    if (rc != 1 || strstr(out, "does not know how to copy: extra") == NULL)
        fail_msg("idmatd migrate of an unknown table: %d: %s", rc, out);
    free(out);
    assert_int_equal(count_rows(url, "projects"), 0);
    nftw(dir, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
    snprintf(g_source, sizeof g_source, "%s", saved);
}

int
main(void)
{
    const char *pg = getenv("IDMAT_PG_ENV"), *s3 = getenv("IDMAT_S3_ENV");
    if (pg == NULL || s3 == NULL || env_file_load(pg) < 1 || env_file_load(s3) < 1 ||
        getenv("IDMATD_DATABASE") == NULL || getenv("IDMATD_BLOBS") == NULL) {
        fprintf(stderr,
                "test_migrate: no environment at %s and %s: did pg_server_start and "
                "s3_server_start run?\n",
                pg ? pg : "(IDMAT_PG_ENV unset)", s3 ? s3 : "(IDMAT_S3_ENV unset)");
        return 1;
    }
    snprintf(g_database, sizeof g_database, "%s", getenv("IDMATD_DATABASE"));
    snprintf(g_blobs, sizeof g_blobs, "%s", getenv("IDMATD_BLOBS"));
    /* the source daemon and the commands name their store by flags only */
    unsetenv("IDMATD_DATABASE");
    unsetenv("IDMATD_BLOBS");
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_migrate_then_serve),
        cmocka_unit_test(test_killed_then_resumed),
        cmocka_unit_test(test_refuses_a_damaged_source),
    };
    return th_run_group_tests(tests, group_setup, group_teardown);
}
