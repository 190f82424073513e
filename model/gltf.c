/*
 * glTF 2.0 export of an effective material; see idm_gltf.h.
 */
#include "idm_gltf.h"
#include "idm_json.h"
#include "idm_util.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define COUNT(a) (sizeof(a) / sizeof((a)[0]))

/* ---- KHR_texture_transform ------------------------------------------------------------- */

/*
 * The conversion, derived.
 *
 * Frames. IDM texture coordinates (s, t): S across, T "in Hochrichtung" (up), so the origin is
 * the texture's bottom-left corner, as in OpenGL. glTF (u, v): origin at the image's top-left,
 * v down (glTF 2.0, 3.8.1; KHR_texture_transform's note). The same point of the same image is
 * (u, v) = F(s, t) = (s, 1 - t); F is its own inverse, F(x) = J x + e with J = diag(1, -1),
 * e = (0, 1). This is the conversion glTF exporters apply to OpenGL-style coordinates.
 *
 * IDM (R-MAP-1..3). Each field says how the texture moves on the geometry: TranslationS/T "
 * verschiebt die Textur" by d (in patch units), ScaleS/T "skaliert die Textur" by k (the
 * material's size relative to the patch: k = 2 shows the texture twice as large, half as
 * often), Rotation "dreht die Textur im Uhrzeigersinn" by a degrees. They are applied to the
 * geometry's coordinates p (patch units, so the translation's unit fits) in the order
 * translation, scaling, rotation, each as the look-up that moves the texture so:
 *     q = Rccw(a) * K^-1 * (p - d),  K = diag(kS, kT),  Rccw(a) = [[cos a, -sin a],
 *                                                                   [sin a,  cos a]]
 * (moving the texture by +d looks up p - d; enlarging it by k looks up p / k; turning it
 * clockwise looks up the point turned counter-clockwise, in the t-up frame).
 *
 * glTF. uv' = T(offset) * R(r) * S(scale) * uv with R(r) = [[cos r, sin r], [-sin r, cos r]]
 * acting on column vectors (u, v): "rotate the UVs by r counter-clockwise ... equivalent to a
 * rotation of the image clockwise". The extension's worked example fixes that sign: offset
 * (0, 1), rotation pi/2, scale 0.5 takes the corners of [0,1]^2 to the lower-left quadrant
 * turned clockwise, which only this R does (test_gltf.c checks the example on points).
 *
 * The IDM look-up in glTF's frame is A = F o M o F:
 *     A(x) = J L (J x + e - d) + e,  L = Rccw(a) K^-1
 *          = (J L J) x + J L (e - d) + e.
 * J Rccw(a) J = Rccw(-a) = R(a) (a reflection reverses the turning sense, so the clockwise
 * texture turn stays a clockwise image turn, as glTF's r is), and J K^-1 J = K^-1; so
 *     J L J = R(a) K^-1,   J L (e - d) = R(a) K^-1 J (e - d) = R(a) K^-1 (-dS, dT - 1).
 * Hence A = T(offset) R(r) S(scale) exactly, for every scale, mirroring included:
 *     scale    = (1 / kS, 1 / kT)
 *     rotation = a * pi / 180
 *     offset   = R(a) (-dS / kS, (dT - 1) / kT) + (0, 1)
 * IDM's rotation is the last step on the coordinates and so also glTF's outermost linear one:
 * no non-uniform-scale-with-rotation case is lost. Check: the identity gives offset
 * R(0) (0, -1) + (0, 1) = (0, 0); kS = kT = 2 gives offset (0, 0.5), scaling about (u, v) =
 * (0, 1), the IDM origin.
 */
void
idm_gltf_transform(const cJSON *m, struct idm_gltf_transform *out)
{
    const char *keys[5] = {"TranslationS", "TranslationT", "Rotation", "ScaleS", "ScaleT"};
    double f[5] = {0, 0, 0, 1, 1};
    for (int i = 0; i < 5; i++) {
        const cJSON *v = cJSON_GetObjectItemCaseSensitive(m, keys[i]);
        if (cJSON_IsNumber(v))
            f[i] = v->valuedouble;
    }
    double ds = f[0], dt = f[1], a = f[2] * M_PI / 180.0, ks = f[3], kt = f[4];
    double c = cos(a), s = sin(a);
    double x = -ds / ks, y = (dt - 1) / kt;
    out->scale[0] = 1 / ks;
    out->scale[1] = 1 / kt;
    out->rotation = a;
    out->offset[0] = c * x + s * y + 0.0; /* + 0.0: no -0 in the JSON */
    out->offset[1] = -s * x + c * y + 1;
}

bool
idm_gltf_transform_is_identity(const struct idm_gltf_transform *t)
{
    const double eps = 1e-12;
    return fabs(t->offset[0]) < eps && fabs(t->offset[1]) < eps && fabs(t->rotation) < eps &&
           fabs(t->scale[0] - 1) < eps && fabs(t->scale[1] - 1) < eps;
}

/* ---- the mesh: a UV sphere ------------------------------------------------------------- */

#define RINGS 16
#define SEGMENTS 32
#define VERTICES ((RINGS + 1) * (SEGMENTS + 1))
#define TRIANGLES (2 * RINGS * SEGMENTS - 2 * SEGMENTS) /* one per quad at each pole */
#define POS_BYTES (VERTICES * 12)
#define TANGENT_BYTES (VERTICES * 16)
#define UV_BYTES (VERTICES * 8)
#define INDEX_BYTES (TRIANGLES * 3 * 2)
#define MESH_BYTES (2 * POS_BYTES + TANGENT_BYTES + UV_BYTES + INDEX_BYTES)
_Static_assert(VERTICES < 65536, "uint16 indices");
_Static_assert(MESH_BYTES % 4 == 0 && INDEX_BYTES % 4 == 0, "4-aligned views");

static void
put_u32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)v;
    p[1] = (unsigned char)(v >> 8);
    p[2] = (unsigned char)(v >> 16);
    p[3] = (unsigned char)(v >> 24);
}

static void
put_f32(unsigned char *p, float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    put_u32(p, u);
}

/* Vertex (i, j): ring i from the north pole (+Y), segment j; u = j / SEGMENTS runs to the right
 * seen from outside, v = i / RINGS downwards, as glTF's UVs do. */
static void
sphere_vertex(int i, int j, float pos[3])
{
    double theta = M_PI * i / RINGS, phi = 2 * M_PI * j / SEGMENTS;
    pos[0] = (float)(sin(theta) * sin(phi));
    pos[1] = (float)cos(theta);
    pos[2] = (float)(sin(theta) * cos(phi));
}

/* Fills bin (MESH_BYTES: positions, normals, tangents, UVs, indices) and the position bounds.
 * Tangents point along increasing u, (cos phi, 0, -sin phi), with w = +1: the bitangent
 * cross(normal, tangent) then points to decreasing v (north), glTF's convention, so that a
 * normal map needs no runtime-generated tangent space. */
static void
sphere(unsigned char *bin, double min[3], double max[3])
{
    unsigned char *pos = bin, *nor = bin + POS_BYTES, *tan = nor + POS_BYTES,
                  *uv = tan + TANGENT_BYTES, *idx = uv + UV_BYTES;
    float v[VERTICES][3];
    for (int k = 0; k < 3; k++)
        min[k] = 1, max[k] = -1;
    for (int i = 0; i <= RINGS; i++)
        for (int j = 0; j <= SEGMENTS; j++) {
            int n = i * (SEGMENTS + 1) + j;
            sphere_vertex(i, j, v[n]);
            for (int k = 0; k < 3; k++) {
                put_f32(pos + 12 * n + 4 * k, v[n][k]);
                put_f32(nor + 12 * n + 4 * k, v[n][k]); /* a unit sphere: normal = position */
                min[k] = fmin(min[k], v[n][k]);
                max[k] = fmax(max[k], v[n][k]);
            }
            double phi = 2 * M_PI * j / SEGMENTS;
            put_f32(tan + 16 * n, (float)cos(phi));
            put_f32(tan + 16 * n + 4, 0);
            put_f32(tan + 16 * n + 8, (float)-sin(phi));
            put_f32(tan + 16 * n + 12, 1);
            put_f32(uv + 8 * n, (float)j / SEGMENTS);
            put_f32(uv + 8 * n + 4, (float)i / RINGS);
        }
    size_t t = 0;
    for (int i = 0; i < RINGS; i++)
        for (int j = 0; j < SEGMENTS; j++) {
            int a = i * (SEGMENTS + 1) + j, b = a + SEGMENTS + 1;
            int tri[2][3] = {{a, b, b + 1}, {a, b + 1, a + 1}};
            for (int h = 0; h < 2; h++) {
                if ((i == 0 && h == 1) || (i == RINGS - 1 && h == 0))
                    continue; /* the pole's two vertices are one point */
                const float *p0 = v[tri[h][0]], *p1 = v[tri[h][1]], *p2 = v[tri[h][2]];
                double e1[3], e2[3];
                for (int k = 0; k < 3; k++)
                    e1[k] = p1[k] - p0[k], e2[k] = p2[k] - p0[k];
                double cx = e1[1] * e2[2] - e1[2] * e2[1], cy = e1[2] * e2[0] - e1[0] * e2[2],
                       cz = e1[0] * e2[1] - e1[1] * e2[0];
                /* counter-clockwise seen from outside: the normal points away from the centre */
                if (cx * (p0[0] + p1[0] + p2[0]) + cy * (p0[1] + p1[1] + p2[1]) +
                        cz * (p0[2] + p1[2] + p2[2]) <
                    0) {
                    int swap = tri[h][1];
                    tri[h][1] = tri[h][2];
                    tri[h][2] = swap;
                }
                for (int k = 0; k < 3; k++, t++) {
                    idx[2 * t] = (unsigned char)tri[h][k];
                    idx[2 * t + 1] = (unsigned char)(tri[h][k] >> 8);
                }
            }
        }
}

/* ---- JSON helpers ---------------------------------------------------------------------- */

static const cJSON *
get(const cJSON *obj, const char *key)
{
    return cJSON_GetObjectItemCaseSensitive(obj, key);
}

/* A new object appended to array, NULL when out of memory (nothing is leaked). */
static cJSON *
push_object(cJSON *array)
{
    cJSON *o = cJSON_CreateObject();
    if (o && !cJSON_AddItemToArray(array, o)) {
        cJSON_Delete(o);
        return NULL;
    }
    return o;
}

static cJSON *
numbers(const double *v, int n)
{
    return cJSON_CreateDoubleArray(v, n);
}

/* The sRGB transfer function, encoded -> linear (IEC 61966-2-1). */
static double
srgb_to_linear(double c)
{
    return c <= 0.04045 ? c / 12.92 : pow((c + 0.055) / 1.055, 2.4);
}

static bool
rgb(const cJSON *obj, const char *key, double c[3])
{
    const char *names[3] = {"Red", "Green", "Blue"};
    for (int i = 0; i < 3; i++) {
        const cJSON *v = get(get(obj, key), names[i]);
        if (!cJSON_IsNumber(v))
            return false;
        c[i] = v->valuedouble;
    }
    return true;
}

static bool
mappings_equal(const cJSON *a, const cJSON *b)
{
    struct idm_gltf_transform x, y;
    idm_gltf_transform(a, &x);
    idm_gltf_transform(b, &y);
    return memcmp(&x, &y, sizeof x) == 0;
}

static void warn(struct idm_report *report, const char *pointer, const char *fmt, ...)
    IDM_PRINTF(3, 4);

static void
warn(struct idm_report *report, const char *pointer, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    (void)idm_report_vadd(report, IDM_WARNING, "R-API-GLTF", pointer, fmt, ap);
    va_end(ap);
}

static const char base64_digits[] =
    "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/* prefix followed by data in base64, NUL-terminated; malloc'd, NULL when out of memory. */
static char *
data_uri(const char *prefix, const unsigned char *data, size_t len)
{
    size_t plen = strlen(prefix), n = plen + 4 * ((len + 2) / 3) + 1;
    char *s = malloc(n), *p;
    if (!s)
        return NULL;
    memcpy(s, prefix, plen);
    p = s + plen;
    for (size_t i = 0; i < len; i += 3) {
        uint32_t w = (uint32_t)data[i] << 16;
        if (i + 1 < len)
            w |= (uint32_t)data[i + 1] << 8;
        if (i + 2 < len)
            w |= data[i + 2];
        *p++ = base64_digits[w >> 18];
        *p++ = base64_digits[(w >> 12) & 63];
        *p++ = i + 1 < len ? base64_digits[(w >> 6) & 63] : '=';
        *p++ = i + 2 < len ? base64_digits[w & 63] : '=';
    }
    *p = '\0';
    return s;
}

/* ---- the asset ------------------------------------------------------------------------- */

struct builder {
    const cJSON *eff;
    const struct idm_gltf_options *opt;
    struct idm_report *report;
    struct idm_gltf_asset *asset;
    size_t image_cap;
    cJSON *images, *textures;
    bool transform_used;
};

static char *
dup_or_null(const char *s, bool *nomem)
{
    if (!s)
        return NULL;
    char *d = idm_str_cat(s, "");
    if (!d)
        *nomem = true;
    return d;
}

/* Adds an image and its texture; returns the textureInfo {index[, KHR_texture_transform]} for
 * it, or NULL when out of memory. mapping: the effective mapping that applies. */
static cJSON *
texture_info(struct builder *b, const char *image, const char *texture, const char *texture2,
             const cJSON *mapping)
{
    struct idm_gltf_asset *a = b->asset;
    struct idm_gltf_image *grown =
        idm_grow(a->images, &b->image_cap, a->image_count, sizeof *a->images);
    if (!grown)
        return NULL;
    a->images = grown;
    struct idm_gltf_image *im = &a->images[a->image_count];
    bool nomem = false;
    im->image = image;
    im->texture = dup_or_null(texture, &nomem);
    im->texture2 = dup_or_null(texture2, &nomem);
    a->image_count++; /* counted now, so that cleanup frees the names */
    if (nomem)
        return NULL;
    char *uri = b->opt->image_uri(b->opt->ctx, im);
    if (!uri)
        return NULL;
    cJSON *img = push_object(b->images);
    bool ok = img && cJSON_AddStringToObject(img, "uri", uri);
    free(uri);
    size_t index = a->image_count - 1;
    cJSON *tex = ok ? push_object(b->textures) : NULL;
    ok = tex && cJSON_AddNumberToObject(tex, "sampler", 0) &&
         cJSON_AddNumberToObject(tex, "source", (double)index);
    cJSON *info = cJSON_CreateObject();
    if (!ok || !info || !cJSON_AddNumberToObject(info, "index", (double)index)) {
        cJSON_Delete(info);
        return NULL;
    }
    struct idm_gltf_transform t;
    idm_gltf_transform(mapping, &t);
    if (!idm_gltf_transform_is_identity(&t)) {
        cJSON *ext = cJSON_AddObjectToObject(info, "extensions");
        cJSON *tt = ext ? cJSON_AddObjectToObject(ext, "KHR_texture_transform") : NULL;
        if (!tt || !idm_json_add(tt, "offset", numbers(t.offset, 2)) ||
            !cJSON_AddNumberToObject(tt, "rotation", t.rotation) ||
            !idm_json_add(tt, "scale", numbers(t.scale, 2))) {
            cJSON_Delete(info);
            return NULL;
        }
        b->transform_used = true;
    }
    return info;
}

/* The effective entry of a map parameter and its texture's name, NULL when absent. */
static const cJSON *
map_entry(const cJSON *eff, const char *param, const char **texture)
{
    const cJSON *e = get(eff, param);
    const cJSON *t = get(e, "Texture");
    if (!cJSON_IsObject(e) || !cJSON_IsString(t))
        return NULL;
    *texture = t->valuestring;
    return e;
}

static bool
add_info(cJSON *parent, const char *key, cJSON *info)
{
    return info && idm_json_add(parent, key, info);
}

static enum idm_result
build_material(struct builder *b, cJSON *mat)
{
    const cJSON *eff = b->eff;
    const char *dtex = NULL, *atex = NULL, *rtex = NULL, *mtex = NULL, *ntex = NULL, *stex = NULL;
    const cJSON *dmap = map_entry(eff, "DiffuseMap", &dtex);
    const cJSON *amap = map_entry(eff, "AlphaMap", &atex);
    const cJSON *rmap = map_entry(eff, "RoughnessMap", &rtex);
    const cJSON *mmap = map_entry(eff, "MetalnessMap", &mtex);
    const cJSON *nmap = map_entry(eff, "NormalMap", &ntex);
    const cJSON *smap = map_entry(eff, "SheenMap", &stex);
    const cJSON *alpha_v = get(eff, "Alpha");
    double alpha = cJSON_IsNumber(alpha_v) ? alpha_v->valuedouble : 1;

    const cJSON *name = get(eff, "Name");
    if (cJSON_IsString(name) && !cJSON_AddStringToObject(mat, "name", name->valuestring))
        return IDM_NOMEM;
    cJSON *pbr = cJSON_AddObjectToObject(mat, "pbrMetallicRoughness");
    if (!pbr)
        return IDM_NOMEM;

    /* base colour */
    double base[4] = {1, 1, 1, alpha}, d[3];
    if (!dmap && rgb(eff, "Diffuse", d))
        for (int i = 0; i < 3; i++)
            base[i] = srgb_to_linear(d[i]);
    if (!idm_json_add(pbr, "baseColorFactor", numbers(base, 4)))
        return IDM_NOMEM;
    if (dmap || amap) {
        const char *image = !amap ? "diffuse" : dmap ? "diffuse_alpha" : "alpha";
        const cJSON *mapping = get(dmap ? dmap : amap, "Mapping");
        if (dmap && amap && !mappings_equal(mapping, get(amap, "Mapping")))
            warn(b->report, "/AlphaMap",
                 "glTF reads alpha from the base colour texture, which takes the DiffuseMap's "
                 "mapping; the AlphaMap's differs and is not used");
        if (!add_info(
                pbr, "baseColorTexture",
                texture_info(b, image, dmap ? dtex : atex, dmap && amap ? atex : NULL, mapping)))
            return IDM_NOMEM;
    }

    /* metallic-roughness */
    double rough = 1, metal = mmap ? 1 : 0;
    const cJSON *rou = get(get(eff, "Taxonomy"), "rou");
    const cJSON *shin = get(eff, "Shininess");
    bool shin_default = false;
    const cJSON *defs = get(eff, "Defaults"), *dn;
    cJSON_ArrayForEach(dn, defs) shin_default |=
        cJSON_IsString(dn) && strcmp(dn->valuestring, "Shininess") == 0;
    if (!rmap && cJSON_IsNumber(rou))
        rough = rou->valuedouble;
    else if (!rmap && cJSON_IsNumber(shin) && !shin_default)
        rough = pow(2 / (shin->valuedouble + 2), 0.25);
    if (!cJSON_AddNumberToObject(pbr, "metallicFactor", metal) ||
        !cJSON_AddNumberToObject(pbr, "roughnessFactor", rough))
        return IDM_NOMEM;
    if (rmap || mmap) {
        const cJSON *mapping = get(rmap ? rmap : mmap, "Mapping");
        if (rmap && mmap && !mappings_equal(mapping, get(mmap, "Mapping")))
            warn(b->report, "/MetalnessMap",
                 "glTF packs metalness with roughness in one texture, which takes the "
                 "RoughnessMap's mapping; the MetalnessMap's differs and is not used");
        if (!add_info(pbr, "metallicRoughnessTexture",
                      texture_info(b, "metallic_roughness", rmap ? rtex : NULL, mmap ? mtex : NULL,
                                   mapping)))
            return IDM_NOMEM;
    }

    if (nmap && !add_info(mat, "normalTexture",
                          texture_info(b, "normals", ntex, NULL, get(nmap, "Mapping"))))
        return IDM_NOMEM;

    double e[3] = {0, 0, 0};
    if (rgb(eff, "Emission", e))
        for (int i = 0; i < 3; i++)
            e[i] = srgb_to_linear(e[i]);
    if (!idm_json_add(mat, "emissiveFactor", numbers(e, 3)))
        return IDM_NOMEM;

    const char *mode = amap ? "MASK" : alpha < 1 ? "BLEND" : "OPAQUE";
    if (!cJSON_AddStringToObject(mat, "alphaMode", mode) ||
        (amap && !cJSON_AddNumberToObject(mat, "alphaCutoff", 0.5)))
        return IDM_NOMEM;

    if (smap) {
        cJSON *ext = cJSON_AddObjectToObject(mat, "extensions");
        cJSON *sheen = ext ? cJSON_AddObjectToObject(ext, "KHR_materials_sheen") : NULL;
        const double white[3] = {1, 1, 1};
        const cJSON *mapping = get(smap, "Mapping");
        if (!sheen)
            return IDM_NOMEM;
        cJSON *colour = texture_info(b, "sheen", stex, NULL, mapping);
        if (!add_info(sheen, "sheenColorTexture", colour) ||
            !idm_json_add(sheen, "sheenColorFactor", numbers(white, 3)) ||
            !add_info(sheen, "sheenRoughnessTexture",
                      cJSON_Duplicate(get(sheen, "sheenColorTexture"), true)) ||
            !cJSON_AddNumberToObject(sheen, "sheenRoughnessFactor", 1))
            return IDM_NOMEM;
    }
    const char *unused[] = {"DiffuseDeltaMap", "RoughnessDeltaMap"};
    for (size_t i = 0; i < COUNT(unused); i++) {
        const char *t;
        char pointer[40];
        snprintf(pointer, sizeof pointer, "/%s", unused[i]);
        if (map_entry(eff, unused[i], &t))
            warn(b->report, pointer, "glTF has no %s; it is left out of the asset", unused[i]);
    }
    return IDM_OK;
}

/* Accessor i over bufferView i. */
static bool
add_accessor(cJSON *accessors, int component, int count, const char *type, const double *min,
             const double *max)
{
    int index = cJSON_GetArraySize(accessors);
    cJSON *a = push_object(accessors);
    return a && cJSON_AddNumberToObject(a, "bufferView", index) &&
           cJSON_AddNumberToObject(a, "componentType", component) &&
           cJSON_AddNumberToObject(a, "count", count) && cJSON_AddStringToObject(a, "type", type) &&
           (!min ||
            (idm_json_add(a, "min", numbers(min, 3)) && idm_json_add(a, "max", numbers(max, 3))));
}

static bool
add_view(cJSON *views, size_t offset, size_t length, int target)
{
    cJSON *v = push_object(views);
    return v && cJSON_AddNumberToObject(v, "buffer", 0) &&
           (offset == 0 || cJSON_AddNumberToObject(v, "byteOffset", (double)offset)) &&
           cJSON_AddNumberToObject(v, "byteLength", (double)length) &&
           (!target || cJSON_AddNumberToObject(v, "target", target));
}

/* Everything but the material: the sphere, its node and scene, buffer, views, accessors. */
static bool
add_mesh(cJSON *root, struct idm_gltf_asset *a)
{
    double min[3], max[3];
    sphere(a->bin, min, max);
    char *uri = data_uri("data:application/octet-stream;base64,", a->bin, a->bin_len);
    cJSON *buffer = push_object(cJSON_AddArrayToObject(root, "buffers"));
    bool ok = uri && buffer && cJSON_AddNumberToObject(buffer, "byteLength", (double)a->bin_len) &&
              cJSON_AddStringToObject(buffer, "uri", uri);
    free(uri);
    cJSON *views = cJSON_AddArrayToObject(root, "bufferViews");
    cJSON *accessors = cJSON_AddArrayToObject(root, "accessors");
    ok = ok && views && accessors && add_view(views, 0, POS_BYTES, 34962) &&
         add_view(views, POS_BYTES, POS_BYTES, 34962) &&
         add_view(views, 2 * POS_BYTES, TANGENT_BYTES, 34962) &&
         add_view(views, 2 * POS_BYTES + TANGENT_BYTES, UV_BYTES, 34962) &&
         add_view(views, 2 * POS_BYTES + TANGENT_BYTES + UV_BYTES, INDEX_BYTES, 34963) &&
         add_accessor(accessors, 5126, VERTICES, "VEC3", min, max) &&
         add_accessor(accessors, 5126, VERTICES, "VEC3", NULL, NULL) &&
         add_accessor(accessors, 5126, VERTICES, "VEC4", NULL, NULL) &&
         add_accessor(accessors, 5126, VERTICES, "VEC2", NULL, NULL) &&
         add_accessor(accessors, 5123, TRIANGLES * 3, "SCALAR", NULL, NULL);
    if (!ok)
        return false;
    cJSON *mesh = push_object(cJSON_AddArrayToObject(root, "meshes"));
    cJSON *prim = NULL, *attrs = NULL;
    ok = mesh && cJSON_AddStringToObject(mesh, "name", "sphere") &&
         (prim = push_object(cJSON_AddArrayToObject(mesh, "primitives"))) &&
         (attrs = cJSON_AddObjectToObject(prim, "attributes")) &&
         cJSON_AddNumberToObject(attrs, "POSITION", 0) &&
         cJSON_AddNumberToObject(attrs, "NORMAL", 1) &&
         cJSON_AddNumberToObject(attrs, "TANGENT", 2) &&
         cJSON_AddNumberToObject(attrs, "TEXCOORD_0", 3) &&
         cJSON_AddNumberToObject(prim, "indices", 4) &&
         cJSON_AddNumberToObject(prim, "material", 0);
    cJSON *node = ok ? push_object(cJSON_AddArrayToObject(root, "nodes")) : NULL;
    cJSON *scene = NULL, *list = NULL, *zero = NULL;
    ok = node && cJSON_AddNumberToObject(node, "mesh", 0) &&
         (scene = push_object(cJSON_AddArrayToObject(root, "scenes"))) &&
         (list = cJSON_AddArrayToObject(scene, "nodes")) && (zero = cJSON_CreateNumber(0)) &&
         cJSON_AddItemToArray(list, zero) && cJSON_AddNumberToObject(root, "scene", 0);
    return ok;
}

void
idm_gltf_asset_cleanup(struct idm_gltf_asset *asset)
{
    if (!asset)
        return;
    cJSON_Delete(asset->json);
    free(asset->bin);
    for (size_t i = 0; i < asset->image_count; i++) {
        free(asset->images[i].texture);
        free(asset->images[i].texture2);
    }
    free(asset->images);
    memset(asset, 0, sizeof *asset);
}

enum idm_result
idm_gltf_material_asset(const cJSON *effective, const struct idm_gltf_options *opt,
                        struct idm_gltf_asset *out, struct idm_report *report)
{
    if (!out)
        return IDM_BADARG;
    memset(out, 0, sizeof *out);
    if (!cJSON_IsObject(effective) || !opt || !opt->image_uri || !report)
        return IDM_BADARG;
    struct builder b = {.eff = effective, .opt = opt, .report = report, .asset = out};
    enum idm_result r = IDM_NOMEM;
    cJSON *root = out->json = cJSON_CreateObject();
    out->bin = malloc(MESH_BYTES);
    out->bin_len = MESH_BYTES;
    cJSON *asset = root ? cJSON_AddObjectToObject(root, "asset") : NULL;
    if (!out->bin || !asset || !cJSON_AddStringToObject(asset, "version", "2.0") ||
        !cJSON_AddStringToObject(asset, "generator", "idmatd"))
        goto fail;
    cJSON *used = cJSON_AddArrayToObject(root, "extensionsUsed");
    cJSON *mat = used ? push_object(cJSON_AddArrayToObject(root, "materials")) : NULL;
    if (!mat)
        goto fail;
    b.images = cJSON_CreateArray();
    b.textures = cJSON_CreateArray();
    if (!b.images || !b.textures)
        goto fail;
    if ((r = build_material(&b, mat)) != IDM_OK)
        goto fail;
    r = IDM_NOMEM;
    if (get(get(mat, "extensions"), "KHR_materials_sheen") &&
        !cJSON_AddItemToArray(used, cJSON_CreateString("KHR_materials_sheen")))
        goto fail;
    if (b.transform_used &&
        !cJSON_AddItemToArray(used, cJSON_CreateString("KHR_texture_transform")))
        goto fail;
    if (cJSON_GetArraySize(used) == 0)
        cJSON_DeleteItemFromObjectCaseSensitive(root, "extensionsUsed");
    if (out->image_count) {
        cJSON *s = push_object(cJSON_AddArrayToObject(root, "samplers"));
        /* REPEAT (10497) both ways: IDM textures tile; LINEAR, LINEAR_MIPMAP_LINEAR */
        if (!s || !cJSON_AddNumberToObject(s, "magFilter", 9729) ||
            !cJSON_AddNumberToObject(s, "minFilter", 9987) ||
            !cJSON_AddNumberToObject(s, "wrapS", 10497) ||
            !cJSON_AddNumberToObject(s, "wrapT", 10497))
            goto fail;
        bool ok = idm_json_add(root, "images", b.images);
        b.images = NULL;
        if (ok) {
            ok = idm_json_add(root, "textures", b.textures);
            b.textures = NULL;
        }
        if (!ok)
            goto fail;
    }
    if (!add_mesh(root, out))
        goto fail;
    cJSON_Delete(b.images);
    cJSON_Delete(b.textures);
    return report->nomem ? (idm_gltf_asset_cleanup(out), IDM_NOMEM) : IDM_OK;
fail:
    cJSON_Delete(b.images);
    cJSON_Delete(b.textures);
    idm_gltf_asset_cleanup(out);
    return r;
}

/* ---- .glb ------------------------------------------------------------------------------ */

static size_t
pad4(size_t n)
{
    return (n + 3) & ~(size_t)3;
}

enum idm_result
idm_glb_pack(const struct idm_gltf_asset *asset, const struct idm_glb_image *images,
             size_t image_count, unsigned char **out, size_t *out_len)
{
    if (!out || !out_len)
        return IDM_BADARG;
    *out = NULL;
    *out_len = 0;
    if (!asset || !asset->json || !asset->bin || image_count != asset->image_count ||
        (image_count && !images))
        return IDM_BADARG;
    for (size_t i = 0; i < image_count; i++)
        if (!images[i].data || !images[i].len || !images[i].mime)
            return IDM_BADARG;
    cJSON *json = cJSON_Duplicate(asset->json, true);
    if (!json)
        return IDM_NOMEM;
    enum idm_result r = IDM_NOMEM;
    char *text = NULL;
    /* the BIN chunk: the mesh, then each image 4-aligned */
    size_t bin_len = pad4(asset->bin_len);
    cJSON *views = (cJSON *)get(json, "bufferViews");
    cJSON *imgs = (cJSON *)get(json, "images");
    if ((size_t)cJSON_GetArraySize(imgs) != image_count)
        goto done;
    for (size_t i = 0; i < image_count; i++) {
        cJSON *img = cJSON_GetArrayItem(imgs, (int)i);
        cJSON_DeleteItemFromObjectCaseSensitive(img, "uri");
        int view = cJSON_GetArraySize(views);
        if (!add_view(views, bin_len, images[i].len, 0) ||
            !cJSON_AddNumberToObject(img, "bufferView", view) ||
            !cJSON_AddStringToObject(img, "mimeType", images[i].mime))
            goto done;
        if (images[i].len > UINT32_MAX - bin_len)
            goto bad;
        bin_len = pad4(bin_len + images[i].len);
    }
    cJSON *buffer = cJSON_GetArrayItem(get(json, "buffers"), 0);
    cJSON_DeleteItemFromObjectCaseSensitive(buffer, "uri");
    cJSON_SetNumberValue((cJSON *)get(buffer, "byteLength"), (double)bin_len);
    size_t text_len;
    text = idm_json_print(json, &text_len);
    if (!text)
        goto done;
    size_t json_len = pad4(text_len);
    if (json_len > UINT32_MAX - 28 - bin_len)
        goto bad;
    size_t total = 12 + 8 + json_len + 8 + bin_len;
    unsigned char *p = calloc(1, total);
    if (!p)
        goto done;
    memcpy(p, "glTF", 4);
    put_u32(p + 4, 2);
    put_u32(p + 8, (uint32_t)total);
    put_u32(p + 12, (uint32_t)json_len);
    memcpy(p + 16, "JSON", 4);
    memcpy(p + 20, text, text_len);
    memset(p + 20 + text_len, ' ', json_len - text_len);
    unsigned char *bin = p + 20 + json_len;
    put_u32(bin, (uint32_t)bin_len);
    memcpy(bin + 4, "BIN\0", 4);
    memcpy(bin + 8, asset->bin, asset->bin_len);
    size_t at = pad4(asset->bin_len);
    for (size_t i = 0; i < image_count; i++) {
        memcpy(bin + 8 + at, images[i].data, images[i].len);
        at = pad4(at + images[i].len);
    }
    *out = p;
    *out_len = total;
    r = IDM_OK;
    goto done;
bad:
    r = IDM_BADARG;
done:
    free(text);
    cJSON_Delete(json);
    return r;
}
