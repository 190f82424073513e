/* Garbage collection and the consistency check of the blob store; see db_blobs.h. */
#include "db_internal.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define GC_BATCH 256  /* blob rows deleted per transaction */
#define CHECK_PAGE 64 /* blob rows read per query while checking */

/* Whether anything in the database names the blob: its row, or (defensively, should a foreign
 * key have been bypassed) an image or derivative. */
#define HAS_ROW_SQL                                                                                \
    "SELECT EXISTS (SELECT 1 FROM blobs WHERE sha256 = ?1) OR "                                    \
    "EXISTS (SELECT 1 FROM images WHERE sha256 = ?1) OR "                                          \
    "EXISTS (SELECT 1 FROM derivatives WHERE sha256 = ?1)"

static enum db_result
has_row(struct dbq *st, const char *hex, bool *yes)
{
    dbq_reset(st);
    dbq_bind_text(st, 1, hex, -1, SQLITE_TRANSIENT);
    int rc = dbq_step(st);
    *yes = rc == SQLITE_ROW && dbq_column_int(st, 0) != 0;
    enum db_result r = db_row_result(rc);
    dbq_reset(st); /* ends the statement's read transaction */
    return r;
}

/* ---- walking the blob tree ------------------------------------------------------------------- */

struct walk {
    db_blob_each_fn *fn;
    void *arg;
    const atomic_bool *cancel; /* may be NULL */
    uint64_t unreadable;       /* subdirectories that could not be listed */
};

static bool
cancelled(const atomic_bool *cancel)
{
    return cancel != NULL && atomic_load(cancel);
}

static bool
hex_pair(const char *s)
{
    for (int i = 0; i < 2; i++)
        if (!((s[i] >= '0' && s[i] <= '9') || (s[i] >= 'a' && s[i] <= 'f')))
            return false;
    return s[2] == '\0';
}

/* Lists path (depth 0: the root, 1: ab, 2: ab/cd); prefix collects "abcd" on the way down.
 * Anything else in the tree (the tmp directory, the lock file, strays) is left alone. */
static enum db_result
walk_level(char path[DB_BLOB_PATH_MAX], int depth, char prefix[4], struct walk *w)
{
    DIR *d = opendir(path);
    if (d == NULL) {
        if (depth == 0)
            return DB_IO;
        if (errno != ENOTDIR && errno != ENOENT)
            w->unreadable++;
        return DB_OK;
    }
    size_t len = strlen(path);
    enum db_result r = DB_OK;
    struct dirent *e;
    while (r == DB_OK && !cancelled(w->cancel) && (e = readdir(d)) != NULL) {
        const char *name = e->d_name;
        bool leaf = depth == 2;
        if (leaf ? !db_blob_name_ok(name) || memcmp(name, prefix, 4) != 0 : !hex_pair(name))
            continue;
        snprintf(path + len, DB_BLOB_PATH_MAX - len, "/%s", name);
        if (!leaf) {
            memcpy(prefix + 2 * depth, name, 2);
            r = walk_level(path, depth + 1, prefix, w);
        } else {
            struct stat sb;
            if (lstat(path, &sb) != 0) {
                if (errno != ENOENT)
                    w->unreadable++;
            } else if (S_ISREG(sb.st_mode)) {
                r = w->fn(w->arg, name, (uint64_t)sb.st_size, db_mtime_ns(&sb));
            }
        }
        path[len] = '\0';
    }
    closedir(d);
    return r;
}

enum db_result
db_blob_walk(const char *root, db_blob_each_fn *fn, void *arg, const atomic_bool *cancel,
             uint64_t *unreadable)
{
    char path[DB_BLOB_PATH_MAX], prefix[4];
    snprintf(path, sizeof path, "%s", root);
    struct walk w = {.fn = fn, .arg = arg, .cancel = cancel};
    enum db_result r = walk_level(path, 0, prefix, &w);
    if (unreadable != NULL)
        *unreadable += w.unreadable;
    return r;
}

/* Every blob of the store: the files of the tree, or the objects of the bucket. */
static enum db_result
each_blob(const struct db_blobstore *bs, db_blob_each_fn *fn, void *arg, const atomic_bool *cancel,
          uint64_t *unreadable)
{
    if (bs->s3 != NULL)
        return db_s3store_each(bs->s3, fn, arg, cancel);
    return db_blob_walk(bs->root, fn, arg, cancel, unreadable);
}

/* Calls fn for every regular file in blobs/tmp. DB_IO when the directory cannot be read. */
typedef void tmp_file_fn(void *arg, int dir_fd, const char *name, const struct stat *sb);

static enum db_result
each_tmp_file(const struct db_blobstore *bs, tmp_file_fn *fn, void *arg)
{
    char path[DB_BLOB_PATH_MAX];
    snprintf(path, sizeof path, "%s/tmp", bs->root);
    DIR *d = opendir(path);
    if (d == NULL)
        return DB_IO;
    struct dirent *e;
    while ((e = readdir(d)) != NULL) {
        struct stat sb;
        if (fstatat(dirfd(d), e->d_name, &sb, AT_SYMLINK_NOFOLLOW) == 0 && S_ISREG(sb.st_mode))
            fn(arg, dirfd(d), e->d_name, &sb);
    }
    closedir(d);
    return DB_OK;
}

/* ---- garbage collection ---------------------------------------------------------------------- */

struct gc {
    struct db *db;
    struct db_blobstore *bs;
    int64_t cutoff_ns; /* a blob written at or before this is old enough to go */
    struct dbq *has_row;
    const atomic_bool *cancel;
    struct db_gc_stats *st;
};

/* Removes blob hex if it is (still) old (db_blob_remove_if_old). */
void (*db_gc_before_remove)(void *arg, const char *path);
void *db_gc_before_remove_arg;

static void
remove_if_old(struct gc *g, const char *hex)
{
    if (db_gc_before_remove != NULL) {
        char path[DB_BLOB_PATH_MAX];
        if (g->bs->s3 != NULL)
            db_s3store_key(g->bs->s3, hex, path, sizeof path);
        else
            db_blob_path(g->db, hex, path, sizeof path);
        db_gc_before_remove(db_gc_before_remove_arg, path);
    }
    bool removed = false;
    uint64_t bytes = 0;
    if (db_blob_remove_if_old(g->db, hex, g->cutoff_ns, &removed, &bytes) != DB_OK)
        g->st->failures++;
    if (removed) {
        g->st->blobs++;
        g->st->blob_bytes += bytes;
    }
}

/* Deletes unreferenced blob rows created at or before cutoff_s, a batch per transaction, and
 * then their files (after COMMIT: a crash in between leaves files without rows, collected by
 * the next pass, never rows without files). */
static enum db_result
gc_rows(struct db *db, struct gc *g, int64_t cutoff_s)
{
    struct db_blob *batch = malloc(GC_BATCH * sizeof *batch);
    if (batch == NULL)
        return DB_NOMEM;
    enum db_result r = DB_OK;
    for (size_t n = GC_BATCH; r == DB_OK && n == GC_BATCH && !cancelled(g->cancel);) {
        n = 0;
        struct dbc *w = db_write_begin(db, &r);
        if (w == NULL)
            break;
        struct dbq *st = NULL;
        r = db_result_of(
            dbq_prepare_v2(w,
                           "DELETE FROM blobs WHERE sha256 IN (SELECT b.sha256 FROM blobs b "
                           "WHERE b.created_at <= ?1 "
                           "AND NOT EXISTS (SELECT 1 FROM images i WHERE i.sha256 = b.sha256) "
                           "AND NOT EXISTS (SELECT 1 FROM derivatives d WHERE d.sha256 = b.sha256) "
                           "LIMIT ?2) RETURNING sha256",
                           -1, &st, NULL));
        if (r == DB_OK) {
            dbq_bind_int64(st, 1, cutoff_s);
            dbq_bind_int(st, 2, GC_BATCH);
            int rc;
            while ((rc = dbq_step(st)) == SQLITE_ROW && n < GC_BATCH) {
                const unsigned char *hex = dbq_column_text(st, 0);
                snprintf(batch[n].sha256, sizeof batch[n].sha256, "%s", hex ? (char *)hex : "");
                n++;
            }
            r = rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
        }
        dbq_finalize(st);
        r = db_write_end(db, w, r);
        if (r != DB_OK)
            break;
        g->st->rows += n;
        for (size_t i = 0; i < n; i++)
            if (db_blob_name_ok(batch[i].sha256))
                remove_if_old(g, batch[i].sha256);
    }
    free(batch);
    return r;
}

static enum db_result
gc_file(void *arg, const char *hex, uint64_t bytes, int64_t mtime_ns)
{
    struct gc *g = arg;
    if (mtime_ns > g->cutoff_ns)
        return DB_OK;
    bool referenced = false;
    enum db_result r = has_row(g->has_row, hex, &referenced);
    if (r == DB_OK && !referenced)
        remove_if_old(g, hex);
    return r;
}

static void
gc_tmp_file(void *arg, int dir_fd, const char *name, const struct stat *sb)
{
    struct gc *g = arg;
    if (db_mtime_ns(sb) > g->cutoff_ns)
        return;
    if (unlinkat(dir_fd, name, 0) == 0) {
        g->st->tmp_files++;
        g->st->tmp_bytes += (uint64_t)sb->st_size;
    } else if (errno != ENOENT) {
        g->st->failures++;
    }
}

/* Derivatives that can never be asked for again go: those of a source that no image uses any
 * more (created before the cutoff), and those made with settings the server no longer runs
 * with (not used since the cutoff: during a rolling restart the old settings are still
 * served), whose keys it never computes. Their rows go, and with them the last reference to
 * their blobs, which gc_rows then collects in the same pass. No settings recorded (no server
 * has started since migration 0003): none is judged stale. */
static enum db_result
gc_derivatives(struct db *db, int64_t cutoff_s, struct db_gc_stats *stats)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_result_of(dbq_prepare_v2(
        w,
        "DELETE FROM derivatives WHERE (created_at <= ?1 AND NOT EXISTS "
        "(SELECT 1 FROM images i WHERE i.sha256 = derivatives.source_sha256)) "
        "OR (used_at <= ?1 AND EXISTS (SELECT 1 FROM derive_settings) AND NOT EXISTS "
        "(SELECT 1 FROM derive_settings s WHERE s.settings = derivatives.settings))",
        -1, &st, NULL));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, cutoff_s);
        r = db_result_of(dbq_step(st));
        if (r == DB_OK)
            stats->derivatives += (uint64_t)dbc_changes(w);
    }
    dbq_finalize(st);
    return db_write_end(db, w, r);
}

enum db_result
db_gc(struct db *db, int64_t grace_seconds, const atomic_bool *cancel, struct db_gc_stats *out)
{
    struct db_gc_stats stats = {0};
    struct timespec now;
    clock_gettime(CLOCK_REALTIME, &now);
    if (grace_seconds < 0)
        grace_seconds = 0;
    struct gc g = {
        .db = db,
        .bs = db_blobstore(db),
        .cutoff_ns = ((int64_t)now.tv_sec - grace_seconds) * 1000000000 + now.tv_nsec,
        .cancel = cancel,
        .st = &stats,
    };
    enum db_result r = gc_derivatives(db, (int64_t)now.tv_sec - grace_seconds, &stats);
    if (r == DB_OK)
        r = gc_rows(db, &g, (int64_t)now.tv_sec - grace_seconds);

    struct dbc *c = NULL;
    if (r == DB_OK)
        c = db_reader_acquire(db, &r);
    if (c != NULL) {
        r = db_result_of(dbq_prepare_v2(c, HAS_ROW_SQL, -1, &g.has_row, NULL));
        if (r == DB_OK)
            r = each_blob(g.bs, gc_file, &g, cancel, &stats.failures);
        dbq_finalize(g.has_row);
        db_reader_release(db, c);
    }
    if (g.bs->s3 != NULL)
        db_s3store_trim(g.bs->s3);
    /* Temporary files need no database: collected even when the passes above failed. */
    if (!cancelled(cancel) && each_tmp_file(g.bs, gc_tmp_file, &g) != DB_OK)
        stats.failures++;
    if (r == DB_OK && stats.failures > 0)
        r = DB_IO;
    if (out != NULL)
        *out = stats;
    return r;
}

/* ---- check ----------------------------------------------------------------------------------- */

struct check {
    struct db *db;
    struct dbc *conn;
    struct dbq *has_row;
    db_report_fn *report;
    void *arg;
    struct db_check_stats *st;
};

static void fault(struct check *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

static void
fault(struct check *c, const char *fmt, ...)
{
    char msg[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    c->st->faults++;
    if (c->report != NULL)
        c->report(c->arg, msg);
}

static const char *
col_text(struct dbq *st, int col)
{
    const unsigned char *t = dbq_column_text(st, col);
    return t ? (const char *)t : "";
}

/* Runs sql (no parameters) and hands every row to fn. */
typedef void check_row_fn(struct check *c, struct dbq *st);

static enum db_result
each_row(struct check *c, const char *sql, check_row_fn *fn)
{
    struct dbq *st = NULL;
    enum db_result r = db_result_of(dbq_prepare_v2(c->conn, sql, -1, &st, NULL));
    int rc = SQLITE_DONE;
    if (r == DB_OK) {
        while ((rc = dbq_step(st)) == SQLITE_ROW)
            fn(c, st);
        r = rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
    }
    if (r == DB_CORRUPT)
        fault(c, "the database is damaged: %s", dbc_errmsg(c->conn));
    dbq_finalize(st);
    return r;
}

static void
integrity_row(struct check *c, struct dbq *st)
{
    if (strcmp(col_text(st, 0), "ok") != 0)
        fault(c, "the database is damaged: %s", col_text(st, 0));
}

static void
foreign_key_row(struct check *c, struct dbq *st)
{
    const char *table = col_text(st, 0), *parent = col_text(st, 2);
    /* a missing blob row is reported below, with the row that names it */
    if (strcmp(parent, "blobs") == 0 &&
        (strcmp(table, "images") == 0 || strcmp(table, "derivatives") == 0))
        return;
    if (dbq_column_type(st, 1) == SQLITE_NULL)
        fault(c, "a row of table %s refers to a missing row of table %s", table, parent);
    else
        fault(c, "row %lld of table %s refers to a missing row of table %s",
              (long long)dbq_column_int64(st, 1), table, parent);
}

static void
image_without_blob_row(struct check *c, struct dbq *st)
{
    fault(c, "image %lld (%s of entity %lld) names blob %s, which has no row in blobs",
          (long long)dbq_column_int64(st, 0), col_text(st, 2), (long long)dbq_column_int64(st, 1),
          col_text(st, 3));
}

static void
image_size_mismatch(struct check *c, struct dbq *st)
{
    fault(c, "image %lld (%s of entity %lld) says %lld bytes, its blob %s has %lld",
          (long long)dbq_column_int64(st, 0), col_text(st, 2), (long long)dbq_column_int64(st, 1),
          (long long)dbq_column_int64(st, 4), col_text(st, 3), (long long)dbq_column_int64(st, 5));
}

static void
derivative_without_blob_row(struct check *c, struct dbq *st)
{
    fault(c, "derivative %s names blob %s, which has no row in blobs", col_text(st, 0),
          col_text(st, 1));
}

static void
count_into(struct check *c, struct dbq *st)
{
    uint64_t *where = strcmp(col_text(st, 0), "images") == 0 ? &c->st->images : &c->st->derivatives;
    *where = (uint64_t)dbq_column_int64(st, 1);
}

static enum db_result
check_rows(struct check *c)
{
    static const struct {
        const char *sql;
        check_row_fn *fn;
    } queries[] = {
        {"PRAGMA integrity_check", integrity_row},
        {"PRAGMA foreign_key_check", foreign_key_row},
        {"SELECT i.id, i.entity_id, i.file_name, i.sha256 FROM images i "
         "WHERE NOT EXISTS (SELECT 1 FROM blobs b WHERE b.sha256 = i.sha256)",
         image_without_blob_row},
        {"SELECT i.id, i.entity_id, i.file_name, i.sha256, i.bytes, b.bytes FROM images i "
         "JOIN blobs b ON b.sha256 = i.sha256 WHERE i.bytes != b.bytes",
         image_size_mismatch},
        {"SELECT d.cache_key, d.sha256 FROM derivatives d "
         "WHERE NOT EXISTS (SELECT 1 FROM blobs b WHERE b.sha256 = d.sha256)",
         derivative_without_blob_row},
        {"SELECT 'images', count(*) FROM images UNION ALL "
         "SELECT 'derivatives', count(*) FROM derivatives",
         count_into},
    };
    enum db_result r = DB_OK;
    /* PostgreSQL checks its pages and keys itself: SQLite's two PRAGMAs have no counterpart */
    bool pg = dbc_dialect(c->conn) == DBQ_PG;
    for (size_t i = pg ? 2 : 0; r == DB_OK && i < sizeof queries / sizeof queries[0]; i++)
        r = each_row(c, queries[i].sql, queries[i].fn);
    return r;
}

/* Reports blob hex damaged unless hash (of its read bytes) is its name. */
static void
hash_verdict(struct check *c, const char *hex, struct db_sha256 *hash, uint64_t read)
{
    unsigned char digest[32];
    char actual[DB_SHA256_HEX_LEN + 1];
    db_sha256_final(hash, digest);
    db_sha256_hex(digest, actual);
    c->st->blob_bytes += read;
    if (strcmp(actual, hex) != 0)
        fault(c, "blob %s is damaged: its content has SHA-256 %s", hex, actual);
}

/* A blob row's file is missing: a fault unless a concurrent db_gc() took row and file since the
 * row was read. */
static enum db_result
check_missing(struct check *c, const char *hex, const char *path)
{
    bool still = true;
    enum db_result r = has_row(c->has_row, hex, &still);
    if (r == DB_OK && still)
        fault(c, "blob %s is missing: there is no file %s", hex, path);
    return r;
}

/* The object of a blob row in S3: there (HEAD), of its size, and its bytes of its hash (read
 * as a stream, not through the cache). */
static enum db_result
check_object(struct check *c, const char *hex, uint64_t bytes)
{
    struct db_s3store *s = db_blobstore(c->db)->s3;
    char key[DB_BLOB_PATH_MAX];
    db_s3store_key(s, hex, key, sizeof key);
    uint64_t size = 0;
    enum db_result r = db_s3store_stat(s, hex, &size, NULL);
    if (r == DB_NOT_FOUND) {
        bool still = true;
        r = has_row(c->has_row, hex, &still);
        if (r == DB_OK && still)
            fault(c, "blob %s is missing: there is no object %s", hex, key);
        return r;
    }
    struct db_sha256 hash;
    uint64_t read = 0;
    if (r != DB_OK) {
        fault(c, "blob %s: the object %s cannot be examined (HEAD failed)", hex, key);
    } else if (size != bytes) {
        fault(c, "blob %s is %llu bytes long, the database says %llu", hex,
              (unsigned long long)size, (unsigned long long)bytes);
    } else if (db_s3store_hash(s, hex, &hash, &read) != DB_OK) {
        fault(c, "blob %s: the object %s cannot be read", hex, key);
    } else {
        hash_verdict(c, hex, &hash, read);
    }
    return DB_OK;
}

static enum db_result
check_blob(struct check *c, const char *hex, uint64_t bytes)
{
    if (!db_blob_name_ok(hex)) {
        fault(c, "blob row \"%s\" is not a SHA-256 in hex", hex);
        return DB_OK;
    }
    c->st->blobs++;
    if (db_blobstore(c->db)->s3 != NULL)
        return check_object(c, hex, bytes);
    char path[DB_BLOB_PATH_MAX];
    db_blob_path(c->db, hex, path, sizeof path);
    int fd = -1;
    uint64_t size = 0;
    enum db_result r = db_blob_open(c->db, hex, &fd, &size);
    if (r == DB_NOT_FOUND)
        return check_missing(c, hex, path);
    if (r != DB_OK) {
        fault(c, "blob %s cannot be opened: %s", hex, strerror(errno));
        return DB_OK;
    }
    struct db_sha256 hash;
    uint64_t read = 0;
    int error = 0;
    if (size != bytes) {
        fault(c, "blob %s is %llu bytes long, the database says %llu", hex,
              (unsigned long long)size, (unsigned long long)bytes);
    } else if (db_hash_fd(fd, &hash, &read, &error) != DB_OK) {
        fault(c, "blob %s cannot be read: %s", hex, strerror(error));
    } else {
        hash_verdict(c, hex, &hash, read);
    }
    close(fd);
    return DB_OK;
}

/* Every blob row, a page at a time (no read transaction stays open while files are hashed). */
static enum db_result
check_blobs(struct check *c)
{
    struct db_blob page[CHECK_PAGE];
    char after[DB_SHA256_HEX_LEN + 1] = "";
    struct dbq *st = NULL;
    enum db_result r = db_result_of(dbq_prepare_v2(
        c->conn, "SELECT sha256, bytes FROM blobs WHERE sha256 > ?1 ORDER BY sha256 LIMIT ?2", -1,
        &st, NULL));
    for (size_t n = CHECK_PAGE; r == DB_OK && n == CHECK_PAGE;) {
        n = 0;
        dbq_reset(st);
        dbq_bind_text(st, 1, after, -1, SQLITE_TRANSIENT);
        dbq_bind_int(st, 2, CHECK_PAGE);
        int rc;
        while ((rc = dbq_step(st)) == SQLITE_ROW && n < CHECK_PAGE) {
            snprintf(page[n].sha256, sizeof page[n].sha256, "%s", col_text(st, 0));
            page[n].bytes = (uint64_t)dbq_column_int64(st, 1);
            n++;
        }
        r = rc == SQLITE_DONE || rc == SQLITE_ROW ? DB_OK : db_result_of(rc);
        dbq_reset(st);
        for (size_t i = 0; r == DB_OK && i < n; i++)
            r = check_blob(c, page[i].sha256, page[i].bytes);
        if (n > 0)
            snprintf(after, sizeof after, "%s", page[n - 1].sha256);
    }
    dbq_finalize(st);
    return r;
}

static enum db_result
count_orphan(void *arg, const char *hex, uint64_t bytes, int64_t mtime_ns)
{
    struct check *c = arg;
    bool referenced = true;
    enum db_result r = has_row(c->has_row, hex, &referenced);
    if (r == DB_OK && !referenced) {
        c->st->orphans++;
        c->st->orphan_bytes += bytes;
    }
    return r;
}

static void
count_tmp(void *arg, int dir_fd, const char *name, const struct stat *sb)
{
    ((struct check *)arg)->st->tmp_files++;
}

enum db_result
db_check(struct db *db, db_report_fn *report, void *arg, struct db_check_stats *out)
{
    struct db_check_stats stats = {0};
    struct check c = {.db = db, .report = report, .arg = arg, .st = &stats};
    enum db_result r;
    c.conn = db_reader_acquire(db, &r);
    if (c.conn != NULL)
        r = db_result_of(dbq_prepare_v2(c.conn, HAS_ROW_SQL, -1, &c.has_row, NULL));
    if (r == DB_OK)
        r = check_rows(&c);
    if (r == DB_OK)
        r = check_blobs(&c);
    uint64_t unreadable = 0;
    const struct db_blobstore *bs = db_blobstore(db);
    if (r == DB_OK) {
        enum db_result wr = each_blob(bs, count_orphan, &c, NULL, &unreadable);
        if (wr == DB_IO && bs->s3 != NULL)
            fault(&c, "the objects of the S3 store cannot be listed");
        else if (wr == DB_IO)
            fault(&c, "the blob directory %s cannot be read: %s", bs->root, strerror(errno));
        else
            r = wr;
    }
    if (unreadable > 0)
        fault(&c, "%llu entries of the blob directory %s cannot be read",
              (unsigned long long)unreadable, bs->root);
    if (r == DB_OK && each_tmp_file(bs, count_tmp, &c) != DB_OK)
        fault(&c, "the directory %s/tmp cannot be read: %s", bs->root, strerror(errno));
    dbq_finalize(c.has_row);
    db_reader_release(db, c.conn);
    if (out != NULL)
        *out = stats;
    if (r == DB_OK && stats.faults > 0)
        r = DB_CORRUPT;
    return r;
}
