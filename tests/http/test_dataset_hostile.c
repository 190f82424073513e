/*
 * Hostile data-set archives against PUT /v1/projects/{p}/dataset: links, paths out of the
 * archive, device entries, duplicate names, too many entries, too many bytes (413), a
 * compression bomb, no or two index files, something that is no archive. Each is refused from
 * the archive's headers with the rule id, before anything is written: the project stays as it
 * was, no blob file appears, nothing outside the data directory is touched. Table-driven.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <ftw.h>

#include "dataset_util.h"

static struct th_server server;
static char outside[512]; /* where "../" entries would land: the data directory's parent */

static int
start(void **state)
{
    static const char *const extra[] = {"--max-archive-entries", "50", "--max-archive-bytes",
                                        "30000000", NULL};
    th_group_start(state, &server, extra);
    struct th_response r;
    assert_int_equal(th_json_request(&server, "POST", "/v1/projects", "{\"Name\":\"h\"}", &r), 0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    snprintf(outside, sizeof outside, "%s/../evil_dataset_entry.jpg", server.data_dir);
    return 0;
}

static size_t blob_files;
static int
count_blob(const char *path, const struct stat *sb, int type, struct FTW *ftw)
{
    (void)sb;
    (void)ftw;
    if (type == FTW_F && strstr(path, "/blobs/tmp/") == NULL && strstr(path, ".lock") == NULL)
        blob_files++;
    return 0;
}

static size_t
blobs(void)
{
    char dir[400];
    snprintf(dir, sizeof dir, "%s/blobs", server.data_dir);
    blob_files = 0;
    nftw(dir, count_blob, 16, FTW_PHYS);
    return blob_files;
}

static void
test_hostile_archives(void **state)
{
    (void)state;
    char *before = du_snapshot(&server, "h");
    size_t blobs_before = blobs();
    for (size_t i = 0; i < DU_N_HOSTILE; i++) {
        const struct du_hostile *c = &du_hostile_cases[i];
        print_message("%s\n", c->what);
        struct gen_buf b;
        du_hostile_build(c->build, &b);
        struct th_response r;
        du_put(&server, "h", "", &b, &r);
        du_assert_error(&r, c->status, c->rule, c->entry);
        th_response_free(&r);
        gen_buf_free(&b);
        char *after = du_snapshot(&server, "h");
        assert_string_equal(before, after);
        free(after);
        assert_int_equal(blobs(), blobs_before);
        assert_int_equal(access(outside, F_OK), -1);
        assert_int_equal(access("/tmp/evil_dataset_entry.jpg", F_OK), -1);
    }
    free(before);
}

/* A body larger than --max-upload-bytes is refused from its Content-Length, before it is
 * read: 413 R-API-BODY-SIZE. */
static void
test_upload_limit(void **state)
{
    (void)state;
    struct th_server small;
    static const char *const extra[] = {"--max-upload-bytes", "4096", NULL};
    th_server_start(&small, NULL, extra);
    struct th_response r;
    assert_int_equal(th_json_request(&small, "POST", "/v1/projects", "{\"Name\":\"h\"}", &r), 0);
    th_response_free(&r);
    char *big = calloc(1, 8192);
    assert_int_equal(th_request(&small, "PUT", "/v1/projects/h/dataset", NULL, big, 8192, &r), 0);
    th_assert_problem(&r, 413, "R-API-BODY-SIZE", "header", "Content-Length");
    th_response_free(&r);
    free(big);
    assert_int_equal(th_server_stop(&small), 0);
    th_server_cleanup(&small);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_hostile_archives),
        cmocka_unit_test(test_upload_limit),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
