/*
 * GET /v1/projects/{project}/changes?since=<revision>: what a mirror must fetch or drop to
 * catch up with the project, from the change log (db_changes.h). Every entity and image file
 * changed after `since` appears once, with the revision and operation of its last change, in
 * revision order, paged with ?limit= and ?cursor=; deletions appear as tombstones while they
 * are kept (--tombstone-days). The answer carries the project's current revision: the
 * `since` of the next sync once the last page is read.
 *
 * since = 0 (or omitted) lists the whole project as it is, plus the tombstones still kept:
 * complete for a mirror that starts empty. A `since` below the highest revision of a pruned
 * tombstone, or above the project's revision (the project was deleted and made again), cannot
 * be answered completely: 410 R-API-SINCE, reload the index.
 */
#include "handlers.h"

#include "db_changes.h"

#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *
kind_path(const char *kind)
{
    static const char *const kinds[][2] = {{"material", "materials"},
                                           {"metamaterial", "metamaterials"},
                                           {"mapping", "mappings"},
                                           {"texture", "textures"}};
    for (size_t i = 0; i < sizeof kinds / sizeof kinds[0]; i++)
        if (strcmp(kind, kinds[i][0]) == 0)
            return kinds[i][1];
    return "textures"; /* an image lives under its texture */
}

struct changes_ctx {
    const char *project;
    struct api_text items;
    size_t n;
    struct db_change_pos last;
};

static void
one_change(void *arg, const struct db_change *ch)
{
    struct changes_ctx *c = arg;
    struct api_text *t = &c->items;
    api_text_printf(t, "%s{\"revision\":%" PRId64 ",\"kind\":", c->n++ ? "," : "", ch->revision);
    api_text_string(t, ch->kind);
    api_text_puts(t, ",\"name\":");
    api_text_string(t, ch->name);
    if (ch->file[0] != '\0') {
        api_text_puts(t, ",\"file\":");
        api_text_string(t, ch->file);
    }
    api_text_puts(t, ",\"op\":");
    api_text_string(t, ch->op);
    char self[DB_NAME_MAX * 2 + DB_IMAGE_FILE_NAME_MAX + 64];
    if (ch->file[0] != '\0')
        snprintf(self, sizeof self, "/v1/projects/%s/textures/%s/images/%s", c->project, ch->name,
                 ch->file);
    else
        snprintf(self, sizeof self, "/v1/projects/%s/%s/%s", c->project, kind_path(ch->kind),
                 ch->name);
    api_text_puts(t, ",\"links\":{\"self\":");
    api_text_string(t, self);
    api_text_puts(t, "}}");
    c->last = (struct db_change_pos){.revision = ch->revision, .id = ch->id};
}

/* ?since=: a whole number >= 0; answers 400 and returns false otherwise. */
static bool
since_param(const struct api_request *req, struct api_response *res, int64_t *since)
{
    *since = 0;
    const char *v = api_query(req, "since");
    if (v == NULL)
        return true;
    char *end = NULL;
    long long n = strtoll(v, &end, 10);
    if (end == v || *end != '\0' || n < 0 || v[0] == '-' || v[0] == '+' || v[0] == ' ') {
        api_problem_at(res, 400, "R-API-QUERY", "query", "since",
                       "since must be a project revision: a whole number, 0 or more");
        return false;
    }
    *since = (int64_t)n;
    return true;
}

void
api_changes_get(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    if (!api_find_project(req, res, &p))
        return;
    struct api_page page;
    int64_t since = 0;
    struct db_change_pos after = {0, 0};
    if (!since_param(req, res, &since) || !api_page_params(req, res, &page))
        goto out;
    if (page.has_after &&
        sscanf(page.after, "%" SCNd64 "-%" SCNd64, &after.revision, &after.id) != 2) {
        api_problem_at(res, 400, "R-API-QUERY", "query", "cursor",
                       "cursor is not one this server gave out; start again without it");
        goto out;
    }
    struct changes_ctx c = {.project = p.name};
    api_text_puts(&c.items, "[");
    bool more = false;
    int64_t revision = 0, floor = 0;
    enum db_result r = db_changes_list(req->ctx->db, p.id, since, after, page.limit, one_change, &c,
                                       &more, &revision, &floor);
    if (r != DB_OK) {
        free(c.items.p);
        api_db_failure(res, r);
        goto out;
    }
    if ((since > 0 && since < floor) || since > revision) {
        free(c.items.p);
        char detail[300];
        if (since > revision)
            snprintf(detail, sizeof detail,
                     "since %" PRId64 " is after the project's revision %" PRId64
                     ": the project was made again; reload /v1/projects/%s/index",
                     since, revision, p.name);
        else
            snprintf(detail, sizeof detail,
                     "deletions up to revision %" PRId64
                     " are no longer kept, so changes since %" PRId64
                     " cannot be listed completely; reload /v1/projects/%s/index",
                     floor, since, p.name);
        api_problem_at(res, 410, "R-API-SINCE", "query", "since", detail);
        goto out;
    }
    struct api_text t = {0};
    api_text_puts(&t, "{\"project\":");
    api_text_string(&t, p.name);
    api_text_printf(&t, ",\"revision\":%" PRId64 ",\"since\":%" PRId64 ",\"items\":", revision,
                    since);
    api_text_puts(&t, c.items.p ? c.items.p : "[");
    t.oom |= c.items.oom;
    free(c.items.p);
    api_text_puts(&t, "],\"next\":");
    if (more) {
        char pos[64], cursor[200], next[600];
        snprintf(pos, sizeof pos, "%" PRId64 "-%" PRId64, c.last.revision, c.last.id);
        api_cursor(pos, cursor, sizeof cursor);
        snprintf(next, sizeof next, "/v1/projects/%s/changes?since=%" PRId64 "&limit=%zu&cursor=%s",
                 p.name, since, page.limit, cursor);
        api_text_string(&t, next);
    } else {
        api_text_puts(&t, "null");
    }
    api_text_puts(&t, "}");
    api_answer_text(res, 200, &t);
out:
    db_project_cleanup(&p);
}
