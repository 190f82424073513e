/* The content-addressed blob store: temporary files, commit, look-up; see db_blobs.h. Garbage
 * collection and the check are in blobs_gc.c. */
#define _GNU_SOURCE 1 /* syncfs */
#include "db_internal.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* The longest name below the root: "/ab/cd/" and 64 hex digits, "/tmp/" and 64. */
#define LONGEST_BELOW_ROOT (sizeof "/ab/cd/" + DB_SHA256_HEX_LEN)

/* What a failed file operation means: DB_FULL when the disk (or a quota) is full, so that it is
 * answered 507 and clears once space is back; DB_IO for any other failure. */
static enum db_result
io_result(int error)
{
    return error == ENOSPC || error == EDQUOT ? DB_FULL : DB_IO;
}

static enum db_result
set_io(char *err, size_t errlen, const char *what, const char *path)
{
    if (err != NULL && errlen > 0)
        snprintf(err, errlen, "%s %s: %s", what, path, strerror(errno));
    return DB_IO;
}

int
db_make_dir(const char *path, bool *created)
{
    if (created != NULL)
        *created = false;
    if (mkdir(path, 0750) == 0) {
        if (created != NULL)
            *created = true;
        return 0;
    }
    if (errno != EEXIST)
        return -1;
    struct stat sb;
    if (stat(path, &sb) != 0)
        return -1;
    if (!S_ISDIR(sb.st_mode)) {
        errno = ENOTDIR;
        return -1;
    }
    return 0;
}

enum db_result
db_blobstore_open(struct db_blobstore *bs, const char *data_dir, const char *blobs_url,
                  uint64_t cache_bytes, char *err, size_t errlen)
{
    memset(bs, 0, sizeof *bs);
    bs->lock_fd = -1;
    size_t len = strlen(data_dir) + sizeof "/blobs";
    if (len + LONGEST_BELOW_ROOT > DB_BLOB_PATH_MAX) {
        if (err != NULL && errlen > 0)
            snprintf(err, errlen, "data directory %s: the path is too long", data_dir);
        return DB_IO;
    }
    bs->root = malloc(len);
    if (bs->root == NULL) {
        if (err != NULL && errlen > 0)
            snprintf(err, errlen, "out of memory");
        return DB_NOMEM;
    }
    snprintf(bs->root, len, "%s/blobs", data_dir);
    pthread_mutex_init(&bs->lock, NULL);
    bs->ready = true;

    char path[DB_BLOB_PATH_MAX];
    if (db_make_dir(bs->root, NULL) != 0)
        return set_io(err, errlen, "cannot create the blob directory", bs->root);
    snprintf(path, sizeof path, "%s/tmp", bs->root);
    if (db_make_dir(path, NULL) != 0)
        return set_io(err, errlen, "cannot create the blob directory", path);
    snprintf(path, sizeof path, "%s/.lock", bs->root);
    bs->lock_fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0640);
    if (bs->lock_fd < 0)
        return set_io(err, errlen, "cannot open the blob lock file", path);
    if (blobs_url != NULL && blobs_url[0] != '\0')
        return db_s3store_open(&bs->s3, bs->root, blobs_url, cache_bytes, err, errlen);
    return DB_OK;
}

void
db_blobstore_close(struct db_blobstore *bs)
{
    if (!bs->ready)
        return;
    if (bs->lock_fd >= 0)
        close(bs->lock_fd);
    db_s3store_free(&bs->s3);
    pthread_mutex_destroy(&bs->lock);
    free(bs->root);
    memset(bs, 0, sizeof *bs);
    bs->lock_fd = -1;
}

void
db_blobstore_lock(struct db_blobstore *bs)
{
    pthread_mutex_lock(&bs->lock);
    /* Without flock (some network file systems) the threads of this process still exclude
     * each other; only a second process could then race. */
    while (flock(bs->lock_fd, LOCK_EX) != 0 && errno == EINTR)
        ;
}

void
db_blobstore_unlock(struct db_blobstore *bs)
{
    flock(bs->lock_fd, LOCK_UN);
    pthread_mutex_unlock(&bs->lock);
}

void
db_blobstore_lock_shared(struct db_blobstore *bs, int *fd)
{
    char path[DB_BLOB_PATH_MAX];
    snprintf(path, sizeof path, "%s/.lock", bs->root);
    *fd = open(path, O_RDWR | O_CLOEXEC | O_NOFOLLOW);
    /* flock conflicts between open files, also of one process: a shared lock on a file of its
     * own waits for db_blobstore_lock()'s exclusive one on lock_fd, and the reverse. */
    while (*fd >= 0 && flock(*fd, LOCK_SH) != 0 && errno == EINTR)
        ;
}

void
db_blobstore_unlock_shared(int fd)
{
    if (fd >= 0)
        close(fd); /* releases the lock */
}

int64_t
db_mtime_ns(const struct stat *sb)
{
    return (int64_t)sb->st_mtim.tv_sec * 1000000000 + sb->st_mtim.tv_nsec;
}

int
db_fsync_dir(const char *path)
{
    int fd = open(path, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0)
        return -1;
    int rc = fsync(fd);
    int saved = errno;
    close(fd);
    errno = saved;
    return rc;
}

bool
db_blob_name_ok(const char *hex)
{
    if (hex == NULL)
        return false;
    for (size_t i = 0; i < DB_SHA256_HEX_LEN; i++)
        if (!((hex[i] >= '0' && hex[i] <= '9') || (hex[i] >= 'a' && hex[i] <= 'f')))
            return false;
    return hex[DB_SHA256_HEX_LEN] == '\0';
}

/* <root>/ab/cd/<hex>; the name must be valid. */
static void
blob_path(const struct db_blobstore *bs, const char *hex, char buf[DB_BLOB_PATH_MAX])
{
    snprintf(buf, DB_BLOB_PATH_MAX, "%s/%.2s/%.2s/%s", bs->root, hex, hex + 2, hex);
}

enum db_result
db_blob_path(struct db *db, const char *hex, char *buf, size_t len)
{
    if (!db_blob_name_ok(hex) || db_blobstore(db)->s3 != NULL)
        return DB_ERROR;
    char path[DB_BLOB_PATH_MAX];
    blob_path(db_blobstore(db), hex, path);
    if (strlen(path) >= len)
        return DB_ERROR;
    memcpy(buf, path, strlen(path) + 1);
    return DB_OK;
}

enum db_result
db_blob_open(struct db *db, const char *hex, int *fd, uint64_t *bytes)
{
    *fd = -1;
    if (!db_blob_name_ok(hex))
        return DB_ERROR;
    const struct db_blobstore *bs = db_blobstore(db);
    if (bs->s3 != NULL)
        return db_s3store_open_blob(bs->s3, hex, fd, bytes);
    char path[DB_BLOB_PATH_MAX];
    blob_path(bs, hex, path);
    int f = open(path, O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    if (f < 0)
        return errno == ENOENT ? DB_NOT_FOUND : DB_IO;
    struct stat sb;
    if (fstat(f, &sb) != 0) {
        close(f);
        return DB_IO;
    }
    if (bytes != NULL)
        *bytes = (uint64_t)sb.st_size;
    *fd = f;
    return DB_OK;
}

enum db_result
db_hash_fd(int fd, struct db_sha256 *hash, uint64_t *bytes, int *error)
{
    unsigned char buf[64 * 1024];
    db_sha256_init(hash);
    *bytes = 0;
    for (;;) {
        ssize_t n = pread(fd, buf, sizeof buf, (off_t)*bytes);
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0) {
            *error = errno;
            return DB_IO;
        }
        if (n == 0)
            return DB_OK;
        db_sha256_update(hash, buf, (size_t)n);
        *bytes += (uint64_t)n;
    }
}

/* ---- temporary files ------------------------------------------------------------------------- */

enum db_result
db_blob_tmp_open(struct db *db, struct db_blob_tmp *tmp)
{
    memset(tmp, 0, sizeof *tmp);
    tmp->fd = -1;
    db_sha256_init(&tmp->hash);
    const struct db_blobstore *bs = db_blobstore(db);
    /* A random name, created exclusively: a collision (never, in practice) just tries again. */
    for (int attempt = 0; attempt < 8; attempt++) {
        unsigned char rnd[32];
        if (getrandom(rnd, sizeof rnd, 0) != (ssize_t)sizeof rnd) {
            tmp->error = errno;
            return DB_IO;
        }
        char name[DB_SHA256_HEX_LEN + 1];
        db_sha256_hex(rnd, name);
        snprintf(tmp->path, sizeof tmp->path, "%s/tmp/%s", bs->root, name);
        tmp->fd = open(tmp->path, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0640);
        if (tmp->fd >= 0)
            return DB_OK;
        if (errno != EEXIST)
            break;
    }
    tmp->error = errno;
    tmp->path[0] = '\0';
    return io_result(tmp->error);
}

enum db_result
db_blob_tmp_write(struct db_blob_tmp *tmp, const void *data, size_t len)
{
    if (tmp->fd < 0)
        return DB_ERROR;
    if (tmp->error != 0)
        return io_result(tmp->error);
    const unsigned char *p = data;
    while (len > 0) {
        ssize_t n = write(tmp->fd, p, len);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0) {
            tmp->error = n < 0 ? errno : ENOSPC;
            return io_result(tmp->error);
        }
        if (!tmp->unhashed)
            db_sha256_update(&tmp->hash, p, (size_t)n);
        tmp->bytes += (uint64_t)n;
        p += n;
        len -= (size_t)n;
    }
    return DB_OK;
}

enum db_result
db_blob_tmp_rehash(struct db_blob_tmp *tmp)
{
    if (tmp->fd < 0)
        return DB_ERROR;
    if (tmp->error != 0)
        return DB_IO;
    return db_hash_fd(tmp->fd, &tmp->hash, &tmp->bytes, &tmp->error);
}

void
db_blob_tmp_digest(const struct db_blob_tmp *tmp, char hex[DB_SHA256_HEX_LEN + 1])
{
    struct db_sha256 copy = tmp->hash;
    unsigned char digest[32];
    db_sha256_final(&copy, digest);
    db_sha256_hex(digest, hex);
}

void
db_blob_tmp_discard(struct db_blob_tmp *tmp)
{
    if (tmp->fd >= 0)
        close(tmp->fd);
    if (tmp->path[0] != '\0')
        unlink(tmp->path);
    tmp->fd = -1;
    tmp->path[0] = '\0';
}

/* Creates <root>/ab and <root>/ab/cd as needed, fsyncing the parent of a directory it made. */
static int
make_blob_dirs(const struct db_blobstore *bs, const char *hex)
{
    char path[DB_BLOB_PATH_MAX];
    bool created;
    snprintf(path, sizeof path, "%s/%.2s", bs->root, hex);
    if (db_make_dir(path, &created) != 0 || (created && db_fsync_dir(bs->root) != 0))
        return -1;
    char parent[DB_BLOB_PATH_MAX];
    memcpy(parent, path, strlen(path) + 1);
    snprintf(path, sizeof path, "%s/%.2s/%.2s", bs->root, hex, hex + 2);
    if (db_make_dir(path, &created) != 0 || (created && db_fsync_dir(parent) != 0))
        return -1;
    return 0;
}

static enum db_result blob_commit(struct db *db, struct db_blob_tmp *tmp, struct db_blob *out,
                                  bool *existed, bool sync);

enum db_result
db_blob_commit(struct db *db, struct db_blob_tmp *tmp, struct db_blob *out, bool *existed)
{
    return blob_commit(db, tmp, out, existed, true);
}

enum db_result
db_blob_commit_unsynced(struct db *db, struct db_blob_tmp *tmp, struct db_blob *out, bool *existed)
{
    return blob_commit(db, tmp, out, existed, false);
}

enum db_result
db_blob_sync(struct db *db)
{
    struct db_blobstore *bs = db_blobstore(db);
    if (bs->s3 != NULL)
        return DB_OK; /* every commit stored its object before it returned */
    int fd = open(bs->root, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0)
        return DB_IO;
    int rc = syncfs(fd);
    int saved = errno;
    close(fd);
    return rc == 0 ? DB_OK : io_result(saved);
}

static enum db_result
blob_commit(struct db *db, struct db_blob_tmp *tmp, struct db_blob *out, bool *existed, bool sync)
{
    struct db_blobstore *bs = db_blobstore(db);
    bool dummy;
    if (existed == NULL)
        existed = &dummy;
    *existed = false;
    if (tmp->fd < 0 || tmp->path[0] == '\0' || tmp->unhashed)
        return DB_ERROR;
    enum db_result r = DB_OK;
    char hex[DB_SHA256_HEX_LEN + 1], final[DB_BLOB_PATH_MAX], dir[DB_BLOB_PATH_MAX];
    struct stat sb;
    if (tmp->error != 0) {
        r = DB_IO;
        goto fail;
    }
    if (fstat(tmp->fd, &sb) != 0) {
        tmp->error = errno;
        r = DB_IO;
        goto fail;
    }
    if ((uint64_t)sb.st_size != tmp->bytes) { /* written behind our back, not rehashed */
        r = DB_ERROR;
        goto fail;
    }
    db_blob_tmp_digest(tmp, hex);
    if (bs->s3 != NULL) {
        /* The object is stored when the PUT returns: durable, whatever `sync` says. */
        r = db_s3store_commit(bs, tmp, hex, existed);
        if (r == DB_OK) {
            memcpy(out->sha256, hex, sizeof hex);
            out->bytes = tmp->bytes;
        }
        goto fail;
    }
    /* The modification time is the commit time: db_gc() keeps a file without a row while it is
     * younger than the grace period, and the row follows the commit within seconds. */
    if (futimens(tmp->fd, NULL) != 0 || (sync && fsync(tmp->fd) != 0) ||
        make_blob_dirs(bs, hex) != 0) {
        tmp->error = errno;
        r = DB_IO;
        goto fail;
    }
    blob_path(bs, hex, final);
    /* Under the store lock, db_gc() either removed an old file before the rename or sees the
     * fresh one after it: it never removes a file it did not judge. */
    db_blobstore_lock(bs);
    *existed = access(final, F_OK) == 0;
    int rc = rename(tmp->path, final);
    int saved = errno;
    db_blobstore_unlock(bs);
    if (rc != 0) {
        tmp->error = saved;
        r = DB_IO;
        goto fail;
    }
    tmp->path[0] = '\0'; /* renamed: nothing left to remove */
    snprintf(dir, sizeof dir, "%s/%.2s/%.2s", bs->root, hex, hex + 2);
    if (sync && db_fsync_dir(dir) != 0) {
        /* In place but perhaps not durable: no row may name it. db_gc() collects it. */
        tmp->error = errno;
        r = DB_IO;
        goto fail;
    }
    /* blobs/tmp, where the name went away, is not synced: should a crash bring the name back,
     * it is a stale temporary file, which gc removes; an fsync per upload would buy nothing */
    memcpy(out->sha256, hex, sizeof hex);
    out->bytes = tmp->bytes;
fail:
    db_blob_tmp_discard(tmp);
    return r == DB_IO ? io_result(tmp->error) : r;
}

enum db_result
db_blob_remove_if_old(struct db *db, const char *hex, int64_t cutoff_ns, bool *removed,
                      uint64_t *bytes)
{
    bool gone = false;
    uint64_t size = 0;
    enum db_result r = DB_OK;
    struct db_blobstore *bs = db_blobstore(db);
    if (!db_blob_name_ok(hex))
        return DB_ERROR;
    db_blobstore_lock(bs);
    if (bs->s3 != NULL) {
        int64_t mtime_ns = 0;
        r = db_s3store_stat(bs->s3, hex, &size, &mtime_ns);
        if (r == DB_NOT_FOUND) {
            r = DB_OK;
        } else if (r == DB_OK && mtime_ns <= cutoff_ns) {
            r = db_s3store_delete(bs->s3, hex);
            gone = r == DB_OK;
        }
    } else {
        char path[DB_BLOB_PATH_MAX];
        blob_path(bs, hex, path);
        struct stat sb;
        if (lstat(path, &sb) != 0) {
            if (errno != ENOENT)
                r = DB_IO;
        } else if (S_ISREG(sb.st_mode) && db_mtime_ns(&sb) <= cutoff_ns) {
            size = (uint64_t)sb.st_size;
            gone = unlink(path) == 0;
            if (!gone)
                r = DB_IO;
        }
    }
    db_blobstore_unlock(bs);
    if (removed != NULL)
        *removed = gone;
    if (bytes != NULL)
        *bytes = gone ? size : 0;
    return r;
}

bool
db_blob_committed(struct db *db, const struct db_blob *blob)
{
    struct db_blobstore *bs = db_blobstore(db);
    if (!db_blob_name_ok(blob->sha256))
        return false;
    if (bs->s3 == NULL) {
        char path[DB_BLOB_PATH_MAX];
        struct stat sb;
        blob_path(bs, blob->sha256, path);
        return stat(path, &sb) == 0 && (uint64_t)sb.st_size == blob->bytes;
    }
    /* The cached copy when there is one (the commit left it there), else the object itself. */
    uint64_t size = 0;
    char path[DB_BLOB_PATH_MAX];
    snprintf(path, sizeof path, "%s/cache/%.2s/%.2s/%s", bs->root, blob->sha256, blob->sha256 + 2,
             blob->sha256);
    struct stat sb;
    if (stat(path, &sb) == 0)
        return (uint64_t)sb.st_size == blob->bytes;
    return db_s3store_stat(bs->s3, blob->sha256, &size, NULL) == DB_OK && size == blob->bytes;
}

bool
db_blob_at_hand(struct db *db, const char *hex)
{
    struct db_blobstore *bs = db_blobstore(db);
    if (bs->s3 == NULL)
        return true;
    if (!db_blob_name_ok(hex))
        return true; /* db_blob_open() refuses it at once */
    char path[DB_BLOB_PATH_MAX];
    snprintf(path, sizeof path, "%s/cache/%.2s/%.2s/%s", bs->root, hex, hex + 2, hex);
    return access(path, F_OK) == 0;
}

void
db_blob_stats(struct db *db, struct db_blob_stats *out)
{
    memset(out, 0, sizeof *out);
    struct db_blobstore *bs = db_blobstore(db);
    if (bs->s3 != NULL)
        db_s3store_stats(bs->s3, out);
}

enum db_result
db_blob_row_insert(struct dbc *w, const struct db_blob *blob)
{
    if (!db_blob_name_ok(blob->sha256) || blob->bytes > INT64_MAX)
        return DB_ERROR;
    struct dbq *st = NULL;
    enum db_result r = db_result_of(
        dbq_prepare_v2(w,
                       "INSERT INTO blobs (sha256, bytes, created_at) VALUES (?1, ?2, ?3) "
                       "ON CONFLICT (sha256) DO NOTHING",
                       -1, &st, NULL));
    if (r == DB_OK) {
        dbq_bind_text(st, 1, blob->sha256, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 2, (int64_t)blob->bytes);
        dbq_bind_int64(st, 3, (int64_t)time(NULL));
        r = db_result_of(dbq_step(st));
    }
    dbq_finalize(st);
    return r;
}
