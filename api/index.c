/*
 * /v1/projects/{project}/index: the material index (R-IDX-1), the whole project as one
 * document in the spec's vocabulary. GET builds it (each array sorted by name); PUT replaces
 * every entity of the project with the document's, atomically: the whole document is
 * validated first and on any error nothing changes and every error is reported at once.
 */
#include "handlers.h"
#include "idm_json.h"

#include "idm_index.h"
#include "idm_name.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* GET streams the index entity by entity: a page of entities is read from the db and written
 * as text only when the client has taken the previous one, so memory is bounded by a page,
 * not by the project. Every page is read with the project's revision; when that is no longer
 * the revision of the ETag sent, the project changed while it was being sent, and the answer
 * is cut off (the connection closed) rather than finished with a mix of two revisions. */
#define INDEX_PAGE 64           /* entities read at once */
#define INDEX_PIECE (64 * 1024) /* text prepared before the client gets it */

struct api_index_stream {
    const struct api_ctx *ctx;
    int64_t project_id, revision;
    char project[DB_NAME_MAX + 1];
    int kind; /* the array being written; IDM_KIND_COUNT once they all are */
    size_t in_kind;
    char after[DB_NAME_MAX + 1];
    bool has_after, done;
    struct api_text text; /* prepared, from off on not yet sent */
    size_t off;
};

static void
stream_entity(void *arg, const struct db_entity *e)
{
    struct api_index_stream *s = arg;
    struct api_text *t = &s->text;
    api_text_puts(t, s->in_kind++ > 0 ? ",{\"Name\":" : "{\"Name\":");
    api_text_string(t, e->name);
    /* the stored document is the canonical print without Name: its members follow Name */
    struct api_text legacy = {0}; /* a row that is not valid UTF-8, printed again */
    const char *p = e->doc ? e->doc : "";
    if (!idm_json_utf8_valid(p, strlen(p))) {
        api_text_stored(&legacy, p);
        t->oom |= legacy.oom;
        p = legacy.p ? legacy.p : "";
    }
    p += strspn(p, " \t\r\n");
    if (*p == '{') {
        p += 1 + strspn(p + 1, " \t\r\n");
        if (*p != '}')
            api_text_puts(t, ",");
        api_text_puts(t, p);
    } else {
        api_text_puts(t, "}");
    }
    free(legacy.p);
    snprintf(s->after, sizeof s->after, "%s", e->name);
    s->has_after = true;
}

/* Prepares the next piece of text; false when the answer must be cut off. */
static bool
stream_fill(struct api_index_stream *s)
{
    if (s->off == s->text.len)
        s->text.len = s->off = 0;
    struct api_text *t = &s->text;
    int64_t revision = 0;
    bool more = false;
    enum db_result r;
    while (!s->done && t->len - s->off < INDEX_PIECE && !t->oom) {
        if (s->kind < IDM_KIND_COUNT) {
            r = db_entity_page(s->ctx->db, s->project_id, (enum db_kind)s->kind,
                               s->has_after ? s->after : NULL, INDEX_PAGE, stream_entity, s, &more,
                               &revision, NULL);
            if (r != DB_OK || revision != s->revision)
                return false;
            if (more)
                continue;
            api_text_puts(t, "]");
            s->kind++;
            s->in_kind = 0;
            s->has_after = false;
            if (s->kind < IDM_KIND_COUNT) {
                api_text_puts(t, ",");
                api_text_string(t, idm_kind_key((enum idm_kind)s->kind));
                api_text_puts(t, ":[");
            }
            continue;
        }
        char *extensions = NULL;
        r = db_entity_page(s->ctx->db, s->project_id, DB_MATERIAL, NULL, 0, stream_entity, s, &more,
                           &revision, &extensions);
        if (r != DB_OK || revision != s->revision) {
            free(extensions);
            return false;
        }
        if (extensions != NULL) {
            api_text_puts(t, ",\"Extensions\":");
            api_text_stored(t, extensions);
            free(extensions);
        }
        api_text_puts(t, "}");
        s->done = true;
    }
    return !t->oom;
}

struct api_index_stream *
api_index_stream_new(const struct api_ctx *ctx, int64_t project_id, const char *project,
                     int64_t revision)
{
    struct api_index_stream *s = calloc(1, sizeof *s);
    if (s == NULL)
        return NULL;
    *s = (struct api_index_stream){.ctx = ctx, .project_id = project_id, .revision = revision};
    snprintf(s->project, sizeof s->project, "%s", project);
    api_text_puts(&s->text, "{\"Version\":");
    api_text_string(&s->text, IDM_INDEX_VERSION);
    api_text_puts(&s->text, ",\"Project\":");
    api_text_string(&s->text, project);
    api_text_puts(&s->text, ",");
    api_text_string(&s->text, idm_kind_key((enum idm_kind)0));
    api_text_puts(&s->text, ":[");
    if (s->text.oom)
        api_index_stream_free(&s);
    return s;
}

ssize_t
api_index_stream_read(struct api_index_stream *s, char *buf, size_t max)
{
    while (s->off == s->text.len) {
        if (s->done)
            return API_READ_END;
        if (!stream_fill(s))
            return API_READ_ERROR;
    }
    size_t n = s->text.len - s->off;
    if (n > max)
        n = max;
    memcpy(buf, s->text.p + s->off, n);
    s->off += n;
    return (ssize_t)n;
}

void
api_index_stream_free(struct api_index_stream **sp)
{
    struct api_index_stream *s = sp ? *sp : NULL;
    if (s == NULL)
        return;
    free(s->text.p);
    free(s);
    *sp = NULL;
}

static ssize_t
stream_read(void *cls, uint64_t pos, char *buf, size_t max)
{
    (void)pos; /* read in order, once */
    return api_index_stream_read(cls, buf, max);
}

static void
stream_free(void *cls)
{
    struct api_index_stream *s = cls;
    api_index_stream_free(&s);
}

void
api_index_get(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    if (!api_find_project(req, res, &p))
        return;
    int64_t revision = 0;
    bool more = false;
    enum db_result r = db_entity_page(req->ctx->db, p.id, DB_MATERIAL, NULL, 0, NULL, NULL, &more,
                                      &revision, NULL);
    char etag[48], rev[24];
    api_etag(req->ctx, etag, sizeof etag, p.id, revision);
    /* the ETag is opaque: a mirror's next GET .../changes?since= needs the number itself */
    snprintf(rev, sizeof rev, "%lld", (long long)revision);
    struct api_index_stream *s = NULL;
    if (r != DB_OK) {
        api_db_failure(res, r);
    } else if (api_not_modified(req, etag)) {
        api_answer_not_modified(res, etag);
        api_header_add(res, "Idmat-Revision", rev);
    } else if ((s = api_index_stream_new(req->ctx, p.id, p.name, revision)) == NULL) {
        api_db_failure(res, DB_NOMEM);
    } else {
        res->status = 200;
        res->content_type = "application/json";
        res->read = stream_read;
        res->read_free = stream_free;
        res->read_cls = s;
        api_header_add(res, "ETag", etag);
        api_header_add(res, "Idmat-Revision", rev);
    }
    db_project_cleanup(&p);
}

/* Where an issue's pointer belongs: "/Materials/12/..." is entity 12 of the materials. */
static bool
issue_owner(const char *pointer, enum idm_kind *kind, size_t *index, const char **rest)
{
    for (int k = 0; k < IDM_KIND_COUNT; k++) {
        const char *key = idm_kind_key((enum idm_kind)k);
        size_t kl = strlen(key);
        if (pointer[0] != '/' || strncmp(pointer + 1, key, kl) != 0 || pointer[kl + 1] != '/')
            continue;
        char *end = NULL;
        unsigned long i = strtoul(pointer + kl + 2, &end, 10);
        if (end == pointer + kl + 2 || (*end != '\0' && *end != '/'))
            return false;
        *kind = (enum idm_kind)k;
        *index = i;
        *rest = end;
        return true;
    }
    return false;
}

void
api_index_items_free(struct api_index_items *b)
{
    for (size_t i = 0; i < b->n; i++) {
        free(b->refs[i]);
        idm_refs_cleanup(&b->idm_refs[i]);
        free(b->docs[i]);
        cJSON_Delete(b->warnings[i]);
        free(b->warning_texts[i]);
    }
    free(b->items);
    free(b->refs);
    free(b->idm_refs);
    free(b->docs);
    free(b->warnings);
    free(b->warning_texts);
}

/* Turns the validated index into db items (see handlers.h): per entity its name, canonical document
 * without Name, references and own warnings (pointers relative to the entity). */
bool
api_index_items_build(cJSON *index, const struct idm_report *report, struct api_index_items *b,
                      char too_large[64])
{
    size_t total = 0, first[IDM_KIND_COUNT];
    for (int k = 0; k < IDM_KIND_COUNT; k++) {
        first[k] = total;
        total += (size_t)cJSON_GetArraySize(
            cJSON_GetObjectItemCaseSensitive(index, idm_kind_key((enum idm_kind)k)));
    }
    size_t slots = total ? total : 1;
    b->items = calloc(slots, sizeof *b->items);
    b->refs = calloc(slots, sizeof *b->refs);
    b->idm_refs = calloc(slots, sizeof *b->idm_refs);
    b->docs = calloc(slots, sizeof *b->docs);
    b->warnings = calloc(slots, sizeof *b->warnings);
    b->warning_texts = calloc(slots, sizeof *b->warning_texts);
    if (!b->items || !b->refs || !b->idm_refs || !b->docs || !b->warnings || !b->warning_texts)
        return false;
    b->n = total;
    for (size_t i = 0; i < total; i++)
        if ((b->warnings[i] = cJSON_CreateArray()) == NULL)
            return false;
    for (size_t i = 0; i < report->count; i++) {
        const struct idm_issue *is = &report->issues[i];
        enum idm_kind kind;
        size_t at;
        const char *rest;
        if (is->severity != IDM_WARNING || !issue_owner(is->pointer, &kind, &at, &rest))
            continue;
        size_t slot = first[kind] + at;
        if (slot >= total)
            continue;
        cJSON *e = cJSON_CreateObject();
        cJSON_AddStringToObject(e, "pointer", rest);
        cJSON_AddStringToObject(e, "rule", is->rule);
        cJSON_AddStringToObject(e, "message", is->message);
        cJSON_AddItemToArray(b->warnings[slot], e);
    }
    for (int k = 0; k < IDM_KIND_COUNT; k++) {
        cJSON *arr = cJSON_GetObjectItemCaseSensitive(index, idm_kind_key((enum idm_kind)k));
        size_t i = 0;
        cJSON *el;
        cJSON_ArrayForEach(el, arr)
        {
            size_t slot = first[k] + i;
            char prefix[64];
            snprintf(prefix, sizeof prefix, "/%s/%zu", idm_kind_key((enum idm_kind)k), i++);
            struct idm_refs *refs = &b->idm_refs[slot];
            if (idm_entity_refs((enum idm_kind)k, el, prefix, refs) != IDM_OK)
                return false;
            b->refs[slot] = calloc(refs->count ? refs->count : 1, sizeof **b->refs);
            if (b->refs[slot] == NULL)
                return false;
            for (size_t r = 0; r < refs->count; r++)
                b->refs[slot][r] = (struct db_ref){refs->items[r].role, refs->items[r].target,
                                                   (enum db_kind)refs->items[r].kind};
            const char *name = idm_entity_name(el);
            /* the document without Name; Name stays readable through `name` until the end */
            cJSON *name_item = cJSON_DetachItemFromObjectCaseSensitive(el, "Name");
            b->docs[slot] = idm_json_print(el, NULL);
            cJSON_AddItemToObject(el, "Name", name_item);
            b->warning_texts[slot] = idm_json_print(b->warnings[slot], NULL);
            if (b->docs[slot] == NULL || b->warning_texts[slot] == NULL)
                return false;
            if (too_large[0] == '\0' && b->max_doc > 0 && strlen(b->docs[slot]) > b->max_doc) {
                snprintf(too_large, 64, "%s", prefix);
                b->too_large_len = strlen(b->docs[slot]);
            }
            b->items[slot] = (struct db_index_item){
                .kind = (enum db_kind)k,
                .name = cJSON_GetObjectItemCaseSensitive(el, "Name")->valuestring,
                .doc = b->docs[slot],
                .warnings = b->warning_texts[slot],
                .refs = b->refs[slot],
                .n_refs = refs->count,
            };
            (void)name;
        }
    }
    return true;
}

void
api_index_put(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    cJSON *index = NULL;
    struct idm_report report;
    struct api_index_items b = {0};
    char *ext_text = NULL;
    idm_report_init(&report, 0);
    if (!api_find_project(req, res, &p)) {
        idm_report_cleanup(&report);
        return;
    }
    int64_t if_revision = 0;
    switch (api_if_match(req, p.id, &if_revision)) {
    case API_PRE_FAILED:
    case API_PRE_ABSENT:
        api_precondition_failed(res);
        goto out;
    default:
        break;
    }
    if (!api_read_json(req, res, &index))
        goto out;
    if (cJSON_IsObject(index)) {
        const cJSON *proj = cJSON_GetObjectItemCaseSensitive(index, "Project");
        if (cJSON_IsString(proj) && !idm_name_equal(proj->valuestring, p.name))
            idm_report_add(&report, IDM_ERROR, "R-IDX-1", "/Project",
                           "Project is '%.128s', but this is the index of project '%s'",
                           proj->valuestring, p.name);
    }
    if (idm_index_validate(index, &report) == IDM_NOMEM || report.nomem) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    if (report.errors > 0) {
        char detail[200];
        snprintf(detail, sizeof detail, "the index breaks %zu rule%s; nothing was changed",
                 report.errors, report.errors == 1 ? "" : "s");
        api_answer_invalid(res, &report, detail);
        goto out;
    }
    char too_large[64] = "";
    b.max_doc = req->ctx->max_entity_bytes;
    if (!api_index_items_build(index, &report, &b, too_large)) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    if (too_large[0] != '\0' && !api_entity_size_ok(req, res, b.too_large_len, too_large))
        goto out;
    const cJSON *ext = cJSON_GetObjectItemCaseSensitive(index, "Extensions");
    ext_text = ext ? idm_json_print(ext, NULL) : NULL;
    if (ext != NULL && ext_text == NULL) {
        api_db_failure(res, DB_NOMEM);
        goto out;
    }
    if (ext_text != NULL && !api_entity_size_ok(req, res, strlen(ext_text), "/Extensions"))
        goto out;
    struct db_conflict c;
    int64_t revision = 0;
    enum db_result r =
        db_index_replace(req->ctx->db, p.id, if_revision, ext_text, b.items, b.n, &c, &revision);
    if (r == DB_PRECONDITION) {
        api_precondition_failed(res);
    } else if (r == DB_CONFLICT || r == DB_DANGLING) {
        char detail[300];
        snprintf(detail, sizeof detail,
                 "the index could not be stored (%s at '%s'); nothing was "
                 "changed",
                 db_result_name(r), c.name);
        api_problem(res, 409, r == DB_CONFLICT ? "R-NAME-2" : "R-ENT-2", detail);
    } else if (r != DB_OK) {
        api_db_failure(res, r);
    } else {
        char etag[48];
        api_etag(req->ctx, etag, sizeof etag, p.id, revision);
        cJSON *doc = cJSON_CreateObject();
        cJSON_AddStringToObject(doc, "project", p.name);
        cJSON_AddNumberToObject(doc, "revision", (double)revision);
        /* keyed like a project's counts: the server's own members are lower case */
        static const char *const count_keys[IDM_KIND_COUNT] = {"materials", "metamaterials",
                                                               "mappings", "textures"};
        cJSON *counts = cJSON_AddObjectToObject(doc, "counts");
        for (int k = 0; k < IDM_KIND_COUNT; k++)
            cJSON_AddNumberToObject(counts, count_keys[k],
                                    cJSON_GetArraySize(cJSON_GetObjectItemCaseSensitive(
                                        index, idm_kind_key((enum idm_kind)k))));
        cJSON *warnings = api_issues_json(&report, IDM_WARNING);
        cJSON_AddItemToObject(doc, "warnings", warnings ? warnings : cJSON_CreateArray());
        api_json(res, 200, doc);
        api_header_add(res, "ETag", etag);
    }
out:
    free(ext_text);
    api_index_items_free(&b);
    cJSON_Delete(index);
    idm_report_cleanup(&report);
    db_project_cleanup(&p);
}
