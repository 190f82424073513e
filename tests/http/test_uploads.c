/*
 * Uploads off the HTTP threads (README: --max-decodes, --upload-queue, --decode-wait): an
 * upload's body is received on the I/O thread, then decoded, checked and stored on an upload
 * worker while its connection is parked. Ordering, not timing: /metrics says when an upload is
 * on a worker (idmatd_upload_decodes_running), and what the tests check happens while it is.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <dirent.h>
#include <pthread.h>
#include <signal.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "fixtures.h"
#include "gen.h"
#include "harness.h"

#define TEX "/v1/projects/acme/textures/"

static struct th_server *started; /* for the teardown of a test that failed half-way */

static int
teardown(void **state)
{
    (void)state;
    if (started != NULL)
        th_server_cleanup(started);
    started = NULL;
    return 0;
}

/* A JPEG that takes a while to decode: 6000 x 6000, progressive (libjpeg reads every scan
 * before the first row comes out). */
static void
make_big(struct gen_buf *out)
{
    struct gen_recipe r = {.format = IMG_FORMAT_JPEG,
                           .w = 6000,
                           .h = 6000,
                           .ch = 3,
                           .pattern = GEN_COLOUR,
                           .jpeg = {.progressive = true}};
    gen_make(&r, out, NULL);
}

static void
make_small(struct gen_buf *out)
{
    struct gen_recipe r = {
        .format = IMG_FORMAT_JPEG, .w = 512, .h = 512, .ch = 3, .pattern = GEN_COLOUR};
    gen_make(&r, out, NULL);
}

struct put_job {
    const struct th_server *s;
    const char *path;
    const struct gen_buf *body;
    struct th_response r;
    int rc;
    volatile int done;
};

static void *
put_thread(void *arg)
{
    struct put_job *j = arg;
    j->rc =
        th_request(j->s, "PUT", j->path, NULL, (const char *)j->body->data, j->body->len, &j->r);
    j->done = 1;
    return NULL;
}

/* Polls /metrics until name reaches want or the job is done; true when it was seen with the
 * job still running. */
static bool
seen_while_running(const struct th_server *s, const char *name, long want,
                   const struct put_job *job)
{
    bool seen = false;
    while (!job->done && !seen)
        seen = th_metric(s, name) == want && !job->done;
    return seen;
}

static void
put_expect(const struct th_server *s, const char *path, const struct gen_buf *b, long status)
{
    struct th_response r;
    assert_int_equal(th_request(s, "PUT", path, NULL, (const char *)b->data, b->len, &r), 0);
    if (r.status != status)
        fail_msg("PUT %s: %ld %.300s", path, r.status, r.body);
    th_response_free(&r);
}

/* Files left in the blob store's temporary directory. */
static int
temp_files(const struct th_server *s)
{
    char dir[300];
    snprintf(dir, sizeof dir, "%s/blobs/tmp", s->data_dir);
    DIR *d = opendir(dir);
    if (d == NULL)
        return 0;
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        n += e->d_name[0] != '.';
    closedir(d);
    return n;
}

/* With one HTTP thread, while an upload is decoded on its worker, that thread answers
 * /healthz and a cached derivative: both arrive before the upload's answer. */
static void
test_upload_off_the_io_thread(void **state)
{
    (void)state;
    static struct th_server s;
    const char *const extra[] = {"--threads", "1", "--max-decodes", "1", NULL};
    started = &s;
    th_server_start(&s, NULL, extra);
    tf_project(&s, "acme");
    tf_call(&s, "PUT", TEX "Small", "{}", NULL, 201, NULL);
    tf_call(&s, "PUT", TEX "Big", "{}", NULL, 201, NULL);
    struct gen_buf small = {0}, big = {0};
    make_small(&small);
    make_big(&big);
    put_expect(&s, TEX "Small/images/diffuse_std.jpg", &small, 201);
    struct th_response r;
    assert_int_equal(th_request(&s, "GET", TEX "Small/images/diffuse_low.jpg", NULL, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 200); /* computed: cached from now on */
    th_response_free(&r);
    long hits = th_metric(&s, "idmatd_derive_cache_hits_total");

    struct put_job job = {.s = &s, .path = TEX "Big/images/diffuse_high.jpg", .body = &big};
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, put_thread, &job), 0);
    bool running = seen_while_running(&s, "idmatd_upload_decodes_running", 1, &job);
    bool both_first = false;
    if (running) {
        assert_int_equal(th_request(&s, "GET", "/healthz", NULL, NULL, 0, &r), 0);
        assert_int_equal(r.status, 200);
        th_response_free(&r);
        assert_int_equal(
            th_request(&s, "GET", TEX "Small/images/diffuse_low.jpg", NULL, NULL, 0, &r), 0);
        assert_int_equal(r.status, 200);
        th_response_free(&r);
        both_first = !job.done;
    }
    pthread_join(t, NULL);
    assert_true(running);
    assert_true(both_first);
    assert_int_equal(job.rc, 0);
    if (job.r.status != 201)
        fail_msg("PUT of the big image: %ld %.300s", job.r.status, job.r.body);
    th_response_free(&job.r);
    assert_true(th_metric(&s, "idmatd_derive_cache_hits_total") == hits + 1);
    assert_true(th_metric(&s, "idmatd_upload_decodes_total") >= 2);
    gen_buf_free(&small);
    gen_buf_free(&big);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
    started = NULL;
}

/* README: with every decoder busy, an upload that gets no decoder within --decode-wait is
 * answered 503 with Retry-After, its body removed; here the wait is 0 (only an idle worker
 * takes it), so the second upload is refused while the first is on the one worker. */
static void
test_max_decodes_503(void **state)
{
    (void)state;
    static struct th_server s;
    const char *const extra[] = {"--max-decodes", "1", "--decode-wait", "0", NULL};
    started = &s;
    th_server_start(&s, NULL, extra);
    tf_project(&s, "acme");
    tf_call(&s, "PUT", TEX "Small", "{}", NULL, 201, NULL);
    tf_call(&s, "PUT", TEX "Big", "{}", NULL, 201, NULL);
    struct gen_buf small = {0}, big = {0};
    make_small(&small);
    make_big(&big);
    struct put_job job = {.s = &s, .path = TEX "Big/images/diffuse_high.jpg", .body = &big};
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, put_thread, &job), 0);
    bool running = seen_while_running(&s, "idmatd_upload_decodes_running", 1, &job);
    long status = 0;
    bool retry = false;
    if (running) {
        struct th_response r;
        assert_int_equal(th_request(&s, "PUT", TEX "Small/images/diffuse_std.jpg", NULL,
                                    (const char *)small.data, small.len, &r),
                         0);
        status = r.status;
        char buf[16];
        retry = th_header(&r, "Retry-After", buf, sizeof buf) != NULL;
        if (status == 503)
            th_assert_problem(&r, 503, NULL, NULL, NULL);
        th_response_free(&r);
    }
    bool refused_while_running = running && !job.done;
    pthread_join(t, NULL);
    assert_true(running);
    assert_true(refused_while_running);
    assert_int_equal(status, 503);
    assert_true(retry);
    assert_int_equal(job.rc, 0);
    assert_int_equal(job.r.status, 201);
    th_response_free(&job.r);
    assert_true(th_metric(&s, "idmatd_upload_decodes_rejected_total") >= 1);
    assert_int_equal(temp_files(&s), 0); /* the refused body is gone */
    /* the refused upload was never stored; with the worker free again it is */
    struct th_response r;
    assert_int_equal(th_request(&s, "GET", TEX "Small/images", NULL, NULL, 0, &r), 0);
    assert_null(strstr(r.body, "diffuse_std.jpg"));
    th_response_free(&r);
    put_expect(&s, TEX "Small/images/diffuse_std.jpg", &small, 201);
    gen_buf_free(&small);
    gen_buf_free(&big);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
    started = NULL;
}

/* SIGTERM with one upload on the worker and one waiting for it: both are answered (the
 * running one stored, the waiting one 503 with Retry-After), no temporary file is left and the
 * server exits 0. */
static void
test_sigterm_answers_queued_and_running(void **state)
{
    (void)state;
    static struct th_server s;
    const char *const extra[] = {
        "--max-decodes", "1", "--upload-queue", "4", "--shutdown-timeout", "0", NULL};
    started = &s;
    th_server_start(&s, NULL, extra);
    tf_project(&s, "acme");
    tf_call(&s, "PUT", TEX "Small", "{}", NULL, 201, NULL);
    tf_call(&s, "PUT", TEX "Big", "{}", NULL, 201, NULL);
    struct gen_buf small = {0}, big = {0};
    make_small(&small);
    make_big(&big);
    struct put_job first = {.s = &s, .path = TEX "Big/images/diffuse_high.jpg", .body = &big};
    struct put_job second = {.s = &s, .path = TEX "Small/images/diffuse_std.jpg", .body = &small};
    pthread_t t1, t2;
    assert_int_equal(pthread_create(&t1, NULL, put_thread, &first), 0);
    bool running = seen_while_running(&s, "idmatd_upload_decodes_running", 1, &first);
    bool queued = false;
    if (running) {
        assert_int_equal(pthread_create(&t2, NULL, put_thread, &second), 0);
        queued = seen_while_running(&s, "idmatd_upload_decodes_queued", 1, &first);
        if (queued)
            kill(s.pid, SIGTERM);
        pthread_join(t2, NULL);
    }
    pthread_join(t1, NULL);
    assert_true(running);
    assert_true(queued);
    assert_int_equal(first.rc, 0);
    assert_int_equal(first.r.status, 201);
    assert_int_equal(second.rc, 0);
    assert_int_equal(second.r.status, 503);
    char buf[16];
    assert_non_null(th_header(&second.r, "Retry-After", buf, sizeof buf));
    th_response_free(&first.r);
    th_response_free(&second.r);
    assert_int_equal(th_server_wait(&s, 30000), 0);
    assert_int_equal(temp_files(&s), 0);
    gen_buf_free(&small);
    gen_buf_free(&big);
    th_server_cleanup(&s);
    started = NULL;
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_teardown(test_upload_off_the_io_thread, teardown),
        cmocka_unit_test_teardown(test_max_decodes_503, teardown),
        cmocka_unit_test_teardown(test_sigterm_answers_queued_and_running, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
