/*
 * Asynchronous data-set imports (PUT .../dataset?async=1, GET .../imports/{id}) and what a
 * crash in the middle of one leaves: 202 with a Location whose record goes from queued or
 * running to done with the report (or failed with the problem); a PUT with
 * `Expect: 100-continue` is taken. A SIGKILL while a large import is running (seen in its
 * record: processed > 0) leaves the project exactly as it was, and `idmatd check` clean.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <time.h>

#include "dataset_util.h"

static void
must_json(const struct th_server *s, const char *method, const char *path, const char *json,
          long want)
{
    struct th_response r;
    assert_int_equal(th_json_request(s, method, path, json, &r), 0);
    if (r.status != want)
        fail_msg("%s %s: %ld, want %ld: %s", method, path, r.status, want, r.body);
    th_response_free(&r);
}

/* n textures sharing one w x w JPEG (each is decoded: nothing is stored for them yet). */
static void
big_dataset(struct gen_buf *out, unsigned n, uint32_t w)
{
    struct du_archive z;
    du_open(&z, DU_ZIP);
    char *index = du_index(n, NULL);
    du_text(&z, "index.json", index);
    free(index);
    struct gen_buf jpg;
    du_jpeg(&jpg, w, w, 0);
    for (unsigned i = 0; i < n; i++) {
        char name[64];
        snprintf(name, sizeof name, "T%u.tex/diffuse_std.jpg", i);
        du_file(&z, name, jpg.data, jpg.len);
    }
    gen_buf_free(&jpg);
    du_close(&z, out);
}

/* The import record at location, parsed. */
static cJSON *
record(const struct th_server *s, const char *location)
{
    struct th_response r;
    du_get(s, location, &r);
    cJSON *doc = th_json(&r);
    th_response_free(&r);
    return doc;
}

static const char *
state_of(const cJSON *rec)
{
    return cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(rec, "state"));
}

static void
pause_ms(long ms)
{
    struct timespec ts = {0, ms * 1000000L};
    nanosleep(&ts, NULL);
}

static void
test_async_import(void **state)
{
    (void)state;
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    must_json(&s, "POST", "/v1/projects", "{\"Name\":\"as\"}", 201);
    struct gen_buf zip;
    big_dataset(&zip, 5, 128);
    struct th_response r;
    static const char *const expect[] = {"Expect: 100-continue", NULL};
    assert_int_equal(th_request(&s, "PUT", "/v1/projects/as/dataset?async=1", expect,
                                (const char *)zip.data, zip.len, &r),
                     0);
    if (r.status != 202)
        fail_msg("async PUT: %ld %s", r.status, r.body);
    char location[300];
    assert_non_null(th_header(&r, "Location", location, sizeof location));
    th_response_free(&r);
    cJSON *rec = NULL;
    for (int i = 0; i < 6000; i++) { /* until it is done: at most a minute */
        cJSON_Delete(rec);
        rec = record(&s, location);
        if (strcmp(state_of(rec), "done") == 0 || strcmp(state_of(rec), "failed") == 0)
            break;
        pause_ms(10);
    }
    assert_string_equal(state_of(rec), "done");
    const cJSON *rep = cJSON_GetObjectItemCaseSensitive(rec, "report");
    assert_int_equal((int)du_num(cJSON_GetObjectItemCaseSensitive(rep, "images"), "created"), 5);
    assert_int_equal((int)du_num(rec, "processed"), (int)du_num(rec, "total"));
    cJSON_Delete(rec);
    du_get(&s, "/v1/projects/as/textures/T4/images/diffuse_std.jpg", &r);
    th_response_free(&r);

    /* a failed import's record says why */
    static const char text[] = "not an archive";
    assert_int_equal(
        th_request(&s, "PUT", "/v1/projects/as/dataset?async=1", NULL, text, sizeof text - 1, &r),
        0);
    assert_int_equal(r.status, 202);
    assert_non_null(th_header(&r, "Location", location, sizeof location));
    th_response_free(&r);
    rec = NULL;
    for (int i = 0; i < 6000; i++) {
        cJSON_Delete(rec);
        rec = record(&s, location);
        if (strcmp(state_of(rec), "failed") == 0 || strcmp(state_of(rec), "done") == 0)
            break;
        pause_ms(10);
    }
    assert_string_equal(state_of(rec), "failed");
    const cJSON *problem = cJSON_GetObjectItemCaseSensitive(rec, "problem");
    assert_int_equal((int)du_num(problem, "status"), 422);
    cJSON_Delete(rec);
    /* another project's import id is not found here */
    must_json(&s, "POST", "/v1/projects", "{\"Name\":\"other\"}", 201);
    char *slash = strrchr(location, '/');
    char elsewhere[300];
    snprintf(elsewhere, sizeof elsewhere, "/v1/projects/other/imports%s", slash);
    assert_int_equal(th_request(&s, "GET", elsewhere, NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 404);
    th_response_free(&r);
    gen_buf_free(&zip);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

static void
test_sigkill_during_import(void **state)
{
    (void)state;
    char dir[] = "/tmp/idmat_ds_kill_XXXXXX";
    assert_non_null(mkdtemp(dir));
    struct th_server s;
    th_server_start(&s, dir, NULL);
    must_json(&s, "POST", "/v1/projects", "{\"Name\":\"k\"}", 201);
    struct gen_buf small, big;
    big_dataset(&small, 3, 256);
    struct th_response r;
    du_put(&s, "k", "", &small, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    char *before = du_snapshot(&s, "k");

    big_dataset(&big, 400, 1024);
    du_put(&s, "k", "?async=1", &big, &r);
    assert_int_equal(r.status, 202);
    char location[300];
    assert_non_null(th_header(&r, "Location", location, sizeof location));
    th_response_free(&r);
    bool running = false;
    for (int i = 0; i < 60000 && !running; i++) { /* the event: images are being checked */
        cJSON *rec = record(&s, location);
        running = strcmp(state_of(rec), "running") == 0 && du_num(rec, "processed") > 0;
        bool over = strcmp(state_of(rec), "done") == 0 || strcmp(state_of(rec), "failed") == 0;
        cJSON_Delete(rec);
        if (over)
            fail_msg("the import ended before it was seen running: make the data set larger");
        if (!running)
            pause_ms(1);
    }
    assert_true(running);
    assert_int_equal(th_server_kill(&s), 137);

    th_server_start(&s, dir, NULL);
    char *after = du_snapshot(&s, "k");
    assert_string_equal(before, after);
    free(before);
    free(after);
    const char *const check[] = {"check", "--data-dir", dir, NULL};
    char *out = NULL;
    int rc = th_run(check, &out);
    if (rc != 0)
        fail_msg("idmatd check after the kill: exit %d\n%s", rc, out ? out : "");
    free(out);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
    gen_buf_free(&small);
    gen_buf_free(&big);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_async_import),
        cmocka_unit_test(test_sigkill_during_import),
    };
    return th_run_group_tests(tests, NULL, NULL);
}
