/*
 * idm_gltf: an effective material (idm_material_effective) as a glTF 2.0 asset: one material
 * on a small UV sphere, as JSON (.gltf, the mesh buffer as a data: URI, images by URI) or as
 * one binary .glb with the images embedded. Also the conversion of an IDM mapping into
 * KHR_texture_transform.
 *
 * Pure functions: the caller supplies the image URIs (a callback) and, for .glb, the image
 * bytes; nothing is kept beyond a call. Thread-safe as long as two threads do not share one
 * report. An asset owns its JSON, its mesh buffer and its image list (idm_gltf_asset_cleanup).
 *
 * Decisions (tests/unit/model/test_gltf.c, validated by the Khronos glTF-Validator in
 * tests/unit/model/gltf_write.c):
 * - Colours: IDM colours are values / 255 of sRGB-encoded pixels (R-TEX-3 recommends sRGB,
 *   R-TEX-8 decodes value / 255, and Diffuse should be the diffuse texture's mean), so Diffuse
 *   and Emission are sRGB-encoded; glTF's baseColorFactor and emissiveFactor are linear: they
 *   go through the sRGB transfer function (IEC 61966-2-1). Images stay as they are (glTF reads
 *   base colour, emissive and sheen colour textures as sRGB).
 * - Base colour: a DiffuseMap replaces Diffuse (R-PAR: no multiplication), so with one the
 *   factor is white and the texture carries the colour.
 * - Alpha: an AlphaMap gives alphaMode MASK, cutoff 0.5 (seam materials; the spec warns that
 *   real-time blending is unreliable) on a server-made RGBA derivative ("diffuse_alpha", or
 *   "alpha" without DiffuseMap: white RGB, the alpha map in A); else Alpha < 1 gives BLEND
 *   with the factor's alpha; else OPAQUE.
 * - Metallic-roughness: one server-made derivative "metallic_roughness" (roughness in G,
 *   metalness in B, as glTF wants; a channel without a map is white and its factor carries the
 *   value). Factors: 1 for a channel with a map; roughness else the taxonomy's rou, else
 *   (2 / (Shininess + 2))^(1/4) from a Shininess the material states (Blinn-Phong exponent to
 *   GGX alpha = sqrt(2 / (n + 2)), glTF roughness = sqrt(alpha)), else 1; metallic else 0.
 * - Sheen (KHR_materials_sheen): the SheenMap's image as sheenColorTexture (RGB) and
 *   sheenRoughnessTexture (the extension reads A), both factors 1.
 * - DiffuseDeltaMap and RoughnessDeltaMap have no glTF counterpart: left out with a warning
 *   (rule R-API-GLTF, the server's own). So are Ambient, Specular, Shininess beyond the above.
 * - A packed texture has one transform: that of its first source map (DiffuseMap, RoughnessMap);
 *   a second source with a different mapping is warned about (R-API-GLTF).
 */
#ifndef IDM_GLTF_H
#define IDM_GLTF_H

#include <stdbool.h>
#include <stddef.h>

#include <cjson/cJSON.h>

#include "idm_entity.h"

/* ---- KHR_texture_transform ----------------------------------------------------------- */

struct idm_gltf_transform {
    double offset[2];
    double rotation; /* radians */
    double scale[2];
};

/*
 * The KHR_texture_transform that samples every point as the IDM mapping m does (an object with
 * the five R-MAP-1 members, absent ones taking their defaults; NULL is the identity). Exact:
 * IDM's order leaves the rotation last on the coordinates, which is glTF's T * R * S; see the
 * derivation in gltf.c. ScaleS, ScaleT must not be 0 (validation refuses 0).
 */
void idm_gltf_transform(const cJSON *m, struct idm_gltf_transform *out);

/* True when t changes nothing (within 1e-12), so that it can be left out. */
bool idm_gltf_transform_is_identity(const struct idm_gltf_transform *t);

/* ---- the asset ------------------------------------------------------------------------ */

/* An image the asset needs: a derivative of one texture, or packed from two. */
struct idm_gltf_image {
    const char *image; /* "diffuse", "diffuse_alpha", "alpha", "metallic_roughness", "normals",
                          "sheen"; static storage */
    char *texture;     /* the texture entity of the first source (RGB; roughness), NULL: none */
    char *texture2;    /* diffuse_alpha: the AlphaMap's texture; metallic_roughness: the
                          MetalnessMap's; NULL: none */
};

struct idm_gltf_options {
    /* The URI of an image (the server's versioned derivative URL, or a file name); malloc'd,
     * the asset frees it; NULL means out of memory. */
    char *(*image_uri)(void *ctx, const struct idm_gltf_image *image);
    void *ctx;
};

struct idm_gltf_asset {
    cJSON *json;                   /* the glTF JSON; buffers[0] is bin as a data: URI */
    unsigned char *bin;            /* the mesh: positions, normals, UVs, indices */
    size_t bin_len;                /* a multiple of 4 */
    struct idm_gltf_image *images; /* images[i] is json's images[i] */
    size_t image_count;
};

/*
 * Builds the asset of effective (as idm_material_effective makes it, any profile). *out is
 * overwritten; on IDM_OK the caller frees it with idm_gltf_asset_cleanup. Warnings as listed
 * above go to report (pointers into the material). Returns IDM_OK, IDM_NOMEM, IDM_BADARG.
 */
enum idm_result idm_gltf_material_asset(const cJSON *effective, const struct idm_gltf_options *opt,
                                        struct idm_gltf_asset *out, struct idm_report *report);

/* Frees what the asset owns and zeroes it. */
void idm_gltf_asset_cleanup(struct idm_gltf_asset *asset);

/* The bytes of one image for idm_glb_pack. */
struct idm_glb_image {
    const unsigned char *data;
    size_t len;
    const char *mime; /* "image/png", "image/jpeg" or "image/webp" (EXT_texture_webp is not
                         declared: give PNG or JPEG for a portable .glb) */
};

/*
 * The asset as one .glb: a 12-byte header, the JSON chunk (padded with spaces to 4 bytes), the
 * BIN chunk (the mesh, then every image as a bufferView, each 4-aligned, padded with zeros).
 * images: image_count entries, images[i] for asset->images[i]; their URIs are replaced by
 * bufferView and mimeType, the buffer loses its data: URI. The asset is not changed. *out:
 * malloc'd, the caller frees it; *out_len its length. Returns IDM_OK, IDM_NOMEM, IDM_BADARG
 * (counts disagree, an image without data or mime, a result over 4 GiB).
 */
enum idm_result idm_glb_pack(const struct idm_gltf_asset *asset, const struct idm_glb_image *images,
                             size_t image_count, unsigned char **out, size_t *out_len);

#endif
