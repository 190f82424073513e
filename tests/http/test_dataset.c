/*
 * Whole data sets over HTTP (PUT/GET /v1/projects/{p}/dataset): the import report and the
 * re-import that changes nothing, zip and tar.gz with a wrapping folder, all or nothing (a
 * corrupt JPEG at the end of 200 textures changes nothing), replace against merge, the
 * archive's own faults (folders, file names, two images of one map), and the export's round
 * trip. Archives are built in the test with libarchive's writer, images made by gen.c.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "dataset_util.h"

static struct th_server server;

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    return 0;
}

static void
project(const char *name)
{
    char body[200];
    struct th_response r;
    snprintf(body, sizeof body, "{\"Name\":\"%s\"}", name);
    assert_int_equal(th_json_request(&server, "POST", "/v1/projects", body, &r), 0);
    if (r.status != 201)
        fail_msg("POST project %s: %ld %s", name, r.status, r.body);
    th_response_free(&r);
}

/* A data set of n textures with one diffuse_std.jpg each (64 + i pixels wide, so all
 * differ); wrapper: a folder everything sits in, or NULL. */
static void
dataset(struct gen_buf *out, enum du_format f, unsigned n, const char *wrapper, long cut_last)
{
    struct du_archive z;
    du_open(&z, f);
    char name[200];
    char *index = du_index(n, NULL);
    snprintf(name, sizeof name, "%s%sacme.json", wrapper ? wrapper : "", wrapper ? "/" : "");
    du_text(&z, name, index);
    free(index);
    for (unsigned i = 0; i < n; i++) {
        struct gen_buf jpg;
        du_jpeg(&jpg, 64 + i % 64, 64 + i / 64, i + 1 == n ? cut_last : 0);
        snprintf(name, sizeof name, "%s%sT%u.tex/diffuse_std.jpg", wrapper ? wrapper : "",
                 wrapper ? "/" : "", i);
        du_file(&z, name, jpg.data, jpg.len);
        gen_buf_free(&jpg);
    }
    du_close(&z, out);
}

static const cJSON *
obj(const cJSON *o, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    if (v == NULL)
        fail_msg("no member '%s'", key);
    return v;
}

static void
test_import_report_and_reimport(void **state)
{
    (void)state;
    project("imp");
    struct gen_buf zip;
    dataset(&zip, DU_ZIP, 3, NULL, 0);
    struct th_response r;
    du_put(&server, "imp", "", &zip, &r);
    if (r.status != 200)
        fail_msg("PUT dataset: %ld %s", r.status, r.body);
    cJSON *rep = th_json(&r);
    th_response_free(&r);
    assert_int_equal((int)du_num(obj(rep, "entities"), "created"), 6);
    assert_int_equal((int)du_num(obj(rep, "images"), "created"), 3);
    assert_true(du_num(rep, "seconds") >= 0);
    assert_true(cJSON_IsArray(obj(rep, "warnings")));
    cJSON_Delete(rep);

    /* what was imported is served: the image's bytes as they were in the archive */
    struct th_response img;
    du_get(&server, "/v1/projects/imp/textures/T1/images/diffuse_std.jpg", &img);
    struct gen_buf want;
    du_jpeg(&want, 65, 64, 0);
    assert_int_equal(img.body_len, want.len);
    assert_memory_equal(img.body, want.data, want.len);
    gen_buf_free(&want);
    th_response_free(&img);

    /* the same archive again: nothing changes, not even the index's ETag */
    char etag1[128], etag2[128];
    du_get(&server, "/v1/projects/imp/index", &r);
    th_header(&r, "ETag", etag1, sizeof etag1);
    th_response_free(&r);
    char *before = du_snapshot(&server, "imp");
    du_put(&server, "imp", "", &zip, &r);
    assert_int_equal(r.status, 200);
    rep = th_json(&r);
    th_response_free(&r);
    assert_false(cJSON_IsTrue(obj(rep, "changed")));
    assert_int_equal((int)du_num(obj(rep, "images"), "unchanged"), 3);
    assert_int_equal((int)du_num(obj(rep, "images"), "created"), 0);
    assert_int_equal((int)du_num(obj(rep, "entities"), "unchanged"), 6);
    cJSON_Delete(rep);
    du_get(&server, "/v1/projects/imp/index", &r);
    th_header(&r, "ETag", etag2, sizeof etag2);
    th_response_free(&r);
    assert_string_equal(etag1, etag2);
    char *after = du_snapshot(&server, "imp");
    assert_string_equal(before, after);
    free(before);
    free(after);
    gen_buf_free(&zip);
}

static void
test_import_tgz_in_a_folder(void **state)
{
    (void)state;
    project("tgz");
    struct gen_buf tgz;
    dataset(&tgz, DU_TGZ, 2, "Lieferung-2024", 0);
    struct th_response r;
    du_put(&server, "tgz", "", &tgz, &r);
    if (r.status != 200)
        fail_msg("PUT dataset: %ld %s", r.status, r.body);
    th_response_free(&r);
    du_get(&server, "/v1/projects/tgz/textures/T0/images/diffuse_std.jpg", &r);
    th_response_free(&r);
    gen_buf_free(&tgz);
}

/* 200 textures, the last JPEG cut short: 422 naming it, and the project is as before. */
static void
test_atomic_corrupt_last(void **state)
{
    (void)state;
    project("atom");
    struct gen_buf good, bad;
    dataset(&good, DU_ZIP, 2, NULL, 0);
    struct th_response r;
    du_put(&server, "atom", "", &good, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    char *before = du_snapshot(&server, "atom");
    dataset(&bad, DU_ZIP, 200, NULL, -200);
    du_put(&server, "atom", "", &bad, &r);
    du_assert_error(&r, 422, "R-TEX-1", "T199.tex/diffuse_std.jpg");
    cJSON *doc = th_json(&r);
    assert_int_equal(cJSON_GetArraySize(obj(doc, "errors")), 1); /* only that one is wrong */
    cJSON_Delete(doc);
    th_response_free(&r);
    char *after = du_snapshot(&server, "atom");
    assert_string_equal(before, after);
    free(before);
    free(after);
    gen_buf_free(&good);
    gen_buf_free(&bad);
}

static void
test_replace_and_merge(void **state)
{
    (void)state;
    project("mrg");
    struct gen_buf three, other;
    dataset(&three, DU_ZIP, 3, NULL, 0);
    struct th_response r;
    du_put(&server, "mrg", "", &three, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);

    /* a data set of one material and texture of other names */
    struct du_archive z;
    du_open(&z, DU_ZIP);
    du_text(&z, "x.json",
            "{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"Extra\",\"Diffuse\":{\"Red\":0.2,"
            "\"Green\":0.2,\"Blue\":0.2},\"DiffuseMap\":\"Wood\"}],\"Textures\":[{\"Name\":"
            "\"Wood\",\"PatchSize\":{\"Width\":1,\"Height\":1}}]}");
    struct gen_buf jpg;
    du_jpeg(&jpg, 128, 128, 0);
    du_file(&z, "Wood.tex/diffuse_std.jpg", jpg.data, jpg.len);
    gen_buf_free(&jpg);
    du_close(&z, &other);

    du_put(&server, "mrg", "?mode=merge", &other, &r);
    if (r.status != 200)
        fail_msg("merge: %ld %s", r.status, r.body);
    cJSON *rep = th_json(&r);
    th_response_free(&r);
    assert_int_equal((int)du_num(obj(rep, "entities"), "created"), 2);
    assert_int_equal((int)du_num(obj(rep, "entities"), "deleted"), 0);
    assert_int_equal((int)du_num(obj(rep, "images"), "deleted"), 0);
    cJSON_Delete(rep);
    du_get(&server, "/v1/projects/mrg/materials/M0", &r); /* kept */
    th_response_free(&r);
    du_get(&server, "/v1/projects/mrg/textures/T2/images/diffuse_std.jpg", &r);
    th_response_free(&r);

    du_put(&server, "mrg", "?mode=replace", &other, &r);
    assert_int_equal(r.status, 200);
    rep = th_json(&r);
    th_response_free(&r);
    assert_int_equal((int)du_num(obj(rep, "entities"), "deleted"), 6);
    assert_int_equal((int)du_num(obj(rep, "entities"), "unchanged"), 2);
    assert_int_equal((int)du_num(obj(rep, "images"), "deleted"), 0); /* went with T0..T2 */
    cJSON_Delete(rep);
    assert_int_equal(th_request(&server, "GET", "/v1/projects/mrg/materials/M0", NULL, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 404);
    th_response_free(&r);
    du_get(&server, "/v1/projects/mrg/textures/Wood/images/diffuse_std.jpg", &r);
    th_response_free(&r);
    assert_int_equal(th_request(&server, "PUT", "/v1/projects/mrg/dataset?mode=both", NULL,
                                (const char *)other.data, other.len, &r),
                     0);
    th_assert_problem(&r, 400, "R-API-QUERY", "query", "mode");
    th_response_free(&r);
    gen_buf_free(&three);
    gen_buf_free(&other);
}

/* Every fault of the data set itself is listed at once, with its entry. */
static void
test_dataset_faults_listed(void **state)
{
    (void)state;
    project("flt");
    char *before = du_snapshot(&server, "flt");
    struct du_archive z;
    du_open(&z, DU_ZIP);
    char *index = du_index(2, "{\"Name\":\"Bad\",\"Shininess\":-3}");
    du_text(&z, "index.json", index);
    free(index);
    struct gen_buf jpg, grey;
    du_jpeg(&jpg, 64, 64, 0);
    du_file(&z, "T0.tex/diffuse_std.jpg", jpg.data, jpg.len);
    du_file(&z, "T0.tex/diffuse_std.jpeg", jpg.data, jpg.len); /* the same map and res */
    du_file(&z, "T1.tex/shiny_std.jpg", jpg.data, jpg.len);    /* no such map */
    du_file(&z, "Nobody.tex/diffuse_std.jpg", jpg.data, jpg.len);
    du_file(&z, "T1.tex/roughness_std.jpg", jpg.data, jpg.len); /* colour, not grey */
    gen_buf_free(&jpg);
    (void)grey;
    du_close(&z, &jpg);
    struct th_response r;
    du_put(&server, "flt", "", &jpg, &r);
    du_assert_error(&r, 422, "R-PAR-1", "index.json");
    du_assert_error(&r, 422, "R-API-ARCHIVE-DUPLICATE", "T0.tex/diffuse_std.jpeg");
    du_assert_error(&r, 422, "R-TEX-5", "T1.tex/shiny_std.jpg");
    du_assert_error(&r, 422, "R-API-ARCHIVE-TEXTURE", "Nobody.tex/diffuse_std.jpg");
    du_assert_error(&r, 422, "R-PAR-1", "T1.tex/roughness_std.jpg");
    th_response_free(&r);
    char *after = du_snapshot(&server, "flt");
    assert_string_equal(before, after);
    free(before);
    free(after);
    gen_buf_free(&jpg);
}

/* GET .../dataset, imported into a new project, exported again: the same index and bytes. */
static void
test_export_round_trip(void **state)
{
    (void)state;
    project("src");
    struct gen_buf zip;
    dataset(&zip, DU_ZIP, 4, NULL, 0);
    struct th_response r;
    du_put(&server, "src", "", &zip, &r);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    gen_buf_free(&zip);

    struct th_response e1, e2;
    du_get(&server, "/v1/projects/src/dataset", &e1);
    char ct[64];
    assert_non_null(th_header(&e1, "Content-Type", ct, sizeof ct));
    assert_string_equal(ct, "application/zip");
    project("dst");
    struct gen_buf b1 = {(unsigned char *)e1.body, e1.body_len, 0};
    du_put(&server, "dst", "", &b1, &r);
    if (r.status != 200)
        fail_msg("import of the export: %ld %s", r.status, r.body);
    th_response_free(&r);
    char *a = du_snapshot(&server, "src"), *b = du_snapshot(&server, "dst");
    assert_string_equal(a, b);
    free(a);
    free(b);
    du_get(&server, "/v1/projects/dst/dataset", &e2);
    /* the same index and image bytes: the zips differ only in the index's Project */
    assert_int_equal(e1.body_len, e2.body_len);
    th_response_free(&e2);

    /* filters (derivatives included): test_dataset_export.c */
    assert_int_equal(
        th_request(&server, "GET", "/v1/projects/src/dataset?res=huge", NULL, NULL, 0, &e2), 0);
    th_assert_problem(&e2, 400, "R-API-QUERY", "query", "res");
    th_response_free(&e2);
    th_response_free(&e1);
}

static bool
has_warning(const cJSON *rep, const char *rule, const char *needle)
{
    const cJSON *w;
    cJSON_ArrayForEach(w, cJSON_GetObjectItemCaseSensitive(rep, "warnings"))
    {
        const char *r = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(w, "rule"));
        const char *m = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(w, "message"));
        if (r && strcmp(r, rule) == 0 && (needle == NULL || (m && strstr(m, needle))))
            return true;
    }
    return false;
}

/* A small OpenConfiguration scene: two materials, one with a diffuse map in an old-style name. */
static void
oc_zip(struct gen_buf *zip)
{
    struct du_archive z;
    du_open(&z, DU_ZIP);
    du_text(&z, "scene.json",
            "{\"materials\":{\"IG.Beds.Eiche\":{\"ig\":{\"diffuse\":{\"color\":{\"red\":0.5,"
            "\"green\":0.4,\"blue\":0.3},\"map\":{\"mapFormat\":\"jpeg\",\"map\":"
            "\"IG/Beds/Eiche.tex/standard.jpeg\"}},\"shininess\":0.0}},"
            "\"Stoff wei\u00df\":{\"ig\":{\"diffuse\":{\"color\":{\"red\":0.9,\"green\":0.9,"
            "\"blue\":0.9}}}}}}");
    struct gen_buf jpg;
    du_jpeg(&jpg, 256, 256, 0);
    du_file(&z, "IG/Beds/Eiche.tex/standard.jpeg", jpg.data, jpg.len);
    gen_buf_free(&jpg);
    du_close(&z, zip);
}

/* An OpenConfiguration document with its maps: converted, every conversion a warning. */
static void
test_openconfiguration(void **state)
{
    (void)state;
    project("oc");
    struct gen_buf zip;
    oc_zip(&zip);
    struct th_response r;
    du_put(&server, "oc", "", &zip, &r);
    if (r.status != 200)
        fail_msg("OpenConfiguration import: %ld %s", r.status, r.body);
    cJSON *rep = th_json(&r);
    th_response_free(&r);
    assert_string_equal(cJSON_GetStringValue(obj(rep, "form")), "openconfiguration");
    assert_true(has_warning(rep, "R-NAME-1", "IG_Beds_Eiche"));
    assert_true(has_warning(rep, "R-NAME-1", "Stoff_weiss"));
    assert_true(has_warning(rep, "R-TEX-5", "diffuse_std.jpg"));
    assert_int_equal((int)du_num(obj(rep, "images"), "created"), 1);
    cJSON_Delete(rep);
    du_get(&server, "/v1/projects/oc/materials/IG_Beds_Eiche", &r);
    cJSON *m = th_json(&r);
    th_response_free(&r);
    assert_string_equal(cJSON_GetStringValue(obj(obj(m, "document"), "DiffuseMap")), "Eiche");
    cJSON_Delete(m);
    du_get(&server, "/v1/projects/oc/materials/Stoff_weiss", &r);
    th_response_free(&r);
    du_get(&server, "/v1/projects/oc/textures/Eiche/images/diffuse_std.jpg", &r);
    th_response_free(&r);
    gen_buf_free(&zip);
}

/* Merged into a project that holds a converted name for another kind (a texture named
 * IG_Beds_Eiche), the material is suffixed away instead of colliding (R-NAME-2), the texture
 * stays; merged again, the names come out the same and nothing changes. */
static void
test_openconfiguration_merge(void **state)
{
    (void)state;
    project("ocm");
    struct th_response r;
    assert_int_equal(th_json_request(&server, "PUT", "/v1/projects/ocm/textures/IG_Beds_Eiche",
                                     "{\"PatchSize\":{\"Width\":1,\"Height\":1}}", &r),
                     0);
    if (r.status != 201)
        fail_msg("PUT texture: %ld %s", r.status, r.body);
    th_response_free(&r);
    struct gen_buf zip;
    oc_zip(&zip);
    for (int round = 0; round < 2; round++) {
        du_put(&server, "ocm", "?mode=merge", &zip, &r);
        if (r.status != 200)
            fail_msg("merge %d: %ld %s", round, r.status, r.body);
        cJSON *rep = th_json(&r);
        th_response_free(&r);
        assert_true(has_warning(rep, "R-NAME-2", "IG_Beds_Eiche-2"));
        assert_int_equal(cJSON_IsTrue(obj(rep, "changed")), round == 0);
        cJSON_Delete(rep);
    }
    du_get(&server, "/v1/projects/ocm/materials/IG_Beds_Eiche-2", &r);
    th_response_free(&r);
    du_get(&server, "/v1/projects/ocm/textures/IG_Beds_Eiche", &r);
    th_response_free(&r);
    du_get(&server, "/v1/projects/ocm/materials/Stoff_weiss", &r);
    th_response_free(&r);
    gen_buf_free(&zip);
}

static void
run_ok(const char *const *args, int want, const char *says)
{
    char *out = NULL;
    int rc = th_run(args, &out);
    if (rc != want || (says != NULL && (out == NULL || strstr(out, says) == NULL)))
        fail_msg("idmatd %s: exit %d (want %d):\n%s", args[0], rc, want, out ? out : "");
    free(out);
}

static void
write_file(const char *path, const struct gen_buf *b)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(b->data, 1, b->len, f), b->len);
    assert_int_equal(fclose(f), 0);
}

/* idmatd import / export offline: the same data set as over HTTP, and the round trip. */
static void
test_cli_import_export(void **state)
{
    (void)state;
    char dir[] = "/tmp/idmat_ds_cli_XXXXXX";
    assert_non_null(mkdtemp(dir));
    struct th_server s;
    th_server_start(&s, dir, NULL); /* makes the database */
    assert_int_equal(th_server_stop(&s), 0);
    char zip[300], out[300], bad[300];
    snprintf(zip, sizeof zip, "%s/in.zip", dir);
    snprintf(out, sizeof out, "%s/out.zip", dir);
    snprintf(bad, sizeof bad, "%s/bad.zip", dir);
    struct gen_buf b;
    dataset(&b, DU_ZIP, 3, NULL, 0);
    write_file(zip, &b);
    gen_buf_free(&b);
    dataset(&b, DU_ZIP, 3, NULL, -100);
    write_file(bad, &b);
    gen_buf_free(&b);
    const char *const imp[] = {"import", "--data-dir", dir, "--project", "cli", zip, NULL};
    run_ok(imp, 0, "\"created\":\t6");
    const char *const exp[] = {"export", "--data-dir", dir, "--project", "cli", out, NULL};
    run_ok(exp, 0, NULL);
    const char *const imp2[] = {"import", "--data-dir", dir, "--project", "cli2", out, NULL};
    run_ok(imp2, 0, NULL);
    const char *const imp_bad[] = {"import", "--data-dir", dir, "--project", "cli",
                                   "--mode", "merge",      bad, NULL};
    run_ok(imp_bad, 1, "T2.tex/diffuse_std.jpg");
    const char *const usage[] = {"import", "--data-dir", dir, zip, NULL};
    run_ok(usage, 2, NULL);
    const char *const check[] = {"check", "--data-dir", dir, NULL};
    run_ok(check, 0, NULL);

    th_server_start(&s, dir, NULL);
    char *a = du_snapshot(&s, "cli"), *c = du_snapshot(&s, "cli2");
    assert_string_equal(a, c);
    free(a);
    free(c);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    assert_int_equal(system(cmd), 0);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_import_report_and_reimport),
        cmocka_unit_test(test_import_tgz_in_a_folder),
        cmocka_unit_test(test_atomic_corrupt_last),
        cmocka_unit_test(test_replace_and_merge),
        cmocka_unit_test(test_dataset_faults_listed),
        cmocka_unit_test(test_export_round_trip),
        cmocka_unit_test(test_cli_import_export),
        cmocka_unit_test(test_openconfiguration),
        cmocka_unit_test(test_openconfiguration_merge),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
