/*
 * Search across projects, GET /v1/materials: each filter (q on name and project words, whole
 * or prefix, class, mat, coa, the taxonomy ranges with the class defaults, profile,
 * has_map, project), what a hit says (project, profile, resolved taxonomy, a thumbnail URL
 * that answers), who sees what (anonymous: public projects only; a project's token also that
 * one; admin all), pages that stay stable while materials are added, the index kept current
 * by every kind of write (material PATCH and DELETE, metamaterial PATCH, index PUT, project
 * visibility and title), materials without search facts (a database from before the index)
 * indexed when a server opens it, and a 400 naming the parameter for each bad value.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "fixtures.h"
#include "gen.h"
#include "harness.h"

static struct th_server server;
static char secret_token[128], other_token[128];

static const char timber_index[] =
    "{\"Version\":\"1.2\","
    "\"Materials\":["
    "{\"Name\":\"OakNatural\",\"Diffuse\":{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3},"
    "\"DiffuseMap\":\"OakTex\",\"NormalMap\":\"OakTex\",\"Metamaterial\":\"WoodMeta\"},"
    "{\"Name\":\"OakDark_02\",\"Diffuse\":{\"Red\":0.3,\"Green\":0.2,\"Blue\":0.1},"
    "\"DiffuseMap\":\"OakTex\",\"Metamaterial\":\"PlainWood\"},"
    "{\"Name\":\"Leather1\",\"Diffuse\":{\"Red\":0.4,\"Green\":0.2,\"Blue\":0.1},"
    "\"Metamaterial\":\"LeatherMeta\"},"
    "{\"Name\":\"Plain\",\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5}}],"
    "\"Metamaterials\":["
    "{\"Name\":\"WoodMeta\",\"Taxonomy\":{\"mat\":\"oak\",\"coa\":\"oi\",\"rou\":0.3}},"
    "{\"Name\":\"PlainWood\",\"Taxonomy\":{\"mat\":\"oak\"}},"
    "{\"Name\":\"LeatherMeta\",\"Taxonomy\":{\"mat\":\"leath\",\"fre\":1.5}}],"
    "\"Textures\":[{\"Name\":\"OakTex\"}]}";

static const char metals_index[] =
    "{\"Version\":\"1.2\","
    "\"Materials\":["
    "{\"Name\":\"Steel\",\"Diffuse\":{\"Red\":0.6,\"Green\":0.6,\"Blue\":0.6},"
    "\"RoughnessMap\":\"Grey\",\"Metamaterial\":\"SteelMeta\"},"
    "{\"Name\":\"BrushedAlu\",\"Diffuse\":{\"Red\":0.8,\"Green\":0.8,\"Blue\":0.8},"
    "\"Metamaterial\":\"AluMeta\"}],"
    "\"Metamaterials\":["
    "{\"Name\":\"SteelMeta\",\"Taxonomy\":{\"mat\":\"iron\",\"coa\":\"pc\",\"rou\":0.8}},"
    "{\"Name\":\"AluMeta\",\"Taxonomy\":{\"mat\":\"alu\"}}],"
    "\"Textures\":[{\"Name\":\"Grey\"}]}";

static const char secret_index[] =
    "{\"Version\":\"1.2\","
    "\"Materials\":[{\"Name\":\"SecretOak\",\"Metamaterial\":\"W\"}],"
    "\"Metamaterials\":[{\"Name\":\"W\",\"Taxonomy\":{\"mat\":\"oak\"}}]}";

static void
make_token(const char *body, char out[128])
{
    struct th_response r;
    tf_call(&server, "POST", "/v1/tokens", body, NULL, 201, &r);
    cJSON *doc = th_json(&r);
    snprintf(out, 128, "%s", tf_str(doc, "token"));
    cJSON_Delete(doc);
    th_response_free(&r);
}

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    tf_call(&server, "POST", "/v1/projects", "{\"Name\":\"Timber\",\"Title\":\"Fine Woods\"}", NULL,
            201, NULL);
    tf_project(&server, "Metals");
    tf_call(&server, "POST", "/v1/projects", "{\"Name\":\"Secret\",\"Visibility\":\"private\"}",
            NULL, 201, NULL);
    tf_project(&server, "Other");
    tf_put_index(&server, "Timber", timber_index, 200);
    tf_put_index(&server, "Metals", metals_index, 200);
    tf_put_index(&server, "Secret", secret_index, 200);
    make_token("{\"scope\":\"read\",\"project\":\"Secret\"}", secret_token);
    make_token("{\"scope\":\"read\",\"project\":\"Other\"}", other_token);
    return 0;
}

/* The hits of GET /v1/materials?query as the caller token (NULL: anonymous, "admin": the
 * server's admin), every page followed (limit 2), as "Project/Name" joined by spaces in the
 * answer's order. Caller frees. */
static char *
hits_as(const char *token, const char *query)
{
    char *path = tf_printf("/v1/materials?limit=2%s%s", query[0] ? "&" : "", query);
    char *out = calloc(1, 4096);
    while (path != NULL) {
        struct th_response r;
        int rc = strcmp(token ? token : "", "admin") == 0
                     ? th_request(&server, "GET", path, NULL, NULL, 0, &r)
                     : th_request_as(&server, token, "GET", path, NULL, NULL, 0, &r);
        assert_int_equal(rc, 0);
        if (r.status != 200)
            fail_msg("GET %s: %ld %s", path, r.status, r.body);
        cJSON *page = th_json(&r);
        th_response_free(&r);
        free(path);
        path = NULL;
        const cJSON *it;
        cJSON_ArrayForEach(it, tf_member(page, "items"))
        {
            size_t len = strlen(out);
            snprintf(out + len, 4096 - len, "%s%s/%s", len ? " " : "", tf_str(it, "project"),
                     tf_str(it, "name"));
        }
        const cJSON *next = tf_member(page, "next");
        if (cJSON_IsString(next))
            path = strdup(next->valuestring);
        cJSON_Delete(page);
    }
    return out;
}

static void
expect_hits(const char *token, const char *query, const char *want)
{
    char *got = hits_as(token, query);
    if (strcmp(got, want) != 0)
        fail_msg("?%s as %s: got [%s], want [%s]", query, token ? token : "anonymous", got, want);
    free(got);
}

/* Materials come in the order they were first stored: Timber's (in the order of its index),
 * then Metals', then Secret's. */
static void
test_filters(void **state)
{
    (void)state;
    static const struct {
        const char *query, *want;
    } cases[] = {
        {"q=oak", "Timber/OakNatural Timber/OakDark_02"},
        {"q=natural", "Timber/OakNatural"},    /* a camelCase part */
        {"q=nat*", "Timber/OakNatural"},       /* a prefix */
        {"q=natu*", "Timber/OakNatural"},      /* a longer one */
        {"q=nat", ""},                         /* whole words otherwise */
        {"q=oak%20dark", "Timber/OakDark_02"}, /* every word */
        {"q=OAK_02", "Timber/OakDark_02"},     /* any case, '_' separates */
        {"q=woods", "Timber/OakNatural Timber/OakDark_02 Timber/Leather1 Timber/Plain"},
        {"q=metals%20alu", "Metals/BrushedAlu"}, /* a project word and a name word */
        {"q=zebra", ""},
        {"q=fine%E2%80%93woods",
         "Timber/OakNatural Timber/OakDark_02 Timber/Leather1 Timber/Plain"},
        {"class=wood", "Timber/OakNatural Timber/OakDark_02"},
        {"class=cover", "Timber/Leather1"},
        {"class=metal", "Metals/Steel Metals/BrushedAlu"},
        {"mat=iron", "Metals/Steel"},
        {"coa=oi", "Timber/OakNatural"},
        {"coa=pc&class=metal", "Metals/Steel"},
        {"rou_max=0.4", "Timber/OakNatural"},
        /* the class defaults count: rou 0.5 for wood, cover and metal without one */
        {"rou_min=0.5&rou_max=0.5", "Timber/OakDark_02 Timber/Leather1 Metals/BrushedAlu"},
        {"fre_min=1.2", "Timber/Leather1"},
        {"fre_max=1", ""},
        {"con_min=0.5&class=metal", ""}, /* con is no property of metal */
        {"profile=pbr", "Timber/OakNatural Metals/Steel"},
        {"profile=phong&class=wood", "Timber/OakDark_02"},
        {"has_map=normals", "Timber/OakNatural"},
        {"has_map=diffuse", "Timber/OakNatural Timber/OakDark_02"},
        {"has_map=diffuse,normals", "Timber/OakNatural"},
        {"has_map=roughness", "Metals/Steel"},
        {"project=metals", "Metals/Steel Metals/BrushedAlu"},
        {"project=Secret", ""}, /* not for an anonymous caller, as one that does not exist */
        {"project=Nowhere", ""},
        {"q=oak&class=wood&project=Timber&has_map=normals", "Timber/OakNatural"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        expect_hits(NULL, cases[i].query, cases[i].want);
}

static void
test_visibility(void **state)
{
    (void)state;
    expect_hits(NULL, "mat=oak", "Timber/OakNatural Timber/OakDark_02");
    expect_hits(secret_token, "mat=oak", "Timber/OakNatural Timber/OakDark_02 Secret/SecretOak");
    expect_hits(other_token, "mat=oak", "Timber/OakNatural Timber/OakDark_02");
    expect_hits("admin", "mat=oak", "Timber/OakNatural Timber/OakDark_02 Secret/SecretOak");
    expect_hits(secret_token, "project=Secret", "Secret/SecretOak");
    expect_hits(other_token, "project=Secret", "");
}

static void
test_hit(void **state)
{
    (void)state;
    /* the thumbnail is the diffuse_low derivative of the DiffuseMap texture: it answers */
    struct gen_buf b;
    struct gen_recipe rec = {
        .format = IMG_FORMAT_PNG, .w = 64, .h = 64, .ch = 3, .pattern = GEN_COLOUR};
    gen_make(&rec, &b, NULL);
    struct th_response r;
    assert_int_equal(th_request(&server, "PUT",
                                "/v1/projects/Timber/textures/OakTex/images/"
                                "diffuse_std.png",
                                NULL, (const char *)b.data, b.len, &r),
                     0);
    assert_true(r.status == 201 || r.status == 200);
    th_response_free(&r);
    gen_buf_free(&b);

    cJSON *page = tf_get_json(&server, "/v1/materials?q=natural", NULL);
    const cJSON *hit = cJSON_GetArrayItem(tf_member(page, "items"), 0);
    assert_non_null(hit);
    assert_string_equal(tf_str(hit, "project"), "Timber");
    assert_string_equal(tf_str(hit, "name"), "OakNatural");
    assert_string_equal(tf_str(hit, "profile"), "pbr");
    assert_string_equal(tf_str(hit, "class"), "wood");
    cJSON *want = cJSON_Parse("{\"mat\":\"oak\",\"coa\":\"oi\",\"rou\":0.3,\"bri\":0.5,"
                              "\"con\":0.5}");
    tf_assert_json_equal(want, tf_member(hit, "taxonomy"), "resolved taxonomy");
    cJSON_Delete(want);
    want = cJSON_Parse("[\"diffuse\",\"normals\"]");
    tf_assert_json_equal(want, tf_member(hit, "maps"), "maps");
    cJSON_Delete(want);
    const cJSON *links = tf_member(hit, "links");
    assert_string_equal(tf_str(links, "self"), "/v1/projects/Timber/materials/OakNatural");
    const char *thumb = tf_str(links, "thumbnail");
    assert_string_equal(thumb, "/v1/projects/Timber/textures/OakTex/images/diffuse_low");
    tf_call(&server, "GET", thumb, NULL, NULL, 200, NULL);
    tf_call(&server, "GET", tf_str(links, "self"), NULL, NULL, 200, NULL);
    cJSON_Delete(page);

    /* no taxonomy, no DiffuseMap: neither class nor thumbnail */
    page = tf_get_json(&server, "/v1/materials?q=plain", NULL);
    hit = cJSON_GetArrayItem(tf_member(page, "items"), 0);
    assert_string_equal(tf_str(hit, "name"), "Plain");
    assert_null(cJSON_GetObjectItemCaseSensitive(hit, "class"));
    assert_null(cJSON_GetObjectItemCaseSensitive(hit, "taxonomy"));
    assert_null(cJSON_GetObjectItemCaseSensitive(tf_member(hit, "links"), "thumbnail"));
    assert_string_equal(tf_str(hit, "profile"), "phong");
    cJSON_Delete(page);
}

/* A page's next link continues after its last hit: materials stored meanwhile come at the
 * end, none is repeated or skipped. */
static void
test_pages_stable(void **state)
{
    (void)state;
    tf_project(&server, "Paged");
    for (int i = 0; i < 7; i++) {
        char *path = tf_printf("/v1/projects/Paged/materials/Pg%d", i);
        tf_call(&server, "PUT", path, "{\"Alpha\":1}", NULL, 201, NULL);
        free(path);
    }
    cJSON *page = tf_get_json(&server, "/v1/materials?project=Paged&limit=3", NULL);
    char names[256] = "";
    const cJSON *it;
    cJSON_ArrayForEach(it, tf_member(page, "items")) strcat(strcat(names, tf_str(it, "name")), " ");
    char *next = strdup(tf_str(page, "next"));
    cJSON_Delete(page);
    /* written between the pages: one that sorts first by name, and a replaced one */
    tf_call(&server, "PUT", "/v1/projects/Paged/materials/Aa", "{\"Alpha\":1}", NULL, 201, NULL);
    tf_call(&server, "PUT", "/v1/projects/Paged/materials/Pg1", "{\"Alpha\":0.5}", NULL, 200, NULL);
    while (next != NULL) {
        page = tf_get_json(&server, next, NULL);
        free(next);
        next = NULL;
        cJSON_ArrayForEach(it, tf_member(page, "items"))
            strcat(strcat(names, tf_str(it, "name")), " ");
        if (cJSON_IsString(tf_member(page, "next")))
            next = strdup(tf_str(page, "next"));
        cJSON_Delete(page);
    }
    assert_string_equal(names, "Pg0 Pg1 Pg2 Pg3 Pg4 Pg5 Pg6 Aa ");
}

/* Every write that changes what a search finds changes it at once. */
static void
test_index_follows_writes(void **state)
{
    (void)state;
    tf_call(&server, "POST", "/v1/projects", "{\"Name\":\"Live\"}", NULL, 201, NULL);
    tf_put_index(&server, "Live", timber_index, 200);
    expect_hits(NULL, "project=Live&rou_max=0.4", "Live/OakNatural");
    /* the metamaterial's taxonomy is its materials' */
    tf_call(&server, "PATCH", "/v1/projects/Live/metamaterials/WoodMeta",
            "{\"Taxonomy\":{\"mat\":\"pine\",\"rou\":0.9}}", NULL, 200, NULL);
    expect_hits(NULL, "project=Live&rou_max=0.4", "");
    expect_hits(NULL, "project=Live&mat=pine&rou_min=0.9", "Live/OakNatural");
    /* the material's own members */
    tf_call(&server, "PATCH", "/v1/projects/Live/materials/OakNatural", "{\"NormalMap\":null}",
            NULL, 200, NULL);
    expect_hits(NULL, "project=Live&has_map=normals", "");
    expect_hits(NULL, "project=Live&profile=pbr", "");
    tf_call(&server, "PUT", "/v1/projects/Live/materials/OakNatural",
            "{\"Metamaterial\":\"LeatherMeta\"}", NULL, 200, NULL);
    expect_hits(NULL, "project=Live&class=cover", "Live/OakNatural Live/Leather1");
    tf_call(&server, "DELETE", "/v1/projects/Live/materials/Plain", NULL, NULL, 204, NULL);
    expect_hits(NULL, "project=Live&q=plain", "");
    /* the title is searched; the visibility decides who sees it */
    tf_call(&server, "PATCH", "/v1/projects/Live", "{\"Title\":\"Summer Collection\"}", NULL, 200,
            NULL);
    expect_hits(NULL, "q=summer%20leather", "Live/Leather1");
    expect_hits(NULL, "q=woods&project=Live", "");
    tf_call(&server, "PATCH", "/v1/projects/Live", "{\"Visibility\":\"private\"}", NULL, 200, NULL);
    expect_hits(NULL, "q=summer", "");
    expect_hits("admin", "q=summer", "Live/OakNatural Live/OakDark_02 Live/Leather1");
    tf_call(&server, "PATCH", "/v1/projects/Live", "{\"Visibility\":\"public\"}", NULL, 200, NULL);
    /* an index replacement: what goes is gone, what stays is found by its new facts */
    tf_put_index(&server, "Live", metals_index, 200);
    expect_hits(NULL, "project=Live", "Live/Steel Live/BrushedAlu");
    expect_hits(NULL, "q=summer%20steel", "Live/Steel");
    tf_call(&server, "DELETE", "/v1/projects/Live", NULL, NULL, 204, NULL);
    expect_hits(NULL, "q=summer", "");
}

static void
test_refused(void **state)
{
    (void)state;
    static const struct {
        const char *query, *param;
    } bad[] = {
        {"q=", "q"},
        {"q=%22oak", "q"},
        {"q=*oak", "q"},
        {"q=%FF", "q"}, /* not UTF-8 */
        {"q=oa*k", "q"},
        {"q=a%20b%20c%20d%20e%20f%20g%20h%20i", "q"},
        {"class=stone", "class"},
        {"mat=wood", "mat"},
        {"coa=xx", "coa"},
        {"profile=gouraud", "profile"},
        {"has_map=bump", "has_map"},
        {"has_map=,", "has_map"},
        {"rou_min=low", "rou_min"},
        {"bri_max=1e999", "bri_max"},
        {"ref_min=", "ref_min"},
        {"con_min=0.8&con_max=0.2", "con_max"},
        {"project=no.such", "project"},
        {"limit=0", "limit"},
        {"cursor=%21", "cursor"},
        {"cursor=YWJj", "cursor"}, /* "abc": not a position */
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char *path = tf_printf("/v1/materials?%s", bad[i].query);
        struct th_response r;
        assert_int_equal(th_request_as(&server, NULL, "GET", path, NULL, NULL, 0, &r), 0);
        th_assert_problem(&r, 400, "R-API-QUERY", "query", bad[i].param);
        th_response_free(&r);
        free(path);
    }
}

/* A database whose materials have no search facts (written before 0006, or by a process
 * without the facts function) is indexed when the server opens it. */
static void
test_indexed_on_open(void **state)
{
    (void)state;
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    struct th_response r;
    assert_int_equal(th_json_request(&s, "POST", "/v1/projects", "{\"Name\":\"Old\"}", &r), 0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    assert_int_equal(th_json_request(&s, "PUT", "/v1/projects/Old/index", metals_index, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&s), 0);

    static const char forget[] = "DELETE FROM material_facts; DELETE FROM material_words";
    th_store_exec(s.data_dir, forget, forget);

    char dir[256];
    snprintf(dir, sizeof dir, "%s", s.data_dir);
    unlink(s.log_path);
    th_server_start(&s, dir, NULL);
    assert_int_equal(
        th_request_as(&s, NULL, "GET", "/v1/materials?class=metal&q=steel", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    cJSON *page = th_json(&r);
    th_response_free(&r);
    assert_int_equal(cJSON_GetArraySize(tf_member(page, "items")), 1);
    assert_string_equal(tf_str(cJSON_GetArrayItem(tf_member(page, "items"), 0), "name"), "Steel");
    cJSON_Delete(page);
    assert_int_equal(th_server_stop(&s), 0);
    s.own_dir = true;
    th_server_cleanup(&s);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_filters),
        cmocka_unit_test(test_visibility),
        cmocka_unit_test(test_hit),
        cmocka_unit_test(test_pages_stable),
        cmocka_unit_test(test_index_follows_writes),
        cmocka_unit_test(test_refused),
        cmocka_unit_test(test_indexed_on_open),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
