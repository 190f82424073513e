/*
 * img_encode: 8-bit pixels (struct img_pixels) written as a JPEG, PNG or WebP file, without any
 * colour metadata. Used by img_icc's convert mode and by derivatives (which feed rows to the
 * same encoders one at a time, img_internal.h). Output is streamed to a descriptor (no
 * whole-file buffer for JPEG and PNG). Owns nothing; thread-safe.
 */
#ifndef IMG_ENCODE_H
#define IMG_ENCODE_H

#include <stdbool.h>

#include "img_decode.h"

struct img_encode_opts {
    enum img_format format;
    int quality;           /* JPEG and lossy WebP, 1..100; 0 means 95 */
    bool lossless;         /* WebP: VP8L (exact RGB kept under transparent pixels) */
    bool no_subsampling;   /* JPEG: 4:4:4 chroma (normal maps keep their data in R and G) */
    bool standard_huffman; /* JPEG: the standard Huffman tables, written in one streaming pass;
                              by default they are optimised, which makes libjpeg hold the whole
                              image's coefficients (2 bytes a sample) for a second pass */
    int png_level;         /* PNG: zlib level 1..9 (1 fastest); 0 means libpng's default (6) */
    int webp_method;       /* WebP: libwebp method 1..6 (speed against size); 0 means 4, libwebp's
                              default (method 0 cannot be asked for) */
};

/*
 * Encodes px to out_fd, written sequentially from its current offset. JPEG takes 1 or 3
 * channels (IMG_INVALID for alpha); WebP writes grey as RGB; PNG keeps the channels. Results:
 * IMG_OK, IMG_INVALID (also png_level or webp_method out of range), IMG_NOMEM, IMG_IO.
 */
enum img_result img_encode(const struct img_pixels *px, const struct img_encode_opts *opts,
                           int out_fd);

#endif
