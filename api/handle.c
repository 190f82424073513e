/* Running a matched route, and the answers for requests that match none; see api.h. */
#include "api.h"
#include "handlers.h"
#include "work_pool.h"

#include <stdio.h>
#include <string.h>
#include <strings.h>

void
api_handle(struct api_request *req, struct api_response *res)
{
    if (!req->admitted) {
        api_problem(res, 500, NULL, "the request was not admitted");
        return;
    }
    /* a large JSON body is parsed, validated and stored on a worker, never on this thread */
    if (req->route->body == API_BODY_JSON && req->ctx->json_pool != NULL &&
        req->body_len >= API_JSON_POOL_MIN_BYTES) {
        api_work_pool_defer(req->ctx->json_pool, req, res);
        return;
    }
    /* an archive import decodes every image of a data set: on a pool of its own, so that an
     * import of minutes holds no upload worker */
    if (req->route->handler == api_dataset_put && req->ctx->dataset_pool != NULL) {
        api_work_pool_defer(req->ctx->dataset_pool, req, res);
        return;
    }
    /* an upload is decoded, checked and stored on a worker too */
    if (req->route->body == API_BODY_STREAM && req->ctx->upload_pool != NULL) {
        api_work_pool_defer(req->ctx->upload_pool, req, res);
        return;
    }
    /* every other write waits for its group's COMMIT (an fsync): on a worker */
    if (req->method != API_GET && req->method != API_HEAD && req->method != API_OPTIONS &&
        req->ctx->write_pool != NULL) {
        api_work_pool_defer(req->ctx->write_pool, req, res);
        return;
    }
    req->route->handler(req, res);
    if (res->status == 0)
        api_problem(res, 500, NULL, "the handler gave no answer");
}

/* What the handler would refuse in the path or the headers is refused now, before a byte of
 * the body is read: names that cannot exist (404; 422 for the name a PUT creates), an image
 * file name that is no spec file name, a body on a JSON route that is not JSON (415). */
static bool
refused_from_headers(struct api_request *req, struct api_response *res)
{
    const char *pattern = req->route->pattern, *name;
    size_t index = 0;
    for (const char *p = strchr(pattern, '{'); p != NULL; p = strchr(p + 1, '{'), index++) {
        bool last = strchr(p, '}')[1] == '\0';
        bool ok = true;
        if (strncmp(p, "{project}", 9) == 0)
            ok = api_name_param(req, res, index, &name);
        else if (strncmp(p, "{name}", 6) == 0 && last && req->method == API_PUT)
            ok = api_new_name_param(req, res, index, &name);
        else if (strncmp(p, "{name}", 6) == 0)
            ok = api_name_param(req, res, index, &name);
        else if (strncmp(p, "{file}", 6) == 0)
            ok = api_image_file_check(req, res);
        if (!ok)
            return true;
    }
    const char *cl = api_header(req, "Content-Length");
    const char *te = api_header(req, "Transfer-Encoding");
    bool has_body = (cl != NULL && strspn(cl, "0") != strlen(cl)) || te != NULL;
    if (req->route->body == API_BODY_JSON) {
        const char *ct = api_header(req, "Content-Type");
        if (has_body && !api_json_media_type(ct)) {
            api_not_json(res, ct);
            return true;
        }
    }
    /* No body is decoded: one in a content coding would be stored, or refused, as its
     * compressed bytes (RFC 9110 8.4.1 lets an origin server answer 415). */
    const char *ce = api_header(req, "Content-Encoding");
    if (req->route->body != API_BODY_NONE && has_body && ce != NULL &&
        strcasecmp(ce, "identity") != 0) {
        char detail[200];
        snprintf(detail, sizeof detail,
                 "the body must be sent as it is, not in a content coding (%.80s): leave out "
                 "Content-Encoding",
                 ce);
        api_problem_at(res, 415, "R-API-MEDIA-TYPE", "header", "Content-Encoding", detail);
        return true;
    }
    return false;
}

bool
api_admit(struct api_request *req, struct api_response *res)
{
    req->admitted = api_authorize(req, res) && !refused_from_headers(req, res);
    return req->admitted;
}

void
api_answer_unmatched(enum api_match_result r, const struct api_match *m, const char *method,
                     struct api_response *res)
{
    char detail[160];
    if (r == API_MATCH_NOT_FOUND) {
        api_problem_at(res, 404, "R-API-ROUTE", "path", res->instance,
                       "no resource at this path; GET /v1 lists the entry points");
        return;
    }
    api_header_add(res, "Allow", m->allow);
    if (api_method_of(method) == API_OPTIONS) {
        res->status = 204;
        return;
    }
    snprintf(detail, sizeof detail, "method %.16s is not allowed here; allowed: %s", method,
             m->allow);
    api_problem_at(res, 405, "R-API-METHOD", "method", method, detail);
}

/* True when s (n bytes) holds the percent-encoding of a NUL. */
static bool
has_encoded_nul(const char *s, size_t n)
{
    for (size_t i = 0; i + 2 < n; i++)
        if (s[i] == '%' && s[i + 1] == '0' && s[i + 2] == '0')
            return true;
    return false;
}

bool
api_target_check(const char *target, struct api_response *res)
{
    if (target == NULL)
        return true;
    size_t path_len = strcspn(target, "?");
    char detail[200];
    if (has_encoded_nul(target, path_len)) {
        char path[512];
        snprintf(path, sizeof path, "%.*s", (int)(path_len < 511 ? path_len : 511), target);
        api_problem_at(res, 400, "R-API-PATH", "path", path,
                       "the path contains %00 (NUL), which no name or resource can hold");
        return false;
    }
    for (const char *arg = target[path_len] ? target + path_len + 1 : NULL; arg != NULL;) {
        size_t len = strcspn(arg, "&"), klen = strcspn(arg, "=&");
        if (has_encoded_nul(arg, len)) {
            char key[130];
            snprintf(key, sizeof key, "%.*s", (int)(klen < 128 ? klen : 128), arg);
            snprintf(detail, sizeof detail, "the query argument '%.128s' contains %%00 (NUL)", key);
            api_problem_at(res, 400, "R-API-QUERY", "query", key, detail);
            return false;
        }
        arg = arg[len] ? arg + len + 1 : NULL;
    }
    return true;
}
