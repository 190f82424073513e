/*
 * Problem details (RFC 9457) and JSON answers. Every error idmatd sends is built here, so that
 * all of them carry the same members: type, title, status, detail, instance, request_id and,
 * where a field is at fault, errors: [{pointer|header|query|path, rule, message}].
 */
#include "api.h"
#include "idm_json.h"

#include <cjson/cJSON.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

struct status_text {
    int status;
    const char *title;
    const char *slug; /* the end of the problem type URI */
};

static const struct status_text statuses[] = {
    {400, "Bad Request", "bad-request"},
    {401, "Unauthorized", "unauthorized"},
    {403, "Forbidden", "forbidden"},
    {404, "Not Found", "not-found"},
    {405, "Method Not Allowed", "method-not-allowed"},
    {406, "Not Acceptable", "not-acceptable"},
    {409, "Conflict", "conflict"},
    {411, "Length Required", "length-required"},
    {412, "Precondition Failed", "precondition-failed"},
    {413, "Content Too Large", "content-too-large"},
    {414, "URI Too Long", "uri-too-long"},
    {415, "Unsupported Media Type", "unsupported-media-type"},
    {416, "Range Not Satisfiable", "range-not-satisfiable"},
    {422, "Unprocessable Content", "validation-failed"},
    {428, "Precondition Required", "precondition-required"},
    {429, "Too Many Requests", "too-many-requests"},
    {431, "Request Header Fields Too Large", "header-fields-too-large"},
    {500, "Internal Server Error", "internal-error"},
    {501, "Not Implemented", "not-implemented"},
    {503, "Service Unavailable", "unavailable"},
    {507, "Insufficient Storage", "insufficient-storage"},
};

static const struct status_text *
status_text(int status)
{
    for (size_t i = 0; i < sizeof statuses / sizeof statuses[0]; i++)
        if (statuses[i].status == status)
            return &statuses[i];
    return NULL;
}

/* The last resort when even the problem cannot be built: a fixed body, no allocation. */
static void
out_of_memory(struct api_response *res)
{
    static const char body[] = "{\"type\":\"urn:idmatd:problem:unavailable\","
                               "\"title\":\"Service Unavailable\",\"status\":503,"
                               "\"detail\":\"out of memory\"}";
    free(res->body);
    res->body = NULL;
    res->status = 503;
    res->content_type = "application/problem+json";
    res->static_body = (const unsigned char *)body;
    res->body_len = sizeof body - 1;
}

static void
set_body(struct api_response *res, int status, const char *content_type, cJSON *doc)
{
    size_t len = 0;
    char *text = doc ? idm_json_print(doc, &len) : NULL;
    cJSON_Delete(doc);
    if (text == NULL) {
        out_of_memory(res);
        return;
    }
    free(res->body);
    res->static_body = NULL;
    res->status = status;
    res->content_type = content_type;
    res->body = text;
    res->body_len = len;
}

void
api_json(struct api_response *res, int status, cJSON *doc)
{
    set_body(res, status, "application/json", doc);
}

void
api_problem_errors(struct api_response *res, int status, const char *detail, cJSON *errors)
{
    api_problem_extra(res, status, detail, errors, NULL, NULL);
}

void
api_problem_extra(struct api_response *res, int status, const char *detail, cJSON *errors,
                  const char *extra_name, cJSON *extra)
{
    const struct status_text *st = status_text(status);
    char type[64];
    snprintf(type, sizeof type, "urn:idmatd:problem:%s", st ? st->slug : "error");
    cJSON *doc = cJSON_CreateObject();
    if (doc == NULL) {
        cJSON_Delete(errors);
        cJSON_Delete(extra);
        out_of_memory(res);
        return;
    }
    cJSON_AddStringToObject(doc, "type", type);
    cJSON_AddStringToObject(doc, "title", st ? st->title : "Error");
    cJSON_AddNumberToObject(doc, "status", status);
    if (detail != NULL)
        cJSON_AddStringToObject(doc, "detail", detail);
    if (res->instance != NULL)
        cJSON_AddStringToObject(doc, "instance", res->instance);
    if (res->request_id != NULL)
        cJSON_AddStringToObject(doc, "request_id", res->request_id);
    if (errors != NULL)
        cJSON_AddItemToObject(doc, "errors", errors);
    if (extra != NULL)
        cJSON_AddItemToObject(doc, extra_name, extra);
    set_body(res, status, "application/problem+json", doc);
}

void
api_problem_at(struct api_response *res, int status, const char *rule, const char *location,
               const char *name, const char *detail)
{
    cJSON *errors = NULL;
    if (rule != NULL) {
        errors = cJSON_CreateArray();
        cJSON *e = cJSON_CreateObject();
        cJSON_AddItemToArray(errors, e);
        if (location != NULL && name != NULL)
            cJSON_AddStringToObject(e, location, name);
        cJSON_AddStringToObject(e, "rule", rule);
        cJSON_AddStringToObject(e, "message", detail);
    }
    api_problem_errors(res, status, detail, errors);
}

void
api_problem(struct api_response *res, int status, const char *rule, const char *detail)
{
    api_problem_at(res, status, rule, NULL, NULL, detail);
}

bool
api_header_add(struct api_response *res, const char *name, const char *value)
{
    if (res->n_headers >= API_MAX_HEADERS)
        return false;
    char *copy = strdup(value);
    if (copy == NULL)
        return false;
    res->headers[res->n_headers].name = name;
    res->headers[res->n_headers].value = copy;
    res->n_headers++;
    return true;
}

void
api_file(struct api_response *res, int status, const char *content_type, int fd, uint64_t offset,
         uint64_t length)
{
    free(res->body);
    res->body = NULL;
    res->static_body = NULL;
    if (res->fd_set)
        close(res->fd);
    res->status = status;
    res->content_type = content_type;
    res->fd_set = true;
    res->fd = fd;
    res->fd_offset = offset;
    res->fd_length = length;
}

void
api_response_cleanup(struct api_response *res)
{
    if (res->fd_set)
        close(res->fd);
    free(res->body);
    if (res->read != NULL && res->read_free != NULL)
        res->read_free(res->read_cls);
    for (size_t i = 0; i < res->n_headers; i++)
        free(res->headers[i].value);
    memset(res, 0, sizeof *res);
}
