/*
 * idm_openconfig: import of OpenConfiguration material data (the JSON of the spec's publisher,
 * R-PAR-2: the spelling of parameter names is the implementation's) into the material index of
 * idm_index.h, and telling the two forms apart. Pure functions on cJSON trees, no I/O, no
 * globals: thread-safe as long as two threads do not share one report or result.
 *
 * Input: an object with "materials", either an object keyed by material name (as real scenes
 * have it) or an array of objects carrying "name". Each material is an object with an "ig"
 * object, or (the older flat form) the members directly:
 *   ig form   diffuse {color {red, green, blue}, map {mapFormat, map: "<dir>/<Name>.tex/<file>"}},
 *             specular {color}, emission {color}, ambient (number, or {color}: reduced to
 *             0.3 R + 0.59 G + 0.11 B), shininess, alpha {value, map}, normal {map},
 *             roughness {map}, metalness {map}, sheen {map}, diffuseDelta {map},
 *             roughnessDelta {map}, mapping {translationS, translationT, rotation, scaleS,
 *             scaleT}, size {width, height}, taxonomy {mat, coa, rou, ...},
 *             parameters {DoNotRescale, Overlay}
 *   flat form ambient, diffuseR/G/B, specularR/G/B, emissionR/G/B, shininess, transparency,
 *             diffuseMap, normalMap, roughnessMap, ... (a path string or {map})
 * taxonomy and parameters are read from the material object or its ig object alike. A "map"
 * may be a path string or {map: path}; mapFormat is not needed (formats are decided by content,
 * R-TEX-1).
 *
 * Output: the index (Version, Project, Materials, Metamaterials, Mappings, Textures as built by
 * idm_index_build) and the list of images the map paths name, for the importer to find in the
 * archive. Conversions:
 * - Textures: one texture entity per distinct `.tex` folder of the map paths (compared without
 *   ASCII case), named after the folder ("IG/Beds/Eiche.tex" -> "Eiche"), keeping the folder
 *   in Extensions {"OpenConfiguration": {"path": ...}}. A map path outside a `.tex` folder
 *   makes a texture of its own, named after the file's stem (warning R-TEX-5).
 * - Image file names: the map is the one of the member naming the file (diffuse.map ->
 *   diffuse, normal.map -> normals, ...); the resolution comes from the file name: spec names
 *   `<map>_<res>` as they are, older names `[<map>_]standard` -> std, `[<map>_]low`/`lowres`
 *   -> low, `[<map>_]high`/`highres` -> high ("standard.jpeg" in diffuse -> diffuse_std.jpg,
 *   "normals_standard.png" -> normals_std.png), anything else -> std with a warning; jpeg is
 *   spelt jpg. Extensions other than jpg, jpeg, png, webp are not imported (warning R-TEX-1).
 *   Every changed name is a warning R-TEX-5.
 * - Metamaterials: one per distinct (taxonomy, parameters) combination, holding Taxonomy,
 *   DoNotRescale and Overlay (the spec puts all three on metamaterials), named
 *   "Meta-<mat>[-<coa>]-<h>" or "Meta-<h>" without taxonomy, <h> being 8 hex digits of the
 *   FNV-1a hash of the combination's canonical JSON (so the name depends on the content only);
 *   each material refers to its own. Warning R-PAR-2 at the source's taxonomy/parameters.
 * - Values: Shininess below 1 is raised to 1 (R-PAR-1; real data carries 0.0); transparency t
 *   becomes Alpha 1 - t (R-PAR-2); an AlphaMap without an Overlay of true gets Overlay true on
 *   the material (R-PAR-1: AlphaMap requires it); a mapping scale of 0 is dropped (R-MAP-1).
 *   Other values are copied as they are, so that the index validator judges them. Members not
 *   understood, or of the wrong JSON type, are dropped with a warning R-PAR-2.
 * - Materials keep their source name in Extensions {"OpenConfiguration": {"name": ...}}.
 *
 * Names (R-NAME-1, R-NAME-2, IDM_NAME_MAX), deterministic for a given document:
 *   1. Mapping of a source name: UTF-8 a-umlaut, o-umlaut, u-umlaut and sharp s become ae, oe,
 *      ue, ss (Ae, Oe, Ue for capitals); every other byte outside A-Z a-z 0-9 _ - becomes '_',
 *      a run of them one '_'; an empty result is "unnamed"; the result is cut to 128 bytes.
 *      "IG.Beds.Eiche" -> "IG_Beds_Eiche", "Stoff weiß" -> "Stoff_weiss".
 *   2. Order: materials, then textures, then metamaterials; within a kind by source name in
 *      byte order (then document order). Names already valid are placed first, in that order,
 *      so that a valid name is never changed unless it collides with an earlier valid one (or
 *      a reserved name); then every other name gets its mapping.
 *   3. A name equal under ASCII case folding to a reserved name (of another kind, when the
 *      reserved names carry kinds) or to one placed before gets the first free suffix "-2",
 *      "-3", ... (the base cut so that the whole stays within 128).
 *   Every changed name is a warning at the entity's source pointer: R-NAME-1 for a mapped
 *   name, R-NAME-2 for a suffix, R-API-NAME-LENGTH for a cut one.
 *
 * Warnings carry RFC 6901 pointers into the SOURCE document ("/materials/IG.Beds.Eiche/ig/
 * shininess"); errors of the converted index are the index validator's business (run
 * idm_index_validate on result.index).
 */
#ifndef IDM_OPENCONFIG_H
#define IDM_OPENCONFIG_H

#include <stddef.h>

#include <cjson/cJSON.h>

#include "idm_entity.h"

enum idm_doc_form {
    IDM_FORM_UNKNOWN = 0,
    IDM_FORM_INDEX,      /* Version or one of Materials, Metamaterials, Mappings, Textures */
    IDM_FORM_OPENCONFIG, /* materials (object or array), or format "OpenConfiguration..." */
};

/* Which form doc has; IDM_FORM_UNKNOWN for anything else (also for a non-object). */
enum idm_doc_form idm_doc_form_detect(const cJSON *doc);

/* One image a map path names. */
struct idm_oc_image {
    char *path;      /* the map path as written in the source: "IG/Beds/Eiche.tex/standard.jpeg" */
    char *pointer;   /* where the source names it: "/materials/IG.Beds.Eiche/ig/diffuse/map/map" */
    char *texture;   /* the texture entity of the converted index: "Eiche" */
    const char *map; /* "diffuse", "normals", ... as in file names; static storage */
    const char *res; /* "std", "low", "high"; static storage */
    const char *ext; /* "jpg", "png", "webp"; static storage */
    char file[40];   /* the spec file name: "diffuse_std.jpg" */
};

/* Storage the caller owns; idm_oc_result_cleanup frees everything in it. */
struct idm_oc_match;
struct idm_oc_result {
    cJSON *index; /* the converted index */
    struct idm_oc_image *images;
    size_t image_count;
    struct idm_oc_match *match; /* private: what idm_oc_image_match searches */
};

struct idm_oc_options {
    const char *project;         /* the index's Project; NULL: none */
    const char *const *reserved; /* names the project holds already: never given out */
    size_t reserved_count;
    /* NULL, or the kind of each reserved name: then a reserved name of the kind being named is
     * not taken but the project's entity the converted one replaces (a merge of an archive
     * converted before), and only names of other kinds are suffixed away. */
    const enum idm_kind *reserved_kinds;
};

/*
 * Converts the OpenConfiguration document doc (see above) into out (set empty first), adding a
 * warning for every conversion to report. options may be NULL. Returns IDM_OK, IDM_INVALID
 * (doc has no materials object or array, or a material that is not an object: errors citing
 * R-IDX-1 at the source; out stays empty), IDM_NOMEM, IDM_BADARG.
 */
enum idm_result idm_oc_convert(const cJSON *doc, const struct idm_oc_options *options,
                               struct idm_oc_result *out, struct idm_report *report);

/* Frees the index and the images and leaves r empty. */
void idm_oc_result_cleanup(struct idm_oc_result *r);

/*
 * The first image at position from or later whose path matches the archive entry path, or
 * r->image_count: equal under ASCII case folding, or one a suffix of the other at a '/'
 * boundary (an archive may hold "Eiche.tex/standard.jpeg" for the source's
 * "IG/Beds/Eiche.tex/standard.jpeg", or add a folder of its own). Call again with the result
 * + 1 for further matches. O(log n) per folder of path (a sorted index of the images' path
 * tails), so that matching every entry of an archive is not quadratic.
 */
size_t idm_oc_image_match(const struct idm_oc_result *r, const char *path, size_t from);

/* The name a source name maps to by rule 1 above, into buf of IDM_NAME_MAX + 1 bytes. */
void idm_oc_name_map(const char *source, char buf[]);

#endif
