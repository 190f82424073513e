/*
 * img_encode: 8-bit pixels (struct img_pixels) written as a JPEG, PNG or WebP file, without any
 * colour metadata. Used by img_icc's convert mode and by derivatives. Output is streamed to a
 * descriptor (no whole-file buffer for JPEG and PNG). Owns nothing; thread-safe.
 */
#ifndef IMG_ENCODE_H
#define IMG_ENCODE_H

#include <stdbool.h>

#include "img_decode.h"

struct img_encode_opts {
    enum img_format format;
    int quality;         /* JPEG and lossy WebP, 1..100; 0 means 95 */
    bool lossless;       /* WebP: VP8L (exact RGB kept under transparent pixels) */
    bool no_subsampling; /* JPEG: 4:4:4 chroma (normal maps keep their data in R and G) */
};

/*
 * Encodes px to out_fd, written sequentially from its current offset. JPEG takes 1 or 3
 * channels (IMG_INVALID for alpha); WebP writes grey as RGB; PNG keeps the channels. Results:
 * IMG_OK, IMG_INVALID, IMG_NOMEM, IMG_IO.
 */
enum img_result img_encode(const struct img_pixels *px, const struct img_encode_opts *opts,
                           int out_fd);

#endif
