/* The derivative worker pool with single flight; see derive_pool.h. */
#include "derive_pool.h"

#include "db_blobs.h"
#include "db_lease.h"

#include <errno.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* A worker waiting for another node's derivative looks for it after WAIT_FIRST_MS, then twice
 * as long each time, at most WAIT_MAX_MS apart. */
#define WAIT_FIRST_MS 20
#define WAIT_MAX_MS 500

/* Someone waiting for a job: called once when it is done. */
struct waiter {
    void (*wake)(void *arg);
    void *arg;
    struct waiter *next;
};

struct api_derive_job {
    struct api_derive_pool *pool;
    struct api_derive_spec spec;
    int refs;  /* under the pool lock */
    bool done; /* under the pool lock */
    enum img_result outcome;
    struct db_derivative result;
    struct waiter *waiters;
    struct api_derive_job *next_queued;
    struct api_derive_job *next_active; /* in the single-flight list: queued or running */
};

struct api_derive_pool {
    struct db *db;
    struct img_limits limits;
    pthread_mutex_t lock;
    pthread_cond_t work;
    pthread_cond_t stopped; /* broadcast when stopping: wakes the workers waiting for a node */
    struct db_lease_keeper *leases;     /* NULL: this process makes every derivative it needs */
    long wait_ms;                       /* longest a job waits for another node's derivative */
    struct api_derive_job *head, *tail; /* the queue */
    struct api_derive_job *active;      /* every job not done yet, for joining */
    unsigned queued, capacity;
    uint64_t cache_bytes; /* 0: no limit */
    unsigned jobs; /* jobs not freed yet: a parked request may hold one past the pool's free */
    bool stopping;
    bool freed; /* api_derive_pool_free has run: the last job to go frees the pool */
    pthread_t *threads;
    unsigned n_threads;
    struct api_derive_stats stats;
};

/* Drops a reference; true when that freed the last job of a pool that was freed already, which
 * the caller then destroys (after unlocking). */
static bool
job_unref_locked(struct api_derive_job *job)
{
    if (--job->refs > 0)
        return false;
    struct api_derive_pool *pool = job->pool;
    free(job);
    return --pool->jobs == 0 && pool->freed;
}

static void
pool_destroy(struct api_derive_pool *pool)
{
    pthread_mutex_destroy(&pool->lock);
    pthread_cond_destroy(&pool->work);
    pthread_cond_destroy(&pool->stopped);
    free(pool->threads);
    free(pool);
}

void
api_derive_release(struct api_derive_job **jobp)
{
    struct api_derive_job *job = jobp ? *jobp : NULL;
    if (job == NULL)
        return;
    struct api_derive_pool *pool = job->pool;
    pthread_mutex_lock(&pool->lock);
    bool last = job_unref_locked(job);
    pthread_mutex_unlock(&pool->lock);
    if (last)
        pool_destroy(pool);
    *jobp = NULL;
}

bool
api_derive_arm(struct api_derive_job *job, void (*wake)(void *arg), void *arg)
{
    struct api_derive_pool *pool = job->pool;
    struct waiter *w = malloc(sizeof *w);
    pthread_mutex_lock(&pool->lock);
    bool done = job->done;
    if (!done && w != NULL) {
        *w = (struct waiter){wake, arg, job->waiters};
        job->waiters = w;
        w = NULL;
    }
    pthread_mutex_unlock(&pool->lock);
    if (w != NULL && !done) { /* no memory to wait: answer as if done (the caller sees 503) */
        free(w);
        return true;
    }
    free(w);
    return done;
}

enum img_result
api_derive_outcome(struct api_derive_job *job, struct db_derivative *out)
{
    struct api_derive_pool *pool = job->pool;
    pthread_mutex_lock(&pool->lock);
    enum img_result r = job->done ? job->outcome : IMG_INVALID;
    if (r == IMG_OK)
        *out = job->result;
    pthread_mutex_unlock(&pool->lock);
    return r;
}

/* Marks job done, takes it out of the single-flight list, and wakes its waiter. Called with
 * the lock held; releases and re-takes it around the wake-up. */
static void
finish_locked(struct api_derive_pool *pool, struct api_derive_job *job, enum img_result r,
              const struct db_derivative *out)
{
    job->outcome = r;
    if (out != NULL)
        job->result = *out;
    job->done = true;
    for (struct api_derive_job **p = &pool->active; *p != NULL; p = &(*p)->next_active)
        if (*p == job) {
            *p = job->next_active;
            break;
        }
    struct waiter *w = job->waiters;
    job->waiters = NULL;
    /* The caller still holds the queue's reference: the job outlives the wake-ups, even when
     * every waiter drops its reference at once. */
    pthread_mutex_unlock(&pool->lock);
    while (w != NULL) {
        struct waiter *next = w->next;
        w->wake(w->arg);
        free(w);
        w = next;
    }
    pthread_mutex_lock(&pool->lock);
}

/* Opens the blob hex ("" or NULL: none, *fd -1); false when it is named and cannot be. */
static bool
open_source(struct api_derive_pool *pool, const char *hex, int *fd)
{
    *fd = -1;
    return hex == NULL || hex[0] == '\0' || db_blob_open(pool->db, hex, fd, NULL) == DB_OK;
}

/* Makes one derivative and stores it as a blob with its row. */
static enum img_result
compute(struct api_derive_pool *pool, const struct api_derive_spec *s, struct db_derivative *out)
{
    int in = -1, in2 = -1;
    if (!open_source(pool, s->source, &in) ||
        !open_source(pool, s->pack != IMG_PACK_NONE ? s->source2 : NULL, &in2)) {
        if (in >= 0)
            close(in);
        return IMG_IO;
    }
    struct db_blob_tmp tmp;
    if (db_blob_tmp_open(pool->db, &tmp) != DB_OK) {
        if (in >= 0)
            close(in);
        if (in2 >= 0)
            close(in2);
        return IMG_IO;
    }
    struct img_derive_opts opts = s->opts;
    opts.limits = &pool->limits;
    struct img_derive_out made;
    enum img_result r = s->pack != IMG_PACK_NONE
                            ? img_pack_fd(s->pack, in, in2, s->edge, &opts, tmp.fd, &made)
                            : img_derive_fd(in, s->map, s->edge, &opts, tmp.fd, &made);
    if (in >= 0)
        close(in);
    if (in2 >= 0)
        close(in2);
    struct db_blob blob;
    if (r == IMG_OK &&
        (db_blob_tmp_rehash(&tmp) != DB_OK || db_blob_commit(pool->db, &tmp, &blob, NULL) != DB_OK))
        r = IMG_IO;
    db_blob_tmp_discard(&tmp); /* gone already after a commit */
    /* a packed derivative is recorded under its first source present: gc collects it with that
     * one (the key names both, so a changed second source is a new key, never a stale answer) */
    const char *source = s->source[0] != '\0' ? s->source : s->source2;
    struct db_derivative_id id = {s->key, source, s->settings};
    if (r == IMG_OK && db_derivative_put(pool->db, &id, &blob, made.width, made.height) != DB_OK)
        r = IMG_IO;
    if (r == IMG_OK) {
        memcpy(out->sha256, blob.sha256, sizeof out->sha256);
        out->width = made.width;
        out->height = made.height;
    }
    return r;
}

/* Waits up to ms on the pool's stop condition; false once the pool is stopping. */
static bool
nap(struct api_derive_pool *pool, long ms)
{
    struct timespec until;
    clock_gettime(CLOCK_MONOTONIC, &until);
    until.tv_sec += ms / 1000;
    until.tv_nsec += (ms % 1000) * 1000000;
    if (until.tv_nsec >= 1000000000) {
        until.tv_sec++;
        until.tv_nsec -= 1000000000;
    }
    pthread_mutex_lock(&pool->lock);
    int rc = 0;
    while (!pool->stopping && rc != ETIMEDOUT)
        rc = pthread_cond_timedwait(&pool->stopped, &pool->lock, &until);
    bool go_on = !pool->stopping;
    pthread_mutex_unlock(&pool->lock);
    return go_on;
}

static long
elapsed_ms(const struct timespec *t0)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (long)(t.tv_sec - t0->tv_sec) * 1000 + (t.tv_nsec - t0->tv_nsec) / 1000000;
}

/*
 * The derivative of spec into *out, made once cluster-wide (*stored: made and stored here):
 * found stored (a hit), or made here under the lease "derive:KEY", or made by the node holding
 * that lease while this worker waited (off every HTTP thread: the request is parked) looking
 * for its row, WAIT_FIRST_MS doubling up to WAIT_MAX_MS apart, and trying for the lease each
 * time, which it gets once the holder released it without a row (its computation failed) or
 * died (the lease expired). Waits at most pool->wait_ms in all: then IMG_NOMEM (503, try
 * again). A lease that cannot be asked for (the database fails otherwise than busy) does not
 * stop the work: made without it, at worst twice.
 */
static enum img_result
make_once(struct api_derive_pool *pool, const struct api_derive_spec *spec,
          struct db_derivative *out, bool *stored)
{
    *stored = false;
    char name[sizeof "derive:" + DB_CACHE_KEY_MAX];
    snprintf(name, sizeof name, "derive:%s", spec->key);
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    long backoff = WAIT_FIRST_MS;
    bool waited = false;
    for (;;) {
        /* A request that missed the cache just before the job for its key finished made this
         * job anew, or another node made it: the derivative is there now, not made twice. */
        if (db_derivative_get(pool->db, spec->key, out) == DB_OK) {
            atomic_fetch_add(waited ? &pool->stats.waited : &pool->stats.hits, 1);
            return IMG_OK;
        }
        bool held = pool->leases == NULL;
        enum db_result r = held ? DB_OK : db_lease_take(pool->leases, name, &held);
        bool owned = held && pool->leases != NULL;
        if (r != DB_OK && r != DB_BUSY)
            held = true;
        if (held) {
            /* the holder before us may have stored it and released between the two looks */
            enum img_result made = IMG_OK;
            if (owned && db_derivative_get(pool->db, spec->key, out) == DB_OK) {
                atomic_fetch_add(waited ? &pool->stats.waited : &pool->stats.hits, 1);
            } else {
                made = compute(pool, spec, out);
                *stored = made == IMG_OK;
                atomic_fetch_add(made == IMG_OK ? &pool->stats.computed : &pool->stats.failed, 1);
            }
            if (owned)
                db_lease_drop(pool->leases, name); /* after the row committed */
            return made;
        }
        long left = pool->wait_ms - elapsed_ms(&t0);
        if (left <= 0) {
            atomic_fetch_add(&pool->stats.wait_timeouts, 1);
            return IMG_NOMEM;
        }
        if (!waited)
            atomic_fetch_add(&pool->stats.lease_waits, 1);
        waited = true;
        if (!nap(pool, backoff < left ? backoff : left))
            return IMG_NOMEM;
        backoff = backoff * 2 < WAIT_MAX_MS ? backoff * 2 : WAIT_MAX_MS;
    }
}

static void *
worker(void *arg)
{
    struct api_derive_pool *pool = arg;
    pthread_mutex_lock(&pool->lock);
    for (;;) {
        while (pool->head == NULL && !pool->stopping)
            pthread_cond_wait(&pool->work, &pool->lock);
        if (pool->head == NULL)
            break;
        struct api_derive_job *job = pool->head;
        pool->head = job->next_queued;
        if (pool->head == NULL)
            pool->tail = NULL;
        pool->queued--;
        atomic_fetch_sub(&pool->stats.queued, 1);
        atomic_fetch_add(&pool->stats.running, 1);
        pthread_mutex_unlock(&pool->lock);

        struct db_derivative out;
        bool stored = false;
        enum img_result r = make_once(pool, &job->spec, &out, &stored);
        char keep[DB_CACHE_KEY_MAX];
        memcpy(keep, job->spec.key, sizeof keep);

        pthread_mutex_lock(&pool->lock);
        atomic_fetch_sub(&pool->stats.running, 1);
        finish_locked(pool, job, r, r == IMG_OK ? &out : NULL);
        (void)job_unref_locked(job); /* the queue's reference; the pool is not freed yet */

        /* The cache grew: once its requesters have their answer, make room (the one just made
         * stays: its requesters are about to read it). */
        if (stored && pool->cache_bytes > 0) {
            pthread_mutex_unlock(&pool->lock);
            struct db_evict_stats ev;
            (void)db_derivative_evict(pool->db, pool->cache_bytes, keep, &ev); /* next time */
            atomic_fetch_add(&pool->stats.evicted, ev.derivatives);
            atomic_fetch_add(&pool->stats.evicted_bytes, ev.bytes);
            pthread_mutex_lock(&pool->lock);
        }
    }
    pthread_mutex_unlock(&pool->lock);
    return NULL;
}

struct api_derive_pool *
api_derive_pool_new(struct db *db, unsigned workers, unsigned queue, uint64_t cache_bytes,
                    const struct img_limits *limits, struct db_lease_keeper *leases, long wait_ms)
{
    struct api_derive_pool *pool = calloc(1, sizeof *pool);
    if (pool == NULL)
        return NULL;
    pool->db = db;
    pool->limits = limits ? *limits : (struct img_limits){0};
    pool->capacity = queue;
    pool->cache_bytes = cache_bytes;
    pool->leases = leases;
    pool->wait_ms = wait_ms > 0 ? wait_ms : 1;
    pthread_mutex_init(&pool->lock, NULL);
    pthread_cond_init(&pool->work, NULL);
    pthread_condattr_t attr;
    pthread_condattr_init(&attr);
    pthread_condattr_setclock(&attr, CLOCK_MONOTONIC);
    pthread_cond_init(&pool->stopped, &attr);
    pthread_condattr_destroy(&attr);
    pool->threads = calloc(workers ? workers : 1, sizeof *pool->threads);
    if (pool->threads == NULL) {
        api_derive_pool_free(&pool);
        return NULL;
    }
    for (unsigned i = 0; i < workers; i++) {
        if (pthread_create(&pool->threads[i], NULL, worker, pool) != 0)
            break;
        pool->n_threads++;
    }
    if (pool->n_threads == 0) {
        api_derive_pool_free(&pool);
        return NULL;
    }
    return pool;
}

void
api_derive_pool_free(struct api_derive_pool **poolp)
{
    struct api_derive_pool *pool = poolp ? *poolp : NULL;
    if (pool == NULL)
        return;
    pthread_mutex_lock(&pool->lock);
    pool->stopping = true;
    /* what is still queued will not be made: its waiters get an answer now */
    while (pool->head != NULL) {
        struct api_derive_job *job = pool->head;
        pool->head = job->next_queued;
        pool->queued--;
        atomic_fetch_sub(&pool->stats.queued, 1);
        finish_locked(pool, job, IMG_NOMEM, NULL);
        (void)job_unref_locked(job);
    }
    pool->tail = NULL;
    pthread_cond_broadcast(&pool->work);
    pthread_cond_broadcast(&pool->stopped);
    pthread_mutex_unlock(&pool->lock);
    for (unsigned i = 0; i < pool->n_threads; i++)
        pthread_join(pool->threads[i], NULL);
    /* Requests woken above may not have taken their answer yet: they hold their job, and the
     * job its pool, until they release it. */
    pthread_mutex_lock(&pool->lock);
    pool->freed = true;
    bool last = pool->jobs == 0;
    pthread_mutex_unlock(&pool->lock);
    if (last)
        pool_destroy(pool);
    *poolp = NULL;
}

struct api_derive_stats *
api_derive_pool_stats(struct api_derive_pool *pool)
{
    return &pool->stats;
}

struct db_lease_keeper *
api_derive_pool_leases(struct api_derive_pool *pool)
{
    return pool->leases;
}

struct api_derive_job *
api_derive_submit(struct api_derive_pool *pool, const struct api_derive_spec *spec, bool *full)
{
    *full = false;
    pthread_mutex_lock(&pool->lock);
    for (struct api_derive_job *j = pool->active; j != NULL; j = j->next_active)
        if (strcmp(j->spec.key, spec->key) == 0) {
            j->refs++;
            atomic_fetch_add(&pool->stats.joined, 1);
            pthread_mutex_unlock(&pool->lock);
            return j;
        }
    struct api_derive_job *job = NULL;
    if (pool->stopping || pool->queued >= pool->capacity) {
        *full = true;
        atomic_fetch_add(&pool->stats.rejected, 1);
    } else if ((job = calloc(1, sizeof *job)) != NULL) {
        job->pool = pool;
        job->spec = *spec;
        job->refs = 2; /* the queue's and the caller's */
        pool->jobs++;
        if (pool->tail != NULL)
            pool->tail->next_queued = job;
        else
            pool->head = job;
        pool->tail = job;
        pool->queued++;
        atomic_fetch_add(&pool->stats.queued, 1);
        job->next_active = pool->active;
        pool->active = job;
        pthread_cond_signal(&pool->work);
    }
    pthread_mutex_unlock(&pool->lock);
    return job;
}
