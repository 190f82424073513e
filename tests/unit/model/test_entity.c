/*
 * idm_entity: every rule the entity validator enforces, valid and invalid, at the
 * boundaries (table-driven); the report (all issues at once, pointers, cap); references;
 * taxonomy defaults; the metamaterial merge.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "model_test.h"
#include "idm_entity.h"

/* A valid Diffuse, so that material cases do not also warn about its absence. */
#define D "'Diffuse': {'Red': 0.5, 'Green': 0.5, 'Blue': 0.5}"
#define N16 "abcdefghijklmnop"
#define N128 N16 N16 N16 N16 N16 N16 N16 N16

#define E IDM_ERROR
#define W IDM_WARNING
#define MAT IDM_MATERIAL
#define META IDM_METAMATERIAL
#define MAP IDM_MAPPING
#define TEX IDM_TEXTURE

struct vcase {
    enum idm_kind kind;
    const char *json;    /* ' for " */
    const char *rule;    /* NULL: no issue at all */
    const char *pointer; /* of the one issue */
    enum idm_severity severity;
};

static const struct vcase cases[] = {
    /* R-PAR-1 ranges of the material parameters */
    {MAT, "{" D "}", NULL, NULL, E},
    {MAT, "{" D ", 'Shininess': 1}", NULL, NULL, E},
    {MAT, "{" D ", 'Shininess': 128.5}", NULL, NULL, E},
    {MAT, "{" D ", 'Shininess': 0.999}", "R-PAR-1", "/Shininess", E},
    {MAT, "{" D ", 'Shininess': 0}", "R-PAR-1", "/Shininess", E},
    {MAT, "{" D ", 'Alpha': 0}", "R-PAR-1", "/Alpha", W}, /* "only in exceptional cases" */
    {MAT, "{" D ", 'Alpha': 0.999}", "R-PAR-1", "/Alpha", W},
    {MAT, "{" D ", 'Alpha': 1}", NULL, NULL, E},
    {MAT, "{" D ", 'Alpha': 1.0001}", "R-PAR-1", "/Alpha", E},
    {MAT, "{" D ", 'Alpha': -0.0001}", "R-PAR-1", "/Alpha", E},
    {MAT, "{" D ", 'Ambient': 0.5}", NULL, NULL, E},
    {MAT, "{" D ", 'Ambient': 1.1}", "R-PAR-1", "/Ambient", E},
    {MAT, "{'Diffuse': {'Red': 1.0, 'Green': 0, 'Blue': 0}}", NULL, NULL, E},
    {MAT, "{'Diffuse': {'Red': -0.0001, 'Green': 0, 'Blue': 0}}", "R-PAR-1", "/Diffuse/Red", E},
    {MAT, "{'Diffuse': {'Red': 0, 'Green': 1.0001, 'Blue': 0}}", "R-PAR-1", "/Diffuse/Green", E},
    {MAT, "{" D ", 'Specular': {'Red': 1, 'Green': 1, 'Blue': 1}}", NULL, NULL, E},
    {MAT, "{" D ", 'Specular': {'Red': 1, 'Green': 1, 'Blue': 2}}", "R-PAR-1", "/Specular/Blue", E},
    {MAT, "{" D ", 'Emission': {'Red': 0, 'Green': 0, 'Blue': -1}}", "R-PAR-1", "/Emission/Blue",
     E},
    /* shape of the colour objects: all three channels, nothing else (R-IDX-1) */
    {MAT, "{" D ", 'Specular': {'Red': 1, 'Green': 1}}", "R-IDX-1", "/Specular/Blue", E},
    {MAT, "{" D ", 'Specular': {'Red': 1, 'Green': 1, 'Blue': 1, 'Alpha': 1}}", "R-IDX-1",
     "/Specular/Alpha", E},
    {MAT, "{" D ", 'Specular': 'white'}", "R-IDX-1", "/Specular", E},
    {MAT, "{" D ", 'Shininess': '0.5'}", "R-IDX-1", "/Shininess", E},
    {MAT, "{" D ", 'Alpha': null}", "R-IDX-1", "/Alpha", E},
    /* should-rules of R-PAR as warnings: the data is kept */
    {MAT, "{" D ", 'Ambient': 0.55}", NULL, NULL, E},
    {MAT, "{" D ", 'Ambient': 0.45}", NULL, NULL, E},
    {MAT, "{" D ", 'Ambient': 0.65}", "R-PAR-1", "/Ambient", W},
    {MAT, "{" D ", 'Ambient': 0.3}", "R-PAR-1", "/Ambient", W},
    {MAT, "{" D ", 'Emission': {'Red': 0, 'Green': 0, 'Blue': 0}}", NULL, NULL, E},
    {MAT, "{" D ", 'Emission': {'Red': 0.1, 'Green': 0, 'Blue': 0}}", "R-PAR-1", "/Emission", W},
    {MAT, "{'DiffuseMap': 'OakTex'}", "R-PAR-1", "/Diffuse", W},
    {MAT, "{}", "R-PAR-1", "/Diffuse", W},
    /* R-NAME-1 on the entity's Name and on references */
    {MAT, "{'Name': 'Oak_natural-01', " D "}", NULL, NULL, E},
    {MAT, "{'Name': '" N128 "', " D "}", NULL, NULL, E},
    {MAT, "{'Name': '" N128 "x', " D "}", "R-API-NAME-LENGTH", "/Name", E},
    {MAT, "{" D ", 'NormalMap': '" N128 "x'}", "R-API-NAME-LENGTH", "/NormalMap", E},
    {MAT, "{'Name': 'W\xc3\xa4lder', " D "}", "R-NAME-1", "/Name", E},
    {MAT, "{'Name': 'Eiche hell', " D "}", "R-NAME-1", "/Name", E},
    {MAT, "{'Name': 'oak.tex', " D "}", "R-NAME-1", "/Name", E},
    {MAT, "{'Name': '', " D "}", "R-NAME-1", "/Name", E},
    {MAT, "{'Name': 7, " D "}", "R-IDX-1", "/Name", E},
    {MAT,
     "{" D ", 'DiffuseMap': 'a', 'RoughnessMap': 'b', 'MetalnessMap': 'c', 'NormalMap': 'd', "
     "'SheenMap': 'e', 'DiffuseDeltaMap': 'g', 'RoughnessDeltaMap': 'h', "
     "'Metamaterial': 'i', 'Mapping': 'j'}",
     NULL, NULL, E},
    /* an AlphaMap at all is an exceptional case (R-PAR-1 should); Overlay is the material's too */
    {MAT, "{" D ", 'AlphaMap': 'f', 'Overlay': true}", "R-PAR-1", "/AlphaMap", W},
    {MAT, "{" D ", 'Overlay': false}", NULL, NULL, E},
    {MAT, "{" D ", 'Overlay': 'yes'}", "R-IDX-1", "/Overlay", E},
    {MAT, "{" D ", 'NormalMap': 'oak normals'}", "R-NAME-1", "/NormalMap", E},
    {MAT, "{" D ", 'Metamaterial': 'Holz.meta'}", "R-NAME-1", "/Metamaterial", E},
    {MAT, "{" D ", 'DiffuseMap': 3}", "R-IDX-1", "/DiffuseMap", E},
    {MAT, "{" D ", 'SheenMap': {'Name': 'x'}}", "R-IDX-1", "/SheenMap", E},
    /* R-MAP-1: inline mapping or a mapping's name; scales not 0, negative ones mirror */
    {MAT,
     "{" D ", 'Mapping': {'TranslationS': -0.25, 'TranslationT': 3, 'Rotation': 90, "
     "'ScaleS': 2, 'ScaleT': 0.5}}",
     NULL, NULL, E},
    {MAT, "{" D ", 'Mapping': {}}", NULL, NULL, E},
    {MAT, "{" D ", 'Mapping': {'ScaleS': 0}}", "R-MAP-1", "/Mapping/ScaleS", E},
    {MAT, "{" D ", 'Mapping': {'ScaleT': -1}}", NULL, NULL, E},
    {MAT, "{" D ", 'Mapping': {'ScaleS': -0.000001, 'ScaleT': -2.5}}", NULL, NULL, E},
    {MAT, "{" D ", 'Mapping': {'ScaleT': 0.0}}", "R-MAP-1", "/Mapping/ScaleT", E},
    {MAT, "{" D ", 'Mapping': {'ScaleT': -0}}", "R-MAP-1", "/Mapping/ScaleT", E},
    {MAT, "{" D ", 'Mapping': {'ScaleS': 0.000001}}", NULL, NULL, E},
    {MAT, "{" D ", 'Mapping': {'Name': 'Brick'}}", "R-IDX-1", "/Mapping/Name", E},
    {MAT, "{" D ", 'Mapping': {'Rotation': '90'}}", "R-IDX-1", "/Mapping/Rotation", E},
    {MAT, "{" D ", 'Mapping': 5}", "R-IDX-1", "/Mapping", E},
    {MAT, "{" D ", 'Mapping': 'brick wall'}", "R-NAME-1", "/Mapping", E},
    /* R-SIZE-1: absolute size in metres */
    {MAT, "{" D ", 'Size': {'Width': 0.4, 'Height': 0.5}}", NULL, NULL, E},
    {MAT, "{" D ", 'Size': {'Width': 0, 'Height': 0.5}}", "R-SIZE-1", "/Size/Width", E},
    {MAT, "{" D ", 'Size': {'Width': 0.4}}", "R-IDX-1", "/Size/Height", E},
    /* R-IDX-1: no mass assignment; Taxonomy ("ein besonderer Metamaterial-Parameter"),
     * DoNotRescale, DeltaMapping and SheenMapping belong to the metamaterial only */
    {MAT, "{" D ", 'Foo': 1}", "R-IDX-1", "/Foo", E},
    {MAT, "{" D ", 'shininess': 2}", "R-IDX-1", "/shininess", E},
    {MAT, "{" D ", 'Taxonomy': {'mat': 'oak'}}", "R-IDX-1", "/Taxonomy", E},
    {MAT, "{" D ", 'DoNotRescale': true}", "R-IDX-1", "/DoNotRescale", E},
    {MAT, "{" D ", 'DeltaMapping': 'Big'}", "R-IDX-1", "/DeltaMapping", E},
    {MAT, "{" D ", 'a/b~c': 1}", "R-IDX-1", "/a~1b~0c", E},
    {MAT, "{" D ", 'Alpha': 1, 'Alpha': 0.5}", "R-IDX-1", "/Alpha", E},
    {MAT, "{" D ", 'Extensions': {'vendor': {'x': [1, 'y', null]}}}", NULL, NULL, E},
    {MAT, "{" D ", 'Extensions': [1]}", "R-IDX-1", "/Extensions", E},
    {MAT, "[]", "R-IDX-1", "", E},
    {MAT, "'Oak'", "R-IDX-1", "", E},

    /* metamaterial members (R-META) */
    {META, "{}", NULL, NULL, E},
    {META,
     "{'Name': 'Wood', 'DiffuseDeltaMap': 'b', 'NormalMap': 'c', "
     "'RoughnessDeltaMap': 'd', 'RoughnessMap': 'e', 'SheenMap': 'f', 'DeltaMapping': 'g', "
     "'SheenMapping': 'h', 'DoNotRescale': true, 'Overlay': false, 'Extensions': {}}",
     NULL, NULL, E},
    /* every material component too ("alle der oben genannten Komponenten"), same checks */
    {META,
     "{'Ambient': 0.5, " D ", 'Specular': {'Red': 1, 'Green': 1, 'Blue': 1}, 'Shininess': 20, "
     "'Emission': {'Red': 0, 'Green': 0, 'Blue': 0}, 'Alpha': 1, 'DiffuseMap': 'a', "
     "'MetalnessMap': 'm', 'Mapping': {'ScaleS': -2}, 'Size': {'Width': 0.4, 'Height': 0.5}}",
     NULL, NULL, E},
    {META, "{'Mapping': 'Brick'}", NULL, NULL, E},
    {META, "{'Ambient': 1.5}", "R-PAR-1", "/Ambient", E},
    {META, "{'Diffuse': {'Red': 0, 'Green': 2, 'Blue': 0}}", "R-PAR-1", "/Diffuse/Green", E},
    {META, "{'Specular': {'Red': 0, 'Green': 0}}", "R-IDX-1", "/Specular/Blue", E},
    {META, "{'Shininess': 0.5}", "R-PAR-1", "/Shininess", E},
    {META, "{'Emission': {'Red': 0, 'Green': 0, 'Blue': 1.5}}", "R-PAR-1", "/Emission/Blue", E},
    {META, "{'Alpha': -1}", "R-PAR-1", "/Alpha", E},
    {META, "{'DiffuseMap': 'a b'}", "R-NAME-1", "/DiffuseMap", E},
    {META, "{'MetalnessMap': 5}", "R-IDX-1", "/MetalnessMap", E},
    {META, "{'Mapping': {'ScaleT': 0}}", "R-MAP-1", "/Mapping/ScaleT", E},
    {META, "{'Size': {'Width': 1, 'Height': 0}}", "R-SIZE-1", "/Size/Height", E},
    {META, "{'Metamaterial': 'Other'}", "R-IDX-1", "/Metamaterial", E},
    /* and the should-rules on its own values, except that it need not carry a Diffuse */
    {META, "{" D ", 'Ambient': 0.9}", "R-PAR-1", "/Ambient", W},
    {META, "{'Emission': {'Red': 1, 'Green': 1, 'Blue': 1}}", "R-PAR-1", "/Emission", W},
    {META, "{'Alpha': 0.5}", "R-PAR-1", "/Alpha", W},
    {META, "{'AlphaMap': 'a', 'Overlay': true}", "R-PAR-1", "/AlphaMap", W},
    {META, "{'AlphaMap': 'a'}", "R-PAR-1", "/AlphaMap", W},
    {META, "{'DoNotRescale': 'yes'}", "R-IDX-1", "/DoNotRescale", E},
    {META, "{'Overlay': 1}", "R-IDX-1", "/Overlay", E},
    {META, "{'DeltaMapping': {'ScaleS': 4}}", "R-IDX-1", "/DeltaMapping", E},
    {META, "{'SheenMapping': 'big scale'}", "R-NAME-1", "/SheenMapping", E},
    {META, "{'Taxonomy': 'oak'}", "R-IDX-1", "/Taxonomy", E},

    /* R-TAX-1, class by class: an allowed and a forbidden coa and property, ranges */
    {META, "{'Taxonomy': {'mat': 'oak'}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'teak', 'coa': 'wa', 'rou': 0, 'bri': 1, 'con': 0.5}}", NULL, NULL,
     E},
    {META, "{'Taxonomy': {'mat': 'oak', 'coa': 'el'}}", "R-TAX-1", "/Taxonomy/coa", E},
    {META, "{'Taxonomy': {'mat': 'oak', 'fre': 1}}", "R-TAX-1", "/Taxonomy/fre", E},
    {META, "{'Taxonomy': {'mat': 'oak', 'col': '0.5, 0.5, 0.5'}}", "R-TAX-1", "/Taxonomy/col", E},
    {META, "{'Taxonomy': {'mat': 'beech', 'rou': 1.01}}", "R-TAX-1", "/Taxonomy/rou", E},
    {META, "{'Taxonomy': {'mat': 'beech', 'con': -0.01}}", "R-TAX-1", "/Taxonomy/con", E},
    {META, "{'Taxonomy': {'mat': 'alu', 'coa': 'an', 'bri': 0.2, 'col': '0.9, 0.9, 1.0'}}", NULL,
     NULL, E},
    {META, "{'Taxonomy': {'mat': 'chro', 'col': '0,0,0'}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'alu', 'coa': 'wa'}}", "R-TAX-1", "/Taxonomy/coa", E},
    {META, "{'Taxonomy': {'mat': 'alu', 'con': 0.5}}", "R-TAX-1", "/Taxonomy/con", E},
    {META, "{'Taxonomy': {'mat': 'gold', 'col': '1.1, 0, 0'}}", "R-TAX-1", "/Taxonomy/col", E},
    {META, "{'Taxonomy': {'mat': 'gold', 'col': '0.5, 0.5'}}", "R-TAX-1", "/Taxonomy/col", E},
    {META, "{'Taxonomy': {'mat': 'gold', 'col': [0.5, 0.5, 0.5]}}", "R-TAX-1", "/Taxonomy/col", E},
    {META, "{'Taxonomy': {'mat': 'pvc', 'rou': 0.3}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'polye', 'coa': 'nc'}}", "R-TAX-1", "/Taxonomy/coa", E},
    {META, "{'Taxonomy': {'mat': 'pvc', 'bri': 0.5}}", "R-TAX-1", "/Taxonomy/bri", E},
    {META, "{'Taxonomy': {'mat': 'marbl'}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'concr', 'rou': 0.5}}", "R-TAX-1", "/Taxonomy/rou", E},
    {META, "{'Taxonomy': {'mat': 'ceram', 'coa': 'nc'}}", "R-TAX-1", "/Taxonomy/coa", E},
    {META, "{'Taxonomy': {'mat': 'velv', 'rou': 1, 'fre': 2}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'leath', 'fre': 0}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'fabri', 'fre': 2.01}}", "R-TAX-1", "/Taxonomy/fre", E},
    {META, "{'Taxonomy': {'mat': 'fabri', 'ref': 1}}", "R-TAX-1", "/Taxonomy/ref", E},
    {META, "{'Taxonomy': {'mat': 'fabri', 'coa': 'nc'}}", "R-TAX-1", "/Taxonomy/coa", E},
    {META, "{'Taxonomy': {'mat': 'glass', 'ref': 0.01}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'glass', 'ref': 3}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'glass', 'ref': 0.009}}", "R-TAX-1", "/Taxonomy/ref", E},
    {META, "{'Taxonomy': {'mat': 'glass', 'ref': 3.01}}", "R-TAX-1", "/Taxonomy/ref", E},
    {META, "{'Taxonomy': {'mat': 'glass', 'fre': 1}}", "R-TAX-1", "/Taxonomy/fre", E},
    {META, "{'Taxonomy': {'mat': 'paper', 'coa': 'sh'}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'paper', 'coa': 'wa'}}", "R-TAX-1", "/Taxonomy/coa", E},
    {META, "{'Taxonomy': {'mat': 'paper', 'rou': 0.5}}", "R-TAX-1", "/Taxonomy/rou", E},
    {META, "{'Taxonomy': {'rou': 0.5}}", "R-TAX-1", "/Taxonomy/mat", E},
    {META, "{'Taxonomy': {'mat': 'wood'}}", "R-TAX-1", "/Taxonomy/mat", E},
    {META, "{'Taxonomy': {'mat': 'Oak'}}", "R-TAX-1", "/Taxonomy/mat", E},
    {META, "{'Taxonomy': {'mat': 3}}", "R-TAX-1", "/Taxonomy/mat", E},
    {META, "{'Taxonomy': {'mat': 'oak', 'xyz': 1}}", "R-TAX-1", "/Taxonomy/xyz", E},
    {META, "{'Taxonomy': {'mat': 'oak', 'coa': 1}}", "R-TAX-1", "/Taxonomy/coa", E},
    {META, "{'Taxonomy': {'mat': 'oak', 'rou': 0.1, 'rou': 0.2}}", "R-TAX-1", "/Taxonomy/rou", E},
    /* numeric strings are accepted for numeric properties, and range-checked */
    {META, "{'Taxonomy': {'mat': 'oak', 'rou': '0.5', 'bri': ' 1 '}}", NULL, NULL, E},
    {META, "{'Taxonomy': {'mat': 'oak', 'rou': '1.5'}}", "R-TAX-1", "/Taxonomy/rou", E},
    {META, "{'Taxonomy': {'mat': 'oak', 'rou': 'rough'}}", "R-TAX-1", "/Taxonomy/rou", E},
    {META, "{'Taxonomy': {'mat': 'oak', 'rou': '0.5x'}}", "R-TAX-1", "/Taxonomy/rou", E},
    {META, "{'Taxonomy': {'mat': 'oak', 'rou': true}}", "R-TAX-1", "/Taxonomy/rou", E},

    /* mapping entities (R-MAP-1) */
    {MAP, "{}", NULL, NULL, E},
    {MAP,
     "{'Name': 'Brick', 'TranslationS': 0.5, 'TranslationT': -1, 'Rotation': -45, "
     "'ScaleS': 2, 'ScaleT': 0.001, 'Extensions': {'ig': 1}}",
     NULL, NULL, E},
    {MAP, "{'ScaleS': 0}", "R-MAP-1", "/ScaleS", E},
    {MAP, "{'ScaleT': 0}", "R-MAP-1", "/ScaleT", E},
    {MAP, "{'ScaleS': -1, 'ScaleT': -0.5}", NULL, NULL, E},
    {MAP, "{'ScaleS': 1e400}", "R-MAP-1", "/ScaleS", E},
    {MAP, "{'Rotation': 'x'}", "R-IDX-1", "/Rotation", E},
    {MAP, "{'Scale': 2}", "R-IDX-1", "/Scale", E},
    {MAP, "{'Name': 'a b'}", "R-NAME-1", "/Name", E},

    /* textures: R-TEX-7 patch size, StdEdge powers of two (R-TEX-2), 1K/2K advised (R-TEX-6) */
    {TEX, "{}", NULL, NULL, E},
    {TEX,
     "{'Name': 'OakTex', 'Mapping': {'ScaleS': 2}, 'PatchSize': {'Width': 0.4, 'Height': "
     "0.5}, 'StdEdge': 2048}",
     NULL, NULL, E},
    {TEX, "{'Mapping': 'Brick', 'StdEdge': 1024}", NULL, NULL, E},
    {TEX, "{'Mapping': {'ScaleT': 0}}", "R-MAP-1", "/Mapping/ScaleT", E},
    {TEX, "{'StdEdge': 4096}", "R-TEX-6", "/StdEdge", W},
    {TEX, "{'StdEdge': 256}", "R-TEX-6", "/StdEdge", W},
    {TEX, "{'StdEdge': 8192}", "R-TEX-6", "/StdEdge", W},
    {TEX, "{'StdEdge': 128}", "R-TEX-2", "/StdEdge", E},
    {TEX, "{'StdEdge': 16384}", "R-TEX-2", "/StdEdge", E},
    {TEX, "{'StdEdge': 1000}", "R-TEX-2", "/StdEdge", E},
    {TEX, "{'StdEdge': 1024.5}", "R-TEX-2", "/StdEdge", E},
    {TEX, "{'StdEdge': '1024'}", "R-IDX-1", "/StdEdge", E},
    {TEX, "{'PatchSize': {'Width': 0, 'Height': 0.5}}", "R-TEX-7", "/PatchSize/Width", E},
    {TEX, "{'PatchSize': {'Width': 0.4, 'Height': -2}}", "R-TEX-7", "/PatchSize/Height", E},
    {TEX, "{'PatchSize': {'Height': 0.5}}", "R-IDX-1", "/PatchSize/Width", E},
    {TEX, "{'DiffuseMap': 'x'}", "R-IDX-1", "/DiffuseMap", E},
};

static void
test_validate_table(void **state)
{
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct vcase *c = &cases[i];
        cJSON *doc = parse_q(c->json);
        struct idm_report r;
        idm_report_init(&r, 0);
        enum idm_result res = idm_entity_validate(c->kind, doc, false, NULL, &r);
        char what[600];
        snprintf(what, sizeof what, "#%zu %s %s", i, idm_kind_name(c->kind), c->json);
        expect_single(&r, what, c->severity, c->rule, c->pointer);
        enum idm_result want = c->rule && c->severity == IDM_ERROR ? IDM_INVALID : IDM_OK;
        if (res != want)
            fail_msg("case %s: result %d, want %d", what, res, want);
        idm_report_cleanup(&r);
        cJSON_Delete(doc);
    }
}

/* The messages name the field, the allowed values and what was found. */
static void
test_messages(void **state)
{
    static const struct {
        enum idm_kind kind;
        const char *json;
        const char *message;
    } m[] = {
        {MAT, "{" D ", 'Shininess': 0.5}", "Shininess must be >= 1 (got 0.5)"},
        {MAT, "{'Diffuse': {'Red': -0.0001, 'Green': 0, 'Blue': 0}}",
         "Diffuse.Red must be in [0, 1] (got -0.0001)"},
        {MAT, "{" D ", 'Mapping': {'ScaleS': 0}}",
         "Mapping.ScaleS must not be 0 (a negative factor mirrors) (got 0)"},
        {MAT, "{'Name': '" N128 "x', " D "}",
         "Name '" N16 N16 N16 "abcdefghijklmnop...' is not a valid name: a name must be at most "
         "128 characters long (the server's limit)"},
        {MAT, "{" D ", 'shininess': 2}",
         "'shininess' is not a member of a material (did you mean 'Shininess'?)"},
        {MAT, "{" D ", 'Size': {'Width': 0.4}}", "Size.Height is required"},
        {MAT, "{" D ", 'Shininess': '2'}", "Shininess must be a number (got a string)"},
        {MAT, "{" D ", 'NormalMap': 'a b'}",
         "NormalMap 'a b' is not a valid name: a name may only contain A-Z, a-z, 0-9, '_' and "
         "'-'"},
        {MAT, "{" D ", 'Metamaterial': 1}",
         "Metamaterial must be the name of a metamaterial (got a number)"},
        {META, "{'Taxonomy': {'mat': 'alu', 'coa': 'wa'}}",
         "Taxonomy.coa 'wa' is not a coating of metal (allowed: nc fi pu ep el an pc)"},
        {META, "{'Taxonomy': {'mat': 'oak', 'fre': 1}}",
         "Taxonomy.fre is not allowed for wood (allowed: mat coa rou bri con)"},
        {META, "{'Taxonomy': {'mat': 'glass', 'ref': 0.009}}",
         "Taxonomy.ref must be in [0.01, 3] (got 0.009)"},
        {META, "{'Taxonomy': {'mat': 'pvc', 'coa': 'nc'}}",
         "Taxonomy.coa is not allowed for plastic (allowed: mat rou)"},
        {TEX, "{'StdEdge': 1000}", "StdEdge must be a power of two in [256, 8192] (got 1000)"},
    };
    for (size_t i = 0; i < sizeof m / sizeof m[0]; i++) {
        cJSON *doc = parse_q(m[i].json);
        struct idm_report r;
        idm_report_init(&r, 0);
        idm_entity_validate(m[i].kind, doc, false, NULL, &r);
        expect_message(&r, m[i].json, m[i].message);
        idm_report_cleanup(&r);
        cJSON_Delete(doc);
    }
}

/* All problems at once, in document order, each with its own pointer under the prefix. */
static void
test_collects_all_with_prefix(void **state)
{
    cJSON *doc = parse_q("{'Name': 'a b', 'Shininess': 0, 'Alpha': 2, 'Foo': 1, "
                         "'Mapping': {'ScaleS': 0, 'ScaleT': 0}, 'Emission': {'Red': 1, "
                         "'Green': 0, 'Blue': 0}}");
    struct idm_report r;
    idm_report_init(&r, 0);
    assert_int_equal(idm_entity_validate(MAT, doc, false, "/Materials/3", &r), IDM_INVALID);
    static const char *const want[][3] = {
        {"e", "R-NAME-1", "/Materials/3/Name"},
        {"e", "R-PAR-1", "/Materials/3/Shininess"},
        {"e", "R-PAR-1", "/Materials/3/Alpha"},
        {"e", "R-IDX-1", "/Materials/3/Foo"},
        {"e", "R-MAP-1", "/Materials/3/Mapping/ScaleS"},
        {"e", "R-MAP-1", "/Materials/3/Mapping/ScaleT"},
        {"w", "R-PAR-1", "/Materials/3/Diffuse"},
        {"w", "R-PAR-1", "/Materials/3/Emission"},
    };
    if (r.count != sizeof want / sizeof want[0])
        dump_report(&r);
    assert_int_equal(r.count, sizeof want / sizeof want[0]);
    assert_int_equal(r.errors, 6);
    assert_int_equal(r.warnings, 2);
    for (size_t i = 0; i < r.count; i++) {
        assert_int_equal(r.issues[i].severity, want[i][0][0] == 'e' ? IDM_ERROR : IDM_WARNING);
        assert_string_equal(r.issues[i].rule, want[i][1]);
        assert_string_equal(r.issues[i].pointer, want[i][2]);
    }
    /* a second call adds to the same report; its result concerns only itself */
    cJSON *ok = parse_q("{" D "}");
    assert_int_equal(idm_entity_validate(MAT, ok, false, "/Materials/4", &r), IDM_OK);
    assert_int_equal(r.count, 8);
    idm_report_cleanup(&r);
    assert_null(r.issues);
    assert_int_equal(r.count, 0);
    cJSON_Delete(ok);
    cJSON_Delete(doc);
}

static void
test_name_required(void **state)
{
    cJSON *doc = parse_q("{'ScaleS': 2}");
    struct idm_report r;
    idm_report_init(&r, 0);
    assert_int_equal(idm_entity_validate(MAP, doc, false, NULL, &r), IDM_OK);
    assert_int_equal(idm_entity_validate(MAP, doc, true, "/Mappings/0", &r), IDM_INVALID);
    expect_single(&r, "Name required", IDM_ERROR, "R-IDX-1", "/Mappings/0/Name");
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
}

/* Errors and warnings are capped separately; counts go on past the cap. */
static void
test_report_cap(void **state)
{
    cJSON *doc = parse_q("{" D ", 'A': 1, 'B': 2, 'C': 3, 'E': 4, 'F': 5}");
    struct idm_report r;
    idm_report_init(&r, 3);
    assert_int_equal(idm_entity_validate(MAT, doc, false, NULL, &r), IDM_INVALID);
    assert_int_equal(r.errors, 5);
    assert_int_equal(r.count, 4);
    assert_string_equal(r.issues[2].pointer, "/C");
    assert_string_equal(r.issues[3].rule, IDM_RULE_LIMIT);
    assert_int_equal(r.issues[3].severity, IDM_ERROR);
    assert_string_equal(r.issues[3].message, "more than 3 errors; the rest are not listed");
    for (int i = 0; i < 5; i++)
        assert_int_equal(idm_report_add(&r, IDM_WARNING, "R-TEX-6", "/w", "warning %d", i), IDM_OK);
    assert_int_equal(r.warnings, 5);
    assert_int_equal(r.count, 8);
    assert_string_equal(r.issues[7].rule, IDM_RULE_LIMIT);
    assert_int_equal(r.issues[7].severity, IDM_WARNING);
    idm_report_cleanup(&r);

    idm_report_init(&r, 0);
    assert_int_equal(r.max, IDM_REPORT_MAX);
    for (int i = 0; i < 1500; i++)
        idm_report_add(&r, IDM_WARNING, "R-PAR-1", NULL, "w%d", i);
    assert_int_equal(idm_report_add(&r, IDM_ERROR, "R-PAR-1", "/x", "an error"), IDM_OK);
    assert_non_null(find_issue(&r, IDM_ERROR, "R-PAR-1", "/x"));
    assert_int_equal(r.count, IDM_REPORT_MAX + 2);
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
}

static void
test_refs(void **state)
{
    cJSON *doc = parse_q("{'Name': 'Oak', " D ", 'NormalMap': 'OakN', 'DiffuseMap': 'OakD', "
                         "'Mapping': {'ScaleS': 2}, 'AlphaMap': 'not valid', "
                         "'Metamaterial': 'Wood'}");
    struct idm_refs refs;
    assert_int_equal(idm_entity_refs(MAT, doc, "/Materials/0", &refs), IDM_OK);
    /* table order; the inline mapping and the invalid name are not references */
    assert_int_equal(refs.count, 3);
    assert_string_equal(refs.items[0].role, "DiffuseMap");
    assert_string_equal(refs.items[0].target, "OakD");
    assert_int_equal(refs.items[0].kind, IDM_TEXTURE);
    assert_string_equal(refs.items[0].pointer, "/Materials/0/DiffuseMap");
    assert_string_equal(refs.items[1].role, "NormalMap");
    assert_string_equal(refs.items[2].role, "Metamaterial");
    assert_int_equal(refs.items[2].kind, IDM_METAMATERIAL);
    idm_refs_cleanup(&refs);
    assert_null(refs.items);
    assert_int_equal(refs.count, 0);
    cJSON_Delete(doc);

    static const struct {
        enum idm_kind kind;
        const char *json;
        const char *role;
        enum idm_kind target;
    } one[] = {
        {MAT, "{'Mapping': 'Brick'}", "Mapping", IDM_MAPPING},
        {TEX, "{'Mapping': 'Brick'}", "Mapping", IDM_MAPPING},
        {META, "{'DeltaMapping': 'Big'}", "DeltaMapping", IDM_MAPPING},
        {META, "{'SheenMapping': 'Big'}", "SheenMapping", IDM_MAPPING},
        {META, "{'SheenMap': 'S'}", "SheenMap", IDM_TEXTURE},
    };
    for (size_t i = 0; i < sizeof one / sizeof one[0]; i++) {
        doc = parse_q(one[i].json);
        assert_int_equal(idm_entity_refs(one[i].kind, doc, NULL, &refs), IDM_OK);
        assert_int_equal(refs.count, 1);
        assert_string_equal(refs.items[0].role, one[i].role);
        assert_int_equal(refs.items[0].kind, one[i].target);
        idm_refs_cleanup(&refs);
        cJSON_Delete(doc);
    }
    doc = parse_q("{'Mapping': {'ScaleS': 1}}");
    assert_int_equal(idm_entity_refs(TEX, doc, "", &refs), IDM_OK);
    assert_int_equal(refs.count, 0);
    idm_refs_cleanup(&refs);
    cJSON_Delete(doc);
}

static void
test_name_helpers(void **state)
{
    cJSON *named = parse_q("{'Name': 'Oak'}"), *bare = parse_q("{}"), *bad = parse_q("{'Name': 1}");
    assert_string_equal(idm_entity_name(named), "Oak");
    assert_null(idm_entity_name(bare));
    assert_null(idm_entity_name(bad));
    assert_true(idm_entity_name_agrees(named, "Oak"));
    assert_true(idm_entity_name_agrees(named, "oAK"));
    assert_false(idm_entity_name_agrees(named, "Oak2"));
    assert_true(idm_entity_name_agrees(bare, "anything"));
    assert_false(idm_entity_name_agrees(bad, "1"));
    assert_string_equal(idm_kind_name(IDM_TEXTURE), "texture");
    assert_string_equal(idm_kind_key(IDM_METAMATERIAL), "Metamaterials");
    cJSON_Delete(named);
    cJSON_Delete(bare);
    cJSON_Delete(bad);
}

/* Defaults of R-TAX-1 come back in the resolved taxonomy, numeric strings as numbers. */
static void
test_taxonomy_resolve(void **state)
{
    static const struct {
        const char *in, *out;
    } t[] = {
        {"{'mat': 'oak'}", "{'mat': 'oak', 'rou': 0.5, 'bri': 0.5, 'con': 0.5}"},
        {"{'bri': '0.2', 'mat': 'alu', 'coa': 'an'}",
         "{'mat': 'alu', 'coa': 'an', 'rou': 0.5, 'bri': 0.2, 'col': '0.5, 0.5, 0.6'}"},
        {"{'mat': 'gold', 'col': '1, 0.8, 0'}",
         "{'mat': 'gold', 'rou': 0.5, 'bri': 0.5, 'col': '1, 0.8, 0'}"},
        {"{'mat': 'pvc'}", "{'mat': 'pvc', 'rou': 0.5}"},
        {"{'mat': 'marbl'}", "{'mat': 'marbl'}"},
        {"{'mat': 'velv', 'rou': 0.9}", "{'mat': 'velv', 'rou': 0.9, 'fre': 1}"},
        {"{'mat': 'glass', 'ref': 1.5}", "{'mat': 'glass', 'rou': 0.5, 'ref': 1.5}"},
        {"{'mat': 'paper', 'coa': 'oi'}", "{'mat': 'paper', 'coa': 'oi'}"},
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        cJSON *in = parse_q(t[i].in), *out = NULL;
        assert_int_equal(idm_taxonomy_resolve(in, &out), IDM_OK);
        expect_json(out, t[i].out);
        cJSON_Delete(out);
        cJSON_Delete(in);
    }
    static const char *const invalid[] = {"{}", "{'mat': 'oak', 'fre': 1}",
                                          "{'mat': 'glass', 'ref': 0}", "[]"};
    for (size_t i = 0; i < sizeof invalid / sizeof invalid[0]; i++) {
        cJSON *in = parse_q(invalid[i]), *out = (cJSON *)1;
        assert_int_equal(idm_taxonomy_resolve(in, &out), IDM_INVALID);
        assert_null(out);
        cJSON_Delete(in);
    }
}

/* R-ENT-3, R-META-1: the metamaterial fills gaps, the material wins on overlap. */
static void
test_material_resolve(void **state)
{
    const char *mat_text = "{'Name': 'Oak', " D ", 'NormalMap': 'OakN', 'Metamaterial': "
                           "'Wood', 'Extensions': {'m': 1}}";
    cJSON *mat = parse_q(mat_text);
    cJSON *meta = parse_q("{'Name': 'Wood', 'NormalMap': 'WoodN', 'RoughnessMap': 'WoodR', "
                          "'DeltaMapping': 'Big', 'Overlay': true, 'DoNotRescale': false, "
                          "'Taxonomy': {'mat': 'oak'}, 'Extensions': {'x': 1}}");
    cJSON *view = NULL;
    assert_int_equal(idm_material_resolve(mat, meta, &view), IDM_OK);
    expect_json(view, "{'Name': 'Oak', " D ", 'NormalMap': 'OakN', 'Metamaterial': 'Wood', "
                      "'Extensions': {'m': 1}, 'RoughnessMap': 'WoodR', 'DeltaMapping': 'Big', "
                      "'Overlay': true, 'DoNotRescale': false, 'Taxonomy': {'mat': 'oak'}}");
    expect_json(mat, mat_text); /* the inputs are not touched */
    cJSON_Delete(view);

    /* every material component of the metamaterial carries over, the material's own win */
    cJSON *all = parse_q(
        "{'Ambient': 0.3, 'Diffuse': {'Red': 0.1, 'Green': 0.2, 'Blue': 0.3}, 'Specular': "
        "{'Red': 1, 'Green': 1, 'Blue': 1}, 'Shininess': 8, 'Emission': {'Red': 0, 'Green': 0, "
        "'Blue': 0}, 'Alpha': 0.5, 'DiffuseMap': 'MD', 'RoughnessMap': 'MR', 'MetalnessMap': "
        "'MM', 'NormalMap': 'MN', 'SheenMap': 'MS', 'AlphaMap': 'MA', 'DiffuseDeltaMap': 'MDD', "
        "'RoughnessDeltaMap': 'MRD', 'Mapping': {'ScaleS': -1}, 'Size': {'Width': 1, 'Height': "
        "2}, 'Overlay': true}");
    assert_int_equal(idm_material_resolve(mat, all, &view), IDM_OK);
    expect_json(view,
                "{'Name': 'Oak', " D ", 'NormalMap': 'OakN', 'Metamaterial': 'Wood', "
                "'Extensions': {'m': 1}, 'Ambient': 0.3, 'Specular': {'Red': 1, 'Green': 1, "
                "'Blue': 1}, 'Shininess': 8, 'Emission': {'Red': 0, 'Green': 0, 'Blue': 0}, "
                "'Alpha': 0.5, 'DiffuseMap': 'MD', 'RoughnessMap': 'MR', 'MetalnessMap': 'MM', "
                "'SheenMap': 'MS', 'AlphaMap': 'MA', 'DiffuseDeltaMap': 'MDD', "
                "'RoughnessDeltaMap': 'MRD', 'Mapping': {'ScaleS': -1}, 'Size': {'Width': 1, "
                "'Height': 2}, 'Overlay': true}");
    cJSON_Delete(all);
    cJSON_Delete(view);

    assert_int_equal(idm_material_resolve(mat, NULL, &view), IDM_OK);
    expect_json(view, mat_text);
    cJSON_Delete(view);
    assert_int_equal(idm_material_resolve(NULL, meta, &view), IDM_BADARG);
    assert_null(view);
    cJSON_Delete(meta);
    cJSON_Delete(mat);
}

/* Every map parameter names one map of its texture (R-TEX-5), spelt as image files are. */
static void
test_map_images(void **state)
{
    static const char *const want[][2] = {
        {"DiffuseMap", "diffuse"},
        {"RoughnessMap", "roughness"},
        {"MetalnessMap", "metalness"},
        {"NormalMap", "normals"},
        {"SheenMap", "sheen"},
        {"AlphaMap", "alpha"},
        {"DiffuseDeltaMap", "diffuse_delta"},
        {"RoughnessDeltaMap", "roughness_delta"},
    };
    assert_int_equal(sizeof want / sizeof want[0], IDM_MAP_COUNT);
    for (size_t i = 0; i < IDM_MAP_COUNT; i++) {
        assert_string_equal(idm_map_param(i), want[i][0]);
        assert_string_equal(idm_map_image(want[i][0]), want[i][1]);
    }
    assert_null(idm_map_param(IDM_MAP_COUNT));
    assert_null(idm_map_image("Mapping"));
    assert_null(idm_map_image("normalmap"));
    assert_null(idm_map_image(NULL));
}

/* R-PAR-1 must: an effective AlphaMap needs an effective Overlay of true (R-META-1). */
static void
test_alpha_map_needs_overlay(void **state)
{
    static const struct {
        const char *material, *meta; /* meta NULL: none */
        bool refused;
    } t[] = {
        {"{" D "}", NULL, false},
        {"{'AlphaMap': 'Seam', 'Overlay': true}", NULL, false},
        {"{'AlphaMap': 'Seam'}", NULL, true},
        {"{'AlphaMap': 'Seam', 'Overlay': false}", NULL, true},
        {"{'Overlay': false}", NULL, false},
        /* Overlay from the metamaterial, or the AlphaMap */
        {"{'AlphaMap': 'Seam'}", "{'Overlay': true}", false},
        {"{}", "{'AlphaMap': 'Seam', 'Overlay': true}", false},
        {"{}", "{'AlphaMap': 'Seam'}", true},
        {"{'Overlay': true}", "{'AlphaMap': 'Seam'}", false},
        {"{'AlphaMap': 'Seam'}", "{'Overlay': false}", true},
        /* the material wins: its false hides the metamaterial's true */
        {"{'AlphaMap': 'Seam', 'Overlay': false}", "{'Overlay': true}", true},
        {"{'Overlay': false}", "{'AlphaMap': 'Seam', 'Overlay': true}", true},
        {"{}", "{'Overlay': false}", false},
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        cJSON *mat = parse_q(t[i].material), *meta = t[i].meta ? parse_q(t[i].meta) : NULL;
        struct idm_report r;
        idm_report_init(&r, 0);
        char what[200];
        snprintf(what, sizeof what, "#%zu %s with %s", i, t[i].material,
                 t[i].meta ? t[i].meta : "none");
        enum idm_result res = idm_material_check(mat, meta, "/Materials/2", &r);
        expect_single(&r, what, E, t[i].refused ? "R-PAR-1" : NULL, "/Materials/2/Overlay");
        assert_int_equal(res, t[i].refused ? IDM_INVALID : IDM_OK);
        idm_report_cleanup(&r);

        /* the same from the metamaterial's side, naming the material */
        if (meta) {
            idm_report_init(&r, 0);
            res = idm_metamaterial_check_referrer(meta, mat, "Seam1", "", &r);
            assert_int_equal(res, t[i].refused ? IDM_INVALID : IDM_OK);
            assert_int_equal(r.errors, t[i].refused ? 1 : 0);
            if (t[i].refused) {
                bool meta_has_map =
                    cJSON_GetObjectItem(meta, "AlphaMap") && !cJSON_GetObjectItem(mat, "AlphaMap");
                assert_string_equal(r.issues[0].pointer, meta_has_map ? "/AlphaMap" : "/Overlay");
                assert_non_null(strstr(r.issues[0].message, "material 'Seam1'"));
            }
            idm_report_cleanup(&r);
        }
        cJSON_Delete(meta);
        cJSON_Delete(mat);
    }
    cJSON *mat = parse_q("{'AlphaMap': 'Seam'}");
    struct idm_report r;
    idm_report_init(&r, 0);
    idm_material_check(mat, NULL, NULL, &r);
    expect_message(&r, "message",
                   "AlphaMap 'Seam' is set, so Overlay must be true (an alpha map is for seam "
                   "materials, raised over the geometry); Overlay is not true in the material "
                   "or its metamaterial");
    assert_int_equal(idm_material_check(NULL, NULL, NULL, &r), IDM_BADARG);
    idm_report_cleanup(&r);
    cJSON_Delete(mat);
}

/* Read-time hints from the images: a map the texture lacks (R-TEX-5); Diffuse against the
 * diffuse image's mean, 0.05 per channel (R-PAR-1). */
static void
test_image_hints(void **state)
{
    cJSON *doc = parse_q("{'Diffuse': {'Red': 0.5, 'Green': 0.4, 'Blue': 0.3}, 'DiffuseMap': "
                         "'Oak', 'NormalMap': 'Oak'}");
    static const struct {
        const char *param;
        bool has_image, has_mean;
        double mean[3];
        const char *rule, *pointer; /* the one warning, NULL: none */
    } t[] = {
        {"NormalMap", false, false, {0}, "R-TEX-5", "/NormalMap"},
        {"NormalMap", true, false, {0}, NULL, NULL},
        {"DiffuseMap", false, false, {0}, "R-TEX-5", "/DiffuseMap"},
        {"DiffuseMap", true, false, {0}, NULL, NULL},
        {"DiffuseMap", true, true, {0.5, 0.4, 0.3}, NULL, NULL},
        {"DiffuseMap", true, true, {0.55, 0.35, 0.25}, NULL, NULL},
        {"DiffuseMap", true, true, {0.46, 0.44, 0.34}, NULL, NULL},
        {"DiffuseMap", true, true, {0.551, 0.4, 0.3}, "R-PAR-1", "/Diffuse"},
        {"DiffuseMap", true, true, {0.5, 0.4, 0.249}, "R-PAR-1", "/Diffuse"},
        {"DiffuseMap", true, true, {0.1, 0.9, 0.3}, "R-PAR-1", "/Diffuse"},
        /* only a DiffuseMap's mean counts */
        {"SheenMap", true, true, {0.9, 0.9, 0.9}, NULL, NULL},
    };
    for (size_t i = 0; i < sizeof t / sizeof t[0]; i++) {
        struct idm_map_fact f = {.param = t[i].param,
                                 .texture = "Oak",
                                 .has_image = t[i].has_image,
                                 .has_mean = t[i].has_mean,
                                 .mean = {t[i].mean[0], t[i].mean[1], t[i].mean[2]},
                                 .file = "diffuse_std.png"};
        struct idm_report r;
        idm_report_init(&r, 0);
        assert_int_equal(idm_image_hints(doc, &f, 1, "", &r), IDM_OK);
        char what[64];
        snprintf(what, sizeof what, "#%zu %s", i, t[i].param);
        expect_single(&r, what, W, t[i].rule, t[i].pointer);
        idm_report_cleanup(&r);
    }
    struct idm_map_fact f[2] = {{.param = "NormalMap", .texture = "OakN"},
                                {.param = "DiffuseMap",
                                 .texture = "OakD",
                                 .has_image = true,
                                 .has_mean = true,
                                 .mean = {0.2, 0.4, 0.3},
                                 .file = "diffuse_std.png"}};
    struct idm_report r;
    idm_report_init(&r, 0);
    assert_int_equal(idm_image_hints(doc, f, 2, "/Materials/1", &r), IDM_OK);
    assert_int_equal(r.count, 2);
    assert_string_equal(r.issues[0].pointer, "/Materials/1/NormalMap");
    assert_string_equal(r.issues[0].message,
                        "NormalMap names the normals map of texture 'OakN', which has no normals "
                        "image yet (upload normals_std.jpg or another normals_<res>.<ext> to it)");
    assert_string_equal(r.issues[1].pointer, "/Materials/1/Diffuse");
    assert_string_equal(r.issues[1].message,
                        "Diffuse (0.5, 0.4, 0.3) should equal the mean colour of the diffuse "
                        "texture 'OakD' (diffuse_std.png: 0.2, 0.4, 0.3), within 0.05 per channel");
    idm_report_cleanup(&r);
    /* without a valid Diffuse nothing is compared */
    cJSON *bare = parse_q("{'DiffuseMap': 'OakD'}");
    idm_report_init(&r, 0);
    assert_int_equal(idm_image_hints(bare, f + 1, 1, "", &r), IDM_OK);
    assert_int_equal(r.count, 0);
    struct idm_map_fact bad = {.param = "Mapping", .texture = "X"};
    assert_int_equal(idm_image_hints(bare, &bad, 1, "", &r), IDM_BADARG);
    idm_report_cleanup(&r);
    cJSON_Delete(bare);
    cJSON_Delete(doc);
}

static void
test_bad_arguments(void **state)
{
    struct idm_report r;
    idm_report_init(&r, 0);
    cJSON *doc = parse_q("{}");
    assert_int_equal(idm_entity_validate((enum idm_kind)9, doc, false, NULL, &r), IDM_BADARG);
    assert_int_equal(idm_entity_validate(MAT, NULL, false, NULL, &r), IDM_BADARG);
    assert_int_equal(idm_entity_validate(MAT, doc, false, NULL, NULL), IDM_BADARG);
    assert_int_equal(r.count, 0);
    idm_report_cleanup(&r);
    cJSON_Delete(doc);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_validate_table),
        cmocka_unit_test(test_messages),
        cmocka_unit_test(test_collects_all_with_prefix),
        cmocka_unit_test(test_name_required),
        cmocka_unit_test(test_report_cap),
        cmocka_unit_test(test_refs),
        cmocka_unit_test(test_name_helpers),
        cmocka_unit_test(test_taxonomy_resolve),
        cmocka_unit_test(test_material_resolve),
        cmocka_unit_test(test_map_images),
        cmocka_unit_test(test_alpha_map_needs_overlay),
        cmocka_unit_test(test_image_hints),
        cmocka_unit_test(test_bad_arguments),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
