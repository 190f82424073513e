/*
 * idm_openconfig: form detection, the name mapping, and the conversion of the fixtures in
 * tests/data/openconfig (the ig form with dotted and colliding names, taxonomy and parameters,
 * older file names; the older flat form): the converted index validates, names are valid and
 * unique case-insensitively, every conversion is a warning at its source pointer, every map
 * path maps to its texture and spec file name.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "model_test.h"
#include "idm_index.h"
#include "idm_json.h"
#include "idm_name.h"
#include "idm_openconfig.h"

static cJSON *
load(const char *name)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s", IDMAT_OC_FIXTURES, name);
    FILE *f = fopen(path, "rb");
    if (!f)
        fail_msg("cannot open %s", path);
    static char buf[1 << 16];
    size_t n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    cJSON *doc = NULL;
    assert_int_equal(idm_json_parse(buf, n, NULL, &doc, NULL), IDM_JSON_OK);
    return doc;
}

static void
test_detect(void **state)
{
    static const struct {
        const char *json;
        enum idm_doc_form form;
    } cases[] = {
        {"{'Version': '1.2'}", IDM_FORM_INDEX},
        {"{'Materials': []}", IDM_FORM_INDEX},
        {"{'Version': '1.2', 'materials': {}}", IDM_FORM_INDEX},
        {"{'materials': {}}", IDM_FORM_OPENCONFIG},
        {"{'materials': []}", IDM_FORM_OPENCONFIG},
        {"{'format': 'OpenConfiguration_1.2'}", IDM_FORM_OPENCONFIG},
        {"{'materials': 3}", IDM_FORM_UNKNOWN},
        {"{'format': 'glTF'}", IDM_FORM_UNKNOWN},
        {"[]", IDM_FORM_UNKNOWN},
        {"{}", IDM_FORM_UNKNOWN},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cJSON *doc = parse_q(cases[i].json);
        if (idm_doc_form_detect(doc) != cases[i].form)
            fail_msg("%s: form %d, want %d", cases[i].json, idm_doc_form_detect(doc),
                     cases[i].form);
        cJSON_Delete(doc);
    }
    assert_int_equal(idm_doc_form_detect(NULL), IDM_FORM_UNKNOWN);
}

static void
test_name_map(void **state)
{
    static const struct {
        const char *in, *out;
    } cases[] = {
        {"IG.Beds.Eiche", "IG_Beds_Eiche"},
        {"Oak", "Oak"},
        {"A-b_c9", "A-b_c9"},
        {"Stoff wei\xc3\x9f", "Stoff_weiss"},
        {"\xc3\x9c"
         "ber \xc3\x96l \xc3\xa4\xc3\xb6\xc3\xbc",
         "Ueber_Oel_aeoeue"},
        {"a..b", "a_b"},
        {"a. .b", "a_b"},
        {"...", "_"},
        {"", "unnamed"},
        {"\xe6\x97\xa5\xe6\x9c\xac", "_"},
        {"a/b\\c", "a_b_c"},
    };
    char buf[IDM_NAME_MAX + 1];
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        idm_oc_name_map(cases[i].in, buf);
        assert_string_equal(buf, cases[i].out);
        assert_int_equal(idm_name_check(buf, strlen(buf)), IDM_NAME_OK);
    }
    char longname[300];
    memset(longname, 'x', 299);
    longname[299] = '\0';
    idm_oc_name_map(longname, buf);
    assert_int_equal(strlen(buf), IDM_NAME_MAX);
}

/* The entity named name in the index's array key, or NULL. */
static const cJSON *
entity(const cJSON *index, const char *key, const char *name)
{
    const cJSON *e;
    cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(index, key))
    {
        const cJSON *n = cJSON_GetObjectItemCaseSensitive(e, "Name");
        if (cJSON_IsString(n) && strcmp(n->valuestring, name) == 0)
            return e;
    }
    return NULL;
}

static const char *
str(const cJSON *obj, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    return cJSON_IsString(v) ? v->valuestring : NULL;
}

/* Fails unless the converted index validates without errors, all names are valid and unique
 * under case folding across kinds. */
static void
expect_valid(const cJSON *index)
{
    struct idm_report r;
    idm_report_init(&r, 0);
    enum idm_result res = idm_index_validate(index, &r);
    if (res != IDM_OK || r.errors) {
        dump_report(&r);
        fail_msg("the converted index does not validate");
    }
    idm_report_cleanup(&r);
    const char *seen[64];
    size_t n = 0;
    for (int k = 0; k < IDM_KIND_COUNT; k++) {
        const cJSON *e;
        cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(index, idm_kind_key(k)))
        {
            const char *name = str(e, "Name");
            assert_non_null(name);
            assert_int_equal(idm_name_check(name, strlen(name)), IDM_NAME_OK);
            for (size_t i = 0; i < n; i++)
                if (idm_name_equal(seen[i], name))
                    fail_msg("'%s' and '%s' collide", seen[i], name);
            assert_true(n < 64);
            seen[n++] = name;
        }
    }
}

static void
expect_warning(const struct idm_report *r, const char *rule, const char *pointer)
{
    if (!find_issue(r, IDM_WARNING, rule, pointer)) {
        print_message("want warning %s at %s, got:\n", rule, pointer);
        dump_report(r);
        fail();
    }
}

static void
test_ig_form(void **state)
{
    cJSON *doc = load("scene.json");
    assert_int_equal(idm_doc_form_detect(doc), IDM_FORM_OPENCONFIG);
    struct idm_report r;
    idm_report_init(&r, 0);
    struct idm_oc_result out;
    struct idm_oc_options opt = {.project = "Beds"};
    assert_int_equal(idm_oc_convert(doc, &opt, &out, &r), IDM_OK);
    assert_int_equal(r.errors, 0);
    const cJSON *index = out.index;
    expect_valid(index);
    assert_string_equal(str(index, "Project"), "Beds");

    /* Names: valid ones kept, dotted ones mapped, collisions suffixed in source byte order. */
    static const struct {
        const char *source, *name;
    } names[] = {
        {"A_b", "A_b"},
        {"Oak", "Oak"},
        {"A.b", "A_b-2"},
        {"IG.Beds.Eiche", "IG_Beds_Eiche"},
        {"IG.Beds.Kupfer", "IG_Beds_Kupfer"},
        {"IG.Beds.Messing", "IG_Beds_Messing"},
        {"a.B", "a_B-3"},
    };
    assert_int_equal(cJSON_GetArraySize(cJSON_GetObjectItem(index, "Materials")), 7);
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        const cJSON *m = entity(index, "Materials", names[i].name);
        if (!m)
            fail_msg("no material %s (from %s)", names[i].name, names[i].source);
        const cJSON *oc =
            cJSON_GetObjectItem(cJSON_GetObjectItem(m, "Extensions"), "OpenConfiguration");
        assert_string_equal(str(oc, "name"), names[i].source);
    }
    /* Textures after their folders; Oak's folder collides with the material Oak. */
    assert_int_equal(cJSON_GetArraySize(cJSON_GetObjectItem(index, "Textures")), 4);
    assert_non_null(entity(index, "Textures", "Eiche"));
    assert_non_null(entity(index, "Textures", "A"));
    assert_non_null(entity(index, "Textures", "Naht"));
    const cJSON *oak_tex = entity(index, "Textures", "Oak-2");
    assert_non_null(oak_tex);
    expect_json(cJSON_GetObjectItem(oak_tex, "Extensions"),
                "{'OpenConfiguration': {'path': 'Woods/Oak.tex'}}");

    /* Values. */
    const cJSON *eiche = entity(index, "Materials", "IG_Beds_Eiche");
    expect_json(eiche, "{'Name': 'IG_Beds_Eiche', "
                       "'Diffuse': {'Red': 0.7686, 'Green': 0.6588, 'Blue': 0.4745}, "
                       "'DiffuseMap': 'Eiche', "
                       "'Specular': {'Red': 0, 'Green': 0, 'Blue': 0}, 'Shininess': 1, "
                       "'Emission': {'Red': 0, 'Green': 0, 'Blue': 0}, 'NormalMap': 'Eiche', "
                       "'Alpha': 1, 'Mapping': {'TranslationS': 0.25, 'Rotation': 90, "
                       "'ScaleS': 2}, "
                       "'Extensions': {'OpenConfiguration': {'name': 'IG.Beds.Eiche'}}}");
    const cJSON *ab2 = entity(index, "Materials", "A_b-2");
    assert_string_equal(str(ab2, "RoughnessMap"), "A");
    assert_string_equal(str(ab2, "DiffuseDeltaMap"), "A");
    const cJSON *ab = entity(index, "Materials", "A_b");
    assert_string_equal(str(ab, "AlphaMap"), "Naht");
    assert_true(cJSON_IsTrue(cJSON_GetObjectItem(ab, "Overlay")));
    assert_null(cJSON_GetObjectItem(ab, "unknownThing"));

    /* Metamaterials: Kupfer and Messing share one (same taxonomy, other member order). */
    const cJSON *kupfer = entity(index, "Materials", "IG_Beds_Kupfer");
    const cJSON *messing = entity(index, "Materials", "IG_Beds_Messing");
    const char *meta = str(kupfer, "Metamaterial");
    assert_non_null(meta);
    assert_string_equal(meta, str(messing, "Metamaterial"));
    assert_int_equal(strncmp(meta, "Meta-coppr-nc-", 14), 0);
    assert_int_equal(strlen(meta), 14 + 8);
    expect_json(cJSON_GetObjectItem(entity(index, "Metamaterials", meta), "Taxonomy"),
                "{'bri': 0.5, 'coa': 'nc', 'mat': 'coppr', 'rou': 0.2}");
    const char *meta_oak = str(entity(index, "Materials", "a_B-3"), "Metamaterial");
    assert_non_null(meta_oak);
    assert_int_equal(strncmp(meta_oak, "Meta-oak-oi-", 12), 0);
    const char *meta_params = str(ab2, "Metamaterial");
    assert_non_null(meta_params);
    assert_int_equal(strncmp(meta_params, "Meta-", 5), 0);
    assert_int_equal(strlen(meta_params), 5 + 8);
    assert_true(cJSON_IsTrue(
        cJSON_GetObjectItem(entity(index, "Metamaterials", meta_params), "DoNotRescale")));
    assert_int_equal(cJSON_GetArraySize(cJSON_GetObjectItem(index, "Metamaterials")), 3);

    /* Images: the map paths, their textures and spec file names. */
    static const struct {
        const char *path, *texture, *file;
    } images[] = {
        {"IG/Beds/Eiche.tex/standard.jpeg", "Eiche", "diffuse_std.jpg"},
        {"IG/Beds/Eiche.tex/normals_standard.png", "Eiche", "normals_std.png"},
        {"Lib/A.tex/roughness_low.png", "A", "roughness_low.png"},
        {"Lib/A.tex/diffuse_delta_std.webp", "A", "diffuse_delta_std.webp"},
        {"Seams/Naht.tex/alpha_standard.png", "Naht", "alpha_std.png"},
        {"Woods/Oak.tex/diffuse_std.jpg", "Oak-2", "diffuse_std.jpg"},
    };
    assert_int_equal(out.image_count, 6);
    for (size_t i = 0; i < 6; i++) {
        size_t at = idm_oc_image_match(&out, images[i].path, 0);
        if (at == out.image_count)
            fail_msg("no image for %s", images[i].path);
        assert_string_equal(out.images[at].texture, images[i].texture);
        assert_string_equal(out.images[at].file, images[i].file);
        assert_int_equal(idm_oc_image_match(&out, images[i].path, at + 1), out.image_count);
    }
    /* Archive paths with another base, another case, or only the texture folder. */
    size_t e = idm_oc_image_match(&out, "IG/Beds/Eiche.tex/standard.jpeg", 0);
    assert_int_equal(idm_oc_image_match(&out, "Eiche.tex/standard.jpeg", 0), e);
    assert_int_equal(idm_oc_image_match(&out, "gfx/ig/beds/EICHE.tex/Standard.JPEG", 0), e);
    assert_int_equal(idm_oc_image_match(&out, "XEiche.tex/standard.jpeg", 0), out.image_count);
    assert_string_equal(out.images[e].map, "diffuse");
    assert_string_equal(out.images[e].res, "std");
    assert_string_equal(out.images[e].ext, "jpg");
    assert_string_equal(out.images[e].pointer, "/materials/IG.Beds.Eiche/ig/diffuse/map/map");

    /* Every conversion is a warning at its source pointer. */
    expect_warning(&r, "R-NAME-1", "/materials/IG.Beds.Eiche");
    expect_warning(&r, "R-NAME-2", "/materials/A.b");
    expect_warning(&r, "R-NAME-2", "/materials/a.B");
    expect_warning(&r, "R-NAME-2", "/materials/Oak/ig/diffuse/map/map");
    expect_warning(&r, "R-PAR-1", "/materials/IG.Beds.Eiche/ig/shininess");
    expect_warning(&r, "R-MAP-1", "/materials/IG.Beds.Eiche/ig/mapping/scaleT");
    expect_warning(&r, "R-TEX-5", "/materials/IG.Beds.Eiche/ig/diffuse/map/map");
    expect_warning(&r, "R-TEX-5", "/materials/IG.Beds.Eiche/ig/normal/map/map");
    expect_warning(&r, "R-TEX-5", "/materials/A_b/ig/alpha/map/map");
    expect_warning(&r, "R-PAR-1", "/materials/A_b");
    expect_warning(&r, "R-PAR-2", "/materials/A_b/ig/unknownThing");
    expect_warning(&r, "R-PAR-2", "/materials/IG.Beds.Kupfer/ig/taxonomy");
    expect_warning(&r, "R-PAR-2", "/materials/a.B/taxonomy");
    expect_warning(&r, "R-PAR-2", "/materials/A.b/ig/parameters");
    /* ... and nothing else: names kept, spec file names and Shininess >= 1 are no conversion. */
    assert_null(find_issue(&r, IDM_WARNING, "R-NAME-1", "/materials/A_b"));
    assert_null(find_issue(&r, IDM_WARNING, "R-TEX-5", "/materials/A.b/ig/roughness/map/map"));
    assert_null(find_issue(&r, IDM_WARNING, "R-PAR-1", "/materials/IG.Beds.Kupfer/ig/shininess"));
    expect_warning(&r, "R-PAR-2", "/materials/IG.Beds.Messing/ig/taxonomy");
    expect_warning(&r, "R-NAME-1", "/materials/IG.Beds.Kupfer");
    expect_warning(&r, "R-NAME-1", "/materials/IG.Beds.Messing");
    if (r.warnings != 17)
        dump_report(&r);
    assert_int_equal(r.warnings, 17);

    idm_oc_result_cleanup(&out);
    assert_null(out.index);
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
}

static void
test_flat_form(void **state)
{
    cJSON *doc = load("flat.json");
    assert_int_equal(idm_doc_form_detect(doc), IDM_FORM_OPENCONFIG);
    struct idm_report r;
    idm_report_init(&r, 0);
    struct idm_oc_result out;
    assert_int_equal(idm_oc_convert(doc, NULL, &out, &r), IDM_OK);
    expect_valid(out.index);
    assert_null(cJSON_GetObjectItem(out.index, "Project"));
    const cJSON *stoff = entity(out.index, "Materials", "Alt_Stoff");
    assert_non_null(stoff);
    expect_json(stoff, "{'Name': 'Alt_Stoff', 'Ambient': 0.5, 'Alpha': 0.75, 'Shininess': 1, "
                       "'DiffuseMap': 'Stoff', 'NormalMap': 'Stoff', "
                       "'Diffuse': {'Red': 0.5, 'Green': 0.4, 'Blue': 0.3}, "
                       "'Extensions': {'OpenConfiguration': {'name': 'Alt.Stoff'}}}");
    const cJSON *glas = entity(out.index, "Materials", "Glas_gruen");
    assert_non_null(glas);
    assert_true(fabs(cJSON_GetObjectItem(glas, "Alpha")->valuedouble - 0.1) < 1e-12);
    expect_json(cJSON_GetObjectItem(glas, "Specular"), "{'Red': 1, 'Green': 1, 'Blue': 1}");
    assert_int_equal(out.image_count, 2);
    size_t d = idm_oc_image_match(&out, "Alt/Stoff.tex/standard.jpg", 0);
    size_t n = idm_oc_image_match(&out, "Alt/Stoff.tex/normals_highres.png", 0);
    assert_true(d < 2 && n < 2);
    assert_string_equal(out.images[d].file, "diffuse_std.jpg");
    assert_string_equal(out.images[n].file, "normals_high.png");
    expect_warning(&r, "R-PAR-2", "/materials/Alt.Stoff/transparency");
    expect_warning(&r, "R-PAR-2", "/materials/Glas grün/ig/transparency");
    expect_warning(&r, "R-PAR-1", "/materials/Alt.Stoff/shininess");
    expect_warning(&r, "R-NAME-1", "/materials/Glas grün");
    idm_oc_result_cleanup(&out);
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
}

/* The same document, materials in reverse order: the same index. */
static void
test_deterministic(void **state)
{
    cJSON *doc = load("scene.json");
    cJSON *rev = cJSON_Duplicate(doc, true);
    cJSON *mats = cJSON_GetObjectItem(rev, "materials");
    cJSON *reversed = cJSON_CreateObject();
    while (cJSON_GetArraySize(mats) > 0) {
        cJSON *last = cJSON_DetachItemFromArray(mats, cJSON_GetArraySize(mats) - 1);
        cJSON_AddItemToObject(reversed, last->string, last);
    }
    cJSON_ReplaceItemInObject(rev, "materials", reversed);
    struct idm_report r;
    idm_report_init(&r, 0);
    struct idm_oc_result a, b;
    assert_int_equal(idm_oc_convert(doc, NULL, &a, &r), IDM_OK);
    assert_int_equal(idm_oc_convert(rev, NULL, &b, &r), IDM_OK);
    char *ta = idm_json_print(a.index, NULL), *tb = idm_json_print(b.index, NULL);
    assert_string_equal(ta, tb);
    free(ta);
    free(tb);
    idm_oc_result_cleanup(&a);
    idm_oc_result_cleanup(&b);
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
    cJSON_Delete(rev);
}

/* A scene of 50,000 materials, each with a map of its own and a taxonomy of its own: every
 * find-or-make of the conversion and every match of an archive entry is a lookup, not a scan.
 * With linear searches this took minutes (20,000 materials: 28 s to convert, 6 s to match),
 * past the test's timeout; the bound is that timeout, never a measured time. */
static void
test_large_scene(void **state)
{
    enum { N = 50000 };
    cJSON *doc = cJSON_CreateObject();
    cJSON *mats = cJSON_AddObjectToObject(doc, "materials");
    char path[96], name[32];
    for (int i = 0; i < N; i++) {
        cJSON *m = cJSON_CreateObject();
        cJSON *ig = cJSON_AddObjectToObject(m, "ig");
        cJSON *map = cJSON_AddObjectToObject(cJSON_AddObjectToObject(ig, "diffuse"), "map");
        snprintf(path, sizeof path, "IG/Set/T%d.tex/standard.jpeg", i);
        cJSON_AddStringToObject(map, "map", path);
        cJSON *tax = cJSON_AddObjectToObject(ig, "taxonomy");
        cJSON_AddStringToObject(tax, "mat", "wood");
        snprintf(name, sizeof name, "k%d", i);
        cJSON_AddStringToObject(tax, name, "x");
        snprintf(name, sizeof name, "IG.M%d", i);
        cJSON_AddItemToObject(mats, name, m);
    }
    struct idm_report r;
    idm_report_init(&r, 0);
    struct idm_oc_result out;
    assert_int_equal(idm_oc_convert(doc, NULL, &out, &r), IDM_OK);
    assert_int_equal(out.image_count, N);
    assert_int_equal(cJSON_GetArraySize(cJSON_GetObjectItem(out.index, "Metamaterials")), N);
    for (int i = 0; i < N; i++) {
        const struct idm_oc_image *im = &out.images[i];
        /* an archive wrapping the scene in a folder of its own, and one that holds less */
        snprintf(path, sizeof path, "export/%s", im->path);
        assert_int_equal(idm_oc_image_match(&out, path, 0), (size_t)i);
        const char *tex = strstr(im->path, "/T");
        assert_non_null(tex);
        assert_int_equal(idm_oc_image_match(&out, tex + 1, 0), (size_t)i);
        assert_int_equal(idm_oc_image_match(&out, tex + 1, (size_t)i + 1), out.image_count);
    }
    idm_oc_result_cleanup(&out);
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
}

/* Reserved names with kinds (a merge into a project): a name the project holds for the same
 * kind is the entity the converted one replaces, kept as it is; one held by another kind is
 * suffixed away, so that the merge cannot collide (R-NAME-2). */
static void
test_reserved_kinds(void **state)
{
    static const struct {
        enum idm_kind kind;
        const char *material, *texture;
        bool suffixed;
    } cases[] = {
        {IDM_MATERIAL, "IG_Beds_Eiche", "Eiche", false},
        {IDM_TEXTURE, "IG_Beds_Eiche-2", "Eiche", true},
        {IDM_METAMATERIAL, "IG_Beds_Eiche-2", "Eiche", true},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cJSON *doc =
            parse_q("{'materials': {'IG.Beds.Eiche': {'ig': {'shininess': 5, 'diffuse': {'map': "
                    "{'map': 'IG/Beds/Eiche.tex/standard.jpeg'}}}}}}");
        const char *reserved[] = {"ig_beds_eiche", "eiche"};
        const enum idm_kind kinds[] = {cases[i].kind, IDM_TEXTURE};
        struct idm_oc_options opt = {
            .reserved = reserved, .reserved_count = 2, .reserved_kinds = kinds};
        struct idm_report r;
        idm_report_init(&r, 0);
        struct idm_oc_result out;
        assert_int_equal(idm_oc_convert(doc, &opt, &out, &r), IDM_OK);
        expect_valid(out.index);
        if (entity(out.index, "Materials", cases[i].material) == NULL) {
            print_message("reserved as a %s: want material %s\n", idm_kind_name(cases[i].kind),
                          cases[i].material);
            dump_report(&r);
            fail();
        }
        assert_non_null(entity(out.index, "Textures", cases[i].texture));
        assert_int_equal(find_issue(&r, IDM_WARNING, "R-NAME-2", "/materials/IG.Beds.Eiche") !=
                             NULL,
                         cases[i].suffixed);
        idm_oc_result_cleanup(&out);
        idm_report_cleanup(&r);
        cJSON_Delete(doc);
    }
}

/* Reserved names (already in the project) are never given out; long names stay <= 128 with
 * their suffix; the array form; refusals. */
static void
test_names_and_shapes(void **state)
{
    char longa[200], longb[200];
    memset(longa, 'q', 150);
    memcpy(longa + 150, ".x", 3);
    memset(longb, 'q', 150);
    memcpy(longb + 150, ".y", 3);
    cJSON *doc = cJSON_CreateObject();
    cJSON *mats = cJSON_AddArrayToObject(doc, "materials");
    const char *srcs[] = {"IG.Beds.Eiche", longa, longb};
    for (int i = 0; i < 3; i++) {
        cJSON *m = cJSON_CreateObject();
        cJSON_AddStringToObject(m, "name", srcs[i]);
        cJSON *ig = cJSON_AddObjectToObject(m, "ig");
        cJSON_AddNumberToObject(ig, "shininess", 5);
        cJSON_AddItemToArray(mats, m);
    }
    const char *reserved[] = {"ig_beds_eiche"};
    struct idm_oc_options opt = {.reserved = reserved, .reserved_count = 1};
    struct idm_report r;
    idm_report_init(&r, 0);
    struct idm_oc_result out;
    assert_int_equal(idm_oc_convert(doc, &opt, &out, &r), IDM_OK);
    expect_valid(out.index);
    assert_non_null(entity(out.index, "Materials", "IG_Beds_Eiche-2"));
    expect_warning(&r, "R-NAME-2", "/materials/0");
    char want[IDM_NAME_MAX + 1];
    memset(want, 'q', IDM_NAME_MAX);
    want[IDM_NAME_MAX] = '\0';
    assert_non_null(entity(out.index, "Materials", want));
    memcpy(want + IDM_NAME_MAX - 2, "-2", 3);
    assert_non_null(entity(out.index, "Materials", want));
    idm_oc_result_cleanup(&out);
    idm_report_cleanup(&r);
    cJSON_Delete(doc);

    static const struct {
        const char *json, *pointer;
    } bad[] = {
        {"{'format': 'OpenConfiguration_1.0'}", ""},
        {"{'materials': 'x'}", "/materials"},
        {"{'materials': {'A': 3}}", "/materials/A"},
        {"{'materials': [{'ig': {}}]}", "/materials/0"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        cJSON *d = parse_q(bad[i].json);
        idm_report_init(&r, 0);
        assert_int_equal(idm_oc_convert(d, NULL, &out, &r), IDM_INVALID);
        assert_null(out.index);
        expect_single(&r, bad[i].json, IDM_ERROR, "R-IDX-1", bad[i].pointer);
        idm_report_cleanup(&r);
        cJSON_Delete(d);
    }
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_detect),         cmocka_unit_test(test_name_map),
        cmocka_unit_test(test_ig_form),        cmocka_unit_test(test_flat_form),
        cmocka_unit_test(test_deterministic),  cmocka_unit_test(test_names_and_shapes),
        cmocka_unit_test(test_reserved_kinds), cmocka_unit_test(test_large_scene),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
