/* The PostgreSQL side of dbq.h, on libpq. */
#include "dbq.h"

#include <ctype.h>
#include <inttypes.h>
#include <libpq-fe.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Type OIDs of pg_type.h (catalog/pg_type_d.h is a server header). */
#define OID_BOOL 16
#define OID_BYTEA 17
#define OID_INT8 20
#define OID_INT2 21
#define OID_INT4 23
#define OID_TEXT 25
#define OID_OID 26
#define OID_FLOAT4 700
#define OID_FLOAT8 701
#define OID_NUMERIC 1700

/* The key of the advisory lock every writer takes (any constant; "idmt"). */
#define WRITER_LOCK "1768189300"

struct pg_conn {
    PGconn *conn;
    char errmsg[512];
    int errcode;
    int changes;
    unsigned names;      /* prepared statements named so far on this session */
    unsigned generation; /* grows with every reconnect: what was prepared before is gone */
    unsigned serials;    /* statements made so far (pg_stmt.serial) */
    unsigned unnamed;    /* serial of the statement in the session's unnamed slot; 0: none */
    bool tx_open;        /* a transaction of ours is open (as the server last said) */
    bool lost;           /* the connection went while one was: see before_send() */
};

struct pg_stmt {
    char *text;   /* with $1, $2 ... */
    bool control; /* BEGIN, COMMIT, SAVEPOINT ...: run by PQexec, never prepared */
    int nparams;
    uint64_t used;       /* bit i-1: $i appears in the text (for i <= 64) */
    char name[24];       /* "" for the unnamed statement */
    bool one_off;        /* not kept (dbq_prepare_v2): prepared as the unnamed statement, which
                          * the server drops by itself, where a named one would stay until the
                          * session ends, one more for every finalized statement */
    unsigned serial;     /* unique on its connection */
    unsigned generation; /* of the session it was prepared on; 0: not prepared */
    Oid *prepared_types;
    Oid *types;
    char **values;
    int *lengths;
    int *formats;
    PGresult *res; /* of the execution in progress (NULL before the first step) */
    int rc;        /* the execution's failure, or SQLITE_OK */
    int row, rows;
    unsigned char **decoded; /* bytea columns of the current row, decoded on demand */
    size_t *decoded_len;
    int ncols;
};

static void
quiet_notices(void *arg, const char *message)
{
    (void)arg;
    (void)message; /* NOTICEs ("... does not exist, skipping") are not an operator's business */
}

int
dbc_open_pg(const char *url, struct dbc **out, char *err, size_t errlen)
{
    *out = NULL;
    struct dbc *c = calloc(1, sizeof *c);
    struct pg_conn *p = calloc(1, sizeof *p);
    if (c == NULL || p == NULL) {
        free(c);
        free(p);
        snprintf(err, errlen, "out of memory");
        return SQLITE_NOMEM;
    }
    c->dialect = DBQ_PG;
    c->pg = p;
    p->generation = 1;
    p->conn = PQconnectdb(url);
    if (p->conn == NULL || PQstatus(p->conn) != CONNECTION_OK) {
        const char *why = p->conn ? PQerrorMessage(p->conn) : "out of memory";
        size_t n = strcspn(why, "\n");
        snprintf(err, errlen, "cannot connect to PostgreSQL: %.*s", (int)n, why);
        dbc_close(c);
        return SQLITE_CANTOPEN;
    }
    PQsetNoticeProcessor(p->conn, quiet_notices, NULL);
    *out = c;
    return SQLITE_OK;
}

void
pg_close(struct dbc *c)
{
    if (c->pg->conn != NULL)
        PQfinish(c->pg->conn);
    free(c->pg);
    c->pg = NULL;
}

/* SQLite's result code for a failed result (NULL: the connection failed). */
static int
code_of(const PGresult *res)
{
    const char *state = res ? PQresultErrorField(res, PG_DIAG_SQLSTATE) : NULL;
    if (state == NULL)
        return SQLITE_IOERR; /* no answer: the connection is gone */
    static const struct {
        const char *state;
        int code;
    } exact[] = {
        {"23505", SQLITE_CONSTRAINT_UNIQUE},
        {"23503", SQLITE_CONSTRAINT_FOREIGNKEY},
        {"23514", SQLITE_CONSTRAINT_CHECK},
        {"23502", SQLITE_CONSTRAINT_NOTNULL},
        {"40001", SQLITE_BUSY},
        {"40P01", SQLITE_BUSY},
        {"55P03", SQLITE_BUSY},
        {"57014", SQLITE_BUSY}, /* statement timeout */
        {"53100", SQLITE_FULL},
        {"53200", SQLITE_NOMEM},
        {"25006", SQLITE_READONLY},
        {"42501", SQLITE_PERM},
    };
    for (size_t i = 0; i < sizeof exact / sizeof exact[0]; i++)
        if (strcmp(state, exact[i].state) == 0)
            return exact[i].code;
    if (strncmp(state, "23", 2) == 0)
        return SQLITE_CONSTRAINT;
    if (strncmp(state, "08", 2) == 0 || strncmp(state, "57P", 3) == 0 ||
        strncmp(state, "58", 2) == 0)
        return SQLITE_IOERR; /* connection lost, server shutting down, system error */
    if (strncmp(state, "53", 2) == 0)
        return SQLITE_FULL;
    if (strncmp(state, "XX", 2) == 0)
        return SQLITE_CORRUPT;
    return SQLITE_ERROR;
}

/* Records the failure of res (running sql) on c and returns its code. A statement PostgreSQL
 * refused as wrong (SQLITE_ERROR: a bug of ours, never the client's) goes to stderr, the log,
 * with its text: the HTTP answer only says that the database failed. */
static int
fail(struct dbc *c, const PGresult *res, const char *sql)
{
    struct pg_conn *p = c->pg;
    const char *msg = res ? PQresultErrorMessage(res) : "";
    if (msg == NULL || *msg == '\0')
        msg = PQerrorMessage(p->conn);
    size_t n = strcspn(msg, "\n");
    snprintf(p->errmsg, sizeof p->errmsg, "%.*s", (int)n, msg);
    p->errcode = code_of(res);
    if (p->errcode == SQLITE_ERROR)
        fprintf(stderr, "postgres: %s, in: %.300s\n", p->errmsg, sql);
    return p->errcode;
}

/* A connection that broke is made again (the server restarted, a network blip): what was
 * prepared on it is gone, so the generation moves on. */
static void
revive(struct pg_conn *p)
{
    PQreset(p->conn);
    if (PQstatus(p->conn) == CONNECTION_OK) {
        PQsetNoticeProcessor(p->conn, quiet_notices, NULL);
        p->generation++;
        p->unnamed = 0;
    }
}

/* before_send()'s answer for a ROLLBACK of a lost transaction: done, nothing to send. */
#define ENDED_HERE (-1)

/* What a statement is, for the connection's bookkeeping. */
enum stmt_kind { PLAIN, OPENS, COMMITS, ROLLS_BACK };

static enum stmt_kind
kind_of(const char *sql)
{
    while (isspace((unsigned char)*sql))
        sql++;
    if (strncasecmp(sql, "BEGIN", 5) == 0)
        return OPENS;
    if (strncasecmp(sql, "COMMIT", 6) == 0 || strncasecmp(sql, "END", 3) == 0)
        return COMMITS;
    if (strncasecmp(sql, "ROLLBACK", 8) == 0 && strncasecmp(sql, "ROLLBACK TO", 11) != 0)
        return ROLLS_BACK;
    return PLAIN;
}

/*
 * Before a statement of kind k is sent: SQLITE_OK to send it, or its result without sending.
 * A connection that broke while a transaction of ours was open (lost) lost the transaction,
 * as SQLite rolls one back after an I/O error: until it is ended, nothing runs (a statement
 * on a new session would run outside it, committed on its own), its COMMIT fails and its
 * ROLLBACK succeeds. Outside a transaction a broken connection is made again at once. A COMMIT
 * with no transaction open fails, as in SQLite (PostgreSQL would only warn): a group whose
 * transaction went can never look committed.
 */
static int
before_send(struct dbc *c, enum stmt_kind k)
{
    struct pg_conn *p = c->pg;
    if (p->lost) {
        if (k == PLAIN || k == COMMITS) {
            snprintf(p->errmsg, sizeof p->errmsg,
                     "the connection to PostgreSQL was lost: the transaction is gone");
            p->errcode = SQLITE_IOERR;
            if (k == COMMITS)
                p->lost = false;
            return SQLITE_IOERR;
        }
        p->lost = false;
        if (k == ROLLS_BACK)
            return ENDED_HERE; /* nothing to roll back on the server */
    }
    if (PQstatus(p->conn) != CONNECTION_OK)
        revive(p);
    if (k == COMMITS && PQtransactionStatus(p->conn) == PQTRANS_IDLE) {
        snprintf(p->errmsg, sizeof p->errmsg, "cannot commit: no transaction is active");
        p->errcode = SQLITE_ERROR;
        return SQLITE_ERROR;
    }
    return SQLITE_OK;
}

/* After a statement: whether a transaction is open now, and whether the connection went with
 * one. True when it broke with none open: the statement may be sent once more. */
static bool
after_send(struct pg_conn *p)
{
    if (PQstatus(p->conn) == CONNECTION_OK) {
        PGTransactionStatusType t = PQtransactionStatus(p->conn);
        p->tx_open = t == PQTRANS_INTRANS || t == PQTRANS_INERROR || t == PQTRANS_ACTIVE;
        return false;
    }
    bool had = p->tx_open;
    p->tx_open = false;
    p->lost = had;
    return !had;
}

/* SQLite's transaction statements in PostgreSQL's words; NULL when sql is none of them. */
static const char *
control_text(const char *sql)
{
    while (isspace((unsigned char)*sql))
        sql++;
    if (strcasecmp(sql, "BEGIN IMMEDIATE") == 0)
        return "BEGIN ISOLATION LEVEL READ COMMITTED; SELECT pg_advisory_xact_lock(" WRITER_LOCK
               ")";
    if (strcasecmp(sql, "BEGIN") == 0)
        return "BEGIN ISOLATION LEVEL REPEATABLE READ, READ ONLY";
    static const char *const words[] = {"COMMIT", "ROLLBACK", "SAVEPOINT", "RELEASE", "END"};
    for (size_t i = 0; i < sizeof words / sizeof words[0]; i++) {
        size_t n = strlen(words[i]);
        if (strncasecmp(sql, words[i], n) == 0 &&
            (sql[n] == '\0' || isspace((unsigned char)sql[n])))
            return sql;
    }
    return NULL;
}

static int
run_simple(struct dbc *c, const char *sql)
{
    struct pg_conn *p = c->pg;
    enum stmt_kind k = kind_of(sql);
    int rc = before_send(c, k);
    if (rc != SQLITE_OK)
        return rc == ENDED_HERE ? SQLITE_OK : rc;
    bool retried = false;
    for (;;) {
        p->unnamed = 0; /* a simple query drops the unnamed statement */
        PGresult *res = PQexec(p->conn, sql);
        ExecStatusType st = PQresultStatus(res);
        bool again = after_send(p) && !retried && k != COMMITS;
        rc = SQLITE_OK;
        if (st == PGRES_COMMAND_OK || st == PGRES_TUPLES_OK)
            p->changes = atoi(PQcmdTuples(res));
        else if (!again)
            rc = fail(c, res, sql);
        PQclear(res);
        if (!again || st == PGRES_COMMAND_OK || st == PGRES_TUPLES_OK)
            return rc;
        revive(p); /* it broke with nothing of ours open: once more on a new session */
        retried = true;
    }
}

int
pg_exec(struct dbc *c, const char *sql, char **errmsg)
{
    const char *control = control_text(sql);
    int rc = run_simple(c, control ? control : sql);
    if (errmsg != NULL)
        *errmsg = rc == SQLITE_OK ? NULL : sqlite3_mprintf("%s", c->pg->errmsg);
    return rc;
}

const char *
pg_errmsg(struct dbc *c)
{
    return c->pg->errmsg[0] ? c->pg->errmsg : "not an error";
}

int
pg_errcode(struct dbc *c)
{
    return c->pg->errcode;
}

int
pg_changes(struct dbc *c)
{
    return c->pg->changes;
}

int
pg_autocommit(struct dbc *c)
{
    return !c->pg->tx_open;
}

/* SQLite's ?1, ?2 (and bare ?) as $1, $2, outside quotes and comments; the highest number
 * into *nparams, those that appear into *used. */
static char *
translate(const char *sql, int *nparams, uint64_t *used)
{
    *used = 0;
    size_t len = strlen(sql);
    char *out = malloc(len * 2 + 16);
    if (out == NULL)
        return NULL;
    size_t o = 0;
    int next = 1, most = 0;
    for (size_t i = 0; i < len;) {
        char ch = sql[i];
        if (ch == '\'' || ch == '"') { /* a literal or a quoted name, '' and "" included */
            size_t j = i + 1;
            while (j < len && !(sql[j] == ch && (j + 1 >= len || sql[j + 1] != ch)))
                j += sql[j] == ch ? 2 : 1;
            j = j < len ? j + 1 : len;
            memcpy(out + o, sql + i, j - i);
            o += j - i;
            i = j;
        } else if (ch == '-' && i + 1 < len && sql[i + 1] == '-') {
            size_t j = i;
            while (j < len && sql[j] != '\n')
                j++;
            memcpy(out + o, sql + i, j - i);
            o += j - i;
            i = j;
        } else if (ch == '?') {
            int n = 0;
            size_t j = i + 1;
            while (j < len && isdigit((unsigned char)sql[j]) && n < 100000)
                n = n * 10 + (sql[j++] - '0');
            if (j == i + 1)
                n = next;
            next = n + 1;
            if (n > most)
                most = n;
            if (n >= 1 && n <= 64)
                *used |= UINT64_C(1) << (n - 1);
            o += (size_t)sprintf(out + o, "$%d", n);
            i = j;
        } else {
            out[o++] = ch;
            i++;
        }
    }
    out[o] = '\0';
    *nparams = most;
    return out;
}

static void
clear_result(struct pg_stmt *s)
{
    for (int i = 0; i < s->ncols; i++) {
        PQfreemem(s->decoded[i]);
        s->decoded[i] = NULL;
    }
    PQclear(s->res);
    s->res = NULL;
    s->rc = SQLITE_OK;
    s->row = -1;
    s->rows = 0;
}

int
pg_prepare(struct dbq *q)
{
    struct pg_stmt *s = calloc(1, sizeof *s);
    if (s == NULL)
        return SQLITE_NOMEM;
    q->pg = s;
    s->row = -1;
    s->one_off = !q->kept;
    s->serial = ++q->conn->pg->serials;
    const char *control = control_text(q->sql);
    s->control = control != NULL;
    s->text = control ? strdup(control) : translate(q->sql, &s->nparams, &s->used);
    if (s->text == NULL)
        return SQLITE_NOMEM;
    if (s->nparams > 0) {
        size_t n = (size_t)s->nparams;
        s->prepared_types = calloc(n, sizeof *s->prepared_types);
        s->types = calloc(n, sizeof *s->types);
        s->values = calloc(n, sizeof *s->values);
        s->lengths = calloc(n, sizeof *s->lengths);
        s->formats = calloc(n, sizeof *s->formats);
        if (!s->prepared_types || !s->types || !s->values || !s->lengths || !s->formats)
            return SQLITE_NOMEM;
    }
    return SQLITE_OK;
}

int
pg_clear_bindings(struct dbq *q)
{
    struct pg_stmt *s = q->pg;
    for (int i = 0; i < s->nparams; i++) {
        free(s->values[i]);
        s->values[i] = NULL;
        s->types[i] = 0;
        s->lengths[i] = 0;
        s->formats[i] = 0;
    }
    return SQLITE_OK;
}

void
pg_finalize(struct dbq *q)
{
    struct pg_stmt *s = q->pg;
    if (s == NULL)
        return;
    clear_result(s);
    if (s->values != NULL)
        pg_clear_bindings(q);
    free(s->decoded);
    free(s->decoded_len);
    free(s->prepared_types);
    free(s->types);
    free(s->values);
    free(s->lengths);
    free(s->formats);
    free(s->text);
    free(s);
    q->pg = NULL;
}

int
pg_reset(struct dbq *q)
{
    clear_result(q->pg);
    return SQLITE_OK;
}

static int
bind(struct dbq *q, int i, Oid type, char *value, int length, int format)
{
    struct pg_stmt *s = q->pg;
    if (i < 1 || i > s->nparams) {
        free(value);
        return SQLITE_RANGE;
    }
    free(s->values[i - 1]);
    s->values[i - 1] = value;
    s->types[i - 1] = type;
    s->lengths[i - 1] = length;
    s->formats[i - 1] = format;
    return SQLITE_OK;
}

int
pg_bind_int64(struct dbq *q, int i, sqlite3_int64 v)
{
    char *text = malloc(24);
    if (text == NULL)
        return SQLITE_NOMEM;
    snprintf(text, 24, "%" PRId64, (int64_t)v);
    return bind(q, i, OID_INT8, text, 0, 0);
}

int
pg_bind_double(struct dbq *q, int i, double v)
{
    char *text = malloc(32);
    if (text == NULL)
        return SQLITE_NOMEM;
    snprintf(text, 32, "%.17g", v);
    return bind(q, i, OID_FLOAT8, text, 0, 0);
}

int
pg_bind_null(struct dbq *q, int i)
{
    return bind(q, i, 0, NULL, 0, 0);
}

int
pg_bind_text(struct dbq *q, int i, const char *str, int n)
{
    if (str == NULL)
        return pg_bind_null(q, i);
    size_t len = n < 0 ? strlen(str) : (size_t)n;
    char *text = malloc(len + 1);
    if (text == NULL)
        return SQLITE_NOMEM;
    memcpy(text, str, len);
    text[len] = '\0';
    return bind(q, i, OID_TEXT, text, (int)len, 0);
}

int
pg_bind_blob(struct dbq *q, int i, const void *p, int n)
{
    if (p == NULL)
        return pg_bind_null(q, i);
    char *copy = malloc(n > 0 ? (size_t)n : 1);
    if (copy == NULL)
        return SQLITE_NOMEM;
    memcpy(copy, p, (size_t)n);
    return bind(q, i, OID_BYTEA, copy, n, 1);
}

int
pg_bind_parameter_count(struct dbq *q)
{
    return q->pg->nparams;
}

/* Whether the statement must be prepared (again) for the types bound now: never prepared on
 * this session, or a value bound with another type than it was prepared for. */
static bool
needs_prepare(const struct pg_stmt *s, const struct pg_conn *p)
{
    if (s->generation != p->generation || (s->one_off && p->unnamed != s->serial))
        return true;
    for (int i = 0; i < s->nparams; i++)
        if (s->types[i] != 0 && s->prepared_types[i] != 0 && s->types[i] != s->prepared_types[i])
            return true;
    return false;
}

static int
prepare_on_server(struct dbq *q)
{
    struct pg_stmt *s = q->pg;
    struct pg_conn *p = q->conn->pg;
    if (s->one_off)
        s->name[0] = '\0';
    else
        snprintf(s->name, sizeof s->name, "s%u", ++p->names);
    for (int i = 0; i < s->nparams; i++) {
        s->prepared_types[i] = s->types[i];
        /* SQLite lets a statement skip a number (?3 when the filter is off): PostgreSQL
         * wants a type for it even so */
        if (s->types[i] == 0 && i < 64 && !(s->used & (UINT64_C(1) << i)))
            s->prepared_types[i] = OID_TEXT;
    }
    for (int attempt = 0; attempt < 2; attempt++) {
        if (s->one_off)
            p->unnamed = 0; /* whatever was there is replaced, even by a failure */
        PGresult *res = PQprepare(p->conn, s->name, s->text, s->nparams, s->prepared_types);
        if (PQresultStatus(res) == PGRES_COMMAND_OK) {
            PQclear(res);
            s->generation = p->generation;
            if (s->one_off)
                p->unnamed = s->serial;
            return SQLITE_OK;
        }
        /* A NULL bound where nothing tells its type ("?4 IS NULL"): text, and once more. */
        const char *state = PQresultErrorField(res, PG_DIAG_SQLSTATE);
        bool untyped = state != NULL && strcmp(state, "42P18") == 0;
        bool retry = false;
        if (untyped && attempt == 0 && PQtransactionStatus(p->conn) != PQTRANS_INERROR)
            for (int i = 0; i < s->nparams; i++)
                if (s->prepared_types[i] == 0) {
                    s->prepared_types[i] = OID_TEXT;
                    retry = true;
                }
        if (!retry) {
            int rc = fail(q->conn, res, s->text);
            PQclear(res);
            return rc;
        }
        PQclear(res);
    }
    return SQLITE_ERROR;
}

static int
execute(struct dbq *q)
{
    struct pg_stmt *s = q->pg;
    struct pg_conn *p = q->conn->pg;
    if (s->control) { /* BEGIN, COMMIT ...: the connection's bookkeeping is run_simple's */
        int rc = run_simple(q->conn, s->text);
        if (rc != SQLITE_OK)
            return rc;
        s->res = PQmakeEmptyPGresult(p->conn, PGRES_COMMAND_OK);
        s->rows = 0;
        return s->res != NULL ? SQLITE_OK : SQLITE_NOMEM;
    }
    int rc = before_send(q->conn, PLAIN);
    if (rc != SQLITE_OK)
        return rc;
    ExecStatusType st;
    for (int attempt = 0;; attempt++) {
        /* a connection found broken with nothing of ours open: once more on a new session */
        if (needs_prepare(s, p)) {
            rc = prepare_on_server(q);
            bool again = after_send(p) && attempt == 0;
            if (rc != SQLITE_OK && again) {
                revive(p);
                continue;
            }
            if (rc != SQLITE_OK)
                return rc;
        }
        s->res = PQexecPrepared(p->conn, s->name, s->nparams, (const char *const *)s->values,
                                s->lengths, s->formats, 0);
        st = PQresultStatus(s->res);
        bool again = after_send(p) && attempt == 0;
        if (st == PGRES_TUPLES_OK || st == PGRES_COMMAND_OK)
            break;
        if (!again) {
            rc = fail(q->conn, s->res, s->text);
            PQclear(s->res);
            s->res = NULL;
            return rc;
        }
        PQclear(s->res);
        s->res = NULL;
        revive(p);
    }
    p->changes = atoi(PQcmdTuples(s->res));
    s->rows = st == PGRES_TUPLES_OK ? PQntuples(s->res) : 0;
    int ncols = PQnfields(s->res);
    if (ncols > s->ncols) {
        unsigned char **d = realloc(s->decoded, (size_t)ncols * sizeof *d);
        if (d != NULL)
            s->decoded = d;
        size_t *dl = d ? realloc(s->decoded_len, (size_t)ncols * sizeof *dl) : NULL;
        if (dl == NULL)
            return SQLITE_NOMEM;
        s->decoded_len = dl;
        for (int i = s->ncols; i < ncols; i++)
            s->decoded[i] = NULL;
        s->ncols = ncols;
    }
    return SQLITE_OK;
}

int
pg_step(struct dbq *q)
{
    struct pg_stmt *s = q->pg;
    if (s->rc != SQLITE_OK)
        return s->rc;
    if (s->res == NULL) {
        int rc = execute(q);
        if (rc != SQLITE_OK) {
            s->rc = rc;
            return rc;
        }
    }
    for (int i = 0; i < s->ncols; i++) {
        PQfreemem(s->decoded[i]);
        s->decoded[i] = NULL;
    }
    if (s->row < s->rows)
        s->row++;
    return s->row < s->rows ? SQLITE_ROW : SQLITE_DONE;
}

static bool
have(const struct pg_stmt *s, int i)
{
    return s->res != NULL && s->row >= 0 && s->row < s->rows && i >= 0 && i < s->ncols &&
           !PQgetisnull(s->res, s->row, i);
}

sqlite3_int64
pg_column_int64(struct dbq *q, int i)
{
    struct pg_stmt *s = q->pg;
    if (!have(s, i))
        return 0;
    const char *v = PQgetvalue(s->res, s->row, i);
    if (PQftype(s->res, i) == OID_BOOL)
        return v[0] == 't';
    return strtoll(v, NULL, 10);
}

double
pg_column_double(struct dbq *q, int i)
{
    struct pg_stmt *s = q->pg;
    return have(s, i) ? strtod(PQgetvalue(s->res, s->row, i), NULL) : 0.0;
}

const unsigned char *
pg_column_text(struct dbq *q, int i)
{
    struct pg_stmt *s = q->pg;
    return have(s, i) ? (const unsigned char *)PQgetvalue(s->res, s->row, i) : NULL;
}

/* A bytea column of the current row, decoded from its text form once. */
static const unsigned char *
decoded(struct pg_stmt *s, int i, size_t *len)
{
    if (s->decoded[i] == NULL)
        s->decoded[i] = PQunescapeBytea((const unsigned char *)PQgetvalue(s->res, s->row, i),
                                        &s->decoded_len[i]);
    *len = s->decoded[i] ? s->decoded_len[i] : 0;
    return s->decoded[i];
}

const void *
pg_column_blob(struct dbq *q, int i)
{
    struct pg_stmt *s = q->pg;
    if (!have(s, i))
        return NULL;
    size_t len;
    if (PQftype(s->res, i) == OID_BYTEA)
        return decoded(s, i, &len);
    return PQgetvalue(s->res, s->row, i);
}

int
pg_column_bytes(struct dbq *q, int i)
{
    struct pg_stmt *s = q->pg;
    if (!have(s, i))
        return 0;
    size_t len;
    if (PQftype(s->res, i) == OID_BYTEA) {
        decoded(s, i, &len);
        return (int)len;
    }
    return PQgetlength(s->res, s->row, i);
}

int
pg_column_type(struct dbq *q, int i)
{
    struct pg_stmt *s = q->pg;
    if (!have(s, i))
        return SQLITE_NULL;
    switch (PQftype(s->res, i)) {
    case OID_BOOL:
    case OID_INT2:
    case OID_INT4:
    case OID_INT8:
    case OID_OID:
        return SQLITE_INTEGER;
    case OID_FLOAT4:
    case OID_FLOAT8:
    case OID_NUMERIC:
        return SQLITE_FLOAT;
    case OID_BYTEA:
        return SQLITE_BLOB;
    default:
        return SQLITE_TEXT;
    }
}
