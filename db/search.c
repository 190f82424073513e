/* The search index of materials; see db_search.h. */
#include "db_internal.h"
#include "db_search.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const num_columns[DB_TAX_NUM] = {"rou", "bri", "con", "fre", "ref"};

/* Statements that use the full-text table are prepared and finalized here, not kept on the
 * connection (db_prepare): FTS5 prepares statements of its own on the connection, which it
 * finalizes when its table is disconnected; as long as a kept statement holds the table, a
 * closing connection (db_conn_close, which finalizes whatever is left) would free them twice.
 * PostgreSQL has no such table: there they are kept like any other, and not prepared again for
 * every write (a round trip and a plan each). Ended with fts_finish(). */
static int
fts_prepare(struct dbc *conn, const char *sql, struct dbq **st)
{
    *st = NULL;
    if (dbc_dialect(conn) == DBQ_PG)
        return db_prepare(conn, sql, st);
    return dbq_prepare_v2(conn, sql, -1, st, NULL);
}

static void
fts_finish(struct dbq *st)
{
    if (st != NULL && dbc_dialect(st->conn) == DBQ_PG)
        db_finish(st);
    else
        dbq_finalize(st);
}

static void
bind_text_or_null(struct dbq *st, int i, const char *s)
{
    if (s != NULL && s[0] != '\0')
        dbq_bind_text(st, i, s, -1, SQLITE_TRANSIENT);
    else
        dbq_bind_null(st, i);
}

/* Writes the facts of material id (project project_id, visibility public) and its words. */
struct words_stmts {
    struct dbq *del, *ins; /* fts_prepare()d */
};

#define FACTS_INSERT                                                                               \
    "INSERT INTO material_facts (entity_id, project_id, public, class, mat, coa, rou, bri, con, "  \
    "fre, ref, profile, maps, thumbnail) VALUES "
#define FACTS_UPSERT                                                                               \
    " ON CONFLICT (entity_id) DO UPDATE SET project_id = excluded.project_id, public = "           \
    "excluded.public, class = excluded.class, mat = excluded.mat, coa = excluded.coa, rou = "      \
    "excluded.rou, bri = excluded.bri, con = excluded.con, fre = excluded.fre, ref = "             \
    "excluded.ref, profile = excluded.profile, maps = excluded.maps, thumbnail = "                 \
    "excluded.thumbnail"
#define FACTS_COLUMNS 14

/* Binds a facts row (FACTS_COLUMNS values) from ?(base + 1) on; an unknown number stays NULL. */
static void
bind_facts(struct dbq *st, int base, int64_t id, int64_t project_id, bool public,
           const struct db_search_facts *f)
{
    dbq_bind_int64(st, base + 1, id);
    dbq_bind_int64(st, base + 2, project_id);
    dbq_bind_int(st, base + 3, public);
    bind_text_or_null(st, base + 4, f->cls);
    bind_text_or_null(st, base + 5, f->mat);
    bind_text_or_null(st, base + 6, f->coa);
    for (int k = 0; k < DB_TAX_NUM; k++)
        if (!isnan(f->num[k]))
            dbq_bind_double(st, base + 7 + k, f->num[k]);
    bind_text_or_null(st, base + 12, f->profile[0] ? f->profile : "phong");
    dbq_bind_int64(st, base + 13, (int64_t)f->maps);
    bind_text_or_null(st, base + 14, f->thumbnail);
}

static enum db_result
facts_write(struct dbc *w, const struct words_stmts *ws, int64_t id, int64_t project_id,
            bool public, const char *project_words, const struct db_search_facts *f)
{
    struct dbq *st = NULL;
    enum db_result r = db_result_of(db_prepare(
        w,
        FACTS_INSERT "(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14)" FACTS_UPSERT,
        &st));
    if (r == DB_OK) {
        bind_facts(st, 0, id, project_id, public, f);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    if (r == DB_OK) {
        dbq_reset(ws->del);
        dbq_bind_int64(ws->del, 1, id);
        r = db_result_of(dbq_step(ws->del));
    }
    if (r == DB_OK) {
        dbq_reset(ws->ins);
        dbq_bind_int64(ws->ins, 1, id);
        dbq_bind_text(ws->ins, 2, f->words, -1, SQLITE_STATIC);
        dbq_bind_text(ws->ins, 3, project_words, -1, SQLITE_STATIC);
        r = db_result_of(dbq_step(ws->ins));
    }
    return r;
}

/* The materials to index (where: a condition on m, ?1 its value) with what their facts need. */
#define REINDEX_SELECT                                                                             \
    "SELECT m.id, m.name, m.doc, mm.doc, m.project_id, "                                           \
    "CASE WHEN p.visibility = 'public' THEN 1 ELSE 0 END, "                                        \
    "p.name || ' ' || p.title FROM entities m JOIN projects p ON p.id = m.project_id "             \
    "LEFT JOIN refs r ON r.from_id = m.id AND r.role = 'Metamaterial' "                            \
    "LEFT JOIN entities mm ON mm.id = r.to_id WHERE m.kind = 'material' AND "

/* PostgreSQL's reindex: a page of materials at a time (its statements fetch their whole result,
 * and a project's documents may be large), each page's facts and words written by one
 * statement each. A statement per material, as on SQLite, cost a round trip each: three per
 * material of a project replaced by its index. */
#define PG_PAGE 128

struct pg_page {
    size_t n;
    int64_t id[PG_PAGE], project_id[PG_PAGE];
    bool public[PG_PAGE];
    char *project_words[PG_PAGE];
    struct db_search_facts f[PG_PAGE];
};

static enum db_result
pg_page_write(struct dbc *w, struct pg_page *pg)
{
    struct dbq *st = NULL;
    enum db_result r = db_prepare_rows(w, FACTS_INSERT, FACTS_COLUMNS, pg->n, FACTS_UPSERT, &st);
    for (size_t i = 0; r == DB_OK && i < pg->n; i++)
        bind_facts(st, (int)(i * FACTS_COLUMNS), pg->id[i], pg->project_id[i], pg->public[i],
                   &pg -> f[i]);
    if (r == DB_OK)
        r = db_result_of(dbq_step(st));
    db_finish(st);
    if (r == DB_OK)
        r = db_prepare_rows(w, "INSERT INTO material_words (entity_id, words, project) VALUES ", 3,
                            pg->n,
                            " ON CONFLICT (entity_id) DO UPDATE SET words = excluded.words, "
                            "project = excluded.project",
                            &st);
    for (size_t i = 0; r == DB_OK && i < pg->n; i++) {
        dbq_bind_int64(st, (int)(3 * i + 1), pg->id[i]);
        dbq_bind_text(st, (int)(3 * i + 2), pg->f[i].words, -1, SQLITE_STATIC);
        dbq_bind_text(st, (int)(3 * i + 3), pg->project_words[i], -1, SQLITE_STATIC);
    }
    if (r == DB_OK)
        r = db_result_of(dbq_step(st));
    db_finish(st);
    return r;
}

static enum db_result
pg_reindex(struct dbc *w, db_search_facts_fn *fn, const char *where, int64_t id)
{
    char sql[900];
    snprintf(sql, sizeof sql,
             REINDEX_SELECT "%s "
                            "AND m.id > ?2 ORDER BY m.id LIMIT %d",
             where, PG_PAGE);
    struct pg_page *pg = calloc(1, sizeof *pg);
    if (pg == NULL)
        return DB_NOMEM;
    enum db_result r = DB_OK;
    int64_t after = 0;
    do {
        struct dbq *st = NULL;
        r = db_result_of(db_prepare(w, sql, &st));
        int rc = SQLITE_DONE;
        if (r == DB_OK) {
            dbq_bind_int64(st, 1, id);
            dbq_bind_int64(st, 2, after);
        }
        while (r == DB_OK && (rc = dbq_step(st)) == SQLITE_ROW) {
            size_t i = pg->n;
            struct db_search_facts *f = &pg->f[i];
            memset(f, 0, sizeof *f);
            for (int k = 0; k < DB_TAX_NUM; k++)
                f->num[k] = NAN;
            pg->id[i] = after = dbq_column_int64(st, 0);
            pg->project_id[i] = dbq_column_int64(st, 4);
            pg->public[i] = dbq_column_int(st, 5) != 0;
            pg->project_words[i] = strdup((const char *)dbq_column_text(st, 6));
            pg->n++;
            if (pg->project_words[i] == NULL ||
                !fn((const char *)dbq_column_text(st, 1), (const char *)dbq_column_text(st, 2),
                    (const char *)dbq_column_text(st, 3), f))
                r = DB_NOMEM;
        }
        if (r == DB_OK && rc != SQLITE_DONE)
            r = db_result_of(rc);
        db_finish(st);
        size_t got = pg->n;
        if (r == DB_OK && got > 0)
            r = pg_page_write(w, pg);
        for (size_t i = 0; i < got; i++)
            free(pg->project_words[i]);
        pg->n = 0;
        if (got < PG_PAGE)
            break;
    } while (r == DB_OK);
    free(pg);
    return r;
}

enum db_result
db_search_reindex(struct db *db, struct dbc *w, enum db_reindex scope, int64_t id)
{
    db_search_facts_fn *fn = db_search_facts_of(db);
    if (!db_search_ready(db))
        return DB_OK;
    static const char *const where[] = {
        [DB_REINDEX_MATERIAL] = "m.id = ?1",
        [DB_REINDEX_METAMATERIAL] = "m.id IN (SELECT from_id FROM refs WHERE to_id = ?1 AND "
                                    "role = 'Metamaterial')",
        [DB_REINDEX_PROJECT] = "m.project_id = ?1",
        [DB_REINDEX_MISSING] = "?1 = 0 AND m.id NOT IN (SELECT entity_id FROM material_facts)",
    };
    char sql[800];
    snprintf(sql, sizeof sql, REINDEX_SELECT "%s", where[scope]);
    if (fn == NULL) {
        /* no way to compute them: drop what may be stale, so that a server with the function
         * recomputes it when it opens the database (DB_REINDEX_MISSING) */
        if (scope == DB_REINDEX_MISSING)
            return DB_OK;
        snprintf(sql, sizeof sql,
                 "DELETE FROM material_facts WHERE entity_id IN (SELECT m.id FROM entities m "
                 "WHERE m.kind = 'material' AND %s)",
                 where[scope]);
        struct dbq *st = NULL;
        enum db_result r = db_result_of(db_prepare(w, sql, &st));
        if (r == DB_OK) {
            dbq_bind_int64(st, 1, id);
            r = db_result_of(dbq_step(st));
        }
        db_finish(st);
        return r;
    }
    if (dbc_dialect(w) == DBQ_PG)
        return pg_reindex(w, fn, where[scope], id);
    struct dbq *st = NULL;
    struct words_stmts ws = {0};
    enum db_result r = db_result_of(db_prepare(w, sql, &st));
    if (r == DB_OK)
        r = db_result_of(fts_prepare(w,
                                     DB_SQL(w, "DELETE FROM material_words WHERE rowid = ?1",
                                            "DELETE FROM material_words WHERE entity_id = ?1"),
                                     &ws.del));
    if (r == DB_OK)
        r = db_result_of(fts_prepare(
            w,
            DB_SQL(w, "INSERT INTO material_words (rowid, words, project) VALUES (?1, ?2, ?3)",
                   "INSERT INTO material_words (entity_id, words, project) VALUES (?1, ?2, ?3)"),
            &ws.ins));
    if (r != DB_OK) {
        db_finish(st);
        fts_finish(ws.del);
        fts_finish(ws.ins);
        return r;
    }
    dbq_bind_int64(st, 1, id);
    int rc = SQLITE_DONE;
    while (r == DB_OK && (rc = dbq_step(st)) == SQLITE_ROW) {
        struct db_search_facts f;
        memset(&f, 0, sizeof f);
        for (int k = 0; k < DB_TAX_NUM; k++)
            f.num[k] = NAN;
        const char *meta = (const char *)dbq_column_text(st, 3);
        if (!fn((const char *)dbq_column_text(st, 1), (const char *)dbq_column_text(st, 2), meta,
                &f)) {
            r = DB_NOMEM;
            break;
        }
        r = facts_write(w, &ws, dbq_column_int64(st, 0), dbq_column_int64(st, 4),
                        dbq_column_int(st, 5) != 0, (const char *)dbq_column_text(st, 6), &f);
    }
    if (r == DB_OK && rc != SQLITE_DONE)
        r = db_result_of(rc);
    db_finish(st);
    fts_finish(ws.del);
    fts_finish(ws.ins);
    return r;
}

enum db_result
db_search_forget(struct db *db, struct dbc *w, enum db_reindex scope, int64_t id)
{
    if (!db_search_ready(db))
        return DB_OK;
    struct dbq *st = NULL;
    enum db_result r = db_result_of(fts_prepare(
        w,
        scope == DB_REINDEX_PROJECT
            ? DB_SQL(w,
                     "DELETE FROM material_words WHERE rowid IN (SELECT entity_id FROM "
                     "material_facts WHERE project_id = ?1)",
                     "DELETE FROM material_words WHERE entity_id IN (SELECT entity_id FROM "
                     "material_facts WHERE project_id = ?1)")
            : DB_SQL(w, "DELETE FROM material_words WHERE rowid = ?1",
                     "DELETE FROM material_words WHERE entity_id = ?1"),
        &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, id);
        r = db_result_of(dbq_step(st));
    }
    fts_finish(st);
    return r;
}

enum db_result
db_search_project_changed(struct db *db, struct dbc *w, int64_t project_id)
{
    if (!db_search_ready(db))
        return DB_OK;
    struct dbq *st = NULL;
    enum db_result r = db_result_of(db_prepare(
        w,
        "UPDATE material_facts SET public = (SELECT CASE WHEN visibility = 'public' THEN 1 ELSE 0 "
        "END FROM projects WHERE id = ?1) WHERE project_id = ?1",
        &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    st = NULL;
    if (r == DB_OK)
        r = db_result_of(fts_prepare(
            w,
            DB_SQL(w,
                   "UPDATE material_words SET project = (SELECT name || ' ' || title FROM "
                   "projects WHERE id = ?1) WHERE rowid IN (SELECT entity_id FROM material_facts "
                   "WHERE project_id = ?1)",
                   "UPDATE material_words SET project = (SELECT name || ' ' || title FROM "
                   "projects WHERE id = ?1) WHERE entity_id IN (SELECT entity_id FROM "
                   "material_facts WHERE project_id = ?1)"),
            &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        r = db_result_of(dbq_step(st));
    }
    fts_finish(st);
    return r;
}

/* The FTS5 expression the API builds ("oak" "nat"*: quoted words, a prefix starred) as a
 * PostgreSQL tsquery of the same meaning ('oak' & 'nat':*), for to_tsquery() with the words'
 * configuration (which folds case and diacritics as FTS5's tokenizer does). False for anything
 * else, or when out is too small. */
static bool
fts_to_tsquery(const char *match, char *out, size_t n)
{
    size_t o = 0;
    for (const char *p = match; *p != '\0';) {
        if (*p == ' ') {
            p++;
            continue;
        }
        if (*p != '"')
            return false;
        const char *end = strchr(p + 1, '"');
        if (end == NULL || end == p + 1 || memchr(p + 1, '\'', (size_t)(end - p - 1)) != NULL)
            return false;
        bool prefix = end[1] == '*';
        int len = snprintf(out + o, n - o, "%s'%.*s'%s", o > 0 ? " & " : "", (int)(end - p - 1),
                           p + 1, prefix ? ":*" : "");
        if (len < 0 || (size_t)len >= n - o)
            return false;
        o += (size_t)len;
        p = end + 1 + prefix;
    }
    return o > 0;
}

#define HIT_COLUMNS                                                                                \
    "f.entity_id, p.name, e.name, f.class, f.mat, f.coa, f.profile, f.thumbnail, f.rou, f.bri, "   \
    "f.con, f.fre, f.ref, f.maps, e.revision"

static const char *
col_text(struct dbq *st, int i)
{
    const unsigned char *t = dbq_column_text(st, i);
    return t ? (const char *)t : "";
}

enum db_result
db_search(struct db *db, const struct db_search_query *q, size_t limit, db_search_fn *fn, void *arg,
          bool *more)
{
    *more = false;
    /* With words, the full-text index drives (its rows come in rowid order, and a rowid bound
     * and LIMIT stop it early); without, the facts table in id order, through a facet index
     * where one fits. Every value is bound; the text only says which filters apply. */
    char sql[2048];
    size_t n = 0;
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    bool pg = dbc_dialect(c) == DBQ_PG;
    char tsquery[4096]; /* two and a half times the expression at most */
    if (pg && q->match != NULL && !fts_to_tsquery(q->match, tsquery, sizeof tsquery)) {
        db_reader_release(db, c);
        return DB_REFUSED;
    }
#define ADD(...) n += (size_t)snprintf(sql + n, n < sizeof sql ? sizeof sql - n : 0, __VA_ARGS__)
    if (q->match != NULL && pg) /* the words' GIN index finds the ids, sorted after */
        ADD("SELECT " HIT_COLUMNS " FROM material_words w JOIN material_facts f "
            "ON f.entity_id = w.entity_id JOIN entities e ON e.id = f.entity_id JOIN projects p "
            "ON p.id = f.project_id WHERE w.tsv @@ to_tsquery('idmat_words', ?1) "
            "AND w.entity_id > ?2");
    else if (q->match != NULL)
        ADD("SELECT " HIT_COLUMNS " FROM material_words w CROSS JOIN material_facts f "
            "ON f.entity_id = w.rowid JOIN entities e ON e.id = f.entity_id JOIN projects p ON "
            "p.id = f.project_id WHERE material_words MATCH ?1 AND w.rowid > ?2");
    else
        ADD("SELECT " HIT_COLUMNS " FROM material_facts f JOIN entities e ON e.id = f.entity_id "
            "JOIN projects p ON p.id = f.project_id WHERE f.entity_id > ?2");
    ADD(" AND (f.public <> 0 OR ?3 <> 0 OR f.project_id = ?4)");
    if (q->project_id != 0)
        ADD(" AND f.project_id = ?5");
    if (q->cls != NULL)
        ADD(" AND f.class = ?6");
    if (q->mat != NULL)
        ADD(" AND f.mat = ?7");
    if (q->coa != NULL)
        ADD(" AND f.coa = ?8");
    if (q->profile != NULL)
        ADD(" AND f.profile = ?9");
    if (q->maps != 0)
        ADD(" AND (f.maps & ?10) = ?10");
    for (int k = 0; k < DB_TAX_NUM; k++) {
        if (!isnan(q->min[k]))
            ADD(" AND f.%s >= ?%d", num_columns[k], 20 + 2 * k);
        if (!isnan(q->max[k]))
            ADD(" AND f.%s <= ?%d", num_columns[k], 21 + 2 * k);
    }
    ADD(" ORDER BY %s LIMIT ?11", q->match == NULL ? "f.entity_id"
                                  : pg             ? "w.entity_id"
                                                   : "w.rowid");
#undef ADD
    if (n >= sizeof sql) {
        db_reader_release(db, c);
        return DB_ERROR;
    }
    struct dbq *st = NULL;
    r = db_result_of(q->match != NULL ? fts_prepare(c, sql, &st) : db_prepare(c, sql, &st));
    if (r == DB_OK) {
        if (q->match != NULL)
            dbq_bind_text(st, 1, pg ? tsquery : q->match, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 2, q->after);
        dbq_bind_int(st, 3, q->all_private);
        dbq_bind_int64(st, 4, q->also_private);
        dbq_bind_int64(st, 5, q->project_id);
        bind_text_or_null(st, 6, q->cls);
        bind_text_or_null(st, 7, q->mat);
        bind_text_or_null(st, 8, q->coa);
        bind_text_or_null(st, 9, q->profile);
        dbq_bind_int64(st, 10, (int64_t)q->maps);
        dbq_bind_int64(st, 11, (int64_t)limit + 1);
        for (int k = 0; k < DB_TAX_NUM; k++) {
            if (!isnan(q->min[k]))
                dbq_bind_double(st, 20 + 2 * k, q->min[k]);
            if (!isnan(q->max[k]))
                dbq_bind_double(st, 21 + 2 * k, q->max[k]);
        }
        size_t got = 0;
        int rc;
        while ((rc = dbq_step(st)) == SQLITE_ROW) {
            if (got++ == limit) {
                *more = true;
                break;
            }
            struct db_search_hit h = {
                .id = dbq_column_int64(st, 0),
                .project = col_text(st, 1),
                .name = col_text(st, 2),
                .cls = col_text(st, 3),
                .mat = col_text(st, 4),
                .coa = col_text(st, 5),
                .profile = col_text(st, 6),
                .thumbnail = col_text(st, 7),
                .maps = (unsigned)dbq_column_int64(st, 13),
                .revision = dbq_column_int64(st, 14),
            };
            for (int k = 0; k < DB_TAX_NUM; k++)
                h.num[k] =
                    dbq_column_type(st, 8 + k) == SQLITE_NULL ? NAN : dbq_column_double(st, 8 + k);
            fn(arg, &h);
        }
        r = rc == SQLITE_ROW || rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
        if (q->match != NULL && (rc & 0xff) == SQLITE_ERROR)
            r = DB_REFUSED; /* the full-text index did not take the expression */
    }
    if (q->match != NULL)
        fts_finish(st);
    else
        db_finish(st);
    db_reader_release(db, c);
    return r;
}
