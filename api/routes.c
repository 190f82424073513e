/*
 * The route table and its matcher. Every route of idmatd is one line below with its access
 * level and body kind; openapi/openapi.yaml documents the same list (a test compares them).
 */
#include "api.h"
#include "handlers.h"

#include <stdio.h>
#include <string.h>

#define P "/v1/projects/{project}"
#define ENTITY_ROUTES(path, kind)                                                                   \
    {API_GET, P "/" path, API_ACCESS_READ, API_BODY_NONE, api_entity_list, kind},                   \
        {API_GET, P "/" path "/{name}", API_ACCESS_READ, API_BODY_NONE, api_entity_get, kind},      \
        {API_PUT, P "/" path "/{name}", API_ACCESS_WRITE, API_BODY_JSON, api_entity_put, kind},     \
        {API_PATCH, P "/" path "/{name}", API_ACCESS_WRITE, API_BODY_JSON, api_entity_patch, kind}, \
    {                                                                                               \
        API_DELETE, P "/" path "/{name}", API_ACCESS_WRITE, API_BODY_NONE, api_entity_delete, kind  \
    }

static const struct api_route routes[] = {
    {API_GET, "/healthz", API_ACCESS_PUBLIC, API_BODY_NONE, api_healthz, 0},
    {API_GET, "/openapi.yaml", API_ACCESS_PUBLIC, API_BODY_NONE, api_openapi, 0},
    {API_GET, "/material-index.schema.json", API_ACCESS_PUBLIC, API_BODY_NONE, api_index_schema_doc,
     0},
    {API_GET, "/v1", API_ACCESS_PUBLIC, API_BODY_NONE, api_root, 0},
    {API_GET, "/", API_ACCESS_PUBLIC, API_BODY_NONE, api_catalog_index, 0},
    {API_GET, "/catalog/{asset}", API_ACCESS_PUBLIC, API_BODY_NONE, api_catalog_asset, 0},
    {API_GET, "/metrics", API_ACCESS_METRICS, API_BODY_NONE, api_metrics, 0},
    {API_GET, "/v1/projects", API_ACCESS_PUBLIC, API_BODY_NONE, api_project_list, 0},
    {API_GET, "/v1/materials", API_ACCESS_PUBLIC, API_BODY_NONE, api_search, 0},
    {API_POST, "/v1/projects", API_ACCESS_ADMIN, API_BODY_JSON, api_project_create, 0},
    {API_GET, P, API_ACCESS_READ, API_BODY_NONE, api_project_get, 0},
    {API_PATCH, P, API_ACCESS_WRITE, API_BODY_JSON, api_project_patch, 0},
    {API_DELETE, P, API_ACCESS_ADMIN, API_BODY_NONE, api_project_delete, 0},
    {API_GET, P "/index", API_ACCESS_READ, API_BODY_NONE, api_index_get, 0},
    {API_PUT, P "/index", API_ACCESS_WRITE, API_BODY_JSON, api_index_put, 0},
    {API_GET, P "/changes", API_ACCESS_READ, API_BODY_NONE, api_changes_get, 0},
    {API_GET, P "/dataset", API_ACCESS_READ, API_BODY_NONE, api_dataset_get, 0},
    {API_PUT, P "/dataset", API_ACCESS_WRITE, API_BODY_STREAM, api_dataset_put,
     API_STREAM_UNHASHED},
    {API_GET, P "/imports/{id}", API_ACCESS_READ, API_BODY_NONE, api_import_get, 0},
    {API_GET, "/v1/tokens", API_ACCESS_ADMIN, API_BODY_NONE, api_token_list, 0},
    {API_POST, "/v1/tokens", API_ACCESS_ADMIN, API_BODY_JSON, api_token_create, 0},
    {API_GET, "/v1/tokens/{id}", API_ACCESS_ADMIN, API_BODY_NONE, api_token_get, 0},
    {API_DELETE, "/v1/tokens/{id}", API_ACCESS_ADMIN, API_BODY_NONE, api_token_revoke, 0},
    {API_GET, P "/textures/{name}/images", API_ACCESS_READ, API_BODY_NONE, api_image_list, 0},
    {API_GET, P "/textures/{name}/images/{file}", API_ACCESS_READ, API_BODY_NONE, api_image_get, 0},
    {API_PUT, P "/textures/{name}/images/{file}", API_ACCESS_WRITE, API_BODY_STREAM, api_image_put,
     0},
    {API_DELETE, P "/textures/{name}/images/{file}", API_ACCESS_WRITE, API_BODY_NONE,
     api_image_delete, 0},
    ENTITY_ROUTES("materials", DB_MATERIAL),
    {API_GET, P "/materials/{name}/resolved", API_ACCESS_READ, API_BODY_NONE, api_material_resolved,
     0},
    {API_GET, P "/materials/{name}/gltf", API_ACCESS_READ, API_BODY_NONE, api_material_gltf, 0},
    {API_GET, P "/materials/{name}/images/{image}", API_ACCESS_READ, API_BODY_NONE,
     api_material_image, 0},
    ENTITY_ROUTES("metamaterials", DB_METAMATERIAL),
    ENTITY_ROUTES("mappings", DB_MAPPING),
    ENTITY_ROUTES("textures", DB_TEXTURE),
};

static const char *const method_names[API_METHOD_COUNT] = {
    [API_GET] = "GET",     [API_HEAD] = "HEAD",     [API_POST] = "POST",       [API_PUT] = "PUT",
    [API_PATCH] = "PATCH", [API_DELETE] = "DELETE", [API_OPTIONS] = "OPTIONS",
};

const struct api_route *
api_routes(size_t *count)
{
    *count = sizeof routes / sizeof routes[0];
    return routes;
}

const char *
api_method_name(enum api_method m)
{
    return m >= 0 && m < API_METHOD_COUNT ? method_names[m] : "";
}

enum api_method
api_method_of(const char *token)
{
    for (int m = 0; m < API_METHOD_COUNT; m++)
        if (strcmp(token, method_names[m]) == 0)
            return (enum api_method)m;
    return API_METHOD_OTHER;
}

/* Matches pattern against the segments of a path; binds {params} on success. */
static bool
pattern_matches(const char *pattern, char *const *segs, size_t nsegs, const char **params,
                size_t *nparams)
{
    size_t n = 0, np = 0;
    const char *p = pattern;
    while (*p == '/') {
        p++;
        const char *end = strchr(p, '/');
        size_t len = end ? (size_t)(end - p) : strlen(p);
        if (n >= nsegs)
            return false;
        if (len >= 2 && p[0] == '{' && p[len - 1] == '}') {
            if (segs[n][0] == '\0' || np >= API_MAX_PARAMS)
                return false;
            params[np++] = segs[n];
        } else if (strlen(segs[n]) != len || strncmp(segs[n], p, len) != 0) {
            return false;
        }
        n++;
        p += len;
    }
    if (n != nsegs)
        return false;
    *nparams = np;
    return true;
}

static void
allow_add(char *allow, size_t size, const char *method)
{
    if (strstr(allow, method) != NULL) /* no method name is a substring of another */
        return;
    size_t used = strlen(allow);
    snprintf(allow + used, size - used, "%s%s", used ? ", " : "", method);
}

enum api_match_result
api_route_match(enum api_method method, char *path, struct api_match *m)
{
    memset(m, 0, sizeof *m);
    char *segs[16];
    size_t nsegs = 0;
    if (path[0] != '/')
        return API_MATCH_NOT_FOUND;
    for (char *s = path; s != NULL && *s == '/';) {
        if (nsegs == sizeof segs / sizeof segs[0])
            return API_MATCH_NOT_FOUND;
        *s++ = '\0';
        segs[nsegs++] = s;
        s = strchr(s, '/');
    }
    enum api_method want = method == API_HEAD ? API_GET : method;
    bool path_known = false;
    for (size_t i = 0; i < sizeof routes / sizeof routes[0]; i++) {
        const char *params[API_MAX_PARAMS];
        size_t np = 0;
        if (!pattern_matches(routes[i].pattern, segs, nsegs, params, &np))
            continue;
        if (!path_known) {
            path_known = true;
            m->allow[0] = '\0';
        }
        allow_add(m->allow, sizeof m->allow, method_names[routes[i].method]);
        if (routes[i].method == API_GET)
            allow_add(m->allow, sizeof m->allow, "HEAD");
        if (routes[i].method == want && m->route == NULL) {
            m->route = &routes[i];
            memcpy(m->params, params, sizeof params);
            m->n_params = np;
        }
    }
    if (!path_known)
        return API_MATCH_NOT_FOUND;
    allow_add(m->allow, sizeof m->allow, "OPTIONS");
    return m->route ? API_MATCH_OK : API_MATCH_BAD_METHOD;
}
