/*
 * handlers: the handler functions of api/, one file per resource, declared here for the
 * route table (routes.c), and what the resource files share. Internal to api/.
 */
#ifndef API_HANDLERS_H
#define API_HANDLERS_H

#include <cjson/cJSON.h>

#include "api.h"
#include "api_util.h"
#include "db_store.h"
#include "derive_pool.h"
#include "img_check.h"

/* system.c */
api_handler_fn api_healthz;
api_handler_fn api_root;
api_handler_fn api_openapi;
api_handler_fn api_catalog_index;
api_handler_fn api_catalog_asset;
api_handler_fn api_index_schema_doc;

/* projects.c */
api_handler_fn api_project_create;
api_handler_fn api_project_list;
api_handler_fn api_project_get;
api_handler_fn api_project_patch;
api_handler_fn api_project_delete;

/* changes.c */
api_handler_fn api_changes_get;

/* search.c */
api_handler_fn api_search;

/* entities.c: route arg is the enum db_kind */
api_handler_fn api_entity_list;
api_handler_fn api_entity_get;
api_handler_fn api_entity_put;
api_handler_fn api_entity_patch;
api_handler_fn api_entity_delete;

/* The mean colour recorded in an image's info ({"mean": {Red, Green, Blue} or {Grey}}), R-TEX-8
 * values in [0, 1]; false when none was recorded. */
struct db_image;
bool api_image_mean(const struct db_image *im, double mean[3]);

/* render.c: what clients render, of a material */
api_handler_fn api_material_resolved;
api_handler_fn api_material_gltf;
api_handler_fn api_material_image; /* {image}: a packed derivative */

/* tokens.c */
api_handler_fn api_token_list;
api_handler_fn api_token_create;
api_handler_fn api_token_get;
api_handler_fn api_token_revoke;

/* images.c */
api_handler_fn api_image_list;
api_handler_fn api_image_get;
api_handler_fn api_image_put;
api_handler_fn api_image_delete;

/* The {file} of an image route as the handler will take it (a PUT needs <map>_<res>.<ext>,
 * a read also takes <map>_<res>); answers 422 (PUT) or 404 and returns false otherwise. */
bool api_image_file_check(struct api_request *req, struct api_response *res);

/* metrics.c */
api_handler_fn api_metrics;

/* derive.c */
struct db_image;
/* Answers GET of a derivative of tex: map and resolution in format f, IMG_FORMAT_UNKNOWN to
 * negotiate by Accept. */
void api_derivative_get(struct api_request *req, struct api_response *res,
                        const struct db_project *p, const struct db_entity *tex, enum img_map map,
                        enum img_res resolution, enum img_format f);
/* Cache-Control of an image answer (stored file or derivative): a name-addressed URL may change
 * on re-upload, "no-cache" (revalidating with the strong ETag is a cheap 304); a versioned URL
 * (?v=<ETag without its quotes>) never changes, "max-age=31536000, immutable". "private, "
 * instead of "public, " for a private project. Static storage. */
const char *api_image_cache_control(bool is_private, bool versioned);

/* Checks the request's ?v= against the image's current strong ETag (with its quotes): true when
 * there is none (*versioned false) or it is current (*versioned true); otherwise answers 404
 * R-API-VERSION and returns false. */
bool api_image_version_check(struct api_request *req, struct api_response *res, const char *etag,
                             bool *versioned);

/* Adds links.maps to a material's or metamaterial's links: for each map parameter of doc naming
 * a texture of project p that has an image of that map, the versioned URL of its std image as a
 * GET answers it (the std upload itself, else the std derivative in the source's format).
 * Nothing is added when no map has an image. Returns a digest of the links (0: none), for the
 * ETag: they change with the derivative settings too, not only with the textures' images. */
int64_t api_map_links(struct api_request *req, const struct db_project *p, const cJSON *doc,
                      cJSON *links);

/* What a versioned image URL of this server stands for: a stored upload (its blob) or a
 * derivative (its spec, made by the derivative pool), packed ones included. */
struct api_image_ref {
    char url[800]; /* absolute path on this server, ?v= its current ETag: cacheable forever */
    bool upload;   /* the upload itself: sha256 is its blob */
    char sha256[DB_SHA256_HEX_LEN + 1];
    struct api_derive_spec spec; /* else the derivative's */
    char etag[64];               /* a derivative's strong ETag (with its quotes) */
    enum img_format format;      /* of the bytes */
};

/* The ref of texture tex's map image at resolution in format f (IMG_FORMAT_UNKNOWN: the
 * source's), as a GET answers it: the upload of exactly that map and resolution in its own
 * format, else the derivative. project: the stored spelling. DB_NOT_FOUND when tex has no image
 * of that map; DB_ERROR when the URL does not fit or the settings cannot be described. */
enum db_result api_image_ref(const struct api_ctx *ctx, const char *project,
                             const struct db_entity *tex, enum img_map map, enum img_res resolution,
                             enum img_format f, struct api_image_ref *out);

/* api_image_ref's URL only, into url (len bytes). */
enum db_result api_image_url(const struct api_ctx *ctx, const char *project,
                             const struct db_entity *tex, enum img_map map, enum img_res resolution,
                             enum img_format f, char *url, size_t len);

/* The ref of a packed derivative (img_pack.h) of material's images: kind made from tex_a's
 * first map and tex_b's second (either NULL, or without an image of that map: white), each at
 * resolution; a PNG at .../materials/<material>/images/<kind>_<res>.png?v=. The cache key
 * names the kind, both sources' SHA-256, the edge and the settings. DB_NOT_FOUND when neither
 * source has an image. */
enum db_result api_packed_ref(const struct api_ctx *ctx, const char *project, const char *material,
                              enum img_pack kind, const struct db_entity *tex_a,
                              const struct db_entity *tex_b, enum img_res resolution,
                              struct api_image_ref *out);

/* Answers GET of a packed derivative (from api_packed_ref) as derivatives are answered. */
void api_packed_get(struct api_request *req, struct api_response *res, const struct db_project *p,
                    const struct api_image_ref *ref);

/* Opens the bytes of ref: DB_OK with *fd (the caller closes it) and *size; DB_BUSY when it is a
 * derivative not made yet, which is then queued (without waiting); else the db failure. */
enum db_result api_image_ref_open(const struct api_ctx *ctx, const struct api_image_ref *ref,
                                  int *fd, uint64_t *size);

/* The map of an image name as images are named ("diffuse", "normals", ...); false for none. */
bool api_img_map_of(const char *name, enum img_map *out);

/* True when an Accept header takes image/webp (with a q above 0). */
bool api_accepts_webp(const char *accept);

/* Queues the standard derivatives (low, std, high) of a new upload, in format f. */
void api_derivative_warm(const struct api_ctx *ctx, const char *source, enum img_map map,
                         enum img_res uploaded, uint32_t source_edge, uint32_t std_edge,
                         enum img_format f);

/* index.c */
api_handler_fn api_index_get;

/* The text of GET .../index (project id and stored name, at revision), made a page of
 * entities at a time: memory is bounded by a page, not by the project. read gives up to max
 * bytes: the count, API_READ_END at its end, API_READ_ERROR when the project's revision is no
 * longer `revision` (it changed while being read) or on a failure. One thread at a time. */
struct api_index_stream;
struct api_index_stream *api_index_stream_new(const struct api_ctx *ctx, int64_t project_id,
                                              const char *project, int64_t revision);
ssize_t api_index_stream_read(struct api_index_stream *s, char *buf, size_t max);
void api_index_stream_free(struct api_index_stream **s);
api_handler_fn api_index_put;

/* A validated index as db items (db_index_replace): per entity its name, canonical document
 * without Name, references and own warnings. Storage the caller owns, zeroed before
 * api_index_items_build and freed by api_index_items_free. */
struct api_index_items {
    struct db_index_item *items;
    struct db_ref **refs;
    struct idm_refs *idm_refs;
    char **docs;
    cJSON **warnings;
    char **warning_texts;
    size_t n;
    size_t max_doc;       /* set by the caller: ctx->max_entity_bytes */
    size_t too_large_len; /* of the first document beyond it */
};
/* Builds b from index (validated, its warnings in report); the first document over
 * b->max_doc is named in too_large (its pointer; "" when none). False when memory is short.
 * The items point into index: keep it until the items are used. */
bool api_index_items_build(cJSON *index, const struct idm_report *report, struct api_index_items *b,
                           char too_large[64]);
void api_index_items_free(struct api_index_items *b);

/* PUT .../dataset, GET .../dataset, GET .../imports/{id} (api/dataset.c). */
api_handler_fn api_dataset_put;
api_handler_fn api_dataset_get;
api_handler_fn api_import_get;
/* api_dataset_put with the body given (taken). */
struct api_upload;
void api_dataset_put_run(void *upload, struct api_request *req, struct api_response *res);

/* auth.c: fills req->caller and checks the route's access level; answers (400, 401, 403, or
 * 404 for a private project the caller may not read) and returns false when the request may
 * not go on. May set req->project, which api_request_cleanup() frees. */
bool api_authorize(struct api_request *req, struct api_response *res);

/* True when the caller may read project p (public, or a token for it). */
bool api_caller_may_read(const struct api_caller *c, const struct db_project *p);

/* Looks up the {project} of the path (parameter 0); answers 404 and returns false when it does
 * not exist. On success the caller cleans up *p. */
bool api_find_project(struct api_request *req, struct api_response *res, struct db_project *p);

/* Reads the entity {name} (path parameter 1) of kind in project p; answers 404 when it is
 * missing or of another kind. On success the caller cleans up *e. */
bool api_find_entity(struct api_request *req, struct api_response *res, const struct db_project *p,
                     enum db_kind kind, struct db_entity *e);

/* Answers a listing page: {"items": items (taken), "next": link or null}. */
void api_answer_page(struct api_response *res, cJSON *items, bool more, const char *last,
                     const char *base, const struct api_page *page, const char *q);

#endif
