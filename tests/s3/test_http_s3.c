/*
 * test_http_s3: the real daemon with its blobs in S3 (`idmatd serve --blobs s3://...`, the Ceph
 * RGW of scripts/test-s3.sh; label s3). An upload is stored as an object and comes back byte
 * for byte; after a restart on an empty local cache it still does (fetched again, ranges too),
 * and a derivative computed before the restart is served from S3 rather than computed again;
 * idmatd check reads the bucket; a wrong secret makes `idmatd serve` exit non-zero with a
 * message that names the credentials' variables, not the secret.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <ftw.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "env_file.h"
#include "gen.h"
#include "fixtures.h"
#include "harness.h"

#define TEX "/v1/projects/acme/textures/Oak"

static char g_url[1400]; /* the fixture's bucket, under a prefix of this run */

static int
remove_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    return remove(path);
}

static void
test_upload_restart_without_cache(void **state)
{
    const char *extra[] = {"--blobs", g_url, NULL};
    struct th_server s;
    th_server_start(&s, NULL, extra);
    tf_call(&s, "POST", "/v1/projects", "{\"Name\":\"acme\",\"Visibility\":\"public\"}", NULL, 201,
            NULL);
    tf_call(&s, "PUT", TEX, "{\"PatchSize\":{\"Width\":0.5,\"Height\":0.5}}", NULL, 201, NULL);
    struct gen_buf jpg;
    struct gen_recipe recipe = {
        .format = IMG_FORMAT_JPEG, .w = 512, .h = 512, .ch = 3, .pattern = GEN_COLOUR};
    gen_make(&recipe, &jpg, NULL);
    struct th_response r;
    assert_int_equal(th_request(&s, "PUT", TEX "/images/diffuse_std.jpg", NULL,
                                (const char *)jpg.data, jpg.len, &r),
                     0);
    if (r.status != 201)
        fail_msg("PUT: %ld %s", r.status, r.body);
    th_response_free(&r);

    tf_call(&s, "GET", TEX "/images/diffuse_std.jpg", NULL, NULL, 200, &r);
    assert_int_equal(r.body_len, jpg.len);
    assert_memory_equal(r.body, jpg.data, jpg.len);
    th_response_free(&r);
    tf_call(&s, "GET", TEX "/images/diffuse_low.webp", NULL, NULL, 200,
            &r); /* computed, stored in S3 */
    size_t webp_len = r.body_len;
    char *webp = malloc(webp_len);
    assert_non_null(webp);
    memcpy(webp, r.body, webp_len);
    th_response_free(&r);
    assert_int_equal(th_metric(&s, "idmatd_derive_computed_total"), 1);
    assert_true(th_metric(&s, "idmatd_s3_requests_total") >= 2); /* the probe, the PUTs */
    assert_int_equal(th_metric(&s, "idmatd_s3_errors_total"), 0);
    char dir[256];
    snprintf(dir, sizeof dir, "%s", s.data_dir);
    assert_int_equal(th_server_stop(&s), 0);

    /* a fresh node: the same database, nothing in the local cache */
    char cache[300];
    snprintf(cache, sizeof cache, "%s/blobs/cache", dir);
    assert_int_equal(nftw(cache, remove_entry, 8, FTW_DEPTH | FTW_PHYS), 0);
    struct th_server again;
    th_server_start(&again, dir, extra);
    const char *range = "Range: bytes=100-1099";
    tf_call(&again, "GET", TEX "/images/diffuse_std.jpg", NULL, range, 206, &r);
    assert_int_equal(r.body_len, 1000);
    assert_memory_equal(r.body, jpg.data + 100, 1000);
    th_response_free(&r);
    tf_call(&again, "GET", TEX "/images/diffuse_std.jpg", NULL, NULL, 200, &r);
    assert_int_equal(r.body_len, jpg.len);
    assert_memory_equal(r.body, jpg.data, jpg.len);
    th_response_free(&r);
    tf_call(&again, "GET", TEX "/images/diffuse_low.webp", NULL, NULL, 200, &r);
    assert_int_equal(r.body_len, webp_len);
    assert_memory_equal(r.body, webp, webp_len);
    th_response_free(&r);
    assert_int_equal(th_metric(&again, "idmatd_derive_computed_total"), 0); /* from S3 */
    assert_int_equal(th_metric(&again, "idmatd_blob_cache_misses_total"), 2);
    /* each miss waited for S3 on a fetch worker, not on an HTTP thread */
    assert_int_equal(th_metric(&again, "idmatd_blob_fetches_total"), 2);
    assert_true(th_metric(&again, "idmatd_blob_cache_hits_total") >= 1);
    assert_int_equal(th_server_stop(&again), 0);

    /* idmatd check reads every object from the bucket */
    char *out = NULL;
    const char *check[] = {"check", "--data-dir", dir, "--blobs", g_url, NULL};
    int rc = th_run(check, &out);
    if (rc != 0 || strstr(out, "checked 2 blobs") == NULL)
        fail_msg("idmatd check: %d: %s", rc, out);
    free(out);
    th_server_cleanup(&again);
    th_server_cleanup(&s); /* its data directory */
    free(webp);
    gen_buf_free(&jpg);
}

static void
test_wrong_secret(void **state)
{
    char dir[] = "/tmp/idmat-s3-http-XXXXXX";
    assert_non_null(mkdtemp(dir));
    char secret[200];
    snprintf(secret, sizeof secret, "%s", getenv("IDMATD_S3_SECRET_KEY"));
    setenv("IDMATD_S3_SECRET_KEY", "a-wrong-secret-of-the-right-length-00001", 1);
    const char *args[] = {"serve", "--data-dir", dir, "--port", "0", "--blobs", g_url, NULL};
    char *out = NULL, *err = NULL;
    int rc = th_run_split(args, &out, &err);
    setenv("IDMATD_S3_SECRET_KEY", secret, 1);
    assert_int_not_equal(rc, 0);
    if (strstr(err, "the S3 store refused the credentials in "
                    "IDMATD_S3_ACCESS_KEY/IDMATD_S3_SECRET_KEY") == NULL)
        fail_msg("idmatd serve said: %s", err);
    assert_null(strstr(err, "a-wrong-secret"));
    assert_null(strstr(out, "a-wrong-secret"));
    free(out);
    free(err);
    nftw(dir, remove_entry, 8, FTW_DEPTH | FTW_PHYS);
}

int
main(void)
{
    const char *env = getenv("IDMAT_S3_ENV");
    if (env == NULL || env_file_load(env) < 1 || getenv("IDMATD_BLOBS") == NULL) {
        fprintf(stderr, "test_http_s3: no environment at %s: did s3_server_start run?\n",
                env ? env : "(IDMAT_S3_ENV unset)");
        return 1;
    }
    snprintf(g_url, sizeof g_url, "%s&prefix=http-%ld-%d", getenv("IDMATD_BLOBS"), (long)time(NULL),
             (int)getpid());
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_upload_restart_without_cache),
        cmocka_unit_test(test_wrong_secret),
    };
    return th_run_group_tests(tests, NULL, NULL);
}
