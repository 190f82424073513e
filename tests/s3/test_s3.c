/*
 * test_s3: the S3 client (db/db_s3.h) against a real S3 server, the Ceph RGW that
 * scripts/test-s3.sh starts (label s3; the fixture s3_server). Every object is written from a
 * file and read back, and the bytes compared by SHA-256; RGW checks signatures and payload
 * hashes for real, so a test that passes here signed correctly.
 */
#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <netinet/in.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cmocka.h>
#include <curl/curl.h>

#include "db_s3.h"
#include "db_sha256.h"
#include "env_file.h"
#include "noise.h"

static char g_url[1024];
static char g_run[32]; /* a prefix of this run's keys: runs never see each other's */

/* ---- helpers ------------------------------------------------------------------------------- */

/* A temporary file of size pseudo-random bytes (seeded); its hex SHA-256 in hex. */
static int
temp_file(uint64_t size, unsigned seed, char hex[65])
{
    char path[] = "/tmp/test_s3.XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    unlink(path);
    struct db_sha256 s;
    db_sha256_init(&s);
    unsigned char chunk[1 << 16]; /* not static: threads make files at once */
    uint32_t x = seed * 2654435761u + 1;
    for (uint64_t done = 0; done < size;) {
        size_t n = size - done < sizeof(chunk) ? (size_t)(size - done) : sizeof(chunk);
        noise_fill(&x, chunk, n);
        assert_int_equal(write(fd, chunk, n), (ssize_t)n);
        db_sha256_update(&s, chunk, n);
        done += n;
    }
    unsigned char d[32];
    db_sha256_final(&s, d);
    db_sha256_hex(d, hex);
    return fd;
}

/* A sink that hashes what it gets and keeps the first bytes. */
struct hashing_sink {
    struct db_sha256 hash;
    uint64_t bytes;
    unsigned char head[8192];
    uint64_t stop_after; /* 0: never stop */
};

static int
hash_sink(void *ctx, const void *data, size_t len)
{
    struct hashing_sink *h = ctx;
    if (h->bytes < sizeof(h->head)) {
        size_t k = sizeof(h->head) - h->bytes < len ? sizeof(h->head) - (size_t)h->bytes : len;
        memcpy(h->head + h->bytes, data, k);
    }
    db_sha256_update(&h->hash, data, len);
    h->bytes += len;
    return h->stop_after > 0 && h->bytes >= h->stop_after;
}

static void
sink_init(struct hashing_sink *h)
{
    memset(h, 0, sizeof(*h));
    db_sha256_init(&h->hash);
}

static void
sink_hex(struct hashing_sink *h, char hex[65])
{
    unsigned char d[32];
    db_sha256_final(&h->hash, d);
    db_sha256_hex(d, hex);
}

static struct db_s3 *
open_s3(uint64_t threshold)
{
    struct db_s3_options o;
    db_s3_options_default(&o);
    o.multipart_threshold = threshold;
    o.multipart_part_bytes = 5u << 20;
    struct db_s3 *s3 = NULL;
    struct db_s3_error err;
    enum db_s3_result r = db_s3_open(g_url, &o, &s3, &err);
    if (r != DB_S3_OK) {
        fail_msg("db_s3_open: %s", err.message);
    }
    return s3;
}

static void
key_of(char *out, size_t cap, const char *name)
{
    snprintf(out, cap, "%s/%s", g_run, name);
}

static void
expect_ok(enum db_s3_result r, const struct db_s3_error *err)
{
    if (r != DB_S3_OK) {
        fail_msg("%s: %s", db_s3_result_name(r), err->message);
    }
}

static long
vm_hwm_kb(void)
{
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long kb = -1;
    while (f != NULL && fgets(line, sizeof(line), f) != NULL) {
        if (sscanf(line, "VmHWM: %ld kB", &kb) == 1) {
            break;
        }
    }
    if (f != NULL) {
        fclose(f);
    }
    return kb;
}

/* An object's handle, key, file and hash: what most tests start from. */
struct obj {
    struct db_s3 *s3;
    struct db_s3_error err;
    char key[256];
    char hex[65];
    int fd;
};

static void
obj_open(struct obj *o, uint64_t threshold, const char *name, uint64_t size, unsigned seed)
{
    memset(o, 0, sizeof(*o));
    o->s3 = open_s3(threshold);
    key_of(o->key, sizeof(o->key), name);
    o->fd = temp_file(size, seed, o->hex);
}

static void
obj_close(struct obj *o)
{
    close(o->fd);
    db_s3_free(&o->s3);
    assert_null(o->s3);
}

/* ---- tests --------------------------------------------------------------------------------- */

/* PUT, HEAD, GET (whole, a range inside, a range to the end), DELETE, then it is gone. */
static void
test_put_get_range_head_delete(void **state)
{
    char got[65];
    const uint64_t size = 1000003;
    struct obj o;
    obj_open(&o, 32u << 20, "small object+with spaces&odd=chars", size, 1);
    expect_ok(db_s3_put_fd(o.s3, o.key, o.fd, size, NULL, &o.err), &o.err);

    uint64_t hsize = 0;
    char etag[DB_S3_ETAG_MAX] = "";
    expect_ok(db_s3_head(o.s3, o.key, &hsize, etag, &o.err), &o.err);
    assert_int_equal(hsize, size);
    assert_true(strlen(etag) > 2 && etag[0] == '"');

    struct hashing_sink h;
    sink_init(&h);
    expect_ok(db_s3_get(o.s3, o.key, 0, 0, hash_sink, &h, &o.err), &o.err);
    assert_int_equal(h.bytes, size);
    sink_hex(&h, got);
    assert_string_equal(got, o.hex);

    /* A range inside: exactly those bytes. */
    unsigned char want[5000];
    assert_int_equal(pread(o.fd, want, sizeof(want), 123456), (ssize_t)sizeof(want));
    sink_init(&h);
    expect_ok(db_s3_get(o.s3, o.key, 123456, sizeof(want), hash_sink, &h, &o.err), &o.err);
    assert_int_equal(h.bytes, sizeof(want));
    assert_memory_equal(h.head, want, sizeof(want));

    /* From an offset to the end. */
    assert_int_equal(pread(o.fd, want, 10, (off_t)size - 10), 10);
    sink_init(&h);
    expect_ok(db_s3_get(o.s3, o.key, size - 10, 0, hash_sink, &h, &o.err), &o.err);
    assert_int_equal(h.bytes, 10);
    assert_memory_equal(h.head, want, 10);

    /* A range past the end is refused, and the sink gets nothing. */
    sink_init(&h);
    assert_int_equal(db_s3_get(o.s3, o.key, size + 100, 0, hash_sink, &h, &o.err), DB_S3_OTHER);
    assert_int_equal(o.err.http_status, 416);
    assert_string_equal(o.err.code, "InvalidRange");
    assert_int_equal(h.bytes, 0);

    expect_ok(db_s3_delete(o.s3, o.key, &o.err), &o.err);
    assert_int_equal(db_s3_head(o.s3, o.key, &hsize, NULL, &o.err), DB_S3_NOT_FOUND);
    assert_int_equal(o.err.http_status, 404);
    obj_close(&o);
}

/* The empty object exists, with size 0. */
static void
test_empty_object(void **state)
{
    struct obj o;
    obj_open(&o, 32u << 20, "empty", 0, 2);
    expect_ok(db_s3_put_fd(o.s3, o.key, o.fd, 0, o.hex, &o.err), &o.err);
    uint64_t hsize = 99;
    expect_ok(db_s3_head(o.s3, o.key, &hsize, NULL, &o.err), &o.err);
    assert_int_equal(hsize, 0);
    struct hashing_sink h;
    sink_init(&h);
    expect_ok(db_s3_get(o.s3, o.key, 0, 0, hash_sink, &h, &o.err), &o.err);
    assert_int_equal(h.bytes, 0);
    expect_ok(db_s3_delete(o.s3, o.key, &o.err), &o.err);
    obj_close(&o);
}

/* The caller's hash is what the store checks: bytes that do not match it are not stored. */
static void
test_wrong_hash_is_refused(void **state)
{
    struct obj o;
    obj_open(&o, 32u << 20, "wrong-hash", 4096, 3);
    o.hex[0] = o.hex[0] == '0' ? '1' : '0';
    assert_int_equal(db_s3_put_fd(o.s3, o.key, o.fd, 4096, o.hex, &o.err), DB_S3_OTHER);
    assert_int_equal(o.err.http_status, 400);
    assert_string_equal(o.err.code, "XAmzContentSHA256Mismatch");
    assert_int_equal(db_s3_head(o.s3, o.key, NULL, NULL, &o.err), DB_S3_NOT_FOUND);
    obj_close(&o);
}

/* Above the threshold: a multipart upload (S3's ETag says how many parts), the bytes read back
 * equal, and the client's memory does not grow with the object. */
static void
test_multipart(void **state)
{
    char got[65];
    const uint64_t size = (13u << 20) + 12345; /* 5 MiB + 5 MiB + the rest */
    struct obj o;
    obj_open(&o, 6u << 20, "multipart", size, 4);
    long hwm_before = vm_hwm_kb();
    expect_ok(db_s3_put_fd(o.s3, o.key, o.fd, size, NULL, &o.err), &o.err);

    uint64_t hsize = 0;
    char etag[DB_S3_ETAG_MAX] = "";
    expect_ok(db_s3_head(o.s3, o.key, &hsize, etag, &o.err), &o.err);
    assert_int_equal(hsize, size);
    assert_non_null(strstr(etag, "-3\""));

    struct hashing_sink h;
    sink_init(&h);
    expect_ok(db_s3_get(o.s3, o.key, 0, 0, hash_sink, &h, &o.err), &o.err);
    assert_int_equal(h.bytes, size);
    sink_hex(&h, got);
    assert_string_equal(got, o.hex);
    long hwm_after = vm_hwm_kb();
    assert_true(hwm_before > 0);
    assert_true(hwm_after - hwm_before < 8 * 1024); /* a 13 MiB object, streamed both ways */

    /* Across the boundary of the first two parts. */
    unsigned char want[4096];
    assert_int_equal(pread(o.fd, want, sizeof(want), (5u << 20) - 2048), (ssize_t)sizeof(want));
    sink_init(&h);
    expect_ok(db_s3_get(o.s3, o.key, (5u << 20) - 2048, sizeof(want), hash_sink, &h, &o.err),
              &o.err);
    assert_int_equal(h.bytes, sizeof(want));
    assert_memory_equal(h.head, want, sizeof(want));

    expect_ok(db_s3_delete(o.s3, o.key, &o.err), &o.err);
    obj_close(&o);
}

/* A key that is not there: not found, with S3's code kept for the message. */
static void
test_missing_key(void **state)
{
    struct db_s3 *s3 = open_s3(32u << 20);
    struct db_s3_error err;
    char key[256];
    key_of(key, sizeof(key), "never-written");
    struct hashing_sink h;
    sink_init(&h);
    assert_int_equal(db_s3_get(s3, key, 0, 0, hash_sink, &h, &err), DB_S3_NOT_FOUND);
    assert_string_equal(err.code, "NoSuchKey");
    assert_non_null(strstr(err.message, "NoSuchKey"));
    assert_non_null(strstr(err.message, "never-written"));
    assert_int_equal(h.bytes, 0);
    assert_int_equal(db_s3_head(s3, key, NULL, NULL, &err), DB_S3_NOT_FOUND);
    db_s3_free(&s3);
}

struct listing {
    char keys[64][128];
    uint64_t sizes[64];
    time_t modified[64];
    int n;
    int stop_at; /* 0: never */
};

static int
collect(void *ctx, const struct db_s3_object *o)
{
    struct listing *l = ctx;
    if (l->n < 64) {
        snprintf(l->keys[l->n], sizeof(l->keys[0]), "%s", o->key);
        l->sizes[l->n] = o->size;
        l->modified[l->n] = o->last_modified;
    }
    l->n++;
    return l->stop_at > 0 && l->n >= l->stop_at;
}

/* More keys than a page: every key under the prefix once, in order, and none outside it; the
 * prefix and the keys have characters that must be encoded (space, '+', '&', '='). */
static void
test_list_with_continuation(void **state)
{
    struct db_s3 *s3 = open_s3(32u << 20);
    struct db_s3_error err;
    char hex[65], key[256], prefix[128];
    snprintf(prefix, sizeof(prefix), "%s/list dir+&=/", g_run);
    enum { N = 23 };
    int fd = temp_file(100, 5, hex);
    for (int i = 0; i < N; i++) {
        snprintf(key, sizeof(key), "%sk%02d", prefix, i);
        expect_ok(db_s3_put_fd(s3, key, fd, (uint64_t)i * 3, NULL, &err), &err);
    }
    /* Outside the prefix (a sibling that shares its first characters). */
    snprintf(key, sizeof(key), "%s/list dir+&=", g_run);
    expect_ok(db_s3_put_fd(s3, key, fd, 1, NULL, &err), &err);

    struct listing *l = calloc(1, sizeof(*l));
    time_t before = time(NULL) - 600;
    expect_ok(db_s3_list(s3, prefix, 5, collect, l, &err), &err);
    assert_int_equal(l->n, N);
    for (int i = 0; i < N; i++) {
        snprintf(key, sizeof(key), "%sk%02d", prefix, i);
        assert_string_equal(l->keys[i], key);
        assert_int_equal(l->sizes[i], (uint64_t)i * 3);
        assert_true(l->modified[i] > before && l->modified[i] < before + 1200);
    }

    /* The callback can stop the listing. */
    memset(l, 0, sizeof(*l));
    l->stop_at = 7;
    expect_ok(db_s3_list(s3, prefix, 5, collect, l, &err), &err);
    assert_int_equal(l->n, 7);

    /* A prefix nothing has. */
    memset(l, 0, sizeof(*l));
    snprintf(key, sizeof(key), "%s/nothing-here/", g_run);
    expect_ok(db_s3_list(s3, key, 0, collect, l, &err), &err);
    assert_int_equal(l->n, 0);

    for (int i = 0; i < N; i++) {
        snprintf(key, sizeof(key), "%sk%02d", prefix, i);
        expect_ok(db_s3_delete(s3, key, &err), &err);
    }
    snprintf(key, sizeof(key), "%s/list dir+&=", g_run);
    expect_ok(db_s3_delete(s3, key, &err), &err);
    free(l);
    close(fd);
    db_s3_free(&s3);
}

/* Keys with path-like segments are names: "a/../b" is its own object, not "b"; an empty key is
 * refused (it would name the bucket). */
static void
test_odd_keys(void **state)
{
    struct obj o;
    obj_open(&o, 32u << 20, "x", 1000, 9);
    static const char *names[] = {"dots/../b", "dots/./c", "double//slash", "trailing/",
                                  "ümlaut €"};
    char key[256];
    for (size_t i = 0; i < sizeof(names) / sizeof(names[0]); i++) {
        key_of(key, sizeof(key), names[i]);
        expect_ok(db_s3_put_fd(o.s3, key, o.fd, 100 + i, NULL, &o.err), &o.err);
    }
    struct listing *l = calloc(1, sizeof(*l));
    char prefix[64];
    snprintf(prefix, sizeof(prefix), "%s/", g_run);
    expect_ok(db_s3_list(o.s3, prefix, 0, collect, l, &o.err), &o.err);
    for (size_t i = 0; i < sizeof(names) / sizeof(names[0]); i++) {
        key_of(key, sizeof(key), names[i]);
        uint64_t size = 0;
        expect_ok(db_s3_head(o.s3, key, &size, NULL, &o.err), &o.err);
        assert_int_equal(size, 100 + i);
        bool listed = false;
        for (int k = 0; k < l->n && k < 64; k++) {
            listed = listed || (strcmp(l->keys[k], key) == 0 && l->sizes[k] == 100 + i);
        }
        if (!listed) {
            fail_msg("%s: not in the listing", key);
        }
        expect_ok(db_s3_delete(o.s3, key, &o.err), &o.err);
    }
    free(l);
    struct hashing_sink h;
    sink_init(&h);
    assert_int_equal(db_s3_get(o.s3, "", 0, 0, hash_sink, &h, &o.err), DB_S3_OTHER);
    assert_non_null(strstr(o.err.message, "empty key"));
    assert_int_equal(h.bytes, 0);
    assert_int_equal(db_s3_head(o.s3, "", NULL, NULL, &o.err), DB_S3_OTHER);
    assert_int_equal(db_s3_delete(o.s3, "", &o.err), DB_S3_OTHER);
    assert_int_equal(db_s3_put_fd(o.s3, "", o.fd, 10, NULL, &o.err), DB_S3_OTHER);
    obj_close(&o);
}

/* A sink that stops ends the GET with a clear error, not a hang. */
static void
test_sink_stops(void **state)
{
    struct obj o;
    obj_open(&o, 32u << 20, "stopped", 2u << 20, 6);
    expect_ok(db_s3_put_fd(o.s3, o.key, o.fd, 2u << 20, o.hex, &o.err), &o.err);
    struct hashing_sink h;
    sink_init(&h);
    h.stop_after = 1;
    assert_int_equal(db_s3_get(o.s3, o.key, 0, 0, hash_sink, &h, &o.err), DB_S3_OTHER);
    assert_non_null(strstr(o.err.message, "stopped by the sink"));
    assert_true(h.bytes < (2u << 20));
    expect_ok(db_s3_delete(o.s3, o.key, &o.err), &o.err);
    obj_close(&o);
}

/* No credential in a message, whatever failed. */
static void
assert_no_credentials(const struct db_s3_error *err, const char *secret)
{
    assert_null(strstr(err->message, secret));
    assert_null(strstr(err->message, getenv("IDMATD_S3_ACCESS_KEY")));
    assert_null(strstr(err->code, secret));
}

/* A wrong secret: every request is denied with SignatureDoesNotMatch; the message says so and
 * holds neither key. */
static void
test_wrong_secret(void **state)
{
    char good[256];
    snprintf(good, sizeof(good), "%s", getenv("IDMATD_S3_SECRET_KEY"));
    const char *wrong = "Wr0ngSecretWr0ngSecretWr0ngSecret";
    setenv("IDMATD_S3_SECRET_KEY", wrong, 1);
    struct db_s3 *s3 = open_s3(32u << 20);
    setenv("IDMATD_S3_SECRET_KEY", good, 1);
    struct db_s3_error err;
    char key[256], hex[65];
    key_of(key, sizeof(key), "denied");
    int fd = temp_file(1000, 7, hex);

    assert_int_equal(db_s3_put_fd(s3, key, fd, 1000, hex, &err), DB_S3_DENIED);
    assert_int_equal(err.http_status, 403);
    assert_string_equal(err.code, "SignatureDoesNotMatch");
    assert_non_null(strstr(err.message, "SignatureDoesNotMatch"));
    assert_no_credentials(&err, wrong);
    assert_no_credentials(&err, good);

    struct listing *l = calloc(1, sizeof(*l));
    assert_int_equal(db_s3_list(s3, g_run, 0, collect, l, &err), DB_S3_DENIED);
    assert_string_equal(err.code, "SignatureDoesNotMatch");
    assert_no_credentials(&err, wrong);
    assert_int_equal(l->n, 0);
    free(l);
    assert_int_equal(db_s3_head(s3, key, NULL, NULL, &err), DB_S3_DENIED);
    assert_no_credentials(&err, wrong);
    db_s3_free(&s3);

    /* An unknown access key is denied too. */
    char good_ak[256];
    snprintf(good_ak, sizeof(good_ak), "%s", getenv("IDMATD_S3_ACCESS_KEY"));
    setenv("IDMATD_S3_ACCESS_KEY", "NOSUCHACCESSKEY00000", 1);
    s3 = open_s3(32u << 20);
    setenv("IDMATD_S3_ACCESS_KEY", good_ak, 1);
    assert_int_equal(db_s3_put_fd(s3, key, fd, 1000, hex, &err), DB_S3_DENIED);
    assert_string_equal(err.code, "InvalidAccessKeyId");
    assert_null(strstr(err.message, "NOSUCHACCESSKEY00000"));
    db_s3_free(&s3);
    close(fd);
}

/* Without credentials there is no handle, and the message says which variables to set. */
static void
test_missing_credentials(void **state)
{
    char good[256];
    snprintf(good, sizeof(good), "%s", getenv("IDMATD_S3_SECRET_KEY"));
    unsetenv("IDMATD_S3_SECRET_KEY");
    struct db_s3 *s3 = (struct db_s3 *)&s3;
    struct db_s3_error err;
    assert_int_equal(db_s3_open(g_url, NULL, &s3, &err), DB_S3_OTHER);
    assert_null(s3);
    assert_non_null(strstr(err.message, "IDMATD_S3_SECRET_KEY"));
    setenv("IDMATD_S3_SECRET_KEY", good, 1);
}

/* A server that accepts connections and never answers. */
static void *
silent_server(void *arg)
{
    int ls = *(int *)arg;
    int c[8];
    int n = 0;
    while (n < 8) {
        int s = accept(ls, NULL, NULL);
        if (s < 0) {
            break;
        }
        c[n++] = s; /* kept open, never read, never answered */
    }
    for (int i = 0; i < n; i++) {
        close(c[i]);
    }
    return NULL;
}

static int
listen_loopback(int *port)
{
    int s = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_addr.s_addr = htonl(INADDR_LOOPBACK)};
    assert_int_equal(bind(s, (struct sockaddr *)&a, sizeof(a)), 0);
    socklen_t al = sizeof(a);
    assert_int_equal(getsockname(s, (struct sockaddr *)&a, &al), 0);
    *port = ntohs(a.sin_port);
    return s;
}

/* An endpoint that refuses and one that never answers: unavailable, within the timeouts. */
static void
test_unreachable(void **state)
{
    struct db_s3_options o;
    db_s3_options_default(&o);
    o.connect_timeout_ms = 1000;
    o.stall_timeout_s = 1;
    o.request_timeout_ms = 1500;
    struct db_s3_error err;
    struct db_s3 *s3 = NULL;
    char url[256], key[] = "k", hex[65];
    int fd = temp_file(100000, 8, hex);

    /* Refused: a port bound but not listening. */
    int port;
    int s = listen_loopback(&port);
    snprintf(url, sizeof(url), "s3://idmat-test?endpoint=http://127.0.0.1:%d&region=us-east-1",
             port);
    assert_int_equal(db_s3_open(url, &o, &s3, &err), DB_S3_OK);
    assert_int_equal(db_s3_head(s3, key, NULL, NULL, &err), DB_S3_UNAVAILABLE);
    assert_int_equal(err.http_status, 0);
    assert_int_equal(db_s3_put_fd(s3, key, fd, 100000, hex, &err), DB_S3_UNAVAILABLE);
    db_s3_free(&s3);

    /* Silent: accepts, never answers (no retries, or this would take three times as long). */
    o.retries = 0;
    assert_int_equal(listen(s, 16), 0);
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, silent_server, &s), 0);
    assert_int_equal(db_s3_open(url, &o, &s3, &err), DB_S3_OK);
    assert_int_equal(db_s3_head(s3, key, NULL, NULL, &err), DB_S3_UNAVAILABLE);
    assert_non_null(strstr(err.message, "HEAD idmat-test/k"));
    struct hashing_sink h;
    sink_init(&h);
    assert_int_equal(db_s3_get(s3, key, 0, 0, hash_sink, &h, &err), DB_S3_UNAVAILABLE);
    struct listing *l = calloc(1, sizeof(*l));
    assert_int_equal(db_s3_list(s3, "", 0, collect, l, &err), DB_S3_UNAVAILABLE);
    free(l);
    db_s3_free(&s3);
    shutdown(s, SHUT_RDWR);
    close(s);
    pthread_join(t, NULL);
    close(fd);
}

/* A server that answers each connection's first request with the next of its answers and then
 * closes the connection. */
struct scripted {
    int listener;
    const char *answers[4];
    int served;
};

static void *
scripted_server(void *arg)
{
    struct scripted *sc = arg;
    for (int i = 0; i < 4 && sc->answers[i] != NULL; i++) {
        int c = accept(sc->listener, NULL, NULL);
        if (c < 0) {
            break;
        }
        char req[8192];
        size_t got = 0;
        while (got < sizeof(req) - 1) {
            ssize_t n = read(c, req + got, sizeof(req) - 1 - got);
            if (n <= 0) {
                break;
            }
            got += (size_t)n;
            req[got] = '\0';
            if (strstr(req, "\r\n\r\n") != NULL) {
                break;
            }
        }
        size_t len = strlen(sc->answers[i]);
        if (write(c, sc->answers[i], len) == (ssize_t)len) {
            sc->served++;
        }
        close(c);
    }
    return NULL;
}

#define SLOW_DOWN                                                                                  \
    "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/xml\r\nContent-Length: 79\r\n"  \
    "Connection: close\r\n\r\n"                                                                    \
    "<Error><Code>SlowDown</Code><Message>Please reduce your rate.</Message></Error>"
#define GET_OK "HTTP/1.1 200 OK\r\nContent-Length: 5\r\nConnection: close\r\n\r\nhello"

/* 503 SlowDown is tried again (and then succeeds); without retries it is "unavailable" with
 * S3's code. */
static void
test_retry_after_503(void **state)
{
    assert_int_equal(strlen(strstr(SLOW_DOWN, "<Error>")), 79); /* its Content-Length */
    for (int retries = 2; retries >= 0; retries -= 2) {
        struct scripted sc = {.answers = {SLOW_DOWN, GET_OK}};
        int port;
        sc.listener = listen_loopback(&port);
        assert_int_equal(listen(sc.listener, 4), 0);
        pthread_t t;
        assert_int_equal(pthread_create(&t, NULL, scripted_server, &sc), 0);
        struct db_s3_options o;
        db_s3_options_default(&o);
        o.retries = retries;
        o.request_timeout_ms = 5000;
        char url[256];
        snprintf(url, sizeof(url), "s3://idmat-test?endpoint=http://127.0.0.1:%d", port);
        struct db_s3 *s3 = NULL;
        struct db_s3_error err;
        assert_int_equal(db_s3_open(url, &o, &s3, &err), DB_S3_OK);
        struct hashing_sink h;
        sink_init(&h);
        enum db_s3_result r = db_s3_get(s3, "k", 0, 0, hash_sink, &h, &err);
        if (retries > 0) {
            expect_ok(r, &err);
            assert_int_equal(h.bytes, 5);
            assert_memory_equal(h.head, "hello", 5); /* the 503's body did not reach the sink */
        } else {
            assert_int_equal(r, DB_S3_UNAVAILABLE);
            assert_int_equal(err.http_status, 503);
            assert_string_equal(err.code, "SlowDown");
        }
        db_s3_free(&s3);
        shutdown(sc.listener, SHUT_RDWR);
        close(sc.listener);
        pthread_join(t, NULL); /* served counts what the server wrote: read it once it is done */
        assert_int_equal(sc.served, retries > 0 ? 2 : 1);
    }
}

/* One handle, four threads writing and reading their own objects at once. */
struct worker {
    struct db_s3 *s3;
    int id;
    int failures;
    char message[512];
};

static void *
worker_run(void *arg)
{
    struct worker *w = arg;
    char key[256], hex[65], got[65];
    snprintf(key, sizeof(key), "%s/thread-%d", g_run, w->id);
    int fd = temp_file(300000 + (uint64_t)w->id * 1000, 10 + (unsigned)w->id, hex);
    struct db_s3_error err;
    for (int i = 0; i < 5; i++) {
        enum db_s3_result r =
            db_s3_put_fd(w->s3, key, fd, 300000 + (uint64_t)w->id * 1000, NULL, &err);
        struct hashing_sink h;
        sink_init(&h);
        if (r == DB_S3_OK) {
            r = db_s3_get(w->s3, key, 0, 0, hash_sink, &h, &err);
        }
        if (r == DB_S3_OK) {
            sink_hex(&h, got);
            if (strcmp(got, hex) != 0) {
                snprintf(err.message, sizeof(err.message), "thread %d: other bytes", w->id);
                r = DB_S3_OTHER;
            }
        }
        if (r != DB_S3_OK) {
            w->failures++;
            snprintf(w->message, sizeof(w->message), "%s", err.message);
        }
    }
    (void)db_s3_delete(w->s3, key, &err);
    close(fd);
    return NULL;
}

static void
test_threads_share_a_handle(void **state)
{
    struct db_s3 *s3 = open_s3(32u << 20);
    struct worker w[4];
    pthread_t t[4];
    for (int i = 0; i < 4; i++) {
        w[i] = (struct worker){.s3 = s3, .id = i};
        assert_int_equal(pthread_create(&t[i], NULL, worker_run, &w[i]), 0);
    }
    for (int i = 0; i < 4; i++) {
        pthread_join(t[i], NULL);
        if (w[i].failures != 0) {
            fail_msg("thread %d: %d failures, last: %s", i, w[i].failures, w[i].message);
        }
    }
    db_s3_free(&s3);
}

int
main(void)
{
    const char *env = getenv("IDMAT_S3_ENV");
    if (env == NULL || env_file_load(env) < 1 || getenv("IDMATD_BLOBS") == NULL) {
        fprintf(stderr, "test_s3: no environment at %s: did s3_server_start run?\n",
                env ? env : "(IDMAT_S3_ENV unset)");
        return 1;
    }
    snprintf(g_url, sizeof(g_url), "%s", getenv("IDMATD_BLOBS"));
    snprintf(g_run, sizeof(g_run), "test-%ld-%d", (long)time(NULL), (int)getpid());
    curl_global_init(CURL_GLOBAL_DEFAULT);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_put_get_range_head_delete),
        cmocka_unit_test(test_empty_object),
        cmocka_unit_test(test_wrong_hash_is_refused),
        cmocka_unit_test(test_multipart),
        cmocka_unit_test(test_missing_key),
        cmocka_unit_test(test_odd_keys),
        cmocka_unit_test(test_list_with_continuation),
        cmocka_unit_test(test_sink_stops),
        cmocka_unit_test(test_wrong_secret),
        cmocka_unit_test(test_missing_credentials),
        cmocka_unit_test(test_unreachable),
        cmocka_unit_test(test_retry_after_503),
        cmocka_unit_test(test_threads_share_a_handle),
    };
    int rc = cmocka_run_group_tests(tests, NULL, NULL);
    curl_global_cleanup();
    return rc;
}
