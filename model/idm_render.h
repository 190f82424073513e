/*
 * idm_render: what a client renders. The effective material on the movement-data level (the
 * metamaterial merged in, every parameter present with its default, the taxonomy with its
 * defaults, and for every map its texture, the mapping that applies and where that came from),
 * the material's profile (R-PROF) and the Phong-profile view.
 *
 * Pure functions over cJSON trees: the caller passes the documents and what the server knows
 * about the images through a lookup (struct idm_render_lookup); nothing is kept beyond a call.
 * Thread-safe as long as two threads do not share one report.
 *
 * Decisions where the spec leaves room (each is tested in tests/unit/model/test_render.c):
 * - Defaults of absent parameters: Alpha 1 (opaque, R-PAR); Emission 0, 0, 0 (R-PAR: black
 *   unless a light source); Diffuse the mean colour of the DiffuseMap's image (R-PAR: "sollte
 *   ... dem Mittelwert der diffusen Textur entsprechen"), else 0.8 grey with a warning (the
 *   classic fixed-function default); Ambient 0.3 R + 0.59 G + 0.11 B of the effective Diffuse
 *   (R-PAR); Specular 0, 0, 0 and Shininess 1: the spec gives no defaults, black is the
 *   fixed-function material default (no highlight unless one is stated) and 1 is the bottom of
 *   Shininess' range, harmless under a black Specular; Overlay and DoNotRescale false. Each
 *   member filled in is listed in "Defaults".
 * - Mappings, per map, the first that applies (IDM_MAPPING_SOURCE_*):
 *   DiffuseDeltaMap, RoughnessDeltaMap: the DeltaMapping (R-META-2: "wird ... verwendet",
 *   unconditionally, and not chained with the material's mapping);
 *   SheenMap: the SheenMapping, else the DeltaMapping (R-META-3);
 *   every map, also those three when their role mapping is absent: the texture's Mapping, else
 *   the material's (R-MAP-4; the spec's "nicht verkettet" only concerns Delta/SheenMapping, so
 *   without them the sheen and delta maps are ordinary maps of the material); else, with a
 *   geometry patch size and DoNotRescale not true (R-META-4), one generated from the material's
 *   Size, else the texture's PatchSize (R-SIZE-1, R-TEX-7, R-MAP-3): ScaleS = Width / patch
 *   width, ScaleT = Height / patch height, no translation or rotation; else the identity.
 *   A mapping name that does not resolve is warned about (R-ENT-2) and skipped.
 * - A map whose texture is unknown, or holds no image of that map, is left out with a warning
 *   (R-ENT-2, R-TEX-5): a client can render nothing of it.
 * - Profile (R-PROF): "phong" when the effective material has no map but DiffuseMap (R-PROF-1:
 *   "nur die skalaren Parameter ... sowie die diffuse Textur"), else "pbr". The taxonomy does not
 *   count: its interpretation is the renderer's (R-TAX).
 */
#ifndef IDM_RENDER_H
#define IDM_RENDER_H

#include <stdbool.h>
#include <stddef.h>

#include <cjson/cJSON.h>

#include "idm_entity.h"

/* Defaults of absent parameters, see above. */
#define IDM_DEFAULT_ALPHA 1.0
#define IDM_DEFAULT_DIFFUSE_GREY 0.8
#define IDM_DEFAULT_SHININESS 1.0

/* One image the server holds for a texture. */
struct idm_image_info {
    const char *map; /* as idm_map_image spells it: "diffuse", "normals", ... */
    const char *res; /* "std", "low", "high" */
    int width;       /* pixels, 0 when unknown */
    int height;
    bool has_mean;  /* a diffuse image: mean holds its mean colour */
    double mean[3]; /* R, G, B decoded as R-TEX-8 (value / 255) */
};

/* A texture entity and its images. */
struct idm_texture_info {
    const char *name; /* as stored */
    const cJSON *doc; /* the texture document (Mapping, PatchSize); NULL counts as {} */
    const struct idm_image_info *images;
    size_t image_count;
};

/* How idm_material_effective finds what a material names. Names are passed as written in the
 * documents; the lookup compares them case-tolerantly (R-NAME-2). Returned pointers must stay
 * valid for the call. */
struct idm_render_lookup {
    const struct idm_texture_info *(*texture)(void *ctx, const char *name); /* NULL: none */
    const cJSON *(*mapping)(void *ctx, const char *name);                   /* NULL: none */
    void *ctx;
};

enum idm_profile {
    IDM_PROFILE_ALL = 0, /* everything the material carries (R-PROF-2) */
    IDM_PROFILE_PHONG,   /* only what the Phong profile carries (R-PROF-1) */
};

struct idm_render_options {
    enum idm_profile profile;
    bool has_patch;  /* patch holds the geometry's patch size */
    double patch[2]; /* width, height in metres, > 0 */
};

/* Where an effective mapping came from: the "MappingSource" member. */
#define IDM_MAPPING_SOURCE_TEXTURE "texture"
#define IDM_MAPPING_SOURCE_MATERIAL "material"
#define IDM_MAPPING_SOURCE_DELTA "DeltaMapping"
#define IDM_MAPPING_SOURCE_SHEEN "SheenMapping"
#define IDM_MAPPING_SOURCE_GENERATED "generated"
#define IDM_MAPPING_SOURCE_DEFAULT "default"

/*
 * The effective material. material: the stored material document; metamaterial: the one it
 * names, or NULL; lookup: textures and mappings of the project; opt NULL: all, no patch.
 * *out is a new object the caller frees with cJSON_Delete:
 *   Name (when the material has one), Profile ("phong"/"pbr": the classification, also in a
 *   Phong view), Ambient, Diffuse, Specular, Shininess, Emission, Alpha, Overlay, DoNotRescale,
 *   Size (when effective), Taxonomy (resolved with its defaults, when effective), Defaults
 *   (the members filled in, in that order), and per effective map parameter ("DiffuseMap", ...)
 *   an object {Texture, Map, Mapping: {TranslationS, TranslationT, Rotation, ScaleS, ScaleT},
 *   MappingSource, MappingName (when the mapping was named; the stored spelling), GeneratedFrom
 *   ("Size" or "PatchSize", when generated), Images: [{Res, Width, Height}]}. The HTTP layer adds
 *   the images' versioned URLs.
 * Warnings go to report (pointers into the material, rules as in the header comment), among
 * them the Phong-profile one (R-PROF-1, at /DiffuseMap): a Phong material, or a Phong view,
 * with a DiffuseMap and no way to true scale (no Size, no Mapping on the material or the
 * diffuse texture, no PatchSize on it), unless DoNotRescale is true (scale then off on
 * purpose). An invalid Taxonomy is left out with a warning (validation refuses it on write).
 * Returns IDM_OK, IDM_NOMEM, IDM_BADARG.
 */
enum idm_result idm_material_effective(const cJSON *material, const cJSON *metamaterial,
                                       const struct idm_render_lookup *lookup,
                                       const struct idm_render_options *opt, cJSON **out,
                                       struct idm_report *report);

/* "phong" or "pbr" (rule above) for a stored material and its metamaterial (NULL for none, or
 * for an effective material as made above: map members are looked at by presence only).
 * Static storage; "phong" for anything that is not an object. */
const char *idm_material_profile(const cJSON *material, const cJSON *metamaterial);

/* The mapping object {TranslationS, TranslationT, Rotation, ScaleS, ScaleT} of m (an inline
 * Mapping or a mapping entity) with R-MAP-1's defaults for absent members (0, 0, 0, 1, 1).
 * m NULL: the identity. *out: new object, the caller frees it. */
enum idm_result idm_mapping_complete(const cJSON *m, cJSON **out);

#endif
