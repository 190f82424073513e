/* libmicrohttpd glue; see srv_http.h. */
#include "srv_http.h"

#include "api_metrics.h"
#include "srv_log.h"

#include <arpa/inet.h>
#include <ctype.h>
#include <microhttpd.h>
#include <pthread.h>
#include <sys/socket.h>
#include <netinet/in.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/random.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#define REQUEST_MAGIC 0x1d4a7e91u
#define REQUEST_ID_MAX 64
/* A request target longer than this, or with more query arguments, is answered 414 before
 * libmicrohttpd parses its query: no route takes more than a few arguments, and a query that
 * fills the connection's memory pool makes the library drop the request without an answer. */
#define TARGET_MAX 8192
#define QUERY_ARGS_MAX 64
/* A header field longer than this (name and value), or a head whose fields add up to more, is
 * answered 431: no client of idmatd needs more, and a head that fills the connection's memory
 * pool gets libmicrohttpd's own answer (an HTML 431), not a problem. */
#define HEADER_FIELD_MAX 8192
#define HEADER_TOTAL_MAX 32768

/* The slow-client guard: every open connection is listed with what it has done, so that a
 * watchdog thread can close those that take too long over their request head or send their
 * body too slowly (slowloris), and the accept policy can make room for a new client by
 * closing the oldest connection that has not finished its head. Connections that are being
 * served are never closed for a newcomer. All under guard.lock. */
struct srv_guard {
    pthread_mutex_t lock;
    pthread_cond_t wake; /* the watchdog sleeps on it between sweeps; signalled to stop */
    pthread_t thread;
    bool running, stop;
    struct srv_conn *head;                 /* every open connection, newest first */
    long open;                             /* the list's length */
    long cut_head, cut_body, cut_for_room; /* connections closed, by reason (for the log) */
};

struct srv_http {
    struct MHD_Daemon *daemon;
    struct srv_guard guard;
    const struct api_ctx *ctx;
    const struct srv_config *cfg;
    atomic_long in_flight; /* requests begun and not yet completed */
    atomic_bool stopping;  /* SIGTERM seen: answer with Connection: close */
    atomic_bool closed;    /* before_close is about to free what handlers use: answer 503 */
    atomic_long handling;  /* api_handle calls running now */
    atomic_uint_fast64_t next_id;
    uint32_t id_prefix; /* random per process, so ids stay unique across restarts */
    uint16_t port;
    char *tls_cert, *tls_key; /* PEM texts, kept while the daemon runs */
};

/* One connection, from accept to close: it knows its request in progress, so that a request
 * libmicrohttpd drops without calling the completion callback (it does when the request head
 * overflows the connection's memory pool) is still logged and freed when the connection
 * closes. Touched only by the connection's own thread. */
struct srv_conn {
    struct srv_request *current;
    /* the rest is the guard's, under guard.lock */
    struct srv_conn *prev, *next;
    int fd;
    double head_since;        /* ms (monotonic) the head being awaited began; 0: not awaiting */
    double body_mark;         /* ms of the current body-rate window's start; 0: no body */
    uint64_t body_bytes;      /* body bytes received so far */
    uint64_t body_mark_bytes; /* body_bytes at body_mark */
    bool cut;                 /* shut down by the guard; closing */
};

/* One HTTP request, from its request line to the completion callback (or, failing that, the
 * close of its connection). */
struct srv_request {
    unsigned magic;
    struct srv_http *http;
    struct srv_conn *conn_state; /* NULL when the connection had none (out of memory) */
    bool target_too_long;        /* answered 414: the query was cut before it was parsed */
    char request_id[REQUEST_ID_MAX + 1];
    char *target;    /* the request target as sent, for the log */
    const char *url; /* the decoded path; libmicrohttpd keeps it until completion */
    char *path;      /* a copy of url, cut into segments by the router */
    struct timespec start;
    const char *method;
    bool routed; /* the first call (headers complete) has been handled */
    bool queued; /* a response is queued */
    struct api_match match;
    size_t body_limit;
    char *body;
    size_t body_len, body_cap;
    bool overflow;             /* more body arrived than body_limit */
    struct api_upload *upload; /* the sink of an API_BODY_STREAM body */
    int upload_failed;         /* the sink refused bytes: the status to answer (507: disk full) */
    struct api_response early; /* an answer decided from the headers alone */
    bool has_early;
    struct api_request areq;       /* built when the headers are in: admitted before any body */
    struct api_deferred *deferred; /* the answer is being made elsewhere; we are suspended */
    uint64_t bytes_in;
    int status;
    uint64_t bytes_out;
};

static void redact_target(char **target);

static const char *
transport_header(void *conn, const char *name)
{
    return MHD_lookup_connection_value(conn, MHD_HEADER_KIND, name);
}

static const char *
transport_query(void *conn, const char *key)
{
    return MHD_lookup_connection_value(conn, MHD_GET_ARGUMENT_KIND, key);
}

static const struct api_transport transport = {transport_header, transport_query};

static double
ms_since(const struct timespec *t0)
{
    struct timespec t1;
    clock_gettime(CLOCK_MONOTONIC, &t1);
    return (double)(t1.tv_sec - t0->tv_sec) * 1e3 + (double)(t1.tv_nsec - t0->tv_nsec) / 1e6;
}

static double
now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec / 1e6;
}

/* ---- the slow-client guard ---------------------------------------------------------------- */

/* How often the watchdog looks, and how long a head must have been waited for before its
 * connection may be closed to make room for a new client. */
#define GUARD_SWEEP_MS 250
#define GUARD_ROOM_AFTER_MS 100

/* Closes c's socket for reading and writing: libmicrohttpd then sees the peer gone and closes
 * the connection on its own thread. Under guard.lock, so c (and its fd) is still open: the
 * close notification takes the same lock before libmicrohttpd closes the descriptor. */
static void
guard_cut(struct srv_conn *c)
{
    if (!c->cut && c->fd >= 0)
        shutdown(c->fd, SHUT_RDWR);
    c->cut = true;
}

static void *
guard_main(void *arg)
{
    struct srv_http *http = arg;
    struct srv_guard *g = &http->guard;
    double head_ms = (double)http->cfg->header_timeout * 1e3;
    double rate = (double)http->cfg->min_body_rate;
    long logged_head = 0, logged_body = 0, logged_room = 0;
    pthread_mutex_lock(&g->lock);
    while (!g->stop) {
        struct timespec until;
        clock_gettime(CLOCK_REALTIME, &until);
        until.tv_nsec += GUARD_SWEEP_MS * 1000000L;
        until.tv_sec += until.tv_nsec / 1000000000L;
        until.tv_nsec %= 1000000000L;
        pthread_cond_timedwait(&g->wake, &g->lock, &until);
        double now = now_ms();
        for (struct srv_conn *c = g->head; c != NULL; c = c->next) {
            if (c->cut)
                continue;
            if (c->head_since > 0 && now - c->head_since > head_ms) {
                guard_cut(c);
                g->cut_head++;
            } else if (rate > 0 && c->body_mark > 0 && now - c->body_mark >= head_ms) {
                if ((double)(c->body_bytes - c->body_mark_bytes) < rate * head_ms / 1e3) {
                    guard_cut(c);
                    g->cut_body++;
                } else {
                    c->body_mark = now;
                    c->body_mark_bytes = c->body_bytes;
                }
            }
        }
        if (g->cut_head != logged_head || g->cut_body != logged_body ||
            g->cut_for_room != logged_room) {
            if (http->ctx->server_stats != NULL)
                atomic_store(&http->ctx->server_stats->slow_closed,
                             g->cut_head + g->cut_body + g->cut_for_room);
            srv_log(SRV_LOG_WARN,
                    "closed slow connections: %ld head past --header-timeout, %ld body below "
                    "--min-body-rate, %ld unfinished head for a new client (in all since start)",
                    g->cut_head, g->cut_body, g->cut_for_room);
            logged_head = g->cut_head;
            logged_body = g->cut_body;
            logged_room = g->cut_for_room;
        }
    }
    pthread_mutex_unlock(&g->lock);
    return NULL;
}

/* libmicrohttpd's accept policy: below --max-connections everyone is let in; at it, the
 * connection that has waited longest for an unfinished head is closed to make room, so that
 * slow clients cannot keep a new one out; when there is none, the newcomer is refused. */
static enum MHD_Result
on_accept(void *cls, const struct sockaddr *addr, socklen_t addrlen)
{
    struct srv_http *http = cls;
    struct srv_guard *g = &http->guard;
    enum MHD_Result ok = MHD_YES;
    pthread_mutex_lock(&g->lock);
    long live = 0;
    struct srv_conn *oldest = NULL;
    double now = now_ms();
    for (struct srv_conn *c = g->head; c != NULL; c = c->next) {
        if (c->cut)
            continue;
        live++;
        if (c->head_since > 0 && now - c->head_since > GUARD_ROOM_AFTER_MS &&
            (oldest == NULL || c->head_since < oldest->head_since))
            oldest = c;
    }
    if (live >= http->cfg->max_connections) {
        if (oldest != NULL) {
            guard_cut(oldest);
            g->cut_for_room++;
        } else {
            ok = MHD_NO;
        }
    }
    pthread_mutex_unlock(&g->lock);
    return ok;
}

static void
guard_body(struct srv_http *http, struct srv_conn *c, size_t bytes)
{
    if (c == NULL)
        return;
    pthread_mutex_lock(&http->guard.lock);
    c->body_bytes += bytes;
    pthread_mutex_unlock(&http->guard.lock);
}

static void
guard_touch(struct srv_http *http, struct srv_conn *c, double head_since, double body_mark)
{
    if (c == NULL)
        return;
    pthread_mutex_lock(&http->guard.lock);
    c->head_since = head_since;
    c->body_mark = body_mark;
    c->body_bytes = c->body_mark_bytes = 0;
    pthread_mutex_unlock(&http->guard.lock);
}

/* A client's X-Request-Id is kept when it is a short token; anything else is replaced, so that
 * log lines stay parseable. */
static bool
request_id_acceptable(const char *s)
{
    size_t n = 0;
    for (; s[n] != '\0'; n++) {
        char c = s[n];
        bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
                  c == '-' || c == '_' || c == '.';
        if (!ok || n >= REQUEST_ID_MAX)
            return false;
    }
    return n > 0;
}

/* Cuts the query off a request target that is too long or has too many arguments, before
 * libmicrohttpd parses it (it does right after the URI callback). uri is the library's own
 * read buffer, which it writes NULs into itself; we only end the query just after its '?',
 * so the library then parses an empty one. True when the target was cut. */
static bool
cut_oversized_query(const char *uri)
{
    const char *q = strchr(uri, '?');
    if (q == NULL)
        return false;
    size_t args = 1;
    for (const char *p = q + 1; *p; p++)
        args += *p == '&';
    if (strlen(uri) <= TARGET_MAX && args <= QUERY_ARGS_MAX)
        return false;
    ((char *)q)[1] = '\0';
    return true;
}

static struct srv_conn *
conn_state_of(struct MHD_Connection *conn)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(conn, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
    return ci != NULL ? ci->socket_context : NULL;
}

/* First callback of a request: called by libmicrohttpd with the raw request target, before
 * headers are parsed. What it returns becomes the request's *req_cls. */
static void *
on_request_line(void *cls, const char *uri, struct MHD_Connection *conn)
{
    struct srv_http *http = cls;
    uri = uri ? uri : "";
    bool too_long = strlen(uri) > TARGET_MAX;
    struct srv_request *r = calloc(1, sizeof *r);
    char *target = strndup(uri, TARGET_MAX + 1); /* longer ones are refused */
    if (cut_oversized_query(uri))
        too_long = true;
    if (r == NULL || target == NULL) {
        free(r);
        free(target);
        return NULL;
    }
    r->magic = REQUEST_MAGIC;
    r->http = http;
    r->target = target;
    r->target_too_long = too_long;
    r->conn_state = conn_state_of(conn);
    if (r->conn_state != NULL)
        r->conn_state->current = r;
    clock_gettime(CLOCK_MONOTONIC, &r->start);
    atomic_fetch_add(&http->in_flight, 1);
    if (http->ctx->server_stats != NULL)
        atomic_fetch_add(&http->ctx->server_stats->requests_in_flight, 1);
    return r;
}

static void
request_free(struct srv_request *r)
{
    if (r->conn_state != NULL && r->conn_state->current == r)
        r->conn_state->current = NULL;
    atomic_fetch_sub(&r->http->in_flight, 1);
    if (r->http->ctx->server_stats != NULL)
        atomic_fetch_sub(&r->http->ctx->server_stats->requests_in_flight, 1);
    r->magic = 0;
    free(r->target);
    free(r->path);
    free(r->body);
    api_upload_abort(&r->upload); /* a body that never completed leaves no file behind */
    api_request_cleanup(&r->areq);
    if (r->deferred != NULL)
        r->deferred->release(r->deferred);
    api_response_cleanup(&r->early);
    free(r);
}

static void
client_address(struct MHD_Connection *conn, char *out, size_t outlen)
{
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(conn, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
    snprintf(out, outlen, "-");
    if (ci == NULL || ci->client_addr == NULL)
        return;
    const struct sockaddr *sa = ci->client_addr;
    if (sa->sa_family == AF_INET)
        inet_ntop(AF_INET, &((const struct sockaddr_in *)sa)->sin_addr, out, (socklen_t)outlen);
    else if (sa->sa_family == AF_INET6)
        inet_ntop(AF_INET6, &((const struct sockaddr_in6 *)sa)->sin6_addr, out, (socklen_t)outlen);
}

/* Logs r's access line and frees it. headers: the request's headers may still be read (not
 * so once the connection is closing). */
static void
log_and_free(struct srv_request *r, struct MHD_Connection *conn, const char *outcome, bool headers)
{
    char remote[INET6_ADDRSTRLEN];
    client_address(conn, remote, sizeof remote);
    redact_target(&r->target);
    double ms = ms_since(&r->start);
    const struct api_route *route = r->match.route;
    api_metrics_request(route, r->status, ms / 1e3);
    struct srv_access a = {
        .request_id = r->request_id[0] ? r->request_id : "-",
        .remote = remote,
        .method = r->method ? r->method : "-",
        .route = route ? route->pattern : NULL,
        .target = r->target,
        .token = r->areq.caller.authenticated ? r->areq.caller.token_name : NULL,
        .status = r->status,
        .bytes_in = r->bytes_in,
        .bytes_out = r->bytes_out,
        .duration_ms = ms,
        .user_agent = r->routed && headers
                          ? MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "User-Agent")
                          : NULL,
        .outcome = outcome,
    };
    srv_log_access(&a);
    request_free(r);
}

static void
on_completed(void *cls, struct MHD_Connection *conn, void **req_cls,
             enum MHD_RequestTerminationCode toe)
{
    struct srv_request *r = *req_cls;
    if (r == NULL || r->magic != REQUEST_MAGIC)
        return;
    *req_cls = NULL;
    guard_touch(r->http, r->conn_state, now_ms(), 0); /* awaiting the next request's head */
    static const char *const outcomes[] = {
        [MHD_REQUEST_TERMINATED_COMPLETED_OK] = "ok",
        [MHD_REQUEST_TERMINATED_WITH_ERROR] = "error",
        [MHD_REQUEST_TERMINATED_TIMEOUT_REACHED] = "timeout",
        [MHD_REQUEST_TERMINATED_DAEMON_SHUTDOWN] = "shutdown",
        [MHD_REQUEST_TERMINATED_READ_ERROR] = "read-error",
        [MHD_REQUEST_TERMINATED_CLIENT_ABORT] = "client-abort",
    };
    log_and_free(r, conn, (size_t)toe < sizeof outcomes / sizeof outcomes[0] ? outcomes[toe] : "?",
                 true);
}

/* Connection start and close. A request still current at close was dropped by the library
 * (a head too large for the connection's pool: it answers that itself, if it can). */
static void
on_connection(void *cls, struct MHD_Connection *conn, void **socket_context,
              enum MHD_ConnectionNotificationCode code)
{
    struct srv_http *http = cls;
    struct srv_guard *g = &http->guard;
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
        struct srv_conn *c = calloc(1, sizeof *c);
        *socket_context = c;
        if (c == NULL)
            return;
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(conn, MHD_CONNECTION_INFO_CONNECTION_FD);
        c->fd = ci != NULL ? ci->connect_fd : -1;
        c->head_since = now_ms();
        pthread_mutex_lock(&g->lock);
        c->next = g->head;
        if (g->head != NULL)
            g->head->prev = c;
        g->head = c;
        g->open++;
        if (http->ctx->server_stats != NULL)
            atomic_fetch_add(&http->ctx->server_stats->connections_open, 1);
        pthread_mutex_unlock(&g->lock);
        return;
    }
    struct srv_conn *c = *socket_context;
    *socket_context = NULL;
    if (c == NULL)
        return;
    pthread_mutex_lock(&g->lock);
    if (c->prev != NULL)
        c->prev->next = c->next;
    else
        g->head = c->next;
    if (c->next != NULL)
        c->next->prev = c->prev;
    g->open--;
    if (http->ctx->server_stats != NULL)
        atomic_fetch_sub(&http->ctx->server_stats->connections_open, 1);
    pthread_mutex_unlock(&g->lock);
    if (c->current != NULL) {
        if (c->current->status == 0)
            c->current->status = 431;
        log_and_free(c->current, conn, "dropped", false);
    }
    free(c);
}

/* True when the query key k (len bytes, as sent) is what libmicrohttpd, and so the server,
 * takes for access_token: its lookup ignores case, and keys are percent-decoded. */
static bool
is_token_key(const char *k, size_t len)
{
    static const char want[] = "access_token";
    size_t w = 0;
    for (size_t i = 0; i < len; i++, w++) {
        int c = (unsigned char)k[i];
        if (c == '%' && i + 2 < len && isxdigit((unsigned char)k[i + 1]) &&
            isxdigit((unsigned char)k[i + 2])) {
            char hex[3] = {k[i + 1], k[i + 2], '\0'};
            c = (int)strtol(hex, NULL, 16);
            i += 2;
        }
        if (w >= sizeof want - 1 || tolower(c) != want[w])
            return false;
    }
    return w == sizeof want - 1;
}

/* Replaces the value of every access_token query argument, which idmatd refuses, with
 * REDACTED, so that the log never carries one. *target may be replaced (freed and
 * reallocated); when memory is short the whole query is cut off instead. */
static void
redact_target(char **target)
{
    char *t = *target, *q = t ? strchr(t, '?') : NULL;
    if (q == NULL)
        return;
    size_t args = 1;
    for (const char *p = q; (p = strchr(p + 1, '&')) != NULL;)
        args++;
    static const char mark[] = "REDACTED";
    char *out = malloc(strlen(t) + args * (sizeof mark - 1) + 1);
    if (out == NULL) {
        *q = '\0';
        return;
    }
    size_t o = (size_t)(q - t) + 1;
    memcpy(out, t, o);
    for (const char *arg = q + 1;;) {
        size_t len = strcspn(arg, "&"), klen = strcspn(arg, "=&");
        if (klen < len && is_token_key(arg, klen)) {
            memcpy(out + o, arg, klen + 1);
            memcpy(out + o + klen + 1, mark, sizeof mark - 1);
            o += klen + 1 + sizeof mark - 1;
        } else {
            memcpy(out + o, arg, len);
            o += len;
        }
        if (arg[len] == '\0')
            break;
        out[o++] = '&';
        arg += len + 1;
    }
    out[o] = '\0';
    free(t);
    *target = out;
}

/* True when origin is one of the comma-separated --cors-origin values (blanks around a value
 * do not count: "https://a.example, https://b.example" lists two). */
static bool
origin_allowed(const char *list, const char *origin)
{
    size_t n = strlen(origin);
    for (const char *p = list; *p;) {
        p += strspn(p, " \t");
        size_t len = strcspn(p, ",");
        size_t vlen = len;
        while (vlen > 0 && (p[vlen - 1] == ' ' || p[vlen - 1] == '\t'))
            vlen--;
        if (vlen == n && n > 0 && strncmp(p, origin, n) == 0)
            return true;
        p += len;
        if (*p == ',')
            p++;
    }
    return false;
}

/* CORS for the browser clients of dealer software: only listed origins get the headers. */
static void
add_cors(struct srv_http *http, struct MHD_Connection *conn, struct MHD_Response *resp,
         const struct api_response *res)
{
    const char *origins = http->cfg->cors_origins;
    if (origins[0] == '\0')
        return;
    MHD_add_response_header(resp, "Vary", "Origin");
    const char *origin = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Origin");
    if (origin == NULL || !origin_allowed(origins, origin))
        return;
    MHD_add_response_header(resp, "Access-Control-Allow-Origin", origin);
    MHD_add_response_header(resp, "Access-Control-Expose-Headers",
                            "ETag, Idmat-Revision, Location, Retry-After, WWW-Authenticate, "
                            "X-Image-Height, X-Image-Width, X-Request-Id");
    if (MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Access-Control-Request-Method") == NULL)
        return;
    for (size_t i = 0; i < res->n_headers; i++)
        if (strcmp(res->headers[i].name, "Allow") == 0)
            MHD_add_response_header(resp, "Access-Control-Allow-Methods", res->headers[i].value);
    MHD_add_response_header(resp, "Access-Control-Allow-Headers",
                            "Authorization, Content-Type, If-Match, If-None-Match, X-Request-Id");
    MHD_add_response_header(resp, "Access-Control-Max-Age", "600");
}

/* Called by a worker when a parked request's answer (or the next piece of a streamed body)
 * is ready. */
static void
wake_connection(void *arg)
{
    MHD_resume_connection(arg);
}

/* A body made while it is sent (api_response.read), and where to count its bytes for the
 * access line: the request outlives every read, since libmicrohttpd reads no more once the
 * request completed; the stream itself may outlive the request, and is freed by
 * stream_free. */
struct body_stream {
    ssize_t (*read)(void *cls, uint64_t pos, char *buf, size_t max);
    bool (*arm)(void *cls, void (*wake)(void *arg), void *arg);
    void (*free)(void *cls);
    void *cls;
    uint64_t *bytes_out;
    struct MHD_Connection *conn;
};

static ssize_t
stream_read(void *cls, uint64_t pos, char *buf, size_t max)
{
    struct body_stream *s = cls;
    ssize_t n = s->read(s->cls, pos, buf, max);
    if (n == API_READ_END)
        return MHD_CONTENT_READER_END_OF_STREAM;
    if (n == API_READ_WAIT && s->arm != NULL) {
        /* Nothing ready: park the connection (no busy loop on this thread) until the maker
         * wakes it. Suspend first, so that the wake-up can only come after it. */
        MHD_suspend_connection(s->conn);
        if (s->arm(s->cls, wake_connection, s->conn))
            MHD_resume_connection(s->conn);
        return 0;
    }
    if (n < 0) {
        /* The client must see the cut at once: with MHD_USE_TURBO libmicrohttpd does not shut
         * the socket down when it drops the connection, and the close would wait for the next
         * event of this thread or the connection timeout. */
        const union MHD_ConnectionInfo *ci =
            MHD_get_connection_info(s->conn, MHD_CONNECTION_INFO_CONNECTION_FD);
        if (ci != NULL)
            (void)shutdown(ci->connect_fd, SHUT_WR);
        return MHD_CONTENT_READER_END_WITH_ERROR;
    }
    *s->bytes_out += (uint64_t)n;
    return n;
}

static void
stream_free(void *cls)
{
    struct body_stream *s = cls;
    if (s->free != NULL)
        s->free(s->cls);
    free(s);
}

/* Hands res to libmicrohttpd. Takes over res->body (and res->read_cls). */
static enum MHD_Result
send_response(struct srv_request *r, struct MHD_Connection *conn, struct api_response *res)
{
    struct MHD_Response *resp;
    struct body_stream *stream = NULL;
    bool streamed = res->read != NULL && res->status != 304 && res->status != 204;
    if (streamed && (stream = malloc(sizeof *stream)) == NULL) {
        resp = NULL; /* no memory for the stream: answered like any failure to respond */
    } else if (streamed) {
        *stream = (struct body_stream){res->read,     res->read_arm, res->read_free,
                                       res->read_cls, &r->bytes_out, conn};
        /* pieces of 32 KiB: what one read() may write at most */
        resp = MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, 32 * 1024, stream_read, stream,
                                                 stream_free);
        if (resp != NULL) {
            res->read = NULL; /* the stream owns read_cls now */
            res->read_free = NULL;
            res->read_cls = NULL;
        } else {
            free(stream);
        }
    } else if (res->fd >= 0 && res->fd_set) { /* a stored file: sendfile(2) from its descriptor */
        resp = MHD_create_response_from_fd_at_offset64(res->fd_length, res->fd,
                                                       (uint64_t)res->fd_offset);
        if (resp != NULL)
            res->fd_set = false; /* libmicrohttpd closes it when done */
        res->body_len = (size_t)res->fd_length;
    } else if (res->body != NULL) {
        resp = MHD_create_response_from_buffer_with_free_callback(res->body_len, res->body, free);
        if (resp != NULL)
            res->body = NULL;
    } else {
        resp = MHD_create_response_from_buffer(
            res->static_body ? res->body_len : 0,
            (void *)(res->static_body ? res->static_body : (const void *)""),
            MHD_RESPMEM_PERSISTENT);
    }
    if (resp == NULL)
        return MHD_NO; /* out of memory: libmicrohttpd closes the connection */
    if (res->content_type != NULL && res->status != 204 && res->status != 304)
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, res->content_type);
    MHD_add_response_header(resp, "X-Request-Id", r->request_id);
    for (size_t i = 0; i < res->n_headers; i++)
        MHD_add_response_header(resp, res->headers[i].name, res->headers[i].value);
    add_cors(r->http, conn, resp, res);
    if (atomic_load(&r->http->stopping))
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CONNECTION, "close");
    r->status = res->status;
    r->bytes_out = stream != NULL ? 0 : res->body_len; /* a stream counts as it is read */
    enum MHD_Result ret = MHD_queue_response(conn, (unsigned)res->status, resp);
    MHD_destroy_response(resp);
    r->queued = ret == MHD_YES;
    return ret;
}

static void
response_init(struct srv_request *r, struct api_response *res)
{
    memset(res, 0, sizeof *res);
    res->request_id = r->request_id;
    res->instance = r->url;
}

/* Answers from the headers alone. A request without a body is answered on the next call,
 * which keeps the connection alive; one with a body is answered now, so that libmicrohttpd
 * never reads it and closes the connection after the answer. */
static enum MHD_Result
answer_early(struct srv_request *r, struct MHD_Connection *conn, bool has_body)
{
    r->has_early = true;
    if (!has_body)
        return MHD_YES;
    return send_response(r, conn, &r->early);
}

static enum MHD_Result
problem_early(struct srv_request *r, struct MHD_Connection *conn, bool has_body, int status,
              const char *rule, const char *location, const char *name, const char *detail)
{
    api_problem_at(&r->early, status, rule, location, name, detail);
    return answer_early(r, conn, has_body);
}

/* What the framing check saw of the request's headers, all of them (libmicrohttpd's look-up
 * returns only the first of repeated headers). */
struct framing {
    unsigned content_length, transfer_encoding, authorization, host;
    const char *cl_first;
    bool cl_differ, cl_malformed, te_not_chunked;
    size_t head_bytes;   /* of every field, as "name: value\r\n" */
    const char *largest; /* the name of the longest field */
    size_t largest_len;
};

static enum MHD_Result
framing_header(void *cls, enum MHD_ValueKind kind, const char *key, const char *value)
{
    struct framing *f = cls;
    value = value ? value : "";
    size_t len = strlen(key) + strlen(value) + 4;
    f->head_bytes += len;
    if (len > f->largest_len) {
        f->largest = key;
        f->largest_len = len;
    }
    if (strcasecmp(key, "Content-Length") == 0) {
        if (f->content_length++ == 0)
            f->cl_first = value;
        else if (strcmp(value, f->cl_first) != 0)
            f->cl_differ = true;
        f->cl_malformed |=
            value[0] == '\0' || value[strspn(value, "0123456789")] != '\0' || strlen(value) > 19;
    } else if (strcasecmp(key, "Transfer-Encoding") == 0) {
        f->transfer_encoding++;
        f->te_not_chunked |= strcasecmp(value, "chunked") != 0;
    } else if (strcasecmp(key, "Authorization") == 0) {
        f->authorization++;
    } else if (strcasecmp(key, "Host") == 0) {
        f->host++;
    }
    return MHD_YES;
}

/* Message framing that two parties could read differently (RFC 9112 6.3: request smuggling
 * behind a proxy that frames otherwise) is refused, and the connection closed; libmicrohttpd
 * 0.9.75 accepts all of these. Returns the header at fault and a reason, or NULL. */
static const char *
framing_fault(struct MHD_Connection *conn, const char *version, const char **why,
              struct framing *seen)
{
    struct framing f = {0};
    MHD_get_connection_values(conn, MHD_HEADER_KIND, framing_header, &f);
    *seen = f;
    if (f.content_length && f.transfer_encoding) {
        *why = "Content-Length and Transfer-Encoding must not both be sent";
        return "Transfer-Encoding";
    }
    if (f.cl_malformed) {
        *why = "Content-Length must be a decimal number of bytes";
        return "Content-Length";
    }
    if (f.cl_differ) {
        *why = "Content-Length is sent more than once with different values";
        return "Content-Length";
    }
    if (f.transfer_encoding > 1 || f.te_not_chunked) {
        *why = "the only Transfer-Encoding accepted is a single \"chunked\"";
        return "Transfer-Encoding";
    }
    if (f.authorization > 1) {
        *why = "Authorization is sent more than once";
        return "Authorization";
    }
    if (f.host > 1 || (f.host == 0 && version != NULL && strcmp(version, "HTTP/1.0") != 0)) {
        *why = f.host ? "Host is sent more than once" : "an HTTP/1.1 request needs a Host header";
        return "Host";
    }
    return NULL;
}

/* Headers are in, the body is not: route, check the declared size against the route's limit,
 * answer now if the request cannot succeed. */
static enum MHD_Result
begin(struct srv_request *r, struct MHD_Connection *conn, const char *url, const char *method,
      const char *version)
{
    struct srv_http *http = r->http;
    r->routed = true;
    r->method = method;
    r->url = url;
    const char *rid = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "X-Request-Id");
    if (rid != NULL && request_id_acceptable(rid))
        snprintf(r->request_id, sizeof r->request_id, "%s", rid);
    else
        snprintf(r->request_id, sizeof r->request_id, "%08x%08llx", http->id_prefix,
                 (unsigned long long)atomic_fetch_add(&http->next_id, 1));

    response_init(r, &r->early);
    const char *cl = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Content-Length");
    const char *te = MHD_lookup_connection_value(conn, MHD_HEADER_KIND, "Transfer-Encoding");
    unsigned long long declared = cl ? strtoull(cl, NULL, 10) : 0;
    bool has_body = declared > 0 || te != NULL;
    guard_touch(http, r->conn_state, 0, has_body ? now_ms() : 0); /* the head is in */

    struct framing head;
    const char *why = NULL, *fault = framing_fault(conn, version, &why, &head);
    if (fault != NULL) {
        api_problem_at(&r->early, 400, "R-API-FRAMING", "header", fault, why);
        api_header_add(&r->early, "Connection", "close");
        return answer_early(r, conn, true);
    }
    if (r->target_too_long) {
        char detail[160];
        snprintf(detail, sizeof detail,
                 "the request target is longer than %d bytes or has more than %d query arguments",
                 TARGET_MAX, QUERY_ARGS_MAX);
        api_problem_at(&r->early, 414, "R-API-URI-LENGTH", "path", "", detail);
        api_header_add(&r->early, "Connection", "close");
        return answer_early(r, conn, true);
    }
    if (head.largest_len > HEADER_FIELD_MAX || head.head_bytes > HEADER_TOTAL_MAX) {
        char detail[200];
        snprintf(detail, sizeof detail,
                 "the request head is %zu bytes and its longest field, %s, %zu: the limits are "
                 "%d bytes in all and %d for one field",
                 head.head_bytes, head.largest, head.largest_len, HEADER_TOTAL_MAX,
                 HEADER_FIELD_MAX);
        api_problem_at(&r->early, 431, "R-API-HEADER-SIZE", "header", head.largest, detail);
        api_header_add(&r->early, "Connection", "close");
        return answer_early(r, conn, true);
    }

    if (!api_target_check(r->target, &r->early))
        return answer_early(r, conn, has_body);

    r->path = strdup(url);
    if (r->path == NULL)
        return problem_early(r, conn, has_body, 503, NULL, NULL, NULL, "out of memory");
    enum api_match_result mr = api_route_match(api_method_of(method), r->path, &r->match);
    if (mr != API_MATCH_OK) {
        api_answer_unmatched(mr, &r->match, method, &r->early);
        return answer_early(r, conn, has_body);
    }

    const struct api_route *route = r->match.route;
    r->body_limit = route->body == API_BODY_JSON     ? http->ctx->max_json_bytes
                    : route->body == API_BODY_STREAM ? (size_t)http->ctx->max_upload_bytes
                                                     : 0;
    char detail[160];
    if (route->body == API_BODY_NONE && has_body) {
        snprintf(detail, sizeof detail, "%s %s takes no request body", method, url);
        return problem_early(r, conn, true, 413, "R-API-BODY-SIZE", "header",
                             cl ? "Content-Length" : "Transfer-Encoding", detail);
    }
    if (declared > r->body_limit) {
        snprintf(detail, sizeof detail,
                 "the request body of %llu bytes is larger than the limit of %zu bytes", declared,
                 r->body_limit);
        return problem_early(r, conn, true, 413, "R-API-BODY-SIZE", "header", "Content-Length",
                             detail);
    }
    /* Who may do this is decided now, before a byte of the body is read or stored (OWASP
     * API4): an anonymous or unauthorised client cannot make the server take a body. */
    r->areq = (struct api_request){
        .ctx = http->ctx,
        .method = api_method_of(method),
        .path = url,
        .request_id = r->request_id,
        .route = route,
        .n_params = r->match.n_params,
        .transport = &transport,
        .conn = conn,
    };
    memcpy(r->areq.params, r->match.params, sizeof r->areq.params);
    if (!api_admit(&r->areq, &r->early))
        return answer_early(r, conn, has_body);
    if (route->body == API_BODY_STREAM &&
        (r->upload = api_upload_begin(http->ctx, route)) == NULL) {
        api_problem(&r->early, 503, NULL, "the server cannot store uploads right now");
        api_header_add(&r->early, "Retry-After", "10");
        return answer_early(r, conn, has_body);
    }
    return MHD_YES;
}

static void
take_body(struct srv_request *r, const char *data, size_t size)
{
    r->bytes_in += size;
    guard_body(r->http, r->conn_state, size);
    if (r->overflow || r->bytes_in > r->body_limit) {
        r->overflow = true;
        api_upload_abort(&r->upload); /* stop writing; the file goes now */
        return;
    }
    if (r->match.route != NULL &&
        r->match.route->body == API_BODY_STREAM) { /* to the file, never held in memory */
        if (r->upload != NULL && !api_upload_write(r->upload, data, size)) {
            r->upload_failed = api_upload_fault_status(r->upload);
            api_upload_abort(&r->upload);
        }
        return;
    }
    if (r->body_len + size + 1 > r->body_cap) {
        size_t cap = r->body_cap ? r->body_cap : 16384;
        while (cap < r->body_len + size + 1)
            cap *= 2;
        char *grown = realloc(r->body, cap);
        if (grown == NULL) {
            r->overflow = true; /* answered as too large: the server cannot take it now */
            return;
        }
        r->body = grown;
        r->body_cap = cap;
    }
    memcpy(r->body + r->body_len, data, size);
    r->body_len += size;
    r->body[r->body_len] = '\0';
}

/* The answer to a streamed body the disk refused: 507 when it is full, 503 when it failed. */
static void
upload_failed_problem(const struct srv_request *r, struct api_response *res)
{
    if (r->upload_failed == 507) {
        api_problem(res, 507, NULL, "the server has no room for this upload now");
        api_header_add(res, "Retry-After", "60");
    } else {
        api_problem(res, 503, NULL, "the server could not write this upload to its storage");
        api_header_add(res, "Retry-After", "10");
    }
}

/* A body that passes its limit (or that the disk refuses) on the way is refused at once:
 * reading the rest would cost what the limit is there to prevent. libmicrohttpd 0.9.75 lets
 * no answer be queued while a body is being received, so on plain HTTP the problem is written
 * to the socket directly, best effort; returning MHD_NO then makes the library close the
 * connection without reading further. */
static enum MHD_Result
refuse_mid_body(struct srv_request *r, struct MHD_Connection *conn)
{
    struct api_response *res = &r->early;
    api_response_cleanup(res);
    response_init(r, res);
    char detail[128];
    if (r->upload_failed) {
        upload_failed_problem(r, res);
    } else {
        snprintf(detail, sizeof detail, "the request body is larger than the limit of %zu bytes",
                 r->body_limit);
        api_problem_at(res, 413, "R-API-BODY-SIZE", "header", "Transfer-Encoding", detail);
    }
    r->status = res->status;
    const union MHD_ConnectionInfo *ci =
        MHD_get_connection_info(conn, MHD_CONNECTION_INFO_CONNECTION_FD);
    if (r->http->cfg->tls_cert[0] == '\0' && ci != NULL && res->body != NULL) {
        char head[512];
        int n = snprintf(head, sizeof head,
                         "HTTP/1.1 %d %s\r\nContent-Type: application/problem+json\r\n"
                         "Content-Length: %zu\r\nX-Request-Id: %s\r\n%sConnection: close\r\n\r\n",
                         res->status, MHD_get_reason_phrase_for((unsigned)res->status),
                         res->body_len, r->request_id,
                         res->status == 507   ? "Retry-After: 60\r\n"
                         : res->status == 503 ? "Retry-After: 10\r\n"
                                              : "");
        if (n > 0 && (size_t)n < sizeof head &&
            send(ci->connect_fd, head, (size_t)n, MSG_NOSIGNAL | MSG_DONTWAIT) == n &&
            send(ci->connect_fd, res->body, res->body_len, MSG_NOSIGNAL | MSG_DONTWAIT) ==
                (ssize_t)res->body_len) {
            r->bytes_out = res->body_len;
            shutdown(ci->connect_fd, SHUT_WR);
        }
    }
    return MHD_NO;
}

static enum MHD_Result
on_request(void *cls, struct MHD_Connection *conn, const char *url, const char *method,
           const char *version, const char *upload_data, size_t *upload_data_size, void **req_cls)
{
    struct srv_request *r = *req_cls;
    if (r == NULL || r->magic != REQUEST_MAGIC) {
        static const char body[] = "{\"type\":\"urn:idmatd:problem:unavailable\","
                                   "\"title\":\"Service Unavailable\",\"status\":503}";
        struct MHD_Response *resp =
            MHD_create_response_from_buffer(sizeof body - 1, (void *)body, MHD_RESPMEM_PERSISTENT);
        if (resp == NULL)
            return MHD_NO;
        MHD_add_response_header(resp, MHD_HTTP_HEADER_CONTENT_TYPE, "application/problem+json");
        enum MHD_Result ret = MHD_queue_response(conn, 503, resp);
        MHD_destroy_response(resp);
        return ret;
    }
    if (!r->routed)
        return begin(r, conn, url, method, version);
    if (*upload_data_size > 0) {
        if (!r->queued)
            take_body(r, upload_data, *upload_data_size);
        *upload_data_size = 0;
        if (!r->queued && (r->overflow || r->upload_failed))
            return refuse_mid_body(r, conn);
        return MHD_YES;
    }
    if (r->queued)
        return MHD_YES;
    if (r->conn_state != NULL && r->conn_state->body_mark > 0)
        guard_touch(r->http, r->conn_state, 0, 0); /* the body is in */
    if (r->deferred != NULL) {                     /* resumed: the answer is ready */
        struct api_deferred *d = r->deferred;
        r->deferred = NULL;
        d->finish(d, &r->areq, &r->early);
        d->release(d);
        return send_response(r, conn, &r->early);
    }
    if (r->has_early)
        return send_response(r, conn, &r->early);
    if (r->upload_failed) {
        upload_failed_problem(r, &r->early);
        return send_response(r, conn, &r->early);
    }
    if (r->overflow) {
        char detail[128];
        snprintf(detail, sizeof detail, "the request body is larger than the limit of %zu bytes",
                 r->body_limit);
        api_problem_at(&r->early, 413, "R-API-BODY-SIZE", "header", "Transfer-Encoding", detail);
        return send_response(r, conn, &r->early);
    }

    /* A keep-alive connection may still send a request after the shutdown freed the
     * derivative workers (before_close of srv_http_stop_with); the handler must not run then. */
    atomic_fetch_add(&r->http->handling, 1);
    if (atomic_load(&r->http->closed)) {
        atomic_fetch_sub(&r->http->handling, 1);
        api_problem(&r->early, 503, NULL, "the server is shutting down");
        api_header_add(&r->early, "Retry-After", "5");
        return send_response(r, conn, &r->early);
    }
    struct api_request *req = &r->areq;
    req->body = r->body;
    req->body_len = r->body_len;
    req->upload = r->upload;
    r->upload = NULL; /* the request owns it now */
    struct api_response res;
    response_init(r, &res);
    api_handle(req, &res);
    api_upload_abort(&req->upload);
    if (res.deferred != NULL) {
        /* Park the connection without holding this thread; a worker resumes it. Suspend
         * first, so that the wake-up can only come after it. */
        api_response_cleanup(&r->early);
        r->early = res;
        r->deferred = res.deferred;
        r->early.deferred = NULL;
        MHD_suspend_connection(conn);
        if (r->deferred->arm(r->deferred, wake_connection, conn))
            MHD_resume_connection(conn);
        atomic_fetch_sub(&r->http->handling, 1);
        return MHD_YES;
    }
    atomic_fetch_sub(&r->http->handling, 1);
    enum MHD_Result ret = send_response(r, conn, &res);
    api_response_cleanup(&res);
    return ret;
}

static void
on_mhd_log(void *cls, const char *fmt, va_list ap)
{
    char msg[512];
    vsnprintf(msg, sizeof msg, fmt, ap);
    size_t n = strlen(msg);
    while (n > 0 && (msg[n - 1] == '\n' || msg[n - 1] == '\r'))
        msg[--n] = '\0';
    srv_log(SRV_LOG_WARN, "http: %s", msg);
}

/* Reads a whole (small) file; NULL when it cannot. Caller frees. */
static char *
slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        return NULL;
    char *text = NULL;
    if (fseek(f, 0, SEEK_END) == 0) {
        long len = ftell(f);
        if (len > 0 && len < 1 << 20 && fseek(f, 0, SEEK_SET) == 0) {
            text = calloc(1, (size_t)len + 1);
            if (text != NULL && fread(text, 1, (size_t)len, f) != (size_t)len) {
                free(text);
                text = NULL;
            }
        }
    }
    fclose(f);
    return text;
}

/* Stops the guard's watchdog (when it runs) and frees http. */
static void
http_free(struct srv_http *http)
{
    struct srv_guard *g = &http->guard;
    if (g->running) {
        pthread_mutex_lock(&g->lock);
        g->stop = true;
        pthread_cond_signal(&g->wake);
        pthread_mutex_unlock(&g->lock);
        pthread_join(g->thread, NULL);
    }
    pthread_cond_destroy(&g->wake);
    pthread_mutex_destroy(&g->lock);
    free(http->tls_cert);
    free(http->tls_key);
    free(http);
}

int
srv_http_start(const struct srv_config *cfg, const struct api_ctx *ctx, struct srv_http **out,
               char *err, size_t errlen)
{
    *out = NULL;
    struct sockaddr_in sin = {.sin_family = AF_INET, .sin_port = htons((uint16_t)cfg->port)};
    struct sockaddr_in6 sin6 = {.sin6_family = AF_INET6, .sin6_port = htons((uint16_t)cfg->port)};
    const struct sockaddr *addr;
    unsigned flags = MHD_USE_INTERNAL_POLLING_THREAD | MHD_USE_EPOLL | MHD_USE_ITC |
                     MHD_ALLOW_SUSPEND_RESUME | MHD_USE_ERROR_LOG | MHD_USE_TURBO;
    if (inet_pton(AF_INET, cfg->listen, &sin.sin_addr) == 1) {
        addr = (const struct sockaddr *)&sin;
    } else if (inet_pton(AF_INET6, cfg->listen, &sin6.sin6_addr) == 1) {
        addr = (const struct sockaddr *)&sin6;
        flags |= MHD_USE_IPv6;
    } else {
        snprintf(err, errlen, "--listen: \"%s\" is not an IPv4 or IPv6 address", cfg->listen);
        return -1;
    }

    struct srv_http *http = calloc(1, sizeof *http);
    if (http == NULL) {
        snprintf(err, errlen, "out of memory");
        return -1;
    }
    http->ctx = ctx;
    http->cfg = cfg;
    pthread_mutex_init(&http->guard.lock, NULL);
    pthread_cond_init(&http->guard.wake, NULL);
    if (getrandom(&http->id_prefix, sizeof http->id_prefix, 0) != sizeof http->id_prefix)
        http->id_prefix = (uint32_t)getpid() ^ (uint32_t)time(NULL);

    struct MHD_OptionItem tls[] = {
        {MHD_OPTION_END, 0, NULL}, {MHD_OPTION_END, 0, NULL}, {MHD_OPTION_END, 0, NULL}};
    if (cfg->tls_cert[0] != '\0') {
        if (MHD_is_feature_supported(MHD_FEATURE_TLS) != MHD_YES) {
            snprintf(err, errlen,
                     "this libmicrohttpd has no TLS support: serve plain HTTP "
                     "behind a TLS reverse proxy (see README)");
            http_free(http);
            return -1;
        }
        http->tls_cert = slurp(cfg->tls_cert);
        http->tls_key = slurp(cfg->tls_key);
        if (http->tls_cert == NULL || http->tls_key == NULL) {
            snprintf(err, errlen, "cannot read %s", http->tls_cert ? cfg->tls_key : cfg->tls_cert);
            http_free(http);
            return -1;
        }
        flags |= MHD_USE_TLS;
        tls[0] = (struct MHD_OptionItem){MHD_OPTION_HTTPS_MEM_CERT, 0, http->tls_cert};
        tls[1] = (struct MHD_OptionItem){MHD_OPTION_HTTPS_MEM_KEY, 0, http->tls_key};
    }

    /* The guard's accept policy keeps the connections at --max-connections; libmicrohttpd's
     * own limit leaves room for those the guard has closed and the library not yet freed, and
     * is per pool thread (it divides it among them, however unevenly they accept). */
    unsigned mhd_limit = (unsigned)((cfg->max_connections + cfg->max_connections / 4 + 16) *
                                    (cfg->threads > 0 ? cfg->threads : 1));
    http->daemon = MHD_start_daemon(
        flags, 0, on_accept, http, on_request, http, MHD_OPTION_EXTERNAL_LOGGER, on_mhd_log, http,
        MHD_OPTION_SOCK_ADDR, addr, MHD_OPTION_THREAD_POOL_SIZE, (unsigned)cfg->threads,
        MHD_OPTION_CONNECTION_LIMIT, mhd_limit, MHD_OPTION_PER_IP_CONNECTION_LIMIT,
        (unsigned)cfg->max_connections_per_ip, MHD_OPTION_CONNECTION_TIMEOUT,
        (unsigned)cfg->connection_timeout, MHD_OPTION_CONNECTION_MEMORY_LIMIT,
        (size_t)cfg->connection_memory, MHD_OPTION_URI_LOG_CALLBACK, on_request_line, http,
        MHD_OPTION_NOTIFY_COMPLETED, on_completed, http, MHD_OPTION_NOTIFY_CONNECTION,
        on_connection, http, MHD_OPTION_LISTEN_BACKLOG_SIZE, 512u, MHD_OPTION_ARRAY, tls,
        MHD_OPTION_END);
    if (http->daemon == NULL) {
        if (cfg->tls_cert[0] != '\0')
            snprintf(err, errlen,
                     "cannot start HTTPS on %s port %ld (is the port free, and are %s and %s a "
                     "matching PEM certificate and key?)",
                     cfg->listen, cfg->port, cfg->tls_cert, cfg->tls_key);
        else
            snprintf(err, errlen, "cannot listen on %s port %ld (in use, or not permitted)",
                     cfg->listen, cfg->port);
        http_free(http);
        return -1;
    }
    const union MHD_DaemonInfo *info = MHD_get_daemon_info(http->daemon, MHD_DAEMON_INFO_BIND_PORT);
    http->port = info ? info->port : (uint16_t)cfg->port;
    if (pthread_create(&http->guard.thread, NULL, guard_main, http) != 0) {
        snprintf(err, errlen, "cannot start the slow-client watchdog thread");
        MHD_stop_daemon(http->daemon);
        http_free(http);
        return -1;
    }
    http->guard.running = true;
    *out = http;
    return 0;
}

uint16_t
srv_http_port(const struct srv_http *http)
{
    return http->port;
}

void
srv_http_stop(struct srv_http **hp, long timeout_s)
{
    srv_http_stop_with(hp, timeout_s, NULL, NULL);
}

/* How often srv_http_stop_with looks whether the requests in flight are done. */
#define STOP_POLL_MS 10

void
srv_http_stop_with(struct srv_http **hp, long timeout_s, void (*before_close)(void *arg), void *arg)
{
    struct srv_http *http = *hp;
    if (http == NULL)
        return;
    atomic_store(&http->stopping, true);
    MHD_socket listen_fd = MHD_quiesce_daemon(http->daemon);
    if (listen_fd != MHD_INVALID_SOCKET)
        close(listen_fd);
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    long waiting = atomic_load(&http->in_flight);
    if (waiting > 0)
        srv_log(SRV_LOG_INFO, "waiting up to %lds for %ld request(s) in flight", timeout_s,
                waiting);
    while (atomic_load(&http->in_flight) > 0 && ms_since(&t0) < (double)timeout_s * 1e3) {
        struct timespec tick = {0, STOP_POLL_MS * 1000 * 1000};
        nanosleep(&tick, NULL);
    }
    if (before_close != NULL) {
        /* no handler may be running, nor start, while before_close frees what they use */
        atomic_store(&http->closed, true);
        for (int i = 0; i < 30000 / STOP_POLL_MS && atomic_load(&http->handling) > 0; i++) {
            struct timespec tick = {0, STOP_POLL_MS * 1000 * 1000};
            nanosleep(&tick, NULL);
        }
        before_close(arg);
        /* the requests it woke get a moment to be answered */
        for (int i = 0; i < 2000 / STOP_POLL_MS && atomic_load(&http->in_flight) > 0; i++) {
            struct timespec tick = {0, STOP_POLL_MS * 1000 * 1000};
            nanosleep(&tick, NULL);
        }
    }
    if (atomic_load(&http->in_flight) > 0)
        srv_log(SRV_LOG_WARN, "closing %ld request(s) still in flight after %lds",
                atomic_load(&http->in_flight), timeout_s);
    MHD_stop_daemon(http->daemon);
    http_free(http);
    *hp = NULL;
}
