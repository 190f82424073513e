/* OpenConfiguration import: form detection, material conversion, naming; see
 * idm_openconfig.h. */
#include "idm_openconfig.h"
#include "idm_index.h"
#include "idm_json.h"
#include "idm_name.h"
#include "idm_util.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

enum idm_doc_form
idm_doc_form_detect(const cJSON *doc)
{
    if (!cJSON_IsObject(doc))
        return IDM_FORM_UNKNOWN;
    static const char *const index_keys[] = {"Version", "Materials", "Metamaterials", "Mappings",
                                             "Textures"};
    for (size_t i = 0; i < sizeof index_keys / sizeof index_keys[0]; i++)
        if (cJSON_GetObjectItemCaseSensitive(doc, index_keys[i]))
            return IDM_FORM_INDEX;
    const cJSON *m = cJSON_GetObjectItemCaseSensitive(doc, "materials");
    if (cJSON_IsObject(m) || cJSON_IsArray(m))
        return IDM_FORM_OPENCONFIG;
    const cJSON *f = cJSON_GetObjectItemCaseSensitive(doc, "format");
    if (cJSON_IsString(f) && strncmp(f->valuestring, "OpenConfiguration", 17) == 0)
        return IDM_FORM_OPENCONFIG;
    return IDM_FORM_UNKNOWN;
}

/* ---- names ---------------------------------------------------------------------------- */

static bool
name_byte(unsigned char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
           c == '-';
}

void
idm_oc_name_map(const char *source, char buf[])
{
    static const struct {
        const char *utf8, *ascii;
    } translit[] = {
        {"\xc3\xa4", "ae"}, {"\xc3\xb6", "oe"}, {"\xc3\xbc", "ue"}, {"\xc3\x9f", "ss"},
        {"\xc3\x84", "Ae"}, {"\xc3\x96", "Oe"}, {"\xc3\x9c", "Ue"},
    };
    size_t o = 0;
    bool run = false;
    for (const char *s = source; *s && o < IDM_NAME_MAX;) {
        const char *rep = NULL;
        for (size_t t = 0; t < sizeof translit / sizeof translit[0]; t++)
            if (strncmp(s, translit[t].utf8, 2) == 0)
                rep = translit[t].ascii;
        if (rep) {
            for (; *rep && o < IDM_NAME_MAX; rep++)
                buf[o++] = *rep;
            s += 2;
            run = false;
        } else if (name_byte((unsigned char)*s)) {
            buf[o++] = *s++;
            run = false;
        } else {
            if (!run)
                buf[o++] = '_';
            run = true;
            s++;
        }
    }
    buf[o] = '\0';
    if (o == 0)
        strcpy(buf, "unnamed");
}

static uint32_t
fold_hash(const char *s)
{
    uint32_t h = 2166136261u;
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c >= 'A' && c <= 'Z')
            c = (unsigned char)(c - 'A' + 'a');
        h = (h ^ c) * 16777619u;
    }
    return h;
}

/* A map from strings (borrowed: they must outlive the map) to indexes, compared under ASCII
 * case folding or byte for byte (exact): open addressing, never shrinks. What keeps every
 * find-or-make of the conversion constant-time, so that a document of n materials costs
 * O(n), not O(n^2) (a 2.5 MB scene of 20,000 materials took 28 s with linear searches). */
struct keymap {
    const char **keys;
    size_t *vals;
    size_t cap, count;
    bool exact; /* compared byte for byte, else under ASCII case folding */
};

static bool
key_equal(const struct keymap *m, const char *a, const char *b)
{
    return m->exact ? strcmp(a, b) == 0 : strcasecmp(a, b) == 0;
}

/* The index stored for key, or SIZE_MAX. */
static size_t
keymap_get(const struct keymap *m, const char *key)
{
    if (!m->cap)
        return SIZE_MAX;
    for (size_t i = fold_hash(key) & (m->cap - 1);; i = (i + 1) & (m->cap - 1)) {
        if (!m->keys[i])
            return SIZE_MAX;
        if (key_equal(m, m->keys[i], key))
            return m->vals[i];
    }
}

/* Stores val for key (not present yet). False when out of memory. */
static bool
keymap_put(struct keymap *m, const char *key, size_t val)
{
    if (2 * (m->count + 1) > m->cap) {
        size_t cap = m->cap ? 2 * m->cap : 64;
        const char **keys = calloc(cap, sizeof *keys);
        size_t *vals = malloc(cap * sizeof *vals);
        if (!keys || !vals) {
            free(keys);
            free(vals);
            return false;
        }
        for (size_t i = 0; i < m->cap; i++) {
            if (!m->keys[i])
                continue;
            size_t j = fold_hash(m->keys[i]) & (cap - 1);
            while (keys[j])
                j = (j + 1) & (cap - 1);
            keys[j] = m->keys[i];
            vals[j] = m->vals[i];
        }
        free(m->keys);
        free(m->vals);
        m->keys = keys;
        m->vals = vals;
        m->cap = cap;
    }
    size_t j = fold_hash(key) & (m->cap - 1);
    while (m->keys[j])
        j = (j + 1) & (m->cap - 1);
    m->keys[j] = key;
    m->vals[j] = val;
    m->count++;
    return true;
}

static void
keymap_cleanup(struct keymap *m)
{
    free(m->keys);
    free(m->vals);
    memset(m, 0, sizeof *m);
}

/* A set of names under ASCII case folding: a keymap whose values are not used. */
static bool
nameset_has(const struct keymap *set, const char *name)
{
    return keymap_get(set, name) != SIZE_MAX;
}

/* Adds name (borrowed: it must outlive the set). False when out of memory. */
static bool
nameset_add(struct keymap *set, const char *name)
{
    return keymap_put(set, name, 0);
}

/* ---- conversion state ----------------------------------------------------------------- */

/* An entity to be named and built. */
struct pend {
    enum idm_kind kind;
    char *source;  /* the source's name (material key, folder, generated metamaterial name) */
    char *pointer; /* where the source names it, for naming warnings */
    char *key;     /* texture: folder, case folded by comparison; metamaterial: canonical JSON */
    char *name;    /* assigned */
    cJSON *doc;    /* without Name */
    size_t seq;
};

/* A reference to fill in once names are known. */
struct ref {
    size_t from; /* pend index of the material */
    const char *param;
    size_t to; /* pend index of the texture or metamaterial */
};

struct conv {
    struct idm_report *report;
    bool nomem;
    struct pend *pends;
    size_t npend, cap_pend;
    struct ref *refs;
    size_t nref, cap_ref;
    struct idm_oc_image *images;
    size_t nimg, cap_img;
    struct keymap textures; /* folded texture key (pend key) -> pend */
    struct keymap metas;    /* canonical JSON (pend key) -> pend */
    struct keymap image_of; /* folded "<texture key>/<file>" (img_keys) -> image */
    char **img_keys;        /* per image, owned; n_img_keys of them */
    size_t n_img_keys, cap_img_keys;
};

static void warn(struct conv *c, const char *rule, const char *pointer, const char *fmt, ...)
    IDM_PRINTF(4, 5);

static void
warn(struct conv *c, const char *rule, const char *pointer, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    if (idm_report_vadd(c->report, IDM_WARNING, rule, pointer, fmt, ap) == IDM_NOMEM)
        c->nomem = true;
    va_end(ap);
}

/* base + "/" + seg escaped; malloc'd, NULL (and c->nomem) when out of memory. A NULL base is
 * an earlier join that ran out of memory. */
static char *
ptr_join(struct conv *c, const char *base, const char *seg)
{
    if (!base || !seg) {
        c->nomem = true;
        return NULL;
    }
    size_t bl = strlen(base);
    char *p = malloc(bl + 2 * strlen(seg) + 2);
    if (!p) {
        c->nomem = true;
        return NULL;
    }
    memcpy(p, base, bl);
    p[bl] = '/';
    idm_pointer_escape(p + bl + 1, seg);
    return p;
}

static size_t
pend_add(struct conv *c, enum idm_kind kind, const char *source, const char *pointer,
         const char *key, cJSON *doc)
{
    struct pend *grown = idm_grow(c->pends, &c->cap_pend, c->npend, sizeof *grown);
    if (!grown) {
        cJSON_Delete(doc);
        c->nomem = true;
        return SIZE_MAX;
    }
    c->pends = grown;
    struct pend *p = &c->pends[c->npend];
    *p = (struct pend){kind, strdup(source), strdup(pointer), key ? strdup(key) : NULL, NULL,
                       doc,  c->npend};
    if (!p->source || !p->pointer || (key && !p->key) || !doc) {
        free(p->source);
        free(p->pointer);
        free(p->key);
        cJSON_Delete(doc);
        c->nomem = true;
        return SIZE_MAX;
    }
    return c->npend++;
}

static void
ref_add(struct conv *c, size_t from, const char *param, size_t to)
{
    if (from == SIZE_MAX || to == SIZE_MAX)
        return;
    struct ref *grown = idm_grow(c->refs, &c->cap_ref, c->nref, sizeof *grown);
    if (!grown) {
        c->nomem = true;
        return;
    }
    c->refs = grown;
    c->refs[c->nref++] = (struct ref){from, param, to};
}

/* {"OpenConfiguration": {key: value}}, NULL when out of memory. */
static cJSON *
oc_extension(const char *key, const char *value)
{
    cJSON *ext = cJSON_CreateObject(), *oc = cJSON_CreateObject();
    if (!ext || !oc) {
        cJSON_Delete(ext);
        cJSON_Delete(oc);
        return NULL;
    }
    if (!idm_json_add(ext, "OpenConfiguration", oc) ||
        !idm_json_add(oc, key, cJSON_CreateString(value))) {
        cJSON_Delete(ext); /* oc is gone with ext, or was deleted by idm_json_add */
        return NULL;
    }
    return ext;
}

/* ---- images --------------------------------------------------------------------------- */

static const char *const map_names[] = {"diffuse",   "diffuse_delta",   "metalness", "normals",
                                        "roughness", "roughness_delta", "sheen",     "alpha"};

/* The resolution a file stem names (lower case), NULL when not understood. Accepts
 * "<map>_<res>" (spec), "[<prefix>_]standard|std|low|lowres|high|highres". */
static const char *
stem_res(const char *stem)
{
    static const struct {
        const char *word, *res;
    } words[] = {{"standard", "std"}, {"std", "std"},   {"low", "low"},
                 {"lowres", "low"},   {"high", "high"}, {"highres", "high"}};
    const char *us = strrchr(stem, '_');
    const char *word = us ? us + 1 : stem;
    size_t pl = us ? (size_t)(us - stem) : 0;
    bool prefix_ok = !us || (pl == 6 && strncmp(stem, "normal", 6) == 0);
    for (size_t i = 0; us && !prefix_ok && i < sizeof map_names / sizeof map_names[0]; i++)
        prefix_ok = strlen(map_names[i]) == pl && strncmp(stem, map_names[i], pl) == 0;
    if (!prefix_ok)
        return NULL;
    for (size_t i = 0; i < sizeof words / sizeof words[0]; i++)
        if (strcmp(word, words[i].word) == 0)
            return words[i].res;
    return NULL;
}

/* The texture for a map path: found or made. Returns its pend index, SIZE_MAX when the path is
 * empty or memory is short. */
static size_t
texture_for(struct conv *c, const char *path, const char *pointer, bool *tex_folder)
{
    const char *slash = strrchr(path, '/');
    const char *file = slash ? slash + 1 : path;
    size_t dir_len = slash ? (size_t)(slash - path) : 0;
    char key[1024], source[1024];
    *tex_folder = dir_len > 4 && strncasecmp(path + dir_len - 4, ".tex", 4) == 0;
    if (*tex_folder) {
        snprintf(key, sizeof key, "%.*s", (int)dir_len, path);
        const char *start = key + dir_len;
        while (start > key && start[-1] != '/')
            start--;
        snprintf(source, sizeof source, "%.*s", (int)(key + dir_len - 4 - start), start);
    } else {
        const char *dot = strrchr(file, '.');
        size_t n = dot ? (size_t)(dot - path) : strlen(path);
        snprintf(key, sizeof key, "%.*s", (int)n, path);
        snprintf(source, sizeof source, "%.*s", (int)(dot ? (size_t)(dot - file) : strlen(file)),
                 file);
    }
    size_t found = keymap_get(&c->textures, key);
    if (found != SIZE_MAX)
        return found;
    cJSON *doc = cJSON_CreateObject();
    if (!doc || !idm_json_add(doc, "Extensions", oc_extension("path", key))) {
        cJSON_Delete(doc);
        c->nomem = true;
        return SIZE_MAX;
    }
    size_t made = pend_add(c, IDM_TEXTURE, source, pointer, key, doc);
    if (made != SIZE_MAX && !keymap_put(&c->textures, c->pends[made].key, made))
        c->nomem = true;
    return made;
}

/* A map slot: map is the member's value (a path string or {map: path}); param the map
 * parameter; image the map within the texture. */
static void
convert_map(struct conv *c, size_t mat, const cJSON *map, const char *pointer, const char *param,
            const char *image)
{
    char *ptr = NULL;
    const cJSON *path = map;
    if (cJSON_IsObject(map)) {
        path = cJSON_GetObjectItemCaseSensitive(map, "map");
        ptr = ptr_join(c, pointer, "map");
        pointer = ptr ? ptr : pointer;
    }
    if (!cJSON_IsString(path) || !path->valuestring[0]) {
        warn(c, "R-PAR-2", pointer, "a map needs a path string; %s not imported", param);
        free(ptr);
        return;
    }
    const char *p = path->valuestring;
    bool tex_folder;
    size_t tex = texture_for(c, p, pointer, &tex_folder);
    if (tex == SIZE_MAX) {
        free(ptr);
        return;
    }
    ref_add(c, mat, param, tex);
    if (!tex_folder)
        warn(c, "R-TEX-5", pointer,
             "'%s' is not in a <Name>.tex folder; its image makes a texture of its own", p);
    const char *slash = strrchr(p, '/');
    const char *file = slash ? slash + 1 : p;
    const char *dot = strrchr(file, '.');
    const char *ext = NULL;
    if (dot && (strcasecmp(dot, ".jpg") == 0 || strcasecmp(dot, ".jpeg") == 0))
        ext = "jpg";
    else if (dot && strcasecmp(dot, ".png") == 0)
        ext = "png";
    else if (dot && strcasecmp(dot, ".webp") == 0)
        ext = "webp";
    if (!ext) {
        warn(c, "R-TEX-1", pointer,
             "'%s' is not a JPEG, PNG or WebP file name; the image is not imported", p);
        free(ptr);
        return;
    }
    char stem[256];
    size_t sl = (size_t)(dot - file);
    if (sl >= sizeof stem)
        sl = sizeof stem - 1;
    for (size_t i = 0; i < sl; i++)
        stem[i] = (char)((file[i] >= 'A' && file[i] <= 'Z') ? file[i] - 'A' + 'a' : file[i]);
    stem[sl] = '\0';
    const char *res = stem_res(stem);
    if (!res) {
        warn(c, "R-TEX-5", pointer,
             "the file name '%s' names no resolution; imported as the std resolution", file);
        res = "std";
    }
    struct idm_oc_image img = {0};
    img.map = image;
    img.res = res;
    img.ext = ext;
    snprintf(img.file, sizeof img.file, "%s_%s.%s", image, res, ext);
    if (strcasecmp(file, img.file) != 0)
        warn(c, "R-TEX-5", pointer,
             "'%s' is imported as '%s' (the spec's file name for the %s map)", file, img.file,
             image);
    char *img_key = malloc(strlen(c->pends[tex].key) + 1 + strlen(img.file) + 1);
    if (!img_key) {
        c->nomem = true;
        free(ptr);
        return;
    }
    sprintf(img_key, "%s/%s", c->pends[tex].key, img.file); /* a file name holds no '/' */
    size_t same = keymap_get(&c->image_of, img_key);
    if (same != SIZE_MAX) {
        free(img_key);
        const struct idm_oc_image *o = &c->images[same];
        if (strcasecmp(o->path, p) != 0)
            warn(c, "R-TEX-5", pointer,
                 "'%s' would be the same image '%s' as '%s' (named at %s); only the first is "
                 "imported",
                 p, img.file, o->path, o->pointer);
        free(ptr);
        return;
    }
    struct idm_oc_image *grown = idm_grow(c->images, &c->cap_img, c->nimg, sizeof *grown);
    if (grown)
        c->images = grown;
    char **keys =
        grown ? idm_grow(c->img_keys, &c->cap_img_keys, c->n_img_keys, sizeof *keys) : NULL;
    if (!keys) {
        free(img_key);
        c->nomem = true;
        free(ptr);
        return;
    }
    c->img_keys = keys;
    img.path = strdup(p);
    img.pointer = strdup(pointer);
    img.texture = strdup(c->pends[tex].key); /* the key for now; the name once assigned */
    if (!img.path || !img.pointer || !img.texture) {
        free(img.path);
        free(img.pointer);
        free(img.texture);
        free(img_key);
        c->nomem = true;
    } else if (!keymap_put(&c->image_of, img_key, c->nimg)) {
        free(img.path);
        free(img.pointer);
        free(img.texture);
        free(img_key);
        c->nomem = true;
    } else {
        c->img_keys[c->n_img_keys++] = img_key;
        c->images[c->nimg++] = img;
    }
    free(ptr);
}

/* ---- materials ------------------------------------------------------------------------ */

/* {red, green, blue} -> {Red, Green, Blue}; NULL (warned) when not such an object. */
static cJSON *
colour(struct conv *c, const cJSON *v, const char *pointer)
{
    static const char *const from[] = {"red", "green", "blue"}, *const to[] = {"Red", "Green",
                                                                               "Blue"};
    if (!cJSON_IsObject(v)) {
        warn(c, "R-PAR-2", pointer, "a colour must be an object {red, green, blue}; dropped");
        return NULL;
    }
    cJSON *out = cJSON_CreateObject();
    for (int i = 0; out && i < 3; i++) {
        const cJSON *ch = cJSON_GetObjectItemCaseSensitive(v, from[i]);
        if (!cJSON_IsNumber(ch)) {
            warn(c, "R-PAR-2", pointer, "a colour needs the numbers red, green and blue; dropped");
            cJSON_Delete(out);
            return NULL;
        }
        if (!idm_json_add(out, to[i], cJSON_CreateNumber(ch->valuedouble))) {
            cJSON_Delete(out);
            out = NULL;
            break;
        }
    }
    if (!out)
        c->nomem = true;
    return out;
}

/* A colour from flat members <prefix>R, <prefix>G, <prefix>B, or NULL when none is there. */
static cJSON *
flat_colour(struct conv *c, const cJSON *obj, const char *prefix, const char *pointer)
{
    static const char *const suffix = "RGB", *const to[] = {"Red", "Green", "Blue"};
    char key[32];
    const cJSON *ch[3];
    int found = 0;
    for (int i = 0; i < 3; i++) {
        snprintf(key, sizeof key, "%s%c", prefix, suffix[i]);
        ch[i] = cJSON_GetObjectItemCaseSensitive(obj, key);
        found += ch[i] != NULL;
    }
    if (!found)
        return NULL;
    if (!cJSON_IsNumber(ch[0]) || !cJSON_IsNumber(ch[1]) || !cJSON_IsNumber(ch[2])) {
        warn(c, "R-PAR-2", pointer, "%sR, %sG and %sB must all be numbers; dropped", prefix, prefix,
             prefix);
        return NULL;
    }
    cJSON *out = cJSON_CreateObject();
    for (int i = 0; out && i < 3; i++)
        if (!idm_json_add(out, to[i], cJSON_CreateNumber(ch[i]->valuedouble))) {
            cJSON_Delete(out);
            out = NULL;
        }
    if (!out)
        c->nomem = true;
    return out;
}

/* Sets doc's key to value (taken over); a NULL value can only come from out of memory. */
static void
put(struct conv *c, cJSON *doc, const char *key, cJSON *value)
{
    cJSON_DeleteItemFromObjectCaseSensitive(doc, key);
    if (!idm_json_add(doc, key, value))
        c->nomem = true;
}

/* put for a value that is NULL when it was dropped with a warning (colour, flat_colour). */
static void
put_opt(struct conv *c, cJSON *doc, const char *key, cJSON *value)
{
    if (value)
        put(c, doc, key, value);
}

/* The map slots: source member -> map parameter, map within the texture. */
static const struct {
    const char *member, *flat, *param, *image;
} slots[] = {
    {"diffuse", "diffuseMap", "DiffuseMap", "diffuse"},
    {"normal", "normalMap", "NormalMap", "normals"},
    {"roughness", "roughnessMap", "RoughnessMap", "roughness"},
    {"metalness", "metalnessMap", "MetalnessMap", "metalness"},
    {"sheen", "sheenMap", "SheenMap", "sheen"},
    {"alpha", "alphaMap", "AlphaMap", "alpha"},
    {"diffuseDelta", "diffuseDeltaMap", "DiffuseDeltaMap", "diffuse_delta"},
    {"roughnessDelta", "roughnessDeltaMap", "RoughnessDeltaMap", "roughness_delta"},
};
#define SLOT_COUNT (sizeof slots / sizeof slots[0])

static void
convert_mapping(struct conv *c, cJSON *doc, const cJSON *v, const char *pointer)
{
    static const char *const from[] = {"translationS", "translationT", "rotation", "scaleS",
                                       "scaleT"},
                             *const to[] = {"TranslationS", "TranslationT", "Rotation", "ScaleS",
                                            "ScaleT"};
    if (!cJSON_IsObject(v)) {
        warn(c, "R-PAR-2", pointer, "mapping must be an object; dropped");
        return;
    }
    cJSON *m = cJSON_CreateObject();
    if (!m) {
        c->nomem = true;
        return;
    }
    const cJSON *f;
    cJSON_ArrayForEach(f, v)
    {
        char *fp = ptr_join(c, pointer, f->string);
        int k = -1;
        for (int i = 0; i < 5; i++)
            if (strcmp(f->string, from[i]) == 0)
                k = i;
        if (k < 0 || !cJSON_IsNumber(f))
            warn(c, "R-PAR-2", fp ? fp : pointer,
                 k < 0 ? "'%s' is not a mapping member; dropped" : "'%s' must be a number; dropped",
                 f->string);
        else if (k >= 3 && f->valuedouble == 0)
            warn(c, "R-MAP-1", fp ? fp : pointer,
                 "%s 0 would collapse the texture; dropped (the default is 1)", to[k]);
        else
            put(c, m, to[k], cJSON_CreateNumber(f->valuedouble));
        free(fp);
    }
    if (cJSON_GetArraySize(m) > 0)
        put(c, doc, "Mapping", m);
    else
        cJSON_Delete(m);
}

/* Object members by name in byte order (names are unique: the reader refuses a member named
 * twice, and a tree made otherwise keeps its first in idm_json_add). */
static int
member_cmp(const void *a, const void *b)
{
    const cJSON *x = *(const cJSON *const *)a, *y = *(const cJSON *const *)b;
    return strcmp(x->string, y->string);
}

/* taxonomy and parameters -> the metamaterial for that combination, made or found. */
static size_t
metamaterial_for(struct conv *c, const cJSON *taxonomy, const cJSON *params, const char *tax_ptr,
                 const char *par_ptr)
{
    cJSON *doc = cJSON_CreateObject();
    if (!doc) {
        c->nomem = true;
        return SIZE_MAX;
    }
    if (taxonomy && cJSON_IsObject(taxonomy)) {
        /* Members in byte order, so that the combination has one canonical form. */
        cJSON *t = cJSON_CreateObject();
        size_t n = (size_t)cJSON_GetArraySize(taxonomy);
        const cJSON **order = malloc((n ? n : 1) * sizeof *order);
        if (!t || !order) {
            cJSON_Delete(t);
            free(order);
            cJSON_Delete(doc);
            c->nomem = true;
            return SIZE_MAX;
        }
        size_t i = 0;
        const cJSON *m;
        cJSON_ArrayForEach(m, taxonomy) order[i++] = m;
        qsort(order, n, sizeof *order, member_cmp);
        for (i = 0; i < n; i++)
            put(c, t, order[i]->string, cJSON_Duplicate(order[i], true));
        free(order);
        put(c, doc, "Taxonomy", t);
    } else if (taxonomy) {
        warn(c, "R-PAR-2", tax_ptr, "taxonomy must be an object; dropped");
    }
    if (params && cJSON_IsObject(params)) {
        static const struct {
            const char *from, *alt, *to;
        } p[] = {{"DoNotRescale", "doNotRescale", "DoNotRescale"},
                 {"Overlay", "overlay", "Overlay"}};
        const cJSON *m;
        cJSON_ArrayForEach(m, params)
        {
            int k = -1;
            for (int i = 0; i < 2; i++)
                if (strcmp(m->string, p[i].from) == 0 || strcmp(m->string, p[i].alt) == 0)
                    k = i;
            char *mp = ptr_join(c, par_ptr, m->string);
            if (k < 0)
                warn(c, "R-PAR-2", mp ? mp : par_ptr, "'%s' is not a parameter; dropped",
                     m->string);
            else if (!cJSON_IsBool(m))
                warn(c, "R-PAR-2", mp ? mp : par_ptr, "%s must be true or false; dropped", p[k].to);
            else
                put(c, doc, p[k].to, cJSON_CreateBool(cJSON_IsTrue(m)));
            free(mp);
        }
    } else if (params) {
        warn(c, "R-PAR-2", par_ptr, "parameters must be an object; dropped");
    }
    if (cJSON_GetArraySize(doc) == 0) {
        cJSON_Delete(doc);
        return SIZE_MAX;
    }
    char *key = idm_json_print(doc, NULL);
    if (!key) {
        cJSON_Delete(doc);
        c->nomem = true;
        return SIZE_MAX;
    }
    size_t found = keymap_get(&c->metas, key);
    if (found != SIZE_MAX) {
        free(key);
        cJSON_Delete(doc);
        return found;
    }
    uint32_t h = 2166136261u;
    for (const char *s = key; *s; s++)
        h = (h ^ (unsigned char)*s) * 16777619u;
    const cJSON *t = cJSON_GetObjectItemCaseSensitive(doc, "Taxonomy");
    const cJSON *mat = t ? cJSON_GetObjectItemCaseSensitive(t, "mat") : NULL;
    const cJSON *coa = t ? cJSON_GetObjectItemCaseSensitive(t, "coa") : NULL;
    char name[IDM_NAME_MAX + 1];
    if (cJSON_IsString(mat) && cJSON_IsString(coa))
        snprintf(name, sizeof name, "Meta-%.40s-%.40s-%08x", mat->valuestring, coa->valuestring,
                 (unsigned)h);
    else if (cJSON_IsString(mat))
        snprintf(name, sizeof name, "Meta-%.40s-%08x", mat->valuestring, (unsigned)h);
    else
        snprintf(name, sizeof name, "Meta-%08x", (unsigned)h);
    const char *where = tax_ptr ? tax_ptr : par_ptr ? par_ptr : "";
    size_t at = pend_add(c, IDM_METAMATERIAL, name, where, key, doc);
    free(key);
    if (at != SIZE_MAX && !keymap_put(&c->metas, c->pends[at].key, at))
        c->nomem = true;
    return at;
}

static void
convert_material(struct conv *c, const char *source, const cJSON *obj, const char *pointer)
{
    const cJSON *ig = cJSON_GetObjectItemCaseSensitive(obj, "ig");
    char *ig_ptr = NULL;
    if (cJSON_IsObject(ig)) {
        ig_ptr = ptr_join(c, pointer, "ig");
    } else {
        ig = obj;
    }
    const char *base = ig_ptr ? ig_ptr : pointer;
    cJSON *doc = cJSON_CreateObject();
    cJSON *ext = oc_extension("name", source);
    if (!doc || !ext) {
        cJSON_Delete(ext);
        cJSON_Delete(doc);
        free(ig_ptr);
        c->nomem = true;
        return;
    }
    size_t mat = pend_add(c, IDM_MATERIAL, source, pointer, NULL, doc);
    if (mat == SIZE_MAX) {
        cJSON_Delete(ext);
        free(ig_ptr);
        return;
    }
    const cJSON *taxonomy = NULL, *params = NULL;
    char *tax_ptr = NULL, *par_ptr = NULL;
    bool alpha_map = false;
    /* Members of the material object beside ig: only taxonomy and parameters. */
    if (ig != obj) {
        const cJSON *m;
        cJSON_ArrayForEach(m, obj)
        {
            char *mp = ptr_join(c, pointer, m->string);
            if (strcmp(m->string, "taxonomy") == 0) {
                taxonomy = m;
                tax_ptr = mp;
            } else if (strcmp(m->string, "parameters") == 0) {
                params = m;
                par_ptr = mp;
            } else {
                if (strcmp(m->string, "ig") != 0)
                    warn(c, "R-PAR-2", mp ? mp : pointer, "'%s' is not converted; dropped",
                         m->string);
                free(mp);
            }
        }
    }
    const cJSON *m;
    cJSON_ArrayForEach(m, ig)
    {
        const char *k = m->string;
        char *mp = ptr_join(c, base, k);
        const char *here = mp ? mp : base;
        bool done = true;
        doc = c->pends[mat].doc;
        int slot = -1;
        for (size_t i = 0; i < SLOT_COUNT; i++)
            if (strcmp(k, slots[i].member) == 0 || strcmp(k, slots[i].flat) == 0)
                slot = (int)i;
        if (strcmp(k, "taxonomy") == 0 || strcmp(k, "parameters") == 0) {
            bool tax = k[0] == 't';
            if (tax ? taxonomy != NULL : params != NULL) {
                warn(c, "R-PAR-2", here, "'%s' is given twice; this one is dropped", k);
            } else if (tax) {
                taxonomy = m;
                tax_ptr = mp;
                mp = NULL;
            } else {
                params = m;
                par_ptr = mp;
                mp = NULL;
            }
        } else if (slot >= 0 && strcmp(k, slots[slot].flat) == 0) {
            convert_map(c, mat, m, here, slots[slot].param, slots[slot].image);
            alpha_map |= strcmp(slots[slot].param, "AlphaMap") == 0;
        } else if (slot >= 0 && cJSON_IsObject(m)) {
            const cJSON *f;
            cJSON_ArrayForEach(f, m)
            {
                char *fp = ptr_join(c, here, f->string);
                const char *fhere = fp ? fp : here;
                const char *param = strcmp(k, "diffuse") == 0 ? "Diffuse"
                                    : strcmp(k, "alpha") == 0 ? "Alpha"
                                                              : NULL;
                if (strcmp(f->string, "map") == 0) {
                    convert_map(c, mat, f, fhere, slots[slot].param, slots[slot].image);
                    alpha_map |= strcmp(slots[slot].param, "AlphaMap") == 0;
                } else if (strcmp(f->string, "color") == 0 && param && param[0] == 'D') {
                    put_opt(c, doc, "Diffuse", colour(c, f, fhere));
                } else if (strcmp(f->string, "value") == 0 && param && param[0] == 'A' &&
                           cJSON_IsNumber(f)) {
                    put(c, doc, "Alpha", cJSON_CreateNumber(f->valuedouble));
                } else {
                    warn(c, "R-PAR-2", fhere, "'%s' of %s is not converted; dropped", f->string, k);
                }
                free(fp);
            }
        } else if (slot >= 0 && strcmp(k, "alpha") == 0 && cJSON_IsNumber(m)) {
            put(c, doc, "Alpha", cJSON_CreateNumber(m->valuedouble));
        } else if (strcmp(k, "specular") == 0 || strcmp(k, "emission") == 0) {
            const cJSON *col =
                cJSON_IsObject(m) ? cJSON_GetObjectItemCaseSensitive(m, "color") : NULL;
            const cJSON *f;
            cJSON_ArrayForEach(f, m)
            {
                if (strcmp(f->string, "color") != 0) {
                    char *fp = ptr_join(c, here, f->string);
                    warn(c, "R-PAR-2", fp ? fp : here, "'%s' of %s is not converted; dropped",
                         f->string, k);
                    free(fp);
                }
            }
            if (col) {
                char *cp = ptr_join(c, here, "color");
                put_opt(c, doc, k[0] == 's' ? "Specular" : "Emission",
                        colour(c, col, cp ? cp : here));
                free(cp);
            } else {
                warn(c, "R-PAR-2", here, "%s needs a color object; dropped", k);
            }
        } else if (strcmp(k, "ambient") == 0 && cJSON_IsNumber(m)) {
            put(c, doc, "Ambient", cJSON_CreateNumber(m->valuedouble));
        } else if (strcmp(k, "ambient") == 0 && cJSON_IsObject(m)) {
            const cJSON *col = cJSON_GetObjectItemCaseSensitive(m, "color");
            cJSON *rgb = colour(c, col, here);
            if (rgb) {
                double v = 0.3 * cJSON_GetObjectItem(rgb, "Red")->valuedouble +
                           0.59 * cJSON_GetObjectItem(rgb, "Green")->valuedouble +
                           0.11 * cJSON_GetObjectItem(rgb, "Blue")->valuedouble;
                cJSON_Delete(rgb);
                put(c, doc, "Ambient", cJSON_CreateNumber(v));
                warn(c, "R-PAR-2", here,
                     "the ambient colour is imported as Ambient %g (0.3 R + 0.59 G + 0.11 B)", v);
            }
        } else if (strcmp(k, "shininess") == 0 && cJSON_IsNumber(m)) {
            double v = m->valuedouble;
            if (v < 1) {
                warn(c, "R-PAR-1", here, "Shininess %g is raised to 1, the spec's minimum", v);
                v = 1;
            }
            put(c, doc, "Shininess", cJSON_CreateNumber(v));
        } else if (strcmp(k, "transparency") == 0 && cJSON_IsNumber(m)) {
            double v = 1 - m->valuedouble;
            warn(c, "R-PAR-2", here, "transparency %g is imported as Alpha %g (1 - transparency)",
                 m->valuedouble, v);
            put(c, doc, "Alpha", cJSON_CreateNumber(v));
        } else if (strcmp(k, "mapping") == 0) {
            convert_mapping(c, doc, m, here);
        } else if (strcmp(k, "size") == 0 && cJSON_IsObject(m)) {
            const cJSON *w = cJSON_GetObjectItemCaseSensitive(m, "width");
            const cJSON *h = cJSON_GetObjectItemCaseSensitive(m, "height");
            if (cJSON_IsNumber(w) && cJSON_IsNumber(h)) {
                cJSON *s = cJSON_CreateObject();
                if (s && idm_json_add(s, "Width", cJSON_CreateNumber(w->valuedouble)) &&
                    idm_json_add(s, "Height", cJSON_CreateNumber(h->valuedouble)))
                    put(c, doc, "Size", s);
                else {
                    cJSON_Delete(s);
                    c->nomem = true;
                }
            } else {
                warn(c, "R-PAR-2", here, "size needs the numbers width and height; dropped");
            }
        } else {
            done = false;
        }
        if (!done) {
            /* Flat colours are read below; everything else is not understood. */
            size_t kl = strlen(k);
            bool flat = kl > 1 && (k[kl - 1] == 'R' || k[kl - 1] == 'G' || k[kl - 1] == 'B') &&
                        ((kl == 8 && strncmp(k, "diffuse", 7) == 0) ||
                         (kl == 9 && strncmp(k, "specular", 8) == 0) ||
                         (kl == 9 && strncmp(k, "emission", 8) == 0));
            if (!flat)
                warn(c, "R-PAR-2", here, "'%s' is not converted%s; dropped", k,
                     cJSON_IsNumber(m) || cJSON_IsObject(m) ? "" : " (wrong JSON type)");
        }
        free(mp);
    }
    doc = c->pends[mat].doc;
    put_opt(c, doc, "Diffuse", flat_colour(c, ig, "diffuse", base));
    put_opt(c, doc, "Specular", flat_colour(c, ig, "specular", base));
    put_opt(c, doc, "Emission", flat_colour(c, ig, "emission", base));
    size_t meta = SIZE_MAX;
    if (taxonomy || params) {
        meta = metamaterial_for(c, taxonomy, params, tax_ptr, par_ptr);
        if (meta != SIZE_MAX) {
            ref_add(c, mat, "Metamaterial", meta);
            warn(c, "R-PAR-2", tax_ptr ? tax_ptr : par_ptr,
                 "%s%s%s moved to a metamaterial (the spec puts them there)",
                 taxonomy ? "taxonomy" : "", taxonomy && params ? " and " : "",
                 params ? "parameters" : "");
        }
    }
    if (alpha_map) {
        const cJSON *ov = meta != SIZE_MAX
                              ? cJSON_GetObjectItemCaseSensitive(c->pends[meta].doc, "Overlay")
                              : NULL;
        if (!cJSON_IsTrue(ov)) {
            put(c, c->pends[mat].doc, "Overlay", cJSON_CreateTrue());
            warn(c, "R-PAR-1", pointer,
                 "the material has an AlphaMap but no Overlay: Overlay true is set, as the spec "
                 "requires");
        }
    }
    /* Extensions last, after every parameter. */
    put(c, c->pends[mat].doc, "Extensions", ext);
    free(tax_ptr);
    free(par_ptr);
    free(ig_ptr);
}

/* ---- naming and building ---------------------------------------------------------------- */

static int
pend_order(const void *x, const void *y)
{
    const struct pend *a = *(const struct pend *const *)x, *b = *(const struct pend *const *)y;
    static const int rank[IDM_KIND_COUNT] = {
        [IDM_MATERIAL] = 0, [IDM_TEXTURE] = 1, [IDM_METAMATERIAL] = 2, [IDM_MAPPING] = 3};
    if (rank[a->kind] != rank[b->kind])
        return rank[a->kind] - rank[b->kind];
    int r = strcmp(a->source, b->source);
    return r ? r : (a->seq > b->seq) - (a->seq < b->seq);
}

/* The names not to give out: those placed by this conversion, and the reserved ones; of these,
 * with kinds, only the reserved names of other kinds than the one asking. */
struct taken {
    struct keymap placed;
    struct keymap reserved[IDM_KIND_COUNT + 1]; /* per kind; [IDM_KIND_COUNT]: kind unknown */
};

static bool
taken_has(const struct taken *t, const char *name, enum idm_kind kind)
{
    if (nameset_has(&t->placed, name))
        return true;
    for (int k = 0; k <= IDM_KIND_COUNT; k++)
        if (k != (int)kind && nameset_has(&t->reserved[k], name))
            return true;
    return false;
}

static void
taken_cleanup(struct taken *t)
{
    keymap_cleanup(&t->placed);
    for (int k = 0; k <= IDM_KIND_COUNT; k++)
        keymap_cleanup(&t->reserved[k]);
}

/* Gives p its name: its mapping, suffixed until free. */
static void
assign(struct conv *c, struct taken *taken, struct pend *p, bool keep)
{
    char base[IDM_NAME_MAX + 1], name[IDM_NAME_MAX + 1];
    if (keep)
        snprintf(base, sizeof base, "%s", p->source);
    else
        idm_oc_name_map(p->source, base);
    snprintf(name, sizeof name, "%s", base);
    for (unsigned n = 2; taken_has(taken, name, p->kind); n++) {
        char suffix[16];
        int sl = snprintf(suffix, sizeof suffix, "-%u", n);
        size_t bl = strlen(base);
        if (bl + (size_t)sl > IDM_NAME_MAX)
            bl = IDM_NAME_MAX - (size_t)sl;
        memcpy(name, base, bl);
        memcpy(name + bl, suffix, (size_t)sl + 1);
    }
    p->name = strdup(name);
    if (!p->name || !nameset_add(&taken->placed, p->name)) {
        c->nomem = true;
        return;
    }
    if (p->kind == IDM_METAMATERIAL && strcmp(name, base) == 0)
        return; /* a generated name, not a conversion */
    if (strcmp(name, base) != 0 && strcmp(base, p->source) != 0)
        warn(c, "R-NAME-2", p->pointer,
             "the %s '%s' would be named '%s', which collides case-insensitively with an "
             "earlier name; imported as '%s'",
             idm_kind_name(p->kind), p->source, base, name);
    else if (strcmp(name, base) != 0)
        warn(c, "R-NAME-2", p->pointer,
             "the %s name '%s' collides case-insensitively with an earlier name; imported as "
             "'%s'",
             idm_kind_name(p->kind), base, name);
    else if (strlen(p->source) > IDM_NAME_MAX &&
             idm_name_check(p->source, IDM_NAME_MAX) == IDM_NAME_OK)
        warn(c, "R-API-NAME-LENGTH", p->pointer,
             "the %s name '%.40s...' is longer than %d characters; imported as '%s'",
             idm_kind_name(p->kind), p->source, IDM_NAME_MAX, name);
    else if (strcmp(name, p->source) != 0)
        warn(c, "R-NAME-1", p->pointer,
             "'%s' is not a valid %s name (A-Z, a-z, 0-9, '_', '-'); imported as '%s'", p->source,
             idm_kind_name(p->kind), name);
}

static bool
name_all(struct conv *c, const struct idm_oc_options *o)
{
    struct taken taken = {0};
    bool ok = true;
    for (size_t i = 0; o && i < o->reserved_count && ok; i++) {
        unsigned k = o->reserved_kinds ? (unsigned)o->reserved_kinds[i] : IDM_KIND_COUNT;
        ok = nameset_add(&taken.reserved[k < IDM_KIND_COUNT ? k : IDM_KIND_COUNT], o->reserved[i]);
    }
    struct pend **order = malloc((c->npend ? c->npend : 1) * sizeof *order);
    if (!order || !ok) {
        free(order);
        taken_cleanup(&taken);
        return false;
    }
    for (size_t i = 0; i < c->npend; i++)
        order[i] = &c->pends[i];
    qsort(order, c->npend, sizeof *order, pend_order);
    /* Valid names first, each kept unless an earlier one took it. */
    for (size_t i = 0; i < c->npend && !c->nomem; i++) {
        struct pend *p = order[i];
        if (p->kind != IDM_METAMATERIAL &&
            idm_name_check(p->source, strlen(p->source)) == IDM_NAME_OK &&
            !taken_has(&taken, p->source, p->kind))
            assign(c, &taken, p, true);
    }
    for (size_t i = 0; i < c->npend && !c->nomem; i++)
        if (!order[i]->name)
            assign(c, &taken, order[i], false);
    free(order);
    taken_cleanup(&taken);
    return !c->nomem;
}

static void
conv_cleanup(struct conv *c)
{
    for (size_t i = 0; i < c->npend; i++) {
        free(c->pends[i].source);
        free(c->pends[i].pointer);
        free(c->pends[i].key);
        free(c->pends[i].name);
        cJSON_Delete(c->pends[i].doc);
    }
    free(c->pends);
    free(c->refs);
    for (size_t i = 0; i < c->nimg; i++) {
        free(c->images[i].path);
        free(c->images[i].pointer);
        free(c->images[i].texture);
    }
    free(c->images);
    for (size_t i = 0; i < c->n_img_keys; i++)
        free(c->img_keys[i]);
    free(c->img_keys);
    keymap_cleanup(&c->textures);
    keymap_cleanup(&c->metas);
    keymap_cleanup(&c->image_of);
}

/* A path's tail at a '/' (or the whole path) and its image: the index of idm_oc_image_match,
 * sorted by tail under ASCII case folding, then image. */
struct tail {
    const char *s;
    size_t image;
};

struct idm_oc_match {
    struct tail *tails;  /* every tail of every image's path, whole ones included */
    struct tail *wholes; /* the whole paths only */
    size_t ntails, nwholes;
};

static int
tail_cmp(const void *a, const void *b)
{
    const struct tail *x = a, *y = b;
    int c = strcasecmp(x->s, y->s);
    return c ? c : (x->image > y->image) - (x->image < y->image);
}

/* The first image >= from in the sorted list whose tail is s, or SIZE_MAX. */
static size_t
tail_find(const struct tail *list, size_t n, const char *s, size_t from)
{
    const struct tail probe = {s, from};
    size_t lo = 0, hi = n;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (tail_cmp(&list[mid], &probe) < 0)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < n && strcasecmp(list[lo].s, s) == 0 ? list[lo].image : SIZE_MAX;
}

static bool
match_build(struct idm_oc_result *r)
{
    size_t n = 0;
    for (size_t i = 0; i < r->image_count; i++) {
        n++;
        for (const char *p = r->images[i].path; *p; p++)
            n += *p == '/' && p[1] != '\0';
    }
    struct idm_oc_match *m = calloc(1, sizeof *m);
    if (!m)
        return false;
    m->tails = malloc((n ? n : 1) * sizeof *m->tails);
    m->wholes = malloc((r->image_count ? r->image_count : 1) * sizeof *m->wholes);
    if (!m->tails || !m->wholes) {
        free(m->tails);
        free(m->wholes);
        free(m);
        return false;
    }
    for (size_t i = 0; i < r->image_count; i++) {
        const char *path = r->images[i].path;
        m->wholes[m->nwholes++] = (struct tail){path, i};
        m->tails[m->ntails++] = (struct tail){path, i};
        for (const char *p = path; *p; p++)
            if (*p == '/' && p[1] != '\0')
                m->tails[m->ntails++] = (struct tail){p + 1, i};
    }
    qsort(m->tails, m->ntails, sizeof *m->tails, tail_cmp);
    qsort(m->wholes, m->nwholes, sizeof *m->wholes, tail_cmp);
    r->match = m;
    return true;
}

void
idm_oc_result_cleanup(struct idm_oc_result *r)
{
    if (!r)
        return;
    cJSON_Delete(r->index);
    for (size_t i = 0; i < r->image_count; i++) {
        free(r->images[i].path);
        free(r->images[i].pointer);
        free(r->images[i].texture);
    }
    free(r->images);
    if (r->match) {
        free(r->match->tails);
        free(r->match->wholes);
        free(r->match);
    }
    memset(r, 0, sizeof *r);
}

enum idm_result
idm_oc_convert(const cJSON *doc, const struct idm_oc_options *options, struct idm_oc_result *out,
               struct idm_report *report)
{
    if (!doc || !out || !report)
        return IDM_BADARG;
    memset(out, 0, sizeof *out);
    struct conv c = {.report = report, .metas.exact = true};
    size_t errors = report->errors;
    const cJSON *mats =
        cJSON_IsObject(doc) ? cJSON_GetObjectItemCaseSensitive(doc, "materials") : NULL;
    if (!cJSON_IsObject(mats) && !cJSON_IsArray(mats)) {
        idm_report_add(report, IDM_ERROR, "R-IDX-1", mats ? "/materials" : "",
                       "an OpenConfiguration document needs a materials object or array");
        return IDM_INVALID;
    }
    size_t i = 0;
    const cJSON *m;
    cJSON_ArrayForEach(m, mats)
    {
        char idx[24];
        snprintf(idx, sizeof idx, "%zu", i++);
        char *ptr = ptr_join(&c, "/materials", cJSON_IsArray(mats) ? idx : m->string);
        const cJSON *name = cJSON_IsArray(mats) && cJSON_IsObject(m)
                                ? cJSON_GetObjectItemCaseSensitive(m, "name")
                                : NULL;
        if (!ptr)
            break;
        if (!cJSON_IsObject(m))
            idm_report_add(report, IDM_ERROR, "R-IDX-1", ptr, "a material must be an object");
        else if (cJSON_IsArray(mats) && !cJSON_IsString(name))
            idm_report_add(report, IDM_ERROR, "R-IDX-1", ptr,
                           "a material in a materials array needs a name string");
        else if (cJSON_IsArray(mats)) {
            /* The array form: name is the key; the object without it is the material. */
            cJSON *copy = cJSON_Duplicate(m, true);
            if (copy) {
                cJSON_DeleteItemFromObjectCaseSensitive(copy, "name");
                convert_material(&c, name->valuestring, copy, ptr);
                cJSON_Delete(copy);
            } else {
                c.nomem = true;
            }
        } else {
            convert_material(&c, m->string, m, ptr);
        }
        free(ptr);
        if (c.nomem)
            break;
    }
    enum idm_result res = IDM_OK;
    if (c.nomem || report->nomem) {
        res = IDM_NOMEM;
        goto out;
    }
    if (report->errors > errors) {
        res = IDM_INVALID;
        goto out;
    }
    if (!name_all(&c, options)) {
        res = IDM_NOMEM;
        goto out;
    }
    for (size_t r = 0; r < c.nref; r++)
        put(&c, c.pends[c.refs[r].from].doc, c.refs[r].param,
            cJSON_CreateString(c.pends[c.refs[r].to].name));
    /* Images: the texture's key becomes its name. */
    for (size_t k = 0; k < c.nimg && !c.nomem; k++) {
        size_t p = keymap_get(&c.textures, c.images[k].texture);
        if (p == SIZE_MAX)
            continue;
        char *name = strdup(c.pends[p].name);
        if (!name) {
            c.nomem = true;
            break;
        }
        free(c.images[k].texture);
        c.images[k].texture = name;
    }
    struct idm_index_entry *entries = malloc((c.npend ? c.npend : 1) * sizeof *entries);
    if (!entries || c.nomem) {
        free(entries);
        res = IDM_NOMEM;
        goto out;
    }
    for (size_t p = 0; p < c.npend; p++)
        entries[p] = (struct idm_index_entry){c.pends[p].kind, c.pends[p].name, c.pends[p].doc};
    res = idm_index_build(options ? options->project : NULL, entries, c.npend, &out->index);
    free(entries);
    if (res == IDM_OK) {
        out->images = c.images;
        out->image_count = c.nimg;
        c.images = NULL;
        c.nimg = 0;
        if (!match_build(out)) {
            idm_oc_result_cleanup(out);
            res = IDM_NOMEM;
        }
    }
out:
    conv_cleanup(&c);
    return res;
}

size_t
idm_oc_image_match(const struct idm_oc_result *r, const char *path, size_t from)
{
    if (!r || !path)
        return r ? r->image_count : 0;
    const struct idm_oc_match *m = r->match;
    if (!m || !path[0])
        return r->image_count;
    /* an image path that path is a tail of (or equal to) */
    size_t best = tail_find(m->tails, m->ntails, path, from);
    /* an image path that is a tail of path */
    for (const char *p = path; *p; p++) {
        if (*p != '/' || p[1] == '\0')
            continue;
        size_t k = tail_find(m->wholes, m->nwholes, p + 1, from);
        if (k < best)
            best = k;
    }
    return best < r->image_count ? best : r->image_count;
}
