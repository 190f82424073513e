/*
 * The derivative cache and the caching headers of images, against the real daemon: a cache
 * bounded by --derive-cache-bytes evicts the least recently used derivative (a recently used
 * one stays, an evicted one is made again on its next GET), used_at marks survive a restart and
 * order the eviction, derivatives made with settings the server no longer runs with and those
 * of a replaced upload are collected by gc, name-addressed image URLs answer no-cache and
 * versioned ones (?v=<etag>) immutable for a year or 404 once stale, and listings and material
 * reads hand out versioned URLs that can be fetched. No test waits on the clock: eviction is
 * awaited on its counter, and "an hour ago" is written into the database of a stopped server.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <fcntl.h>
#include <ftw.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>
#include <curl/curl.h>

#include "gen.h"
#include "harness.h"

#define ACME "/v1/projects/acme/"
#define COMPUTED "idmatd_derive_computed_total"
#define HITS "idmatd_derive_cache_hits_total"
#define EVICTED "idmatd_derive_evicted_total"

static struct th_server server; /* the group's: no cache limit */
static struct th_server other;  /* a test's own */
static struct th_server again;  /* other restarted on its data directory */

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
project(const struct th_server *s, const char *name, const char *visibility)
{
    char doc[200];
    snprintf(doc, sizeof doc, "{\"Name\":\"%s\",\"Visibility\":\"%s\"}", name, visibility);
    must(s, "POST", "/v1/projects", doc, 201);
}

static void
texture(const struct th_server *s, const char *project, const char *name)
{
    char path[200];
    snprintf(path, sizeof path, "/v1/projects/%s/textures/%s", project, name);
    must(s, "PUT", path, "{\"PatchSize\":{\"Width\":0.5,\"Height\":0.5}}", 201);
}

static void
make(struct gen_buf *out, enum img_format f, uint32_t edge, enum gen_pattern pat)
{
    struct gen_recipe r = {.format = f, .w = edge, .h = edge, .ch = 3, .pattern = pat};
    gen_make(&r, out, NULL);
}

/* PUTs an image of edge pixels as project/textures/tex/images/file; wants 200 or 201. */
static void
upload(const struct th_server *s, const char *project, const char *tex, const char *file,
       enum img_format f, uint32_t edge, enum gen_pattern pat)
{
    struct gen_buf b;
    make(&b, f, edge, pat);
    char path[300];
    snprintf(path, sizeof path, "/v1/projects/%s/textures/%s/images/%s", project, tex, file);
    struct th_response r;
    assert_int_equal(th_request(s, "PUT", path, NULL, (const char *)b.data, b.len, &r), 0);
    if (r.status != 201 && r.status != 200)
        fail_msg("PUT %s: %ld %s", path, r.status, r.body);
    th_response_free(&r);
    gen_buf_free(&b);
}

/* GET path (with header h when not NULL) into *r; wants status. */
static void
get(const struct th_server *s, const char *path, const char *h, long status, struct th_response *r)
{
    const char *headers[] = {h, NULL};
    assert_int_equal(th_request(s, "GET", path, h ? headers : NULL, NULL, 0, r), 0);
    if (r->status != status)
        fail_msg("GET %s: %ld, want %ld: %s", path, r->status, status, r->body);
}

/* The Cache-Control of r is want. */
static void
expect_cache(const struct th_response *r, const char *path, const char *want)
{
    char cc[100];
    if (th_header(r, "Cache-Control", cc, sizeof cc) == NULL)
        fail_msg("GET %s: no Cache-Control", path);
    if (strcmp(cc, want) != 0)
        fail_msg("GET %s: Cache-Control '%s', want '%s'", path, cc, want);
}

/* The versioned URL of path: path?v=<its ETag without the quotes>, from a GET. */
static void
versioned(const struct th_server *s, const char *path, char *out, size_t n)
{
    struct th_response r;
    get(s, path, NULL, 200, &r);
    char etag[100];
    assert_non_null(th_header(&r, "ETag", etag, sizeof etag));
    size_t len = strlen(etag);
    assert_true(len > 2 && etag[0] == '"' && etag[len - 1] == '"');
    snprintf(out, n, "%s?v=%.*s", path, (int)len - 2, etag + 1);
    th_response_free(&r);
}

static unsigned long long
metric(const struct th_server *s, const char *name)
{
    long long v = th_metric(s, name);
    if (v < 0)
        fail_msg("no %s in /metrics", name);
    return (unsigned long long)v;
}

/* Waits until counter name reaches at least want (eviction runs after the answer). */
static void
await_metric(const struct th_server *s, const char *name, unsigned long long want)
{
    for (int i = 0; i < 2000; i++) {
        if (metric(s, name) >= want)
            return;
        struct timespec ts = {0, 5 * 1000000L};
        nanosleep(&ts, NULL);
    }
    th_dump_log(s);
    fail_msg("%s never reached %llu", name, want);
}

/* Runs SQL on the store of a stopped server: statements that both dialects read alike. */
static void
sql_on(const char *data_dir, const char *stmt)
{
    th_store_exec(data_dir, stmt, stmt);
}

/* The blob SHA-256 of every derivative row, "," separated, into out. */
static int
collect(void *arg, int n, char **values, char **names)
{
    char *out = arg;
    size_t len = strlen(out);
    snprintf(out + len, 4096 - len, "%s,", values[0] ? values[0] : "");
    return 0;
}

static void
derivative_blobs(const char *data_dir, char out[4096])
{
    char path[400];
    snprintf(path, sizeof path, "%s/idmat.db", data_dir);
    sqlite3 *db = NULL;
    out[0] = '\0';
    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    assert_int_equal(
        sqlite3_exec(db, "SELECT sha256 FROM derivatives ORDER BY sha256", collect, out, NULL),
        SQLITE_OK);
    sqlite3_close(db);
}

static bool
blob_file_exists(const char *data_dir, const char *hex)
{
    char path[600];
    snprintf(path, sizeof path, "%s/blobs/%.2s/%.2s/%s", data_dir, hex, hex + 2, hex);
    struct stat sb;
    return stat(path, &sb) == 0;
}

/* Makes every file of the blob store an hour and more old. */
static int
age_file(const char *path, const struct stat *sb, int type, struct FTW *ftw)
{
    if (type == FTW_F) {
        struct timespec old[2] = {{time(NULL) - 4000, 0}, {time(NULL) - 4000, 0}};
        utimensat(AT_FDCWD, path, old, 0);
    }
    return 0;
}

/* idmatd gc on a stopped server's data directory, after everything in it was made an hour
 * older than it is: gc's grace period (60 s at least) is over for all of it. */
static void
run_gc(const char *data_dir)
{
    sql_on(data_dir, "UPDATE derivatives SET created_at = created_at - 4000, "
                     "used_at = used_at - 4000; UPDATE blobs SET created_at = created_at - 4000");
    char blobs[400];
    snprintf(blobs, sizeof blobs, "%s/blobs", data_dir);
    assert_int_equal(nftw(blobs, age_file, 16, FTW_PHYS), 0);
    const char *args[] = {"gc", "--data-dir", data_dir, "--grace", "60", NULL};
    char *out = NULL;
    int rc = th_run(args, &out);
    if (rc != 0)
        fail_msg("idmatd gc: exit %d: %s", rc, out);
    free(out);
}

static int
setup(void **state)
{
    curl_global_init(CURL_GLOBAL_DEFAULT);
    th_server_start(&server, NULL, NULL);
    project(&server, "acme", "public");
    project(&server, "secret", "private");
    return 0;
}

static int
teardown(void **state)
{
    int rc = th_server_stop(&server);
    if (rc != 0)
        th_dump_log(&server);
    th_server_cleanup(&server);
    curl_global_cleanup();
    return rc == 0 ? 0 : -1;
}

/* Per-test teardown: the servers a test started are stopped, their directory removed. */
static int
others_stop(void **state)
{
    if (again.pid > 0)
        th_server_stop(&again);
    if (other.pid > 0 || other.own_dir)
        th_server_cleanup(&other);
    memset(&other, 0, sizeof other);
    memset(&again, 0, sizeof again);
    return 0;
}

/* Name-addressed URLs change on re-upload: no-cache (revalidation is a cheap 304); a versioned
 * URL never changes: cached for a year, immutable; private projects say private. */
static void
test_cache_control(void **state)
{
    static const struct {
        const char *project, *plain, *versioned;
    } cases[] = {
        {"acme", "no-cache", "public, max-age=31536000, immutable"},
        {"secret", "private, no-cache", "private, max-age=31536000, immutable"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        texture(&server, cases[i].project, "Oak");
        upload(&server, cases[i].project, "Oak", "diffuse_std.jpg", IMG_FORMAT_JPEG, 1024,
               GEN_COLOUR);
        const char *files[] = {"diffuse_std.jpg", "diffuse_low.webp", "diffuse_std.png"};
        for (size_t j = 0; j < sizeof files / sizeof files[0]; j++) {
            char path[300], vpath[400], inm[120], etag[100];
            snprintf(path, sizeof path, "/v1/projects/%s/textures/Oak/images/%s", cases[i].project,
                     files[j]);
            struct th_response r;
            get(&server, path, NULL, 200, &r);
            expect_cache(&r, path, cases[i].plain);
            assert_non_null(th_header(&r, "ETag", etag, sizeof etag));
            th_response_free(&r);
            snprintf(inm, sizeof inm, "If-None-Match: %s", etag);
            get(&server, path, inm, 304, &r);
            expect_cache(&r, path, cases[i].plain);
            th_response_free(&r);

            versioned(&server, path, vpath, sizeof vpath);
            get(&server, vpath, NULL, 200, &r);
            expect_cache(&r, vpath, cases[i].versioned);
            th_response_free(&r);
            get(&server, vpath, inm, 304, &r);
            expect_cache(&r, vpath, cases[i].versioned);
            th_response_free(&r);
        }
    }
}

/* A version that is no longer current is 404 R-API-VERSION, stored file and derivative alike;
 * the current versions answer. */
static void
test_stale_version(void **state)
{
    texture(&server, "acme", "Stale");
    upload(&server, "acme", "Stale", "diffuse_std.jpg", IMG_FORMAT_JPEG, 1024, GEN_COLOUR);
    const char *paths[] = {ACME "textures/Stale/images/diffuse_std.jpg",
                           ACME "textures/Stale/images/diffuse_low.jpg"};
    char old[2][400], cur[2][400];
    for (int i = 0; i < 2; i++)
        versioned(&server, paths[i], old[i], sizeof old[i]);
    upload(&server, "acme", "Stale", "diffuse_std.jpg", IMG_FORMAT_JPEG, 1024, GEN_NEAR_GREY);
    for (int i = 0; i < 2; i++) {
        struct th_response r;
        get(&server, old[i], NULL, 404, &r);
        th_assert_problem(&r, 404, "R-API-VERSION", "query", "v");
        th_response_free(&r);
        versioned(&server, paths[i], cur[i], sizeof cur[i]);
        assert_string_not_equal(cur[i], old[i]);
        get(&server, cur[i], NULL, 200, &r);
        th_response_free(&r);
        char junk[420];
        snprintf(junk, sizeof junk, "%s?v=nonsense", paths[i]);
        get(&server, junk, NULL, 404, &r);
        th_assert_problem(&r, 404, "R-API-VERSION", "query", "v");
        th_response_free(&r);
    }
}

/* Each listed image has links.versioned: its URL for good, which answers its very bytes. */
static void
test_listing_gives_versioned_urls(void **state)
{
    texture(&server, "acme", "Listed");
    upload(&server, "acme", "Listed", "diffuse_std.jpg", IMG_FORMAT_JPEG, 1024, GEN_COLOUR);
    upload(&server, "acme", "Listed", "normals_high.png", IMG_FORMAT_PNG, 512, GEN_NORMAL_FLAT);
    struct th_response r;
    get(&server, ACME "textures/Listed/images", NULL, 200, &r);
    cJSON *doc = th_json(&r);
    th_response_free(&r);
    const cJSON *items = cJSON_GetObjectItem(doc, "items"), *im;
    assert_int_equal(cJSON_GetArraySize(items), 2);
    cJSON_ArrayForEach(im, items)
    {
        const cJSON *links = cJSON_GetObjectItem(im, "links");
        const char *self = cJSON_GetObjectItem(links, "self")->valuestring;
        const cJSON *v = cJSON_GetObjectItem(links, "versioned");
        assert_true(cJSON_IsString(v));
        char want[400];
        snprintf(want, sizeof want, "%s?v=%s", self,
                 cJSON_GetObjectItem(im, "sha256")->valuestring);
        assert_string_equal(v->valuestring, want);
        struct th_response a, b;
        get(&server, self, NULL, 200, &a);
        get(&server, v->valuestring, NULL, 200, &b);
        expect_cache(&b, v->valuestring, "public, max-age=31536000, immutable");
        assert_int_equal(a.body_len, b.body_len);
        assert_memory_equal(a.body, b.body, a.body_len);
        th_response_free(&a);
        th_response_free(&b);
    }
    cJSON_Delete(doc);
}

/* A material's and a metamaterial's read give links.maps: the versioned URL of each map's std
 * image, the upload itself when there is a std upload, else the std derivative. */
static void
test_material_links(void **state)
{
    texture(&server, "acme", "Linked");
    upload(&server, "acme", "Linked", "diffuse_std.jpg", IMG_FORMAT_JPEG, 1024, GEN_COLOUR);
    upload(&server, "acme", "Linked", "normals_high.png", IMG_FORMAT_PNG, 2048, GEN_NORMAL_FLAT);
    must(&server, "PUT", ACME "metamaterials/LinkedMeta", "{\"NormalMap\":\"Linked\"}", 201);
    must(&server, "PUT", ACME "materials/LinkedOak",
         "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5},\"DiffuseMap\":\"Linked\","
         "\"NormalMap\":\"Linked\",\"RoughnessMap\":\"Linked\"}",
         201);
    static const struct {
        const char *path, *param, *file; /* file: the std image a GET answers */
    } cases[] = {
        {ACME "materials/LinkedOak", "DiffuseMap", "diffuse_std.jpg"},
        {ACME "materials/LinkedOak", "NormalMap", "normals_std.png"},
        {ACME "metamaterials/LinkedMeta", "NormalMap", "normals_std.png"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct th_response r;
        get(&server, cases[i].path, NULL, 200, &r);
        cJSON *doc = th_json(&r);
        th_response_free(&r);
        const cJSON *maps = cJSON_GetObjectItem(cJSON_GetObjectItem(doc, "links"), "maps");
        const cJSON *url = cJSON_GetObjectItem(maps, cases[i].param);
        if (!cJSON_IsString(url))
            fail_msg("%s: no links.maps.%s", cases[i].path, cases[i].param);
        /* no image of that map: no link */
        assert_null(cJSON_GetObjectItem(maps, "RoughnessMap"));
        char plain[300], want[400];
        snprintf(plain, sizeof plain, ACME "textures/Linked/images/%s", cases[i].file);
        versioned(&server, plain, want, sizeof want);
        assert_string_equal(url->valuestring, want);
        get(&server, url->valuestring, NULL, 200, &r);
        expect_cache(&r, url->valuestring, "public, max-age=31536000, immutable");
        th_response_free(&r);
        cJSON_Delete(doc);
    }
}

/* Over --derive-cache-bytes the least recently used derivative goes: of two made an hour ago,
 * the one used since stays (its use was marked: used_at is an hour old), the other goes and is
 * made again on its next GET. */
static void
test_eviction_least_recently_used(void **state)
{
    const char *files[] = {"diffuse_low.jpg", "diffuse_low.png", "diffuse_low.webp"};
    char path[3][200];
    size_t bytes[3];
    /* the sizes of the three, from a server without a limit */
    th_server_start(&other, NULL, NULL);
    project(&other, "acme", "public");
    texture(&other, "acme", "Oak");
    upload(&other, "acme", "Oak", "diffuse_high.jpg", IMG_FORMAT_JPEG, 1024, GEN_COLOUR);
    for (int i = 0; i < 3; i++) {
        snprintf(path[i], sizeof path[i], ACME "textures/Oak/images/%s", files[i]);
        struct th_response r;
        get(&other, path[i], NULL, 200, &r);
        bytes[i] = r.body_len;
        th_response_free(&r);
    }
    assert_int_equal(th_server_stop(&other), 0);
    th_server_cleanup(&other);

    /* any two fit, not three */
    char limit[32];
    snprintf(limit, sizeof limit, "%zu", bytes[0] + bytes[1] + bytes[2] - 1);
    const char *extra[] = {"--derive-cache-bytes", limit, NULL};
    th_server_start(&other, NULL, extra);
    project(&other, "acme", "public");
    texture(&other, "acme", "Oak");
    upload(&other, "acme", "Oak", "diffuse_high.jpg", IMG_FORMAT_JPEG, 1024, GEN_COLOUR);
    struct th_response r;
    for (int i = 0; i < 2; i++) {
        get(&other, path[i], NULL, 200, &r);
        th_response_free(&r);
    }
    assert_int_equal(metric(&other, EVICTED), 0);
    assert_int_equal(th_server_stop(&other), 0);
    /* both were made and last used an hour and a bit ago */
    sql_on(other.data_dir, "UPDATE derivatives SET created_at = created_at - 4000, "
                           "used_at = used_at - 4000");

    th_server_start(&again, other.data_dir, extra);
    get(&again, path[0], NULL, 200, &r); /* a hit, marked used now */
    th_response_free(&r);
    assert_int_equal(metric(&again, HITS), 1);
    get(&again, path[2], NULL, 200, &r); /* the third: one of the first two must go */
    th_response_free(&r);
    await_metric(&again, EVICTED, 1);
    assert_int_equal(metric(&again, EVICTED), 1);
    assert_int_equal(metric(&again, COMPUTED), 1);

    get(&again, path[0], NULL, 200, &r); /* used recently: still there */
    th_response_free(&r);
    assert_int_equal(metric(&again, COMPUTED), 1);
    assert_int_equal(metric(&again, HITS), 2);
    get(&again, path[1], NULL, 200, &r); /* the least recently used: made again */
    assert_int_equal(r.body_len, bytes[1]);
    th_response_free(&r);
    assert_int_equal(metric(&again, COMPUTED), 2);
    assert_int_equal(th_server_stop(&again), 0);
}

/* Derivatives made with settings the server no longer runs with are collected by gc, with
 * their blobs; those of the current settings stay. */
static void
test_settings_change_collected(void **state)
{
    th_require_local_store(
        "looks at the derivatives' blob files on the data directory's disk, and ages "
        "them for idmatd gc");
    th_server_start(&other, NULL, NULL);
    project(&other, "acme", "public");
    texture(&other, "acme", "Oak");
    upload(&other, "acme", "Oak", "diffuse_high.jpg", IMG_FORMAT_JPEG, 1024, GEN_COLOUR);
    const char *low = ACME "textures/Oak/images/diffuse_low.jpg";
    struct th_response r;
    get(&other, low, NULL, 200, &r);
    th_response_free(&r);
    /* a material whose std diffuse is a derivative: its link changes with the settings */
    must(&other, "PUT", ACME "materials/OakMat", "{\"DiffuseMap\":\"Oak\"}", 201);
    const char *mat = ACME "materials/OakMat?resolved=true";
    char etag[100], inm[120];
    get(&other, mat, NULL, 200, &r);
    assert_non_null(th_header(&r, "ETag", etag, sizeof etag));
    cJSON *doc = th_json(&r);
    char *link =
        strdup(cJSON_GetObjectItem(cJSON_GetObjectItem(cJSON_GetObjectItem(doc, "links"), "maps"),
                                   "DiffuseMap")
                   ->valuestring);
    cJSON_Delete(doc);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&other), 0);
    char before[4096], after[4096];
    derivative_blobs(other.data_dir, before);
    assert_int_equal(strlen(before), 65);

    const char *extra[] = {"--jpeg-quality", "70", NULL};
    th_server_start(&again, other.data_dir, extra);
    get(&again, low, NULL, 200, &r);
    th_response_free(&r);
    assert_int_equal(metric(&again, COMPUTED), 1); /* other settings: made anew */
    /* the material's ETag changed with its link: no 304 for the old one, whose link is stale */
    snprintf(inm, sizeof inm, "If-None-Match: %s", etag);
    get(&again, mat, inm, 200, &r);
    th_response_free(&r);
    get(&again, link, NULL, 404, &r);
    th_assert_problem(&r, 404, "R-API-VERSION", "query", "v");
    th_response_free(&r);
    free(link);
    assert_int_equal(th_server_stop(&again), 0);
    run_gc(other.data_dir);

    derivative_blobs(other.data_dir, after);
    assert_int_equal(strlen(after), 65);
    assert_string_not_equal(before, after);
    before[64] = after[64] = '\0';
    assert_false(blob_file_exists(other.data_dir, before));
    assert_true(blob_file_exists(other.data_dir, after));
}

/* The derivatives of a replaced upload are collected by gc, by the source they name. */
static void
test_replaced_source_collected(void **state)
{
    th_require_local_store(
        "looks at the derivatives' blob files on the data directory's disk, and ages "
        "them for idmatd gc");
    th_server_start(&other, NULL, NULL);
    project(&other, "acme", "public");
    texture(&other, "acme", "Oak");
    upload(&other, "acme", "Oak", "diffuse_high.jpg", IMG_FORMAT_JPEG, 1024, GEN_COLOUR);
    struct th_response r;
    get(&other, ACME "textures/Oak/images/diffuse_low.jpg", NULL, 200, &r);
    th_response_free(&r);
    upload(&other, "acme", "Oak", "diffuse_high.jpg", IMG_FORMAT_JPEG, 1024, GEN_NEAR_GREY);
    assert_int_equal(th_server_stop(&other), 0);
    char before[4096], after[4096];
    derivative_blobs(other.data_dir, before);
    assert_int_equal(strlen(before), 65);
    before[64] = '\0';
    assert_true(blob_file_exists(other.data_dir, before));
    run_gc(other.data_dir);
    derivative_blobs(other.data_dir, after);
    assert_string_equal(after, "");
    assert_false(blob_file_exists(other.data_dir, before));
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cache_control),
        cmocka_unit_test(test_stale_version),
        cmocka_unit_test(test_listing_gives_versioned_urls),
        cmocka_unit_test(test_material_links),
        cmocka_unit_test_teardown(test_eviction_least_recently_used, others_stop),
        cmocka_unit_test_teardown(test_settings_change_collected, others_stop),
        cmocka_unit_test_teardown(test_replaced_source_collected, others_stop),
    };
    return th_run_group_tests(tests, setup, teardown);
}
