/*
 * Texture images over HTTP (issue 5): upload by spec file name, every refusal with its status
 * and rule (animated WebP, too many progressive scans included), the stored file served back
 * byte for byte (ETag, 304, Range), colour profiles removed as --icc says (convert, strip,
 * reject), conditional uploads (If-Match, If-None-Match: *), a 200 MB body streamed through
 * without the server's memory growing, and a server killed in the middle of an upload leaving
 * nothing half stored.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <curl/curl.h>
#include <dirent.h>
#include <ftw.h>
#include <inttypes.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "gen.h"
#include "harness.h"
#include "img_probe.h"

#define TEX "/v1/projects/acme/textures/Oak"

static struct th_server server;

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
fixture(const struct th_server *s)
{
    must(s, "POST", "/v1/projects", "{\"Name\":\"acme\"}", 201);
    must(s, "PUT", TEX, "{\"PatchSize\":{\"Width\":0.5,\"Height\":0.5}}", 201);
    must(s, "PUT", "/v1/projects/acme/materials/OakMat",
         "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5},\"DiffuseMap\":\"Oak\"}", 201);
}

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    fixture(&server);
    return 0;
}

static void
make(struct gen_buf *out, enum img_format f, uint32_t w, uint32_t h, unsigned ch,
     enum gen_pattern pat, enum gen_profile prof, long cut)
{
    struct gen_recipe r = {
        .format = f, .w = w, .h = h, .ch = ch, .pattern = pat, .profile = prof, .cut = cut};
    gen_make(&r, out, NULL);
}

static void
put_image(const struct th_server *s, const char *file, const struct gen_buf *b,
          struct th_response *r)
{
    char path[256];
    snprintf(path, sizeof path, TEX "/images/%s", file);
    assert_int_equal(th_request(s, "PUT", path, NULL, (const char *)b->data, b->len, r), 0);
}

static void
test_upload_and_serve_back(void **state)
{
    struct gen_buf jpg;
    make(&jpg, IMG_FORMAT_JPEG, 1024, 1024, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    struct th_response r;
    put_image(&server, "diffuse_std.jpg", &jpg, &r);
    if (r.status != 201)
        fail_msg("upload: %ld %s", r.status, r.body);
    char etag[100], loc[300];
    assert_non_null(th_header(&r, "ETag", etag, sizeof etag));
    assert_string_equal(th_header(&r, "Location", loc, sizeof loc), TEX "/images/diffuse_std.jpg");
    cJSON *doc = th_json(&r);
    assert_int_equal(cJSON_GetObjectItem(doc, "width")->valueint, 1024);
    assert_int_equal(cJSON_GetObjectItem(doc, "channels")->valueint, 3);
    assert_string_equal(cJSON_GetObjectItem(doc, "format")->valuestring, "jpeg");
    assert_int_equal((size_t)cJSON_GetObjectItem(doc, "bytes")->valuedouble, jpg.len);
    char quoted[80];
    snprintf(quoted, sizeof quoted, "\"%s\"", cJSON_GetObjectItem(doc, "sha256")->valuestring);
    assert_string_equal(etag, quoted); /* the strong ETag is the content's SHA-256 */
    const cJSON *mean = cJSON_GetObjectItem(doc, "mean");
    assert_true(cJSON_IsNumber(cJSON_GetObjectItem(mean, "Red")));
    cJSON_Delete(doc);
    th_response_free(&r);

    /* byte for byte back, with the same ETag; HEAD agrees */
    assert_int_equal(th_request(&server, "GET", TEX "/images/diffuse_std.jpg", NULL, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 200);
    assert_int_equal(r.body_len, jpg.len);
    assert_memory_equal(r.body, jpg.data, jpg.len);
    char ct[64], got[100];
    assert_string_equal(th_header(&r, "Content-Type", ct, sizeof ct), "image/jpeg");
    assert_string_equal(th_header(&r, "ETag", got, sizeof got), etag);
    th_response_free(&r);

    char inm[120];
    snprintf(inm, sizeof inm, "If-None-Match: %s", etag);
    const char *h304[] = {inm, NULL};
    assert_int_equal(th_request(&server, "GET", TEX "/images/diffuse_std.jpg", h304, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 304);
    assert_int_equal(r.body_len, 0);
    th_response_free(&r);

    const char *hr[] = {"Range: bytes=10-19", NULL};
    assert_int_equal(th_request(&server, "GET", TEX "/images/diffuse_std.jpg", hr, NULL, 0, &r), 0);
    assert_int_equal(r.status, 206);
    assert_int_equal(r.body_len, 10);
    assert_memory_equal(r.body, jpg.data + 10, 10);
    char cr[64], want_cr[64];
    snprintf(want_cr, sizeof want_cr, "bytes 10-19/%zu", jpg.len);
    assert_string_equal(th_header(&r, "Content-Range", cr, sizeof cr), want_cr);
    th_response_free(&r);

    const char *hs[] = {"Range: bytes=-5", NULL};
    assert_int_equal(th_request(&server, "GET", TEX "/images/diffuse_std.jpg", hs, NULL, 0, &r), 0);
    assert_int_equal(r.status, 206);
    assert_memory_equal(r.body, jpg.data + jpg.len - 5, 5);
    th_response_free(&r);

    const char *hbad[] = {"Range: bytes=99999999-", NULL};
    assert_int_equal(th_request(&server, "GET", TEX "/images/diffuse_std.jpg", hbad, NULL, 0, &r),
                     0);
    th_assert_problem(&r, 416, "R-API-RANGE", "header", "Range");
    th_response_free(&r);

    /* listed; a second upload of the name replaces (200) */
    assert_int_equal(th_request(&server, "GET", TEX "/images", NULL, NULL, 0, &r), 0);
    assert_non_null(strstr(r.body, "\"file\":\"diffuse_std.jpg\""));
    th_response_free(&r);
    put_image(&server, "diffuse_std.jpg", &jpg, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    gen_buf_free(&jpg);

    /* the material that maps it no longer warns about a missing diffuse image */
    assert_int_equal(
        th_request(&server, "GET", "/v1/projects/acme/materials/OakMat", NULL, NULL, 0, &r), 0);
    assert_null(strstr(r.body, "no diffuse image"));
    th_response_free(&r);
}

struct refusal {
    const char *file;
    enum img_format format;
    uint32_t w, h;
    unsigned ch;
    enum gen_pattern pattern;
    long cut;
    long status;
    const char *rule;
};

static void
test_refusals(void **state)
{
    const struct refusal cases[] = {
        {"diffuse.jpg", IMG_FORMAT_JPEG, 64, 64, 3, GEN_COLOUR, 0, 422, "R-TEX-5"},
        {"shine_std.jpg", IMG_FORMAT_JPEG, 64, 64, 3, GEN_COLOUR, 0, 422, "R-TEX-5"},
        {"diffuse_mid.jpg", IMG_FORMAT_JPEG, 64, 64, 3, GEN_COLOUR, 0, 422, "R-TEX-5"},
        {"diffuse_std.gif", IMG_FORMAT_JPEG, 64, 64, 3, GEN_COLOUR, 0, 422, "R-TEX-5"},
        /* content and extension disagree */
        {"diffuse_low.png", IMG_FORMAT_JPEG, 512, 512, 3, GEN_COLOUR, 0, 422, "R-TEX-1"},
        /* truncated: refused, never half stored */
        {"diffuse_high.jpg", IMG_FORMAT_JPEG, 512, 512, 3, GEN_COLOUR, -400, 422, NULL},
        {"normals_std.png", IMG_FORMAT_PNG, 256, 256, 3, GEN_COLOUR, -100, 422, NULL},
        /* grey maps must be grey, sheen must carry alpha (R-PAR-1) */
        {"roughness_std.png", IMG_FORMAT_PNG, 256, 256, 3, GEN_COLOUR, 0, 422, "R-PAR-1"},
        {"metalness_std.webp", IMG_FORMAT_WEBP, 256, 256, 3, GEN_COLOUR, 0, 422, "R-PAR-1"},
        {"sheen_std.png", IMG_FORMAT_PNG, 256, 256, 3, GEN_COLOUR, 0, 422, "R-PAR-1"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct refusal *c = &cases[i];
        struct gen_buf b;
        make(&b, c->format, c->w, c->h, c->ch, c->pattern, GEN_PROFILE_NONE, c->cut);
        struct th_response r;
        put_image(&server, c->file, &b, &r);
        if (r.status != c->status)
            fail_msg("%s: %ld, want %ld: %s", c->file, r.status, c->status, r.body);
        th_assert_problem(&r, c->status, c->rule, NULL, NULL);
        th_response_free(&r);
        gen_buf_free(&b);
        /* nothing of it was stored (a GET of the name may still be answered by a derivative of
         * another upload: the listing of the uploads is what tells) */
        char listed[300];
        snprintf(listed, sizeof listed, "\"file\":\"%s\"", c->file);
        assert_int_equal(th_request(&server, "GET", TEX "/images", NULL, NULL, 0, &r), 0);
        if (strstr(r.body, listed) != NULL)
            fail_msg("%s is listed after a refused upload: %s", c->file, r.body);
        th_response_free(&r);
    }
}

static void
test_not_an_image_is_415(void **state)
{
    static const char text[] = "this is not an image, it is a text file that says so";
    struct th_response r;
    assert_int_equal(
        th_request(&server, "PUT", TEX "/images/diffuse_std.webp", NULL, text, sizeof text - 1, &r),
        0);
    th_assert_problem(&r, 415, "R-TEX-1", "path", TEX "/images/diffuse_std.webp");
    th_response_free(&r);
}

static void
test_pixel_bomb_refused_from_header(void **state)
{
    struct gen_buf b;
    gen_png_header(100000, 100000, &b);
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    struct th_response r;
    put_image(&server, "diffuse_high.png", &b, &r);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    th_assert_problem(&r, 422, "R-API-IMAGE-SIZE", NULL, NULL);
    assert_non_null(strstr(r.body, "100000 x 100000"));
    th_response_free(&r);
    gen_buf_free(&b);
}

static void
test_grey_and_sheen_accepted(void **state)
{
    struct gen_buf b;
    struct th_response r;
    make(&b, IMG_FORMAT_PNG, 512, 512, 1, GEN_GREY, GEN_PROFILE_NONE, 0);
    put_image(&server, "roughness_low.png", &b, &r);
    if (r.status != 201)
        fail_msg("grey roughness: %ld %s", r.status, r.body);
    cJSON *doc = th_json(&r);
    assert_int_equal(cJSON_GetObjectItem(doc, "channels")->valueint, 1);
    cJSON_Delete(doc);
    th_response_free(&r);
    gen_buf_free(&b);

    make(&b, IMG_FORMAT_PNG, 512, 512, 4, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    put_image(&server, "sheen_low.png", &b, &r);
    if (r.status != 201)
        fail_msg("RGBA sheen: %ld %s", r.status, r.body);
    th_response_free(&r);
    gen_buf_free(&b);

    /* a non-power-of-two size is kept, with its R-TEX-2 warning */
    make(&b, IMG_FORMAT_JPEG, 600, 600, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    put_image(&server, "diffuse_delta_std.jpg", &b, &r);
    assert_int_equal(r.status, 201);
    assert_non_null(strstr(r.body, "R-TEX-2"));
    th_response_free(&r);
    gen_buf_free(&b);
}

/* The file served back carries no colour metadata, whatever came in (R-TEX-3). */
static unsigned
served_colour_tags(const struct th_server *s, const char *file)
{
    char path[256];
    snprintf(path, sizeof path, TEX "/images/%s", file);
    struct th_response r;
    assert_int_equal(th_request(s, "GET", path, NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    struct gen_buf b = {(unsigned char *)r.body, r.body_len};
    int fd = gen_fd(&b);
    struct img_info info;
    assert_int_equal(img_probe_fd(fd, NULL, &info), IMG_OK);
    close(fd);
    th_response_free(&r);
    return info.colour;
}

static void
test_profiles_removed(void **state)
{
    struct gen_buf b;
    struct th_response r;
    make(&b, IMG_FORMAT_JPEG, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_SRGB, 0);
    put_image(&server, "diffuse_low.jpg", &b, &r);
    assert_int_equal(r.status, 201);
    assert_non_null(strstr(r.body, "\"icc\":\"stripped\""));
    assert_non_null(strstr(r.body, "R-TEX-3"));
    th_response_free(&r);
    gen_buf_free(&b);
    assert_int_equal(served_colour_tags(&server, "diffuse_low.jpg"), 0);

    make(&b, IMG_FORMAT_PNG, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_ADOBE, 0);
    put_image(&server, "normals_low.png", &b, &r);
    assert_int_equal(r.status, 201);
    assert_non_null(strstr(r.body, "\"icc\":\"converted\""));
    th_response_free(&r);
    gen_buf_free(&b);
    assert_int_equal(served_colour_tags(&server, "normals_low.png"), 0);
}

static void
test_delete(void **state)
{
    struct gen_buf b;
    struct th_response r;
    /* alpha is a grey map: the colour pattern is refused, a grey one accepted */
    make(&b, IMG_FORMAT_WEBP, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    put_image(&server, "alpha_high.webp", &b, &r);
    th_assert_problem(&r, 422, "R-PAR-1", NULL, NULL);
    th_response_free(&r);
    gen_buf_free(&b);
    make(&b, IMG_FORMAT_WEBP, 256, 256, 1, GEN_GREY, GEN_PROFILE_NONE, 0);
    put_image(&server, "alpha_high.webp", &b, &r);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    gen_buf_free(&b);
    assert_int_equal(
        th_request(&server, "DELETE", TEX "/images/alpha_high.webp", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 204);
    th_response_free(&r);
    assert_int_equal(th_request(&server, "GET", TEX "/images/alpha_high.webp", NULL, NULL, 0, &r),
                     0);
    th_assert_problem(&r, 404, "R-API-NOT-FOUND", NULL, NULL);
    th_response_free(&r);
    assert_int_equal(
        th_request(&server, "DELETE", TEX "/images/alpha_high.webp", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 404);
    th_response_free(&r);
}

static void
test_wrong_targets(void **state)
{
    struct gen_buf b;
    struct th_response r;
    make(&b, IMG_FORMAT_JPEG, 64, 64, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    /* a material is not a texture; a texture that does not exist */
    assert_int_equal(th_request(&server, "PUT",
                                "/v1/projects/acme/textures/OakMat/images/diffuse_std.jpg", NULL,
                                (const char *)b.data, b.len, &r),
                     0);
    th_assert_problem(&r, 404, "R-API-NOT-FOUND", NULL, NULL);
    th_response_free(&r);
    assert_int_equal(th_request(&server, "PUT",
                                "/v1/projects/acme/textures/Nope/images/diffuse_std.jpg", NULL,
                                (const char *)b.data, b.len, &r),
                     0);
    th_assert_problem(&r, 404, "R-API-NOT-FOUND", NULL, NULL);
    th_response_free(&r);
    /* anonymous writes are refused */
    assert_int_equal(th_request_as(&server, NULL, "PUT", TEX "/images/diffuse_std.jpg", NULL,
                                   (const char *)b.data, b.len, &r),
                     0);
    th_assert_problem(&r, 401, "R-API-AUTH", NULL, NULL);
    th_response_free(&r);
    gen_buf_free(&b);
}

static void
test_upload_limit_before_body(void **state)
{
    struct th_server s;
    const char *extra[] = {"--max-upload-bytes", "4096", NULL};
    th_server_start(&s, NULL, extra);
    fixture(&s);
    struct gen_buf b;
    make(&b, IMG_FORMAT_JPEG, 1024, 1024, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    assert_true(b.len > 4096);
    struct th_response r;
    put_image(&s, "diffuse_std.jpg", &b, &r);
    th_assert_problem(&r, 413, "R-API-BODY-SIZE", "header", "Content-Length");
    th_response_free(&r);
    /* chunked, without a Content-Length: counted as it arrives */
    const char *chunked[] = {"Transfer-Encoding: chunked", NULL};
    assert_int_equal(th_request(&s, "PUT", TEX "/images/diffuse_std.jpg", chunked,
                                (const char *)b.data, b.len, &r),
                     0);
    th_assert_problem(&r, 413, "R-API-BODY-SIZE", NULL, NULL);
    th_response_free(&r);
    gen_buf_free(&b);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

/* The size of the largest file in <data-dir>/blobs/tmp: what an upload in progress wrote. */
static long long
largest_tmp_file(const struct th_server *s)
{
    char dir[400];
    snprintf(dir, sizeof dir, "%s/blobs/tmp", s->data_dir);
    DIR *d = opendir(dir);
    long long largest = -1;
    for (struct dirent *e; d != NULL && (e = readdir(d)) != NULL;) {
        char path[700];
        struct stat sb;
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        if (e->d_name[0] != '.' && stat(path, &sb) == 0 && S_ISREG(sb.st_mode) &&
            sb.st_size > largest)
            largest = (long long)sb.st_size;
    }
    if (d != NULL)
        closedir(d);
    return largest;
}

static void
test_sigkill_mid_upload_leaves_nothing(void **state)
{
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    fixture(&s);
    struct gen_buf b;
    make(&b, IMG_FORMAT_PNG, 1024, 1024, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    int fd = th_connect(&s);
    assert_true(fd >= 0);
    char head[512];
    int n = snprintf(head, sizeof head,
                     "PUT " TEX "/images/diffuse_std.png HTTP/1.1\r\nHost: t\r\n"
                     "Authorization: Bearer %s\r\nContent-Length: %zu\r\n\r\n",
                     s.token, b.len);
    assert_int_equal(write(fd, head, (size_t)n), n);
    assert_int_equal(write(fd, b.data, b.len / 2), (ssize_t)(b.len / 2));
    /* killed while the half it has is in its temporary file (waited for, bounded) */
    bool half = false;
    for (int i = 0; i < 1000 && !(half = largest_tmp_file(&s) >= (long long)(b.len / 2)); i++)
        usleep(10 * 1000);
    assert_true(half);
    assert_int_equal(th_server_kill(&s), 128 + SIGKILL);
    close(fd);

    /* the store is sound, and no image row exists */
    const char *check[] = {"check", "--data-dir", s.data_dir, NULL};
    char *out = NULL;
    int rc = th_run(check, &out);
    if (rc != 0)
        fail_msg("idmatd check after SIGKILL: exit %d: %s", rc, out);
    free(out);
    struct th_server again;
    th_server_start(&again, s.data_dir, NULL);
    struct th_response r;
    assert_int_equal(th_request(&again, "GET", TEX "/images", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    assert_non_null(strstr(r.body, "\"items\":[]"));
    th_response_free(&r);
    /* and the same upload, complete, now succeeds */
    put_image(&again, "diffuse_std.png", &b, &r);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&again), 0);
    rc = th_run(check, &out);
    if (rc != 0)
        fail_msg("idmatd check after the retry: exit %d: %s", rc, out);
    free(out);
    gen_buf_free(&b);
    th_server_cleanup(&s);
}

/* ---- more refusals, profiles by mode, preconditions, a huge body -------------------------- */

struct store_count {
    int blobs; /* blob files, blobs/ab/cd/<sha256> */
    int tmp;   /* files under blobs/tmp/ */
};

static struct store_count *counting; /* nftw() passes its callback no argument */

static int
count_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    if (flag != FTW_F)
        return 0;
    if (strstr(path, "/blobs/tmp/") != NULL)
        counting->tmp++;
    else if (strlen(path + ftw->base) == 64) /* a blob's name is its SHA-256 (not .lock) */
        counting->blobs++;
    return 0;
}

/* The files of the blob store of s: what a refused upload must not add to. */
static struct store_count
store_files(const struct th_server *s)
{
    struct store_count c = {0, 0};
    char dir[300];
    snprintf(dir, sizeof dir, "%s/blobs", s->data_dir);
    counting = &c;
    nftw(dir, count_entry, 16, FTW_PHYS);
    counting = NULL;
    return c;
}

/* PUTs b as file of texture tex of acme; the answer into *r. */
static void
put_to(const struct th_server *s, const char *tex, const char *file, const char *const *headers,
       const struct gen_buf *b, struct th_response *r)
{
    char path[256];
    snprintf(path, sizeof path, "/v1/projects/acme/textures/%s/images/%s", tex, file);
    assert_int_equal(th_request(s, "PUT", path, headers, (const char *)b->data, b->len, r), 0);
}

/* Asserts that texture tex has no image file, and that the store holds no more files than
 * before (no blob, no temporary file left). */
static void
assert_nothing_stored(const struct th_server *s, const char *tex, const char *file,
                      struct store_count before)
{
    char path[256];
    snprintf(path, sizeof path, "/v1/projects/acme/textures/%s/images/%s", tex, file);
    struct th_response r;
    assert_int_equal(th_request(s, "GET", path, NULL, NULL, 0, &r), 0);
    if (r.status != 404)
        fail_msg("%s is readable after a refused upload: %ld", path, r.status);
    th_response_free(&r);
    struct store_count after = store_files(s);
    if (after.blobs != before.blobs || after.tmp != 0)
        fail_msg("a refused upload left files: %d blobs (before %d), %d temporary", after.blobs,
                 before.blobs, after.tmp);
}

static void
test_animated_webp_refused(void **state)
{
    must(&server, "PUT", "/v1/projects/acme/textures/Anim", "{}", 201);
    struct gen_buf b;
    gen_webp_animated(&b);
    struct store_count before = store_files(&server);
    struct th_response r;
    put_to(&server, "Anim", "diffuse_std.webp", NULL, &b, &r);
    th_assert_problem(&r, 422, "R-TEX-1", "path",
                      "/v1/projects/acme/textures/Anim/images/"
                      "diffuse_std.webp");
    assert_non_null(strstr(r.body, "animated"));
    th_response_free(&r);
    gen_buf_free(&b);
    assert_nothing_stored(&server, "Anim", "diffuse_std.webp", before);
}

static void
test_progressive_scan_cap(void **state)
{
    must(&server, "PUT", "/v1/projects/acme/textures/Scans", "{}", 201);
    struct img_pixels px;
    gen_pattern(&px, 256, 256, 3, GEN_COLOUR);
    /* 1 + 63 x 3 = 190 scans, over the default cap of 100: refused before its pixels are
     * used, with the server's rule and what to do about it */
    struct gen_jpeg many = {.spectral_scans = 1};
    struct gen_buf b;
    gen_jpeg(&px, &many, &b);
    struct store_count before = store_files(&server);
    struct th_response r;
    put_to(&server, "Scans", "diffuse_std.jpg", NULL, &b, &r);
    th_assert_problem(&r, 422, "R-API-IMAGE-SCANS", "path",
                      "/v1/projects/acme/textures/Scans/images/diffuse_std.jpg");
    assert_non_null(strstr(r.body, "100 scans"));
    th_response_free(&r);
    gen_buf_free(&b);
    assert_nothing_stored(&server, "Scans", "diffuse_std.jpg", before);

    /* the usual progressive script (10 scans) is fine */
    struct gen_jpeg usual = {.progressive = true};
    gen_jpeg(&px, &usual, &b);
    put_to(&server, "Scans", "diffuse_std.jpg", NULL, &b, &r);
    if (r.status != 201)
        fail_msg("progressive JPEG: %ld %s", r.status, r.body);
    th_response_free(&r);
    gen_buf_free(&b);
    img_pixels_cleanup(&px);
}

static void
test_icc_reject_mode(void **state)
{
    struct th_server s;
    const char *extra[] = {"--icc", "reject", NULL};
    th_server_start(&s, NULL, extra);
    fixture(&s);
    struct gen_buf b;
    struct th_response r;
    /* even an sRGB profile is refused: the client is to save without one */
    make(&b, IMG_FORMAT_JPEG, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_SRGB, 0);
    struct store_count before = store_files(&s);
    put_to(&s, "Oak", "diffuse_low.jpg", NULL, &b, &r);
    th_assert_problem(&r, 422, "R-TEX-3", "path", TEX "/images/diffuse_low.jpg");
    assert_non_null(strstr(r.body, "--icc reject"));
    th_response_free(&r);
    gen_buf_free(&b);
    assert_nothing_stored(&s, "Oak", "diffuse_low.jpg", before);
    /* the same image without a profile is taken */
    make(&b, IMG_FORMAT_JPEG, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    put_to(&s, "Oak", "diffuse_low.jpg", NULL, &b, &r);
    assert_int_equal(r.status, 201);
    assert_non_null(strstr(r.body, "\"icc\":\"none\""));
    th_response_free(&r);
    gen_buf_free(&b);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

/* The decoded pixels of the file served at TEX/images/file of s into *px. */
static void
served_pixels(const struct th_server *s, const char *file, struct img_pixels *px)
{
    char path[256];
    snprintf(path, sizeof path, TEX "/images/%s", file);
    struct th_response r;
    assert_int_equal(th_request(s, "GET", path, NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    struct gen_buf b = {(unsigned char *)r.body, r.body_len};
    int fd = gen_fd(&b);
    struct img_info info;
    assert_int_equal(img_decode_fd(fd, NULL, NULL, &info, px), IMG_OK);
    close(fd);
    th_response_free(&r);
}

static void
test_icc_strip_mode_non_srgb(void **state)
{
    struct th_server s;
    const char *extra[] = {"--icc", "strip", NULL};
    th_server_start(&s, NULL, extra);
    fixture(&s);
    struct gen_recipe rec = {.format = IMG_FORMAT_PNG,
                             .w = 256,
                             .h = 256,
                             .ch = 3,
                             .pattern = GEN_COLOUR,
                             .profile = GEN_PROFILE_ADOBE};
    struct gen_buf b;
    struct img_pixels src, got;
    gen_make(&rec, &b, &src);
    struct th_response r;
    put_to(&s, "Oak", "diffuse_std.png", NULL, &b, &r);
    if (r.status != 201)
        fail_msg("PNG with an Adobe-like profile, --icc strip: %ld %s", r.status, r.body);
    /* stored stripped, not converted, and the answer warns that colours will shift */
    cJSON *doc = th_json(&r);
    assert_string_equal(cJSON_GetObjectItem(doc, "icc")->valuestring, "stripped-non-srgb");
    const cJSON *w, *warnings = cJSON_GetObjectItem(doc, "warnings");
    bool warned = false;
    cJSON_ArrayForEach(w, warnings)
    {
        warned |= strcmp(cJSON_GetObjectItem(w, "rule")->valuestring, "R-TEX-3") == 0;
    }
    assert_true(warned);
    assert_true((size_t)cJSON_GetObjectItem(doc, "bytes")->valuedouble < b.len);
    cJSON_Delete(doc);
    th_response_free(&r);
    /* the same for whoever reads it later */
    assert_int_equal(th_request(&s, "GET", TEX "/images", NULL, NULL, 0, &r), 0);
    assert_non_null(strstr(r.body, "\"icc\":\"stripped-non-srgb\""));
    th_response_free(&r);
    /* no profile left, pixels exactly the uploaded ones */
    assert_int_equal(served_colour_tags(&s, "diffuse_std.png"), 0);
    served_pixels(&s, "diffuse_std.png", &got);
    assert_true(gen_mean_abs_diff(&src, &got) == 0.0);
    img_pixels_cleanup(&got);
    img_pixels_cleanup(&src);
    gen_buf_free(&b);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

static void
test_upload_preconditions(void **state)
{
    must(&server, "PUT", "/v1/projects/acme/textures/Pine", "{}", 201);
    struct gen_buf first, second;
    make(&first, IMG_FORMAT_JPEG, 256, 256, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    make(&second, IMG_FORMAT_JPEG, 128, 128, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    struct th_response r;
    const char *create_only[] = {"If-None-Match: *", NULL};
    put_to(&server, "Pine", "diffuse_std.jpg", create_only, &first, &r);
    assert_int_equal(r.status, 201);
    char etag[100], if_match[140];
    assert_non_null(th_header(&r, "ETag", etag, sizeof etag));
    th_response_free(&r);

    /* create-only over an existing image; If-Match with a wrong, a malformed and a weak ETag */
    char wrong[140];
    snprintf(wrong, sizeof wrong, "If-Match: \"%064d\"", 0);
    snprintf(if_match, sizeof if_match, "If-Match: W/%s", etag);
    const char *cases[][2] = {
        {"If-None-Match: *", "If-None-Match"},
        {wrong, "If-Match"},
        {"If-Match: \"not-an-etag\"", "If-Match"},
        {if_match, "If-Match"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const char *h[] = {cases[i][0], NULL};
        put_to(&server, "Pine", "diffuse_std.jpg", h, &second, &r);
        if (r.status != 412)
            fail_msg("%s: %ld, want 412: %s", cases[i][0], r.status, r.body);
        th_assert_problem(&r, 412, "R-API-PRECONDITION", "header", cases[i][1]);
        th_response_free(&r);
        /* unchanged: the first file, byte for byte, same ETag */
        assert_int_equal(th_request(&server, "GET",
                                    "/v1/projects/acme/textures/Pine/images/"
                                    "diffuse_std.jpg",
                                    NULL, NULL, 0, &r),
                         0);
        assert_int_equal(r.status, 200);
        char got[100];
        assert_string_equal(th_header(&r, "ETag", got, sizeof got), etag);
        assert_int_equal(r.body_len, first.len);
        assert_memory_equal(r.body, first.data, first.len);
        th_response_free(&r);
    }
    /* If-Match on an image that does not exist */
    const char *h_wrong[] = {wrong, NULL};
    put_to(&server, "Pine", "diffuse_low.jpg", h_wrong, &second, &r);
    th_assert_problem(&r, 412, "R-API-PRECONDITION", "header", "If-Match");
    th_response_free(&r);

    /* If-Match: * needs an image to be there */
    const char *h_any[] = {"If-Match: *", NULL};
    put_to(&server, "Pine", "diffuse_low.jpg", h_any, &second, &r);
    th_assert_problem(&r, 412, "R-API-PRECONDITION", "header", "If-Match");
    th_response_free(&r);

    /* the right ETag replaces */
    snprintf(if_match, sizeof if_match, "If-Match: %s", etag);
    const char *h_right[] = {if_match, NULL};
    put_to(&server, "Pine", "diffuse_std.jpg", h_right, &second, &r);
    assert_int_equal(r.status, 200);
    char now[100];
    assert_non_null(th_header(&r, "ETag", now, sizeof now));
    assert_string_not_equal(now, etag);
    th_response_free(&r);
    /* and If-Match: * replaces what exists */
    put_to(&server, "Pine", "diffuse_std.jpg", h_any, &first, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    gen_buf_free(&first);
    gen_buf_free(&second);
}

/* A request body made up as libcurl asks for it: head, then filler up to total bytes. */
struct big_body {
    const unsigned char *head;
    size_t head_len;
    uint64_t total, sent;
    bool junk;    /* pseudo-random bytes; else zeros */
    uint32_t rng; /* xorshift32 state */
};

static size_t
big_body_read(char *buf, size_t size, size_t nitems, void *arg)
{
    struct big_body *bb = arg;
    size_t n = size * nitems;
    if (bb->total - bb->sent < n)
        n = (size_t)(bb->total - bb->sent);
    for (size_t i = 0; i < n; i++, bb->sent++) {
        if (bb->sent < bb->head_len) {
            buf[i] = (char)bb->head[bb->sent];
        } else if (bb->junk) {
            bb->rng ^= bb->rng << 13;
            bb->rng ^= bb->rng >> 17;
            bb->rng ^= bb->rng << 5;
            buf[i] = (char)(bb->rng >> 24);
        } else {
            buf[i] = 0;
        }
    }
    return n;
}

static size_t
discard(char *ptr, size_t size, size_t nmemb, void *arg)
{
    return size * nmemb;
}

/* PUTs bb to path on s, with a Content-Length or chunked; returns the status. */
static long
put_big(const struct th_server *s, const char *path, struct big_body *bb, bool chunked)
{
    char url[512], auth[200];
    snprintf(url, sizeof url, "http://127.0.0.1:%d%s", s->port, path);
    snprintf(auth, sizeof auth, "Authorization: Bearer %s", s->token);
    struct curl_slist *h = curl_slist_append(NULL, auth);
    h = curl_slist_append(h, "Expect:");
    h = curl_slist_append(h, "Content-Type: image/jpeg");
    if (chunked)
        h = curl_slist_append(h, "Transfer-Encoding: chunked");
    CURL *c = curl_easy_init();
    curl_easy_setopt(c, CURLOPT_URL, url);
    curl_easy_setopt(c, CURLOPT_UPLOAD, 1L);
    curl_easy_setopt(c, CURLOPT_READFUNCTION, big_body_read);
    curl_easy_setopt(c, CURLOPT_READDATA, bb);
    if (!chunked)
        curl_easy_setopt(c, CURLOPT_INFILESIZE_LARGE, (curl_off_t)bb->total);
    curl_easy_setopt(c, CURLOPT_HTTPHEADER, h);
    curl_easy_setopt(c, CURLOPT_WRITEFUNCTION, discard);
    curl_easy_setopt(c, CURLOPT_TIMEOUT, 240L);
    curl_easy_setopt(c, CURLOPT_NOSIGNAL, 1L);
    long status = 0;
    CURLcode rc = curl_easy_perform(c);
    if (rc == CURLE_OK)
        curl_easy_getinfo(c, CURLINFO_RESPONSE_CODE, &status);
    else
        fail_msg("PUT %s (%" PRIu64 " bytes): %s", path, bb->total, curl_easy_strerror(rc));
    curl_slist_free_all(h);
    curl_easy_cleanup(c);
    return status;
}

/* The bytes of a JPEG up to the end of its first SOS header: a valid file's start, before any
 * entropy-coded data. */
static size_t
jpeg_head_len(const struct gen_buf *b)
{
    size_t i = 2; /* after SOI */
    while (i + 4 <= b->len && b->data[i] == 0xff) {
        size_t len = (size_t)b->data[i + 2] << 8 | b->data[i + 3];
        if (b->data[i + 1] == 0xda)
            return i + 2 + len;
        i += 2 + len;
    }
    fail_msg("no SOS marker in the generated JPEG");
    return 0;
}

static void
test_huge_body_memory_flat(void **state)
{
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    fixture(&s);
    struct gen_buf jpg;
    make(&jpg, IMG_FORMAT_JPEG, 64, 64, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    const struct {
        const char *file;
        bool jpeg_head, junk, chunked;
        long status;
    } cases[] = {
        /* a JPEG's headers, then 200 MB that are no entropy-coded data */
        {"diffuse_high.jpg", true, true, false, 422},
        /* 200 MB of zeros, chunked: no format at all */
        {"diffuse_std.jpg", false, false, true, 415},
    };
    const uint64_t total = 200ull * 1000 * 1000;
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        long before = th_proc_kb(s.pid, "VmHWM");
        struct big_body bb = {.total = total, .junk = cases[i].junk, .rng = 2463534242u};
        if (cases[i].jpeg_head) {
            bb.head = jpg.data;
            bb.head_len = jpeg_head_len(&jpg);
        }
        char path[256];
        snprintf(path, sizeof path, TEX "/images/%s", cases[i].file);
        long status = put_big(&s, path, &bb, cases[i].chunked);
        long after = th_proc_kb(s.pid, "VmHWM");
        if (status != cases[i].status)
            fail_msg("%s: %ld, want %ld", cases[i].file, status, cases[i].status);
        assert_int_equal(bb.sent, total); /* the server read it all before answering */
        print_message("%s: %ld, peak RSS %ld -> %ld KiB\n", cases[i].file, status, before, after);
        if (after - before >= 64 * 1024)
            fail_msg("%s: the server's peak RSS grew from %ld to %ld KiB during a 200 MB upload",
                     cases[i].file, before, after);
        struct store_count left = store_files(&s);
        assert_int_equal(left.tmp, 0);
        assert_int_equal(left.blobs, 0);
    }
    gen_buf_free(&jpg);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

/* A name that is no spec file name: 422 on PUT, which would create it; 404 on GET, HEAD and
 * DELETE, since no file by that name can exist (R-TEX-5 either way). */
static void
test_invalid_file_name(void **state)
{
    struct gen_buf b;
    make(&b, IMG_FORMAT_JPEG, 64, 64, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
    struct th_response r;
    put_image(&server, "diffuse_medium.jpg", &b, &r);
    th_assert_problem(&r, 422, "R-TEX-5", "path", TEX "/images/diffuse_medium.jpg");
    th_response_free(&r);
    /* an upload does not create its texture: an invalid texture name is 404 */
    put_to(&server, "Eiche.Natur", "diffuse_std.jpg", NULL, &b, &r);
    th_assert_problem(&r, 404, "R-NAME-1", NULL, NULL);
    th_response_free(&r);
    gen_buf_free(&b);
    const char *methods[] = {"GET", "HEAD", "DELETE"};
    const char *files[] = {"diffuse_medium.jpg", "diffuse_medium", "shine_std.png"};
    for (size_t m = 0; m < sizeof methods / sizeof methods[0]; m++) {
        for (size_t f = 0; f < sizeof files / sizeof files[0]; f++) {
            char path[256];
            snprintf(path, sizeof path, TEX "/images/%s", files[f]);
            assert_int_equal(th_request(&server, methods[m], path, NULL, NULL, 0, &r), 0);
            if (r.status != 404)
                fail_msg("%s %s: %ld, want 404: %s", methods[m], path, r.status, r.body);
            if (strcmp(methods[m], "HEAD") != 0)
                th_assert_problem(&r, 404, "R-TEX-5", "path", path);
            th_response_free(&r);
        }
    }
}

/* The items of the image list of texture tex of acme whose file is file. */
static int
listed_times(const struct th_server *s, const char *tex, const char *file)
{
    char path[256];
    snprintf(path, sizeof path, "/v1/projects/acme/textures/%s/images", tex);
    struct th_response r;
    assert_int_equal(th_request(s, "GET", path, NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    cJSON *doc = th_json(&r);
    int n = 0;
    const cJSON *it;
    cJSON_ArrayForEach(it, cJSON_GetObjectItem(doc, "items"))
    {
        const cJSON *f = cJSON_GetObjectItem(it, "file");
        if (cJSON_IsString(f) && strcmp(f->valuestring, file) == 0)
            n++;
        else if (cJSON_IsString(f) && strcasecmp(f->valuestring, file) == 0)
            fail_msg("listed as %s, not as %s", f->valuestring, file);
    }
    cJSON_Delete(doc);
    th_response_free(&r);
    return n;
}

/* Whether the answer's warnings carry an R-TEX-5 one that names both spellings. */
static bool
renamed_warning(const struct th_response *r, const char *sent, const char *stored)
{
    cJSON *doc = th_json(r);
    bool found = false;
    const cJSON *w;
    cJSON_ArrayForEach(w, cJSON_GetObjectItem(doc, "warnings"))
    {
        const cJSON *rule = cJSON_GetObjectItem(w, "rule"),
                    *msg = cJSON_GetObjectItem(w, "message");
        if (cJSON_IsString(rule) && strcmp(rule->valuestring, "R-TEX-5") == 0 &&
            cJSON_IsString(msg) && strstr(msg->valuestring, sent) != NULL &&
            strstr(msg->valuestring, stored) != NULL)
            found = true;
    }
    cJSON_Delete(doc);
    return found;
}

/* Any spelling of a file name is stored, listed and linked under the spec's one (lower-case
 * map and resolution, jpg for JPEG), the answer saying so in an R-TEX-5 warning; any spelling
 * then finds it, with the same ETag. */
static void
test_canonical_file_names(void **state)
{
    must(&server, "PUT", "/v1/projects/acme/textures/Spell", "{}", 201);
    const char *sent[] = {"Diffuse_std.jpg", "diffuse_STD.JPG", "diffuse_std.jpeg"};
    char etag[100] = "";
    for (size_t i = 0; i < sizeof sent / sizeof sent[0]; i++) {
        struct gen_buf b;
        make(&b, IMG_FORMAT_JPEG, 256 + 64 * (uint32_t)i, 256, 3, GEN_COLOUR, GEN_PROFILE_NONE, 0);
        struct th_response r;
        put_to(&server, "Spell", sent[i], NULL, &b, &r);
        if (r.status != (i == 0 ? 201 : 200))
            fail_msg("PUT %s: %ld %s", sent[i], r.status, r.body);
        cJSON *doc = th_json(&r);
        assert_string_equal(cJSON_GetObjectItem(doc, "file")->valuestring, "diffuse_std.jpg");
        assert_string_equal(
            cJSON_GetObjectItem(cJSON_GetObjectItem(doc, "links"), "self")->valuestring,
            "/v1/projects/acme/textures/Spell/images/diffuse_std.jpg");
        cJSON_Delete(doc);
        if (!renamed_warning(&r, sent[i], "diffuse_std.jpg"))
            fail_msg("PUT %s: no R-TEX-5 warning naming what was stored: %s", sent[i], r.body);
        char loc[300];
        if (i == 0)
            assert_string_equal(th_header(&r, "Location", loc, sizeof loc),
                                "/v1/projects/acme/textures/Spell/images/diffuse_std.jpg");
        assert_non_null(th_header(&r, "ETag", etag, sizeof etag));
        th_response_free(&r);
        assert_int_equal(listed_times(&server, "Spell", "diffuse_std.jpg"), 1);
        gen_buf_free(&b);
    }
    /* the last upload (384 wide), as stored, by every spelling */
    const char *asked[] = {"diffuse_std.jpg", "Diffuse_std.jpg", "DIFFUSE_STD.JPG",
                           "diffuse_std.jpeg", "Diffuse_Std.JPEG"};
    for (size_t i = 0; i < sizeof asked / sizeof asked[0]; i++) {
        char path[256], got[100];
        snprintf(path, sizeof path, "/v1/projects/acme/textures/Spell/images/%s", asked[i]);
        struct th_response r;
        assert_int_equal(th_request(&server, "GET", path, NULL, NULL, 0, &r), 0);
        if (r.status != 200)
            fail_msg("GET %s: %ld %s", asked[i], r.status, r.body);
        assert_string_equal(th_header(&r, "ETag", got, sizeof got), etag);
        assert_string_equal(th_header(&r, "X-Image-Width", got, sizeof got), "384");
        th_response_free(&r);
    }
    /* a spec spelling draws no R-TEX-5 warning */
    struct gen_buf b;
    make(&b, IMG_FORMAT_PNG, 256, 256, 1, GEN_GREY, GEN_PROFILE_NONE, 0);
    struct th_response r;
    put_to(&server, "Spell", "roughness_low.png", NULL, &b, &r);
    assert_int_equal(r.status, 201);
    assert_null(strstr(r.body, "R-TEX-5"));
    th_response_free(&r);
    /* the derivative names are case-tolerant too; DELETE by another spelling removes it */
    assert_int_equal(th_request(&server, "GET",
                                "/v1/projects/acme/textures/Spell/images/ROUGHNESS_LOW.WEBP", NULL,
                                NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 200);
    char ct[64];
    assert_string_equal(th_header(&r, "Content-Type", ct, sizeof ct), "image/webp");
    th_response_free(&r);
    gen_buf_free(&b);
    assert_int_equal(th_request(&server, "DELETE",
                                "/v1/projects/acme/textures/Spell/images/DIFFUSE_STD.JPEG", NULL,
                                NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 204);
    th_response_free(&r);
    assert_int_equal(listed_times(&server, "Spell", "diffuse_std.jpg"), 0);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_upload_and_serve_back),
        cmocka_unit_test(test_refusals),
        cmocka_unit_test(test_invalid_file_name),
        cmocka_unit_test(test_canonical_file_names),
        cmocka_unit_test(test_not_an_image_is_415),
        cmocka_unit_test(test_pixel_bomb_refused_from_header),
        cmocka_unit_test(test_grey_and_sheen_accepted),
        cmocka_unit_test(test_profiles_removed),
        cmocka_unit_test(test_delete),
        cmocka_unit_test(test_wrong_targets),
        cmocka_unit_test(test_upload_limit_before_body),
        cmocka_unit_test(test_sigkill_mid_upload_leaves_nothing),
        cmocka_unit_test(test_animated_webp_refused),
        cmocka_unit_test(test_progressive_scan_cap),
        cmocka_unit_test(test_icc_reject_mode),
        cmocka_unit_test(test_icc_strip_mode_non_srgb),
        cmocka_unit_test(test_upload_preconditions),
        cmocka_unit_test(test_huge_body_memory_flat),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
