/* The derivative cache's rows; see db_derivatives.h. */
#include "db_derivatives.h"
#include "db_internal.h"

#include <stdio.h>
#include <string.h>
#include <time.h>

enum db_result
db_derivative_get(struct db *db, const char *key, struct db_derivative *out)
{
    enum db_result r;
    sqlite3 *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    sqlite3_stmt *st = NULL;
    r = db_result_of(
        db_prepare(c, "SELECT sha256, width, height FROM derivatives WHERE cache_key = ?1", &st));
    if (r == DB_OK) {
        sqlite3_bind_text(st, 1, key, -1, SQLITE_STATIC);
        int rc = sqlite3_step(st);
        r = db_row_result(rc);
        if (r == DB_OK) {
            snprintf(out->sha256, sizeof out->sha256, "%s",
                     (const char *)sqlite3_column_text(st, 0));
            out->width = (uint32_t)sqlite3_column_int64(st, 1);
            out->height = (uint32_t)sqlite3_column_int64(st, 2);
        }
    }
    db_finish(st);
    db_reader_release(db, c);
    return r;
}

enum db_result
db_derivative_put(struct db *db, const char *key, const struct db_blob *blob, uint32_t width,
                  uint32_t height)
{
    enum db_result r;
    sqlite3 *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    r = db_blob_row_insert(w, blob);
    sqlite3_stmt *st = NULL;
    if (r == DB_OK)
        r = db_result_of(db_prepare(
            w,
            "INSERT INTO derivatives (cache_key, sha256, width, height, created_at, used_at) "
            "VALUES (?1, ?2, ?3, ?4, ?5, ?5) ON CONFLICT (cache_key) DO NOTHING",
            &st));
    if (r == DB_OK) {
        sqlite3_bind_text(st, 1, key, -1, SQLITE_STATIC);
        sqlite3_bind_text(st, 2, blob->sha256, -1, SQLITE_STATIC);
        sqlite3_bind_int64(st, 3, width);
        sqlite3_bind_int64(st, 4, height);
        sqlite3_bind_int64(st, 5, (int64_t)time(NULL));
        r = db_result_of(sqlite3_step(st));
    }
    db_finish(st);
    return db_write_end(db, w, r);
}
