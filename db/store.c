/* Projects, entities and references; see db_store.h. */
#include "db_internal.h"
#include "db_store.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

static const char *const kind_names[DB_KIND_COUNT] = {"material", "metamaterial", "mapping",
                                                      "texture"};

const char *
db_kind_name(enum db_kind kind)
{
    return (unsigned)kind < DB_KIND_COUNT ? kind_names[kind] : "entity";
}

static enum db_kind
kind_of(const unsigned char *text)
{
    for (int k = 0; k < DB_KIND_COUNT; k++)
        if (text != NULL && strcmp((const char *)text, kind_names[k]) == 0)
            return (enum db_kind)k;
    return DB_MATERIAL;
}

static char *
dup_text(struct dbq *st, int col)
{
    const unsigned char *t = dbq_column_text(st, col);
    return strdup(t ? (const char *)t : "");
}

static void
copy_name(char *dst, struct dbq *st, int col)
{
    const unsigned char *t = dbq_column_text(st, col);
    snprintf(dst, DB_NAME_MAX + 1, "%s", t ? (const char *)t : "");
}

/* Prepares sql on conn; on failure returns the result and leaves *st NULL. */
static enum db_result
prepare(struct dbc *conn, const char *sql, struct dbq **st)
{
    return db_result_of(db_prepare(conn, sql, st));
}

/* Runs one statement that returns no rows: binds int64s given as pairs (index, value). */
static enum db_result
exec_ids(struct dbc *w, const char *sql, int64_t a, int64_t b)
{
    struct dbq *st = NULL;
    enum db_result r = prepare(w, sql, &st);
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, a);
        if (dbq_bind_parameter_count(st) >= 2)
            dbq_bind_int64(st, 2, b);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    return r;
}

/* Every write bumps its project's revision, and a written entity takes that revision as its
 * own: the project's ETag and the index's change whenever anything in the project does, and
 * an entity revision is never used twice in a project, even across delete and re-create. */
static enum db_result
touch_project(struct dbc *w, int64_t project_id, int64_t *revision)
{
    struct dbq *st = NULL;
    enum db_result r = prepare(w,
                               "UPDATE projects SET revision = revision + 1, updated_at = ?2 "
                               "WHERE id = ?1 RETURNING revision",
                               &st);
    if (r != DB_OK)
        return r;
    dbq_bind_int64(st, 1, project_id);
    dbq_bind_int64(st, 2, (int64_t)time(NULL));
    bool returned = false;
    r = db_result_of(db_step_returning(st, revision, &returned));
    if (r == DB_OK && !returned)
        r = DB_NOT_FOUND;
    db_finish(st);
    return r;
}

/* The bytes project_id stores: its documents and its index Extensions. */
static enum db_result
project_bytes(struct dbc *w, int64_t project_id, int64_t *bytes)
{
    struct dbq *st = NULL;
    /* PostgreSQL: the deltas since the last read folded in first (migrations/postgres/0004) */
    enum db_result r = DB_OK;
    if (dbc_dialect(w) == DBQ_PG)
        r = exec_ids(w,
                     "UPDATE projects SET doc_bytes = doc_bytes + (SELECT coalesce(sum(delta), 0) "
                     "FROM project_bytes_delta WHERE project_id = ?1) WHERE id = ?1 AND EXISTS "
                     "(SELECT 1 FROM project_bytes_delta WHERE project_id = ?1)",
                     project_id, 0);
    if (r == DB_OK && dbc_dialect(w) == DBQ_PG)
        r = exec_ids(w, "DELETE FROM project_bytes_delta WHERE project_id = ?1", project_id, 0);
    if (r == DB_OK)
        r = prepare(w,
                    DB_SQL(w,
                           "SELECT doc_bytes + coalesce(length(CAST(extensions AS "
                           "BLOB)), 0) FROM projects WHERE id = ?1",
                           "SELECT doc_bytes + coalesce(octet_length(extensions), 0) "
                           "FROM projects WHERE id = ?1"),
                    &st);
    if (r != DB_OK)
        return r;
    dbq_bind_int64(st, 1, project_id);
    int rc = dbq_step(st);
    r = db_row_result(rc);
    if (r == DB_OK)
        *bytes = dbq_column_int64(st, 0);
    db_finish(st);
    return r;
}

/* After a write: DB_QUOTA when it grew the project (from before bytes) past the cap. A write
 * that shrinks a project over the cap (one made before the cap was lowered) goes through. */
static enum db_result
check_quota(struct db *db, struct dbc *w, int64_t project_id, int64_t before)
{
    int64_t cap = db_max_project_bytes(db), after = 0;
    if (cap <= 0)
        return DB_OK;
    enum db_result r = project_bytes(w, project_id, &after);
    if (r == DB_OK && after > cap && after > before)
        r = DB_QUOTA;
    return r;
}

/* ---- projects --------------------------------------------------------------------------- */

void
db_project_cleanup(struct db_project *p)
{
    free(p->title);
    memset(p, 0, sizeof *p);
}

#define PROJECT_COLUMNS "id, name, title, visibility, revision, created_at, updated_at"

static void
project_from_row(struct dbq *st, struct db_project *p)
{
    memset(p, 0, sizeof *p);
    p->id = dbq_column_int64(st, 0);
    copy_name(p->name, st, 1);
    p->title = dup_text(st, 2);
    p->is_private = strcmp((const char *)dbq_column_text(st, 3), "private") == 0;
    p->revision = dbq_column_int64(st, 4);
    p->created_at = dbq_column_int64(st, 5);
    p->updated_at = dbq_column_int64(st, 6);
}

static enum db_result
project_read(struct dbc *conn, const char *name, struct db_project *out, bool with_counts)
{
    struct dbq *st = NULL;
    enum db_result r =
        prepare(conn,
                DB_SQL(conn, "SELECT " PROJECT_COLUMNS " FROM projects WHERE name = ?1",
                       "SELECT " PROJECT_COLUMNS " FROM projects WHERE lower(name) = lower(?1)"),
                &st);
    if (r != DB_OK)
        return r;
    dbq_bind_text(st, 1, name, -1, SQLITE_STATIC);
    int rc = dbq_step(st);
    if (rc == SQLITE_ROW)
        project_from_row(st, out);
    r = db_row_result(rc);
    db_finish(st);
    if (r != DB_OK || !with_counts)
        return r;
    r = prepare(conn, "SELECT kind, count(*) FROM entities WHERE project_id = ?1 GROUP BY kind",
                &st);
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, out->id);
        while ((rc = dbq_step(st)) == SQLITE_ROW)
            out->counts[kind_of(dbq_column_text(st, 0))] = dbq_column_int64(st, 1);
        db_finish(st);
        r = rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
    }
    if (r != DB_OK) /* callers own *out only on DB_OK */
        db_project_cleanup(out);
    return r;
}

enum db_result
db_project_lookup(struct db *db, const char *name, struct db_project *out)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    r = project_read(c, name, out, false);
    db_reader_release(db, c);
    return r;
}

enum db_result
db_project_get(struct db *db, const char *name, struct db_project *out)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    /* one read transaction: the counts belong to the row read */
    r = db_exec(c, "BEGIN");
    if (r == DB_OK) {
        r = project_read(c, name, out, true);
        db_exec(c, "COMMIT");
    }
    db_reader_release(db, c);
    return r;
}

enum db_result
db_project_create(struct db *db, const char *name, const char *title, bool is_private,
                  struct db_project *out)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct dbq *st = NULL;
    r = prepare(w,
                "INSERT INTO projects (name, title, visibility, created_at, updated_at) "
                "VALUES (?1, ?2, ?3, ?4, ?4)",
                &st);
    if (r == DB_OK) {
        dbq_bind_text(st, 1, name, -1, SQLITE_STATIC);
        dbq_bind_text(st, 2, title ? title : "", -1, SQLITE_STATIC);
        dbq_bind_text(st, 3, is_private ? "private" : "public", -1, SQLITE_STATIC);
        dbq_bind_int64(st, 4, (int64_t)time(NULL));
        r = db_result_of(dbq_step(st));
        db_finish(st);
    }
    bool read = r == DB_OK && (r = project_read(w, name, out, false)) == DB_OK;
    r = db_write_end(db, w, r);
    if (r != DB_OK && read) /* the commit failed (a full disk): out is not the caller's */
        db_project_cleanup(out);
    return r;
}

/* Reads the project's id and revision inside a write, and checks if_revision. *p holds the row
 * (the caller cleans it up) only when DB_OK is returned; on a mismatch it is cleaned up here. */
static enum db_result
project_check(struct dbc *w, const char *name, int64_t if_revision, struct db_project *p)
{
    enum db_result r = project_read(w, name, p, false);
    if (r == DB_OK && if_revision > 0 && p->revision != if_revision) {
        db_project_cleanup(p);
        r = DB_PRECONDITION;
    }
    return r;
}

enum db_result
db_project_update(struct db *db, const char *name, int64_t if_revision, const char *title,
                  const bool *set_private, struct db_project *out)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct db_project cur;
    r = project_check(w, name, if_revision, &cur);
    if (r == DB_OK) {
        struct dbq *st = NULL;
        r = prepare(w,
                    "UPDATE projects SET title = coalesce(?2, title), visibility = coalesce(?3, "
                    "visibility), revision = revision + 1, updated_at = ?4 WHERE id = ?1",
                    &st);
        if (r == DB_OK) {
            dbq_bind_int64(st, 1, cur.id);
            if (title != NULL)
                dbq_bind_text(st, 2, title, -1, SQLITE_STATIC);
            if (set_private != NULL)
                dbq_bind_text(st, 3, *set_private ? "private" : "public", -1, SQLITE_STATIC);
            dbq_bind_int64(st, 4, (int64_t)time(NULL));
            r = db_result_of(dbq_step(st));
            db_finish(st);
        }
        if (r == DB_OK) /* visibility and title are search facts of its materials */
            r = db_search_project_changed(db, w, cur.id);
        db_project_cleanup(&cur);
    }
    bool read = r == DB_OK && (r = project_read(w, name, out, true)) == DB_OK;
    r = db_write_end(db, w, r);
    if (r != DB_OK && read) /* the commit failed (a full disk): out is not the caller's */
        db_project_cleanup(out);
    return r;
}

enum db_result
db_project_delete(struct db *db, const char *name, int64_t if_revision)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct db_project cur;
    r = project_check(w, name, if_revision, &cur);
    if (r == DB_OK) {
        /* references first: the deferred check on their targets then has nothing to see */
        r = exec_ids(w, "DELETE FROM refs WHERE project_id = ?1", cur.id, 0);
        if (r == DB_OK)
            r = db_search_forget(db, w, DB_REINDEX_PROJECT, cur.id);
        if (r == DB_OK)
            r = exec_ids(w, "DELETE FROM projects WHERE id = ?1", cur.id, 0);
        if (r == DB_OK) /* the change log has no foreign key: its triggers skip a project going */
            r = exec_ids(w, "DELETE FROM changes WHERE project_id = ?1", cur.id, 0);
        if (r == DB_OK && dbc_dialect(w) == DBQ_PG) /* nor the bytes' deltas (0004) */
            r = exec_ids(w, "DELETE FROM project_bytes_delta WHERE project_id = ?1", cur.id, 0);
        db_project_cleanup(&cur);
    }
    return db_write_end(db, w, r);
}

enum db_result
db_project_list(struct db *db, const char *after, size_t limit, bool all_private,
                int64_t also_private, db_project_fn *fn, void *arg, bool *more)
{
    enum db_result r;
    *more = false;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = prepare(c,
                DB_SQL(c,
                       "SELECT " PROJECT_COLUMNS " FROM projects WHERE (?1 IS NULL OR name > ?1) "
                       "AND (visibility = 'public' OR ?3 OR id = ?4) ORDER BY name LIMIT ?2",
                       "SELECT " PROJECT_COLUMNS " FROM projects WHERE (?1::text IS NULL OR "
                       "lower(name) > lower(?1) COLLATE \"C\") AND (visibility = 'public' OR "
                       "?3 <> 0 OR id = ?4) ORDER BY lower(name) COLLATE \"C\" LIMIT ?2"),
                &st);
    if (r == DB_OK) {
        if (after != NULL)
            dbq_bind_text(st, 1, after, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 2, (int64_t)limit + 1);
        dbq_bind_int(st, 3, all_private);
        dbq_bind_int64(st, 4, also_private);
        size_t n = 0;
        int rc;
        while ((rc = dbq_step(st)) == SQLITE_ROW) {
            if (n++ == limit) {
                *more = true;
                break;
            }
            struct db_project p;
            project_from_row(st, &p);
            fn(arg, &p);
            db_project_cleanup(&p);
        }
        r = rc == SQLITE_ROW || rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
        db_finish(st);
    }
    db_reader_release(db, c);
    return r;
}

/* ---- entities --------------------------------------------------------------------------- */

void
db_entity_cleanup(struct db_entity *e)
{
    free(e->doc);
    free(e->warnings);
    memset(e, 0, sizeof *e);
}

#define ENTITY_COLUMNS "id, kind, name, doc, warnings, revision, created_at, updated_at"

static void
entity_from_row(struct dbq *st, struct db_entity *e)
{
    memset(e, 0, sizeof *e);
    e->id = dbq_column_int64(st, 0);
    e->kind = kind_of(dbq_column_text(st, 1));
    copy_name(e->name, st, 2);
    e->doc = dup_text(st, 3);
    e->warnings = dup_text(st, 4);
    e->revision = dbq_column_int64(st, 5);
    e->created_at = dbq_column_int64(st, 6);
    e->updated_at = dbq_column_int64(st, 7);
}

static enum db_result
entity_read(struct dbc *conn, int64_t project_id, const char *name, struct db_entity *out)
{
    struct dbq *st = NULL;
    enum db_result r =
        prepare(conn,
                DB_SQL(conn,
                       "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                       "AND name = ?2 COLLATE NOCASE",
                       "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                       "AND lower(name) = lower(?2)"),
                &st);
    if (r != DB_OK)
        return r;
    dbq_bind_int64(st, 1, project_id);
    dbq_bind_text(st, 2, name, -1, SQLITE_STATIC);
    int rc = dbq_step(st);
    if (rc == SQLITE_ROW)
        entity_from_row(st, out);
    r = db_row_result(rc);
    db_finish(st);
    return r;
}

enum db_result
db_entity_get(struct db *db, int64_t project_id, const char *name, struct db_entity *out)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    r = entity_read(c, project_id, name, out);
    db_reader_release(db, c);
    return r;
}

/* Inserts the references of entity from_id, resolving each target by name. */
static enum db_result
insert_refs(struct dbc *w, int64_t project_id, int64_t from_id, const struct db_ref *refs, size_t n,
            struct db_conflict *conflict)
{
    struct dbq *find = NULL, *ins = NULL;
    enum db_result r = prepare(w,
                               DB_SQL(w,
                                      "SELECT id, kind FROM entities WHERE project_id = ?1 AND "
                                      "name = ?2 COLLATE NOCASE",
                                      "SELECT id, kind FROM entities WHERE project_id = ?1 AND "
                                      "lower(name) = lower(?2)"),
                               &find);
    if (r == DB_OK)
        r = prepare(
            w, "INSERT INTO refs (project_id, from_id, role, to_id) VALUES (?1, ?2, ?3, ?4)", &ins);
    for (size_t i = 0; r == DB_OK && i < n; i++) {
        dbq_reset(find);
        dbq_bind_int64(find, 1, project_id);
        dbq_bind_text(find, 2, refs[i].target, -1, SQLITE_STATIC);
        int rc = dbq_step(find);
        if (rc != SQLITE_ROW) {
            r = rc == SQLITE_DONE ? DB_DANGLING : db_result_of(rc);
        } else if (kind_of(dbq_column_text(find, 1)) != refs[i].kind) {
            r = DB_DANGLING;
            conflict->wrong_kind = true;
            conflict->found_kind = kind_of(dbq_column_text(find, 1));
        }
        if (r == DB_DANGLING) {
            conflict->role = refs[i].role;
            snprintf(conflict->name, sizeof conflict->name, "%s", refs[i].target);
            conflict->kind = refs[i].kind;
            break;
        }
        if (r != DB_OK)
            break;
        dbq_reset(ins);
        dbq_bind_int64(ins, 1, project_id);
        dbq_bind_int64(ins, 2, from_id);
        dbq_bind_text(ins, 3, refs[i].role, -1, SQLITE_STATIC);
        dbq_bind_int64(ins, 4, dbq_column_int64(find, 0));
        r = db_result_of(dbq_step(ins));
    }
    db_finish(find);
    db_finish(ins);
    return r;
}

/* Runs check on the entities related to entity id (see struct db_put_check), inside the
 * write: DB_REFUSED when fn refused any of them. */
static enum db_result
run_check(struct dbc *w, int64_t id, const struct db_put_check *check)
{
#define E_COLUMNS "e.id, e.kind, e.name, e.doc, e.warnings, e.revision, e.created_at, e.updated_at"
    struct dbq *st = NULL;
    enum db_result r = prepare(
        w,
        check->incoming ? DB_SQL(w,
                                 "SELECT " E_COLUMNS " FROM refs r JOIN entities e ON e.id = "
                                 "r.from_id WHERE r.to_id = ?1 AND r.role = ?2 "
                                 "ORDER BY e.name COLLATE NOCASE",
                                 "SELECT " E_COLUMNS " FROM refs r JOIN entities e ON e.id = "
                                 "r.from_id WHERE r.to_id = ?1 AND r.role = ?2 "
                                 "ORDER BY lower(e.name) COLLATE \"C\"")
                        : DB_SQL(w,
                                 "SELECT " E_COLUMNS " FROM refs r JOIN entities e ON e.id = "
                                 "r.to_id WHERE r.from_id = ?1 AND r.role = ?2 "
                                 "ORDER BY e.name COLLATE NOCASE",
                                 "SELECT " E_COLUMNS " FROM refs r JOIN entities e ON e.id = "
                                 "r.to_id WHERE r.from_id = ?1 AND r.role = ?2 "
                                 "ORDER BY lower(e.name) COLLATE \"C\""),
        &st);
#undef E_COLUMNS
    if (r != DB_OK)
        return r;
    dbq_bind_int64(st, 1, id);
    dbq_bind_text(st, 2, check->role, -1, SQLITE_STATIC);
    bool refused = false;
    int rc;
    while ((rc = dbq_step(st)) == SQLITE_ROW) {
        struct db_entity e;
        entity_from_row(st, &e);
        if (!check->fn(check->arg, &e))
            refused = true;
        db_entity_cleanup(&e);
    }
    db_finish(st);
    if (rc != SQLITE_DONE)
        return db_result_of(rc);
    return refused ? DB_REFUSED : DB_OK;
}

enum db_result
db_entity_put(struct db *db, int64_t project_id, enum db_kind kind, const char *name,
              const char *doc, const char *warnings, const struct db_ref *refs, size_t n_refs,
              int64_t if_revision, struct db_entity *out, bool *created,
              struct db_conflict *conflict)
{
    return db_entity_put_checked(db, project_id, kind, name, doc, warnings, refs, n_refs,
                                 if_revision, NULL, out, created, conflict);
}

enum db_result
db_entity_put_checked(struct db *db, int64_t project_id, enum db_kind kind, const char *name,
                      const char *doc, const char *warnings, const struct db_ref *refs,
                      size_t n_refs, int64_t if_revision, const struct db_put_check *check,
                      struct db_entity *out, bool *created, struct db_conflict *conflict)
{
    memset(conflict, 0, sizeof *conflict);
    *created = false;
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct db_entity cur;
    r = entity_read(w, project_id, name, &cur);
    bool exists = r == DB_OK;
    if (r == DB_NOT_FOUND)
        r = DB_OK;
    if (exists) {
        if (cur.kind != kind) {
            r = DB_CONFLICT;
            snprintf(conflict->name, sizeof conflict->name, "%s", cur.name);
            conflict->kind = cur.kind;
        } else if (if_revision < 0 || (if_revision > 0 && cur.revision != if_revision)) {
            r = DB_PRECONDITION;
        }
    } else if (r == DB_OK && if_revision > 0) {
        r = DB_PRECONDITION;
    }
    struct dbq *st = NULL;
    int64_t now = (int64_t)time(NULL), id = exists ? cur.id : 0, rev = 0, before = 0;
    if (r == DB_OK)
        r = project_bytes(w, project_id, &before);
    if (r == DB_OK)
        r = touch_project(w, project_id, &rev);
    if (r == DB_OK && exists) {
        r = prepare(w,
                    "UPDATE entities SET doc = ?2, warnings = ?3, revision = ?7, "
                    "updated_at = ?4 WHERE id = ?1",
                    &st);
        if (r == DB_OK)
            dbq_bind_int64(st, 1, id);
    } else if (r == DB_OK) {
        r = prepare(w,
                    "INSERT INTO entities (project_id, kind, name, doc, warnings, revision, "
                    "created_at, updated_at) VALUES (?1, ?5, ?6, ?2, ?3, ?7, ?4, ?4) RETURNING id",
                    &st);
        if (r == DB_OK) {
            dbq_bind_int64(st, 1, project_id);
            dbq_bind_text(st, 5, db_kind_name(kind), -1, SQLITE_STATIC);
            dbq_bind_text(st, 6, name, -1, SQLITE_STATIC);
        }
    }
    if (r == DB_OK) {
        dbq_bind_text(st, 2, doc, -1, SQLITE_STATIC);
        dbq_bind_text(st, 3, warnings ? warnings : "[]", -1, SQLITE_STATIC);
        dbq_bind_int64(st, 4, now);
        dbq_bind_int64(st, 7, rev);
        r = db_result_of(db_step_returning(st, exists ? NULL : &id, NULL));
    }
    db_finish(st);
    if (exists)
        db_entity_cleanup(&cur);
    if (r == DB_OK)
        r = exec_ids(w, "DELETE FROM refs WHERE from_id = ?1", id, 0);
    if (r == DB_OK)
        r = insert_refs(w, project_id, id, refs, n_refs, conflict);
    if (r == DB_OK)
        r = check_quota(db, w, project_id, before);
    /* the search facts of a material follow its document and its metamaterial's */
    if (r == DB_OK && (kind == DB_MATERIAL || kind == DB_METAMATERIAL))
        r = db_search_reindex(
            db, w, kind == DB_MATERIAL ? DB_REINDEX_MATERIAL : DB_REINDEX_METAMATERIAL, id);
    if (r == DB_OK && check != NULL)
        r = run_check(w, id, check);
    bool read = r == DB_OK && (r = entity_read(w, project_id, name, out)) == DB_OK;
    r = db_write_end(db, w, r);
    if (r != DB_OK && read) /* the commit failed (a full disk): out is not the caller's */
        db_entity_cleanup(out);
    *created = r == DB_OK && !exists;
    return r;
}

/* Lists who refers to entity id into conflict. Returns how many do. */
static enum db_result
referrers(struct dbc *w, int64_t id, struct db_conflict *conflict)
{
    struct dbq *st = NULL;
    enum db_result r =
        prepare(w,
                DB_SQL(w,
                       "SELECT e.name, e.kind, r.role, count(*) OVER () FROM refs r "
                       "JOIN entities e ON e.id = r.from_id WHERE r.to_id = ?1 "
                       "ORDER BY e.name COLLATE NOCASE, r.role LIMIT 16",
                       "SELECT e.name, e.kind, r.role, count(*) OVER () FROM refs r "
                       "JOIN entities e ON e.id = r.from_id WHERE r.to_id = ?1 "
                       "ORDER BY lower(e.name) COLLATE \"C\", r.role COLLATE \"C\" LIMIT 16"),
                &st);
    if (r != DB_OK)
        return r;
    dbq_bind_int64(st, 1, id);
    int rc;
    while ((rc = dbq_step(st)) == SQLITE_ROW) {
        size_t i = conflict->n_referrers++;
        copy_name(conflict->referrers[i].name, st, 0);
        conflict->referrers[i].kind = kind_of(dbq_column_text(st, 1));
        snprintf(conflict->referrers[i].role, sizeof conflict->referrers[i].role, "%s",
                 (const char *)dbq_column_text(st, 2));
        conflict->total_referrers = (size_t)dbq_column_int64(st, 3);
    }
    db_finish(st);
    return rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
}

enum db_result
db_entity_delete(struct db *db, int64_t project_id, enum db_kind kind, const char *name,
                 int64_t if_revision, struct db_conflict *conflict)
{
    memset(conflict, 0, sizeof *conflict);
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct db_entity cur;
    r = entity_read(w, project_id, name, &cur);
    if (r == DB_OK) {
        if (cur.kind != kind)
            r = DB_NOT_FOUND;
        else if (if_revision > 0 && cur.revision != if_revision)
            r = DB_PRECONDITION;
        if (r == DB_OK)
            r = referrers(w, cur.id, conflict);
        if (r == DB_OK && conflict->n_referrers > 0) {
            r = DB_CONFLICT;
            snprintf(conflict->name, sizeof conflict->name, "%s", cur.name);
            conflict->kind = cur.kind;
        }
        /* the revision first: the change log's tombstone takes it (0005_changes.sql) */
        if (r == DB_OK)
            r = touch_project(w, project_id, NULL);
        if (r == DB_OK && kind == DB_MATERIAL)
            r = db_search_forget(db, w, DB_REINDEX_MATERIAL, cur.id);
        if (r == DB_OK)
            r = exec_ids(w, "DELETE FROM entities WHERE id = ?1", cur.id, 0);
        db_entity_cleanup(&cur);
    }
    return db_write_end(db, w, r);
}

static enum db_result
each_entity(struct dbq *st, size_t limit, db_entity_fn *fn, void *arg, bool *more)
{
    size_t n = 0;
    int rc;
    while ((rc = dbq_step(st)) == SQLITE_ROW) {
        if (n++ == limit) {
            if (more != NULL)
                *more = true;
            return DB_OK;
        }
        struct db_entity e;
        entity_from_row(st, &e);
        fn(arg, &e);
        db_entity_cleanup(&e);
    }
    return rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
}

enum db_result
db_entity_list(struct db *db, int64_t project_id, enum db_kind kind, const char *after,
               const char *q, size_t limit, db_entity_fn *fn, void *arg, bool *more)
{
    *more = false;
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    /* two statements, as in db_entity_page: `name > ?3` must be a seek in entities_by_kind,
     * which `?3 IS NULL OR name > ?3` is not (every page would scan from the first name) */
    r = prepare(c,
                after != NULL
                    ? DB_SQL(c,
                             "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                             "AND kind = ?2 AND name > ?3 COLLATE NOCASE "
                             "AND (?4 IS NULL OR instr(lower(name), lower(?4)) > 0) "
                             "ORDER BY name COLLATE NOCASE LIMIT ?5",
                             "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                             "AND kind = ?2 AND lower(name) > lower(?3) COLLATE \"C\" "
                             "AND (?4::text IS NULL OR strpos(lower(name), lower(?4)) > 0) "
                             "ORDER BY lower(name) COLLATE \"C\" LIMIT ?5")
                    : DB_SQL(c,
                             "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                             "AND kind = ?2 "
                             "AND (?4 IS NULL OR instr(lower(name), lower(?4)) > 0) "
                             "ORDER BY name COLLATE NOCASE LIMIT ?5",
                             "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                             "AND kind = ?2 "
                             "AND (?4::text IS NULL OR strpos(lower(name), lower(?4)) > 0) "
                             "ORDER BY lower(name) COLLATE \"C\" LIMIT ?5"),
                &st);
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        dbq_bind_text(st, 2, db_kind_name(kind), -1, SQLITE_STATIC);
        if (after != NULL)
            dbq_bind_text(st, 3, after, -1, SQLITE_STATIC);
        if (q != NULL)
            dbq_bind_text(st, 4, q, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 5, (int64_t)limit + 1);
        r = each_entity(st, limit, fn, arg, more);
    }
    db_finish(st);
    db_reader_release(db, c);
    return r;
}

/* Inside a read transaction on c: the project's revision and, when extensions is not NULL,
 * its index Extensions (NULL when it has none; caller frees). */
static enum db_result
project_head(struct dbc *c, int64_t project_id, int64_t *revision, char **extensions)
{
    struct dbq *st = NULL;
    enum db_result r = prepare(c, "SELECT revision, extensions FROM projects WHERE id = ?1", &st);
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        r = db_row_result(dbq_step(st));
        if (r == DB_OK) {
            *revision = dbq_column_int64(st, 0);
            if (extensions != NULL && dbq_column_type(st, 1) != SQLITE_NULL &&
                (*extensions = dup_text(st, 1)) == NULL)
                r = DB_NOMEM;
        }
    }
    db_finish(st);
    return r;
}

enum db_result
db_entity_all(struct db *db, int64_t project_id, db_entity_fn *fn, void *arg,
              int64_t *project_revision, char **extensions)
{
    *extensions = NULL;
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_exec(c, "BEGIN");
    if (r == DB_OK)
        r = project_head(c, project_id, project_revision, extensions);
    if (r == DB_OK)
        r = prepare(c, "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1", &st);
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        r = each_entity(st, SIZE_MAX, fn, arg, NULL);
    }
    db_finish(st);
    if (!dbc_get_autocommit(c))
        db_exec(c, "COMMIT");
    db_reader_release(db, c);
    return r;
}

enum db_result
db_entity_page(struct db *db, int64_t project_id, enum db_kind kind, const char *after,
               size_t limit, db_entity_fn *fn, void *arg, bool *more, int64_t *project_revision,
               char **extensions)
{
    *more = false;
    if (extensions != NULL)
        *extensions = NULL;
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_exec(c, "BEGIN");
    if (r == DB_OK)
        r = project_head(c, project_id, project_revision, extensions);
    /* two statements, so that a page after a name is a seek in entities_by_kind, not a scan
     * from the first name (which made reading a project page by page quadratic) */
    if (r == DB_OK && limit > 0)
        r = prepare(c,
                    after != NULL
                        ? DB_SQL(c,
                                 "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                                 "AND kind = ?2 AND name > ?3 COLLATE NOCASE "
                                 "ORDER BY name COLLATE NOCASE LIMIT ?4",
                                 "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                                 "AND kind = ?2 AND lower(name) > lower(?3) COLLATE \"C\" "
                                 "ORDER BY lower(name) COLLATE \"C\" LIMIT ?4")
                        : DB_SQL(c,
                                 "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                                 "AND kind = ?2 ORDER BY name COLLATE NOCASE LIMIT ?4",
                                 "SELECT " ENTITY_COLUMNS " FROM entities WHERE project_id = ?1 "
                                 "AND kind = ?2 ORDER BY lower(name) COLLATE \"C\" LIMIT ?4"),
                    &st);
    if (r == DB_OK && limit > 0) {
        dbq_bind_int64(st, 1, project_id);
        dbq_bind_text(st, 2, db_kind_name(kind), -1, SQLITE_STATIC);
        if (after != NULL)
            dbq_bind_text(st, 3, after, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 4, (int64_t)limit + 1);
        r = each_entity(st, limit, fn, arg, more);
    }
    db_finish(st);
    if (!dbc_get_autocommit(c))
        db_exec(c, "COMMIT");
    db_reader_release(db, c);
    if (r != DB_OK && extensions != NULL) {
        free(*extensions);
        *extensions = NULL;
    }
    return r;
}

/* ---- whole-project replacement ------------------------------------------------------------ */

struct named {
    const char *name;
    int64_t id;
    enum db_kind kind;
    size_t item; /* index into items, or SIZE_MAX for an existing row */
    char *doc, *warnings;
    bool keep;
};

static int
named_cmp(const void *a, const void *b)
{
    return strcasecmp(((const struct named *)a)->name, ((const struct named *)b)->name);
}

static struct named *
named_find(struct named *arr, size_t n, const char *name)
{
    struct named key = {.name = name};
    return n > 0 ? bsearch(&key, arr, n, sizeof *arr, named_cmp) : NULL;
}

/* Loads (id, kind, name, doc, warnings) of every entity of the project, sorted by name. */
static enum db_result
load_existing(struct dbc *w, int64_t project_id, struct named **out, size_t *n_out, char ***names)
{
    *out = NULL;
    *n_out = 0;
    *names = NULL;
    struct dbq *st = NULL;
    enum db_result r = prepare(w,
                               "SELECT id, kind, name, doc, warnings FROM entities WHERE "
                               "project_id = ?1",
                               &st);
    if (r != DB_OK)
        return r;
    dbq_bind_int64(st, 1, project_id);
    size_t cap = 0, n = 0;
    struct named *arr = NULL;
    int rc;
    while ((rc = dbq_step(st)) == SQLITE_ROW) {
        if (n == cap) {
            cap = cap ? cap * 2 : 64;
            struct named *grown = realloc(arr, cap * sizeof *arr);
            char **gnames = realloc(*names, cap * sizeof **names);
            if (gnames != NULL)
                *names = gnames;
            if (grown == NULL || gnames == NULL) {
                free(grown ? grown : arr);
                arr = NULL;
                r = DB_NOMEM;
                break;
            }
            arr = grown;
        }
        (*names)[n] = dup_text(st, 2);
        arr[n] = (struct named){.name = (*names)[n],
                                .id = dbq_column_int64(st, 0),
                                .kind = kind_of(dbq_column_text(st, 1)),
                                .item = SIZE_MAX,
                                .doc = dup_text(st, 3),
                                .warnings = dup_text(st, 4)};
        n++;
    }
    db_finish(st);
    if (r == DB_OK && rc != SQLITE_DONE)
        r = db_result_of(rc);
    if (arr != NULL)
        qsort(arr, n, sizeof *arr, named_cmp);
    *out = arr;
    *n_out = arr ? n : 0;
    return r;
}

/* The project's revision, inside a write. */
static enum db_result
project_revision(struct dbc *w, int64_t project_id, int64_t *revision)
{
    struct dbq *st = NULL;
    enum db_result r = prepare(w, "SELECT revision FROM projects WHERE id = ?1", &st);
    if (r != DB_OK)
        return r;
    dbq_bind_int64(st, 1, project_id);
    int rc = dbq_step(st);
    if (rc == SQLITE_ROW)
        *revision = dbq_column_int64(st, 0);
    db_finish(st);
    return db_row_result(rc);
}

/*
 * PostgreSQL: an index replacement's rows go in statements of up to PG_ROWS rows each (a
 * statement a row was a round trip a row: most of a PUT of the index), made by db_prepare_rows().
 */
#define PG_ROWS 128

/* Writes n rows, PG_ROWS to a statement: head (?1, ...), (...) tail, bind() filling row `row`'s
 * cols values from ?(base + 1) on. */
typedef void pg_bind_fn(struct dbq *st, size_t row, int base, const void *arg);

static enum db_result
pg_batches(struct dbc *w, const char *head, int cols, size_t n, const char *tail, pg_bind_fn *bind,
           const void *arg)
{
    enum db_result r = DB_OK;
    for (size_t at = 0; r == DB_OK && at < n; at += PG_ROWS) {
        size_t m = n - at < PG_ROWS ? n - at : PG_ROWS;
        struct dbq *st = NULL;
        r = db_prepare_rows(w, head, cols, m, tail, &st);
        for (size_t i = 0; r == DB_OK && i < m; i++)
            bind(st, at + i, (int)(i * (size_t)cols), arg);
        if (r == DB_OK)
            r = db_result_of(dbq_step(st));
        db_finish(st);
    }
    return r;
}

/* The rows of the steps, for pg_batches(). */
struct pg_entity_rows {
    const struct db_index_item *items;
    const struct named *rows; /* fresh[] or old[] */
    const size_t *which;      /* indexes into rows */
    int64_t project_id, revision, now;
};

static void
bind_update(struct dbq *st, size_t row, int base, const void *arg)
{
    const struct pg_entity_rows *e = arg;
    const struct named *f = &e->rows[e->which[row]];
    const struct db_index_item *it = &e->items[f->item];
    dbq_bind_int64(st, base + 1, f->id);
    dbq_bind_text(st, base + 2, it->doc, -1, SQLITE_STATIC);
    dbq_bind_text(st, base + 3, it->warnings ? it->warnings : "[]", -1, SQLITE_STATIC);
    dbq_bind_int64(st, base + 4, e->revision);
    dbq_bind_int64(st, base + 5, e->now);
}

static void
bind_delete(struct dbq *st, size_t row, int base, const void *arg)
{
    const struct pg_entity_rows *e = arg;
    dbq_bind_int64(st, base + 1, e->rows[e->which[row]].id);
}

static void
bind_insert(struct dbq *st, size_t row, int base, const void *arg)
{
    const struct pg_entity_rows *e = arg;
    const struct named *f = &e->rows[e->which[row]];
    const struct db_index_item *it = &e->items[f->item];
    dbq_bind_int64(st, base + 1, f->id);
    dbq_bind_int64(st, base + 2, e->project_id);
    dbq_bind_text(st, base + 3, db_kind_name(it->kind), -1, SQLITE_STATIC);
    dbq_bind_text(st, base + 4, it->name, -1, SQLITE_STATIC);
    dbq_bind_text(st, base + 5, it->doc, -1, SQLITE_STATIC);
    dbq_bind_text(st, base + 6, it->warnings ? it->warnings : "[]", -1, SQLITE_STATIC);
    dbq_bind_int64(st, base + 7, e->revision);
    dbq_bind_int64(st, base + 8, e->now);
}

/* A reference to insert: from, role, to. */
struct pg_ref {
    int64_t project_id, from, to;
    const char *role;
};

static void
bind_ref(struct dbq *st, size_t row, int base, const void *arg)
{
    const struct pg_ref *x = (const struct pg_ref *)arg + row;
    dbq_bind_int64(st, base + 1, x->project_id);
    dbq_bind_int64(st, base + 2, x->from);
    dbq_bind_text(st, base + 3, x->role, -1, SQLITE_STATIC);
    dbq_bind_int64(st, base + 4, x->to);
}

/* n ids of entities to come, from the identity's sequence, in one round trip. */
static enum db_result
pg_new_ids(struct dbc *w, struct named *rows, const size_t *which, size_t n)
{
    struct dbq *st = NULL;
    enum db_result r = prepare(w,
                               "SELECT nextval(pg_get_serial_sequence('entities', 'id')) "
                               "FROM generate_series(1, ?1)",
                               &st);
    if (r == DB_OK)
        dbq_bind_int64(st, 1, (int64_t)n);
    size_t got = 0;
    int rc = SQLITE_DONE;
    while (r == DB_OK && got < n && (rc = dbq_step(st)) == SQLITE_ROW)
        rows[which[got++]].id = dbq_column_int64(st, 0);
    if (r == DB_OK && got < n)
        r = rc == SQLITE_ROW || rc == SQLITE_DONE ? DB_ERROR : db_result_of(rc);
    db_finish(st);
    return r;
}

enum db_result
db_index_replace_in(struct db *db, struct dbc *w, int64_t project_id, int64_t if_revision,
                    const char *extensions, const struct db_index_item *items, size_t n_items,
                    struct db_conflict *conflict, int64_t *new_revision,
                    struct db_index_changes *changes)
{
    memset(conflict, 0, sizeof *conflict);
    struct db_index_changes ch = {0};
    enum db_result r = DB_OK;
    struct named *old = NULL, *fresh = calloc(n_items ? n_items : 1, sizeof *fresh);
    size_t n_old = 0;
    char **old_names = NULL;
    struct dbq *upd = NULL, *ins = NULL, *del = NULL, *ref = NULL;
    /* PostgreSQL: the rows of steps 1-4 are collected and written in batches (pg_batches) */
    bool pg = dbc_dialect(w) == DBQ_PG;
    size_t *which = NULL; /* rows of fresh[] (steps 1, 3) or of old[] (step 2) */
    size_t n_which = 0;
    if (fresh == NULL)
        r = DB_NOMEM;
    if (r == DB_OK)
        r = load_existing(w, project_id, &old, &n_old, &old_names);
    if (r == DB_OK && pg) {
        which = calloc((n_items > n_old ? n_items : n_old) + 1, sizeof *which);
        if (which == NULL)
            r = DB_NOMEM;
    }
    if (r == DB_OK)
        r = exec_ids(w, "DELETE FROM refs WHERE project_id = ?1", project_id, 0);
    if (r == DB_OK)
        r = prepare(w,
                    "UPDATE entities SET doc = ?2, warnings = ?3, revision = ?5, "
                    "updated_at = ?4 WHERE id = ?1",
                    &upd);
    if (r == DB_OK)
        r = prepare(w,
                    "INSERT INTO entities (project_id, kind, name, doc, warnings, revision, "
                    "created_at, updated_at) VALUES (?1, ?2, ?3, ?4, ?5, ?7, ?6, ?6) RETURNING id",
                    &ins);
    if (r == DB_OK)
        r = prepare(w, "DELETE FROM entities WHERE id = ?1", &del);
    if (r == DB_OK)
        r = prepare(
            w, "INSERT INTO refs (project_id, from_id, role, to_id) VALUES (?1, ?2, ?3, ?4)", &ref);
    int64_t now = (int64_t)time(NULL), rev = 0, before = 0;
    if (r == DB_OK)
        r = project_bytes(w, project_id, &before);
    if (r == DB_OK && if_revision > 0) {
        r = project_revision(w, project_id, &rev);
        if (r == DB_OK && rev != if_revision)
            r = DB_PRECONDITION;
    }
    if (r == DB_OK)
        r = touch_project(w, project_id, &rev);
    *new_revision = rev;
    if (r == DB_OK) {
        struct dbq *st = NULL;
        r = prepare(w,
                    DB_SQL(w, "SELECT extensions IS ?2 FROM projects WHERE id = ?1",
                           "SELECT extensions IS NOT DISTINCT FROM ?2 FROM projects WHERE id = ?1"),
                    &st);
        if (r == DB_OK) {
            dbq_bind_int64(st, 1, project_id);
            if (extensions != NULL)
                dbq_bind_text(st, 2, extensions, -1, SQLITE_STATIC);
            int rc = dbq_step(st);
            r = db_row_result(rc);
            ch.extensions_changed = r == DB_OK && dbq_column_int(st, 0) == 0;
        }
        db_finish(st);
    }
    if (r == DB_OK) {
        struct dbq *st = NULL;
        r = prepare(w, "UPDATE projects SET extensions = ?2 WHERE id = ?1", &st);
        if (r == DB_OK) {
            dbq_bind_int64(st, 1, project_id);
            if (extensions != NULL)
                dbq_bind_text(st, 2, extensions, -1, SQLITE_STATIC);
            r = db_result_of(dbq_step(st));
        }
        db_finish(st);
    }

    /* 1. entities kept (same name and kind) are updated where their document changed */
    for (size_t i = 0; r == DB_OK && i < n_items; i++) {
        const struct db_index_item *it = &items[i];
        fresh[i] = (struct named){.name = it->name, .kind = it->kind, .item = i};
        struct named *o = named_find(old, n_old, it->name);
        if (o == NULL || o->kind != it->kind)
            continue;
        if (o->keep) { /* two items with one name: the caller's validation missed it */
            r = DB_CONFLICT;
            snprintf(conflict->name, sizeof conflict->name, "%s", it->name);
            conflict->kind = it->kind;
            break;
        }
        o->keep = true;
        fresh[i].id = o->id;
        const char *warn = it->warnings ? it->warnings : "[]";
        if (strcmp(o->doc, it->doc) == 0 && strcmp(o->warnings, warn) == 0) {
            ch.unchanged++;
            continue;
        }
        ch.updated++;
        if (pg) {
            which[n_which++] = i;
            continue;
        }
        dbq_reset(upd);
        dbq_bind_int64(upd, 1, o->id);
        dbq_bind_text(upd, 2, it->doc, -1, SQLITE_STATIC);
        dbq_bind_text(upd, 3, warn, -1, SQLITE_STATIC);
        dbq_bind_int64(upd, 4, now);
        dbq_bind_int64(upd, 5, rev);
        r = db_result_of(dbq_step(upd));
    }
    struct pg_entity_rows rows = {
        .items = items, .which = which, .project_id = project_id, .revision = rev, .now = now};
    if (r == DB_OK && pg && n_which > 0) {
        rows.rows = fresh;
        r = pg_batches(w,
                       "UPDATE entities AS e SET doc = v.doc, warnings = v.warnings, revision = "
                       "v.revision, updated_at = v.at FROM (VALUES ",
                       5, n_which, ") AS v (id, doc, warnings, revision, at) WHERE e.id = v.id",
                       bind_update, &rows);
    }
    n_which = 0;
    /* 2. entities not kept go (their images with them) */
    for (size_t i = 0; r == DB_OK && i < n_old; i++) {
        if (old[i].keep)
            continue;
        ch.deleted++;
        if (pg) { /* the words go with the material (a foreign key there) */
            which[n_which++] = i;
            continue;
        }
        if (old[i].kind == DB_MATERIAL &&
            (r = db_search_forget(db, w, DB_REINDEX_MATERIAL, old[i].id)) != DB_OK)
            break;
        dbq_reset(del);
        dbq_bind_int64(del, 1, old[i].id);
        r = db_result_of(dbq_step(del));
    }
    if (r == DB_OK && pg && n_which > 0) {
        rows.rows = old;
        r = pg_batches(w, "DELETE FROM entities WHERE id IN (VALUES ", 1, n_which, ")", bind_delete,
                       &rows);
    }
    n_which = 0;
    /* 3. new entities */
    for (size_t i = 0; r == DB_OK && i < n_items; i++) {
        if (fresh[i].id != 0)
            continue;
        const struct db_index_item *it = &items[i];
        ch.created++;
        if (pg) {
            which[n_which++] = i;
            continue;
        }
        dbq_reset(ins);
        dbq_bind_int64(ins, 1, project_id);
        dbq_bind_text(ins, 2, db_kind_name(it->kind), -1, SQLITE_STATIC);
        dbq_bind_text(ins, 3, it->name, -1, SQLITE_STATIC);
        dbq_bind_text(ins, 4, it->doc, -1, SQLITE_STATIC);
        dbq_bind_text(ins, 5, it->warnings ? it->warnings : "[]", -1, SQLITE_STATIC);
        dbq_bind_int64(ins, 6, now);
        dbq_bind_int64(ins, 7, rev);
        r = db_result_of(db_step_returning(ins, &fresh[i].id, NULL));
        if (r == DB_CONFLICT) {
            snprintf(conflict->name, sizeof conflict->name, "%s", it->name);
            conflict->kind = it->kind;
        }
    }
    if (r == DB_OK && pg && n_which > 0) {
        rows.rows = fresh;
        r = pg_new_ids(w, fresh, which, n_which);
        if (r == DB_OK)
            r = pg_batches(w,
                           "INSERT INTO entities (id, project_id, kind, name, doc, warnings, "
                           "revision, created_at, updated_at) SELECT id, p, k, n, d, w, r, t, t "
                           "FROM (VALUES ",
                           8, n_which, ") AS v (id, p, k, n, d, w, r, t)", bind_insert, &rows);
        if (r == DB_CONFLICT) { /* the caller found no two items of one name: unexpected */
            const struct db_index_item *it = &items[fresh[which[0]].item];
            snprintf(conflict->name, sizeof conflict->name, "%s", it->name);
            conflict->kind = it->kind;
        }
    }
    /* 4. every reference, resolved against the new set */
    struct pg_ref *refs = NULL;
    size_t n_refs = 0;
    if (r == DB_OK && pg) {
        size_t total = 0;
        for (size_t i = 0; i < n_items; i++)
            total += items[i].n_refs;
        refs = calloc(total + 1, sizeof *refs);
        if (refs == NULL)
            r = DB_NOMEM;
    }
    if (r == DB_OK)
        qsort(fresh, n_items, sizeof *fresh, named_cmp);
    for (size_t i = 0; r == DB_OK && i < n_items; i++) {
        const struct db_index_item *it = &items[fresh[i].item];
        for (size_t k = 0; r == DB_OK && k < it->n_refs; k++) {
            const struct named *t = named_find(fresh, n_items, it->refs[k].target);
            if (t == NULL || t->kind != it->refs[k].kind) {
                r = DB_DANGLING;
                conflict->role = it->refs[k].role;
                snprintf(conflict->name, sizeof conflict->name, "%s", it->refs[k].target);
                conflict->kind = it->refs[k].kind;
                conflict->wrong_kind = t != NULL;
                conflict->found_kind = t ? t->kind : it->refs[k].kind;
                break;
            }
            if (pg) {
                refs[n_refs++] = (struct pg_ref){.project_id = project_id,
                                                 .from = fresh[i].id,
                                                 .to = t->id,
                                                 .role = it->refs[k].role};
                continue;
            }
            dbq_reset(ref);
            dbq_bind_int64(ref, 1, project_id);
            dbq_bind_int64(ref, 2, fresh[i].id);
            dbq_bind_text(ref, 3, it->refs[k].role, -1, SQLITE_STATIC);
            dbq_bind_int64(ref, 4, t->id);
            r = db_result_of(dbq_step(ref));
        }
    }
    if (r == DB_OK && n_refs > 0)
        r = pg_batches(w, "INSERT INTO refs (project_id, from_id, role, to_id) VALUES ", 4, n_refs,
                       "", bind_ref, refs);
    free(refs);
    free(which);
    if (r == DB_OK)
        r = check_quota(db, w, project_id, before);
    if (r == DB_OK)
        r = db_search_reindex(db, w, DB_REINDEX_PROJECT, project_id);
    db_finish(upd);
    db_finish(ins);
    db_finish(del);
    db_finish(ref);
    for (size_t i = 0; i < n_old; i++) {
        free(old[i].doc);
        free(old[i].warnings);
        free(old_names[i]);
    }
    free(old);
    free(old_names);
    free(fresh);
    if (changes != NULL)
        *changes = ch;
    return r;
}

enum db_result
db_index_replace(struct db *db, int64_t project_id, int64_t if_revision, const char *extensions,
                 const struct db_index_item *items, size_t n_items, struct db_conflict *conflict,
                 int64_t *new_revision)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL) {
        memset(conflict, 0, sizeof *conflict);
        return r;
    }
    r = db_index_replace_in(db, w, project_id, if_revision, extensions, items, n_items, conflict,
                            new_revision, NULL);
    return db_write_end(db, w, r);
}
