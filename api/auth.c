/*
 * Authentication and authorization, in one place (OWASP API1/API2): bearer tokens (RFC 6750)
 * and the access level every route declares. A private project is answered 404 to whoever may
 * not read it, exactly as a project that does not exist, so that its existence does not leak.
 */
#include "handlers.h"

#include "db_tokens.h"
#include "idm_name.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#define CHALLENGE "Bearer realm=\"idmatd\""

static void
challenge(struct api_response *res, int status, const char *error, const char *scope,
          const char *rule, const char *location, const char *name, const char *detail)
{
    char value[200];
    if (error == NULL)
        snprintf(value, sizeof value, CHALLENGE);
    else if (scope == NULL)
        snprintf(value, sizeof value, CHALLENGE ", error=\"%s\"", error);
    else
        snprintf(value, sizeof value, CHALLENGE ", error=\"%s\", scope=\"%s\"", error, scope);
    api_problem_at(res, status, rule, location, name, detail);
    api_header_add(res, "WWW-Authenticate", value);
}

/* A token as this server makes them: the prefix and base64url characters. */
static bool
token_syntax_ok(const char *t)
{
    size_t plen = strlen(DB_TOKEN_PREFIX), n = strlen(t);
    if (n <= plen || n >= DB_TOKEN_SECRET_MAX || strncmp(t, DB_TOKEN_PREFIX, plen) != 0)
        return false;
    for (size_t i = plen; i < n; i++) {
        char c = t[i];
        if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
              c == '-' || c == '_'))
            return false;
    }
    return true;
}

/* Fills req->caller from the Authorization header; answers and returns false when the request
 * carries credentials that are not good. */
static bool
authenticate(struct api_request *req, struct api_response *res)
{
    memset(&req->caller, 0, sizeof req->caller);
    if (api_query(req, "access_token") != NULL) {
        challenge(res, 400, "invalid_request", NULL, "R-API-AUTH", "query", "access_token",
                  "tokens in the query string are refused (they end up in logs and caches); "
                  "send Authorization: Bearer <token>");
        return false;
    }
    const char *auth = api_header(req, "Authorization");
    if (auth == NULL)
        return true;
    if (strncasecmp(auth, "Bearer ", 7) != 0) {
        challenge(res, 401, NULL, NULL, "R-API-AUTH", "header", "Authorization",
                  "only bearer tokens are accepted: Authorization: Bearer idmat_...");
        return false;
    }
    const char *secret = auth + 7;
    while (*secret == ' ')
        secret++;
    struct db_token t;
    enum db_result r =
        token_syntax_ok(secret) ? db_token_lookup(req->ctx->db, secret, &t) : DB_NOT_FOUND;
    const char *why = NULL;
    if (r == DB_NOT_FOUND)
        why = "the token is not known to this server";
    else if (r != DB_OK) {
        api_db_failure(res, r);
        return false;
    } else if (t.revoked_at != 0)
        why = "the token has been revoked";
    else if (t.expires_at != 0 && t.expires_at <= (int64_t)time(NULL))
        why = "the token has expired";
    if (why != NULL) {
        challenge(res, 401, "invalid_token", NULL, "R-API-AUTH", "header", "Authorization", why);
        return false;
    }
    req->caller = (struct api_caller){
        .authenticated = true, .token_id = t.id, .scope = (int)t.scope, .project_id = t.project_id};
    snprintf(req->caller.token_name, sizeof req->caller.token_name, "%s", t.label);
    return true;
}

static bool
token_covers(const struct api_caller *c, int64_t project_id, enum db_scope need)
{
    return c->authenticated && db_scope_includes((enum db_scope)c->scope, need) &&
           (c->project_id == 0 || c->project_id == project_id);
}

bool
api_caller_may_read(const struct api_caller *c, const struct db_project *p)
{
    return !p->is_private || token_covers(c, p->id, DB_SCOPE_READ);
}

/* 401 for an anonymous caller, 403 for a token without the scope. */
static void
insufficient(struct api_request *req, struct api_response *res, enum db_scope need)
{
    char detail[160];
    const char *scope = need == DB_SCOPE_METRICS ? "metrics or admin" : db_scope_name(need);
    if (!req->caller.authenticated) {
        snprintf(detail, sizeof detail, "this needs a token with the %s scope", scope);
        challenge(res, 401, NULL, NULL, "R-API-AUTH", "header", "Authorization", detail);
        return;
    }
    snprintf(detail, sizeof detail, "the token lacks the %s scope for this %s", scope,
             req->project ? "project" : "server");
    challenge(res, 403, "insufficient_scope", db_scope_name(need), "R-API-SCOPE", "header",
              "Authorization", detail);
}

bool
api_authorize(struct api_request *req, struct api_response *res)
{
    if (!authenticate(req, res))
        return false;
    enum api_access access = req->route->access;
    if (access == API_ACCESS_PUBLIC)
        return true;
    enum db_scope need = access == API_ACCESS_READ      ? DB_SCOPE_READ
                         : access == API_ACCESS_WRITE   ? DB_SCOPE_WRITE
                         : access == API_ACCESS_METRICS ? DB_SCOPE_METRICS
                                                        : DB_SCOPE_ADMIN;
    bool per_project = strncmp(req->route->pattern, "/v1/projects/{project}", 22) == 0;
    if (!per_project) {
        if (token_covers(&req->caller, 0, need) && req->caller.project_id == 0)
            return true;
        insufficient(req, res, need);
        return false;
    }
    /* The project of the path: read once here, handed to the handler. */
    const char *name = req->n_params > 0 ? req->params[0] : "";
    if (idm_name_check(name, strlen(name)) != IDM_NAME_OK)
        return true; /* the handler answers 404 for a name that cannot exist */
    struct db_project *p = calloc(1, sizeof *p);
    if (p == NULL) {
        api_db_failure(res, DB_NOMEM);
        return false;
    }
    enum db_result r = db_project_lookup(req->ctx->db, name, p);
    if (r == DB_NOT_FOUND) { /* answered now, exactly like a private project */
        free(p);
        api_not_found(res, "project", name);
        return false;
    }
    if (r != DB_OK) {
        free(p);
        api_db_failure(res, r);
        return false;
    }
    req->project = p;
    if (!api_caller_may_read(&req->caller, p)) {
        api_not_found(res, "project", name);
        return false;
    }
    if (need == DB_SCOPE_READ || token_covers(&req->caller, p->id, need))
        return true;
    insufficient(req, res, need);
    return false;
}

void
api_request_cleanup(struct api_request *req)
{
    if (req->project != NULL) {
        db_project_cleanup(req->project);
        free(req->project);
        req->project = NULL;
    }
}
