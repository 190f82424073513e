/*
 * srv_gc: the server's periodic garbage collection of the blob store (db_gc() every interval, in
 * a thread of its own, logging what it freed) and of the change log's old tombstones, and what
 * `idmatd gc` and `idmatd check` share. srv_gc_start() and srv_gc_stop() are called from the
 * serving thread only.
 */
#ifndef SRV_GC_H
#define SRV_GC_H

#include <stdint.h>

struct db;
struct srv_gc;

/* Starts the thread: a pass every interval_s seconds (the first one interval_s after the start),
 * collecting what is older than grace_s, evicting least recently used derivatives beyond
 * cache_bytes (0: no limit; the derivative workers evict too, after each one they store) and
 * pruning the change log's tombstones older than tombstone_days (db_changes_prune). *out
 * is NULL when interval_s is 0 (off). 0 on success, -1 (errno) when the thread cannot be
 * started. */
int srv_gc_start(struct db *db, long interval_s, long grace_s, uint64_t cache_bytes,
                 long tombstone_days, struct srv_gc **out);

/* Wakes the thread, cancels a pass in progress (it stops between two files), waits for it and
 * frees everything; sets *gc to NULL. NULL-safe. */
void srv_gc_stop(struct srv_gc **gc);

/* For the commands that open an existing store (gc, check, backup, import, export): opens the
 * database of a->data_dir (NULL or "": then $IDMATD_DATA_DIR, then ./var), which must exist
 * already (these commands never create one), with the blob store of a->blobs and a->blob_cache
 * (NULL: $IDMATD_BLOBS, $IDMATD_BLOB_CACHE). On failure prints why, prefixed by cmd, and returns
 * the exit status: 2 when there is no usable data directory or store, 1 when the database is
 * damaged. */
struct srv_store_args;
int srv_open_existing(const char *cmd, const struct srv_store_args *a, struct db **out);

#endif
