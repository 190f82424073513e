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
#include "img_check.h"

/* system.c */
api_handler_fn api_healthz;
api_handler_fn api_root;
api_handler_fn api_openapi;
api_handler_fn api_index_schema_doc;

/* projects.c */
api_handler_fn api_project_create;
api_handler_fn api_project_list;
api_handler_fn api_project_get;
api_handler_fn api_project_patch;
api_handler_fn api_project_delete;

/* entities.c: route arg is the enum db_kind */
api_handler_fn api_entity_list;
api_handler_fn api_entity_get;
api_handler_fn api_entity_put;
api_handler_fn api_entity_patch;
api_handler_fn api_entity_delete;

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

/* Appends the HTTP server's gauges (ctx->server_stats) in the Prometheus text format to out
 * (cap bytes, NUL-terminated; cut when short). */
void api_server_metrics(const struct api_ctx *ctx, char *out, size_t cap);

/* derive.c */
api_handler_fn api_metrics;
struct db_image;
/* Answers GET of a derivative of tex: map and resolution, ext NULL to negotiate by Accept. */
void api_derivative_get(struct api_request *req, struct api_response *res,
                        const struct db_project *p, const struct db_entity *tex, enum img_map map,
                        enum img_res resolution, const char *ext);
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

/* True when an Accept header takes image/webp (with a q above 0). */
bool api_accepts_webp(const char *accept);

/* Queues the standard derivatives (low, std, high) of a new upload, in format f. */
void api_derivative_warm(const struct api_ctx *ctx, const char *source, enum img_map map,
                         enum img_res uploaded, uint32_t source_edge, uint32_t std_edge,
                         enum img_format f);

/* index.c */
api_handler_fn api_index_get;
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
/* api_dataset_put with the body given (taken): how the dataset pool runs it. */
struct api_upload;
void api_dataset_put_run(void *upload, struct api_request *req, struct api_response *res);
void api_dataset_upload_drop(void *upload);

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
