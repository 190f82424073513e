/* Opening, migrating and the connection pool; see db.h. */
#include "db_internal.h"

#include <errno.h>
#include <semaphore.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <sys/stat.h>

#define DB_FILE "idmat.db"
/* Most writes in one group transaction: a steady stream of writers still commits. */
#define GROUP_MAX 256
#define DEFAULT_BUSY_MS 5000
#define DEFAULT_MAX_READERS 16

/* A write of the open group, waiting in db_write_end() for the group's COMMIT. */
struct group_member {
    enum db_result result; /* its own; a failed COMMIT replaces DB_OK */
    sem_t over;            /* posted once, when the group is over and result final */
    struct group_member *next;
};

/* Group commit (see db_write_begin): the transaction the writes of this moment share. All of
 * it under writer_lock, except wanting. */
struct group {
    atomic_uint wanting;          /* threads waiting in db_write_begin() for writer_lock */
    bool open;                    /* BEGIN IMMEDIATE ran; COMMIT is to come */
    bool hurry;                   /* a write of db_write_try_begin() is in it: commit at its end */
    unsigned writes;              /* writes released into it (their savepoint kept) */
    struct group_member *members; /* every write that ended in it, failed ones too */
    /* db_write_stats(), atomic: /metrics reads them on an HTTP thread without the writer */
    atomic_ullong groups, writes_committed, failed_groups, largest_group;
};

struct db {
    char *path;   /* SQLite's file */
    char *pg_url; /* or PostgreSQL's connection URI */
    int busy_timeout_ms;
    int schema_version;

    pthread_mutex_t writer_lock; /* held by the write running on the writer connection */
    struct dbc *writer;
    struct group group;

    pthread_mutex_t pool_lock;
    struct dbc **idle; /* reader connections not in use */
    size_t n_idle;
    size_t max_readers;
    int64_t max_project_bytes;
    db_search_facts_fn *search_facts;
    bool search_ready; /* the schema has the search index (0006) */

    struct db_blobstore blobs;
};

void
db_set_err(char *err, size_t errlen, const char *fmt, ...)
{
    if (err == NULL || errlen == 0)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

enum db_result
db_result_of(int rc)
{
    switch (rc & 0xff) {
    case SQLITE_OK:
    case SQLITE_DONE:
    case SQLITE_ROW:
        return DB_OK;
    case SQLITE_CONSTRAINT:
        return DB_CONFLICT;
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
        return DB_BUSY;
    case SQLITE_NOMEM:
        return DB_NOMEM;
    case SQLITE_FULL:
        return DB_FULL;
    case SQLITE_IOERR: /* the unix VFS reports a write that met ENOSPC as SQLITE_FULL */
    case SQLITE_CANTOPEN:
    case SQLITE_READONLY:
    case SQLITE_PERM:
        return DB_IO;
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
        return DB_CORRUPT;
    case SQLITE_NOTFOUND:
        return DB_NOT_FOUND;
    default:
        return DB_ERROR;
    }
}

const char *
db_result_name(enum db_result r)
{
    static const char *const names[] = {
        [DB_OK] = "ok",
        [DB_NOT_FOUND] = "not found",
        [DB_CONFLICT] = "conflict",
        [DB_BUSY] = "busy",
        [DB_TOO_NEW] = "too new",
        [DB_NOMEM] = "out of memory",
        [DB_IO] = "i/o error",
        [DB_CORRUPT] = "corrupt",
        [DB_PRECONDITION] = "precondition failed",
        [DB_DANGLING] = "dangling reference",
        [DB_ERROR] = "error",
        [DB_REFUSED] = "refused",
        [DB_FULL] = "no space left",
        [DB_QUOTA] = "project too large",
    };
    if ((size_t)r < sizeof names / sizeof names[0] && names[r] != NULL)
        return names[r];
    return "unknown";
}

db_search_facts_fn *
db_search_facts_of(const struct db *db)
{
    return db->search_facts;
}

bool
db_search_ready(const struct db *db)
{
    return db->search_ready;
}

int64_t
db_max_project_bytes(const struct db *db)
{
    return db->max_project_bytes;
}

enum db_result
db_row_result(int rc)
{
    return rc == SQLITE_ROW ? DB_OK : rc == SQLITE_DONE ? DB_NOT_FOUND : db_result_of(rc);
}

int
db_step_returning(struct dbq *st, int64_t *value, bool *returned)
{
    int rc = dbq_step(st);
    if (returned != NULL)
        *returned = rc == SQLITE_ROW;
    if (rc == SQLITE_ROW) {
        if (value != NULL)
            *value = dbq_column_int64(st, 0);
        rc = dbq_step(st);
    }
    return rc;
}

enum db_result
db_prepare_rows(struct dbc *conn, const char *head, int cols, size_t n, const char *tail,
                struct dbq **st)
{
    *st = NULL;
    size_t cap = strlen(head) + strlen(tail) + n * (size_t)cols * 8 + n * 4 + 1;
    char *sql = malloc(cap);
    if (sql == NULL)
        return DB_NOMEM;
    size_t o = (size_t)snprintf(sql, cap, "%s", head);
    for (size_t i = 0; i < n; i++) {
        o += (size_t)snprintf(sql + o, cap - o, "%s(", i ? "," : "");
        for (int k = 1; k <= cols; k++)
            o += (size_t)snprintf(sql + o, cap - o, "?%zu%s", i * (size_t)cols + (size_t)k,
                                  k < cols ? "," : ")");
    }
    snprintf(sql + o, cap - o, "%s", tail);
    enum db_result r = db_result_of(db_prepare(conn, sql, st));
    free(sql);
    return r;
}

int
db_prepare(struct dbc *conn, const char *sql, struct dbq **st)
{
    *st = NULL;
    for (struct dbq *q = conn->kept; q != NULL; q = q->next)
        if (!q->taken && (q->sql == sql || strcmp(q->sql, sql) == 0)) {
            *st = q;
            break;
        }
    int rc = SQLITE_OK;
    if (*st == NULL)
        rc = dbq_prepare_kept(conn, sql, st);
    if (rc == SQLITE_OK)
        (*st)->taken = true;
    return rc;
}

void
db_finish(struct dbq *st)
{
    if (st == NULL)
        return;
    dbq_reset(st);
    dbq_clear_bindings(st);
    st->taken = false;
}

void
db_conn_close(struct dbc *conn)
{
    dbc_close(conn);
}

enum db_result
db_exec(struct dbc *conn, const char *sql)
{
    return db_result_of(dbc_exec(conn, sql, NULL, NULL, NULL));
}

/* Opens one connection with the settings every connection of ours has. */
static enum db_result
open_conn(const char *path, int busy_ms, bool create, struct dbc **out, char *err, size_t errlen)
{
    int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX | (create ? SQLITE_OPEN_CREATE : 0);
    struct dbc *conn = NULL;
    int rc = dbc_open_sqlite(path, flags, &conn);
    if (rc != SQLITE_OK) {
        db_set_err(err, errlen, "cannot open database %s: %s", path,
                   conn && conn->lite ? dbc_errmsg(conn) : sqlite3_errstr(rc));
        dbc_close(conn);
        return db_result_of(rc);
    }
    sqlite3_extended_result_codes(conn->lite, 1);
    sqlite3_busy_timeout(conn->lite, busy_ms);
    /* journal_mode=WAL is persistent; setting it again on every connection is cheap and makes
     * a database copied in from elsewhere right. */
    static const char setup[] = "PRAGMA journal_mode=WAL;"
                                "PRAGMA synchronous=FULL;"
                                "PRAGMA foreign_keys=ON;"
                                "PRAGMA trusted_schema=OFF;";
    char *msg = NULL;
    rc = dbc_exec(conn, setup, NULL, NULL, &msg);
    if (rc != SQLITE_OK) {
        db_set_err(err, errlen, "cannot set up database %s: %s", path,
                   msg ? msg : sqlite3_errstr(rc));
        dbc_free(msg);
        dbc_close(conn);
        return db_result_of(rc);
    }
    *out = conn;
    return DB_OK;
}

/* PostgreSQL has no user_version: a table of one row keeps it. */
static const char pg_version_table[] =
    "CREATE TABLE IF NOT EXISTS schema_version (version integer NOT NULL);"
    "INSERT INTO schema_version SELECT 0 WHERE NOT EXISTS (SELECT 1 FROM schema_version)";

/* Connects to PostgreSQL at url with the settings every connection of ours has: lock waits
 * end after busy_ms (SQLITE_BUSY, as SQLite's busy timeout), times are UTC. */
static enum db_result
open_pg(const char *url, int busy_ms, struct dbc **out, char *err, size_t errlen)
{
    char why[512] = "";
    struct dbc *conn = NULL;
    int rc = dbc_open_pg(url, &conn, why, sizeof why);
    if (rc == SQLITE_OK) {
        char setup[128];
        snprintf(setup, sizeof setup, "SET lock_timeout = %d; SET TIME ZONE 'UTC'", busy_ms);
        rc = dbc_exec(conn, setup, NULL, NULL, NULL);
        if (rc != SQLITE_OK)
            snprintf(why, sizeof why, "cannot set up the PostgreSQL session: %s", dbc_errmsg(conn));
    }
    if (rc != SQLITE_OK) {
        db_set_err(err, errlen, "%s", why);
        dbc_close(conn);
        return db_result_of(rc);
    }
    *out = conn;
    return DB_OK;
}

int
db_query_int(struct dbc *conn, const char *sql, const char *arg, int64_t *out)
{
    struct dbq *st = NULL;
    int rc = dbq_prepare_v2(conn, sql, -1, &st, NULL);
    if (rc == SQLITE_OK && arg != NULL)
        rc = dbq_bind_text(st, 1, arg, -1, SQLITE_STATIC);
    if (rc == SQLITE_OK) {
        rc = dbq_step(st);
        if (rc == SQLITE_ROW) {
            *out = dbq_column_int64(st, 0);
            rc = SQLITE_OK;
        } else if (rc == SQLITE_DONE) {
            *out = 0;
            rc = SQLITE_OK;
        }
    }
    dbq_finalize(st);
    return rc;
}

static int
read_user_version(struct dbc *conn, int *version)
{
    int64_t v = 0;
    int rc = db_query_int(conn,
                          dbc_dialect(conn) == DBQ_PG ? "SELECT version FROM schema_version"
                                                      : "PRAGMA user_version",
                          NULL, &v);
    *version = (int)v;
    return rc;
}

static int
write_user_version(struct dbc *conn, int version, char **msg)
{
    char sql[80];
    snprintf(sql, sizeof sql,
             dbc_dialect(conn) == DBQ_PG ? "UPDATE schema_version SET version = %d"
                                         : "PRAGMA user_version = %d",
             version);
    return dbc_exec(conn, sql, NULL, NULL, msg);
}

/* Applies every migration above the current user_version, each in its own transaction. */
static enum db_result
migrate(struct dbc *conn, const struct db_migration *list, size_t n, int *version_out, char *err,
        size_t errlen)
{
    int version = 0;
    int rc = SQLITE_OK;
    if (dbc_dialect(conn) == DBQ_PG) { /* under the writers' lock: nodes may start at once */
        rc = dbc_exec(conn, "BEGIN IMMEDIATE", NULL, NULL, NULL);
        if (rc == SQLITE_OK)
            rc = dbc_exec(conn, pg_version_table, NULL, NULL, NULL);
        if (rc == SQLITE_OK)
            rc = dbc_exec(conn, "COMMIT", NULL, NULL, NULL);
        if (rc != SQLITE_OK) {
            db_set_err(err, errlen, "cannot make the schema version table: %s", dbc_errmsg(conn));
            dbc_exec(conn, "ROLLBACK", NULL, NULL, NULL);
            return db_result_of(rc);
        }
    }
    rc = read_user_version(conn, &version);
    if (rc != SQLITE_OK) {
        db_set_err(err, errlen, "cannot read the schema version: %s", dbc_errmsg(conn));
        return db_result_of(rc);
    }
    int newest = n > 0 ? list[n - 1].version : 0;
    if (version > newest) {
        db_set_err(err, errlen,
                   "the database has schema version %d, written by a newer idmatd; this idmatd "
                   "knows versions up to %d: upgrade idmatd or restore a backup",
                   version, newest);
        return DB_TOO_NEW;
    }
    for (size_t i = 0; i < n; i++) {
        const struct db_migration *m = &list[i];
        if (m->version <= version)
            continue;
        /* BEGIN IMMEDIATE: two processes starting at once serialise here, and the second
         * sees the first's user_version. */
        rc = dbc_exec(conn, "BEGIN IMMEDIATE", NULL, NULL, NULL);
        int now = 0;
        if (rc == SQLITE_OK)
            rc = read_user_version(conn, &now);
        if (rc == SQLITE_OK && now >= m->version) {
            dbc_exec(conn, "COMMIT", NULL, NULL, NULL);
            version = now;
            continue;
        }
        char *msg = NULL;
        if (rc == SQLITE_OK)
            rc = dbc_exec(conn, m->sql, NULL, NULL, &msg);
        if (rc == SQLITE_OK)
            rc = write_user_version(conn, m->version, &msg);
        if (rc == SQLITE_OK)
            rc = dbc_exec(conn, "COMMIT", NULL, NULL, &msg);
        if (rc != SQLITE_OK) {
            db_set_err(err, errlen, "migration %04d_%s failed, nothing of it was applied: %s",
                       m->version, m->name, msg ? msg : dbc_errmsg(conn));
            dbc_free(msg);
            dbc_exec(conn, "ROLLBACK", NULL, NULL, NULL);
            return db_result_of(rc) == DB_OK ? DB_ERROR : db_result_of(rc);
        }
        version = m->version;
    }
    *version_out = version;
    return DB_OK;
}

/* Whether the schema has the search index, and with a facts function, the indexing of the
 * materials that have no facts yet (stored before 0006, or by a process without one). */
static enum db_result
search_open(struct db *db, char *err, size_t errlen)
{
    struct dbq *st = NULL;
    enum db_result r = db_result_of(
        db_prepare(db->writer,
                   dbc_dialect(db->writer) == DBQ_PG
                       ? "SELECT 1 FROM pg_tables WHERE tablename = 'material_facts' AND "
                         "schemaname = current_schema()"
                       : "SELECT 1 FROM sqlite_master WHERE name = 'material_facts'",
                   &st));
    if (r == DB_OK)
        db->search_ready = dbq_step(st) == SQLITE_ROW;
    db_finish(st);
    if (r != DB_OK || !db->search_ready || db->search_facts == NULL)
        return r;
    struct dbc *w = db_write_begin(db, &r);
    if (w != NULL) {
        r = db_search_reindex(db, w, DB_REINDEX_MISSING, 0);
        r = db_write_end(db, w, r);
    }
    if (r != DB_OK)
        db_set_err(err, errlen, "cannot index the materials for search: %s", db_result_name(r));
    return r;
}

enum db_result
db_open(const char *data_dir, const struct db_options *options, struct db **out, char *err,
        size_t errlen)
{
    *out = NULL;
    struct db_options opt = options ? *options : (struct db_options){0};
    if (opt.database != NULL && opt.database[0] != '\0' && !db_is_pg_url(opt.database)) {
        /* never the URL itself in the message: it may hold a password */
        db_set_err(err, errlen,
                   "--database: not a postgres:// or postgresql:// URL (leave it out for SQLite "
                   "in the data directory)");
        return DB_ERROR;
    }
    bool pg = db_is_pg_url(opt.database);
    if (pg) {
        opt.migrations = db_embedded_pg_migrations;
        opt.n_migrations = db_embedded_pg_migrations_count;
    } else if (opt.migrations == NULL) {
        opt.migrations = db_embedded_migrations;
        opt.n_migrations = db_embedded_migrations_count;
    }
    struct stat sb;
    if (stat(data_dir, &sb) != 0) {
        db_set_err(err, errlen, "data directory %s: %s", data_dir, strerror(errno));
        return DB_IO;
    }
    if (!S_ISDIR(sb.st_mode)) {
        db_set_err(err, errlen, "data directory %s: not a directory", data_dir);
        return DB_IO;
    }
    struct db *db = calloc(1, sizeof *db);
    if (db == NULL) {
        db_set_err(err, errlen, "out of memory");
        return DB_NOMEM;
    }
    size_t plen = strlen(data_dir) + sizeof "/" DB_FILE;
    db->path = malloc(plen);
    db->busy_timeout_ms = opt.busy_timeout_ms > 0 ? opt.busy_timeout_ms : DEFAULT_BUSY_MS;
    db->max_readers = opt.max_readers > 0 ? opt.max_readers : DEFAULT_MAX_READERS;
    db->max_project_bytes = opt.max_project_bytes > 0 ? opt.max_project_bytes : 0;
    db->search_facts = opt.search_facts;
    db->idle = calloc(db->max_readers, sizeof *db->idle);
    pthread_mutex_init(&db->writer_lock, NULL);
    pthread_mutex_init(&db->pool_lock, NULL);
    if (pg)
        db->pg_url = strdup(opt.database);
    if (db->path == NULL || db->idle == NULL || (pg && db->pg_url == NULL)) {
        db_close(&db);
        db_set_err(err, errlen, "out of memory");
        return DB_NOMEM;
    }
    snprintf(db->path, plen, "%s/%s", data_dir, DB_FILE);

    enum db_result r =
        db_blobstore_open(&db->blobs, data_dir, opt.blobs, opt.blob_cache_bytes, err, errlen);
    if (r == DB_OK)
        r = pg ? open_pg(db->pg_url, db->busy_timeout_ms, &db->writer, err, errlen)
               : open_conn(db->path, db->busy_timeout_ms, true, &db->writer, err, errlen);
    if (r == DB_OK)
        r = migrate(db->writer, opt.migrations, opt.n_migrations, &db->schema_version, err, errlen);
    if (r == DB_OK)
        r = search_open(db, err, errlen);
    if (r != DB_OK) {
        db_close(&db);
        return r;
    }
    *out = db;
    return DB_OK;
}

void
db_close(struct db **dbp)
{
    struct db *db = dbp ? *dbp : NULL;
    if (db == NULL)
        return;
    for (size_t i = 0; i < db->n_idle; i++)
        db_conn_close(db->idle[i]);
    /* The writer last: closing the last connection checkpoints the WAL into the file. */
    if (db->writer != NULL)
        db_conn_close(db->writer);
    pthread_mutex_destroy(&db->writer_lock);
    pthread_mutex_destroy(&db->pool_lock);
    db_blobstore_close(&db->blobs);
    free(db->idle);
    free(db->path);
    free(db->pg_url);
    free(db);
    *dbp = NULL;
}

struct dbc *
db_reader_acquire(struct db *db, enum db_result *result)
{
    struct dbc *conn = NULL;
    pthread_mutex_lock(&db->pool_lock);
    if (db->n_idle > 0)
        conn = db->idle[--db->n_idle];
    pthread_mutex_unlock(&db->pool_lock);
    if (conn != NULL) {
        *result = DB_OK;
        return conn;
    }
    *result = db->pg_url != NULL ? open_pg(db->pg_url, db->busy_timeout_ms, &conn, NULL, 0)
                                 : open_conn(db->path, db->busy_timeout_ms, false, &conn, NULL, 0);
    return *result == DB_OK ? conn : NULL;
}

void
db_reader_release(struct db *db, struct dbc *conn)
{
    if (conn == NULL)
        return;
    pthread_mutex_lock(&db->pool_lock);
    if (db->n_idle < db->max_readers) {
        db->idle[db->n_idle++] = conn;
        conn = NULL;
    }
    pthread_mutex_unlock(&db->pool_lock);
    db_conn_close(conn); /* more readers were in use than the pool keeps */
}

/*
 * Group commit. A write is a SAVEPOINT on the writer connection inside a transaction that the
 * writes of the moment share: the first to take the writer runs BEGIN IMMEDIATE, each runs its
 * statements in a savepoint of its own and releases it (or rolls it back: a failed write undoes
 * only itself), and whoever ends a write while no other thread waits for the writer (or with
 * GROUP_MAX writes in) runs the COMMIT, one fsync for all of them. Every write of the group is
 * answered only after that COMMIT returned, with its own result; when the COMMIT fails, every
 * write that was to be in it fails with the COMMIT's result, and nothing of the group stays.
 *
 * The writes that wait while a COMMIT (an fsync) runs are the next group, so that with n writers
 * at once a group holds about n writes. Each write still runs alone on the connection, in
 * order: revisions, the change log and the checks inside a write see the writes before it in
 * the group as committed. No thread may wait for another thread in between db_write_begin()
 * and db_write_end(), and none may hold a lock that a writer takes: a write waits in
 * db_write_end() for the writes after it.
 */

int (*db_commit_fault)(void *arg);
void *db_commit_fault_arg;

void
db_write_stats(struct db *db, struct db_write_stats *out)
{
    const struct group *g = &db->group;
    out->groups = atomic_load(&g->groups);
    out->writes = atomic_load(&g->writes_committed);
    out->failed_groups = atomic_load(&g->failed_groups);
    out->largest_group = atomic_load(&g->largest_group);
}

/* Ends the group with result r (DB_OK: committed): every write in it that succeeded gets r,
 * and each member is woken, by a semaphore of its own (no herd of waiters for one lock).
 * Under writer_lock. */
static void
group_close(struct db *db, enum db_result r)
{
    struct group *g = &db->group;
    for (struct group_member *m = g->members, *next; m != NULL; m = next) {
        next = m->next; /* once posted, m may be gone */
        if (m->result == DB_OK)
            m->result = r;
        sem_post(&m->over);
    }
    if (r == DB_OK && g->writes > 0) {
        atomic_fetch_add(&g->groups, 1);
        atomic_fetch_add(&g->writes_committed, g->writes);
        if (g->writes > atomic_load(&g->largest_group)) /* only written here, under the lock */
            atomic_store(&g->largest_group, g->writes);
    } else if (r != DB_OK) {
        atomic_fetch_add(&g->failed_groups, 1);
    }
    g->open = false;
    g->hurry = false;
    g->writes = 0;
    g->members = NULL;
}

/* Commits the open group (rolls it back when no write of it is left to commit). Under
 * writer_lock. */
static void
group_commit(struct db *db)
{
    struct dbc *w = db->writer;
    if (db->group.writes == 0) {
        db_exec(w, "ROLLBACK");
        group_close(db, DB_OK);
        return;
    }
    int rc = db_commit_fault != NULL ? db_commit_fault(db_commit_fault_arg) : SQLITE_OK;
    if (rc == SQLITE_OK)
        rc = dbc_exec(w, "COMMIT", NULL, NULL, NULL);
    enum db_result r = db_result_of(rc);
    /* each write checked its deferred foreign keys (write_close), so this is not expected */
    if ((rc & 0xff) == SQLITE_CONSTRAINT)
        r = DB_DANGLING;
    if (r != DB_OK && !dbc_get_autocommit(w))
        dbc_exec(w, "ROLLBACK", NULL, NULL, NULL);
    group_close(db, r);
}

/* Leaves the writer after a write ended (me NULL: none began, or it is not in the group):
 * commits the group unless another write waits to join it, unlocks, and when me is in the
 * group waits until the group is over. */
static void
writer_leave(struct db *db, struct group_member *me)
{
    struct group *g = &db->group;
    if (g->open && (g->hurry || atomic_load(&g->wanting) == 0 || g->writes >= GROUP_MAX))
        group_commit(db);
    pthread_mutex_unlock(&db->writer_lock);
    if (me == NULL)
        return;
    while (sem_wait(&me->over) != 0 && errno == EINTR)
        ;
    sem_destroy(&me->over);
}

/* With writer_lock held: joins the open group or opens one, then begins this write's
 * savepoint. NULL and *r set when it cannot. */
static struct dbc *
write_open(struct db *db, enum db_result *r)
{
    struct dbc *w = db->writer;
    *r = DB_OK;
    if (!db->group.open) {
        if (!dbc_get_autocommit(w)) /* a failed ROLLBACK left one open */
            dbc_exec(w, "ROLLBACK", NULL, NULL, NULL);
        *r = db_exec(w, "BEGIN IMMEDIATE");
        db->group.open = *r == DB_OK;
    }
    if (*r == DB_OK)
        *r = db_exec(w, "SAVEPOINT write");
    if (*r == DB_OK)
        return w;
    if (db->group.open && dbc_get_autocommit(w)) /* the group's transaction went with it */
        group_close(db, *r);
    writer_leave(db, NULL);
    return NULL;
}

struct dbc *
db_write_begin(struct db *db, enum db_result *r)
{
    atomic_fetch_add(&db->group.wanting, 1);
    pthread_mutex_lock(&db->writer_lock);
    atomic_fetch_sub(&db->group.wanting, 1);
    return write_open(db, r);
}

struct dbc *
db_writer_lock(struct db *db)
{
    atomic_fetch_add(&db->group.wanting, 1);
    pthread_mutex_lock(&db->writer_lock);
    atomic_fetch_sub(&db->group.wanting, 1);
    if (db->group.open) /* the raw connection is outside any group */
        group_commit(db);
    return db->writer;
}

void
db_writer_unlock(struct db *db)
{
    pthread_mutex_unlock(&db->writer_lock);
}

unsigned
db_writers_waiting(struct db *db)
{
    return atomic_load(&db->group.wanting);
}

struct dbc *
db_write_try_begin(struct db *db, enum db_result *r)
{
    if (pthread_mutex_trylock(&db->writer_lock) != 0) {
        *r = DB_BUSY;
        return NULL;
    }
    /* Such a write would rather not be written than wait (an HTTP thread's): not in a group
     * of other writes that wait for their COMMIT, and its own group (only it: nobody joins
     * while it holds the writer) is committed as soon as it ends. */
    if (db->group.open) {
        pthread_mutex_unlock(&db->writer_lock);
        *r = DB_BUSY;
        return NULL;
    }
    struct dbc *w = write_open(db, r);
    if (w != NULL)
        db->group.hurry = true;
    return w;
}

/* Keeps a write that ended well in the group: releases its savepoint, unless a deferred foreign
 * key of the transaction is violated (DB_DANGLING), which is checked here, not at the COMMIT:
 * the COMMIT would fail the whole group for one write's dangling reference. */
static enum db_result
write_keep(struct dbc *w)
{
    if (dbc_dialect(w) == DBQ_PG) {
        /* PostgreSQL checks the deferred keys when told to; a violation fails that statement,
         * the rest is not run, and the write rolls back to its savepoint. One round trip. */
        int rc = dbc_exec(w,
                          "SET CONSTRAINTS ALL IMMEDIATE; SET CONSTRAINTS ALL DEFERRED; "
                          "RELEASE write",
                          NULL, NULL, NULL);
        if (rc == SQLITE_OK)
            return DB_OK;
        return (rc & 0xff) == SQLITE_CONSTRAINT ? DB_DANGLING : db_result_of(rc);
    }
    int cur = 0, high = 0;
    if (sqlite3_db_status(dbc_sqlite(w), SQLITE_DBSTATUS_DEFERRED_FKS, &cur, &high, 0) ==
            SQLITE_OK &&
        cur > 0)
        return DB_DANGLING;
    return db_exec(w, "RELEASE write");
}

/* Ends the write's savepoint: kept in the group when r is DB_OK, rolled back otherwise.
 * Returns the write's result. */
static enum db_result
write_close(struct dbc *w, enum db_result r)
{
    if (r == DB_OK)
        r = write_keep(w);
    if (r != DB_OK && !dbc_get_autocommit(w)) {
        enum db_result undo = db_exec(w, "ROLLBACK TO write");
        if (undo == DB_OK && dbc_dialect(w) == DBQ_PG)
            undo = db_exec(w, "SET CONSTRAINTS ALL DEFERRED");
        if (undo == DB_OK)
            undo = db_exec(w, "RELEASE write");
        if (undo != DB_OK) /* the group cannot go on: it ends with everything undone */
            dbc_exec(w, "ROLLBACK", NULL, NULL, NULL);
    }
    return r;
}

enum db_result
db_write_end(struct db *db, struct dbc *w, enum db_result r)
{
    struct group *g = &db->group;
    struct group_member me = {.result = write_close(w, r)};
    if (dbc_get_autocommit(w)) {
        /* SQLite rolled the whole transaction back (a full disk, an I/O error, no memory):
         * the writes before this one in the group are gone too */
        enum db_result lost = me.result != DB_OK ? me.result : DB_ERROR;
        group_close(db, lost);
        me.result = lost;
        writer_leave(db, NULL);
        return me.result;
    }
    if (me.result == DB_OK)
        g->writes++;
    sem_init(&me.over, 0, 0);
    me.next = g->members;
    g->members = &me;
    writer_leave(db, &me);
    return me.result;
}

struct db_blobstore *
db_blobstore(struct db *db)
{
    return &db->blobs;
}

enum db_result
db_ping(struct db *db)
{
    enum db_result r;
    struct dbc *conn = db_reader_acquire(db, &r);
    if (conn == NULL)
        return r;
    int version = 0;
    r = db_result_of(read_user_version(conn, &version));
    db_reader_release(db, conn);
    return r;
}

enum db_result
db_secret(struct db *db, const char *name, unsigned char out[32])
{
    unsigned char fresh[32];
    if (getrandom(fresh, sizeof fresh, 0) != (ssize_t)sizeof fresh)
        return DB_ERROR;
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(w,
                                "INSERT INTO secrets(name, value) VALUES (?1, ?2) "
                                "ON CONFLICT(name) DO NOTHING",
                                &st));
    if (r == DB_OK) {
        dbq_bind_text(st, 1, name, -1, SQLITE_STATIC);
        dbq_bind_blob(st, 2, fresh, sizeof fresh, SQLITE_STATIC);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    st = NULL;
    if (r == DB_OK)
        r = db_result_of(db_prepare(w, "SELECT value FROM secrets WHERE name = ?1", &st));
    if (r == DB_OK) {
        dbq_bind_text(st, 1, name, -1, SQLITE_STATIC);
        r = db_row_result(dbq_step(st));
        if (r == DB_OK && dbq_column_bytes(st, 0) == 32)
            memcpy(out, dbq_column_blob(st, 0), 32);
        else if (r == DB_OK)
            r = DB_CORRUPT;
    }
    db_finish(st);
    return db_write_end(db, w, r);
}

bool
db_is_pg_url(const char *url)
{
    return url != NULL &&
           (strncmp(url, "postgres://", 11) == 0 || strncmp(url, "postgresql://", 13) == 0);
}

bool
db_is_pg(const struct db *db)
{
    return db->pg_url != NULL;
}

int
db_schema_version(const struct db *db)
{
    return db->schema_version;
}
