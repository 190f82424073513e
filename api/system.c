/* The service's own resources: health, the API root and the OpenAPI document. */
#include "handlers.h"

#include "db.h"

#include <cjson/cJSON.h>

extern const unsigned char api_openapi_yaml[];
extern const size_t api_openapi_yaml_len;
extern const unsigned char api_index_schema[];
extern const size_t api_index_schema_len;

void
api_healthz(struct api_request *req, struct api_response *res)
{
    enum db_result r = db_ping(req->ctx->db);
    if (r != DB_OK) {
        api_problem(res, 503, NULL, "the database does not answer");
        return;
    }
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddStringToObject(doc, "status", "ok");
    api_json(res, 200, doc);
    api_header_add(res, "Cache-Control", "no-store");
}

void
api_root(struct api_request *req, struct api_response *res)
{
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddStringToObject(doc, "name", "idmatd");
    cJSON_AddStringToObject(doc, "version", req->ctx->version);
    cJSON_AddStringToObject(doc, "spec", "IDM-3D.Material 1.2");
    cJSON *links = cJSON_AddObjectToObject(doc, "links");
    cJSON_AddStringToObject(links, "self", "/v1");
    cJSON_AddStringToObject(links, "openapi", "/openapi.yaml");
    cJSON_AddStringToObject(links, "health", "/healthz");
    cJSON_AddStringToObject(links, "projects", "/v1/projects");
    cJSON_AddStringToObject(links, "index_schema", "/material-index.schema.json");
    api_json(res, 200, doc);
}

void
api_openapi(struct api_request *req, struct api_response *res)
{
    res->status = 200;
    res->content_type = "application/yaml";
    res->static_body = api_openapi_yaml;
    res->body_len = api_openapi_yaml_len;
    api_header_add(res, "Cache-Control", "public, max-age=300");
}

void
api_index_schema_doc(struct api_request *req, struct api_response *res)
{
    res->status = 200;
    res->content_type = "application/schema+json";
    res->static_body = api_index_schema;
    res->body_len = api_index_schema_len;
    api_header_add(res, "Cache-Control", "public, max-age=300");
}
