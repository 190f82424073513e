/*
 * derive_pool: computes texture derivatives off the HTTP threads. A bounded queue feeds
 * --derive-workers threads; a job is keyed by its cache key, and a request for a key that is
 * queued or running joins that job instead of starting another (single flight). A full queue
 * refuses new keys at once, so the HTTP threads never wait for pixels: cache hits keep being
 * served while the workers are busy. After a worker stored a derivative (and woke who waited
 * for it) it evicts the least recently used ones beyond the cache's size, off every request's
 * path (db_derivative_evict).
 *
 * Cluster-wide, a derivative is made once too: a worker takes the lease "derive:KEY"
 * (db_lease.h) before computing, and one that does not get it waits for the node that holds it,
 * looking for the derivative's row, and takes the lease over when that node died (see
 * make_once in derive_pool.c). Internal to api/; thread-safe.
 */
#ifndef API_DERIVE_POOL_H
#define API_DERIVE_POOL_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#include "db.h"
#include "db_derivatives.h"
#include "img_derive.h"
#include "img_pack.h"

struct api_derive_pool;
struct api_derive_job;

/* What to make: the derivative of blob source for map at edge, under key, made with settings
 * ("settings|pipeline", the key's tail). A packed derivative (pack not IMG_PACK_NONE) is made
 * from source (its first map, "" when absent) and source2 (its second, "" when absent) by
 * img_pack_fd. */
struct api_derive_spec {
    char key[DB_CACHE_KEY_MAX];
    char source[DB_SHA256_HEX_LEN + 1];
    char source2[DB_SHA256_HEX_LEN + 1];
    enum img_pack pack;
    char settings[DB_DERIVE_SETTINGS_MAX];
    enum img_map map;
    uint32_t edge;
    struct img_derive_opts opts;
};

/* Counters for /metrics. */
struct api_derive_stats {
    atomic_ullong computed;      /* derivatives made and stored */
    atomic_ullong joined;        /* requests that joined a job already queued or running */
    atomic_ullong rejected;      /* refused because the queue was full */
    atomic_ullong failed;        /* jobs that ended in an error */
    atomic_ullong hits;          /* answered from the cache: by the request, or by a job that found
                                    its derivative made meanwhile */
    atomic_ullong misses;        /* requests that found no cached derivative (computed or joined) */
    atomic_ullong waited;        /* jobs answered by the derivative another node made meanwhile */
    atomic_ullong lease_waits;   /* jobs that found another node making their derivative */
    atomic_ullong wait_timeouts; /* ... and gave up waiting for it (answered 503) */
    atomic_ullong evicted;       /* derivatives evicted, least recently used first */
    atomic_ullong evicted_bytes;
    atomic_uint queued;  /* jobs waiting now */
    atomic_uint running; /* jobs being computed now */
};

/* Starts workers threads with room for queue waiting jobs, keeping the cache's blobs at most
 * cache_bytes (0: no limit). leases (the caller's, outliving the pool; NULL: no other node
 * shares the store) keeps the derivative leases; a job waits at most wait_ms for another node's
 * derivative. NULL on failure. */
struct db_lease_keeper;
struct api_derive_pool *api_derive_pool_new(struct db *db, unsigned workers, unsigned queue,
                                            uint64_t cache_bytes, const struct img_limits *limits,
                                            struct db_lease_keeper *leases, long wait_ms);

/* Fails the jobs still queued, waits for the running ones, stops the workers, frees the pool
 * and sets *pool NULL. Every job's waiters are woken. NULL-safe. */
void api_derive_pool_free(struct api_derive_pool **pool);

struct api_derive_stats *api_derive_pool_stats(struct api_derive_pool *pool);

/* The lease keeper the pool was made with (NULL: none). */
struct db_lease_keeper *api_derive_pool_leases(struct api_derive_pool *pool);

/* Queues spec, or joins the job for spec->key when there is one. Returns a reference the
 * caller releases with api_derive_release(); NULL when the queue is full (*full set) or out
 * of memory. */
struct api_derive_job *api_derive_submit(struct api_derive_pool *pool,
                                         const struct api_derive_spec *spec, bool *full);

/* True when the job is done already; otherwise wake(arg) will be called once, from a worker,
 * when it is. Call at most once per reference. */
bool api_derive_arm(struct api_derive_job *job, void (*wake)(void *arg), void *arg);

/* After the job is done: IMG_OK with the stored derivative, or the failure. */
enum img_result api_derive_outcome(struct api_derive_job *job, struct db_derivative *out);

/* Drops a reference and sets *job NULL. NULL-safe. */
void api_derive_release(struct api_derive_job **job);

#endif
