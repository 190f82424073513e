/* Running a matched route, and the answers for requests that match none; see api.h. */
#include "api.h"
#include "handlers.h"
#include "json_pool.h"

#include <stdio.h>
#include <string.h>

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
        api_json_pool_defer(req->ctx->json_pool, req, res);
        return;
    }
    req->route->handler(req, res);
    if (res->status == 0)
        api_problem(res, 500, NULL, "the handler gave no answer");
}

bool
api_admit(struct api_request *req, struct api_response *res)
{
    req->admitted = api_authorize(req, res);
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
