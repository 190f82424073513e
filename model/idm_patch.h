/*
 * idm_patch: JSON Merge Patch (RFC 7396) on cJSON trees, for PATCH requests.
 *
 * A pure function: neither input is modified, the result is a new tree. Member names match
 * case-sensitively. No I/O, no globals; thread-safe.
 */
#ifndef IDM_PATCH_H
#define IDM_PATCH_H

#include <cjson/cJSON.h>

#include "idm_entity.h"

/*
 * Applies patch to target as RFC 7396 section 2 defines it. target NULL stands for an absent
 * document. When patch is not an object the result is a copy of patch (a null patch gives a
 * null document: the caller decides what that means for an entity). Returns IDM_OK,
 * IDM_NOMEM or IDM_BADARG (patch NULL). *out: new tree, the caller frees it with
 * cJSON_Delete.
 */
enum idm_result idm_merge_patch(const cJSON *target, const cJSON *patch, cJSON **out);

#endif
