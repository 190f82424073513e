/*
 * api_util: what the resource handlers of api/ share: reading JSON bodies within the limits,
 * query parameters, ETags and preconditions, cursors, timestamps, and the mapping of db and
 * model results to problem answers. Internal to api/. Thread-safe (no state).
 */
#ifndef API_UTIL_H
#define API_UTIL_H

#include <cjson/cJSON.h>
#include <stdbool.h>
#include <stdint.h>

#include "api.h"
#include "db.h"
#include "idm_entity.h"

/* Request header / query argument; NULL when absent. */
const char *api_header(const struct api_request *req, const char *name);
const char *api_query(const struct api_request *req, const char *key);

/* Parses the JSON body (Content-Type application/json or +json, within max_json_depth).
 * On failure answers 415/400/422 and returns false. *out: caller frees with cJSON_Delete. */
bool api_read_json(const struct api_request *req, struct api_response *res, cJSON **out);

/* True when a body of Content-Type ct (NULL: none sent) is taken as JSON. */
bool api_json_media_type(const char *ct);

/* Answers 415 naming the Content-Type a JSON route was sent. */
void api_not_json(struct api_response *res, const char *ct);

/* A JSON text this server stored (an entity document, warnings, image info, index
 * Extensions), as a tree; NULL when text is NULL, is not JSON or memory is short. Read with
 * the strict reader and no limits (what was stored passed them); a row written before the
 * reader was strict and refused by it now is read as cJSON reads it, so that it can still be
 * served (the writer prints its invalid UTF-8 as U+FFFD). Caller frees with cJSON_Delete. */
cJSON *api_stored_json(const char *text);

/* A growing text an answer is written into without building a tree (an envelope around a
 * stored document, a page of the index). oom is set by the first allocation that fails; the
 * text is then incomplete and must not be sent. */
struct api_text {
    char *p; /* NUL-terminated once anything was written; the caller frees (or takes) it */
    size_t len, cap;
    bool oom;
};
void api_text_put(struct api_text *t, const char *s, size_t n);
void api_text_puts(struct api_text *t, const char *s);
void api_text_printf(struct api_text *t, const char *fmt, ...)
    __attribute__((format(printf, 2, 3)));
/* s as a JSON string, quoted and escaped. */
void api_text_string(struct api_text *t, const char *s);
/* A JSON text this server stored, spliced in as it is: it is already the canonical compact
 * print. A row that is not valid UTF-8 (written before the reader was strict) is read and
 * printed again, as api_stored_json() does, so that the answer stays valid JSON. NULL: null. */
void api_text_stored(struct api_text *t, const char *stored);
/* Answers status with t as application/json (taking t->p), or 503 when t->oom. */
void api_answer_text(struct api_response *res, int status, struct api_text *t);

/* Only the top-level members names[0..n-1] of a stored JSON object text, each at most a few
 * hundred values (idm_json_pick): what a handler needs of a document, without a tree of the
 * rest. NULL when none can be read so. Caller frees with cJSON_Delete. */
cJSON *api_stored_members(const char *text, const char *const *names, size_t n);

/* Validates a {name} path parameter (R-NAME-1) of something to be read, changed or deleted;
 * answers 404 and returns false when it is not a valid name (nothing by that name can exist).
 * *out points into the request. */
bool api_name_param(const struct api_request *req, struct api_response *res, size_t index,
                    const char **out);

/* The same for the name a PUT creates or replaces: an invalid name is the client's document
 * error, answered 422 (R-NAME-1), not 404. */
bool api_new_name_param(const struct api_request *req, struct api_response *res, size_t index,
                        const char **out);

/* ?limit= (1..1000, default 100) and ?cursor= (opaque; decodes to the last name seen). On a
 * bad value answers 400 naming the parameter and returns false. after: NULL at the start. */
struct api_page {
    size_t limit;
    char after[160];
    bool has_after;
};
bool api_page_params(const struct api_request *req, struct api_response *res,
                     struct api_page *page);

/* The cursor for continuing after name, base64url. */
void api_cursor(const char *name, char *out, size_t outlen);

/* A strong ETag for version `revision` of something in project project_id: 22 base64url
 * characters in quotes, the pair encrypted under ctx->etag_key, so only this server can read
 * it back (api_if_match). */
void api_etag(const struct api_ctx *ctx, char *out, size_t outlen, int64_t project_id,
              int64_t revision);

/* Extends the ETag in out (made by api_etag) by what else the answer depends on: tag names the
 * kind of dependency ('t' textures, 'm' metamaterial), value its revision. Still opaque. */
void api_etag_extend(const struct api_ctx *ctx, char *out, size_t outlen, char tag, int64_t value);

/* What If-Match asks for, checked against the project the ETag must belong to. */
enum api_precondition {
    API_PRE_NONE = 0, /* no If-Match, no If-None-Match */
    API_PRE_EXISTS,   /* If-Match: * */
    API_PRE_ABSENT,   /* If-None-Match: * */
    API_PRE_REVISION, /* If-Match names a revision: *revision */
    API_PRE_FAILED,   /* no listed ETag can match: answer 412 */
};
enum api_precondition api_if_match(const struct api_request *req, int64_t project_id,
                                   int64_t *revision);

/* With the blobs in S3 and blob hex not in the local cache: hands the request to the fetch pool
 * (api_ctx.fetch_pool), which runs its handler again on a worker, where db_blob_open() may wait
 * for the object, and returns true: the handler returns at once (res is deferred, or 503 when
 * the pool's queue is full). False when the handler goes on here: the blob is at hand, the
 * store is local, or the handler runs on a worker already. */
bool api_blob_defer(struct api_request *req, struct api_response *res, const char *hex);

/* True when If-None-Match lists etag (or *): the caller answers 304. */
bool api_not_modified(const struct api_request *req, const char *etag);

/* Answers 304 with the ETag. */
void api_answer_not_modified(struct api_response *res, const char *etag);

/* RFC 3339 UTC time: "2026-12-12T06:30:00Z". */
void api_time(char *out, size_t outlen, int64_t unix_seconds);

/* Retry-After, in seconds, of the answers that ask a client to come back: a moment for a busy
 * database or short memory, a little more for a full worker queue (a large JSON body, an
 * upload: each takes seconds), a restart's worth at shutdown, some seconds for a failing disk
 * (an I/O error may pass), a minute for a full disk. */
enum api_retry_after {
    API_RETRY_BUSY_S = 1,
    API_RETRY_QUEUE_S = 2,
    API_RETRY_SHUTDOWN_S = 5,
    API_RETRY_IO_S = 10,
    API_RETRY_DISK_FULL_S = 60,
};

/* Adds Retry-After: seconds. */
void api_retry_after(struct api_response *res, enum api_retry_after seconds);

/* What went wrong in api's own work on a request (not the database's, not the client's): one
 * table (api_fault_answer) gives each its status, so that imaging and upload failures are not
 * spelt as db results. */
enum api_fault {
    API_FAULT_NOMEM,    /* 503 + Retry-After: out of memory */
    API_FAULT_BUSY,     /* 503 + Retry-After: a bounded resource (upload sink, workers) is taken */
    API_FAULT_SHUTDOWN, /* 503 + Retry-After: the server is stopping */
    API_FAULT_NO_SPACE, /* 507 + Retry-After: no room for the upload now */
    API_FAULT_INTERNAL, /* 500: a fault of this server (an I/O error, a broken invariant) */
};

/* Answers f with detail (NULL: the table's own words). */
void api_fault_answer(struct api_response *res, enum api_fault f, const char *detail);

/* Answers a db failure that is not the caller's to explain: 503 for busy, out of memory or an
 * I/O error of the storage (with Retry-After), 507 for a full disk (Retry-After) or a project
 * at its limit (R-API-PROJECT-SIZE), 500 otherwise (a corrupt database, a bug). */
void api_db_failure(struct api_response *res, enum db_result r);

/* The status api_db_failure() answers r with, for answers built elsewhere (an import's report,
 * an upload's outcome). */
int api_db_status(enum db_result r);

/* True when a document of len bytes (its canonical print) may be stored; otherwise answers
 * 413 R-API-ENTITY-SIZE at pointer (the entity's place in the body) and returns false. */
bool api_entity_size_ok(const struct api_request *req, struct api_response *res, size_t len,
                        const char *pointer);

/* Answers 412 Precondition Failed (R-API-PRECONDITION) naming the If-Match header. */
void api_precondition_failed(struct api_response *res);

/* Answers 404 for a missing {what} named name (R-API-NOT-FOUND, at path). */
void api_not_found(struct api_response *res, const char *what, const char *name);

/* The issues of severity sev in report as a JSON array of {pointer, rule, message}; NULL
 * when out of memory. */
cJSON *api_issues_json(const struct idm_report *report, enum idm_severity sev);

/* Answers 422 with every error of report (and its warnings under "warnings"). */
void api_answer_invalid(struct api_response *res, const struct idm_report *report,
                        const char *detail);

#endif
