/*
 * img_decode: a whole JPEG, PNG or WebP file decoded into one 8-bit buffer with as many channels
 * as the file has (grey, grey+alpha, RGB, RGBA): palettes are expanded, tRNS becomes alpha,
 * 16-bit samples are scaled to 8 bits, interlacing is undone. No colour management here (see
 * img_icc.h) and EXIF orientation is ignored: pixels are used as stored. It probes first
 * (img_probe.h), so every limit holds before a pixel is allocated. A file is either decoded
 * completely or refused: truncation, CRC errors in critical PNG chunks, libjpeg warnings (except
 * metadata-only ones) and VP8/VP8L errors are all IMG_CORRUPT, never a half image. CMYK/YCCK
 * JPEG is refused with IMG_CMYK. Files are read through a 64 KiB window (WebP: its image chunks
 * are fed to libwebp's incremental decoder); ancillary chunks and segments other than the ICC
 * profile are skipped unread (img_probe.h: IMG_MAX_ICC_BYTES), so decoding costs the pixel
 * buffer plus a constant, in time linear in pixels and bytes.
 * The struct img_pixels owns its buffers (img_pixels_cleanup frees them). Thread-safe: all state
 * is per call (libjpeg and libpng errors are caught with a setjmp per call).
 */
#ifndef IMG_DECODE_H
#define IMG_DECODE_H

#include <stddef.h>
#include <stdint.h>

#include "img_probe.h"

/* A decoded image: height rows of width * channels bytes, top row first, no padding. */
struct img_pixels {
    unsigned char *data; /* malloc'd, owned; freed by img_pixels_cleanup */
    uint32_t width;
    uint32_t height;
    unsigned channels; /* 1 grey, 2 grey+alpha, 3 RGB, 4 RGBA */
    /* The embedded ICC profile as the decoder found it (PNG: inflated), for img_icc.h; NULL when
     * the file has none, or when the decoder dropped it as malformed (info.colour still has
     * IMG_TAG_ICC then). malloc'd, owned; freed by img_pixels_cleanup. */
    unsigned char *icc;
    size_t icc_len;
};

struct img_decode_opts {
    /* JPEG only: decode at 1/scale_denom size in the DCT (1, 2, 4 or 8; 0 means 1), the cheap
     * pre-shrink for derivatives. Other formats ignore it: check px->width. */
    unsigned scale_denom;
    /* Row streaming (img_internal.h) only: also read the embedded ICC profile, into
     * rows->whole.icc (img_decode_fd always reads it). */
    bool icc;
};

/*
 * Probes and decodes the regular file at fd (pread; the offset is left alone) into *px (NULL
 * opts: full size). *info is filled as by img_probe_fd. On success *px owns the pixels; on
 * failure *px is empty and needs no cleanup. Results: those of img_probe_fd, plus IMG_CORRUPT
 * for bad image data (also a WebP bitstream over 8 bytes a pixel + 1 MiB, which no encoder
 * makes), IMG_TOO_COMPLEX past limits->max_scans, IMG_NOMEM.
 */
enum img_result img_decode_fd(int fd, const struct img_limits *limits,
                              const struct img_decode_opts *opts, struct img_info *info,
                              struct img_pixels *px);

/* img_decode_fd on the file at path, opened read-only and closed again. */
enum img_result img_decode_path(const char *path, const struct img_limits *limits,
                                const struct img_decode_opts *opts, struct img_info *info,
                                struct img_pixels *px);

/* Frees what *px owns and empties it; safe on an empty or already cleaned struct. */
void img_pixels_cleanup(struct img_pixels *px);

/* The largest JPEG scale_denom (8, 4, 2 or 1) that keeps the longer edge of a width x height
 * image at no less than twice target_edge (design: Derivatives). Pure. */
unsigned img_jpeg_scale_denom(uint32_t width, uint32_t height, uint32_t target_edge);

#endif
