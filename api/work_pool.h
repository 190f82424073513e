/*
 * work_pool: runs route handlers off the HTTP threads, on a bounded pool of workers. Heavy
 * work on an I/O thread (parsing and storing a JSON body of megabytes; decoding, checking and
 * committing an uploaded image) would stall every other connection of that thread. api_handle()
 * hands such a request here instead: the connection is parked (struct api_deferred) and one of
 * the pool's workers runs the route's handler on it, so that no more than that many run at
 * once, whatever the number of clients. Two pools exist: large JSON bodies (--max-parses,
 * --parse-queue) and uploads (--max-decodes, --upload-queue, --decode-wait).
 *
 * Up to opts.queue requests may wait for a busy worker; beyond that a request is refused at once
 * with 503 and Retry-After. With opts.wait_ms >= 0 a request waits at most that long for a
 * worker (0: it is taken only when a worker is idle now), then is answered 503 too.
 *
 * A streamed body (req->upload) belongs to the pool from api_work_pool_defer() on: the worker
 * hands it to the handler, and a request answered without running (refused, expired, shut
 * down) has its temporary file removed.
 *
 * A parked request stays valid until its deferred answer was finished or released: the server
 * never frees a suspended connection's request, and api_work_pool_free() (called before the
 * server drops its connections) waits for the handlers running. A handler run here may read
 * the request's headers: the connection is suspended, nothing changes them. Thread-safe.
 */
#ifndef API_WORK_POOL_H
#define API_WORK_POOL_H

#include <stdatomic.h>
#include <stdbool.h>

#include "api.h"

/* JSON bodies at least this large are handled by the JSON pool; smaller ones (parsed in well
 * under a millisecond, a few megabytes of tree at most) inline, which keeps their latency. */
#define API_JSON_POOL_MIN_BYTES (64 * 1024)

struct api_work_pool;

/* Counters for /metrics. */
struct api_work_pool_stats {
    atomic_ullong started;  /* handlers begun on a worker */
    atomic_ullong rejected; /* refused with 503: the queue full, or no worker within the wait */
    atomic_uint queued;     /* waiting for a worker now */
    atomic_uint running;    /* being handled now */
};

struct api_work_pool_opts {
    unsigned workers; /* threads, at least 1 */
    unsigned queue;   /* requests that may wait for a worker */
    long wait_ms;     /* longest wait for a worker; -1: as long as it takes */
    const char *what; /* for the 503's detail: "parsing large JSON bodies", "decoding uploads" */
};

/* Starts the workers. NULL on failure. */
struct api_work_pool *api_work_pool_new(const struct api_work_pool_opts *opts);

/* Answers the requests still waiting with 503, waits for the running ones, stops the workers
 * and frees the pool (once the last parked request let go of its job); sets *pool NULL.
 * NULL-safe. */
void api_work_pool_free(struct api_work_pool **pool);

struct api_work_pool_stats *api_work_pool_stats(struct api_work_pool *pool);

/* Queues req's handler, taking req->upload: sets res->deferred and returns true; when the
 * queue is full (or, with wait_ms 0, no worker is idle) or memory short answers res with 503
 * (Retry-After), removes the upload and returns false. */
bool api_work_pool_defer(struct api_work_pool *pool, struct api_request *req,
                         struct api_response *res);

#endif
