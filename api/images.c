/*
 * /v1/projects/{project}/textures/{name}/images[/{file}]: the image files of a texture, named
 * as the spec names them (R-TEX-5: <map>_<res>.<ext>), so that
 *   curl -T diffuse_std.jpg -H "Authorization: Bearer ..." .../textures/Oak/images/
 * uploads one. An upload arrives as a streamed, hashed temporary file; it is probed (format by
 * content, size limits before any pixel is allocated), decoded in full (a corrupt file is
 * refused, never half stored) row by row into the checks (R-PAR-1, R-TEX-2/4/6; img_scan.h),
 * freed of colour profiles (R-TEX-3, --icc), made durable as a blob, and only then recorded.
 * api_image_put runs on an upload worker (api_handle hands API_BODY_STREAM routes to
 * ctx->upload_pool), never on an HTTP thread.
 */
#include "handlers.h"

#include "api_image_check.h"
#include "idm_entity.h"
#include "idm_json.h"

#include "api_upload.h"
#include "db_images.h"
#include "img_check.h"
#include "img_probe.h"
#include "img_scan.h"

#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static cJSON *
image_json(const char *project, const char *texture, const struct db_image *im)
{
    char self[480];
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddStringToObject(doc, "file", im->file_name);
    cJSON_AddStringToObject(doc, "map", im->map);
    cJSON_AddStringToObject(doc, "res", im->res);
    cJSON_AddStringToObject(doc, "format", im->format);
    cJSON_AddNumberToObject(doc, "width", (double)im->width);
    cJSON_AddNumberToObject(doc, "height", (double)im->height);
    cJSON_AddNumberToObject(doc, "channels", im->channels);
    cJSON_AddNumberToObject(doc, "bytes", (double)im->bytes);
    cJSON_AddStringToObject(doc, "sha256", im->sha256);
    /* mean colour, warnings and the ICC action, as recorded at upload */
    cJSON *info = api_stored_json(im->info);
    cJSON *m;
    cJSON_ArrayForEach(m, info)
    {
        cJSON_AddItemToObject(doc, m->string, cJSON_Duplicate(m, true));
    }
    cJSON_Delete(info);
    cJSON *links = cJSON_AddObjectToObject(doc, "links");
    snprintf(self, sizeof self, "/v1/projects/%s/textures/%s/images/%s", project, texture,
             im->file_name);
    cJSON_AddStringToObject(links, "self", self);
    /* this very file for good: cacheable for a year, 404 once replaced */
    size_t n = strlen(self);
    snprintf(self + n, sizeof self - n, "?v=%s", im->sha256);
    cJSON_AddStringToObject(links, "versioned", self);
    return doc;
}

static void
image_etag(char *out, size_t len, const char *sha256)
{
    snprintf(out, len, "\"%s\"", sha256);
}

/* What If-Match / If-None-Match ask of the image (db_image_put's if_sha256), or
 * false after answering 412 for a malformed one. */
static bool
image_precondition(struct api_request *req, struct api_response *res, char *buf, size_t len,
                   const char **if_sha256)
{
    *if_sha256 = NULL;
    const char *im = api_header(req, "If-Match");
    const char *inm = api_header(req, "If-None-Match");
    if (inm != NULL && strcmp(inm, "*") == 0) {
        *if_sha256 = "";
        return true;
    }
    if (im != NULL && strcmp(im, "*") == 0)
        *if_sha256 = DB_IMAGE_ANY;
    if (im == NULL || strcmp(im, "*") == 0)
        return true;
    size_t n = strlen(im);
    if (n == DB_SHA256_HEX_LEN + 2 && im[0] == '"' && im[n - 1] == '"') {
        snprintf(buf, len, "%.*s", DB_SHA256_HEX_LEN, im + 1);
        if (db_blob_name_ok(buf)) {
            *if_sha256 = buf;
            return true;
        }
    }
    api_precondition_failed(res);
    return false;
}

/* Answers 412 for a failed image_precondition, naming the header that asked. */
static void
image_precondition_failed(struct api_response *res, const char *if_sha256)
{
    if (if_sha256 != NULL && if_sha256[0] == '\0')
        api_problem_at(res, 412, "R-API-PRECONDITION", "header", "If-None-Match",
                       "the image exists already (If-None-Match: *)");
    else
        api_precondition_failed(res);
}

/* Whether the current image meets if_sha256 now. db_image_put checks again in its transaction;
 * this only spares a conditional upload that cannot succeed its decode, and the blob it would
 * leave behind. A database error is left for that transaction to report. */
static bool
image_precondition_holds(struct api_request *req, int64_t tex_id, const struct img_name *name,
                         const char *if_sha256)
{
    if (if_sha256 == NULL)
        return true;
    struct db_image cur = {0};
    enum db_result r =
        db_image_get(req->ctx->db, tex_id, img_map_name(name->map), img_res_name(name->res), &cur);
    bool holds = r == DB_OK
                     ? strcmp(if_sha256, DB_IMAGE_ANY) == 0 || strcmp(cur.sha256, if_sha256) == 0
                 : r == DB_NOT_FOUND ? if_sha256[0] == '\0'
                                     : true;
    db_image_cleanup(&cur);
    return holds;
}

static bool file_param_ext(struct api_request *req, struct api_response *res, struct img_name *name,
                           bool without_ext, bool *has_ext);

/* The {file} of the path (parameter 2) as a spec file name. When it is not one, a PUT (which
 * would create it) is answered 422, a GET, HEAD or DELETE 404: no file by that name can exist. */
static bool
file_param(struct api_request *req, struct api_response *res, struct img_name *name)
{
    return file_param_ext(req, res, name, false, NULL);
}

/* file_param, and when without_ext is allowed also "<map>_<res>" (then *has_ext is false). */
static bool
file_param_ext(struct api_request *req, struct api_response *res, struct img_name *name,
               bool without_ext, bool *has_ext)
{
    const char *file = req->n_params > 2 ? req->params[2] : "";
    enum img_name_fault f = img_name_parse(file, strlen(file), name);
    if (has_ext != NULL)
        *has_ext = true;
    if (f != IMG_NAME_OK && without_ext && strchr(file, '.') == NULL && strlen(file) < 64) {
        char with[80];
        snprintf(with, sizeof with, "%s.%s", file, img_format_ext(IMG_FORMAT_JPEG));
        f = img_name_parse(with, strlen(with), name);
        if (f == IMG_NAME_OK && has_ext != NULL)
            *has_ext = false;
    }
    if (f == IMG_NAME_OK)
        return true;
    char detail[300];
    snprintf(detail, sizeof detail,
             "'%.100s' is not a texture file name <map>_<res>.<ext>: %s (map: diffuse, "
             "diffuse_delta, metalness, normals, roughness, roughness_delta, sheen, alpha; res: "
             "low, std, high; ext: png, jpg, jpeg, webp)",
             file, img_name_fault_message(f));
    api_problem_at(res, req->method == API_PUT ? 422 : 404, img_name_fault_rule(f), "path",
                   res->instance, detail);
    return false;
}

bool
api_image_file_check(struct api_request *req, struct api_response *res)
{
    struct img_name name;
    return req->method == API_PUT ? file_param(req, res, &name)
                                  : file_param_ext(req, res, &name, true, NULL);
}

/* Answers an imaging failure with the status the issue gives it. */
static void
image_refused(struct api_response *res, enum img_result r, const struct img_info *info,
              const struct api_ctx *ctx)
{
    char detail[300];
    int status = 422;
    const char *rule = img_result_rule(r);
    switch (r) {
    case IMG_UNSUPPORTED:
        status = 415;
        rule = "R-TEX-1";
        snprintf(detail, sizeof detail, "%s: textures are JPEG, PNG or WebP",
                 img_result_message(r));
        break;
    case IMG_TOO_LARGE:
        rule = "R-API-IMAGE-SIZE";
        snprintf(detail, sizeof detail,
                 "the image is %" PRIu32 " x %" PRIu32 " pixels; this server takes at most %" PRIu64
                 " pixels and %" PRIu32 " per side",
                 info->width, info->height, ctx->max_image_pixels, ctx->max_image_edge);
        break;
    case IMG_TOO_COMPLEX: /* a limit of this server, not a fault of the format (R-TEX-1) */
        rule = "R-API-IMAGE-SCANS";
        snprintf(detail, sizeof detail,
                 "the progressive JPEG has more than %u scans, more than this server decodes: "
                 "save it as baseline JPEG, or progressive with the encoder's standard script",
                 IMG_DEFAULT_MAX_SCANS);
        break;
    case IMG_METADATA: /* a limit of this server too */
        rule = "R-API-IMAGE-METADATA";
        snprintf(detail, sizeof detail,
                 "the file has more than %u chunks or marker segments before its pixels, more "
                 "than this server reads: save it without its metadata (text, EXIF, XMP)",
                 IMG_MAX_CHUNKS);
        break;
    case IMG_NOMEM:
        api_fault_answer(res, API_FAULT_NOMEM, NULL);
        return;
    case IMG_IO:
    case IMG_INVALID:
        api_fault_answer(res, API_FAULT_INTERNAL, img_result_message(r));
        return;
    default:
        snprintf(detail, sizeof detail, "%s", img_result_message(r));
        break;
    }
    api_problem_at(res, status, rule ? rule : "R-TEX-1", "path", res->instance, detail);
}

/* The findings of the checks as JSON [{rule, message}] of one severity. */
static cJSON *
findings_json(const struct img_report *rep, enum img_severity sev, const char *path)
{
    cJSON *arr = cJSON_CreateArray();
    for (unsigned i = 0; i < rep->nfindings; i++) {
        if (rep->findings[i].severity != sev)
            continue;
        cJSON *e = cJSON_CreateObject();
        if (path != NULL)
            cJSON_AddStringToObject(e, "path", path);
        cJSON_AddStringToObject(e, "rule", rep->findings[i].rule);
        cJSON_AddStringToObject(e, "message", rep->findings[i].message);
        cJSON_AddItemToArray(arr, e);
    }
    return arr;
}

void
api_image_put(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    struct db_entity tex;
    struct img_name name;
    struct img_scan_out scan;
    struct api_upload *up = req->upload, *converted = NULL;
    char *info_json = NULL, if_buf[DB_SHA256_HEX_LEN + 1];
    const char *if_sha256 = NULL;
    req->upload = NULL; /* ours now: committed as a blob or discarded below */
    if (!api_find_project(req, res, &p)) {
        api_upload_abort(&up);
        return;
    }
    if (!api_find_entity(req, res, &p, DB_TEXTURE, &tex)) {
        db_project_cleanup(&p);
        api_upload_abort(&up);
        return;
    }
    if (!file_param(req, res, &name) ||
        !image_precondition(req, res, if_buf, sizeof if_buf, &if_sha256))
        goto out;
    if (up == NULL || up->tmp.bytes == 0) {
        api_problem_at(res, 400, "R-API-BODY-SIZE", "header", "Content-Length",
                       "the request needs the image file as its body (curl -T file URL)");
        goto out;
    }
    if (!image_precondition_holds(req, tex.id, &name, if_sha256)) {
        image_precondition_failed(res, if_sha256);
        goto out;
    }
    struct img_limits limits = {.max_pixels = req->ctx->max_image_pixels,
                                .max_edge = req->ctx->max_image_edge,
                                .max_scans = IMG_DEFAULT_MAX_SCANS};
    converted = api_upload_begin(req->ctx, NULL);
    if (converted == NULL) {
        api_fault_answer(res, API_FAULT_BUSY, "the server cannot store uploads right now");
        goto out;
    }
    /* decoded row by row into the checks; a profile's rewrite, if any, goes to converted */
    enum img_result ir =
        img_scan_upload(up->tmp.fd, &limits, &name, (enum img_icc_mode)req->ctx->icc_mode,
                        converted->tmp.fd, &scan);
    if (ir == IMG_PROFILE) {
        api_problem_at(res, 422, "R-TEX-3", "path", res->instance,
                       "the image carries a colour profile and this server refuses them "
                       "(--icc reject): save it as sRGB without a profile");
        goto out;
    }
    if (ir != IMG_OK) {
        image_refused(res, ir, &scan.info, req->ctx);
        goto out;
    }
    const struct img_info info = scan.info;
    const struct img_report rep = scan.report;
    const struct img_icc_outcome oc = scan.icc;
    if (rep.errors > 0) {
        char detail[200];
        snprintf(detail, sizeof detail, "the image breaks %u rule%s of IDM-3D.Material 1.2",
                 rep.errors, rep.errors == 1 ? "" : "s");
        api_problem_extra(res, 422, detail, findings_json(&rep, IMG_SEVERITY_ERROR, res->instance),
                          "warnings", findings_json(&rep, IMG_SEVERITY_WARNING, res->instance));
        goto out;
    }
    /* The stored file: the upload as it came, or its profile-free rewrite. */
    struct api_upload **keep = &up;
    if (oc.action != IMG_ICC_NONE) {
        if (db_blob_tmp_rehash(&converted->tmp) != DB_OK) {
            api_fault_answer(res, API_FAULT_INTERNAL, "cannot read back the converted image");
            goto out;
        }
        keep = &converted;
    }
    /* Stored and listed under the spec's spelling, whatever the request's was (R-TEX-5). */
    char file_name[DB_IMAGE_FILE_NAME_MAX + 1];
    const struct img_name stored = {name.map, name.res, info.format};
    if (img_name_print(&stored, file_name, sizeof file_name) < 0) {
        api_fault_answer(res, API_FAULT_INTERNAL, "cannot spell the image's file name");
        goto out;
    }
    const char *sent = req->params[2];
    info_json =
        api_image_info_text(&rep, &oc, strcmp(sent, file_name) != 0 ? sent : NULL, file_name);
    struct db_blob blob;
    enum db_result r = db_blob_commit(req->ctx->db, &(*keep)->tmp, &blob, NULL);
    free(*keep); /* its temporary file is gone: renamed or discarded */
    *keep = NULL;
    if (r != DB_OK || info_json == NULL) {
        if (r != DB_OK)
            api_db_failure(res, r);
        else
            api_fault_answer(res, API_FAULT_NOMEM, NULL);
        goto out;
    }
    struct db_image_spec spec = {
        .map = img_map_name(name.map),
        .res = img_res_name(name.res),
        .file_name = file_name,
        .format = img_format_name(info.format),
        .width = info.width,
        .height = info.height,
        .channels = (int)scan.channels,
        .info = info_json,
    };
    struct db_image im;
    bool replaced = false;
    r = db_image_put(req->ctx->db, tex.id, &spec, &blob, if_sha256, &im, &replaced);
    if (r == DB_PRECONDITION) {
        image_precondition_failed(res, if_sha256);
    } else if (r == DB_NOT_FOUND) {
        api_not_found(res, "texture", tex.name); /* deleted meanwhile */
    } else if (r != DB_OK) {
        api_db_failure(res, r);
    } else {
        char etag[80], location[800];
        image_etag(etag, sizeof etag, im.sha256);
        const char *warm = api_query(req, "warm");
        if (req->ctx->warm || (warm != NULL && strcmp(warm, "1") == 0)) {
            uint32_t std_edge =
                tex.doc != NULL ? idm_texture_std_edge(tex.doc, strlen(tex.doc)) : 0;
            api_derivative_warm(req->ctx, im.sha256, name.map, name.res,
                                (uint32_t)(im.width > im.height ? im.width : im.height), std_edge,
                                info.format);
        }
        api_json(res, replaced ? 200 : 201, image_json(p.name, tex.name, &im));
        api_header_add(res, "ETag", etag);
        if (!replaced) {
            snprintf(location, sizeof location, "/v1/projects/%s/textures/%s/images/%s", p.name,
                     tex.name, im.file_name);
            api_header_add(res, "Location", location);
        }
        db_image_cleanup(&im);
    }
out:
    free(info_json);
    api_upload_abort(&converted);
    api_upload_abort(&up);
    db_entity_cleanup(&tex);
    db_project_cleanup(&p);
}

struct list_ctx {
    const char *project, *texture;
    cJSON *items;
};

static void
list_one(void *arg, const struct db_image *im)
{
    struct list_ctx *c = arg;
    cJSON_AddItemToArray(c->items, image_json(c->project, c->texture, im));
}

void
api_image_list(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    struct db_entity tex;
    if (!api_find_project(req, res, &p))
        return;
    if (api_find_entity(req, res, &p, DB_TEXTURE, &tex)) {
        struct list_ctx c = {p.name, tex.name, cJSON_CreateArray()};
        enum db_result r = db_image_list(req->ctx->db, tex.id, list_one, &c);
        if (r != DB_OK) {
            cJSON_Delete(c.items);
            api_db_failure(res, r);
        } else {
            cJSON *doc = cJSON_CreateObject();
            cJSON_AddItemToObject(doc, "items", c.items);
            cJSON_AddNullToObject(doc, "next");
            api_json(res, 200, doc);
        }
        db_entity_cleanup(&tex);
    }
    db_project_cleanup(&p);
}

/* Parses a single byte range of a file of size bytes ("bytes=a-b", "bytes=a-", "bytes=-n").
 * Returns 1 with the range, 0 to serve the whole file (absent, or a form not supported, such
 * as several ranges), -1 when unsatisfiable. */
static int
parse_range(const char *h, uint64_t size, uint64_t *first, uint64_t *last)
{
    if (h == NULL || strncmp(h, "bytes=", 6) != 0 || strchr(h, ',') != NULL)
        return 0;
    const char *p = h + 6;
    char *end;
    if (*p == '-') {
        unsigned long long n = strtoull(p + 1, &end, 10);
        if (end == p + 1 || *end != '\0')
            return 0;
        if (n == 0 || size == 0)
            return -1;
        *first = n >= size ? 0 : size - n;
        *last = size - 1;
        return 1;
    }
    unsigned long long a = strtoull(p, &end, 10);
    if (end == p || *end != '-')
        return 0;
    const char *q = end + 1;
    unsigned long long b = size ? size - 1 : 0;
    if (*q != '\0') {
        b = strtoull(q, &end, 10);
        if (end == q || *end != '\0' || b < a)
            return 0;
    }
    if (a >= size)
        return -1;
    *first = a;
    *last = b >= size ? size - 1 : b;
    return 1;
}

void
api_image_get(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    struct db_entity tex;
    struct img_name name;
    struct db_image im = {0};
    if (!api_find_project(req, res, &p))
        return;
    if (!api_find_entity(req, res, &p, DB_TEXTURE, &tex)) {
        db_project_cleanup(&p);
        return;
    }
    bool has_ext = true;
    if (!file_param_ext(req, res, &name, true, &has_ext))
        goto out;
    enum db_result r =
        db_image_get(req->ctx->db, tex.id, img_map_name(name.map), img_res_name(name.res), &im);
    /* Without an extension the format is negotiated: the upload itself answers when it is in
     * the format negotiation picks (WebP when accepted, else the upload's own). */
    bool negotiated_other = !has_ext && r == DB_OK && api_accepts_webp(api_header(req, "Accept")) &&
                            img_format_of_name(im.format) != IMG_FORMAT_WEBP;
    if (r == DB_OK &&
        (negotiated_other || (has_ext && img_format_of_name(im.format) != name.format)))
        r = DB_NOT_FOUND; /* not uploaded as such: a derivative answers */
    if (r == DB_OK && !has_ext)
        api_header_add(res, "Vary", "Accept");
    if (r == DB_NOT_FOUND) {
        api_derivative_get(req, res, &p, &tex, name.map, name.res,
                           has_ext ? name.format : IMG_FORMAT_UNKNOWN);
        goto out;
    }
    if (r != DB_OK) {
        api_db_failure(res, r);
        goto out;
    }
    char etag[80];
    image_etag(etag, sizeof etag, im.sha256);
    bool versioned;
    if (!api_image_version_check(req, res, etag, &versioned))
        goto out;
    const char *cache = api_image_cache_control(p.is_private, versioned);
    if (api_not_modified(req, etag)) {
        api_answer_not_modified(res, etag);
        api_header_add(res, "Cache-Control", cache);
        goto out;
    }
    if (api_blob_defer(req, res, im.sha256))
        goto out; /* its object comes from S3 first: on a worker */
    int fd = -1;
    uint64_t size = 0;
    r = db_blob_open(req->ctx->db, im.sha256, &fd, &size);
    if (r != DB_OK) {
        api_db_failure(res, r == DB_NOT_FOUND ? DB_CORRUPT : r);
        goto out;
    }
    uint64_t first = 0, last = size ? size - 1 : 0;
    const char *if_range = api_header(req, "If-Range");
    int ranged = if_range == NULL || strcmp(if_range, etag) == 0
                     ? parse_range(api_header(req, "Range"), size, &first, &last)
                     : 0;
    char buf[96];
    if (ranged < 0) {
        close(fd);
        api_problem_at(res, 416, "R-API-RANGE", "header", "Range",
                       "the range lies outside the file");
        snprintf(buf, sizeof buf, "bytes */%" PRIu64, size);
        api_header_add(res, "Content-Range", buf);
        goto out;
    }
    api_file(res, ranged ? 206 : 200, img_format_mime(img_format_of_name(im.format)), fd, first,
             ranged ? last - first + 1 : size);
    if (ranged) {
        snprintf(buf, sizeof buf, "bytes %" PRIu64 "-%" PRIu64 "/%" PRIu64, first, last, size);
        api_header_add(res, "Content-Range", buf);
    }
    api_header_add(res, "ETag", etag);
    api_header_add(res, "Accept-Ranges", "bytes");
    snprintf(buf, sizeof buf, "%lld", (long long)im.width);
    api_header_add(res, "X-Image-Width", buf);
    snprintf(buf, sizeof buf, "%lld", (long long)im.height);
    api_header_add(res, "X-Image-Height", buf);
    api_header_add(res, "Cache-Control", cache);
out:
    db_image_cleanup(&im);
    db_entity_cleanup(&tex);
    db_project_cleanup(&p);
}

void
api_image_delete(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    struct db_entity tex;
    struct img_name name;
    char if_buf[DB_SHA256_HEX_LEN + 1];
    const char *if_sha256 = NULL;
    if (!api_find_project(req, res, &p))
        return;
    if (!api_find_entity(req, res, &p, DB_TEXTURE, &tex)) {
        db_project_cleanup(&p);
        return;
    }
    if (file_param(req, res, &name) &&
        image_precondition(req, res, if_buf, sizeof if_buf, &if_sha256)) {
        enum db_result r = db_image_delete(req->ctx->db, tex.id, img_map_name(name.map),
                                           img_res_name(name.res), if_sha256);
        if (r == DB_OK)
            res->status = 204;
        else if (r == DB_NOT_FOUND)
            api_not_found(res, "image", req->params[2]);
        else if (r == DB_PRECONDITION)
            api_precondition_failed(res);
        else
            api_db_failure(res, r);
    }
    db_entity_cleanup(&tex);
    db_project_cleanup(&p);
}
