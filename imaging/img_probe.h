/*
 * img_probe: what an image file is, read from its headers only: format by magic bytes (R-TEX-1),
 * size, channels, bit depth, progressive, animated, colour metadata (R-TEX-3), checked against
 * caller-given limits. It allocates nothing in proportion to the file: JPEG segments, PNG chunks
 * and WebP chunks are walked by seeking over their data, a few bytes of each read with pread(),
 * so a 200 MB file or a header claiming 100000 x 100000 pixels costs microseconds and no memory.
 * Owns nothing; thread-safe (pread leaves the descriptor's offset alone, so one fd may be probed
 * by several threads).
 */
#ifndef IMG_PROBE_H
#define IMG_PROBE_H

#include <stdbool.h>
#include <stdint.h>

#include "img_result.h"
#include "img_sniff.h"

#define IMG_DEFAULT_MAX_PIXELS (64u * 1024u * 1024u)
#define IMG_DEFAULT_MAX_EDGE 16384u
#define IMG_DEFAULT_MAX_SCANS 100u

/* Fixed bounds on what a file may carry besides its pixels, so that decoding costs its pixels
 * and bytes and no more. More chunks (PNG, WebP) or marker segments (JPEG) than IMG_MAX_CHUNKS
 * before the image data is IMG_METADATA. An embedded ICC profile larger than IMG_MAX_ICC_BYTES
 * (PNG: once inflated) is not read: the image decodes without it (img_pixels.icc NULL, the
 * profile then counts as unusable, see img_icc.h). Every other ancillary chunk or segment (text,
 * EXIF, XMP, ...) is skipped unread by every decoder. */
#define IMG_MAX_CHUNKS 1024u
#define IMG_MAX_ICC_BYTES (1024u * 1024u)

/* Bounds enforced before any pixel allocation. A zero field takes its IMG_DEFAULT_*; a NULL
 * struct img_limits pointer takes all defaults. */
struct img_limits {
    uint64_t max_pixels; /* width * height */
    uint32_t max_edge;   /* width and height each */
    unsigned max_scans;  /* progressive JPEG scans: the defence against the scan CPU bomb */
};

/* Colour metadata found in the file (struct img_info.colour), R-TEX-3. */
enum img_colour_tag {
    IMG_TAG_ICC = 1u << 0,  /* embedded ICC profile: JPEG APP2 ICC_PROFILE, PNG iCCP, WebP ICCP */
    IMG_TAG_SRGB = 1u << 1, /* PNG sRGB chunk */
    IMG_TAG_GAMA = 1u << 2, /* PNG gAMA chunk */
    IMG_TAG_CHRM = 1u << 3, /* PNG cHRM chunk */
};

struct img_info {
    enum img_format format;
    uint32_t width;
    uint32_t height;
    unsigned channels;    /* of the decoded 8-bit image: 1 grey, 2 grey+alpha, 3 RGB, 4 RGBA */
    unsigned bit_depth;   /* per sample in the file: 1, 2, 4, 8 or 16 */
    bool palette;         /* PNG colour type 3 (expanded to RGB or RGBA when decoded) */
    bool interlaced;      /* PNG Adam7 */
    bool progressive;     /* JPEG SOF2 (or another progressive SOF) */
    bool lossy;           /* JPEG, or WebP with a VP8 (not VP8L) bitstream */
    bool animated;        /* only set together with IMG_ANIMATED */
    unsigned colour;      /* enum img_colour_tag bits */
    uint32_t icc_size;    /* bytes of the embedded profile as stored (PNG: compressed) */
    uint32_t png_gama;    /* PNG gAMA value (gamma x 100000) when IMG_TAG_GAMA */
    uint32_t png_chrm[8]; /* PNG cHRM (white x, y, red x, y, green x, y, blue x, y) x 100000 */
    uint64_t file_size;
};

/*
 * Probes the regular file open at fd (read with pread; the offset is left alone) against limits
 * (NULL: defaults). *info is filled as far as the header was read, also on failure, so that an
 * IMG_TOO_LARGE message can name the size. Results: IMG_OK; IMG_UNSUPPORTED (unknown magic,
 * 12-bit or lossless JPEG); IMG_CORRUPT (malformed or truncated header); IMG_TOO_LARGE;
 * IMG_ANIMATED (animated WebP, APNG); IMG_CMYK; IMG_METADATA (over IMG_MAX_CHUNKS); IMG_IO (read
 * error, or fd is not a regular file).
 */
enum img_result img_probe_fd(int fd, const struct img_limits *limits, struct img_info *info);

/* img_probe_fd on the file at path, opened read-only and closed again. */
enum img_result img_probe_path(const char *path, const struct img_limits *limits,
                               struct img_info *info);

#endif
