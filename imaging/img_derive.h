/*
 * img_derive: the derivative pipeline (design: Derivatives) in one call, shared by the
 * server's on-demand derivatives and `idmatd derive`: a stored JPEG, PNG or WebP file is
 * decoded (a JPEG pre-shrunk in the DCT to no less than twice the target,
 * img_jpeg_scale_denom), brought to the map's channel layout, resampled by the map's meaning
 * (img_resample.h) to the target's longer edge (never upscaled), and encoded without any
 * metadata (no ICC, EXIF, gAMA/sRGB chunks). The encoder settings, their canonical rendering
 * for a cache key, and a pipeline id that changes whenever output bytes would change live here
 * too.
 *
 * Decisions:
 * - Grey maps (roughness, metalness, alpha, roughness_delta) are made single-channel before
 *   resampling (img_pixels_to_grey): R-PAR-1 says they are grey, the upload check allows lossy
 *   codecs a few levels between channels, and one channel is a third of the work.
 * - JPEG has no alpha: alpha is dropped for every map except sheen, whose alpha is sheen
 *   roughness (R-PAR): a sheen source with alpha cannot become a JPEG (IMG_UNSUPPORTED).
 * - JPEG: quality 90, 4:2:0, except normal maps in 4:4:4 (their data lives in R and G), with
 *   libjpeg's standard Huffman tables: optimised tables would make libjpeg keep the whole
 *   image's coefficients for a second pass (2 bytes a sample: 50 MB for a 4096 high
 *   derivative); measured on a 4096 master, standard tables cost 5% in bytes and save 10% (to
 *   1024) and 22% (to 2048) of the CPU time. PNG: zlib level 2. WebP: lossy, quality 90,
 *   method 4.
 * - Streaming: JPEG and non-interlaced PNG sources are decoded a row at a time straight into
 *   the resampler, whose output rows go straight into the JPEG or PNG encoder (WebP collects
 *   them in its picture), so neither the decoded source nor the output is ever held whole:
 *   memory is the resampler's ring plus the codecs' own buffers. WebP and interlaced PNG
 *   sources are decoded whole first.
 * - WebP of a grey map: lossless when that is smaller. The lossy file is encoded into memory
 *   first; the lossless size is estimated from the order-0 entropy of prediction residuals (the
 *   best of left, top and gradient predictors, per channel: one pass, a few milliseconds per
 *   megapixel). Only when the estimate is under 5/4 of the lossy size is the lossless file
 *   encoded (effort 50) and the smaller of the two written. The estimate ignores VP8L's
 *   backward references, so it errs towards lossy on repetitive synthetic maps.
 * - The DCT pre-shrink (design: Derivatives) averages blocks of sRGB values, not linear light:
 *   only the final Lanczos step (at least 2:1) is linear. Measured: on a natural 4096 texture
 *   to 1024 the result differs from a full-size decode by 0.4 levels on average (and is closer
 *   to vipsthumbnail --linear than plain vipsthumbnail is), but a 1-pixel black and white
 *   checkerboard JPEG comes out 128 instead of 188. opts.exact decodes at full size instead,
 *   for about a third more time.
 * - Colour metadata of the source is ignored (stored textures have none, R-TEX-3; a profile
 *   in a file given to the CLI is not applied), as is EXIF orientation.
 *
 * Owns nothing; thread-safe (all state per call).
 */
#ifndef IMG_DERIVE_H
#define IMG_DERIVE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "img_check.h"
#include "img_decode.h"
#include "img_resample.h"

/* Bump whenever this pipeline's output bytes change for the same input and settings (a new
 * filter, rounding, channel rule, encoder default). Part of img_derive_pipeline_id. */
#define IMG_DERIVE_PIPELINE_VERSION 1

#define IMG_DERIVE_LOW_EDGE 512u
#define IMG_DERIVE_STD_EDGE 1024u
#define IMG_DERIVE_QUALITY 90
#define IMG_DERIVE_PNG_LEVEL 2
#define IMG_DERIVE_WEBP_METHOD 4
#define IMG_DERIVE_WEBP_LOSSLESS_EFFORT 50

/* The target longer edge for res: low 512, std std_edge (0 means 1024), high 2 x std_edge. */
uint32_t img_derive_edge(enum img_res res, uint32_t std_edge);

struct img_derive_opts {
    enum img_format format;          /* of the output: JPEG, PNG or WebP */
    int quality;                     /* JPEG and lossy WebP, 1..100; 0 means IMG_DERIVE_QUALITY */
    int png_level;                   /* zlib level 1..9; 0 means IMG_DERIVE_PNG_LEVEL */
    int webp_method;                 /* 1..6; 0 means IMG_DERIVE_WEBP_METHOD */
    bool exact;                      /* decode JPEG at full size (no DCT pre-shrink): slower, for
                                        comparisons; part of the settings string */
    const struct img_limits *limits; /* for the source; NULL: defaults */
};

/* What was made. */
struct img_derive_out {
    uint32_t width; /* of the derivative: what the response must say (never upscaled) */
    uint32_t height;
    unsigned channels;      /* encoded: 1, 2, 3 or 4 (WebP writes grey as RGB) */
    bool lossless;          /* WebP: the lossless file was smaller and written */
    uint64_t bytes;         /* written to out_fd; 0 when out_fd cannot seek (pipe) */
    unsigned scale_denom;   /* the JPEG DCT pre-shrink used; 1 for none */
    struct img_info source; /* the source's probe: format, width, height, ... */
};

/*
 * Decodes the file at in_fd (pread; its offset is left alone) and resamples it for map to
 * target_edge (0: the source's size), as img_derive_fd does before encoding; the layout rules
 * (grey, alpha for JPEG) follow opts->format. *px receives the pixels (caller frees with
 * img_pixels_cleanup; empty on failure); *out (not NULL) is filled except for bytes and
 * lossless. Results: those of img_decode_fd and img_resample_to, IMG_UNSUPPORTED for sheen
 * with alpha to JPEG, IMG_INVALID for bad opts.
 */
enum img_result img_derive_pixels(int in_fd, enum img_map map, uint32_t target_edge,
                                  const struct img_derive_opts *opts, struct img_pixels *px,
                                  struct img_derive_out *out);

/*
 * The whole pipeline: img_derive_pixels, then the encoder with the settings above, written to
 * out_fd sequentially from its current offset. On failure whatever was written is garbage
 * (write to a temporary file and rename). *out (not NULL) describes the result. Results: those
 * of img_derive_pixels and img_encode (IMG_IO for a write error).
 */
enum img_result img_derive_fd(int in_fd, enum img_map map, uint32_t target_edge,
                              const struct img_derive_opts *opts, int out_fd,
                              struct img_derive_out *out);

/*
 * The encoder settings that opts and map amount to, as a short canonical string for the cache
 * key, e.g. "jpeg q90 444", "png z2", "webp q90 m4 ll-auto"; defaults are spelled out, so
 * quality 0 and 90 give the same string. Written to buf as snprintf does (NUL-terminated,
 * truncated to len); returns the length it needed, or -1 for bad opts or map.
 */
int img_derive_settings(enum img_map map, const struct img_derive_opts *opts, char *buf,
                        size_t len);

/*
 * The pipeline's identity for the cache key: IMG_DERIVE_PIPELINE_VERSION plus the run-time
 * versions of the codec libraries, whose upgrades change output bytes too, e.g.
 * "derive/1 jpeg-turbo/2.1.5 png/1.6.39 zlib/1.2.13 webp/1.2.4". snprintf semantics as above.
 */
int img_derive_pipeline_id(char *buf, size_t len);

#endif
