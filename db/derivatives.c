/* The derivative cache's rows, its LRU eviction and its settings; see db_derivatives.h. */
#include "db_derivatives.h"
#include "db_internal.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define EVICT_BATCH 64 /* rows considered per transaction */

/* Marks key used at now, unless another thread is writing (then the next hit does it). */
static void
touch(struct db *db, const char *key, int64_t now)
{
    enum db_result r;
    struct dbc *w = db_write_try_begin(db, &r);
    if (w == NULL)
        return;
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(
        w, "UPDATE derivatives SET used_at = ?2 WHERE cache_key = ?1 AND used_at <= ?3", &st));
    if (r == DB_OK) {
        dbq_bind_text(st, 1, key, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 2, now);
        dbq_bind_int64(st, 3, now - DB_DERIVATIVE_TOUCH_S);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    (void)db_write_end(db, w, r); /* a mark that failed costs nothing but LRU precision */
}

enum db_result
db_derivative_get_at(struct db *db, const char *key, int64_t now, struct db_derivative *out)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(
        c, "SELECT sha256, width, height, used_at FROM derivatives WHERE cache_key = ?1", &st));
    if (r == DB_OK) {
        dbq_bind_text(st, 1, key, -1, SQLITE_STATIC);
        int rc = dbq_step(st);
        r = db_row_result(rc);
        if (r == DB_OK) {
            snprintf(out->sha256, sizeof out->sha256, "%s", (const char *)dbq_column_text(st, 0));
            out->width = (uint32_t)dbq_column_int64(st, 1);
            out->height = (uint32_t)dbq_column_int64(st, 2);
            out->used_at = dbq_column_int64(st, 3);
        }
    }
    db_finish(st);
    db_reader_release(db, c);
    if (r == DB_OK && now - out->used_at >= DB_DERIVATIVE_TOUCH_S) {
        touch(db, key, now);
        out->used_at = now;
    }
    return r;
}

enum db_result
db_derivative_get(struct db *db, const char *key, struct db_derivative *out)
{
    return db_derivative_get_at(db, key, (int64_t)time(NULL), out);
}

enum db_result
db_derivative_put(struct db *db, const struct db_derivative_id *id, const struct db_blob *blob,
                  uint32_t width, uint32_t height)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    r = db_blob_row_insert(w, blob);
    struct dbq *st = NULL;
    if (r == DB_OK)
        r = db_result_of(db_prepare(
            w,
            "INSERT INTO derivatives (cache_key, sha256, width, height, created_at, used_at, "
            "source_sha256, settings) VALUES (?1, ?2, ?3, ?4, ?5, ?5, ?6, ?7) "
            "ON CONFLICT (cache_key) DO NOTHING",
            &st));
    if (r == DB_OK) {
        dbq_bind_text(st, 1, id->key, -1, SQLITE_STATIC);
        dbq_bind_text(st, 2, blob->sha256, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 3, width);
        dbq_bind_int64(st, 4, height);
        dbq_bind_int64(st, 5, (int64_t)time(NULL));
        dbq_bind_text(st, 6, id->source, -1, SQLITE_STATIC);
        dbq_bind_text(st, 7, id->settings, -1, SQLITE_STATIC);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    return db_write_end(db, w, r);
}

enum db_result
db_derive_settings_set(struct db *db, const char *const *settings, size_t n)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    r = db_exec(w, "DELETE FROM derive_settings");
    struct dbq *st = NULL;
    if (r == DB_OK)
        r = db_result_of(db_prepare(
            w, "INSERT INTO derive_settings (settings) VALUES (?1) ON CONFLICT DO NOTHING", &st));
    for (size_t i = 0; r == DB_OK && i < n; i++) {
        dbq_reset(st);
        dbq_bind_text(st, 1, settings[i], -1, SQLITE_STATIC);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    return db_write_end(db, w, r);
}

/* ---- eviction -------------------------------------------------------------------------------- */

struct victim {
    char key[DB_CACHE_KEY_MAX];
    char sha256[DB_SHA256_HEX_LEN + 1];
    uint64_t bytes;
    bool unlink; /* its blob row went too: the file goes after COMMIT */
};

static enum db_result
cache_bytes(struct dbc *w, uint64_t *total)
{
    struct dbq *st = NULL;
    enum db_result r =
        db_result_of(db_prepare(w,
                                "SELECT coalesce(sum(b.bytes), 0) FROM derivatives d "
                                "JOIN blobs b ON b.sha256 = d.sha256",
                                &st));
    if (r == DB_OK) {
        r = db_row_result(dbq_step(st));
        if (r == DB_OK)
            *total = (uint64_t)dbq_column_int64(st, 0);
    }
    db_finish(st);
    return r;
}

/* The least recently used rows, enough to bring total to max (or a batch), into v. */
static enum db_result
pick_victims(struct dbc *w, uint64_t total, uint64_t max, const char *keep, struct victim *v,
             size_t *n)
{
    *n = 0;
    struct dbq *st = NULL;
    enum db_result r =
        db_result_of(db_prepare(w,
                                "SELECT d.cache_key, d.sha256, b.bytes FROM derivatives d "
                                "JOIN blobs b ON b.sha256 = d.sha256 WHERE d.cache_key != ?1 "
                                "ORDER BY d.used_at, d.created_at LIMIT ?2",
                                &st));
    if (r != DB_OK)
        return r;
    dbq_bind_text(st, 1, keep ? keep : "", -1, SQLITE_STATIC);
    dbq_bind_int(st, 2, EVICT_BATCH);
    int rc;
    uint64_t freed = 0;
    while (total - freed > max && (rc = dbq_step(st)) == SQLITE_ROW) {
        struct victim *x = &v[(*n)++];
        snprintf(x->key, sizeof x->key, "%s", (const char *)dbq_column_text(st, 0));
        snprintf(x->sha256, sizeof x->sha256, "%s", (const char *)dbq_column_text(st, 1));
        x->bytes = (uint64_t)dbq_column_int64(st, 2);
        x->unlink = false;
        freed += x->bytes < total - freed ? x->bytes : total - freed;
    }
    db_finish(st);
    return DB_OK;
}

/* Deletes the victims' rows, and the row of each blob nothing else names any more. */
static enum db_result
delete_victims(struct dbc *w, struct victim *v, size_t n)
{
    struct dbq *del = NULL, *blob = NULL;
    enum db_result r =
        db_result_of(db_prepare(w, "DELETE FROM derivatives WHERE cache_key = ?1", &del));
    if (r == DB_OK)
        r = db_result_of(
            db_prepare(w,
                       "DELETE FROM blobs WHERE sha256 = ?1 "
                       "AND NOT EXISTS (SELECT 1 FROM images i WHERE i.sha256 = ?1) "
                       "AND NOT EXISTS (SELECT 1 FROM derivatives d WHERE d.sha256 = ?1)",
                       &blob));
    for (size_t i = 0; r == DB_OK && i < n; i++) {
        dbq_reset(del);
        dbq_bind_text(del, 1, v[i].key, -1, SQLITE_STATIC);
        r = db_result_of(dbq_step(del));
    }
    for (size_t i = 0; r == DB_OK && i < n; i++) {
        dbq_reset(blob);
        dbq_bind_text(blob, 1, v[i].sha256, -1, SQLITE_STATIC);
        r = db_result_of(dbq_step(blob));
        v[i].unlink = r == DB_OK && dbc_changes(w) > 0;
    }
    db_finish(del);
    db_finish(blob);
    return r;
}

/* Removes a blob whose row is gone, unless it is young (see db_derivative_evict). */
static bool
unlink_blob(struct db *db, const char *hex, int64_t young_ns)
{
    bool gone = false;
    return db_blob_remove_if_old(db, hex, young_ns, &gone, NULL) == DB_OK && gone;
}

enum db_result
db_derivative_evict(struct db *db, uint64_t max_bytes, const char *keep_key,
                    struct db_evict_stats *out)
{
    struct db_evict_stats st = {0};
    enum db_result r = DB_OK;
    struct victim *v = max_bytes > 0 ? malloc(EVICT_BATCH * sizeof *v) : NULL;
    if (max_bytes > 0 && v == NULL)
        r = DB_NOMEM;
    struct timespec now;
    clock_gettime(CLOCK_REALTIME, &now);
    int64_t young_ns = ((int64_t)now.tv_sec - DB_EVICT_YOUNG_S) * 1000000000 + now.tv_nsec;
    while (r == DB_OK && max_bytes > 0) {
        size_t n = 0;
        uint64_t total = 0;
        struct dbc *w = db_write_begin(db, &r);
        if (w == NULL)
            break;
        r = cache_bytes(w, &total);
        st.cache_bytes = total;
        if (r == DB_OK && total > max_bytes)
            r = pick_victims(w, total, max_bytes, keep_key, v, &n);
        if (r == DB_OK && n > 0)
            r = delete_victims(w, v, n);
        r = db_write_end(db, w, r);
        if (r != DB_OK || n == 0)
            break;
        /* Committed: no reader finds these rows any more; one that opened a file keeps it. */
        for (size_t i = 0; i < n; i++) {
            st.derivatives++;
            st.bytes += v[i].bytes;
            st.cache_bytes -= v[i].bytes < st.cache_bytes ? v[i].bytes : st.cache_bytes;
            if (v[i].unlink && unlink_blob(db, v[i].sha256, young_ns))
                st.blobs++;
        }
    }
    free(v);
    if (out != NULL)
        *out = st;
    return r;
}
