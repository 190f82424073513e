/* Route handlers on a bounded worker pool; see work_pool.h. */
#include "work_pool.h"
#include "api_util.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

struct work_job {
    struct api_deferred base; /* first: the server sees only this */
    struct api_work_pool *pool;
    struct api_request *req;
    struct api_upload *upload; /* the streamed body, handed to the handler by the worker */
    struct api_response res;   /* the worker's answer, moved to the server's by finish */
    struct timespec deadline;  /* CLOCK_MONOTONIC; when it is answered 503 unless begun */
    int refs;                /* under the pool lock: the queue's (or worker's) and the request's */
    bool armed;              /* under the pool lock: the server parked it; in the list since */
    bool done;               /* under the pool lock */
    void (*wake)(void *arg); /* set by arm when not done yet */
    void *wake_arg;
    struct work_job *next;
};

struct api_work_pool {
    pthread_mutex_t lock;
    pthread_cond_t work;  /* a job was queued, or stopping */
    pthread_cond_t sweep; /* for the sweeper: the queue's head changed, or stopping */
    struct work_job *head, *tail;
    unsigned queued, busy, capacity;
    long wait_ms;
    const char *what;
    unsigned jobs; /* not freed yet: a parked request may hold one past the pool's free */
    bool stopping, freed;
    pthread_t *threads;
    unsigned n_threads;
    pthread_t sweeper; /* answers jobs past their deadline; only with wait_ms > 0 */
    bool has_sweeper;
    struct api_work_pool_stats stats;
};

static void
pool_destroy(struct api_work_pool *pool)
{
    pthread_mutex_destroy(&pool->lock);
    pthread_cond_destroy(&pool->work);
    pthread_cond_destroy(&pool->sweep);
    free(pool->threads);
    free(pool);
}

/* Drops a reference under the lock; true when the pool is to be destroyed (after unlocking). */
static bool
unref_locked(struct work_job *job)
{
    if (--job->refs > 0)
        return false;
    struct api_work_pool *pool = job->pool;
    api_upload_abort(&job->upload);
    api_response_cleanup(&job->res);
    free(job);
    return --pool->jobs == 0 && pool->freed;
}

/* Marks job done and wakes its request; called with the lock held, which it releases and
 * takes again around the wake-up. */
static void
done_locked(struct api_work_pool *pool, struct work_job *job)
{
    job->done = true;
    void (*wake)(void *) = job->wake;
    void *arg = job->wake_arg;
    job->wake = NULL;
    if (wake != NULL) {
        pthread_mutex_unlock(&pool->lock);
        wake(arg);
        pthread_mutex_lock(&pool->lock);
    }
}

/* Takes the head of the queue off it; under the lock. */
static struct work_job *
pop_locked(struct api_work_pool *pool)
{
    struct work_job *job = pool->head;
    pool->head = job->next;
    if (pool->head == NULL)
        pool->tail = NULL;
    pool->queued--;
    atomic_fetch_sub(&pool->stats.queued, 1);
    pthread_cond_signal(&pool->sweep);
    return job;
}

/* Answers a job that will not run with 503 (its upload goes) and drops the queue's
 * reference; under the lock. */
static void
refuse_locked(struct api_work_pool *pool, struct work_job *job, enum api_fault fault,
              const char *detail)
{
    api_upload_abort(&job->upload);
    api_fault_answer(&job->res, fault, detail);
    done_locked(pool, job);
    (void)unref_locked(job);
}

/* Gives up the place api_work_pool_defer reserved for a job never listed; under the lock. */
static void
unreserve_locked(struct api_work_pool *pool)
{
    pool->queued--;
    atomic_fetch_sub(&pool->stats.queued, 1);
    pthread_cond_signal(&pool->sweep);
}

/* The server has parked the request and no longer touches it (it does, right after
 * api_handle returns: it discards req->upload): only now may a worker run the handler on it,
 * so the job joins the list here. */
static bool
job_arm(struct api_deferred *d, void (*wake)(void *), void *arg)
{
    struct work_job *job = (struct work_job *)d;
    struct api_work_pool *pool = job->pool;
    pthread_mutex_lock(&pool->lock);
    if (!job->armed) {
        job->armed = true;
        if (pool->stopping) {
            unreserve_locked(pool);
            refuse_locked(pool, job, API_FAULT_SHUTDOWN, NULL);
        } else {
            if (pool->tail != NULL)
                pool->tail->next = job;
            else
                pool->head = job;
            pool->tail = job;
            pthread_cond_signal(&pool->work);
            pthread_cond_signal(&pool->sweep);
        }
    }
    bool done = job->done;
    if (!done) {
        job->wake = wake;
        job->wake_arg = arg;
    }
    pthread_mutex_unlock(&pool->lock);
    return done;
}

static void
job_finish(struct api_deferred *d, struct api_request *req, struct api_response *res)
{
    (void)req;
    struct work_job *job = (struct work_job *)d;
    pthread_mutex_lock(&job->pool->lock);
    const char *request_id = res->request_id, *instance = res->instance;
    api_response_cleanup(res);
    *res = job->res;
    memset(&job->res, 0, sizeof job->res);
    res->request_id = request_id;
    res->instance = instance;
    pthread_mutex_unlock(&job->pool->lock);
}

static void
job_release(struct api_deferred *d)
{
    struct work_job *job = (struct work_job *)d;
    struct api_work_pool *pool = job->pool;
    pthread_mutex_lock(&pool->lock);
    if (!job->armed) { /* dropped by the server before it was parked: never listed */
        job->armed = true;
        unreserve_locked(pool);
        job->refs--; /* the list's reference; the request's (dropped below) remains */
    }
    bool last = unref_locked(job);
    pthread_mutex_unlock(&pool->lock);
    if (last)
        pool_destroy(pool);
}

static void *
worker(void *arg)
{
    struct api_work_pool *pool = arg;
    pthread_mutex_lock(&pool->lock);
    for (;;) {
        while (pool->head == NULL && !pool->stopping)
            pthread_cond_wait(&pool->work, &pool->lock);
        if (pool->head == NULL)
            break;
        struct work_job *job = pop_locked(pool);
        pool->busy++;
        atomic_fetch_add(&pool->stats.running, 1);
        atomic_fetch_add(&pool->stats.started, 1);
        struct api_request *req = job->req;
        req->upload = job->upload; /* the handler's now */
        job->upload = NULL;
        req->on_worker = true;
        pthread_mutex_unlock(&pool->lock);

        req->route->handler(req, &job->res);
        if (job->res.status == 0)
            api_problem(&job->res, 500, NULL, "the handler gave no answer");
        api_upload_abort(&req->upload); /* what the handler left is discarded, as inline */

        pthread_mutex_lock(&pool->lock);
        pool->busy--;
        atomic_fetch_sub(&pool->stats.running, 1);
        done_locked(pool, job);
        (void)unref_locked(job); /* the worker's reference; the pool is not freed yet */
    }
    pthread_mutex_unlock(&pool->lock);
    return NULL;
}

static bool
passed(const struct timespec *now, const struct timespec *t)
{
    return now->tv_sec > t->tv_sec || (now->tv_sec == t->tv_sec && now->tv_nsec >= t->tv_nsec);
}

/* Answers every queued job whose wait is over: the queue is in arrival order and every job
 * waits as long, so the head is always the first to expire. */
static void *
sweeper(void *arg)
{
    struct api_work_pool *pool = arg;
    char detail[160];
    snprintf(detail, sizeof detail,
             "no worker %s came free within %ld ms (--decode-wait); try again", pool->what,
             pool->wait_ms);
    pthread_mutex_lock(&pool->lock);
    while (!pool->stopping) {
        struct timespec now;
        clock_gettime(CLOCK_MONOTONIC, &now);
        if (pool->head != NULL && passed(&now, &pool->head->deadline)) {
            atomic_fetch_add(&pool->stats.rejected, 1);
            refuse_locked(pool, pop_locked(pool), API_FAULT_BUSY, detail);
        } else if (pool->head != NULL) {
            pthread_cond_timedwait(&pool->sweep, &pool->lock, &pool->head->deadline);
        } else {
            pthread_cond_wait(&pool->sweep, &pool->lock);
        }
    }
    pthread_mutex_unlock(&pool->lock);
    return NULL;
}

struct api_work_pool *
api_work_pool_new(const struct api_work_pool_opts *opts)
{
    struct api_work_pool *pool = calloc(1, sizeof *pool);
    if (pool == NULL)
        return NULL;
    pool->capacity = opts->queue;
    pool->wait_ms = opts->wait_ms;
    pool->what = opts->what != NULL ? opts->what : "";
    pthread_mutex_init(&pool->lock, NULL);
    pthread_cond_init(&pool->work, NULL);
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&pool->sweep, &ca);
    pthread_condattr_destroy(&ca);
    unsigned workers = opts->workers ? opts->workers : 1;
    pool->threads = calloc(workers, sizeof *pool->threads);
    for (unsigned i = 0; pool->threads != NULL && i < workers; i++) {
        if (pthread_create(&pool->threads[i], NULL, worker, pool) != 0)
            break;
        pool->n_threads++;
    }
    if (pool->n_threads > 0 && pool->wait_ms > 0)
        pool->has_sweeper = pthread_create(&pool->sweeper, NULL, sweeper, pool) == 0;
    if (pool->n_threads == 0 || (pool->wait_ms > 0 && !pool->has_sweeper)) {
        api_work_pool_free(&pool);
        return NULL;
    }
    return pool;
}

void
api_work_pool_free(struct api_work_pool **poolp)
{
    struct api_work_pool *pool = poolp ? *poolp : NULL;
    if (pool == NULL)
        return;
    pthread_mutex_lock(&pool->lock);
    pool->stopping = true;
    while (pool->head != NULL) /* not begun: answered now */
        refuse_locked(pool, pop_locked(pool), API_FAULT_SHUTDOWN, NULL);
    pthread_cond_broadcast(&pool->work);
    pthread_cond_broadcast(&pool->sweep);
    pthread_mutex_unlock(&pool->lock);
    for (unsigned i = 0; i < pool->n_threads; i++)
        pthread_join(pool->threads[i], NULL);
    if (pool->has_sweeper)
        pthread_join(pool->sweeper, NULL);
    pthread_mutex_lock(&pool->lock);
    pool->freed = true;
    bool last = pool->jobs == 0;
    pthread_mutex_unlock(&pool->lock);
    if (last)
        pool_destroy(pool);
    *poolp = NULL;
}

struct api_work_pool_stats *
api_work_pool_stats(struct api_work_pool *pool)
{
    return &pool->stats;
}

bool
api_work_pool_defer(struct api_work_pool *pool, struct api_request *req, struct api_response *res)
{
    struct work_job *job = calloc(1, sizeof *job);
    pthread_mutex_lock(&pool->lock);
    /* without a wait, only what an idle worker takes at once */
    /* the queue holds those that must wait: what idle workers take at once is not in it */
    unsigned idle = pool->n_threads > pool->busy ? pool->n_threads - pool->busy : 0;
    unsigned room = pool->wait_ms == 0 ? idle : idle + pool->capacity;
    bool stopping = pool->stopping;
    bool full = stopping || pool->queued >= room;
    if (job != NULL && !full) {
        job->base = (struct api_deferred){job_arm, job_finish, job_release};
        job->pool = pool;
        job->req = req;
        job->upload = req->upload;
        req->upload = NULL;
        job->res.request_id = res->request_id;
        job->res.instance = res->instance;
        job->res.fd = -1;
        clock_gettime(CLOCK_MONOTONIC, &job->deadline);
        if (pool->wait_ms > 0) {
            job->deadline.tv_sec += pool->wait_ms / 1000;
            job->deadline.tv_nsec += (pool->wait_ms % 1000) * 1000000L;
            if (job->deadline.tv_nsec >= 1000000000L) {
                job->deadline.tv_sec++;
                job->deadline.tv_nsec -= 1000000000L;
            }
        }
        job->refs = 2; /* the list's (then the worker's) and the request's */
        pool->jobs++;
        pool->queued++; /* its place, reserved; it joins the list when job_arm parks it */
        atomic_fetch_add(&pool->stats.queued, 1);
    } else if (full) {
        atomic_fetch_add(&pool->stats.rejected, 1);
    }
    pthread_mutex_unlock(&pool->lock);
    if (job == NULL || full) {
        free(job);
        api_upload_abort(&req->upload);
        char detail[160];
        snprintf(detail, sizeof detail, "every worker %s is busy and the queue is full; try again",
                 pool->what);
        enum api_fault fault = !full      ? API_FAULT_NOMEM
                               : stopping ? API_FAULT_SHUTDOWN
                                          : API_FAULT_BUSY;
        api_fault_answer(res, fault, fault == API_FAULT_BUSY ? detail : NULL);
        return false;
    }
    res->deferred = &job->base;
    return true;
}
