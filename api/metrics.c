/* GET /metrics and the counters it reports; see api_metrics.h. */
#include "api_metrics.h"
#include "api_dataset.h"

#include "db_backup.h"
#include "db_lease.h"
#include "db_blobs.h"
#include "derive_pool.h"
#include "handlers.h"
#include "work_pool.h"

#include <pthread.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ---- the counters -------------------------------------------------------------------------- */

/* Routes in the table at most, and one more slot for requests that matched none. */
#define ROUTES_MAX 64
#define UNMATCHED ROUTES_MAX
#define STATUS_MAX 600

/* Upper bounds of the latency buckets, in seconds; +Inf follows. From a cached derivative
 * (well under a millisecond) to an import of minutes. */
static const double bucket_le[] = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                   0.25,   0.5,   1,      2.5,   5,    10,    30,   120};
#define BUCKETS (sizeof bucket_le / sizeof bucket_le[0] + 1)

struct route_stats {
    atomic_ullong by_status[STATUS_MAX]; /* [0]: no answer was sent */
    atomic_ullong bucket[BUCKETS];       /* not cumulative here; summed when written */
    atomic_ullong sum_us;                /* latency sum in microseconds */
};

/* Zero-initialised (static storage), so counting needs no set-up. */
static struct route_stats route_stats[ROUTES_MAX + 1];

static struct {
    atomic_ullong started, succeeded, failed, entries, bytes;
    atomic_long running;
} imports;

void
api_metrics_request(const struct api_route *route, int status, double seconds)
{
    size_t count, i = UNMATCHED;
    const struct api_route *table = api_routes(&count);
    if (route != NULL && route >= table && route < table + count && route - table < ROUTES_MAX)
        i = (size_t)(route - table);
    struct route_stats *s = &route_stats[i];
    size_t b = 0;
    while (b < BUCKETS - 1 && seconds > bucket_le[b])
        b++;
    atomic_fetch_add_explicit(&s->by_status[status > 0 && status < STATUS_MAX ? status : 0], 1,
                              memory_order_relaxed);
    atomic_fetch_add_explicit(&s->bucket[b], 1, memory_order_relaxed);
    atomic_fetch_add_explicit(&s->sum_us, (unsigned long long)(seconds > 0 ? seconds * 1e6 : 0),
                              memory_order_relaxed);
}

void
api_metrics_import_begin(void)
{
    atomic_fetch_add(&imports.started, 1);
    atomic_fetch_add(&imports.running, 1);
}

void
api_metrics_import_end(bool ok, uint64_t entries, uint64_t bytes)
{
    atomic_fetch_sub(&imports.running, 1);
    if (!ok) {
        atomic_fetch_add(&imports.failed, 1);
        return;
    }
    atomic_fetch_add(&imports.succeeded, 1);
    atomic_fetch_add(&imports.entries, entries);
    atomic_fetch_add(&imports.bytes, bytes);
}

/* ---- the text ------------------------------------------------------------------------------ */

/* The body being written: grows as needed; a failed growth sticks (NULL text at the end). */
struct out {
    char *text;
    size_t len, cap;
    bool failed;
};

static void put(struct out *o, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void
put(struct out *o, const char *fmt, ...)
{
    for (int round = 0; round < 2 && !o->failed; round++) {
        va_list ap;
        va_start(ap, fmt);
        int n = vsnprintf(o->text + o->len, o->cap - o->len, fmt, ap);
        va_end(ap);
        if (n < 0) {
            o->failed = true;
            return;
        }
        if ((size_t)n < o->cap - o->len) {
            o->len += (size_t)n;
            return;
        }
        size_t cap = o->cap * 2;
        while (cap - o->len <= (size_t)n)
            cap *= 2;
        char *grown = realloc(o->text, cap);
        if (grown == NULL) {
            o->failed = true;
            return;
        }
        o->text = grown;
        o->cap = cap;
    }
}

/* "# HELP name help" and "# TYPE name type". */
static void
family(struct out *o, const char *name, const char *type, const char *help)
{
    put(o, "# HELP %s %s\n# TYPE %s %s\n", name, help, name, type);
}

/* A family of one unlabelled sample. */
static void
single(struct out *o, const char *name, const char *type, const char *help,
       unsigned long long value)
{
    family(o, name, type, help);
    put(o, "%s %llu\n", name, value);
}

/* method and route labels of route slot i; the pattern holds no character that needs an
 * escape in a label value (", \ or a newline). */
static void
route_labels(size_t i, char *buf, size_t len)
{
    size_t count;
    const struct api_route *table = api_routes(&count);
    if (i == UNMATCHED || i >= count)
        snprintf(buf, len, "method=\"\",route=\"unmatched\"");
    else
        snprintf(buf, len, "method=\"%s\",route=\"%s\"", api_method_name(table[i].method),
                 table[i].pattern);
}

static void
requests_source(struct out *o, const struct api_ctx *ctx)
{
    (void)ctx;
    char labels[200];
    family(o, "idmatd_http_requests_total", "counter",
           "Requests answered, by route (the route pattern; \"unmatched\": no route had the "
           "path or the method) and status; HEAD counts with its GET route.");
    for (size_t i = 0; i <= ROUTES_MAX; i++) {
        route_labels(i, labels, sizeof labels);
        for (int code = 100; code < STATUS_MAX; code++) {
            unsigned long long n =
                atomic_load_explicit(&route_stats[i].by_status[code], memory_order_relaxed);
            if (n > 0)
                put(o, "idmatd_http_requests_total{%s,status=\"%d\"} %llu\n", labels, code, n);
        }
    }
    family(o, "idmatd_http_requests_unanswered_total", "counter",
           "Requests that ended without an answer (the client closed the connection first).");
    for (size_t i = 0; i <= ROUTES_MAX; i++) {
        unsigned long long n =
            atomic_load_explicit(&route_stats[i].by_status[0], memory_order_relaxed);
        if (n > 0) {
            route_labels(i, labels, sizeof labels);
            put(o, "idmatd_http_requests_unanswered_total{%s} %llu\n", labels, n);
        }
    }
    family(o, "idmatd_http_request_duration_seconds", "histogram",
           "Time from a request's first line to its completion (the answer sent), by route.");
    for (size_t i = 0; i <= ROUTES_MAX; i++) {
        unsigned long long b[BUCKETS], total = 0;
        for (size_t k = 0; k < BUCKETS; k++)
            total += b[k] = atomic_load_explicit(&route_stats[i].bucket[k], memory_order_relaxed);
        if (total == 0)
            continue;
        route_labels(i, labels, sizeof labels);
        unsigned long long cumulative = 0;
        for (size_t k = 0; k < BUCKETS; k++) {
            cumulative += b[k];
            if (k < BUCKETS - 1)
                put(o, "idmatd_http_request_duration_seconds_bucket{%s,le=\"%g\"} %llu\n", labels,
                    bucket_le[k], cumulative);
            else
                put(o, "idmatd_http_request_duration_seconds_bucket{%s,le=\"+Inf\"} %llu\n", labels,
                    cumulative);
        }
        put(o, "idmatd_http_request_duration_seconds_sum{%s} %.6f\n", labels,
            (double)atomic_load_explicit(&route_stats[i].sum_us, memory_order_relaxed) / 1e6);
        put(o, "idmatd_http_request_duration_seconds_count{%s} %llu\n", labels, cumulative);
    }
}

static void
server_source(struct out *o, const struct api_ctx *ctx)
{
    const struct api_server_stats *s = ctx->server_stats;
    if (s == NULL)
        return;
    single(o, "idmatd_http_requests_in_flight", "gauge", "Requests begun and not yet completed.",
           (unsigned long long)atomic_load(&s->requests_in_flight));
    single(o, "idmatd_http_connections_open", "gauge", "Open client connections.",
           (unsigned long long)atomic_load(&s->connections_open));
    single(o, "idmatd_http_slow_closed_total", "counter",
           "Connections closed for a slow head or body.",
           (unsigned long long)atomic_load(&s->slow_closed));
}

static void
derive_source(struct out *o, const struct api_ctx *ctx)
{
    if (ctx->derive == NULL)
        return;
    struct api_derive_stats *s = api_derive_pool_stats(ctx->derive);
    single(o, "idmatd_derive_computed_total", "counter", "Derivatives computed and stored.",
           atomic_load(&s->computed));
    single(o, "idmatd_derive_cache_hits_total", "counter",
           "Derivative requests served from the cache.", atomic_load(&s->hits));
    single(o, "idmatd_derive_cache_misses_total", "counter",
           "Derivative requests that found no cached derivative and waited for one to be made "
           "(computed, or joined).",
           atomic_load(&s->misses));
    single(o, "idmatd_derive_joined_total", "counter",
           "Requests that joined a computation in progress (single flight).",
           atomic_load(&s->joined));
    single(o, "idmatd_derive_rejected_total", "counter",
           "Requests refused because the queue was full.", atomic_load(&s->rejected));
    single(o, "idmatd_derive_failed_total", "counter", "Derivative computations that failed.",
           atomic_load(&s->failed));
    single(o, "idmatd_derive_evicted_total", "counter",
           "Derivatives evicted from the cache, least recently used first "
           "(--derive-cache-bytes).",
           atomic_load(&s->evicted));
    single(o, "idmatd_derive_evicted_bytes_total", "counter", "Bytes of the derivatives evicted.",
           atomic_load(&s->evicted_bytes));
    single(o, "idmatd_derive_queued", "gauge",
           "Derivative jobs waiting for a worker (the queue depth).", atomic_load(&s->queued));
    single(o, "idmatd_derive_running", "gauge", "Derivative jobs being computed.",
           atomic_load(&s->running));
    single(o, "idmatd_derive_lease_waits_total", "counter",
           "Derivative jobs that found another node making the same derivative and waited.",
           atomic_load(&s->lease_waits));
    single(o, "idmatd_derive_waited_total", "counter",
           "Derivative jobs answered by the derivative another node made while they waited.",
           atomic_load(&s->waited));
    single(o, "idmatd_derive_wait_timeouts_total", "counter",
           "Derivative jobs that gave up waiting for another node (answered 503).",
           atomic_load(&s->wait_timeouts));
    struct db_lease_keeper *k = api_derive_pool_leases(ctx->derive);
    if (k != NULL) {
        struct db_lease_stats ls;
        db_lease_keeper_stats(k, &ls);
        single(o, "idmatd_leases_held", "gauge",
               "Leases this node holds now (derivatives being made, a gc pass).", ls.held);
        single(o, "idmatd_leases_lost_total", "counter",
               "Renewals that found their lease taken over by another node (renewed too late).",
               ls.lost);
    }
}

/* The counters and gauges of a work pool, named prefix_total, prefix_rejected_total,
 * prefix_queued and prefix_running, for what (a plural noun); nothing for a NULL pool. */
static void
pool_source(struct out *o, struct api_work_pool_stats *j, const char *prefix, const char *what)
{
    if (j == NULL)
        return;
    char name[96], help[200];
    snprintf(name, sizeof name, "%s_total", prefix);
    snprintf(help, sizeof help, "%s handed to a worker.", what);
    single(o, name, "counter", help, atomic_load(&j->started));
    snprintf(name, sizeof name, "%s_rejected_total", prefix);
    snprintf(help, sizeof help,
             "%s refused with 503: every worker busy and the queue full, or no worker free "
             "within the wait.",
             what);
    single(o, name, "counter", help, atomic_load(&j->rejected));
    snprintf(name, sizeof name, "%s_queued", prefix);
    snprintf(help, sizeof help, "%s waiting for a worker.", what);
    single(o, name, "gauge", help, atomic_load(&j->queued));
    snprintf(name, sizeof name, "%s_running", prefix);
    snprintf(help, sizeof help, "%s being handled by a worker.", what);
    single(o, name, "gauge", help, atomic_load(&j->running));
}

static void
pools_source(struct out *o, const struct api_ctx *ctx)
{
    pool_source(o, ctx->json_pool ? api_work_pool_stats(ctx->json_pool) : NULL,
                "idmatd_json_parses", "Large JSON bodies");
    pool_source(o, ctx->upload_pool ? api_work_pool_stats(ctx->upload_pool) : NULL,
                "idmatd_upload_decodes", "Uploads");
    pool_source(o, ctx->write_pool ? api_work_pool_stats(ctx->write_pool) : NULL, "idmatd_writes",
                "Writing requests");
    pool_source(o, ctx->exports ? api_export_pool_stats(ctx->exports) : NULL,
                "idmatd_dataset_exports", "Data-set exports (GET .../dataset)");
    pool_source(o, ctx->fetch_pool ? api_work_pool_stats(ctx->fetch_pool) : NULL,
                "idmatd_blob_fetches", "GETs whose blob was not in the local cache of S3 objects");
}

/* The database's group commit (db_write_stats). */
static void
commit_source(struct out *o, const struct api_ctx *ctx)
{
    if (ctx->db == NULL)
        return;
    struct db_write_stats w;
    db_write_stats(ctx->db, &w);
    single(o, "idmatd_db_commits_total", "counter",
           "Database transactions committed, one fsync each; each holds the writes that waited "
           "for the one before (group commit).",
           w.groups);
    single(o, "idmatd_db_committed_writes_total", "counter", "Writes committed in them.", w.writes);
    single(o, "idmatd_db_failed_commits_total", "counter",
           "Transactions whose commit failed, failing every write in them.", w.failed_groups);
    single(o, "idmatd_db_commit_writes_max", "gauge", "Most writes one commit held.",
           w.largest_group);
}

static void
imports_source(struct out *o, const struct api_ctx *ctx)
{
    (void)ctx;
    single(o, "idmatd_imports_started_total", "counter",
           "Data-set imports begun (PUT .../dataset, with or without ?async=1).",
           atomic_load(&imports.started));
    single(o, "idmatd_imports_succeeded_total", "counter", "Data-set imports committed.",
           atomic_load(&imports.succeeded));
    single(o, "idmatd_imports_failed_total", "counter",
           "Data-set imports that ended without a commit (refused, failed or cancelled).",
           atomic_load(&imports.failed));
    long running = atomic_load(&imports.running);
    single(o, "idmatd_imports_in_progress", "gauge", "Data-set imports running now.",
           running > 0 ? (unsigned long long)running : 0);
    single(o, "idmatd_imports_entries_total", "counter",
           "Archive entries of the committed imports.", atomic_load(&imports.entries));
    single(o, "idmatd_imports_bytes_total", "counter", "Archive bytes of the committed imports.",
           atomic_load(&imports.bytes));
}

/* The store's sizes take a scan of the blob rows (tens of milliseconds for a million, on the
 * HTTP thread that answers the scrape), so they are read at most once every SIZES_TTL seconds
 * whatever the scrape rate; a scrape in between gets the last reading. */
#define SIZES_TTL 10.0
static struct {
    pthread_mutex_t lock;
    const struct db *db; /* whose reading it is */
    double at;           /* CLOCK_MONOTONIC seconds */
    struct db_sizes z;
    bool ok;
} sizes = {.lock = PTHREAD_MUTEX_INITIALIZER};

static bool
sizes_read(struct db *db, struct db_sizes *z)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    double now = (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
    pthread_mutex_lock(&sizes.lock);
    if (!sizes.ok || sizes.db != db || now - sizes.at >= SIZES_TTL) {
        sizes.ok = db_sizes(db, &sizes.z) == DB_OK;
        sizes.db = db;
        sizes.at = now;
    }
    bool ok = sizes.ok;
    *z = sizes.z;
    pthread_mutex_unlock(&sizes.lock);
    return ok;
}

/* What the store takes (read at most every SIZES_TTL s). Left out when the database fails. */
static void
store_source(struct out *o, const struct api_ctx *ctx)
{
    struct db_sizes z;
    if (ctx->db == NULL || !sizes_read(ctx->db, &z))
        return;
    single(o, "idmatd_db_bytes", "gauge", "Size of the database file.", z.db_bytes);
    single(o, "idmatd_db_wal_bytes", "gauge", "Size of the database's write-ahead log.",
           z.wal_bytes);
    single(o, "idmatd_blobs", "gauge", "Blobs in the blob store (images and derivatives).",
           z.blobs);
    single(o, "idmatd_blob_bytes", "gauge", "Bytes of every blob in the blob store.", z.blob_bytes);
    single(o, "idmatd_derive_cache_entries", "gauge", "Derivatives in the cache.", z.derivatives);
    single(o, "idmatd_derive_cache_bytes", "gauge",
           "Bytes of the cached derivatives' blobs (part of idmatd_blob_bytes).",
           z.derivative_bytes);
}

/* The S3 blob store's requests and its local cache of objects; nothing with local files. */
static void
blob_source(struct out *o, const struct api_ctx *ctx)
{
    struct db_blob_stats b;
    if (ctx->db == NULL)
        return;
    db_blob_stats(ctx->db, &b);
    if (!b.s3)
        return;
    single(o, "idmatd_s3_requests_total", "counter",
           "Requests of the blob store to S3 (PUT, GET, HEAD, DELETE, list).", b.s3_requests);
    single(o, "idmatd_s3_errors_total", "counter",
           "Requests to S3 that failed (no answer, refused, 5xx; not a missing object).",
           b.s3_errors);
    single(o, "idmatd_blob_cache_hits_total", "counter",
           "Blob reads served from the local cache of S3 objects.", b.cache_hits);
    single(o, "idmatd_blob_cache_misses_total", "counter",
           "Blob reads that fetched the object from S3 into the cache.", b.cache_misses);
    single(o, "idmatd_blob_cache_bytes", "gauge", "Bytes of the local cache of S3 objects.",
           b.cache_bytes);
}

/* The registry: every source of families, in the order they are written. */
static void (*const sources[])(struct out *o, const struct api_ctx *ctx) = {
    requests_source, server_source,  derive_source, pools_source,
    commit_source,   imports_source, store_source,  blob_source,
};

char *
api_metrics_text(const struct api_ctx *ctx)
{
    struct out o = {.cap = 16384};
    o.text = malloc(o.cap);
    if (o.text == NULL)
        return NULL;
    o.text[0] = '\0';
    for (size_t i = 0; i < sizeof sources / sizeof sources[0]; i++)
        sources[i](&o, ctx);
    if (o.failed) {
        free(o.text);
        return NULL;
    }
    return o.text;
}

void
api_metrics(struct api_request *req, struct api_response *res)
{
    char *text = api_metrics_text(req->ctx);
    if (text == NULL) {
        api_db_failure(res, DB_NOMEM);
        return;
    }
    res->status = 200;
    res->content_type = "text/plain; version=0.0.4; charset=utf-8";
    res->body = text;
    res->body_len = strlen(text);
    api_header_add(res, "Cache-Control", "no-store");
}
