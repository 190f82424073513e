/*
 * Hostile JSON (ctest label `hostile`): bodies and stored documents built so that JSON costs
 * far more than its bytes. Each case asserts the answer, that the server still serves others
 * afterwards, and the memory bound of the issue: the daemon's peak RSS (VmHWM from /proc, on
 * a server started for that case) stays within 8 x the body or answer size + a constant.
 * Never a time: where order matters (a large body parsed while /healthz is answered) it is
 * observed through /metrics.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <poll.h>
#include <pthread.h>
#include <sys/socket.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "fixtures.h"
#include "harness.h"

#define MB (1024L * 1024L)
/* What a request may cost beyond 8 x its size: the server's own start-up and caches, and for
 * a write the tree of at most --max-json-nodes values (1 000 000 by default, ~75-110 B each). */
#define READ_CONSTANT (64 * MB)
#define WRITE_CONSTANT (160 * MB)

/* Under AddressSanitizer the daemon's RSS says nothing about what it allocates (quarantine of
 * freed memory, shadow pages, red zones): the answers are checked, the bounds are not. */
#if defined(__SANITIZE_ADDRESS__)
#define CHECK_BOUNDS false
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define CHECK_BOUNDS false
#endif
#endif
#ifndef CHECK_BOUNDS
#define CHECK_BOUNDS true
#endif

/* The servers a test started, stopped by its teardown even when the test failed half-way. */
static struct th_server *started[4];

static void
start_server(struct th_server *s, const char *data_dir, const char *const *extra)
{
    for (size_t i = 0; i < sizeof started / sizeof started[0]; i++)
        if (started[i] == NULL) {
            started[i] = s;
            break;
        }
    th_server_start(s, data_dir, extra);
}

static int
teardown(void **state)
{
    (void)state;
    for (size_t i = sizeof started / sizeof started[0]; i-- > 0;) /* the first made the dir */
        if (started[i] != NULL) {
            th_server_cleanup(started[i]);
            started[i] = NULL;
        }
    return 0;
}

static void
assert_serving(const struct th_server *s)
{
    struct th_response r;
    assert_int_equal(th_request(s, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_request(s, "GET", "/v1/projects", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
}

/* A growing buffer for building large bodies. */
struct big {
    char *p;
    size_t len, cap;
};

static void
big_put(struct big *b, const char *s, size_t n)
{
    if (b->len + n + 1 > b->cap) {
        size_t cap = b->cap ? b->cap : 1 << 20;
        while (cap < b->len + n + 1)
            cap *= 2;
        b->p = realloc(b->p, cap);
        assert_non_null(b->p);
        b->cap = cap;
    }
    memcpy(b->p + b->len, s, n);
    b->len += n;
    b->p[b->len] = '\0';
}

static void
big_puts(struct big *b, const char *s)
{
    big_put(b, s, strlen(s));
}

/* A material whose Extensions hold members empty objects: {"x":[{},{},...]} . */
static char *
empty_objects_material(size_t members, size_t *len)
{
    struct big b = {0};
    big_puts(&b, "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5},\"Extensions\":{\"x\":[");
    for (size_t i = 0; i < members; i++)
        big_put(&b, i ? ",{}" : "{}", i ? 3 : 2);
    big_puts(&b, "]}}");
    *len = b.len;
    return b.p;
}

/* The 32 MB body of the issue: 11 M empty objects under Extensions. It peaked at 3.1 GB; now
 * it is refused once --max-json-nodes values are read, within 8 x its size + a constant. */
static void
test_eleven_million_objects(void **state)
{
    (void)state;
    static struct th_server s; /* static: the teardown may reach it after a failure */
    const char *const extra[] = {"--threads", "1", NULL};
    start_server(&s, NULL, extra);
    tf_project(&s, "Objects");
    size_t len = 0;
    char *body = empty_objects_material(11000000, &len);
    assert_true(len > 32000000);
    struct th_response r;
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/Objects/materials/M", body, &r), 0);
    th_assert_problem(&r, 413, "R-API-JSON-NODES", NULL, NULL);
    th_response_free(&r);
    free(body);
    long peak = (th_proc_kb(s.pid, "VmHWM") * 1024);
    if (CHECK_BOUNDS && peak > 8 * (long)len + WRITE_CONSTANT)
        fail_msg("a %zu-byte body peaked at %ld MB (bound %ld MB)", len, peak / MB,
                 (8 * (long)len + WRITE_CONSTANT) / MB);
    assert_serving(&s);
    tf_call(&s, "PUT", "/v1/projects/Objects/materials/Small",
            "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5}}", NULL, 201, NULL);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

struct get_job {
    const struct th_server *s;
    const char *path;
    struct th_response r;
    int rc;
};

static void *
get_thread(void *arg)
{
    struct get_job *j = arg;
    j->rc = th_request(j->s, "GET", j->path, NULL, NULL, 0, &j->r);
    return NULL;
}

/* A large but valid material (a million Extensions members) is stored, then read: its GET and
 * the project's /index at once cost about their answers, not a tree of a million members each
 * (926 MB for the material alone before). */
static void
test_large_material_reads(void **state)
{
    (void)state;
    const size_t members = 1000000;
    const char *const extra[] = {"--max-json-nodes", "3000000", "--max-entity-bytes", "67108864",
                                 NULL};
    static struct th_server w;
    start_server(&w, NULL, extra);
    tf_project(&w, "Wide");
    struct big b = {0};
    big_puts(&b, "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5},\"Extensions\":{");
    char member[32];
    for (size_t i = 0; i < members; i++) {
        int n = snprintf(member, sizeof member, "%s\"k%07zu\":%zu", i ? "," : "", i, i);
        big_put(&b, member, (size_t)n);
    }
    big_puts(&b, "}}");
    struct th_response r;
    assert_int_equal(th_json_request(&w, "PUT", "/v1/projects/Wide/materials/Wide", b.p, &r), 0);
    if (r.status != 201)
        fail_msg("PUT of the wide material: %ld %.300s", r.status, r.body);
    th_response_free(&r);
    free(b.p);
    assert_int_equal(th_server_stop(&w), 0);

    /* a fresh process on the same data: its peak is that of the reads */
    static struct th_server s; /* static: the teardown may reach it after a failure */
    start_server(&s, w.data_dir, extra);
    long idle = (th_proc_kb(s.pid, "VmHWM") * 1024);
    struct get_job jobs[2] = {{.s = &s, .path = "/v1/projects/Wide/materials/Wide"},
                              {.s = &s, .path = "/v1/projects/Wide/index"}};
    pthread_t t[2];
    for (int i = 0; i < 2; i++)
        assert_int_equal(pthread_create(&t[i], NULL, get_thread, &jobs[i]), 0);
    for (int i = 0; i < 2; i++)
        pthread_join(t[i], NULL);
    long peak = (th_proc_kb(s.pid, "VmHWM") * 1024);
    size_t answers = 0;
    for (int i = 0; i < 2; i++) {
        assert_int_equal(jobs[i].rc, 0);
        if (jobs[i].r.status != 200)
            fail_msg("GET %s: %ld %.300s", jobs[i].path, jobs[i].r.status, jobs[i].r.body);
        answers += jobs[i].r.body_len;
    }
    /* the answers are the document, whole */
    cJSON *env = th_json(&jobs[0].r);
    const cJSON *doc = tf_member(env, "document");
    assert_string_equal(tf_str(doc, "Name"), "Wide");
    assert_int_equal(cJSON_GetArraySize(tf_member(doc, "Extensions")), (int)members);
    assert_true(cJSON_IsArray(tf_member(env, "warnings")));
    cJSON_Delete(env);
    cJSON *index = th_json(&jobs[1].r);
    const cJSON *mat = cJSON_GetArrayItem(tf_member(index, "Materials"), 0);
    assert_string_equal(tf_str(mat, "Name"), "Wide");
    assert_int_equal(cJSON_GetArraySize(tf_member(mat, "Extensions")), (int)members);
    cJSON_Delete(index);
    for (int i = 0; i < 2; i++)
        th_response_free(&jobs[i].r);
    if (CHECK_BOUNDS && peak - idle > 8 * (long)answers + READ_CONSTANT)
        fail_msg("two GETs answering %zu bytes grew the peak by %ld MB (bound %ld MB)", answers,
                 (peak - idle) / MB, (8 * (long)answers + READ_CONSTANT) / MB);
    assert_serving(&s);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&w);
}

/* An index of n materials, each a handful of values. */
static char *
materials_index(size_t n, size_t *len)
{
    struct big b = {0};
    big_puts(&b, "{\"Version\":\"1.2\",\"Materials\":[");
    char m[256];
    for (size_t i = 0; i < n; i++) {
        int k = snprintf(m, sizeof m,
                         "%s{\"Name\":\"M%06zu\",\"Ambient\":0.3,\"Shininess\":10,\"Diffuse\":"
                         "{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3},\"Extensions\":{\"acme\":"
                         "{\"sku\":\"S-%zu\",\"tags\":[1,2,3]}}}",
                         i ? "," : "", i, i);
        big_put(&b, m, (size_t)k);
    }
    big_puts(&b, "]}");
    *len = b.len;
    return b.p;
}

/* A big project's /index is streamed entity by entity: the peak grows by far less than the
 * answer (it was ~20 x the answer when the index was built as one tree). */
static void
test_big_index_streamed(void **state)
{
    (void)state;
    const size_t n = 20000;
    static struct th_server w;
    start_server(&w, NULL, NULL);
    tf_project(&w, "Many");
    size_t len = 0;
    char *index = materials_index(n, &len);
    tf_put_index(&w, "Many", index, 200);
    free(index);
    assert_int_equal(th_server_stop(&w), 0);

    static struct th_server s; /* static: the teardown may reach it after a failure */
    start_server(&s, w.data_dir, NULL);
    long idle = (th_proc_kb(s.pid, "VmHWM") * 1024);
    struct th_response r;
    assert_int_equal(th_request(&s, "GET", "/v1/projects/Many/index", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    long growth = (th_proc_kb(s.pid, "VmHWM") * 1024) - idle;
    char etag[64];
    assert_non_null(tf_etag(&r, etag, sizeof etag));
    cJSON *doc = th_json(&r);
    const cJSON *mats = tf_member(doc, "Materials");
    assert_int_equal(cJSON_GetArraySize(mats), (int)n);
    assert_string_equal(tf_str(cJSON_GetArrayItem(mats, 0), "Name"), "M000000");
    assert_string_equal(tf_str(cJSON_GetArrayItem(mats, (int)n - 1), "Name"), "M019999");
    assert_int_equal(cJSON_GetArraySize(tf_member(doc, "Textures")), 0);
    assert_string_equal(tf_str(doc, "Project"), "Many");
    cJSON_Delete(doc);
    if (CHECK_BOUNDS && growth > 2 * (long)r.body_len)
        fail_msg("GET /index of %zu bytes grew the peak by %ld kB", r.body_len, growth / 1024);
    th_response_free(&r);
    /* the ETag is still the cheap one: a conditional GET is a 304 */
    char inm[96];
    snprintf(inm, sizeof inm, "If-None-Match: %s", etag);
    const char *const h[] = {inm, NULL};
    assert_int_equal(th_request(&s, "GET", "/v1/projects/Many/index", h, NULL, 0, &r), 0);
    assert_int_equal(r.status, 304);
    th_response_free(&r);
    assert_serving(&s);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&w);
}

/* An index being streamed while its project changes is cut off (the connection closed before
 * the last chunk), never finished with entities of two revisions under the first's ETag. The
 * client reads a little, a write lands, then it reads on: the server prepares a page only when
 * the client took the previous one, so most of the answer is still to be read from the db. */
static void
test_index_cut_off_on_change(void **state)
{
    (void)state;
    static struct th_server s; /* static: the teardown may reach it after a failure */
    const char *const extra[] = {"--max-json-nodes", "3000000", NULL};
    start_server(&s, NULL, extra);
    tf_project(&s, "Cut");
    size_t len = 0;
    char *index = materials_index(150000, &len);
    tf_put_index(&s, "Cut", index, 200);
    free(index);

    int fd = th_connect(&s);
    assert_true(fd >= 0);
    static const char get[] = "GET /v1/projects/Cut/index HTTP/1.1\r\nHost: x\r\n\r\n";
    assert_int_equal(send(fd, get, sizeof get - 1, MSG_NOSIGNAL), (ssize_t)(sizeof get - 1));
    size_t cap = 64 * MB, used = 0;
    char *got = malloc(cap + 1);
    assert_non_null(got);
    while (used < 65536) {
        ssize_t n = recv(fd, got + used, cap - used, 0);
        assert_true(n > 0);
        used += (size_t)n;
    }
    got[used] = '\0';
    assert_int_equal(strncmp(got, "HTTP/1.1 200", 12), 0);
    tf_call(&s, "PUT", "/v1/projects/Cut/materials/Zz", "{\"Ambient\":0.5}", NULL, 201, NULL);
    bool closed = false;
    for (;;) {
        struct pollfd p = {.fd = fd, .events = POLLIN};
        if (poll(&p, 1, 10000) <= 0)
            break;
        ssize_t n = recv(fd, got + used, cap - used, 0);
        if (n <= 0) {
            closed = true;
            break;
        }
        used += (size_t)n;
        if (used == cap)
            break;
    }
    close(fd);
    got[used] = '\0';
    if (!closed)
        fail_msg("not closed after %zu bytes, ending %.40s", used,
                 used > 40 ? got + used - 40 : got);
    /* no last chunk: the client knows the answer is incomplete */
    assert_false(used >= 5 && memcmp(got + used - 5, "0\r\n\r\n", 5) == 0);
    assert_null(strstr(got, "\"Zz\""));
    free(got);
    /* asked again, it is whole, with the new entity */
    struct th_response r;
    assert_int_equal(th_request(&s, "GET", "/v1/projects/Cut/index", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    cJSON *doc = th_json(&r);
    const cJSON *mats = tf_member(doc, "Materials");
    assert_int_equal(cJSON_GetArraySize(mats), 150001);
    assert_string_equal(tf_str(cJSON_GetArrayItem(mats, 150000), "Name"), "Zz");
    cJSON_Delete(doc);
    th_response_free(&r);
    assert_serving(&s);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

/* --max-entity-bytes: a document larger than the cap is refused naming the entity, in a PUT
 * and in an index; smaller ones still go in. */
static void
test_entity_cap(void **state)
{
    (void)state;
    static struct th_server s; /* static: the teardown may reach it after a failure */
    const char *const extra[] = {"--max-entity-bytes", "4096", NULL};
    start_server(&s, NULL, extra);
    tf_project(&s, "Capped");
    struct big b = {0};
    big_puts(&b, "{\"Extensions\":{\"blob\":\"");
    for (int i = 0; i < 5000; i++)
        big_puts(&b, "x");
    big_puts(&b, "\"}}");
    struct th_response r;
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/Capped/materials/Big", b.p, &r), 0);
    th_assert_problem(&r, 413, "R-API-ENTITY-SIZE", "pointer", "");
    th_response_free(&r);
    char *index = tf_printf("{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"A\"},{\"Name\":"
                            "\"B\",%s]}",
                            b.p + 1);
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/Capped/index", index, &r), 0);
    th_assert_problem(&r, 413, "R-API-ENTITY-SIZE", "pointer", "/Materials/1");
    th_response_free(&r);
    free(index);
    /* a PATCH that would grow a stored entity past the cap */
    tf_call(&s, "PUT", "/v1/projects/Capped/materials/Small", "{\"Ambient\":0.5}", NULL, 201, NULL);
    assert_int_equal(
        th_request(&s, "PATCH", "/v1/projects/Capped/materials/Small",
                   (const char *const[]){"Content-Type: application/merge-patch+json", NULL}, b.p,
                   b.len, &r),
        0);
    th_assert_problem(&r, 413, "R-API-ENTITY-SIZE", "pointer", "");
    th_response_free(&r);
    free(b.p);
    assert_int_equal(th_request(&s, "GET", "/v1/projects/Capped/index", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    assert_non_null(strstr(r.body, "\"Name\":\"Small\",\"Ambient\":0.5}"));
    assert_null(strstr(r.body, "\"Big\""));
    th_response_free(&r);
    assert_serving(&s);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

/* --max-project-bytes: writes that would take a project past it are answered 507
 * R-API-PROJECT-SIZE and change nothing; a deletion makes room; other projects are not
 * affected. */
static void
test_project_cap(void **state)
{
    (void)state;
    static struct th_server s; /* static: the teardown may reach it after a failure */
    const char *const extra[] = {"--max-project-bytes", "4000", NULL};
    start_server(&s, NULL, extra);
    tf_project(&s, "Quota");
    tf_project(&s, "Other");
    char pad[1001];
    memset(pad, 'p', 1000);
    pad[1000] = '\0';
    char *doc = tf_printf("{\"Extensions\":{\"pad\":\"%s\"}}", pad);
    struct th_response r;
    int stored = 0;
    for (int i = 0; i < 10; i++) {
        char path[128];
        snprintf(path, sizeof path, "/v1/projects/Quota/materials/M%d", i);
        assert_int_equal(th_json_request(&s, "PUT", path, doc, &r), 0);
        if (r.status == 201) {
            stored++;
            th_response_free(&r);
            continue;
        }
        th_assert_problem(&r, 507, "R-API-PROJECT-SIZE", NULL, NULL);
        char retry[16];
        assert_null(th_header(&r, "Retry-After", retry, sizeof retry));
        th_response_free(&r);
        break;
    }
    assert_int_equal(stored, 3); /* ~1020 bytes each: the fourth would pass 4000 */
    /* nothing of the refused write was stored */
    assert_int_equal(th_request(&s, "GET", "/v1/projects/Quota/materials/M3", NULL, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 404);
    th_response_free(&r);
    /* an index as large is refused as a whole too */
    char *index = tf_printf("{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"A\",%s,{\"Name\":"
                            "\"B\",%s,{\"Name\":\"C\",%s,{\"Name\":\"D\",%s]}",
                            doc + 1, doc + 1, doc + 1, doc + 1);
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/Quota/index", index, &r), 0);
    th_assert_problem(&r, 507, "R-API-PROJECT-SIZE", NULL, NULL);
    th_response_free(&r);
    free(index);
    /* another project has its own room */
    tf_call(&s, "PUT", "/v1/projects/Other/materials/M0", doc, NULL, 201, NULL);
    /* a deletion makes room again */
    assert_int_equal(th_request(&s, "DELETE", "/v1/projects/Quota/materials/M0", NULL, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 204);
    th_response_free(&r);
    tf_call(&s, "PUT", "/v1/projects/Quota/materials/M9", doc, NULL, 201, NULL);
    free(doc);
    assert_serving(&s);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

struct put_job {
    const struct th_server *s;
    const char *path;
    const char *body;
    struct th_response r;
    int rc;
    volatile int done;
};

static void *
put_thread(void *arg)
{
    struct put_job *j = arg;
    j->rc = th_json_request(j->s, "PUT", j->path, j->body, &j->r);
    j->done = 1;
    return NULL;
}

/* With one HTTP thread, a 30 MB index is parsed, validated and stored on a worker: while it
 * is (its parse has begun and not ended, as /metrics says), that one thread still answers
 * /metrics and /healthz. Inline, it would answer nothing until the PUT was done. With one
 * worker and a queue of one, a second large body waits and a third is refused with 503. */
static void
test_large_body_off_the_io_thread(void **state)
{
    (void)state;
    static struct th_server s; /* static: the teardown may reach it after a failure */
    const char *const extra[] = {
        "--threads",        "1",       "--max-parses", "1", "--parse-queue", "1",
        "--max-json-nodes", "5000000", NULL,
    };
    start_server(&s, NULL, extra);
    tf_project(&s, "Bulk");
    tf_project(&s, "Bulk2");
    tf_project(&s, "Bulk3");
    size_t len = 0;
    char *index = materials_index(215000, &len);
    assert_true(len > 30000000);
    struct put_job job = {.s = &s, .path = "/v1/projects/Bulk/index", .body = index};
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, put_thread, &job), 0);
    bool seen_running = false;
    while (!job.done && !seen_running)
        seen_running = th_metric(&s, "idmatd_json_parses_running") == 1 && !job.done;
    /* while it runs, a second large body waits in the queue (--parse-queue 1) and a third is
     * refused at once with 503 and Retry-After */
    size_t small_len = 0;
    char *small = materials_index(2000, &small_len);
    assert_true(small_len >= 64 * 1024);
    struct put_job second = {.s = &s, .path = "/v1/projects/Bulk2/index", .body = small};
    pthread_t t2;
    bool seen_queued = false, refused = false;
    if (seen_running) { /* answered while the one HTTP thread's PUT is being handled */
        struct th_response r;
        assert_int_equal(th_request(&s, "GET", "/healthz", NULL, NULL, 0, &r), 0);
        assert_int_equal(r.status, 200);
        th_response_free(&r);
        assert_int_equal(pthread_create(&t2, NULL, put_thread, &second), 0);
        while (!job.done && !second.done && !seen_queued)
            seen_queued = th_metric(&s, "idmatd_json_parses_queued") == 1 && !job.done;
        if (seen_queued) {
            assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/Bulk3/index", small, &r), 0);
            th_assert_problem(&r, 503, NULL, NULL, NULL);
            char retry[16];
            refused = th_header(&r, "Retry-After", retry, sizeof retry) != NULL;
            th_response_free(&r);
        }
        pthread_join(t2, NULL);
        assert_int_equal(second.rc, 0);
        if (second.r.status != 200)
            fail_msg("PUT of the queued index: %ld %.300s", second.r.status, second.r.body);
        th_response_free(&second.r);
    }
    free(small);
    pthread_join(t, NULL);
    assert_true(seen_running);
    assert_true(seen_queued);
    assert_true(refused);
    assert_true(th_metric(&s, "idmatd_json_parses_rejected_total") >= 1);
    assert_int_equal(job.rc, 0);
    if (job.r.status != 200)
        fail_msg("PUT of the bulk index: %ld %.300s", job.r.status, job.r.body);
    cJSON *doc = th_json(&job.r);
    assert_int_equal((long)cJSON_GetNumberValue(tf_member(tf_member(doc, "counts"), "materials")),
                     215000);
    cJSON_Delete(doc);
    th_response_free(&job.r);
    free(index);
    assert_true(th_metric(&s, "idmatd_json_parses_total") >= 1);
    assert_serving(&s);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_teardown(test_eleven_million_objects, teardown),
        cmocka_unit_test_teardown(test_large_material_reads, teardown),
        cmocka_unit_test_teardown(test_big_index_streamed, teardown),
        cmocka_unit_test_teardown(test_index_cut_off_on_change, teardown),
        cmocka_unit_test_teardown(test_entity_cap, teardown),
        cmocka_unit_test_teardown(test_project_cap, teardown),
        cmocka_unit_test_teardown(test_large_body_off_the_io_thread, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
