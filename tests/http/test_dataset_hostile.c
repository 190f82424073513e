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
#include "noise.h"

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

#if defined(__SANITIZE_ADDRESS__)
#define IMPORT_GROWTH_KB (512L * 1024) /* ASan keeps freed blocks in quarantine */
#else
#define IMPORT_GROWTH_KB (48L * 1024)
#endif

/* An archive of large entries: the importer holds what it reads ahead for its checking threads
 * within a budget (24 MB), so 60 MB of 6 MB entries, each refused as no image, raise the
 * server's peak memory by a bounded amount, and the server serves meanwhile and after. */
static void
test_import_memory_bounded(void **state)
{
    (void)state;
    struct th_server big;
    th_server_start(&big, NULL, NULL);
    struct th_response r;
    assert_int_equal(th_json_request(&big, "POST", "/v1/projects", "{\"Name\":\"m\"}", &r), 0);
    th_response_free(&r);
    enum { N = 10, SIZE = 6 << 20 };
    struct du_archive z;
    du_open(&z, DU_ZIP);
    char index[2048] = "{\"Version\":\"1.2\",\"Textures\":[";
    for (int i = 0; i < N; i++) {
        size_t used = strlen(index);
        snprintf(index + used, sizeof index - used,
                 "%s{\"Name\":\"T%d\",\"PatchSize\":{\"Width\":1,\"Height\":1}}", i ? "," : "", i);
    }
    strcat(index, "]}");
    du_text(&z, "index.json", index);
    unsigned char *junk = malloc(SIZE);
    assert_non_null(junk);
    uint32_t x = 2463534242u;
    for (int i = 0; i < N; i++) {
        noise_fill(&x, junk, SIZE);
        char name[64];
        snprintf(name, sizeof name, "T%d.tex/diffuse_std.png", i);
        du_file(&z, name, junk, SIZE);
    }
    free(junk);
    struct gen_buf b;
    du_close(&z, &b);
    long before = th_proc_kb(big.pid, "VmHWM");
    du_put(&big, "m", "", &b, &r);
    th_assert_problem(&r, 422, NULL, NULL, NULL);
    th_response_free(&r);
    gen_buf_free(&b);
    long after = th_proc_kb(big.pid, "VmHWM");
    if (after - before > IMPORT_GROWTH_KB)
        fail_msg("peak memory grew by %ld kB importing %d MB of %d MB entries (bound %ld kB)",
                 after - before, N * 6, 6, IMPORT_GROWTH_KB);
    assert_int_equal(th_request(&big, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&big), 0);
    th_server_cleanup(&big);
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
        cmocka_unit_test(test_import_memory_bounded),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
