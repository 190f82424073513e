/*
 * db_migrate: moves a single-node installation (SQLite and local blob files in one data
 * directory) into PostgreSQL and an S3 bucket, for `idmatd migrate`.
 *
 * Both stores are opened with db_open(), so both have this idmatd's schema; the tables and
 * columns are the same on both engines by design, and migrate.c lists each table it copies
 * (refusing a source whose schema holds a table or a column it does not know, so that a new
 * migration cannot be left out of the move unnoticed).
 *
 * One moment of the source: every row is read from one SQLite read transaction (a snapshot;
 * what a server writes after it began is not copied), and the source's blob store lock is held
 * shared while the blobs are copied, so that neither its gc nor an upload changes a blob file
 * meanwhile (a running source server's uploads wait).
 *
 * Crash-safe in two steps. First every blob the snapshot's rows name is stored in the bucket
 * (content-addressed: the same key for the same bytes), its file hashed and checked against its
 * name before the PUT, which S3 verifies against that hash too, and its size checked by HEAD
 * after; an object already there with the right size is left as it is. Then every row is
 * inserted in ONE PostgreSQL transaction, under the writers' advisory lock, after checking that
 * the target holds no metadata (no project, token, blob or change row), with the same ids; the
 * identity sequences are moved past the highest id (for projects past SQLite's AUTOINCREMENT
 * high-water mark, so that an id is never handed out twice). A crash or a kill at any point
 * leaves the target's metadata empty or complete, never half there, and running the migration
 * again finishes it (the objects stored before are skipped). A completed migration makes the
 * target non-empty: a second one refuses (DB_CONFLICT).
 *
 * Copied: projects, entities, refs, blobs, images, derivatives (their objects too: no
 * derivative is computed again), derive_settings, tokens (their hashes: the same secrets work),
 * secrets (the ETag key: ETags stay the same), the change log with its floors, and the search
 * index as it is (material_facts, material_words). Not copied: leases (a node's work in
 * progress) and the schema version (db_open's). Triggers of the target (the change log's, the
 * documents' byte count) are off while the rows go in, since the copied rows are their result
 * already. Single-threaded; uses the two handles only.
 */
#ifndef DB_MIGRATE_H
#define DB_MIGRATE_H

#include <stddef.h>
#include <stdint.h>

#include "db.h"

enum db_migrate_phase {
    DB_MIGRATE_BLOBS = 0, /* done/total: blobs */
    DB_MIGRATE_ROWS,      /* done/total: rows of every table together */
};

/* Called as the migration goes; table is the one being copied (ROWS), else NULL. */
typedef void db_migrate_progress_fn(void *arg, enum db_migrate_phase phase, const char *table,
                                    uint64_t done, uint64_t total);

#define DB_MIGRATE_TABLES_MAX 16

struct db_migrate_stats {
    size_t n_tables;
    struct {
        const char *name; /* static storage */
        uint64_t rows;
    } tables[DB_MIGRATE_TABLES_MAX]; /* in the order they were copied */
    uint64_t rows;                   /* all tables */
    uint64_t blobs, blob_bytes;      /* blob rows, and the bytes of their objects */
    uint64_t blobs_put, bytes_put;   /* ... stored by this run */
    uint64_t blobs_skipped;          /* ... already in the bucket with the right size */
};

/*
 * Copies everything of source (an SQLite store with local blobs) into target (PostgreSQL with
 * its blobs in S3), as above. progress (may be NULL) is called with arg. Fills *stats (may be
 * NULL) with what was done, also on failure. On failure returns the cause and writes a sentence
 * for the operator into err: DB_CONFLICT when the target holds metadata already, DB_ERROR when
 * a store is not of the right kind or the source's schema has what this code does not know,
 * DB_CORRUPT when a source blob is missing or does not match its name (idmatd check on the
 * source says more), DB_IO when S3 fails, else the database's error.
 */
enum db_result db_migrate(struct db *source, struct db *target, db_migrate_progress_fn *progress,
                          void *arg, struct db_migrate_stats *stats, char *err, size_t errlen);

#endif
