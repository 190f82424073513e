/* The change log of each project; see db_changes.h (written by the triggers of 0005). */
#include "db_changes.h"
#include "db_internal.h"

#include <stdio.h>
#include <string.h>

static void
copy_col(char *dst, size_t n, struct dbq *st, int col)
{
    const unsigned char *t = dbq_column_text(st, col);
    snprintf(dst, n, "%s", t ? (const char *)t : "");
}

enum db_result
db_changes_list(struct db *db, int64_t project_id, int64_t since, struct db_change_pos after,
                size_t limit, db_change_fn *fn, void *arg, bool *more, int64_t *revision,
                int64_t *floor)
{
    *more = false;
    *revision = *floor = 0;
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_exec(c, "BEGIN"); /* the page belongs to the revision answered */
    if (r == DB_OK)
        r = db_result_of(
            db_prepare(c, "SELECT revision, changes_floor FROM projects WHERE id = ?1", &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        int rc = dbq_step(st);
        r = db_row_result(rc);
        if (r == DB_OK) {
            *revision = dbq_column_int64(st, 0);
            *floor = dbq_column_int64(st, 1);
        }
    }
    db_finish(st);
    st = NULL;
    if (r == DB_OK)
        r = db_result_of(db_prepare(c,
                                    "SELECT id, revision, kind, name, file, op FROM changes "
                                    "WHERE project_id = ?1 AND revision > ?2 "
                                    "AND (revision, id) > (?3, ?4) ORDER BY revision, id LIMIT ?5",
                                    &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        dbq_bind_int64(st, 2, since);
        dbq_bind_int64(st, 3, after.revision);
        dbq_bind_int64(st, 4, after.id);
        dbq_bind_int64(st, 5, (int64_t)limit + 1);
        size_t n = 0;
        int rc;
        while ((rc = dbq_step(st)) == SQLITE_ROW) {
            if (n++ == limit) {
                *more = true;
                break;
            }
            struct db_change ch;
            ch.id = dbq_column_int64(st, 0);
            ch.revision = dbq_column_int64(st, 1);
            copy_col(ch.kind, sizeof ch.kind, st, 2);
            copy_col(ch.name, sizeof ch.name, st, 3);
            copy_col(ch.file, sizeof ch.file, st, 4);
            copy_col(ch.op, sizeof ch.op, st, 5);
            fn(arg, &ch);
        }
        r = rc == SQLITE_ROW || rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
    }
    db_finish(st);
    if (!dbc_get_autocommit(c))
        db_exec(c, "COMMIT");
    db_reader_release(db, c);
    return r;
}

enum db_result
db_changes_prune(struct db *db, int64_t before, uint64_t *pruned)
{
    *pruned = 0;
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct dbq *st = NULL;
#define FLOOR_OF(most)                                                                             \
    "UPDATE projects SET changes_floor = " most "(changes_floor, "                                 \
    "(SELECT max(revision) FROM changes c WHERE c.project_id = "                                   \
    "projects.id AND c.op = 'deleted' AND c.at <= ?1)) "                                           \
    "WHERE id IN (SELECT project_id FROM changes WHERE op = "                                      \
    "'deleted' AND at <= ?1)"
    r = db_result_of(db_prepare(w, DB_SQL(w, FLOOR_OF("max"), FLOOR_OF("greatest")), &st));
#undef FLOOR_OF
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, before);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    st = NULL;
    if (r == DB_OK)
        r = db_result_of(
            db_prepare(w, "DELETE FROM changes WHERE op = 'deleted' AND at <= ?1", &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, before);
        r = db_result_of(dbq_step(st));
        if (r == DB_OK)
            *pruned = (uint64_t)dbc_changes(w);
    }
    db_finish(st);
    return db_write_end(db, w, r);
}
