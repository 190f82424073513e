/* Handlers of large JSON bodies on a bounded worker pool; see json_pool.h. */
#include "json_pool.h"

#include <pthread.h>
#include <stdlib.h>
#include <string.h>

struct json_job {
    struct api_deferred base; /* first: the server sees only this */
    struct api_json_pool *pool;
    struct api_request *req;
    struct api_response res; /* the worker's answer, moved to the server's by finish */
    int refs;                /* under the pool lock: the queue's (or worker's) and the request's */
    bool done;               /* under the pool lock */
    void (*wake)(void *arg); /* set by arm when not done yet */
    void *wake_arg;
    struct json_job *next;
    api_pool_run_fn *run; /* NULL: the route's handler */
    void (*drop)(void *arg);
    void *run_arg;
};

struct api_json_pool {
    pthread_mutex_t lock;
    pthread_cond_t work;
    struct json_job *head, *tail;
    unsigned queued, capacity;
    unsigned jobs; /* not freed yet: a parked request may hold one past the pool's free */
    bool stopping, freed;
    pthread_t *threads;
    unsigned n_threads;
    struct api_json_pool_stats stats;
};

static void
pool_destroy(struct api_json_pool *pool)
{
    pthread_mutex_destroy(&pool->lock);
    pthread_cond_destroy(&pool->work);
    free(pool->threads);
    free(pool);
}

/* Drops a reference under the lock; true when the pool is to be destroyed (after unlocking). */
static bool
unref_locked(struct json_job *job)
{
    if (--job->refs > 0)
        return false;
    struct api_json_pool *pool = job->pool;
    api_response_cleanup(&job->res);
    free(job);
    return --pool->jobs == 0 && pool->freed;
}

/* Marks job done and wakes its request; called with the lock held, which it releases and
 * takes again around the wake-up. */
static void
done_locked(struct api_json_pool *pool, struct json_job *job)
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

static bool
job_arm(struct api_deferred *d, void (*wake)(void *), void *arg)
{
    struct json_job *job = (struct json_job *)d;
    pthread_mutex_lock(&job->pool->lock);
    bool done = job->done;
    if (!done) {
        job->wake = wake;
        job->wake_arg = arg;
    }
    pthread_mutex_unlock(&job->pool->lock);
    return done;
}

static void
job_finish(struct api_deferred *d, struct api_request *req, struct api_response *res)
{
    (void)req;
    struct json_job *job = (struct json_job *)d;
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
    struct json_job *job = (struct json_job *)d;
    struct api_json_pool *pool = job->pool;
    pthread_mutex_lock(&pool->lock);
    bool last = unref_locked(job);
    pthread_mutex_unlock(&pool->lock);
    if (last)
        pool_destroy(pool);
}

static void *
worker(void *arg)
{
    struct api_json_pool *pool = arg;
    pthread_mutex_lock(&pool->lock);
    for (;;) {
        while (pool->head == NULL && !pool->stopping)
            pthread_cond_wait(&pool->work, &pool->lock);
        if (pool->head == NULL)
            break;
        struct json_job *job = pool->head;
        pool->head = job->next;
        if (pool->head == NULL)
            pool->tail = NULL;
        pool->queued--;
        atomic_fetch_sub(&pool->stats.queued, 1);
        atomic_fetch_add(&pool->stats.running, 1);
        atomic_fetch_add(&pool->stats.started, 1);
        pthread_mutex_unlock(&pool->lock);

        if (job->run != NULL)
            job->run(job->run_arg, job->req, &job->res);
        else
            job->req->route->handler(job->req, &job->res);
        if (job->res.status == 0)
            api_problem(&job->res, 500, NULL, "the handler gave no answer");

        pthread_mutex_lock(&pool->lock);
        atomic_fetch_sub(&pool->stats.running, 1);
        done_locked(pool, job);
        (void)unref_locked(job); /* the worker's reference; the pool is not freed yet */
    }
    pthread_mutex_unlock(&pool->lock);
    return NULL;
}

struct api_json_pool *
api_json_pool_new(unsigned workers, unsigned queue)
{
    struct api_json_pool *pool = calloc(1, sizeof *pool);
    if (pool == NULL)
        return NULL;
    pool->capacity = queue;
    pthread_mutex_init(&pool->lock, NULL);
    pthread_cond_init(&pool->work, NULL);
    pool->threads = calloc(workers ? workers : 1, sizeof *pool->threads);
    for (unsigned i = 0; pool->threads != NULL && i < workers; i++) {
        if (pthread_create(&pool->threads[i], NULL, worker, pool) != 0)
            break;
        pool->n_threads++;
    }
    if (pool->n_threads == 0) {
        api_json_pool_free(&pool);
        return NULL;
    }
    return pool;
}

void
api_json_pool_free(struct api_json_pool **poolp)
{
    struct api_json_pool *pool = poolp ? *poolp : NULL;
    if (pool == NULL)
        return;
    pthread_mutex_lock(&pool->lock);
    pool->stopping = true;
    while (pool->head != NULL) { /* not begun: answered now */
        struct json_job *job = pool->head;
        pool->head = job->next;
        pool->queued--;
        atomic_fetch_sub(&pool->stats.queued, 1);
        if (job->drop != NULL)
            job->drop(job->run_arg);
        api_problem(&job->res, 503, NULL, "the server is shutting down");
        api_header_add(&job->res, "Retry-After", "5");
        done_locked(pool, job);
        (void)unref_locked(job);
    }
    pool->tail = NULL;
    pthread_cond_broadcast(&pool->work);
    pthread_mutex_unlock(&pool->lock);
    for (unsigned i = 0; i < pool->n_threads; i++)
        pthread_join(pool->threads[i], NULL);
    pthread_mutex_lock(&pool->lock);
    pool->freed = true;
    bool last = pool->jobs == 0;
    pthread_mutex_unlock(&pool->lock);
    if (last)
        pool_destroy(pool);
    *poolp = NULL;
}

struct api_json_pool_stats *
api_json_pool_stats(struct api_json_pool *pool)
{
    return &pool->stats;
}

bool
api_json_pool_defer(struct api_json_pool *pool, struct api_request *req, struct api_response *res)
{
    return api_json_pool_defer_run(pool, req, res, NULL, NULL, NULL);
}

bool
api_json_pool_defer_run(struct api_json_pool *pool, struct api_request *req,
                        struct api_response *res, api_pool_run_fn *run, void (*drop)(void *),
                        void *arg)
{
    struct json_job *job = calloc(1, sizeof *job);
    pthread_mutex_lock(&pool->lock);
    bool full = pool->stopping || pool->queued >= pool->capacity;
    if (job != NULL && !full) {
        job->base = (struct api_deferred){job_arm, job_finish, job_release};
        job->pool = pool;
        job->req = req;
        job->run = run;
        job->drop = drop;
        job->run_arg = arg;
        job->res.request_id = res->request_id;
        job->res.instance = res->instance;
        job->res.fd = -1;
        job->refs = 2; /* the queue's (then the worker's) and the request's */
        pool->jobs++;
        if (pool->tail != NULL)
            pool->tail->next = job;
        else
            pool->head = job;
        pool->tail = job;
        pool->queued++;
        atomic_fetch_add(&pool->stats.queued, 1);
        pthread_cond_signal(&pool->work);
    } else if (full) {
        atomic_fetch_add(&pool->stats.rejected, 1);
    }
    pthread_mutex_unlock(&pool->lock);
    if (job == NULL || full) {
        free(job);
        if (drop != NULL)
            drop(arg);
        api_problem(res, 503, NULL,
                    full ? "every worker parsing large JSON bodies is busy and the queue is full; "
                           "try again"
                         : "out of memory");
        api_header_add(res, "Retry-After", "2");
        return false;
    }
    res->deferred = &job->base;
    return true;
}
