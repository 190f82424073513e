/* Online backup and store sizes; see db_backup.h. */
#include "db_backup.h"

#include "db_internal.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* Pages copied per sqlite3_backup_step(): small enough for a lively progress line. */
#define BACKUP_STEP_PAGES 1024

/* ---- sizes ------------------------------------------------------------------------------- */

/* Runs sql (one row of two integers) on conn into *a and *b. */
static enum db_result
two_ints(struct dbc *conn, const char *sql, uint64_t *a, uint64_t *b)
{
    struct dbq *st;
    int rc = db_prepare(conn, sql, &st);
    if (rc != SQLITE_OK)
        return db_result_of(rc);
    enum db_result r = db_row_result(dbq_step(st));
    if (r == DB_OK) {
        *a = (uint64_t)dbq_column_int64(st, 0);
        *b = (uint64_t)dbq_column_int64(st, 1);
    }
    db_finish(st);
    return r;
}

enum db_result
db_sizes(struct db *db, struct db_sizes *out)
{
    memset(out, 0, sizeof *out);
    enum db_result r;
    struct dbc *conn = db_reader_acquire(db, &r);
    if (conn == NULL)
        return r;
    uint64_t pages = 0, page_size = 0;
    r = dbc_dialect(conn) == DBQ_PG
            ? two_ints(conn, "SELECT pg_database_size(current_database()), 1", &pages, &page_size)
            : two_ints(conn,
                       "SELECT page_count, page_size FROM pragma_page_count, pragma_page_size",
                       &pages, &page_size);
    if (r == DB_OK)
        r = two_ints(conn, "SELECT count(*), coalesce(sum(bytes), 0) FROM blobs", &out->blobs,
                     &out->blob_bytes);
    if (r == DB_OK)
        r = two_ints(conn,
                     "SELECT count(*), coalesce(sum(b.bytes), 0) FROM derivatives d "
                     "JOIN blobs b ON b.sha256 = d.sha256",
                     &out->derivatives, &out->derivative_bytes);
    out->db_bytes = pages * page_size;
    const char *file = dbc_sqlite(conn) ? sqlite3_db_filename(dbc_sqlite(conn), "main") : NULL;
    char wal[DB_BLOB_PATH_MAX];
    struct stat sb;
    if (file != NULL && snprintf(wal, sizeof wal, "%s-wal", file) < (int)sizeof wal &&
        stat(wal, &sb) == 0)
        out->wal_bytes = (uint64_t)sb.st_size;
    db_reader_release(db, conn);
    return r;
}

/* ---- backup ------------------------------------------------------------------------------ */

struct backup {
    struct db *db;
    const char *dest;
    db_backup_progress_fn *progress;
    void *arg;
    struct db_backup_stats *st;
    char *err;
    size_t errlen;
    struct db_blob *blobs; /* what the snapshot references, by name */
    size_t n_blobs, cap_blobs;
};

/* mkdir that takes an existing directory; 0 or -1 (errno). */
static int
make_dir(const char *path)
{
    if (mkdir(path, 0750) == 0)
        return 0;
    struct stat sb;
    return errno == EEXIST && stat(path, &sb) == 0 && S_ISDIR(sb.st_mode) ? 0 : -1;
}

/* Makes dest (absent, or an empty directory) and dest/blobs. */
static enum db_result
make_dest(struct backup *b)
{
    if (mkdir(b->dest, 0750) != 0) {
        DIR *d = errno == EEXIST ? opendir(b->dest) : NULL;
        if (d == NULL) {
            snprintf(b->err, b->errlen, "cannot make %s: %s", b->dest, strerror(errno));
            return DB_IO;
        }
        bool empty = true;
        for (struct dirent *e; empty && (e = readdir(d)) != NULL;)
            empty = strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0;
        closedir(d);
        if (!empty) {
            snprintf(b->err, b->errlen, "%s is not empty: back up into a new directory", b->dest);
            return DB_CONFLICT;
        }
    }
    char path[DB_BLOB_PATH_MAX];
    snprintf(path, sizeof path, "%s/blobs", b->dest);
    if (make_dir(path) != 0) {
        snprintf(b->err, b->errlen, "cannot make %s: %s", path, strerror(errno));
        return DB_IO;
    }
    return DB_OK;
}

static enum db_result
blob_add(struct backup *b, const char *sha256, uint64_t bytes)
{
    if (b->n_blobs == b->cap_blobs) {
        size_t cap = b->cap_blobs ? b->cap_blobs * 2 : 1024;
        struct db_blob *grown = realloc(b->blobs, cap * sizeof *grown);
        if (grown == NULL)
            return DB_NOMEM;
        b->blobs = grown;
        b->cap_blobs = cap;
    }
    struct db_blob *x = &b->blobs[b->n_blobs++];
    snprintf(x->sha256, sizeof x->sha256, "%s", sha256);
    x->bytes = bytes;
    return DB_OK;
}

/* Copies the database from one read transaction on a reader, and lists the blobs that same
 * snapshot references, into <dest>/idmat.db.partial. */
static enum db_result
copy_database(struct backup *b, const char *partial)
{
    enum db_result r;
    struct dbc *src = db_reader_acquire(b->db, &r);
    if (src == NULL) {
        snprintf(b->err, b->errlen, "no reader connection: %s", db_result_name(r));
        return r;
    }
    sqlite3 *dst = NULL;
    /* The snapshot: a read transaction begun by its first read, held until the blob list is
     * in. sqlite3_backup_step() uses the source's open transaction, so every step reads the
     * same moment, and writes by the server (other connections) never restart the copy. */
    r = db_result_of(dbc_exec(src, "BEGIN; SELECT count(*) FROM sqlite_schema", NULL, NULL, NULL));
    if (r != DB_OK) {
        snprintf(b->err, b->errlen, "cannot begin the snapshot: %s", dbc_errmsg(src));
        goto out;
    }
    int rc = sqlite3_open_v2(partial, &dst, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, NULL);
    sqlite3_backup *bk =
        rc == SQLITE_OK ? sqlite3_backup_init(dst, "main", dbc_sqlite(src), "main") : NULL;
    if (bk == NULL) {
        r = rc == SQLITE_OK ? db_result_of(sqlite3_errcode(dst)) : db_result_of(rc);
        snprintf(b->err, b->errlen, "cannot start the copy into %s: %s", partial,
                 dst ? sqlite3_errmsg(dst) : sqlite3_errstr(rc));
        goto out;
    }
    do {
        rc = sqlite3_backup_step(bk, BACKUP_STEP_PAGES);
        if (b->progress != NULL)
            b->progress(b->arg, DB_BACKUP_DATABASE,
                        (uint64_t)(sqlite3_backup_pagecount(bk) - sqlite3_backup_remaining(bk)),
                        (uint64_t)sqlite3_backup_pagecount(bk));
        if (rc == SQLITE_BUSY || rc == SQLITE_LOCKED) {
            struct timespec ts = {0, 20 * 1000000L};
            nanosleep(&ts, NULL);
        }
    } while (rc == SQLITE_OK || rc == SQLITE_BUSY || rc == SQLITE_LOCKED);
    b->st->pages = (uint64_t)sqlite3_backup_pagecount(bk);
    sqlite3_backup_finish(bk);
    if (rc != SQLITE_DONE) {
        r = db_result_of(rc);
        snprintf(b->err, b->errlen, "copying the database failed: %s", sqlite3_errstr(rc));
        goto out;
    }
    rc = sqlite3_errcode(dst);
    if (rc != SQLITE_OK) {
        r = db_result_of(rc);
        snprintf(b->err, b->errlen, "writing %s failed: %s", partial, sqlite3_errmsg(dst));
        goto out;
    }
    /* the blobs of the same snapshot */
    struct dbq *st;
    rc = db_prepare(src, "SELECT sha256, bytes FROM blobs ORDER BY sha256", &st);
    if (rc != SQLITE_OK) {
        r = db_result_of(rc);
        goto out;
    }
    while ((rc = dbq_step(st)) == SQLITE_ROW && r == DB_OK)
        r = blob_add(b, (const char *)dbq_column_text(st, 0), (uint64_t)dbq_column_int64(st, 1));
    db_finish(st);
    if (r == DB_OK && rc != SQLITE_DONE)
        r = db_result_of(rc);
    if (r != DB_OK)
        snprintf(b->err, b->errlen, "listing the blobs failed: %s", db_result_name(r));
out:
    if (dst != NULL && sqlite3_close(dst) != SQLITE_OK && r == DB_OK) {
        r = DB_IO;
        snprintf(b->err, b->errlen, "closing %s failed", partial);
    }
    dbc_exec(src, "COMMIT", NULL, NULL, NULL); /* ends the read transaction */
    db_reader_release(b->db, src);
    return r;
}

/* Copies the open file in to path (a temporary name beside it first), durably. */
static int
copy_file(int in, const char *path)
{
    char tmp[DB_BLOB_PATH_MAX + 96];
    snprintf(tmp, sizeof tmp, "%s.part", path);
    int out = open(tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
    if (out < 0)
        return -1;
    char buf[64 * 1024];
    off_t pos = 0;
    for (;;) {
        ssize_t n = pread(in, buf, sizeof buf, pos);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0) {
            if (n == 0)
                break;
            goto fail;
        }
        for (ssize_t w = 0; w < n;) {
            ssize_t k = write(out, buf + w, (size_t)(n - w));
            if (k < 0 && errno == EINTR)
                continue;
            if (k < 0)
                goto fail;
            w += k;
        }
        pos += n;
    }
    if (fsync(out) != 0 || close(out) != 0) {
        out = -1;
        goto fail;
    }
    if (rename(tmp, path) != 0) {
        int saved = errno;
        unlink(tmp);
        errno = saved;
        return -1;
    }
    return 0;
fail:;
    int saved = errno;
    if (out >= 0)
        close(out);
    unlink(tmp);
    errno = saved;
    return -1;
}

/* Places blob x under dest: linked or copied, then read back and checked. */
static enum db_result
place_blob(struct backup *b, const struct db_blob *x, char *dir, size_t dirlen)
{
    char src[DB_BLOB_PATH_MAX], dst[DB_BLOB_PATH_MAX + 80];
    if (db_blob_path(b->db, x->sha256, src, sizeof src) != DB_OK) {
        snprintf(b->err, b->errlen, "the blob row %s has no valid name", x->sha256);
        return DB_CORRUPT;
    }
    snprintf(dir, dirlen, "%s/blobs/%.2s", b->dest, x->sha256);
    if (make_dir(dir) != 0)
        goto io;
    snprintf(dir, dirlen, "%s/blobs/%.2s/%.2s", b->dest, x->sha256, x->sha256 + 2);
    if (make_dir(dir) != 0)
        goto io;
    snprintf(dst, sizeof dst, "%s/%s", dir, x->sha256);

    /* Under the store lock the blob cannot be removed or replaced while it is linked or
     * opened; the copy itself reads the open file outside the lock. */
    struct db_blobstore *bs = db_blobstore(b->db);
    int in = -1, link_errno = 0;
    db_blobstore_lock(bs);
    bool linked = link(src, dst) == 0 || errno == EEXIST;
    if (!linked) {
        link_errno = errno;
        in = open(src, O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    }
    db_blobstore_unlock(bs);
    if (!linked && in < 0) {
        int e = link_errno == ENOENT ? ENOENT : errno;
        snprintf(b->err, b->errlen,
                 e == ENOENT ? "the blob %s that the database references is missing (removed by "
                               "gc during the backup? run it again; else run idmatd check)"
                             : "cannot read the blob %s: %s",
                 x->sha256, strerror(e));
        return e == ENOENT ? DB_CORRUPT : DB_IO;
    }
    if (!linked) {
        int rc = copy_file(in, dst);
        close(in);
        if (rc != 0)
            goto io;
        b->st->copied++;
    } else {
        b->st->linked++;
    }

    /* read back what the destination holds */
    int fd = open(dst, O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    if (fd < 0)
        goto io;
    struct db_sha256 h;
    uint64_t bytes = 0;
    int error = 0;
    enum db_result r = db_hash_fd(fd, &h, &bytes, &error);
    close(fd);
    if (r != DB_OK) {
        errno = error;
        goto io;
    }
    unsigned char digest[32];
    char hex[DB_SHA256_HEX_LEN + 1];
    db_sha256_final(&h, digest);
    db_sha256_hex(digest, hex);
    if (strcmp(hex, x->sha256) != 0 || bytes != x->bytes) {
        snprintf(b->err, b->errlen,
                 "the blob %s is damaged in the source (%llu bytes hashing to %s, its row says "
                 "%llu bytes): run idmatd check",
                 x->sha256, (unsigned long long)bytes, hex, (unsigned long long)x->bytes);
        unlink(dst);
        return DB_CORRUPT;
    }
    b->st->blobs++;
    b->st->blob_bytes += bytes;
    return DB_OK;
io:
    snprintf(b->err, b->errlen, "cannot place the blob %s under %s: %s", x->sha256, b->dest,
             strerror(errno));
    return DB_IO;
}

/* Places every listed blob; each leaf directory is fsynced once its blobs are in (the list is
 * sorted, so a directory's blobs come together). */
static enum db_result
copy_blobs(struct backup *b)
{
    char dir[DB_BLOB_PATH_MAX], last[DB_BLOB_PATH_MAX] = "";
    for (size_t i = 0; i < b->n_blobs; i++) {
        enum db_result r = place_blob(b, &b->blobs[i], dir, sizeof dir);
        if (r != DB_OK)
            return r;
        if (strcmp(dir, last) != 0) {
            if (last[0] != '\0' && db_fsync_dir(last) != 0)
                goto io;
            memcpy(last, dir, strlen(dir) + 1);
        }
        if (b->progress != NULL)
            b->progress(b->arg, DB_BACKUP_BLOBS, i + 1, b->n_blobs);
    }
    if (last[0] != '\0' && db_fsync_dir(last) != 0)
        goto io;
    /* the directories made above: the names in blobs/ and blobs/ab */
    char prev[3] = "";
    for (size_t i = 0; i < b->n_blobs; i++) {
        if (strncmp(prev, b->blobs[i].sha256, 2) == 0)
            continue;
        memcpy(prev, b->blobs[i].sha256, 2);
        snprintf(dir, sizeof dir, "%s/blobs/%.2s", b->dest, b->blobs[i].sha256);
        if (db_fsync_dir(dir) != 0)
            goto io;
    }
    snprintf(dir, sizeof dir, "%s/blobs", b->dest);
    if (db_fsync_dir(dir) != 0)
        goto io;
    return DB_OK;
io:
    snprintf(b->err, b->errlen, "cannot sync %s: %s", dir, strerror(errno));
    return DB_IO;
}

enum db_result
db_backup(struct db *db, const char *dest_dir, db_backup_progress_fn *progress, void *arg,
          struct db_backup_stats *stats, char *err, size_t errlen)
{
    struct db_backup_stats ignored;
    struct db_backup_stats *st = stats ? stats : &ignored;
    memset(st, 0, sizeof *st);
    if (db_is_pg(db) || db_blobstore(db)->s3 != NULL) {
        snprintf(err, errlen,
                 "idmatd backup copies an SQLite installation; back up PostgreSQL with pg_dump "
                 "and the S3 bucket with its versioning or replication (see README)");
        return DB_ERROR;
    }
    struct backup b = {.db = db,
                       .dest = dest_dir,
                       .progress = progress,
                       .arg = arg,
                       .st = st,
                       .err = err,
                       .errlen = errlen};
    char partial[DB_BLOB_PATH_MAX], final[DB_BLOB_PATH_MAX];
    snprintf(partial, sizeof partial, "%s/idmat.db.partial", dest_dir);
    snprintf(final, sizeof final, "%s/idmat.db", dest_dir);
    enum db_result r = make_dest(&b);
    if (r == DB_OK) {
        unlink(partial); /* of an earlier attempt */
        r = copy_database(&b, partial);
    }
    if (r == DB_OK)
        r = copy_blobs(&b);
    if (r == DB_OK) {
        /* the database last: only a complete backup has one */
        int fd = open(partial, O_RDONLY | O_CLOEXEC);
        bool ok = fd >= 0 && fsync(fd) == 0;
        if (fd >= 0)
            close(fd);
        if (!ok || rename(partial, final) != 0 || db_fsync_dir(dest_dir) != 0) {
            snprintf(err, errlen, "cannot put %s in place: %s", final, strerror(errno));
            r = DB_IO;
        }
    }
    free(b.blobs);
    return r;
}
