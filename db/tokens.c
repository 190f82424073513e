/* Bearer tokens; see db_tokens.h. */
#include "db_internal.h"
#include "db_sha256.h"
#include "db_tokens.h"

#include <stdio.h>
#include <string.h>
#include <sys/random.h>
#include <time.h>

static const char *const scope_names[] = {[DB_SCOPE_READ] = "read",
                                          [DB_SCOPE_WRITE] = "write",
                                          [DB_SCOPE_ADMIN] = "admin",
                                          [DB_SCOPE_METRICS] = "metrics"};

const char *
db_scope_name(enum db_scope scope)
{
    return scope >= DB_SCOPE_READ && scope <= DB_SCOPE_METRICS ? scope_names[scope] : "none";
}

bool
db_scope_includes(enum db_scope have, enum db_scope need)
{
    if (need == DB_SCOPE_METRICS)
        return have == DB_SCOPE_METRICS || have == DB_SCOPE_ADMIN;
    return have >= DB_SCOPE_READ && have <= DB_SCOPE_ADMIN && have >= need;
}

bool
db_scope_of(const char *name, enum db_scope *out)
{
    for (int s = DB_SCOPE_READ; s <= DB_SCOPE_METRICS; s++)
        if (name != NULL && strcmp(name, scope_names[s]) == 0) {
            *out = (enum db_scope)s;
            return true;
        }
    return false;
}

#define TOKEN_COLUMNS                                                                              \
    "t.id, t.label, t.scope, coalesce(t.project_id, 0), coalesce(p.name, ''), t.created_at, "      \
    "coalesce(t.expires_at, 0), coalesce(t.revoked_at, 0)"
#define TOKEN_FROM " FROM tokens t LEFT JOIN projects p ON p.id = t.project_id "

static void
token_from_row(struct dbq *st, struct db_token *t)
{
    memset(t, 0, sizeof *t);
    t->id = dbq_column_int64(st, 0);
    snprintf(t->label, sizeof t->label, "%s", (const char *)dbq_column_text(st, 1));
    db_scope_of((const char *)dbq_column_text(st, 2), &t->scope);
    t->project_id = dbq_column_int64(st, 3);
    snprintf(t->project, sizeof t->project, "%s", (const char *)dbq_column_text(st, 4));
    t->created_at = dbq_column_int64(st, 5);
    t->expires_at = dbq_column_int64(st, 6);
    t->revoked_at = dbq_column_int64(st, 7);
}

/* Reads one token row by the condition's single bound value. */
static enum db_result
token_read(struct dbc *conn, const char *where, const void *blob, int64_t id, struct db_token *out)
{
    char sql[512];
    snprintf(sql, sizeof sql, "SELECT " TOKEN_COLUMNS TOKEN_FROM "WHERE %s", where);
    struct dbq *st = NULL;
    enum db_result r = db_result_of(db_prepare(conn, sql, &st));
    if (r != DB_OK)
        return r;
    if (blob != NULL)
        dbq_bind_blob(st, 1, blob, 32, SQLITE_STATIC);
    else
        dbq_bind_int64(st, 1, id);
    int rc = dbq_step(st);
    if (rc == SQLITE_ROW)
        token_from_row(st, out);
    r = db_row_result(rc);
    db_finish(st);
    return r;
}

static bool
make_secret(char secret[DB_TOKEN_SECRET_MAX])
{
    static const char b64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
    unsigned char raw[24];
    if (getrandom(raw, sizeof raw, 0) != (ssize_t)sizeof raw)
        return false;
    size_t o = strlen(DB_TOKEN_PREFIX);
    memcpy(secret, DB_TOKEN_PREFIX, o);
    for (size_t i = 0; i < sizeof raw; i += 3) {
        uint32_t v = (uint32_t)raw[i] << 16 | (uint32_t)raw[i + 1] << 8 | raw[i + 2];
        secret[o++] = b64[(v >> 18) & 63];
        secret[o++] = b64[(v >> 12) & 63];
        secret[o++] = b64[(v >> 6) & 63];
        secret[o++] = b64[v & 63];
    }
    secret[o] = '\0';
    return true;
}

enum db_result
db_token_create(struct db *db, enum db_scope scope, const char *project, const char *label,
                int64_t expires_at, char secret[DB_TOKEN_SECRET_MAX], struct db_token *out)
{
    unsigned char hash[32];
    if (!make_secret(secret))
        return DB_IO;
    db_sha256(secret, strlen(secret), hash);
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL) {
        memset(secret, 0, DB_TOKEN_SECRET_MAX);
        return r;
    }
    struct dbq *st = NULL;
    int64_t id = 0;
    r = db_result_of(
        db_prepare(w,
                   "INSERT INTO tokens (hash, label, scope, project_id, created_at, expires_at) "
                   "SELECT ?1, ?2, ?3, p.id, ?5, nullif(?6, 0) FROM (SELECT 1) AS one "
                   "LEFT JOIN projects p ON lower(p.name) = lower(?4) "
                   "WHERE ?4 IS NULL OR p.id IS NOT NULL "
                   "RETURNING id",
                   &st));
    if (r == DB_OK) {
        dbq_bind_blob(st, 1, hash, 32, SQLITE_STATIC);
        dbq_bind_text(st, 2, label ? label : "", -1, SQLITE_STATIC);
        dbq_bind_text(st, 3, db_scope_name(scope), -1, SQLITE_STATIC);
        if (project != NULL)
            dbq_bind_text(st, 4, project, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 5, (int64_t)time(NULL));
        dbq_bind_int64(st, 6, expires_at);
        bool inserted = false;
        r = db_result_of(db_step_returning(st, &id, &inserted));
        if (r == DB_OK && !inserted)
            r = DB_NOT_FOUND; /* no such project */
    }
    db_finish(st);
    if (r == DB_OK)
        r = token_read(w, "t.id = ?1", NULL, id, out);
    r = db_write_end(db, w, r);
    if (r != DB_OK)
        memset(secret, 0, DB_TOKEN_SECRET_MAX);
    return r;
}

enum db_result
db_token_lookup(struct db *db, const char *secret, struct db_token *out)
{
    unsigned char hash[32];
    db_sha256(secret, strlen(secret), hash);
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    /* The look-up goes through the index on the hash: what an attacker controls is the secret,
     * whose hash they cannot steer, so the search leaks nothing useful about stored hashes. */
    r = token_read(c, "t.hash = ?1", hash, 0, out);
    db_reader_release(db, c);
    return r;
}

enum db_result
db_token_list(struct db *db, int64_t project_id, db_token_fn *fn, void *arg)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(c,
                                "SELECT " TOKEN_COLUMNS TOKEN_FROM
                                "WHERE ?1 = 0 OR t.project_id = ?1 ORDER BY t.id DESC",
                                &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, project_id);
        int rc;
        while ((rc = dbq_step(st)) == SQLITE_ROW) {
            struct db_token t;
            token_from_row(st, &t);
            fn(arg, &t);
        }
        r = rc == SQLITE_DONE ? DB_OK : db_result_of(rc);
    }
    db_finish(st);
    db_reader_release(db, c);
    return r;
}

enum db_result
db_token_revoke(struct db *db, int64_t id, struct db_token *out)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(
        w, "UPDATE tokens SET revoked_at = coalesce(revoked_at, ?2) WHERE id = ?1", &st));
    if (r == DB_OK) {
        dbq_bind_int64(st, 1, id);
        dbq_bind_int64(st, 2, (int64_t)time(NULL));
        r = db_result_of(dbq_step(st));
        if (r == DB_OK && dbc_changes(w) == 0)
            r = DB_NOT_FOUND;
    }
    db_finish(st);
    if (r == DB_OK)
        r = token_read(w, "t.id = ?1", NULL, id, out);
    return db_write_end(db, w, r);
}

enum db_result
db_token_count(struct db *db, int64_t *count)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(c, "SELECT count(*) FROM tokens", &st));
    if (r == DB_OK && dbq_step(st) == SQLITE_ROW)
        *count = dbq_column_int64(st, 0);
    db_finish(st);
    db_reader_release(db, c);
    return r;
}
