/*
 * The web catalog: GET / and GET /catalog/{asset} answer the files web/build.mjs bundled into
 * the binary (catalog.h), from memory, on the I/O thread. The asset is looked up by name in
 * that table, never opened from a path. Each answer carries the file's strong ETag (a 304 for
 * a revalidation), Cache-Control, nosniff, and a Content-Security-Policy that lets a page load
 * nothing but this server's own resources and run no inline script.
 */
#include "handlers.h"

#include "catalog.h"

#include <string.h>

/* 'self' only; blob: for images the pages fetch with a token (a private project's) and show;
 * data: for the glTF export's mesh buffer, which is a data: URI inside the asset. */
#define CATALOG_CSP                                                                                \
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob:; "              \
    "connect-src 'self' data:; object-src 'none'; base-uri 'none'; form-action 'self'; "           \
    "frame-ancestors 'none'"

static void
answer_asset(struct api_request *req, struct api_response *res, const char *name)
{
    const struct catalog_asset *a = NULL;
    for (size_t i = 0; i < catalog_assets_count && a == NULL; i++)
        if (strcmp(catalog_assets[i].name, name) == 0)
            a = &catalog_assets[i];
    if (a == NULL) {
        api_problem_at(res, 404, "R-API-ROUTE", "path", res->instance,
                       catalog_assets_count == 0 ? "this idmatd was built without the catalog"
                                                 : "the catalog has no such file");
        return;
    }
    /* no-cache: revalidated on every use (cheap, a 304), so a new build is seen at once */
    api_header_add(res, "Cache-Control", "public, no-cache");
    api_header_add(res, "X-Content-Type-Options", "nosniff");
    api_header_add(res, "Content-Security-Policy", CATALOG_CSP);
    api_header_add(res, "Referrer-Policy", "no-referrer");
    if (api_not_modified(req, a->etag)) {
        api_answer_not_modified(res, a->etag);
        return;
    }
    api_header_add(res, "ETag", a->etag);
    res->status = 200;
    res->content_type = a->content_type;
    res->static_body = a->data;
    res->body_len = a->len;
}

void
api_catalog_index(struct api_request *req, struct api_response *res)
{
    answer_asset(req, res, "index.html");
}

void
api_catalog_asset(struct api_request *req, struct api_response *res)
{
    answer_asset(req, res, req->params[0]);
}
