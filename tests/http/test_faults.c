/*
 * Crashes and a failing disk, against the real idmatd (label fault):
 *   - SIGKILL at a random moment while uploads, material writes, index replacements and
 *     data-set imports run at once, many rounds on one data directory: after every restart
 *     `idmatd check` is clean and every write answered 2xx reads back unchanged (the bytes of
 *     an image, the tag of a document), unless a later write to the same place was in flight
 *     at the kill, which may then have landed instead; a write answered otherwise left
 *     nothing. The seed is printed; IDMAT_KILL_SEED=<seed> replays a run and
 *     IDMAT_KILL_ROUNDS=<n> sets the number of rounds (default 24).
 *   - a full disk (the data directory on a small tmpfs): every kind of write answers 507 with
 *     Retry-After, reads go on, the project reads as before, and once space is back the same
 *     writes succeed on the same server; `idmatd check` is clean.
 *   - a read-only data directory (a read-only tmpfs) at start: exit 2 with a message naming it.
 * Mounting needs root (or CAP_SYS_ADMIN): the two tmpfs cases run as `test_faults disk`
 * (ctest test_http_faults_disk), which exits 77, a skip, where mounting is refused.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <sys/mount.h>
#include <time.h>

#include "dataset_util.h"
#include "fixtures.h"

static void
pause_ms(unsigned ms)
{
    struct timespec ts = {(time_t)(ms / 1000), (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

static void
rm_rf(const char *dir)
{
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
}

static void
check_clean(const char *dir, const char *when)
{
    const char *const args[] = {"check", "--data-dir", dir, NULL};
    char *out = NULL;
    int rc = th_run(args, &out);
    if (rc != 0)
        fail_msg("idmatd check %s: exit %d\n%s", when, rc, out ? out : "");
    free(out);
}

/* ---- SIGKILL rounds -------------------------------------------------------------------------- */

#define POOL 6     /* distinct JPEGs the writers choose from */
#define SLOTS 3    /* textures K0..K2 of project k, each with one diffuse_low.jpg */
#define VARIANTS 3 /* data sets the importer alternates */
#define NONE (-1)

/* What one place holds: the last value acknowledged (2xx) and the one in flight at the kill,
 * which may have landed too. Values are small numbers (a pool index, a sequence number). */
struct place {
    int acked, inflight;
};

struct rounds {
    struct th_server *s;
    atomic_bool stop;
    struct gen_buf jpeg[POOL];
    struct gen_buf variant[VARIANTS];
    unsigned seed;
    int round;
    struct place image[SLOTS];
    struct place index;   /* the sequence number named by ix's one material */
    struct place dataset; /* the variant ds holds */
    /* materials W<round>_<seq> of project k, each written once: the acknowledged ones */
    pthread_mutex_t lock;
    char (*created)[32];
    size_t n_created, cap_created;
    char failure[300]; /* the first unexpected answer a writer saw */
    atomic_uint acked; /* writes answered 2xx, over all rounds */
    unsigned cut;      /* writes in flight at a kill */
    unsigned landed;   /* ... of which the restart found applied */
};

static void
writer_failed(struct rounds *w, const char *what, const struct th_response *r)
{
    pthread_mutex_lock(&w->lock);
    if (w->failure[0] == '\0')
        snprintf(w->failure, sizeof w->failure, "%s: %ld %.200s", what, r->status, r->body);
    pthread_mutex_unlock(&w->lock);
    atomic_store(&w->stop, true);
}

/* Runs one write: 1 acknowledged, 0 not (503 while busy), -1 no answer (the kill). */
static int
send_write(struct rounds *w, const char *what, const char *method, const char *path,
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
settle(struct place *p, int v, int outcome)
{
    if (outcome == 1) {
        p->acked = v;
        p->inflight = NONE;
    } else if (outcome == -1) {
        p->inflight = v; /* may have landed */
    } else {
        p->inflight = NONE;
    }
    return outcome != -1;
}

static void *
image_writer(void *arg)
{
    struct rounds *w = arg;
    unsigned seed = w->seed ^ 0x1111u;
    while (!atomic_load(&w->stop)) {
        unsigned slot = rand_r(&seed) % SLOTS, v = rand_r(&seed) % POOL;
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
    struct rounds *w = arg;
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
    struct rounds *w = arg;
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
    struct rounds *w = arg;
    unsigned seed = w->seed ^ 0x2222u;
    while (!atomic_load(&w->stop)) {
        int v = (int)(rand_r(&seed) % VARIANTS);
        w->dataset.inflight = v;
        if (!settle(&w->dataset, v,
                    send_write(w, "PUT dataset", "PUT", "/v1/projects/ds/dataset", NULL,
                               w->variant[v].data, w->variant[v].len)))
            break;
    }
    return NULL;
}

/* Variant v: material V<v> on texture Oak, whose diffuse_low.jpg is img. */
static void
variant(struct gen_buf *out, int v, const struct gen_buf *img)
{
    char name[16];
    snprintf(name, sizeof name, "V%d", v);
    du_one_texture(out, name, img);
}

/* The bytes at path are one of the candidates (NONE entries skipped): its index, or fails.
 * candidates[0] is the acknowledged value; when it is NONE, a 404 passes too (NONE). */
static int
bytes_are_one_of(const struct th_server *s, const char *path, const struct gen_buf *pool,
                 const int *candidates, size_t n, const char *what)
{
    struct th_response r;
    assert_int_equal(th_request(s, "GET", path, NULL, NULL, 0, &r), 0);
    int found = NONE;
    for (size_t i = 0; r.status == 200 && i < n && found == NONE; i++)
        if (candidates[i] != NONE && r.body_len == pool[candidates[i]].len &&
            memcmp(r.body, pool[candidates[i]].data, r.body_len) == 0)
            found = candidates[i];
    /* nothing acknowledged yet and the write in flight did not land: still nothing there */
    bool absent_ok = candidates[0] == NONE && r.status == 404;
    if (found == NONE && !absent_ok)
        fail_msg("%s: GET %s is %ld with %zu bytes, none of the writes acknowledged or in flight "
                 "(acked %d, in flight %d)",
                 what, path, r.status, r.body_len, candidates[0], n > 1 ? candidates[1] : NONE);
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
static void
verify(struct rounds *w)
{
    const struct th_server *s = w->s;
    for (unsigned slot = 0; slot < SLOTS; slot++) {
        struct place *p = &w->image[slot];
        if (p->acked == NONE && p->inflight == NONE)
            continue;
        char path[128];
        snprintf(path, sizeof path, "/v1/projects/k/textures/K%u/images/diffuse_low.jpg", slot);
        int c[2] = {p->acked, p->inflight};
        int now = bytes_are_one_of(s, path, w->jpeg, c, 2, "an image");
        if (p->inflight != NONE) {
            w->cut++;
            w->landed += now != p->acked;
        }
        p->acked = now;
        p->inflight = NONE;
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
    if (w->index.acked != NONE || w->index.inflight != NONE) {
        char name[64], a[16], b[16];
        only_material(s, "ix", name, sizeof name);
        snprintf(a, sizeof a, "I%d", w->index.acked);
        snprintf(b, sizeof b, "I%d", w->index.inflight);
        w->cut += w->index.inflight != NONE;
        if (strcmp(name, a) == 0 || (w->index.acked == NONE && name[0] == '\0'))
            ;
        else if (w->index.inflight != NONE && strcmp(name, b) == 0) {
            w->index.acked = w->index.inflight;
            w->landed++;
        } else
            fail_msg("the index of ix names %s, want %s (acknowledged) or %s (in flight)", name, a,
                     b);
        w->index.inflight = NONE;
    }
    if (w->dataset.acked != NONE || w->dataset.inflight != NONE) {
        char name[64];
        only_material(s, "ds", name, sizeof name);
        int v = name[0] == 'V' ? atoi(name + 1) : NONE;
        if (v != w->dataset.acked && (v == NONE || v != w->dataset.inflight))
            fail_msg("ds holds '%s', want V%d (acknowledged) or V%d (in flight)", name,
                     w->dataset.acked, w->dataset.inflight);
        if (w->dataset.inflight != NONE) {
            w->cut++;
            w->landed += v != w->dataset.acked;
        }
        if (v != NONE) {
            int c[1] = {v};
            bytes_are_one_of(s, "/v1/projects/ds/textures/Oak/images/diffuse_low.jpg", w->jpeg, c,
                             1, "the data set's image");
        }
        w->dataset.acked = v;
        w->dataset.inflight = NONE;
    }
}

static void
test_sigkill_rounds(void **state)
{
    (void)state;
    unsigned seed = (unsigned)time(NULL) ^ (unsigned)getpid();
    const char *env = getenv("IDMAT_KILL_SEED");
    if (env != NULL && env[0] != '\0')
        seed = (unsigned)strtoul(env, NULL, 10);
    int n_rounds = 24;
    env = getenv("IDMAT_KILL_ROUNDS");
    if (env != NULL && atoi(env) > 0)
        n_rounds = atoi(env);
    print_message("SIGKILL rounds: %d, seed %u (replay: IDMAT_KILL_SEED=%u)\n", n_rounds, seed,
                  seed);

    char dir[] = "/tmp/idmat_kill_XXXXXX";
    assert_non_null(mkdtemp(dir));
    struct th_server s;
    static struct rounds w;
    memset(&w, 0, sizeof w);
    w.s = &s;
    pthread_mutex_init(&w.lock, NULL);
    for (int i = 0; i < POOL; i++)
        du_jpeg(&w.jpeg[i], 256 + 8 * (uint32_t)i, 256, 0);
    for (int v = 0; v < VARIANTS; v++)
        variant(&w.variant[v], v, &w.jpeg[v]);
    for (int i = 0; i < SLOTS; i++)
        w.image[i] = (struct place){NONE, NONE};
    w.index = w.dataset = (struct place){NONE, NONE};

    th_server_start(&s, dir, NULL);
    tf_project(&s, "k");
    tf_project(&s, "ix");
    tf_project(&s, "ds");
    for (int i = 0; i < SLOTS; i++) {
        char path[64];
        snprintf(path, sizeof path, "/v1/projects/k/textures/K%d", i);
        tf_call(&s, "PUT", path, "{}", NULL, 201, NULL);
    }
    for (w.round = 0; w.round < n_rounds; w.round++) {
        w.seed = seed + (unsigned)w.round * 7919u;
        unsigned r = w.seed;
        unsigned delay = 20 + (unsigned)(rand_r(&r) % 280);
        atomic_store(&w.stop, false);
        pthread_t t[4];
        void *(*fn[4])(void *) = {image_writer, material_writer, index_writer, dataset_writer};
        for (int i = 0; i < 4; i++)
            assert_int_equal(pthread_create(&t[i], NULL, fn[i], &w), 0);
        pause_ms(delay);
        assert_int_equal(th_server_kill(&s), 137);
        atomic_store(&w.stop, true);
        for (int i = 0; i < 4; i++)
            pthread_join(t[i], NULL);
        if (w.failure[0] != '\0')
            fail_msg("round %d (seed %u): a write answered %s", w.round, seed, w.failure);

        char when[64];
        snprintf(when, sizeof when, "after the kill of round %d (seed %u)", w.round, seed);
        check_clean(dir, when);
        th_server_start(&s, dir, NULL);
        verify(&w);
    }
    print_message("%u writes acknowledged (%zu new materials) and read back; %u images, "
                  "indexes and imports in flight at a kill, %u of them found applied\n",
                  atomic_load(&w.acked), w.n_created, w.cut, w.landed);
    assert_int_equal(th_server_stop(&s), 0);
    check_clean(dir, "at the end");
    th_server_cleanup(&s);
    rm_rf(dir);
    for (int i = 0; i < POOL; i++)
        gen_buf_free(&w.jpeg[i]);
    for (int v = 0; v < VARIANTS; v++)
        gen_buf_free(&w.variant[v]);
    free(w.created);
    pthread_mutex_destroy(&w.lock);
}

/* ---- a full disk ----------------------------------------------------------------------------- */

static void
expect_507(const struct th_response *r, const char *what)
{
    if (r->status != 507)
        fail_msg("%s on a full disk: %ld, want 507: %.300s", what, r->status, r->body);
    th_assert_problem(r, 507, NULL, NULL, NULL);
    char ra[32];
    if (th_header(r, "Retry-After", ra, sizeof ra) == NULL)
        fail_msg("%s on a full disk: 507 without Retry-After", what);
}

static void
test_disk_full(void **state)
{
    (void)state;
    char dir[64];
    tf_tmpfs_mount("16m", dir, sizeof dir);
    struct th_server s;
    th_server_start(&s, dir, NULL);
    tf_project(&s, "f");
    tf_project(&s, "ds");
    tf_call(&s, "PUT", "/v1/projects/f/textures/Oak", "{}", NULL, 201, NULL);
    tf_call(&s, "PUT", "/v1/projects/f/materials/Kept", "{\"Shininess\":2}", NULL, 201, NULL);
    struct gen_buf small, big, set, set2;
    du_jpeg(&small, 256, 256, 0);
    du_jpeg(&big, 1024, 1024, 0);
    variant(&set, 0, &small);
    variant(&set2, 1, &big);
    struct th_response r;
    assert_int_equal(th_request(&s, "PUT", "/v1/projects/f/textures/Oak/images/diffuse_low.jpg",
                                NULL, (const char *)small.data, small.len, &r),
                     0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    du_put(&s, "ds", "", &set, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    char *f_before = du_snapshot(&s, "f"), *ds_before = du_snapshot(&s, "ds");

    char ballast[300];
    tf_fill_disk(dir, 0, ballast, sizeof ballast);

    /* JSON writes: SQLite may still have free pages for the first ones, never a 500 */
    char *doc = tf_padded("{\"Shininess\":2,\"Extensions\":{\"pad\":\"", 200000, "\"}}");
    tf_put_until_full(&s, "f", doc);
    free(f_before);
    f_before = du_snapshot(&s, "f"); /* what did fit stays */
    char *index =
        tf_padded("{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"Kept\",\"Shininess\":2,"
                  "\"Extensions\":{\"pad\":\"",
                  400000, "\"}}]}");
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/ds/index", index, &r), 0);
    expect_507(&r, "PUT index");
    th_response_free(&r);
    assert_int_equal(th_request(&s, "PUT", "/v1/projects/f/textures/Oak/images/diffuse_std.jpg",
                                NULL, (const char *)big.data, big.len, &r),
                     0);
    expect_507(&r, "PUT image");
    th_response_free(&r);
    du_put(&s, "ds", "", &set2, &r);
    expect_507(&r, "PUT dataset");
    th_response_free(&r);

    /* reads go on, and nothing changed */
    struct th_response img;
    du_get(&s, "/v1/projects/f/textures/Oak/images/diffuse_low.jpg", &img);
    assert_int_equal(img.body_len, small.len);
    assert_memory_equal(img.body, small.data, small.len);
    th_response_free(&img);
    char *f_full = du_snapshot(&s, "f"), *ds_full = du_snapshot(&s, "ds");
    assert_string_equal(f_before, f_full);
    assert_string_equal(ds_before, ds_full);

    /* space back: the same writes succeed, no restart */
    unlink(ballast);
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/f/materials/After", doc, &r), 0);
    if (r.status != 201)
        fail_msg("after space was freed the write answered %ld: %s", r.status, r.body);
    th_response_free(&r);
    assert_int_equal(th_request(&s, "PUT", "/v1/projects/f/textures/Oak/images/diffuse_std.jpg",
                                NULL, (const char *)big.data, big.len, &r),
                     0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    du_put(&s, "ds", "", &set2, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    tf_call(&s, "GET", "/v1/projects/ds/materials/V1", NULL, NULL, 200, NULL);
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/ds/index", index, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&s), 0);
    check_clean(dir, "after the disk was full");
    th_server_cleanup(&s);
    free(doc);
    free(index);
    free(f_before);
    free(ds_before);
    free(f_full);
    free(ds_full);
    gen_buf_free(&small);
    gen_buf_free(&big);
    gen_buf_free(&set);
    gen_buf_free(&set2);
    tf_tmpfs_unmount(dir);
}

/* ---- a read-only data directory at start ----------------------------------------------------- */

static void
test_read_only_data_dir(void **state)
{
    (void)state;
    char dir[64];
    tf_tmpfs_mount("4m", dir, sizeof dir);
    char data[128], fresh[128];
    snprintf(data, sizeof data, "%s/data", dir);
    snprintf(fresh, sizeof fresh, "%s/fresh", dir);
    struct th_server s;
    th_server_start(&s, data, NULL); /* a store made once, then the disk turned read-only */
    tf_project(&s, "p");
    assert_int_equal(th_server_stop(&s), 0);
    if (mount(NULL, dir, NULL, MS_REMOUNT | MS_RDONLY, NULL) != 0) {
        int saved = errno;
        tf_tmpfs_unmount(dir);
        print_message("cannot remount the tmpfs read-only (%s): skipped\n", strerror(saved));
        skip();
    }
    const char *dirs[] = {data, fresh};
    for (int i = 0; i < 2; i++) {
        const char *const args[] = {"serve", "--port", "0", "--data-dir", dirs[i], NULL};
        char *out = NULL;
        int rc = th_run(args, &out);
        if (rc != 2 || out == NULL || strstr(out, dirs[i]) == NULL ||
            strstr(out, "Read-only file system") == NULL)
            fail_msg("serve on the read-only %s: exit %d, want 2 with a message naming it and "
                     "the cause:\n%s",
                     dirs[i], rc, out ? out : "");
        free(out);
    }
    tf_tmpfs_unmount(dir);
}

/* Whether a tmpfs may be mounted here (root, or CAP_SYS_ADMIN). */
static bool
can_mount(void)
{
    char dir[] = "/tmp/idmat-mount-probe-XXXXXX";
    if (mkdtemp(dir) == NULL)
        return false;
    bool ok = mount("tmpfs", dir, "tmpfs", 0, "size=1m") == 0;
    if (ok)
        umount2(dir, MNT_DETACH);
    else
        print_message("cannot mount a tmpfs here (%s): the disk cases are skipped\n",
                      strerror(errno));
    rmdir(dir);
    return ok;
}

/* `test_faults` runs the SIGKILL rounds; `test_faults disk` the cases on a tmpfs, exiting 77
 * (ctest's SKIP_RETURN_CODE) where no tmpfs may be mounted. */
int
main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "disk") == 0) {
        th_require_local_store("the full or read-only tmpfs is the disk of the SQLite database "
                               "and the blob files");
        if (!can_mount())
            return 77;
        const struct CMUnitTest disk[] = {
            cmocka_unit_test(test_disk_full),
            cmocka_unit_test(test_read_only_data_dir),
        };
        return th_run_group_tests(disk, NULL, NULL);
    }
    const struct CMUnitTest kill[] = {
        cmocka_unit_test(test_sigkill_rounds),
    };
    return th_run_group_tests(kill, NULL, NULL);
}
