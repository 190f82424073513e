/*
 * Derivatives: GET .../textures/{t}/images/<map>_<res>.<ext> for a file that was not uploaded
 * as such is answered with one made from the texture's uploaded images of that map (design:
 * Derivatives), and .../images/<map>_<res> without an extension negotiates the format from
 * Accept (WebP when accepted, else the source's format; Vary: Accept).
 *
 * The source: the upload of exactly that map and resolution, converted at its own width and
 * height (one resolution name has one size, whatever the format); else the smallest upload of
 * the map at least as large as the target, scaled to it; else the largest (never upscaled:
 * X-Image-Width and X-Image-Height say the real size). The cache key names everything that
 * determines the bytes, so the strong ETag is computed from the key alone and If-None-Match costs
 * no pixels; a hit is sent from its blob with sendfile; a miss is computed once by the worker pool
 * however many ask for it at the same time, while the request waits parked, holding no thread.
 */
#include "handlers.h"

#include "db_blobs.h"
#include "db_derivatives.h"
#include "db_images.h"
#include "derive_pool.h"
#include "json_pool.h"
#include "img_derive.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

struct candidate {
    struct db_image best; /* the pick so far */
    bool have;
    struct db_image largest;
    bool have_largest;
    const char *res;
    uint32_t target;
    bool exact; /* best is the upload of exactly this resolution */
};

static uint32_t
longer_edge(const struct db_image *im)
{
    return (uint32_t)(im->width > im->height ? im->width : im->height);
}

static void
copy_image(struct db_image *dst, const struct db_image *src)
{
    *dst = *src;
    dst->info = NULL; /* not needed here; src's is freed by the caller */
}

/* Images of the map arrive smallest first: the first large enough is the pick. */
static void
consider(void *arg, const struct db_image *im)
{
    struct candidate *c = arg;
    if (c->exact)
        return;
    if (strcmp(im->res, c->res) == 0) {
        copy_image(&c->best, im);
        c->have = c->exact = true;
        return;
    }
    if (!c->have && longer_edge(im) >= c->target) {
        copy_image(&c->best, im);
        c->have = true;
    }
    copy_image(&c->largest, im); /* the last one seen is the largest */
    c->have_largest = true;
}

static enum img_format
format_of(const char *name)
{
    return strcmp(name, "png") == 0    ? IMG_FORMAT_PNG
           : strcmp(name, "webp") == 0 ? IMG_FORMAT_WEBP
                                       : IMG_FORMAT_JPEG;
}

static const char *
content_type(enum img_format f)
{
    return f == IMG_FORMAT_PNG ? "image/png" : f == IMG_FORMAT_WEBP ? "image/webp" : "image/jpeg";
}

/* Whether Accept names image/webp with a q above 0. Each element is "type;param;param" up to
 * its comma; only its own parameters count, and q=0, q=0.0, q=0.000 all mean "not this". */
bool
api_accepts_webp(const char *accept)
{
    for (const char *p = accept; p && *p;) {
        p += strspn(p, " \t,");
        const char *end = p + strcspn(p, ",");
        size_t type = strcspn(p, "; \t,");
        if (type == 10 && strncasecmp(p, "image/webp", 10) == 0) {
            double q = 1;
            for (const char *s = memchr(p, ';', (size_t)(end - p)); s != NULL;
                 s = memchr(s + 1, ';', (size_t)(end - s - 1))) {
                const char *k = s + 1 + strspn(s + 1, " \t");
                if (*k != 'q' && *k != 'Q')
                    continue;
                const char *eq = k + 1 + strspn(k + 1, " \t");
                if (*eq == '=')
                    q = strtod(eq + 1, NULL); /* skips blanks; stops at ';' or ',' */
            }
            if (q > 0)
                return true;
        }
        p = end;
    }
    return false;
}

/* The texture's declared std edge (R-TEX-6: 1024, or 2048 for large patterns). */
static uint32_t
std_edge_of(const struct db_entity *tex)
{
    static const char *const names[] = {"StdEdge"};
    cJSON *doc = api_stored_members(tex->doc, names, 1);
    const cJSON *e = cJSON_GetObjectItemCaseSensitive(doc, "StdEdge");
    uint32_t edge = cJSON_IsNumber(e) && e->valuedouble >= 1 ? (uint32_t)e->valuedouble : 0;
    cJSON_Delete(doc);
    return edge;
}

/* The derivative's encoder settings from the server's. */
static struct img_derive_opts
opts_for(const struct api_ctx *ctx, enum img_format f)
{
    return (struct img_derive_opts){
        .format = f,
        .quality = f == IMG_FORMAT_WEBP ? ctx->webp_quality : ctx->jpeg_quality,
        .png_level = ctx->png_level,
        .webp_method = ctx->webp_method,
    };
}

/* Fills spec (key included) for map at edge from source in format f; false when the settings
 * cannot be rendered. */
static bool
make_spec(const struct api_ctx *ctx, const char *source, enum img_map map, uint32_t edge,
          enum img_format f, struct api_derive_spec *spec)
{
    memset(spec, 0, sizeof *spec);
    char settings[128], pipeline[160];
    spec->opts = opts_for(ctx, f);
    if (img_derive_settings(map, &spec->opts, settings, sizeof settings) < 0 ||
        img_derive_pipeline_id(pipeline, sizeof pipeline) < 0)
        return false;
    snprintf(spec->key, sizeof spec->key, "%s|%s|%u|%s|%s", source, img_map_name(map), edge,
             settings, pipeline);
    snprintf(spec->source, sizeof spec->source, "%s", source);
    spec->map = map;
    spec->edge = edge;
    return true;
}

/* The strong ETag of a derivative: a digest of its key. */
static void
derivative_etag(const char *key, char *out, size_t len)
{
    unsigned char d[32];
    char hex[65];
    db_sha256(key, strlen(key), d);
    db_sha256_hex(d, hex);
    snprintf(out, len, "\"d%.40s\"", hex);
}

/* What a cache may do with a derivative: only an answer that is the derivative (200, 304) says
 * so, never a refusal (422) or a 503, which must not be kept for a day under the ETag. */
static void
add_cache_headers(struct api_response *res, const char *etag, bool is_private)
{
    api_header_add(res, "ETag", etag);
    api_header_add(res, "Cache-Control",
                   is_private ? "private, max-age=3600" : "public, max-age=86400");
}

/* Answers a stored derivative: its blob by sendfile, with its real size. */
static void
answer_derivative(struct api_request *req, struct api_response *res, const struct db_derivative *d,
                  enum img_format f, const char *etag, bool is_private)
{
    int fd = -1;
    uint64_t size = 0;
    enum db_result r = db_blob_open(req->ctx->db, d->sha256, &fd, &size);
    if (r != DB_OK) {
        api_db_failure(res, r == DB_NOT_FOUND ? DB_CORRUPT : r);
        return;
    }
    char buf[32];
    api_file(res, 200, content_type(f), fd, 0, size);
    snprintf(buf, sizeof buf, "%u", d->width);
    api_header_add(res, "X-Image-Width", buf);
    snprintf(buf, sizeof buf, "%u", d->height);
    api_header_add(res, "X-Image-Height", buf);
    add_cache_headers(res, etag, is_private);
}

/* A request parked until its derivative is made. */
struct parked {
    struct api_deferred base; /* first: the server sees only this */
    struct api_derive_job *job;
    enum img_format format;
    char etag[64];
    bool is_private;
};

static bool
parked_arm(struct api_deferred *d, void (*wake)(void *), void *arg)
{
    return api_derive_arm(((struct parked *)d)->job, wake, arg);
}

static void
parked_finish(struct api_deferred *d, struct api_request *req, struct api_response *res)
{
    struct parked *p = (struct parked *)d;
    struct db_derivative made;
    enum img_result r = api_derive_outcome(p->job, &made);
    if (r == IMG_OK) {
        answer_derivative(req, res, &made, p->format, p->etag, p->is_private);
        return;
    }
    if (r == IMG_NOMEM || r == IMG_IO || r == IMG_INVALID) {
        api_problem(res, 503, NULL, "the derivative could not be made now; try again");
        api_header_add(res, "Retry-After", "2");
        return;
    }
    if (r != IMG_UNSUPPORTED) { /* the stored source itself is unreadable: our fault */
        char why[200];
        snprintf(why, sizeof why, "the stored source image cannot be read: %s",
                 img_result_message(r));
        api_problem(res, 500, NULL, why);
        return;
    }
    char detail[200];
    snprintf(detail, sizeof detail, "no derivative can be made in this format: %s",
             img_result_message(r));
    api_problem_at(res, 422, "R-TEX-1", "path", res->instance, detail);
}

static void
parked_release(struct api_deferred *d)
{
    struct parked *p = (struct parked *)d;
    api_derive_release(&p->job);
    free(p);
}

void
api_derivative_get(struct api_request *req, struct api_response *res, const struct db_project *p,
                   const struct db_entity *tex, enum img_map map, enum img_res resolution,
                   const char *ext)
{
    /* 1. the source */
    struct candidate c = {.res = img_res_name(resolution),
                          .target = img_derive_edge(resolution, std_edge_of(tex))};
    enum db_result r = db_images_of_map(req->ctx->db, tex->id, img_map_name(map), consider, &c);
    if (r != DB_OK) {
        api_db_failure(res, r);
        return;
    }
    if (!c.have && !c.have_largest) {
        char detail[200];
        snprintf(detail, sizeof detail, "texture '%s' has no %s image to make this from", tex->name,
                 img_map_name(map));
        api_problem_at(res, 404, "R-API-NOT-FOUND", "path", res->instance, detail);
        return;
    }
    const struct db_image *src = c.have ? &c.best : &c.largest;
    /* One resolution name, one size: the upload of exactly this resolution fixes it, and another
     * format of it is a conversion at that size, never a resize to the nominal edge. */
    uint32_t edge = c.exact || c.target > longer_edge(src) ? longer_edge(src) : c.target;

    /* 2. the format: named, or negotiated */
    enum img_format f = format_of(src->format);
    if (ext != NULL)
        f = strcmp(ext, "png") == 0    ? IMG_FORMAT_PNG
            : strcmp(ext, "webp") == 0 ? IMG_FORMAT_WEBP
                                       : IMG_FORMAT_JPEG;
    else if (api_accepts_webp(api_header(req, "Accept")))
        f = IMG_FORMAT_WEBP;
    if (ext == NULL)
        api_header_add(res, "Vary", "Accept");

    /* 3. the key, and with it the ETag: a revalidation needs no pixels */
    struct api_derive_spec spec;
    if (!make_spec(req->ctx, src->sha256, map, edge, f, &spec)) {
        api_problem(res, 500, NULL, "cannot describe the derivative's settings");
        return;
    }
    char etag[64];
    derivative_etag(spec.key, etag, sizeof etag);
    if (api_not_modified(req, etag)) {
        api_answer_not_modified(res, NULL);
        add_cache_headers(res, etag, p->is_private);
        return;
    }
    struct api_derive_stats *stats = api_derive_pool_stats(req->ctx->derive);
    struct db_derivative hit;
    r = db_derivative_get(req->ctx->db, spec.key, &hit);
    if (r == DB_OK) {
        atomic_fetch_add(&stats->hits, 1);
        answer_derivative(req, res, &hit, f, etag, p->is_private);
        return;
    }
    if (r != DB_NOT_FOUND) {
        api_db_failure(res, r);
        return;
    }
    /* 4. a miss: computed once, off this thread */
    bool full = false;
    struct parked *park = calloc(1, sizeof *park);
    if (park != NULL)
        park->job = api_derive_submit(req->ctx->derive, &spec, &full);
    if (park == NULL || park->job == NULL) {
        free(park);
        api_problem(res, 503, NULL,
                    full ? "every derivative worker is busy and the queue is full; try again"
                         : "out of memory");
        api_header_add(res, "Retry-After", "1");
        return;
    }
    park->base = (struct api_deferred){parked_arm, parked_finish, parked_release};
    park->format = f;
    snprintf(park->etag, sizeof park->etag, "%s", etag);
    park->is_private = p->is_private;
    res->deferred = &park->base;
}

void
api_derivative_warm(const struct api_ctx *ctx, const char *source, enum img_map map,
                    enum img_res uploaded, uint32_t source_edge, uint32_t std_edge,
                    enum img_format f)
{
    for (int res = IMG_RES_LOW; res <= IMG_RES_HIGH; res++) {
        if ((enum img_res)res == uploaded)
            continue; /* the upload itself answers for its own resolution */
        uint32_t target = img_derive_edge((enum img_res)res, std_edge);
        struct api_derive_spec spec;
        if (!make_spec(ctx, source, map, target < source_edge ? target : source_edge, f, &spec))
            return;
        struct db_derivative hit;
        if (db_derivative_get(ctx->db, spec.key, &hit) == DB_OK)
            continue;
        bool full;
        struct api_derive_job *job = api_derive_submit(ctx->derive, &spec, &full);
        api_derive_release(&job); /* nobody waits: the cache is the point */
    }
}

char *
api_metrics_text(const struct api_ctx *ctx)
{
    struct api_derive_stats *s = api_derive_pool_stats(ctx->derive);
    char *text = malloc(4096);
    if (text == NULL)
        return NULL;
    int n = snprintf(
        text, 4096,
        "# HELP idmatd_derive_computed_total Derivatives computed and stored.\n"
        "# TYPE idmatd_derive_computed_total counter\n"
        "idmatd_derive_computed_total %llu\n"
        "# HELP idmatd_derive_cache_hits_total Derivative requests served from the cache.\n"
        "# TYPE idmatd_derive_cache_hits_total counter\n"
        "idmatd_derive_cache_hits_total %llu\n"
        "# HELP idmatd_derive_joined_total Requests that joined a computation in progress "
        "(single flight).\n"
        "# TYPE idmatd_derive_joined_total counter\n"
        "idmatd_derive_joined_total %llu\n"
        "# HELP idmatd_derive_rejected_total Requests refused because the queue was full.\n"
        "# TYPE idmatd_derive_rejected_total counter\n"
        "idmatd_derive_rejected_total %llu\n"
        "# HELP idmatd_derive_failed_total Derivative computations that failed.\n"
        "# TYPE idmatd_derive_failed_total counter\n"
        "idmatd_derive_failed_total %llu\n"
        "# HELP idmatd_derive_queued Derivative jobs waiting for a worker.\n"
        "# TYPE idmatd_derive_queued gauge\n"
        "idmatd_derive_queued %u\n"
        "# HELP idmatd_derive_running Derivative jobs being computed.\n"
        "# TYPE idmatd_derive_running gauge\n"
        "idmatd_derive_running %u\n",
        (unsigned long long)atomic_load(&s->computed), (unsigned long long)atomic_load(&s->hits),
        (unsigned long long)atomic_load(&s->joined), (unsigned long long)atomic_load(&s->rejected),
        (unsigned long long)atomic_load(&s->failed), atomic_load(&s->queued),
        atomic_load(&s->running));
    if (ctx->json_pool != NULL && n > 0 && n < 4096) {
        struct api_json_pool_stats *j = api_json_pool_stats(ctx->json_pool);
        snprintf(text + n, 4096 - (size_t)n,
                 "# HELP idmatd_json_parses_total Large JSON bodies handed to a parse worker.\n"
                 "# TYPE idmatd_json_parses_total counter\n"
                 "idmatd_json_parses_total %llu\n"
                 "# HELP idmatd_json_parses_rejected_total Large JSON bodies refused because "
                 "every parse worker was busy and the queue full.\n"
                 "# TYPE idmatd_json_parses_rejected_total counter\n"
                 "idmatd_json_parses_rejected_total %llu\n"
                 "# HELP idmatd_json_parses_queued Large JSON bodies waiting for a parse worker.\n"
                 "# TYPE idmatd_json_parses_queued gauge\n"
                 "idmatd_json_parses_queued %u\n"
                 "# HELP idmatd_json_parses_running Large JSON bodies being parsed, validated and "
                 "stored.\n"
                 "# TYPE idmatd_json_parses_running gauge\n"
                 "idmatd_json_parses_running %u\n",
                 (unsigned long long)atomic_load(&j->started),
                 (unsigned long long)atomic_load(&j->rejected), atomic_load(&j->queued),
                 atomic_load(&j->running));
    }
    return text;
}

void
api_metrics(struct api_request *req, struct api_response *res)
{
    char *text = api_metrics_text(req->ctx);
    if (text == NULL) {
        api_db_failure(res, DB_NOMEM);
        return;
    }
    res->status = 200;
    res->content_type = "text/plain; version=0.0.4";
    res->body = text;
    res->body_len = strlen(text);
    api_header_add(res, "Cache-Control", "no-store");
}
