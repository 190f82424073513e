/*
 * db_s3: a small client for an S3-compatible object store (AWS S3, Ceph RGW, MinIO ...), the
 * groundwork of the S3 blob store: PUT of a file (multipart above a threshold), streamed GET with
 * an optional byte range, HEAD, DELETE and ListObjectsV2, over libcurl with CURLOPT_AWS_SIGV4.
 * Path-style URLs (ENDPOINT/BUCKET/KEY), so any endpoint works without DNS for the bucket.
 *
 * Credentials come from IDMATD_S3_ACCESS_KEY and IDMATD_S3_SECRET_KEY when the handle is opened,
 * never from the URL; they appear in no message this module writes (struct db_s3_error says what
 * failed, with S3's error Code, never a key).
 *
 * Bounded memory: bodies go from a file descriptor to the socket and from the socket to a sink,
 * never whole into memory; the only responses held are small XML documents, each capped
 * (DB_S3_XML_MAX). Every request has a connect timeout and a stall timeout (no byte for
 * stall_timeout_s ends it with DB_S3_UNAVAILABLE); requests without a body also a total one.
 * An unavailable answer (no answer, 5xx) is tried again, `retries` times, after 0.1 s, 0.4 s,
 * 1.6 s, except a POST and a GET whose sink already had bytes; so the worst case of a call is
 * (retries + 1) times its timeouts.
 *
 * Thread-safe: one struct db_s3 may be used by any number of threads at once; every call makes
 * its own libcurl easy handle, and the handles share a connection cache (keep-alive).
 * curl_global_init() is the caller's (once, before threads: idmatd's main does it).
 */
#ifndef DB_S3_H
#define DB_S3_H

#include <stdint.h>
#include <sys/types.h>
#include <time.h>

/* What went wrong, in the terms a caller acts on. */
enum db_s3_result {
    DB_S3_OK = 0,
    DB_S3_NOT_FOUND,   /* 404: NoSuchKey, NoSuchBucket, NoSuchUpload */
    DB_S3_DENIED,      /* 401/403: AccessDenied, SignatureDoesNotMatch, InvalidAccessKeyId ... */
    DB_S3_UNAVAILABLE, /* no answer (refused, timeout, reset) or 5xx: worth retrying later */
    DB_S3_OTHER,       /* anything else: a bad request, a bad URL, a local read error, no memory */
};

#define DB_S3_XML_MAX (4u << 20) /* cap of any XML answer we read (a list page is < 1.1 MB) */
#define DB_S3_ETAG_MAX 128

/* The detail of a failure, for a log line or a start-up message. Plain storage the caller
 * owns; every function that takes one fills it on failure and clears it on success. */
struct db_s3_error {
    long http_status;  /* 0 when there was no HTTP answer */
    char code[64];     /* S3's <Code> ("NoSuchKey", "SignatureDoesNotMatch"), or "" */
    char message[512]; /* "PUT idmat/ab12: 403 SignatureDoesNotMatch: ..." (no credentials) */
};

/* Settings besides the URL. db_s3_options_default() fills the defaults in brackets. */
struct db_s3_options {
    long connect_timeout_ms;       /* TCP (and TLS) connect [5000] */
    long stall_timeout_s;          /* no byte moving for this long ends a request [30] */
    long request_timeout_ms;       /* total, for requests without a body [30000] */
    int retries;                   /* more attempts after an "unavailable" answer [2] */
    uint64_t multipart_threshold;  /* db_s3_put_fd() above this size uses multipart [32 MiB] */
    uint64_t multipart_part_bytes; /* part size; S3's minimum is 5 MiB [16 MiB] */
};

void db_s3_options_default(struct db_s3_options *o);

/* What `s3://BUCKET?endpoint=URL&region=R` says. Values are percent-decoded; endpoint is
 * http:// or https:// without a trailing '/'; region defaults to us-east-1. */
struct db_s3_url {
    char bucket[64];
    char endpoint[512];
    char region[64];
};

/* Parses url into *out. DB_S3_OTHER with err->message naming what is wrong (an unknown
 * parameter, a bucket name S3 refuses, no endpoint ...). */
enum db_s3_result db_s3_url_parse(const char *url, struct db_s3_url *out, struct db_s3_error *err);

struct db_s3;

/* Opens a handle on the bucket that url names, with the credentials of the environment and
 * options (NULL: the defaults). No request is made (db_s3_head() of any key checks the
 * credentials). *out is freed with db_s3_free(). DB_S3_OTHER for a bad URL, missing
 * credentials or no memory. */
enum db_s3_result db_s3_open(const char *url, const struct db_s3_options *options,
                             struct db_s3 **out, struct db_s3_error *err);

/* Frees the handle (and wipes the secret from memory); sets *s3 to NULL. NULL is fine. */
void db_s3_free(struct db_s3 **s3);

/* Stores size bytes of fd, from its offset 0 (read with pread: the file offset is not used), as
 * key. sha256_hex is the hex SHA-256 of those bytes when the caller has it (the blob store
 * hashes as bytes arrive), else NULL and it is computed here (one more read of the file). The
 * store checks the hash: bytes that changed under us are refused, not stored. Above
 * multipart_threshold: a multipart upload (every part hashed for its own signature), aborted on
 * failure. */
enum db_s3_result db_s3_put_fd(struct db_s3 *s3, const char *key, int fd, uint64_t size,
                               const char *sha256_hex, struct db_s3_error *err);

/* Receives a GET's body in order, in pieces of any size. Returns 0 to go on, anything else to
 * stop (db_s3_get() then returns DB_S3_OTHER with "stopped by the sink"). */
typedef int (*db_s3_sink)(void *ctx, const void *data, size_t len);

/* Streams key's bytes [offset, offset + length) to sink; length 0: to the end. Only the bytes
 * of a 200/206 answer reach the sink. A range past the end is DB_S3_OTHER (InvalidRange). */
enum db_s3_result db_s3_get(struct db_s3 *s3, const char *key, uint64_t offset, uint64_t length,
                            db_s3_sink sink, void *ctx, struct db_s3_error *err);

/* The size and ETag (with its quotes, as S3 sends it) of key; either output may be NULL. */
enum db_s3_result db_s3_head(struct db_s3 *s3, const char *key, uint64_t *size,
                             char etag[DB_S3_ETAG_MAX], struct db_s3_error *err);

/* db_s3_head and the object's Last-Modified (UTC seconds; 0 when the answer had none) into
 * *last_modified (may be NULL). */
enum db_s3_result db_s3_stat(struct db_s3 *s3, const char *key, uint64_t *size,
                             char etag[DB_S3_ETAG_MAX], time_t *last_modified,
                             struct db_s3_error *err);

/* Deletes key. S3 answers success for a key that does not exist, and so does this. */
enum db_s3_result db_s3_delete(struct db_s3 *s3, const char *key, struct db_s3_error *err);

/* One object of a listing; the strings are valid during the callback only. */
struct db_s3_object {
    const char *key;
    uint64_t size;
    time_t last_modified; /* UTC */
    const char *etag;
};

/* Receives each object of a listing. Returns 0 to go on, anything else to stop the listing
 * (db_s3_list() then returns DB_S3_OK). */
typedef int (*db_s3_list_fn)(void *ctx, const struct db_s3_object *object);

/* Lists the keys that start with prefix ("" or NULL: all), in S3's order (UTF-8 binary), page by
 * page (page_keys per request, 0: S3's default of 1000) following the continuation token, each
 * page parsed and handed to fn before the next is asked for. */
enum db_s3_result db_s3_list(struct db_s3 *s3, const char *prefix, unsigned page_keys,
                             db_s3_list_fn fn, void *ctx, struct db_s3_error *err);

/* "ok", "not found", "denied", "unavailable", "other". */
const char *db_s3_result_name(enum db_s3_result r);

#endif
