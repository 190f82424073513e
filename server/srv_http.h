/*
 * srv_http: the HTTP side of `idmatd serve` on libmicrohttpd: an internal thread pool with
 * epoll, the connection limits, request ids, streaming and size-capping of request bodies,
 * the access log, and the hand-over of each request to api/. The only module with
 * <microhttpd.h>.
 *
 * srv_http_start() and srv_http_stop() are called from one thread; everything in between runs
 * on libmicrohttpd's threads.
 */
#ifndef SRV_HTTP_H
#define SRV_HTTP_H

#include <stdint.h>

#include "api.h"
#include "srv_config.h"

struct srv_http;

/* Binds and starts serving; *out is NULL and err says why on failure. ctx must outlive the
 * server. */
int srv_http_start(const struct srv_config *cfg, const struct api_ctx *ctx, struct srv_http **out,
                   char *err, size_t errlen);

/* The port actually bound (useful with --port 0). */
uint16_t srv_http_port(const struct srv_http *http);

/* Stops accepting, lets requests in flight finish for up to timeout_s seconds, then closes
 * every connection and frees the server; sets *http to NULL. */
void srv_http_stop(struct srv_http **http, long timeout_s);

/* srv_http_stop, calling before_close(arg) once the wait is over and before any connection is
 * closed: the place to stop the derivative workers, which wakes every parked request, so that
 * none is still suspended when libmicrohttpd shuts down. */
void srv_http_stop_with(struct srv_http **http, long timeout_s, void (*before_close)(void *arg),
                        void *arg);

#endif
