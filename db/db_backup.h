/*
 * db_backup: a consistent online copy of a data directory, and the sizes /metrics reports.
 *
 * db_backup() copies the database with SQLite's online backup API from one read transaction
 * (a snapshot: the server keeps writing, WAL lets it, and the copy is of one moment), lists the
 * blobs that same snapshot references, then places each of them under the destination: a hard
 * link when the destination is on the same file system (blobs are never changed in place, so a
 * link is a copy), else a copy made durable (fsync file, rename, fsync directory). Every blob
 * placed is read back and its SHA-256 and size checked against its name and row. The database
 * file is renamed into place last: a destination without idmat.db is an unfinished backup.
 * The result is a data directory: `idmatd serve --data-dir DEST` serves it.
 *
 * Thread-safe as db.h; a backup holds one reader connection while it copies the database and
 * takes the store lock only around linking or opening each blob, so that uploads and gc go on.
 * A blob that gc removed after the snapshot (deleted meanwhile and past the grace period, a
 * rare race) fails the backup, saying so: run it again.
 */
#ifndef DB_BACKUP_H
#define DB_BACKUP_H

#include <stdint.h>

#include "db.h"

/* What the store takes, for /metrics. */
struct db_sizes {
    uint64_t db_bytes;                      /* the database file (page count x page size) */
    uint64_t wal_bytes;                     /* its write-ahead log */
    uint64_t blobs, blob_bytes;             /* every blob row */
    uint64_t derivatives, derivative_bytes; /* the derivative cache's share of them */
};
enum db_result db_sizes(struct db *db, struct db_sizes *out);

enum db_backup_phase { DB_BACKUP_DATABASE = 0, DB_BACKUP_BLOBS };

/* Called as the backup goes: done of total pages (DATABASE) or blobs (BLOBS). */
typedef void db_backup_progress_fn(void *arg, enum db_backup_phase phase, uint64_t done,
                                   uint64_t total);

struct db_backup_stats {
    uint64_t pages;
    uint64_t blobs, blob_bytes;
    uint64_t linked, copied; /* how the blobs were placed */
};

/* Backs db up into dest_dir, which must not exist or be an empty directory (it is made, mode
 * 0750). progress may be NULL. On failure returns the cause and writes a sentence for an
 * operator into err (errlen bytes; NULL with errlen 0 for none) (a blob missing or damaged in the
 * source: DB_CORRUPT, naming it); what was written stays, without idmat.db. */
enum db_result db_backup(struct db *db, const char *dest_dir, db_backup_progress_fn *progress,
                         void *arg, struct db_backup_stats *stats, char *err, size_t errlen);

#endif
