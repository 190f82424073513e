/* A data-set archive imported into a project, all or nothing; see api_dataset.h. */
#include "api_dataset.h"

#include "api_image_check.h"
#include "api_metrics.h"
#include "db_dataset.h"
#include "db_sha256.h"
#include "handlers.h"
#include "idm_index.h"
#include "idm_json.h"
#include "idm_name.h"
#include "idm_openconfig.h"

#include <errno.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <time.h>

#define ERRORS_MAX 1000 /* problems listed at most (the rest counted in the detail) */

/* One image of the archive. */
struct item {
    size_t ordinal;    /* its archive entry */
    const char *entry; /* the entry's original name (the reader's) */
    char texture[DB_NAME_MAX + 1];
    struct img_name name;
    char sent[64]; /* the file name as the archive spells it */
    char existing[DB_SHA256_HEX_LEN + 1];
    const struct db_image *stored; /* the stored image of this texture, map, res, or NULL */
    enum { IT_PENDING, IT_UNCHANGED, IT_DONE } state;
    struct api_image_outcome out;
    unsigned char *mem; /* while queued: the entry's bytes, read by the reader (see MEM_*) */
    size_t mem_len;
};

/* A stored image, for "unchanged" (same SHA-256: not decoded again). */
struct stored {
    char texture[DB_NAME_MAX + 1];
    struct db_image im;
};

struct import {
    const struct api_ctx *ctx;
    const struct api_dataset_options *opt;
    struct api_dataset_progress *progress;
    struct ds_reader *reader;
    const char *index_entry;
    cJSON *errors, *warnings;
    size_t n_errors;   /* found, also those not listed */
    size_t n_warnings; /* likewise */
    bool failed;       /* a server fault (not the archive's): status below */
    int fail_status;
    char fail_detail[300];
    /* pass 1 */
    char *index_text;
    size_t index_len, index_cap, index_max;
    bool index_too_large;
    /* images */
    struct item *items;
    size_t n_items;
    ssize_t *item_of; /* per entry ordinal: index into items, -1 */
    struct stored *stored;
    size_t n_stored, cap_stored;
    /* workers */
    pthread_mutex_t lock;
    pthread_cond_t cond;
    size_t *queue; /* item indexes */
    size_t q_head, q_len, q_cap;
    struct db_blob_tmp *tmps; /* per item: its temporary file while queued */
    size_t mem_held;          /* bytes of items[].mem, at most MEM_BUDGET (or one entry) */
    bool closing;
};

static void
add_issue(cJSON *arr, const char *entry, const char *pointer, const char *rule, const char *msg)
{
    cJSON *e = cJSON_CreateObject();
    if (e == NULL)
        return;
    cJSON_AddStringToObject(e, "entry", entry ? entry : "");
    if (pointer != NULL)
        cJSON_AddStringToObject(e, "pointer", pointer);
    cJSON_AddStringToObject(e, "rule", rule ? rule : "R-API-ARCHIVE-FORMAT");
    cJSON_AddStringToObject(e, "message", msg ? msg : "");
    cJSON_AddItemToArray(arr, e);
}

static void error_at(struct import *im, const char *entry, const char *pointer, const char *rule,
                     const char *fmt, ...) __attribute__((format(printf, 5, 6)));
static void
error_at(struct import *im, const char *entry, const char *pointer, const char *rule,
         const char *fmt, ...)
{
    char msg[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    pthread_mutex_lock(&im->lock);
    if (im->n_errors++ < ERRORS_MAX)
        add_issue(im->errors, entry, pointer, rule, msg);
    pthread_mutex_unlock(&im->lock);
}

static void
warn_at(struct import *im, const char *entry, const char *entity, const char *pointer,
        const char *rule, const char *msg)
{
    pthread_mutex_lock(&im->lock);
    if (im->n_warnings++ < ERRORS_MAX) {
        cJSON *e = cJSON_CreateObject();
        cJSON_AddStringToObject(e, "entry", entry ? entry : "");
        if (entity != NULL)
            cJSON_AddStringToObject(e, "entity", entity);
        if (pointer != NULL)
            cJSON_AddStringToObject(e, "pointer", pointer);
        cJSON_AddStringToObject(e, "rule", rule);
        cJSON_AddStringToObject(e, "message", msg);
        cJSON_AddItemToArray(im->warnings, e);
    }
    pthread_mutex_unlock(&im->lock);
}

static void
fail(struct import *im, int status, const char *detail)
{
    pthread_mutex_lock(&im->lock);
    if (!im->failed) {
        im->failed = true;
        im->fail_status = status;
        snprintf(im->fail_detail, sizeof im->fail_detail, "%s", detail);
    }
    pthread_mutex_unlock(&im->lock);
}

static void
progress_add(struct import *im, size_t n)
{
    if (im->progress != NULL)
        atomic_fetch_add(&im->progress->processed, n);
}

static bool
cancelled(const struct import *im)
{
    return im->progress != NULL && atomic_load(&im->progress->cancel);
}

/* ---- pass 1: the index ------------------------------------------------------------------ */

static bool
index_sink(void *ctx, const void *data, size_t len)
{
    struct import *im = ctx;
    if (im->index_len + len > im->index_max) {
        im->index_too_large = true;
        return false;
    }
    if (im->index_len + len + 1 > im->index_cap) {
        size_t cap = (im->index_len + len + 1) * 2;
        if (cap > im->index_max + 1)
            cap = im->index_max + 1;
        char *p = realloc(im->index_text, cap);
        if (p == NULL)
            return false;
        im->index_text = p;
        im->index_cap = cap;
    }
    memcpy(im->index_text + im->index_len, data, len);
    im->index_len += len;
    im->index_text[im->index_len] = '\0';
    return true;
}

static enum ds_each
index_entry(void *ctx, struct ds_reader *r, const struct ds_entry *e)
{
    struct import *im = ctx;
    if (e->kind != DS_ENTRY_INDEX)
        return DS_EACH_NEXT;
    (void)ds_reader_data(r, index_sink, im);
    return DS_EACH_STOP;
}

/* ---- existing state --------------------------------------------------------------------- */

static void
stored_one(void *arg, const char *texture, const struct db_image *img)
{
    struct import *im = arg;
    if (im->n_stored == im->cap_stored) {
        size_t cap = im->cap_stored ? im->cap_stored * 2 : 64;
        struct stored *g = realloc(im->stored, cap * sizeof *g);
        if (g == NULL)
            return;
        im->stored = g;
        im->cap_stored = cap;
    }
    struct stored *s = &im->stored[im->n_stored];
    snprintf(s->texture, sizeof s->texture, "%s", texture);
    s->im = *img;
    s->im.info = strdup(img->info ? img->info : "{}");
    if (s->im.info != NULL)
        im->n_stored++;
}

/* Stored images and archive images are ordered by texture (ignoring case), map, resolution:
 * look-ups and the duplicate check stay O(n log n) for an archive of 100 000 entries. */
static int
key_cmp(const char *ta, const char *ma, const char *ra, const char *tb, const char *mb,
        const char *rb)
{
    int c = strcasecmp(ta, tb);
    if (c == 0)
        c = strcmp(ma, mb);
    return c != 0 ? c : strcmp(ra, rb);
}

static int
stored_cmp(const void *a, const void *b)
{
    const struct stored *x = a, *y = b;
    return key_cmp(x->texture, x->im.map, x->im.res, y->texture, y->im.map, y->im.res);
}

static const struct db_image *
stored_find(const struct import *im, const char *texture, const char *map, const char *res)
{
    struct stored key;
    snprintf(key.texture, sizeof key.texture, "%s", texture);
    snprintf(key.im.map, sizeof key.im.map, "%s", map);
    snprintf(key.im.res, sizeof key.im.res, "%s", res);
    const struct stored *hit =
        im->n_stored ? bsearch(&key, im->stored, im->n_stored, sizeof key, stored_cmp) : NULL;
    return hit ? &hit->im : NULL;
}

/* ---- workers ------------------------------------------------------------------------------ */

static void
check_item(struct import *im, size_t i)
{
    struct item *it = &im->items[i];
    char sent_buf[64], stored_name[40];
    const struct img_name spelt = {it->name.map, it->name.res, it->name.format};
    img_name_print(&spelt, stored_name, sizeof stored_name);
    snprintf(sent_buf, sizeof sent_buf, "%s", it->sent);
    api_image_check_commit(im->ctx, &im->tmps[i], &it->name,
                           strcmp(sent_buf, stored_name) != 0 ? sent_buf : NULL, true, &it->out);
    it->state = IT_DONE;
    const struct api_image_outcome *o = &it->out;
    if (o->verdict == API_IMAGE_FAILED) {
        fail(im, o->status, o->message);
    } else if (o->verdict == API_IMAGE_REFUSED && o->rep.errors > 0) {
        for (unsigned k = 0; k < o->rep.nfindings; k++)
            if (o->rep.findings[k].severity == IMG_SEVERITY_ERROR)
                error_at(im, it->entry, NULL, o->rep.findings[k].rule, "%s",
                         o->rep.findings[k].message);
    } else if (o->verdict == API_IMAGE_REFUSED) {
        error_at(im, it->entry, NULL, o->rule, "%s", o->message);
    }
    progress_add(im, 1);
}

/* The bytes of an entry the reader read into items[i].mem: the stored image itself (same size,
 * same SHA-256: unchanged, nothing written), or written to the item's temporary file for
 * check_item. False when there is nothing more to do with it. */
static bool
take_mem(struct import *im, size_t i)
{
    struct item *it = &im->items[i];
    struct db_blob_tmp *tmp = &im->tmps[i];
    if (it->stored != NULL && it->stored->bytes == it->mem_len) {
        struct db_sha256 h;
        unsigned char digest[32];
        char hex[DB_SHA256_HEX_LEN + 1];
        db_sha256_init(&h);
        db_sha256_update(&h, it->mem, it->mem_len);
        db_sha256_final(&h, digest);
        db_sha256_hex(digest, hex);
        if (strcmp(hex, it->stored->sha256) == 0) { /* not decoded again, not written */
            it->state = IT_UNCHANGED;
            progress_add(im, 1);
            return false;
        }
    }
    enum db_result r = db_blob_tmp_open(im->ctx->db, tmp);
    if (r != DB_OK) {
        fail(im, api_db_status(r), "cannot store a temporary file in the data directory");
    } else if ((r = db_blob_tmp_write(tmp, it->mem, it->mem_len)) != DB_OK) {
        db_blob_tmp_discard(tmp);
        fail(im, api_db_status(r), "cannot write a temporary file in the data directory");
    } else {
        return true;
    }
    it->state = IT_DONE;
    it->out.verdict = API_IMAGE_FAILED;
    progress_add(im, 1);
    return false;
}

static void *
worker(void *arg)
{
    struct import *im = arg;
    pthread_mutex_lock(&im->lock);
    for (;;) {
        while (im->q_len == 0 && !im->closing)
            pthread_cond_wait(&im->cond, &im->lock);
        if (im->q_len == 0)
            break;
        size_t i = im->queue[im->q_head];
        im->q_head = (im->q_head + 1) % im->q_cap;
        im->q_len--;
        pthread_cond_broadcast(&im->cond);
        pthread_mutex_unlock(&im->lock);
        if (im->failed || cancelled(im)) {
            db_blob_tmp_discard(&im->tmps[i]);
            im->items[i].state = IT_DONE;
            im->items[i].out.verdict = API_IMAGE_FAILED;
            progress_add(im, 1);
        } else if (im->items[i].mem == NULL || take_mem(im, i)) {
            check_item(im, i);
        }
        size_t held = im->items[i].mem_len;
        free(im->items[i].mem);
        im->items[i].mem = NULL;
        pthread_mutex_lock(&im->lock);
        im->mem_held -= held;
        im->items[i].mem_len = 0;
        pthread_cond_broadcast(&im->cond);
    }
    pthread_mutex_unlock(&im->lock);
    return NULL;
}

/* ---- pass 2: the images ------------------------------------------------------------------ */

static bool
tmp_sink(void *ctx, const void *data, size_t len)
{
    return db_blob_tmp_write(ctx, data, len) == DB_OK;
}

/* Entries up to MEM_ENTRY_MAX bytes are read into memory by the reader and hashed, compared,
 * written and checked on the workers, so that the reader's pass over the archive does nothing
 * but read (and a re-import hashes on every checking thread). Larger ones are streamed to their
 * temporary file by the reader. The bytes so held wait for a worker within MEM_BUDGET. */
#define MEM_ENTRY_MAX (8u << 20)
#define MEM_BUDGET (24u << 20)
struct mem_sink {
    unsigned char *data;
    size_t len, cap;
};

static bool
mem_sink(void *ctx, const void *data, size_t len)
{
    struct mem_sink *m = ctx;
    if (len > m->cap - m->len)
        return false;
    memcpy(m->data + m->len, data, len);
    m->len += len;
    return true;
}

static void
enqueue(struct import *im, size_t idx)
{
    pthread_mutex_lock(&im->lock);
    while (im->q_len == im->q_cap)
        pthread_cond_wait(&im->cond, &im->lock);
    im->queue[(im->q_head + im->q_len) % im->q_cap] = idx;
    im->q_len++;
    pthread_cond_broadcast(&im->cond);
    pthread_mutex_unlock(&im->lock);
}

/* The entry read into it->mem, within the budget; DS_EACH_NEXT with it->mem NULL when the
 * entry was refused (listed by the reader) or broken. */
static enum ds_each
read_to_mem(struct import *im, struct ds_reader *r, const struct ds_entry *e, struct item *it)
{
    size_t len = (size_t)e->size;
    pthread_mutex_lock(&im->lock);
    while (im->mem_held > 0 && im->mem_held + len > MEM_BUDGET)
        pthread_cond_wait(&im->cond, &im->lock);
    im->mem_held += len;
    pthread_mutex_unlock(&im->lock);
    struct mem_sink m = {.data = malloc(len ? len : 1), .cap = len};
    enum ds_result dr = m.data != NULL ? ds_reader_data(r, mem_sink, &m) : DS_NOMEM;
    if (dr == DS_OK && m.len == len) {
        it->mem = m.data;
        it->mem_len = len;
        return DS_EACH_NEXT;
    }
    free(m.data);
    pthread_mutex_lock(&im->lock);
    im->mem_held -= len;
    pthread_cond_broadcast(&im->cond);
    pthread_mutex_unlock(&im->lock);
    if (dr == DS_NOMEM) {
        fail(im, 503, "out of memory");
        return DS_EACH_STOP;
    }
    if (dr != DS_REFUSED) /* DS_REFUSED: listed, the pass ends refused */
        error_at(im, e->original, NULL, DS_RULE_FORMAT,
                 "the entry holds another number of bytes than its header declares (%llu)",
                 (unsigned long long)e->size);
    return DS_EACH_NEXT;
}

static enum ds_each
image_entry(void *ctx, struct ds_reader *r, const struct ds_entry *e)
{
    struct import *im = ctx;
    if (cancelled(im) || im->failed)
        return DS_EACH_STOP;
    ssize_t idx = im->item_of[e->ordinal];
    if (idx < 0) {
        if (e->kind != DS_ENTRY_INDEX) /* counted when it was read */
            progress_add(im, 1);
        return DS_EACH_NEXT;
    }
    struct item *it = &im->items[idx];
    if (e->size <= MEM_ENTRY_MAX) {
        enum ds_each next = read_to_mem(im, r, e, it);
        if (it->mem != NULL)
            enqueue(im, (size_t)idx);
        return next;
    }
    struct db_blob_tmp *tmp = &im->tmps[idx];
    enum db_result opened = db_blob_tmp_open(im->ctx->db, tmp);
    if (opened != DB_OK) {
        fail(im, api_db_status(opened), "cannot store a temporary file in the data directory");
        return DS_EACH_STOP;
    }
    enum ds_result dr = ds_reader_data(r, tmp_sink, tmp);
    if (dr != DS_OK) {
        int error = tmp->error;
        db_blob_tmp_discard(tmp);
        if (dr == DS_SINK)
            fail(im, error == 0 || error == ENOSPC || error == EDQUOT ? 507 : 503,
                 "cannot write a temporary file in the data directory");
        return DS_EACH_NEXT; /* DS_REFUSED: the problem is listed, the pass ends refused */
    }
    char hex[DB_SHA256_HEX_LEN + 1];
    db_blob_tmp_digest(tmp, hex);
    if (it->stored != NULL && strcmp(hex, it->stored->sha256) == 0 &&
        it->stored->bytes == tmp->bytes) {
        db_blob_tmp_discard(tmp); /* the same file: not decoded again, not rewritten */
        it->state = IT_UNCHANGED;
        progress_add(im, 1);
        return DS_EACH_NEXT;
    }
    enqueue(im, (size_t)idx);
    return DS_EACH_NEXT;
}

/* ---- the index --------------------------------------------------------------------------- */

static int
name_cmp(const void *a, const void *b)
{
    return strcasecmp(*(const char *const *)a, *(const char *const *)b);
}

/* The names of an index's entities of every kind, sorted case-insensitively; *n their count.
 * The strings point into index. */
static const char **
index_names(const cJSON *index, int only_kind, size_t *n)
{
    size_t total = 0;
    for (int k = 0; k < IDM_KIND_COUNT; k++)
        total += (size_t)cJSON_GetArraySize(
            cJSON_GetObjectItemCaseSensitive(index, idm_kind_key((enum idm_kind)k)));
    const char **names = calloc(total ? total : 1, sizeof *names);
    *n = 0;
    if (names == NULL)
        return NULL;
    for (int k = 0; k < IDM_KIND_COUNT; k++) {
        if (only_kind >= 0 && k != only_kind)
            continue;
        const cJSON *el;
        cJSON_ArrayForEach(el,
                           cJSON_GetObjectItemCaseSensitive(index, idm_kind_key((enum idm_kind)k)))
        {
            const char *name = idm_entity_name(el);
            if (name != NULL)
                names[(*n)++] = name;
        }
    }
    qsort(names, *n, sizeof *names, name_cmp);
    return names;
}

static const char *
names_find(const char **names, size_t n, const char *name)
{
    const char **hit = n ? bsearch(&name, names, n, sizeof *names, name_cmp) : NULL;
    return hit ? *hit : NULL;
}

struct merge_ctx {
    cJSON *index;
    const char **names;
    size_t n_names;
    size_t kept;
    bool oom;
};

static void
merge_one(void *arg, const struct db_entity *e)
{
    struct merge_ctx *m = arg;
    if (names_find(m->names, m->n_names, e->name) != NULL)
        return; /* the archive's entity replaces it */
    cJSON *doc = api_stored_json(e->doc);
    if (doc == NULL) {
        m->oom = true;
        return;
    }
    cJSON *named = cJSON_CreateObject();
    cJSON_AddStringToObject(named, "Name", e->name);
    while (doc->child != NULL) {
        cJSON *member = cJSON_DetachItemViaPointer(doc, doc->child);
        cJSON_AddItemToObject(named, member->string, member);
    }
    cJSON_Delete(doc);
    const char *key = idm_kind_key((enum idm_kind)e->kind);
    cJSON *arr = cJSON_GetObjectItemCaseSensitive(m->index, key);
    if (arr == NULL)
        arr = cJSON_AddArrayToObject(m->index, key);
    cJSON_AddItemToArray(arr, named);
    m->kept++;
}

/* The project's names and their kinds, for an OpenConfiguration document merged into it: the
 * converter must not give out a name another kind holds (idm_oc_options.reserved_kinds). */
struct held_names {
    char **names;
    enum idm_kind *kinds;
    size_t n, cap;
    bool oom;
};

static void
held_one(void *arg, const struct db_entity *e)
{
    struct held_names *h = arg;
    if (h->oom)
        return;
    if (h->n == h->cap) {
        size_t cap = h->cap ? 2 * h->cap : 64;
        char **names = realloc(h->names, cap * sizeof *names);
        if (names != NULL)
            h->names = names;
        enum idm_kind *kinds = names ? realloc(h->kinds, cap * sizeof *kinds) : NULL;
        if (kinds == NULL) {
            h->oom = true;
            return;
        }
        h->kinds = kinds;
        h->cap = cap;
    }
    if ((h->names[h->n] = strdup(e->name)) == NULL) {
        h->oom = true;
        return;
    }
    h->kinds[h->n++] = (enum idm_kind)e->kind;
}

static void
held_names_cleanup(struct held_names *h)
{
    for (size_t i = 0; i < h->n; i++)
        free(h->names[i]);
    free(h->names);
    free(h->kinds);
}

/* The entity's name an index pointer ("/Materials/3/...") belongs to, or NULL. */
static const char *
pointer_entity(const cJSON *index, const char *pointer)
{
    for (int k = 0; k < IDM_KIND_COUNT; k++) {
        const char *key = idm_kind_key((enum idm_kind)k);
        size_t kl = strlen(key);
        if (pointer[0] != '/' || strncmp(pointer + 1, key, kl) != 0 || pointer[kl + 1] != '/')
            continue;
        int i = atoi(pointer + kl + 2);
        return idm_entity_name(cJSON_GetArrayItem(cJSON_GetObjectItemCaseSensitive(index, key), i));
    }
    return NULL;
}

static void
report_issues(struct import *im, const struct idm_report *rep, const cJSON *index)
{
    for (size_t i = 0; i < rep->count; i++) {
        const struct idm_issue *is = &rep->issues[i];
        const char *ptr = is->pointer ? is->pointer : "";
        if (is->severity == IDM_ERROR)
            error_at(im, im->index_entry, ptr, is->rule, "%s", is->message ? is->message : "");
        else
            warn_at(im, im->index_entry, index ? pointer_entity(index, ptr) : NULL, ptr, is->rule,
                    is->message ? is->message : "");
    }
}

/* Adds the image of entry e as texture/name, unless another entry gave the same one. */
static int
item_cmp(const void *a, const void *b)
{
    const struct item *x = *(const struct item *const *)a, *y = *(const struct item *const *)b;
    int c = key_cmp(x->texture, img_map_name(x->name.map), img_res_name(x->name.res), y->texture,
                    img_map_name(y->name.map), img_res_name(y->name.res));
    return c != 0 ? c : x->ordinal < y->ordinal ? -1 : x->ordinal > y->ordinal;
}

/* Two entries for one texture, map and resolution ("diffuse_std.jpg" and "diffuse_std.png"):
 * the later one is an error and is not imported. False when memory is short. */
static bool
items_unique(struct import *im)
{
    struct item **order = malloc((im->n_items ? im->n_items : 1) * sizeof *order);
    if (order == NULL)
        return false;
    for (size_t i = 0; i < im->n_items; i++)
        order[i] = &im->items[i];
    qsort(order, im->n_items, sizeof *order, item_cmp);
    for (size_t i = 1; i < im->n_items; i++) {
        struct item *o = order[i - 1], *it = order[i];
        if (strcasecmp(o->texture, it->texture) != 0 || o->name.map != it->name.map ||
            o->name.res != it->name.res)
            continue;
        error_at(im, it->entry, NULL, DS_RULE_DUPLICATE,
                 "texture '%s' has two %s %s images: '%s' and this one", it->texture,
                 img_map_name(it->name.map), img_res_name(it->name.res), o->entry);
        im->item_of[it->ordinal] = -1; /* not read */
    }
    free(order);
    return true;
}

static void
item_add(struct import *im, const struct ds_entry *e, const char *texture,
         const struct img_name *name, const char *sent)
{
    struct item *it = &im->items[im->n_items];
    *it = (struct item){.ordinal = e->ordinal, .entry = e->original, .name = *name};
    snprintf(it->texture, sizeof it->texture, "%s", texture);
    snprintf(it->sent, sizeof it->sent, "%s", sent);
    it->stored = stored_find(im, texture, img_map_name(name->map), img_res_name(name->res));
    im->item_of[e->ordinal] = (ssize_t)im->n_items++;
}

static const char *
basename_of(const char *path)
{
    const char *s = strrchr(path, '/');
    return s ? s + 1 : path;
}

static int
status_of_problems(const struct ds_problems *p)
{
    for (size_t i = 0; i < p->count; i++)
        if (strcmp(p->items[i].rule, DS_RULE_BYTES) == 0)
            return 413;
    return 422;
}

static void
answer_problems(struct api_dataset_result *out, const struct ds_problems *p)
{
    out->status = status_of_problems(p);
    out->errors = cJSON_CreateArray();
    for (size_t i = 0; i < p->count; i++)
        add_issue(out->errors, p->items[i].entry, NULL, p->items[i].rule, p->items[i].message);
    snprintf(out->detail, sizeof out->detail,
             "the archive was refused (%zu problem%s) before anything was written; nothing was "
             "changed",
             p->total, p->total == 1 ? "" : "s");
}

static double
now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
}

static cJSON *
counts_json(size_t created, size_t replaced, size_t unchanged, size_t deleted)
{
    cJSON *c = cJSON_CreateObject();
    cJSON_AddNumberToObject(c, "created", (double)created);
    cJSON_AddNumberToObject(c, "replaced", (double)replaced);
    cJSON_AddNumberToObject(c, "unchanged", (double)unchanged);
    cJSON_AddNumberToObject(c, "deleted", (double)deleted);
    return c;
}

void
api_dataset_import(const struct api_ctx *ctx, const char *project, int fd,
                   const struct api_dataset_options *opt, struct api_dataset_progress *progress,
                   struct api_dataset_result *out)
{
    double t0 = now_seconds();
    memset(out, 0, sizeof *out);
    api_metrics_import_begin();
    struct import im = {.ctx = ctx, .opt = opt, .progress = progress};
    pthread_mutex_init(&im.lock, NULL);
    pthread_cond_init(&im.cond, NULL);
    im.errors = cJSON_CreateArray();
    im.warnings = cJSON_CreateArray();
    struct ds_problems problems;
    ds_problems_init(&problems, 0);
    struct db_project p = {0};
    cJSON *index = NULL;
    struct idm_report report;
    idm_report_init(&report, 0);
    struct idm_oc_result oc = {0};
    struct api_index_items b = {0};
    const char **textures = NULL;
    size_t n_textures = 0;
    char *ext_text = NULL;
    pthread_t threads[8];
    unsigned n_threads = 0;
    struct db_dataset_image *dimages = NULL;
    int64_t if_revision = 0;
    size_t kept = 0;
    enum idm_doc_form form = IDM_FORM_UNKNOWN;
    bool *oc_found = NULL; /* per OpenConfiguration image: found in the archive */
    struct held_names held = {0};

    enum db_result dbr = db_project_lookup(ctx->db, project, &p);
    if (dbr != DB_OK) {
        out->status = dbr == DB_NOT_FOUND ? 404 : 503;
        snprintf(out->detail, sizeof out->detail, "no project '%.128s'", project);
        goto out;
    }
    enum ds_result dr = ds_reader_open_fd(fd, &opt->limits, &problems, &im.reader);
    if (dr == DS_REFUSED) {
        answer_problems(out, &problems);
        goto out;
    }
    if (dr != DS_OK) {
        out->status = dr == DS_NOMEM || dr == DS_IO ? 503 : 500;
        snprintf(out->detail, sizeof out->detail, "the archive could not be read: %s",
                 ds_result_message(dr));
        if (out->status == 503)
            snprintf(out->retry_after, sizeof out->retry_after, "10");
        goto out;
    }
    size_t n_entries = ds_reader_count(im.reader);
    if (progress != NULL)
        atomic_store(&progress->total, n_entries);
    im.index_entry = ds_reader_index(im.reader)->original;

    /* 1. the index, read and parsed */
    im.index_max = ctx->max_json_bytes ? ctx->max_json_bytes : (64u << 20);
    dr = ds_reader_each(im.reader, index_entry, &im, &problems);
    if (dr == DS_REFUSED) {
        answer_problems(out, &problems);
        goto out;
    }
    if (im.index_too_large) {
        out->status = 413;
        out->rule = "R-API-BODY-SIZE";
        snprintf(out->detail, sizeof out->detail,
                 "the index '%.200s' is larger than the JSON limit of %zu bytes", im.index_entry,
                 im.index_max);
        goto out;
    }
    progress_add(&im, 1);
    struct idm_json_limits jl = {ctx->max_json_depth, ctx->max_json_nodes};
    struct idm_json_error jerr = {0};
    enum idm_json_fault jf =
        idm_json_parse(im.index_text ? im.index_text : "", im.index_len, &jl, &index, &jerr);
    if (jf != IDM_JSON_OK) {
        error_at(&im, im.index_entry, jerr.pointer ? jerr.pointer : "",
                 idm_json_rule(jf) ? idm_json_rule(jf) : "R-API-JSON", "line %zu, column %zu: %s",
                 jerr.line, jerr.column, jerr.message);
        idm_json_error_cleanup(&jerr);
        goto answer;
    }
    form = idm_doc_form_detect(index);
    if (form == IDM_FORM_OPENCONFIG) {
        struct idm_oc_options oco = {.project = p.name};
        if (opt->merge) { /* names of the project's other kinds are suffixed away */
            int64_t held_revision = 0;
            char *held_ext = NULL;
            dbr = db_entity_all(ctx->db, p.id, held_one, &held, &held_revision, &held_ext);
            free(held_ext);
            if (dbr != DB_OK || held.oom) {
                fail(&im, 503, held.oom ? "out of memory" : "the project could not be read");
                goto answer;
            }
            oco.reserved = (const char *const *)held.names;
            oco.reserved_count = held.n;
            oco.reserved_kinds = held.kinds;
        }
        enum idm_result ir = idm_oc_convert(index, &oco, &oc, &report);
        report_issues(&im, &report, NULL);
        idm_report_cleanup(&report);
        idm_report_init(&report, 0);
        if (ir != IDM_OK)
            goto answer;
        cJSON_Delete(index);
        index = oc.index;
        oc.index = NULL;
    } else if (form != IDM_FORM_INDEX) {
        error_at(&im, im.index_entry, "", "R-IDX-1",
                 "the JSON is neither a material index (Version, Materials, ...) nor an "
                 "OpenConfiguration document (materials)");
        goto answer;
    }
    /* The data set goes into this project, whatever project it was exported from. */
    const cJSON *proj = cJSON_GetObjectItemCaseSensitive(index, "Project");
    if (cJSON_IsString(proj) && !idm_name_equal(proj->valuestring, p.name)) {
        char msg[400];
        snprintf(msg, sizeof msg, "the index names project '%.128s'; imported into '%s'",
                 proj->valuestring, p.name);
        warn_at(&im, im.index_entry, NULL, "/Project", "R-IDX-1", msg);
    }
    if (proj != NULL)
        cJSON_ReplaceItemInObjectCaseSensitive(index, "Project", cJSON_CreateString(p.name));

    /* merge: the project's entities the archive does not name stay */
    if (opt->merge) {
        size_t n_names = 0;
        const char **names = index_names(index, -1, &n_names);
        struct merge_ctx m = {.index = index, .names = names, .n_names = n_names};
        char *stored_ext = NULL;
        dbr = names ? db_entity_all(ctx->db, p.id, merge_one, &m, &if_revision, &stored_ext)
                    : DB_NOMEM;
        free(names);
        if (dbr == DB_OK && m.oom)
            dbr = DB_NOMEM;
        if (dbr == DB_OK && stored_ext != NULL &&
            cJSON_GetObjectItemCaseSensitive(index, "Extensions") == NULL)
            cJSON_AddItemToObject(index, "Extensions", api_stored_json(stored_ext));
        free(stored_ext);
        if (dbr != DB_OK) {
            fail(&im, 503, "the project could not be read");
            goto answer;
        }
        kept = m.kept;
    }
    if (idm_index_validate(index, &report) == IDM_NOMEM || report.nomem) {
        fail(&im, 503, "out of memory");
        goto answer;
    }
    report_issues(&im, &report, index);
    b.max_doc = ctx->max_entity_bytes;
    char too_large[64] = "";
    if (report.errors == 0) {
        if (!api_index_items_build(index, &report, &b, too_large)) {
            fail(&im, 503, "out of memory");
            goto answer;
        }
        if (too_large[0] != '\0')
            error_at(&im, im.index_entry, too_large, "R-API-ENTITY-SIZE",
                     "the entity's document is %zu bytes, more than this server stores (%zu)",
                     b.too_large_len, b.max_doc);
        const cJSON *ext = cJSON_GetObjectItemCaseSensitive(index, "Extensions");
        ext_text = ext ? idm_json_print(ext, NULL) : NULL;
    }

    /* 2. which entries are images of which texture */
    textures = index_names(index, IDM_TEXTURE, &n_textures);
    im.items = calloc(n_entries ? n_entries : 1, sizeof *im.items);
    im.item_of = malloc((n_entries ? n_entries : 1) * sizeof *im.item_of);
    im.tmps = calloc(n_entries ? n_entries : 1, sizeof *im.tmps);
    if (textures == NULL || im.items == NULL || im.item_of == NULL || im.tmps == NULL) {
        fail(&im, 503, "out of memory");
        goto answer;
    }
    for (size_t i = 0; i < n_entries; i++) {
        im.item_of[i] = -1;
        im.tmps[i].fd = -1;
    }
    dbr = db_dataset_images(ctx->db, p.id, stored_one, &im);
    if (dbr != DB_OK) {
        fail(&im, 503, "the project's images could not be read");
        goto answer;
    }
    if (im.n_stored > 0)
        qsort(im.stored, im.n_stored, sizeof *im.stored, stored_cmp);
    if (form == IDM_FORM_OPENCONFIG && oc.image_count > 0 &&
        (oc_found = calloc(oc.image_count, sizeof *oc_found)) == NULL) {
        fail(&im, 503, "out of memory");
        goto answer;
    }
    for (size_t i = 0; i < n_entries; i++) {
        const struct ds_entry *e = ds_reader_entry(im.reader, i);
        if (e->kind == DS_ENTRY_INDEX || e->kind == DS_ENTRY_IGNORED)
            continue;
        if (form == IDM_FORM_OPENCONFIG) {
            size_t k = idm_oc_image_match(&oc, e->path, 0);
            if (k < oc.image_count && oc_found != NULL)
                oc_found[k] = true;
            if (k < oc.image_count) {
                struct img_name n;
                const struct idm_oc_image *oi = &oc.images[k];
                if (img_name_parse(oi->file, strlen(oi->file), &n) == IMG_NAME_OK) {
                    const char *t = names_find(textures, n_textures, oi->texture);
                    item_add(&im, e, t ? t : oi->texture, &n, oi->file);
                    continue;
                }
            }
        }
        if (e->kind == DS_ENTRY_TEXTURE) {
            const char *t = names_find(textures, n_textures, e->texture);
            if (t == NULL)
                error_at(&im, e->original, NULL, "R-API-ARCHIVE-TEXTURE",
                         "the folder '%s.tex' names no Texture entity of the index", e->texture);
            else
                item_add(&im, e, t, &e->file, basename_of(e->path));
            continue;
        }
        const char *tex = strstr(e->path, ".tex/");
        if (tex != NULL && form != IDM_FORM_OPENCONFIG) {
            error_at(&im, e->original, NULL, "R-TEX-5",
                     "'%s' is not a texture file name <map>_<res>.<ext> (map: diffuse, "
                     "diffuse_delta, metalness, normals, roughness, roughness_delta, sheen, "
                     "alpha; res: low, std, high; ext: png, jpg, jpeg, webp)",
                     basename_of(e->path));
        } else {
            warn_at(&im, e->original, NULL, NULL, "R-API-ARCHIVE-OTHER",
                    "not part of a data set (an index JSON and <Name>.tex/<map>_<res>.<ext> "
                    "files): ignored");
        }
    }
    if (!items_unique(&im)) {
        fail(&im, 503, "out of memory");
        goto answer;
    }
    if (form == IDM_FORM_OPENCONFIG) {
        for (size_t k = 0; k < oc.image_count; k++) {
            if (oc_found == NULL || !oc_found[k]) {
                char msg[400];
                snprintf(msg, sizeof msg, "the map file '%.300s' is not in the archive",
                         oc.images[k].path);
                warn_at(&im, im.index_entry, oc.images[k].texture, oc.images[k].pointer, "R-TEX-5",
                        msg);
            }
        }
    }

    /* 3. every image streamed to a temporary file, and checked on the workers */
    unsigned want = opt->threads ? opt->threads : 2;
    if (want > sizeof threads / sizeof threads[0])
        want = sizeof threads / sizeof threads[0];
    im.q_cap = want;
    im.queue = calloc(im.q_cap, sizeof *im.queue);
    if (im.queue == NULL) {
        fail(&im, 503, "out of memory");
        goto answer;
    }
    for (unsigned i = 0; i < want; i++)
        if (pthread_create(&threads[n_threads], NULL, worker, &im) == 0)
            n_threads++;
    if (n_threads == 0) {
        fail(&im, 503, "no thread to check images on");
        goto answer;
    }
    dr = ds_reader_each(im.reader, image_entry, &im, &problems);
    pthread_mutex_lock(&im.lock);
    im.closing = true;
    pthread_cond_broadcast(&im.cond);
    pthread_mutex_unlock(&im.lock);
    for (unsigned i = 0; i < n_threads; i++)
        pthread_join(threads[i], NULL);
    n_threads = 0;
    for (size_t i = 0; i < n_entries; i++)
        db_blob_tmp_discard(&im.tmps[i]);
    if (dr == DS_REFUSED) {
        cJSON_Delete(im.errors);
        im.errors = cJSON_CreateArray();
        im.n_errors = 0;
        answer_problems(out, &problems);
        goto out;
    }
    if (dr != DS_OK && !im.failed)
        fail(&im, dr == DS_NOMEM || dr == DS_IO ? 503 : 500, ds_result_message(dr));
    if (cancelled(&im) && !im.failed)
        fail(&im, 503, "the import was cancelled (the server is shutting down)");

answer:
    if (im.failed) {
        out->status = im.fail_status;
        snprintf(out->detail, sizeof out->detail, "%.250s; nothing was changed", im.fail_detail);
        if (im.fail_status == 503 || im.fail_status == 507)
            snprintf(out->retry_after, sizeof out->retry_after, "%s",
                     im.fail_status == 503 ? "10" : "60");
        goto out;
    }
    if (im.n_errors > 0) {
        out->status = 422;
        snprintf(out->detail, sizeof out->detail,
                 "the data set breaks %zu rule%s (%zu listed); nothing was changed", im.n_errors,
                 im.n_errors == 1 ? "" : "s", im.n_errors < ERRORS_MAX ? im.n_errors : ERRORS_MAX);
        out->errors = im.errors;
        im.errors = NULL;
        out->warnings = im.warnings;
        im.warnings = NULL;
        goto out;
    }

    /* 4. the new blobs made durable at once (none when every image is unchanged), then one
     * transaction */
    size_t n_new = 0;
    for (size_t i = 0; i < im.n_items; i++)
        n_new += im.items[i].state != IT_UNCHANGED;
    dbr = n_new > 0 ? db_blob_sync(ctx->db) : DB_OK;
    if (dbr != DB_OK) {
        out->status = api_db_status(dbr);
        snprintf(out->detail, sizeof out->detail,
                 "the images could not be made durable; nothing was changed");
        snprintf(out->retry_after, sizeof out->retry_after, "%s", out->status == 507 ? "60" : "10");
        goto out;
    }
    dimages = calloc(im.n_items ? im.n_items : 1, sizeof *dimages);
    if (dimages == NULL) {
        out->status = 503;
        snprintf(out->detail, sizeof out->detail, "out of memory; nothing was changed");
        goto out;
    }
    for (size_t i = 0; i < im.n_items; i++) {
        struct item *it = &im.items[i];
        struct db_dataset_image *d = &dimages[i];
        d->texture = it->texture;
        if (it->state == IT_UNCHANGED) {
            const struct db_image *s = it->stored;
            d->spec = (struct db_image_spec){s->map,   s->res,    s->file_name, s->format,
                                             s->width, s->height, s->channels,  s->info};
            snprintf(d->blob.sha256, sizeof d->blob.sha256, "%s", s->sha256);
            d->blob.bytes = s->bytes;
            continue;
        }
        const struct api_image_outcome *o = &it->out;
        d->spec = (struct db_image_spec){
            .map = img_map_name(it->name.map),
            .res = img_res_name(it->name.res),
            .file_name = o->file_name,
            .format = img_format_name(o->info.format),
            .width = o->info.width,
            .height = o->info.height,
            .channels = (int)o->channels,
            .info = o->info_json,
        };
        d->blob = o->blob;
        cJSON *info = api_stored_json(o->info_json);
        const cJSON *w;
        cJSON_ArrayForEach(w, cJSON_GetObjectItemCaseSensitive(info, "warnings"))
        {
            warn_at(&im, it->entry, it->texture, NULL,
                    cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(w, "rule")),
                    cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(w, "message")));
        }
        cJSON_Delete(info);
    }
    struct db_conflict c;
    struct db_dataset_changes ch;
    int64_t revision = 0;
    dbr = db_dataset_commit(ctx->db, p.id, if_revision, ext_text, b.items, b.n, dimages, im.n_items,
                            !opt->merge, &c, &revision, &ch);
    if (dbr == DB_PRECONDITION) {
        out->status = 409;
        out->rule = "R-API-PRECONDITION";
        snprintf(out->detail, sizeof out->detail,
                 "the project changed while the data set was merged; nothing was changed, send "
                 "it again");
        goto out;
    }
    if (dbr == DB_CONFLICT || dbr == DB_DANGLING || dbr == DB_NOT_FOUND) {
        out->status = 409;
        out->rule = dbr == DB_CONFLICT ? "R-NAME-2" : "R-ENT-2";
        snprintf(out->detail, sizeof out->detail,
                 "the data set could not be stored (%s at '%s'); nothing was changed",
                 db_result_name(dbr), c.name);
        goto out;
    }
    if (dbr != DB_OK) {
        out->status = api_db_status(dbr);
        out->rule = dbr == DB_QUOTA ? "R-API-PROJECT-SIZE" : NULL;
        snprintf(out->detail, sizeof out->detail,
                 "the data set could not be stored (%s); nothing "
                 "was changed",
                 db_result_name(dbr));
        if (out->status == 503 || dbr == DB_FULL)
            snprintf(out->retry_after, sizeof out->retry_after, "%s",
                     out->status == 503 ? "5" : "60");
        goto out;
    }
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddStringToObject(doc, "project", p.name);
    cJSON_AddStringToObject(doc, "mode", opt->merge ? "merge" : "replace");
    cJSON_AddStringToObject(doc, "form",
                            form == IDM_FORM_OPENCONFIG ? "openconfiguration" : "index");
    cJSON_AddNumberToObject(doc, "revision", (double)revision);
    cJSON_AddBoolToObject(doc, "changed", ch.changed);
    size_t unchanged = ch.entities.unchanged;
    if (opt->merge) /* the project's own entities the archive left alone are not its count */
        unchanged = unchanged > kept ? unchanged - kept : 0;
    cJSON_AddItemToObject(
        doc, "entities",
        counts_json(ch.entities.created, ch.entities.updated, unchanged, ch.entities.deleted));
    cJSON_AddItemToObject(
        doc, "images",
        counts_json(ch.images_created, ch.images_replaced, ch.images_unchanged, ch.images_deleted));
    cJSON_AddNumberToObject(doc, "entries", (double)n_entries);
    cJSON_AddItemToObject(doc, "warnings", im.warnings);
    im.warnings = NULL;
    cJSON_AddNumberToObject(doc, "seconds", now_seconds() - t0);
    out->status = 200;
    out->report = doc;
out:
    for (size_t i = 0; i < im.n_items; i++)
        api_image_outcome_cleanup(&im.items[i].out);
    for (size_t i = 0; i < im.n_stored; i++)
        free(im.stored[i].im.info);
    free(im.stored);
    free(dimages);
    free(im.items);
    free(im.item_of);
    free(im.tmps);
    free(im.queue);
    free(textures);
    free(oc_found);
    free(ext_text);
    free(im.index_text);
    api_index_items_free(&b);
    idm_oc_result_cleanup(&oc);
    held_names_cleanup(&held);
    cJSON_Delete(index);
    idm_report_cleanup(&report);
    cJSON_Delete(im.errors);
    cJSON_Delete(im.warnings);
    ds_problems_cleanup(&problems);
    ds_reader_free(&im.reader);
    db_project_cleanup(&p);
    pthread_mutex_destroy(&im.lock);
    pthread_cond_destroy(&im.cond);
    struct stat sb;
    const cJSON *entries = cJSON_GetObjectItemCaseSensitive(out->report, "entries");
    api_metrics_import_end(out->status == 200,
                           cJSON_IsNumber(entries) ? (uint64_t)entries->valuedouble : 0,
                           fstat(fd, &sb) == 0 ? (uint64_t)sb.st_size : 0);
}

void
api_dataset_result_cleanup(struct api_dataset_result *r)
{
    cJSON_Delete(r->errors);
    cJSON_Delete(r->warnings);
    cJSON_Delete(r->report);
    memset(r, 0, sizeof *r);
}
