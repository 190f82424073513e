/*
 * json_pool: runs the handlers of large JSON bodies off the HTTP threads. Parsing, validating
 * and storing a body of megabytes takes seconds and holds a tree of it in memory; on an I/O
 * thread that would stall every other connection of that thread. api_handle() hands such a
 * request here instead: the connection is parked (struct api_deferred) and one of
 * --max-parses workers runs the route's handler on it, so that no more than that many large
 * bodies are parsed at once, whatever the number of clients. Up to --parse-queue requests may
 * wait for a worker; beyond that a request is refused at once with 503 and Retry-After.
 *
 * A parked request stays valid until its deferred answer was finished or released: the server
 * never frees a suspended connection's request, and api_json_pool_free() (called before the
 * server drops its connections) waits for the handlers running. A handler run here may read
 * the request's headers: the connection is suspended, nothing changes them. Thread-safe.
 */
#ifndef API_JSON_POOL_H
#define API_JSON_POOL_H

#include <stdatomic.h>
#include <stdbool.h>

#include "api.h"

/* Bodies at least this large are handled by the pool; smaller ones (parsed in well under a
 * millisecond, a few megabytes of tree at most) inline, which keeps their latency. */
#define API_JSON_POOL_MIN_BYTES (64 * 1024)

struct api_json_pool;

/* Counters for /metrics. */
struct api_json_pool_stats {
    atomic_ullong started;  /* handlers begun on a worker */
    atomic_ullong rejected; /* refused with 503: every worker busy and the queue full */
    atomic_uint queued;     /* waiting for a worker now */
    atomic_uint running;    /* being handled now */
};

/* Starts workers threads with room for queue waiting requests. NULL on failure. */
struct api_json_pool *api_json_pool_new(unsigned workers, unsigned queue);

/* Answers the requests still waiting with 503, waits for the running ones, stops the workers
 * and frees the pool (once the last parked request let go of its job); sets *pool NULL.
 * NULL-safe. */
void api_json_pool_free(struct api_json_pool **pool);

struct api_json_pool_stats *api_json_pool_stats(struct api_json_pool *pool);

/* Queues req's handler: sets res->deferred and returns true; when the queue is full or memory
 * short answers res with 503 (Retry-After) and returns false. */
bool api_json_pool_defer(struct api_json_pool *pool, struct api_request *req,
                         struct api_response *res);

/* A job of its own instead of the route's handler: run(arg, req, res) on a worker. When the
 * job never runs (the server stops first, or it is refused here), drop(arg) is called instead
 * (may be NULL), so that what arg owns (a streamed body) is freed. Used for PUT .../dataset,
 * whose body the server would discard once api_handle() returned. */
typedef void api_pool_run_fn(void *arg, struct api_request *req, struct api_response *res);
bool api_json_pool_defer_run(struct api_json_pool *pool, struct api_request *req,
                             struct api_response *res, api_pool_run_fn *run, void (*drop)(void *),
                             void *arg);

#endif
