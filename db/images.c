/* Image rows of texture entities; see db_images.h. */
#include "db_images.h"
#include "db_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#define IMAGE_COLUMNS                                                                              \
    "id, entity_id, map, res, file_name, format, sha256, bytes, width, height, channels, info, "   \
    "created_at"

/* Resolutions in their natural order, for ORDER BY. */
#define RES_ORDER "CASE res WHEN 'low' THEN 0 WHEN 'std' THEN 1 ELSE 2 END"

void
db_image_cleanup(struct db_image *im)
{
    free(im->info);
    memset(im, 0, sizeof *im);
}

static void
copy_col(char *dst, size_t size, struct dbq *st, int col)
{
    const unsigned char *t = dbq_column_text(st, col);
    snprintf(dst, size, "%s", t ? (const char *)t : "");
}

/* Fills *im from a row of IMAGE_COLUMNS; DB_NOMEM when the info cannot be copied. */
static enum db_result
image_from_row(struct dbq *st, struct db_image *im)
{
    memset(im, 0, sizeof *im);
    im->id = dbq_column_int64(st, 0);
    im->entity_id = dbq_column_int64(st, 1);
    copy_col(im->map, sizeof im->map, st, 2);
    copy_col(im->res, sizeof im->res, st, 3);
    copy_col(im->file_name, sizeof im->file_name, st, 4);
    copy_col(im->format, sizeof im->format, st, 5);
    copy_col(im->sha256, sizeof im->sha256, st, 6);
    im->bytes = (uint64_t)dbq_column_int64(st, 7);
    im->width = dbq_column_int64(st, 8);
    im->height = dbq_column_int64(st, 9);
    im->channels = dbq_column_int(st, 10);
    const unsigned char *info = dbq_column_text(st, 11);
    im->info = strdup(info ? (const char *)info : "{}");
    im->created_at = dbq_column_int64(st, 12);
    return im->info ? DB_OK : DB_NOMEM;
}

/* Prepares sql with ?1 = entity_id, ?2 = map and ?3 = res (when not NULL). */
static enum db_result
prepare_image_query(struct dbc *conn, const char *sql, int64_t entity_id, const char *map,
                    const char *res, struct dbq **st)
{
    enum db_result r = db_result_of(db_prepare(conn, sql, st));
    if (r != DB_OK)
        return r;
    dbq_bind_int64(*st, 1, entity_id);
    if (map != NULL)
        dbq_bind_text(*st, 2, map, -1, SQLITE_STATIC);
    if (res != NULL)
        dbq_bind_text(*st, 3, res, -1, SQLITE_STATIC);
    return DB_OK;
}

/* Reads the (map, res) image on conn into *out. */
static enum db_result
image_read(struct dbc *conn, int64_t entity_id, const char *map, const char *res,
           struct db_image *out)
{
    struct dbq *st = NULL;
    enum db_result r = prepare_image_query(conn,
                                           "SELECT " IMAGE_COLUMNS " FROM images WHERE "
                                           "entity_id = ?1 AND map = ?2 AND res = ?3",
                                           entity_id, map, res, &st);
    if (r == DB_OK) {
        int rc = dbq_step(st);
        r = db_row_result(rc);
        if (r == DB_OK)
            r = image_from_row(st, out);
    }
    db_finish(st);
    return r;
}

/* Whether the current blob cur ("" for none) meets if_sha256: "*" any existing image, ""
 * none, otherwise exactly that blob. */
static bool
sha256_matches(const char *cur, const char *if_sha256)
{
    if (strcmp(if_sha256, DB_IMAGE_ANY) == 0)
        return cur[0] != '\0';
    return strcmp(cur, if_sha256) == 0;
}

/* Inside a write: the image's current blob into cur ("" when there is no image), checked
 * against if_sha256 (see db_image_put). */
static enum db_result
image_precondition(struct dbc *w, int64_t entity_id, const char *map, const char *res,
                   const char *if_sha256, char cur[DB_SHA256_HEX_LEN + 1])
{
    struct dbq *st = NULL;
    cur[0] = '\0';
    enum db_result r = prepare_image_query(
        w, "SELECT sha256 FROM images WHERE entity_id = ?1 AND map = ?2 AND res = ?3", entity_id,
        map, res, &st);
    if (r == DB_OK) {
        int rc = dbq_step(st);
        r = rc == SQLITE_DONE ? DB_OK : db_row_result(rc);
        if (rc == SQLITE_ROW)
            copy_col(cur, DB_SHA256_HEX_LEN + 1, st, 0);
    }
    db_finish(st);
    if (r == DB_OK && if_sha256 != NULL && !sha256_matches(cur, if_sha256))
        r = DB_PRECONDITION;
    return r;
}

/* Every write to an image is a change of its texture: the project's revision grows and the
 * texture takes it (as db_store's writes do). DB_NOT_FOUND unless entity_id is a texture. */
static enum db_result
touch_texture(struct dbc *w, int64_t entity_id)
{
    struct dbq *st = NULL;
    int64_t now = (int64_t)time(NULL), rev = 0;
    enum db_result r =
        db_result_of(db_prepare(w,
                                "UPDATE projects SET revision = revision + 1, updated_at = ?2 "
                                "WHERE id = (SELECT project_id FROM entities WHERE id = ?1 AND "
                                "kind = 'texture') RETURNING revision",
                                &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, entity_id);
        dbq_bind_int64(st, 2, now);
        bool returned = false;
        r = db_result_of(db_step_returning(st, &rev, &returned));
        if (r == DB_OK && !returned)
            r = DB_NOT_FOUND;
    }
    db_finish(st);
    st = NULL;
    if (r == DB_OK)
        r = db_result_of(
            db_prepare(w, "UPDATE entities SET revision = ?2, updated_at = ?3 WHERE id = ?1", &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, entity_id);
        dbq_bind_int64(st, 2, rev);
        dbq_bind_int64(st, 3, now);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    return r;
}

static bool
spec_ok(const struct db_image_spec *s)
{
    return s->map != NULL && s->res != NULL && s->file_name != NULL && s->format != NULL &&
           s->map[0] != '\0' && strlen(s->map) <= DB_IMAGE_MAP_MAX &&
           strlen(s->res) < sizeof((struct db_image *)0)->res &&
           strlen(s->format) < sizeof((struct db_image *)0)->format &&
           strlen(s->file_name) <= DB_IMAGE_FILE_NAME_MAX;
}

enum db_result
db_image_put(struct db *db, int64_t entity_id, const struct db_image_spec *spec,
             const struct db_blob *blob, const char *if_sha256, struct db_image *out,
             bool *replaced)
{
    if (replaced != NULL)
        *replaced = false;
    if (out != NULL)
        memset(out, 0, sizeof *out);
    if (!spec_ok(spec) || !db_blob_name_ok(blob->sha256))
        return DB_ERROR;
    /* the file first, then its row: a blob that was never committed is a misuse */
    if (!db_blob_committed(db, blob))
        return DB_ERROR;
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    char cur[DB_SHA256_HEX_LEN + 1];
    /* first, so that a missing texture is DB_NOT_FOUND before anything is inserted */
    r = touch_texture(w, entity_id);
    if (r == DB_OK)
        r = image_precondition(w, entity_id, spec->map, spec->res, if_sha256, cur);
    if (r == DB_OK)
        r = db_blob_row_insert(w, blob);
    struct dbq *st = NULL;
    if (r == DB_OK)
        r = prepare_image_query(
            w,
            "INSERT INTO images (entity_id, map, res, file_name, format, sha256, bytes, width, "
            "height, channels, info, created_at) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, "
            "?10, ?11, ?12) ON CONFLICT (entity_id, map, res) DO UPDATE SET "
            "file_name = excluded.file_name, format = excluded.format, sha256 = excluded.sha256, "
            "bytes = excluded.bytes, width = excluded.width, height = excluded.height, "
            "channels = excluded.channels, info = excluded.info, created_at = excluded.created_at",
            entity_id, spec->map, spec->res, &st);
    if (r == DB_OK) {
        dbq_bind_text(st, 4, spec->file_name, -1, SQLITE_STATIC);
        dbq_bind_text(st, 5, spec->format, -1, SQLITE_STATIC);
        dbq_bind_text(st, 6, blob->sha256, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 7, (int64_t)blob->bytes);
        dbq_bind_int64(st, 8, spec->width);
        dbq_bind_int64(st, 9, spec->height);
        dbq_bind_int(st, 10, spec->channels);
        dbq_bind_text(st, 11, spec->info ? spec->info : "{}", -1, SQLITE_STATIC);
        dbq_bind_int64(st, 12, (int64_t)time(NULL));
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    if (r == DB_OK && out != NULL)
        r = image_read(w, entity_id, spec->map, spec->res, out);
    r = db_write_end(db, w, r);
    if (r != DB_OK && out != NULL)
        db_image_cleanup(out);
    if (r == DB_OK && replaced != NULL)
        *replaced = cur[0] != '\0';
    return r;
}

enum db_result
db_image_get(struct db *db, int64_t entity_id, const char *map, const char *res,
             struct db_image *out)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    r = image_read(c, entity_id, map, res, out);
    db_reader_release(db, c);
    return r;
}

/* Runs an image query (?1 entity, ?2 map when not NULL) and hands each row to fn. */
static enum db_result
each_image(struct db *db, const char *sql, int64_t entity_id, const char *map, db_image_fn *fn,
           void *arg)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = prepare_image_query(c, sql, entity_id, map, NULL, &st);
    int rc = SQLITE_DONE;
    while (r == DB_OK && (rc = dbq_step(st)) == SQLITE_ROW) {
        struct db_image im;
        r = image_from_row(st, &im);
        if (r == DB_OK)
            fn(arg, &im);
        db_image_cleanup(&im);
    }
    if (r == DB_OK && rc != SQLITE_DONE)
        r = db_result_of(rc);
    db_finish(st);
    db_reader_release(db, c);
    return r;
}

enum db_result
db_image_list(struct db *db, int64_t entity_id, db_image_fn *fn, void *arg)
{
    return each_image(db,
                      "SELECT " IMAGE_COLUMNS " FROM images WHERE entity_id = ?1 "
                      "ORDER BY map, " RES_ORDER,
                      entity_id, NULL, fn, arg);
}

enum db_result
db_images_of_map(struct db *db, int64_t entity_id, const char *map, db_image_fn *fn, void *arg)
{
    return each_image(db,
                      "SELECT " IMAGE_COLUMNS " FROM images WHERE entity_id = ?1 AND map = ?2 "
                      "ORDER BY CASE WHEN width > height THEN width ELSE height END, " RES_ORDER,
                      entity_id, map, fn, arg);
}

enum db_result
db_images_referenced(struct db *db, int64_t from_id, db_ref_image_fn *fn, void *arg)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    /* the image columns first, so that image_from_row reads them at their usual places */
    r = db_result_of(db_prepare(
        c,
        "SELECT i.id, t.id, i.map, i.res, i.file_name, i.format, i.sha256, i.bytes, i.width, "
        "i.height, i.channels, i.info, i.created_at, r.role, t.name, t.revision FROM refs r "
        "JOIN entities t ON t.id = r.to_id AND t.kind = 'texture' "
        "LEFT JOIN images i ON i.entity_id = t.id WHERE r.from_id = ?1 "
        "ORDER BY r.role, i.map, CASE WHEN i.width > i.height THEN i.width ELSE i.height "
        "END, " RES_ORDER,
        &st));
    if (r == DB_OK)
        dbq_bind_int64(st, 1, from_id);
    int rc = SQLITE_DONE;
    while (r == DB_OK && (rc = dbq_step(st)) == SQLITE_ROW) {
        const char *role = (const char *)dbq_column_text(st, 13);
        const char *name = (const char *)dbq_column_text(st, 14);
        int64_t revision = dbq_column_int64(st, 15);
        if (dbq_column_type(st, 0) == SQLITE_NULL) {
            fn(arg, role, name, revision, NULL);
            continue;
        }
        struct db_image im;
        r = image_from_row(st, &im);
        if (r == DB_OK)
            fn(arg, role, name, revision, &im);
        db_image_cleanup(&im);
    }
    if (r == DB_OK && rc != SQLITE_DONE)
        r = db_result_of(rc);
    db_finish(st);
    db_reader_release(db, c);
    return r;
}

enum db_result
db_image_delete(struct db *db, int64_t entity_id, const char *map, const char *res,
                const char *if_sha256)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    char cur[DB_SHA256_HEX_LEN + 1];
    r = image_precondition(w, entity_id, map, res, NULL, cur);
    if (r == DB_OK && cur[0] == '\0')
        r = DB_NOT_FOUND;
    if (r == DB_OK && if_sha256 != NULL && !sha256_matches(cur, if_sha256))
        r = DB_PRECONDITION;
    /* the revision first: the change log's tombstone takes it (0005_changes.sql) */
    if (r == DB_OK)
        r = touch_texture(w, entity_id);
    struct dbq *st = NULL;
    if (r == DB_OK)
        r = prepare_image_query(w,
                                "DELETE FROM images WHERE entity_id = ?1 AND map = ?2 AND res = ?3",
                                entity_id, map, res, &st);
    if (r == DB_OK)
        r = db_result_of(dbq_step(st));
    db_finish(st);
    return db_write_end(db, w, r);
}
