/*
 * s3.c: the S3 client of db_s3.h on libcurl's CURLOPT_AWS_SIGV4.
 *
 * What libcurl 7.88 does not do for us (see ../shared/design.md, Scale-out): it signs but does
 * not add x-amz-content-sha256 (we send the body's hex SHA-256, or the empty body's), it takes
 * the query string as it is into the canonical request (we build every query sorted, encoded the
 * SigV4 way, with '=' on valueless parameters), and a PUT needs a Content-Length (a chunked one
 * gets 411).
 */
#include "db_s3.h"

#include <ctype.h>
#include <errno.h>
#include <inttypes.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

#include <curl/curl.h>

#include "db_sha256.h"

/* The SHA-256 of no bytes: the payload hash of every request without a body. */
#define EMPTY_SHA256 "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
#define READ_CHUNK (256u << 10)
#define MAX_PARTS 10000u /* S3's limit */
#define MIN_PART (5u << 20)

struct db_s3 {
    struct db_s3_url url;
    struct db_s3_options opt;
    char *access_key;
    char *secret_key;
    char sigv4[96]; /* "aws:amz:REGION:s3" */
    CURLSH *share;
    pthread_mutex_t locks[CURL_LOCK_DATA_LAST];
};

/* A growable buffer with a cap, for XML answers and small request bodies. */
struct buf {
    char *data;
    size_t len;
    size_t cap;
    size_t limit;
    bool overflow;
};

/* The body of a request: nothing, size bytes of fd from offset, or bytes in memory. */
struct body {
    int fd;
    uint64_t offset;
    uint64_t left;
    const char *mem;
    int read_errno;
};

/* One request. */
struct req {
    struct db_s3 *s3;
    const char *method;
    char what[256]; /* "PUT bucket/key" for messages */
    struct body body;
    db_s3_sink sink;
    void *sink_ctx;
    bool sink_stopped;
    uint64_t delivered; /* bytes handed to the sink */
    struct buf answer;  /* an error body, or the XML answer when want_xml */
    bool want_xml;
    char etag[DB_S3_ETAG_MAX];
    uint64_t content_length; /* of the answer, from its header */
    bool want_time;          /* ask libcurl for Last-Modified (HEAD) */
    time_t last_modified;    /* ... from the answer's header; 0 when it had none */
    long status;
    CURL *curl;
};

const char *
db_s3_result_name(enum db_s3_result r)
{
    switch (r) {
    case DB_S3_OK:
        return "ok";
    case DB_S3_NOT_FOUND:
        return "not found";
    case DB_S3_DENIED:
        return "denied";
    case DB_S3_UNAVAILABLE:
        return "unavailable";
    case DB_S3_OTHER:
        break;
    }
    return "other";
}

static void
err_clear(struct db_s3_error *err)
{
    if (err != NULL) {
        memset(err, 0, sizeof(*err));
    }
}

__attribute__((format(printf, 3, 4))) static enum db_s3_result
fail(struct db_s3_error *err, enum db_s3_result r, const char *fmt, ...)
{
    if (err != NULL) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->message, sizeof(err->message), fmt, ap);
        va_end(ap);
    }
    return r;
}

void
db_s3_options_default(struct db_s3_options *o)
{
    o->connect_timeout_ms = 5000;
    o->stall_timeout_s = 30;
    o->request_timeout_ms = 30000;
    o->retries = 2;
    o->multipart_threshold = 32u << 20;
    o->multipart_part_bytes = 16u << 20;
}

/* ---- URLs ---------------------------------------------------------------------------------- */

static int
hexval(int c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    c = tolower(c);
    return c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1;
}

/* Percent-decodes [s, s + n) into out (size cap); false when malformed or too long. */
static bool
pct_decode(const char *s, size_t n, char *out, size_t cap)
{
    size_t o = 0;
    for (size_t i = 0; i < n; i++) {
        int c = (unsigned char)s[i];
        if (c == '%') {
            if (i + 2 >= n) {
                return false;
            }
            int h = hexval(s[i + 1]), l = hexval(s[i + 2]);
            if (h < 0 || l < 0) {
                return false;
            }
            c = h * 16 + l;
            i += 2;
        }
        if (c == 0 || o + 1 >= cap) {
            return false;
        }
        out[o++] = (char)c;
    }
    out[o] = '\0';
    return true;
}

/* Bucket names S3 accepts (the DNS-compatible rules): 3-63 of [a-z0-9.-], starting and ending
 * with a letter or digit. */
static bool
bucket_ok(const char *b)
{
    size_t n = strlen(b);
    if (n < 3 || n > 63) {
        return false;
    }
    for (size_t i = 0; i < n; i++) {
        char c = b[i];
        bool alnum = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9');
        if (!alnum && ((c != '.' && c != '-') || i == 0 || i == n - 1)) {
            return false;
        }
    }
    return true;
}

enum db_s3_result
db_s3_url_parse(const char *url, struct db_s3_url *out, struct db_s3_error *err)
{
    err_clear(err);
    memset(out, 0, sizeof(*out));
    if (url == NULL || strncmp(url, "s3://", 5) != 0) {
        return fail(err, DB_S3_OTHER, "an S3 URL starts with s3://");
    }
    const char *b = url + 5;
    size_t blen = strcspn(b, "?/");
    if (blen >= sizeof(out->bucket)) {
        return fail(err, DB_S3_OTHER, "the bucket name is longer than 63 characters");
    }
    memcpy(out->bucket, b, blen);
    if (!bucket_ok(out->bucket)) {
        return fail(err, DB_S3_OTHER,
                    "'%s' is not a bucket name (3-63 of a-z 0-9 . -, a letter or digit at "
                    "either end)",
                    out->bucket);
    }
    const char *q = b + blen;
    if (*q == '/') {
        q++; /* s3://bucket/?... */
    }
    if (*q != '?' && *q != '\0') {
        return fail(err, DB_S3_OTHER, "expected '?endpoint=URL&region=R' after the bucket name");
    }
    if (*q == '?') {
        q++;
    }
    while (*q != '\0') {
        size_t n = strcspn(q, "&");
        const char *eq = memchr(q, '=', n);
        if (eq == NULL) {
            return fail(err, DB_S3_OTHER, "parameter '%.*s' has no value", (int)n, q);
        }
        size_t klen = (size_t)(eq - q);
        char *dst = NULL;
        size_t cap = 0;
        if (klen == 8 && memcmp(q, "endpoint", 8) == 0) {
            dst = out->endpoint;
            cap = sizeof(out->endpoint);
        } else if (klen == 6 && memcmp(q, "region", 6) == 0) {
            dst = out->region;
            cap = sizeof(out->region);
        } else {
            return fail(err, DB_S3_OTHER, "unknown parameter '%.*s' (endpoint, region)", (int)klen,
                        q);
        }
        if (!pct_decode(eq + 1, n - klen - 1, dst, cap)) {
            return fail(err, DB_S3_OTHER, "the value of '%.*s' is malformed or too long", (int)klen,
                        q);
        }
        q += n;
        if (*q == '&') {
            q++;
        }
    }
    if (out->endpoint[0] == '\0') {
        return fail(err, DB_S3_OTHER, "endpoint=URL is missing (http://host:port)");
    }
    if (strncmp(out->endpoint, "http://", 7) != 0 && strncmp(out->endpoint, "https://", 8) != 0) {
        return fail(err, DB_S3_OTHER, "the endpoint must be an http:// or https:// URL");
    }
    if (strpbrk(out->endpoint, "?#@ ") != NULL) {
        return fail(err, DB_S3_OTHER,
                    "the endpoint is scheme://host[:port][/path], without query, user or spaces");
    }
    size_t elen = strlen(out->endpoint);
    while (elen > 0 && out->endpoint[elen - 1] == '/') {
        out->endpoint[--elen] = '\0';
    }
    if (out->region[0] == '\0') {
        strcpy(out->region, "us-east-1");
    }
    for (const char *r = out->region; *r != '\0'; r++) {
        if (!isalnum((unsigned char)*r) && *r != '-' && *r != '_') {
            return fail(err, DB_S3_OTHER, "the region is letters, digits, '-' and '_'");
        }
    }
    return DB_S3_OK;
}

/* Appends s URI-encoded the SigV4 way (unreserved bytes as they are, every other byte %XX in
 * upper case; '/' kept when keep_slash) to b. false when it does not fit. */
static bool
uri_encode(char *b, size_t cap, const char *s, bool keep_slash)
{
    static const char hex[] = "0123456789ABCDEF";
    size_t o = strlen(b);
    for (const unsigned char *p = (const unsigned char *)s; *p != '\0'; p++) {
        bool plain = isalnum(*p) || *p == '-' || *p == '_' || *p == '.' || *p == '~' ||
                     (keep_slash && *p == '/');
        if (o + (plain ? 1 : 3) >= cap) {
            return false;
        }
        if (plain) {
            b[o++] = (char)*p;
        } else {
            b[o++] = '%';
            b[o++] = hex[*p >> 4];
            b[o++] = hex[*p & 15];
        }
    }
    b[o] = '\0';
    return true;
}

/* ---- the handle ---------------------------------------------------------------------------- */

static void
share_lock(CURL *h, curl_lock_data data, curl_lock_access access, void *ctx)
{
    struct db_s3 *s3 = ctx;
    pthread_mutex_lock(&s3->locks[data]);
}

static void
share_unlock(CURL *h, curl_lock_data data, void *ctx)
{
    struct db_s3 *s3 = ctx;
    pthread_mutex_unlock(&s3->locks[data]);
}

enum db_s3_result
db_s3_open(const char *url, const struct db_s3_options *options, struct db_s3 **out,
           struct db_s3_error *err)
{
    *out = NULL;
    struct db_s3_url u;
    enum db_s3_result r = db_s3_url_parse(url, &u, err);
    if (r != DB_S3_OK) {
        return r;
    }
    const char *ak = getenv("IDMATD_S3_ACCESS_KEY");
    const char *sk = getenv("IDMATD_S3_SECRET_KEY");
    if (ak == NULL || ak[0] == '\0' || sk == NULL || sk[0] == '\0') {
        return fail(err, DB_S3_OTHER,
                    "IDMATD_S3_ACCESS_KEY and IDMATD_S3_SECRET_KEY must both be set");
    }
    if (strchr(ak, ':') != NULL) {
        return fail(err, DB_S3_OTHER, "IDMATD_S3_ACCESS_KEY may not contain ':'");
    }
    struct db_s3 *s3 = calloc(1, sizeof(*s3));
    if (s3 == NULL) {
        return fail(err, DB_S3_OTHER, "out of memory");
    }
    s3->url = u;
    if (options != NULL) {
        s3->opt = *options;
    } else {
        db_s3_options_default(&s3->opt);
    }
    if (s3->opt.multipart_part_bytes < MIN_PART) {
        s3->opt.multipart_part_bytes = MIN_PART;
    }
    snprintf(s3->sigv4, sizeof(s3->sigv4), "aws:amz:%s:s3", u.region);
    for (int i = 0; i < CURL_LOCK_DATA_LAST; i++) {
        pthread_mutex_init(&s3->locks[i], NULL);
    }
    s3->access_key = strdup(ak);
    s3->secret_key = strdup(sk);
    s3->share = curl_share_init();
    if (s3->access_key == NULL || s3->secret_key == NULL || s3->share == NULL) {
        db_s3_free(&s3);
        return fail(err, DB_S3_OTHER, "out of memory");
    }
    curl_share_setopt(s3->share, CURLSHOPT_LOCKFUNC, share_lock);
    curl_share_setopt(s3->share, CURLSHOPT_UNLOCKFUNC, share_unlock);
    curl_share_setopt(s3->share, CURLSHOPT_USERDATA, s3);
    curl_share_setopt(s3->share, CURLSHOPT_SHARE, CURL_LOCK_DATA_CONNECT);
    curl_share_setopt(s3->share, CURLSHOPT_SHARE, CURL_LOCK_DATA_DNS);
    *out = s3;
    return DB_S3_OK;
}

void
db_s3_free(struct db_s3 **p)
{
    struct db_s3 *s3 = *p;
    if (s3 == NULL) {
        return;
    }
    if (s3->share != NULL) {
        curl_share_cleanup(s3->share);
    }
    for (int i = 0; i < CURL_LOCK_DATA_LAST; i++) {
        pthread_mutex_destroy(&s3->locks[i]);
    }
    if (s3->secret_key != NULL) {
        explicit_bzero(s3->secret_key, strlen(s3->secret_key));
    }
    free(s3->secret_key);
    free(s3->access_key);
    free(s3);
    *p = NULL;
}

/* ---- one request --------------------------------------------------------------------------- */

static bool
buf_append(struct buf *b, const void *data, size_t len)
{
    if (b->len + len + 1 > b->limit) {
        b->overflow = true;
        return false;
    }
    if (b->len + len + 1 > b->cap) {
        size_t cap = b->cap ? b->cap : 4096;
        while (cap < b->len + len + 1) {
            cap *= 2;
        }
        char *d = realloc(b->data, cap);
        if (d == NULL) {
            b->overflow = true;
            return false;
        }
        b->data = d;
        b->cap = cap;
    }
    memcpy(b->data + b->len, data, len);
    b->len += len;
    b->data[b->len] = '\0';
    return true;
}

static void
buf_free(struct buf *b)
{
    free(b->data);
    memset(b, 0, sizeof(*b));
}

static size_t
on_write(char *data, size_t size, size_t n, void *ctx)
{
    struct req *q = ctx;
    size_t len = size * n;
    if (q->status == 0) {
        curl_easy_getinfo(q->curl, CURLINFO_RESPONSE_CODE, &q->status);
    }
    bool ok = q->status == 200 || q->status == 206;
    if (ok && q->sink != NULL) {
        q->delivered += len;
        if (q->sink(q->sink_ctx, data, len) != 0) {
            q->sink_stopped = true;
            return 0; /* CURLE_WRITE_ERROR */
        }
        return len;
    }
    if (ok && !q->want_xml) {
        return len; /* a body nobody asked for */
    }
    /* An error document or the XML answer: kept up to the cap; an error body past it is cut
     * (its Code comes first), an XML answer past it fails the request. */
    if (!buf_append(&q->answer, data, len) && ok) {
        return 0;
    }
    return len;
}

static size_t
on_header(char *data, size_t size, size_t n, void *ctx)
{
    struct req *q = ctx;
    size_t len = size * n;
    if (len > 5 && strncasecmp(data, "HTTP/", 5) == 0) {
        q->etag[0] = '\0'; /* a new answer (after a 100 Continue, a redirect) */
        q->content_length = 0;
    } else if (len > 15 && strncasecmp(data, "Content-Length:", 15) == 0) {
        q->content_length = strtoull(data + 15, NULL, 10);
    } else if (len > 5 && strncasecmp(data, "ETag:", 5) == 0) {
        const char *v = data + 5;
        size_t vl = len - 5;
        while (vl > 0 && (*v == ' ' || *v == '\t')) {
            v++;
            vl--;
        }
        while (vl > 0 && (v[vl - 1] == '\r' || v[vl - 1] == '\n' || v[vl - 1] == ' ')) {
            vl--;
        }
        if (vl < sizeof(q->etag)) {
            memcpy(q->etag, v, vl);
            q->etag[vl] = '\0';
        }
    }
    return len;
}

static size_t
on_read(char *out, size_t size, size_t n, void *ctx)
{
    struct body *b = ctx;
    size_t want = size * n;
    if (want > b->left) {
        want = (size_t)b->left;
    }
    if (want == 0) {
        return 0;
    }
    if (b->mem != NULL) {
        memcpy(out, b->mem, want);
        b->mem += want;
        b->left -= want;
        return want;
    }
    ssize_t got;
    do {
        got = pread(b->fd, out, want, (off_t)b->offset);
    } while (got < 0 && errno == EINTR);
    if (got <= 0) {
        b->read_errno = got < 0 ? errno : EIO; /* 0: the file is shorter than it was said */
        return CURL_READFUNC_ABORT;
    }
    b->offset += (uint64_t)got;
    b->left -= (uint64_t)got;
    return (size_t)got;
}

/* The text between <tag> and </tag> at or after from, within [xml, end); NULL if none. */
static const char *
xml_find(const char *from, const char *end, const char *tag, size_t *len)
{
    char open[64], close[64];
    snprintf(open, sizeof(open), "<%s>", tag);
    snprintf(close, sizeof(close), "</%s>", tag);
    size_t ol = strlen(open), cl = strlen(close);
    for (const char *p = from; p + ol <= end; p++) {
        p = memchr(p, '<', (size_t)(end - p));
        if (p == NULL || p + ol > end) {
            return NULL;
        }
        if (memcmp(p, open, ol) == 0) {
            const char *v = p + ol;
            for (const char *e = v; e + cl <= end; e++) {
                e = memchr(e, '<', (size_t)(end - e));
                if (e == NULL || e + cl > end) {
                    return NULL;
                }
                if (memcmp(e, close, cl) == 0) {
                    *len = (size_t)(e - v);
                    return v;
                }
            }
            return NULL;
        }
    }
    return NULL;
}

/* Copies an XML text [s, s + n) into out (cap), decoding the five entities and &#N;/&#xN;
 * (ASCII only); false when it does not fit or is malformed. */
static bool
xml_text(const char *s, size_t n, char *out, size_t cap)
{
    static const struct {
        const char *name;
        char c;
    } ents[] = {{"amp;", '&'}, {"lt;", '<'}, {"gt;", '>'}, {"quot;", '"'}, {"apos;", '\''}};
    size_t o = 0;
    for (size_t i = 0; i < n; i++) {
        char c = s[i];
        if (c == '&') {
            bool done = false;
            for (size_t e = 0; e < sizeof(ents) / sizeof(ents[0]) && !done; e++) {
                size_t el = strlen(ents[e].name);
                if (i + 1 + el <= n && memcmp(s + i + 1, ents[e].name, el) == 0) {
                    c = ents[e].c;
                    i += el;
                    done = true;
                }
            }
            if (!done && i + 2 < n && s[i + 1] == '#') {
                char *endp;
                bool hexa = s[i + 2] == 'x';
                long v = strtol(s + i + 2 + hexa, &endp, hexa ? 16 : 10);
                if (endp >= s + n || *endp != ';' || v <= 0 || v > 127) {
                    return false;
                }
                c = (char)v;
                i = (size_t)(endp - s);
                done = true;
            }
            if (!done) {
                return false;
            }
        }
        if (o + 1 >= cap) {
            return false;
        }
        out[o++] = c;
    }
    out[o] = '\0';
    return true;
}

/* Maps an answer to a result, filling err with the status and S3's Code (and Message, unless it
 * repeats a credential). */
static enum db_s3_result
http_result(struct req *q, struct db_s3_error *err)
{
    long st = q->status;
    enum db_s3_result r = DB_S3_OTHER;
    if (st == 404) {
        r = DB_S3_NOT_FOUND;
    } else if (st == 401 || st == 403) {
        r = DB_S3_DENIED;
    } else if (st >= 500) {
        r = DB_S3_UNAVAILABLE;
    }
    char code[64] = "", msg[256] = "";
    if (q->answer.data != NULL) {
        const char *end = q->answer.data + q->answer.len;
        size_t n;
        const char *v = xml_find(q->answer.data, end, "Code", &n);
        if (v != NULL && !xml_text(v, n, code, sizeof(code))) {
            code[0] = '\0';
        }
        v = xml_find(q->answer.data, end, "Message", &n);
        if (v != NULL && !xml_text(v, n, msg, sizeof(msg))) {
            msg[0] = '\0';
        }
    }
    if ((q->s3->secret_key[0] != '\0' && strstr(msg, q->s3->secret_key) != NULL) ||
        strstr(msg, q->s3->access_key) != NULL) {
        msg[0] = '\0';
    }
    if (err != NULL) {
        err->http_status = st;
        snprintf(err->code, sizeof(err->code), "%s", code);
        snprintf(err->message, sizeof(err->message), "%.200s: %ld%s%s%s%.200s", q->what, st,
                 code[0] ? " " : "", code, msg[0] ? ": " : "", msg);
    }
    return r;
}

static enum db_s3_result
curl_result(struct req *q, CURLcode rc, const char *detail, struct db_s3_error *err)
{
    if (q->sink_stopped) {
        return fail(err, DB_S3_OTHER, "%s: stopped by the sink", q->what);
    }
    if (rc == CURLE_ABORTED_BY_CALLBACK || q->body.read_errno != 0) {
        return fail(err, DB_S3_OTHER, "%s: reading the body: %s", q->what,
                    strerror(q->body.read_errno ? q->body.read_errno : EIO));
    }
    if (rc == CURLE_WRITE_ERROR && q->answer.overflow) {
        return fail(err, DB_S3_OTHER, "%s: the answer is larger than %u bytes", q->what,
                    DB_S3_XML_MAX);
    }
    enum db_s3_result r = DB_S3_OTHER;
    switch (rc) {
    case CURLE_COULDNT_CONNECT:
    case CURLE_COULDNT_RESOLVE_HOST:
    case CURLE_OPERATION_TIMEDOUT:
    case CURLE_SEND_ERROR:
    case CURLE_RECV_ERROR:
    case CURLE_GOT_NOTHING:
    case CURLE_PARTIAL_FILE:
    case CURLE_SSL_CONNECT_ERROR:
        r = DB_S3_UNAVAILABLE;
        break;
    default:
        break;
    }
    return fail(err, r, "%s: %s", q->what, detail[0] ? detail : curl_easy_strerror(rc));
}

/* Sends one request: method on "/BUCKET[/KEY]" + query (already encoded and sorted), with
 * q->body, payload_sha256 as x-amz-content-sha256 and the extra headers. On success the status
 * is 2xx and q->answer holds the XML if want_xml. */
static enum db_s3_result
run(struct req *q, const char *key, const char *query, const char *payload_sha256,
    const char *range, const char *content_type, struct db_s3_error *err)
{
    struct db_s3 *s3 = q->s3;
    enum db_s3_result r = DB_S3_OTHER;
    struct curl_slist *headers = NULL;
    char url[4096], hdr[160], errbuf[CURL_ERROR_SIZE] = "";
    snprintf(url, sizeof(url), "%s/%s", s3->url.endpoint, s3->url.bucket);
    if (key != NULL) {
        if (key[0] == '\0') {
            return fail(err, DB_S3_OTHER, "%s: an empty key", q->what); /* would be the bucket */
        }
        strcat(url, "/");
        if (!uri_encode(url, sizeof(url) - 2048, key, true)) {
            return fail(err, DB_S3_OTHER, "%s: the key is too long", q->what);
        }
    }
    if (query != NULL && query[0] != '\0') {
        if (strlen(url) + strlen(query) + 2 > sizeof(url)) {
            return fail(err, DB_S3_OTHER, "%s: the query is too long", q->what);
        }
        strcat(url, "?");
        strcat(url, query);
    }
    CURL *h = curl_easy_init();
    if (h == NULL) {
        return fail(err, DB_S3_OTHER, "%s: out of memory", q->what);
    }
    q->answer.limit = DB_S3_XML_MAX;
    snprintf(hdr, sizeof(hdr), "x-amz-content-sha256: %s", payload_sha256);
    headers = curl_slist_append(headers, hdr);
    if (range != NULL) {
        headers = curl_slist_append(headers, range);
    }
    if (content_type != NULL) {
        headers = curl_slist_append(headers, content_type);
    }
    if (headers == NULL) {
        curl_easy_cleanup(h);
        return fail(err, DB_S3_OTHER, "%s: out of memory", q->what);
    }
    curl_easy_setopt(h, CURLOPT_URL, url);
    curl_easy_setopt(h, CURLOPT_SHARE, s3->share);
    curl_easy_setopt(h, CURLOPT_NOSIGNAL, 1L);
    curl_easy_setopt(h, CURLOPT_PROTOCOLS_STR, "http,https");
    /* A key is a name, not a path: "a/../b" is that key, not "b". */
    curl_easy_setopt(h, CURLOPT_PATH_AS_IS, 1L);
    curl_easy_setopt(h, CURLOPT_ERRORBUFFER, errbuf);
    curl_easy_setopt(h, CURLOPT_AWS_SIGV4, s3->sigv4);
    curl_easy_setopt(h, CURLOPT_USERNAME, s3->access_key);
    curl_easy_setopt(h, CURLOPT_PASSWORD, s3->secret_key);
    curl_easy_setopt(h, CURLOPT_HTTPHEADER, headers);
    curl_easy_setopt(h, CURLOPT_CONNECTTIMEOUT_MS, s3->opt.connect_timeout_ms);
    curl_easy_setopt(h, CURLOPT_LOW_SPEED_LIMIT, 1L);
    curl_easy_setopt(h, CURLOPT_LOW_SPEED_TIME, s3->opt.stall_timeout_s);
    /* Larger than libcurl's 16 KB/64 KB: fewer callbacks and syscalls on big bodies (what the
     * curl tool does too). */
    curl_easy_setopt(h, CURLOPT_BUFFERSIZE, 256L << 10);
    curl_easy_setopt(h, CURLOPT_UPLOAD_BUFFERSIZE, 256L << 10);
    curl_easy_setopt(h, CURLOPT_WRITEFUNCTION, on_write);
    curl_easy_setopt(h, CURLOPT_WRITEDATA, q);
    curl_easy_setopt(h, CURLOPT_HEADERFUNCTION, on_header);
    curl_easy_setopt(h, CURLOPT_HEADERDATA, q);
    curl_easy_setopt(h, CURLOPT_PRIVATE, q);
    bool has_body = q->body.left > 0 || strcmp(q->method, "PUT") == 0;
    if (strcmp(q->method, "PUT") == 0) {
        curl_easy_setopt(h, CURLOPT_UPLOAD, 1L);
        curl_easy_setopt(h, CURLOPT_READFUNCTION, on_read);
        curl_easy_setopt(h, CURLOPT_READDATA, &q->body);
        curl_easy_setopt(h, CURLOPT_INFILESIZE_LARGE, (curl_off_t)q->body.left);
    } else if (strcmp(q->method, "POST") == 0) {
        curl_easy_setopt(h, CURLOPT_POST, 1L);
        curl_easy_setopt(h, CURLOPT_READFUNCTION, on_read);
        curl_easy_setopt(h, CURLOPT_READDATA, &q->body);
        curl_easy_setopt(h, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)q->body.left);
    } else if (strcmp(q->method, "HEAD") == 0) {
        curl_easy_setopt(h, CURLOPT_NOBODY, 1L);
    } else if (strcmp(q->method, "DELETE") == 0) {
        curl_easy_setopt(h, CURLOPT_CUSTOMREQUEST, "DELETE");
    }
    if (q->want_time) {
        curl_easy_setopt(h, CURLOPT_FILETIME, 1L);
    }
    if (!has_body && q->sink == NULL) {
        curl_easy_setopt(h, CURLOPT_TIMEOUT_MS, s3->opt.request_timeout_ms);
    }
    q->curl = h;
    /* An answer of "unavailable" is tried again after 0.1 s, 0.4 s ... (opt.retries times),
     * unless it is a POST (initiating an upload twice would leave one behind) or the sink has
     * already had bytes (they would come twice). The body is read again from its start. */
    const struct body start = q->body;
    for (int attempt = 0;; attempt++) {
        q->status = 0;
        q->etag[0] = '\0';
        q->content_length = 0;
        q->answer.len = 0;
        q->answer.overflow = false;
        q->body = start;
        errbuf[0] = '\0';
        CURLcode rc = curl_easy_perform(h);
        curl_easy_getinfo(h, CURLINFO_RESPONSE_CODE, &q->status);
        curl_off_t filetime = -1;
        if (q->want_time && curl_easy_getinfo(h, CURLINFO_FILETIME_T, &filetime) == CURLE_OK) {
            q->last_modified = filetime > 0 ? (time_t)filetime : 0;
        }
        if (rc != CURLE_OK && !(rc == CURLE_WRITE_ERROR && q->status >= 300 && !q->sink_stopped &&
                                !q->answer.overflow)) {
            r = curl_result(q, rc, errbuf, err);
        } else if (q->status < 200 || q->status >= 300) {
            r = http_result(q, err);
        } else {
            r = DB_S3_OK;
        }
        if (r != DB_S3_UNAVAILABLE || attempt >= s3->opt.retries || q->delivered > 0 ||
            strcmp(q->method, "POST") == 0) {
            break;
        }
        struct timespec pause = {.tv_nsec = 100000000L};
        for (int i = 0; i < attempt && pause.tv_sec < 2; i++) {
            pause.tv_nsec *= 4;
            pause.tv_sec += pause.tv_nsec / 1000000000L;
            pause.tv_nsec %= 1000000000L;
        }
        nanosleep(&pause, NULL);
    }
    curl_easy_cleanup(h);
    curl_slist_free_all(headers);
    return r;
}

static void
req_init(struct req *q, struct db_s3 *s3, const char *method, const char *key)
{
    memset(q, 0, sizeof(*q));
    q->s3 = s3;
    q->method = method;
    q->body.fd = -1;
    snprintf(q->what, sizeof(q->what), "%s %s%s%.100s", method, s3->url.bucket, key ? "/" : "",
             key ? key : "");
}

/* ---- PUT ----------------------------------------------------------------------------------- */

/* The hex SHA-256 of size bytes of fd from offset. */
static enum db_s3_result
hash_range(int fd, uint64_t offset, uint64_t size, char hex[65], const char *what,
           struct db_s3_error *err)
{
    char *chunk = malloc(READ_CHUNK);
    if (chunk == NULL) {
        return fail(err, DB_S3_OTHER, "%s: out of memory", what);
    }
    struct db_sha256 s;
    db_sha256_init(&s);
    while (size > 0) {
        size_t want = size < READ_CHUNK ? (size_t)size : READ_CHUNK;
        ssize_t got = pread(fd, chunk, want, (off_t)offset);
        if (got < 0 && errno == EINTR) {
            continue;
        }
        if (got <= 0) {
            int e = got < 0 ? errno : EIO;
            free(chunk);
            return fail(err, DB_S3_OTHER, "%s: reading the file: %s", what, strerror(e));
        }
        db_sha256_update(&s, chunk, (size_t)got);
        offset += (uint64_t)got;
        size -= (uint64_t)got;
    }
    free(chunk);
    unsigned char d[32];
    db_sha256_final(&s, d);
    db_sha256_hex(d, hex);
    return DB_S3_OK;
}

static enum db_s3_result
put_single(struct db_s3 *s3, const char *key, int fd, uint64_t size, const char *sha256_hex,
           struct db_s3_error *err)
{
    struct req q;
    req_init(&q, s3, "PUT", key);
    char hex[65];
    enum db_s3_result r = DB_S3_OK;
    if (sha256_hex == NULL) {
        r = hash_range(fd, 0, size, hex, q.what, err);
        sha256_hex = hex;
    }
    if (r == DB_S3_OK) {
        q.body.fd = fd;
        q.body.left = size;
        r = run(&q, key, NULL, sha256_hex, NULL, NULL, err);
    }
    buf_free(&q.answer);
    return r;
}

/* A request with a small XML answer (multipart's initiate and complete). */
static enum db_s3_result
xml_request(struct db_s3 *s3, const char *method, const char *key, const char *query,
            const char *body, struct buf *answer, struct db_s3_error *err)
{
    struct req q;
    req_init(&q, s3, method, key);
    q.want_xml = true;
    char hex[65] = EMPTY_SHA256;
    if (body != NULL) {
        unsigned char d[32];
        db_sha256(body, strlen(body), d);
        db_sha256_hex(d, hex);
        q.body.mem = body;
        q.body.left = strlen(body);
    }
    enum db_s3_result r =
        run(&q, key, query, hex, NULL, body ? "Content-Type: application/xml" : NULL, err);
    if (r == DB_S3_OK) {
        size_t n;
        const char *end = q.answer.data ? q.answer.data + q.answer.len : NULL;
        /* A CompleteMultipartUpload can fail after its 200: the error is in the body. */
        if (end != NULL && xml_find(q.answer.data, end, "Error", &n) != NULL) {
            q.status = 500;
            r = http_result(&q, err);
        }
    }
    if (r == DB_S3_OK) {
        *answer = q.answer;
    } else {
        buf_free(&q.answer);
    }
    return r;
}

static enum db_s3_result
put_multipart(struct db_s3 *s3, const char *key, int fd, uint64_t size, struct db_s3_error *err)
{
    uint64_t part = s3->opt.multipart_part_bytes;
    uint64_t nparts = (size + part - 1) / part;
    if (nparts > MAX_PARTS) {
        part = (size + MAX_PARTS - 1) / MAX_PARTS;
        nparts = (size + part - 1) / part;
    }
    struct buf answer = {0};
    char what[256];
    snprintf(what, sizeof(what), "POST %s/%.100s (multipart)", s3->url.bucket, key);
    enum db_s3_result r = xml_request(s3, "POST", key, "uploads=", NULL, &answer, err);
    if (r != DB_S3_OK) {
        return r;
    }
    char upload_id[512], enc_id[1600] = "";
    size_t n;
    const char *v =
        answer.data ? xml_find(answer.data, answer.data + answer.len, "UploadId", &n) : NULL;
    if (v == NULL || !xml_text(v, n, upload_id, sizeof(upload_id)) ||
        !uri_encode(enc_id, sizeof(enc_id), upload_id, false)) {
        buf_free(&answer);
        return fail(err, DB_S3_OTHER, "%s: no UploadId in the answer", what);
    }
    buf_free(&answer);

    /* The completion document, built as the parts go: ~90 bytes a part. */
    struct buf doc = {.limit = (size_t)nparts * 200 + 256};
    bool ok = buf_append(&doc, "<CompleteMultipartUpload>", 25);
    char query[2048];
    for (uint64_t i = 0; i < nparts && r == DB_S3_OK && ok; i++) {
        uint64_t off = i * part, len = size - off < part ? size - off : part;
        struct req q;
        req_init(&q, s3, "PUT", key);
        snprintf(q.what, sizeof(q.what), "PUT %s/%.100s (part %" PRIu64 ")", s3->url.bucket, key,
                 i + 1);
        char hex[65];
        r = hash_range(fd, off, len, hex, q.what, err);
        if (r == DB_S3_OK) {
            /* Sorted: partNumber before uploadId. */
            snprintf(query, sizeof(query), "partNumber=%" PRIu64 "&uploadId=%s", i + 1, enc_id);
            q.body.fd = fd;
            q.body.offset = off;
            q.body.left = len;
            r = run(&q, key, query, hex, NULL, NULL, err);
        }
        if (r == DB_S3_OK && q.etag[0] == '\0') {
            r = fail(err, DB_S3_OTHER, "%s: no ETag in the answer", q.what);
        }
        if (r == DB_S3_OK) {
            char piece[DB_S3_ETAG_MAX + 96];
            /* ETags are quoted hex (no '<' or '&'), as S3 wants them back. */
            int pl = snprintf(piece, sizeof(piece),
                              "<Part><PartNumber>%" PRIu64 "</PartNumber><ETag>%s</ETag></Part>",
                              i + 1, q.etag);
            ok = buf_append(&doc, piece, (size_t)pl);
        }
        buf_free(&q.answer);
    }
    ok = ok && buf_append(&doc, "</CompleteMultipartUpload>", 26);
    if (r == DB_S3_OK && !ok) {
        r = fail(err, DB_S3_OTHER, "%s: out of memory", what);
    }
    if (r == DB_S3_OK) {
        snprintf(query, sizeof(query), "uploadId=%s", enc_id);
        r = xml_request(s3, "POST", key, query, doc.data, &answer, err);
        buf_free(&answer);
    }
    buf_free(&doc);
    if (r != DB_S3_OK) {
        /* Abort, so that the parts do not linger (and cost); its own failure is not the news. */
        struct req q;
        req_init(&q, s3, "DELETE", key);
        snprintf(query, sizeof(query), "uploadId=%s", enc_id);
        (void)run(&q, key, query, EMPTY_SHA256, NULL, NULL, NULL);
        buf_free(&q.answer);
    }
    return r;
}

enum db_s3_result
db_s3_put_fd(struct db_s3 *s3, const char *key, int fd, uint64_t size, const char *sha256_hex,
             struct db_s3_error *err)
{
    err_clear(err);
    if (key == NULL || key[0] == '\0') {
        return fail(err, DB_S3_OTHER, "PUT: an empty key");
    }
    if (size > s3->opt.multipart_threshold) {
        return put_multipart(s3, key, fd, size, err);
    }
    return put_single(s3, key, fd, size, sha256_hex, err);
}

/* ---- GET, HEAD, DELETE --------------------------------------------------------------------- */

enum db_s3_result
db_s3_get(struct db_s3 *s3, const char *key, uint64_t offset, uint64_t length, db_s3_sink sink,
          void *ctx, struct db_s3_error *err)
{
    err_clear(err);
    struct req q;
    req_init(&q, s3, "GET", key);
    q.sink = sink;
    q.sink_ctx = ctx;
    char range[96];
    bool ranged = offset > 0 || length > 0;
    if (length > 0) {
        snprintf(range, sizeof(range), "Range: bytes=%" PRIu64 "-%" PRIu64, offset,
                 offset + length - 1);
    } else {
        snprintf(range, sizeof(range), "Range: bytes=%" PRIu64 "-", offset);
    }
    enum db_s3_result r = run(&q, key, NULL, EMPTY_SHA256, ranged ? range : NULL, NULL, err);
    buf_free(&q.answer);
    return r;
}

enum db_s3_result
db_s3_head(struct db_s3 *s3, const char *key, uint64_t *size, char etag[DB_S3_ETAG_MAX],
           struct db_s3_error *err)
{
    return db_s3_stat(s3, key, size, etag, NULL, err);
}

enum db_s3_result
db_s3_stat(struct db_s3 *s3, const char *key, uint64_t *size, char etag[DB_S3_ETAG_MAX],
           time_t *last_modified, struct db_s3_error *err)
{
    err_clear(err);
    struct req q;
    req_init(&q, s3, "HEAD", key);
    q.want_time = last_modified != NULL;
    enum db_s3_result r = run(&q, key, NULL, EMPTY_SHA256, NULL, NULL, err);
    buf_free(&q.answer);
    if (r != DB_S3_OK) {
        return r;
    }
    if (size != NULL) {
        *size = q.content_length;
    }
    if (etag != NULL) {
        snprintf(etag, DB_S3_ETAG_MAX, "%s", q.etag);
    }
    if (last_modified != NULL) {
        *last_modified = q.last_modified;
    }
    return r;
}

enum db_s3_result
db_s3_delete(struct db_s3 *s3, const char *key, struct db_s3_error *err)
{
    err_clear(err);
    struct req q;
    req_init(&q, s3, "DELETE", key);
    enum db_s3_result r = run(&q, key, NULL, EMPTY_SHA256, NULL, NULL, err);
    buf_free(&q.answer);
    return r;
}

/* ---- ListObjectsV2 ------------------------------------------------------------------------- */

/* "2026-12-15T19:52:00.000Z" as UTC seconds; 0 when malformed. */
static time_t
iso8601_utc(const char *s)
{
    struct tm tm;
    memset(&tm, 0, sizeof(tm));
    if (sscanf(s, "%4d-%2d-%2dT%2d:%2d:%2d", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour,
               &tm.tm_min, &tm.tm_sec) != 6) {
        return 0;
    }
    tm.tm_year -= 1900;
    tm.tm_mon -= 1;
    return timegm(&tm);
}

/* Hands every <Contents> of one page to fn; *stop when fn asked to. */
static enum db_s3_result
list_page(const char *xml, size_t len, db_s3_list_fn fn, void *ctx, bool *stop, const char *what,
          struct db_s3_error *err)
{
    const char *end = xml + len, *p = xml;
    char key[1100], etag[DB_S3_ETAG_MAX], num[32], when[40];
    size_t n;
    const char *c;
    while (!*stop && (c = xml_find(p, end, "Contents", &n)) != NULL) {
        const char *ce = c + n, *v;
        size_t vl;
        struct db_s3_object o = {.key = key, .etag = etag};
        v = xml_find(c, ce, "Key", &vl);
        if (v == NULL || !xml_text(v, vl, key, sizeof(key))) {
            return fail(err, DB_S3_OTHER, "%s: a <Contents> without a readable <Key>", what);
        }
        v = xml_find(c, ce, "Size", &vl);
        if (v == NULL || !xml_text(v, vl, num, sizeof(num))) {
            return fail(err, DB_S3_OTHER, "%s: a <Contents> without <Size>", what);
        }
        o.size = strtoull(num, NULL, 10);
        v = xml_find(c, ce, "ETag", &vl);
        if (v == NULL || !xml_text(v, vl, etag, sizeof(etag))) {
            etag[0] = '\0';
        }
        v = xml_find(c, ce, "LastModified", &vl);
        if (v != NULL && xml_text(v, vl, when, sizeof(when))) {
            o.last_modified = iso8601_utc(when);
        }
        *stop = fn(ctx, &o) != 0;
        p = ce;
    }
    return DB_S3_OK;
}

enum db_s3_result
db_s3_list(struct db_s3 *s3, const char *prefix, unsigned page_keys, db_s3_list_fn fn, void *ctx,
           struct db_s3_error *err)
{
    err_clear(err);
    char token[1024] = "", what[256];
    snprintf(what, sizeof(what), "GET %s?list-type=2&prefix=%.100s", s3->url.bucket,
             prefix ? prefix : "");
    bool stop = false;
    enum db_s3_result r = DB_S3_OK;
    while (!stop && r == DB_S3_OK) {
        /* Sorted by name: continuation-token, list-type, max-keys, prefix. */
        char query[4096] = "";
        bool ok = true;
        if (token[0] != '\0') {
            strcat(query, "continuation-token=");
            ok = uri_encode(query, sizeof(query), token, false);
            strcat(query, "&");
        }
        strcat(query, "list-type=2");
        if (page_keys > 0) {
            snprintf(query + strlen(query), sizeof(query) - strlen(query), "&max-keys=%u",
                     page_keys);
        }
        strcat(query, "&prefix=");
        ok = ok && uri_encode(query, sizeof(query), prefix ? prefix : "", false);
        if (!ok) {
            return fail(err, DB_S3_OTHER, "%s: the prefix is too long", what);
        }
        struct req q;
        req_init(&q, s3, "GET", NULL);
        snprintf(q.what, sizeof(q.what), "%s", what);
        q.want_xml = true;
        r = run(&q, NULL, query, EMPTY_SHA256, NULL, NULL, err);
        if (r == DB_S3_OK && q.answer.data == NULL) {
            r = fail(err, DB_S3_OTHER, "%s: an empty answer", what);
        }
        if (r == DB_S3_OK) {
            r = list_page(q.answer.data, q.answer.len, fn, ctx, &stop, what, err);
        }
        if (r == DB_S3_OK && !stop) {
            const char *end = q.answer.data + q.answer.len, *v;
            size_t n;
            char truncated[8] = "";
            v = xml_find(q.answer.data, end, "IsTruncated", &n);
            if (v != NULL && !xml_text(v, n, truncated, sizeof(truncated))) {
                truncated[0] = '\0';
            }
            if (strcmp(truncated, "true") != 0) {
                stop = true;
            } else if ((v = xml_find(q.answer.data, end, "NextContinuationToken", &n)) == NULL ||
                       !xml_text(v, n, token, sizeof(token)) || token[0] == '\0') {
                r = fail(err, DB_S3_OTHER, "%s: truncated without a NextContinuationToken", what);
            }
        }
        buf_free(&q.answer);
    }
    return r;
}
