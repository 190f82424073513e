/* A project written as a data-set zip by a producer, one entry at a time; see api_dataset.h.
 *
 * Over HTTP the producer runs on an export worker and writes into a bounded ring that the
 * response callback drains on the I/O thread; the reader parks its connection when the ring is
 * empty (api_export_arm) and the producer waits when it is full. The two share one struct
 * api_export with two references: whichever lets go last frees it, so a client that goes away
 * mid-download stops the producer at its next chunk. Offline the producer writes straight to
 * the caller (api_export_write). */
#include "api_dataset.h"

#include "db_blobs.h"
#include "db_derivatives.h"
#include "db_images.h"
#include "db_store.h"
#include "derive_pool.h"
#include "handlers.h"
#include "img_sniff.h"
#include "work_pool.h"

#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>
#include <unistd.h>

/* Every entry gets this time, so that one data set always gives the same zip bytes. */
#define EXPORT_MTIME 1704067200 /* 2024-01-01T00:00:00Z */
/* Textures read from the db at once. */
#define EXPORT_TEXTURE_PAGE 16
/* Bytes made ahead of the client: the bound of an export's buffer. */
#define EXPORT_RING (256 * 1024)
/* How long a producer retries a derivative queue that is full (the server's GETs have it). */
#define EXPORT_QUEUE_RETRY_MS 20
#define EXPORT_QUEUE_RETRIES 1500 /* 30 s */

static const char *const res_names[3] = {"low", "std", "high"};
static const enum img_format formats[3] = {IMG_FORMAT_JPEG, IMG_FORMAT_PNG, IMG_FORMAT_WEBP};

static unsigned
res_bit(const char *res)
{
    for (unsigned i = 0; i < 3; i++)
        if (strcmp(res, res_names[i]) == 0)
            return 1u << i;
    return 0;
}

bool
api_dataset_filter_parse(const char *res, const char *format, struct api_dataset_filter *f,
                         const char **param, char *why, size_t whylen)
{
    memset(f, 0, sizeof *f);
    for (const char *s = res; s != NULL && *s != '\0';) {
        size_t n = strcspn(s, ",");
        unsigned bit = 0;
        for (unsigned i = 0; i < 3; i++)
            if (n == strlen(res_names[i]) && strncasecmp(s, res_names[i], n) == 0)
                bit = 1u << i;
        if (bit == 0) {
            *param = "res";
            snprintf(why, whylen, "'%.*s' is not a resolution: res is a list of low, std, high",
                     (int)(n < 64 ? n : 64), s);
            return false;
        }
        f->res |= bit;
        s += n;
        if (*s == ',')
            s++;
    }
    if (format != NULL) {
        enum img_format want = img_format_of_ext(format, strlen(format));
        for (unsigned i = 0; i < 3; i++)
            if (want == formats[i])
                f->format = 1u << i;
        if (f->format == 0) {
            *param = "format";
            snprintf(why, whylen,
                     "'%.64s' is not a format: format is one of jpg, png, webp (a data set holds "
                     "one image per map and resolution, R-TEX-5)",
                     format);
            return false;
        }
    }
    return true;
}

/* ---- the producer --------------------------------------------------------------------------- */

/* A derivative job's wake-up, waited for on the producer's thread. */
struct derive_wait {
    pthread_mutex_t lock;
    pthread_cond_t cond;
    bool ready;
};

static void
derive_woken(void *arg)
{
    struct derive_wait *w = arg;
    pthread_mutex_lock(&w->lock);
    w->ready = true;
    pthread_cond_signal(&w->cond);
    pthread_mutex_unlock(&w->lock);
}

/* One stored image of the texture being written (info dropped). */
struct upload {
    char map[DB_IMAGE_MAP_MAX + 1];
    char res[8];
    char file_name[DB_IMAGE_FILE_NAME_MAX + 1];
    char format[8];
    char sha256[DB_SHA256_HEX_LEN + 1];
    uint64_t bytes;
};

struct uploads {
    struct upload *items;
    size_t n, cap;
    bool oom;
};

struct producer {
    const struct api_ctx *ctx;
    int64_t project_id, revision;
    char project[DB_NAME_MAX + 1];
    struct api_dataset_filter filter;
    const atomic_bool *cancel; /* the reader went away, or the server stops */
    atomic_size_t *done;       /* entries written; may be NULL */
    struct ds_writer *w;
    struct api_index_stream *index;
    int fd; /* the blob being added */
    struct derive_wait wait;
    struct uploads uploads;
    struct api_image_ref ref; /* of the entry being added */
    char after[DB_NAME_MAX + 1];
};

static long
index_source(void *arg, void *buf, size_t cap)
{
    struct producer *p = arg;
    ssize_t n = api_index_stream_read(p->index, buf, cap);
    return n == API_READ_END ? 0 : n < 0 ? -1 : (long)n;
}

static long
fd_source(void *arg, void *buf, size_t cap)
{
    struct producer *p = arg;
    if (atomic_load(p->cancel))
        return -1;
    ssize_t n = read(p->fd, buf, cap);
    return n < 0 ? -1 : (long)n;
}

/* Adds path with the bytes open at p->fd (size of them), which it closes. */
static bool
add_fd(struct producer *p, const char *path, uint64_t size)
{
    enum ds_result dr = ds_writer_add(p->w, path, size, DS_STORE, fd_source, p);
    close(p->fd);
    p->fd = -1;
    if (dr == DS_OK && p->done != NULL)
        atomic_fetch_add(p->done, 1);
    return dr == DS_OK;
}

static bool
add_blob(struct producer *p, const char *path, const char *sha256, uint64_t bytes)
{
    uint64_t size = 0;
    if (db_blob_open(p->ctx->db, sha256, &p->fd, &size) != DB_OK)
        return false;
    if (bytes != UINT64_MAX && size != bytes) {
        close(p->fd);
        p->fd = -1;
        return false;
    }
    return add_fd(p, path, size);
}

static void
sleep_ms(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

/* Opens the derivative of spec as GET serves it: from the cache, or made by the derivative pool
 * (joining a job for the same key already under way) and waited for. DB_OK with p->fd and
 * *size; DB_NOT_FOUND when it cannot be made in this format (GET answers 422: left out); else
 * a failure. */
static enum db_result
open_derivative(struct producer *p, const struct api_derive_spec *spec, uint64_t *size)
{
    struct api_derive_stats *stats =
        p->ctx->derive != NULL ? api_derive_pool_stats(p->ctx->derive) : NULL;
    int retries = EXPORT_QUEUE_RETRIES;
    for (int attempt = 0; attempt < 4; attempt++) {
        struct db_derivative made;
        enum db_result r = db_derivative_get(p->ctx->db, spec->key, &made);
        if (r == DB_OK) {
            r = db_blob_open(p->ctx->db, made.sha256, &p->fd, size);
            if (r == DB_OK && stats != NULL)
                atomic_fetch_add(&stats->hits, 1);
            if (r != DB_NOT_FOUND) /* else evicted since its row was read: made anew */
                return r;
        } else if (r != DB_NOT_FOUND) {
            return r;
        }
        if (p->ctx->derive == NULL)
            return DB_ERROR;
        bool full = false;
        struct api_derive_job *job = api_derive_submit(p->ctx->derive, spec, &full);
        if (job == NULL) {
            if (!full || retries-- == 0 || atomic_load(p->cancel))
                return full ? DB_BUSY : DB_NOMEM;
            sleep_ms(EXPORT_QUEUE_RETRY_MS); /* the queue is full of others' work */
            attempt--;
            continue;
        }
        /* The wake-up names p->wait: it is waited for even when the reader went meanwhile, so
         * that no worker signals a producer that is gone (one derivative at most). */
        p->wait.ready = false;
        if (!api_derive_arm(job, derive_woken, &p->wait)) {
            pthread_mutex_lock(&p->wait.lock);
            while (!p->wait.ready)
                pthread_cond_wait(&p->wait.cond, &p->wait.lock);
            pthread_mutex_unlock(&p->wait.lock);
        }
        enum img_result ir = api_derive_outcome(job, &made);
        api_derive_release(&job);
        if (ir == IMG_UNSUPPORTED)
            return DB_NOT_FOUND;
        if (ir != IMG_OK)
            return DB_IO;
        r = db_blob_open(p->ctx->db, made.sha256, &p->fd, size);
        if (r != DB_NOT_FOUND)
            return r;
    }
    return DB_BUSY; /* evicted again and again: a cache far too small */
}

static void
upload_one(void *arg, const struct db_image *im)
{
    struct uploads *u = arg;
    if (u->n == u->cap) {
        size_t cap = u->cap ? u->cap * 2 : 16;
        struct upload *g = realloc(u->items, cap * sizeof *g);
        if (g == NULL) {
            u->oom = true;
            return;
        }
        u->items = g;
        u->cap = cap;
    }
    struct upload *x = &u->items[u->n++];
    snprintf(x->map, sizeof x->map, "%s", im->map);
    snprintf(x->res, sizeof x->res, "%s", im->res);
    snprintf(x->file_name, sizeof x->file_name, "%s", im->file_name);
    snprintf(x->format, sizeof x->format, "%s", im->format);
    snprintf(x->sha256, sizeof x->sha256, "%s", im->sha256);
    x->bytes = im->bytes;
}

/* The chosen resolutions of map: the filter's, or those stored for the map. */
static unsigned
map_resolutions(const struct producer *p, const char *map)
{
    if (p->filter.res != 0)
        return p->filter.res;
    unsigned res = 0;
    for (size_t i = 0; i < p->uploads.n; i++)
        if (strcmp(p->uploads.items[i].map, map) == 0)
            res |= res_bit(p->uploads.items[i].res);
    return res;
}

/* The entry <map>_<res> of tex as GET .../images/<map>_<res>.<ext> answers it, ext that of
 * format f; f IMG_FORMAT_UNKNOWN: the format GET .../images/<map>_<res> answers without Accept
 * (the stored image of exactly that resolution, else a derivative in its source's format). */
static bool
add_image(struct producer *p, const struct db_entity *tex, const char *map, unsigned r,
          enum img_format f)
{
    char path[DB_NAME_MAX + 8 + DB_IMAGE_FILE_NAME_MAX];
    for (size_t i = 0; i < p->uploads.n; i++) {
        const struct upload *u = &p->uploads.items[i];
        if (strcmp(u->map, map) == 0 && strcmp(u->res, res_names[r]) == 0 &&
            (f == IMG_FORMAT_UNKNOWN || img_format_of_name(u->format) == f)) {
            snprintf(path, sizeof path, "%s.tex/%s", tex->name, u->file_name);
            return add_blob(p, path, u->sha256, u->bytes);
        }
    }
    enum img_map m;
    if (!api_img_map_of(map, &m))
        return true; /* a map this server does not make derivatives of: nothing to add */
    enum db_result dr = api_image_ref(p->ctx, p->project, tex, m, (enum img_res)r, f, &p->ref);
    if (dr == DB_NOT_FOUND)
        return true;
    if (dr != DB_OK)
        return false;
    snprintf(path, sizeof path, "%s.tex/%s_%s.%s", tex->name, map, res_names[r],
             img_format_ext(p->ref.format));
    if (p->ref.upload)
        return add_blob(p, path, p->ref.sha256, UINT64_MAX);
    uint64_t size = 0;
    dr = open_derivative(p, &p->ref.spec, &size);
    if (dr == DB_NOT_FOUND)
        return true; /* not to be made in this format: GET refuses it too */
    return dr == DB_OK && add_fd(p, path, size);
}

static bool
add_texture(struct producer *p, const struct db_entity *tex)
{
    p->uploads.n = 0;
    if (db_image_list(p->ctx->db, tex->id, upload_one, &p->uploads) != DB_OK || p->uploads.oom)
        return false;
    if (p->filter.res == 0 && p->filter.format == 0) { /* as stored */
        char path[DB_NAME_MAX + 8 + DB_IMAGE_FILE_NAME_MAX];
        for (size_t i = 0; i < p->uploads.n; i++) {
            const struct upload *u = &p->uploads.items[i];
            snprintf(path, sizeof path, "%s.tex/%s", tex->name, u->file_name);
            if (!add_blob(p, path, u->sha256, u->bytes))
                return false;
        }
        return true;
    }
    /* the uploads come by map: each map once, in that order */
    for (size_t i = 0; i < p->uploads.n; i++) {
        const char *map = p->uploads.items[i].map;
        if (i > 0 && strcmp(map, p->uploads.items[i - 1].map) == 0)
            continue;
        unsigned res = map_resolutions(p, map);
        enum img_format f = IMG_FORMAT_UNKNOWN;
        for (unsigned k = 0; k < 3; k++)
            if (p->filter.format == 1u << k)
                f = formats[k];
        for (unsigned r = 0; r < 3; r++)
            if ((res & (1u << r)) && !add_image(p, tex, map, r, f))
                return false;
    }
    return true;
}

/* A page of textures, kept while its images are written. */
struct texture_page {
    struct db_entity items[EXPORT_TEXTURE_PAGE];
    size_t n;
    bool oom;
};

static void
texture_one(void *arg, const struct db_entity *e)
{
    struct texture_page *pg = arg;
    if (pg->n == EXPORT_TEXTURE_PAGE)
        return;
    struct db_entity *x = &pg->items[pg->n];
    *x = (struct db_entity){.id = e->id, .kind = e->kind, .revision = e->revision};
    snprintf(x->name, sizeof x->name, "%s", e->name);
    if (e->doc != NULL && (x->doc = strdup(e->doc)) == NULL) {
        pg->oom = true;
        return;
    }
    pg->n++;
}

static void
page_clear(struct texture_page *pg)
{
    for (size_t i = 0; i < pg->n; i++)
        db_entity_cleanup(&pg->items[i]);
    pg->n = 0;
}

/* Every texture's images, a page at a time; each page read at the export's revision. */
static bool
add_textures(struct producer *p)
{
    struct texture_page *pg = calloc(1, sizeof *pg);
    bool ok = pg != NULL, more = true, has_after = false;
    while (ok && more) {
        int64_t revision = 0;
        ok =
            db_entity_page(p->ctx->db, p->project_id, DB_TEXTURE, has_after ? p->after : NULL,
                           EXPORT_TEXTURE_PAGE, texture_one, pg, &more, &revision, NULL) == DB_OK &&
            !pg->oom && revision == p->revision;
        for (size_t i = 0; ok && i < pg->n; i++)
            ok = !atomic_load(p->cancel) && add_texture(p, &pg->items[i]);
        if (pg->n > 0) {
            snprintf(p->after, sizeof p->after, "%s", pg->items[pg->n - 1].name);
            has_after = true;
        }
        page_clear(pg);
        more = more && has_after;
    }
    free(pg);
    return ok;
}

/* Writes the whole zip through write; false when it could not be written whole. */
static bool
produce(struct producer *p, ds_write_fn write, void *arg)
{
    bool more = false;
    int64_t end_revision = -1;
    bool ok = db_entity_page(p->ctx->db, p->project_id, DB_MATERIAL, NULL, 0, NULL, NULL, &more,
                             &p->revision, NULL) == DB_OK;
    if (ok)
        ok = (p->index = api_index_stream_new(p->ctx, p->project_id, p->project, p->revision)) !=
                 NULL &&
             ds_writer_new(write, arg, EXPORT_MTIME, &p->w) == DS_OK;
    if (ok)
        ok = ds_writer_add(p->w, "index.json", DS_SIZE_UNKNOWN, DS_DEFLATE, index_source, p) ==
             DS_OK;
    if (ok && p->done != NULL)
        atomic_fetch_add(p->done, 1);
    ok = ok && add_textures(p);
    /* the last page's images were read after its revision: the same revision once more says
     * that nothing changed while they were */
    ok = ok &&
         db_entity_page(p->ctx->db, p->project_id, DB_MATERIAL, NULL, 0, NULL, NULL, &more,
                        &end_revision, NULL) == DB_OK &&
         end_revision == p->revision;
    ok = ok && ds_writer_finish(p->w) == DS_OK;
    return ok;
}

static void
producer_init(struct producer *p, const struct api_ctx *ctx, int64_t project_id,
              const char *project, const struct api_dataset_filter *filter,
              const atomic_bool *cancel, atomic_size_t *done)
{
    memset(p, 0, sizeof *p);
    p->ctx = ctx;
    p->project_id = project_id;
    snprintf(p->project, sizeof p->project, "%s", project);
    if (filter != NULL)
        p->filter = *filter;
    p->cancel = cancel;
    p->done = done;
    p->fd = -1;
    pthread_mutex_init(&p->wait.lock, NULL);
    pthread_cond_init(&p->wait.cond, NULL);
}

static void
producer_cleanup(struct producer *p)
{
    ds_writer_free(&p->w);
    api_index_stream_free(&p->index);
    if (p->fd >= 0)
        close(p->fd);
    p->fd = -1;
    free(p->uploads.items);
    p->uploads = (struct uploads){0};
    pthread_mutex_destroy(&p->wait.lock);
    pthread_cond_destroy(&p->wait.cond);
}

bool
api_export_write(const struct api_ctx *ctx, int64_t project_id, const char *project,
                 const struct api_dataset_filter *filter, ds_write_fn write, void *arg,
                 atomic_size_t *done)
{
    static const atomic_bool never = false;
    struct producer *p = malloc(sizeof *p);
    if (p == NULL)
        return false;
    producer_init(p, ctx, project_id, project, filter, &never, done);
    bool ok = produce(p, write, arg);
    producer_cleanup(p);
    free(p);
    return ok;
}

/* ---- over HTTP: the ring between an export worker and the response ---------------------- */

struct api_export {
    pthread_mutex_t lock;
    pthread_cond_t room; /* the producer waits here for the reader to take bytes */
    int refs;            /* the reader's and the producer's */
    char *ring;
    size_t head, len; /* len bytes from head (wrapping) not yet read */
    bool finished, failed;
    atomic_bool cancel;      /* the reader went away, or the pool stops */
    void (*wake)(void *arg); /* the reader is parked: how to wake it */
    void *wake_arg;
    struct api_export_pool *pool;
    struct api_export *next_queued, *prev_active, *next_active; /* under the pool lock */
    struct producer p;
};

struct api_export_pool {
    pthread_mutex_t lock;
    pthread_cond_t work;
    struct api_export *head, *tail; /* handed to a worker, not taken yet */
    struct api_export *active;      /* handed and not finished: to stop at free */
    unsigned idle;                  /* workers neither running nor promised an export */
    bool stopping;
    pthread_t *threads;
    unsigned n_threads;
    struct api_work_pool_stats stats;
};

static void
export_unref_locked(struct api_export *e, bool *last)
{
    *last = --e->refs == 0;
}

static void
export_destroy(struct api_export *e)
{
    producer_cleanup(&e->p);
    pthread_mutex_destroy(&e->lock);
    pthread_cond_destroy(&e->room);
    free(e->ring);
    free(e);
}

/* The producer's sink: copies into the ring as room frees up, waking a parked reader. */
static bool
ring_write(void *arg, const void *data, size_t len)
{
    struct api_export *e = arg;
    const char *src = data;
    pthread_mutex_lock(&e->lock);
    while (len > 0) {
        while (e->len == EXPORT_RING && !atomic_load(&e->cancel))
            pthread_cond_wait(&e->room, &e->lock);
        if (atomic_load(&e->cancel))
            break;
        size_t tail = (e->head + e->len) % EXPORT_RING;
        size_t n = EXPORT_RING - e->len;
        if (n > EXPORT_RING - tail)
            n = EXPORT_RING - tail; /* up to the ring's end; the rest on the next turn */
        if (n > len)
            n = len;
        memcpy(e->ring + tail, src, n);
        e->len += n;
        src += n;
        len -= n;
        void (*wake)(void *) = e->wake;
        void *wake_arg = e->wake_arg;
        e->wake = NULL;
        if (wake != NULL) {
            /* a parked reader's connection stays until it is woken: safe outside the lock */
            pthread_mutex_unlock(&e->lock);
            wake(wake_arg);
            pthread_mutex_lock(&e->lock);
        }
    }
    bool ok = len == 0;
    pthread_mutex_unlock(&e->lock);
    return ok;
}

ssize_t
api_export_read(struct api_export *e, char *buf, size_t max)
{
    pthread_mutex_lock(&e->lock);
    ssize_t r;
    if (e->len == 0) {
        r = e->failed ? API_READ_ERROR : e->finished ? API_READ_END : API_READ_WAIT;
    } else {
        size_t n = e->len < max ? e->len : max;
        size_t first = EXPORT_RING - e->head < n ? EXPORT_RING - e->head : n;
        memcpy(buf, e->ring + e->head, first);
        memcpy(buf + first, e->ring, n - first);
        e->head = (e->head + n) % EXPORT_RING;
        e->len -= n;
        pthread_cond_signal(&e->room);
        r = (ssize_t)n;
    }
    pthread_mutex_unlock(&e->lock);
    return r;
}

bool
api_export_arm(struct api_export *e, void (*wake)(void *arg), void *arg)
{
    pthread_mutex_lock(&e->lock);
    bool ready = e->len > 0 || e->finished || e->failed;
    if (!ready) {
        e->wake = wake;
        e->wake_arg = arg;
    }
    pthread_mutex_unlock(&e->lock);
    return ready;
}

void
api_export_release(struct api_export **ep)
{
    struct api_export *e = ep ? *ep : NULL;
    if (e == NULL)
        return;
    bool last;
    pthread_mutex_lock(&e->lock);
    atomic_store(&e->cancel, true);
    e->wake = NULL;
    pthread_cond_signal(&e->room);
    export_unref_locked(e, &last);
    pthread_mutex_unlock(&e->lock);
    if (last)
        export_destroy(e);
    *ep = NULL;
}

/* Runs one export on a worker: the zip into the ring, then the end (or the failure) for the
 * reader. */
static void
run_export(struct api_export *e)
{
    bool ok = produce(&e->p, ring_write, e);
    /* what the worker held (the blob, the index stream, the writer's buffers) goes now, not
     * when the client has read the rest */
    ds_writer_free(&e->p.w);
    api_index_stream_free(&e->p.index);
    struct api_export_pool *pool = e->pool;
    /* done: nothing for the pool's free to stop, and the worker is free for the next export
     * before this one's reader sees the end (a client's next export is never refused for it) */
    pthread_mutex_lock(&pool->lock);
    atomic_fetch_sub(&pool->stats.running, 1);
    pool->idle++;
    if (e->prev_active != NULL)
        e->prev_active->next_active = e->next_active;
    else
        pool->active = e->next_active;
    if (e->next_active != NULL)
        e->next_active->prev_active = e->prev_active;
    pthread_mutex_unlock(&pool->lock);
    pthread_mutex_lock(&e->lock);
    if (ok)
        e->finished = true;
    else
        e->failed = true;
    void (*wake)(void *) = e->wake;
    void *wake_arg = e->wake_arg;
    e->wake = NULL;
    bool last;
    export_unref_locked(e, &last);
    pthread_mutex_unlock(&e->lock);
    if (wake != NULL)
        wake(wake_arg); /* a parked reader holds its reference: e is not freed */
    if (last)
        export_destroy(e);
}

static void *
export_worker(void *arg)
{
    struct api_export_pool *pool = arg;
    pthread_mutex_lock(&pool->lock);
    for (;;) {
        while (pool->head == NULL && !pool->stopping)
            pthread_cond_wait(&pool->work, &pool->lock);
        struct api_export *e = pool->head;
        if (e == NULL)
            break;
        pool->head = e->next_queued;
        if (pool->head == NULL)
            pool->tail = NULL;
        atomic_fetch_add(&pool->stats.running, 1);
        pthread_mutex_unlock(&pool->lock);

        run_export(e); /* frees e, or leaves it to its reader; counts the worker idle */
        pthread_mutex_lock(&pool->lock);
    }
    pthread_mutex_unlock(&pool->lock);
    return NULL;
}

struct api_export_pool *
api_export_pool_new(unsigned workers)
{
    struct api_export_pool *pool = calloc(1, sizeof *pool);
    if (pool == NULL)
        return NULL;
    pthread_mutex_init(&pool->lock, NULL);
    pthread_cond_init(&pool->work, NULL);
    pool->threads = calloc(workers ? workers : 1, sizeof *pool->threads);
    for (unsigned i = 0; pool->threads != NULL && i < (workers ? workers : 1); i++) {
        if (pthread_create(&pool->threads[i], NULL, export_worker, pool) != 0)
            break;
        pool->n_threads++;
    }
    pool->idle = pool->n_threads;
    if (pool->n_threads == 0)
        api_export_pool_free(&pool);
    return pool;
}

void
api_export_pool_free(struct api_export_pool **poolp)
{
    struct api_export_pool *pool = poolp ? *poolp : NULL;
    if (pool == NULL)
        return;
    pthread_mutex_lock(&pool->lock);
    pool->stopping = true;
    for (struct api_export *e = pool->active; e != NULL; e = e->next_active) {
        pthread_mutex_lock(&e->lock);
        atomic_store(&e->cancel, true);
        pthread_cond_signal(&e->room);
        pthread_mutex_unlock(&e->lock);
    }
    pthread_cond_broadcast(&pool->work);
    pthread_mutex_unlock(&pool->lock);
    for (unsigned i = 0; i < pool->n_threads; i++)
        pthread_join(pool->threads[i], NULL);
    pthread_mutex_destroy(&pool->lock);
    pthread_cond_destroy(&pool->work);
    free(pool->threads);
    free(pool);
    *poolp = NULL;
}

struct api_work_pool_stats *
api_export_pool_stats(struct api_export_pool *pool)
{
    return &pool->stats;
}

struct api_export *
api_export_start(const struct api_ctx *ctx, int64_t project_id, const char *project,
                 const struct api_dataset_filter *filter, bool *busy)
{
    *busy = false;
    struct api_export_pool *pool = ctx->exports;
    if (pool == NULL) {
        *busy = true;
        return NULL;
    }
    struct api_export *e = calloc(1, sizeof *e);
    if (e == NULL || (e->ring = malloc(EXPORT_RING)) == NULL) {
        free(e);
        return NULL;
    }
    pthread_mutex_init(&e->lock, NULL);
    pthread_cond_init(&e->room, NULL);
    e->refs = 2;
    e->pool = pool;
    producer_init(&e->p, ctx, project_id, project, filter, &e->cancel, NULL);
    pthread_mutex_lock(&pool->lock);
    bool taken = !pool->stopping && pool->idle > 0;
    if (taken) {
        pool->idle--;
        if (pool->tail != NULL)
            pool->tail->next_queued = e;
        else
            pool->head = e;
        pool->tail = e;
        e->next_active = pool->active;
        if (pool->active != NULL)
            pool->active->prev_active = e;
        pool->active = e;
        atomic_fetch_add(&pool->stats.started, 1);
        pthread_cond_signal(&pool->work);
    } else {
        atomic_fetch_add(&pool->stats.rejected, 1);
    }
    pthread_mutex_unlock(&pool->lock);
    if (!taken) {
        *busy = true;
        export_destroy(e);
        return NULL;
    }
    return e;
}
