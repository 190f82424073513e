/*
 * /v1/projects/{project}/{materials|metamaterials|mappings|textures}[/{name}]: the entities
 * of a project. A body is an entity document in the spec's vocabulary (idm_entity.h); an
 * answer is an envelope: {kind, name, revision, created_at, updated_at, document, warnings,
 * links}, with the document as stored (Name in its stored spelling), so that GET then PUT of
 * `document` round-trips. ?resolved=true on a material adds `resolved`, the view with its
 * metamaterial merged in (R-META-1).
 */
#include "handlers.h"
#include "idm_json.h"

#include "idm_entity.h"
#include "idm_name.h"
#include "idm_patch.h"
#include "idm_render.h"
#include "db_images.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static const char *const kind_paths[DB_KIND_COUNT] = {"materials", "metamaterials", "mappings",
                                                      "textures"};

/* db and model number the kinds alike; this keeps it so. */
_Static_assert((int)DB_MATERIAL == (int)IDM_MATERIAL && (int)DB_TEXTURE == (int)IDM_TEXTURE &&
                   (int)DB_MAPPING == (int)IDM_MAPPING &&
                   (int)DB_METAMATERIAL == (int)IDM_METAMATERIAL,
               "db_kind and idm_kind must agree");

static enum db_kind
route_kind(const struct api_request *req)
{
    return (enum db_kind)req->route->arg;
}

/* The stored document with Name first. Caller frees. */
static cJSON *
document_of(const struct db_entity *e)
{
    cJSON *stored = api_stored_json(e->doc);
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddStringToObject(doc, "Name", e->name);
    while (stored != NULL && stored->child != NULL) {
        cJSON *m = cJSON_DetachItemViaPointer(stored, stored->child);
        cJSON_AddItemToObject(doc, m->string, m);
    }
    cJSON_Delete(stored);
    return doc;
}

/* The stored text t as canonical JSON: itself, or for a row that is not valid UTF-8 a new
 * print (see api_text_stored). Either *tmp is NULL and the text is stored, or the caller frees
 * *tmp. NULL when memory is short. */
static const char *
canonical(const char *stored, char **tmp)
{
    *tmp = NULL;
    struct api_text t = {0};
    if (stored == NULL || idm_json_utf8_valid(stored, strlen(stored)))
        return stored;
    api_text_stored(&t, stored);
    if (t.oom) {
        free(t.p);
        return NULL;
    }
    *tmp = t.p;
    return t.p;
}

/* Appends the members of the object text obj after what t holds (the opening brace and at
 * least one member already written), then the closing brace. */
static void
splice_members(struct api_text *t, const char *obj)
{
    const char *p = obj ? obj + strspn(obj, " \t\r\n") : "";
    if (*p != '{') { /* not an object: nothing to add */
        api_text_puts(t, "}");
        return;
    }
    p += 1 + strspn(p + 1, " \t\r\n");
    if (*p != '}')
        api_text_puts(t, ",");
    api_text_puts(t, p);
}

/* The envelope of e as JSON text, without its closing brace (the caller may add members):
 * the stored document and warnings are spliced in as text, never parsed; extra (a JSON array,
 * may be NULL) is appended to the warnings. */
static void
envelope_text(struct api_text *t, const char *project, const struct db_entity *e,
              const char *profile, const cJSON *extra, const cJSON *more_links)
{
    char ts[32], self[300], *tmp = NULL;
    api_text_puts(t, "{\"kind\":");
    api_text_string(t, db_kind_name(e->kind));
    api_text_puts(t, ",\"name\":");
    api_text_string(t, e->name);
    if (profile != NULL) {
        api_text_puts(t, ",\"profile\":");
        api_text_string(t, profile);
    }
    api_text_printf(t, ",\"revision\":%lld", (long long)e->revision);
    api_time(ts, sizeof ts, e->created_at);
    api_text_puts(t, ",\"created_at\":");
    api_text_string(t, ts);
    api_time(ts, sizeof ts, e->updated_at);
    api_text_puts(t, ",\"updated_at\":");
    api_text_string(t, ts);
    api_text_puts(t, ",\"document\":{\"Name\":");
    api_text_string(t, e->name);
    const char *doc = canonical(e->doc, &tmp);
    if (doc == NULL && e->doc != NULL)
        t->oom = true;
    splice_members(t, doc);
    free(tmp);

    api_text_puts(t, ",\"warnings\":");
    const char *w = canonical(e->warnings, &tmp);
    if (w == NULL && e->warnings != NULL)
        t->oom = true;
    const char *wp = w ? w + strspn(w, " \t\r\n") : "";
    char *more = extra && extra->child ? idm_json_print(extra, NULL) : NULL;
    if (extra && extra->child && more == NULL)
        t->oom = true;
    if (*wp != '[') {
        api_text_puts(t, more ? more : "[]");
    } else if (more == NULL) {
        api_text_puts(t, wp);
    } else {
        size_t wl = strlen(wp);
        while (wl > 0 && wp[wl - 1] != ']')
            wl--;
        bool empty = wl > 0 && wp[1 + strspn(wp + 1, " \t\r\n")] == ']';
        api_text_put(t, wp, wl > 0 ? wl - 1 : 0); /* without its ']' */
        if (!empty)
            api_text_puts(t, ",");
        api_text_puts(t, more + 1); /* without its '[' */
    }
    free(more);
    free(tmp);
    snprintf(self, sizeof self, "/v1/projects/%s/%s/%s", project, kind_paths[e->kind], e->name);
    api_text_puts(t, ",\"links\":{\"self\":");
    api_text_string(t, self);
    char *links = more_links && more_links->child ? idm_json_print(more_links, NULL) : NULL;
    if (more_links && more_links->child && links == NULL)
        t->oom = true;
    if (links != NULL) { /* its members after self: without its braces */
        api_text_puts(t, ",");
        api_text_put(t, links + 1, strlen(links) - 2);
    }
    free(links);
    api_text_puts(t, "}");
}

static bool
find_entity(struct api_request *req, struct api_response *res, const struct db_project *p,
            struct db_entity *e)
{
    return api_find_entity(req, res, p, route_kind(req), e);
}

bool
api_find_entity(struct api_request *req, struct api_response *res, const struct db_project *p,
                enum db_kind kind, struct db_entity *e)
{
    const char *name;
    if (!api_name_param(req, res, 1, &name))
        return false;
    enum db_result r = db_entity_get(req->ctx->db, p->id, name, e);
    if (r == DB_OK && e->kind != kind) {
        char detail[300];
        snprintf(detail, sizeof detail, "no %s named '%s'; '%s' is a %s", db_kind_name(kind), name,
                 e->name, db_kind_name(e->kind));
        api_problem_at(res, 404, "R-API-NOT-FOUND", "path", res->instance, detail);
        db_entity_cleanup(e);
        return false;
    }
    if (r == DB_NOT_FOUND)
        api_not_found(res, db_kind_name(kind), name);
    else if (r != DB_OK)
        api_db_failure(res, r);
    return r == DB_OK;
}

/* The metamaterial a material document names, or NULL. Caller frees with cJSON_Delete. */
static cJSON *
metamaterial_of(struct api_request *req, const struct db_project *p, const cJSON *doc,
                int64_t *revision)
{
    const cJSON *m = cJSON_GetObjectItemCaseSensitive(doc, "Metamaterial");
    struct db_entity meta;
    if (!cJSON_IsString(m) || db_entity_get(req->ctx->db, p->id, m->valuestring, &meta) != DB_OK)
        return NULL;
    cJSON *out = meta.kind == DB_METAMATERIAL ? document_of(&meta) : NULL;
    *revision = meta.revision;
    db_entity_cleanup(&meta);
    return out;
}

/* The facts idm_image_hints needs, gathered from one query of the referenced textures. */
struct image_facts {
    struct idm_map_fact facts[IDM_MAP_COUNT];
    char textures[IDM_MAP_COUNT][DB_NAME_MAX + 1];
    char files[IDM_MAP_COUNT][DB_IMAGE_FILE_NAME_MAX + 1];
    bool std_seen[IDM_MAP_COUNT]; /* the mean is the std image's: larger ones do not replace it */
    size_t n;
    int64_t max_revision; /* of the referenced textures: the warnings change with it */
};

bool
api_image_mean(const struct db_image *im, double mean[3])
{
    cJSON *info = api_stored_json(im->info);
    const cJSON *m = cJSON_GetObjectItemCaseSensitive(info, "mean");
    static const char *const keys[3] = {"Red", "Green", "Blue"};
    const cJSON *grey = cJSON_GetObjectItemCaseSensitive(m, "Grey");
    bool ok = m != NULL;
    for (int c = 0; ok && c < 3; c++) {
        const cJSON *v = cJSON_IsNumber(grey) ? grey : cJSON_GetObjectItemCaseSensitive(m, keys[c]);
        ok = cJSON_IsNumber(v);
        if (ok)
            mean[c] = v->valuedouble;
    }
    cJSON_Delete(info);
    return ok;
}

static void
gather_image(void *arg, const char *role, const char *texture, int64_t revision,
             const struct db_image *im)
{
    struct image_facts *f = arg;
    if (revision > f->max_revision)
        f->max_revision = revision;
    for (size_t i = 0; i < f->n; i++) {
        struct idm_map_fact *fact = &f->facts[i];
        if (strcmp(fact->param, role) != 0)
            continue;
        snprintf(f->textures[i], sizeof f->textures[i], "%s", texture); /* stored spelling */
        fact->texture = f->textures[i];
        if (im == NULL || strcmp(im->map, idm_map_image(fact->param)) != 0)
            continue;
        fact->has_image = true;
        /* the std image, else the largest: rows come smallest first */
        bool is_std = strcmp(im->res, "std") == 0;
        if (strcmp(fact->param, "DiffuseMap") == 0 && (is_std || !f->std_seen[i]) &&
            api_image_mean(im, fact->mean)) {
            fact->has_mean = true;
            f->std_seen[i] = is_std;
            snprintf(f->files[i], sizeof f->files[i], "%s", im->file_name);
            fact->file = f->files[i];
        }
    }
}

/* The members of a stored material or metamaterial that read-time warnings look at (the map
 * parameters and Diffuse), picked out of its text without building the rest: a document with
 * a million Extensions members costs no more to warn about than one without. NULL when there
 * are none or the text cannot be read so. Caller frees with cJSON_Delete. */
static cJSON *
hint_members(const struct db_entity *e)
{
    const char *names[IDM_MAP_COUNT + 1];
    size_t n = 0;
    for (size_t i = 0; i < IDM_MAP_COUNT; i++)
        names[n++] = idm_map_param(i);
    names[n++] = "Diffuse";
    /* a map parameter is a string, Diffuse an object of three numbers */
    return api_stored_members(e->doc, names, n);
}

/* Warnings that depend on the images of the textures a material or metamaterial names (a map
 * its texture lacks, R-TEX-5; Diffuse far from the diffuse image's mean, R-PAR-1), computed on
 * every read, since images may arrive after the entity. One query. *found: the warnings (a
 * JSON array, caller frees; NULL when none). Returns the largest revision of the referenced
 * textures (0: none), for the ETag. */
static int64_t
image_warnings(struct api_request *req, const struct db_entity *e, cJSON **found)
{
    *found = NULL;
    if (e->kind != DB_MATERIAL && e->kind != DB_METAMATERIAL)
        return 0;
    cJSON *doc = hint_members(e);
    struct image_facts *f = doc ? calloc(1, sizeof *f) : NULL;
    if (f == NULL) {
        cJSON_Delete(doc);
        return 0;
    }
    for (size_t i = 0; i < IDM_MAP_COUNT; i++) {
        const char *param = idm_map_param(i);
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(doc, param);
        if (cJSON_IsString(v))
            f->facts[f->n++] = (struct idm_map_fact){.param = param, .texture = v->valuestring};
    }
    int64_t revision = 0;
    if (f->n > 0 && db_images_referenced(req->ctx->db, e->id, gather_image, f) == DB_OK) {
        struct idm_report report;
        idm_report_init(&report, 0);
        if (idm_image_hints(doc, f->facts, f->n, "", &report) == IDM_OK)
            *found = api_issues_json(&report, IDM_WARNING);
        idm_report_cleanup(&report);
        revision = f->max_revision;
    }
    free(f);
    cJSON_Delete(doc);
    return revision;
}

/* Metamaterials read for the profiles of one answer (a listing page), by name: each distinct
 * one is read once. Their map members only. */
#define PROFILE_CACHE_MAX 32
struct profile_cache {
    char names[PROFILE_CACHE_MAX][DB_NAME_MAX + 1];
    cJSON *maps[PROFILE_CACHE_MAX]; /* NULL: none of that name, or no map */
    size_t n;
};

static void
profile_cache_cleanup(struct profile_cache *c)
{
    for (size_t i = 0; i < c->n; i++)
        cJSON_Delete(c->maps[i]);
    c->n = 0;
}

/* The map members (and Metamaterial) of a stored document text. Caller frees. */
static cJSON *
map_members(const char *text)
{
    const char *names[IDM_MAP_COUNT + 1];
    size_t n = 0;
    for (size_t i = 0; i < IDM_MAP_COUNT; i++)
        names[n++] = idm_map_param(i);
    names[n++] = "Metamaterial";
    return api_stored_members(text, names, n);
}

/* The profile (R-PROF, idm_material_profile) of material e: from its own maps, and when they do
 * not make it "pbr", with its metamaterial's (read once per name through cache, which may be
 * NULL). NULL for other kinds. */
static const char *
profile_of(struct api_request *req, int64_t project_id, const struct db_entity *e,
           struct profile_cache *cache)
{
    if (e->kind != DB_MATERIAL)
        return NULL;
    cJSON *doc = map_members(e->doc);
    const char *profile = idm_material_profile(doc, NULL);
    const cJSON *m = cJSON_GetObjectItemCaseSensitive(doc, "Metamaterial");
    if (strcmp(profile, "pbr") == 0 || !cJSON_IsString(m)) {
        cJSON_Delete(doc);
        return profile;
    }
    cJSON *meta = NULL;
    bool cached = false;
    for (size_t i = 0; cache != NULL && i < cache->n && !cached; i++)
        if (strcasecmp(cache->names[i], m->valuestring) == 0) {
            meta = cache->maps[i];
            cached = true;
        }
    if (!cached) {
        struct db_entity me;
        if (db_entity_get(req->ctx->db, project_id, m->valuestring, &me) == DB_OK) {
            if (me.kind == DB_METAMATERIAL)
                meta = map_members(me.doc);
            db_entity_cleanup(&me);
        }
    }
    profile = idm_material_profile(doc, meta);
    if (!cached && cache != NULL && cache->n < PROFILE_CACHE_MAX) {
        snprintf(cache->names[cache->n], sizeof cache->names[0], "%s", m->valuestring);
        cache->maps[cache->n++] = meta;
    } else if (!cached) {
        cJSON_Delete(meta);
    }
    cJSON_Delete(doc);
    return profile;
}

void
api_entity_get(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    struct db_entity e;
    if (!api_find_project(req, res, &p))
        return;
    if (!find_entity(req, res, &p, &e)) {
        db_project_cleanup(&p);
        return;
    }
    const char *resolved_q = api_query(req, "resolved");
    bool resolved = resolved_q && (strcmp(resolved_q, "true") == 0 || strcmp(resolved_q, "1") == 0);
    char etag[64];
    api_etag(req->ctx, etag, sizeof etag, p.id, e.revision);
    cJSON *found = NULL;
    int64_t trev = image_warnings(req, &e, &found);
    if (trev > 0) /* the warnings change with the images of the textures */
        api_etag_extend(req->ctx, etag, sizeof etag, 't', trev);
    cJSON *doc = NULL, *meta = NULL, *view = NULL;
    if (resolved && e.kind == DB_MATERIAL) {
        /* the one read that needs the document as a tree: merging it with its metamaterial */
        doc = document_of(&e);
        int64_t mrev = 0;
        meta = metamaterial_of(req, &p, doc, &mrev);
        if (idm_material_resolve(doc, meta, &view) != IDM_OK)
            view = NULL;
        /* the view changes with the metamaterial too */
        api_etag_extend(req->ctx, etag, sizeof etag, 'm', mrev);
    }
    cJSON *links = NULL;
    if (e.kind == DB_MATERIAL || e.kind == DB_METAMATERIAL) { /* versioned URLs of the maps */
        links = cJSON_CreateObject();
        cJSON *maps = view ? NULL : hint_members(&e); /* the map members suffice */
        int64_t digest = links ? api_map_links(req, &p, view ? view : maps, links) : 0;
        cJSON_Delete(maps);
        if (digest != 0) /* they change with the derivative settings too */
            api_etag_extend(req->ctx, etag, sizeof etag, 'l', digest);
    }
    if (api_not_modified(req, etag)) {
        api_answer_not_modified(res, etag);
    } else {
        struct api_text t = {0};
        envelope_text(&t, p.name, &e, profile_of(req, p.id, &e, NULL), found, links);
        char *printed = view ? idm_json_print(view, NULL) : NULL;
        if (view != NULL && printed == NULL)
            t.oom = true;
        if (printed != NULL) {
            api_text_puts(&t, ",\"resolved\":");
            api_text_puts(&t, printed);
        }
        free(printed);
        api_text_puts(&t, "}");
        api_answer_text(res, 200, &t);
        if (res->status == 200)
            api_header_add(res, "ETag", etag);
    }
    cJSON_Delete(found);
    cJSON_Delete(links);
    cJSON_Delete(doc);
    cJSON_Delete(meta);
    cJSON_Delete(view);
    db_entity_cleanup(&e);
    db_project_cleanup(&p);
}

/* The rule across entities (AlphaMap needs Overlay, on a material's effective values), run by
 * db_entity_put_checked inside the write, on what is committed: for a material with the
 * metamaterial it names, for a metamaterial with every material that names it. */
struct across {
    enum db_kind kind;         /* of the entity written */
    const cJSON *doc;          /* its document */
    struct idm_report *report; /* gets the errors */
    cJSON *names;              /* metamaterial: the materials that would break it, in error order */
    bool nomem;
};

static bool
check_related(void *arg, const struct db_entity *related)
{
    struct across *a = arg;
    cJSON *other = api_stored_json(related->doc);
    if (other == NULL) {
        a->nomem = true;
        return false;
    }
    size_t errors = a->report->errors;
    enum idm_result r =
        a->kind == DB_MATERIAL
            ? idm_material_check(a->doc, other, "", a->report)
            : idm_metamaterial_check_referrer(a->doc, other, related->name, "", a->report);
    cJSON_Delete(other);
    if (r == IDM_NOMEM)
        a->nomem = true;
    else if (a->kind == DB_METAMATERIAL && a->report->errors > errors &&
             !cJSON_AddItemToArray(a->names, cJSON_CreateString(related->name)))
        a->nomem = true;
    return r == IDM_OK;
}

/* Answers 422 for a metamaterial that would leave materials breaking a rule: each error names
 * its material (member "name"). */
static void
answer_referrers_invalid(struct api_response *res, const struct idm_report *report,
                         const cJSON *names, const char *meta_name)
{
    cJSON *errors = api_issues_json(report, IDM_ERROR);
    const cJSON *name = names != NULL ? names->child : NULL;
    for (cJSON *err = errors != NULL ? errors->child : NULL; err != NULL && name != NULL;
         err = err->next, name = name->next)
        cJSON_AddStringToObject(err, "name", name->valuestring);
    char detail[300];
    int n = cJSON_GetArraySize(names);
    snprintf(detail, sizeof detail,
             "metamaterial '%s' would leave %d material%s with an AlphaMap but without "
             "Overlay: true (R-PAR-1)",
             meta_name, n, n == 1 ? "" : "s");
    api_problem_extra(res, 422, detail, errors, NULL, NULL);
}

/* Validates doc as the entity `name` of the route's kind and stores it: the shared part of
 * PUT and PATCH. if_revision as db_entity_put takes it. The rule across a material and its
 * metamaterial is checked inside the write (struct across), so that a concurrent write of the
 * one cannot slip past the check of the other. */
static void
store_entity(struct api_request *req, struct api_response *res, const struct db_project *p,
             const char *name, cJSON *doc, int64_t if_revision)
{
    enum db_kind kind = route_kind(req);
    struct idm_report report;
    struct idm_refs refs = {0};
    struct db_ref *dbrefs = NULL;
    char *text = NULL, *warn_text = NULL;
    cJSON *referrers = NULL;
    idm_report_init(&report, 0);
    if (!cJSON_IsObject(doc)) {
        idm_report_add(&report, IDM_ERROR, "R-IDX-1", "", "a %s must be a JSON object",
                       db_kind_name(kind));
        api_answer_invalid(res, &report, NULL);
        goto out;
    }
    if (!idm_entity_name_agrees(doc, name)) {
        idm_report_add(&report, IDM_ERROR, "R-NAME-1", "/Name",
                       "Name '%.128s' does not match the name in the URL, '%s'",
                       idm_entity_name(doc) ? idm_entity_name(doc) : "", name);
    }
    enum idm_result vr = idm_entity_validate((enum idm_kind)kind, doc, false, "", &report);
    if (vr == IDM_NOMEM || idm_entity_refs((enum idm_kind)kind, doc, "", &refs) == IDM_NOMEM) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    if (report.errors > 0) {
        api_answer_invalid(res, &report, NULL);
        goto out;
    }
    /* a material without metamaterial needs nothing stored for the rule across entities */
    bool alone = kind == DB_MATERIAL &&
                 !cJSON_IsString(cJSON_GetObjectItemCaseSensitive(doc, "Metamaterial"));
    if (alone && idm_material_check(doc, NULL, "", &report) == IDM_NOMEM) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    if (report.errors > 0) {
        api_answer_invalid(res, &report, NULL);
        goto out;
    }
    struct across across = {.kind = kind, .doc = doc, .report = &report};
    struct db_put_check check = {.role = "Metamaterial",
                                 .incoming = kind == DB_METAMATERIAL,
                                 .fn = check_related,
                                 .arg = &across};
    bool checked = (kind == DB_MATERIAL && !alone) || kind == DB_METAMATERIAL;
    if (kind == DB_METAMATERIAL && (across.names = cJSON_CreateArray()) == NULL) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    referrers = across.names;
    dbrefs = calloc(refs.count ? refs.count : 1, sizeof *dbrefs);
    for (size_t i = 0; dbrefs && i < refs.count; i++)
        dbrefs[i] = (struct db_ref){refs.items[i].role, refs.items[i].target,
                                    (enum db_kind)refs.items[i].kind};
    cJSON_DeleteItemFromObjectCaseSensitive(doc, "Name");
    text = idm_json_print(doc, NULL);
    cJSON *warnings = api_issues_json(&report, IDM_WARNING);
    warn_text = warnings ? idm_json_print(warnings, NULL) : NULL;
    cJSON_Delete(warnings);
    if (dbrefs == NULL || text == NULL || warn_text == NULL) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    if (!api_entity_size_ok(req, res, strlen(text), ""))
        goto out;
    struct db_entity e;
    struct db_conflict c;
    bool created = false;
    enum db_result r =
        db_entity_put_checked(req->ctx->db, p->id, kind, name, text, warn_text, dbrefs, refs.count,
                              if_revision, checked ? &check : NULL, &e, &created, &c);
    if (r == DB_REFUSED && across.nomem)
        r = DB_NOMEM;
    char detail[400];
    switch (r) {
    case DB_OK: {
        char etag[48], location[300];
        api_etag(req->ctx, etag, sizeof etag, p->id, e.revision);
        struct api_text t = {0};
        envelope_text(&t, p->name, &e, profile_of(req, p->id, &e, NULL), NULL, NULL);
        api_text_puts(&t, "}");
        api_answer_text(res, created ? 201 : 200, &t);
        if (res->status != 201 && res->status != 200) {
            db_entity_cleanup(&e);
            break;
        }
        api_header_add(res, "ETag", etag);
        if (created) {
            snprintf(location, sizeof location, "/v1/projects/%s/%s/%s", p->name, kind_paths[kind],
                     e.name);
            api_header_add(res, "Location", location);
        }
        db_entity_cleanup(&e);
        break;
    }
    case DB_CONFLICT:
        snprintf(detail, sizeof detail,
                 "the name '%s' is taken in project '%s' by %s '%s': names are unique across all "
                 "kinds, compared case-insensitively",
                 name, p->name, db_kind_name(c.kind), c.name);
        api_problem_at(res, 409, "R-NAME-2", "path", res->instance, detail);
        break;
    case DB_DANGLING: {
        const char *ptr = "";
        for (size_t i = 0; i < refs.count; i++)
            if (c.role != NULL && strcmp(refs.items[i].role, c.role) == 0)
                ptr = refs.items[i].pointer;
        if (c.wrong_kind)
            snprintf(detail, sizeof detail, "%s names '%s', which is a %s, not a %s",
                     c.role ? c.role : "a reference", c.name, db_kind_name(c.found_kind),
                     db_kind_name(c.kind));
        else
            snprintf(detail, sizeof detail,
                     "%s names '%s', but project '%s' has no %s of that name",
                     c.role ? c.role : "a reference", c.name, p->name, db_kind_name(c.kind));
        api_problem_at(res, 422, "R-ENT-2", "pointer", ptr, detail);
        break;
    }
    case DB_REFUSED:
        if (kind == DB_METAMATERIAL)
            answer_referrers_invalid(res, &report, across.names, name);
        else
            api_answer_invalid(res, &report, NULL);
        break;
    case DB_PRECONDITION:
        if (if_revision < 0)
            api_problem_at(res, 412, "R-API-PRECONDITION", "header", "If-None-Match",
                           "the entity exists already (If-None-Match: *)");
        else
            api_precondition_failed(res);
        break;
    default:
        api_db_failure(res, r);
    }
out:
    cJSON_Delete(referrers);
    free(text);
    free(warn_text);
    free(dbrefs);
    idm_refs_cleanup(&refs);
    idm_report_cleanup(&report);
}

/* The revision db_entity_put is to check, from If-Match / If-None-Match. */
static bool
entity_precondition(struct api_request *req, struct api_response *res, int64_t project_id,
                    int64_t *if_revision)
{
    int64_t rev = 0;
    switch (api_if_match(req, project_id, &rev)) {
    case API_PRE_NONE:
        *if_revision = 0;
        return true;
    case API_PRE_ABSENT:
        *if_revision = -1;
        return true;
    case API_PRE_EXISTS:
        *if_revision = 0; /* checked by the caller when it matters */
        return true;
    case API_PRE_REVISION:
        *if_revision = rev > 0 ? rev : INT64_MAX;
        return true;
    case API_PRE_FAILED:
        break;
    }
    api_precondition_failed(res);
    return false;
}

void
api_entity_put(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    cJSON *doc = NULL;
    const char *name;
    int64_t if_revision;
    if (!api_find_project(req, res, &p))
        return;
    if (!api_new_name_param(req, res, 1, &name)) /* 422: a PUT creates, GET/PATCH/DELETE 404 */
        goto out;
    if (!entity_precondition(req, res, p.id, &if_revision) || !api_read_json(req, res, &doc))
        goto out;
    if (api_if_match(req, p.id, &(int64_t){0}) == API_PRE_EXISTS) {
        struct db_entity e;
        if (!find_entity(req, res, &p, &e)) {
            free(res->body);
            res->body = NULL;
            api_precondition_failed(res);
            goto out;
        }
        if_revision = e.revision;
        db_entity_cleanup(&e);
    }
    store_entity(req, res, &p, name, doc, if_revision);
out:
    cJSON_Delete(doc);
    db_project_cleanup(&p);
}

void
api_entity_patch(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    struct db_entity e;
    cJSON *patch = NULL, *current = NULL, *merged = NULL;
    int64_t if_revision;
    if (!api_find_project(req, res, &p))
        return;
    if (!find_entity(req, res, &p, &e)) {
        db_project_cleanup(&p);
        return;
    }
    if (!entity_precondition(req, res, p.id, &if_revision) || !api_read_json(req, res, &patch))
        goto out;
    if (if_revision < 0) {
        api_problem_at(res, 412, "R-API-PRECONDITION", "header", "If-None-Match",
                       "the entity exists (If-None-Match: *)");
        goto out;
    }
    if (if_revision > 0 && if_revision != e.revision) {
        api_precondition_failed(res);
        goto out;
    }
    current = document_of(&e);
    if (idm_merge_patch(current, patch, &merged) != IDM_OK) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    /* Without If-Match the patch applies to the revision read here: a concurrent change in
     * between is answered 412 rather than lost. */
    store_entity(req, res, &p, e.name, merged, e.revision);
out:
    cJSON_Delete(patch);
    cJSON_Delete(current);
    cJSON_Delete(merged);
    db_entity_cleanup(&e);
    db_project_cleanup(&p);
}

void
api_entity_delete(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    const char *name;
    int64_t if_revision;
    if (!api_find_project(req, res, &p))
        return;
    if (!api_name_param(req, res, 1, &name) || !entity_precondition(req, res, p.id, &if_revision))
        goto out;
    if (if_revision < 0) { /* If-None-Match: *: "only if it does not exist" cannot delete */
        api_problem_at(res, 412, "R-API-PRECONDITION", "header", "If-None-Match",
                       "If-None-Match: * on a DELETE cannot hold");
        goto out;
    }
    struct db_conflict c;
    enum db_result r = db_entity_delete(req->ctx->db, p.id, route_kind(req), name, if_revision, &c);
    if (r == DB_OK) {
        res->status = 204;
    } else if (r == DB_NOT_FOUND) {
        api_not_found(res, db_kind_name(route_kind(req)), name);
    } else if (r == DB_PRECONDITION) {
        api_precondition_failed(res);
    } else if (r == DB_CONFLICT) {
        cJSON *errors = cJSON_CreateArray(), *list = cJSON_CreateArray();
        char msg[300], self[300];
        for (size_t i = 0; i < c.n_referrers; i++) {
            snprintf(msg, sizeof msg, "%s '%s' refers to it as %s",
                     db_kind_name(c.referrers[i].kind), c.referrers[i].name, c.referrers[i].role);
            cJSON *e = cJSON_CreateObject();
            cJSON_AddStringToObject(e, "path", res->instance);
            cJSON_AddStringToObject(e, "rule", "R-ENT-2");
            cJSON_AddStringToObject(e, "message", msg);
            cJSON_AddItemToArray(errors, e);
            cJSON *ref = cJSON_CreateObject();
            cJSON_AddStringToObject(ref, "kind", db_kind_name(c.referrers[i].kind));
            cJSON_AddStringToObject(ref, "name", c.referrers[i].name);
            cJSON_AddStringToObject(ref, "role", c.referrers[i].role);
            snprintf(self, sizeof self, "/v1/projects/%s/%s/%s", p.name,
                     kind_paths[c.referrers[i].kind], c.referrers[i].name);
            cJSON_AddStringToObject(ref, "href", self);
            cJSON_AddItemToArray(list, ref);
        }
        snprintf(msg, sizeof msg,
                 "%s '%s' is still referenced by %zu entit%s; change or delete "
                 "them first",
                 db_kind_name(c.kind), c.name, c.total_referrers,
                 c.total_referrers == 1 ? "y" : "ies");
        api_problem_extra(res, 409, msg, errors, "referrers", list);
    } else {
        api_db_failure(res, r);
    }
out:
    db_project_cleanup(&p);
}

struct list_ctx {
    struct api_request *req;
    const char *project;
    int64_t project_id;
    struct profile_cache profiles; /* the page's metamaterials, each read once */
    struct api_text items;         /* the envelopes so far, comma-separated */
    size_t n;
    char last[DB_NAME_MAX + 1];
};

static void
list_one(void *arg, const struct db_entity *e)
{
    struct list_ctx *c = arg;
    cJSON *found = NULL;
    image_warnings(c->req, e, &found);
    if (c->n++ > 0)
        api_text_puts(&c->items, ",");
    envelope_text(&c->items, c->project, e, profile_of(c->req, c->project_id, e, &c->profiles),
                  found, NULL);
    api_text_puts(&c->items, "}");
    cJSON_Delete(found);
    snprintf(c->last, sizeof c->last, "%s", e->name);
}

void
api_entity_list(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    struct api_page page;
    if (!api_find_project(req, res, &p))
        return;
    const char *q = api_query(req, "q");
    if (q != NULL && idm_name_check(q, strlen(q)) != IDM_NAME_OK) {
        api_problem_at(res, 400, "R-API-QUERY", "query", "q",
                       "q must be part of a name: 1 to 128 characters of A-Z, a-z, 0-9, '_', '-'");
        goto out;
    }
    if (!api_page_params(req, res, &page))
        goto out;
    struct list_ctx *c = calloc(1, sizeof *c); /* the profile cache is a few kB */
    if (c == NULL) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    *c = (struct list_ctx){.req = req, .project = p.name, .project_id = p.id};
    api_text_puts(&c->items, "{\"items\":[");
    bool more = false;
    enum db_result r =
        db_entity_list(req->ctx->db, p.id, route_kind(req), page.has_after ? page.after : NULL, q,
                       page.limit, list_one, c, &more);
    profile_cache_cleanup(&c->profiles);
    if (r != DB_OK) {
        free(c->items.p);
        free(c);
        api_db_failure(res, r);
        goto out;
    }
    api_text_puts(&c->items, "],\"next\":");
    if (more) {
        char cursor[200], next[600];
        api_cursor(c->last, cursor, sizeof cursor);
        snprintf(next, sizeof next, "/v1/projects/%s/%s?limit=%zu&cursor=%s%s%s", p.name,
                 kind_paths[route_kind(req)], page.limit, cursor, q ? "&q=" : "", q ? q : "");
        api_text_string(&c->items, next);
    } else {
        api_text_puts(&c->items, "null");
    }
    api_text_puts(&c->items, "}");
    api_answer_text(res, 200, &c->items);
    free(c);
out:
    db_project_cleanup(&p);
}
