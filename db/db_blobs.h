/*
 * db_blobs: the content-addressed blob store. A blob is a file named by the SHA-256 of its
 * bytes, <data-dir>/blobs/ab/cd/<sha256> (ab, cd: the first two pairs of hex digits), shared by
 * every project and by the derivatives; the same bytes are stored once.
 *
 * A blob is written in two steps. First a temporary file in <data-dir>/blobs/tmp is filled and
 * hashed as the bytes arrive (db_blob_tmp_*); nothing the database knows of points at it, and a
 * crash leaves only a temporary file that db_gc() removes after the grace period. Then
 * db_blob_commit() makes it durable under its name: fsync the file, rename it into place, fsync
 * both directories. Only after that does a database row refer to it (db_image_put() inserts the
 * blob row and the image row in one transaction), so no row ever names a missing file. A blob
 * that a failed or crashed writer committed but never referenced is a file without a row; it,
 * and a blob that nothing references any more, is collected by db_gc() once older than the
 * grace period, which must therefore be longer than any commit-to-row delay (seconds).
 *
 * db_check() verifies the whole store: SQLite's integrity and foreign keys, every blob row's file
 * present with its size and hash, every image and derivative row's blob row present.
 *
 * Thread-safe: a struct db_blob_tmp belongs to one thread at a time; db_gc() and db_blob_commit()
 * coordinate through a lock (in the process and across processes, so `idmatd gc` may run next to
 * a server).
 */
#ifndef DB_BLOBS_H
#define DB_BLOBS_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "db.h"
#include "db_sha256.h"

#define DB_SHA256_HEX_LEN 64
#define DB_BLOB_PATH_MAX 4096

/* A blob made durable by db_blob_commit(): its name and size. */
struct db_blob {
    char sha256[DB_SHA256_HEX_LEN + 1]; /* lower-case hex */
    uint64_t bytes;
};

/* A temporary file being filled. Plain storage the caller owns (on the stack or inside request
 * state); every db_blob_tmp_open() that succeeded ends in db_blob_commit() or
 * db_blob_tmp_discard(). */
struct db_blob_tmp {
    int fd;                      /* open read-write; -1 when closed */
    char path[DB_BLOB_PATH_MAX]; /* "" when there is no file */
    struct db_sha256 hash;       /* of the bytes written so far (or rehashed) */
    uint64_t bytes;              /* bytes written so far */
    int error;                   /* errno of the first failed write, 0 if none (ENOSPC...) */
    bool unhashed; /* set after opening: the bytes are not hashed (a body read, never stored
                      as it is: a data-set archive); db_blob_commit() refuses it */
};

/* Creates a new, empty temporary file in <data-dir>/blobs/tmp (mode 0640, unique name, created
 * exclusively). DB_FULL when the disk is full (ENOSPC, EDQUOT), DB_IO when it cannot otherwise
 * (tmp->error says why). */
enum db_result db_blob_tmp_open(struct db *db, struct db_blob_tmp *tmp);

/* Appends len bytes to the file and to the hash; short writes and EINTR are retried. DB_FULL
 * when the disk is full, DB_IO when the file system refuses otherwise (tmp->error says why); a
 * failure sticks, so later writes and db_blob_commit() fail too. */
enum db_result db_blob_tmp_write(struct db_blob_tmp *tmp, const void *data, size_t len);

/* Recomputes the hash and byte count from the file's content, for a file that someone else
 * wrote through tmp->fd (an encoder, say). Call it before db_blob_commit() in that case. */
enum db_result db_blob_tmp_rehash(struct db_blob_tmp *tmp);

/* The SHA-256 of the bytes so far as 64 hex digits; tmp is unchanged and may grow further. */
void db_blob_tmp_digest(const struct db_blob_tmp *tmp, char hex[DB_SHA256_HEX_LEN + 1]);

/* Closes and removes the temporary file. Safe on a tmp that is closed already. */
void db_blob_tmp_discard(struct db_blob_tmp *tmp);

/*
 * Makes the temporary file the blob named by its hash: fsyncs it, renames it to
 * blobs/ab/cd/<sha256> (creating the directories), fsyncs the directories, and fills *out. When
 * a blob of that hash exists already the new file replaces it (the bytes are the same, and a
 * damaged copy is repaired on the way); *existed (may be NULL) says so. On every return the
 * temporary file is gone: renamed, or discarded on failure (DB_FULL when the disk is full,
 * DB_IO for another failure of the file system; DB_ERROR when the file's
 * size does not match what was written or rehashed: a misuse). No database row is written: the
 * caller's transaction inserts it (db_image_put()), soon, since db_gc() collects a blob without
 * a row after the grace period.
 */
enum db_result db_blob_commit(struct db *db, struct db_blob_tmp *tmp, struct db_blob *out,
                              bool *existed);

/* db_blob_commit without its fsyncs (the file's and the directories'), for a writer of many
 * blobs at once (a data-set import): the file is in place under its name but not durable until
 * db_blob_sync() returned DB_OK, and no row may name it before. One syncfs() then costs what
 * three fsyncs per blob would. */
enum db_result db_blob_commit_unsynced(struct db *db, struct db_blob_tmp *tmp, struct db_blob *out,
                                       bool *existed);
/* Makes everything written to the blob store so far durable (syncfs of its file system); DB_FULL
 * or DB_IO when the file system reports a failure. */
enum db_result db_blob_sync(struct db *db);

/* True when hex is 64 lower-case hex digits (and so a safe file name). */
bool db_blob_name_ok(const char *hex);

/* Writes the file name of blob hex into buf. DB_ERROR when hex is not a blob name or buf is too
 * small. */
enum db_result db_blob_path(struct db *db, const char *hex, char *buf, size_t len);

/* True when db_blob_open(hex) would not wait on the network: the blobs are local files, or blob
 * hex is in the S3 store's local cache now (it may be evicted before it is opened). */
bool db_blob_at_hand(struct db *db, const char *hex);

/* Opens blob hex for reading (O_RDONLY | O_CLOEXEC) into *fd (the caller closes it) and its size
 * into *bytes (may be NULL). DB_NOT_FOUND when there is no such file, DB_ERROR for a bad name,
 * DB_IO otherwise. With S3, from the local cache, or else fetched whole from the bucket first
 * (once, however many threads ask; into the cache unless larger than a quarter of it, then into
 * an unlinked temporary file): DB_CORRUPT when the object's bytes are not its name's, DB_IO
 * when S3 fails. */
enum db_result db_blob_open(struct db *db, const char *hex, int *fd, uint64_t *bytes);

/* What the store did since db_open(), for /metrics. With local files only `s3` (false). */
struct db_blob_stats {
    bool s3;               /* the blobs are in S3 */
    uint64_t s3_requests;  /* calls to S3 (a PUT, GET, HEAD, DELETE, listing: one each) */
    uint64_t s3_errors;    /* ... that failed (a missing object is an answer, not a failure) */
    uint64_t cache_hits;   /* db_blob_open() served from the local cache (or a fetch it awaited) */
    uint64_t cache_misses; /* ... that fetched the object from S3 */
    uint64_t cache_bytes;  /* what the cache's files take */
    uint64_t cache_max;    /* its bound (db_options.blob_cache_bytes) */
};
void db_blob_stats(struct db *db, struct db_blob_stats *out);

/* ---- garbage collection ---------------------------------------------------------------------- */

struct db_gc_stats {
    uint64_t blobs;       /* blob files removed */
    uint64_t blob_bytes;  /* ... and their bytes */
    uint64_t rows;        /* blob rows removed (their files are among `blobs` when present) */
    uint64_t derivatives; /* derivative rows removed: their source image is gone */
    uint64_t tmp_files;   /* temporary files removed (left by a crash or a lost upload) */
    uint64_t tmp_bytes;
    uint64_t failures; /* files that could not be examined or removed (see the return value) */
};

/*
 * Removes what nothing needs and what is older than grace_seconds: derivative rows whose source
 * blob no image uses any more (their cache key starts with the source's SHA-256), blob rows (and
 * their files) that no image and no derivative references, blob files without a row (by
 * modification time: db_blob_commit() sets it), and files in blobs/tmp. A file younger than the
 * grace period is kept even without a row, since an upload commits its file before its row. Deletes
 * rows in short transactions on the writer; safe while uploads and another db_gc() run. cancel (may
 * be NULL) is polled between files: once true, the pass ends early (what it did is sound). Fills
 * *out (may be NULL). DB_OK, or DB_IO when some file could not be removed (the rest was still
 * collected), or the database's error.
 */
enum db_result db_gc(struct db *db, int64_t grace_seconds, const atomic_bool *cancel,
                     struct db_gc_stats *out);

/* ---- check ----------------------------------------------------------------------------------- */

struct db_check_stats {
    uint64_t faults;       /* problems reported */
    uint64_t blobs;        /* blob rows verified */
    uint64_t blob_bytes;   /* ... bytes re-hashed for them */
    uint64_t images;       /* image rows seen */
    uint64_t derivatives;  /* derivative rows seen */
    uint64_t orphans;      /* blob files without a row: not a fault, db_gc() collects them */
    uint64_t orphan_bytes; /* ... their bytes */
    uint64_t tmp_files;    /* files in blobs/tmp: not a fault either */
};

/* Receives one fault, an English sentence without a final newline (valid during the call). */
typedef void db_report_fn(void *arg, const char *fault);

/*
 * Verifies the database and the blob store: PRAGMA integrity_check and foreign_key_check, every
 * blob row's file present with its recorded size and SHA-256 (every file is read in full), every
 * image and derivative row's blob row present. Reports each fault through report (may be NULL)
 * and counts into *out (may be NULL). Returns DB_OK when everything is sound, DB_CORRUPT when a
 * fault was found, or another result when the check itself could not run. A blob removed by a
 * concurrent db_gc() while the check runs is not a fault. Read-only.
 */
enum db_result db_check(struct db *db, db_report_fn *report, void *arg, struct db_check_stats *out);

#endif
