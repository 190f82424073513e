/*
 * /v1/projects and /v1/projects/{project}: material projects, each a closed set of entities
 * (R-ENT-1, R-ENT-2). Members in the spec's style: Name, Title, Visibility; the server's own
 * (revision, times, counts, links) in lower case.
 */
#include "handlers.h"

#include "api_util.h"
#include "db_tokens.h"
#include "db_store.h"
#include "idm_name.h"
#include "idm_patch.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TITLE_MAX 512

static const char *const kind_paths[DB_KIND_COUNT] = {"materials", "metamaterials", "mappings",
                                                      "textures"};

static cJSON *
project_json(const struct db_project *p, bool with_counts)
{
    char buf[256], t[32];
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddStringToObject(doc, "Name", p->name);
    cJSON_AddStringToObject(doc, "Title", p->title ? p->title : "");
    cJSON_AddStringToObject(doc, "Visibility", p->is_private ? "private" : "public");
    cJSON_AddNumberToObject(doc, "revision", (double)p->revision);
    api_time(t, sizeof t, p->created_at);
    cJSON_AddStringToObject(doc, "created_at", t);
    api_time(t, sizeof t, p->updated_at);
    cJSON_AddStringToObject(doc, "updated_at", t);
    if (with_counts) {
        cJSON *counts = cJSON_AddObjectToObject(doc, "counts");
        for (int k = 0; k < DB_KIND_COUNT; k++)
            cJSON_AddNumberToObject(counts, kind_paths[k], (double)p->counts[k]);
    }
    cJSON *links = cJSON_AddObjectToObject(doc, "links");
    snprintf(buf, sizeof buf, "/v1/projects/%s", p->name);
    cJSON_AddStringToObject(links, "self", buf);
    snprintf(buf, sizeof buf, "/v1/projects/%s/index", p->name);
    cJSON_AddStringToObject(links, "index", buf);
    snprintf(buf, sizeof buf, "/v1/projects/%s/changes", p->name);
    cJSON_AddStringToObject(links, "changes", buf);
    for (int k = 0; k < DB_KIND_COUNT; k++) {
        snprintf(buf, sizeof buf, "/v1/projects/%s/%s", p->name, kind_paths[k]);
        cJSON_AddStringToObject(links, kind_paths[k], buf);
    }
    return doc;
}

/* Answers a project with its ETag. */
static void
answer_project(const struct api_request *req, struct api_response *res, int status,
               const struct db_project *p)
{
    char etag[48];
    api_etag(req->ctx, etag, sizeof etag, p->id, p->revision);
    api_json(res, status, project_json(p, true));
    api_header_add(res, "ETag", etag);
}

/* Checks the members of a project body: only Name, Title, Visibility, each of its type.
 * Adds every fault to errors; returns false when there was one. */
static bool
check_members(const cJSON *doc, bool name_allowed, cJSON *errors)
{
    const cJSON *m;
    bool ok = true;
    char ptr[160], msg[256];
    cJSON_ArrayForEach(m, doc)
    {
        snprintf(ptr, sizeof ptr, "/%.120s", m->string);
        msg[0] = '\0';
        const char *name_rule = "R-NAME-1";
        if (strcmp(m->string, "Name") == 0) {
            enum idm_name_fault fault = cJSON_IsString(m)
                                            ? idm_name_check(m->valuestring, strlen(m->valuestring))
                                            : IDM_NAME_BAD_CHAR;
            name_rule = idm_name_fault_rule(fault);
            if (!name_allowed)
                snprintf(msg, sizeof msg, "a project's Name cannot change");
            else if (fault != IDM_NAME_OK)
                snprintf(msg, sizeof msg,
                         "Name must be 1 to 128 characters of A-Z, a-z, 0-9, '_' and '-'");
        } else if (strcmp(m->string, "Title") == 0) {
            if (!cJSON_IsString(m) || strlen(m->valuestring) > TITLE_MAX)
                snprintf(msg, sizeof msg, "Title must be a string of at most %d bytes", TITLE_MAX);
        } else if (strcmp(m->string, "Visibility") == 0) {
            if (!cJSON_IsString(m) ||
                (strcmp(m->valuestring, "public") != 0 && strcmp(m->valuestring, "private") != 0))
                snprintf(msg, sizeof msg, "Visibility must be \"public\" or \"private\"");
        } else {
            snprintf(msg, sizeof msg,
                     "unknown member %.100s: a project has Name, Title and Visibility", m->string);
        }
        if (msg[0] != '\0') {
            cJSON *e = cJSON_CreateObject();
            cJSON_AddStringToObject(e, "pointer", ptr);
            cJSON_AddStringToObject(
                e, "rule",
                strcmp(m->string, "Name") == 0 && name_allowed ? name_rule : "R-API-SCHEMA");
            cJSON_AddStringToObject(e, "message", msg);
            cJSON_AddItemToArray(errors, e);
            ok = false;
        }
    }
    return ok;
}

void
api_project_create(struct api_request *req, struct api_response *res)
{
    cJSON *doc = NULL;
    if (!api_read_json(req, res, &doc))
        return;
    cJSON *errors = cJSON_CreateArray();
    if (!cJSON_IsObject(doc)) {
        api_problem_at(res, 422, "R-API-SCHEMA", "pointer", "",
                       "the body must be a JSON object with Name, Title and Visibility");
        goto out;
    }
    bool ok = check_members(doc, true, errors);
    const cJSON *name = cJSON_GetObjectItemCaseSensitive(doc, "Name");
    if (name == NULL) {
        cJSON *e = cJSON_CreateObject();
        cJSON_AddStringToObject(e, "pointer", "/Name");
        cJSON_AddStringToObject(e, "rule", "R-NAME-1");
        cJSON_AddStringToObject(e, "message", "Name is required");
        cJSON_AddItemToArray(errors, e);
        ok = false;
    }
    if (!ok) {
        api_problem_errors(res, 422, "the project description is invalid", errors);
        errors = NULL;
        goto out;
    }
    const cJSON *title = cJSON_GetObjectItemCaseSensitive(doc, "Title");
    const cJSON *vis = cJSON_GetObjectItemCaseSensitive(doc, "Visibility");
    bool is_private = vis != NULL && strcmp(vis->valuestring, "private") == 0;
    struct db_project p;
    enum db_result r = db_project_create(req->ctx->db, name->valuestring,
                                         title ? title->valuestring : "", is_private, &p);
    if (r == DB_CONFLICT) {
        char detail[256];
        snprintf(detail, sizeof detail,
                 "a project named '%s' exists already (names are "
                 "compared case-insensitively)",
                 name->valuestring);
        api_problem_at(res, 409, "R-NAME-2", "pointer", "/Name", detail);
        goto out;
    }
    if (r != DB_OK) {
        api_db_failure(res, r);
        goto out;
    }
    answer_project(req, res, 201, &p);
    char location[200];
    snprintf(location, sizeof location, "/v1/projects/%s", p.name);
    api_header_add(res, "Location", location);
    db_project_cleanup(&p);
out:
    cJSON_Delete(errors);
    cJSON_Delete(doc);
}

/* Looks up the {project} of the path; answers 404 and returns false when it does not exist. */
bool
api_find_project(struct api_request *req, struct api_response *res, struct db_project *p)
{
    const char *name;
    if (!api_name_param(req, res, 0, &name))
        return false;
    enum db_result r;
    if (req->project != NULL) { /* read by the access check: hand over, not read again */
        *p = *req->project;
        free(req->project);
        req->project = NULL;
        r = DB_OK;
    } else {
        r = db_project_lookup(req->ctx->db, name, p);
    }
    if (r == DB_NOT_FOUND) {
        api_not_found(res, "project", name);
        return false;
    }
    if (r != DB_OK) {
        api_db_failure(res, r);
        return false;
    }
    return true;
}

void
api_project_get(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    if (!api_find_project(req, res, &p))
        return;
    /* the representation has the counts: read it whole, in one transaction */
    char name[DB_NAME_MAX + 1];
    snprintf(name, sizeof name, "%s", p.name);
    db_project_cleanup(&p);
    enum db_result r = db_project_get(req->ctx->db, name, &p);
    if (r != DB_OK) {
        if (r == DB_NOT_FOUND)
            api_not_found(res, "project", name);
        else
            api_db_failure(res, r);
        return;
    }
    char etag[48];
    api_etag(req->ctx, etag, sizeof etag, p.id, p.revision);
    if (api_not_modified(req, etag))
        api_answer_not_modified(res, etag);
    else
        answer_project(req, res, 200, &p);
    db_project_cleanup(&p);
}

/* Maps the outcome of a conditional project write. */
static bool
write_failed(struct api_response *res, enum db_result r, const char *name)
{
    if (r == DB_OK)
        return false;
    if (r == DB_PRECONDITION)
        api_precondition_failed(res);
    else if (r == DB_NOT_FOUND)
        api_not_found(res, "project", name);
    else
        api_db_failure(res, r);
    return true;
}

/* The revision If-Match asks for (0: none); answers 412 and returns false when it cannot
 * match the project. */
static bool
project_precondition(struct api_request *req, struct api_response *res, const struct db_project *p,
                     int64_t *if_revision)
{
    *if_revision = 0;
    switch (api_if_match(req, p->id, if_revision)) {
    case API_PRE_FAILED:
    case API_PRE_ABSENT: /* If-None-Match: * on a project that exists */
        api_precondition_failed(res);
        return false;
    default:
        return true;
    }
}

void
api_project_patch(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    cJSON *patch = NULL, *merged = NULL, *current = NULL;
    cJSON *errors = cJSON_CreateArray();
    if (!api_find_project(req, res, &p)) {
        cJSON_Delete(errors);
        return;
    }
    int64_t if_revision;
    if (!project_precondition(req, res, &p, &if_revision) || !api_read_json(req, res, &patch))
        goto out;
    current = cJSON_CreateObject();
    cJSON_AddStringToObject(current, "Title", p.title);
    cJSON_AddStringToObject(current, "Visibility", p.is_private ? "private" : "public");
    if (!cJSON_IsObject(patch) || idm_merge_patch(current, patch, &merged) != IDM_OK ||
        !cJSON_IsObject(merged)) {
        api_problem_at(res, 422, "R-API-SCHEMA", "pointer", "",
                       "the body must be a JSON merge patch object (RFC 7396)");
        goto out;
    }
    if (!check_members(merged, false, errors)) {
        api_problem_errors(res, 422, "the patched project is invalid", errors);
        errors = NULL;
        goto out;
    }
    const cJSON *title = cJSON_GetObjectItemCaseSensitive(merged, "Title");
    const cJSON *vis = cJSON_GetObjectItemCaseSensitive(merged, "Visibility");
    if (vis == NULL) { /* {"Visibility": null} removes it: no default may open a project */
        api_problem_at(res, 422, "R-API-SCHEMA", "pointer", "/Visibility",
                       "Visibility cannot be removed; set it to \"public\" or \"private\"");
        goto out;
    }
    bool is_private = vis != NULL && strcmp(vis->valuestring, "private") == 0;
    struct db_project updated;
    enum db_result r = db_project_update(req->ctx->db, p.name, if_revision,
                                         title ? title->valuestring : "", &is_private, &updated);
    if (!write_failed(res, r, p.name)) {
        answer_project(req, res, 200, &updated);
        db_project_cleanup(&updated);
    }
out:
    cJSON_Delete(errors);
    cJSON_Delete(current);
    cJSON_Delete(merged);
    cJSON_Delete(patch);
    db_project_cleanup(&p);
}

void
api_project_delete(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    if (!api_find_project(req, res, &p))
        return;
    int64_t if_revision;
    if (project_precondition(req, res, &p, &if_revision) &&
        !write_failed(res, db_project_delete(req->ctx->db, p.name, if_revision), p.name))
        res->status = 204;
    db_project_cleanup(&p);
}

struct list_ctx {
    cJSON *items;
    char last[DB_NAME_MAX + 1];
};

static void
list_one(void *arg, const struct db_project *p)
{
    struct list_ctx *c = arg;
    cJSON_AddItemToArray(c->items, project_json(p, false));
    snprintf(c->last, sizeof c->last, "%s", p->name);
}

/* Answers {"items": [...], "next": link or null} for a listing. base is the path. */
void
api_answer_page(struct api_response *res, cJSON *items, bool more, const char *last,
                const char *base, const struct api_page *page, const char *q)
{
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddItemToObject(doc, "items", items);
    if (more) {
        char cursor[200], next[600];
        api_cursor(last, cursor, sizeof cursor);
        snprintf(next, sizeof next, "%s?limit=%zu&cursor=%s%s%s", base, page->limit, cursor,
                 q ? "&q=" : "", q ? q : "");
        cJSON_AddStringToObject(doc, "next", next);
    } else {
        cJSON_AddNullToObject(doc, "next");
    }
    api_json(res, 200, doc);
}

void
api_project_list(struct api_request *req, struct api_response *res)
{
    struct api_page page;
    if (!api_page_params(req, res, &page))
        return;
    struct list_ctx c = {.items = cJSON_CreateArray()};
    bool more = false;
    /* only what the caller may read: public projects, and those its token is for */
    const struct api_caller *who = &req->caller;
    bool reads = who->authenticated && db_scope_includes((enum db_scope)who->scope, DB_SCOPE_READ);
    enum db_result r = db_project_list(req->ctx->db, page.has_after ? page.after : NULL, page.limit,
                                       reads && who->project_id == 0, reads ? who->project_id : 0,
                                       list_one, &c, &more);
    if (r != DB_OK) {
        cJSON_Delete(c.items);
        api_db_failure(res, r);
        return;
    }
    api_answer_page(res, c.items, more, c.last, "/v1/projects", &page, NULL);
}
