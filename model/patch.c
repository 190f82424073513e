/* JSON Merge Patch, RFC 7396; see idm_patch.h. */
#include "idm_patch.h"

#include <string.h>

static cJSON *merge(const cJSON *target, const cJSON *patch);

/* Sets obj[key] = value, in cur's place when cur is the old member; takes value over (deleted
 * on failure). Not cJSON_ReplaceItemInObject: in cJSON 1.7.15 it leaves a member without a
 * name when copying the name runs out of memory. */
static bool
put(cJSON *obj, cJSON *cur, const char *key, cJSON *value)
{
    if (!cur) {
        if (cJSON_AddItemToObject(obj, key, value))
            return true;
        cJSON_Delete(value);
        return false;
    }
    if (!value->string) {
        size_t len = strlen(key) + 1;
        value->string = cJSON_malloc(len);
        if (!value->string) {
            cJSON_Delete(value);
            return false;
        }
        memcpy(value->string, key, len);
    }
    return cJSON_ReplaceItemViaPointer(obj, cur, value);
}

/* Applies the object patch to the object obj in place; false when out of memory. */
static bool
apply(cJSON *obj, const cJSON *patch)
{
    const cJSON *m;
    cJSON_ArrayForEach(m, patch)
    {
        const char *key = m->string ? m->string : "";
        cJSON *cur = cJSON_GetObjectItemCaseSensitive(obj, key);
        if (cJSON_IsNull(m)) {
            cJSON *gone;
            while ((gone = cJSON_DetachItemFromObjectCaseSensitive(obj, key)))
                cJSON_Delete(gone);
            continue;
        }
        if (cJSON_IsObject(m) && cJSON_IsObject(cur)) {
            if (!apply(cur, m))
                return false;
            continue;
        }
        cJSON *value = merge(NULL, m);
        if (!value || !put(obj, cur, key, value))
            return false;
    }
    return true;
}

/* MergePatch(Target, Patch) of RFC 7396 section 2, on copies; NULL when out of memory. */
static cJSON *
merge(const cJSON *target, const cJSON *patch)
{
    if (!cJSON_IsObject(patch))
        return cJSON_Duplicate(patch, true);
    cJSON *result = cJSON_IsObject(target) ? cJSON_Duplicate(target, true) : cJSON_CreateObject();
    if (result && !apply(result, patch)) {
        cJSON_Delete(result);
        result = NULL;
    }
    return result;
}

enum idm_result
idm_merge_patch(const cJSON *target, const cJSON *patch, cJSON **out)
{
    if (!out)
        return IDM_BADARG;
    *out = NULL;
    if (!patch)
        return IDM_BADARG;
    *out = merge(target, patch);
    return *out ? IDM_OK : IDM_NOMEM;
}
