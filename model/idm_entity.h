/*
 * idm_entity: the four entity kinds of IDM-3D.Material 1.2 (material, metamaterial, mapping,
 * texture) as JSON documents in the spec's own vocabulary (PascalCase members), their
 * validation, the references they make, the taxonomy table and the metamaterial merge. The
 * problem report (struct idm_report) shared by all validators lives here too.
 *
 * Documents are cJSON trees owned by the caller; nothing here keeps a pointer into one beyond
 * the call, except idm_ref.target (see there). A report owns its issues, a ref list its
 * pointers. No I/O, no mutable globals: every function is thread-safe as long as two threads
 * do not share one report or ref list. Messages format numbers with printf's %g and so assume
 * LC_NUMERIC is "C", as cJSON itself does.
 *
 * Rule ids are those of shared/spec/requirements.md. Shape faults (unknown member, wrong JSON
 * type, missing member) cite R-IDX-1, the schema; value faults cite the field's rule (R-PAR-1,
 * R-MAP-1, R-SIZE-1, R-TEX-2/6/7, R-NAME-1, R-API-NAME-LENGTH); inside Taxonomy every fault cites
 * R-TAX-1, since the taxonomy table itself says which members may appear.
 */
#ifndef IDM_ENTITY_H
#define IDM_ENTITY_H

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include <cjson/cJSON.h>

#if defined(__GNUC__)
#define IDM_PRINTF(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define IDM_PRINTF(fmt, args)
#endif

enum idm_result {
    IDM_OK = 0,  /* done; a report may still hold warnings */
    IDM_INVALID, /* the input breaks a must-rule; the report says where and why */
    IDM_NOMEM,   /* out of memory: outputs are not set, a report may lack issues */
    IDM_BADARG,  /* a NULL or unusable argument: a bug in the caller */
};

enum idm_kind {
    IDM_MATERIAL = 0,
    IDM_METAMATERIAL,
    IDM_MAPPING,
    IDM_TEXTURE,
};
#define IDM_KIND_COUNT 4

/* "material", "metamaterial", "mapping", "texture"; static storage. */
const char *idm_kind_name(enum idm_kind kind);

/* The index member that holds the kind: "Materials", "Metamaterials", ...; static storage. */
const char *idm_kind_key(enum idm_kind kind);

/* ---- problem report ------------------------------------------------------------------- */

enum idm_severity {
    IDM_ERROR,   /* a must-rule is broken: the document is refused */
    IDM_WARNING, /* a should-rule is broken: the document is kept, the client is told */
};

/* Default for idm_report_init: issues listed per severity before the list is cut. */
#define IDM_REPORT_MAX 1000
/* Rule of the one entry that says a severity's list was cut. */
#define IDM_RULE_LIMIT "limit"

struct idm_issue {
    enum idm_severity severity;
    const char *rule; /* "R-PAR-1", static storage */
    char *pointer;    /* RFC 6901 pointer into the validated document; "" = the whole */
    char *message;    /* English; names the field, the allowed values and what was found */
};

/* Issues in the order found. Errors and warnings are capped separately (max each), so that a
 * flood of warnings never hides an error; the first issue past the cap of a severity is
 * replaced by one entry of that severity with rule IDM_RULE_LIMIT, and the rest are only
 * counted. Storage the caller owns: idm_report_init, then idm_report_cleanup. */
struct idm_report {
    struct idm_issue *issues; /* count entries, owned by the report */
    size_t count;
    size_t capacity;
    size_t errors;   /* errors found, also those not listed */
    size_t warnings; /* warnings found, also those not listed */
    size_t max;      /* cap per severity */
    bool nomem;      /* at least one issue was lost to out of memory */
};

/* Makes an empty report; max_per_severity 0 means IDM_REPORT_MAX. */
void idm_report_init(struct idm_report *report, size_t max_per_severity);

/* Frees every issue and leaves the report empty (init again to reuse it). */
void idm_report_cleanup(struct idm_report *report);

/* Adds one issue. rule: static storage. pointer: copied; NULL means "". The message is
 * printf-formatted and copied. Returns IDM_OK, or IDM_NOMEM (the issue is counted, not
 * listed, and report->nomem is set). */
enum idm_result idm_report_add(struct idm_report *report, enum idm_severity severity,
                               const char *rule, const char *pointer, const char *fmt, ...)
    IDM_PRINTF(5, 6);

/* idm_report_add with a va_list, for callers that format their own way. */
enum idm_result idm_report_vadd(struct idm_report *report, enum idm_severity severity,
                                const char *rule, const char *pointer, const char *fmt, va_list ap)
    IDM_PRINTF(5, 0);

/* ---- validation ----------------------------------------------------------------------- */

/* Absolute tolerance of the should-rule "Ambient = 0.3 R + 0.59 G + 0.11 B of Diffuse". */
#define IDM_AMBIENT_TOLERANCE 0.1

/*
 * Validates doc as an entity of kind and adds every problem found to report (all of them,
 * not the first). name_required: the index form, where each entity must carry its Name; in a
 * document of its own the URL gives the name and Name is optional. prefix: the RFC 6901
 * pointer of doc inside a larger document ("/Materials/3"), or NULL/"" when doc is the root;
 * it is used as given, so escape it. Returns IDM_OK when this call found no error (it may
 * have added warnings), IDM_INVALID when it found at least one, IDM_NOMEM, IDM_BADARG.
 *
 * Decided where the spec is silent or loose:
 * - A metamaterial takes every material parameter (R-META: "alle der oben genannten
 *   Komponenten") with the same checks, plus its own members; a material takes Overlay too
 *   (the spec calls it "der Materialparameter 'Overlay'"), not DoNotRescale, DeltaMapping,
 *   SheenMapping or Taxonomy.
 * - Should-rules are warnings citing R-PAR-1, on the entity's own values: Ambient further than
 *   IDM_AMBIENT_TOLERANCE from 0.3 R + 0.59 G + 0.11 B of Diffuse; Diffuse absent (material
 *   only: the spec wants it always, also with a DiffuseMap); Emission not black (a must for
 *   non-lights, but light sources are allowed and the data cannot tell); Alpha < 1 and any
 *   AlphaMap ("only in exceptional cases"). A name longer than IDM_NAME_MAX cites
 *   R-API-NAME-LENGTH (the server's limit), other name faults R-NAME-1. StdEdge other than
 * 1024/2048 warns with R-TEX-6. Hints are only given on values that are themselves valid.
 * - ScaleS, ScaleT any finite number but 0 (a factor: 0 collapses the texture, a negative one
 *   mirrors it); translations and Rotation are any finite number. Size and PatchSize need both
 * Width and Height, > 0 metres. StdEdge (ours, not the spec's) is an integer power of two in [256,
 * 8192]. An inline Mapping has no Name. A member given twice is an error.
 * - Taxonomy: mat and coa codes match exactly (lower case); numeric properties take JSON
 *   numbers or numeric strings ("0.5": plain decimals, no exponent), as real data carries
 *   both; col only the string "r, g, b"; an unknown mat stops the check of the other members.
 */
enum idm_result idm_entity_validate(enum idm_kind kind, const cJSON *doc, bool name_required,
                                    const char *prefix, struct idm_report *report);

/* The document's Name if it is a string, else NULL. Points into doc. */
const char *idm_entity_name(const cJSON *doc);

/* True when doc carries no Name, or one equal to url_name under ASCII case folding: the
 * check a PUT to .../textures/<url_name> needs. */
bool idm_entity_name_agrees(const cJSON *doc, const char *url_name);

/* The StdEdge of a stored texture document (text, len bytes, a JSON object this server
 * printed): the std derivative's longer edge it declares (R-TEX-6: 1024, or 2048 for large
 * patterns). Only that member is read (idm_json_pick), so a large document costs no tree. 0
 * when it is absent or not what idm_entity_validate accepts (an integer power of two in
 * [IDM_STD_EDGE_MIN, IDM_STD_EDGE_MAX]), or text is not an object: the caller's default then.
 * This is the one reading of StdEdge. */
#define IDM_STD_EDGE_MIN 256
#define IDM_STD_EDGE_MAX 8192
uint32_t idm_texture_std_edge(const char *text, size_t len);

/* ---- map parameters (R-TEX-5) --------------------------------------------------------- */

/* The map parameters of a material or metamaterial. */
#define IDM_MAP_COUNT 8

/* The map a map parameter names within its texture, spelt as in image file names (R-TEX-5):
 * "DiffuseMap" -> "diffuse", "NormalMap" -> "normals", "SheenMap" -> "sheen", "AlphaMap" ->
 * "alpha", "DiffuseDeltaMap" -> "diffuse_delta", ...; NULL when param is no map parameter.
 * Static storage. This table is the one place the correspondence is kept. */
const char *idm_map_image(const char *param);

/* The i-th map parameter ("DiffuseMap", ...), NULL for i >= IDM_MAP_COUNT. Static storage. */
const char *idm_map_param(size_t i);

/* ---- rules across entities ------------------------------------------------------------- */

/*
 * The must-rule of AlphaMap (R-PAR-1: "Dazu muss auch der Materialparameter Overlay gesetzt
 * werden") on a material's effective values (its own, else metamaterial's, R-META-1): an
 * effective AlphaMap needs an effective Overlay of true. metamaterial: the one the material
 * names, NULL for none. The error goes to prefix + "/Overlay". Returns IDM_OK, IDM_INVALID
 * (the error was added), IDM_NOMEM, IDM_BADARG.
 */
enum idm_result idm_material_check(const cJSON *material, const cJSON *metamaterial,
                                   const char *prefix, struct idm_report *report);

/*
 * The same rule seen from the metamaterial: would material (a stored material that names
 * metamaterial, called material_name) break it with this metamaterial? The error goes to the
 * metamaterial's prefix + "/AlphaMap" when the AlphaMap is the metamaterial's, else to
 * prefix + "/Overlay", and names the material. Returns as idm_material_check.
 */
enum idm_result idm_metamaterial_check_referrer(const cJSON *metamaterial, const cJSON *material,
                                                const char *material_name, const char *prefix,
                                                struct idm_report *report);

/* Absolute tolerance per channel of "Diffuse should equal the mean of the diffuse texture". */
#define IDM_DIFFUSE_MEAN_TOLERANCE 0.05

/* What the server found in the texture one map parameter of a document names. */
struct idm_map_fact {
    const char *param;   /* the map parameter: "NormalMap" */
    const char *texture; /* the texture's name, for the message */
    bool has_image;      /* the texture holds an image of idm_map_image(param) */
    bool has_mean;       /* DiffuseMap: mean holds the chosen diffuse image's mean colour */
    double mean[3];      /* R, G, B in [0, 1] */
    const char *file;    /* the chosen image's file name, for the message; may be NULL */
};

/*
 * Warnings that depend on the images of the textures doc (a material or metamaterial) names,
 * computed when the entity is read, since images may arrive after it: a fact without image
 * warns R-TEX-5 at prefix + "/<param>" naming the map and the texture; a DiffuseMap fact with
 * a mean warns R-PAR-1 at prefix + "/Diffuse" when doc's Diffuse is more than
 * IDM_DIFFUSE_MEAN_TOLERANCE away from it in any channel. Returns IDM_OK, IDM_NOMEM,
 * IDM_BADARG (a fact without texture, or whose param is no map parameter).
 */
enum idm_result idm_image_hints(const cJSON *doc, const struct idm_map_fact *facts, size_t n,
                                const char *prefix, struct idm_report *report);

/* ---- references (R-ENT-2) ------------------------------------------------------------- */

struct idm_ref {
    const char *role;   /* the member that refers: "DiffuseMap"; static storage */
    const char *target; /* the name referred to as written; points into the document, valid
                           while it lives and is not modified */
    enum idm_kind kind; /* the kind the target must have */
    char *pointer;      /* RFC 6901 pointer of the member; owned by the list */
};

struct idm_refs {
    struct idm_ref *items; /* count entries, in the order of the kind's field table */
    size_t count;
};

/*
 * Lists what doc refers to: a material's texture maps, Mapping (when a name) and
 * Metamaterial; a metamaterial's maps, DeltaMapping and SheenMapping; a texture's Mapping
 * (when a name). Inline mappings are not references; values that are not valid names
 * (already errors of idm_entity_validate) are left out. prefix as for idm_entity_validate.
 * *out is set to an empty list first; free it with idm_refs_cleanup. IDM_BADARG when doc is
 * not an object.
 */
enum idm_result idm_entity_refs(enum idm_kind kind, const cJSON *doc, const char *prefix,
                                struct idm_refs *out);

/* Frees the list's pointers and array, leaves it empty. */
void idm_refs_cleanup(struct idm_refs *refs);

/* ---- taxonomy (R-TAX-1) and metamaterial merge (R-ENT-3, R-META-1) --------------------- */

/*
 * The taxonomy with every property of its class present: given values as JSON numbers
 * (numeric strings converted), missing ones set to their default (rou, bri, con 0.5; col
 * "0.5, 0.5, 0.6"; fre 1; ref 1); mat and coa as given, coa absent when not given (it has no
 * default). This is how defaults are reported: validation does not list them as issues.
 * Returns IDM_INVALID (and no object) when idm_entity_validate would refuse the taxonomy.
 * *out: new object, the caller frees it with cJSON_Delete.
 */
enum idm_result idm_taxonomy_resolve(const cJSON *taxonomy, cJSON **out);

/* The material class ("wood", "metal", ... "other") that a mat code decides (R-TAX), NULL for
 * an unknown code or NULL. Static storage. */
const char *idm_taxonomy_class(const char *mat);

/*
 * The resolved view of a material: a copy of material in which every metamaterial member
 * other than Name and Extensions (every material parameter, DeltaMapping, SheenMapping,
 * DoNotRescale, Overlay, Taxonomy) is added where the material lacks it; on overlap the material's
 * value wins (R-META-1). Values are copied as they are (Taxonomy without defaults, mapping names
 * not resolved), so the view is for reading: it is no longer a valid material document.
 * metamaterial NULL: a plain copy. The caller passes the metamaterial the material names. *out: new
 * object, the caller frees it with cJSON_Delete.
 */
enum idm_result idm_material_resolve(const cJSON *material, const cJSON *metamaterial, cJSON **out);

#endif
