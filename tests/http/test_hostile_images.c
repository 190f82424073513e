/*
 * Hostile images over HTTP (ctest labels http, hostile): files of 64 x 64 pixels and megabytes
 * of everything else (the 2.3 MB PNG of 300 zTXt chunks, text and marker floods, a
 * 16 MB ICC profile, 24 MB of EXIF, a forged WebP size, a profile whose CLUT claims 199 MB),
 * uploaded with a project write token as a supplier's script would. Each answer is asserted
 * (201, or 422 with its rule), the daemon's peak RSS (VmHWM from /proc) may grow by a few MB
 * at most for the upload and for an anonymous GET of a derivative of an accepted file, and
 * the server still answers /healthz afterwards. Never a time.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "gen.h"
#include "harness.h"

#define PROJECT "/v1/projects/acme"

/* How far one request may raise the daemon's peak RSS, in KiB. Before the decoders were
 * bounded, the zTXt PNG alone raised it by 2.2 GB, on upload and on every uncached derivative. */
#define MAX_GROWTH_KIB (6 * 1024)

/* Under AddressSanitizer every allocation also costs its shadow, an eighth of its size: the
 * pixel buffer a forged header claims is allocated (never touched) before the data runs out. */
#if defined(__SANITIZE_ADDRESS__)
#define SHADOW_KIB(bytes) ((long)((bytes) / 8 / 1024) + 1024)
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SHADOW_KIB(bytes) ((long)((bytes) / 8 / 1024) + 1024)
#endif
#endif
#ifndef SHADOW_KIB
#define SHADOW_KIB(bytes) 0L
#endif

static struct th_server server;
static char write_token[128];

static void
must(const char *method, const char *path, const char *json, long want, struct th_response *out)
{
    struct th_response r;
    assert_int_equal(th_json_request(&server, method, path, json, &r), 0);
    if (r.status != want)
        fail_msg("%s %s: %ld, want %ld: %s", method, path, r.status, want, r.body);
    if (out != NULL)
        *out = r;
    else
        th_response_free(&r);
}

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    must("POST", "/v1/projects", "{\"Name\":\"acme\",\"Visibility\":\"public\"}", 201, NULL);
    struct th_response r;
    must("POST", "/v1/tokens", "{\"scope\":\"write\",\"project\":\"acme\"}", 201, &r);
    cJSON *doc = th_json(&r);
    const cJSON *t = cJSON_GetObjectItemCaseSensitive(doc, "token");
    assert_true(cJSON_IsString(t));
    snprintf(write_token, sizeof write_token, "%s", t->valuestring);
    cJSON_Delete(doc);
    th_response_free(&r);
    return 0;
}

/* PUTs file as texture tex's image name with the write token; the answer into *r. */
static long
upload(const char *tex, const char *name, const struct gen_buf *file, struct th_response *r)
{
    char path[256];
    snprintf(path, sizeof path, PROJECT "/textures/%s", tex);
    must("PUT", path, "{}", 201, NULL);
    snprintf(path, sizeof path, PROJECT "/textures/%s/images/%s", tex, name);
    long before = th_proc_kb(server.pid, "VmHWM");
    assert_int_equal(th_request_as(&server, write_token, "PUT", path, NULL,
                                   (const char *)file->data, file->len, r),
                     0);
    return th_proc_kb(server.pid, "VmHWM") - before;
}

/* An anonymous GET of a derivative of tex (computed now: nothing is cached yet). */
static long
derivative(const char *tex, const char *name)
{
    char path[256];
    snprintf(path, sizeof path, PROJECT "/textures/%s/images/%s", tex, name);
    long before = th_proc_kb(server.pid, "VmHWM");
    struct th_response r;
    assert_int_equal(th_request_as(&server, NULL, "GET", path, NULL, NULL, 0, &r), 0);
    long growth = th_proc_kb(server.pid, "VmHWM") - before;
    if (r.status != 200)
        fail_msg("GET %s: %ld %s", path, r.status, r.body);
    char width[32];
    assert_string_equal(th_header(&r, "X-Image-Width", width, sizeof width), "64");
    th_response_free(&r);
    return growth;
}

static void
assert_serving(void)
{
    struct th_response r;
    assert_int_equal(th_request_as(&server, NULL, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
}

enum maker {
    MAKE_PNG,
    MAKE_JPEG,
    MAKE_WEBP,
};

static const struct hostile_case {
    const char *what;
    const char *file; /* the image's name in its texture */
    enum maker maker;
    struct gen_png_extra png;
    struct gen_jpeg_extra jpeg;
    struct gen_webp_extra webp;
    enum gen_profile profile;
    long status;
    const char *rule;    /* of the 422, or of the warning a 201 must carry (NULL: none) */
    const char *derived; /* a derivative to GET after a 201 */
} cases[] = {
    {"the issue's PNG: 300 zTXt chunks inflating to 7.5 MB each", "diffuse_std.png", MAKE_PNG,
     .png = {.ztxt = 300, .ztxt_bytes = 7500000}, .status = 201, .derived = "diffuse_low.webp"},
    {"PNG with 5000 tEXt chunks", "diffuse_std.png", MAKE_PNG, .png = {.text_before = 5000},
     .status = 422, .rule = "R-API-IMAGE-METADATA"},
    {"PNG with 50000 tEXt chunks after the pixels and 8 MB after IEND", "diffuse_std.png", MAKE_PNG,
     .png = {.text_after = 50000, .tail = 8u << 20}, .status = 201, .derived = "diffuse_low.jpg"},
    {"PNG whose IDAT stream goes on for 64 MB past the pixels", "diffuse_std.png", MAKE_PNG,
     .png = {.idat_bomb = true}, .status = 422, .rule = "R-TEX-1"},
    {"PNG whose iCCP CLUT claims 199 MB", "diffuse_std.png", MAKE_PNG,
     .profile = GEN_PROFILE_HOSTILE, .status = 201, .rule = "R-TEX-3",
     .derived = "diffuse_high.png"},
    {"JPEG with 3000 APP2 segments", "diffuse_std.jpg", MAKE_JPEG,
     .jpeg = {.app_before = 3000, .app_bytes = 100}, .status = 422, .rule = "R-API-IMAGE-METADATA"},
    {"JPEG with a 16 MB ICC profile in 255 APP2 segments", "diffuse_std.jpg", MAKE_JPEG,
     .jpeg = {.icc_parts = 255}, .status = 201, .rule = "R-TEX-3", .derived = "diffuse_low.png"},
    {"progressive JPEG with 3000 COM segments before each scan", "diffuse_std.jpg", MAKE_JPEG,
     .jpeg = {.progressive = true, .com_between = 3000}, .status = 201,
     .derived = "diffuse_low.webp"},
    {"WebP with 24 MB of EXIF", "diffuse_std.webp", MAKE_WEBP, .webp = {.exif_bytes = 24u << 20},
     .status = 201, .derived = "diffuse_low.jpg"},
    {"WebP whose VP8L header claims 8000 x 8000", "diffuse_std.webp", MAKE_WEBP,
     .webp = {.claim_w = 8000, .claim_h = 8000}, .status = 422, .rule = "R-TEX-1"},
};

static void
make(const struct hostile_case *c, struct gen_buf *file)
{
    struct gen_buf icc = {0};
    gen_profile(c->profile, &icc);
    const struct gen_buf *iccp = icc.len > 0 ? &icc : NULL;
    switch (c->maker) {
    case MAKE_PNG: {
        struct gen_png_extra o = c->png;
        o.icc = iccp;
        gen_png_extra(64, 64, &o, file);
        break;
    }
    case MAKE_JPEG:
        gen_jpeg_extra(64, 64, &c->jpeg, file);
        break;
    case MAKE_WEBP: {
        struct gen_webp_extra o = c->webp;
        o.icc = iccp;
        gen_webp_extra(64, 64, &o, file);
        break;
    }
    }
    gen_buf_free(&icc);
}

/* Whether the 201's warnings carry rule. */
static bool
warns(const struct th_response *r, const char *rule)
{
    cJSON *doc = th_json(r);
    bool found = false;
    const cJSON *w;
    cJSON_ArrayForEach(w, cJSON_GetObjectItem(doc, "warnings"))
    {
        const cJSON *id = cJSON_GetObjectItem(w, "rule");
        found = found || (cJSON_IsString(id) && strcmp(id->valuestring, rule) == 0);
    }
    cJSON_Delete(doc);
    return found;
}

static void
test_hostile_uploads(void **state)
{
    /* warm-up: one ordinary upload and derivative, so that first-use costs (threads, pools,
     * library pages) are not counted against the first case */
    struct gen_buf plain;
    gen_png_extra(64, 64, &(struct gen_png_extra){0}, &plain);
    struct th_response r;
    upload("Warm", "diffuse_std.png", &plain, &r);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    derivative("Warm", "diffuse_low.webp");
    derivative("Warm", "diffuse_low.jpg");
    gen_buf_free(&plain);

    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct hostile_case *c = &cases[i];
        char tex[16];
        snprintf(tex, sizeof tex, "H%zu", i);
        struct gen_buf file;
        make(c, &file);
        long growth = upload(tex, c->file, &file, &r);
        print_message("%-62s %9zu bytes: %ld, peak RSS +%ld KiB\n", c->what, file.len, r.status,
                      growth);
        if (r.status != c->status)
            fail_msg("%s: %ld, want %ld: %s", c->what, r.status, c->status, r.body);
        char self[256];
        snprintf(self, sizeof self, PROJECT "/textures/%s/images/%s", tex, c->file);
        if (c->status == 422) /* naming the file */
            th_assert_problem(&r, 422, c->rule, "path", self);
        else if (c->rule != NULL && !warns(&r, c->rule))
            fail_msg("%s: no %s warning: %s", c->what, c->rule, r.body);
        th_response_free(&r);
        long max = MAX_GROWTH_KIB + SHADOW_KIB((uint64_t)c->webp.claim_w * c->webp.claim_h * 3);
        if (growth > max)
            fail_msg("%s: the upload raised the server's peak RSS by %ld KiB", c->what, growth);
        if (c->derived != NULL) {
            growth = derivative(tex, c->derived);
            print_message("%-62s GET %s: peak RSS +%ld KiB\n", "", c->derived, growth);
            if (growth > MAX_GROWTH_KIB)
                fail_msg("%s: GET %s raised the server's peak RSS by %ld KiB", c->what, c->derived,
                         growth);
        }
        gen_buf_free(&file);
        assert_serving();
    }
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_hostile_uploads),
    };
    return cmocka_run_group_tests(tests, start, th_group_stop);
}
