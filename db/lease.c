/* Named leases and their keeper; see db_lease.h. */
#include "db_lease.h"
#include "db_internal.h"

#include <errno.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/random.h>
#include <time.h>
#include <unistd.h>

static char node_id[DB_LEASE_NODE_MAX];
static pthread_once_t node_once = PTHREAD_ONCE_INIT;

static void
make_node_id(void)
{
    unsigned char r[8] = {0};
    if (getrandom(r, sizeof r, 0) != (ssize_t)sizeof r) {
        /* no entropy: the time and pid still tell this process from the others */
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        uint64_t x = (uint64_t)ts.tv_nsec ^ ((uint64_t)ts.tv_sec << 20) ^ (uint64_t)getpid();
        memcpy(r, &x, sizeof r);
    }
    char host[64] = "";
    if (gethostname(host, sizeof host - 1) != 0)
        snprintf(host, sizeof host, "?");
    host[sizeof host - 1] = '\0';
    int n = 0;
    for (size_t i = 0; i < sizeof r; i++)
        n += snprintf(node_id + n, sizeof node_id - (size_t)n, "%02x", r[i]);
    snprintf(node_id + n, sizeof node_id - (size_t)n, " %s:%ld", host, (long)getpid());
}

const char *
db_lease_node(void)
{
    pthread_once(&node_once, make_node_id);
    return node_id;
}

int64_t
db_lease_now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (int64_t)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

/* Inserts lease ?1 for holder ?2 with time to live ?3 at the time NOW, or takes it over when
 * it expired by then, or renews it for its holder (keeping acquired_at). */
#define ACQUIRE_SQL_AT(NOW)                                                                        \
    "INSERT INTO leases (name, holder, expires_at, acquired_at) VALUES (?1, ?2, " NOW              \
    " + ?3, " NOW ") ON CONFLICT (name) DO UPDATE SET holder = excluded.holder, "                  \
    "expires_at = excluded.expires_at, acquired_at = CASE WHEN leases.holder = "                   \
    "excluded.holder THEN leases.acquired_at ELSE excluded.acquired_at END "                       \
    "WHERE leases.holder = excluded.holder OR leases.expires_at <= excluded.acquired_at "          \
    "RETURNING holder"
#define ACQUIRE_SQL ACQUIRE_SQL_AT("?4")
/* PostgreSQL's clock, in Unix milliseconds, one value for the whole statement */
#define ACQUIRE_PG_CLOCK_SQL                                                                       \
    ACQUIRE_SQL_AT("CAST(EXTRACT(EPOCH FROM statement_timestamp()) * 1000 AS bigint)")

enum db_result
db_lease_acquire_at(struct db *db, const char *name, const char *holder, int64_t ttl_ms,
                    int64_t now_ms, bool *held)
{
    *held = false;
    if (holder == NULL)
        holder = db_lease_node();
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    /* One statement: a new lease, an expired one taken over, or our own renewed; a row comes
     * back exactly when the lease is ours. Its clock is the database's on PostgreSQL (the
     * nodes' own clocks may disagree), the bound now_ms otherwise. */
    bool db_clock = now_ms == DB_LEASE_DB_CLOCK && dbc_dialect(w) == DBQ_PG;
    if (now_ms == DB_LEASE_DB_CLOCK)
        now_ms = db_lease_now_ms();
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(w, db_clock ? ACQUIRE_PG_CLOCK_SQL : ACQUIRE_SQL, &st));
    bool got = false;
    if (r == DB_OK) {
        dbq_bind_text(st, 1, name, -1, SQLITE_STATIC);
        dbq_bind_text(st, 2, holder, -1, SQLITE_STATIC);
        dbq_bind_int64(st, 3, ttl_ms);
        if (!db_clock)
            dbq_bind_int64(st, 4, now_ms);
        int rc;
        while ((rc = dbq_step(st)) == SQLITE_ROW)
            got = true;
        r = db_result_of(rc);
    }
    db_finish(st);
    r = db_write_end(db, w, r);
    *held = r == DB_OK && got; /* ours only once committed */
    return r;
}

enum db_result
db_lease_acquire(struct db *db, const char *name, const char *holder, int64_t ttl_ms, bool *held)
{
    return db_lease_acquire_at(db, name, holder, ttl_ms, DB_LEASE_DB_CLOCK, held);
}

enum db_result
db_lease_release(struct db *db, const char *name, const char *holder)
{
    enum db_result r;
    struct dbc *w = db_write_begin(db, &r);
    if (w == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(w, "DELETE FROM leases WHERE name = ?1 AND holder = ?2", &st));
    if (r == DB_OK) {
        dbq_bind_text(st, 1, name, -1, SQLITE_STATIC);
        dbq_bind_text(st, 2, holder != NULL ? holder : db_lease_node(), -1, SQLITE_STATIC);
        r = db_result_of(dbq_step(st));
    }
    db_finish(st);
    return db_write_end(db, w, r);
}

enum db_result
db_lease_holder(struct db *db, const char *name, char *holder, size_t len, int64_t *expires_ms)
{
    enum db_result r;
    struct dbc *c = db_reader_acquire(db, &r);
    if (c == NULL)
        return r;
    struct dbq *st = NULL;
    r = db_result_of(db_prepare(c, "SELECT holder, expires_at FROM leases WHERE name = ?1", &st));
    if (r == DB_OK) {
        dbq_bind_text(st, 1, name, -1, SQLITE_STATIC);
        r = db_row_result(dbq_step(st));
        if (r == DB_OK) {
            snprintf(holder, len, "%s", (const char *)dbq_column_text(st, 0));
            if (expires_ms != NULL)
                *expires_ms = dbq_column_int64(st, 1);
        }
    }
    db_finish(st);
    db_reader_release(db, c);
    return r;
}

/* ---- the keeper ------------------------------------------------------------------------------ */

struct kept {
    char *name;
    struct kept *next;
};

struct db_lease_keeper {
    struct db *db;
    int64_t ttl_ms;
    pthread_t thread;
    pthread_mutex_t lock;  /* the list, stop, stats */
    pthread_cond_t wake;   /* on CLOCK_MONOTONIC */
    pthread_mutex_t renew; /* held across a round of renewals, and by a drop */
    struct kept *kept;
    bool stop;
    struct db_lease_stats stats;
};

/* Renews every kept lease once. The names are copied out, so that takes and drops go on
 * meanwhile; a drop waits for the round (renew lock), so a released lease is not renewed. */
static void
renew_round(struct db_lease_keeper *k)
{
    pthread_mutex_lock(&k->renew);
    pthread_mutex_lock(&k->lock);
    size_t n = 0;
    for (struct kept *e = k->kept; e != NULL; e = e->next)
        n++;
    char **names = n > 0 ? calloc(n, sizeof *names) : NULL;
    size_t m = 0;
    for (struct kept *e = k->kept; names != NULL && e != NULL; e = e->next)
        if ((names[m] = strdup(e->name)) != NULL)
            m++;
    pthread_mutex_unlock(&k->lock);
    for (size_t i = 0; i < m; i++) {
        bool held = false;
        /* a renewal that fails (the database busy) is tried again next round, a third of the
         * time to live later */
        if (db_lease_acquire(k->db, names[i], NULL, k->ttl_ms, &held) == DB_OK && !held) {
            pthread_mutex_lock(&k->lock);
            k->stats.lost++;
            pthread_mutex_unlock(&k->lock);
        }
        free(names[i]);
    }
    free(names);
    pthread_mutex_unlock(&k->renew);
}

static void *
keeper_main(void *arg)
{
    struct db_lease_keeper *k = arg;
    int64_t period = k->ttl_ms / 3 > 0 ? k->ttl_ms / 3 : 1;
    pthread_mutex_lock(&k->lock);
    while (!k->stop) {
        struct timespec until;
        clock_gettime(CLOCK_MONOTONIC, &until);
        until.tv_sec += period / 1000;
        until.tv_nsec += (period % 1000) * 1000000;
        if (until.tv_nsec >= 1000000000) {
            until.tv_sec++;
            until.tv_nsec -= 1000000000;
        }
        int rc = 0;
        while (!k->stop && rc != ETIMEDOUT)
            rc = pthread_cond_timedwait(&k->wake, &k->lock, &until);
        if (k->stop)
            break;
        pthread_mutex_unlock(&k->lock);
        renew_round(k);
        pthread_mutex_lock(&k->lock);
    }
    pthread_mutex_unlock(&k->lock);
    return NULL;
}

struct db_lease_keeper *
db_lease_keeper_new(struct db *db, int64_t ttl_ms)
{
    struct db_lease_keeper *k = calloc(1, sizeof *k);
    if (k == NULL)
        return NULL;
    k->db = db;
    k->ttl_ms = ttl_ms > 0 ? ttl_ms : 1;
    pthread_condattr_t attr;
    pthread_condattr_init(&attr);
    pthread_condattr_setclock(&attr, CLOCK_MONOTONIC);
    pthread_cond_init(&k->wake, &attr);
    pthread_condattr_destroy(&attr);
    pthread_mutex_init(&k->lock, NULL);
    pthread_mutex_init(&k->renew, NULL);
    if (pthread_create(&k->thread, NULL, keeper_main, k) != 0) {
        pthread_cond_destroy(&k->wake);
        pthread_mutex_destroy(&k->lock);
        pthread_mutex_destroy(&k->renew);
        free(k);
        return NULL;
    }
    return k;
}

void
db_lease_keeper_free(struct db_lease_keeper **kp)
{
    struct db_lease_keeper *k = kp ? *kp : NULL;
    if (k == NULL)
        return;
    pthread_mutex_lock(&k->lock);
    k->stop = true;
    pthread_cond_signal(&k->wake);
    pthread_mutex_unlock(&k->lock);
    pthread_join(k->thread, NULL);
    for (struct kept *e = k->kept, *next; e != NULL; e = next) {
        next = e->next;
        (void)db_lease_release(k->db, e->name, NULL); /* else it expires by itself */
        free(e->name);
        free(e);
    }
    pthread_cond_destroy(&k->wake);
    pthread_mutex_destroy(&k->lock);
    pthread_mutex_destroy(&k->renew);
    free(k);
    *kp = NULL;
}

enum db_result
db_lease_take(struct db_lease_keeper *k, const char *name, bool *held)
{
    *held = false;
    struct kept *e = malloc(sizeof *e);
    char *copy = strdup(name);
    if (e == NULL || copy == NULL) {
        free(e);
        free(copy);
        return DB_NOMEM;
    }
    enum db_result r = db_lease_acquire(k->db, name, NULL, k->ttl_ms, held);
    if (r != DB_OK || !*held) {
        free(e);
        free(copy);
        return r;
    }
    e->name = copy;
    pthread_mutex_lock(&k->lock);
    e->next = k->kept;
    k->kept = e;
    k->stats.held++;
    pthread_mutex_unlock(&k->lock);
    return DB_OK;
}

void
db_lease_drop(struct db_lease_keeper *k, const char *name)
{
    pthread_mutex_lock(&k->renew);
    pthread_mutex_lock(&k->lock);
    struct kept *gone = NULL;
    for (struct kept **p = &k->kept; *p != NULL; p = &(*p)->next)
        if (strcmp((*p)->name, name) == 0) {
            gone = *p;
            *p = gone->next;
            k->stats.held--;
            break;
        }
    pthread_mutex_unlock(&k->lock);
    if (gone != NULL)
        (void)db_lease_release(k->db, name, NULL); /* else it expires by itself */
    pthread_mutex_unlock(&k->renew);
    if (gone != NULL) {
        free(gone->name);
        free(gone);
    }
}

void
db_lease_keeper_stats(struct db_lease_keeper *k, struct db_lease_stats *out)
{
    pthread_mutex_lock(&k->lock);
    *out = k->stats;
    pthread_mutex_unlock(&k->lock);
}

int64_t
db_lease_keeper_ttl(const struct db_lease_keeper *k)
{
    return k->ttl_ms;
}
