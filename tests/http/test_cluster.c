/*
 * Two nodes on one store (labels http, cluster): two real `idmatd serve` processes, node B
 * started by th_server_start_peer() on node A's store (today A's data directory: SQLite and
 * local blobs; in the PostgreSQL + S3 mode, a data directory of its own and A's database and
 * bucket).
 *   - what is written on A reads the same on B: the document, its ETag, the project's revision,
 *     the change feed, an image's bytes and ETag; a token made on B works on A, and once
 *     revoked on A is refused on B;
 *   - 8 concurrent requests for one missing derivative, spread over both nodes, compute it once
 *     (the sum of both nodes' idmatd_derive_computed_total), and every one gets its bytes;
 *   - SIGKILL of A while uploads, material writes, index replacements and data-set imports run
 *     on it loses no acknowledged write, read back through B, which serves all along
 *     (kill_writes.h, as test_faults does on one node);
 *   - A killed while it holds the lease of a derivative it is making (held still by the
 *     test-only idmatd_faults, its derivative's blob write stalled): B, asked for the same
 *     derivative, takes the lease over once it expired (--lease-ttl 1) and answers.
 */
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

#define COMPUTED "idmatd_derive_computed_total"

static double
now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec / 1e6;
}

/* The metric, 0 when the node does not list it yet. */
static long long
metric(const struct th_server *s, const char *name)
{
    long long v = th_metric(s, name);
    return v < 0 ? 0 : v;
}

static void
put_image(const struct th_server *s, const char *path, const struct gen_buf *b)
{
    struct th_response r;
    assert_int_equal(th_request(s, "PUT", path, NULL, (const char *)b->data, b->len, &r), 0);
    if (r.status != 201 && r.status != 200)
        fail_msg("PUT %s: %ld %s", path, r.status, r.body);
    th_response_free(&r);
}

/* GET path on s, expecting 200: the body into *out (the caller frees it), the ETag into etag
 * ("" when there is none). */
static void
get_ok(const struct th_server *s, const char *path, struct th_response *out, char *etag, size_t n)
{
    assert_int_equal(th_request(s, "GET", path, NULL, NULL, 0, out), 0);
    if (out->status != 200)
        fail_msg("GET %s on port %d: %ld %s", path, s->port, out->status, out->body);
    if (etag != NULL && th_header(out, "ETag", etag, n) == NULL)
        etag[0] = '\0';
}

/* The same answer from both nodes: status 200, body and ETag (when the route has one). */
static void
same_on_both(const struct th_server *a, const struct th_server *b, const char *path)
{
    struct th_response ra, rb;
    char ea[128], eb[128];
    get_ok(a, path, &ra, ea, sizeof ea);
    get_ok(b, path, &rb, eb, sizeof eb);
    assert_string_equal(ea, eb);
    assert_int_equal(ra.body_len, rb.body_len);
    assert_memory_equal(ra.body, rb.body, ra.body_len);
    th_response_free(&ra);
    th_response_free(&rb);
}

/* Starts node A on a new store and node B on it, and creates project on A. */
static void
start_pair(struct th_server *a, struct th_server *b, const char *project)
{
    th_server_start(a, NULL, NULL);
    th_server_start_peer(b, a, 1, NULL);
    tf_project(a, project);
}

/* Stops B, then A, each cleanly, and removes the store. */
static void
stop_pair(struct th_server *a, struct th_server *b)
{
    assert_int_equal(th_server_stop(b), 0);
    th_server_cleanup(b);
    assert_int_equal(th_server_stop(a), 0);
    th_server_cleanup(a);
}

/* ---- write on A, read on B ------------------------------------------------------------------- */

static void
test_write_on_a_read_on_b(void **state)
{
    (void)state;
    struct th_server a, b;
    start_pair(&a, &b, "shared");
    tf_call(&a, "PUT", "/v1/projects/shared/textures/Oak", "{}", NULL, 201, NULL);
    tf_call(&a, "PUT", "/v1/projects/shared/materials/Floor", "{\"Shininess\":4}", NULL, 201, NULL);
    struct gen_buf jpg;
    du_jpeg(&jpg, 128, 64, 0);
    put_image(&a, "/v1/projects/shared/textures/Oak/images/diffuse_low.jpg", &jpg);
    tf_call(&a, "DELETE", "/v1/projects/shared/materials/Floor", NULL, NULL, 204, NULL);
    tf_call(&a, "PUT", "/v1/projects/shared/materials/Wall", "{\"Shininess\":2}", NULL, 201, NULL);

    /* B answers what A wrote, byte for byte, with the same ETags */
    same_on_both(&a, &b, "/v1/projects/shared/materials/Wall");
    same_on_both(&a, &b, "/v1/projects/shared/index");
    same_on_both(&a, &b, "/v1/projects/shared/textures/Oak/images/diffuse_low.jpg");
    same_on_both(&a, &b, "/v1/projects/shared/changes?since=0");
    cJSON *pa = tf_get_json(&a, "/v1/projects/shared", NULL);
    cJSON *pb = tf_get_json(&b, "/v1/projects/shared", NULL);
    assert_true(cJSON_GetNumberValue(tf_member(pa, "revision")) > 0);
    assert_true(cJSON_GetNumberValue(tf_member(pa, "revision")) ==
                cJSON_GetNumberValue(tf_member(pb, "revision")));
    cJSON_Delete(pa);
    cJSON_Delete(pb);

    /* and a write on B is seen on A, conditional on the ETag A handed out */
    struct th_response r;
    char etag[128], if_match[160];
    get_ok(&a, "/v1/projects/shared/materials/Wall", &r, etag, sizeof etag);
    th_response_free(&r);
    snprintf(if_match, sizeof if_match, "If-Match: %s", etag);
    tf_call(&b, "PUT", "/v1/projects/shared/materials/Wall", "{\"Shininess\":7}", if_match, 200,
            NULL);
    tf_call(&a, "PUT", "/v1/projects/shared/materials/Wall", "{\"Shininess\":8}", if_match, 412,
            NULL);
    cJSON *doc = tf_get_json(&a, "/v1/projects/shared/materials/Wall", NULL);
    assert_int_equal((int)cJSON_GetNumberValue(tf_member(tf_member(doc, "document"), "Shininess")),
                     7);
    cJSON_Delete(doc);
    same_on_both(&a, &b, "/v1/projects/shared/changes?since=0");

    /* a token made on B works on A, and revoked on A it is refused on B */
    struct th_response tok;
    tf_call(&b, "POST", "/v1/tokens", "{\"scope\":\"read\",\"project\":\"shared\"}", NULL, 201,
            &tok);
    cJSON *t = th_json(&tok);
    char secret[128], revoke[64];
    snprintf(secret, sizeof secret, "%s", tf_str(t, "token"));
    snprintf(revoke, sizeof revoke, "/v1/tokens/%d", (int)cJSON_GetNumberValue(tf_member(t, "id")));
    cJSON_Delete(t);
    th_response_free(&tok);
    assert_int_equal(
        th_request_as(&a, secret, "GET", "/v1/projects/shared/materials/Wall", NULL, NULL, 0, &r),
        0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    tf_call(&a, "DELETE", revoke, NULL, NULL, 204, NULL);
    assert_int_equal(
        th_request_as(&b, secret, "GET", "/v1/projects/shared/materials/Wall", NULL, NULL, 0, &r),
        0);
    assert_int_equal(r.status, 401);
    th_response_free(&r);

    gen_buf_free(&jpg);
    stop_pair(&a, &b);
}

/* ---- a derivative computed once over both nodes ---------------------------------------------- */

struct fetch {
    const struct th_server *s;
    const char *path;
    pthread_barrier_t *barrier;
    struct th_response r;
    int rc;
};

static void *
fetch_main(void *arg)
{
    struct fetch *f = arg;
    if (f->barrier != NULL)
        pthread_barrier_wait(f->barrier);
    f->rc = th_request(f->s, "GET", f->path, NULL, NULL, 0, &f->r);
    return NULL;
}

#define FETCHES 8

static void
test_derivative_computed_once(void **state)
{
    (void)state;
    struct th_server a, b;
    start_pair(&a, &b, "once");
    tf_call(&a, "PUT", "/v1/projects/once/textures/Stone", "{}", NULL, 201, NULL);
    struct gen_buf jpg;
    du_jpeg(&jpg, 1024, 512, 0);
    put_image(&a, "/v1/projects/once/textures/Stone/images/diffuse_high.jpg", &jpg);
    long long before = metric(&a, COMPUTED) + metric(&b, COMPUTED);

    const char *path = "/v1/projects/once/textures/Stone/images/diffuse_low.webp";
    pthread_barrier_t barrier;
    pthread_barrier_init(&barrier, NULL, FETCHES);
    struct fetch f[FETCHES];
    pthread_t t[FETCHES];
    for (int i = 0; i < FETCHES; i++) {
        f[i] = (struct fetch){.s = i % 2 ? &b : &a, .path = path, .barrier = &barrier};
        assert_int_equal(pthread_create(&t[i], NULL, fetch_main, &f[i]), 0);
    }
    for (int i = 0; i < FETCHES; i++)
        pthread_join(t[i], NULL);
    pthread_barrier_destroy(&barrier);
    for (int i = 0; i < FETCHES; i++) {
        assert_int_equal(f[i].rc, 0);
        if (f[i].r.status != 200)
            fail_msg("request %d (node %c): %ld %s", i, i % 2 ? 'B' : 'A', f[i].r.status,
                     f[i].r.body);
        assert_int_equal(f[i].r.body_len, f[0].r.body_len);
        assert_memory_equal(f[i].r.body, f[0].r.body, f[0].r.body_len);
    }
    long long computed = metric(&a, COMPUTED) + metric(&b, COMPUTED) - before;
    print_message("computed %lld time(s); node A: %lld joined, %lld waited for B; node B: %lld "
                  "joined, %lld waited for A\n",
                  computed, metric(&a, "idmatd_derive_joined_total"),
                  metric(&a, "idmatd_derive_lease_waits_total"),
                  metric(&b, "idmatd_derive_joined_total"),
                  metric(&b, "idmatd_derive_lease_waits_total"));
    assert_int_equal(computed, 1);
    /* and later requests on either node are hits of that one */
    same_on_both(&a, &b, path);
    assert_int_equal(metric(&a, COMPUTED) + metric(&b, COMPUTED) - before, 1);
    assert_int_equal(metric(&a, "idmatd_leases_held") + metric(&b, "idmatd_leases_held"), 0);

    for (int i = 0; i < FETCHES; i++)
        th_response_free(&f[i].r);
    gen_buf_free(&jpg);
    stop_pair(&a, &b);
}

/* ---- SIGKILL of one node --------------------------------------------------------------------- */

#define KILL_ROUNDS 4

static void
test_sigkill_one_node_read_on_the_other(void **state)
{
    (void)state;
    unsigned seed = kw_seed();
    print_message("SIGKILL of node A: %d rounds, seed %u (replay: IDMAT_KILL_SEED=%u)\n",
                  KILL_ROUNDS, seed, seed);
    struct th_server a, b;
    static struct kill_writes w;
    kw_init(&w, &a);
    th_server_start(&a, NULL, NULL);
    th_server_start_peer(&b, &a, 1, NULL);
    kw_create_projects(&a);
    char dir[sizeof a.data_dir];
    snprintf(dir, sizeof dir, "%s", a.data_dir);
    for (int round = 0; round < KILL_ROUNDS; round++) {
        unsigned r = seed + (unsigned)round * 7919u;
        kw_start(&w, round, r);
        kw_pause_ms(40 + (unsigned)(rand_r(&r) % 260));
        assert_int_equal(th_server_kill(&a), 137);
        kw_stop(&w);
        kw_verify(&w, &b); /* B never stopped serving */
        /* A comes back on the same store, with the same token */
        char token[sizeof a.token];
        snprintf(token, sizeof token, "%s", a.token);
        th_server_start(&a, dir, NULL);
        if (a.token[0] == '\0')
            snprintf(a.token, sizeof a.token, "%s", token);
    }
    print_message("%u writes acknowledged on A (%zu new materials) and read back on B; %u in "
                  "flight at a kill, %u of them found applied\n",
                  atomic_load(&w.acked), w.n_created, w.cut, w.landed);
    kw_verify(&w, &a);
    assert_int_equal(th_server_stop(&b), 0);
    th_server_cleanup(&b);
    assert_int_equal(th_server_stop(&a), 0);
    kw_check_clean(dir, "after the kills");
    a.own_dir = true; /* the first start made it */
    th_server_cleanup(&a);
    kw_cleanup(&w);
}

/* ---- the lease of a dead node ---------------------------------------------------------------- */

static void
write_command(const char *file, const char *cmd)
{
    char tmp[300];
    snprintf(tmp, sizeof tmp, "%s.tmp", file);
    FILE *f = fopen(tmp, "w");
    assert_non_null(f);
    fputs(cmd, f);
    assert_int_equal(fclose(f), 0);
    assert_int_equal(rename(tmp, file), 0);
}

static void
test_dead_holder_lease_taken_over(void **state)
{
    (void)state;
    const char *faults = getenv("IDMATD_FAULTS_BIN");
    assert_non_null(faults);
    char *normal = strdup(getenv("IDMATD_BIN"));
    assert_non_null(normal);
    char cmd_file[64];
    snprintf(cmd_file, sizeof cmd_file, "/tmp/idmat-cluster-fault-%ld", (long)getpid());
    write_command(cmd_file, "");

    /* A: the test-only build, whose blob writes the test can hold still */
    const char *const ttl[] = {"--lease-ttl", "1", "--derive-workers", "1", NULL};
    struct th_server a, b;
    setenv("IDMATD_BIN", faults, 1);
    setenv("IDMAT_FAULT_FILE", cmd_file, 1);
    th_server_start(&a, NULL, ttl);
    setenv("IDMATD_BIN", normal, 1);
    unsetenv("IDMAT_FAULT_FILE");
    th_server_start_peer(&b, &a, 1, ttl);

    tf_project(&a, "dead");
    tf_call(&a, "PUT", "/v1/projects/dead/textures/Slate", "{}", NULL, 201, NULL);
    struct gen_buf jpg;
    du_jpeg(&jpg, 512, 512, 0);
    put_image(&a, "/v1/projects/dead/textures/Slate/images/diffuse_std.jpg", &jpg);

    /* A starts the derivative and stalls writing it, holding its lease */
    write_command(cmd_file, "blob-write stall\n");
    const char *path = "/v1/projects/dead/textures/Slate/images/diffuse_low.png";
    struct fetch fa = {.s = &a, .path = path};
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, fetch_main, &fa), 0);
    double t0 = now_ms();
    while (metric(&a, "idmatd_leases_held") < 1 && now_ms() - t0 < 20000)
        kw_pause_ms(20);
    assert_int_equal(metric(&a, "idmatd_leases_held"), 1);
    assert_true(th_log_wait(&a, "fault-inject: blob-write stall", NULL, 20000));
    assert_int_equal(th_server_kill(&a), 137);
    pthread_join(t, NULL);
    assert_int_not_equal(fa.rc == 0 && fa.r.status == 200, 1); /* A never answered */
    th_response_free(&fa.r);

    /* B waits for A's lease to expire, takes it over and makes the derivative itself */
    struct th_response r;
    get_ok(&b, path, &r, NULL, 0);
    char w[16];
    assert_non_null(th_header(&r, "X-Image-Width", w, sizeof w));
    assert_true(atoi(w) > 0 && atoi(w) <= 512);
    th_response_free(&r);
    assert_int_equal(metric(&b, COMPUTED), 1);
    print_message("B waited for the dead node's lease %lld time(s), then computed it\n",
                  metric(&b, "idmatd_derive_lease_waits_total"));
    assert_int_equal(metric(&b, "idmatd_leases_held"), 0);

    gen_buf_free(&jpg);
    assert_int_equal(th_server_stop(&b), 0);
    th_server_cleanup(&b);
    a.own_dir = true;
    th_server_cleanup(&a);
    unlink(cmd_file);
    free(normal);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_write_on_a_read_on_b),
        cmocka_unit_test(test_derivative_computed_once),
        cmocka_unit_test(test_sigkill_one_node_read_on_the_other),
        cmocka_unit_test(test_dead_holder_lease_taken_over),
    };
    return th_run_group_tests(tests, NULL, NULL);
}
