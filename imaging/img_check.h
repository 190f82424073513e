/*
 * img_check: the texture rules that need pixels (R-PAR-1 grey and alpha textures, R-TEX-2 sizes,
 * R-TEX-4 normal-map formats, R-TEX-6 resolutions, a tangent-space sanity check of normal maps)
 * and the mean colour of every image (the spec wants a material's Diffuse to equal the mean of
 * its diffuse texture), plus the spec's image file names `<map>_<res>.<ext>` (R-TEX-5). Each
 * finding carries its rule id and whether it is an error (a must-rule) or a warning. The checks
 * take a whole image (img_check) or its rows as they are decoded (img_check_acc). Pure: no
 * I/O, no allocation; thread-safe.
 *
 * Tolerances, and why:
 * - Grey maps in JPEG or lossy WebP may differ by IMG_GREY_TOLERANCE_LOSSY (8 of 255) between R
 *   and G and between G and B in any pixel. Measured with libjpeg-turbo 2.1 and libwebp 1.2 on
 *   512 x 512 grey textures: exact grey comes back exact from JPEG and within 1 from WebP (its
 *   YUV rounding); a near-grey source (channels 3 apart, as colour-managed exports leave them)
 *   comes back within 5 at quality 90. Anything really coloured (a desaturated diffuse map
 *   uploaded as roughness) differs by tens. Lossless formats (PNG, lossless WebP): exact.
 * - R-TEX-6 "near": the longer edge within a quarter of a target: std 1024 or 2048, low 512,
 *   high 2048 or 4096 (so std accepts 768..1280 and 1536..2560).
 * - Normal maps: the mean (R, G, B) must lie within IMG_NORMAL_TOLERANCE (64, a quarter of the
 *   range) of tangent-space blue (128, 128, 255); flat-ish to strongly bumpy tangent-space maps
 *   pass, grey, colour or object-space images do not.
 */
#ifndef IMG_CHECK_H
#define IMG_CHECK_H

#include <stdbool.h>
#include <stddef.h>

#include "img_decode.h"

#define IMG_GREY_TOLERANCE_LOSSY 8
#define IMG_NORMAL_TOLERANCE 64.0

enum img_map {
    IMG_MAP_DIFFUSE,
    IMG_MAP_DIFFUSE_DELTA,
    IMG_MAP_METALNESS,
    IMG_MAP_NORMALS,
    IMG_MAP_ROUGHNESS,
    IMG_MAP_ROUGHNESS_DELTA,
    IMG_MAP_SHEEN,
    IMG_MAP_ALPHA,
};

enum img_res {
    IMG_RES_LOW,
    IMG_RES_STD,
    IMG_RES_HIGH,
};

/* "diffuse", "diffuse_delta", ... as in file names; static storage; NULL when out of range. */
const char *img_map_name(enum img_map map);
/* "low", "std", "high"; static storage; NULL when out of range. */
const char *img_res_name(enum img_res res);

/* A parsed spec file name. */
struct img_name {
    enum img_map map;
    enum img_res res;
    enum img_format format; /* what the extension implies: jpg and jpeg are IMG_FORMAT_JPEG */
};

enum img_name_fault {
    IMG_NAME_OK = 0,
    IMG_NAME_BAD_SHAPE, /* not `<map>_<res>.<ext>` (no dot, no underscore, a path, empty) */
    IMG_NAME_BAD_MAP,   /* <map> is not one of img_map_name() */
    IMG_NAME_BAD_RES,   /* <res> is not low, std or high */
    IMG_NAME_BAD_EXT,   /* <ext> is not png, jpg, jpeg or webp */
};

/* Parses the len bytes of name (no NUL needed) case-insensitively into *out (R-TEX-5); *out is
 * only written on IMG_NAME_OK. "diffuse_delta_std.jpg" is map diffuse_delta, res std, JPEG. */
enum img_name_fault img_name_parse(const char *name, size_t len, struct img_name *out);

/* The spec's spelling of name, "<map>_<res>.<ext>" in lower case with jpg for JPEG
 * ("Diffuse_STD.JPEG" is stored as "diffuse_std.jpg"), written to buf as snprintf does;
 * returns the length it needed, or -1 for a name out of range. */
int img_name_print(const struct img_name *name, char *buf, size_t len);

/* What is wrong, e.g. "unknown map name"; static storage. */
const char *img_name_fault_message(enum img_name_fault fault);

/* The rule behind every fault: "R-TEX-5" (NULL for IMG_NAME_OK); static storage. */
const char *img_name_fault_rule(enum img_name_fault fault);

enum img_severity {
    IMG_SEVERITY_ERROR,   /* a must-rule: the upload is refused (422) */
    IMG_SEVERITY_WARNING, /* a should-rule: kept, reported back */
};

#define IMG_FINDINGS_MAX 8

struct img_finding {
    enum img_severity severity;
    const char *rule;  /* "R-PAR-1", "R-TEX-2", ...; static storage */
    char message[128]; /* English, with the numbers, e.g. "width 600 is not a power of two" */
};

struct img_report {
    unsigned channels;
    double mean[4];      /* per channel of the decoded buffer, 0..255 (grey: mean[0]) */
    double mean_unit[4]; /* the same as value/255 (R-TEX-8), 0..1 */
    unsigned grey_diff;  /* largest |R-G| or |G-B| over all pixels; 0 for 1- and 2-channel */
    unsigned errors;     /* findings with IMG_SEVERITY_ERROR */
    unsigned nfindings;
    struct img_finding findings[IMG_FINDINGS_MAX];
};

/*
 * Checks the decoded image px (with info from img_decode_fd) as the texture name says (map, res,
 * and format: a name whose extension implies another format than the content is an error,
 * R-TEX-1) and fills *report. Returns IMG_OK (look at report->errors) or IMG_INVALID for a
 * NULL or empty argument. Findings, by map:
 *   all:        R-TEX-2 warnings (width/height not a power of two, not square), R-TEX-6 warning
 *               (longer edge not near the res target)
 *   roughness, metalness, alpha, roughness_delta: R-PAR-1 error unless grey
 *   sheen:      R-PAR-1 error without an alpha channel (grey+alpha or RGBA)
 *   normals:    R-TEX-4 warning for PNG or lossless WebP, R-PAR-1 warning when the mean is
 *               farther than IMG_NORMAL_TOLERANCE from (128, 128, 255)
 */
enum img_result img_check(const struct img_info *info, const struct img_pixels *px,
                          const struct img_name *name, struct img_report *report);

/*
 * img_check over an image that is never held whole: img_check_begin, then every row in order
 * through img_check_rows (any number of rows a call), then img_check_end, which makes the same
 * report img_check makes of the same pixels. The accumulator is the caller's storage, a few
 * dozen bytes; no allocation.
 */
struct img_check_acc {
    uint32_t width;
    unsigned channels;
    uint64_t rows;      /* fed so far */
    uint64_t sum[4];    /* per channel */
    unsigned grey_diff; /* largest |R-G| or |G-B| so far */
};

void img_check_begin(struct img_check_acc *acc, uint32_t width, unsigned channels);
/* Whether a rule of name's map looks at each pixel (the grey rule of roughness, metalness,
 * alpha, roughness_delta), so that its checks need the image at full size. Other maps need
 * only the mean colour, which the 8x8 block means of a JPEG give (img_scan). */
bool img_check_per_pixel(const struct img_name *name);
/* n rows of acc->width * acc->channels bytes each, back to back. */
void img_check_rows(struct img_check_acc *acc, const unsigned char *rows, uint32_t n);
/* The report of the acc->rows rows fed, as img_check(info, px of those rows, name, report);
 * IMG_INVALID when no row was fed or an argument is out of range. The size rules (R-TEX-2,
 * R-TEX-6) judge info->width x info->height, so the rows fed may be a scaled decode. */
enum img_result img_check_end(const struct img_check_acc *acc, const struct img_info *info,
                              const struct img_name *name, struct img_report *report);

#endif
