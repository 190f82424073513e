/* Writes that run while a daemon is killed, and their read back; see kill_writes.h. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <pthread.h>
#include <stdatomic.h>
#include <time.h>

#include "dataset_util.h"
#include "fixtures.h"
#include "kill_writes.h"

unsigned
kw_seed(void)
{
    const char *env = getenv("IDMAT_KILL_SEED");
    if (env != NULL && env[0] != '\0')
        return (unsigned)strtoul(env, NULL, 10);
    return (unsigned)time(NULL) ^ (unsigned)getpid();
}

void
kw_pause_ms(unsigned ms)
{
    struct timespec ts = {(time_t)(ms / 1000), (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

void
kw_check_clean(const char *dir, const char *when)
{
    const char *const args[] = {"check", "--data-dir", dir, NULL};
    char *out = NULL;
    int rc = th_run(args, &out);
    if (rc != 0)
        fail_msg("idmatd check %s: exit %d\n%s", when, rc, out ? out : "");
    free(out);
}

static void
writer_failed(struct kill_writes *w, const char *what, const struct th_response *r)
{
    pthread_mutex_lock(&w->lock);
    if (w->failure[0] == '\0')
        snprintf(w->failure, sizeof w->failure, "%s: %ld %.200s", what, r->status, r->body);
    pthread_mutex_unlock(&w->lock);
    atomic_store(&w->stop, true);
}

/* Runs one write: 1 acknowledged, 0 not (503 while busy), -1 no answer (the kill). */
static int
send_write(struct kill_writes *w, const char *what, const char *method, const char *path,
           const char *const *headers, const void *body, size_t len)
{
    struct th_response r;
    if (th_request(w->s, method, path, headers, body, len, &r) != 0) {
        th_response_free(&r);
        return -1;
    }
    int ok = r.status >= 200 && r.status < 300 ? 1 : 0;
    if (ok)
        atomic_fetch_add(&w->acked, 1);
    if (!ok && r.status != 503)
        writer_failed(w, what, &r);
    th_response_free(&r);
    return ok;
}

/* The outcome of a write to place p of value v. */
static bool
settle(struct kw_place *p, int v, int outcome)
{
    if (outcome == 1) {
        p->acked = v;
        p->inflight = KW_NONE;
    } else if (outcome == -1) {
        p->inflight = v; /* may have landed */
    } else {
        p->inflight = KW_NONE;
    }
    return outcome != -1;
}

static void *
image_writer(void *arg)
{
    struct kill_writes *w = arg;
    unsigned seed = w->seed ^ 0x1111u;
    while (!atomic_load(&w->stop)) {
        unsigned slot = rand_r(&seed) % KW_SLOTS, v = rand_r(&seed) % KW_POOL;
        char path[128];
        snprintf(path, sizeof path, "/v1/projects/k/textures/K%u/images/diffuse_low.jpg", slot);
        w->image[slot].inflight = (int)v;
        if (!settle(&w->image[slot], (int)v,
                    send_write(w, "PUT image", "PUT", path, NULL, w->jpeg[v].data, w->jpeg[v].len)))
            break;
    }
    return NULL;
}

static void *
material_writer(void *arg)
{
    struct kill_writes *w = arg;
    const char *const json[] = {"Content-Type: application/json", NULL};
    for (unsigned seq = 0; !atomic_load(&w->stop); seq++) {
        char name[32], path[96], doc[128];
        snprintf(name, sizeof name, "W%d_%u", w->round, seq);
        snprintf(path, sizeof path, "/v1/projects/k/materials/%s", name);
        snprintf(doc, sizeof doc, "{\"Shininess\":3,\"Extensions\":{\"tag\":\"%s\"}}", name);
        int outcome = send_write(w, "PUT material", "PUT", path, json, doc, strlen(doc));
        if (outcome == 1) {
            pthread_mutex_lock(&w->lock);
            if (w->n_created == w->cap_created) {
                w->cap_created = w->cap_created ? 2 * w->cap_created : 256;
                w->created = realloc(w->created, w->cap_created * sizeof *w->created);
                assert_non_null(w->created);
            }
            snprintf(w->created[w->n_created++], sizeof w->created[0], "%s", name);
            pthread_mutex_unlock(&w->lock);
        }
        if (outcome == -1)
            break;
    }
    return NULL;
}

static void *
index_writer(void *arg)
{
    struct kill_writes *w = arg;
    const char *const json[] = {"Content-Type: application/json", NULL};
    static atomic_int next = 1;
    while (!atomic_load(&w->stop)) {
        int seq = atomic_fetch_add(&next, 1);
        char doc[200];
        snprintf(doc, sizeof doc,
                 "{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"I%d\",\"Shininess\":2}]}", seq);
        w->index.inflight = seq;
        if (!settle(
                &w->index, seq,
                send_write(w, "PUT index", "PUT", "/v1/projects/ix/index", json, doc, strlen(doc))))
            break;
    }
    return NULL;
}

static void *
dataset_writer(void *arg)
{
    struct kill_writes *w = arg;
    unsigned seed = w->seed ^ 0x2222u;
    while (!atomic_load(&w->stop)) {
        int v = (int)(rand_r(&seed) % KW_VARIANTS);
        w->dataset.inflight = v;
        if (!settle(&w->dataset, v,
                    send_write(w, "PUT dataset", "PUT", "/v1/projects/ds/dataset", NULL,
                               w->variant[v].data, w->variant[v].len)))
            break;
    }
    return NULL;
}

void
kw_variant(struct gen_buf *out, int v, const struct gen_buf *img)
{
    char name[16];
    snprintf(name, sizeof name, "V%d", v);
    du_one_texture(out, name, img);
}

/* The bytes at path are one of the candidates (KW_NONE entries skipped): its index, or fails.
 * candidates[0] is the acknowledged value; when it is KW_NONE, a 404 passes too (KW_NONE). */
static int
bytes_are_one_of(const struct th_server *s, const char *path, const struct gen_buf *pool,
                 const int *candidates, size_t n, const char *what)
{
    struct th_response r;
    assert_int_equal(th_request(s, "GET", path, NULL, NULL, 0, &r), 0);
    int found = KW_NONE;
    for (size_t i = 0; r.status == 200 && i < n && found == KW_NONE; i++)
        if (candidates[i] != KW_NONE && r.body_len == pool[candidates[i]].len &&
            memcmp(r.body, pool[candidates[i]].data, r.body_len) == 0)
            found = candidates[i];
    /* nothing acknowledged yet and the write in flight did not land: still nothing there */
    bool absent_ok = candidates[0] == KW_NONE && r.status == 404;
    if (found == KW_NONE && !absent_ok)
        fail_msg("%s: GET %s is %ld with %zu bytes, none of the writes acknowledged or in flight "
                 "(acked %d, in flight %d)",
                 what, path, r.status, r.body_len, candidates[0], n > 1 ? candidates[1] : KW_NONE);
    th_response_free(&r);
    return found;
}

/* The one material name of the project's listing; "" when it has none. */
static void
only_material(const struct th_server *s, const char *project, char *name, size_t n)
{
    char path[96];
    snprintf(path, sizeof path, "/v1/projects/%s/materials", project);
    cJSON *page = tf_get_json(s, path, NULL);
    const cJSON *items = tf_member(page, "items");
    if (cJSON_GetArraySize(items) > 1)
        fail_msg("%s holds %d materials, want the one of a single write", project,
                 cJSON_GetArraySize(items));
    snprintf(name, n, "%s",
             cJSON_GetArraySize(items) == 1 ? tf_str(cJSON_GetArrayItem(items, 0), "name") : "");
    cJSON_Delete(page);
}

/* After a restart: everything acknowledged is there, or what was in flight after it. */
void
kw_verify(struct kill_writes *w, const struct th_server *s)
{
    for (unsigned slot = 0; slot < KW_SLOTS; slot++) {
        struct kw_place *p = &w->image[slot];
        if (p->acked == KW_NONE && p->inflight == KW_NONE)
            continue;
        char path[128];
        snprintf(path, sizeof path, "/v1/projects/k/textures/K%u/images/diffuse_low.jpg", slot);
        int c[2] = {p->acked, p->inflight};
        int now = bytes_are_one_of(s, path, w->jpeg, c, 2, "an image");
        if (p->inflight != KW_NONE) {
            w->cut++;
            w->landed += now != p->acked;
        }
        p->acked = now;
        p->inflight = KW_NONE;
    }
    for (size_t i = 0; i < w->n_created; i++) {
        char path[96];
        snprintf(path, sizeof path, "/v1/projects/k/materials/%s", w->created[i]);
        cJSON *env = tf_get_json(s, path, NULL);
        const cJSON *ext = tf_member(tf_member(env, "document"), "Extensions");
        if (strcmp(tf_str(ext, "tag"), w->created[i]) != 0)
            fail_msg("%s reads back with the tag %s", path, tf_str(ext, "tag"));
        cJSON_Delete(env);
    }
    if (w->index.acked != KW_NONE || w->index.inflight != KW_NONE) {
        char name[64], a[16], b[16];
        only_material(s, "ix", name, sizeof name);
        snprintf(a, sizeof a, "I%d", w->index.acked);
        snprintf(b, sizeof b, "I%d", w->index.inflight);
        w->cut += w->index.inflight != KW_NONE;
        if (strcmp(name, a) == 0 || (w->index.acked == KW_NONE && name[0] == '\0'))
            ;
        else if (w->index.inflight != KW_NONE && strcmp(name, b) == 0) {
            w->index.acked = w->index.inflight;
            w->landed++;
        } else
            fail_msg("the index of ix names %s, want %s (acknowledged) or %s (in flight)", name, a,
                     b);
        w->index.inflight = KW_NONE;
    }
    if (w->dataset.acked != KW_NONE || w->dataset.inflight != KW_NONE) {
        char name[64];
        only_material(s, "ds", name, sizeof name);
        int v = name[0] == 'V' ? atoi(name + 1) : KW_NONE;
        if (v != w->dataset.acked && (v == KW_NONE || v != w->dataset.inflight))
            fail_msg("ds holds '%s', want V%d (acknowledged) or V%d (in flight)", name,
                     w->dataset.acked, w->dataset.inflight);
        if (w->dataset.inflight != KW_NONE) {
            w->cut++;
            w->landed += v != w->dataset.acked;
        }
        if (v != KW_NONE) {
            int c[1] = {v};
            bytes_are_one_of(s, "/v1/projects/ds/textures/Oak/images/diffuse_low.jpg", w->jpeg, c,
                             1, "the data set's image");
        }
        w->dataset.acked = v;
        w->dataset.inflight = KW_NONE;
    }
}

void
kw_init(struct kill_writes *w, struct th_server *s)
{
    memset(w, 0, sizeof *w);
    w->s = s;
    pthread_mutex_init(&w->lock, NULL);
    for (int i = 0; i < KW_POOL; i++)
        du_jpeg(&w->jpeg[i], 256 + 8 * (uint32_t)i, 256, 0);
    for (int v = 0; v < KW_VARIANTS; v++)
        kw_variant(&w->variant[v], v, &w->jpeg[v]);
    for (int i = 0; i < KW_SLOTS; i++)
        w->image[i] = (struct kw_place){KW_NONE, KW_NONE};
    w->index = w->dataset = (struct kw_place){KW_NONE, KW_NONE};
}

void
kw_create_projects(const struct th_server *s)
{
    tf_project(s, "k");
    tf_project(s, "ix");
    tf_project(s, "ds");
    for (int i = 0; i < KW_SLOTS; i++) {
        char path[64];
        snprintf(path, sizeof path, "/v1/projects/k/textures/K%d", i);
        tf_call(s, "PUT", path, "{}", NULL, 201, NULL);
    }
}

void
kw_start(struct kill_writes *w, int round, unsigned seed)
{
    w->round = round;
    w->seed = seed;
    atomic_store(&w->stop, false);
    void *(*fn[4])(void *) = {image_writer, material_writer, index_writer, dataset_writer};
    for (int i = 0; i < 4; i++)
        assert_int_equal(pthread_create(&w->threads[i], NULL, fn[i], w), 0);
}

void
kw_stop(struct kill_writes *w)
{
    atomic_store(&w->stop, true);
    for (int i = 0; i < 4; i++)
        pthread_join(w->threads[i], NULL);
    if (w->failure[0] != '\0')
        fail_msg("round %d (seed %u): a write answered %s", w->round, w->seed, w->failure);
}

void
kw_cleanup(struct kill_writes *w)
{
    for (int i = 0; i < KW_POOL; i++)
        gen_buf_free(&w->jpeg[i]);
    for (int v = 0; v < KW_VARIANTS; v++)
        gen_buf_free(&w->variant[v]);
    free(w->created);
    w->created = NULL;
    pthread_mutex_destroy(&w->lock);
}
