/*
 * /v1/projects/{project}/dataset and /v1/projects/{project}/imports/{id}: a whole data set
 * as one archive (api_dataset.h does the work).
 *   curl -T acme.zip -H "Authorization: Bearer ..." .../v1/projects/acme/dataset
 * imports it (zip, tar, tar.gz; ?mode=replace|merge, ?async=1 for 202 and a progress
 * record), and
 *   curl -o acme.zip .../v1/projects/acme/dataset
 * exports it (?res=low,std,high&format=jpg|png|webp: those images, derivatives included). PUT
 * runs on the dataset pool (api_handle defers it), never on an I/O thread; GET's zip is made by
 * an export worker (api_export_start) and drained by the response callback.
 */
#include "handlers.h"

#include "api_dataset.h"
#include "api_upload.h"

#include <inttypes.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static void
options_of(const struct api_ctx *ctx, bool merge, struct api_dataset_options *o)
{
    memset(o, 0, sizeof *o);
    o->merge = merge;
    o->threads = 2;
    ds_limits_default(&o->limits);
    if (ctx->max_archive_entries)
        o->limits.max_entries = ctx->max_archive_entries;
    if (ctx->max_archive_bytes)
        o->limits.max_bytes = ctx->max_archive_bytes;
    if (ctx->max_archive_ratio > 0)
        o->limits.max_ratio = ctx->max_archive_ratio;
}

/* The answer an import result gives: the report, or a problem. Takes r's trees. */
static void
answer_result(struct api_response *res, struct api_dataset_result *r)
{
    if (r->status == 200) {
        api_json(res, 200, r->report);
        r->report = NULL;
        return;
    }
    if (r->errors == NULL && r->rule != NULL) {
        api_problem(res, r->status, r->rule, r->detail);
    } else {
        api_problem_extra(res, r->status, r->detail, r->errors, "warnings", r->warnings);
        r->errors = r->warnings = NULL;
    }
    if (r->retry_after[0] != '\0')
        api_header_add(res, "Retry-After", r->retry_after);
}

/* The problem document of a failed result, for an import record. Takes r's trees. */
static cJSON *
problem_json(struct api_dataset_result *r)
{
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddNumberToObject(doc, "status", r->status);
    cJSON_AddStringToObject(doc, "detail", r->detail);
    if (r->rule != NULL)
        cJSON_AddStringToObject(doc, "rule", r->rule);
    cJSON_AddItemToObject(doc, "errors", r->errors ? r->errors : cJSON_CreateArray());
    r->errors = NULL;
    return doc;
}

/* ---- imports ------------------------------------------------------------------------------ */

enum rec_state { REC_FREE = 0, REC_QUEUED, REC_RUNNING, REC_DONE, REC_FAILED };
static const char *const state_names[] = {"", "queued", "running", "done", "failed"};

struct import_rec {
    enum rec_state state;
    uint64_t id, seq;
    int64_t project_id;
    char project[DB_NAME_MAX + 1];
    const struct api_ctx *ctx;
    struct api_dataset_options opt;
    struct api_dataset_progress progress;
    struct api_upload *upload;
    cJSON *result; /* REC_DONE: the report; REC_FAILED: the problem */
};

struct api_imports {
    pthread_mutex_t lock;
    pthread_cond_t work;
    struct import_rec recs[API_IMPORTS_KEPT];
    uint64_t next_seq;
    unsigned queued, queue_max;
    bool stopping;
    pthread_t threads[4];
    unsigned n_threads;
};

static struct import_rec *
next_queued(struct api_imports *im)
{
    struct import_rec *best = NULL;
    for (size_t i = 0; i < API_IMPORTS_KEPT; i++)
        if (im->recs[i].state == REC_QUEUED && (best == NULL || im->recs[i].seq < best->seq))
            best = &im->recs[i];
    return best;
}

static void *
imports_worker(void *arg)
{
    struct api_imports *im = arg;
    pthread_mutex_lock(&im->lock);
    for (;;) {
        struct import_rec *rec;
        while ((rec = next_queued(im)) == NULL && !im->stopping)
            pthread_cond_wait(&im->work, &im->lock);
        if (rec == NULL)
            break;
        rec->state = REC_RUNNING;
        im->queued--;
        pthread_mutex_unlock(&im->lock);

        struct api_dataset_result r;
        api_dataset_import(rec->ctx, rec->project, rec->upload->tmp.fd, &rec->opt, &rec->progress,
                           &r);
        api_upload_abort(&rec->upload);
        cJSON *result = r.status == 200 ? r.report : problem_json(&r);
        if (r.status == 200)
            r.report = NULL;
        api_dataset_result_cleanup(&r);

        pthread_mutex_lock(&im->lock);
        rec->result = result;
        rec->state = result != NULL && cJSON_GetObjectItemCaseSensitive(result, "entities")
                         ? REC_DONE
                         : REC_FAILED;
    }
    pthread_mutex_unlock(&im->lock);
    return NULL;
}

struct api_imports *
api_imports_new(unsigned workers, unsigned queue)
{
    struct api_imports *im = calloc(1, sizeof *im);
    if (im == NULL)
        return NULL;
    pthread_mutex_init(&im->lock, NULL);
    pthread_cond_init(&im->work, NULL);
    im->queue_max = queue ? queue : 1;
    if (workers > sizeof im->threads / sizeof im->threads[0])
        workers = sizeof im->threads / sizeof im->threads[0];
    for (unsigned i = 0; i < (workers ? workers : 1); i++)
        if (pthread_create(&im->threads[im->n_threads], NULL, imports_worker, im) == 0)
            im->n_threads++;
    if (im->n_threads == 0) {
        api_imports_free(&im);
        return NULL;
    }
    return im;
}

void
api_imports_free(struct api_imports **imp)
{
    struct api_imports *im = imp ? *imp : NULL;
    if (im == NULL)
        return;
    pthread_mutex_lock(&im->lock);
    im->stopping = true;
    for (size_t i = 0; i < API_IMPORTS_KEPT; i++) {
        struct import_rec *rec = &im->recs[i];
        if (rec->state == REC_RUNNING)
            atomic_store(&rec->progress.cancel, true);
        if (rec->state == REC_QUEUED)
            rec->state = REC_FAILED;
    }
    pthread_cond_broadcast(&im->work);
    pthread_mutex_unlock(&im->lock);
    for (unsigned i = 0; i < im->n_threads; i++)
        pthread_join(im->threads[i], NULL);
    for (size_t i = 0; i < API_IMPORTS_KEPT; i++) {
        api_upload_abort(&im->recs[i].upload);
        cJSON_Delete(im->recs[i].result);
    }
    pthread_mutex_destroy(&im->lock);
    pthread_cond_destroy(&im->work);
    free(im);
    *imp = NULL;
}

/* The record's JSON: id, state, progress, and the report or problem once there is one. */
static cJSON *
record_json(const struct import_rec *rec)
{
    cJSON *doc = cJSON_CreateObject();
    char buf[320];
    snprintf(buf, sizeof buf, "%" PRIu64, rec->id);
    cJSON_AddStringToObject(doc, "id", buf);
    cJSON_AddStringToObject(doc, "project", rec->project);
    cJSON_AddStringToObject(doc, "mode", rec->opt.merge ? "merge" : "replace");
    cJSON_AddStringToObject(doc, "state", state_names[rec->state]);
    cJSON_AddNumberToObject(doc, "processed", (double)atomic_load(&rec->progress.processed));
    cJSON_AddNumberToObject(doc, "total", (double)atomic_load(&rec->progress.total));
    if (rec->state == REC_DONE && rec->result != NULL)
        cJSON_AddItemToObject(doc, "report", cJSON_Duplicate(rec->result, true));
    if (rec->state == REC_FAILED)
        cJSON_AddItemToObject(doc, "problem",
                              rec->result ? cJSON_Duplicate(rec->result, true)
                                          : cJSON_CreateObject());
    cJSON *links = cJSON_AddObjectToObject(doc, "links");
    snprintf(buf, sizeof buf, "/v1/projects/%s/imports/%" PRIu64, rec->project, rec->id);
    cJSON_AddStringToObject(links, "self", buf);
    return doc;
}

/* Queues an import of upload (taken) into project p; answers 202 or 503. */
static void
import_submit(struct api_request *req, struct api_response *res, const struct db_project *p,
              struct api_upload **upload, const struct api_dataset_options *opt)
{
    struct api_imports *im = req->ctx->imports;
    if (im == NULL) {
        api_problem(res, 503, NULL, "this server runs no asynchronous imports");
        return;
    }
    pthread_mutex_lock(&im->lock);
    struct import_rec *slot = NULL;
    if (!im->stopping && im->queued < im->queue_max) {
        for (size_t i = 0; i < API_IMPORTS_KEPT; i++) {
            struct import_rec *r = &im->recs[i];
            if (r->state == REC_FREE) {
                slot = r;
                break;
            }
            if ((r->state == REC_DONE || r->state == REC_FAILED) &&
                (slot == NULL || r->seq < slot->seq))
                slot = r; /* the oldest finished one makes room */
        }
    }
    cJSON *doc = NULL;
    if (slot != NULL) {
        cJSON_Delete(slot->result);
        memset(slot, 0, sizeof *slot);
        slot->seq = ++im->next_seq;
        /* ids are not guessable from one another: the sequence mixed with time */
        slot->id = (slot->seq << 20) ^ ((uint64_t)time(NULL) & 0xfffff);
        slot->project_id = p->id;
        snprintf(slot->project, sizeof slot->project, "%s", p->name);
        slot->ctx = req->ctx;
        slot->opt = *opt;
        slot->upload = *upload;
        *upload = NULL;
        slot->state = REC_QUEUED;
        im->queued++;
        doc = record_json(slot);
        pthread_cond_signal(&im->work);
    }
    pthread_mutex_unlock(&im->lock);
    if (doc == NULL) {
        api_problem(res, 503, NULL, "too many imports are waiting; try again later");
        api_header_add(res, "Retry-After", "30");
        return;
    }
    const char *self = cJSON_GetStringValue(
        cJSON_GetObjectItemCaseSensitive(cJSON_GetObjectItemCaseSensitive(doc, "links"), "self"));
    char location[320];
    snprintf(location, sizeof location, "%s", self ? self : "");
    api_json(res, 202, doc);
    api_header_add(res, "Location", location);
}

void
api_import_get(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    if (!api_find_project(req, res, &p))
        return;
    const char *id_text = req->params[1];
    char *end = NULL;
    uint64_t id = strtoull(id_text, &end, 10);
    struct api_imports *im = req->ctx->imports;
    cJSON *doc = NULL;
    if (im != NULL && end != id_text && *end == '\0') {
        pthread_mutex_lock(&im->lock);
        for (size_t i = 0; i < API_IMPORTS_KEPT; i++) {
            const struct import_rec *r = &im->recs[i];
            if (r->state != REC_FREE && r->id == id && r->project_id == p.id) {
                doc = record_json(r);
                break;
            }
        }
        pthread_mutex_unlock(&im->lock);
    }
    if (doc == NULL)
        api_not_found(res, "import", id_text);
    else
        api_json(res, 200, doc);
    db_project_cleanup(&p);
}

/* ---- PUT ---------------------------------------------------------------------------------- */

void
api_dataset_put(struct api_request *req, struct api_response *res)
{
    struct api_upload *up = req->upload;
    req->upload = NULL; /* ours now */
    api_dataset_put_run(up, req, res);
}

void
api_dataset_put_run(void *upload, struct api_request *req, struct api_response *res)
{
    struct api_upload *up = upload;
    struct db_project p;
    if (!api_find_project(req, res, &p)) {
        api_upload_abort(&up);
        return;
    }
    const char *mode = api_query(req, "mode");
    const char *async = api_query(req, "async");
    bool merge = mode != NULL && strcmp(mode, "merge") == 0;
    if (mode != NULL && !merge && strcmp(mode, "replace") != 0) {
        api_problem_at(res, 400, "R-API-QUERY", "query", "mode",
                       "mode is replace (the project becomes the data set) or merge (the data "
                       "set's entities and images are created or replaced, others kept)");
        goto out;
    }
    if (async != NULL && strcmp(async, "1") != 0 && strcmp(async, "0") != 0) {
        api_problem_at(res, 400, "R-API-QUERY", "query", "async", "async is 1 or 0");
        goto out;
    }
    if (up == NULL || up->tmp.bytes == 0) {
        api_problem_at(res, 400, "R-API-BODY-SIZE", "header", "Content-Length",
                       "the request needs the archive as its body (curl -T acme.zip URL)");
        goto out;
    }
    struct api_dataset_options opt;
    options_of(req->ctx, merge, &opt);
    if (async != NULL && strcmp(async, "1") == 0) {
        import_submit(req, res, &p, &up, &opt);
        goto out;
    }
    struct api_dataset_result r;
    api_dataset_import(req->ctx, p.name, up->tmp.fd, &opt, NULL, &r);
    answer_result(res, &r);
    api_dataset_result_cleanup(&r);
out:
    api_upload_abort(&up);
    db_project_cleanup(&p);
}

/* ---- GET ---------------------------------------------------------------------------------- */

static ssize_t
export_read(void *cls, uint64_t pos, char *buf, size_t max)
{
    (void)pos; /* read in order, once */
    return api_export_read(cls, buf, max);
}

static ssize_t
head_read(void *cls, uint64_t pos, char *buf, size_t max)
{
    (void)cls, (void)pos, (void)buf, (void)max;
    return API_READ_END;
}

static bool
export_arm(void *cls, void (*wake)(void *arg), void *arg)
{
    return api_export_arm(cls, wake, arg);
}

static void
export_free(void *cls)
{
    struct api_export *e = cls;
    api_export_release(&e);
}

void
api_dataset_get(struct api_request *req, struct api_response *res)
{
    struct db_project p;
    if (!api_find_project(req, res, &p))
        return;
    struct api_dataset_filter f;
    const char *param = NULL;
    char why[200];
    if (!api_dataset_filter_parse(api_query(req, "res"), api_query(req, "format"), &f, &param, why,
                                  sizeof why)) {
        api_problem_at(res, 400, "R-API-QUERY", "query", param, why);
        goto out;
    }
    /* the zip is made by an export worker; none idle: refused before any work. HEAD gets
     * GET's headers (chunked, no length) and takes no worker. */
    bool busy = false;
    struct api_export *e = NULL;
    if (req->method != API_HEAD &&
        (e = api_export_start(req->ctx, p.id, p.name, &f, &busy)) == NULL) {
        api_problem(res, 503, NULL,
                    busy ? "every export worker is busy; try again" : "out of memory");
        api_retry_after(res, API_RETRY_QUEUE_S);
        goto out;
    }
    char disposition[200];
    snprintf(disposition, sizeof disposition, "attachment; filename=\"%s.zip\"", p.name);
    res->status = 200;
    res->content_type = "application/zip";
    res->read = e != NULL ? export_read : head_read;
    res->read_arm = e != NULL ? export_arm : NULL;
    res->read_free = e != NULL ? export_free : NULL;
    res->read_cls = e;
    api_header_add(res, "Content-Disposition", disposition);
out:
    db_project_cleanup(&p);
}
