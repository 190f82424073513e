/*
 * What the README promises about images that no other test held it to: If-Range on a stored
 * file, derivative ETags that follow the encoder settings, and an upload on a full disk that
 * answers 507 while reads go on and succeeds once there is room, without a restart.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mount.h>
#include <unistd.h>
#include <cmocka.h>

#include "fixtures.h"
#include "gen.h"
#include "harness.h"

#define TEX "/v1/projects/acme/textures/Oak"

static void
fixture(const struct th_server *s)
{
    tf_project(s, "acme");
    tf_call(s, "PUT", TEX, "{}", NULL, 201, NULL);
}

static void
make(struct gen_buf *out, enum img_format f, uint32_t w, uint32_t h, enum gen_pattern pat)
{
    struct gen_recipe r = {.format = f, .w = w, .h = h, .ch = 3, .pattern = pat};
    gen_make(&r, out, NULL);
}

static long
put_image(const struct th_server *s, const char *file, const struct gen_buf *b,
          struct th_response *r)
{
    char path[256];
    snprintf(path, sizeof path, TEX "/images/%s", file);
    assert_int_equal(th_request(s, "PUT", path, NULL, (const char *)b->data, b->len, r), 0);
    return r->status;
}

static void
get(const struct th_server *s, const char *file, const char *const *headers, struct th_response *r)
{
    char path[256];
    snprintf(path, sizeof path, TEX "/images/%s", file);
    assert_int_equal(th_request(s, "GET", path, headers, NULL, 0, r), 0);
}

/* Range is honoured when If-Range names the current ETag; otherwise the whole file comes. */
static void
test_if_range(void **state)
{
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    fixture(&s);
    struct gen_buf b;
    make(&b, IMG_FORMAT_JPEG, 512, 512, GEN_COLOUR);
    struct th_response r;
    assert_int_equal(put_image(&s, "diffuse_std.jpg", &b, &r), 201);
    char etag[128], hdr[200];
    tf_etag(&r, etag, sizeof etag);
    th_response_free(&r);

    snprintf(hdr, sizeof hdr, "If-Range: %s", etag);
    const char *current[] = {"Range: bytes=0-9", hdr, NULL};
    get(&s, "diffuse_std.jpg", current, &r);
    assert_int_equal(r.status, 206);
    assert_int_equal(r.body_len, 10);
    assert_memory_equal(r.body, b.data, 10);
    th_response_free(&r);

    const char *stale[] = {"Range: bytes=0-9", "If-Range: \"not-the-current-one\"", NULL};
    get(&s, "diffuse_std.jpg", stale, &r);
    assert_int_equal(r.status, 200);
    assert_int_equal(r.body_len, b.len);
    th_response_free(&r);

    const char *dated[] = {"Range: bytes=0-9", "If-Range: Tue, 15 Dec 2026 10:00:00 GMT", NULL};
    get(&s, "diffuse_std.jpg", dated, &r); /* a date is no strong validator: the whole file */
    assert_int_equal(r.status, 200);
    assert_int_equal(r.body_len, b.len);
    th_response_free(&r);
    gen_buf_free(&b);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

/* The derivative's ETag is a digest of its cache key, which holds the encoder settings: other
 * settings, another ETag and other bytes; the old settings again, the old ETag. */
static void
test_encoder_flags_change_the_etag(void **state)
{
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    fixture(&s);
    struct gen_buf b;
    make(&b, IMG_FORMAT_PNG, 2048, 2048, GEN_COLOUR);
    struct th_response r;
    assert_int_equal(put_image(&s, "diffuse_high.png", &b, &r), 201);
    th_response_free(&r);
    gen_buf_free(&b);
    char dir[256];
    snprintf(dir, sizeof dir, "%s", s.data_dir);

    static const struct {
        const char *file;
        const char *flag, *value;
    } cases[] = {
        {"diffuse_low.jpg", "--jpeg-quality", "60"},
        {"diffuse_low.webp", "--webp-quality", "50"},
        {"diffuse_low.webp", "--webp-method", "1"},
        {"diffuse_low.png", "--png-level", "9"},
    };
    char first[4][128];
    size_t first_len[4];
    for (size_t i = 0; i < 4; i++) {
        get(&s, cases[i].file, NULL, &r);
        assert_int_equal(r.status, 200);
        tf_etag(&r, first[i], sizeof first[i]);
        first_len[i] = r.body_len;
        th_response_free(&r);
    }
    assert_int_equal(th_server_stop(&s), 0);

    for (size_t i = 0; i < 4; i++) {
        struct th_server other;
        const char *extra[] = {cases[i].flag, cases[i].value, NULL};
        th_server_start(&other, dir, extra);
        get(&other, cases[i].file, NULL, &r);
        assert_int_equal(r.status, 200);
        char etag[128];
        tf_etag(&r, etag, sizeof etag);
        if (strcmp(etag, first[i]) == 0)
            fail_msg("%s %s: %s keeps the ETag %s", cases[i].flag, cases[i].value, cases[i].file,
                     etag);
        /* lossless PNG at another level, or another WebP effort, may come out the same size;
         * a lower JPEG or WebP quality is smaller */
        if (strstr(cases[i].flag, "quality") != NULL && r.body_len >= first_len[i])
            fail_msg("%s %s: %zu bytes, not fewer than %zu", cases[i].flag, cases[i].value,
                     r.body_len, first_len[i]);
        th_response_free(&r);
        assert_int_equal(th_server_stop(&other), 0);
    }

    /* back to the defaults: the first ETags again */
    struct th_server again;
    th_server_start(&again, dir, NULL);
    for (size_t i = 0; i < 4; i++) {
        get(&again, cases[i].file, NULL, &r);
        char etag[128];
        tf_etag(&r, etag, sizeof etag);
        assert_string_equal(etag, first[i]);
        th_response_free(&r);
    }
    assert_int_equal(th_server_stop(&again), 0);
    th_server_cleanup(&again);
}

/* An upload that does not fit answers 507 with Retry-After; reads go on; once there is room
 * the same upload succeeds, without a restart. The data directory is a small tmpfs (skipped
 * where mounting one is not permitted). */
static void
test_upload_on_a_full_disk(void **state)
{
    char dir[64];
    tf_tmpfs_mount("12m", dir, sizeof dir);
    struct th_server s;
    th_server_start(&s, dir, NULL);
    fixture(&s);
    struct gen_buf small, big;
    make(&small, IMG_FORMAT_JPEG, 256, 256, GEN_COLOUR);
    make(&big, IMG_FORMAT_PNG, 2048, 2048, GEN_COLOUR);
    struct th_response r;
    assert_int_equal(put_image(&s, "diffuse_low.jpg", &small, &r), 201);
    th_response_free(&r);

    /* fill the file system, then give back a quarter of what the big upload needs */
    char ballast[300];
    tf_fill_disk(dir, big.len / 4, ballast, sizeof ballast);

    long status = put_image(&s, "diffuse_std.png", &big, &r);
    if (status != 507)
        fail_msg("an upload that does not fit answered %ld: %s", status, r.body);
    th_assert_problem(&r, 507, NULL, NULL, NULL);
    char ra[32];
    assert_non_null(th_header(&r, "Retry-After", ra, sizeof ra));
    th_response_free(&r);
    get(&s, "diffuse_low.jpg", NULL, &r); /* reads go on */
    assert_int_equal(r.status, 200);
    assert_int_equal(r.body_len, small.len);
    th_response_free(&r);

    unlink(ballast);
    assert_int_equal(put_image(&s, "diffuse_std.png", &big, &r), 201);
    th_response_free(&r);
    gen_buf_free(&small);
    gen_buf_free(&big);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
    tf_tmpfs_unmount(dir);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_if_range),
        cmocka_unit_test(test_encoder_flags_change_the_etag),
        cmocka_unit_test(test_upload_on_a_full_disk),
    };
    return th_run_group_tests(tests, NULL, NULL);
}
