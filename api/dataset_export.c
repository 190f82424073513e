/* A project written as a data-set zip, one entry at a time; see api_dataset.h. */
#include "api_dataset.h"

#include "db_blobs.h"
#include "db_dataset.h"
#include "db_store.h"
#include "idm_index.h"
#include "idm_json.h"

#include "api_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

/* Every entry gets this time, so that one data set always gives the same zip bytes. */
#define EXPORT_MTIME 1704067200 /* 2024-01-01T00:00:00Z */

struct export_image {
    char path[DB_NAME_MAX + 8 + DB_IMAGE_FILE_NAME_MAX];
    char sha256[DB_SHA256_HEX_LEN + 1];
    uint64_t bytes;
};

struct api_export {
    const struct api_ctx *ctx;
    struct ds_writer *w;
    char *index_text; /* the first entry */
    size_t index_len, index_off;
    struct export_image *images;
    size_t n_images, cap_images, next; /* next: entries written (0 = the index) */
    bool finished, failed;
    const struct api_dataset_filter *filter_p;
    struct api_dataset_filter filter;
    /* written and not yet read */
    char *buf;
    size_t len, off, cap;
    int fd; /* the blob being added */
};

static bool
export_write(void *ctx, const void *data, size_t len)
{
    struct api_export *e = ctx;
    if (e->len + len > e->cap) {
        size_t cap = (e->len + len) * 2;
        char *p = realloc(e->buf, cap);
        if (p == NULL)
            return false;
        e->buf = p;
        e->cap = cap;
    }
    memcpy(e->buf + e->len, data, len);
    e->len += len;
    return true;
}

static long
index_source(void *ctx, void *buf, size_t cap)
{
    struct api_export *e = ctx;
    size_t n = e->index_len - e->index_off;
    if (n > cap)
        n = cap;
    memcpy(buf, e->index_text + e->index_off, n);
    e->index_off += n;
    return (long)n;
}

static long
fd_source(void *ctx, void *buf, size_t cap)
{
    struct api_export *e = ctx;
    ssize_t n = read(e->fd, buf, cap);
    return n < 0 ? -1 : (long)n;
}

static unsigned
res_bit(const char *res)
{
    return strcmp(res, "low") == 0 ? 1 : strcmp(res, "std") == 0 ? 2 : 4;
}

static unsigned
format_bit(const char *format)
{
    return strcmp(format, "jpeg") == 0 ? 1 : strcmp(format, "png") == 0 ? 2 : 4;
}

static void
image_one(void *arg, const char *texture, const struct db_image *im)
{
    struct api_export *e = arg;
    if ((e->filter.res && !(e->filter.res & res_bit(im->res))) ||
        (e->filter.format && !(e->filter.format & format_bit(im->format))))
        return;
    if (e->n_images == e->cap_images) {
        size_t cap = e->cap_images ? e->cap_images * 2 : 64;
        struct export_image *g = realloc(e->images, cap * sizeof *g);
        if (g == NULL) {
            e->failed = true;
            return;
        }
        e->images = g;
        e->cap_images = cap;
    }
    struct export_image *x = &e->images[e->n_images++];
    snprintf(x->path, sizeof x->path, "%s.tex/%s", texture, im->file_name);
    snprintf(x->sha256, sizeof x->sha256, "%s", im->sha256);
    x->bytes = im->bytes;
}

struct index_collect {
    struct idm_index_entry *entries;
    cJSON **docs;
    char **names;
    size_t n, cap;
    bool oom;
};

static void
entity_one(void *arg, const struct db_entity *ent)
{
    struct index_collect *c = arg;
    if (c->n == c->cap) {
        size_t cap = c->cap ? c->cap * 2 : 64;
        struct idm_index_entry *ge = realloc(c->entries, cap * sizeof *ge);
        if (ge != NULL)
            c->entries = ge;
        cJSON **gd = realloc(c->docs, cap * sizeof *gd);
        if (gd != NULL)
            c->docs = gd;
        char **gn = realloc(c->names, cap * sizeof *gn);
        if (gn != NULL)
            c->names = gn;
        if (ge == NULL || gd == NULL || gn == NULL) {
            c->oom = true;
            return;
        }
        c->cap = cap;
    }
    c->docs[c->n] = api_stored_json(ent->doc);
    c->names[c->n] = strdup(ent->name);
    if (c->docs[c->n] == NULL || c->names[c->n] == NULL) {
        cJSON_Delete(c->docs[c->n]);
        free(c->names[c->n]);
        c->oom = true;
        return;
    }
    c->entries[c->n] =
        (struct idm_index_entry){(enum idm_kind)ent->kind, c->names[c->n], c->docs[c->n]};
    c->n++;
}

static void
collect_free(struct index_collect *c)
{
    for (size_t i = 0; i < c->n; i++) {
        cJSON_Delete(c->docs[i]);
        free(c->names[i]);
    }
    free(c->entries);
    free(c->docs);
    free(c->names);
    memset(c, 0, sizeof *c);
}

bool
api_dataset_filter_parse(const char *res, const char *format, struct api_dataset_filter *f,
                         char *bad, size_t badlen)
{
    memset(f, 0, sizeof *f);
    const char *lists[2] = {res, format};
    for (int l = 0; l < 2; l++) {
        const char *s = lists[l];
        while (s != NULL && *s != '\0') {
            size_t n = strcspn(s, ",");
            char word[16];
            snprintf(word, sizeof word, "%.*s", (int)(n < 15 ? n : 15), s);
            unsigned bit = 0;
            if (l == 0)
                bit = strcasecmp(word, "low") == 0    ? 1
                      : strcasecmp(word, "std") == 0  ? 2
                      : strcasecmp(word, "high") == 0 ? 4
                                                      : 0;
            else
                bit = strcasecmp(word, "jpg") == 0 || strcasecmp(word, "jpeg") == 0 ? 1
                      : strcasecmp(word, "png") == 0                                ? 2
                      : strcasecmp(word, "webp") == 0                               ? 4
                                                                                    : 0;
            if (bit == 0) {
                snprintf(bad, badlen, "%.*s", (int)(n < 64 ? n : 64), s);
                return false;
            }
            if (l == 0)
                f->res |= bit;
            else
                f->format |= bit;
            s += n;
            if (*s == ',')
                s++;
        }
    }
    return true;
}

enum db_result
api_export_new(const struct api_ctx *ctx, int64_t project_id, const char *project,
               const struct api_dataset_filter *filter, struct api_export **out)
{
    *out = NULL;
    struct api_export *e = calloc(1, sizeof *e);
    if (e == NULL)
        return DB_NOMEM;
    e->ctx = ctx;
    e->fd = -1;
    if (filter != NULL)
        e->filter = *filter;
    enum db_result r = DB_OK;
    /* the index and the images of one revision: read again when the project changed between */
    for (int attempt = 0; attempt < 5; attempt++) {
        struct index_collect c = {0};
        int64_t rev = 0, rev2 = -1;
        char *ext = NULL;
        bool more = false;
        r = db_entity_all(ctx->db, project_id, entity_one, &c, &rev, &ext);
        if (r == DB_OK && c.oom)
            r = DB_NOMEM;
        e->n_images = 0;
        if (r == DB_OK)
            r = db_dataset_images(ctx->db, project_id, image_one, e);
        if (r == DB_OK && e->failed)
            r = DB_NOMEM;
        if (r == DB_OK)
            r = db_entity_page(ctx->db, project_id, DB_MATERIAL, NULL, 0, NULL, NULL, &more, &rev2,
                               NULL);
        cJSON *index = NULL;
        if (r == DB_OK && rev == rev2) {
            if (idm_index_build(project, c.entries, c.n, &index) != IDM_OK)
                r = DB_NOMEM;
            if (r == DB_OK && ext != NULL)
                cJSON_AddItemToObject(index, "Extensions", api_stored_json(ext));
            if (r == DB_OK && (e->index_text = idm_json_print(index, &e->index_len)) == NULL)
                r = DB_NOMEM;
        }
        cJSON_Delete(index);
        collect_free(&c);
        free(ext);
        if (r != DB_OK || rev == rev2)
            break;
        r = DB_BUSY; /* changed five times while being read */
    }
    if (r == DB_OK && ds_writer_new(export_write, e, EXPORT_MTIME, &e->w) != DS_OK)
        r = DB_NOMEM;
    if (r != DB_OK) {
        api_export_free(&e);
        return r;
    }
    *out = e;
    return DB_OK;
}

/* Writes the next entry (or the central directory) into the buffer. */
static bool
export_step(struct api_export *e)
{
    if (e->next == 0) {
        e->next++;
        return ds_writer_add(e->w, "index.json", e->index_len, DS_DEFLATE, index_source, e) ==
               DS_OK;
    }
    if (e->next <= e->n_images) {
        const struct export_image *x = &e->images[e->next - 1];
        e->next++;
        uint64_t size = 0;
        if (db_blob_open(e->ctx->db, x->sha256, &e->fd, &size) != DB_OK || size != x->bytes)
            return false;
        enum ds_result dr = ds_writer_add(e->w, x->path, size, DS_STORE, fd_source, e);
        close(e->fd);
        e->fd = -1;
        return dr == DS_OK;
    }
    e->finished = true;
    return ds_writer_finish(e->w) == DS_OK;
}

long
api_export_read(struct api_export *e, char *buf, size_t max)
{
    if (e->failed)
        return -1;
    if (e->off == e->len) {
        e->off = e->len = 0;
        while (e->len == 0 && !e->finished) {
            if (!export_step(e)) {
                e->failed = true;
                return -1;
            }
        }
        if (e->len == 0)
            return 0;
    }
    size_t n = e->len - e->off;
    if (n > max)
        n = max;
    memcpy(buf, e->buf + e->off, n);
    e->off += n;
    return (long)n;
}

size_t
api_export_total(const struct api_export *e)
{
    return e->n_images + 1;
}

size_t
api_export_done(const struct api_export *e)
{
    return e->next;
}

void
api_export_free(struct api_export **ep)
{
    struct api_export *e = ep ? *ep : NULL;
    if (e == NULL)
        return;
    ds_writer_free(&e->w);
    if (e->fd >= 0)
        close(e->fd);
    free(e->buf);
    free(e->index_text);
    free(e->images);
    free(e);
    *ep = NULL;
}
