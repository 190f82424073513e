/*
 * The effective material, profiles and the Phong view; see idm_render.h.
 */
#include "idm_render.h"
#include "idm_util.h"

#include <stdio.h>
#include <string.h>

#define COUNT(a) (sizeof(a) / sizeof((a)[0]))

static const char *const mapping_keys[5] = {"TranslationS", "TranslationT", "Rotation", "ScaleS",
                                            "ScaleT"};
static const double mapping_defaults[5] = {0, 0, 0, 1, 1}; /* R-MAP-1 */

/* The members a Phong view keeps besides the DiffuseMap (R-PROF-1: the scalar parameters; Size
 * since true scale is still required). */
static const char *const phong_members[] = {
    "Name",  "Profile", "Ambient", "Diffuse",      "Specular", "Shininess",  "Emission",
    "Alpha", "Overlay", "Size",    "DoNotRescale", "Defaults", "DiffuseMap",
};

static const cJSON *
get(const cJSON *obj, const char *key)
{
    return cJSON_GetObjectItemCaseSensitive(obj, key);
}

static double
num_or(const cJSON *obj, const char *key, double def)
{
    const cJSON *v = get(obj, key);
    return cJSON_IsNumber(v) ? v->valuedouble : def;
}

static void warn(struct idm_report *report, const char *rule, const char *pointer, const char *fmt,
                 ...) IDM_PRINTF(4, 5);

/* A warning; out of memory only marks the report (report->nomem), as a lost issue does. */
static void
warn(struct idm_report *report, const char *rule, const char *pointer, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    (void)idm_report_vadd(report, IDM_WARNING, rule, pointer, fmt, ap);
    va_end(ap);
}

static cJSON *
rgb_object(const double c[3])
{
    cJSON *o = cJSON_CreateObject();
    if (o &&
        (!cJSON_AddNumberToObject(o, "Red", c[0]) || !cJSON_AddNumberToObject(o, "Green", c[1]) ||
         !cJSON_AddNumberToObject(o, "Blue", c[2]))) {
        cJSON_Delete(o);
        return NULL;
    }
    return o;
}

static bool
get_rgb(const cJSON *obj, const char *key, double c[3])
{
    const cJSON *o = get(obj, key);
    const char *names[3] = {"Red", "Green", "Blue"};
    for (int i = 0; i < 3; i++) {
        const cJSON *v = get(o, names[i]);
        if (!cJSON_IsNumber(v))
            return false;
        c[i] = v->valuedouble;
    }
    return true;
}

enum idm_result
idm_mapping_complete(const cJSON *m, cJSON **out)
{
    if (!out)
        return IDM_BADARG;
    *out = cJSON_CreateObject();
    if (!*out)
        return IDM_NOMEM;
    for (size_t i = 0; i < COUNT(mapping_keys); i++)
        if (!cJSON_AddNumberToObject(*out, mapping_keys[i],
                                     num_or(m, mapping_keys[i], mapping_defaults[i]))) {
            cJSON_Delete(*out);
            *out = NULL;
            return IDM_NOMEM;
        }
    return IDM_OK;
}

const char *
idm_material_profile(const cJSON *material, const cJSON *metamaterial)
{
    for (size_t i = 0; cJSON_IsObject(material) && idm_map_param(i); i++) {
        const char *param = idm_map_param(i);
        if (strcmp(param, "DiffuseMap") == 0)
            continue;
        if (get(material, param) || (cJSON_IsObject(metamaterial) && get(metamaterial, param)))
            return "pbr";
    }
    return "phong";
}

/* ---- per map ---------------------------------------------------------------------------- */

struct build {
    const cJSON *view; /* the material with its metamaterial merged in (idm_material_resolve) */
    const struct idm_render_lookup *lookup;
    struct idm_render_options opt;
    struct idm_report *report;
    bool nomem;
};

/* A Mapping member's value (inline object or name) as a mapping document; NULL when it names
 * nothing the lookup knows (warned) or is neither. *name: the name, when it was one. */
static const cJSON *
mapping_of(struct build *b, const cJSON *v, const char *param, const char *whose, const char **name)
{
    *name = NULL;
    if (cJSON_IsObject(v))
        return v;
    if (!cJSON_IsString(v))
        return NULL;
    const cJSON *m = b->lookup->mapping ? b->lookup->mapping(b->lookup->ctx, v->valuestring) : NULL;
    struct idm_echo e;
    char pointer[40];
    snprintf(pointer, sizeof pointer, "/%s", param);
    if (!m) {
        warn(b->report, "R-ENT-2", pointer,
             "%s names mapping '%s', which this project does not have; it is ignored", whose,
             idm_echo(&e, v->valuestring));
        return NULL;
    }
    *name = idm_entity_name(m) ? idm_entity_name(m) : v->valuestring; /* the stored spelling */
    return m;
}

static bool
positive_size(const cJSON *size, double wh[2])
{
    wh[0] = num_or(size, "Width", 0);
    wh[1] = num_or(size, "Height", 0);
    return wh[0] > 0 && wh[1] > 0;
}

/* Adds Mapping, MappingSource and MappingName to entry: the first candidate that applies
 * (idm_render.h). */
static enum idm_result
add_mapping(struct build *b, cJSON *entry, const char *param, const struct idm_texture_info *tex)
{
    struct cand {
        const cJSON *value;
        const char *source;
        const char *whose;
    } cands[4];
    size_t n = 0;
    bool delta = strcmp(param, "DiffuseDeltaMap") == 0 || strcmp(param, "RoughnessDeltaMap") == 0;
    bool sheen = strcmp(param, "SheenMap") == 0;
    if (sheen)
        cands[n++] =
            (struct cand){get(b->view, "SheenMapping"), IDM_MAPPING_SOURCE_SHEEN, "SheenMapping"};
    if (sheen || delta)
        cands[n++] =
            (struct cand){get(b->view, "DeltaMapping"), IDM_MAPPING_SOURCE_DELTA, "DeltaMapping"};
    cands[n++] = (struct cand){get(tex->doc, "Mapping"), IDM_MAPPING_SOURCE_TEXTURE,
                               "the texture's Mapping"};
    cands[n++] = (struct cand){get(b->view, "Mapping"), IDM_MAPPING_SOURCE_MATERIAL, "Mapping"};

    const cJSON *m = NULL;
    const char *source = IDM_MAPPING_SOURCE_DEFAULT, *name = NULL;
    for (size_t i = 0; i < n && !m; i++) {
        m = mapping_of(b, cands[i].value, param, cands[i].whose, &name);
        source = cands[i].source;
    }
    cJSON *mapping = NULL;
    enum idm_result r = idm_mapping_complete(m, &mapping);
    if (r != IDM_OK)
        return r;
    double size[2];
    const char *from = NULL;
    if (!m) {
        source = IDM_MAPPING_SOURCE_DEFAULT;
        if (b->opt.has_patch && !cJSON_IsTrue(get(b->view, "DoNotRescale"))) {
            if (positive_size(get(b->view, "Size"), size))
                from = "Size";
            else if (positive_size(get(tex->doc, "PatchSize"), size))
                from = "PatchSize";
        }
    }
    if (from) {
        /* R-MAP-3: the material's size relative to the geometry's patch size. */
        source = IDM_MAPPING_SOURCE_GENERATED;
        cJSON_SetNumberValue(cJSON_GetObjectItemCaseSensitive(mapping, "ScaleS"),
                             size[0] / b->opt.patch[0]);
        cJSON_SetNumberValue(cJSON_GetObjectItemCaseSensitive(mapping, "ScaleT"),
                             size[1] / b->opt.patch[1]);
    }
    if (!idm_json_add(entry, "Mapping", mapping) ||
        !cJSON_AddStringToObject(entry, "MappingSource", source) ||
        (name && !cJSON_AddStringToObject(entry, "MappingName", name)) ||
        (from && !cJSON_AddStringToObject(entry, "GeneratedFrom", from)))
        return IDM_NOMEM;
    return IDM_OK;
}

/* Adds the entry of map parameter param to out when it resolves; *diffuse_mean is set from the
 * DiffuseMap's images (std preferred). */
static enum idm_result
add_map(struct build *b, cJSON *out, const char *param, bool *has_mean, double mean[3])
{
    const cJSON *v = get(b->view, param);
    if (!cJSON_IsString(v))
        return IDM_OK;
    const char *image = idm_map_image(param);
    char pointer[40];
    snprintf(pointer, sizeof pointer, "/%s", param);
    struct idm_echo e;
    const struct idm_texture_info *tex =
        b->lookup->texture ? b->lookup->texture(b->lookup->ctx, v->valuestring) : NULL;
    if (!tex) {
        warn(b->report, "R-ENT-2", pointer,
             "%s names texture '%s', which this project does not have; the map is left out", param,
             idm_echo(&e, v->valuestring));
        return IDM_OK;
    }
    cJSON *entry = cJSON_CreateObject();
    if (!idm_json_add(out, param, entry) ||
        !idm_json_add(entry, "Texture",
                      cJSON_CreateString(tex->name ? tex->name : v->valuestring)) ||
        !cJSON_AddStringToObject(entry, "Map", image))
        return IDM_NOMEM;
    enum idm_result r = add_mapping(b, entry, param, tex);
    if (r != IDM_OK)
        return r;
    cJSON *images = cJSON_CreateArray();
    if (!idm_json_add(entry, "Images", images))
        return IDM_NOMEM;
    bool std_mean = false;
    for (size_t i = 0; i < tex->image_count; i++) {
        const struct idm_image_info *im = &tex->images[i];
        if (!im->map || strcmp(im->map, image) != 0)
            continue;
        cJSON *o = cJSON_CreateObject();
        if (!o || !cJSON_AddItemToArray(images, o) ||
            !cJSON_AddStringToObject(o, "Res", im->res ? im->res : "std") ||
            !cJSON_AddNumberToObject(o, "Width", im->width) ||
            !cJSON_AddNumberToObject(o, "Height", im->height))
            return IDM_NOMEM;
        bool is_std = im->res && strcmp(im->res, "std") == 0;
        if (has_mean && im->has_mean && (!*has_mean || (is_std && !std_mean))) {
            memcpy(mean, im->mean, sizeof im->mean);
            *has_mean = true;
            std_mean = is_std;
        }
    }
    if (cJSON_GetArraySize(images) == 0) {
        warn(b->report, "R-TEX-5", pointer,
             "%s names the %s map of texture '%s', which has no %s image; the map is left out",
             param, image, tex->name ? tex->name : v->valuestring, image);
        cJSON_DeleteItemFromObjectCaseSensitive(out, param);
        if (has_mean)
            *has_mean = false;
    }
    return IDM_OK;
}

/* ---- the effective material ------------------------------------------------------------ */

static enum idm_result
add_parameters(struct build *b, cJSON *out, cJSON *defaults, bool has_mean, const double mean[3])
{
    const cJSON *view = b->view;
    double diffuse[3];
    bool ok = true;
    if (!get_rgb(view, "Diffuse", diffuse)) {
        if (has_mean) {
            memcpy(diffuse, mean, sizeof diffuse);
        } else {
            diffuse[0] = diffuse[1] = diffuse[2] = IDM_DEFAULT_DIFFUSE_GREY;
            warn(b->report, "R-PAR-1", "/Diffuse",
                 "Diffuse is not set and there is no diffuse image whose mean could stand in; "
                 "%g grey is assumed",
                 IDM_DEFAULT_DIFFUSE_GREY);
        }
        ok = ok && cJSON_AddItemToArray(defaults, cJSON_CreateString("Diffuse"));
    }
    const cJSON *ambient = get(view, "Ambient");
    double a = cJSON_IsNumber(ambient) ? ambient->valuedouble
                                       : 0.3 * diffuse[0] + 0.59 * diffuse[1] + 0.11 * diffuse[2];
    if (!cJSON_IsNumber(ambient))
        ok = ok && cJSON_AddItemToArray(defaults, cJSON_CreateString("Ambient"));
    ok = ok && cJSON_AddNumberToObject(out, "Ambient", a) &&
         idm_json_add(out, "Diffuse", rgb_object(diffuse));

    static const double black[3] = {0, 0, 0};
    struct {
        const char *key;
        bool colour;
        double def;
    } rest[] = {
        {"Specular", true, 0},
        {"Shininess", false, IDM_DEFAULT_SHININESS},
        {"Emission", true, 0},
        {"Alpha", false, IDM_DEFAULT_ALPHA},
    };
    for (size_t i = 0; ok && i < COUNT(rest); i++) {
        double c[3];
        const cJSON *v = get(view, rest[i].key);
        bool given = rest[i].colour ? get_rgb(view, rest[i].key, c) : cJSON_IsNumber(v);
        if (rest[i].colour)
            ok = idm_json_add(out, rest[i].key, rgb_object(given ? c : black));
        else
            ok = cJSON_AddNumberToObject(out, rest[i].key, given ? v->valuedouble : rest[i].def);
        if (ok && !given)
            ok = cJSON_AddItemToArray(defaults, cJSON_CreateString(rest[i].key));
    }
    const char *flags[] = {"Overlay", "DoNotRescale"};
    for (size_t i = 0; ok && i < COUNT(flags); i++) {
        const cJSON *v = get(view, flags[i]);
        ok = cJSON_AddBoolToObject(out, flags[i], cJSON_IsTrue(v));
        if (ok && !cJSON_IsBool(v))
            ok = cJSON_AddItemToArray(defaults, cJSON_CreateString(flags[i]));
    }
    const cJSON *size = get(view, "Size");
    if (ok && cJSON_IsObject(size))
        ok = idm_json_add(out, "Size", cJSON_Duplicate(size, true));
    return ok ? IDM_OK : IDM_NOMEM;
}

static enum idm_result
add_taxonomy(struct build *b, cJSON *out)
{
    const cJSON *tax = get(b->view, "Taxonomy");
    if (!tax)
        return IDM_OK;
    cJSON *resolved = NULL;
    enum idm_result r = idm_taxonomy_resolve(tax, &resolved);
    if (r == IDM_INVALID) {
        warn(b->report, "R-TAX-1", "/Taxonomy",
             "the taxonomy breaks R-TAX-1 (validate the metamaterial); it is left out");
        return IDM_OK;
    }
    if (r != IDM_OK)
        return r;
    return idm_json_add(out, "Taxonomy", resolved) ? IDM_OK : IDM_NOMEM;
}

/* R-PROF-1: "Die Massstabskorrektheit der Textur wird aber dennoch benoetigt." */
static void
phong_scale_hint(struct build *b, const cJSON *out)
{
    const cJSON *entry = get(out, "DiffuseMap");
    if (!entry || cJSON_IsTrue(get(b->view, "DoNotRescale")) || get(b->view, "Size") ||
        get(b->view, "Mapping"))
        return;
    const cJSON *texture = get(entry, "Texture");
    const struct idm_texture_info *tex =
        cJSON_IsString(texture) && b->lookup->texture
            ? b->lookup->texture(b->lookup->ctx, texture->valuestring)
            : NULL;
    if (tex && (get(tex->doc, "Mapping") || get(tex->doc, "PatchSize")))
        return;
    warn(b->report, "R-PROF-1", "/DiffuseMap",
         "the Phong profile needs the diffuse texture true to scale, but neither the material "
         "(Size, Mapping) nor its diffuse texture (Mapping, PatchSize) says how large it is");
}

/* Keeps only what the Phong profile carries. */
static void
phong_view(cJSON *out)
{
    cJSON *m = out->child;
    while (m) {
        cJSON *next = m->next;
        bool keep = false;
        for (size_t i = 0; i < COUNT(phong_members) && !keep; i++)
            keep = m->string && strcmp(m->string, phong_members[i]) == 0;
        if (!keep)
            cJSON_Delete(cJSON_DetachItemViaPointer(out, m));
        m = next;
    }
}

enum idm_result
idm_material_effective(const cJSON *material, const cJSON *metamaterial,
                       const struct idm_render_lookup *lookup, const struct idm_render_options *opt,
                       cJSON **out, struct idm_report *report)
{
    if (!out)
        return IDM_BADARG;
    *out = NULL;
    if (!cJSON_IsObject(material) || (metamaterial && !cJSON_IsObject(metamaterial)) || !lookup ||
        !report)
        return IDM_BADARG;
    if (opt && opt->has_patch && !(opt->patch[0] > 0 && opt->patch[1] > 0))
        return IDM_BADARG;
    cJSON *view = NULL;
    enum idm_result r = idm_material_resolve(material, metamaterial, &view);
    if (r != IDM_OK)
        return r;
    struct build b = {.view = view, .lookup = lookup, .report = report};
    if (opt)
        b.opt = *opt;
    cJSON *o = cJSON_CreateObject(), *maps = cJSON_CreateObject(), *defaults = cJSON_CreateArray();
    const char *name = idm_entity_name(view);
    r = IDM_NOMEM;
    bool has_mean = false;
    double mean[3] = {0, 0, 0};
    if (!o || !maps || !defaults || (name && !cJSON_AddStringToObject(o, "Name", name)) ||
        !cJSON_AddStringToObject(o, "Profile", "phong"))
        goto out;
    for (size_t i = 0; idm_map_param(i); i++) {
        bool diffuse = strcmp(idm_map_param(i), "DiffuseMap") == 0;
        r = add_map(&b, maps, idm_map_param(i), diffuse ? &has_mean : NULL, mean);
        if (r != IDM_OK)
            goto out;
    }
    if ((r = add_parameters(&b, o, defaults, has_mean, mean)) != IDM_OK ||
        (r = add_taxonomy(&b, o)) != IDM_OK)
        goto out;
    /* the maps after the parameters, in the order of idm_map_param */
    while (maps->child) {
        cJSON *m = cJSON_DetachItemViaPointer(maps, maps->child);
        if (!cJSON_AddItemToObject(o, m->string, m)) {
            cJSON_Delete(m);
            r = IDM_NOMEM;
            goto out;
        }
    }
    if (!cJSON_AddItemToObject(o, "Defaults", defaults)) {
        r = IDM_NOMEM;
        goto out;
    }
    defaults = NULL;
    /* "pbr" fits in place of "phong": no allocation */
    cJSON_SetValuestring(cJSON_GetObjectItemCaseSensitive(o, "Profile"),
                         idm_material_profile(o, NULL));
    bool phong =
        b.opt.profile == IDM_PROFILE_PHONG || strcmp(idm_material_profile(o, NULL), "phong") == 0;
    if (phong)
        phong_scale_hint(&b, o);
    if (b.opt.profile == IDM_PROFILE_PHONG)
        phong_view(o);
    r = report->nomem ? IDM_NOMEM : IDM_OK;
out:
    cJSON_Delete(maps);
    cJSON_Delete(defaults);
    cJSON_Delete(view);
    if (r == IDM_OK)
        *out = o;
    else
        cJSON_Delete(o);
    return r;
}
