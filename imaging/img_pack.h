/*
 * img_pack: derivatives packed from two maps, for glTF (idm_gltf.h names what it needs):
 * "metallic_roughness" (R white, roughness in G, metalness in B, as glTF's
 * metallicRoughnessTexture reads them), "diffuse_alpha" (the diffuse map's RGB with the alpha
 * map in A) and "alpha" (white RGB with the alpha map in A). Each source goes through the
 * derivative pipeline's decode and resampling by its own meaning (img_derive_pixels: roughness,
 * metalness and alpha as plain grey values, diffuse in linear light), both are brought to one
 * size (the smaller of the two in each axis: they map the same UV square, so a differing aspect
 * ratio is a plain resize), packed, and encoded as PNG (RGB or RGBA; glTF takes no WebP without
 * an extension, and alpha needs PNG). A source that is absent makes its channel white (255), so
 * that a glTF factor carries the value instead.
 *
 * Owns nothing; thread-safe (all state per call).
 */
#ifndef IMG_PACK_H
#define IMG_PACK_H

#include <stddef.h>
#include <stdint.h>

#include "img_derive.h"

/* Bump whenever the packed output bytes change for the same inputs; part of the settings. */
#define IMG_PACK_VERSION 1

enum img_pack {
    IMG_PACK_NONE = 0,
    IMG_PACK_METALLIC_ROUGHNESS, /* a: roughness, b: metalness */
    IMG_PACK_DIFFUSE_ALPHA,      /* a: diffuse, b: alpha */
    IMG_PACK_ALPHA,              /* a: unused, b: alpha */
};

/* "metallic_roughness", "diffuse_alpha", "alpha"; NULL for others. Static storage. */
const char *img_pack_name(enum img_pack kind);

/* The kind named name (as img_pack_name spells it); IMG_PACK_NONE for none. */
enum img_pack img_pack_of(const char *name);

/* The maps of the two sources of kind (a, b). */
void img_pack_maps(enum img_pack kind, enum img_map *a, enum img_map *b);

/*
 * Packs the files at fd_a and fd_b (each -1 when that source is absent; not both; pread, their
 * offsets are left alone), each resampled to target_edge (0: its own size), as one PNG written
 * to out_fd sequentially. opts: format must be PNG; png_level and limits apply. *out: width,
 * height and channels of the result (3 or 4), bytes written; source is fd_a's probe (else
 * fd_b's). Results: those of img_derive_pixels and img_encode, IMG_INVALID for bad arguments.
 */
enum img_result img_pack_fd(enum img_pack kind, int fd_a, int fd_b, uint32_t target_edge,
                            const struct img_derive_opts *opts, int out_fd,
                            struct img_derive_out *out);

/* The settings string of a packed derivative for the cache key, e.g. "pack/1 png z2"; snprintf
 * semantics; -1 for bad opts (not PNG) or kind. */
int img_pack_settings(enum img_pack kind, const struct img_derive_opts *opts, char *buf,
                      size_t len);

#endif
