/*
 * The S3 blob store (see db_blobs.h): every blob is the object PREFIX/ab/cd/<sha256> of one
 * bucket, written by db_blob_commit() with a PUT that has returned before any row names it, and
 * read through a bounded cache of whole objects under <data-dir>/blobs/cache/ab/cd/<sha256>.
 *
 * The cache: a committed or fetched blob is kept there unless it is larger than a quarter of the
 * bound; its modification time is its last use (refreshed by a hit at most once a minute), and
 * once the files there take more than the bound the least recently used go until they take 90 %
 * of it. A blob being served keeps its descriptor when its file is evicted. A miss fetches the
 * whole object into blobs/tmp, checks its SHA-256 against its name (a damaged object is refused,
 * never cached) and then places it; the threads of this process that want the same missing blob
 * meanwhile wait for that one fetch (single flight) and each get a descriptor of their own.
 */
#define _GNU_SOURCE 1
#include "db_internal.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <curl/curl.h>

#include "db_s3.h"

#define DEFAULT_CACHE_BYTES ((uint64_t)1 << 30)
#define PREFIX_MAX 256
#define TOUCH_AFTER_NS ((int64_t)60 * 1000000000) /* a hit refreshes a file older than this */

/* A fetch of one missing object that other threads may be waiting for. */
struct flight {
    struct flight *next;
    char hex[DB_SHA256_HEX_LEN + 1];
    bool done;
    enum db_result r;
    int fd;         /* O_RDONLY of the fetched file (cached or unlinked); -1 on failure */
    uint64_t bytes; /* its size */
    unsigned users; /* the fetcher and the waiters that have not yet taken their descriptor */
};

struct db_s3store {
    struct db_s3 *s3;
    char prefix[PREFIX_MAX];            /* "" or "some/prefix/" */
    char cache[DB_BLOB_PATH_MAX - 128]; /* the root is shorter (db_blobstore_open) */
    char tmp[DB_BLOB_PATH_MAX - 128];   /* blobs/tmp, where fetches land first */
    uint64_t cache_max;
    _Atomic uint64_t cache_bytes; /* what the cache's files take, as far as we know */
    pthread_mutex_t trim_lock;    /* one trim at a time */

    pthread_mutex_t lock; /* guards flights */
    pthread_cond_t landed;
    struct flight *flights;

    _Atomic uint64_t requests, errors, hits, misses;
};

/* ---- names ------------------------------------------------------------------------------------
 */

void
db_s3store_key(const struct db_s3store *s, const char *hex, char *buf, size_t len)
{
    snprintf(buf, len, "%s%.2s/%.2s/%s", s->prefix, hex, hex + 2, hex);
}

static void
cache_path(const struct db_s3store *s, const char *hex, char buf[DB_BLOB_PATH_MAX])
{
    snprintf(buf, DB_BLOB_PATH_MAX, "%s/%.2s/%.2s/%s", s->cache, hex, hex + 2, hex);
}

/* The blob name of key when it is PREFIX/ab/cd/<hex> with matching pairs, else NULL. */
static const char *
key_blob(const struct db_s3store *s, const char *key)
{
    size_t pl = strlen(s->prefix);
    if (strncmp(key, s->prefix, pl) != 0)
        return NULL;
    const char *k = key + pl;
    if (strlen(k) != 6 + DB_SHA256_HEX_LEN || k[2] != '/' || k[5] != '/')
        return NULL;
    const char *hex = k + 6;
    if (!db_blob_name_ok(hex) || memcmp(k, hex, 2) != 0 || memcmp(k + 3, hex + 2, 2) != 0)
        return NULL;
    return hex;
}

/* Counts a call to S3 and its failure (a missing object is an answer, not a failure). */
static enum db_s3_result
counted(struct db_s3store *s, enum db_s3_result r)
{
    atomic_fetch_add(&s->requests, 1);
    if (r != DB_S3_OK && r != DB_S3_NOT_FOUND)
        atomic_fetch_add(&s->errors, 1);
    return r;
}

static enum db_result
result_of(enum db_s3_result r)
{
    switch (r) {
    case DB_S3_OK:
        return DB_OK;
    case DB_S3_NOT_FOUND:
        return DB_NOT_FOUND;
    default:
        return DB_IO;
    }
}

/* ---- opening ----------------------------------------------------------------------------------
 */

static bool
prefix_char_ok(char c)
{
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' ||
           c == '_' || c == '.' || c == '/';
}

/* Splits the store's prefix off url: a path after the bucket (s3://b/PREFIX?...) or a prefix=
 * parameter; writes the URL without it (what db_s3_open() reads) into client and the prefix,
 * with a final '/' when not empty, into prefix. */
static bool
split_prefix(const char *url, char *client, size_t clen, char prefix[PREFIX_MAX], char *err,
             size_t errlen)
{
    prefix[0] = '\0';
    if (strncmp(url, "s3://", 5) != 0) {
        db_set_err(err, errlen, "the blob store %s is not an s3:// URL", url);
        return false;
    }
    const char *b = url + 5, *q = b + strcspn(b, "?/");
    char path[PREFIX_MAX] = "";
    size_t o = (size_t)snprintf(client, clen, "%.*s", (int)(q - url), url);
    if (*q == '/') {
        size_t n = strcspn(q + 1, "?");
        if (n >= sizeof path) {
            db_set_err(err, errlen, "the prefix of the blob store is longer than %d bytes",
                       PREFIX_MAX - 2);
            return false;
        }
        memcpy(path, q + 1, n);
        path[n] = '\0';
        q += 1 + n;
    }
    if (*q == '?') {
        bool first = true;
        for (const char *p = q + 1; *p != '\0';) {
            size_t n = strcspn(p, "&");
            if (n > 7 && strncmp(p, "prefix=", 7) == 0) {
                if (n - 7 >= sizeof path) {
                    db_set_err(err, errlen, "the prefix of the blob store is longer than %d bytes",
                               PREFIX_MAX - 2);
                    return false;
                }
                memcpy(path, p + 7, n - 7);
                path[n - 7] = '\0';
            } else if (o + n + 2 < clen) {
                o += (size_t)snprintf(client + o, clen - o, "%c%.*s", first ? '?' : '&', (int)n, p);
                first = false;
            }
            p += n;
            if (*p == '&')
                p++;
        }
    }
    const char *start = path;
    while (*start == '/')
        start++;
    size_t n = strlen(start);
    while (n > 0 && start[n - 1] == '/')
        n--;
    for (size_t i = 0; i < n; i++)
        if (!prefix_char_ok(start[i]) ||
            (start[i] == '/' && (start[i + 1] == '/' || start[i + 1] == '.')) ||
            (start[i] == '.' && (i == 0 || start[i - 1] == '/'))) {
            db_set_err(
                err, errlen,
                "the prefix of the blob store is words of A-Z a-z 0-9 - _ . separated by '/' "
                "(no empty or dot-led words)");
            return false;
        }
    if (n > 0)
        snprintf(prefix, PREFIX_MAX, "%.*s/", (int)n, start);
    return true;
}

static int
stop_at_first(void *ctx, const struct db_s3_object *o)
{
    return 1;
}

/* One signed request, so that wrong credentials, a missing bucket or a dead endpoint show at
 * start-up rather than on the first upload. */
static enum db_result
probe(struct db_s3store *s, const char *url, char *err, size_t errlen)
{
    struct db_s3_error e;
    enum db_s3_result r = counted(s, db_s3_list(s->s3, s->prefix, 1, stop_at_first, NULL, &e));
    struct db_s3_url u;
    struct db_s3_error ue;
    if (db_s3_url_parse(url, &u, &ue) != DB_S3_OK)
        memset(&u, 0, sizeof u);
    switch (r) {
    case DB_S3_OK:
        return DB_OK;
    case DB_S3_DENIED:
        db_set_err(err, errlen,
                   "the S3 store refused the credentials in IDMATD_S3_ACCESS_KEY/"
                   "IDMATD_S3_SECRET_KEY: %s",
                   e.message);
        break;
    case DB_S3_NOT_FOUND:
        db_set_err(err, errlen, "the S3 bucket %s does not exist at %s: %s", u.bucket, u.endpoint,
                   e.message);
        break;
    case DB_S3_UNAVAILABLE:
        db_set_err(err, errlen, "the S3 endpoint %s does not answer: %s", u.endpoint, e.message);
        break;
    default:
        db_set_err(err, errlen, "the S3 store at %s cannot be used: %s", u.endpoint, e.message);
        break;
    }
    return DB_IO;
}

static enum db_result
count_cached(void *arg, const char *hex, uint64_t bytes, int64_t mtime_ns)
{
    *(uint64_t *)arg += bytes;
    return DB_OK;
}

static pthread_once_t curl_once = PTHREAD_ONCE_INIT;

static void
curl_init_once(void)
{
    curl_global_init(CURL_GLOBAL_DEFAULT);
}

enum db_result
db_s3store_open(struct db_s3store **out, const char *root, const char *url, uint64_t cache_bytes,
                char *err, size_t errlen)
{
    *out = NULL;
    pthread_once(&curl_once, curl_init_once);
    struct db_s3store *s = calloc(1, sizeof *s);
    if (s == NULL) {
        db_set_err(err, errlen, "out of memory");
        return DB_NOMEM;
    }
    pthread_mutex_init(&s->lock, NULL);
    pthread_mutex_init(&s->trim_lock, NULL);
    pthread_cond_init(&s->landed, NULL);
    s->cache_max = cache_bytes > 0 ? cache_bytes : DEFAULT_CACHE_BYTES;
    snprintf(s->cache, sizeof s->cache, "%s/cache", root);
    snprintf(s->tmp, sizeof s->tmp, "%s/tmp", root);
    *out = s;

    char client[2048];
    if (strlen(url) >= sizeof client) {
        db_set_err(err, errlen, "the blob store URL is longer than %zu bytes", sizeof client - 1);
        return DB_ERROR;
    }
    if (!split_prefix(url, client, sizeof client, s->prefix, err, errlen))
        return DB_ERROR;
    struct db_s3_error e;
    if (db_s3_open(client, NULL, &s->s3, &e) != DB_S3_OK) {
        db_set_err(err, errlen, "the blob store %s: %s", client, e.message);
        return DB_ERROR;
    }
    if (db_make_dir(s->cache, NULL) != 0) {
        db_set_err(err, errlen, "cannot create the cache directory %s: %s", s->cache,
                   strerror(errno));
        return DB_IO;
    }
    uint64_t cached = 0;
    db_blob_walk(s->cache, count_cached, &cached, NULL, NULL);
    atomic_store(&s->cache_bytes, cached);
    return probe(s, client, err, errlen);
}

void
db_s3store_free(struct db_s3store **sp)
{
    struct db_s3store *s = *sp;
    if (s == NULL)
        return;
    db_s3_free(&s->s3);
    pthread_mutex_destroy(&s->lock);
    pthread_mutex_destroy(&s->trim_lock);
    pthread_cond_destroy(&s->landed);
    free(s);
    *sp = NULL;
}

/* ---- the cache --------------------------------------------------------------------------------
 */

struct cached {
    int64_t used_ns;
    uint64_t bytes;
    char hex[DB_SHA256_HEX_LEN + 1];
};

struct census {
    struct cached *v;
    size_t n, cap;
    uint64_t bytes;
};

static enum db_result
census_add(void *arg, const char *hex, uint64_t bytes, int64_t mtime_ns)
{
    struct census *c = arg;
    if (c->n == c->cap) {
        size_t cap = c->cap ? 2 * c->cap : 256;
        struct cached *v = realloc(c->v, cap * sizeof *v);
        if (v == NULL)
            return DB_NOMEM;
        c->v = v;
        c->cap = cap;
    }
    struct cached *x = &c->v[c->n++];
    x->used_ns = mtime_ns;
    x->bytes = bytes;
    memcpy(x->hex, hex, sizeof x->hex);
    c->bytes += bytes;
    return DB_OK;
}

static int
by_use(const void *a, const void *b)
{
    const struct cached *x = a, *y = b;
    return x->used_ns < y->used_ns ? -1 : x->used_ns > y->used_ns;
}

void
db_s3store_trim(struct db_s3store *s)
{
    if (pthread_mutex_trylock(&s->trim_lock) != 0)
        return; /* another thread trims already */
    struct census c = {0};
    if (db_blob_walk(s->cache, census_add, &c, NULL, NULL) == DB_OK) {
        if (c.n > 1) /* an empty cache has no array: qsort(NULL, 0) is undefined */
            qsort(c.v, c.n, sizeof *c.v, by_use);
        uint64_t goal = s->cache_max / 10 * 9;
        for (size_t i = 0; i < c.n && c.bytes > goal; i++) {
            char path[DB_BLOB_PATH_MAX];
            cache_path(s, c.v[i].hex, path);
            if (unlink(path) == 0 || errno == ENOENT)
                c.bytes -= c.v[i].bytes;
        }
        atomic_store(&s->cache_bytes, c.bytes);
    }
    free(c.v);
    pthread_mutex_unlock(&s->trim_lock);
}

/* Moves the file at path (bytes long, the blob hex) into the cache, when it fits: true when it
 * did (the path is gone then). */
static bool
cache_place(struct db_s3store *s, const char *path, const char *hex, uint64_t bytes, bool *existed)
{
    char final[DB_BLOB_PATH_MAX], dir[DB_BLOB_PATH_MAX];
    cache_path(s, hex, final);
    if (existed != NULL)
        *existed = access(final, F_OK) == 0;
    if (bytes > s->cache_max / 4)
        return false;
    snprintf(dir, sizeof dir, "%s/%.2s", s->cache, hex);
    if (db_make_dir(dir, NULL) != 0)
        return false;
    snprintf(dir, sizeof dir, "%s/%.2s/%.2s", s->cache, hex, hex + 2);
    if (db_make_dir(dir, NULL) != 0 || rename(path, final) != 0)
        return false;
    if (atomic_fetch_add(&s->cache_bytes, bytes) + bytes > s->cache_max)
        db_s3store_trim(s);
    return true;
}

/* Opens the cached copy of hex; -1 (errno) when there is none. */
static int
cache_open(struct db_s3store *s, const char *hex, uint64_t *bytes)
{
    char path[DB_BLOB_PATH_MAX];
    cache_path(s, hex, path);
    int fd = open(path, O_RDONLY | O_CLOEXEC | O_NOFOLLOW);
    if (fd < 0)
        return -1;
    struct stat sb;
    if (fstat(fd, &sb) != 0) {
        int saved = errno;
        close(fd);
        errno = saved;
        return -1;
    }
    struct timespec now;
    clock_gettime(CLOCK_REALTIME, &now);
    int64_t now_ns = (int64_t)now.tv_sec * 1000000000 + now.tv_nsec;
    if (now_ns - db_mtime_ns(&sb) > TOUCH_AFTER_NS)
        (void)futimens(fd, NULL); /* a use: the last to be evicted */
    *bytes = (uint64_t)sb.st_size;
    return fd;
}

/* ---- commit -----------------------------------------------------------------------------------
 */

enum db_result
db_s3store_commit(struct db_blobstore *bs, struct db_blob_tmp *tmp, const char *hex, bool *existed)
{
    struct db_s3store *s = bs->s3;
    char key[DB_BLOB_PATH_MAX];
    db_s3store_key(s, hex, key, sizeof key);
    /* Shared: db_gc() judges an object's age and deletes it under the exclusive lock, so a PUT
     * that refreshes an old object is either before its judgement (it stays) or after its
     * deletion (it is stored anew). */
    int lock;
    db_blobstore_lock_shared(bs, &lock);
    struct db_s3_error e;
    enum db_s3_result r = counted(s, db_s3_put_fd(s->s3, key, tmp->fd, tmp->bytes, hex, &e));
    db_blobstore_unlock_shared(lock);
    if (r != DB_S3_OK) {
        tmp->error = EIO;
        return DB_IO;
    }
    if (cache_place(s, tmp->path, hex, tmp->bytes, existed))
        tmp->path[0] = '\0';
    return DB_OK;
}

/* ---- fetch ------------------------------------------------------------------------------------
 */

static int
to_tmp(void *ctx, const void *data, size_t len)
{
    return db_blob_tmp_write(ctx, data, len) == DB_OK ? 0 : 1;
}

/* A descriptor of its own (its own file offset) for the file behind fd. */
static int
reopen(int fd)
{
    char path[64];
    snprintf(path, sizeof path, "/proc/self/fd/%d", fd);
    int f = open(path, O_RDONLY | O_CLOEXEC);
    return f >= 0 ? f : fcntl(fd, F_DUPFD_CLOEXEC, 0);
}

/* Fetches the object hex into a temporary file, checks it, and places it in the cache (or
 * unlinks it when it is too large): *fd is a read-only descriptor of it. */
static enum db_result
fetch(struct db_s3store *s, const char *hex, int *fd, uint64_t *bytes)
{
    struct db_blob_tmp tmp;
    memset(&tmp, 0, sizeof tmp);
    tmp.fd = -1;
    db_sha256_init(&tmp.hash);
    snprintf(tmp.path, sizeof tmp.path, "%s/fetch-XXXXXX", s->tmp);
    tmp.fd = mkostemp(tmp.path, O_CLOEXEC);
    if (tmp.fd < 0) {
        tmp.path[0] = '\0';
        return errno == ENOSPC || errno == EDQUOT ? DB_FULL : DB_IO;
    }
    char key[DB_BLOB_PATH_MAX];
    db_s3store_key(s, hex, key, sizeof key);
    struct db_s3_error e;
    enum db_s3_result sr = counted(s, db_s3_get(s->s3, key, 0, 0, to_tmp, &tmp, &e));
    enum db_result r = tmp.error != 0
                           ? (tmp.error == ENOSPC || tmp.error == EDQUOT ? DB_FULL : DB_IO)
                           : result_of(sr);
    char got[DB_SHA256_HEX_LEN + 1];
    if (r == DB_OK) {
        db_blob_tmp_digest(&tmp, got);
        if (strcmp(got, hex) != 0)
            r = DB_CORRUPT; /* the object is not what its name says: never cached */
    }
    if (r == DB_OK) {
        *fd = reopen(tmp.fd); /* not by name: gc may remove a slow fetch's temporary file */
        if (*fd < 0)
            r = DB_IO;
    }
    if (r == DB_OK) {
        *bytes = tmp.bytes;
        if (cache_place(s, tmp.path, hex, tmp.bytes, NULL))
            tmp.path[0] = '\0';
    }
    db_blob_tmp_discard(&tmp); /* closes; unlinks what the cache did not take */
    return r;
}

/* Takes this thread's descriptor from a landed flight and leaves it; frees it when last. */
static enum db_result
leave(struct db_s3store *s, struct flight *f, int *fd, uint64_t *bytes)
{
    enum db_result r = f->r;
    if (r == DB_OK) {
        *fd = reopen(f->fd);
        *bytes = f->bytes;
        if (*fd < 0)
            r = DB_IO;
    }
    if (--f->users == 0) {
        if (f->fd >= 0)
            close(f->fd);
        free(f);
    }
    return r;
}

enum db_result
db_s3store_open_blob(struct db_s3store *s, const char *hex, int *fd, uint64_t *bytes)
{
    uint64_t size = 0;
    int f = cache_open(s, hex, &size);
    if (f >= 0) {
        atomic_fetch_add(&s->hits, 1);
        *fd = f;
        if (bytes != NULL)
            *bytes = size;
        return DB_OK;
    }
    if (errno != ENOENT)
        return DB_IO;
    pthread_mutex_lock(&s->lock);
    struct flight *fl = s->flights;
    while (fl != NULL && strcmp(fl->hex, hex) != 0)
        fl = fl->next;
    enum db_result r;
    if (fl != NULL) { /* someone fetches it: wait for that */
        fl->users++;
        while (!fl->done)
            pthread_cond_wait(&s->landed, &s->lock);
        atomic_fetch_add(&s->hits, 1);
        r = leave(s, fl, fd, &size);
        pthread_mutex_unlock(&s->lock);
    } else {
        /* It may have landed between the look in the cache and the lock. */
        f = cache_open(s, hex, &size);
        if (f >= 0) {
            pthread_mutex_unlock(&s->lock);
            atomic_fetch_add(&s->hits, 1);
            *fd = f;
            if (bytes != NULL)
                *bytes = size;
            return DB_OK;
        }
        fl = calloc(1, sizeof *fl);
        if (fl == NULL) {
            pthread_mutex_unlock(&s->lock);
            return DB_NOMEM;
        }
        memcpy(fl->hex, hex, sizeof fl->hex);
        fl->fd = -1;
        fl->users = 1;
        fl->next = s->flights;
        s->flights = fl;
        pthread_mutex_unlock(&s->lock);

        atomic_fetch_add(&s->misses, 1);
        int got = -1;
        uint64_t got_bytes = 0;
        enum db_result fr = fetch(s, hex, &got, &got_bytes);

        pthread_mutex_lock(&s->lock);
        for (struct flight **p = &s->flights; *p != NULL; p = &(*p)->next)
            if (*p == fl) {
                *p = fl->next; /* later askers look in the cache again */
                break;
            }
        fl->done = true;
        fl->r = fr;
        fl->fd = got;
        fl->bytes = got_bytes;
        pthread_cond_broadcast(&s->landed);
        r = leave(s, fl, fd, &size);
        pthread_mutex_unlock(&s->lock);
    }
    if (r == DB_OK && bytes != NULL)
        *bytes = size;
    return r;
}

/* ---- gc and check -----------------------------------------------------------------------------
 */

enum db_result
db_s3store_stat(struct db_s3store *s, const char *hex, uint64_t *bytes, int64_t *mtime_ns)
{
    char key[DB_BLOB_PATH_MAX];
    db_s3store_key(s, hex, key, sizeof key);
    time_t when = 0;
    uint64_t size = 0;
    struct db_s3_error e;
    enum db_result r =
        result_of(counted(s, db_s3_stat(s->s3, key, &size, NULL, mtime_ns ? &when : NULL, &e)));
    if (bytes != NULL)
        *bytes = size;
    if (mtime_ns != NULL)
        *mtime_ns = (int64_t)when * 1000000000;
    return r;
}

enum db_result
db_s3store_delete(struct db_s3store *s, const char *hex)
{
    char key[DB_BLOB_PATH_MAX], path[DB_BLOB_PATH_MAX];
    cache_path(s, hex, path);
    struct stat sb;
    if (lstat(path, &sb) == 0 && unlink(path) == 0)
        atomic_fetch_sub(&s->cache_bytes, (uint64_t)sb.st_size);
    db_s3store_key(s, hex, key, sizeof key);
    struct db_s3_error e;
    return result_of(counted(s, db_s3_delete(s->s3, key, &e)));
}

static int
hash_sink(void *ctx, const void *data, size_t len)
{
    db_sha256_update(ctx, data, len);
    return 0;
}

struct counting_hash {
    struct db_sha256 *hash;
    uint64_t bytes;
};

static int
counting_sink(void *ctx, const void *data, size_t len)
{
    struct counting_hash *h = ctx;
    h->bytes += len;
    return hash_sink(h->hash, data, len);
}

enum db_result
db_s3store_hash(struct db_s3store *s, const char *hex, struct db_sha256 *hash, uint64_t *bytes)
{
    char key[DB_BLOB_PATH_MAX];
    db_s3store_key(s, hex, key, sizeof key);
    db_sha256_init(hash);
    struct counting_hash h = {.hash = hash};
    struct db_s3_error e;
    enum db_result r = result_of(counted(s, db_s3_get(s->s3, key, 0, 0, counting_sink, &h, &e)));
    *bytes = h.bytes;
    return r;
}

struct each {
    struct db_s3store *s;
    db_blob_each_fn *fn;
    void *arg;
    const atomic_bool *cancel;
    enum db_result r;
};

static int
each_object(void *ctx, const struct db_s3_object *o)
{
    struct each *e = ctx;
    if (e->cancel != NULL && atomic_load(e->cancel))
        return 1;
    const char *hex = key_blob(e->s, o->key);
    if (hex == NULL)
        return 0;
    e->r = e->fn(e->arg, hex, o->size, (int64_t)o->last_modified * 1000000000);
    return e->r != DB_OK;
}

enum db_result
db_s3store_each(struct db_s3store *s, db_blob_each_fn *fn, void *arg, const atomic_bool *cancel)
{
    struct each e = {.s = s, .fn = fn, .arg = arg, .cancel = cancel, .r = DB_OK};
    struct db_s3_error err;
    enum db_s3_result r = counted(s, db_s3_list(s->s3, s->prefix, 0, each_object, &e, &err));
    if (r != DB_S3_OK)
        return DB_IO;
    return e.r;
}

void
db_s3store_stats(struct db_s3store *s, struct db_blob_stats *out)
{
    out->s3 = true;
    out->s3_requests = atomic_load(&s->requests);
    out->s3_errors = atomic_load(&s->errors);
    out->cache_hits = atomic_load(&s->hits);
    out->cache_misses = atomic_load(&s->misses);
    out->cache_bytes = atomic_load(&s->cache_bytes);
    out->cache_max = s->cache_max;
}
