/* Running a matched route, and the answers for requests that match none; see api.h. */
#include "api.h"
#include "handlers.h"

#include <stdio.h>

void
api_handle(struct api_request *req, struct api_response *res)
{
    if (!req->admitted) {
        api_problem(res, 500, NULL, "the request was not admitted");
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
