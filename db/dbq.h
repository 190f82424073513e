/*
 * dbq: the statement interface that db/ runs its SQL through, on SQLite (the embedded default)
 * or on PostgreSQL (libpq, db/pg.c). It is SQLite's own C API, renamed: the same calls with the
 * same arguments and the same result codes (SQLITE_ROW, SQLITE_DONE, SQLITE_CONSTRAINT_UNIQUE
 * ...), so that db/'s logic is written once. On SQLite every call is the sqlite3_* call it
 * names (inline, one branch). On PostgreSQL:
 *
 * - SQL is written with SQLite's numbered parameters (?1, ?2 ...; a bare ? counts on); the
 *   driver turns them into $1, $2. Where the two dialects differ (case-insensitive names,
 *   full-text search, PRAGMAs), db/ asks dbc_dialect() and passes each its own text.
 * - A statement is prepared on the server at its first step, with the types of the values bound
 *   then (int64 -> bigint, text -> text, blob -> bytea, double -> float8, NULL -> inferred),
 *   and kept on the connection. Its whole result is fetched by that step: statements that could
 *   return many rows are paged by their SQL (LIMIT), as db/ does everywhere.
 * - Results arrive as text and are converted by the column calls (bigint, boolean 't'/'f',
 *   bytea's hex form).
 * - Errors map onto SQLite's codes by SQLSTATE: 23505 -> SQLITE_CONSTRAINT_UNIQUE, 23503 ->
 *   SQLITE_CONSTRAINT_FOREIGNKEY, 40001/40P01/55P03 -> SQLITE_BUSY, 53100 -> SQLITE_FULL, a
 *   lost connection -> SQLITE_IOERR, and so on (pg.c). A failed statement inside a transaction
 *   aborts it (PostgreSQL's rule, stricter than SQLite's): db/'s writes run in savepoints and
 *   roll back to them, so a write that failed undoes only itself on both engines.
 * - "BEGIN IMMEDIATE" (the writer's) is BEGIN plus a transaction-scoped advisory lock that every
 *   node takes: writes are serialised cluster-wide as SQLite serialises them, and group commit
 *   makes that cheap. "BEGIN" (a reader's snapshot) is REPEATABLE READ, READ ONLY.
 *
 * A connection is used by one thread at a time; its statements belong to it.
 */
#ifndef DBQ_H
#define DBQ_H

#include <sqlite3.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

enum dbq_dialect {
    DBQ_SQLITE = 0,
    DBQ_PG,
};

struct pg_conn;
struct pg_stmt;

/* A prepared statement: SQLite's, or PostgreSQL's state (pg.c). */
struct dbq {
    struct dbc *conn;
    sqlite3_stmt *lite; /* NULL on PostgreSQL */
    struct pg_stmt *pg;
    char *sql;        /* the text it was prepared from (the cache's key) */
    bool kept;        /* in the connection's cache: dbq_finalize() leaves it to dbc_close() */
    bool taken;       /* handed out by db_prepare() and not finished yet */
    struct dbq *next; /* the connection's cache */
};

/* A connection. */
struct dbc {
    enum dbq_dialect dialect;
    sqlite3 *lite; /* NULL on PostgreSQL */
    struct pg_conn *pg;
    struct dbq *kept; /* statements kept for reuse (db_prepare) */
};

/* ---- connections ------------------------------------------------------------------------- */

/* sqlite3_open_v2() into a new connection; *out is set whenever memory allowed (even on
 * failure, for dbc_errmsg()): dbc_close() it. */
int dbc_open_sqlite(const char *path, int flags, struct dbc **out);
/* Connects to PostgreSQL at url (a libpq connection URI). SQLITE_OK, or SQLITE_CANTOPEN with a
 * sentence in err (no password in it). */
int dbc_open_pg(const char *url, struct dbc **out, char *err, size_t errlen);
/* Finalizes every statement of c and closes it. NULL-safe. */
void dbc_close(struct dbc *c);

static inline enum dbq_dialect
dbc_dialect(const struct dbc *c)
{
    return c->dialect;
}

/* The SQLite handle (NULL on PostgreSQL): for what only SQLite has (its backup API). */
static inline sqlite3 *
dbc_sqlite(struct dbc *c)
{
    return c->lite;
}

/* Runs one or more statements without parameters. The callback must be NULL. */
int pg_exec(struct dbc *c, const char *sql, char **errmsg);
static inline int
dbc_exec(struct dbc *c, const char *sql, int (*callback)(void *, int, char **, char **), void *arg,
         char **errmsg)
{
    return c->lite ? sqlite3_exec(c->lite, sql, callback, arg, errmsg) : pg_exec(c, sql, errmsg);
}

const char *pg_errmsg(struct dbc *c);
int pg_errcode(struct dbc *c);
int pg_changes(struct dbc *c);
int pg_autocommit(struct dbc *c);

static inline const char *
dbc_errmsg(struct dbc *c)
{
    return c->lite ? sqlite3_errmsg(c->lite) : pg_errmsg(c);
}
static inline int
dbc_errcode(struct dbc *c)
{
    return c->lite ? sqlite3_errcode(c->lite) : pg_errcode(c);
}
/* Rows changed (or returned by INSERT/UPDATE/DELETE ... RETURNING) by the last statement. */
static inline int
dbc_changes(struct dbc *c)
{
    return c->lite ? sqlite3_changes(c->lite) : pg_changes(c);
}
/* Nonzero when no transaction is open. */
static inline int
dbc_get_autocommit(struct dbc *c)
{
    return c->lite ? sqlite3_get_autocommit(c->lite) : pg_autocommit(c);
}
/* Frees a message from dbc_exec() (either engine's). */
void dbc_free(void *p);

/* ---- statements -------------------------------------------------------------------------- */

/* Prepares sql (n: -1, NUL-terminated; tail: NULL) into a statement of its own, freed by
 * dbq_finalize(). db_prepare() (db_internal.h) hands out kept ones instead. */
int dbq_prepare_v2(struct dbc *c, const char *sql, int n, struct dbq **st, const char **tail);
/* Compiles a statement to be kept on c (db_prepare). */
int dbq_prepare_kept(struct dbc *c, const char *sql, struct dbq **st);
int dbq_finalize(struct dbq *q);

/* pg.c's side of dbq.c: a statement's state made (not yet on the server) and freed, and a
 * connection's closed. */
int pg_prepare(struct dbq *q);
void pg_finalize(struct dbq *q);
void pg_close(struct dbc *c);

int pg_step(struct dbq *q);
int pg_reset(struct dbq *q);
int pg_clear_bindings(struct dbq *q);
int pg_bind_int64(struct dbq *q, int i, sqlite3_int64 v);
int pg_bind_double(struct dbq *q, int i, double v);
int pg_bind_null(struct dbq *q, int i);
int pg_bind_text(struct dbq *q, int i, const char *s, int n);
int pg_bind_blob(struct dbq *q, int i, const void *p, int n);
int pg_bind_parameter_count(struct dbq *q);
sqlite3_int64 pg_column_int64(struct dbq *q, int i);
double pg_column_double(struct dbq *q, int i);
const unsigned char *pg_column_text(struct dbq *q, int i);
const void *pg_column_blob(struct dbq *q, int i);
int pg_column_bytes(struct dbq *q, int i);
int pg_column_type(struct dbq *q, int i);

static inline int
dbq_step(struct dbq *q)
{
    return q->lite ? sqlite3_step(q->lite) : pg_step(q);
}
static inline int
dbq_reset(struct dbq *q)
{
    return q->lite ? sqlite3_reset(q->lite) : pg_reset(q);
}
static inline int
dbq_clear_bindings(struct dbq *q)
{
    return q->lite ? sqlite3_clear_bindings(q->lite) : pg_clear_bindings(q);
}
static inline int
dbq_bind_parameter_count(struct dbq *q)
{
    return q->lite ? sqlite3_bind_parameter_count(q->lite) : pg_bind_parameter_count(q);
}
static inline int
dbq_bind_int64(struct dbq *q, int i, sqlite3_int64 v)
{
    return q->lite ? sqlite3_bind_int64(q->lite, i, v) : pg_bind_int64(q, i, v);
}
static inline int
dbq_bind_int(struct dbq *q, int i, int v)
{
    return q->lite ? sqlite3_bind_int(q->lite, i, v) : pg_bind_int64(q, i, v);
}
static inline int
dbq_bind_double(struct dbq *q, int i, double v)
{
    return q->lite ? sqlite3_bind_double(q->lite, i, v) : pg_bind_double(q, i, v);
}
static inline int
dbq_bind_null(struct dbq *q, int i)
{
    return q->lite ? sqlite3_bind_null(q->lite, i) : pg_bind_null(q, i);
}
/* The value is copied on PostgreSQL whatever destructor says. */
static inline int
dbq_bind_text(struct dbq *q, int i, const char *s, int n, void (*destructor)(void *))
{
    return q->lite ? sqlite3_bind_text(q->lite, i, s, n, destructor) : pg_bind_text(q, i, s, n);
}
static inline int
dbq_bind_blob(struct dbq *q, int i, const void *p, int n, void (*destructor)(void *))
{
    return q->lite ? sqlite3_bind_blob(q->lite, i, p, n, destructor) : pg_bind_blob(q, i, p, n);
}
static inline sqlite3_int64
dbq_column_int64(struct dbq *q, int i)
{
    return q->lite ? sqlite3_column_int64(q->lite, i) : pg_column_int64(q, i);
}
static inline int
dbq_column_int(struct dbq *q, int i)
{
    return q->lite ? sqlite3_column_int(q->lite, i) : (int)pg_column_int64(q, i);
}
static inline double
dbq_column_double(struct dbq *q, int i)
{
    return q->lite ? sqlite3_column_double(q->lite, i) : pg_column_double(q, i);
}
/* Valid until the next step, reset or finalize of q. */
static inline const unsigned char *
dbq_column_text(struct dbq *q, int i)
{
    return q->lite ? sqlite3_column_text(q->lite, i) : pg_column_text(q, i);
}
static inline const void *
dbq_column_blob(struct dbq *q, int i)
{
    return q->lite ? sqlite3_column_blob(q->lite, i) : pg_column_blob(q, i);
}
static inline int
dbq_column_bytes(struct dbq *q, int i)
{
    return q->lite ? sqlite3_column_bytes(q->lite, i) : pg_column_bytes(q, i);
}
/* SQLITE_NULL, SQLITE_INTEGER, SQLITE_FLOAT, SQLITE_TEXT or SQLITE_BLOB. */
static inline int
dbq_column_type(struct dbq *q, int i)
{
    return q->lite ? sqlite3_column_type(q->lite, i) : pg_column_type(q, i);
}

#endif
