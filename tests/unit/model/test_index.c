/*
 * idm_index: the index document (R-IDX-1), case-insensitive uniqueness across kinds
 * (R-NAME-2), closure of every reference kind (R-ENT-2), scale, and building.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "model_test.h"
#include "idm_index.h"

#define D "'Diffuse': {'Red': 0.5, 'Green': 0.5, 'Blue': 0.5}"
#define V "'Version': '1.2'"
/* One entity of each kind, all references closed. */
#define TEXTURES "'Textures': [{'Name': 'OakTex', 'Mapping': 'Brick'}]"
#define MAPPINGS "'Mappings': [{'Name': 'Brick', 'ScaleS': 2}, {'Name': 'Big', 'ScaleS': 8}]"
#define METAS "'Metamaterials': [{'Name': 'Wood', 'NormalMap': 'OakTex', 'DeltaMapping': 'Big'}]"

struct icase {
    const char *json; /* ' for " */
    const char *rule; /* NULL: no issue at all */
    const char *pointer;
};

static const struct icase cases[] = {
    {"{" V "}", NULL, NULL},
    {"{" V ", 'Project': 'Demo_2024', 'Extensions': {'ig': {}}, 'Materials': [], "
     "'Metamaterials': [], 'Mappings': [], 'Textures': []}",
     NULL, NULL},
    {"{" V ", 'Materials': [{'Name': 'Oak', " D ", 'DiffuseMap': 'OakTex', 'Mapping': 'Brick', "
     "'Metamaterial': 'Wood'}], " TEXTURES ", " MAPPINGS ", " METAS "}",
     NULL, NULL},
    /* R-IDX-1: the document's shape */
    {"{}", "R-IDX-1", "/Version"},
    {"{'Version': '1.1'}", "R-IDX-1", "/Version"},
    {"{'Version': 1.2}", "R-IDX-1", "/Version"},
    {"{" V ", 'Version': '1.2'}", "R-IDX-1", "/Version"},
    {"{" V ", 'Foo': []}", "R-IDX-1", "/Foo"},
    {"{" V ", 'materials': []}", "R-IDX-1", "/materials"},
    {"{" V ", 'Project': 'Mein Projekt'}", "R-NAME-1", "/Project"},
    {"{" V ", 'Project': 3}", "R-IDX-1", "/Project"},
    {"{" V ", 'Extensions': 3}", "R-IDX-1", "/Extensions"},
    {"{" V ", 'Materials': {}}", "R-IDX-1", "/Materials"},
    {"{" V ", 'Textures': [3]}", "R-IDX-1", "/Textures/0"},
    {"{" V ", 'Materials': [{" D "}]}", "R-IDX-1", "/Materials/0/Name"},
    {"{" V ", 'Materials': [{'Name': 'A', " D "}, {'Name': 'B', " D ", 'Shininess': 0.5}]}",
     "R-PAR-1", "/Materials/1/Shininess"},
    {"[]", "R-IDX-1", ""},
    /* R-NAME-2: case-insensitive, across kinds, reported at the later one */
    {"{" V ", 'Materials': [{'Name': 'Oak', " D "}], 'Textures': [{'Name': 'oak'}]}", "R-NAME-2",
     "/Textures/0/Name"},
    {"{" V ", 'Textures': [{'Name': 'oak'}], 'Materials': [{'Name': 'Oak', " D "}]}", "R-NAME-2",
     "/Materials/0/Name"},
    {"{" V ", 'Mappings': [{'Name': 'X'}, {'Name': 'Y'}, {'Name': 'x'}]}", "R-NAME-2",
     "/Mappings/2/Name"},
    {"{" V ", 'Mappings': [{'Name': 'Dup'}], 'Metamaterials': [{'Name': 'DUP'}]}", "R-NAME-2",
     "/Metamaterials/0/Name"},
    {"{" V ", 'Mappings': [{'Name': 'Oak-1'}], 'Metamaterials': [{'Name': 'Oak_1'}]}", NULL, NULL},
    /* R-ENT-2: each reference kind, dangling and of the wrong kind; case-tolerant */
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'DiffuseMap': 'oaktex'}], " TEXTURES ", " MAPPINGS
     "}",
     NULL, NULL},
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'DiffuseMap': 'Pine'}], " TEXTURES ", " MAPPINGS
     "}",
     "R-ENT-2", "/Materials/0/DiffuseMap"},
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'RoughnessDeltaMap': 'Brick'}], " MAPPINGS "}",
     "R-ENT-2", "/Materials/0/RoughnessDeltaMap"},
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Mapping': 'BRICK'}], " MAPPINGS "}", NULL, NULL},
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Mapping': 'Tile'}], " MAPPINGS "}", "R-ENT-2",
     "/Materials/0/Mapping"},
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Mapping': 'OakTex'}], " TEXTURES ", " MAPPINGS
     "}",
     "R-ENT-2", "/Materials/0/Mapping"},
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Mapping': {'ScaleS': 3}}]}", NULL, NULL},
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Metamaterial': 'wood'}], " TEXTURES ", " MAPPINGS
     ", " METAS "}",
     NULL, NULL},
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Metamaterial': 'Wood'}]}", "R-ENT-2",
     "/Materials/0/Metamaterial"},
    {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Metamaterial': 'M'}]}", "R-ENT-2",
     "/Materials/0/Metamaterial"},
    {"{" V ", 'Metamaterials': [{'Name': 'W', 'SheenMap': 'OakTex'}], " TEXTURES ", " MAPPINGS "}",
     NULL, NULL},
    {"{" V ", 'Metamaterials': [{'Name': 'W', 'DiffuseMap': 'Seam'}]}", "R-ENT-2",
     "/Metamaterials/0/DiffuseMap"},
    {"{" V ", 'Metamaterials': [{'Name': 'W', 'NormalMap': 'Big'}], " MAPPINGS "}", "R-ENT-2",
     "/Metamaterials/0/NormalMap"},
    {"{" V ", 'Metamaterials': [{'Name': 'W', 'SheenMapping': 'Big'}], " MAPPINGS "}", NULL, NULL},
    {"{" V ", 'Metamaterials': [{'Name': 'W', 'SheenMapping': 'Huge'}], " MAPPINGS "}", "R-ENT-2",
     "/Metamaterials/0/SheenMapping"},
    {"{" V ", 'Metamaterials': [{'Name': 'W', 'DeltaMapping': 'W'}]}", "R-ENT-2",
     "/Metamaterials/0/DeltaMapping"},
    {"{" V ", 'Textures': [{'Name': 'T', 'Mapping': 'Gone'}]}", "R-ENT-2", "/Textures/0/Mapping"},
    {"{" V ", 'Textures': [{'Name': 'T', 'Mapping': 'T'}]}", "R-ENT-2", "/Textures/0/Mapping"},
};

static void
test_index_table(void **state)
{
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cJSON *doc = parse_q(cases[i].json);
        struct idm_report r;
        idm_report_init(&r, 0);
        enum idm_result res = idm_index_validate(doc, &r);
        char what[700];
        snprintf(what, sizeof what, "#%zu %s", i, cases[i].json);
        expect_single(&r, what, IDM_ERROR, cases[i].rule, cases[i].pointer);
        if (res != (cases[i].rule ? IDM_INVALID : IDM_OK))
            fail_msg("case %s: result %d", what, res);
        idm_report_cleanup(&r);
        cJSON_Delete(doc);
    }
}

static void
test_index_messages(void **state)
{
    static const struct {
        const char *json, *message;
    } m[] = {
        {"{" V ", 'Materials': [{'Name': 'Oak', " D "}], 'Textures': [{'Name': 'oak'}]}",
         "Name 'oak' collides with the material 'Oak' at /Materials/0: names must differ "
         "case-insensitively across all kinds"},
        {"{" V ", 'Materials': [{'Name': 'Oak', " D ", 'DiffuseMap': 'oak'}]}",
         "DiffuseMap names 'Oak' which is a material, not a texture"},
        {"{" V ", 'Materials': [{'Name': 'Oak', " D ", 'DiffuseMap': 'x'}]}",
         "DiffuseMap names 'x', but there is no texture named 'x' in this project"},
        {"{'Version': '1.0'}", "Version must be \"1.2\" (got \"1.0\")"},
    };
    for (size_t i = 0; i < sizeof m / sizeof m[0]; i++) {
        cJSON *doc = parse_q(m[i].json);
        struct idm_report r;
        idm_report_init(&r, 0);
        idm_index_validate(doc, &r);
        expect_message(&r, m[i].json, m[i].message);
        idm_report_cleanup(&r);
        cJSON_Delete(doc);
    }
}

/* Every problem of every entity in one pass. */
static void
test_index_collects_all(void **state)
{
    cJSON *doc = parse_q("{'Version': '2', 'Materials': [{'Name': 'A', " D ", 'Alpha': 3, "
                         "'DiffuseMap': 'nope'}, {'Name': 'a', 'Shininess': 0}], "
                         "'Textures': [{'Name': 'T', 'StdEdge': 4096, 'Mapping': 'A'}]}");
    struct idm_report r;
    idm_report_init(&r, 0);
    assert_int_equal(idm_index_validate(doc, &r), IDM_INVALID);
    static const char *const want[][2] = {
        {"R-IDX-1", "/Version"},
        {"R-PAR-1", "/Materials/0/Alpha"},
        {"R-PAR-1", "/Materials/1/Shininess"},
        {"R-NAME-2", "/Materials/1/Name"},
        {"R-ENT-2", "/Materials/0/DiffuseMap"},
        {"R-ENT-2", "/Textures/0/Mapping"},
    };
    for (size_t i = 0; i < sizeof want / sizeof want[0]; i++)
        if (!find_issue(&r, IDM_ERROR, want[i][0], want[i][1])) {
            print_message("missing %s at %s; got:\n", want[i][0], want[i][1]);
            dump_report(&r);
            fail();
        }
    assert_int_equal(r.errors, sizeof want / sizeof want[0]);
    assert_non_null(find_issue(&r, IDM_WARNING, "R-PAR-1", "/Materials/1/Diffuse"));
    assert_non_null(find_issue(&r, IDM_WARNING, "R-TEX-6", "/Textures/0/StdEdge"));
    assert_int_equal(r.warnings, 2);
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
}

/* 10 000 entities, every one referenced: valid; then one collision and one dangling
 * reference at the far end are found, and nothing else. Also checks building at scale. */
static void
test_index_scale(void **state)
{
    enum { PER_KIND = 2500 };
    cJSON *index = cJSON_CreateObject();
    cJSON_AddStringToObject(index, "Version", "1.2");
    cJSON *mats = cJSON_AddArrayToObject(index, "Materials");
    cJSON *metas = cJSON_AddArrayToObject(index, "Metamaterials");
    cJSON *maps = cJSON_AddArrayToObject(index, "Mappings");
    cJSON *texs = cJSON_AddArrayToObject(index, "Textures");
    char name[32];
    for (int i = 0; i < PER_KIND; i++) {
        cJSON *m = cJSON_CreateObject();
        snprintf(name, sizeof name, "Mat%05d", PER_KIND - i);
        cJSON_AddStringToObject(m, "Name", name);
        cJSON *d = cJSON_AddObjectToObject(m, "Diffuse");
        cJSON_AddNumberToObject(d, "Red", 0.5);
        cJSON_AddNumberToObject(d, "Green", 0.5);
        cJSON_AddNumberToObject(d, "Blue", 0.5);
        snprintf(name, sizeof name, "TEX%05d", i);
        cJSON_AddStringToObject(m, "DiffuseMap", name);
        snprintf(name, sizeof name, "map%05d", i);
        cJSON_AddStringToObject(m, "Mapping", name);
        snprintf(name, sizeof name, "Meta%05d", i);
        cJSON_AddStringToObject(m, "Metamaterial", name);
        cJSON_AddItemToArray(mats, m);

        cJSON *mm = cJSON_CreateObject();
        cJSON_AddStringToObject(mm, "Name", name);
        snprintf(name, sizeof name, "Map%05d", (i + 1) % PER_KIND);
        cJSON_AddStringToObject(mm, "DeltaMapping", name);
        cJSON_AddItemToArray(metas, mm);

        cJSON *mp = cJSON_CreateObject();
        snprintf(name, sizeof name, "Map%05d", i);
        cJSON_AddStringToObject(mp, "Name", name);
        cJSON_AddNumberToObject(mp, "ScaleS", 2);
        cJSON_AddItemToArray(maps, mp);

        cJSON *t = cJSON_CreateObject();
        snprintf(name, sizeof name, "Tex%05d", i);
        cJSON_AddStringToObject(t, "Name", name);
        snprintf(name, sizeof name, "Map%05d", i);
        cJSON_AddStringToObject(t, "Mapping", name);
        cJSON_AddItemToArray(texs, t);
    }
    struct idm_report r;
    idm_report_init(&r, 0);
    assert_int_equal(idm_index_validate(index, &r), IDM_OK);
    assert_int_equal(r.count, 0);

    cJSON *t = cJSON_CreateObject();
    cJSON_AddStringToObject(t, "Name", "mat00001");
    cJSON_AddStringToObject(t, "Mapping", "NoSuchMapping");
    cJSON_AddItemToArray(texs, t);
    assert_int_equal(idm_index_validate(index, &r), IDM_INVALID);
    assert_int_equal(r.count, 2);
    assert_non_null(find_issue(&r, IDM_ERROR, "R-NAME-2", "/Textures/2500/Name"));
    assert_non_null(find_issue(&r, IDM_ERROR, "R-ENT-2", "/Textures/2500/Mapping"));
    idm_report_cleanup(&r);
    cJSON_Delete(index);
}

/* R-PAR-1 must across the index: a material's effective AlphaMap needs an effective Overlay,
 * with the metamaterial it names in the same index (any spelling). */
static void
test_index_alpha_map_needs_overlay(void **state)
{
#define SEAM "'Textures': [{'Name': 'Seam'}]"
    static const struct {
        const char *json;
        const char *pointer; /* of the one error, NULL: none */
    } t[] = {
        {"{" V ", 'Materials': [{'Name': 'M', " D ", 'AlphaMap': 'Seam'}], " SEAM "}",
         "/Materials/0/Overlay"},
        {"{" V ", 'Materials': [{'Name': 'M', " D ", 'AlphaMap': 'Seam', 'Overlay': true}], " SEAM
         "}",
         NULL},
        {"{" V ", 'Materials': [{'Name': 'A', " D "}, {'Name': 'M', " D ", 'AlphaMap': 'Seam', "
         "'Metamaterial': 'mm'}], 'Metamaterials': [{'Name': 'X'}, {'Name': 'MM', 'Overlay': "
         "true}], " SEAM "}",
         NULL},
        {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Metamaterial': 'MM'}], 'Metamaterials': "
         "[{'Name': 'MM', 'AlphaMap': 'Seam'}], " SEAM "}",
         "/Materials/0/Overlay"},
        {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Metamaterial': 'MM', 'Overlay': true}], "
         "'Metamaterials': [{'Name': 'MM', 'AlphaMap': 'Seam'}], " SEAM "}",
         NULL},
        /* the material's false wins over the metamaterial's true */
        {"{" V ", 'Materials': [{'Name': 'M', " D ", 'Metamaterial': 'MM', 'Overlay': false}], "
         "'Metamaterials': [{'Name': 'MM', 'AlphaMap': 'Seam', 'Overlay': true}], " SEAM "}",
         "/Materials/0/Overlay"},
        /* a metamaterial that no material uses is not held to it */
        {"{" V ", 'Metamaterials': [{'Name': 'MM', 'AlphaMap': 'Seam'}], " SEAM "}", NULL},
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        cJSON *doc = parse_q(t[i].json);
        struct idm_report r;
        idm_report_init(&r, 0);
        enum idm_result res = idm_index_validate(doc, &r);
        if (r.errors != (t[i].pointer ? 1u : 0u) ||
            (t[i].pointer && !find_issue(&r, IDM_ERROR, "R-PAR-1", t[i].pointer))) {
            print_message("case #%zu %s:\n", i, t[i].json);
            dump_report(&r);
            fail();
        }
        assert_int_equal(res, t[i].pointer ? IDM_INVALID : IDM_OK);
        /* and the should-rule on every AlphaMap that is there */
        assert_true(r.warnings >= 1);
        idm_report_cleanup(&r);
        cJSON_Delete(doc);
    }
#undef SEAM
}

static void
test_index_build(void **state)
{
    cJSON *d1 = parse_q("{'Name': 'ignored', " D ", 'DiffuseMap': 'b'}");
    cJSON *d2 = parse_q("{" D "}");
    cJSON *t1 = parse_q("{'StdEdge': 2048}");
    cJSON *t2 = parse_q("{}");
    cJSON *m1 = parse_q("{'ScaleS': 2}");
    const struct idm_index_entry entries[] = {
        {IDM_MATERIAL, "Zeta", d1}, {IDM_TEXTURE, "b", t1}, {IDM_MATERIAL, "alpha", d2},
        {IDM_TEXTURE, "A", t2},     {IDM_MAPPING, "m", m1},
    };
    cJSON *index = NULL;
    assert_int_equal(idm_index_build("Demo", entries, 5, &index), IDM_OK);
    expect_json(index, "{'Version': '1.2', 'Project': 'Demo', "
                       "'Materials': [{'Name': 'alpha', " D "}, "
                       "{'Name': 'Zeta', " D ", 'DiffuseMap': 'b'}], 'Metamaterials': [], "
                       "'Mappings': [{'Name': 'm', 'ScaleS': 2}], "
                       "'Textures': [{'Name': 'A'}, {'Name': 'b', 'StdEdge': 2048}]}");
    /* Name comes first in each element, whatever the document's order was */
    char *text = cJSON_PrintUnformatted(index);
    assert_non_null(strstr(text, "{\"Name\":\"Zeta\",\"Diffuse\""));
    cJSON_free(text);
    struct idm_report r;
    idm_report_init(&r, 0);
    assert_int_equal(idm_index_validate(index, &r), IDM_OK);
    assert_int_equal(r.count, 0);
    idm_report_cleanup(&r);
    cJSON_Delete(index);

    assert_int_equal(idm_index_build(NULL, NULL, 0, &index), IDM_OK);
    expect_json(index, "{'Version': '1.2', 'Materials': [], 'Metamaterials': [], "
                       "'Mappings': [], 'Textures': []}");
    cJSON_Delete(index);

    const struct idm_index_entry bad[] = {{IDM_MATERIAL, NULL, d1}};
    assert_int_equal(idm_index_build(NULL, bad, 1, &index), IDM_BADARG);
    assert_null(index);
    cJSON_Delete(d1);
    cJSON_Delete(d2);
    cJSON_Delete(t1);
    cJSON_Delete(t2);
    cJSON_Delete(m1);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_index_table),
        cmocka_unit_test(test_index_messages),
        cmocka_unit_test(test_index_collects_all),
        cmocka_unit_test(test_index_scale),
        cmocka_unit_test(test_index_build),
        cmocka_unit_test(test_index_alpha_map_needs_overlay),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
