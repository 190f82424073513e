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

enum build {
    B_SYMLINK,
    B_DOTDOT,
    B_ABSOLUTE,
    B_HARDLINK,
    B_FIFO,
    B_DUPLICATE,
    B_ENTRIES,
    B_BYTES,
    B_BOMB,
    B_TWO_INDEXES,
    B_NO_INDEX,
    B_NOT_ARCHIVE,
};

struct hostile {
    const char *what;
    enum build build;
    long status;
    const char *rule;
    const char *entry; /* NULL: any */
};

static const struct hostile cases[] = {
    {"symbolic link", B_SYMLINK, 422, "R-API-ARCHIVE-LINK", "T0.tex/diffuse_low.jpg"},
    {"../ path", B_DOTDOT, 422, "R-API-ARCHIVE-PATH", NULL},
    {"absolute path", B_ABSOLUTE, 422, "R-API-ARCHIVE-PATH", NULL},
    {"hard link", B_HARDLINK, 422, "R-API-ARCHIVE-LINK", "T0.tex/diffuse_low.jpg"},
    {"fifo", B_FIFO, 422, "R-API-ARCHIVE-TYPE", "T0.tex/diffuse_high.jpg"},
    {"names equal but for case", B_DUPLICATE, 422, "R-API-ARCHIVE-DUPLICATE", NULL},
    {"more entries than --max-archive-entries", B_ENTRIES, 422, "R-API-ARCHIVE-ENTRIES", NULL},
    {"more bytes than --max-archive-bytes", B_BYTES, 413, "R-API-ARCHIVE-BYTES", NULL},
    {"compression bomb", B_BOMB, 422, "R-API-ARCHIVE-RATIO", NULL},
    {"two index files", B_TWO_INDEXES, 422, "R-API-ARCHIVE-INDEX", NULL},
    {"no index file", B_NO_INDEX, 422, "R-API-ARCHIVE-INDEX", NULL},
    {"not an archive", B_NOT_ARCHIVE, 422, "R-API-ARCHIVE-FORMAT", NULL},
};

static void
build(enum build b, struct gen_buf *out)
{
    if (b == B_NOT_ARCHIVE) {
        static const char text[] = "this is a plain text file, not a zip or a tar\n";
        out->data = malloc(sizeof text);
        memcpy(out->data, text, sizeof text);
        out->len = sizeof text - 1;
        out->cap = 0;
        return;
    }
    struct du_archive z;
    /* zip has no hard links, fifos or devices: those go in a tar, as does the 31 MB of zeros
     * (stored, so that it is too many bytes, not a bomb) */
    du_open(&z, b == B_BYTES || b == B_FIFO || b == B_HARDLINK ? DU_TAR : DU_ZIP);
    char *index = du_index(1, NULL);
    if (b != B_NO_INDEX)
        du_text(&z, "index.json", index);
    if (b == B_TWO_INDEXES)
        du_text(&z, "other.json", index);
    free(index);
    struct gen_buf jpg;
    du_jpeg(&jpg, 64, 64, 0);
    du_file(&z, "T0.tex/diffuse_std.jpg", jpg.data, jpg.len);
    gen_buf_free(&jpg);
    switch (b) {
    case B_SYMLINK:
        du_entry(&z, "T0.tex/diffuse_low.jpg", DU_SYMLINK, NULL, 0, "/etc/passwd");
        break;
    case B_DOTDOT:
        du_text(&z, "../evil_dataset_entry.jpg", "x");
        break;
    case B_ABSOLUTE:
        du_text(&z, "/tmp/evil_dataset_entry.jpg", "x");
        break;
    case B_HARDLINK:
        du_entry(&z, "T0.tex/diffuse_low.jpg", DU_HARDLINK, NULL, 0, "T0.tex/diffuse_std.jpg");
        break;
    case B_FIFO:
        du_entry(&z, "T0.tex/diffuse_high.jpg", DU_FIFO, NULL, 0, NULL);
        break;
    case B_DUPLICATE:
        du_text(&z, "t0.TEX/Diffuse_Std.jpg", "x");
        break;
    case B_ENTRIES:
        for (int i = 0; i < 60; i++) {
            char name[64];
            snprintf(name, sizeof name, "extra/file%d.txt", i);
            du_text(&z, name, "x");
        }
        break;
    case B_BYTES:
    case B_BOMB: {
        size_t n = b == B_BYTES ? 31000000 : 25000000;
        char *zeros = calloc(1, n);
        du_file(&z, "T0.tex/diffuse_high.jpg", zeros, n);
        free(zeros);
        break;
    }
    default:
        break;
    }
    du_close(&z, out);
}

static void
test_hostile_archives(void **state)
{
    (void)state;
    char *before = du_snapshot(&server, "h");
    size_t blobs_before = blobs();
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct hostile *c = &cases[i];
        print_message("%s\n", c->what);
        struct gen_buf b;
        build(c->build, &b);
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
