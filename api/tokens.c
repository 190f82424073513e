/*
 * /v1/tokens: bearer token management for administrators (a token with the admin scope for
 * every project). The secret of a new token is in the answer to its POST and nowhere else.
 */
#include "handlers.h"

#include "db_tokens.h"
#include "idm_name.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static cJSON *
token_json(const struct db_token *t)
{
    char buf[64];
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddNumberToObject(doc, "id", (double)t->id);
    cJSON_AddStringToObject(doc, "name", t->label);
    cJSON_AddStringToObject(doc, "scope", db_scope_name(t->scope));
    if (t->project[0])
        cJSON_AddStringToObject(doc, "project", t->project);
    else
        cJSON_AddNullToObject(doc, "project");
    api_time(buf, sizeof buf, t->created_at);
    cJSON_AddStringToObject(doc, "created_at", buf);
    if (t->expires_at) {
        api_time(buf, sizeof buf, t->expires_at);
        cJSON_AddStringToObject(doc, "expires_at", buf);
    } else {
        cJSON_AddNullToObject(doc, "expires_at");
    }
    cJSON_AddBoolToObject(doc, "revoked", t->revoked_at != 0);
    snprintf(buf, sizeof buf, "/v1/tokens/%lld", (long long)t->id);
    cJSON *links = cJSON_AddObjectToObject(doc, "links");
    cJSON_AddStringToObject(links, "self", buf);
    return doc;
}

static void
list_one(void *arg, const struct db_token *t)
{
    cJSON_AddItemToArray(arg, token_json(t));
}

void
api_token_list(struct api_request *req, struct api_response *res)
{
    cJSON *items = cJSON_CreateArray();
    enum db_result r = db_token_list(req->ctx->db, 0, list_one, items);
    if (r != DB_OK) {
        cJSON_Delete(items);
        api_db_failure(res, r);
        return;
    }
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddItemToObject(doc, "items", items);
    cJSON_AddNullToObject(doc, "next");
    api_json(res, 200, doc);
    api_header_add(res, "Cache-Control", "no-store");
}

static void
field_error(cJSON *errors, const char *pointer, const char *message)
{
    cJSON *e = cJSON_CreateObject();
    cJSON_AddStringToObject(e, "pointer", pointer);
    cJSON_AddStringToObject(e, "rule", "R-API-SCHEMA");
    cJSON_AddStringToObject(e, "message", message);
    cJSON_AddItemToArray(errors, e);
}

void
api_token_create(struct api_request *req, struct api_response *res)
{
    cJSON *doc = NULL;
    if (!api_read_json(req, res, &doc))
        return;
    cJSON *errors = cJSON_CreateArray();
    enum db_scope scope = DB_SCOPE_READ;
    const char *project = NULL, *label = "";
    double days = 0;
    const cJSON *m;
    char ptr[160];
    if (!cJSON_IsObject(doc))
        field_error(errors, "", "the body must be an object {scope, project, name, expires_days}");
    const cJSON *members = cJSON_IsObject(doc) ? doc : NULL;
    cJSON_ArrayForEach(m, members)
    {
        snprintf(ptr, sizeof ptr, "/%.120s", m->string);
        if (strcmp(m->string, "scope") == 0) {
            if (!cJSON_IsString(m) || !db_scope_of(m->valuestring, &scope))
                field_error(errors, ptr,
                            "scope must be \"read\", \"write\", \"admin\" or \"metrics\"");
        } else if (strcmp(m->string, "project") == 0) {
            if (cJSON_IsString(m) &&
                idm_name_check(m->valuestring, strlen(m->valuestring)) == IDM_NAME_OK)
                project = m->valuestring;
            else if (!cJSON_IsNull(m))
                field_error(errors, ptr, "project must be a project's name, or null for all");
        } else if (strcmp(m->string, "name") == 0) {
            if (cJSON_IsString(m) && strlen(m->valuestring) <= 128)
                label = m->valuestring;
            else
                field_error(errors, ptr, "name must be a label of at most 128 bytes");
        } else if (strcmp(m->string, "expires_days") == 0) {
            if (cJSON_IsNumber(m) && m->valuedouble >= 1 && m->valuedouble <= 36500 &&
                m->valuedouble == (double)(long)m->valuedouble)
                days = m->valuedouble;
            else
                field_error(errors, ptr, "expires_days must be a whole number from 1 to 36500");
        } else {
            field_error(errors, ptr,
                        "unknown member: a token has scope, project, name and "
                        "expires_days");
        }
    }
    if (cJSON_IsObject(doc) && cJSON_GetObjectItemCaseSensitive(doc, "scope") == NULL)
        field_error(errors, "/scope", "scope is required");
    if (scope == DB_SCOPE_METRICS && project != NULL)
        field_error(errors, "/project",
                    "a metrics token reads the server's /metrics: it is bound to no project "
                    "(project null or absent)");
    if (cJSON_GetArraySize(errors) > 0) {
        api_problem_errors(res, 422, "the token request is invalid", errors);
        cJSON_Delete(doc);
        return;
    }
    cJSON_Delete(errors);
    char secret[DB_TOKEN_SECRET_MAX];
    struct db_token t;
    int64_t expires = days > 0 ? (int64_t)time(NULL) + (int64_t)days * 86400 : 0;
    enum db_result r = db_token_create(req->ctx->db, scope, project, label, expires, secret, &t);
    if (r == DB_NOT_FOUND) {
        char detail[200];
        snprintf(detail, sizeof detail, "no project named '%s'", project);
        api_problem_at(res, 422, "R-API-NOT-FOUND", "pointer", "/project", detail);
    } else if (r != DB_OK) {
        api_db_failure(res, r);
    } else {
        cJSON *out = token_json(&t);
        cJSON_AddStringToObject(out, "token", secret);
        api_json(res, 201, out);
        char location[64];
        snprintf(location, sizeof location, "/v1/tokens/%lld", (long long)t.id);
        api_header_add(res, "Location", location);
        api_header_add(res, "Cache-Control", "no-store");
    }
    memset(secret, 0, sizeof secret);
    cJSON_Delete(doc);
}

static bool
token_id(struct api_request *req, struct api_response *res, int64_t *id)
{
    const char *text = req->n_params > 0 ? req->params[0] : "";
    char *end = NULL;
    long long v = strtoll(text, &end, 10);
    if (end == text || *end != '\0' || v <= 0) {
        api_not_found(res, "token", text);
        return false;
    }
    *id = v;
    return true;
}

struct find {
    int64_t id;
    struct db_token t;
    bool found;
};

static void
find_one(void *arg, const struct db_token *t)
{
    struct find *f = arg;
    if (t->id == f->id) {
        f->t = *t;
        f->found = true;
    }
}

void
api_token_get(struct api_request *req, struct api_response *res)
{
    struct find f = {0};
    if (!token_id(req, res, &f.id))
        return;
    enum db_result r = db_token_list(req->ctx->db, 0, find_one, &f);
    if (r != DB_OK)
        api_db_failure(res, r);
    else if (!f.found)
        api_not_found(res, "token", req->params[0]);
    else
        api_json(res, 200, token_json(&f.t));
}

void
api_token_revoke(struct api_request *req, struct api_response *res)
{
    int64_t id;
    if (!token_id(req, res, &id))
        return;
    struct db_token t;
    enum db_result r = db_token_revoke(req->ctx->db, id, &t);
    if (r == DB_NOT_FOUND)
        api_not_found(res, "token", req->params[0]);
    else if (r != DB_OK)
        api_db_failure(res, r);
    else
        res->status = 204;
}
