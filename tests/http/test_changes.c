/*
 * The change feed GET /v1/projects/{p}/changes?since= (incremental sync of a mirror): a mirror
 * replayed from the feed (index load, entity writes and deletes, image upload and delete, an
 * index replacement) equals GET .../index and the image listings; a sync lists only what
 * changed since; tombstones across kinds; the revision in project and index answers; paging
 * with a small limit; bad parameters (400), a `since` the server can no longer answer (410
 * after the gc pass, or `idmatd gc`, pruned tombstones with --tombstone-days 0, and one from
 * before the project was made again); private projects stay hidden.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>
#include <cmocka.h>

#include "fixtures.h"
#include "gen.h"
#include "harness.h"

static struct th_server server;

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    const char *projects[] = {"Mirror", "Since", "Bad"};
    for (size_t i = 0; i < sizeof projects / sizeof projects[0]; i++)
        tf_project(&server, projects[i]);
    return 0;
}

static const char first_index[] =
    "{\"Version\":\"1.2\","
    "\"Materials\":[{\"Name\":\"Oak\",\"Diffuse\":{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3},"
    "\"DiffuseMap\":\"OakTex\",\"Metamaterial\":\"Wood\"},"
    "{\"Name\":\"Steel\",\"Diffuse\":{\"Red\":0.7,\"Green\":0.7,\"Blue\":0.7}},"
    "{\"Name\":\"Felt\",\"Diffuse\":{\"Red\":0.2,\"Green\":0.2,\"Blue\":0.2}}],"
    "\"Metamaterials\":[{\"Name\":\"Wood\",\"Taxonomy\":{\"mat\":\"oak\"}}],"
    "\"Mappings\":[{\"Name\":\"Plank\",\"ScaleS\":2}],"
    "\"Textures\":[{\"Name\":\"OakTex\",\"Mapping\":\"Plank\"},{\"Name\":\"Spare\"}]}";

/* The same project later: Felt gone, Steel changed, Oak and the rest as they were, Glass new. */
static const char second_index[] =
    "{\"Version\":\"1.2\","
    "\"Materials\":[{\"Name\":\"Oak\",\"Diffuse\":{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3},"
    "\"DiffuseMap\":\"OakTex\",\"Metamaterial\":\"Wood\"},"
    "{\"Name\":\"Steel\",\"Diffuse\":{\"Red\":0.6,\"Green\":0.6,\"Blue\":0.6}},"
    "{\"Name\":\"Glass\",\"Diffuse\":{\"Red\":0.9,\"Green\":0.9,\"Blue\":0.9},\"Alpha\":0.3}],"
    "\"Metamaterials\":[{\"Name\":\"Wood\",\"Taxonomy\":{\"mat\":\"oak\"}}],"
    "\"Mappings\":[{\"Name\":\"Plank\",\"ScaleS\":2}],"
    "\"Textures\":[{\"Name\":\"OakTex\",\"Mapping\":\"Plank\"},{\"Name\":\"Spare\"}]}";

static const char *const array_of_kind[][2] = {{"material", "Materials"},
                                               {"metamaterial", "Metamaterials"},
                                               {"mapping", "Mappings"},
                                               {"texture", "Textures"}};

/* A mirror as dealer software keeps it: the documents by kind array and lower-case name, and
 * the image files as "texture/file" -> sha256. */
struct mirror {
    cJSON *docs;   /* {"Materials": {"oak": {...}}, ...} */
    cJSON *images; /* {"oaktex/diffuse_std.png": "<sha256>"} */
    long long revision;
};

static void
mirror_init(struct mirror *m)
{
    m->docs = cJSON_CreateObject();
    for (size_t k = 0; k < 4; k++)
        cJSON_AddObjectToObject(m->docs, array_of_kind[k][1]);
    m->images = cJSON_CreateObject();
    m->revision = 0;
}

static void
mirror_free(struct mirror *m)
{
    cJSON_Delete(m->docs);
    cJSON_Delete(m->images);
}

static char *
lower(const char *s)
{
    char *l = strdup(s);
    for (char *p = l; *p; p++)
        if (*p >= 'A' && *p <= 'Z')
            *p = (char)(*p - 'A' + 'a');
    return l;
}

static const char *
array_key(const char *kind)
{
    for (size_t k = 0; k < 4; k++)
        if (strcmp(kind, array_of_kind[k][0]) == 0)
            return array_of_kind[k][1];
    fail_msg("unknown kind %s", kind);
    return NULL;
}

/* The sha256 of file in the image listing of texture, NULL when it is not listed. */
static char *
listed_sha(const char *project, const char *texture, const char *file)
{
    char *path = tf_printf("/v1/projects/%s/textures/%s/images", project, texture);
    cJSON *list = tf_get_json(&server, path, NULL);
    char *sha = NULL;
    const cJSON *it;
    cJSON_ArrayForEach(it, tf_member(list, "items"))
    {
        if (strcmp(tf_str(it, "file"), file) == 0)
            sha = strdup(tf_str(it, "sha256"));
    }
    cJSON_Delete(list);
    free(path);
    return sha;
}

/* Applies the feed since m->revision to m, page by page (limit 2, so that paging is used):
 * fetches what was created or replaced, drops what was deleted. Returns the items applied. */
static int
mirror_sync(struct mirror *m, const char *project)
{
    char *path = tf_printf("/v1/projects/%s/changes?since=%lld&limit=2", project, m->revision);
    int n = 0;
    long long revision = -1, last_item_revision = 0;
    while (path != NULL) {
        cJSON *page = tf_get_json(&server, path, NULL);
        free(path);
        path = NULL;
        long long r = (long long)cJSON_GetNumberValue(tf_member(page, "revision"));
        if (revision < 0)
            revision = r;
        const cJSON *it;
        cJSON_ArrayForEach(it, tf_member(page, "items"))
        {
            n++;
            long long ir = (long long)cJSON_GetNumberValue(tf_member(it, "revision"));
            assert_true(ir > m->revision);
            assert_true(ir >= last_item_revision); /* revision order */
            last_item_revision = ir;
            const char *kind = tf_str(it, "kind"), *name = tf_str(it, "name");
            const char *op = tf_str(it, "op");
            const char *self = tf_str(tf_member(it, "links"), "self");
            bool gone = strcmp(op, "deleted") == 0;
            if (!gone)
                assert_true(strcmp(op, "created") == 0 || strcmp(op, "replaced") == 0);
            char *key = lower(name);
            if (strcmp(kind, "image") == 0) {
                const char *file = tf_str(it, "file");
                char *ikey = tf_printf("%s/%s", key, file);
                cJSON_DeleteItemFromObjectCaseSensitive(m->images, ikey);
                if (!gone) {
                    char *sha = listed_sha(project, name, file);
                    assert_non_null(sha);
                    cJSON_AddStringToObject(m->images, ikey, sha);
                    free(sha);
                }
                free(ikey);
            } else {
                cJSON *arr = cJSON_GetObjectItemCaseSensitive(m->docs, array_key(kind));
                cJSON_DeleteItemFromObjectCaseSensitive(arr, key);
                if (!gone) {
                    cJSON *env = tf_get_json(&server, self, NULL);
                    cJSON_AddItemToObject(arr, key,
                                          cJSON_Duplicate(tf_member(env, "document"), true));
                    cJSON_Delete(env);
                }
            }
            free(key);
        }
        const cJSON *next = tf_member(page, "next");
        if (cJSON_IsString(next))
            path = strdup(next->valuestring);
        cJSON_Delete(page);
    }
    m->revision = revision;
    return n;
}

/* Fails unless m holds exactly the project's index (its four arrays) and image files. */
static void
mirror_assert_equal(const struct mirror *m, const char *project)
{
    char *path = tf_printf("/v1/projects/%s/index", project);
    struct th_response r;
    tf_call(&server, "GET", path, NULL, NULL, 200, &r);
    char rev[32];
    assert_non_null(th_header(&r, "Idmat-Revision", rev, sizeof rev));
    assert_int_equal(atoll(rev), m->revision);
    cJSON *index = th_json(&r);
    th_response_free(&r);
    free(path);
    cJSON *want = cJSON_CreateObject(), *have = cJSON_CreateObject();
    cJSON *want_images = cJSON_CreateObject();
    for (size_t k = 0; k < 4; k++) {
        const char *key = array_of_kind[k][1];
        cJSON *arr = cJSON_GetObjectItemCaseSensitive(index, key);
        cJSON_AddItemToObject(want, key, cJSON_Duplicate(arr ? arr : cJSON_CreateArray(), true));
        cJSON *mine = cJSON_AddArrayToObject(have, key);
        const cJSON *d;
        cJSON_ArrayForEach(d, cJSON_GetObjectItemCaseSensitive(m->docs, key))
            cJSON_AddItemToArray(mine, cJSON_Duplicate(d, true));
    }
    const cJSON *tex;
    cJSON_ArrayForEach(tex, cJSON_GetObjectItemCaseSensitive(index, "Textures"))
    {
        const char *tname = tf_str(tex, "Name");
        char *lpath = tf_printf("/v1/projects/%s/textures/%s/images", project, tname);
        cJSON *list = tf_get_json(&server, lpath, NULL);
        const cJSON *it;
        cJSON_ArrayForEach(it, tf_member(list, "items"))
        {
            char *l = lower(tname);
            char *ikey = tf_printf("%s/%s", l, tf_str(it, "file"));
            cJSON_AddStringToObject(want_images, ikey, tf_str(it, "sha256"));
            free(ikey);
            free(l);
        }
        cJSON_Delete(list);
        free(lpath);
    }
    tf_index_sort(want);
    tf_index_sort(have);
    tf_assert_json_equal(want, have, "mirror against the index");
    tf_assert_json_equal(want_images, m->images, "mirror's images against the listings");
    cJSON_Delete(want);
    cJSON_Delete(have);
    cJSON_Delete(want_images);
    cJSON_Delete(index);
}

static void
upload_png(const char *project, const char *texture, const char *file)
{
    struct gen_buf b;
    struct gen_recipe rec = {
        .format = IMG_FORMAT_PNG, .w = 64, .h = 64, .ch = 3, .pattern = GEN_COLOUR};
    gen_make(&rec, &b, NULL);
    char *path = tf_printf("/v1/projects/%s/textures/%s/images/%s", project, texture, file);
    struct th_response r;
    assert_int_equal(th_request(&server, "PUT", path, NULL, (const char *)b.data, b.len, &r), 0);
    if (r.status != 201 && r.status != 200)
        fail_msg("PUT %s: %ld %s", path, r.status, r.body);
    th_response_free(&r);
    free(path);
    gen_buf_free(&b);
}

static long long
project_revision(const char *project)
{
    char *path = tf_printf("/v1/projects/%s", project);
    cJSON *p = tf_get_json(&server, path, NULL);
    long long rev = (long long)cJSON_GetNumberValue(tf_member(p, "revision"));
    char *changes = tf_printf("%s/changes", path);
    assert_string_equal(tf_str(tf_member(p, "links"), "changes"), changes);
    free(changes);
    cJSON_Delete(p);
    free(path);
    return rev;
}

static void
test_mirror_replay(void **state)
{
    (void)state;
    struct mirror m;
    mirror_init(&m);
    tf_put_index(&server, "Mirror", first_index, 200);
    upload_png("Mirror", "OakTex", "diffuse_std.png");
    assert_int_equal(mirror_sync(&m, "Mirror"), 7 + 1); /* seven entities, one image */
    mirror_assert_equal(&m, "Mirror");
    assert_int_equal(m.revision, project_revision("Mirror"));

    /* nothing changed: an empty sync */
    assert_int_equal(mirror_sync(&m, "Mirror"), 0);

    /* entity writes, a delete, an image replaced, added and deleted, an index replacement */
    tf_call(&server, "PATCH", "/v1/projects/Mirror/materials/oak", "{\"Alpha\":0.9}", NULL, 200,
            NULL);
    tf_call(&server, "PUT", "/v1/projects/Mirror/mappings/Tile", "{\"ScaleS\":4}", NULL, 201, NULL);
    tf_call(&server, "DELETE", "/v1/projects/Mirror/textures/Spare", NULL, NULL, 204, NULL);
    tf_call(&server, "PUT", "/v1/projects/Mirror/textures/Spare", "{}", NULL, 201, NULL);
    upload_png("Mirror", "Spare", "diffuse_low.png");
    upload_png("Mirror", "OakTex", "diffuse_std.png");
    upload_png("Mirror", "OakTex", "diffuse_low.png");
    tf_call(&server, "DELETE", "/v1/projects/Mirror/textures/OakTex/images/diffuse_low.png", NULL,
            NULL, 204, NULL);
    assert_true(mirror_sync(&m, "Mirror") > 0);
    mirror_assert_equal(&m, "Mirror");

    /* a replacement: Felt and Tile go, Steel changes, Glass comes, Oak is back as it was */
    tf_put_index(&server, "Mirror", second_index, 200);
    tf_call(&server, "DELETE", "/v1/projects/Mirror/textures/Spare/images/diffuse_low.png", NULL,
            NULL, 204, NULL);
    long long before = m.revision;
    int n = mirror_sync(&m, "Mirror");
    mirror_assert_equal(&m, "Mirror");
    /* Oak (changed back), Steel, Glass, Felt, Tile, the Spare image and Spare itself: the
     * untouched Wood, Plank and OakTex are not listed again */
    char *path = tf_printf("/v1/projects/Mirror/changes?since=%lld", before);
    cJSON *page = tf_get_json(&server, path, NULL);
    const cJSON *it;
    cJSON_ArrayForEach(it, tf_member(page, "items"))
    {
        const char *name = tf_str(it, "name");
        assert_true(strcmp(name, "Wood") != 0 && strcmp(name, "Plank") != 0 &&
                    (strcmp(name, "OakTex") != 0));
    }
    assert_int_equal(cJSON_GetArraySize(tf_member(page, "items")), n);
    cJSON_Delete(page);
    free(path);

    /* a mirror starting from nothing gets the same */
    struct mirror fresh;
    mirror_init(&fresh);
    mirror_sync(&fresh, "Mirror");
    mirror_assert_equal(&fresh, "Mirror");
    mirror_free(&fresh);
    mirror_free(&m);
}

/* What one write since a revision lists, tombstones of one kind next to a new entity of
 * another with the same name, and the ops. */
static void
test_changes_since(void **state)
{
    (void)state;
    long long r0 = project_revision("Since");
    tf_call(&server, "PUT", "/v1/projects/Since/materials/Oak",
            "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3}}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Since/materials/Oak",
            "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.3}}", NULL, 200, NULL);
    long long r1 = project_revision("Since");
    tf_call(&server, "DELETE", "/v1/projects/Since/materials/Oak", NULL, NULL, 204, NULL);
    tf_call(&server, "PUT", "/v1/projects/Since/textures/OAK", "{}", NULL, 201, NULL);
    long long r2 = project_revision("Since");

    char *path = tf_printf("/v1/projects/Since/changes?since=%lld", r0);
    cJSON *page = tf_get_json(&server, path, NULL);
    free(path);
    const cJSON *items = tf_member(page, "items");
    assert_int_equal(cJSON_GetArraySize(items), 2); /* one row per thing: its last change */
    const cJSON *a = cJSON_GetArrayItem(items, 0), *b = cJSON_GetArrayItem(items, 1);
    assert_string_equal(tf_str(a, "kind"), "material");
    assert_string_equal(tf_str(a, "name"), "Oak");
    assert_string_equal(tf_str(a, "op"), "deleted");
    assert_string_equal(tf_str(tf_member(a, "links"), "self"), "/v1/projects/Since/materials/Oak");
    assert_string_equal(tf_str(b, "kind"), "texture");
    assert_string_equal(tf_str(b, "name"), "OAK");
    assert_string_equal(tf_str(b, "op"), "created");
    assert_int_equal((long long)cJSON_GetNumberValue(tf_member(b, "revision")), r2);
    assert_int_equal((long long)cJSON_GetNumberValue(tf_member(page, "revision")), r2);
    assert_true(cJSON_IsNull(tf_member(page, "next")));
    cJSON_Delete(page);

    /* since the replacement: the tombstone and the texture, not the earlier writes */
    path = tf_printf("/v1/projects/Since/changes?since=%lld", r1);
    page = tf_get_json(&server, path, NULL);
    free(path);
    assert_int_equal(cJSON_GetArraySize(tf_member(page, "items")), 2);
    cJSON_Delete(page);
    path = tf_printf("/v1/projects/Since/changes?since=%lld", r2);
    page = tf_get_json(&server, path, NULL);
    free(path);
    assert_int_equal(cJSON_GetArraySize(tf_member(page, "items")), 0);
    cJSON_Delete(page);

    /* a replacement of the material with the same document does not change it */
    tf_call(&server, "PUT", "/v1/projects/Since/materials/Pine", "{\"Alpha\":1}", NULL, 201, NULL);
    long long r3 = project_revision("Since");
    tf_call(&server, "PATCH", "/v1/projects/Since", "{\"Title\":\"Pines\"}", NULL, 200, NULL);
    path = tf_printf("/v1/projects/Since/changes?since=%lld", r3);
    page = tf_get_json(&server, path, NULL);
    free(path);
    assert_int_equal(cJSON_GetArraySize(tf_member(page, "items")), 0);
    assert_true((long long)cJSON_GetNumberValue(tf_member(page, "revision")) > r3);
    cJSON_Delete(page);
}

static void
test_changes_refused(void **state)
{
    (void)state;
    tf_call(&server, "PUT", "/v1/projects/Bad/materials/A", "{\"Alpha\":1}", NULL, 201, NULL);
    static const struct {
        const char *query, *param;
    } bad[] = {
        {"since=-1", "since"},       {"since=abc", "since"},    {"since=", "since"},
        {"since=1.5", "since"},      {"limit=0", "limit"},      {"limit=1001", "limit"},
        {"cursor=%21%21", "cursor"}, {"cursor=YWJj", "cursor"}, /* "abc": not a position */
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char *path = tf_printf("/v1/projects/Bad/changes?%s", bad[i].query);
        struct th_response r;
        assert_int_equal(th_request(&server, "GET", path, NULL, NULL, 0, &r), 0);
        th_assert_problem(&r, 400, "R-API-QUERY", "query", bad[i].param);
        th_response_free(&r);
        free(path);
    }
    /* a revision the project never had: it was deleted and made again since */
    struct th_response r;
    assert_int_equal(
        th_request(&server, "GET", "/v1/projects/Bad/changes?since=999999", NULL, NULL, 0, &r), 0);
    th_assert_problem(&r, 410, "R-API-SINCE", "query", "since");
    th_response_free(&r);

    /* a private project is not there for anyone without a token for it */
    tf_call(&server, "POST", "/v1/projects", "{\"Name\":\"Hidden\",\"Visibility\":\"private\"}",
            NULL, 201, NULL);
    assert_int_equal(
        th_request_as(&server, NULL, "GET", "/v1/projects/Hidden/changes", NULL, NULL, 0, &r), 0);
    th_assert_problem(&r, 404, "R-API-NOT-FOUND", NULL, NULL);
    th_response_free(&r);
    assert_int_equal(
        th_request_as(&server, NULL, "GET", "/v1/projects/Bad/changes", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
}

/* With --tombstone-days 0 the gc pass (every second) prunes every tombstone: a sync from
 * before the deletion answers 410, one from after it and one from scratch still work. */
static void
test_pruned_since(void **state)
{
    (void)state;
    struct th_server s;
    const char *extra[] = {"--tombstone-days", "0", "--gc-interval", "1", NULL};
    th_server_start(&s, NULL, extra);
    struct th_response r;
    assert_int_equal(th_json_request(&s, "POST", "/v1/projects", "{\"Name\":\"Old\"}", &r), 0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    assert_int_equal(
        th_json_request(&s, "PUT", "/v1/projects/Old/materials/Keep", "{\"Alpha\":1}", &r), 0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    assert_int_equal(
        th_json_request(&s, "PUT", "/v1/projects/Old/materials/Gone", "{\"Alpha\":1}", &r), 0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    assert_int_equal(th_request(&s, "DELETE", "/v1/projects/Old/materials/Gone", NULL, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 204);
    th_response_free(&r);
    assert_true(th_log_wait(&s, "pruned 1 tombstones", NULL, 30000));

    assert_int_equal(th_request(&s, "GET", "/v1/projects/Old/changes?since=2", NULL, NULL, 0, &r),
                     0);
    th_assert_problem(&r, 410, "R-API-SINCE", "query", "since");
    th_response_free(&r);
    /* from scratch: the project as it is, without the pruned tombstone */
    assert_int_equal(th_request(&s, "GET", "/v1/projects/Old/changes", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    cJSON *page = th_json(&r);
    th_response_free(&r);
    const cJSON *items = tf_member(page, "items");
    assert_int_equal(cJSON_GetArraySize(items), 1);
    assert_string_equal(tf_str(cJSON_GetArrayItem(items, 0), "name"), "Keep");
    char *path = tf_printf("/v1/projects/Old/changes?since=%lld",
                           (long long)cJSON_GetNumberValue(tf_member(page, "revision")));
    cJSON_Delete(page);
    assert_int_equal(th_request(&s, "GET", path, NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    free(path);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

/* `idmatd gc --tombstone-days 0` on a stopped server's data prunes the same way. */
static void
test_pruned_by_cli(void **state)
{
    (void)state;
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    struct th_response r;
    assert_int_equal(th_json_request(&s, "POST", "/v1/projects", "{\"Name\":\"Cron\"}", &r), 0);
    th_response_free(&r);
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/Cron/textures/T", "{}", &r), 0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    assert_int_equal(th_request(&s, "DELETE", "/v1/projects/Cron/textures/T", NULL, NULL, 0, &r),
                     0);
    assert_int_equal(r.status, 204);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&s), 0);

    char dir[256];
    snprintf(dir, sizeof dir, "%s", s.data_dir);
    const char *keep[] = {"gc", "--data-dir", dir, NULL};
    char *out = NULL;
    assert_int_equal(th_run(keep, &out), 0);
    assert_non_null(strstr(out, "pruned 0 tombstones older than 90 days"));
    free(out);
    const char *prune[] = {"gc", "--data-dir", dir, "--tombstone-days", "0", NULL};
    assert_int_equal(th_run(prune, &out), 0);
    assert_non_null(strstr(out, "pruned 1 tombstones older than 0 days"));
    free(out);

    unlink(s.log_path);
    th_server_start(&s, dir, NULL);
    assert_int_equal(th_request(&s, "GET", "/v1/projects/Cron/changes?since=1", NULL, NULL, 0, &r),
                     0);
    th_assert_problem(&r, 410, "R-API-SINCE", "query", "since");
    th_response_free(&r);
    assert_int_equal(th_server_stop(&s), 0);
    s.own_dir = true;
    th_server_cleanup(&s);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mirror_replay),   cmocka_unit_test(test_changes_since),
        cmocka_unit_test(test_changes_refused), cmocka_unit_test(test_pruned_since),
        cmocka_unit_test(test_pruned_by_cli),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
