/*
 * idm_render: the effective material rule by rule, with hand-computed values: the metamaterial
 * merge for every component (R-META-1), the defaults of R-PAR, the taxonomy's (R-TAX-1), the
 * mapping that applies to each map (R-MAP-4, R-META-2, R-META-3, R-SIZE-1, R-TEX-7, R-MAP-3,
 * R-META-4), Overlay (R-META-5), what cannot be resolved, the profile (R-PROF-1/2) and the
 * Phong view with its true-scale warning.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "model_test.h"
#include "render_fixture.h"

/* ---- helpers --------------------------------------------------------------------------- */

struct run {
    struct fixture f;
    cJSON *out;
    struct idm_report report;
};

static void
run_full(struct run *r, const char *material_q, const char *meta_q, enum idm_profile profile,
         bool has_patch, double pw, double ph)
{
    fixture_init(&r->f);
    struct idm_render_lookup lookup = fixture_lookup(&r->f);
    struct idm_render_options opt = {profile, has_patch, {pw, ph}};
    cJSON *material = parse_q(material_q), *meta = meta_q ? parse_q(meta_q) : NULL;
    idm_report_init(&r->report, 0);
    enum idm_result res =
        idm_material_effective(material, meta, &lookup, &opt, &r->out, &r->report);
    if (res != IDM_OK)
        fail_msg("idm_material_effective: %d for %s", res, material_q);
    cJSON_Delete(material);
    cJSON_Delete(meta);
}

static void
run(struct run *r, const char *material_q, const char *meta_q)
{
    run_full(r, material_q, meta_q, IDM_PROFILE_ALL, false, 0, 0);
}

static void
done(struct run *r)
{
    cJSON_Delete(r->out);
    idm_report_cleanup(&r->report);
    fixture_cleanup(&r->f);
}

static const cJSON *
member(const cJSON *o, const char *a, const char *b)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, a);
    return b ? cJSON_GetObjectItemCaseSensitive(v, b) : v;
}

static void
want_num(const cJSON *o, const char *a, const char *b, double want)
{
    const cJSON *v = member(o, a, b);
    if (!cJSON_IsNumber(v) || fabs(v->valuedouble - want) > 1e-12) {
        char *s = cJSON_PrintUnformatted(o);
        fail_msg("%s%s%s: want %.15g, got %.15g in %s", a, b ? "." : "", b ? b : "", want,
                 cJSON_IsNumber(v) ? v->valuedouble : NAN, s);
    }
}

static void
want_rgb(const cJSON *o, const char *key, double r, double g, double b)
{
    want_num(o, key, "Red", r);
    want_num(o, key, "Green", g);
    want_num(o, key, "Blue", b);
}

static void
want_str(const cJSON *v, const char *want, const char *what)
{
    if (!cJSON_IsString(v) || strcmp(v->valuestring, want) != 0)
        fail_msg("%s: want \"%s\", got \"%s\"", what, want,
                 cJSON_IsString(v) ? v->valuestring : "(none)");
}

/* ---- R-META-1, R-META-5: the merge, every component ------------------------------------ */

static void
metamaterial_merge(void **state)
{
    (void)state;
    struct run r;
    run(&r,
        "{'Name': 'Chair', 'Diffuse': {'Red': 0.5, 'Green': 0.5, 'Blue': 0.5}, 'Shininess': 10, "
        "'DiffuseMap': 'Oak'}",
        "{'Name': 'Meta', 'Diffuse': {'Red': 0.2, 'Green': 0.2, 'Blue': 0.2}, 'Ambient': 0.7, "
        "'Specular': {'Red': 1, 'Green': 0.9, 'Blue': 0.8}, 'Shininess': 50, 'Alpha': 0.5, "
        "'Emission': {'Red': 0.1, 'Green': 0.2, 'Blue': 0.3}, 'DiffuseMap': 'Patch', "
        "'NormalMap': 'Oak', 'Mapping': 'MatMap', 'Size': {'Width': 0.3, 'Height': 0.2}, "
        "'Overlay': true, 'DoNotRescale': true, 'Taxonomy': {'mat': 'oak', 'coa': 'oi'}}");
    const cJSON *o = r.out;
    want_str(member(o, "Name", NULL), "Chair", "Name");
    /* the material's own values win */
    want_rgb(o, "Diffuse", 0.5, 0.5, 0.5);
    want_num(o, "Shininess", NULL, 10);
    want_str(member(o, "DiffuseMap", "Texture"), "Oak", "DiffuseMap.Texture");
    /* the metamaterial's fill in: parameters, maps, mapping, size, flags, taxonomy */
    want_num(o, "Ambient", NULL, 0.7);
    want_rgb(o, "Specular", 1, 0.9, 0.8);
    want_num(o, "Alpha", NULL, 0.5);
    want_rgb(o, "Emission", 0.1, 0.2, 0.3);
    want_str(member(o, "NormalMap", "Texture"), "Oak", "NormalMap.Texture");
    want_str(member(o, "NormalMap", "MappingSource"), "material", "NormalMap.MappingSource");
    want_str(member(o, "NormalMap", "MappingName"), "MatMap", "NormalMap.MappingName");
    want_num(o, "Size", "Width", 0.3);
    assert_true(cJSON_IsTrue(member(o, "Overlay", NULL))); /* R-META-5: passed through */
    assert_true(cJSON_IsTrue(member(o, "DoNotRescale", NULL)));
    expect_json(member(o, "Taxonomy", NULL),
                "{'mat': 'oak', 'coa': 'oi', 'rou': 0.5, 'bri': 0.5, 'con': 0.5}");
    /* nothing was defaulted */
    expect_json(member(o, "Defaults", NULL), "[]");
    want_str(member(o, "Profile", NULL), "pbr", "Profile");
    expect_single(&r.report, "merge", IDM_WARNING, NULL, NULL);
    done(&r);
}

/* ---- R-PAR defaults -------------------------------------------------------------------- */

static void
defaults_nothing_given(void **state)
{
    (void)state;
    struct run r;
    run(&r, "{}", NULL);
    /* Diffuse 0.8 grey; Ambient 0.3 * 0.8 + 0.59 * 0.8 + 0.11 * 0.8 = 0.8 */
    want_rgb(r.out, "Diffuse", 0.8, 0.8, 0.8);
    want_num(r.out, "Ambient", NULL, 0.8);
    want_rgb(r.out, "Specular", 0, 0, 0);
    want_num(r.out, "Shininess", NULL, 1);
    want_rgb(r.out, "Emission", 0, 0, 0);
    want_num(r.out, "Alpha", NULL, 1);
    assert_true(cJSON_IsFalse(member(r.out, "Overlay", NULL)));
    assert_true(cJSON_IsFalse(member(r.out, "DoNotRescale", NULL)));
    assert_null(member(r.out, "Size", NULL));
    assert_null(member(r.out, "Taxonomy", NULL));
    expect_json(member(r.out, "Defaults", NULL),
                "['Diffuse', 'Ambient', 'Specular', 'Shininess', 'Emission', 'Alpha', 'Overlay', "
                "'DoNotRescale']");
    want_str(member(r.out, "Profile", NULL), "phong", "Profile");
    expect_single(&r.report, "no diffuse", IDM_WARNING, "R-PAR-1", "/Diffuse");
    done(&r);
}

struct diffuse_case {
    const char *material_q;
    double diffuse[3];
    double ambient;
};

static const struct diffuse_case diffuse_cases[] = {
    /* Diffuse from the std diffuse image's mean (0.6, 0.4, 0.2), not the low one's;
     * Ambient 0.3 * 0.6 + 0.59 * 0.4 + 0.11 * 0.2 = 0.18 + 0.236 + 0.022 = 0.438 */
    {"{'DiffuseMap': 'Oak', 'Size': {'Width': 1, 'Height': 1}}", {0.6, 0.4, 0.2}, 0.438},
    /* R-TEX-8's example (127, 244, 124) / 255 as Diffuse:
     * 0.3 * 127/255 + 0.59 * 244/255 + 0.11 * 124/255 = (38.1 + 143.96 + 13.64) / 255
     * = 195.7 / 255 = 0.767450980392157 */
    {"{'Diffuse': {'Red': 0.4980392156862745, 'Green': 0.9568627450980393, 'Blue': "
     "0.48627450980392156}}",
     {127 / 255.0, 244 / 255.0, 124 / 255.0},
     195.7 / 255},
    /* a given Ambient stays, even off the rule (validation warns about that) */
    {"{'Diffuse': {'Red': 1, 'Green': 1, 'Blue': 1}, 'Ambient': 0.2}", {1, 1, 1}, 0.2},
    /* a given Diffuse wins over the texture's mean */
    {"{'Diffuse': {'Red': 0, 'Green': 0, 'Blue': 1}, 'DiffuseMap': 'Oak', 'Size': {'Width': 1, "
     "'Height': 1}}",
     {0, 0, 1},
     0.11},
};

static void
defaults_diffuse_ambient(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof diffuse_cases / sizeof diffuse_cases[0]; i++) {
        struct run r;
        run(&r, diffuse_cases[i].material_q, NULL);
        const double *d = diffuse_cases[i].diffuse;
        want_rgb(r.out, "Diffuse", d[0], d[1], d[2]);
        want_num(r.out, "Ambient", NULL, diffuse_cases[i].ambient);
        expect_single(&r.report, diffuse_cases[i].material_q, IDM_WARNING, NULL, NULL);
        done(&r);
    }
}

/* R-TAX-1: the defaults of the class fill in; an invalid taxonomy is left out, warned. */
static void
taxonomy_defaults(void **state)
{
    (void)state;
    struct run r;
    run(&r, "{'Diffuse': {'Red': 1, 'Green': 1, 'Blue': 1}}", "{'Taxonomy': {'mat': 'velv'}}");
    expect_json(member(r.out, "Taxonomy", NULL), "{'mat': 'velv', 'rou': 0.5, 'fre': 1}");
    done(&r);
    run(&r, "{'Diffuse': {'Red': 1, 'Green': 1, 'Blue': 1}}",
        "{'Taxonomy': {'mat': 'alu', 'col': '0.1, 0.2, 0.3', 'rou': '0.25'}}");
    expect_json(member(r.out, "Taxonomy", NULL),
                "{'mat': 'alu', 'rou': 0.25, 'bri': 0.5, 'col': '0.1, 0.2, 0.3'}");
    done(&r);
    run(&r, "{'Diffuse': {'Red': 1, 'Green': 1, 'Blue': 1}}", "{'Taxonomy': {'mat': 'unobtain'}}");
    assert_null(member(r.out, "Taxonomy", NULL));
    expect_single(&r.report, "bad taxonomy", IDM_WARNING, "R-TAX-1", "/Taxonomy");
    done(&r);
}

/* ---- mappings -------------------------------------------------------------------------- */

struct map_case {
    const char *rule; /* what the case shows */
    const char *material_q;
    const char *meta_q;
    bool has_patch;
    double patch[2];
    const char *param;
    const char *source;
    const char *name; /* MappingName, NULL: none */
    double ts, tt, rot, ss, st;
    const char *warn_rule; /* NULL: no warning */
};

#define M(x) "{" D1 x "}"
#define D1 "'Diffuse': {'Red': 0.5, 'Green': 0.5, 'Blue': 0.5}, "

static const struct map_case map_cases[] = {
    /* R-MAP-4: the texture's mapping over the material's */
    {"R-MAP-4",
     M("'DiffuseMap': 'OakMapped', 'Mapping': 'MatMap'"),
     NULL,
     false,
     {0},
     "DiffuseMap",
     "texture",
     "TexMap",
     0.5,
     0,
     0,
     1,
     1,
     NULL},
    {"R-MAP-4 inline",
     M("'DiffuseMap': 'OakInline', 'Mapping': 'MatMap'"),
     NULL,
     false,
     {0},
     "DiffuseMap",
     "texture",
     NULL,
     0,
     0,
     0,
     3,
     1,
     NULL},
    /* R-MAP-4: a texture without one uses the material's */
    {"R-MAP-4 fallback",
     M("'DiffuseMap': 'Oak', 'Mapping': 'MatMap'"),
     NULL,
     false,
     {0},
     "DiffuseMap",
     "material",
     "MatMap",
     0,
     0,
     0,
     2,
     2,
     NULL},
    {"R-MAP-1 defaults",
     M("'DiffuseMap': 'Oak', 'Mapping': {'Rotation': 30}"),
     NULL,
     false,
     {0},
     "DiffuseMap",
     "material",
     NULL,
     0,
     0,
     30,
     1,
     1,
     NULL},
    {"no mapping at all",
     M("'DiffuseMap': 'Oak'"),
     NULL,
     false,
     {0},
     "DiffuseMap",
     "default",
     NULL,
     0,
     0,
     0,
     1,
     1,
     "R-PROF-1"},
    /* R-META-2: DeltaMapping for both delta maps, over the texture's own (7) and not chained
     * with the material's (2): ScaleS 10, not 20 */
    {"R-META-2 diffuse delta",
     M("'DiffuseDeltaMap': 'Delta', 'Mapping': 'MatMap'"),
     "{'DeltaMapping': 'DeltaMap'}",
     false,
     {0},
     "DiffuseDeltaMap",
     "DeltaMapping",
     "DeltaMap",
     0,
     0,
     0,
     10,
     10,
     NULL},
    {"R-META-2 roughness delta",
     M("'RoughnessDeltaMap': 'Delta', 'Mapping': 'MatMap'"),
     "{'DeltaMapping': 'DeltaMap'}",
     false,
     {0},
     "RoughnessDeltaMap",
     "DeltaMapping",
     "DeltaMap",
     0,
     0,
     0,
     10,
     10,
     NULL},
    /* R-META-2 only binds the delta maps: the diffuse map keeps the material's */
    {"R-META-2 not for others",
     M("'DiffuseMap': 'Oak', 'Mapping': 'MatMap'"),
     "{'DeltaMapping': 'DeltaMap'}",
     false,
     {0},
     "DiffuseMap",
     "material",
     "MatMap",
     0,
     0,
     0,
     2,
     2,
     NULL},
    /* without a DeltaMapping a delta map is an ordinary map: its texture's (ScaleS 7) */
    {"delta without DeltaMapping",
     M("'DiffuseDeltaMap': 'Delta', 'Mapping': 'MatMap'"),
     NULL,
     false,
     {0},
     "DiffuseDeltaMap",
     "texture",
     NULL,
     0,
     0,
     0,
     7,
     1,
     NULL},
    /* R-META-3: SheenMapping, not chained */
    {"R-META-3",
     M("'SheenMap': 'Sheen', 'Mapping': 'MatMap'"),
     "{'SheenMapping': 'SheenMap1', 'DeltaMapping': 'DeltaMap'}",
     false,
     {0},
     "SheenMap",
     "SheenMapping",
     "SheenMap1",
     0,
     0,
     45,
     1,
     1,
     NULL},
    /* R-META-3: without a SheenMapping the DeltaMapping */
    {"R-META-3 fallback",
     M("'SheenMap': 'Sheen', 'Mapping': 'MatMap'"),
     "{'DeltaMapping': 'DeltaMap'}",
     false,
     {0},
     "SheenMap",
     "DeltaMapping",
     "DeltaMap",
     0,
     0,
     0,
     10,
     10,
     NULL},
    /* neither: the sheen map is an ordinary map, the material's mapping (R-MAP-4) */
    {"sheen, neither",
     M("'SheenMap': 'Sheen', 'Mapping': 'MatMap'"),
     NULL,
     false,
     {0},
     "SheenMap",
     "material",
     "MatMap",
     0,
     0,
     0,
     2,
     2,
     NULL},
    /* R-SIZE-1, R-MAP-3: Size 0.6 x 0.3 m on a 0.4 x 0.6 m patch:
     * ScaleS = 0.6 / 0.4 = 1.5, ScaleT = 0.3 / 0.6 = 0.5 */
    {"R-SIZE-1",
     M("'DiffuseMap': 'Oak', 'Size': {'Width': 0.6, 'Height': 0.3}"),
     NULL,
     true,
     {0.4, 0.6},
     "DiffuseMap",
     "generated",
     NULL,
     0,
     0,
     0,
     1.5,
     0.5,
     NULL},
    /* R-TEX-7: the texture's PatchSize 0.4 x 0.5 m on a 0.8 x 0.25 m patch:
     * ScaleS = 0.4 / 0.8 = 0.5, ScaleT = 0.5 / 0.25 = 2 */
    {"R-TEX-7",
     M("'DiffuseMap': 'Patch'"),
     NULL,
     true,
     {0.8, 0.25},
     "DiffuseMap",
     "generated",
     NULL,
     0,
     0,
     0,
     0.5,
     2,
     NULL},
    /* the material's Size before the texture's PatchSize: 1.5, 0.5 as above */
    {"Size over PatchSize",
     M("'DiffuseMap': 'Patch', 'Size': {'Width': 0.6, 'Height': 0.3}"),
     NULL,
     true,
     {0.4, 0.6},
     "DiffuseMap",
     "generated",
     NULL,
     0,
     0,
     0,
     1.5,
     0.5,
     NULL},
    /* an explicit Mapping is not overridden by the size */
    {"Mapping over Size",
     M("'DiffuseMap': 'Oak', 'Mapping': 'MatMap', 'Size': {'Width': 0.6, "
       "'Height': 0.3}"),
     NULL,
     true,
     {0.4, 0.6},
     "DiffuseMap",
     "material",
     "MatMap",
     0,
     0,
     0,
     2,
     2,
     NULL},
    /* a delta map without DeltaMapping is generated too: Size 1 x 1 on 0.5 x 0.25:
     * ScaleS = 1 / 0.5 = 2, ScaleT = 1 / 0.25 = 4 */
    {"generated delta",
     M("'RoughnessDeltaMap': 'Delta2', 'Size': {'Width': 1, 'Height': 1}"),
     NULL,
     true,
     {0.5, 0.25},
     "RoughnessDeltaMap",
     "generated",
     NULL,
     0,
     0,
     0,
     2,
     4,
     NULL},
    /* a texture that is not there: the map is left out */
    {"missing texture",
     M("'RoughnessDeltaMap': 'Oak2'"),
     NULL,
     false,
     {0},
     "RoughnessDeltaMap",
     NULL,
     NULL,
     0,
     0,
     0,
     0,
     0,
     "R-ENT-2"},
    /* R-META-4: DoNotRescale: no generated mapping */
    {"R-META-4",
     M("'DiffuseMap': 'Oak', 'Size': {'Width': 0.6, 'Height': 0.3}"),
     "{'DoNotRescale': true}",
     true,
     {0.4, 0.6},
     "DiffuseMap",
     "default",
     NULL,
     0,
     0,
     0,
     1,
     1,
     NULL},
    {"R-META-4 false",
     M("'DiffuseMap': 'Oak', 'Size': {'Width': 0.6, 'Height': 0.3}"),
     "{'DoNotRescale': false}",
     true,
     {0.4, 0.6},
     "DiffuseMap",
     "generated",
     NULL,
     0,
     0,
     0,
     1.5,
     0.5,
     NULL},
    /* without the geometry's patch size nothing is generated (the client has Size) */
    {"no patch",
     M("'DiffuseMap': 'Oak', 'Size': {'Width': 0.6, 'Height': 0.3}"),
     NULL,
     false,
     {0},
     "DiffuseMap",
     "default",
     NULL,
     0,
     0,
     0,
     1,
     1,
     NULL},
    /* a mapping name that resolves to nothing: warned, the next candidate applies */
    {"dangling material mapping",
     M("'DiffuseMap': 'Oak', 'Mapping': 'Nope'"),
     NULL,
     false,
     {0},
     "DiffuseMap",
     "default",
     NULL,
     0,
     0,
     0,
     1,
     1,
     "R-ENT-2"},
    {"dangling texture mapping",
     M("'DiffuseMap': 'Dangling', 'Mapping': 'MatMap'"),
     NULL,
     false,
     {0},
     "DiffuseMap",
     "material",
     "MatMap",
     0,
     0,
     0,
     2,
     2,
     "R-ENT-2"},
    /* names are case-tolerant (R-NAME-2) */
    {"case-tolerant",
     M("'DiffuseMap': 'oAK', 'Mapping': 'matmap'"),
     NULL,
     false,
     {0},
     "DiffuseMap",
     "material",
     "MatMap",
     0,
     0,
     0,
     2,
     2,
     NULL},
};

static void
mappings(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof map_cases / sizeof map_cases[0]; i++) {
        const struct map_case *c = &map_cases[i];
        struct run r;
        run_full(&r, c->material_q, c->meta_q, IDM_PROFILE_ALL, c->has_patch, c->patch[0],
                 c->patch[1]);
        print_message("case %s\n", c->rule);
        const cJSON *entry = member(r.out, c->param, NULL);
        if (!c->source) {
            assert_null(entry);
        } else {
            assert_non_null(entry);
            want_str(member(entry, "MappingSource", NULL), c->source, c->rule);
            if (c->name)
                want_str(member(entry, "MappingName", NULL), c->name, c->rule);
            else
                assert_null(member(entry, "MappingName", NULL));
            const cJSON *m = member(entry, "Mapping", NULL);
            want_num(m, "TranslationS", NULL, c->ts);
            want_num(m, "TranslationT", NULL, c->tt);
            want_num(m, "Rotation", NULL, c->rot);
            want_num(m, "ScaleS", NULL, c->ss);
            want_num(m, "ScaleT", NULL, c->st);
            assert_int_equal(cJSON_GetArraySize(m), 5);
        }
        if (c->warn_rule) {
            if (!r.report.count || strcmp(r.report.issues[0].rule, c->warn_rule) != 0) {
                dump_report(&r.report);
                fail_msg("case %s: want a warning %s", c->rule, c->warn_rule);
            }
        } else {
            expect_single(&r.report, c->rule, IDM_WARNING, NULL, NULL);
        }
        done(&r);
    }
}

/* The map entry as a whole: texture, map, images with their sizes. */
static void
map_entry_shape(void **state)
{
    (void)state;
    struct run r;
    run_full(&r, M("'DiffuseMap': 'Patch'"), NULL, IDM_PROFILE_ALL, true, 0.8, 0.25);
    expect_json(member(r.out, "DiffuseMap", NULL),
                "{'Texture': 'Patch', 'Map': 'diffuse', 'Mapping': {'TranslationS': 0, "
                "'TranslationT': 0, 'Rotation': 0, 'ScaleS': 0.5, 'ScaleT': 2}, "
                "'MappingSource': 'generated', 'GeneratedFrom': 'PatchSize', "
                "'Images': [{'Res': 'std', 'Width': 2048, 'Height': 2048}]}");
    done(&r);
    /* the texture's stored spelling, not the reference's */
    run(&r, M("'NormalMap': 'oak'"), NULL);
    want_str(member(r.out, "NormalMap", "Texture"), "Oak", "Texture");
    want_str(member(r.out, "NormalMap", "Map"), "normals", "Map");
    done(&r);
}

/* What cannot be resolved is left out, with a warning naming it. */
static void
unresolved_maps(void **state)
{
    (void)state;
    struct run r;
    run(&r, M("'DiffuseMap': 'Missing'"), NULL);
    assert_null(member(r.out, "DiffuseMap", NULL));
    expect_single(&r.report, "missing texture", IDM_WARNING, "R-ENT-2", "/DiffuseMap");
    done(&r);
    run(&r, M("'NormalMap': 'Empty'"), NULL);
    assert_null(member(r.out, "NormalMap", NULL));
    expect_single(&r.report, "no image", IDM_WARNING, "R-TEX-5", "/NormalMap");
    /* without its only pbr map the material is phong */
    want_str(member(r.out, "Profile", NULL), "phong", "Profile");
    done(&r);
    /* a DiffuseMap without images gives no mean: Diffuse falls back to grey */
    run(&r, "{'DiffuseMap': 'Empty'}", NULL);
    want_rgb(r.out, "Diffuse", 0.8, 0.8, 0.8);
    assert_non_null(find_issue(&r.report, IDM_WARNING, "R-PAR-1", "/Diffuse"));
    done(&r);
}

/* ---- profiles (R-PROF) ----------------------------------------------------------------- */

static void
profile_rule(void **state)
{
    (void)state;
    struct {
        const char *material_q, *meta_q, *want;
    } cases[] = {
        {"{}", NULL, "phong"},
        {"{'DiffuseMap': 'Oak'}", NULL, "phong"},
        {"{'Diffuse': {'Red': 1, 'Green': 1, 'Blue': 1}, 'Shininess': 40}", NULL, "phong"},
        {"{}", "{'Taxonomy': {'mat': 'oak'}}", "phong"},
        {"{'NormalMap': 'Oak'}", NULL, "pbr"},
        {"{'RoughnessMap': 'Oak'}", NULL, "pbr"},
        {"{'MetalnessMap': 'Oak'}", NULL, "pbr"},
        {"{'SheenMap': 'Sheen'}", NULL, "pbr"},
        {"{'AlphaMap': 'Sheen', 'Overlay': true}", NULL, "pbr"},
        {"{'DiffuseDeltaMap': 'Delta'}", NULL, "pbr"},
        {"{'RoughnessDeltaMap': 'Delta'}", NULL, "pbr"},
        {"{'DiffuseMap': 'Oak'}", "{'RoughnessMap': 'Oak'}", "pbr"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cJSON *m = parse_q(cases[i].material_q);
        cJSON *meta = cases[i].meta_q ? parse_q(cases[i].meta_q) : NULL;
        if (strcmp(idm_material_profile(m, meta), cases[i].want) != 0)
            fail_msg("case %zu %s: want %s", i, cases[i].material_q, cases[i].want);
        cJSON_Delete(m);
        cJSON_Delete(meta);
    }
}

/* The Phong view: only the scalar parameters, Size and the diffuse map (R-PROF-1). */
static void
phong_view(void **state)
{
    (void)state;
    struct run r;
    run_full(&r,
             "{'Name': 'Velvet', 'Diffuse': {'Red': 0.5, 'Green': 0.5, 'Blue': 0.5}, "
             "'DiffuseMap': 'Oak', 'NormalMap': 'Oak', 'SheenMap': 'Sheen', "
             "'Size': {'Width': 0.5, 'Height': 0.5}}",
             "{'Taxonomy': {'mat': 'velv'}, 'Overlay': true}", IDM_PROFILE_PHONG, true, 1, 1);
    const char *want[] = {"Name",      "Profile",    "Ambient", "Diffuse", "Specular",
                          "Shininess", "Emission",   "Alpha",   "Overlay", "DoNotRescale",
                          "Size",      "DiffuseMap", "Defaults"};
    assert_int_equal(cJSON_GetArraySize(r.out), sizeof want / sizeof want[0]);
    for (size_t i = 0; i < sizeof want / sizeof want[0]; i++)
        if (!member(r.out, want[i], NULL))
            fail_msg("the Phong view lacks %s", want[i]);
    /* the classification stays the material's */
    want_str(member(r.out, "Profile", NULL), "pbr", "Profile");
    /* true scale is kept: 0.5 / 1 */
    want_num(member(r.out, "DiffuseMap", NULL), "Mapping", "ScaleS", 0.5);
    expect_single(&r.report, "phong view", IDM_WARNING, NULL, NULL);
    done(&r);
}

/* R-PROF-1: "Die Massstabskorrektheit der Textur wird aber dennoch benoetigt." */
static void
phong_true_scale_warning(void **state)
{
    (void)state;
    struct {
        const char *material_q, *meta_q;
        enum idm_profile profile;
        bool warns;
    } cases[] = {
        {M("'DiffuseMap': 'Oak'"), NULL, IDM_PROFILE_ALL, true},
        {M("'DiffuseMap': 'Oak', 'Size': {'Width': 1, 'Height': 1}"), NULL, IDM_PROFILE_ALL, false},
        {M("'DiffuseMap': 'Oak', 'Mapping': 'MatMap'"), NULL, IDM_PROFILE_ALL, false},
        {M("'DiffuseMap': 'Oak'"), "{'Mapping': {'ScaleS': 2}}", IDM_PROFILE_ALL, false},
        {M("'DiffuseMap': 'OakMapped'"), NULL, IDM_PROFILE_ALL, false}, /* texture's Mapping */
        {M("'DiffuseMap': 'Patch'"), NULL, IDM_PROFILE_ALL, false},     /* texture's PatchSize */
        {M("'DiffuseMap': 'Oak'"), "{'DoNotRescale': true}", IDM_PROFILE_ALL, false},
        {M("'DiffuseMap': 'Oak', 'NormalMap': 'Oak'"), NULL, IDM_PROFILE_ALL, false}, /* pbr */
        {M("'DiffuseMap': 'Oak', 'NormalMap': 'Oak'"), NULL, IDM_PROFILE_PHONG, true},
        {"{" D1 "'Alpha': 1}", NULL, IDM_PROFILE_ALL, false}, /* no diffuse map */
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct run r;
        run_full(&r, cases[i].material_q, cases[i].meta_q, cases[i].profile, false, 0, 0);
        if (cases[i].warns)
            expect_single(&r.report, cases[i].material_q, IDM_WARNING, "R-PROF-1", "/DiffuseMap");
        else
            expect_single(&r.report, cases[i].material_q, IDM_WARNING, NULL, NULL);
        done(&r);
    }
}

static void
bad_arguments(void **state)
{
    (void)state;
    struct fixture f;
    fixture_init(&f);
    struct idm_render_lookup lookup = fixture_lookup(&f);
    struct idm_report report;
    idm_report_init(&report, 0);
    cJSON *m = parse_q("{}"), *out = (cJSON *)1;
    struct idm_render_options zero_patch = {IDM_PROFILE_ALL, true, {0, 1}};
    assert_int_equal(idm_material_effective(m, NULL, &lookup, &zero_patch, &out, &report),
                     IDM_BADARG);
    assert_null(out);
    assert_int_equal(idm_material_effective(NULL, NULL, &lookup, NULL, &out, &report), IDM_BADARG);
    assert_int_equal(idm_material_effective(m, NULL, NULL, NULL, &out, &report), IDM_BADARG);
    assert_string_equal(idm_material_profile(NULL, NULL), "phong");
    cJSON_Delete(m);
    idm_report_cleanup(&report);
    fixture_cleanup(&f);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(metamaterial_merge),
        cmocka_unit_test(defaults_nothing_given),
        cmocka_unit_test(defaults_diffuse_ambient),
        cmocka_unit_test(taxonomy_defaults),
        cmocka_unit_test(mappings),
        cmocka_unit_test(map_entry_shape),
        cmocka_unit_test(unresolved_maps),
        cmocka_unit_test(profile_rule),
        cmocka_unit_test(phong_view),
        cmocka_unit_test(phong_true_scale_warning),
        cmocka_unit_test(bad_arguments),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
