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
#include "idm_entity.h"
#include "work_pool.h"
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

/* Whether Accept names image/webp with a q above 0. Each element is "type;param;param" up to
 * its comma; only its own parameters count, and q=0, q=0.0, q=0.000 all mean "not this". */
bool
api_accepts_webp(const char *accept)
{
    for (const char *p = accept; p && *p;) {
        p += strspn(p, " \t,");
        const char *end = p + strcspn(p, ",");
        size_t type = strcspn(p, "; \t,");
        const char *webp = img_format_mime(IMG_FORMAT_WEBP);
        if (type == strlen(webp) && strncasecmp(p, webp, type) == 0) {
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

/* The texture's declared std edge (R-TEX-6: 1024, or 2048 for large patterns); 0: none. */
static uint32_t
std_edge_of(const struct db_entity *tex)
{
    return tex->doc != NULL ? idm_texture_std_edge(tex->doc, strlen(tex->doc)) : 0;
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
    int n = snprintf(spec->settings, sizeof spec->settings, "%s|%s", settings, pipeline);
    if (n < 0 || (size_t)n >= sizeof spec->settings)
        return false;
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

const char *
api_image_cache_control(bool is_private, bool versioned)
{
    if (versioned)
        return is_private ? "private, max-age=31536000, immutable"
                          : "public, max-age=31536000, immutable";
    return is_private ? "private, no-cache" : "no-cache";
}

bool
api_image_version_check(struct api_request *req, struct api_response *res, const char *etag,
                        bool *versioned)
{
    const char *v = api_query(req, "v");
    *versioned = v != NULL;
    size_t n = strlen(etag);
    if (v == NULL || (n >= 2 && strlen(v) == n - 2 && memcmp(v, etag + 1, n - 2) == 0))
        return true;
    api_problem_at(res, 404, "R-API-VERSION", "query", "v",
                   "this version of the image is no longer current: read the image's URL "
                   "without ?v= (or the listing) for the current one");
    return false;
}

/* What a cache may do with a derivative: only an answer that is the derivative (200, 304) says
 * so, never a refusal (422) or a 503, which must not be kept under the ETag. */
static void
add_cache_headers(struct api_response *res, const char *etag, bool is_private, bool versioned)
{
    api_header_add(res, "ETag", etag);
    api_header_add(res, "Cache-Control", api_image_cache_control(is_private, versioned));
}

/* Answers a stored derivative: its blob by sendfile, with its real size. DB_NOT_FOUND (nothing
 * answered) when its file went since its row was read: evicted meanwhile. */
static enum db_result
answer_derivative(struct api_request *req, struct api_response *res, const struct db_derivative *d,
                  enum img_format f, const char *etag, bool is_private, bool versioned)
{
    int fd = -1;
    uint64_t size = 0;
    enum db_result r = db_blob_open(req->ctx->db, d->sha256, &fd, &size);
    if (r == DB_NOT_FOUND)
        return r;
    if (r != DB_OK) {
        api_db_failure(res, r);
        return r;
    }
    char buf[32];
    api_file(res, 200, img_format_mime(f), fd, 0, size);
    snprintf(buf, sizeof buf, "%u", d->width);
    api_header_add(res, "X-Image-Width", buf);
    snprintf(buf, sizeof buf, "%u", d->height);
    api_header_add(res, "X-Image-Height", buf);
    add_cache_headers(res, etag, is_private, versioned);
    return DB_OK;
}

/* A request parked until its derivative is made. */
struct parked {
    struct api_deferred base; /* first: the server sees only this */
    struct api_derive_job *job;
    enum img_format format;
    char etag[64];
    bool is_private, versioned;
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
    if (r == IMG_OK && answer_derivative(req, res, &made, p->format, p->etag, p->is_private,
                                         p->versioned) != DB_NOT_FOUND)
        return;
    if (r == IMG_OK) { /* made, and evicted before it was read: a cache far too small */
        api_problem(res, 503, NULL,
                    "the derivative was evicted before it could be sent; try again");
        api_retry_after(res, API_RETRY_BUSY_S);
        return;
    }
    if (r == IMG_NOMEM || r == IMG_IO || r == IMG_INVALID) {
        api_problem(res, 503, NULL, "the derivative could not be made now; try again");
        api_retry_after(res, API_RETRY_QUEUE_S);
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

/* What a derivative GET answers: the derivative's spec and ETag, or the upload that is the
 * answer itself (exact: an upload of exactly this map and resolution). */
struct pick {
    struct candidate c;
    const struct db_image *src;
    struct api_derive_spec spec;
    char etag[64];
};

/* Picks the source of tex's map at resolution and makes the spec for format f (UNKNOWN: the
 * source's own). DB_NOT_FOUND when the texture has no image of that map; DB_ERROR when the
 * settings cannot be described. */
static enum db_result
pick(const struct api_ctx *ctx, const struct db_entity *tex, enum img_map map,
     enum img_res resolution, enum img_format f, struct pick *out)
{
    memset(out, 0, sizeof *out);
    out->c = (struct candidate){.res = img_res_name(resolution),
                                .target = img_derive_edge(resolution, std_edge_of(tex))};
    enum db_result r = db_images_of_map(ctx->db, tex->id, img_map_name(map), consider, &out->c);
    if (r != DB_OK)
        return r;
    if (!out->c.have && !out->c.have_largest)
        return DB_NOT_FOUND;
    const struct db_image *src = out->c.have ? &out->c.best : &out->c.largest;
    out->src = src;
    /* One resolution name, one size: the upload of exactly this resolution fixes it, and another
     * format of it is a conversion at that size, never a resize to the nominal edge. */
    uint32_t edge =
        out->c.exact || out->c.target > longer_edge(src) ? longer_edge(src) : out->c.target;
    if (f == IMG_FORMAT_UNKNOWN)
        f = img_format_of_name(src->format);
    if (f == IMG_FORMAT_UNKNOWN)
        f = IMG_FORMAT_JPEG;
    if (!make_spec(ctx, src->sha256, map, edge, f, &out->spec))
        return DB_ERROR;
    derivative_etag(out->spec.key, out->etag, sizeof out->etag);
    return DB_OK;
}

/* Answers the derivative of spec (its strong ETag etag): 304, the cached blob, or a miss
 * computed off this thread while the request is parked. */
static void
serve_spec(struct api_request *req, struct api_response *res, const struct db_project *p,
           const struct api_derive_spec *spec, const char *etag)
{
    enum img_format f = spec->opts.format;
    bool versioned;
    if (!api_image_version_check(req, res, etag, &versioned))
        return;
    if (api_not_modified(req, etag)) {
        api_answer_not_modified(res, NULL);
        add_cache_headers(res, etag, p->is_private, versioned);
        return;
    }
    struct api_derive_stats *stats = api_derive_pool_stats(req->ctx->derive);
    struct db_derivative hit;
    enum db_result r = db_derivative_get(req->ctx->db, spec->key, &hit);
    if (r == DB_OK && api_blob_defer(req, res, hit.sha256))
        return; /* its object comes from S3 first: on a worker */
    if (r == DB_OK) {
        r = answer_derivative(req, res, &hit, f, etag, p->is_private, versioned);
        if (r != DB_NOT_FOUND) { /* else evicted since the row was read: made anew */
            if (r == DB_OK)
                atomic_fetch_add(&stats->hits, 1);
            return;
        }
    } else if (r != DB_NOT_FOUND) {
        api_db_failure(res, r);
        return;
    }
    if (req->on_worker) { /* evicted since the look on the HTTP thread: no parking here */
        api_problem(res, 503, NULL, "the derivative was evicted meanwhile; try again");
        api_retry_after(res, API_RETRY_BUSY_S);
        return;
    }
    /* a miss: computed once, off this thread */
    atomic_fetch_add(&stats->misses, 1);
    bool full = false;
    struct parked *park = calloc(1, sizeof *park);
    if (park != NULL)
        park->job = api_derive_submit(req->ctx->derive, spec, &full);
    if (park == NULL || park->job == NULL) {
        free(park);
        api_problem(res, 503, NULL,
                    full ? "every derivative worker is busy and the queue is full; try again"
                         : "out of memory");
        api_retry_after(res, API_RETRY_BUSY_S);
        return;
    }
    park->base = (struct api_deferred){parked_arm, parked_finish, parked_release};
    park->format = f;
    snprintf(park->etag, sizeof park->etag, "%s", etag);
    park->is_private = p->is_private;
    park->versioned = versioned;
    res->deferred = &park->base;
}

void
api_derivative_get(struct api_request *req, struct api_response *res, const struct db_project *p,
                   const struct db_entity *tex, enum img_map map, enum img_res resolution,
                   enum img_format f)
{
    /* 1. the format: named, or negotiated */
    bool negotiated = f == IMG_FORMAT_UNKNOWN;
    if (negotiated && api_accepts_webp(api_header(req, "Accept")))
        f = IMG_FORMAT_WEBP;

    /* 2. the source, the key, and with it the ETag: a revalidation needs no pixels */
    struct pick *pk = malloc(sizeof *pk);
    if (pk == NULL) {
        api_db_failure(res, DB_NOMEM);
        return;
    }
    enum db_result r = pick(req->ctx, tex, map, resolution, f, pk);
    if (r == DB_NOT_FOUND) {
        char detail[200];
        snprintf(detail, sizeof detail, "texture '%s' has no %s image to make this from", tex->name,
                 img_map_name(map));
        api_problem_at(res, 404, "R-API-NOT-FOUND", "path", res->instance, detail);
        goto out;
    }
    if (r == DB_ERROR) {
        api_problem(res, 500, NULL, "cannot describe the derivative's settings");
        goto out;
    }
    if (r != DB_OK) {
        api_db_failure(res, r);
        goto out;
    }
    if (negotiated)
        api_header_add(res, "Vary", "Accept");
    serve_spec(req, res, p, &pk->spec, pk->etag);
out:
    free(pk);
}

bool
api_img_map_of(const char *name, enum img_map *out)
{
    for (int m = IMG_MAP_DIFFUSE; m <= IMG_MAP_ALPHA; m++)
        if (strcmp(img_map_name((enum img_map)m), name) == 0) {
            *out = (enum img_map)m;
            return true;
        }
    return false;
}

enum db_result
api_image_ref(const struct api_ctx *ctx, const char *project, const struct db_entity *tex,
              enum img_map map, enum img_res resolution, enum img_format f,
              struct api_image_ref *out)
{
    memset(out, 0, sizeof *out);
    struct pick *pk = malloc(sizeof *pk);
    if (pk == NULL)
        return DB_NOMEM;
    enum db_result r = pick(ctx, tex, map, resolution, f, pk);
    int n = -1;
    out->format = pk->spec.opts.format;
    /* the upload answers for itself, in its own format: its own name and ETag */
    if (r == DB_OK && pk->c.exact && pk->spec.opts.format == img_format_of_name(pk->src->format)) {
        out->upload = true;
        snprintf(out->sha256, sizeof out->sha256, "%s", pk->src->sha256);
        n = snprintf(out->url, sizeof out->url, "/v1/projects/%s/textures/%s/images/%s?v=%s",
                     project, tex->name, pk->src->file_name, pk->src->sha256);
    } else if (r == DB_OK) {
        out->spec = pk->spec;
        n = snprintf(out->url, sizeof out->url,
                     "/v1/projects/%s/textures/%s/images/%s_%s.%s?v=%.*s", project, tex->name,
                     img_map_name(map), img_res_name(resolution),
                     img_format_ext(pk->spec.opts.format), (int)strlen(pk->etag) - 2, pk->etag + 1);
    }
    if (r == DB_OK && (n < 0 || (size_t)n >= sizeof out->url))
        r = DB_ERROR;
    free(pk);
    return r;
}

enum db_result
api_image_url(const struct api_ctx *ctx, const char *project, const struct db_entity *tex,
              enum img_map map, enum img_res resolution, enum img_format f, char *url, size_t len)
{
    struct api_image_ref *ref = malloc(sizeof *ref);
    if (ref == NULL)
        return DB_NOMEM;
    enum db_result r = api_image_ref(ctx, project, tex, map, resolution, f, ref);
    if (r == DB_OK && (size_t)snprintf(url, len, "%s", ref->url) >= len)
        r = DB_ERROR;
    free(ref);
    return r;
}

/* The settings of a packed derivative as the cache key and db_derive_settings_set have them:
 * "pack/1 png z2|<pipeline>". */
static bool
packed_settings(const struct api_ctx *ctx, enum img_pack kind, struct api_derive_spec *spec)
{
    char settings[128], pipeline[160];
    spec->opts = opts_for(ctx, IMG_FORMAT_PNG);
    if (img_pack_settings(kind, &spec->opts, settings, sizeof settings) < 0 ||
        img_derive_pipeline_id(pipeline, sizeof pipeline) < 0)
        return false;
    int n = snprintf(spec->settings, sizeof spec->settings, "%s|%s", settings, pipeline);
    return n > 0 && (size_t)n < sizeof spec->settings;
}

enum db_result
api_packed_ref(const struct api_ctx *ctx, const char *project, const char *material,
               enum img_pack kind, const struct db_entity *tex_a, const struct db_entity *tex_b,
               enum img_res resolution, struct api_image_ref *out)
{
    memset(out, 0, sizeof *out);
    enum img_map maps[2];
    img_pack_maps(kind, &maps[0], &maps[1]);
    const struct db_entity *texs[2] = {kind == IMG_PACK_ALPHA ? NULL : tex_a, tex_b};
    struct pick *pk = malloc(sizeof *pk);
    if (pk == NULL)
        return DB_NOMEM;
    struct api_derive_spec *spec = &out->spec;
    char *sources[2] = {spec->source, spec->source2};
    uint32_t edge = 0;
    enum db_result r = DB_OK;
    for (int i = 0; i < 2 && r == DB_OK; i++) {
        if (texs[i] == NULL)
            continue;
        r = pick(ctx, texs[i], maps[i], resolution, IMG_FORMAT_PNG, pk);
        if (r == DB_NOT_FOUND) { /* that channel is white */
            r = DB_OK;
            continue;
        }
        if (r == DB_OK) {
            snprintf(sources[i], DB_SHA256_HEX_LEN + 1, "%s", pk->src->sha256);
            if (pk->spec.edge > edge)
                edge = pk->spec.edge;
        }
    }
    free(pk);
    if (r != DB_OK)
        return r;
    if (spec->source[0] == '\0' && spec->source2[0] == '\0')
        return DB_NOT_FOUND;
    if (!packed_settings(ctx, kind, spec))
        return DB_ERROR;
    spec->pack = kind;
    spec->map = maps[0];
    spec->edge = edge;
    out->format = IMG_FORMAT_PNG;
    int n = snprintf(spec->key, sizeof spec->key, "pack|%s|%s|%s|%u|%s", img_pack_name(kind),
                     spec->source[0] ? spec->source : "-", spec->source2[0] ? spec->source2 : "-",
                     edge, spec->settings);
    if (n < 0 || (size_t)n >= sizeof spec->key)
        return DB_ERROR;
    derivative_etag(spec->key, out->etag, sizeof out->etag);
    n = snprintf(out->url, sizeof out->url, "/v1/projects/%s/materials/%s/images/%s_%s.png?v=%.*s",
                 project, material, img_pack_name(kind), img_res_name(resolution),
                 (int)strlen(out->etag) - 2, out->etag + 1);
    return n > 0 && (size_t)n < sizeof out->url ? DB_OK : DB_ERROR;
}

void
api_packed_get(struct api_request *req, struct api_response *res, const struct db_project *p,
               const struct api_image_ref *ref)
{
    serve_spec(req, res, p, &ref->spec, ref->etag);
}

enum db_result
api_image_ref_open(const struct api_ctx *ctx, const struct api_image_ref *ref, int *fd,
                   uint64_t *size)
{
    *fd = -1;
    if (ref->upload)
        return db_blob_open(ctx->db, ref->sha256, fd, size);
    struct db_derivative hit;
    enum db_result r = db_derivative_get(ctx->db, ref->spec.key, &hit);
    if (r == DB_OK)
        r = db_blob_open(ctx->db, hit.sha256, fd, size);
    if (r != DB_NOT_FOUND)
        return r;
    bool full = false; /* queued for the next ask; nobody waits here */
    struct api_derive_job *job = api_derive_submit(ctx->derive, &ref->spec, &full);
    api_derive_release(&job);
    return DB_BUSY;
}

int64_t
api_map_links(struct api_request *req, const struct db_project *p, const cJSON *doc, cJSON *links)
{
    cJSON *maps = NULL;
    struct db_sha256 h;
    db_sha256_init(&h);
    for (size_t i = 0; i < IDM_MAP_COUNT; i++) {
        const char *param = idm_map_param(i);
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(doc, param);
        enum img_map map;
        if (!cJSON_IsString(v) || !api_img_map_of(idm_map_image(param), &map))
            continue;
        struct db_entity tex;
        if (db_entity_get(req->ctx->db, p->id, v->valuestring, &tex) != DB_OK)
            continue;
        char url[800];
        bool ok =
            tex.kind == DB_TEXTURE && api_image_url(req->ctx, p->name, &tex, map, IMG_RES_STD,
                                                    IMG_FORMAT_UNKNOWN, url, sizeof url) == DB_OK;
        if (ok && (maps != NULL || (maps = cJSON_AddObjectToObject(links, "maps")) != NULL)) {
            cJSON_AddStringToObject(maps, param, url);
            db_sha256_update(&h, url, strlen(url) + 1);
        }
        db_entity_cleanup(&tex);
    }
    unsigned char d[32];
    db_sha256_final(&h, d);
    int64_t digest = 0;
    for (int i = 0; i < 7; i++)
        digest = digest << 8 | d[i];
    return maps != NULL ? digest | 1 : 0;
}

bool
api_derive_settings_record(const struct api_ctx *ctx)
{
    enum { N = (IMG_MAP_ALPHA + 1) * 3 + IMG_PACK_ALPHA };
    static char settings[N][DB_DERIVE_SETTINGS_MAX];
    const char *list[N];
    size_t n = 0;
    for (int m = IMG_MAP_DIFFUSE; m <= IMG_MAP_ALPHA; m++)
        for (int f = IMG_FORMAT_JPEG; f <= IMG_FORMAT_WEBP; f++) {
            struct api_derive_spec spec;
            if (!make_spec(ctx, "", (enum img_map)m, 1, (enum img_format)f, &spec))
                return false;
            snprintf(settings[n], sizeof settings[n], "%s", spec.settings);
            list[n] = settings[n];
            n++;
        }
    for (int k = IMG_PACK_METALLIC_ROUGHNESS; k <= IMG_PACK_ALPHA; k++) {
        struct api_derive_spec spec;
        if (!packed_settings(ctx, (enum img_pack)k, &spec))
            return false;
        snprintf(settings[n], sizeof settings[n], "%s", spec.settings);
        list[n] = settings[n];
        n++;
    }
    return db_derive_settings_set(ctx->db, list, n) == DB_OK;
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
            continue; /* (a file evicted meanwhile is made again on its first GET) */
        bool full;
        struct api_derive_job *job = api_derive_submit(ctx->derive, &spec, &full);
        api_derive_release(&job); /* nobody waits: the cache is the point */
    }
}
