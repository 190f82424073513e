/*
 * api/work_pool without a server: handlers that block until the test lets them go, so that
 * what the pool does with a full queue, an expired wait (--decode-wait) and a shutdown is
 * seen in order, never by timing. The server's part is played here: defer, arm with a
 * wake-up, finish, release.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <pthread.h>
#include <stdbool.h>
#include <string.h>
#include <cmocka.h>

#include "work_pool.h"

/* A gate the blocking handler waits at. */
static pthread_mutex_t gate_lock = PTHREAD_MUTEX_INITIALIZER;
static pthread_cond_t gate_cond = PTHREAD_COND_INITIALIZER;
static bool gate_open, handler_entered;

static void
blocking_handler(struct api_request *req, struct api_response *res)
{
    (void)req;
    pthread_mutex_lock(&gate_lock);
    handler_entered = true;
    pthread_cond_broadcast(&gate_cond);
    while (!gate_open)
        pthread_cond_wait(&gate_cond, &gate_lock);
    pthread_mutex_unlock(&gate_lock);
    res->status = 204;
}

/* One request as the server holds it. */
struct parked {
    struct api_request req;
    struct api_response res;
    pthread_mutex_t lock;
    pthread_cond_t cond;
    bool woken;
};

static void
wake(void *arg)
{
    struct parked *p = arg;
    pthread_mutex_lock(&p->lock);
    p->woken = true;
    pthread_cond_signal(&p->cond);
    pthread_mutex_unlock(&p->lock);
}

static const struct api_route route = {API_PUT,          "/x", API_ACCESS_PUBLIC, API_BODY_STREAM,
                                       blocking_handler, 0};

/* Defers p's request; returns whether it was taken (else p->res holds the 503). */
static bool
submit(struct api_work_pool *pool, struct parked *p)
{
    memset(p, 0, sizeof *p);
    pthread_mutex_init(&p->lock, NULL);
    pthread_cond_init(&p->cond, NULL);
    p->req.route = &route;
    p->res.fd = -1;
    if (!api_work_pool_defer(pool, &p->req, &p->res))
        return false;
    if (p->res.deferred->arm(p->res.deferred, wake, p))
        wake(p);
    return true;
}

/* Waits for p's wake-up and takes its answer; returns the status. */
static int
answer(struct parked *p, bool *retry_after)
{
    pthread_mutex_lock(&p->lock);
    while (!p->woken)
        pthread_cond_wait(&p->cond, &p->lock);
    pthread_mutex_unlock(&p->lock);
    struct api_deferred *d = p->res.deferred;
    p->res.deferred = NULL;
    d->finish(d, &p->req, &p->res);
    d->release(d);
    *retry_after = false;
    for (size_t i = 0; i < p->res.n_headers; i++)
        *retry_after |= strcmp(p->res.headers[i].name, "Retry-After") == 0;
    int status = p->res.status;
    api_response_cleanup(&p->res);
    pthread_mutex_destroy(&p->lock);
    pthread_cond_destroy(&p->cond);
    return status;
}

static void
wait_entered(void)
{
    pthread_mutex_lock(&gate_lock);
    while (!handler_entered)
        pthread_cond_wait(&gate_cond, &gate_lock);
    pthread_mutex_unlock(&gate_lock);
}

static void
open_gate(void)
{
    pthread_mutex_lock(&gate_lock);
    gate_open = true;
    pthread_cond_broadcast(&gate_cond);
    pthread_mutex_unlock(&gate_lock);
}

static void
reset_gate(void)
{
    gate_open = false;
    handler_entered = false;
}

/* One worker busy: a request waits at most wait_ms, then is answered 503 with Retry-After;
 * the busy one still finishes. */
static void
test_wait_expires(void **state)
{
    (void)state;
    reset_gate();
    const struct api_work_pool_opts opts = {.workers = 1, .queue = 1, .wait_ms = 20, .what = "x"};
    struct api_work_pool *pool = api_work_pool_new(&opts);
    assert_non_null(pool);
    static struct parked busy, waiting;
    assert_true(submit(pool, &busy));
    wait_entered();
    assert_true(submit(pool, &waiting));
    bool retry;
    assert_int_equal(answer(&waiting, &retry), 503); /* its wait ran out: the sweeper */
    assert_true(retry);
    assert_int_equal(atomic_load(&api_work_pool_stats(pool)->rejected), 1);
    open_gate();
    assert_int_equal(answer(&busy, &retry), 204);
    api_work_pool_free(&pool);
    assert_null(pool);
}

static void *
free_pool(void *arg)
{
    api_work_pool_free(arg);
    return NULL;
}

/* With wait 0 only an idle worker takes a request; without a wait, one more than the queue
 * holds is refused at once; with the pool stopping, what waits is answered 503 (shutting
 * down) and what runs finishes. */
static void
test_no_wait_and_shutdown(void **state)
{
    (void)state;
    reset_gate();
    const struct api_work_pool_opts none = {.workers = 1, .queue = 4, .wait_ms = 0, .what = "x"};
    struct api_work_pool *pool = api_work_pool_new(&none);
    static struct parked busy, second, queued;
    assert_true(submit(pool, &busy));
    wait_entered();
    assert_false(submit(pool, &second));
    assert_int_equal(second.res.status, 503);
    api_response_cleanup(&second.res);
    open_gate();
    bool retry;
    assert_int_equal(answer(&busy, &retry), 204);
    api_work_pool_free(&pool);

    reset_gate();
    const struct api_work_pool_opts forever = {.workers = 1, .queue = 1, .wait_ms = -1};
    pool = api_work_pool_new(&forever);
    assert_true(submit(pool, &busy));
    wait_entered();
    assert_true(submit(pool, &queued));
    assert_false(submit(pool, &second)); /* the queue of one holds the queued one */
    assert_int_equal(second.res.status, 503);
    api_response_cleanup(&second.res);
    /* free waits for the running handler: let it go from here once the queued one is out */
    struct api_work_pool *stopping = pool;
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, free_pool, &stopping), 0);
    assert_int_equal(answer(&queued, &retry), 503);
    assert_true(retry);
    open_gate();
    pthread_join(t, NULL);
    assert_int_equal(answer(&busy, &retry), 204);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_wait_expires),
        cmocka_unit_test(test_no_wait_and_shutdown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
