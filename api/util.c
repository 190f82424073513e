/* Shared helpers of the resource handlers; see api_util.h. */
#include "api_util.h"

#include "db_blobs.h"
#include "db_sha256.h"
#include "idm_json.h"
#include "idm_name.h"
#include "work_pool.h"

#include <inttypes.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#define PAGE_DEFAULT 100
#define PAGE_MAX 1000

const char *
api_header(const struct api_request *req, const char *name)
{
    return req->transport ? req->transport->header(req->conn, name) : NULL;
}

const char *
api_query(const struct api_request *req, const char *key)
{
    return req->transport ? req->transport->query(req->conn, key) : NULL;
}

bool
api_json_media_type(const char *ct)
{
    if (ct == NULL)
        return true; /* no Content-Type at all: take it as JSON (curl -d sends a form type,
                        which is refused with a hint to use --json) */
    size_t len = strcspn(ct, ";");
    while (len > 0 && ct[len - 1] == ' ')
        len--;
    /* application/json, application/merge-patch+json and other +json types */
    bool json = (len == 16 && strncasecmp(ct, "application/json", 16) == 0) ||
                (len > 17 && strncasecmp(ct, "application/", 12) == 0 &&
                 strncasecmp(ct + len - 5, "+json", 5) == 0);
    /* JSON is UTF-8 (RFC 8259 8.1): a body declared in another charset would be read wrong */
    for (const char *p = strchr(ct, ';'); json && p != NULL; p = strchr(p + 1, ';')) {
        const char *name = p + 1 + strspn(p + 1, " \t");
        if (strncasecmp(name, "charset", 7) != 0)
            continue;
        const char *v = name + 7 + strspn(name + 7, " \t");
        if (*v++ != '=')
            continue;
        v += *v == '"';
        json = strncasecmp(v, "utf-8", 5) == 0 && strchr("\"; \t", v[5]) != NULL;
    }
    return json;
}

/* Answers the reader's fault: 400 for what is not JSON text (syntax, UTF-8), 422 for JSON this
 * server does not store (NUL, duplicate names, numbers beyond a double, too deep), 413 for too
 * many values, naming the pointer of the fault. */
static void
json_fault(struct api_response *res, const struct idm_json_error *err,
           const struct idm_json_limits *limits)
{
    char detail[300];
    int status = 422;
    switch (err->fault) {
    case IDM_JSON_NOMEM:
        api_fault_answer(res, API_FAULT_NOMEM, NULL);
        return;
    case IDM_JSON_SYNTAX:
        snprintf(detail, sizeof detail,
                 "the body is not valid JSON: error at line %zu, column %zu: %s", err->line,
                 err->column, err->message);
        status = 400;
        break;
    case IDM_JSON_UTF8:
        status = 400;
        /* fall through */
    case IDM_JSON_NUL:
    case IDM_JSON_DUPLICATE:
    case IDM_JSON_NUMBER:
        snprintf(detail, sizeof detail, "%s (line %zu, column %zu)", err->message, err->line,
                 err->column);
        break;
    case IDM_JSON_DEPTH:
        snprintf(detail, sizeof detail, "the body nests deeper than %d levels", limits->max_depth);
        break;
    case IDM_JSON_NODES:
        snprintf(detail, sizeof detail, "the body has more than %zu values", limits->max_nodes);
        status = 413;
        break;
    case IDM_JSON_OK:
        return;
    }
    if (err->pointer == NULL) { /* the pointer did not fit in memory */
        api_fault_answer(res, API_FAULT_NOMEM, NULL);
        return;
    }
    api_problem_at(res, status, idm_json_rule(err->fault), "pointer", err->pointer, detail);
}

void
api_not_json(struct api_response *res, const char *ct)
{
    char detail[256];
    snprintf(detail, sizeof detail,
             "the body must be JSON (Content-Type: application/json; with curl: --json or "
             "-H 'Content-Type: application/json'), not %.100s",
             ct);
    api_problem_at(res, 415, "R-API-MEDIA-TYPE", "header", "Content-Type", detail);
}

bool
api_read_json(const struct api_request *req, struct api_response *res, cJSON **out)
{
    *out = NULL;
    const char *ct = api_header(req, "Content-Type");
    if (!api_json_media_type(ct)) {
        api_not_json(res, ct);
        return false;
    }
    if (req->body == NULL || req->body_len == 0) {
        api_problem_at(res, 400, "R-API-JSON", "pointer", "", "the request needs a JSON body");
        return false;
    }
    const struct idm_json_limits limits = {req->ctx->max_json_depth, req->ctx->max_json_nodes};
    struct idm_json_error err;
    cJSON *doc = NULL;
    enum idm_json_fault f = idm_json_parse(req->body, req->body_len, &limits, &doc, &err);
    if (f != IDM_JSON_OK) {
        json_fault(res, &err, &limits);
        idm_json_error_cleanup(&err);
        return false;
    }
    *out = doc;
    return true;
}

cJSON *
api_stored_json(const char *text)
{
    if (text == NULL)
        return NULL;
    cJSON *doc = NULL;
    size_t len = strlen(text);
    enum idm_json_fault f = idm_json_parse(text, len, NULL, &doc, NULL);
    if (f != IDM_JSON_OK && f != IDM_JSON_NOMEM)
        doc = cJSON_ParseWithLength(text, len);
    return doc;
}

static bool
text_reserve(struct api_text *t, size_t more)
{
    if (t->oom)
        return false;
    if (t->len + more + 1 <= t->cap)
        return true;
    size_t cap = t->cap ? t->cap : 256;
    while (cap < t->len + more + 1) {
        if (cap > SIZE_MAX / 2) {
            t->oom = true;
            return false;
        }
        cap *= 2;
    }
    char *grown = realloc(t->p, cap);
    if (grown == NULL) {
        t->oom = true;
        return false;
    }
    t->p = grown;
    t->cap = cap;
    return true;
}

void
api_text_put(struct api_text *t, const char *s, size_t n)
{
    if (!text_reserve(t, n))
        return;
    memcpy(t->p + t->len, s, n);
    t->len += n;
    t->p[t->len] = '\0';
}

void
api_text_puts(struct api_text *t, const char *s)
{
    api_text_put(t, s, strlen(s));
}

void
api_text_printf(struct api_text *t, const char *fmt, ...)
{
    char small[512];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(small, sizeof small, fmt, ap);
    va_end(ap);
    if (n < 0) {
        t->oom = true;
        return;
    }
    if ((size_t)n < sizeof small) {
        api_text_put(t, small, (size_t)n);
        return;
    }
    if (!text_reserve(t, (size_t)n))
        return;
    va_start(ap, fmt);
    vsnprintf(t->p + t->len, (size_t)n + 1, fmt, ap);
    va_end(ap);
    t->len += (size_t)n;
}

void
api_text_string(struct api_text *t, const char *s)
{
    cJSON str = {.type = cJSON_String, .valuestring = (char *)(s ? s : "")};
    size_t n = 0;
    char *q = idm_json_print(&str, &n);
    if (q == NULL) {
        t->oom = true;
        return;
    }
    api_text_put(t, q, n);
    free(q);
}

void
api_text_stored(struct api_text *t, const char *stored)
{
    if (stored == NULL) {
        api_text_puts(t, "null");
        return;
    }
    size_t len = strlen(stored);
    if (idm_json_utf8_valid(stored, len)) {
        api_text_put(t, stored, len);
        return;
    }
    cJSON *doc = api_stored_json(stored);
    size_t n = 0;
    char *printed = doc ? idm_json_print(doc, &n) : NULL;
    cJSON_Delete(doc);
    if (printed == NULL)
        t->oom = true;
    else
        api_text_put(t, printed, n);
    free(printed);
}

void
api_answer_text(struct api_response *res, int status, struct api_text *t)
{
    if (t->oom || t->p == NULL) {
        free(t->p);
        *t = (struct api_text){0};
        api_db_failure(res, DB_NOMEM);
        return;
    }
    free(res->body);
    res->status = status;
    res->content_type = "application/json";
    res->body = t->p;
    res->body_len = t->len;
    *t = (struct api_text){0};
}

cJSON *
api_stored_members(const char *text, const char *const *names, size_t n)
{
    const struct idm_json_limits limits = {.max_depth = 4, .max_nodes = 256};
    cJSON *doc = NULL;
    if (text == NULL ||
        idm_json_pick(text, strlen(text), names, n, &limits, &doc, NULL) != IDM_JSON_OK)
        return NULL;
    return doc;
}

void
api_not_found(struct api_response *res, const char *what, const char *name)
{
    char detail[256];
    snprintf(detail, sizeof detail, "no %s named '%.140s'", what, name);
    api_problem_at(res, 404, "R-API-NOT-FOUND", "path", res->instance, detail);
}

/* The {name} parameter index as *out, or false after answering status (R-NAME-1, or
 * R-API-NAME-LENGTH for a name that is too long). */
static bool
name_param(const struct api_request *req, struct api_response *res, size_t index, int status,
           const char **out)
{
    const char *name = index < req->n_params ? req->params[index] : NULL;
    enum idm_name_fault f = idm_name_check(name ? name : "", name ? strlen(name) : 0);
    if (name == NULL || f != IDM_NAME_OK) {
        char detail[256];
        snprintf(detail, sizeof detail, "'%.100s' is not a valid name: %s", name ? name : "",
                 idm_name_fault_message(f));
        api_problem_at(res, status, idm_name_fault_rule(f), "path", res->instance, detail);
        return false;
    }
    *out = name;
    return true;
}

bool
api_name_param(const struct api_request *req, struct api_response *res, size_t index,
               const char **out)
{
    return name_param(req, res, index, 404, out);
}

bool
api_new_name_param(const struct api_request *req, struct api_response *res, size_t index,
                   const char **out)
{
    return name_param(req, res, index, 422, out);
}

static const char b64url[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

/* n bytes as unpadded base64url into out (room for 4 * ceil(n / 3) + 1; cut to outlen). */
static void
b64url_encode(const unsigned char *in, size_t n, char *out, size_t outlen)
{
    size_t o = 0;
    for (size_t i = 0; i < n; i += 3) {
        size_t chars = n - i >= 3 ? 4 : n - i + 1; /* of this group */
        if (o + chars >= outlen)
            break;
        uint32_t v = (uint32_t)in[i] << 16;
        if (i + 1 < n)
            v |= (uint32_t)in[i + 1] << 8;
        if (i + 2 < n)
            v |= in[i + 2];
        out[o++] = b64url[(v >> 18) & 63];
        out[o++] = b64url[(v >> 12) & 63];
        if (i + 1 < n)
            out[o++] = b64url[(v >> 6) & 63];
        if (i + 2 < n)
            out[o++] = b64url[v & 63];
    }
    out[o] = '\0';
}

/* The bytes of the first len characters of unpadded base64url at in into out (at most cap);
 * their count, or -1 when a character is not base64url, the bytes do not fit, or the unused
 * low bits of the last character are not zero, or a group ends in a single character (6 bits,
 * no byte: "QQ" and "QQA" would both be "A"), so that each byte string has one spelling. */
static long
b64url_decode(const char *in, size_t len, unsigned char *out, size_t cap)
{
    if (len % 4 == 1)
        return -1;
    size_t o = 0;
    uint32_t acc = 0;
    int bits = 0;
    for (size_t i = 0; i < len; i++) {
        const char *at = in[i] ? strchr(b64url, in[i]) : NULL;
        if (at == NULL)
            return -1;
        acc = (acc << 6) | (uint32_t)(at - b64url);
        bits += 6;
        if (bits >= 8) {
            bits -= 8;
            if (o >= cap)
                return -1;
            out[o++] = (unsigned char)(acc >> bits);
        }
    }
    return (acc & ((1u << bits) - 1)) == 0 ? (long)o : -1;
}

void
api_cursor(const char *name, char *out, size_t outlen)
{
    b64url_encode((const unsigned char *)name, strlen(name), out, outlen);
}

static bool
cursor_decode(const char *in, char *out, size_t outlen)
{
    long n = outlen > 0 ? b64url_decode(in, strlen(in), (unsigned char *)out, outlen - 1) : -1;
    if (n <= 0)
        return false;
    out[n] = '\0';
    return idm_name_check(out, (size_t)n) == IDM_NAME_OK;
}

bool
api_page_params(const struct api_request *req, struct api_response *res, struct api_page *page)
{
    memset(page, 0, sizeof *page);
    page->limit = PAGE_DEFAULT;
    const char *limit = api_query(req, "limit");
    if (limit != NULL) {
        char *end = NULL;
        long v = strtol(limit, &end, 10);
        if (end == limit || *end != '\0' || v < 1 || v > PAGE_MAX) {
            api_problem_at(res, 400, "R-API-QUERY", "query", "limit",
                           "limit must be a whole number from 1 to 1000");
            return false;
        }
        page->limit = (size_t)v;
    }
    const char *cursor = api_query(req, "cursor");
    if (cursor != NULL) {
        if (!cursor_decode(cursor, page->after, sizeof page->after)) {
            api_problem_at(res, 400, "R-API-QUERY", "query", "cursor",
                           "cursor is not one this server gave out; start again without it");
            return false;
        }
        page->has_after = true;
    }
    return true;
}

/* ETags are the pair (project id, revision) under a 4-round Feistel network whose round
 * function is SHA-256 keyed with the server's secret: a pseudo-random permutation of 128 bits
 * (Luby-Rackoff), so a tag reveals nothing, yet decodes back for If-Match. */
#define ETAG_ROUNDS 4
#define ETAG_CHARS 22 /* base64url of 16 bytes, unpadded */

static uint64_t
etag_round(const unsigned char key[32], unsigned round, uint64_t half)
{
    unsigned char in[32 + 1 + 8], digest[32];
    memcpy(in, key, 32);
    in[32] = (unsigned char)round;
    for (int i = 0; i < 8; i++)
        in[33 + i] = (unsigned char)(half >> (8 * i));
    db_sha256(in, sizeof in, digest);
    uint64_t v = 0;
    for (int i = 0; i < 8; i++)
        v |= (uint64_t)digest[i] << (8 * i);
    return v;
}

static void
etag_encode(const unsigned char key[32], uint64_t l, uint64_t r, char out[ETAG_CHARS + 1])
{
    for (unsigned i = 0; i < ETAG_ROUNDS; i++) {
        uint64_t next = l ^ etag_round(key, i, r);
        l = r;
        r = next;
    }
    unsigned char bytes[16];
    for (int i = 0; i < 8; i++) {
        bytes[i] = (unsigned char)(l >> (8 * i));
        bytes[8 + i] = (unsigned char)(r >> (8 * i));
    }
    b64url_encode(bytes, sizeof bytes, out, ETAG_CHARS + 1);
}

/* The pair behind the ETAG_CHARS characters at in; false when they are not such a tag. */
static bool
etag_decode(const unsigned char key[32], const char *in, uint64_t *lp, uint64_t *rp)
{
    unsigned char bytes[16];
    if (b64url_decode(in, ETAG_CHARS, bytes, sizeof bytes) != (long)sizeof bytes)
        return false;
    uint64_t l = 0, r = 0;
    for (int i = 0; i < 8; i++) {
        l |= (uint64_t)bytes[i] << (8 * i);
        r |= (uint64_t)bytes[8 + i] << (8 * i);
    }
    for (unsigned i = ETAG_ROUNDS; i-- > 0;) {
        uint64_t prev = r ^ etag_round(key, i, l);
        r = l;
        l = prev;
    }
    *lp = l;
    *rp = r;
    return true;
}

void
api_etag(const struct api_ctx *ctx, char *out, size_t outlen, int64_t project_id, int64_t revision)
{
    char tag[ETAG_CHARS + 1];
    etag_encode(ctx->etag_key, (uint64_t)project_id, (uint64_t)revision, tag);
    snprintf(out, outlen, "\"%s\"", tag);
}

void
api_etag_extend(const struct api_ctx *ctx, char *out, size_t outlen, char tag, int64_t value)
{
    /* a keyed digest of the tag it extends, the kind and the value: 64 bits, opaque */
    struct db_sha256 h;
    unsigned char digest[32];
    db_sha256_init(&h);
    db_sha256_update(&h, ctx->etag_key, sizeof ctx->etag_key);
    db_sha256_update(&h, out, strlen(out));
    db_sha256_update(&h, &tag, 1);
    db_sha256_update(&h, &value, sizeof value);
    db_sha256_final(&h, digest);
    char ext[12]; /* 8 of the digest's bytes: 11 characters */
    b64url_encode(digest, 8, ext, sizeof ext);
    size_t len = strlen(out);
    if (len >= 2 && out[len - 1] == '"' && len + 1 + strlen(ext) < outlen)
        snprintf(out + len - 1, outlen - len + 1, ".%s\"", ext);
}

/* Calls fn for each entity-tag of a list header ("a", W/"b", *); stops when fn returns true. */
static bool
each_tag(const char *list, bool (*fn)(const char *tag, size_t len, void *arg), void *arg)
{
    for (const char *p = list; p && *p;) {
        while (*p == ' ' || *p == ',' || *p == '\t')
            p++;
        if (*p == '\0')
            break;
        const char *start = p;
        if (strncmp(p, "W/", 2) == 0)
            p += 2;
        if (*p == '"') {
            const char *close = strchr(p + 1, '"');
            p = close ? close + 1 : p + strlen(p);
        } else {
            p += strcspn(p, ", \t");
        }
        if (fn(start, (size_t)(p - start), arg))
            return true;
    }
    return false;
}

struct match_arg {
    const unsigned char *key; /* for If-Match */
    int64_t project_id;
    int64_t revision;
    bool star, parsed;
    const char *etag; /* for If-None-Match */
};

static bool
parse_tag(const char *tag, size_t len, void *argp)
{
    struct match_arg *a = argp;
    if (len == 1 && tag[0] == '*') {
        a->star = true;
        return true;
    }
    /* "<tag>", or "<tag>.<extension>" of a read whose answer also depends on other entities
     * (a material's textures and metamaterial): its document is still the tag's revision */
    uint64_t pid, rev;
    if (len < ETAG_CHARS + 2 || tag[0] != '"' || tag[len - 1] != '"' ||
        (tag[ETAG_CHARS + 1] != '"' && tag[ETAG_CHARS + 1] != '.') ||
        !etag_decode(a->key, tag + 1, &pid, &rev) || (int64_t)pid != a->project_id)
        return false;
    a->revision = (int64_t)rev;
    a->parsed = true;
    return true;
}

enum api_precondition
api_if_match(const struct api_request *req, int64_t project_id, int64_t *revision)
{
    const char *im = api_header(req, "If-Match");
    if (im == NULL) {
        const char *inm = api_header(req, "If-None-Match");
        return inm && strcmp(inm, "*") == 0 ? API_PRE_ABSENT : API_PRE_NONE;
    }
    struct match_arg a = {.key = req->ctx->etag_key, .project_id = project_id};
    each_tag(im, parse_tag, &a);
    if (a.star)
        return API_PRE_EXISTS;
    if (a.parsed) {
        *revision = a.revision;
        return API_PRE_REVISION;
    }
    return API_PRE_FAILED;
}

static bool
same_tag(const char *tag, size_t len, void *argp)
{
    struct match_arg *a = argp;
    if (len == 1 && tag[0] == '*')
        return true;
    if (len > 2 && strncmp(tag, "W/", 2) == 0) { /* weak comparison (RFC 9110 13.1.2) */
        tag += 2;
        len -= 2;
    }
    return strlen(a->etag) == len && strncmp(a->etag, tag, len) == 0;
}

bool
api_blob_defer(struct api_request *req, struct api_response *res, const char *hex)
{
    if (req->on_worker || req->ctx->fetch_pool == NULL || db_blob_at_hand(req->ctx->db, hex))
        return false;
    api_work_pool_defer(req->ctx->fetch_pool, req, res);
    return true;
}

bool
api_not_modified(const struct api_request *req, const char *etag)
{
    const char *inm = api_header(req, "If-None-Match");
    struct match_arg a = {.etag = etag};
    return inm != NULL && each_tag(inm, same_tag, &a);
}

void
api_answer_not_modified(struct api_response *res, const char *etag)
{
    free(res->body);
    res->body = NULL;
    res->static_body = NULL;
    res->body_len = 0;
    res->status = 304;
    if (etag != NULL) /* NULL: the caller has added it already */
        api_header_add(res, "ETag", etag);
}

void
api_time(char *out, size_t outlen, int64_t t)
{
    time_t tt = (time_t)t;
    struct tm tm;
    gmtime_r(&tt, &tm);
    strftime(out, outlen, "%Y-%m-%dT%H:%M:%SZ", &tm);
}

void
api_retry_after(struct api_response *res, enum api_retry_after seconds)
{
    char buf[16];
    snprintf(buf, sizeof buf, "%u", (unsigned)seconds);
    api_header_add(res, "Retry-After", buf);
}

void
api_fault_answer(struct api_response *res, enum api_fault f, const char *detail)
{
    static const struct {
        int status;
        enum api_retry_after retry; /* 0: no Retry-After */
        const char *detail;
    } table[] = {
        [API_FAULT_NOMEM] = {503, API_RETRY_BUSY_S,
                             "the server is out of memory; try again shortly"},
        [API_FAULT_BUSY] = {503, API_RETRY_QUEUE_S, "the server is busy; try again shortly"},
        [API_FAULT_SHUTDOWN] = {503, API_RETRY_SHUTDOWN_S, "the server is shutting down"},
        [API_FAULT_NO_SPACE] = {507, API_RETRY_DISK_FULL_S,
                                "the server has no room for this upload now"},
        [API_FAULT_INTERNAL] = {500, 0, "the server failed to handle the request"},
    };
    api_problem(res, table[f].status, NULL, detail != NULL ? detail : table[f].detail);
    if (table[f].retry != 0)
        api_retry_after(res, table[f].retry);
}

int
api_db_status(enum db_result r)
{
    switch (r) {
    case DB_FULL:
    case DB_QUOTA:
        return 507;
    case DB_BUSY:
    case DB_NOMEM:
    case DB_IO:
        return 503;
    default:
        return 500;
    }
}

void
api_db_failure(struct api_response *res, enum db_result r)
{
    if (r == DB_BUSY || r == DB_NOMEM || r == DB_IO) {
        /* DB_IO, a failing disk or a PostgreSQL server gone: the transaction rolled back and the
         * next write is tried afresh, so waiting may be enough. Not "nothing was changed": a COMMIT
         * whose WAL sync failed leaves whole frames behind the WAL index, which the next write
         * overwrites but which a crash before it brings back (SQLite's recovery finds a valid
         * commit) */
        api_problem(res, 503, NULL,
                    r == DB_BUSY    ? "the database is busy; try again shortly"
                    : r == DB_NOMEM ? "the server is out of memory; try again shortly"
                                    : "the server could not reach its storage (a failing disk, or "
                                      "a database server that does not answer); a write was not "
                                      "applied; try again later");
        api_retry_after(res, r == DB_IO ? API_RETRY_IO_S : API_RETRY_BUSY_S);
        return;
    }
    if (r == DB_FULL) {
        /* reads go on; writes succeed again once space is freed, without a restart */
        api_problem(res, 507, NULL,
                    "the server has no room to store this now; nothing was changed, try again "
                    "later");
        api_retry_after(res, API_RETRY_DISK_FULL_S);
        return;
    }
    if (r == DB_IO) {
        /* the file system failed a write or its fsync (a failed COMMIT fails every write of its
         * group): transient as far as the client can tell, and not the request's fault */
        api_problem(res, 503, NULL,
                    "the database could not store this write (an I/O error); it was not "
                    "acknowledged, try again");
        api_retry_after(res, API_RETRY_BUSY_S);
        return;
    }
    if (r == DB_QUOTA) {
        /* the project's own limit: it does not clear by waiting, so no Retry-After */
        api_problem(res, 507, "R-API-PROJECT-SIZE",
                    "the project would store more document bytes than its limit "
                    "(--max-project-bytes); nothing was changed: delete or shrink entities "
                    "first");
        return;
    }
    char detail[96];
    snprintf(detail, sizeof detail, "the database failed (%s)", db_result_name(r));
    api_problem(res, 500, NULL, detail);
}

bool
api_entity_size_ok(const struct api_request *req, struct api_response *res, size_t len,
                   const char *pointer)
{
    size_t max = req->ctx->max_entity_bytes;
    if (max == 0 || len <= max)
        return true;
    char detail[200];
    snprintf(detail, sizeof detail,
             "this document takes %zu bytes stored (compact JSON, without Name), more than the "
             "limit of %zu (--max-entity-bytes)",
             len, max);
    api_problem_at(res, 413, "R-API-ENTITY-SIZE", "pointer", pointer, detail);
    return false;
}

void
api_precondition_failed(struct api_response *res)
{
    api_problem_at(res, 412, "R-API-PRECONDITION", "header", "If-Match",
                   "the resource has changed (or does not exist): its ETag does not match "
                   "If-Match; GET it again");
}

cJSON *
api_issues_json(const struct idm_report *report, enum idm_severity sev)
{
    cJSON *arr = cJSON_CreateArray();
    for (size_t i = 0; arr != NULL && i < report->count; i++) {
        const struct idm_issue *is = &report->issues[i];
        if (is->severity != sev)
            continue;
        cJSON *e = cJSON_CreateObject();
        if (e == NULL || !cJSON_AddItemToArray(arr, e)) {
            cJSON_Delete(e);
            cJSON_Delete(arr);
            return NULL;
        }
        cJSON_AddStringToObject(e, "pointer", is->pointer ? is->pointer : "");
        cJSON_AddStringToObject(e, "rule", is->rule);
        cJSON_AddStringToObject(e, "message", is->message ? is->message : "");
    }
    return arr;
}

void
api_answer_invalid(struct api_response *res, const struct idm_report *report, const char *detail)
{
    char text[160];
    if (detail == NULL) {
        snprintf(text, sizeof text, "the document breaks %zu rule%s of IDM-3D.Material 1.2",
                 report->errors, report->errors == 1 ? "" : "s");
        detail = text;
    }
    cJSON *warnings = report->warnings > 0 ? api_issues_json(report, IDM_WARNING) : NULL;
    api_problem_extra(res, 422, detail, api_issues_json(report, IDM_ERROR), "warnings", warnings);
}
