/*
 * Garbage collection of the blob store: `idmatd gc` for the operator, and the server's periodic
 * pass (srv_gc.h). Both call db_gc(), which is safe next to a running server: what it removes
 * is unreferenced and older than the grace period.
 */
#include "srv_args.h"
#include "srv_commands.h"
#include "srv_gc.h"

#include "db.h"
#include "db_blobs.h"
#include "db_changes.h"
#include "db_derivatives.h"
#include "db_lease.h"
#include "srv_log.h"

#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#define DEFAULT_GRACE 86400
/* The least grace period, the same as --gc-grace of the server: an upload's blob is in place
 * a moment before the row that names it commits, and a running server may be committing one
 * right now. */
#define MIN_GRACE 60
/* The default of --tombstone-days, the same as the server's. */
#define DEFAULT_TOMBSTONE_DAYS 90

/* One sentence of what a pass freed. */
static void
describe(const struct db_gc_stats *s, char *buf, size_t len)
{
    snprintf(buf, len,
             "removed %llu blob files (%llu bytes), %llu blob rows, %llu derivatives of "
             "replaced images and %llu temporary files (%llu bytes)",
             (unsigned long long)s->blobs, (unsigned long long)s->blob_bytes,
             (unsigned long long)s->rows, (unsigned long long)s->derivatives,
             (unsigned long long)s->tmp_files, (unsigned long long)s->tmp_bytes);
}

bool
srv_store_resolve(struct srv_store *st, struct db_options *o, char *err, size_t errlen)
{
    if (st->data_dir == NULL || st->data_dir[0] == '\0')
        st->data_dir = getenv("IDMATD_DATA_DIR");
    if (st->data_dir == NULL || st->data_dir[0] == '\0')
        st->data_dir = "./var";
    if (st->database == NULL || st->database[0] == '\0')
        st->database = getenv("IDMATD_DATABASE");
    o->database = st->database;
    if (st->blobs == NULL || st->blobs[0] == '\0')
        st->blobs = getenv("IDMATD_BLOBS");
    o->blobs = st->blobs;
    if (st->blob_cache == NULL || st->blob_cache[0] == '\0')
        st->blob_cache = getenv("IDMATD_BLOB_CACHE");
    long cache = 0;
    if (st->blob_cache != NULL && st->blob_cache[0] != '\0' &&
        !srv_parse_size(st->blob_cache, &cache)) {
        snprintf(err, errlen,
                 "--blob-cache takes a size (bytes, or a number with K, M, G or T), not \"%s\"",
                 st->blob_cache);
        return false;
    }
    o->blob_cache_bytes = (uint64_t)cache;
    return true;
}

int
srv_open_existing(const char *cmd, const struct srv_store *where, struct db **out)
{
    *out = NULL;
    struct srv_store st = *where;
    struct db_options o = {0};
    char err[1024];
    if (!srv_store_resolve(&st, &o, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", cmd, err);
        return 2;
    }
    /* the SQLite file is the store; with another database, the data directory must be there */
    char path[4200];
    struct stat sb;
    bool sqlite = st.database == NULL || st.database[0] == '\0';
    snprintf(path, sizeof path, sqlite ? "%s/idmat.db" : "%s", st.data_dir);
    if (stat(path, &sb) != 0) {
        fprintf(stderr, "%s: no %s in %s (%s): is --data-dir right?\n", cmd,
                sqlite ? "database" : "data directory", st.data_dir, strerror(errno));
        return 2;
    }
    enum db_result r = db_open(st.data_dir, &o, out, err, sizeof err);
    if (r != DB_OK) {
        fprintf(stderr, "%s: %s\n", cmd, err);
        return r == DB_CORRUPT ? 1 : 2;
    }
    return 0;
}

/* ---- idmatd gc ------------------------------------------------------------------------------ */

static void
gc_usage(FILE *out)
{
    fprintf(out,
            "usage: idmatd gc [--data-dir DIR] [--database URL] [--blobs URL] [--blob-cache SIZE]\n"
            "                 [--grace SECONDS] [--tombstone-days DAYS]\n\n"
            "Removes blobs that no image or derivative references, blob files without a\n"
            "database row and temporary files left by interrupted uploads, when older than\n"
            "the grace period (default %d seconds, at least %d), and the derivatives of replaced\n"
            "uploads and of settings other than those the server last started with, unused that\n"
            "long. Safe while a server runs: an upload's blob is in place seconds before its row\n"
            "commits, far less than the grace. It also prunes the deletions GET .../changes\n"
            "lists (tombstones) older than --tombstone-days (default %d). With --blobs s3://...\n"
            "it lists the bucket, deletes the objects without a row and trims the "
            "cache.\n" SRV_STORE_USAGE,
            DEFAULT_GRACE, MIN_GRACE, DEFAULT_TOMBSTONE_DAYS);
}

int
srv_cmd_gc(int argc, char **argv)
{
    struct srv_store store = {0};
    long grace = DEFAULT_GRACE, tombstone_days = DEFAULT_TOMBSTONE_DAYS;
    char grace_what[120];
    snprintf(grace_what, sizeof grace_what,
             "a number of seconds, %d or more (a running server may be about to commit a "
             "younger blob)",
             MIN_GRACE);
    const struct srv_arg args[] = {
        SRV_STORE_ARGS(&store),
        SRV_ARG_NUM("grace", &grace, MIN_GRACE, LONG_MAX, grace_what),
        SRV_ARG_NUM("tombstone-days", &tombstone_days, 0, 36500, "a number of days, 0 to 36500"),
    };
    int exit_status = srv_args_exit(
        srv_args_parse("gc", argc, argv, args, sizeof args / sizeof args[0], NULL, 0, NULL),
        gc_usage);
    if (exit_status >= 0)
        return exit_status;
    struct db *db = NULL;
    int status = srv_open_existing("idmatd gc", &store, &db);
    if (status != 0)
        return status;
    struct db_gc_stats st;
    enum db_result r = db_gc(db, grace, NULL, &st);
    char what[256];
    describe(&st, what, sizeof what);
    printf("%s\n", what);
    uint64_t pruned = 0;
    enum db_result pr =
        db_changes_prune(db, (int64_t)time(NULL) - (int64_t)tombstone_days * 86400, &pruned);
    if (pr == DB_OK)
        printf("pruned %llu tombstones older than %ld days from the change log\n",
               (unsigned long long)pruned, tombstone_days);
    else
        fprintf(stderr, "idmatd gc: pruning the change log failed: %s\n", db_result_name(pr));
    if (pr != DB_OK)
        status = 1;
    if (r != DB_OK) {
        fprintf(stderr,
                "idmatd gc: the pass did not finish cleanly: %s (%llu files could not "
                "be removed)\n",
                db_result_name(r), (unsigned long long)st.failures);
        status = 1;
    }
    db_close(&db);
    return status;
}

/* ---- the periodic pass ---------------------------------------------------------------------- */

struct srv_gc {
    struct db *db;
    long interval_s, grace_s, tombstone_days;
    uint64_t cache_bytes;
    struct db_lease_keeper *leases; /* the "gc" lease: one node's pass at a time; may be NULL */
    pthread_t thread;
    pthread_mutex_t lock;
    pthread_cond_t wake; /* on CLOCK_MONOTONIC: a clock step does not skip or repeat a pass */
    bool stop;           /* under lock */
    atomic_bool cancel;  /* read by db_gc between files */
    atomic_ullong passes, skipped; /* srv_gc_passes() */
};

static void run_pass(struct srv_gc *g);

/* A pass under the lease "gc", so that of several nodes on one store one collects at a time;
 * the others skip their turn while it is held. A node that dies mid-pass leaves nothing to
 * finish: each step of db_gc() is sound by itself (rows deleted in their own transactions
 * before their files, files judged again under the store lock), so the next pass, on any node,
 * goes on where it stopped. */
static void
run_leased_pass(struct srv_gc *g)
{
    bool held = g->leases == NULL;
    enum db_result r = held ? DB_OK : db_lease_take(g->leases, "gc", &held);
    if (r != DB_OK) {
        srv_log(SRV_LOG_WARN, "gc: cannot take the gc lease (%s): pass skipped", db_result_name(r));
        return;
    }
    if (!held) {
        char who[DB_LEASE_NODE_MAX] = "another node";
        (void)db_lease_holder(g->db, "gc", who, sizeof who, NULL);
        srv_log(SRV_LOG_DEBUG, "gc: %s holds the gc lease: pass skipped", who);
        atomic_fetch_add(&g->skipped, 1);
        return;
    }
    run_pass(g);
    atomic_fetch_add(&g->passes, 1);
    if (g->leases != NULL)
        db_lease_drop(g->leases, "gc");
}

static void
run_pass(struct srv_gc *g)
{
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    struct db_gc_stats st;
    enum db_result r = db_gc(g->db, g->grace_s, &g->cancel, &st);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double ms = (double)(t1.tv_sec - t0.tv_sec) * 1e3 + (double)(t1.tv_nsec - t0.tv_nsec) / 1e6;
    char what[256];
    describe(&st, what, sizeof what);
    struct db_evict_stats ev = {0};
    if (r == DB_OK && g->cache_bytes > 0 &&
        db_derivative_evict(g->db, g->cache_bytes, NULL, &ev) == DB_OK && ev.derivatives > 0)
        srv_log(SRV_LOG_INFO,
                "gc: evicted %llu least recently used derivatives (%llu bytes), the cache holds "
                "%llu bytes",
                (unsigned long long)ev.derivatives, (unsigned long long)ev.bytes,
                (unsigned long long)ev.cache_bytes);
    uint64_t pruned = 0;
    int64_t before = (int64_t)time(NULL) - (int64_t)g->tombstone_days * 86400;
    enum db_result pr = db_changes_prune(g->db, before, &pruned);
    if (pr != DB_OK)
        srv_log(SRV_LOG_WARN, "gc: pruning the change log's tombstones failed: %s",
                db_result_name(pr));
    else if (pruned > 0)
        srv_log(SRV_LOG_INFO, "gc: pruned %llu tombstones older than %ld days from the change log",
                (unsigned long long)pruned, g->tombstone_days);
    if (r != DB_OK)
        srv_log(SRV_LOG_WARN, "gc: %s, then failed: %s (%llu files could not be removed)", what,
                db_result_name(r), (unsigned long long)st.failures);
    else if (st.blobs + st.rows + st.derivatives + st.tmp_files > 0)
        srv_log(SRV_LOG_INFO, "gc: %s in %.0f ms", what, ms);
    else
        srv_log(SRV_LOG_DEBUG, "gc: nothing to collect (%.0f ms)", ms);
}

static void *
gc_main(void *arg)
{
    struct srv_gc *g = arg;
    pthread_mutex_lock(&g->lock);
    struct timespec next;
    clock_gettime(CLOCK_MONOTONIC, &next);
    next.tv_sec += g->interval_s;
    while (!g->stop) {
        pthread_cond_timedwait(&g->wake, &g->lock, &next);
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        if (g->stop || now.tv_sec < next.tv_sec ||
            (now.tv_sec == next.tv_sec && now.tv_nsec < next.tv_nsec))
            continue; /* stopping, or woken early */
        pthread_mutex_unlock(&g->lock);
        run_leased_pass(g);
        pthread_mutex_lock(&g->lock);
        clock_gettime(CLOCK_MONOTONIC, &next);
        next.tv_sec += g->interval_s;
    }
    pthread_mutex_unlock(&g->lock);
    return NULL;
}

int
srv_gc_start(struct db *db, long interval_s, long grace_s, uint64_t cache_bytes,
             long tombstone_days, struct db_lease_keeper *leases, struct srv_gc **out)
{
    *out = NULL;
    if (interval_s <= 0)
        return 0;
    struct srv_gc *g = calloc(1, sizeof *g);
    if (g == NULL)
        return -1;
    g->db = db;
    g->interval_s = interval_s;
    g->grace_s = grace_s;
    g->cache_bytes = cache_bytes;
    g->tombstone_days = tombstone_days;
    g->leases = leases;
    atomic_init(&g->cancel, false);
    pthread_condattr_t attr;
    pthread_condattr_init(&attr);
    pthread_condattr_setclock(&attr, CLOCK_MONOTONIC);
    pthread_cond_init(&g->wake, &attr);
    pthread_condattr_destroy(&attr);
    pthread_mutex_init(&g->lock, NULL);
    int rc = pthread_create(&g->thread, NULL, gc_main, g);
    if (rc != 0) {
        pthread_cond_destroy(&g->wake);
        pthread_mutex_destroy(&g->lock);
        free(g);
        errno = rc;
        return -1;
    }
    srv_log(SRV_LOG_INFO, "gc: a pass every %ld s, grace period %ld s", interval_s, grace_s);
    *out = g;
    return 0;
}

void
srv_gc_passes(struct srv_gc *g, uint64_t *passes, uint64_t *skipped)
{
    *passes = atomic_load(&g->passes);
    *skipped = atomic_load(&g->skipped);
}

void
srv_gc_stop(struct srv_gc **gcp)
{
    struct srv_gc *g = gcp ? *gcp : NULL;
    if (g == NULL)
        return;
    atomic_store(&g->cancel, true);
    pthread_mutex_lock(&g->lock);
    g->stop = true;
    pthread_cond_signal(&g->wake);
    pthread_mutex_unlock(&g->lock);
    pthread_join(g->thread, NULL);
    pthread_cond_destroy(&g->wake);
    pthread_mutex_destroy(&g->lock);
    free(g);
    *gcp = NULL;
}
