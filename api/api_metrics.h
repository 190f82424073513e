/*
 * api_metrics: what GET /metrics reports, in the Prometheus text exposition format 0.0.4.
 *
 * The counters that no other module owns live here, process-wide: requests by route and
 * status with a latency histogram per route (api_metrics_request(), called by the server once
 * per finished request), and the data-set imports (api_metrics_import_*()). Both are plain
 * relaxed atomics in static arrays indexed by the route's place in the route table: no lock,
 * no allocation on the request path, and a bounded number of series (the route patterns, never
 * the raw paths).
 *
 * api_metrics_text() writes every family from a table of sources (this module's counters, the
 * derivative pool, the work pools, the server's connection gauges, the store's sizes), each
 * with # HELP and # TYPE. Thread-safe throughout.
 */
#ifndef API_METRICS_H
#define API_METRICS_H

#include <stdbool.h>
#include <stdint.h>

#include "api.h"

/* Counts one finished request: route is the matched route (NULL: none matched, e.g. 404 or
 * 405), status the answer's status (0: none was sent; the client went away first), seconds
 * from its request line to its completion. */
void api_metrics_request(const struct api_route *route, int status, double seconds);

/* An import (PUT .../dataset, sync or async, or `idmatd import`) begins; every begin is
 * followed by one end. */
void api_metrics_import_begin(void);

/* It ended: ok (committed) with entries archive entries and bytes archive bytes, or failed. */
void api_metrics_import_end(bool ok, uint64_t entries, uint64_t bytes);

/* The body of GET /metrics; malloc'd, caller frees; NULL when out of memory. */
char *api_metrics_text(const struct api_ctx *ctx);

#endif
