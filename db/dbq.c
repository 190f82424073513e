/* Connections and statements of either engine; see dbq.h. PostgreSQL's side is pg.c. */
#include "dbq.h"

#include <stdlib.h>
#include <string.h>

int
dbc_open_sqlite(const char *path, int flags, struct dbc **out)
{
    *out = calloc(1, sizeof **out);
    if (*out == NULL)
        return SQLITE_NOMEM;
    (*out)->dialect = DBQ_SQLITE;
    return sqlite3_open_v2(path, &(*out)->lite, flags, NULL);
}

static void
stmt_free(struct dbq *q)
{
    if (q->lite != NULL)
        sqlite3_finalize(q->lite);
    if (q->pg != NULL)
        pg_finalize(q);
    free(q->sql);
    free(q);
}

/* A statement of c for sql, compiled. */
static int
stmt_new(struct dbc *c, const char *sql, bool kept, unsigned prepare_flags, struct dbq **st)
{
    *st = NULL;
    struct dbq *q = calloc(1, sizeof *q);
    char *text = strdup(sql);
    if (q == NULL || text == NULL) {
        free(q);
        free(text);
        return SQLITE_NOMEM;
    }
    q->conn = c;
    q->sql = text;
    q->kept = kept;
    int rc = c->lite != NULL ? sqlite3_prepare_v3(c->lite, sql, -1, prepare_flags, &q->lite, NULL)
                             : pg_prepare(q);
    if (rc != SQLITE_OK) {
        stmt_free(q);
        return rc;
    }
    *st = q;
    return SQLITE_OK;
}

int
dbq_prepare_v2(struct dbc *c, const char *sql, int n, struct dbq **st, const char **tail)
{
    (void)n;
    if (tail != NULL)
        *tail = NULL;
    return stmt_new(c, sql, false, 0, st);
}

int
dbq_prepare_kept(struct dbc *c, const char *sql, struct dbq **st)
{
    int rc = stmt_new(c, sql, true, SQLITE_PREPARE_PERSISTENT, st);
    if (rc == SQLITE_OK) {
        (*st)->next = c->kept;
        c->kept = *st;
    }
    return rc;
}

int
dbq_finalize(struct dbq *q)
{
    if (q == NULL)
        return SQLITE_OK;
    if (q->kept) { /* dbc_close() frees it */
        dbq_reset(q);
        return SQLITE_OK;
    }
    stmt_free(q);
    return SQLITE_OK;
}

void
dbc_close(struct dbc *c)
{
    if (c == NULL)
        return;
    for (struct dbq *q = c->kept, *next; q != NULL; q = next) {
        next = q->next;
        stmt_free(q);
    }
    c->kept = NULL;
    if (c->lite != NULL) {
        /* Closing first disconnects the virtual tables (the search index's FTS5), which
         * finalize the statements they prepared themselves; ours are finalized above. */
        sqlite3_close(c->lite);
    }
    if (c->pg != NULL)
        pg_close(c);
    free(c);
}

void
dbc_free(void *p)
{
    sqlite3_free(p); /* pg.c allocates its messages with sqlite3_mprintf() too */
}
