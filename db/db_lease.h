/*
 * db_lease: named leases in the database, so that the nodes of one installation (several
 * `idmatd serve` on one database and one blob store) share out work that should run once at a
 * time: a derivative computed once cluster-wide ("derive:" + its cache key), the periodic gc
 * ("gc"). A lease has one holder, this process's node id, until it expires; the holder renews
 * it while it works and releases it when done. A node that dies holding a lease blocks that work
 * on the others for at most the lease's time to live: then any node takes it over.
 *
 * Leases are advisory. Every job they guard is sound when it runs twice at once (a derivative
 * stored twice keeps its first row, two gc passes each delete only what is unreferenced), so a
 * lease lost to a stalled renewal costs work done twice, never a wrong answer or lost data.
 *
 * Expiry is by the database's clock (Unix milliseconds): PostgreSQL's, so that the nodes' own
 * clocks need not agree; with SQLite the database is on this machine, and its wall clock is
 * the database's. The SQL is the same on both engines but for that clock.
 *
 * The keeper (db_lease_keeper) renews the leases a process holds from a thread of its own, so
 * that a computation longer than the time to live keeps its lease. Thread-safe.
 */
#ifndef DB_LEASE_H
#define DB_LEASE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "db.h"

#define DB_LEASE_NODE_MAX 160 /* a node id, with its NUL */

/* This process's node id: 16 random hex digits, then "HOST:PID" for people reading a lease
 * row. Made once, on the first call; static storage. */
const char *db_lease_node(void);

/* Acquires lease name for ttl_ms, or renews it: *held is true when holder (NULL: this process's
 * node id) holds it now, because there was no such lease, or it had expired, or holder held it
 * already (then only its expiry moves). *held false: another holder has it, unexpired. now_ms is
 * the current Unix time in milliseconds, or DB_LEASE_DB_CLOCK for the database's clock (what
 * db_lease_acquire() takes); an explicit time is for tests. */
#define DB_LEASE_DB_CLOCK INT64_MIN
enum db_result db_lease_acquire_at(struct db *db, const char *name, const char *holder,
                                   int64_t ttl_ms, int64_t now_ms, bool *held);
enum db_result db_lease_acquire(struct db *db, const char *name, const char *holder, int64_t ttl_ms,
                                bool *held);

/* Releases lease name if holder (NULL: this node) holds it; does nothing otherwise. */
enum db_result db_lease_release(struct db *db, const char *name, const char *holder);

/* Who holds lease name (into holder, len bytes) and until when (Unix ms by the database's clock,
 * *expires_ms, may be NULL); DB_NOT_FOUND when nobody does or did (an expired lease is still
 * reported). */
enum db_result db_lease_holder(struct db *db, const char *name, char *holder, size_t len,
                               int64_t *expires_ms);

/* The current Unix time in milliseconds by this machine's wall clock (SQLite's lease clock). */
int64_t db_lease_now_ms(void);

/* ---- the keeper ------------------------------------------------------------------------------ */

struct db_lease_keeper;

/* Starts a thread that renews every lease taken through the keeper, every ttl_ms / 3, with
 * time to live ttl_ms, on behalf of this process's node. NULL when out of memory or threads. */
struct db_lease_keeper *db_lease_keeper_new(struct db *db, int64_t ttl_ms);

/* Stops the thread, releases every lease still kept, frees the keeper, sets *k NULL. NULL-safe. */
void db_lease_keeper_free(struct db_lease_keeper **k);

/* db_lease_acquire() of name for this node; when *held, the keeper renews it from now on until
 * db_lease_drop(). DB_NOMEM when it cannot keep one more. */
enum db_result db_lease_take(struct db_lease_keeper *k, const char *name, bool *held);

/* Stops renewing name and releases it (after a renewal in progress, never before: a lease
 * dropped is not renewed again). */
void db_lease_drop(struct db_lease_keeper *k, const char *name);

/* How many leases the keeper holds now, and how many renewals found their lease taken over
 * (a renewal that came too late: the work may then be done twice) since it started. */
struct db_lease_stats {
    uint64_t held;
    uint64_t lost;
};
void db_lease_keeper_stats(struct db_lease_keeper *k, struct db_lease_stats *out);

/* The time to live the keeper takes its leases for. */
int64_t db_lease_keeper_ttl(const struct db_lease_keeper *k);

#endif
