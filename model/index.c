/*
 * The material index: validation (entities, R-NAME-2 uniqueness, R-ENT-2 closure, the
 * AlphaMap/Overlay rule with each material's metamaterial) over one table of names sorted
 * under case folding, and building; see idm_index.h.
 */
#include "idm_index.h"
#include "idm_name.h"
#include "idm_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* Root members; the four kinds' arrays take slots 3 + kind. */
static const char *const root_members[] = {
    "Version", "Project", "Extensions", "Materials", "Metamaterials", "Mappings", "Textures",
};
#define ROOT_KINDS 3
#define ROOT_COUNT (sizeof root_members / sizeof root_members[0])

/* An entity's name, for the table of names. */
struct named {
    const char *name; /* into the index */
    enum idm_kind kind;
    size_t index; /* position in its array */
    size_t seq;   /* document order */
};

struct names {
    struct named *items;
    size_t count, cap;
};

/* Enough for "/Metamaterials/<size_t>/Name". */
#define PTR_MAX 64

static bool
names_push(struct names *n, const char *name, enum idm_kind kind, size_t index)
{
    struct named *grown = idm_grow(n->items, &n->cap, n->count, sizeof *grown);
    if (!grown)
        return false;
    n->items = grown;
    n->items[n->count] = (struct named){name, kind, index, n->count};
    n->count++;
    return true;
}

static int
named_cmp(const void *a, const void *b)
{
    const struct named *x = a, *y = b;
    int r = strcasecmp(x->name, y->name);
    return r ? r : (x->seq > y->seq) - (x->seq < y->seq);
}

/* Index of the first entry equal to name under case folding, or n->count. */
static size_t
names_find(const struct names *n, const char *name)
{
    size_t lo = 0, hi = n->count;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (strcasecmp(n->items[mid].name, name) < 0)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < n->count && strcasecmp(n->items[lo].name, name) == 0 ? lo : n->count;
}

static void
entity_pointer(char buf[PTR_MAX], enum idm_kind kind, size_t index, const char *member)
{
    snprintf(buf, PTR_MAX, "/%s/%zu%s", idm_kind_key(kind), index, member);
}

/* Version, Project, Extensions and each array's shape; validates the entities and collects
 * their names. */
static void
check_root_member(const cJSON *m, int slot, const cJSON *arrays[], struct names *names,
                  struct idm_report *report, bool *nomem)
{
    char ptr[PTR_MAX];
    snprintf(ptr, sizeof ptr, "/%s", root_members[slot]);
    struct idm_echo echo;
    if (slot == 0 && !cJSON_IsString(m)) {
        idm_report_add(report, IDM_ERROR, "R-IDX-1", ptr,
                       "Version must be the string \"" IDM_INDEX_VERSION "\"");
    } else if (slot == 0 && strcmp(m->valuestring, IDM_INDEX_VERSION) != 0) {
        idm_report_add(report, IDM_ERROR, "R-IDX-1", ptr,
                       "Version must be \"" IDM_INDEX_VERSION "\" (got \"%s\")",
                       idm_echo(&echo, m->valuestring));
    } else if (slot == 1 && !cJSON_IsString(m)) {
        idm_report_add(report, IDM_ERROR, "R-IDX-1", ptr, "Project must be a string");
    } else if (slot == 1) {
        enum idm_name_fault fault = idm_name_check(m->valuestring, strlen(m->valuestring));
        if (fault != IDM_NAME_OK)
            idm_report_add(report, IDM_ERROR, idm_name_fault_rule(fault), ptr,
                           "Project '%s' is not valid: %s", idm_echo(&echo, m->valuestring),
                           idm_name_fault_message(fault));
    } else if (slot == 2 && !cJSON_IsObject(m)) {
        idm_report_add(report, IDM_ERROR, "R-IDX-1", ptr, "Extensions must be an object");
    } else if (slot >= ROOT_KINDS && !cJSON_IsArray(m)) {
        idm_report_add(report, IDM_ERROR, "R-IDX-1", ptr, "%s must be an array", ptr + 1);
    } else if (slot >= ROOT_KINDS) {
        enum idm_kind kind = (enum idm_kind)(slot - ROOT_KINDS);
        arrays[kind] = m;
        size_t i = 0;
        const cJSON *e;
        cJSON_ArrayForEach(e, m)
        {
            entity_pointer(ptr, kind, i, "");
            if (idm_entity_validate(kind, e, true, ptr, report) == IDM_NOMEM)
                *nomem = true;
            const char *name = idm_entity_name(e);
            if (name && idm_name_check(name, strlen(name)) == IDM_NAME_OK &&
                !names_push(names, name, kind, i))
                *nomem = true;
            i++;
        }
    }
}

/* R-NAME-2: each later entity of a group of equal names collides with the group's first. */
static void
check_unique(const struct names *n, struct idm_report *report)
{
    for (size_t first = 0, i = 1; i < n->count; i++) {
        const struct named *a = &n->items[first], *b = &n->items[i];
        if (strcasecmp(a->name, b->name) != 0) {
            first = i;
            continue;
        }
        char at[PTR_MAX], earlier[PTR_MAX];
        entity_pointer(at, b->kind, b->index, "/Name");
        entity_pointer(earlier, a->kind, a->index, "");
        idm_report_add(report, IDM_ERROR, "R-NAME-2", at,
                       "Name '%s' collides with the %s '%s' at %s: names must differ "
                       "case-insensitively across all kinds",
                       b->name, idm_kind_name(a->kind), a->name, earlier);
    }
}

/* R-ENT-2: every reference of every entity names an entity of the right kind. */
static bool
check_closure(const cJSON *arrays[], const struct names *n, struct idm_report *report)
{
    for (int kind = 0; kind < IDM_KIND_COUNT; kind++) {
        size_t i = 0;
        const cJSON *e;
        cJSON_ArrayForEach(e, arrays[kind])
        {
            char ptr[PTR_MAX];
            entity_pointer(ptr, (enum idm_kind)kind, i++, "");
            struct idm_refs refs;
            if (!cJSON_IsObject(e))
                continue;
            if (idm_entity_refs((enum idm_kind)kind, e, ptr, &refs) != IDM_OK)
                return false;
            for (size_t r = 0; r < refs.count; r++) {
                const struct idm_ref *ref = &refs.items[r];
                size_t at = names_find(n, ref->target), hit = at;
                while (hit < n->count && strcasecmp(n->items[hit].name, ref->target) == 0 &&
                       n->items[hit].kind != ref->kind)
                    hit++;
                if (at == n->count)
                    idm_report_add(report, IDM_ERROR, "R-ENT-2", ref->pointer,
                                   "%s names '%s', but there is no %s named '%s' in this project",
                                   ref->role, ref->target, idm_kind_name(ref->kind), ref->target);
                else if (hit == n->count || strcasecmp(n->items[hit].name, ref->target) != 0)
                    idm_report_add(report, IDM_ERROR, "R-ENT-2", ref->pointer,
                                   "%s names '%s' which is a %s, not a %s", ref->role,
                                   n->items[at].name, idm_kind_name(n->items[at].kind),
                                   idm_kind_name(ref->kind));
            }
            idm_refs_cleanup(&refs);
        }
    }
    return true;
}

/* The metamaterial named name in the index (metas: its array's elements by position), or
 * NULL. */
static const cJSON *
find_metamaterial(const struct names *n, const cJSON *const *metas, const char *name)
{
    for (size_t at = names_find(n, name); at < n->count && strcasecmp(n->items[at].name, name) == 0;
         at++)
        if (n->items[at].kind == IDM_METAMATERIAL)
            return metas[n->items[at].index];
    return NULL;
}

/* R-PAR-1 on each material's effective values: AlphaMap needs Overlay, with the metamaterial
 * the material names in this index. False when out of memory. */
static bool
check_materials(const cJSON *arrays[], const struct names *n, struct idm_report *report)
{
    int n_metas = cJSON_GetArraySize(arrays[IDM_METAMATERIAL]);
    const cJSON **metas = malloc((n_metas > 0 ? (size_t)n_metas : 1) * sizeof *metas);
    if (!metas)
        return false;
    size_t i = 0;
    const cJSON *e;
    cJSON_ArrayForEach(e, arrays[IDM_METAMATERIAL]) metas[i++] = e;
    bool ok = true;
    i = 0;
    cJSON_ArrayForEach(e, arrays[IDM_MATERIAL])
    {
        char ptr[PTR_MAX];
        entity_pointer(ptr, IDM_MATERIAL, i++, "");
        if (!cJSON_IsObject(e))
            continue;
        const cJSON *name = cJSON_GetObjectItemCaseSensitive(e, "Metamaterial");
        const cJSON *meta =
            cJSON_IsString(name) ? find_metamaterial(n, metas, name->valuestring) : NULL;
        if (meta && !cJSON_IsObject(meta))
            meta = NULL;
        if (idm_material_check(e, meta, ptr, report) == IDM_NOMEM)
            ok = false;
    }
    free(metas);
    return ok;
}

enum idm_result
idm_index_validate(const cJSON *index, struct idm_report *report)
{
    if (!index || !report)
        return IDM_BADARG;
    size_t errors = report->errors;
    bool nomem = false, was_nomem = report->nomem;
    const cJSON *arrays[IDM_KIND_COUNT] = {NULL};
    struct names names = {NULL, 0, 0};
    if (!cJSON_IsObject(index)) {
        idm_report_add(report, IDM_ERROR, "R-IDX-1", "", "the index must be a JSON object");
        goto out;
    }
    unsigned seen = 0;
    const cJSON *m;
    cJSON_ArrayForEach(m, index)
    {
        const char *key = m->string ? m->string : "";
        int slot = -1;
        for (size_t i = 0; i < ROOT_COUNT && slot < 0; i++)
            if (strcmp(key, root_members[i]) == 0)
                slot = (int)i;
        char *ptr = malloc(2 * strlen(key) + 2);
        if (!ptr) {
            nomem = true;
            goto out;
        }
        ptr[0] = '/';
        idm_pointer_escape(ptr + 1, key);
        struct idm_echo echo;
        if (slot < 0)
            idm_report_add(report, IDM_ERROR, "R-IDX-1", ptr, "'%s' is not a member of the index",
                           idm_echo(&echo, key));
        else if (seen & (1u << slot))
            idm_report_add(report, IDM_ERROR, "R-IDX-1", ptr, "%s is given twice", key);
        else
            check_root_member(m, slot, arrays, &names, report, &nomem);
        if (slot >= 0)
            seen |= 1u << slot;
        free(ptr);
    }
    if (!(seen & 1u))
        idm_report_add(report, IDM_ERROR, "R-IDX-1", "/Version",
                       "Version is required (\"" IDM_INDEX_VERSION "\")");
    if (names.count)
        qsort(names.items, names.count, sizeof *names.items, named_cmp);
    check_unique(&names, report);
    if (!nomem && !check_closure(arrays, &names, report))
        nomem = true;
    if (!nomem && !check_materials(arrays, &names, report))
        nomem = true;
out:
    free(names.items);
    if (nomem || (report->nomem && !was_nomem))
        return IDM_NOMEM;
    return report->errors > errors ? IDM_INVALID : IDM_OK;
}

/* ---- building ------------------------------------------------------------------------- */

static int
entry_cmp(const void *a, const void *b)
{
    const struct idm_index_entry *x = *(const struct idm_index_entry *const *)a;
    const struct idm_index_entry *y = *(const struct idm_index_entry *const *)b;
    int r = strcasecmp(x->name, y->name);
    if (r == 0)
        r = strcmp(x->name, y->name);
    return r ? r : (x > y) - (x < y);
}

/* Name first, then the document's other members in their order. */
static bool
add_entry(cJSON *array, const struct idm_index_entry *e)
{
    cJSON *obj = cJSON_CreateObject();
    bool ok = obj && idm_json_add(obj, "Name", cJSON_CreateString(e->name));
    const cJSON *m;
    cJSON_ArrayForEach(m, e->doc)
    {
        if (ok && m->string && strcmp(m->string, "Name") != 0)
            ok = idm_json_add(obj, m->string, cJSON_Duplicate(m, true));
    }
    if (ok && cJSON_AddItemToArray(array, obj))
        return true;
    cJSON_Delete(obj);
    return false;
}

enum idm_result
idm_index_build(const char *project, const struct idm_index_entry *entries, size_t count,
                cJSON **out)
{
    if (!out || (count && !entries))
        return IDM_BADARG;
    *out = NULL;
    for (size_t i = 0; i < count; i++)
        if ((unsigned)entries[i].kind >= IDM_KIND_COUNT || !entries[i].name ||
            !cJSON_IsObject(entries[i].doc))
            return IDM_BADARG;
    const struct idm_index_entry **order = malloc((count ? count : 1) * sizeof *order);
    cJSON *root = cJSON_CreateObject();
    cJSON *arrays[IDM_KIND_COUNT];
    bool ok = order && root &&
              idm_json_add(root, "Version", cJSON_CreateString(IDM_INDEX_VERSION)) &&
              (!project || idm_json_add(root, "Project", cJSON_CreateString(project)));
    for (int k = 0; ok && k < IDM_KIND_COUNT; k++) {
        arrays[k] = cJSON_CreateArray();
        ok = idm_json_add(root, idm_kind_key((enum idm_kind)k), arrays[k]);
    }
    if (ok) {
        for (size_t i = 0; i < count; i++)
            order[i] = &entries[i];
        qsort(order, count, sizeof *order, entry_cmp);
    }
    for (size_t i = 0; ok && i < count; i++)
        ok = add_entry(arrays[order[i]->kind], order[i]);
    free(order);
    if (!ok) {
        cJSON_Delete(root);
        return IDM_NOMEM;
    }
    *out = root;
    return IDM_OK;
}
