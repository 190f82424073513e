/*
 * srv_gc: the server's periodic garbage collection of the blob store (db_gc() every interval, in
 * a thread of its own, logging what it freed) and of the change log's old tombstones, and what
 * `idmatd gc` and `idmatd check` share. srv_gc_start() and srv_gc_stop() are called from the
 * serving thread only.
 */
#ifndef SRV_GC_H
#define SRV_GC_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

struct db;
struct srv_gc;

/* Starts the thread: a pass every interval_s seconds (the first one interval_s after the start),
 * collecting what is older than grace_s, evicting least recently used derivatives beyond
 * cache_bytes (0: no limit; the derivative workers evict too, after each one they store) and
 * pruning the change log's tombstones older than tombstone_days (db_changes_prune). Each pass
 * runs under the lease "gc" of leases (NULL: none), so that of several nodes on one store one
 * collects at a time; the others skip their turn. *out is NULL when interval_s is 0 (off). 0 on
 * success, -1 (errno) when the thread cannot be started. */
struct db_lease_keeper;
int srv_gc_start(struct db *db, long interval_s, long grace_s, uint64_t cache_bytes,
                 long tombstone_days, struct db_lease_keeper *leases, struct srv_gc **out);

/* Passes run since the start, and passes skipped because another node held the gc lease. */
void srv_gc_passes(struct srv_gc *gc, uint64_t *passes, uint64_t *skipped);

/* Wakes the thread, cancels a pass in progress (it stops between two files), waits for it and
 * frees everything; sets *gc to NULL. NULL-safe. */
void srv_gc_stop(struct srv_gc **gc);

/* Where a command that opens the store finds it: its flags --data-dir and --database, each NULL
 * or "" when not given. Commands add the flags to their srv_args table with SRV_STORE_ARGS. */
struct srv_store {
    const char *data_dir;   /* then $IDMATD_DATA_DIR, then ./var */
    const char *database;   /* then $IDMATD_DATABASE; none: SQLite in the data directory */
    const char *blobs;      /* then $IDMATD_BLOBS; none: files under the data directory */
    const char *blob_cache; /* then $IDMATD_BLOB_CACHE; none: 1 GiB (the S3 objects' cache) */
};
#define SRV_STORE_ARGS(st)                                                                         \
    SRV_ARG_STR("data-dir", &(st)->data_dir), SRV_ARG_STR("database", &(st)->database),            \
        SRV_ARG_STR("blobs", &(st)->blobs), SRV_ARG_STR("blob-cache", &(st)->blob_cache)

/* The usage lines of those flags, for the commands' --help. */
#define SRV_STORE_USAGE                                                                            \
    "--data-dir defaults to $IDMATD_DATA_DIR, then ./var. --database URL (default\n"               \
    "$IDMATD_DATABASE) names a PostgreSQL database (postgres://...) instead of the SQLite file\n"  \
    "of the data directory; the data directory is needed either way. --blobs URL (default\n"       \
    "$IDMATD_BLOBS) keeps the blobs in an S3 bucket, s3://BUCKET?endpoint=URL&region=R\n"          \
    "[&prefix=P], with the keys of IDMATD_S3_ACCESS_KEY and IDMATD_S3_SECRET_KEY;\n"               \
    "--blob-cache SIZE (default $IDMATD_BLOB_CACHE, then 1G; K, M, G, T) bounds the data\n"        \
    "directory's cache of its objects.\n"

/* Fills the blanks of st from the environment and the defaults (above); st's strings stay the
 * caller's or the environment's. Writes the store's fields of *o (database, blobs,
 * blob_cache_bytes). False, with a sentence in err, when --blob-cache is not a size. */
struct db_options;
bool srv_store_resolve(struct srv_store *st, struct db_options *o, char *err, size_t errlen);

/* For the commands that work on an existing store (gc, check, import, export, backup): opens
 * the store of st (resolved as above), which must exist already (these commands never create
 * one: with SQLite, <data-dir>/idmat.db must be there; with PostgreSQL, the data directory). On
 * failure prints why, prefixed by cmd, and returns the exit status: 2 when there is no usable
 * store, 1 when the database is damaged. */
int srv_open_existing(const char *cmd, const struct srv_store *st, struct db **out);

#endif
