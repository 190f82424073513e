/*
 * api: idmatd's REST resources, independent of the HTTP library. The server turns each HTTP
 * request into a struct api_request, asks api_route_match() which route it is (before the body
 * is read, so that limits apply first), and once the body is in calls api_handle(), which runs
 * the route's handler and leaves the answer in a struct api_response for the server to send.
 *
 * The route table, the access level of every route and the problem (RFC 9457) answers live
 * here. Handlers run on the server's threads, or (uploads, large JSON bodies) on a work pool's
 * workers while the connection is parked (work_pool.h), concurrently: they keep their state in
 * the request and the response, and share only the struct api_ctx, read-only once built.
 */
#ifndef API_H
#define API_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

struct db;
struct api_derive_pool;
struct api_work_pool;
struct api_imports;
struct api_export_pool;

#define API_MAX_PARAMS 4
#define API_MAX_HEADERS 16

enum api_method {
    API_GET = 0,
    API_HEAD,
    API_POST,
    API_PUT,
    API_PATCH,
    API_DELETE,
    API_OPTIONS,
    API_METHOD_COUNT,
    API_METHOD_OTHER = API_METHOD_COUNT, /* TRACE, CONNECT, anything unknown */
};

/* Who may call a route; one place (api_handle) enforces it. */
enum api_access {
    API_ACCESS_PUBLIC = 0, /* anyone, no project involved */
    API_ACCESS_READ,       /* read the {project} of the path */
    API_ACCESS_WRITE,      /* change the {project} of the path */
    API_ACCESS_ADMIN,      /* server-wide administration */
    API_ACCESS_METRICS,    /* GET /metrics: a metrics or an admin token for every project */
};

/* How a route takes its request body; decides the size limit the server applies. */
enum api_body {
    API_BODY_NONE = 0, /* no body: any content is refused with 413 */
    API_BODY_JSON,     /* buffered in memory, at most max_json_bytes */
    API_BODY_STREAM,   /* streamed to a temporary file as it arrives, at most max_upload_bytes */
};

/* What the HTTP server counts, for GET /metrics: the server updates it, handlers only read. */
struct api_server_stats {
    atomic_long requests_in_flight; /* begun (request line in) and not yet completed */
    atomic_long connections_open;
    atomic_long slow_closed; /* connections closed by --header-timeout or --min-body-rate */
};

/* What every handler may read: built once at start-up, read-only afterwards. */
struct api_ctx {
    struct db *db;
    size_t max_json_bytes; /* request body limit of JSON routes */
    int max_json_depth;    /* nesting limit of JSON bodies */
    size_t max_json_nodes; /* most values in a JSON body (413 beyond); 0 = no limit */
    /* Largest stored document of one entity (its canonical print without Name; the index's
     * root Extensions likewise): 413 R-API-ENTITY-SIZE beyond; 0 = no limit. */
    size_t max_entity_bytes;
    /* Where JSON bodies of API_JSON_POOL_MIN_BYTES and more are handled (off the HTTP
     * threads, a bounded number at once); NULL: inline. */
    struct api_work_pool *json_pool;
    /* Where the other writing requests (PUT, PATCH, POST, DELETE) run: a write waits for the
     * COMMIT of its group (db.h, group commit), which must not hold an HTTP thread; and the
     * more writes wait at once, the more one COMMIT takes. NULL: inline. */
    struct api_work_pool *write_pool;
    /* Where PUT .../dataset runs (a pool like json_pool, of its own, so that an import of
     * minutes does not hold a JSON worker); NULL: inline. */
    struct api_work_pool *dataset_pool;
    /* The imports started with ?async=1 (api_dataset.h); NULL: async refused with 503. */
    struct api_imports *imports;
    /* Where GET .../dataset makes its zip (api_dataset.h); NULL: exports refused with 503. */
    struct api_export_pool *exports;
    /* The limits of data-set archives (--max-archive-entries, -bytes, -ratio). */
    uint64_t max_archive_entries, max_archive_bytes;
    double max_archive_ratio;
    uint64_t max_upload_bytes; /* request body limit of streamed (image) routes */
    uint64_t max_image_pixels; /* checked from an image's header, before decoding */
    uint32_t max_image_edge;
    int icc_mode; /* enum img_icc_mode: what to do with embedded colour profiles */
    struct api_derive_pool *derive;                         /* the derivative workers */
    int jpeg_quality, webp_quality, webp_method, png_level; /* of derivatives */
    bool warm; /* compute the standard derivatives of every upload right away */
    /* Where uploads (API_BODY_STREAM routes) are decoded, checked and stored, off the HTTP
     * threads: --max-decodes at once, a bounded queue, a bounded wait; NULL: inline. */
    struct api_work_pool *upload_pool;
    /* With the blobs in S3: where a GET whose blob is not in the local cache runs, since its
     * fetch waits on the network (api_blob_defer); NULL: inline (local files). */
    struct api_work_pool *fetch_pool;
    const char *version; /* idmatd's version string */
    /* The key that makes ETags opaque (db_secret "etag"): a tag reveals neither a project's
     * id nor its revision, so ids of private or deleted projects cannot be counted. */
    unsigned char etag_key[32];
    struct api_server_stats *server_stats; /* NULL: none kept */
};

struct api_request;
struct api_response;
typedef void api_handler_fn(struct api_request *req, struct api_response *res);

struct api_route {
    enum api_method method;
    const char *pattern; /* "/v1/projects/{project}": a {name} segment binds a parameter */
    enum api_access access;
    enum api_body body;
    api_handler_fn *handler;
    int arg; /* handed to the handler: the entity kind of the entity routes; API_STREAM_* */
};

/* The arg of an API_BODY_STREAM route whose body is read, never stored as one blob (a data-set
 * archive, whose entries are hashed one by one): not hashed as it arrives, which would cost a
 * pass over every byte on the I/O thread for nothing. */
#define API_STREAM_UNHASHED 1

/* The server's side of a request: how handlers read headers and the query string. */
struct api_transport {
    /* Value of the request header name (case-insensitive), NULL when absent; valid until the
     * request completes. */
    const char *(*header)(void *conn, const char *name);
    /* Value of query argument key, decoded; NULL when absent, "" for "?key". */
    const char *(*query)(void *conn, const char *key);
};

/* Who is asking, as api_handle() found out from the Authorization header. */
struct api_caller {
    bool authenticated; /* a valid bearer token was presented */
    int64_t token_id;
    int scope;            /* enum db_scope: 1 read, 2 write, 3 admin, 4 metrics; 0 anonymous */
    int64_t project_id;   /* the token's project; 0 = every project */
    char token_name[129]; /* the token's label (never its secret), for the access log */
};

struct db_project;

struct api_request {
    const struct api_ctx *ctx;
    struct api_caller caller;   /* filled by api_handle() before the handler runs */
    struct db_project *project; /* the {project} of the path, when the access check read it */
    bool admitted;              /* api_admit() let it through */
    enum api_method method;
    const char *path;       /* decoded path without the query string */
    const char *request_id; /* also sent as X-Request-Id */
    const struct api_route *route;
    const char *params[API_MAX_PARAMS]; /* bound {name} segments, in pattern order */
    size_t n_params;
    const char *body; /* the body for API_BODY_JSON routes (NUL-terminated), else NULL */
    size_t body_len;
    /* The body of API_BODY_STREAM routes, complete. The handler may take it (and set this
     * NULL); what is left is discarded after the handler. */
    struct api_upload *upload;
    const struct api_transport *transport;
    void *conn;     /* the transport's handle */
    bool on_worker; /* the handler runs on a work pool's worker (work_pool.h): it may wait, and
                       may not park (res->deferred) */
};

struct api_header {
    const char *name;
    char *value; /* owned by the response */
};

/* An answer that is not ready yet: a handler that must wait for work on another thread (a
 * derivative being computed) sets res->deferred instead of a status. The server then parks
 * the request without holding a thread, and calls finish() once arm()'s wake-up came. */
struct api_deferred {
    /* True when the answer is ready now; otherwise wake(arg) is called once, from another
     * thread, when it is. */
    bool (*arm)(struct api_deferred *d, void (*wake)(void *arg), void *arg);
    /* Fills res (which holds what the handler had set already). */
    void (*finish)(struct api_deferred *d, struct api_request *req, struct api_response *res);
    /* Frees d. */
    void (*release)(struct api_deferred *d);
};

struct api_response {
    struct api_deferred *deferred; /* see struct api_deferred; the server takes it */
    const char *request_id;        /* set by the server; problem bodies carry it */
    const char *instance;          /* the request path; problem bodies carry it */
    int status;
    const char *content_type;
    char *body; /* owned by the response (malloc); NULL when empty or static */
    size_t body_len;
    const unsigned char *static_body; /* alternatively a body that outlives the response */
    /* alternatively fd_length bytes of the open file fd from fd_offset (sent with sendfile);
     * the response owns fd while fd_set */
    bool fd_set;
    int fd;
    uint64_t fd_offset, fd_length;
    /* alternatively a body made while it is sent, of unknown length (sent chunked): read()
     * writes up to max bytes of it at pos into buf and returns how many, 0 never, API_READ_END
     * at its end, API_READ_ERROR to abort the answer (the connection is closed, so that the
     * client sees a truncated body, never a wrong one). It is called on an I/O thread, one
     * call at a time; free(read_cls) is called once when the answer is done or dropped. The
     * response owns read_cls while read is set. A body made on another thread may have no
     * byte ready: read then returns API_READ_WAIT, the server parks the connection and calls
     * read_arm, which returns true when bytes (or the end) are ready now, or else calls
     * wake(arg) once, from another thread, when they are; read is called again after that. */
    ssize_t (*read)(void *read_cls, uint64_t pos, char *buf, size_t max);
    bool (*read_arm)(void *read_cls, void (*wake)(void *arg), void *arg);
    void (*read_free)(void *read_cls);
    void *read_cls;
    struct api_header headers[API_MAX_HEADERS];
    size_t n_headers;
};
#define API_READ_END ((ssize_t)-1)
#define API_READ_ERROR ((ssize_t)-2)
#define API_READ_WAIT ((ssize_t)-3)

/* --- routing ------------------------------------------------------------------------- */

enum api_match_result {
    API_MATCH_OK = 0,
    API_MATCH_NOT_FOUND,  /* no route has this path */
    API_MATCH_BAD_METHOD, /* the path exists, not with this method: see allow */
};

struct api_match {
    const struct api_route *route;
    const char *params[API_MAX_PARAMS]; /* point into the path buffer given */
    size_t n_params;
    char allow[96]; /* "GET, HEAD, PUT" for 405 and OPTIONS */
};

/* Finds the route for method and path. path is modified (segments are NUL-terminated in place)
 * and must outlive the match. HEAD matches GET routes. */
enum api_match_result api_route_match(enum api_method method, char *path, struct api_match *m);

/* The method for an HTTP method token. */
enum api_method api_method_of(const char *token);

/* The token of a method ("GET"); "" for API_METHOD_OTHER. Static storage. */
const char *api_method_name(enum api_method m);

/* The table itself, for the tests and the OpenAPI check. */
const struct api_route *api_routes(size_t *count);

/* --- streamed bodies --------------------------------------------------------------------- */

struct api_upload;

/* Opens the sink of a streamed body: a temporary file in the blob store, hashed as it is
 * written unless the route says API_STREAM_UNHASHED. NULL when it cannot be made (disk full,
 * permissions). */
struct api_upload *api_upload_begin(const struct api_ctx *ctx, const struct api_route *route);

/* Appends len bytes; false when the disk refuses them. */
bool api_upload_write(struct api_upload *u, const void *data, size_t len);

/* After api_upload_write() failed: the status to answer, 507 when the disk is full, 503 (with
 * Retry-After) for another failure of the file system. */
int api_upload_fault_status(const struct api_upload *u);

/* Removes the temporary file and frees u; sets *u NULL. NULL-safe. */
void api_upload_abort(struct api_upload **u);

/* --- handling ------------------------------------------------------------------------- */

/* Authenticates the caller and checks the route's access level, from the headers alone: the
 * server calls it before it reads a body. Fills req->caller (and may set req->project); on
 * refusal answers in res (400, 401, 403, or 404 for a private project) and returns false. */
bool api_admit(struct api_request *req, struct api_response *res);

/* Runs the request's route on an admitted request (api_admit) and fills res. Never fails:
 * every fault becomes a problem answer. */
void api_handle(struct api_request *req, struct api_response *res);

/* Frees what api_admit() attached to req. */
void api_request_cleanup(struct api_request *req);

/* Answers a request that matched no route (r is not API_MATCH_OK): 404, or 405 with Allow,
 * or 204 with Allow for OPTIONS. method is the request's method token. */
void api_answer_unmatched(enum api_match_result r, const struct api_match *m, const char *method,
                          struct api_response *res);

/* Checks the request target as sent (before percent-decoding): a path or query argument
 * with %00 would reach the handlers cut at the NUL (PUT .../materials/Nul%00x would write
 * Nul), so it is answered 400 (R-API-PATH at "path", R-API-QUERY at "query" naming the
 * argument as sent) and false is returned. A NULL target passes. */
bool api_target_check(const char *target, struct api_response *res);

/* Answers the request before its handler runs, e.g. 404, 405 or 413 found by the server. */
void api_problem(struct api_response *res, int status, const char *rule, const char *detail);

/* Like api_problem() with one error entry naming where the fault is: location is "header",
 * "query", "path" or "pointer" (a JSON pointer into the body), name is the field. */
void api_problem_at(struct api_response *res, int status, const char *rule, const char *location,
                    const char *name, const char *detail);

/* Answers a problem with a list of error entries (each {pointer|header|query|path, rule,
 * message}); takes ownership of errors (a cJSON array, may be NULL). */
struct cJSON;
void api_problem_errors(struct api_response *res, int status, const char *detail,
                        struct cJSON *errors);

/* api_problem_errors with one more member, extra_name: extra (taken; may be NULL). */
void api_problem_extra(struct api_response *res, int status, const char *detail,
                       struct cJSON *errors, const char *extra_name, struct cJSON *extra);

/* Answers status with doc printed as application/json; takes ownership of doc. */
void api_json(struct api_response *res, int status, struct cJSON *doc);

/* Adds a response header; value is copied. Returns false when the response is full. */
bool api_header_add(struct api_response *res, const char *name, const char *value);

/* Answers with fd_length bytes of the open file fd from offset; takes ownership of fd. */
void api_file(struct api_response *res, int status, const char *content_type, int fd,
              uint64_t offset, uint64_t length);

/* Records in the database the derivative settings ctx makes derivatives with (every map and
 * format), so that gc collects the derivatives made with others. Once at start-up; false when
 * they cannot be written. */
bool api_derive_settings_record(const struct api_ctx *ctx);

/* Frees what res owns and zeroes it. */
void api_response_cleanup(struct api_response *res);

#endif
