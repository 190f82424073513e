/*
 * Texture derivatives over HTTP (issue 6, design: Derivatives), against the real daemon: the
 * sizes (low 512, std 1024 or the texture's StdEdge, high twice std, longer edge scaled, never
 * upscaled: X-Image-Width/Height and the decoded body agree), the source pick (the exact upload
 * wins and is served byte for byte, else the smallest large enough, else the largest), format
 * negotiation (Accept, Vary), ETags and 304, what the pixels mean (linear-light colour, plain
 * grey values, renormalised normals, grey stays one channel, no metadata, normal JPEGs 4:4:4),
 * single flight and the counters of /metrics, a full queue answering 503 with Retry-After while
 * cache hits and /healthz keep being served, --warm and ?warm=1, 404 and 422, and SIGTERM while
 * requests are parked on a derivative.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>
#include <curl/curl.h>
#include <jpeglib.h>

#include "gen.h"
#include "harness.h"
#include "img_probe.h"

#define TEXTURES "/v1/projects/acme/textures/"

static struct th_server server;
static struct th_server other; /* a test's own server: stopped by other_stop even after a failure */
static struct gen_buf master;  /* a 4096 x 4096 JPEG, made once: a source that takes time */

static void
sleep_ms(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

static double
now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec / 1e6;
}

static void
must(const struct th_server *s, const char *method, const char *path, const char *json, long want)
{
    struct th_response r;
    assert_int_equal(th_json_request(s, method, path, json, &r), 0);
    if (r.status != want)
        fail_msg("%s %s: %ld, want %ld: %s", method, path, r.status, want, r.body);
    th_response_free(&r);
}

static void
project(const struct th_server *s)
{
    must(s, "POST", "/v1/projects", "{\"Name\":\"acme\",\"Visibility\":\"public\"}", 201);
}

/* A texture; std_edge 0 leaves StdEdge out. */
static void
texture(const struct th_server *s, const char *name, unsigned std_edge)
{
    char path[200], doc[200];
    snprintf(path, sizeof path, TEXTURES "%s", name);
    if (std_edge != 0)
        snprintf(doc, sizeof doc, "{\"PatchSize\":{\"Width\":0.5,\"Height\":0.5},\"StdEdge\":%u}",
                 std_edge);
    else
        snprintf(doc, sizeof doc, "{\"PatchSize\":{\"Width\":0.5,\"Height\":0.5}}");
    must(s, "PUT", path, doc, 201);
}

static void
make(struct gen_buf *out, enum img_format f, uint32_t w, uint32_t h, unsigned ch,
     enum gen_pattern pat)
{
    struct gen_recipe r = {.format = f, .w = w, .h = h, .ch = ch, .pattern = pat};
    gen_make(&r, out, NULL);
}

/* Uploads b as tex/images/file (query may be NULL); wants 201. The stored sha256 into sha
 * (65 bytes) when not NULL. */
static void
upload_q(const struct th_server *s, const char *tex, const char *file, const char *query,
         const struct gen_buf *b, char *sha)
{
    char path[300];
    snprintf(path, sizeof path, TEXTURES "%s/images/%s%s%s", tex, file, query ? "?" : "",
             query ? query : "");
    struct th_response r;
    assert_int_equal(th_request(s, "PUT", path, NULL, (const char *)b->data, b->len, &r), 0);
    if (r.status != 201)
        fail_msg("PUT %s: %ld %s", path, r.status, r.body);
    if (sha != NULL) {
        cJSON *doc = th_json(&r);
        snprintf(sha, 65, "%s", cJSON_GetObjectItem(doc, "sha256")->valuestring);
        cJSON_Delete(doc);
    }
    th_response_free(&r);
}

static void
upload(const struct th_server *s, const char *tex, const char *file, const struct gen_buf *b)
{
    upload_q(s, tex, file, NULL, b, NULL);
}

static void
get(const struct th_server *s, const char *tex, const char *file, const char *const *headers,
    struct th_response *r)
{
    char path[300];
    snprintf(path, sizeof path, TEXTURES "%s/images/%s", tex, file);
    assert_int_equal(th_request(s, "GET", path, headers, NULL, 0, r), 0);
}

static long
header_long(const struct th_response *r, const char *name)
{
    char buf[64];
    if (th_header(r, name, buf, sizeof buf) == NULL)
        fail_msg("no %s header in the answer (%ld)", name, r->status);
    return strtol(buf, NULL, 10);
}

/* Decodes the body of r into *px (and *info when not NULL). */
static void
decode_body(const struct th_response *r, struct img_info *info, struct img_pixels *px)
{
    struct gen_buf b = {(unsigned char *)r->body, r->body_len};
    struct img_info i;
    int fd = gen_fd(&b);
    enum img_result ir = img_decode_fd(fd, NULL, NULL, &i, px);
    close(fd);
    if (ir != IMG_OK)
        fail_msg("the body (%zu bytes) does not decode: %s", r->body_len, img_result_message(ir));
    if (info != NULL)
        *info = i;
}

/* GET tex/images/file answers 200 with content type ct (NULL: any) and a w x h image, as its
 * headers say and as its body decodes. The pixels into *px when not NULL. */
static void
expect_image(const struct th_server *s, const char *tex, const char *file, const char *ct,
             uint32_t w, uint32_t h, struct img_pixels *px)
{
    struct th_response r;
    get(s, tex, file, NULL, &r);
    if (r.status != 200)
        fail_msg("GET %s/%s: %ld %s", tex, file, r.status, r.body);
    char got[64];
    if (ct != NULL)
        assert_string_equal(th_header(&r, "Content-Type", got, sizeof got), ct);
    if (header_long(&r, "X-Image-Width") != (long)w || header_long(&r, "X-Image-Height") != (long)h)
        fail_msg("GET %s/%s says %ldx%ld, want %ux%u", tex, file, header_long(&r, "X-Image-Width"),
                 header_long(&r, "X-Image-Height"), w, h);
    struct img_pixels p = {0};
    decode_body(&r, NULL, &p);
    if (p.width != w || p.height != h)
        fail_msg("GET %s/%s decodes as %ux%u, want %ux%u", tex, file, p.width, p.height, w, h);
    if (px != NULL)
        *px = p;
    else
        img_pixels_cleanup(&p);
    th_response_free(&r);
}

/* The value of name in a /metrics text. */
static unsigned long long
metric_in(const char *text, const char *name)
{
    size_t n = strlen(name);
    for (const char *line = text; line != NULL && *line;) {
        if (strncmp(line, name, n) == 0 && line[n] == ' ')
            return strtoull(line + n + 1, NULL, 10);
        line = strchr(line, '\n');
        if (line != NULL)
            line++;
    }
    fail_msg("no %s in /metrics: %s", name, text);
    return 0;
}

/* A counter or gauge of GET /metrics; a second one of the same answer into *also. */
static unsigned long long
metric2(const struct th_server *s, const char *name, const char *name2, unsigned long long *also)
{
    struct th_response r;
    assert_int_equal(th_request(s, "GET", "/metrics", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    unsigned long long v = metric_in(r.body, name);
    if (name2 != NULL)
        *also = metric_in(r.body, name2);
    th_response_free(&r);
    return v;
}

static unsigned long long
metric(const struct th_server *s, const char *name)
{
    return metric2(s, name, NULL, NULL);
}

#define COMPUTED "idmatd_derive_computed_total"
#define HITS "idmatd_derive_cache_hits_total"
#define JOINED "idmatd_derive_joined_total"
#define REJECTED "idmatd_derive_rejected_total"
#define RUNNING "idmatd_derive_running"
#define QUEUED "idmatd_derive_queued"

/* Waits up to timeout_ms for metric name to reach at least want; returns its last value. */
static unsigned long long
metric_wait(const struct th_server *s, const char *name, unsigned long long want, int timeout_ms)
{
    unsigned long long v = 0;
    for (double t0 = now_ms(); (v = metric(s, name)) < want && now_ms() - t0 < timeout_ms;)
        sleep_ms(10);
    return v;
}

/* A request made from its own thread, optionally after a barrier. */
struct fetch {
    const struct th_server *s;
    char path[300];
    pthread_barrier_t *barrier;
    atomic_int *done;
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
    if (f->done != NULL)
        atomic_fetch_add(f->done, 1);
    return NULL;
}

static void
fetch_start(struct fetch *f, pthread_t *t, const struct th_server *s, const char *tex,
            const char *file, pthread_barrier_t *barrier, atomic_int *done)
{
    memset(f, 0, sizeof *f);
    f->s = s;
    snprintf(f->path, sizeof f->path, TEXTURES "%s/images/%s", tex, file);
    f->barrier = barrier;
    f->done = done;
    assert_int_equal(pthread_create(t, NULL, fetch_main, f), 0);
}

/* A 1-pixel checkerboard of black and white, n x n, ch channels, as PNG. */
static void
checkerboard_png(struct gen_buf *out, uint32_t n, unsigned ch)
{
    struct img_pixels px = {.width = n, .height = n, .channels = ch};
    px.data = malloc((size_t)n * n * ch);
    assert_non_null(px.data);
    for (uint32_t y = 0; y < n; y++)
        for (uint32_t x = 0; x < n; x++)
            memset(px.data + ((size_t)y * n + x) * ch, ((x + y) & 1) ? 255 : 0, ch);
    gen_png(&px, &(struct gen_png){0}, out);
    img_pixels_cleanup(&px);
}

static double
mean_of(const struct img_pixels *px)
{
    size_t n = (size_t)px->width * px->height * px->channels;
    double sum = 0;
    for (size_t i = 0; i < n; i++)
        sum += px->data[i];
    return sum / (double)n;
}

static int
setup(void **state)
{
    curl_global_init(CURL_GLOBAL_DEFAULT);
    make(&master, IMG_FORMAT_JPEG, 4096, 4096, 3, GEN_COLOUR);
    const char *extra[] = {"--derive-workers", "2", NULL};
    th_server_start(&server, NULL, extra);
    project(&server);
    return 0;
}

static int
teardown(void **state)
{
    int rc = th_server_stop(&server);
    if (rc != 0)
        th_dump_log(&server);
    th_server_cleanup(&server);
    gen_buf_free(&master);
    curl_global_cleanup();
    return rc == 0 ? 0 : -1;
}

/* Per-test teardown: a server the test started and could not stop (it failed) is stopped. */
static int
other_stop(void **state)
{
    if (other.pid > 0 || other.own_dir)
        th_server_cleanup(&other);
    memset(&other, 0, sizeof other);
    return 0;
}

/* low 512, std 1024, high 2 x std; the longer edge, aspect kept; the texture's StdEdge. */
static void
test_sizes(void **state)
{
    struct gen_buf b;
    texture(&server, "Wide", 0);
    make(&b, IMG_FORMAT_JPEG, 2048, 1024, 3, GEN_COLOUR);
    upload(&server, "Wide", "diffuse_high.jpg", &b);
    gen_buf_free(&b);
    expect_image(&server, "Wide", "diffuse_std.jpg", "image/jpeg", 1024, 512, NULL);
    expect_image(&server, "Wide", "diffuse_low.jpg", "image/jpeg", 512, 256, NULL);
    expect_image(&server, "Wide", "diffuse_low.png", "image/png", 512, 256, NULL);
    expect_image(&server, "Wide", "diffuse_std.webp", "image/webp", 1024, 512, NULL);
    expect_image(&server, "Wide", "diffuse_high.webp", "image/webp", 2048, 1024, NULL);

    /* square and portrait */
    texture(&server, "Square", 0);
    make(&b, IMG_FORMAT_JPEG, 1536, 1536, 3, GEN_COLOUR);
    upload(&server, "Square", "diffuse_high.jpg", &b);
    gen_buf_free(&b);
    expect_image(&server, "Square", "diffuse_low.jpg", "image/jpeg", 512, 512, NULL);
    expect_image(&server, "Square", "diffuse_std.jpg", "image/jpeg", 1024, 1024, NULL);
    texture(&server, "Tall", 0);
    make(&b, IMG_FORMAT_PNG, 512, 1024, 3, GEN_COLOUR);
    upload(&server, "Tall", "diffuse_std.png", &b);
    gen_buf_free(&b);
    expect_image(&server, "Tall", "diffuse_low.png", "image/png", 256, 512, NULL);
    expect_image(&server, "Tall", "diffuse_low.jpg", "image/jpeg", 256, 512, NULL);

    /* StdEdge 256: std 256, high 2 x 256 = 512, both made from a larger upload of another
     * resolution; that upload's own resolution keeps its size in every format */
    texture(&server, "Small", 256);
    make(&b, IMG_FORMAT_JPEG, 1024, 512, 3, GEN_COLOUR);
    upload(&server, "Small", "diffuse_low.jpg", &b);
    gen_buf_free(&b);
    expect_image(&server, "Small", "diffuse_std.png", "image/png", 256, 128, NULL);
    expect_image(&server, "Small", "diffuse_high.png", "image/png", 512, 256, NULL);
    expect_image(&server, "Small", "diffuse_low.png", "image/png", 1024, 512, NULL);

    /* StdEdge 2048: std is 2048 when the source is large enough; high 4096 is capped by it */
    texture(&server, "Large", 2048);
    make(&b, IMG_FORMAT_JPEG, 2560, 1280, 3, GEN_COLOUR);
    upload(&server, "Large", "diffuse_high.jpg", &b);
    gen_buf_free(&b);
    expect_image(&server, "Large", "diffuse_std.jpg", "image/jpeg", 2048, 1024, NULL);
    expect_image(&server, "Large", "diffuse_low.jpg", "image/jpeg", 512, 256, NULL);
    expect_image(&server, "Large", "diffuse_high.webp", "image/webp", 2560, 1280, NULL);
}

/* The exact upload wins (and is the stored file when the format is the same too); else the
 * smallest upload at least as large as the target; else the largest, never upscaled. */
static void
test_source_pick(void **state)
{
    struct gen_buf low, high, b;
    char low_sha[65];
    texture(&server, "Pick", 0);
    make(&low, IMG_FORMAT_PNG, 400, 200, 3, GEN_COLOUR);
    upload_q(&server, "Pick", "diffuse_low.png", NULL, &low, low_sha);
    make(&high, IMG_FORMAT_JPEG, 2048, 1024, 3, GEN_COLOUR);
    upload(&server, "Pick", "diffuse_high.jpg", &high);

    struct th_response r;
    get(&server, "Pick", "diffuse_low.png", NULL, &r);
    assert_int_equal(r.status, 200);
    assert_int_equal(r.body_len, low.len);
    assert_memory_equal(r.body, low.data, low.len); /* the stored file, byte for byte */
    char etag[100], want[100];
    snprintf(want, sizeof want, "\"%s\"", low_sha);
    assert_string_equal(th_header(&r, "ETag", etag, sizeof etag), want);
    th_response_free(&r);
    /* the same file, as stored: its own high is the upload too */
    get(&server, "Pick", "diffuse_high.jpg", NULL, &r);
    assert_int_equal(r.status, 200);
    assert_int_equal(r.body_len, high.len);
    assert_memory_equal(r.body, high.data, high.len);
    th_response_free(&r);
    /* another format of the exact resolution: made from that upload (400, not the high's 512) */
    expect_image(&server, "Pick", "diffuse_low.webp", "image/webp", 400, 200, NULL);
    expect_image(&server, "Pick", "diffuse_low.jpg", "image/jpeg", 400, 200, NULL);
    /* std: the low upload is too small, the high one is the source */
    expect_image(&server, "Pick", "diffuse_std.jpg", "image/jpeg", 1024, 512, NULL);
    gen_buf_free(&low);
    gen_buf_free(&high);

    /* the smallest large enough: a grey std upload and a colour high one; low is made from
     * the grey one */
    texture(&server, "Pick2", 0);
    make(&b, IMG_FORMAT_JPEG, 800, 800, 3, GEN_GREY);
    upload(&server, "Pick2", "diffuse_std.jpg", &b);
    gen_buf_free(&b);
    make(&b, IMG_FORMAT_JPEG, 2048, 2048, 3, GEN_COLOUR);
    upload(&server, "Pick2", "diffuse_high.jpg", &b);
    gen_buf_free(&b);
    struct img_pixels px;
    expect_image(&server, "Pick2", "diffuse_low.png", "image/png", 512, 512, &px);
    assert_int_equal(px.channels, 3);
    unsigned spread = 0;
    for (size_t i = 0; i < (size_t)px.width * px.height; i++) {
        const unsigned char *p = px.data + i * 3;
        unsigned d = (unsigned)abs(p[0] - p[1]) + (unsigned)abs(p[1] - p[2]);
        spread = d > spread ? d : spread;
    }
    img_pixels_cleanup(&px);
    if (spread > 8)
        fail_msg("diffuse_low.png is not grey (spread %u): made from the high upload", spread);

    /* never upscale: only a 300 x 300 upload */
    texture(&server, "Tiny", 0);
    make(&b, IMG_FORMAT_JPEG, 300, 300, 3, GEN_COLOUR);
    upload(&server, "Tiny", "diffuse_low.jpg", &b);
    gen_buf_free(&b);
    expect_image(&server, "Tiny", "diffuse_high.jpg", "image/jpeg", 300, 300, NULL);
    expect_image(&server, "Tiny", "diffuse_std.webp", "image/webp", 300, 300, NULL);
    /* else the largest: 300 and 600 uploads, high is made from the 600 one */
    make(&b, IMG_FORMAT_JPEG, 600, 300, 3, GEN_COLOUR);
    upload(&server, "Tiny", "diffuse_std.jpg", &b);
    gen_buf_free(&b);
    expect_image(&server, "Tiny", "diffuse_high.jpg", "image/jpeg", 600, 300, NULL);
}

/* <map>_<res> without an extension: WebP when Accept allows it, else the source's format;
 * Vary: Accept. A named format has no Vary. */
static void
test_negotiation(void **state)
{
    struct gen_buf b;
    texture(&server, "Nego", 0);
    make(&b, IMG_FORMAT_JPEG, 2048, 1024, 3, GEN_COLOUR);
    upload(&server, "Nego", "diffuse_high.jpg", &b);
    gen_buf_free(&b);
    make(&b, IMG_FORMAT_PNG, 512, 512, 1, GEN_GREY);
    upload(&server, "Nego", "roughness_low.png", &b);
    gen_buf_free(&b);

    struct {
        const char *file, *accept, *type;
    } cases[] = {
        {"diffuse_std", "Accept: image/webp", "image/webp"},
        {"diffuse_std", "Accept: image/avif,image/webp,image/apng,*/*;q=0.8", "image/webp"},
        {"diffuse_std", "Accept: image/jpeg, image/webp;q=0.5", "image/webp"},
        {"diffuse_std", "Accept: image/webp;q=0", "image/jpeg"},
        {"diffuse_std", "Accept: image/webp;q=0.0", "image/jpeg"},
        {"diffuse_std", "Accept: image/webp;q=0.000, image/png", "image/jpeg"},
        {"diffuse_std", "Accept: image/webp;q=0.9, image/png;q=0", "image/webp"},
        {"diffuse_std", "Accept: image/webp;level=1, */*;q=0", "image/webp"},
        {"diffuse_std", "Accept: image/png", "image/jpeg"},
        {"diffuse_std", "Accept: */*", "image/jpeg"},
        {"diffuse_std", NULL, "image/jpeg"},
        {"roughness_low", NULL, "image/png"},
        {"roughness_low", "Accept: image/webp", "image/webp"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const char *h[] = {cases[i].accept, NULL};
        struct th_response r;
        get(&server, "Nego", cases[i].file, cases[i].accept ? h : NULL, &r);
        if (r.status != 200)
            fail_msg("%s with %s: %ld %s", cases[i].file, cases[i].accept, r.status, r.body);
        char ct[64], vary[64];
        if (strcmp(th_header(&r, "Content-Type", ct, sizeof ct), cases[i].type) != 0)
            fail_msg("%s with %s: %s, want %s", cases[i].file,
                     cases[i].accept ? cases[i].accept : "no Accept", ct, cases[i].type);
        assert_non_null(th_header(&r, "Vary", vary, sizeof vary));
        assert_string_equal(vary, "Accept");
        struct img_pixels px = {0};
        struct img_info info;
        decode_body(&r, &info, &px);
        assert_int_equal(px.width, strcmp(cases[i].file, "diffuse_std") == 0 ? 1024 : 512);
        assert_int_equal(info.format, strcmp(cases[i].type, "image/webp") == 0  ? IMG_FORMAT_WEBP
                                      : strcmp(cases[i].type, "image/png") == 0 ? IMG_FORMAT_PNG
                                                                                : IMG_FORMAT_JPEG);
        img_pixels_cleanup(&px);
        th_response_free(&r);
    }
    struct th_response r;
    char vary[64];
    get(&server, "Nego", "diffuse_std.jpg", NULL, &r);
    assert_int_equal(r.status, 200);
    assert_null(th_header(&r, "Vary", vary, sizeof vary));
    th_response_free(&r);
}

/* Strong ETags: the same for repeated GETs, another for another size or format; 304. */
static void
test_etags(void **state)
{
    struct gen_buf b;
    texture(&server, "Tags", 0);
    make(&b, IMG_FORMAT_JPEG, 2048, 1024, 3, GEN_COLOUR);
    upload(&server, "Tags", "diffuse_high.jpg", &b);
    gen_buf_free(&b);

    const char *files[] = {"diffuse_std.jpg", "diffuse_low.jpg", "diffuse_std.webp",
                           "diffuse_std.png"};
    char tags[4][100];
    for (size_t i = 0; i < 4; i++) {
        struct th_response r1, r2;
        get(&server, "Tags", files[i], NULL, &r1);
        get(&server, "Tags", files[i], NULL, &r2);
        assert_int_equal(r1.status, 200);
        assert_int_equal(r2.status, 200);
        char e2[100], cc[100];
        assert_non_null(th_header(&r1, "ETag", tags[i], sizeof tags[i]));
        assert_non_null(th_header(&r2, "ETag", e2, sizeof e2));
        assert_string_equal(tags[i], e2);
        assert_true(tags[i][0] == '"'); /* strong */
        assert_int_equal(r1.body_len, r2.body_len);
        assert_memory_equal(r1.body, r2.body, r1.body_len);
        assert_non_null(th_header(&r1, "Cache-Control", cc, sizeof cc));
        for (size_t j = 0; j < i; j++)
            if (strcmp(tags[i], tags[j]) == 0)
                fail_msg("%s and %s have the same ETag %s", files[i], files[j], tags[i]);
        th_response_free(&r1);
        th_response_free(&r2);

        char inm[140];
        snprintf(inm, sizeof inm, "If-None-Match: %.99s", tags[i]);
        const char *h[] = {inm, NULL};
        struct th_response r;
        get(&server, "Tags", files[i], h, &r);
        assert_int_equal(r.status, 304);
        assert_int_equal(r.body_len, 0);
        assert_string_equal(th_header(&r, "ETag", e2, sizeof e2), tags[i]);
        th_response_free(&r);
    }
    /* another ETag does not match; a list with ours does */
    const char *nope[] = {"If-None-Match: \"nope\"", NULL};
    struct th_response r;
    get(&server, "Tags", "diffuse_std.jpg", nope, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    char list[300];
    snprintf(list, sizeof list, "If-None-Match: \"nope\", %.99s", tags[0]);
    const char *lh[] = {list, NULL};
    get(&server, "Tags", "diffuse_std.jpg", lh, &r);
    assert_int_equal(r.status, 304);
    th_response_free(&r);
    /* the negotiated JPEG is the same bytes as the named one: the same ETag, 304 too */
    char inm[140], e[100];
    snprintf(inm, sizeof inm, "If-None-Match: %.99s", tags[0]);
    const char *h[] = {inm, NULL};
    get(&server, "Tags", "diffuse_std", h, &r);
    assert_int_equal(r.status, 304);
    assert_string_equal(th_header(&r, "ETag", e, sizeof e), tags[0]);
    assert_non_null(th_header(&r, "Vary", e, sizeof e));
    th_response_free(&r);
}

/* Linear light for colour (a 1-pixel black and white checkerboard averages to sRGB 188),
 * plain values for grey maps (128), one channel for grey, unit normals. */
static void
test_pixels(void **state)
{
    struct gen_buf b;
    struct img_pixels px;
    texture(&server, "Checker", 0);
    checkerboard_png(&b, 1024, 3);
    upload(&server, "Checker", "diffuse_std.png", &b);
    gen_buf_free(&b);
    expect_image(&server, "Checker", "diffuse_low.png", "image/png", 512, 512, &px);
    double m = mean_of(&px);
    img_pixels_cleanup(&px);
    if (fabs(m - 187.5) > 2.5)
        fail_msg("diffuse checkerboard at low: mean %.2f, want about 188 (linear light)", m);

    checkerboard_png(&b, 1024, 1);
    upload(&server, "Checker", "roughness_std.png", &b);
    gen_buf_free(&b);
    struct th_response r;
    get(&server, "Checker", "roughness_low.png", NULL, &r);
    assert_int_equal(r.status, 200);
    struct img_info info;
    decode_body(&r, &info, &px);
    assert_int_equal(info.channels, 1); /* grey stays grey: one channel */
    assert_int_equal(px.channels, 1);
    assert_int_equal(px.width, 512);
    m = mean_of(&px);
    img_pixels_cleanup(&px);
    th_response_free(&r);
    if (fabs(m - 127.5) > 2.5)
        fail_msg("roughness checkerboard at low: mean %.2f, want about 128 (plain values)", m);
    /* a grey map as JPEG is one channel too; so is one uploaded as RGB (a grey JPEG) */
    get(&server, "Checker", "roughness_low.jpg", NULL, &r);
    assert_int_equal(r.status, 200);
    decode_body(&r, &info, &px);
    assert_int_equal(px.channels, 1);
    img_pixels_cleanup(&px);
    th_response_free(&r);
    make(&b, IMG_FORMAT_JPEG, 1024, 1024, 3, GEN_GREY);
    upload(&server, "Checker", "metalness_std.jpg", &b);
    gen_buf_free(&b);
    const char *grey[] = {"metalness_low.png", "metalness_low.jpg"};
    for (size_t i = 0; i < 2; i++) {
        get(&server, "Checker", grey[i], NULL, &r);
        assert_int_equal(r.status, 200);
        decode_body(&r, &info, &px);
        if (px.channels != 1)
            fail_msg("%s of an RGB grey upload has %u channels, want 1", grey[i], px.channels);
        img_pixels_cleanup(&px);
        th_response_free(&r);
    }

    /* normals tilted 60 degrees left and right in a checkerboard: averaged they would be
     * (0, 0, 0.5); renormalised they are (0, 0, 1) */
    struct img_pixels n = {.width = 1024, .height = 1024, .channels = 3};
    n.data = malloc(1024 * 1024 * 3);
    assert_non_null(n.data);
    for (uint32_t y = 0; y < 1024; y++)
        for (uint32_t x = 0; x < 1024; x++) {
            unsigned char *p = n.data + ((size_t)y * 1024 + x) * 3;
            p[0] = ((x + y) & 1) ? 238 : 17; /* +-sin 60 */
            p[1] = 128;
            p[2] = 191; /* cos 60 */
        }
    gen_png(&n, &(struct gen_png){0}, &b);
    img_pixels_cleanup(&n);
    upload(&server, "Checker", "normals_std.png", &b);
    gen_buf_free(&b);
    expect_image(&server, "Checker", "normals_low.png", "image/png", 512, 512, &px);
    double worst = 0;
    for (size_t i = 0; i < 512 * 512; i++) {
        double v[3], len = 0;
        for (int c = 0; c < 3; c++) {
            v[c] = px.data[i * 3 + (size_t)c] / 127.5 - 1.0;
            len += v[c] * v[c];
        }
        double d = fabs(sqrt(len) - 1.0);
        worst = d > worst ? d : worst;
    }
    img_pixels_cleanup(&px);
    if (worst > 0.03)
        fail_msg("normals_low.png: a normal is %.3f off unit length", worst);
}

/* The chroma subsampling of a JPEG's first component (2: 4:2:0, 1: 4:4:4). */
static int
jpeg_h_samp(const struct th_response *r)
{
    struct jpeg_decompress_struct d;
    struct jpeg_error_mgr err;
    d.err = jpeg_std_error(&err);
    jpeg_create_decompress(&d);
    jpeg_mem_src(&d, (const unsigned char *)r->body, (unsigned long)r->body_len);
    assert_int_equal(jpeg_read_header(&d, TRUE), JPEG_HEADER_OK);
    int h = d.comp_info[0].h_samp_factor;
    jpeg_destroy_decompress(&d);
    return h;
}

/* Derivatives carry no profile or colour chunk, whatever the source had; normal maps in JPEG
 * are 4:4:4, colour 4:2:0. */
static void
test_no_metadata(void **state)
{
    texture(&server, "Meta", 0);
    struct gen_recipe rec = {.format = IMG_FORMAT_PNG,
                             .w = 1024,
                             .h = 1024,
                             .ch = 3,
                             .pattern = GEN_COLOUR,
                             .profile = GEN_PROFILE_SRGB,
                             .png = {.srgb = true, .gama = 45455}};
    struct gen_buf b;
    gen_make(&rec, &b, NULL);
    upload(&server, "Meta", "diffuse_std.png", &b);
    upload(&server, "Meta", "normals_std.png", &b);
    gen_buf_free(&b);
    const char *files[] = {"diffuse_low.jpg", "diffuse_low.png", "diffuse_low.webp",
                           "normals_low.jpg", "normals_low.png", "normals_low.webp"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        struct th_response r;
        get(&server, "Meta", files[i], NULL, &r);
        assert_int_equal(r.status, 200);
        struct gen_buf body = {(unsigned char *)r.body, r.body_len};
        int fd = gen_fd(&body);
        struct img_info info;
        assert_int_equal(img_probe_fd(fd, NULL, &info), IMG_OK);
        close(fd);
        if (info.colour != 0)
            fail_msg("%s carries colour metadata (tags %#x)", files[i], info.colour);
        if (strcmp(files[i], "diffuse_low.jpg") == 0)
            assert_int_equal(jpeg_h_samp(&r), 2);
        if (strcmp(files[i], "normals_low.jpg") == 0)
            assert_int_equal(jpeg_h_samp(&r), 1);
        th_response_free(&r);
    }
}

/* 404 without an image of the map; 422 for a sheen with alpha as JPEG; neither is cached. */
static void
test_not_found_and_unmakeable(void **state)
{
    struct th_response r;
    char buf[100];
    texture(&server, "Empty", 0);
    get(&server, "Empty", "diffuse_std.jpg", NULL, &r);
    th_assert_problem(&r, 404, "R-API-NOT-FOUND", NULL, NULL);
    assert_null(th_header(&r, "ETag", buf, sizeof buf));
    th_response_free(&r);
    get(&server, "Empty", "diffuse_std", NULL, &r);
    th_assert_problem(&r, 404, "R-API-NOT-FOUND", NULL, NULL);
    th_response_free(&r);

    struct gen_buf b;
    texture(&server, "Sheen", 0);
    make(&b, IMG_FORMAT_PNG, 256, 256, 4, GEN_COLOUR);
    upload(&server, "Sheen", "sheen_std.png", &b);
    gen_buf_free(&b);
    /* another map of the texture: still 404 */
    get(&server, "Sheen", "diffuse_low.jpg", NULL, &r);
    th_assert_problem(&r, 404, "R-API-NOT-FOUND", NULL, NULL);
    th_response_free(&r);
    unsigned long long failed = metric(&server, "idmatd_derive_failed_total");
    for (int i = 0; i < 2; i++) { /* the second time too: a failure is not cached */
        get(&server, "Sheen", "sheen_low.jpg", NULL, &r);
        th_assert_problem(&r, 422, "R-TEX-1", NULL, NULL);
        /* an error is not the derivative: no ETag, nothing a cache may keep for a day */
        assert_null(th_header(&r, "ETag", buf, sizeof buf));
        if (th_header(&r, "Cache-Control", buf, sizeof buf) != NULL)
            assert_null(strstr(buf, "max-age"));
        th_response_free(&r);
    }
    assert_int_equal(metric(&server, "idmatd_derive_failed_total"), failed + 2);
    /* as PNG and WebP it keeps its alpha (sheen roughness) */
    struct img_pixels px;
    expect_image(&server, "Sheen", "sheen_low.png", "image/png", 256, 256, &px);
    assert_int_equal(px.channels, 4);
    img_pixels_cleanup(&px);
    expect_image(&server, "Sheen", "sheen_low.webp", "image/webp", 256, 256, &px);
    assert_int_equal(px.channels, 4);
    img_pixels_cleanup(&px);
    /* negotiated without WebP: the source's format, PNG */
    get(&server, "Sheen", "sheen_low", NULL, &r);
    assert_int_equal(r.status, 200);
    assert_string_equal(th_header(&r, "Content-Type", buf, sizeof buf), "image/png");
    th_response_free(&r);
}

/* N requests at once for the same missing derivative: computed once, the others joined. */
static void
test_single_flight(void **state)
{
    enum { N = 8 };
    texture(&server, "Flight", 0);
    upload(&server, "Flight", "diffuse_high.jpg", &master);
    unsigned long long c0 = metric(&server, COMPUTED), j0 = metric(&server, JOINED),
                       h0 = metric(&server, HITS);
    pthread_barrier_t barrier;
    pthread_barrier_init(&barrier, NULL, N);
    struct fetch f[N];
    pthread_t t[N];
    for (int i = 0; i < N; i++)
        fetch_start(&f[i], &t[i], &server, "Flight", "diffuse_std.jpg", &barrier, NULL);
    for (int i = 0; i < N; i++)
        pthread_join(t[i], NULL);
    pthread_barrier_destroy(&barrier);
    for (int i = 0; i < N; i++) {
        assert_int_equal(f[i].rc, 0);
        if (f[i].r.status != 200)
            fail_msg("request %d: %ld %s", i, f[i].r.status, f[i].r.body);
        assert_int_equal(header_long(&f[i].r, "X-Image-Width"), 1024);
        assert_int_equal(f[i].r.body_len, f[0].r.body_len);
        assert_memory_equal(f[i].r.body, f[0].r.body, f[0].r.body_len);
    }
    for (int i = 0; i < N; i++)
        th_response_free(&f[i].r);
    unsigned long long computed = metric(&server, COMPUTED) - c0,
                       joined = metric(&server, JOINED) - j0, hits = metric(&server, HITS) - h0;
    if (computed != 1 || joined + hits != N - 1 || joined < 1)
        fail_msg("%d requests at once: computed %llu, joined %llu, cache hits %llu; want 1, and "
                 "%d joined or hit, at least one joined",
                 N, computed, joined, hits, N - 1);
    /* and now it is a cache hit */
    struct th_response r;
    get(&server, "Flight", "diffuse_std.jpg", NULL, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(metric(&server, HITS), h0 + hits + 1);
    assert_int_equal(metric(&server, COMPUTED), c0 + 1);
}

/* One worker, a queue of one: distinct derivatives beyond that are refused at once with 503
 * and Retry-After, while a cache hit and /healthz are answered meanwhile. */
static void
test_queue_full(void **state)
{
    enum { N = 6 };
    struct th_server *s = &other;
    const char *extra[] = {"--derive-workers", "1", "--derive-queue", "1", NULL};
    th_server_start(s, NULL, extra);
    project(s);
    texture(s, "Busy", 0);
    upload(s, "Busy", "diffuse_high.jpg", &master);
    expect_image(s, "Busy", "diffuse_low.jpg", "image/jpeg", 512, 512, NULL); /* cached now */

    const char *files[N] = {"diffuse_high.png", "diffuse_high.webp", "diffuse_std.png",
                            "diffuse_std.webp", "diffuse_std.jpg",   "diffuse_low.png"};
    pthread_barrier_t barrier;
    pthread_barrier_init(&barrier, NULL, N);
    atomic_int done = 0;
    struct fetch f[N];
    pthread_t t[N];
    for (int i = 0; i < N; i++)
        fetch_start(&f[i], &t[i], s, "Busy", files[i], &barrier, &done);
    /* the refusals come back at once, the accepted ones after their pixels */
    for (double t0 = now_ms(); atomic_load(&done) == 0 && now_ms() - t0 < 10000;)
        sleep_ms(2);
    struct th_response r;
    get(s, "Busy", "diffuse_low.jpg", NULL, &r);
    assert_int_equal(r.status, 200);
    assert_int_equal(header_long(&r, "X-Image-Width"), 512);
    th_response_free(&r);
    assert_int_equal(th_request(s, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    /* ... while the worker is still busy with the accepted ones */
    unsigned long long queued = 0, busy = metric2(s, RUNNING, QUEUED, &queued);
    busy += queued; /* one snapshot: a job moving from the queue to the worker counts once */
    int finished = atomic_load(&done);
    for (int i = 0; i < N; i++)
        pthread_join(t[i], NULL);
    pthread_barrier_destroy(&barrier);
    int refused = 0, made = 0;
    for (int i = 0; i < N; i++) {
        assert_int_equal(f[i].rc, 0);
        if (f[i].r.status == 503) {
            char ra[32];
            th_assert_problem(&f[i].r, 503, NULL, NULL, NULL);
            assert_non_null(th_header(&f[i].r, "Retry-After", ra, sizeof ra));
            assert_true(atoi(ra) >= 1);
            assert_null(th_header(&f[i].r, "ETag", ra, sizeof ra));
            refused++;
        } else if (f[i].r.status == 200) {
            made++;
        } else {
            fail_msg("%s: %ld %s", files[i], f[i].r.status, f[i].r.body);
        }
        th_response_free(&f[i].r);
    }
    /* the order is the point: the hit and /healthz were answered while jobs still ran */
    if (refused < 1 || made < 1 || busy < 1 || finished >= N)
        fail_msg("of %d derivatives at once %d were refused and %d made; when the hit and "
                 "/healthz were answered %d requests had finished and %llu jobs were running or "
                 "queued",
                 N, refused, made, finished, busy);
    assert_int_equal(metric(s, REJECTED), (unsigned long long)refused);
    /* a refusal was not remembered: asked again, it is made */
    for (int i = 0; i < N; i++) /* high is the 4096 upload itself, converted */
        expect_image(s, "Busy", files[i], NULL,
                     strstr(files[i], "high")  ? 4096
                     : strstr(files[i], "std") ? 1024
                                               : 512,
                     strstr(files[i], "high")  ? 4096
                     : strstr(files[i], "std") ? 1024
                                               : 512,
                     NULL);
    assert_int_equal(th_server_stop(s), 0);
    th_server_cleanup(s);
}

/* --warm: an upload's low, std and high are computed without any GET, and GETs then hit the
 * cache; without --warm nothing is computed unless ?warm=1. */
static void
test_warm(void **state)
{
    struct gen_buf b;
    make(&b, IMG_FORMAT_JPEG, 2048, 1024, 3, GEN_COLOUR);

    struct th_server *s = &other;
    const char *extra[] = {"--warm", "--derive-workers", "2", NULL};
    th_server_start(s, NULL, extra);
    project(s);
    texture(s, "Warm", 0);
    upload(s, "Warm", "diffuse_high.jpg", &b);
    /* low and std; high is the upload itself, which answers as stored */
    unsigned long long c = metric_wait(s, COMPUTED, 2, 10000);
    if (c < 2)
        fail_msg("--warm: %llu derivatives computed 10 s after the upload, want 2", c);
    unsigned long long h0 = metric(s, HITS);
    expect_image(s, "Warm", "diffuse_low.jpg", "image/jpeg", 512, 256, NULL);
    expect_image(s, "Warm", "diffuse_std.jpg", "image/jpeg", 1024, 512, NULL);
    expect_image(s, "Warm", "diffuse_high", "image/jpeg", 2048, 1024, NULL);
    assert_int_equal(metric(s, HITS), h0 + 2);
    assert_int_equal(metric(s, COMPUTED), c);
    assert_int_equal(th_server_stop(s), 0);
    th_server_cleanup(s);

    /* the shared server has no --warm: an upload computes nothing, ?warm=1 asks for it */
    texture(&server, "Warm", 0);
    unsigned long long c0 = metric(&server, COMPUTED);
    upload(&server, "Warm", "diffuse_high.jpg", &b);
    /* --warm queues its jobs before the upload is answered: none may be there now */
    assert_int_equal(metric(&server, COMPUTED), c0);
    assert_int_equal(metric(&server, RUNNING) + metric(&server, QUEUED), 0);
    texture(&server, "Warm2", 0);
    gen_buf_free(&b);
    make(&b, IMG_FORMAT_JPEG, 2048, 1024, 3, GEN_NEAR_GREY); /* other bytes, other keys */
    upload_q(&server, "Warm2", "diffuse_high.jpg", "warm=1", &b, NULL);
    c = metric_wait(&server, COMPUTED, c0 + 2, 10000);
    if (c < c0 + 2)
        fail_msg("?warm=1: %llu derivatives computed 10 s after the upload, want 2", c - c0);
    h0 = metric(&server, HITS);
    expect_image(&server, "Warm2", "diffuse_std.jpg", "image/jpeg", 1024, 512, NULL);
    assert_int_equal(metric(&server, HITS), h0 + 1);
    gen_buf_free(&b);
}

/* SIGTERM while requests are parked on derivatives: each still gets its answer (200 when its
 * derivative was made, 503 when it was still queued), and the server exits 0. */
static void
shutdown_case(const char *timeout)
{
    struct th_server *s = &other;
    const char *extra[] = {"--derive-workers", "1", "--shutdown-timeout", timeout, NULL};
    th_server_start(s, NULL, extra);
    project(s);
    texture(s, "Stop", 0);
    upload(s, "Stop", "diffuse_high.jpg", &master);
    struct fetch f[2];
    pthread_t t[2];
    fetch_start(&f[0], &t[0], s, "Stop", "diffuse_high.png", NULL, NULL);
    if (metric_wait(s, RUNNING, 1, 5000) < 1)
        fail_msg("the derivative did not start");
    fetch_start(&f[1], &t[1], s, "Stop", "diffuse_high.webp", NULL, NULL);
    if (metric_wait(s, QUEUED, 1, 5000) < 1)
        fail_msg("the second derivative was not queued");
    kill(s->pid, SIGTERM);
    for (int i = 0; i < 2; i++)
        pthread_join(t[i], NULL);
    int rc = th_server_stop(s); /* waits for the exit the SIGTERM above began */
    for (int i = 0; i < 2; i++) {
        if (f[i].rc != 0)
            fail_msg("--shutdown-timeout %s: request %d got no answer", timeout, i);
        if (f[i].r.status != 200 && f[i].r.status != 503)
            fail_msg("--shutdown-timeout %s: request %d: %ld %s", timeout, i, f[i].r.status,
                     f[i].r.body);
        char buf[32];
        if (f[i].r.status == 200) /* the 4096 high upload in another format */
            assert_int_equal(header_long(&f[i].r, "X-Image-Width"), 4096);
        else
            assert_non_null(th_header(&f[i].r, "Retry-After", buf, sizeof buf));
    }
    /* the one being computed is finished and answered */
    assert_int_equal(f[0].r.status, 200);
    /* with time to wait, the queued one is made too */
    if (strcmp(timeout, "0") != 0)
        assert_int_equal(f[1].r.status, 200);
    for (int i = 0; i < 2; i++)
        th_response_free(&f[i].r);
    if (rc != 0) {
        th_dump_log(s);
        fail_msg("--shutdown-timeout %s: idmatd exited %d", timeout, rc);
    }
    th_server_cleanup(s);
}

static void
test_shutdown_while_parked(void **state)
{
    /* time enough for the queued derivative: under valgrind (tests/valgrind.sh) it takes
     * minutes */
    shutdown_case(th_wrapped() ? "600" : "30");
    shutdown_case("0");
}

/* <map>_<res> without an extension, when exactly that resolution was uploaded: the upload
 * itself answers unless negotiation picks another format. */
static void
test_negotiated_exact_upload(void **state)
{
    struct gen_buf b;
    make(&b, IMG_FORMAT_JPEG, 1024, 512, 3, GEN_COLOUR);
    texture(&server, "Exact", 0);
    upload(&server, "Exact", "diffuse_std.jpg", &b);
    struct th_response r;
    get(&server, "Exact", "diffuse_std", NULL, &r);
    assert_int_equal(r.status, 200);
    assert_int_equal(r.body_len, b.len);
    assert_memory_equal(r.body, b.data, b.len);
    char vary[64];
    assert_non_null(th_header(&r, "Vary", vary, sizeof vary));
    assert_string_equal(vary, "Accept");
    th_response_free(&r);
    const char *webp[] = {"Accept: image/webp,*/*", NULL};
    get(&server, "Exact", "diffuse_std", webp, &r);
    assert_int_equal(r.status, 200);
    char ct[64];
    assert_string_equal(th_header(&r, "Content-Type", ct, sizeof ct), "image/webp");
    th_response_free(&r);
    gen_buf_free(&b);
}

/* One resolution name, one size: a 2048 upload named diffuse_std.jpg is 2048 x 2048 as every
 * format of diffuse_std, negotiated too (a conversion, not a resize to the nominal 1024), while
 * diffuse_low is still made at 512; replacing the upload changes them all. */
static void
test_one_size_per_resolution(void **state)
{
    struct gen_buf b;
    make(&b, IMG_FORMAT_JPEG, 2048, 2048, 3, GEN_COLOUR);
    texture(&server, "OneSize", 0);
    upload(&server, "OneSize", "diffuse_std.jpg", &b);
    const char *std_names[] = {"diffuse_std.webp", "diffuse_std.png", "DIFFUSE_STD.WEBP"};
    for (size_t i = 0; i < sizeof std_names / sizeof std_names[0]; i++)
        expect_image(&server, "OneSize", std_names[i], NULL, 2048, 2048, NULL);
    const char *webp[] = {"Accept: image/webp,*/*", NULL};
    struct th_response r;
    struct img_pixels px = {0};
    get(&server, "OneSize", "diffuse_std", webp, &r);
    assert_int_equal(r.status, 200);
    char ct[64];
    assert_string_equal(th_header(&r, "Content-Type", ct, sizeof ct), "image/webp");
    assert_int_equal(header_long(&r, "X-Image-Width"), 2048);
    assert_int_equal(header_long(&r, "X-Image-Height"), 2048);
    decode_body(&r, NULL, &px);
    assert_int_equal(px.width, 2048);
    assert_int_equal(px.height, 2048);
    img_pixels_cleanup(&px);
    th_response_free(&r);
    /* one derivative whatever the spelling: the same ETag */
    char tag1[100], tag2[100];
    get(&server, "OneSize", "diffuse_std.webp", NULL, &r);
    assert_non_null(th_header(&r, "ETag", tag1, sizeof tag1));
    th_response_free(&r);
    get(&server, "OneSize", "Diffuse_Std.WebP", NULL, &r);
    assert_non_null(th_header(&r, "ETag", tag2, sizeof tag2));
    th_response_free(&r);
    assert_string_equal(tag1, tag2);
    /* the upload's own format is the stored file, under either spelling */
    const char *stored[] = {"diffuse_std.jpg", "diffuse_std.jpeg", "diffuse_std"};
    for (size_t i = 0; i < sizeof stored / sizeof stored[0]; i++) {
        get(&server, "OneSize", stored[i], NULL, &r);
        assert_int_equal(r.status, 200);
        assert_int_equal(r.body_len, b.len);
        assert_memory_equal(r.body, b.data, b.len);
        th_response_free(&r);
    }
    /* other resolutions are made to their targets from it */
    expect_image(&server, "OneSize", "diffuse_low.jpg", "image/jpeg", 512, 512, NULL);
    expect_image(&server, "OneSize", "diffuse_low.webp", "image/webp", 512, 512, NULL);
    gen_buf_free(&b);

    /* replaced by a 1536 PNG: every format of diffuse_std follows (the key names the source) */
    make(&b, IMG_FORMAT_PNG, 1536, 768, 3, GEN_COLOUR);
    char path[200];
    snprintf(path, sizeof path, TEXTURES "OneSize/images/diffuse_std.png");
    assert_int_equal(th_request(&server, "PUT", path, NULL, (const char *)b.data, b.len, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    gen_buf_free(&b);
    expect_image(&server, "OneSize", "diffuse_std.webp", "image/webp", 1536, 768, NULL);
    expect_image(&server, "OneSize", "diffuse_std.jpg", "image/jpeg", 1536, 768, NULL);
    expect_image(&server, "OneSize", "diffuse_low.png", "image/png", 512, 256, NULL);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sizes),
        cmocka_unit_test(test_source_pick),
        cmocka_unit_test(test_negotiation),
        cmocka_unit_test(test_negotiated_exact_upload),
        cmocka_unit_test(test_one_size_per_resolution),
        cmocka_unit_test(test_etags),
        cmocka_unit_test(test_pixels),
        cmocka_unit_test(test_no_metadata),
        cmocka_unit_test(test_not_found_and_unmakeable),
        cmocka_unit_test(test_single_flight),
        cmocka_unit_test_teardown(test_queue_full, other_stop),
        cmocka_unit_test_teardown(test_warm, other_stop),
        cmocka_unit_test_teardown(test_shutdown_while_parked, other_stop),
    };
    return th_run_group_tests(tests, setup, teardown);
}
