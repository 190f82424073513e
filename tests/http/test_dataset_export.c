/*
 * GET /v1/projects/{p}/dataset with ?res= and ?format=, made by an export worker: a resolution
 * or format never uploaded is in the zip as the derivative GET .../images/<map>_<res>.<ext>
 * serves (the same bytes, made once and cached); each filter gives exactly its entries; the
 * round trip of a derived export; every export worker busy is 503 with Retry-After; a client
 * that goes away mid-download frees its worker (the gauge back to 0, the next export whole)
 * while others are served, and a server told to stop during a stalled export exits cleanly;
 * the server's peak memory after exporting a project of many large images stays far below the
 * project's bytes; `idmatd export --res --format` offline writes the same zip bytes as the
 * HTTP export. The group's server runs with one export worker.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <poll.h>
#include <sys/socket.h>
#include <time.h>

#include "dataset_util.h"
#include "noise.h"

static struct th_server server;

static int
start(void **state)
{
    static const char *const extra[] = {"--max-exports", "1", NULL};
    th_group_start(state, &server, extra);
    return 0;
}

static void
project_on(const struct th_server *s, const char *name)
{
    char body[200];
    struct th_response r;
    snprintf(body, sizeof body, "{\"Name\":\"%s\"}", name);
    assert_int_equal(th_json_request(s, "POST", "/v1/projects", body, &r), 0);
    if (r.status != 201)
        fail_msg("POST project %s: %ld %s", name, r.status, r.body);
    th_response_free(&r);
}

/* One image file of a data set: its archive name and bytes. */
struct file {
    const char *name;
    struct gen_buf data;
};

/* A data set of n textures T<i>; files[i] are added as they are (names "T0.tex/..."). */
static void
dataset_of(struct gen_buf *out, unsigned n_textures, const struct file *files, size_t n_files)
{
    struct du_archive z;
    du_open(&z, DU_ZIP);
    char *index = du_index(n_textures, NULL);
    du_text(&z, "acme.json", index);
    free(index);
    for (size_t i = 0; i < n_files; i++)
        du_file(&z, files[i].name, files[i].data.data, files[i].data.len);
    du_close(&z, out);
}

static void
import_on(const struct th_server *s, const char *project, const struct gen_buf *zip)
{
    struct th_response r;
    du_put(s, project, "", zip, &r);
    if (r.status != 200)
        fail_msg("import into %s: %ld %s", project, r.status, r.body);
    th_response_free(&r);
}

static void
image(struct gen_buf *out, enum img_format f, uint32_t w, uint32_t h)
{
    struct gen_recipe r = {.format = f, .w = w, .h = h, .ch = 3, .pattern = GEN_COLOUR};
    gen_make(&r, out, NULL);
}

/* A new project of T0 with diffuse_std.jpg (1024 x 1024) and T1 with png, a PNG of w x h. */
static void
two_textures(const struct th_server *s, const char *project, const char *png, uint32_t w,
             uint32_t h)
{
    project_on(s, project);
    struct file files[2] = {{"T0.tex/diffuse_std.jpg", {0}}, {png, {0}}};
    image(&files[0].data, IMG_FORMAT_JPEG, 1024, 1024);
    image(&files[1].data, IMG_FORMAT_PNG, w, h);
    struct gen_buf zip;
    dataset_of(&zip, 2, files, 2);
    import_on(s, project, &zip);
    gen_buf_free(&zip);
    gen_buf_free(&files[0].data);
    gen_buf_free(&files[1].data);
}

/* The entry names of a zip, in order, one a line; *data (when entry is not NULL) the bytes of
 * that entry (gen_buf_free). */
static char *
zip_list(const struct th_response *r, const char *entry, struct gen_buf *data)
{
    struct archive *a = archive_read_new();
    archive_read_support_format_zip(a);
    assert_int_equal(archive_read_open_memory(a, r->body, r->body_len), ARCHIVE_OK);
    size_t cap = 4096, len = 0;
    char *names = calloc(1, cap);
    struct archive_entry *e;
    if (data != NULL)
        memset(data, 0, sizeof *data);
    int rc;
    while ((rc = archive_read_next_header(a, &e)) == ARCHIVE_OK) {
        const char *name = archive_entry_pathname(e);
        while (len + strlen(name) + 2 > cap)
            names = realloc(names, cap *= 2);
        len += (size_t)sprintf(names + len, "%s\n", name);
        char buf[65536];
        la_ssize_t n;
        bool want = entry != NULL && strcmp(name, entry) == 0 && data != NULL;
        while ((n = archive_read_data(a, buf, sizeof buf)) > 0)
            if (want) {
                data->data = realloc(data->data, data->len + (size_t)n);
                memcpy(data->data + data->len, buf, (size_t)n);
                data->len += (size_t)n;
            }
        assert_true(n == 0);
    }
    assert_int_equal(rc, ARCHIVE_EOF);
    archive_read_free(a);
    return names;
}

static void
export_on(const struct th_server *s, const char *project, const char *query, struct th_response *r)
{
    char path[256];
    snprintf(path, sizeof path, "/v1/projects/%s/dataset%s", project, query);
    du_get(s, path, r);
}

/* A project that has only diffuse_std.jpg: ?res=low&format=webp holds diffuse_low.webp, the
 * bytes GET .../images/diffuse_low.webp serves; a second export makes nothing again. */
static void
test_derivative_is_the_gets(void **state)
{
    (void)state;
    project_on(&server, "only");
    struct file f = {"T0.tex/diffuse_std.jpg", {0}};
    image(&f.data, IMG_FORMAT_JPEG, 1024, 768);
    struct gen_buf zip;
    dataset_of(&zip, 1, &f, 1);
    import_on(&server, "only", &zip);
    gen_buf_free(&zip);
    gen_buf_free(&f.data);

    long long computed0 = th_metric(&server, "idmatd_derive_computed_total");
    struct th_response e1, e2, get;
    export_on(&server, "only", "?res=low&format=webp", &e1);
    struct gen_buf webp;
    char *names = zip_list(&e1, "T0.tex/diffuse_low.webp", &webp);
    assert_string_equal(names, "index.json\nT0.tex/diffuse_low.webp\n");
    free(names);
    long long computed1 = th_metric(&server, "idmatd_derive_computed_total");
    assert_int_equal(computed1, computed0 + 1);

    du_get(&server, "/v1/projects/only/textures/T0/images/diffuse_low.webp", &get);
    assert_true(webp.len > 0);
    assert_int_equal(webp.len, get.body_len);
    assert_memory_equal(webp.data, get.body, webp.len);
    assert_memory_equal(webp.data, "RIFF", 4);

    /* from the cache now: nothing computed, the same bytes */
    export_on(&server, "only", "?res=low&format=webp", &e2);
    assert_int_equal(th_metric(&server, "idmatd_derive_computed_total"), computed1);
    assert_int_equal(e1.body_len, e2.body_len);
    assert_memory_equal(e1.body, e2.body, e1.body_len);
    gen_buf_free(&webp);
    th_response_free(&e1);
    th_response_free(&e2);
    th_response_free(&get);
}

/* Each filter gives exactly its entries: stored images where they are stored, derivatives
 * for the rest, nothing for a map that has no image at all. */
static void
test_entry_lists(void **state)
{
    (void)state;
    project_on(&server, "mix");
    struct file files[3] = {{"T0.tex/diffuse_std.jpg", {0}},
                            {"T1.tex/diffuse_low.png", {0}},
                            {"T1.tex/diffuse_std.jpg", {0}}};
    image(&files[0].data, IMG_FORMAT_JPEG, 1024, 1024);
    image(&files[1].data, IMG_FORMAT_PNG, 512, 256);
    image(&files[2].data, IMG_FORMAT_JPEG, 1024, 512);
    struct gen_buf zip;
    dataset_of(&zip, 3, files, 3); /* T2: no image */
    import_on(&server, "mix", &zip);
    gen_buf_free(&zip);

    static const struct {
        const char *query, *want;
    } cases[] = {
        {"",
         "index.json\nT0.tex/diffuse_std.jpg\nT1.tex/diffuse_low.png\nT1.tex/diffuse_std.jpg\n"},
        {"?res=low,std&format=jpg",
         "index.json\nT0.tex/diffuse_low.jpg\nT0.tex/diffuse_std.jpg\nT1.tex/diffuse_low.jpg\n"
         "T1.tex/diffuse_std.jpg\n"},
        {"?format=png", "index.json\nT0.tex/diffuse_std.png\nT1.tex/diffuse_low.png\n"
                        "T1.tex/diffuse_std.png\n"},
        /* no format: the stored one, else the source's (T1's largest is its std JPEG) */
        {"?res=high", "index.json\nT0.tex/diffuse_high.jpg\nT1.tex/diffuse_high.jpg\n"},
        {"?res=low,std", "index.json\nT0.tex/diffuse_low.jpg\nT0.tex/diffuse_std.jpg\n"
                         "T1.tex/diffuse_low.png\nT1.tex/diffuse_std.jpg\n"},
        {"?res=low&format=webp", "index.json\nT0.tex/diffuse_low.webp\nT1.tex/diffuse_low.webp\n"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct th_response e;
        export_on(&server, "mix", cases[i].query, &e);
        struct gen_buf png;
        char *names = zip_list(&e, "T1.tex/diffuse_low.png", &png);
        if (strcmp(names, cases[i].want) != 0)
            fail_msg("%s:\n%s\nwant\n%s", cases[i].query, names, cases[i].want);
        /* a stored image goes in as stored */
        if (strstr(cases[i].want, "T1.tex/diffuse_low.png") != NULL) {
            assert_int_equal(png.len, files[1].data.len);
            assert_memory_equal(png.data, files[1].data.data, png.len);
        }
        free(names);
        gen_buf_free(&png);
        th_response_free(&e);
    }
    for (size_t i = 0; i < 3; i++)
        gen_buf_free(&files[i].data);
    struct th_response r;
    assert_int_equal(
        th_request(&server, "GET", "/v1/projects/mix/dataset?format=tiff", NULL, NULL, 0, &r), 0);
    th_assert_problem(&r, 400, "R-API-QUERY", "query", "format");
    th_response_free(&r);
    /* two formats of one resolution would be two images of it: no data set */
    assert_int_equal(
        th_request(&server, "GET", "/v1/projects/mix/dataset?format=png,webp", NULL, NULL, 0, &r),
        0);
    th_assert_problem(&r, 400, "R-API-QUERY", "query", "format");
    th_response_free(&r);
    assert_int_equal(
        th_request(&server, "GET", "/v1/projects/mix/dataset?res=low,medium", NULL, NULL, 0, &r),
        0);
    th_assert_problem(&r, 400, "R-API-QUERY", "query", "res");
    th_response_free(&r);
}

/* A derived export imported into a new project and exported again with the same filter: the
 * same entries with the same bytes (the zips differ only in the index's Project). */
static void
test_derived_round_trip(void **state)
{
    (void)state;
    two_textures(&server, "rt1", "T1.tex/diffuse_low.png", 512, 512);

    const char *q = "?res=low,std,high&format=webp";
    struct th_response e1, e2;
    export_on(&server, "rt1", q, &e1);
    project_on(&server, "rt2");
    struct gen_buf b1 = {(unsigned char *)e1.body, e1.body_len, 0};
    import_on(&server, "rt2", &b1);
    export_on(&server, "rt2", q, &e2);
    char *n1 = zip_list(&e1, NULL, NULL), *n2 = zip_list(&e2, NULL, NULL);
    assert_string_equal(n1, n2);
    assert_non_null(strstr(n1, "T1.tex/diffuse_high.webp"));
    for (char *line = n1; *line != '\0';) {
        char *end = strchr(line, '\n');
        *end = '\0';
        if (strcmp(line, "index.json") != 0) {
            struct gen_buf a, b;
            free(zip_list(&e1, line, &a));
            free(zip_list(&e2, line, &b));
            if (a.len != b.len || memcmp(a.data, b.data, a.len) != 0)
                fail_msg("%s differs after the round trip", line);
            gen_buf_free(&a);
            gen_buf_free(&b);
        }
        line = end + 1;
    }
    struct gen_buf i1, i2;
    free(zip_list(&e1, "index.json", &i1));
    free(zip_list(&e2, "index.json", &i2));
    assert_int_equal(i1.len, i2.len); /* "rt1" and "rt2": the same length */
    free(n1);
    free(n2);
    gen_buf_free(&i1);
    gen_buf_free(&i2);
    th_response_free(&e1);
    th_response_free(&e2);
}

/* Large noisy JPEGs (a few hundred kB each), so that a project's bytes add up. */
static void
noisy_jpeg(struct gen_buf *out, uint32_t w, uint32_t h, unsigned seed)
{
    struct img_pixels px;
    gen_pattern(&px, w, h, 3, GEN_COLOUR);
    uint32_t x = 2463534242u + seed * 7919u;
    for (size_t i = 0; i < (size_t)w * h * 3; i++)
        px.data[i] = (unsigned char)(px.data[i] / 2 + (noise_next(&x) & 127));
    struct gen_jpeg opts = {.quality = 95};
    gen_jpeg(&px, &opts, out);
    img_pixels_cleanup(&px);
}

/* A data set of n textures with one noisy diffuse_std.jpg each into *zip; returns the images'
 * bytes. */
static size_t
big_dataset(struct gen_buf *zip, unsigned n)
{
    struct file *files = calloc(n, sizeof *files);
    char(*names)[32] = calloc(n, sizeof *names);
    size_t bytes = 0;
    for (unsigned i = 0; i < n; i++) {
        snprintf(names[i], sizeof names[i], "T%u.tex/diffuse_std.jpg", i);
        files[i].name = names[i];
        noisy_jpeg(&files[i].data, 1024, 1024, i);
        bytes += files[i].data.len;
    }
    dataset_of(zip, n, files, n);
    for (unsigned i = 0; i < n; i++)
        gen_buf_free(&files[i].data);
    free(files);
    free(names);
    return bytes;
}

static size_t
big_project(const struct th_server *s, const char *project, unsigned n)
{
    struct gen_buf zip;
    size_t bytes = big_dataset(&zip, n);
    project_on(s, project);
    import_on(s, project, &zip);
    gen_buf_free(&zip);
    return bytes;
}

/* Waits (up to a minute: a bound for a hung server, not a timing) for metric to be want. */
static void
metric_becomes(const struct th_server *s, const char *metric, long long want)
{
    for (int i = 0; i < 600; i++) {
        if (th_metric(s, metric) == want)
            return;
        struct timespec ts = {0, 100 * 1000000L};
        nanosleep(&ts, NULL);
    }
    fail_msg("%s stays %lld, want %lld", metric, th_metric(s, metric), want);
}

/* A raw connection that asks for project's export, reads the start of the 200 and then reads
 * no more, once the export is running on a worker; the caller closes it. */
static int
stalled_export(const struct th_server *s, const char *project)
{
    int fd = th_connect(s);
    assert_true(fd >= 0);
    char req[256];
    int n = snprintf(req, sizeof req, "GET /v1/projects/%s/dataset HTTP/1.1\r\nHost: x\r\n\r\n",
                     project);
    assert_int_equal(send(fd, req, (size_t)n, 0), (ssize_t)n);
    char buf[4096];
    struct pollfd pfd = {fd, POLLIN, 0};
    assert_int_equal(poll(&pfd, 1, 30000), 1);
    ssize_t got = recv(fd, buf, sizeof buf, 0);
    assert_true(got > 12);
    assert_memory_equal(buf, "HTTP/1.1 200", 12);
    metric_becomes(s, "idmatd_dataset_exports_running", 1);
    return fd;
}

/* A client that starts a large export, takes a little and stalls holds the one export worker:
 * the next export is 503 with Retry-After while other requests are served (a HEAD of the
 * export too: it takes no worker). When the client goes away (a reset) the worker is freed,
 * and the next export is whole. */
static void
test_abort_mid_download(void **state)
{
    (void)state;
    size_t bytes = big_project(&server, "big", 24);
    assert_true(bytes > 4 * 1024 * 1024); /* far more than the socket buffers and the ring */

    int fd = stalled_export(&server, "big");

    struct th_response r;
    assert_int_equal(th_request(&server, "GET", "/v1/projects/big/dataset", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 503);
    char retry[16];
    assert_non_null(th_header(&r, "Retry-After", retry, sizeof retry));
    assert_true(atoi(retry) > 0);
    th_response_free(&r);
    du_get(&server, "/healthz", &r);
    th_response_free(&r);
    /* HEAD takes no worker: GET's headers */
    assert_int_equal(th_request(&server, "HEAD", "/v1/projects/big/dataset", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    char ct[64];
    assert_non_null(th_header(&r, "Content-Type", ct, sizeof ct));
    assert_string_equal(ct, "application/zip");
    th_response_free(&r);
    du_get(&server, "/v1/projects/big/index", &r);
    th_response_free(&r);

    struct linger lg = {1, 0}; /* close with a reset: the client is gone, not done */
    setsockopt(fd, SOL_SOCKET, SO_LINGER, &lg, sizeof lg);
    close(fd);
    metric_becomes(&server, "idmatd_dataset_exports_running", 0);

    export_on(&server, "big", "", &r);
    char *names = zip_list(&r, NULL, NULL);
    size_t lines = 0;
    for (char *p = names; (p = strchr(p, '\n')) != NULL; p++)
        lines++;
    assert_int_equal(lines, 25);
    assert_true(r.body_len > bytes);
    free(names);
    th_response_free(&r);
}

/* A stalled client's export on a server told to stop: the worker is stopped, the connection
 * closed, and the server exits 0 (sanitizers clean), not waiting for the client. */
static void
test_stop_during_export(void **state)
{
    (void)state;
    struct th_server s;
    const char *const extra[] = {"--max-exports", "1", "--shutdown-timeout", "1", NULL};
    th_server_start(&s, NULL, extra);
    big_project(&s, "stall", 24);
    int fd = stalled_export(&s, "stall");
    assert_int_equal(th_server_stop(&s), 0);
    close(fd);
    th_server_cleanup(&s);
}

/* A server that only exports (freshly started on a data directory with a project of large
 * images) peaks far below the project's bytes: the zip goes out a ring's worth at a time. */
static void
test_export_memory_flat(void **state)
{
    (void)state;
    char dir[] = "/tmp/idmat_exp_mem_XXXXXX", path[300];
    assert_non_null(mkdtemp(dir));
    struct th_server s;
    th_server_start(&s, dir, NULL); /* makes the database */
    assert_int_equal(th_server_stop(&s), 0);
    /* imported offline: the server to measure has done nothing but start */
    struct gen_buf zip;
    size_t bytes = big_dataset(&zip, 64);
    snprintf(path, sizeof path, "%s/huge.zip", dir);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(zip.data, 1, zip.len, f), zip.len);
    assert_int_equal(fclose(f), 0);
    gen_buf_free(&zip);
    const char *const imp[] = {"import", "--data-dir", dir, "--project", "huge", path, NULL};
    char *log = NULL;
    if (th_run(imp, &log) != 0)
        fail_msg("idmatd import: %s", log ? log : "");
    free(log);
    unlink(path);
    th_server_start(&s, dir, NULL);
    long before = th_proc_kb(s.pid, "VmHWM");
    struct th_response r;
    double t0 = (double)time(NULL);
    int rc = th_request(&s, "GET", "/v1/projects/huge/dataset", NULL, NULL, 0, &r);
    if (rc != 0 || r.status != 200) {
        th_dump_log(&s);
        fail_msg("export: %d %ld after %.0f s", rc, rc == 0 ? r.status : 0, time(NULL) - t0);
    }
    assert_true(r.body_len > bytes);
    th_response_free(&r);
    long after = th_proc_kb(s.pid, "VmHWM");
    /* the bound: 12 MB over the idle server's peak, whatever the project's size (here ~5x) */
    if (after - before > 12 * 1024 || (size_t)(after - before) * 1024 > bytes / 4)
        fail_msg("VmHWM %ld kB -> %ld kB exporting %zu bytes", before, after, bytes);
    print_message("export of %zu bytes: VmHWM %ld kB -> %ld kB\n", bytes, before, after);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
}

/* `idmatd export --res --format` offline and GET .../dataset?res=&format= of the same data
 * directory (a copy: each makes its derivatives itself) write the same bytes. */
static void
test_cli_same_bytes(void **state)
{
    (void)state;
    char a[] = "/tmp/idmat_exp_a_XXXXXX", b[] = "/tmp/idmat_exp_b_XXXXXX";
    assert_non_null(mkdtemp(a));
    assert_non_null(mkdtemp(b));
    struct th_server s;
    th_server_start(&s, a, NULL);
    two_textures(&s, "cli", "T1.tex/diffuse_high.png", 2048, 1024);
    assert_int_equal(th_server_stop(&s), 0);
    th_store_copy(a, b);

    char out[300];
    snprintf(out, sizeof out, "%s/out.zip", a);
    const char *const exp[] = {"export",  "--data-dir", a,      "--project", "cli", "--res",
                               "low,std", "--format",   "webp", out,         NULL};
    char *log = NULL;
    if (th_run(exp, &log) != 0)
        fail_msg("idmatd export: %s", log ? log : "");
    free(log);
    int fd = open(out, O_RDONLY);
    assert_true(fd >= 0);
    struct gen_buf cli;
    memset(&cli, 0, sizeof cli);
    gen_slurp(fd, &cli);
    close(fd);

    th_server_start(&s, b, NULL);
    struct th_response r;
    export_on(&s, "cli", "?res=low,std&format=webp", &r);
    struct th_response fake = {.body = (char *)cli.data, .body_len = cli.len};
    char *names = zip_list(&fake, NULL, NULL);
    assert_string_equal(names, "index.json\nT0.tex/diffuse_low.webp\nT0.tex/diffuse_std.webp\n"
                               "T1.tex/diffuse_low.webp\nT1.tex/diffuse_std.webp\n");
    assert_int_equal(cli.len, r.body_len);
    assert_memory_equal(cli.data, r.body, cli.len);
    free(names);
    th_response_free(&r);
    gen_buf_free(&cli);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s' '%s'", a, b);
    assert_int_equal(system(cmd), 0);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_derivative_is_the_gets), cmocka_unit_test(test_entry_lists),
        cmocka_unit_test(test_derived_round_trip),     cmocka_unit_test(test_abort_mid_download),
        cmocka_unit_test(test_stop_during_export),     cmocka_unit_test(test_export_memory_flat),
        cmocka_unit_test(test_cli_same_bytes),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
