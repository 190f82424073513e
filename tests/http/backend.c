/* The harness's backend mode (harness.h, "Backend mode"); internal interface in backend.h. */
#define _GNU_SOURCE
#include "backend.h"
#include "harness.h"

#include "s3/env_file.h"

#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cmocka.h>
#include <sqlite3.h>

#ifdef IDMAT_TEST_HAVE_PQ
#include <libpq-fe.h>
#endif

/* The store of one data directory: its own database on the test cluster and its own key
 * prefix in the test bucket, for every daemon and command on that directory. */
struct store {
    char dir[256];       /* the data directory as the tests name it; "" = a free slot */
    char dbname[64];     /* also the S3 key prefix (with a '/') */
    char database[1024]; /* --database */
    char blobs[1024];    /* --blobs */
    bool shared;         /* another directory's store (thb_share): not dropped with this one */
};

#define STORES_MAX 128
static struct store stores[STORES_MAX];

/* MODE_PG (IDMAT_TEST_BACKEND=pg, for a run by hand): the database on the cluster, the blobs
 * in the data directory as usual. */
static enum { MODE_UNKNOWN, MODE_LOCAL, MODE_PG, MODE_PGS3 } mode;
/* The cluster's maintenance database (the scripts' `idmatd`) and the bucket, from the env files. */
static char pg_base[1024], blobs_base[1024];
static unsigned made; /* stores made by this process, for their names */

/* Loads the fixture's env file named by the variable var; fails the test when it cannot. */
static void
load_env_file(const char *var, const char *fixture)
{
    const char *path = getenv(var);
    if (path == NULL || path[0] == '\0')
        fail_msg("IDMAT_TEST_BACKEND=pgs3 needs %s, the env file of %s", var, fixture);
    if (env_file_load(path) < 0)
        fail_msg("cannot read %s (%s): is the %s fixture running?", path, var, fixture);
}

/* Copies the variable name into buf and removes it from this process's environment: only the
 * daemons and commands of a store get it, as a flag of that store. */
static void
take_env(const char *name, char *buf, size_t n, const char *path_var)
{
    const char *v = getenv(name);
    if (v == NULL || v[0] == '\0' || strlen(v) >= n)
        fail_msg("%s holds no usable %s", getenv(path_var), name);
    snprintf(buf, n, "%s", v);
    unsetenv(name);
}

static void
init_mode(void)
{
    if (mode != MODE_UNKNOWN)
        return;
    const char *b = getenv("IDMAT_TEST_BACKEND");
    if (b == NULL || b[0] == '\0' || strcmp(b, "local") == 0) {
        mode = MODE_LOCAL;
        return;
    }
    bool s3 = strcmp(b, "pgs3") == 0;
    if (!s3 && strcmp(b, "pg") != 0)
        fail_msg("IDMAT_TEST_BACKEND=%s: want pgs3, pg, local or nothing", b);
#ifndef IDMAT_TEST_HAVE_PQ
    fail_msg("IDMAT_TEST_BACKEND=pgs3: the harness was built without libpq");
#endif
    /* the S3 credentials stay in the environment, which every daemon inherits */
    load_env_file("IDMAT_PG_ENV", "pg_server");
    take_env("IDMATD_DATABASE", pg_base, sizeof pg_base, "IDMAT_PG_ENV");
    if (s3) {
        load_env_file("IDMAT_S3_ENV", "s3_server");
        take_env("IDMATD_BLOBS", blobs_base, sizeof blobs_base, "IDMAT_S3_ENV");
    }
    mode = s3 ? MODE_PGS3 : MODE_PG;
}

bool
th_backend_pgs3(void)
{
    init_mode();
    return mode != MODE_LOCAL;
}

/* Whether a cmocka test of a th_run_group() group is running (harness.c says so). */
static bool in_group;

void
thb_in_group(bool on)
{
    in_group = on;
}

void
th_require_local_store(const char *why)
{
    if (!th_backend_pgs3())
        return;
    fprintf(stderr, "harness: skipped on PostgreSQL + S3 (IDMAT_TEST_BACKEND=pgs3): %s\n", why);
    fflush(stderr);
    if (in_group)
        skip();
    exit(77); /* ctest's SKIP_RETURN_CODE of the _pgs3 tests */
}

/* base (a libpq URI: postgresql://[authority]/[dbname][?params]) with its database name
 * replaced by name. False when base has no such shape. */
static bool
url_with_dbname(const char *base, const char *name, char *out, size_t n)
{
    const char *scheme = strstr(base, "://");
    if (scheme == NULL)
        return false;
    const char *path = strchr(scheme + 3, '/');
    const char *query = strchr(scheme + 3, '?');
    if (path == NULL || (query != NULL && query < path)) /* no path: the name goes before '?' */
        path = query != NULL ? query : base + strlen(base);
    const char *rest = path[0] == '/' ? path + strcspn(path, "?") : path;
    int len = snprintf(out, n, "%.*s/%s%s", (int)(path - base), base, name, rest);
    return len > 0 && (size_t)len < n;
}

#ifdef IDMAT_TEST_HAVE_PQ
/* Runs one statement on the cluster's maintenance database; NULL on success, else libpq's
 * message (static storage). */
static const char *
cluster_exec(const char *sql)
{
    static char msg[512];
    PGconn *c = PQconnectdb(pg_base);
    if (PQstatus(c) != CONNECTION_OK) {
        snprintf(msg, sizeof msg, "cannot reach the test cluster: %s", PQerrorMessage(c));
        PQfinish(c);
        return msg;
    }
    PGresult *r = PQexec(c, sql);
    bool ok = PQresultStatus(r) == PGRES_COMMAND_OK;
    if (!ok)
        snprintf(msg, sizeof msg, "%s", PQerrorMessage(c));
    PQclear(r);
    PQfinish(c);
    return ok ? NULL : msg;
}
#else
static const char *
cluster_exec(const char *sql)
{
    (void)sql;
    return "built without libpq";
}
#endif

/* The slot of dir (trailing '/' ignored); NULL when none. */
static struct store *
find_store(const char *dir)
{
    size_t len = strlen(dir);
    while (len > 1 && dir[len - 1] == '/')
        len--;
    for (size_t i = 0; i < STORES_MAX; i++)
        if (stores[i].dir[0] != '\0' && strlen(stores[i].dir) == len &&
            strncmp(stores[i].dir, dir, len) == 0)
            return &stores[i];
    return NULL;
}

/* A new store for dir: an empty database, or a copy of the database of from (NULL: none)
 * sharing its key prefix. */
static struct store *
make_store(const char *dir, const struct store *from)
{
    struct store *s = NULL;
    for (size_t i = 0; s == NULL && i < STORES_MAX; i++)
        if (stores[i].dir[0] == '\0')
            s = &stores[i];
    if (s == NULL)
        fail_msg("the harness makes at most %d stores per program", STORES_MAX);
    size_t len = strlen(dir);
    while (len > 1 && dir[len - 1] == '/')
        len--;
    if (len >= sizeof s->dir)
        fail_msg("data directory name too long: %s", dir);
    /* unique across programs (pid), their runs (time) and this program's stores */
    snprintf(s->dbname, sizeof s->dbname, "idmat_t%ld_%lld_%u", (long)getpid(),
             (long long)time(NULL), made++);
    if (!url_with_dbname(pg_base, s->dbname, s->database, sizeof s->database))
        fail_msg("the test cluster's URL %s has no database name to replace", pg_base);
    int n = mode != MODE_PGS3 ? 0
            : from != NULL    ? snprintf(s->blobs, sizeof s->blobs, "%s", from->blobs)
                              : snprintf(s->blobs, sizeof s->blobs, "%s%cprefix=%s/", blobs_base,
                                      strchr(blobs_base, '?') != NULL ? '&' : '?', s->dbname);
    if (n < 0 || (size_t)n >= sizeof s->blobs)
        fail_msg("the test bucket's URL is too long");
    char sql[200];
    snprintf(sql, sizeof sql, "CREATE DATABASE %s%s%s", s->dbname, from ? " TEMPLATE " : "",
             from ? from->dbname : "");
    const char *why = cluster_exec(sql);
    if (why != NULL)
        fail_msg("%s: %s", sql, why);
    memcpy(s->dir, dir, len);
    s->dir[len] = '\0';
    return s;
}

static void
drop_store(struct store *s)
{
    if (s->shared) {
        memset(s, 0, sizeof *s);
        return;
    }
    char sql[128];
    snprintf(sql, sizeof sql, "DROP DATABASE IF EXISTS %s WITH (FORCE)", s->dbname);
    const char *why = cluster_exec(sql);
    if (why != NULL) /* the cluster is thrown away anyway: say so, fail nothing */
        fprintf(stderr, "harness: %s: %s\n", sql, why);
    memset(s, 0, sizeof *s);
}

/* The value of "--name V" or "--name=V" in args; NULL when absent. */
static const char *
flag_value(const char *const *args, const char *name)
{
    size_t len = strlen(name);
    for (size_t i = 0; args[i] != NULL; i++) {
        if (strncmp(args[i], name, len) != 0)
            continue;
        if (args[i][len] == '=')
            return args[i] + len + 1;
        if (args[i][len] == '\0')
            return args[i + 1];
    }
    return NULL;
}

bool
thb_store_flags(const char *const *args, const char **database, const char **blobs)
{
    *database = *blobs = NULL;
    if (!th_backend_pgs3() || args[0] == NULL)
        return false;
    const char *dir = flag_value(args, "--data-dir");
    if (dir == NULL || flag_value(args, "--database") != NULL ||
        flag_value(args, "--blobs") != NULL)
        return false; /* no store named, or the test names its own */
    struct store *s = find_store(dir);
    if (s == NULL && strcmp(args[0], "serve") == 0)
        s = make_store(dir, NULL);
    if (s == NULL)
        return false;
    *database = s->database;
    *blobs = s->blobs[0] != '\0' ? s->blobs : NULL;
    return true;
}

const char *
th_store_database(const char *data_dir)
{
    struct store *s = th_backend_pgs3() ? find_store(data_dir) : NULL;
    return s != NULL ? s->database : NULL;
}

void
thb_forget(const char *data_dir)
{
    struct store *s = th_backend_pgs3() ? find_store(data_dir) : NULL;
    if (s != NULL)
        drop_store(s);
}

void
thb_cleanup(void)
{
    for (size_t i = 0; mode != MODE_LOCAL && mode != MODE_UNKNOWN && i < STORES_MAX; i++)
        if (stores[i].dir[0] != '\0')
            drop_store(&stores[i]);
}

static int
count_row(void *arg, int n, char **values, char **names)
{
    (void)n;
    (void)values;
    (void)names;
    ++*(int *)arg;
    return 0;
}

int
th_store_exec(const char *data_dir, const char *sqlite_sql, const char *pg_sql)
{
    if (th_backend_pgs3()) {
        struct store *s = find_store(data_dir);
        if (s == NULL)
            fail_msg("no daemon ran on %s: it has no store", data_dir);
#ifdef IDMAT_TEST_HAVE_PQ
        PGconn *c = PQconnectdb(s->database);
        if (PQstatus(c) != CONNECTION_OK)
            fail_msg("the store of %s: %s", data_dir, PQerrorMessage(c));
        PGresult *r = PQexec(c, pg_sql);
        ExecStatusType st = PQresultStatus(r);
        int rows = st == PGRES_TUPLES_OK ? PQntuples(r) : 0;
        char msg[512];
        snprintf(msg, sizeof msg, "%s", PQerrorMessage(c));
        PQclear(r);
        PQfinish(c);
        if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK)
            fail_msg("%s: %s", pg_sql, msg);
        return rows;
#else
        return 0;
#endif
    }
    char path[400];
    snprintf(path, sizeof path, "%s/idmat.db", data_dir);
    sqlite3 *db = NULL;
    if (sqlite3_open_v2(path, &db, SQLITE_OPEN_READWRITE, NULL) != SQLITE_OK)
        fail_msg("%s: %s", path, db != NULL ? sqlite3_errmsg(db) : "out of memory");
    char *msg = NULL;
    int rows = 0;
    if (sqlite3_exec(db, sqlite_sql, count_row, &rows, &msg) != SQLITE_OK)
        fail_msg("%s: %s", sqlite_sql, msg);
    sqlite3_close(db);
    return rows;
}

void
th_store_copy(const char *from, const char *to)
{
    char cmd[700];
    snprintf(cmd, sizeof cmd, "cp -a '%s/.' '%s/'", from, to);
    if (system(cmd) != 0)
        fail_msg("%s failed", cmd);
    if (!th_backend_pgs3())
        return;
    struct store *src = find_store(from);
    if (src == NULL)
        fail_msg("no daemon ran on %s: it has no store to copy", from);
    if (find_store(to) != NULL)
        fail_msg("%s has a store already", to);
    make_store(to, src);
}

bool
th_store_dump(const char *data_dir, const char *path)
{
    if (!th_backend_pgs3())
        return false;
    struct store *s = find_store(data_dir);
    if (s == NULL)
        fail_msg("no daemon ran on %s: it has no store to dump", data_dir);
    char dbname[1100], file[600];
    snprintf(dbname, sizeof dbname, "--dbname=%s", s->database);
    snprintf(file, sizeof file, "--file=%s", path);
    const char *argv[] = {"pg_dump", "--no-owner", dbname, file, NULL};
    pid_t pid = fork();
    if (pid < 0)
        fail_msg("fork: %s", strerror(errno));
    if (pid == 0) {
        execvp(argv[0], (char *const *)argv);
        _exit(127);
    }
    int status = 0;
    if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
        fail_msg("pg_dump of the store of %s failed (status %d)", data_dir, status);
    return true;
}

void
thb_share(const char *dir, const char *with)
{
    struct store *from = find_store(with);
    if (from == NULL)
        fail_msg("no daemon ran on %s: it has no store to share", with);
    if (find_store(dir) != NULL)
        fail_msg("%s has a store already", dir);
    struct store *s = NULL;
    for (size_t i = 0; s == NULL && i < STORES_MAX; i++)
        if (stores[i].dir[0] == '\0')
            s = &stores[i];
    if (s == NULL || strlen(dir) >= sizeof s->dir)
        fail_msg("cannot give %s a store", dir);
    *s = *from;
    snprintf(s->dir, sizeof s->dir, "%s", dir);
    s->shared = true;
}

bool
thb_same_store(const char *a, const char *b)
{
    if (strcmp(a, b) == 0)
        return true;
    const struct store *sa = th_backend_pgs3() ? find_store(a) : NULL;
    const struct store *sb = sa != NULL ? find_store(b) : NULL;
    return sb != NULL && strcmp(sa->dbname, sb->dbname) == 0;
}
