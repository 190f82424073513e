/* The move of an SQLite store with local blobs into PostgreSQL and S3 (db_migrate.h). */
#include "db_migrate.h"

#include "db_internal.h"

#include <errno.h>
#include <inttypes.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

/* A table copied row by row: the source's SELECT (in key order) yields the target's INSERT's
 * values in order. */
struct table {
    const char *name;
    const char *select;
    const char *insert;
    int values;         /* columns of a row */
    int source_columns; /* what the source table has (pragma_table_info): a column this list
                           does not copy is refused, not lost */
    bool identity;      /* the first value is an identity column "id" of the target */
};

/* In foreign-key order. The columns are those of the migrations of both engines. */
static const struct table tables[] = {
    {"secrets", "SELECT name, value FROM secrets ORDER BY name",
     "INSERT INTO secrets (name, value) VALUES (?1, ?2)", 2, 2, false},
    {"projects",
     "SELECT id, name, title, visibility, extensions, revision, created_at, updated_at, "
     "doc_bytes, changes_floor FROM projects ORDER BY id",
     "INSERT INTO projects (id, name, title, visibility, extensions, revision, created_at, "
     "updated_at, doc_bytes, changes_floor) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
     10, 10, true},
    {"entities",
     "SELECT id, project_id, kind, name, doc, warnings, revision, created_at, updated_at "
     "FROM entities ORDER BY id",
     "INSERT INTO entities (id, project_id, kind, name, doc, warnings, revision, created_at, "
     "updated_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
     9, 9, true},
    {"refs", "SELECT project_id, from_id, role, to_id FROM refs ORDER BY from_id, role",
     "INSERT INTO refs (project_id, from_id, role, to_id) VALUES (?1, ?2, ?3, ?4)", 4, 4, false},
    {"blobs", "SELECT sha256, bytes, created_at FROM blobs ORDER BY sha256",
     "INSERT INTO blobs (sha256, bytes, created_at) VALUES (?1, ?2, ?3)", 3, 3, false},
    {"images",
     "SELECT id, entity_id, map, res, file_name, format, sha256, bytes, width, height, "
     "channels, info, created_at FROM images ORDER BY id",
     "INSERT INTO images (id, entity_id, map, res, file_name, format, sha256, bytes, width, "
     "height, channels, info, created_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, "
     "?12, ?13)",
     13, 13, true},
    {"derivatives",
     "SELECT cache_key, sha256, width, height, created_at, used_at, source_sha256, settings "
     "FROM derivatives ORDER BY cache_key",
     "INSERT INTO derivatives (cache_key, sha256, width, height, created_at, used_at, "
     "source_sha256, settings) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
     8, 8, false},
    {"derive_settings", "SELECT settings FROM derive_settings ORDER BY settings",
     "INSERT INTO derive_settings (settings) VALUES (?1)", 1, 1, false},
    {"tokens",
     "SELECT id, hash, label, scope, project_id, created_at, expires_at, revoked_at, "
     "last_used_at FROM tokens ORDER BY id",
     "INSERT INTO tokens (id, hash, label, scope, project_id, created_at, expires_at, "
     "revoked_at, last_used_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
     9, 9, true},
    {"changes",
     "SELECT id, project_id, revision, kind, name, file, op, at FROM changes ORDER BY id",
     "INSERT INTO changes (id, project_id, revision, kind, name, file, op, at) "
     "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
     8, 8, true},
    {"material_facts",
     "SELECT entity_id, project_id, public, class, mat, coa, rou, bri, con, fre, ref, profile, "
     "maps, thumbnail FROM material_facts ORDER BY entity_id",
     "INSERT INTO material_facts (entity_id, project_id, public, class, mat, coa, rou, bri, con, "
     "fre, ref, profile, maps, thumbnail) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, "
     "?12, ?13, ?14)",
     14, 14, false},
    /* FTS5 keys its rows by rowid, the material's id; words of a deleted material may linger
     * there (db_search_forget's note), and PostgreSQL's foreign key would refuse them */
    {"material_words",
     "SELECT rowid, words, project FROM material_words "
     "WHERE rowid IN (SELECT id FROM entities) ORDER BY rowid",
     "INSERT INTO material_words (entity_id, words, project) VALUES (?1, ?2, ?3)", 3, 2, false},
};
#define N_TABLES (sizeof tables / sizeof tables[0])

/* Tables of the source that are known and left behind: a node's work in progress. */
static const char *const skipped_tables[] = {"leases"};

/* Metadata whose presence makes a target non-empty (every other copied table's rows need one
 * of these, or are replaced: secrets, derive_settings). */
static const char target_empty_sql[] =
    "SELECT CASE WHEN EXISTS (SELECT 1 FROM projects) OR EXISTS (SELECT 1 FROM tokens) "
    "OR EXISTS (SELECT 1 FROM blobs) OR EXISTS (SELECT 1 FROM changes) THEN 1 ELSE 0 END";

struct migration {
    struct db *source, *target;
    struct dbc *src; /* the source's reader, inside its snapshot */
    db_migrate_progress_fn *progress;
    void *arg;
    struct db_migrate_stats *st;
    char *err;
    size_t errlen;
    uint64_t rows_total, rows_done, blobs_total;
};

static void say(struct migration *m, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static void
say(struct migration *m, const char *fmt, ...)
{
    if (m->err == NULL || m->errlen == 0)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(m->err, m->errlen, fmt, ap);
    va_end(ap);
}

/* One integer from sql on conn (no parameters but text ?1 when arg is not NULL). */
static enum db_result
query_int(struct dbc *conn, const char *sql, const char *arg, int64_t *out)
{
    return db_result_of(db_query_int(conn, sql, arg, out));
}

/* Refuses a source whose schema has a table or a column this list does not copy. */
static enum db_result
check_source_schema(struct migration *m)
{
    struct dbq *st = NULL;
    /* FTS5's shadow tables (material_words_data ...) are the index itself, rebuilt by the
     * target's engine from the rows */
    int rc = dbq_prepare_v2(m->src,
                            "SELECT name FROM sqlite_master WHERE type = 'table' AND name NOT "
                            "LIKE 'sqlite_%' AND name NOT LIKE 'material_words_%' ORDER BY name",
                            -1, &st, NULL);
    enum db_result r = db_result_of(rc);
    while (r == DB_OK && (rc = dbq_step(st)) == SQLITE_ROW) {
        const char *name = (const char *)dbq_column_text(st, 0);
        bool known = false;
        for (size_t i = 0; i < sizeof skipped_tables / sizeof skipped_tables[0]; i++)
            known = known || strcmp(name, skipped_tables[i]) == 0;
        for (size_t i = 0; i < N_TABLES && !known; i++) {
            if (strcmp(name, tables[i].name) != 0)
                continue;
            known = true;
            int64_t columns = 0;
            r = query_int(m->src, "SELECT count(*) FROM pragma_table_info(?1)", name, &columns);
            if (r == DB_OK && columns != tables[i].source_columns) {
                say(m,
                    "the source's table %s has %" PRId64 " columns, this idmatd copies %d: "
                    "migrate with the idmatd that wrote it",
                    name, columns, tables[i].source_columns);
                r = DB_ERROR;
            }
        }
        if (r == DB_OK && !known) {
            say(m, "the source has a table this idmatd does not know how to copy: %s", name);
            r = DB_ERROR;
        }
    }
    if (r == DB_OK && rc != SQLITE_DONE)
        r = db_result_of(rc);
    dbq_finalize(st);
    return r;
}

/* Counts what is to be copied (the first reads of the snapshot). */
static enum db_result
count_source(struct migration *m)
{
    for (size_t i = 0; i < N_TABLES; i++) {
        char sql[300];
        snprintf(sql, sizeof sql, "SELECT count(*) FROM (%s)", tables[i].select);
        int64_t n = 0;
        enum db_result r = query_int(m->src, sql, NULL, &n);
        if (r != DB_OK) {
            say(m, "cannot read the source's table %s: %s", tables[i].name, dbc_errmsg(m->src));
            return r;
        }
        m->rows_total += (uint64_t)n;
        if (strcmp(tables[i].name, "blobs") == 0)
            m->blobs_total = (uint64_t)n;
    }
    return DB_OK;
}

/* ---- blobs ----------------------------------------------------------------------------------- */

/* Stores blob hex (bytes long, as its row says) in the target's bucket unless it is there. */
static enum db_result
copy_blob(struct migration *m, const char *hex, uint64_t bytes)
{
    struct db_blobstore *bs = db_blobstore(m->target);
    char key[DB_BLOB_PATH_MAX];
    db_s3store_key(bs->s3, hex, key, sizeof key);
    uint64_t there = 0;
    enum db_result r = db_s3store_stat(bs->s3, hex, &there, NULL);
    if (r == DB_OK && there == bytes) { /* stored by an earlier run (or a node): same bytes */
        m->st->blobs_skipped++;
        return DB_OK;
    }
    if (r != DB_OK && r != DB_NOT_FOUND) {
        say(m, "S3: HEAD %s failed", key);
        return DB_IO;
    }
    int fd = -1;
    uint64_t size = 0;
    r = db_blob_open(m->source, hex, &fd, &size);
    if (r != DB_OK) {
        say(m, "blob %s: its file cannot be opened in the source (%s): run idmatd check there", hex,
            db_result_name(r));
        return r == DB_NOT_FOUND ? DB_CORRUPT : r;
    }
    struct db_sha256 hash;
    uint64_t hashed = 0;
    int error = 0;
    r = db_hash_fd(fd, &hash, &hashed, &error);
    char digest_hex[DB_SHA256_HEX_LEN + 1] = "";
    if (r == DB_OK) {
        unsigned char digest[32];
        db_sha256_final(&hash, digest);
        db_sha256_hex(digest, digest_hex);
    }
    if (r != DB_OK || hashed != bytes || size != bytes || strcmp(digest_hex, hex) != 0) {
        close(fd);
        if (r != DB_OK) {
            say(m, "blob %s: reading its file failed: %s", hex, strerror(error));
            return DB_IO;
        }
        say(m,
            "blob %s: its file in the source has %" PRIu64 " bytes and another hash than its "
            "name, its row says %" PRIu64 " bytes: run idmatd check there",
            hex, hashed, bytes);
        return DB_CORRUPT;
    }
    /* the PUT reads the file by its descriptor; the hash is checked by S3 too */
    struct db_blob_tmp tmp = {.fd = fd, .bytes = bytes};
    r = db_s3store_commit(bs, &tmp, hex, NULL);
    close(fd);
    if (r != DB_OK) {
        say(m, "S3: PUT %s failed (%s)", key, db_result_name(r));
        return DB_IO;
    }
    r = db_s3store_stat(bs->s3, hex, &there, NULL);
    if (r != DB_OK || there != bytes) {
        say(m, "S3: %s is not there with its %" PRIu64 " bytes after its PUT", key, bytes);
        return DB_IO;
    }
    m->st->blobs_put++;
    m->st->bytes_put += bytes;
    return DB_OK;
}

/* Every blob of the snapshot, under the source store's lock taken shared: gc removes nothing
 * and no upload replaces a file meanwhile. */
static enum db_result
copy_blobs(struct migration *m)
{
    int lock = -1;
    db_blobstore_lock_shared(db_blobstore(m->source), &lock);
    struct dbq *st = NULL;
    int rc =
        dbq_prepare_v2(m->src, "SELECT sha256, bytes FROM blobs ORDER BY sha256", -1, &st, NULL);
    enum db_result r = db_result_of(rc);
    if (m->progress != NULL)
        m->progress(m->arg, DB_MIGRATE_BLOBS, NULL, 0, m->blobs_total);
    while (r == DB_OK && (rc = dbq_step(st)) == SQLITE_ROW) {
        char hex[DB_SHA256_HEX_LEN + 1];
        snprintf(hex, sizeof hex, "%s", (const char *)dbq_column_text(st, 0));
        uint64_t bytes = (uint64_t)dbq_column_int64(st, 1);
        if (!db_blob_name_ok(hex)) {
            say(m, "the source has a blob row that is no blob name: %s", hex);
            r = DB_CORRUPT;
            break;
        }
        r = copy_blob(m, hex, bytes);
        if (r == DB_OK) {
            m->st->blobs++;
            m->st->blob_bytes += bytes;
            if (m->progress != NULL)
                m->progress(m->arg, DB_MIGRATE_BLOBS, NULL, m->st->blobs, m->blobs_total);
        }
    }
    if (r == DB_OK && rc != SQLITE_DONE) {
        r = db_result_of(rc);
        say(m, "cannot read the source's blobs: %s", dbc_errmsg(m->src));
    }
    dbq_finalize(st);
    db_blobstore_unlock_shared(lock);
    return r;
}

/* ---- rows ------------------------------------------------------------------------------------ */

/* Binds column c of the source's row as parameter i of to, with the type it has. */
static int
bind_value(struct dbq *to, int i, struct dbq *from, int c)
{
    switch (dbq_column_type(from, c)) {
    case SQLITE_INTEGER:
        return dbq_bind_int64(to, i, dbq_column_int64(from, c));
    case SQLITE_FLOAT:
        return dbq_bind_double(to, i, dbq_column_double(from, c));
    case SQLITE_TEXT:
        return dbq_bind_text(to, i, (const char *)dbq_column_text(from, c),
                             dbq_column_bytes(from, c), SQLITE_TRANSIENT);
    case SQLITE_BLOB:
        return dbq_bind_blob(to, i, dbq_column_blob(from, c), dbq_column_bytes(from, c),
                             SQLITE_TRANSIENT);
    default:
        return dbq_bind_null(to, i);
    }
}

/* Copies table t into the writer w; *max_id: the highest first value (identity tables). */
static enum db_result
copy_table(struct migration *m, const struct table *t, struct dbc *w, uint64_t *copied,
           int64_t *max_id)
{
    struct dbq *from = NULL, *to = NULL;
    *copied = 0;
    *max_id = 0;
    int rc = dbq_prepare_v2(m->src, t->select, -1, &from, NULL);
    bool source_failed = rc != SQLITE_OK;
    if (rc == SQLITE_OK)
        rc = db_prepare(w, t->insert, &to);
    while (rc == SQLITE_OK) {
        rc = dbq_step(from);
        if (rc != SQLITE_ROW) {
            source_failed = rc != SQLITE_DONE;
            break;
        }
        for (int i = 0; i < t->values && rc == SQLITE_ROW; i++)
            if (bind_value(to, i + 1, from, i) != SQLITE_OK)
                rc = SQLITE_NOMEM;
        if (rc == SQLITE_ROW)
            rc = dbq_step(to);
        if (rc != SQLITE_DONE)
            break;
        if (t->identity && dbq_column_int64(from, 0) > *max_id)
            *max_id = dbq_column_int64(from, 0);
        dbq_reset(to);
        dbq_clear_bindings(to);
        (*copied)++;
        m->rows_done++;
        if (m->progress != NULL)
            m->progress(m->arg, DB_MIGRATE_ROWS, t->name, m->rows_done, m->rows_total);
        rc = SQLITE_OK;
    }
    enum db_result r = rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
    if (r != DB_OK)
        say(m, "copying table %s failed at row %" PRIu64 ": %s", t->name, *copied + 1,
            source_failed ? dbc_errmsg(m->src) : dbc_errmsg(w));
    db_finish(to);
    dbq_finalize(from);
    return r;
}

/* Runs sql (no parameters) on w; a failure is said with what. */
static enum db_result
run(struct migration *m, struct dbc *w, const char *sql, const char *what)
{
    enum db_result r = db_exec(w, sql);
    if (r != DB_OK)
        say(m, "%s failed: %s", what, dbc_errmsg(w));
    return r;
}

/* Moves t's identity sequence past max_id, so that the next insert takes max_id + 1. */
static enum db_result
set_sequence(struct migration *m, struct dbc *w, const struct table *t, int64_t max_id)
{
    if (max_id <= 0)
        return DB_OK;
    char sql[160];
    snprintf(sql, sizeof sql, "SELECT setval(pg_get_serial_sequence('%s', 'id'), ?1)", t->name);
    struct dbq *st = NULL;
    int rc = dbq_prepare_v2(w, sql, -1, &st, NULL);
    if (rc == SQLITE_OK)
        rc = dbq_bind_int64(st, 1, max_id);
    if (rc == SQLITE_OK)
        rc = dbq_step(st);
    enum db_result r = rc == SQLITE_ROW ? DB_OK : db_result_of(rc);
    if (r != DB_OK)
        say(m, "moving the id sequence of %s failed: %s", t->name, dbc_errmsg(w));
    dbq_finalize(st);
    return r;
}

/* Everything between the target's BEGIN and COMMIT (db_write_begin/db_write_end). */
static enum db_result
copy_rows(struct migration *m, struct dbc *w)
{
    int64_t nonempty = 0;
    enum db_result r = query_int(w, target_empty_sql, NULL, &nonempty);
    if (r == DB_OK && nonempty) {
        say(m, "the target database holds data already (projects, tokens, blobs or changes): "
               "migrate into a new, empty database");
        return DB_CONFLICT;
    }
    /* AUTOINCREMENT's high-water mark: ids of deleted projects are never handed out again */
    int64_t project_seq = 0;
    if (r == DB_OK)
        r = query_int(m->src,
                      "SELECT coalesce(max(seq), 0) FROM sqlite_sequence WHERE name = 'projects'",
                      NULL, &project_seq);
    /* made by a start of a node on the empty target, replaced by the source's */
    if (r == DB_OK)
        r = run(m, w, "DELETE FROM secrets", "clearing the target's secrets");
    if (r == DB_OK)
        r = run(m, w, "DELETE FROM derive_settings", "clearing the target's derive settings");
    char sql[160];
    /* the rows are the triggers' results already (the change log, documents' bytes) */
    for (size_t i = 0; i < N_TABLES && r == DB_OK; i++) {
        snprintf(sql, sizeof sql, "ALTER TABLE %s DISABLE TRIGGER USER", tables[i].name);
        r = run(m, w, sql, "turning the target's triggers off");
    }
    for (size_t i = 0; i < N_TABLES && r == DB_OK; i++) {
        const struct table *t = &tables[i];
        uint64_t copied = 0;
        int64_t max_id = 0;
        r = copy_table(m, t, w, &copied, &max_id);
        if (r == DB_OK && strcmp(t->name, "projects") == 0 && project_seq > max_id)
            max_id = project_seq;
        if (r == DB_OK && t->identity)
            r = set_sequence(m, w, t, max_id);
        /* read back inside the transaction: a difference rolls everything back */
        int64_t there = 0;
        snprintf(sql, sizeof sql, "SELECT count(*) FROM %s", t->name);
        if (r == DB_OK)
            r = query_int(w, sql, NULL, &there);
        if (r == DB_OK && there != (int64_t)copied) {
            say(m, "the target's table %s has %" PRId64 " rows after copying %" PRIu64, t->name,
                there, copied);
            r = DB_ERROR;
        }
        m->st->tables[m->st->n_tables].name = t->name;
        m->st->tables[m->st->n_tables++].rows = copied;
        m->st->rows += copied;
    }
    /* the deferred references are checked now (a dangling one fails the migration), so that
     * no trigger event is pending when the tables are altered again */
    if (r == DB_OK)
        r = run(m, w, "SET CONSTRAINTS ALL IMMEDIATE", "checking the references");
    if (r == DB_OK)
        r = run(m, w, "SET CONSTRAINTS ALL DEFERRED", "checking the references");
    for (size_t i = 0; i < N_TABLES && r == DB_OK; i++) {
        snprintf(sql, sizeof sql, "ALTER TABLE %s ENABLE TRIGGER USER", tables[i].name);
        r = run(m, w, sql, "turning the target's triggers on");
    }
    return r;
}

enum db_result
db_migrate(struct db *source, struct db *target, db_migrate_progress_fn *progress, void *arg,
           struct db_migrate_stats *stats, char *err, size_t errlen)
{
    struct db_migrate_stats dummy;
    struct migration m = {.source = source,
                          .target = target,
                          .progress = progress,
                          .arg = arg,
                          .st = stats != NULL ? stats : &dummy,
                          .err = err,
                          .errlen = errlen};
    memset(m.st, 0, sizeof *m.st);
    if (err != NULL && errlen > 0)
        err[0] = '\0';
    _Static_assert(N_TABLES <= DB_MIGRATE_TABLES_MAX, "db_migrate_stats holds every table");
    if (db_is_pg(source) || db_blobstore(source)->s3 != NULL) {
        say(&m, "the source must be an SQLite database with its blobs in the data directory");
        return DB_ERROR;
    }
    if (!db_is_pg(target) || db_blobstore(target)->s3 == NULL) {
        say(&m, "the target must be a PostgreSQL database (--database postgres://...) with its "
                "blobs in S3 (--blobs s3://...)");
        return DB_ERROR;
    }
    enum db_result r;
    m.src = db_reader_acquire(source, &r);
    if (m.src == NULL) {
        say(&m, "cannot read the source database: %s", db_result_name(r));
        return r;
    }
    /* the snapshot begins at the first read and lasts until the end */
    r = run(&m, m.src, "BEGIN", "beginning the source's read transaction");
    if (r == DB_OK)
        r = check_source_schema(&m);
    if (r == DB_OK)
        r = count_source(&m);
    /* refused before any object is stored; checked again under the writers' lock */
    struct dbc *reader = r == DB_OK ? db_reader_acquire(target, &r) : NULL;
    if (reader != NULL) {
        int64_t nonempty = 0;
        r = query_int(reader, target_empty_sql, NULL, &nonempty);
        if (r != DB_OK)
            say(&m, "cannot read the target database: %s", dbc_errmsg(reader));
        else if (nonempty) {
            say(&m, "the target database holds data already (projects, tokens, blobs or "
                    "changes): migrate into a new, empty database");
            r = DB_CONFLICT;
        }
        db_reader_release(target, reader);
    } else if (r == DB_OK) {
        r = DB_IO;
    }
    if (r == DB_OK)
        r = copy_blobs(&m);
    if (r == DB_OK) {
        if (progress != NULL)
            progress(arg, DB_MIGRATE_ROWS, tables[0].name, 0, m.rows_total);
        struct dbc *w = db_write_begin(target, &r);
        if (w == NULL)
            say(&m, "cannot begin the target's transaction: %s", db_result_name(r));
        else {
            r = copy_rows(&m, w);
            enum db_result committed = db_write_end(target, w, r);
            if (r == DB_OK && committed != DB_OK) {
                say(&m, "the target's transaction did not commit: %s", db_result_name(committed));
                r = committed;
            }
        }
    }
    dbc_exec(m.src, "ROLLBACK", NULL, NULL, NULL);
    db_reader_release(source, m.src);
    return r;
}
