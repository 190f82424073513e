/*
 * Load on one project: 32 writers doing If-Match read-modify-writes on a few shared materials
 * (and creating materials of their own), readers reading them, and slow clients trickling
 * their heads and bodies, all at once, for a fixed number of requests.
 *
 * What must hold: no answer is a 5xx (a busy database never reaches a client) and a write is
 * 2xx or, for a stale If-Match, 412; every acknowledged write is readable afterwards; no update
 * is lost: the acknowledged writes of each shared material form one chain, each built on the
 * revision the one before it made, and the material ends as the last of them; revisions are
 * never given twice; a reader never sees a material go back (readers read the materials and
 * the change feed; not the index, which is cut off when the project changes while it is sent); the
 * slow clients are cut off by
 * --header-timeout and --min-body-rate while the others finish; the daemon's peak memory stays
 * bounded. No timings are asserted.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>
#include <cmocka.h>

#include "fixtures.h"
#include "harness.h"

enum {
    WRITERS = 32,
    ROUNDS = 24,   /* read-modify-writes per writer */
    SHARED = 4,    /* materials all writers fight over */
    OWN_EVERY = 4, /* every 4th round a writer also creates a material of its own */
    READERS = 6,
    READS = 200, /* requests per reader */
    SLOW_HEADS = 8,
    SLOW_BODIES = 4,
};

/* The daemon's peak resident set after all of it, in kB: about 23 MB. Under AddressSanitizer
 * freed memory sits in its quarantine (up to 256 MB) and every block has its shadow. */
#if defined(__SANITIZE_ADDRESS__)
#define MAX_HWM_KB (768 * 1024)
#else
#define MAX_HWM_KB (96 * 1024)
#endif

static struct th_server server;

/* An acknowledged If-Match write: on which revision it was based and which it made. */
struct ack {
    int entity;
    int64_t base, revision;
    int writer, round;
};

struct writer {
    pthread_t thread;
    int id;
    struct ack acks[ROUNDS];
    int n_acks, conflicts;
    int64_t own_revisions[ROUNDS];
    int n_own;
    char failure[400]; /* the first thing that went wrong, for the main thread to report */
};

struct reader {
    pthread_t thread;
    int reads;
    char failure[400];
};

static void
failed(char *failure, const char *what, const struct th_response *r)
{
    if (failure[0] == '\0')
        snprintf(failure, 400, "%s: status %ld: %.200s", what, r ? r->status : -1L,
                 r && r->body ? r->body : "");
}

/* The revision of an entity answer (GET or PUT); -1 when the body has none. */
static int64_t
revision_of(const struct th_response *r)
{
    cJSON *doc = cJSON_Parse(r->body);
    const cJSON *rev = cJSON_GetObjectItemCaseSensitive(doc, "revision");
    int64_t v = cJSON_IsNumber(rev) ? (int64_t)rev->valuedouble : -1;
    cJSON_Delete(doc);
    return v;
}

static void
shared_path(char *buf, size_t n, int entity)
{
    snprintf(buf, n, "/v1/projects/Load/materials/Shared%d", entity);
}

static void *
write_loop(void *arg)
{
    struct writer *w = arg;
    th_keep_alive(true); /* a connection of its own, as a writing client has */
    for (int round = 0; round < ROUNDS && w->failure[0] == '\0'; round++) {
        int entity = (w->id + round) % SHARED;
        char path[96], etag[96], if_match[128], body[160];
        shared_path(path, sizeof path, entity);
        struct th_response r;
        if (th_request(&server, "GET", path, NULL, NULL, 0, &r) != 0 || r.status != 200 ||
            th_header(&r, "ETag", etag, sizeof etag) == NULL) {
            failed(w->failure, "GET before the write", &r);
            th_response_free(&r);
            break;
        }
        int64_t base = revision_of(&r);
        th_response_free(&r);
        snprintf(if_match, sizeof if_match, "If-Match: %s", etag);
        const char *headers[] = {"Content-Type: application/json", if_match, NULL};
        int n =
            snprintf(body, sizeof body,
                     "{\"Shininess\":%d,\"Extensions\":{\"load\":{\"writer\":%d,\"round\":%d}}}",
                     1 + (w->id + round) % 100, w->id, round);
        if (th_request(&server, "PUT", path, headers, body, (size_t)n, &r) != 0) {
            failed(w->failure, "PUT: no answer", NULL);
            break;
        }
        if (r.status == 200) {
            w->acks[w->n_acks++] = (struct ack){entity, base, revision_of(&r), w->id, round};
        } else if (r.status == 412) {
            w->conflicts++;
        } else {
            failed(w->failure, "If-Match PUT", &r);
        }
        th_response_free(&r);
        if (round % OWN_EVERY != 0)
            continue;
        /* a material of its own, created once: must be there afterwards */
        snprintf(path, sizeof path, "/v1/projects/Load/materials/Own%d_%d", w->id, round);
        const char *create[] = {"Content-Type: application/json", "If-None-Match: *", NULL};
        n = snprintf(body, sizeof body, "{\"Extensions\":{\"load\":{\"writer\":%d,\"round\":%d}}}",
                     w->id, round);
        if (th_request(&server, "PUT", path, create, body, (size_t)n, &r) != 0 || r.status != 201)
            failed(w->failure, "create", &r);
        else
            w->own_revisions[w->n_own++] = revision_of(&r);
        th_response_free(&r);
    }
    th_keep_alive(false);
    return NULL;
}

static void *
read_loop(void *arg)
{
    struct reader *rd = arg;
    int64_t seen[SHARED] = {0};
    th_keep_alive(true);
    for (int i = 0; i < READS && rd->failure[0] == '\0'; i++) {
        int entity = i % SHARED;
        char path[96];
        if (i % 10 == 9)
            snprintf(path, sizeof path, "/v1/projects/Load/changes?since=0&limit=50");
        else
            shared_path(path, sizeof path, entity);
        struct th_response r;
        if (th_request(&server, "GET", path, NULL, NULL, 0, &r) != 0 || r.status != 200) {
            failed(rd->failure, path, &r);
        } else if (i % 10 != 9) {
            int64_t rev = revision_of(&r);
            if (rev < seen[entity])
                failed(rd->failure, "a material went back to an older revision", &r);
            seen[entity] = rev;
        }
        th_response_free(&r);
        rd->reads++;
    }
    th_keep_alive(false);
    return NULL;
}

/* The slow clients: heads trickled a byte at a time, bodies at 500 bytes/s, each from an
 * address of its own kind, until the server has closed every one (bounded: 150 rounds). */
struct slow {
    pthread_t thread;
    atomic_bool open; /* every connection is made */
    int still_open;   /* at the end */
    char failure[400];
};

static void *
slow_loop(void *arg)
{
    struct slow *sl = arg;
    int fds[SLOW_HEADS + SLOW_BODIES];
    static const char head[] = "GET /v1 HTTP/1.1\r\nHost: x\r\nX-Slow: ";
    char put[512];
    int put_len = snprintf(put, sizeof put,
                           "PUT /v1/projects/Load/materials/Slow HTTP/1.1\r\nHost: x\r\n"
                           "Authorization: Bearer %s\r\nContent-Type: application/json\r\n"
                           "Content-Length: 60000\r\n\r\n{\"Extensions\":{\"pad\":\"",
                           server.token);
    for (int i = 0; i < SLOW_HEADS + SLOW_BODIES; i++) {
        bool body = i >= SLOW_HEADS;
        fds[i] = th_connect_from(&server, body ? "127.0.0.3" : "127.0.0.2");
        if (fds[i] < 0 || (body ? send(fds[i], put, (size_t)put_len, MSG_NOSIGNAL) != put_len
                                : send(fds[i], head, 1, MSG_NOSIGNAL) != 1)) {
            snprintf(sl->failure, sizeof sl->failure, "slow connection %d could not be made", i);
            for (int j = 0; j <= i; j++)
                if (fds[j] >= 0)
                    close(fds[j]);
            atomic_store(&sl->open, true);
            return NULL;
        }
    }
    atomic_store(&sl->open, true);
    static const char filler[100] =
        "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa"
        "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa";
    int open = SLOW_HEADS + SLOW_BODIES;
    for (int round = 0; round < 150 && open > 0; round++) {
        usleep(200 * 1000);
        open = 0;
        for (int i = 0; i < SLOW_HEADS + SLOW_BODIES; i++) {
            if (fds[i] < 0)
                continue;
            const char *more = i < SLOW_HEADS ? "a" : filler;
            size_t len = i < SLOW_HEADS ? 1 : sizeof filler;
            if (th_closed_by_server(fds[i]) ||
                send(fds[i], more, len, MSG_NOSIGNAL) != (ssize_t)len) {
                close(fds[i]);
                fds[i] = -1;
            } else {
                open++;
            }
        }
    }
    for (int i = 0; i < SLOW_HEADS + SLOW_BODIES; i++)
        if (fds[i] >= 0)
            close(fds[i]);
    sl->still_open = open;
    return NULL;
}

static int
cmp_ack(const void *a, const void *b)
{
    const struct ack *x = a, *y = b;
    if (x->entity != y->entity)
        return x->entity - y->entity;
    return (x->revision > y->revision) - (x->revision < y->revision);
}

static int
cmp_int64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

/* The number document.Extensions.load.<key> of an entity answer; fails the test when missing. */
static int
load_member(const cJSON *doc, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(doc, "document");
    v = cJSON_GetObjectItemCaseSensitive(v, "Extensions");
    v = cJSON_GetObjectItemCaseSensitive(v, "load");
    v = cJSON_GetObjectItemCaseSensitive(v, key);
    assert_true(cJSON_IsNumber(v));
    return v->valueint;
}

/* The revision of a GET of path and the writer and round of its Extensions.load. */
static void
marker_of(const char *path, int64_t *revision, int *writer, int *round)
{
    cJSON *doc = tf_get_json(&server, path, NULL);
    *writer = load_member(doc, "writer");
    *round = load_member(doc, "round");
    const cJSON *rev = cJSON_GetObjectItemCaseSensitive(doc, "revision");
    assert_true(cJSON_IsNumber(rev));
    *revision = (int64_t)rev->valuedouble;
    cJSON_Delete(doc);
}

static void
test_writers_readers_and_slow_clients(void **state)
{
    tf_project(&server, "Load");
    int64_t initial[SHARED];
    for (int k = 0; k < SHARED; k++) {
        char path[96];
        shared_path(path, sizeof path, k);
        struct th_response r;
        tf_call(&server, "PUT", path, "{\"Shininess\":1}", NULL, 201, &r);
        initial[k] = revision_of(&r);
        th_response_free(&r);
    }
    int64_t before = th_metric(&server, "idmatd_db_committed_writes_total");
    long long commits0 = th_metric(&server, "idmatd_db_commits_total");

    struct slow slow = {0};
    assert_int_equal(pthread_create(&slow.thread, NULL, slow_loop, &slow), 0);
    while (!atomic_load(&slow.open))
        usleep(10 * 1000);
    struct writer *w = calloc(WRITERS, sizeof *w);
    struct reader rd[READERS];
    memset(rd, 0, sizeof rd);
    assert_non_null(w);
    for (int i = 0; i < WRITERS; i++) {
        w[i].id = i;
        assert_int_equal(pthread_create(&w[i].thread, NULL, write_loop, &w[i]), 0);
    }
    for (int i = 0; i < READERS; i++)
        assert_int_equal(pthread_create(&rd[i].thread, NULL, read_loop, &rd[i]), 0);
    for (int i = 0; i < WRITERS; i++)
        pthread_join(w[i].thread, NULL);
    for (int i = 0; i < READERS; i++)
        pthread_join(rd[i].thread, NULL);
    pthread_join(slow.thread, NULL);

    /* every answer was a 2xx or a 412 */
    int acks = 0, conflicts = 0, own = 0, reads = 0;
    for (int i = 0; i < WRITERS; i++) {
        if (w[i].failure[0] != '\0') {
            th_dump_log(&server);
            fail_msg("writer %d: %s", i, w[i].failure);
        }
        acks += w[i].n_acks;
        conflicts += w[i].conflicts;
        own += w[i].n_own;
    }
    for (int i = 0; i < READERS; i++) {
        if (rd[i].failure[0] != '\0')
            fail_msg("reader %d: %s", i, rd[i].failure);
        reads += rd[i].reads;
    }
    assert_int_equal(reads, READERS * READS);
    assert_int_equal(acks + conflicts, WRITERS * ROUNDS);
    assert_int_equal(own, WRITERS * ((ROUNDS + OWN_EVERY - 1) / OWN_EVERY));
    assert_true(acks >= SHARED);

    /* no lost update: per material, the acknowledged writes form one chain from its first
     * revision, and it ends as the last of them */
    struct ack *all = calloc((size_t)acks, sizeof *all);
    int64_t *revs = calloc((size_t)(acks + own), sizeof *revs);
    assert_non_null(all);
    assert_non_null(revs);
    int n = 0, m = 0;
    for (int i = 0; i < WRITERS; i++) {
        memcpy(all + n, w[i].acks, (size_t)w[i].n_acks * sizeof *all);
        n += w[i].n_acks;
        memcpy(revs + m, w[i].own_revisions, (size_t)w[i].n_own * sizeof *revs);
        m += w[i].n_own;
    }
    for (int i = 0; i < acks; i++)
        revs[m++] = all[i].revision;
    qsort(all, (size_t)acks, sizeof *all, cmp_ack);
    for (int i = 0, k = -1; i < acks; i++) {
        int64_t want = all[i].entity != k ? initial[all[i].entity] : all[i - 1].revision;
        if (all[i].base != want)
            fail_msg("Shared%d: the write of revision %lld was based on %lld, but the write "
                     "acknowledged before it made %lld: an update was lost",
                     all[i].entity, (long long)all[i].revision, (long long)all[i].base,
                     (long long)want);
        k = all[i].entity;
        bool last = i + 1 == acks || all[i + 1].entity != k;
        if (!last)
            continue;
        char path[96];
        shared_path(path, sizeof path, k);
        int64_t rev;
        int writer, round;
        marker_of(path, &rev, &writer, &round);
        assert_int_equal(rev, all[i].revision);
        assert_int_equal(writer, all[i].writer);
        assert_int_equal(round, all[i].round);
    }
    /* every revision answered was answered once */
    qsort(revs, (size_t)m, sizeof *revs, cmp_int64);
    for (int i = 1; i < m; i++)
        if (revs[i] == revs[i - 1])
            fail_msg("revision %lld was answered twice", (long long)revs[i]);
    /* every material created is there, with what its writer sent */
    for (int i = 0; i < WRITERS; i++)
        for (int round = 0; round < ROUNDS; round += OWN_EVERY) {
            char path[96];
            snprintf(path, sizeof path, "/v1/projects/Load/materials/Own%d_%d", i, round);
            int64_t rev;
            int writer, got_round;
            marker_of(path, &rev, &writer, &got_round);
            assert_int_equal(writer, i);
            assert_int_equal(got_round, round);
        }
    /* the database committed every acknowledged write (the slow PUT none) */
    long long committed = th_metric(&server, "idmatd_db_committed_writes_total") - before;
    assert_int_equal(committed, acks + own);
    long long commits = th_metric(&server, "idmatd_db_commits_total") - commits0;
    print_message("%d If-Match writes acknowledged, %d answered 412, %d created, %d reads; "
                  "%lld writes in %lld commits (most in one: %lld)\n",
                  acks, conflicts, own, reads, committed, commits,
                  th_metric(&server, "idmatd_db_commit_writes_max"));

    /* the slow clients were cut off, by the timeouts */
    if (slow.failure[0] != '\0')
        fail_msg("%s", slow.failure);
    assert_int_equal(slow.still_open, 0);
    assert_true(
        th_log_wait(&server, "closed slow connections", "head past --header-timeout", 5000));
    assert_true(th_log_wait(&server, "body below --min-body-rate", NULL, 0));
    struct th_response r;
    assert_int_equal(
        th_request(&server, "GET", "/v1/projects/Load/materials/Slow", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 404);
    th_response_free(&r);

    long hwm = th_proc_kb(server.pid, "VmHWM");
    print_message("idmatd VmHWM %ld kB\n", hwm);
    assert_true(hwm < MAX_HWM_KB);
    free(revs);
    free(all);
    free(w);
}

static int
start(void **state)
{
    static const char *const extra[] = {"--header-timeout", "2", "--min-body-rate", "4096", NULL};
    return th_group_start(state, &server, extra);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_writers_readers_and_slow_clients),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
