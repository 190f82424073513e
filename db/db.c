/* Opening, migrating and the connection pool; see db.h. */
#include "db_internal.h"

#include <errno.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <sys/stat.h>

#define DB_FILE "idmat.db"
#define DEFAULT_BUSY_MS 5000
#define DEFAULT_MAX_READERS 16

struct db {
    char *path;
    int busy_timeout_ms;
    int schema_version;

    pthread_mutex_t writer_lock;
    sqlite3 *writer;

    pthread_mutex_t pool_lock;
    sqlite3 **idle; /* reader connections not in use */
    size_t n_idle;
    size_t max_readers;
    int64_t max_project_bytes;
    db_search_facts_fn *search_facts;
    bool search_ready; /* the schema has the search index (0006) */

    struct db_blobstore blobs;
};

static void set_err(char *err, size_t errlen, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static void
set_err(char *err, size_t errlen, const char *fmt, ...)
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

/* The statements this thread has handed out and not finished: an idle statement is one that
 * is neither stepping (sqlite3_stmt_busy) nor held by a caller that has not stepped it yet.
 * A connection is used by one thread at a time, so the list is per thread. */
#define TAKEN_MAX 32
static _Thread_local sqlite3_stmt *taken[TAKEN_MAX];
static _Thread_local size_t n_taken;

static bool
is_taken(const sqlite3_stmt *st)
{
    for (size_t i = 0; i < n_taken; i++)
        if (taken[i] == st)
            return true;
    return false;
}

int
db_prepare(sqlite3 *conn, const char *sql, sqlite3_stmt **st)
{
    *st = NULL;
    for (sqlite3_stmt *s = sqlite3_next_stmt(conn, NULL); s != NULL;
         s = sqlite3_next_stmt(conn, s)) {
        const char *text = sqlite3_sql(s);
        if (text != NULL && strcmp(text, sql) == 0 && !sqlite3_stmt_busy(s) && !is_taken(s)) {
            *st = s;
            break;
        }
    }
    int rc = SQLITE_OK;
    if (*st == NULL)
        rc = sqlite3_prepare_v3(conn, sql, -1, SQLITE_PREPARE_PERSISTENT, st, NULL);
    if (rc == SQLITE_OK && n_taken < TAKEN_MAX)
        taken[n_taken++] = *st;
    return rc;
}

void
db_finish(sqlite3_stmt *st)
{
    if (st == NULL)
        return;
    sqlite3_reset(st);
    sqlite3_clear_bindings(st);
    for (size_t i = 0; i < n_taken; i++)
        if (taken[i] == st) {
            taken[i] = taken[--n_taken];
            break;
        }
}

void
db_conn_close(sqlite3 *conn)
{
    if (conn == NULL)
        return;
    /* Closing first disconnects the virtual tables (the search index's FTS5), which finalize
     * the statements they prepared on conn themselves: finalizing those here as well would free
     * them twice (no kept statement uses a virtual table, see db/search.c, so none holds one
     * connected). What is left then (BUSY) is ours, the kept statements. */
    if (sqlite3_close(conn) == SQLITE_OK)
        return;
    sqlite3_stmt *s;
    while ((s = sqlite3_next_stmt(conn, NULL)) != NULL)
        sqlite3_finalize(s);
    sqlite3_close(conn);
}

enum db_result
db_exec(sqlite3 *conn, const char *sql)
{
    return db_result_of(sqlite3_exec(conn, sql, NULL, NULL, NULL));
}

/* Opens one connection with the settings every connection of ours has. */
static enum db_result
open_conn(const char *path, int busy_ms, bool create, sqlite3 **out, char *err, size_t errlen)
{
    int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_NOMUTEX | (create ? SQLITE_OPEN_CREATE : 0);
    sqlite3 *conn = NULL;
    int rc = sqlite3_open_v2(path, &conn, flags, NULL);
    if (rc != SQLITE_OK) {
        set_err(err, errlen, "cannot open database %s: %s", path,
                conn ? sqlite3_errmsg(conn) : sqlite3_errstr(rc));
        sqlite3_close(conn);
        return db_result_of(rc);
    }
    sqlite3_extended_result_codes(conn, 1);
    sqlite3_busy_timeout(conn, busy_ms);
    /* journal_mode=WAL is persistent; setting it again on every connection is cheap and makes
     * a database copied in from elsewhere right. */
    static const char setup[] = "PRAGMA journal_mode=WAL;"
                                "PRAGMA synchronous=FULL;"
                                "PRAGMA foreign_keys=ON;"
                                "PRAGMA trusted_schema=OFF;";
    char *msg = NULL;
    rc = sqlite3_exec(conn, setup, NULL, NULL, &msg);
    if (rc != SQLITE_OK) {
        set_err(err, errlen, "cannot set up database %s: %s", path, msg ? msg : sqlite3_errstr(rc));
        sqlite3_free(msg);
        sqlite3_close(conn);
        return db_result_of(rc);
    }
    *out = conn;
    return DB_OK;
}

static int
read_user_version(sqlite3 *conn, int *version)
{
    sqlite3_stmt *st = NULL;
    int rc = sqlite3_prepare_v2(conn, "PRAGMA user_version", -1, &st, NULL);
    if (rc == SQLITE_OK) {
        rc = sqlite3_step(st);
        if (rc == SQLITE_ROW) {
            *version = sqlite3_column_int(st, 0);
            rc = SQLITE_OK;
        }
    }
    sqlite3_finalize(st);
    return rc;
}

/* Applies every migration above the current user_version, each in its own transaction. */
static enum db_result
migrate(sqlite3 *conn, const struct db_migration *list, size_t n, int *version_out, char *err,
        size_t errlen)
{
    int version = 0;
    int rc = read_user_version(conn, &version);
    if (rc != SQLITE_OK) {
        set_err(err, errlen, "cannot read the schema version: %s", sqlite3_errmsg(conn));
        return db_result_of(rc);
    }
    int newest = n > 0 ? list[n - 1].version : 0;
    if (version > newest) {
        set_err(err, errlen,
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
        rc = sqlite3_exec(conn, "BEGIN IMMEDIATE", NULL, NULL, NULL);
        int now = 0;
        if (rc == SQLITE_OK)
            rc = read_user_version(conn, &now);
        if (rc == SQLITE_OK && now >= m->version) {
            sqlite3_exec(conn, "COMMIT", NULL, NULL, NULL);
            version = now;
            continue;
        }
        char *msg = NULL;
        if (rc == SQLITE_OK)
            rc = sqlite3_exec(conn, m->sql, NULL, NULL, &msg);
        if (rc == SQLITE_OK) {
            char pragma[64];
            snprintf(pragma, sizeof pragma, "PRAGMA user_version = %d", m->version);
            rc = sqlite3_exec(conn, pragma, NULL, NULL, &msg);
        }
        if (rc == SQLITE_OK)
            rc = sqlite3_exec(conn, "COMMIT", NULL, NULL, &msg);
        if (rc != SQLITE_OK) {
            set_err(err, errlen, "migration %04d_%s failed, nothing of it was applied: %s",
                    m->version, m->name, msg ? msg : sqlite3_errmsg(conn));
            sqlite3_free(msg);
            sqlite3_exec(conn, "ROLLBACK", NULL, NULL, NULL);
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
    sqlite3_stmt *st = NULL;
    enum db_result r = db_result_of(
        db_prepare(db->writer, "SELECT 1 FROM sqlite_master WHERE name = 'material_facts'", &st));
    if (r == DB_OK)
        db->search_ready = sqlite3_step(st) == SQLITE_ROW;
    db_finish(st);
    if (r != DB_OK || !db->search_ready || db->search_facts == NULL)
        return r;
    sqlite3 *w = db_write_begin(db, &r);
    if (w != NULL) {
        r = db_search_reindex(db, w, DB_REINDEX_MISSING, 0);
        r = db_write_end(db, w, r);
    }
    if (r != DB_OK)
        set_err(err, errlen, "cannot index the materials for search: %s", db_result_name(r));
    return r;
}

enum db_result
db_open(const char *data_dir, const struct db_options *options, struct db **out, char *err,
        size_t errlen)
{
    *out = NULL;
    struct db_options opt = options ? *options : (struct db_options){0};
    if (opt.migrations == NULL) {
        opt.migrations = db_embedded_migrations;
        opt.n_migrations = db_embedded_migrations_count;
    }
    struct stat sb;
    if (stat(data_dir, &sb) != 0) {
        set_err(err, errlen, "data directory %s: %s", data_dir, strerror(errno));
        return DB_IO;
    }
    if (!S_ISDIR(sb.st_mode)) {
        set_err(err, errlen, "data directory %s: not a directory", data_dir);
        return DB_IO;
    }
    struct db *db = calloc(1, sizeof *db);
    if (db == NULL) {
        set_err(err, errlen, "out of memory");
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
    if (db->path == NULL || db->idle == NULL) {
        db_close(&db);
        set_err(err, errlen, "out of memory");
        return DB_NOMEM;
    }
    snprintf(db->path, plen, "%s/%s", data_dir, DB_FILE);

    enum db_result r = db_blobstore_open(&db->blobs, data_dir, err, errlen);
    if (r == DB_OK)
        r = open_conn(db->path, db->busy_timeout_ms, true, &db->writer, err, errlen);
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
    free(db);
    *dbp = NULL;
}

sqlite3 *
db_reader_acquire(struct db *db, enum db_result *result)
{
    sqlite3 *conn = NULL;
    pthread_mutex_lock(&db->pool_lock);
    if (db->n_idle > 0)
        conn = db->idle[--db->n_idle];
    pthread_mutex_unlock(&db->pool_lock);
    if (conn != NULL) {
        *result = DB_OK;
        return conn;
    }
    *result = open_conn(db->path, db->busy_timeout_ms, false, &conn, NULL, 0);
    return *result == DB_OK ? conn : NULL;
}

void
db_reader_release(struct db *db, sqlite3 *conn)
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

sqlite3 *
db_writer_lock(struct db *db)
{
    pthread_mutex_lock(&db->writer_lock);
    return db->writer;
}

void
db_writer_unlock(struct db *db)
{
    pthread_mutex_unlock(&db->writer_lock);
}

sqlite3 *
db_write_begin(struct db *db, enum db_result *r)
{
    sqlite3 *w = db_writer_lock(db);
    *r = db_exec(w, "BEGIN IMMEDIATE");
    if (*r != DB_OK) {
        db_writer_unlock(db);
        return NULL;
    }
    return w;
}

sqlite3 *
db_write_try_begin(struct db *db, enum db_result *r)
{
    if (pthread_mutex_trylock(&db->writer_lock) != 0) {
        *r = DB_BUSY;
        return NULL;
    }
    *r = db_exec(db->writer, "BEGIN IMMEDIATE");
    if (*r != DB_OK) {
        db_writer_unlock(db);
        return NULL;
    }
    return db->writer;
}

enum db_result
db_write_end(struct db *db, sqlite3 *w, enum db_result r)
{
    if (r == DB_OK) {
        int rc = sqlite3_exec(w, "COMMIT", NULL, NULL, NULL);
        r = db_result_of(rc);
        /* a deferred foreign key fails only now: a reference would dangle */
        if ((rc & 0xff) == SQLITE_CONSTRAINT)
            r = DB_DANGLING;
    }
    if (r != DB_OK && !sqlite3_get_autocommit(w))
        sqlite3_exec(w, "ROLLBACK", NULL, NULL, NULL);
    db_writer_unlock(db);
    return r;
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
    sqlite3 *conn = db_reader_acquire(db, &r);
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
    sqlite3 *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    sqlite3_stmt *st = NULL;
    r = db_result_of(db_prepare(w,
                                "INSERT INTO secrets(name, value) VALUES (?1, ?2) "
                                "ON CONFLICT(name) DO NOTHING",
                                &st));
    if (r == DB_OK) {
        sqlite3_bind_text(st, 1, name, -1, SQLITE_STATIC);
        sqlite3_bind_blob(st, 2, fresh, sizeof fresh, SQLITE_STATIC);
        r = db_result_of(sqlite3_step(st));
    }
    db_finish(st);
    st = NULL;
    if (r == DB_OK)
        r = db_result_of(db_prepare(w, "SELECT value FROM secrets WHERE name = ?1", &st));
    if (r == DB_OK) {
        sqlite3_bind_text(st, 1, name, -1, SQLITE_STATIC);
        r = db_row_result(sqlite3_step(st));
        if (r == DB_OK && sqlite3_column_bytes(st, 0) == 32)
            memcpy(out, sqlite3_column_blob(st, 0), 32);
        else if (r == DB_OK)
            r = DB_CORRUPT;
    }
    db_finish(st);
    return db_write_end(db, w, r);
}

int
db_schema_version(const struct db *db)
{
    return db->schema_version;
}
