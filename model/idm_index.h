/*
 * idm_index: the material index (R-IDX-1), one JSON document describing a whole project:
 *
 *   { "Version": "1.2", "Project": "<name>", "Materials": [...], "Metamaterials": [...],
 *     "Mappings": [...], "Textures": [...], "Extensions": {...} }
 *
 * Version is required; Project (a name by R-NAME-1), Extensions (vendor data, kept
 * verbatim) and each array are optional. Every array element is an entity document as in
 * idm_entity.h, with its Name required. Validation checks each entity, the case-insensitive
 * uniqueness of names across all kinds (R-NAME-2), the closure of references (R-ENT-2) and,
 * for every material, the rules on its effective values with the metamaterial it names in the
 * index (idm_material_check: AlphaMap needs Overlay), in O(n log n) for n entities.
 *
 * Documents are owned by the caller. No I/O, no mutable globals; thread-safe as long as two
 * threads do not share one report.
 */
#ifndef IDM_INDEX_H
#define IDM_INDEX_H

#include <stddef.h>

#include <cjson/cJSON.h>

#include "idm_entity.h"

#define IDM_INDEX_VERSION "1.2"

/*
 * Validates a whole index and adds every problem to report, with pointers from the index's
 * root ("/Materials/12/DiffuseMap"). A name collision is reported at the later entity's
 * /Name and names the earlier one; a dangling or wrong-kind reference at the referring
 * member. Returns IDM_OK when no error was found (warnings may have been added),
 * IDM_INVALID, IDM_NOMEM or IDM_BADARG.
 */
enum idm_result idm_index_validate(const cJSON *index, struct idm_report *report);

/* One entity for idm_index_build. */
struct idm_index_entry {
    enum idm_kind kind;
    const char *name; /* the stored spelling; replaces any Name inside doc */
    const cJSON *doc; /* the entity document (an object), borrowed */
};

/*
 * Builds an index document: Version, Project (left out when project is NULL), then all four
 * arrays (empty ones too), each sorted by name under ASCII case folding, ties (which a valid
 * project cannot have) by byte order, then input order. Each element is Name followed by the
 * document's other members in their order. Nothing is validated: pass entities that were.
 * *out: new object, the caller frees it with cJSON_Delete.
 */
enum idm_result idm_index_build(const char *project, const struct idm_index_entry *entries,
                                size_t count, cJSON **out);

#endif
