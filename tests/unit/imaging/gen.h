/*
 * gen: test images made at run time with libpng, libjpeg, libwebp and lcms2 (no binary
 * fixtures): pixel patterns, files in each format with or without colour metadata, truncated
 * and forged copies, and temporary descriptors to hand to imaging/. Buffers are malloc'd and
 * owned by the caller (gen_buf_free, img_pixels_cleanup). A generator that fails calls
 * cmocka's fail_msg, so it may only be used inside a running test. Not thread-safe (cmocka).
 */
#ifndef GEN_H
#define GEN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "img_decode.h"

struct gen_buf {
    unsigned char *data;
    size_t len;
    size_t cap; /* bytes allocated when the generators grew it (0: exactly len, or not ours) */
};

void gen_buf_free(struct gen_buf *b);

enum gen_pattern {
    GEN_COLOUR,      /* smooth gradients: R along x, G along y, B diagonal, A 255 - R/2 */
    GEN_GREY,        /* R = G = B, a gradient with a checker texture on top */
    GEN_NEAR_GREY,   /* GEN_GREY with R moved by -3..3: what colour-managed exports leave */
    GEN_FEW_COLOURS, /* 8 distinct RGBA values in a checker: fits a palette */
    GEN_NORMAL_FLAT, /* tangent-space blue (128, 128, 255), A 255 */
};

/* A w x h image with ch channels (1..4) of pattern into *px (owned; img_pixels_cleanup). */
void gen_pattern(struct img_pixels *px, uint32_t w, uint32_t h, unsigned ch,
                 enum gen_pattern pattern);

/* Colour profiles, as ICC bytes. */
enum gen_profile {
    GEN_PROFILE_NONE,
    GEN_PROFILE_SRGB,       /* lcms2's built-in sRGB */
    GEN_PROFILE_SRGB_TABLE, /* sRGB as HP's v2 profile has it: 1024-entry curves, other name */
    GEN_PROFILE_SRGB_BIG,   /* sRGB plus a 150 kB private tag: spans three JPEG APP2 segments */
    GEN_PROFILE_GAMMA18,    /* sRGB primaries, pure gamma 1.8: not sRGB */
    GEN_PROFILE_ADOBE,      /* Adobe-RGB-like primaries, gamma 2.2: not sRGB */
    GEN_PROFILE_GREY_SRGB,  /* grey, sRGB curve */
    GEN_PROFILE_GARBAGE,    /* 200 bytes that are no profile */
    GEN_PROFILE_HOSTILE,    /* sRGB with D2B0/D2B1 float CLUTs whose header claims 255^3 grid
                               points (199 MB) that the few-kB profile does not hold */
};
void gen_profile(enum gen_profile which, struct gen_buf *out);

struct gen_png {
    unsigned bit_depth;        /* 0 or 8; 16 writes v * 257; 1 (grey only) writes v >= 128 */
    bool palette;              /* colour type 3 (+ tRNS for 4 channels); <= 256 colours */
    bool interlace;            /* Adam7 */
    const struct gen_buf *icc; /* iCCP chunk */
    bool srgb;                 /* sRGB chunk */
    uint32_t gama;             /* gAMA value, 0 for none */
    const double *chrm;        /* cHRM: white x, y, red x, y, green x, y, blue x, y */
    bool actl;                 /* an APNG acTL chunk before IDAT */
};
void gen_png(const struct img_pixels *px, const struct gen_png *opts, struct gen_buf *out);

/* A PNG of signature, IHDR (8-bit RGB), an empty IDAT and IEND: a header claiming w x h. */
void gen_png_header(uint32_t w, uint32_t h, struct gen_buf *out);

struct gen_jpeg {
    int quality;               /* 0 means 90 */
    bool progressive;          /* jpeg_simple_progression */
    unsigned spectral_scans;   /* >0: a legal script of one DC scan plus one scan per AC
                                  coefficient and component (1 + 63 x components scans) */
    bool cmyk;                 /* px must have 4 channels, written as CMYK */
    const struct gen_buf *icc; /* APP2 ICC_PROFILE */
};
void gen_jpeg(const struct img_pixels *px, const struct gen_jpeg *opts, struct gen_buf *out);

struct gen_webp {
    bool lossless;
    int quality;               /* 0 means 90 */
    const struct gen_buf *icc; /* ICCP chunk via libwebpmux */
};
void gen_webp(const struct img_pixels *px, const struct gen_webp *opts, struct gen_buf *out);

/* A two-frame animated WebP (WebPAnimEncoder). */
void gen_webp_animated(struct gen_buf *out);

/* Cuts n bytes off a WebP's image bitstream and fixes the chunk and RIFF sizes, so that only
 * the VP8/VP8L decoder can tell. */
void gen_webp_shorten(struct gen_buf *b, size_t n);

/*
 * Hostile files: few pixels, much else; what a decoder must not pay for. Each is a w x h
 * GEN_COLOUR image with the extras described; the pixels decode as they are.
 */
struct gen_png_extra {
    unsigned ztxt; /* zTXt chunks before IDAT, each inflating to ztxt_bytes */
    size_t ztxt_bytes;
    unsigned text_before;      /* tEXt chunks of 64 bytes before IDAT */
    unsigned text_after;       /* and after it */
    size_t idat_split;         /* > 0: the image data cut into IDAT chunks of this many bytes */
    size_t tail;               /* bytes of garbage after IEND */
    const struct gen_buf *icc; /* iCCP */
    bool idat_bomb;            /* instead: a black grey image whose zlib stream goes on for 64 MB of
                                  zeros after the last row (65 kB of IDAT) */
};
void gen_png_extra(uint32_t w, uint32_t h, const struct gen_png_extra *opts, struct gen_buf *out);

struct gen_jpeg_extra {
    bool progressive;
    unsigned app_before;      /* APPn segments (never ICC) before the first scan */
    unsigned char app_marker; /* their marker: 0 means APP2, which libjpeg would keep */
    size_t app_bytes;         /* their payload, at most 65533 */
    unsigned com_between;     /* COM segments of 1000 bytes before every scan after the first */
    unsigned icc_parts;       /* an ICC_PROFILE of this many full APP2 segments of garbage */
};
void gen_jpeg_extra(uint32_t w, uint32_t h, const struct gen_jpeg_extra *opts, struct gen_buf *out);

struct gen_webp_extra {
    size_t exif_bytes;         /* an EXIF chunk before the image data */
    const struct gen_buf *icc; /* an ICCP chunk */
    uint32_t claim_w, claim_h; /* > 0: the VP8L header and the VP8X canvas claim this size */
};
/* Lossless; always with a VP8X chunk. */
void gen_webp_extra(uint32_t w, uint32_t h, const struct gen_webp_extra *opts, struct gen_buf *out);

/* A whole test file described in one table row: pattern, format options, profile, cut. */
struct gen_recipe {
    enum img_format format;
    uint32_t w, h;
    unsigned ch;
    enum gen_pattern pattern;
    enum gen_profile profile; /* embedded as the format's ICC chunk */
    struct gen_png png;       /* options of the format in use; their icc is ignored */
    struct gen_jpeg jpeg;
    struct gen_webp webp;
    long cut; /* > 0: keep only the first cut bytes; < 0: drop -cut bytes from the end */
};
/* The file of recipe r into *out; *px (if not NULL) receives the source pixels. */
void gen_make(const struct gen_recipe *r, struct gen_buf *out, struct img_pixels *px);

/* A new unlinked temporary file holding b (or empty for NULL), offset 0; the caller closes. */
int gen_fd(const struct gen_buf *b);
/* The whole content of a regular file descriptor into *out. */
void gen_slurp(int fd, struct gen_buf *out);
/* Mean absolute difference of two images of the same size and channels, per sample. */
double gen_mean_abs_diff(const struct img_pixels *a, const struct img_pixels *b);

#endif
