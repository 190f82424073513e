/*
 * img_resample: 8-bit images made smaller by what their pixels mean (design: Derivatives),
 * with a separable Lanczos-3 filter whose support is widened by the scale factor (so a 4:1
 * reduction really averages over 24 source pixels per axis), edges clamped, weights
 * precomputed per output column and row and normalised to sum to 1. Only downscaling: a target
 * at or above the source's size gives an exact copy.
 *
 * Per map (enum img_map), per channel of the buffer:
 * - diffuse, sheen: R, G, B (or grey) are filtered in linear light: decoded with the exact
 *   sRGB EOTF (a 256-entry table), filtered in float, encoded with the exact inverse (a
 *   4096-bucket table plus one threshold comparison, so every output byte is the correctly
 *   rounded sRGB encoding of the filtered value). Alpha is filtered as a plain value and RGB is
 *   never premultiplied by it: sheen's alpha is sheen roughness (R-PAR), not coverage.
 * - normals (3 or 4 channels): the vectors v = rgb / 255 * 2 - 1 are filtered (an affine code,
 *   so filtering the bytes as plain values and decoding afterwards is the same), renormalised
 *   to unit length and encoded back as round((v + 1) * 127.5); a vector that filters to
 *   almost nothing (shorter than 1/64), where opposite normals cancel, becomes the flat
 *   (0, 0, 1). Alpha: plain.
 * - roughness, metalness, alpha, diffuse_delta, roughness_delta: plain values, no gamma.
 * The channel count is kept (1 in, 1 out); a grey map that arrives as RGB can be made
 * single-channel first with img_pixels_to_grey (img_derive.h does so).
 *
 * Cost: float arithmetic, 4-wide vectors (GCC/clang vector extensions, no intrinsics); each
 * source row is filtered horizontally once into a ring of out_w-wide rows (a few rows, not the
 * image), and each output row is one vertical pass over the ring; no allocation per pixel or
 * row. Memory beyond the output: about (6 * scale + 2) rows of out_w floats.
 *
 * Owns nothing but what it returns in dst; the functions are thread-safe (all tables are per
 * call or per resampler object), one struct img_resampler is not.
 */
#ifndef IMG_RESAMPLE_H
#define IMG_RESAMPLE_H

#include <stdint.h>

#include "img_check.h"
#include "img_decode.h"

/*
 * The size a width x height image gets when its longer edge is brought down to target_edge,
 * aspect ratio kept (the shorter edge rounded to nearest, at least 1); the source's own size
 * when target_edge is 0 or not smaller than its longer edge (never upscale). Pure.
 * 4096 x 2048 at 1024 is 1024 x 512; 1000 x 3 at 512 is 512 x 2.
 */
void img_resample_size(uint32_t width, uint32_t height, uint32_t target_edge, uint32_t *out_w,
                       uint32_t *out_h);

/*
 * Resamples src to exactly out_w x out_h (each no larger than src's: IMG_INVALID otherwise) by
 * the meaning of map, into *dst (malloc'd pixels with src's channel count; the caller frees
 * them with img_pixels_cleanup; no ICC). The two axes scale independently, so a source that
 * was pre-shrunk in the DCT is resampled to the size computed from its original dimensions.
 * Same size: an exact copy. On failure *dst is empty. Results: IMG_OK, IMG_INVALID (NULL,
 * empty, 0 or too large a size), IMG_NOMEM.
 */
enum img_result img_resample_to(const struct img_pixels *src, enum img_map map, uint32_t out_w,
                                uint32_t out_h, struct img_pixels *dst);

/* img_resample_to at img_resample_size(src, target_edge). */
enum img_result img_resample(const struct img_pixels *src, enum img_map map, uint32_t target_edge,
                             struct img_pixels *dst);

/*
 * The same filter fed one source row at a time, so that a decoder can stream into it and no
 * whole decoded image is ever held (img_derive.h streams JPEG scanlines this way). Memory:
 * the output image plus about (6 * scale + 2) rows of out_w floats. The object is not
 * thread-safe; distinct objects are independent.
 */
struct img_resampler;

/* A resampler from src_w x src_h pixels of channels (1..4) to out_w x out_h (each no larger)
 * for map, into *out (free with img_resampler_free). Results: IMG_OK, IMG_INVALID, IMG_NOMEM. */
enum img_result img_resampler_new(uint32_t src_w, uint32_t src_h, unsigned channels,
                                  enum img_map map, uint32_t out_w, uint32_t out_h,
                                  struct img_resampler **out);

/* Receives output row y (out_w * channels bytes, valid during the call); an answer other
 * than IMG_OK stops the work and is returned by img_resampler_push. */
typedef enum img_result (*img_resample_emit)(void *ctx, uint32_t y, const unsigned char *row);

/* Before the first row: output rows go to emit(ctx, ...) as they are made, in order, and no
 * output image is kept (img_resampler_finish then gives an empty *dst). */
void img_resampler_set_emit(struct img_resampler *rs, img_resample_emit emit, void *ctx);

/* Feeds the next source row (src_w * channels bytes; row 0 first; read only during the call).
 * IMG_INVALID past the last row. */
enum img_result img_resampler_push(struct img_resampler *rs, const unsigned char *row);

/* After the last row: moves the output into *dst (the caller frees it with
 * img_pixels_cleanup; empty with an emit). IMG_INVALID when rows are missing. */
enum img_result img_resampler_finish(struct img_resampler *rs, struct img_pixels *dst);

/* Frees *rs (and any output not taken) and sets *rs to NULL; safe on NULL. */
void img_resampler_free(struct img_resampler **rs);

/*
 * Makes px single-channel in place when it has colour: RGB becomes grey, RGBA grey+alpha, each
 * grey value the rounded mean (R + G + B) / 3 (exact for R = G = B, and the fair middle of the
 * few levels that lossy codecs leave between channels of a grey texture). 1 and 2 channels are
 * left alone. The buffer is not reallocated (it keeps its larger capacity until freed).
 */
void img_pixels_to_grey(struct img_pixels *px);

/* Drops the alpha channel in place: RGBA becomes RGB, grey+alpha grey; 1 and 3 channels are
 * left alone. */
void img_pixels_drop_alpha(struct img_pixels *px);

#endif
