/* A data set written in one transaction; see db_dataset.h. */
#include "db_dataset.h"
#include "db_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

/* "texture\x1fmap\x1fres" keys of the set's images, sorted case-insensitively, for the
 * deletion of the others in replace mode. */
static int
key_cmp(const void *a, const void *b)
{
    return strcasecmp(*(char *const *)a, *(char *const *)b);
}

static char *
image_key(const char *texture, const char *map, const char *res)
{
    size_t n = strlen(texture) + strlen(map) + strlen(res) + 3;
    char *k = malloc(n);
    if (k != NULL)
        snprintf(k, n, "%s\x1f%s\x1f%s", texture, map, res);
    return k;
}

static enum db_result
texture_id(struct dbc *w, int64_t project_id, const char *name, int64_t *id)
{
    struct dbq *st = NULL;
    enum db_result r =
        db_result_of(db_prepare(w,
                                DB_SQL(w,
                                       "SELECT id FROM entities WHERE project_id = ?1 AND "
                                       "name = ?2 COLLATE NOCASE AND kind = 'texture'",
                                       "SELECT id FROM entities WHERE project_id = ?1 AND "
                                       "lower(name) = lower(?2) AND kind = 'texture'"),
                                &st));
    if (r != DB_OK)
        return r;
    dbq_bind_int64(st, 1, project_id);
    dbq_bind_text(st, 2, name, -1, SQLITE_STATIC);
    int rc = dbq_step(st);
    r = db_row_result(rc);
    if (r == DB_OK)
        *id = dbq_column_int64(st, 0);
    db_finish(st);
    return r;
}

static enum db_result
entity_touch(struct dbc *w, int64_t id, int64_t rev)
{
    struct dbq *st = NULL;
    enum db_result r = db_result_of(
        db_prepare(w, "UPDATE entities SET revision = ?2, updated_at = ?3 WHERE id = ?1", &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, id);
        dbq_bind_int64(st, 2, rev);
        dbq_bind_int64(st, 3, (int64_t)time(NULL));
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    return r;
}

/* Writes one image; *outcome 0 unchanged, 1 created, 2 replaced. */
static enum db_result
image_write(struct dbc *w, int64_t tex, int64_t rev, const struct db_dataset_image *im,
            int *outcome)
{
    struct dbq *st = NULL;
    char cur[DB_SHA256_HEX_LEN + 1] = "";
    enum db_result r = db_result_of(db_prepare(
        w, "SELECT sha256 FROM images WHERE entity_id = ?1 AND map = ?2 AND res = ?3", &st));
    if (r != DB_OK)
        return r;
    dbq_bind_int64(st, 1, tex);
    dbq_bind_text(st, 2, im->spec.map, -1, SQLITE_STATIC);
    dbq_bind_text(st, 3, im->spec.res, -1, SQLITE_STATIC);
    int rc = dbq_step(st);
    if (rc == SQLITE_ROW)
        snprintf(cur, sizeof cur, "%s", (const char *)dbq_column_text(st, 0));
    else if (rc != SQLITE_DONE)
        r = db_result_of(rc);
    db_finish(st);
    if (r != DB_OK)
        return r;
    if (strcmp(cur, im->blob.sha256) == 0) {
        *outcome = 0;
        return DB_OK;
    }
    *outcome = cur[0] ? 2 : 1;
    r = db_blob_row_insert(w, &im->blob);
    if (r == DB_OK)
        r = db_result_of(db_prepare(
            w,
            "INSERT INTO images (entity_id, map, res, file_name, format, sha256, bytes, width, "
            "height, channels, info, created_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, "
            "?10, ?11, ?12) ON CONFLICT (entity_id, map, res) DO UPDATE SET "
            "file_name = excluded.file_name, format = excluded.format, sha256 = excluded.sha256, "
            "bytes = excluded.bytes, width = excluded.width, height = excluded.height, "
            "channels = excluded.channels, info = excluded.info, created_at = excluded.created_at",
            &st));
    if (r != DB_OK)
        return r;
    const struct db_image_spec *s = &im->spec;
    dbq_bind_int64(st, 1, tex);
    dbq_bind_text(st, 2, s->map, -1, SQLITE_STATIC);
    dbq_bind_text(st, 3, s->res, -1, SQLITE_STATIC);
    dbq_bind_text(st, 4, s->file_name, -1, SQLITE_STATIC);
    dbq_bind_text(st, 5, s->format, -1, SQLITE_STATIC);
    dbq_bind_text(st, 6, im->blob.sha256, -1, SQLITE_STATIC);
    dbq_bind_int64(st, 7, (int64_t)im->blob.bytes);
    dbq_bind_int64(st, 8, s->width);
    dbq_bind_int64(st, 9, s->height);
    dbq_bind_int(st, 10, s->channels);
    dbq_bind_text(st, 11, s->info ? s->info : "{}", -1, SQLITE_STATIC);
    dbq_bind_int64(st, 12, (int64_t)time(NULL));
    r = db_result_of(dbq_step(st));
    db_finish(st);
    if (r == DB_OK)
        r = entity_touch(w, tex, rev);
    return r;
}

/* Replace mode: deletes the project's images whose key is not in keys (sorted). */
static enum db_result
delete_others(struct dbc *w, int64_t project_id, int64_t rev, char **keys, size_t n_keys,
              size_t *deleted)
{
    struct dbq *st = NULL, *del = NULL;
    enum db_result r = db_result_of(db_prepare(
        w,
        "SELECT i.id, e.id, e.name, i.map, i.res FROM images i JOIN entities e ON e.id = "
        "i.entity_id WHERE e.project_id = ?1",
        &st));
    if (r == DB_OK)
        r = db_result_of(db_prepare(w, "DELETE FROM images WHERE id = ?1", &del));
    if (r != DB_OK) {
        db_finish(st);
        return r;
    }
    dbq_bind_int64(st, 1, project_id);
    /* collected first: deleting while the SELECT steps over the same table is not defined */
    int64_t *ids = NULL, *texs = NULL;
    size_t n = 0, cap = 0;
    int rc;
    while (r == DB_OK && (rc = dbq_step(st)) == SQLITE_ROW) {
        char *k =
            image_key((const char *)dbq_column_text(st, 2), (const char *)dbq_column_text(st, 3),
                      (const char *)dbq_column_text(st, 4));
        if (k == NULL) {
            r = DB_NOMEM;
            break;
        }
        bool keep = n_keys > 0 && bsearch(&k, keys, n_keys, sizeof *keys, key_cmp) != NULL;
        free(k);
        if (keep)
            continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 64;
            int64_t *gi = realloc(ids, cap * sizeof *ids);
            if (gi != NULL)
                ids = gi;
            int64_t *gt = realloc(texs, cap * sizeof *texs);
            if (gt != NULL)
                texs = gt;
            if (gi == NULL || gt == NULL) {
                r = DB_NOMEM;
                break;
            }
        }
        ids[n] = dbq_column_int64(st, 0);
        texs[n++] = dbq_column_int64(st, 1);
    }
    db_finish(st);
    for (size_t i = 0; r == DB_OK && i < n; i++) {
        dbq_reset(del);
        dbq_bind_int64(del, 1, ids[i]);
        r = db_result_of(dbq_step(del));
        if (r == DB_OK)
            r = entity_touch(w, texs[i], rev);
    }
    db_finish(del);
    free(ids);
    free(texs);
    *deleted = n;
    return r;
}

enum db_result
db_dataset_commit(struct db *db, int64_t project_id, int64_t if_revision, const char *extensions,
                  const struct db_index_item *items, size_t n_items,
                  const struct db_dataset_image *images, size_t n_images, bool delete_others_too,
                  struct db_conflict *conflict, int64_t *new_revision,
                  struct db_dataset_changes *changes)
{
    memset(changes, 0, sizeof *changes);
    int64_t before = 0;
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL) {
        memset(conflict, 0, sizeof *conflict);
        return r;
    }
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(w, "SELECT revision FROM projects WHERE id = ?1", &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        int rc = dbq_step(st);
        r = db_row_result(rc);
        if (r == DB_OK)
            before = dbq_column_int64(st, 0);
    }
    db_finish(st);
    int64_t rev = 0;
    if (r == DB_OK)
        r = db_index_replace_in(db, w, project_id, if_revision, extensions, items, n_items,
                                conflict, &rev, &changes->entities);
    char **keys = calloc(n_images ? n_images : 1, sizeof *keys);
    if (keys == NULL && r == DB_OK)
        r = DB_NOMEM;
    for (size_t i = 0; r == DB_OK && i < n_images; i++) {
        const struct db_dataset_image *im = &images[i];
        int64_t tex = 0;
        r = texture_id(w, project_id, im->texture, &tex);
        if (r == DB_NOT_FOUND)
            snprintf(conflict->name, sizeof conflict->name, "%s", im->texture);
        int outcome = 0;
        if (r == DB_OK)
            r = image_write(w, tex, rev, im, &outcome);
        changes->images_unchanged += outcome == 0;
        changes->images_created += outcome == 1;
        changes->images_replaced += outcome == 2;
        if (r == DB_OK && (keys[i] = image_key(im->texture, im->spec.map, im->spec.res)) == NULL)
            r = DB_NOMEM;
    }
    if (r == DB_OK && delete_others_too) {
        qsort(keys, n_images, sizeof *keys, key_cmp);
        r = delete_others(w, project_id, rev, keys, n_images, &changes->images_deleted);
    }
    for (size_t i = 0; keys != NULL && i < n_images; i++)
        free(keys[i]);
    free(keys);
    const struct db_index_changes *e = &changes->entities;
    changes->changed = e->created || e->updated || e->deleted || e->extensions_changed ||
                       changes->images_created || changes->images_replaced ||
                       changes->images_deleted;
    if (r == DB_OK && !changes->changed) {
        /* the same data set again: nothing is written, not even a revision */
        *new_revision = before;
        enum db_result end = db_write_end(db, w, DB_NOT_FOUND); /* rolls back */
        (void)end;
        return DB_OK;
    }
    *new_revision = rev;
    return db_write_end(db, w, r);
}

enum db_result
db_dataset_images(struct db *db, int64_t project_id, db_dataset_image_fn *fn, void *arg)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(c, "BEGIN", &st));
    if (r == DB_OK)
        r = db_result_of(dbq_step(st));
    db_finish(st);
    st = NULL;
    if (r == DB_OK)
        r = db_result_of(db_prepare(
            c,
            DB_SQL(
                c,
                "SELECT e.name, i.map, i.res, i.file_name, i.format, i.sha256, i.bytes, "
                "i.width, i.height, i.channels, i.info FROM images i JOIN entities e ON e.id = "
                "i.entity_id WHERE e.project_id = ?1 ORDER BY e.name COLLATE NOCASE, i.map, i.res",
                "SELECT e.name, i.map, i.res, i.file_name, i.format, i.sha256, i.bytes, "
                "i.width, i.height, i.channels, i.info FROM images i JOIN entities e ON e.id = "
                "i.entity_id WHERE e.project_id = ?1 ORDER BY lower(e.name) COLLATE \"C\", i.map "
                "COLLATE "
                "\"C\", i.res COLLATE \"C\""),
            &st));
    int rc = SQLITE_DONE;
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        while ((rc = dbq_step(st)) == SQLITE_ROW) {
            struct db_image im = {0};
            const char *t;
#define COL(dst, i)                                                                                \
    t = (const char *)dbq_column_text(st, i);                                                      \
    snprintf(dst, sizeof dst, "%s", t ? t : "")
            COL(im.map, 1);
            COL(im.res, 2);
            COL(im.file_name, 3);
            COL(im.format, 4);
            COL(im.sha256, 5);
#undef COL
            im.bytes = (uint64_t)dbq_column_int64(st, 6);
            im.width = dbq_column_int64(st, 7);
            im.height = dbq_column_int64(st, 8);
            im.channels = dbq_column_int(st, 9);
            im.info = (char *)dbq_column_text(st, 10);
            fn(arg, (const char *)dbq_column_text(st, 0), &im);
        }
        if (rc != SQLITE_DONE)
            r = db_result_of(rc);
    }
    db_finish(st);
    st = NULL;
    if (db_prepare(c, "COMMIT", &st) == SQLITE_OK)
        dbq_step(st);
    db_finish(st);
    db_reader_release(db, c);
    return r;
}
