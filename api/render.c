/*
 * What clients render: GET /v1/projects/{project}/materials/{name}/resolved (the effective
 * material on the movement-data level, idm_render.h, with the versioned URLs of its images),
 * .../gltf (the material as a glTF 2.0 asset, idm_gltf.h; ?embed=glb as one .glb) and
 * .../images/<kind>_<res>.png (the packed derivatives the asset points at, img_pack.h). All
 * read the material, its metamaterial and the textures and mappings they name from db through
 * one lookup. /resolved and /gltf answer with a strong ETag made from the answer's own bytes:
 * everything the answer depends on (documents, revisions, image URLs carrying the derivatives'
 * keys) is in those bytes, so the tag changes exactly when the answer does, and a 304 costs
 * some reads but never a pixel.
 *
 * A .glb is assembled from stored files and cached derivatives only: when one it needs is not
 * cached yet it is queued and the answer is 503 with Retry-After (no HTTP thread waits, and no
 * request is parked on several jobs at once); the asset's own image URLs wait for theirs.
 *
 * Query parameters (each bad value is 400 R-API-QUERY naming the parameter):
 *   res=low|std|high (default std): the resolution of the image URLs;
 *   format=jpg|png|webp (default: each source's own format; glTF: jpg|png, and a WebP source
 *     as PNG, since core glTF reads PNG and JPEG only);
 *   patch=W,H: the geometry's patch size in metres (two positive finite decimals up to 1e6),
 *     from which a mapping is generated (R-META-4, R-SIZE-1, R-TEX-7);
 *   profile=phong|pbr (default pbr, everything): phong keeps only what R-PROF-1 carries.
 */
#define _GNU_SOURCE /* memrchr */
#include "handlers.h"

#include "db_images.h"
#include "idm_gltf.h"
#include "idm_json.h"
#include "idm_render.h"
#include "idm_util.h"
#include "img_check.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

/* Textures and mappings a material can name: its 8 maps and 3 mappings, and its
 * metamaterial's. */
#define LOOKUP_MAX 24

struct tex_slot {
    struct db_entity ent;
    cJSON *doc;
    struct idm_image_info *images;
    char (*strings)[2][DB_IMAGE_MAP_MAX + 1]; /* map and res of images[i] */
    size_t n, cap;
    struct idm_texture_info info;
};

struct map_slot {
    char name[DB_NAME_MAX + 1];
    cJSON *doc; /* NULL: no mapping of that name */
};

struct lookup {
    struct api_request *req;
    const struct db_project *p;
    struct tex_slot tex[LOOKUP_MAX];
    size_t ntex;
    char missing[LOOKUP_MAX][DB_NAME_MAX + 1]; /* names that are no texture */
    size_t nmissing;
    struct map_slot maps[LOOKUP_MAX];
    size_t nmaps;
    bool nomem;
};

/* The query of a request, parsed. */
struct render_query {
    enum img_res res;
    enum img_format format; /* IMG_FORMAT_UNKNOWN: the source's */
    struct idm_render_options opt;
    const char *embed; /* gltf: "glb" or NULL */
};

/* The stored document with its Name: caller frees. */
static cJSON *
document_with_name(const struct db_entity *e)
{
    cJSON *doc = api_stored_json(e->doc);
    if (doc == NULL)
        doc = cJSON_CreateObject();
    if (doc != NULL && !cJSON_HasObjectItem(doc, "Name"))
        cJSON_AddStringToObject(doc, "Name", e->name);
    return doc;
}

static void
collect_image(void *arg, const struct db_image *im)
{
    struct tex_slot *t = arg;
    if (t->n == t->cap) {
        size_t cap = t->cap ? 2 * t->cap : 8;
        struct idm_image_info *images = realloc(t->images, cap * sizeof *images);
        if (images != NULL)
            t->images = images;
        void *strings = images ? realloc(t->strings, cap * sizeof *t->strings) : NULL;
        if (strings == NULL) {
            t->cap = SIZE_MAX; /* marks the failure: nothing more is added */
            return;
        }
        t->strings = strings;
        t->cap = cap;
    }
    if (t->n >= t->cap)
        return;
    struct idm_image_info *info = &t->images[t->n];
    snprintf(t->strings[t->n][0], sizeof t->strings[t->n][0], "%s", im->map);
    snprintf(t->strings[t->n][1], sizeof t->strings[t->n][1], "%s", im->res);
    *info = (struct idm_image_info){.width = (int)im->width, .height = (int)im->height};
    info->has_mean = strcmp(im->map, "diffuse") == 0 && api_image_mean(im, info->mean);
    t->n++;
}

static struct tex_slot *
find_texture(struct lookup *l, const char *name)
{
    for (size_t i = 0; i < l->ntex; i++)
        if (strcasecmp(l->tex[i].ent.name, name) == 0)
            return &l->tex[i];
    for (size_t i = 0; i < l->nmissing; i++)
        if (strcasecmp(l->missing[i], name) == 0)
            return NULL;
    if (l->ntex == LOOKUP_MAX || l->nmissing == LOOKUP_MAX)
        return NULL;
    struct tex_slot *t = &l->tex[l->ntex];
    memset(t, 0, sizeof *t);
    if (db_entity_get(l->req->ctx->db, l->p->id, name, &t->ent) != DB_OK) {
        snprintf(l->missing[l->nmissing++], sizeof l->missing[0], "%s", name);
        return NULL;
    }
    if (t->ent.kind != DB_TEXTURE) {
        db_entity_cleanup(&t->ent);
        snprintf(l->missing[l->nmissing++], sizeof l->missing[0], "%s", name);
        return NULL;
    }
    t->doc = api_stored_json(t->ent.doc);
    if (db_image_list(l->req->ctx->db, t->ent.id, collect_image, t) != DB_OK || t->cap == SIZE_MAX)
        l->nomem = true;
    if (t->cap == SIZE_MAX)
        t->n = 0;
    for (size_t i = 0; i < t->n; i++) {
        t->images[i].map = t->strings[i][0];
        t->images[i].res = t->strings[i][1];
    }
    t->info = (struct idm_texture_info){t->ent.name, t->doc, t->images, t->n};
    l->ntex++;
    return t;
}

static const struct idm_texture_info *
lookup_texture(void *ctx, const char *name)
{
    struct tex_slot *t = find_texture(ctx, name);
    return t ? &t->info : NULL;
}

static const cJSON *
lookup_mapping(void *ctx, const char *name)
{
    struct lookup *l = ctx;
    for (size_t i = 0; i < l->nmaps; i++)
        if (strcasecmp(l->maps[i].name, name) == 0)
            return l->maps[i].doc;
    if (l->nmaps == LOOKUP_MAX)
        return NULL;
    struct map_slot *m = &l->maps[l->nmaps++];
    snprintf(m->name, sizeof m->name, "%s", name);
    m->doc = NULL;
    struct db_entity e;
    if (db_entity_get(l->req->ctx->db, l->p->id, name, &e) != DB_OK)
        return NULL;
    if (e.kind == DB_MAPPING)
        m->doc = document_with_name(&e);
    db_entity_cleanup(&e);
    return m->doc;
}

static void
lookup_cleanup(struct lookup *l)
{
    for (size_t i = 0; i < l->ntex; i++) {
        db_entity_cleanup(&l->tex[i].ent);
        cJSON_Delete(l->tex[i].doc);
        free(l->tex[i].images);
        free(l->tex[i].strings);
    }
    for (size_t i = 0; i < l->nmaps; i++)
        cJSON_Delete(l->maps[i].doc);
    l->ntex = l->nmaps = 0;
}

/* ---- the query ----------------------------------------------------------------------- */

static bool
bad_query(struct api_response *res, const char *name, const char *detail)
{
    api_problem_at(res, 400, "R-API-QUERY", "query", name, detail);
    return false;
}

/* A decimal in metres for patch: finite, above 0 and at most 1e6 (a kilometre-sized patch is
 * no geometry's). */
static bool
patch_number(const char *s, size_t n, double *out)
{
    char buf[32];
    if (n == 0 || n >= sizeof buf)
        return false;
    memcpy(buf, s, n);
    buf[n] = '\0';
    if (strspn(buf, "0123456789.eE+-") != n)
        return false; /* no "inf", "nan", hex floats or blanks */
    char *end;
    double v = strtod(buf, &end);
    if (*end != '\0' || !isfinite(v) || v <= 0 || v > 1e6)
        return false;
    *out = v;
    return true;
}

static bool
parse_query(struct api_request *req, struct api_response *res, bool gltf, struct render_query *q)
{
    memset(q, 0, sizeof *q);
    q->res = IMG_RES_STD;
    q->format = IMG_FORMAT_UNKNOWN;
    const char *v = api_query(req, "res");
    if (v != NULL) {
        if (strcmp(v, "low") == 0)
            q->res = IMG_RES_LOW;
        else if (strcmp(v, "high") == 0)
            q->res = IMG_RES_HIGH;
        else if (strcmp(v, "std") != 0)
            return bad_query(res, "res", "res must be low, std or high");
    }
    if ((v = api_query(req, "format")) != NULL) {
        if (strcmp(v, "jpg") == 0 || strcmp(v, "jpeg") == 0)
            q->format = IMG_FORMAT_JPEG;
        else if (strcmp(v, "png") == 0)
            q->format = IMG_FORMAT_PNG;
        else if (strcmp(v, "webp") == 0 && !gltf)
            q->format = IMG_FORMAT_WEBP;
        else
            return bad_query(res, "format",
                             gltf ? "format must be jpg or png (core glTF reads no WebP)"
                                  : "format must be jpg, png or webp");
    }
    if ((v = api_query(req, "patch")) != NULL) {
        const char *comma = strchr(v, ',');
        if (comma == NULL || !patch_number(v, (size_t)(comma - v), &q->opt.patch[0]) ||
            !patch_number(comma + 1, strlen(comma + 1), &q->opt.patch[1]))
            return bad_query(res, "patch",
                             "patch must be W,H: the geometry's patch width and height in metres, "
                             "two decimals above 0 and at most 1000000");
        q->opt.has_patch = true;
    }
    if ((v = api_query(req, "profile")) != NULL) {
        if (strcmp(v, "phong") == 0)
            q->opt.profile = IDM_PROFILE_PHONG;
        else if (strcmp(v, "pbr") != 0)
            return bad_query(res, "profile", "profile must be phong or pbr");
    }
    if (gltf && (v = api_query(req, "embed")) != NULL) {
        if (strcmp(v, "glb") != 0)
            return bad_query(res, "embed", "embed must be glb");
        q->embed = v;
    }
    return true;
}

/* ---- the effective material ------------------------------------------------------------ */

/* What both routes start from. */
struct render {
    struct db_project p;
    struct db_entity e;
    bool have_p, have_e;
    cJSON *doc, *meta, *effective;
    struct lookup lookup;
    struct idm_report report;
    struct render_query q;
};

static void
render_cleanup(struct render *r)
{
    cJSON_Delete(r->doc);
    cJSON_Delete(r->meta);
    cJSON_Delete(r->effective);
    lookup_cleanup(&r->lookup);
    idm_report_cleanup(&r->report);
    if (r->have_e)
        db_entity_cleanup(&r->e);
    if (r->have_p)
        db_project_cleanup(&r->p);
}

/* Reads the material and what it names and makes the effective material; answers and returns
 * false on failure. */
static bool
render_begin(struct api_request *req, struct api_response *res, bool gltf, struct render *r)
{
    memset(r, 0, sizeof *r);
    idm_report_init(&r->report, 0);
    if (!parse_query(req, res, gltf, &r->q))
        return false;
    if (!(r->have_p = api_find_project(req, res, &r->p)))
        return false;
    if (!(r->have_e = api_find_entity(req, res, &r->p, DB_MATERIAL, &r->e)))
        return false;
    r->lookup.req = req;
    r->lookup.p = &r->p;
    r->doc = document_with_name(&r->e);
    const cJSON *m = cJSON_GetObjectItemCaseSensitive(r->doc, "Metamaterial");
    struct db_entity meta;
    if (cJSON_IsString(m) && db_entity_get(req->ctx->db, r->p.id, m->valuestring, &meta) == DB_OK) {
        if (meta.kind == DB_METAMATERIAL)
            r->meta = document_with_name(&meta);
        db_entity_cleanup(&meta);
    }
    struct idm_render_lookup lookup = {lookup_texture, lookup_mapping, &r->lookup};
    enum idm_result ir = r->doc ? idm_material_effective(r->doc, r->meta, &lookup, &r->q.opt,
                                                         &r->effective, &r->report)
                                : IDM_NOMEM;
    if (ir != IDM_OK || r->lookup.nomem) {
        api_db_failure(res, DB_NOMEM);
        return false;
    }
    return true;
}

/* The versioned URL of map parameter entry's image (texture, map) at the query's resolution
 * and format; false when there is none. */
static bool
image_url(struct api_request *req, struct render *r, const char *texture, const char *map_name,
          enum img_format f, char *url, size_t len)
{
    enum img_map map;
    struct tex_slot *t = texture ? find_texture(&r->lookup, texture) : NULL;
    return t != NULL && api_img_map_of(map_name, &map) &&
           api_image_url(req->ctx, r->p.name, &t->ent, map, r->q.res, f, url, len) == DB_OK;
}

/* Adds Url to every map entry of the effective material. */
static void
add_urls(struct api_request *req, struct render *r)
{
    for (size_t i = 0; i < IDM_MAP_COUNT; i++) {
        cJSON *entry = cJSON_GetObjectItemCaseSensitive(r->effective, idm_map_param(i));
        const cJSON *tex = cJSON_GetObjectItemCaseSensitive(entry, "Texture");
        const cJSON *map = cJSON_GetObjectItemCaseSensitive(entry, "Map");
        char url[800];
        if (cJSON_IsString(tex) && cJSON_IsString(map) &&
            image_url(req, r, tex->valuestring, map->valuestring, r->q.format, url, sizeof url))
            cJSON_AddStringToObject(entry, "Url", url);
    }
}

/* The ETag of an answer: the material's version extended by a digest of the body. */
static void
answer_etag(struct api_request *req, const struct render *r, const void *body, size_t len, char tag,
            char *etag, size_t n)
{
    unsigned char d[32];
    db_sha256(body, len, d);
    uint64_t digest = 0;
    for (int i = 0; i < 8; i++)
        digest = digest << 8 | d[i];
    api_etag(req->ctx, etag, n, r->p.id, r->e.revision);
    api_etag_extend(req->ctx, etag, n, tag, (int64_t)(digest >> 1));
}

/* Answers body (malloc'd, taken) with its ETag, or 304. */
static void
answer_body(struct api_request *req, struct api_response *res, const struct render *r, char *body,
            size_t len, const char *content_type, char tag)
{
    char etag[64];
    answer_etag(req, r, body, len, tag, etag, sizeof etag);
    if (api_not_modified(req, etag)) {
        free(body);
        api_answer_not_modified(res, etag);
        return;
    }
    res->status = 200;
    res->content_type = content_type;
    res->body = body;
    res->body_len = len;
    api_header_add(res, "ETag", etag);
}

void
api_material_resolved(struct api_request *req, struct api_response *res)
{
    struct render r;
    if (!render_begin(req, res, false, &r))
        goto out;
    add_urls(req, &r);
    char self[420], material[400];
    snprintf(material, sizeof material, "/v1/projects/%s/materials/%s", r.p.name, r.e.name);
    snprintf(self, sizeof self, "%s/resolved", material);
    cJSON *body = cJSON_CreateObject(), *effective = r.effective;
    r.effective = NULL; /* idm_json_add takes it, into the body or freed */
    bool ok = body != NULL && cJSON_AddStringToObject(body, "name", r.e.name) != NULL;
    ok = idm_json_add(ok ? body : NULL, "resolved", effective) && ok;
    cJSON *links = ok ? cJSON_AddObjectToObject(body, "links") : NULL;
    ok = ok && links != NULL && cJSON_AddStringToObject(links, "self", self) != NULL &&
         cJSON_AddStringToObject(links, "material", material) != NULL &&
         idm_json_add(body, "warnings", api_issues_json(&r.report, IDM_WARNING));
    if (!ok) {
        cJSON_Delete(body);
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    char *text = idm_json_print(body, NULL);
    cJSON_Delete(body);
    if (text == NULL) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    answer_body(req, res, &r, text, strlen(text), "application/json", 'r');
out:
    render_cleanup(&r);
}

/* ---- glTF ------------------------------------------------------------------------------ */

/* The images of one asset, in the order idm_gltf_material_asset asks for their URIs. */
#define GLTF_IMAGES_MAX 8

struct gltf_images {
    struct api_request *req;
    struct render *r;
    struct api_image_ref refs[GLTF_IMAGES_MAX];
    size_t n;
    bool failed; /* a URI could not be made (not memory): answered 500 */
};

static const struct db_entity *
texture_entity(struct render *r, const char *name)
{
    struct tex_slot *t = name ? find_texture(&r->lookup, name) : NULL;
    return t ? &t->ent : NULL;
}

/* url ("/v1/projects/{p}/textures/Oak/images/diffuse_std.jpg?v=...") relative to the asset's
 * own URL (.../projects/{p}/materials/{m}/gltf): "../../textures/Oak/images/...". A loader
 * resolves it against the asset's folder, whether it follows RFC 3986 or simply appends (as
 * three.js's GLTFLoader does, which turned a path-absolute "/v1/..." into ".../{m}//v1/..."). */
static char *
asset_relative(const char *url)
{
    static const char projects[] = "/v1/projects/";
    const char *rest = strncmp(url, projects, sizeof projects - 1) == 0
                           ? strchr(url + sizeof projects - 1, '/')
                           : NULL;
    if (rest == NULL)
        return strdup(url);
    size_t n = strlen(rest) + sizeof "../..";
    char *out = malloc(n);
    if (out != NULL)
        snprintf(out, n, "../..%s", rest);
    return out;
}

static char *
gltf_uri(void *ctx, const struct idm_gltf_image *im)
{
    struct gltf_images *g = ctx;
    struct render *r = g->r;
    if (g->n == GLTF_IMAGES_MAX) {
        g->failed = true;
        return NULL;
    }
    struct api_image_ref *ref = &g->refs[g->n];
    enum img_pack kind = img_pack_of(im->image);
    enum img_map map;
    enum db_result dr;
    if (kind != IMG_PACK_NONE) {
        dr = api_packed_ref(g->req->ctx, r->p.name, r->e.name, kind, texture_entity(r, im->texture),
                            texture_entity(r, im->texture2), r->q.res, ref);
    } else if (api_img_map_of(im->image, &map) && texture_entity(r, im->texture) != NULL) {
        /* core glTF reads PNG and JPEG; sheen keeps its alpha (roughness) in PNG */
        enum img_format f = map == IMG_MAP_SHEEN ? IMG_FORMAT_PNG : r->q.format;
        const struct db_entity *tex = texture_entity(r, im->texture);
        dr = api_image_ref(g->req->ctx, r->p.name, tex, map, r->q.res, f, ref);
        if (dr == DB_OK && ref->format == IMG_FORMAT_WEBP)
            dr = api_image_ref(g->req->ctx, r->p.name, tex, map, r->q.res, IMG_FORMAT_PNG, ref);
    } else {
        dr = DB_NOT_FOUND;
    }
    char *uri = dr == DB_OK ? asset_relative(ref->url) : NULL;
    if (dr == DB_OK)
        g->n++;
    else if (dr != DB_NOMEM)
        g->failed = true;
    return uri;
}

/* The bytes of every image of the asset for idm_glb_pack. *busy: one is a derivative not made
 * yet (queued now). Returns false on any failure; the caller frees data[i]. */
static bool
read_images(struct gltf_images *g, unsigned char **data, struct idm_glb_image *images, bool *busy)
{
    bool ok = true;
    *busy = false;
    for (size_t i = 0; i < g->n; i++) {
        int fd = -1;
        uint64_t size = 0;
        enum db_result dr = api_image_ref_open(g->req->ctx, &g->refs[i], &fd, &size);
        if (dr == DB_BUSY) {
            *busy = true; /* go on: every missing one is queued at once */
            continue;
        }
        if (dr != DB_OK || size == 0 || size > SIZE_MAX / 2 ||
            (data[i] = malloc((size_t)size)) == NULL) {
            if (fd >= 0)
                close(fd);
            ok = false;
            continue;
        }
        size_t got = 0;
        while (got < size) {
            ssize_t n = pread(fd, data[i] + got, (size_t)size - got, (off_t)got);
            if (n <= 0)
                break;
            got += (size_t)n;
        }
        close(fd);
        ok = ok && got == size;
        images[i] = (struct idm_glb_image){data[i], (size_t)size,
                                           g->refs[i].format == IMG_FORMAT_PNG ? "image/png"
                                                                               : "image/jpeg"};
    }
    return ok && !*busy;
}

void
api_material_gltf(struct api_request *req, struct api_response *res)
{
    struct render r;
    struct gltf_images *g = NULL;
    struct idm_gltf_asset asset = {0};
    unsigned char *data[GLTF_IMAGES_MAX] = {0};
    char *json = NULL;
    if (!render_begin(req, res, true, &r))
        goto out;
    if ((g = calloc(1, sizeof *g)) == NULL) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    g->req = req;
    g->r = &r;
    struct idm_gltf_options opt = {gltf_uri, g};
    enum idm_result ir = idm_gltf_material_asset(r.effective, &opt, &asset, &r.report);
    if (ir != IDM_OK || g->failed || g->n != asset.image_count) {
        if (ir == IDM_NOMEM && !g->failed)
            api_db_failure(res, DB_NOMEM);
        else
            api_problem(res, 500, NULL, "the glTF asset of this material cannot be made");
        goto out;
    }
    /* what glTF cannot carry, and the warnings of the effective material */
    cJSON *extras = cJSON_AddObjectToObject(cJSON_GetObjectItem(asset.json, "asset"), "extras");
    if (extras == NULL ||
        !idm_json_add(extras, "warnings", api_issues_json(&r.report, IDM_WARNING)) ||
        (json = idm_json_print(asset.json, NULL)) == NULL) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    size_t json_len = strlen(json);
    if (r.q.embed == NULL) {
        answer_body(req, res, &r, json, json_len, "model/gltf+json", 'j');
        json = NULL;
        goto out;
    }
    /* .glb: the ETag is the JSON's (its versioned URLs fix the images' bytes) */
    char etag[64];
    answer_etag(req, &r, json, json_len, 'g', etag, sizeof etag);
    if (api_not_modified(req, etag)) {
        api_answer_not_modified(res, etag);
        goto out;
    }
    struct idm_glb_image images[GLTF_IMAGES_MAX];
    bool busy;
    if (!read_images(g, data, images, &busy)) {
        if (busy) {
            api_problem(res, 503, NULL,
                        "an image of this asset is still being made; it is queued: try again");
            api_header_add(res, "Retry-After", "1");
        } else {
            api_problem(res, 500, NULL, "a stored image of this asset cannot be read");
        }
        goto out;
    }
    unsigned char *glb = NULL;
    size_t glb_len = 0;
    if (idm_glb_pack(&asset, images, g->n, &glb, &glb_len) != IDM_OK) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    res->status = 200;
    res->content_type = "model/gltf-binary";
    res->body = (char *)glb;
    res->body_len = glb_len;
    api_header_add(res, "ETag", etag);
out:
    for (size_t i = 0; i < GLTF_IMAGES_MAX; i++)
        free(data[i]);
    free(json);
    free(g);
    idm_gltf_asset_cleanup(&asset);
    render_cleanup(&r);
}

/* The texture of map parameter param of the effective material, or NULL. */
static const struct db_entity *
map_texture(struct render *r, const char *param)
{
    const cJSON *entry = cJSON_GetObjectItemCaseSensitive(r->effective, param);
    const cJSON *tex = cJSON_GetObjectItemCaseSensitive(entry, "Texture");
    return cJSON_IsString(tex) ? texture_entity(r, tex->valuestring) : NULL;
}

void
api_material_image(struct api_request *req, struct api_response *res)
{
    struct render r;
    struct api_image_ref *ref = NULL;
    /* <kind>_<res>.png */
    const char *file = req->n_params > 2 ? req->params[2] : "";
    char kind_name[32] = "";
    enum img_res resolution = IMG_RES_STD;
    const char *dot = strrchr(file, '.'),
               *us = dot ? memrchr(file, '_', (size_t)(dot - file)) : NULL;
    bool named = us != NULL && strcmp(dot, ".png") == 0 && (size_t)(us - file) < sizeof kind_name;
    if (named) {
        memcpy(kind_name, file, (size_t)(us - file));
        kind_name[us - file] = '\0';
        size_t rl = (size_t)(dot - us - 1);
        if (rl == 3 && strncmp(us + 1, "low", 3) == 0)
            resolution = IMG_RES_LOW;
        else if (rl == 4 && strncmp(us + 1, "high", 4) == 0)
            resolution = IMG_RES_HIGH;
        else if (rl != 3 || strncmp(us + 1, "std", 3) != 0)
            named = false;
    }
    enum img_pack kind = named ? img_pack_of(kind_name) : IMG_PACK_NONE;
    memset(&r, 0, sizeof r);
    if (kind == IMG_PACK_NONE) {
        api_problem_at(res, 404, "R-API-NOT-FOUND", "path", res->instance,
                       "a material's images are metallic_roughness, diffuse_alpha and alpha, "
                       "each <kind>_<low|std|high>.png");
        return;
    }
    if (!render_begin(req, res, false, &r))
        goto out;
    const struct db_entity *a =
        map_texture(&r, kind == IMG_PACK_METALLIC_ROUGHNESS ? "RoughnessMap" : "DiffuseMap");
    const struct db_entity *b =
        map_texture(&r, kind == IMG_PACK_METALLIC_ROUGHNESS ? "MetalnessMap" : "AlphaMap");
    if ((ref = malloc(sizeof *ref)) == NULL) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    enum db_result dr =
        kind == IMG_PACK_ALPHA && b == NULL
            ? DB_NOT_FOUND
            : api_packed_ref(req->ctx, r.p.name, r.e.name, kind, a, b, resolution, ref);
    if (dr == DB_NOT_FOUND) {
        char detail[200];
        snprintf(detail, sizeof detail, "material '%s' has no image to make %s from", r.e.name,
                 img_pack_name(kind));
        api_problem_at(res, 404, "R-API-NOT-FOUND", "path", res->instance, detail);
    } else if (dr != DB_OK) {
        api_db_failure(res, dr);
    } else {
        api_packed_get(req, res, &r.p, ref);
    }
out:
    free(ref);
    render_cleanup(&r);
}
