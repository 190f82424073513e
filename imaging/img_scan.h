/*
 * img_scan: the upload's one pass over an image file: probe and decode (a corrupt file is
 * refused, never half checked), the conformance checks and mean colour of img_check, and the
 * colour-profile handling of img_icc (R-TEX-3), without holding the decoded image where that
 * can be avoided. JPEG and non-interlaced PNG are decoded a row at a time straight into the
 * checks (img_check_acc): memory is the decoder's own (a few rows; a progressive JPEG's
 * coefficients) whatever the image's size. A JPEG of a map whose rules need only its mean
 * colour (img_check_per_pixel false: diffuse, diffuse_delta, normals, sheen) is decoded at 1/8
 * in the DCT: every coefficient is entropy-decoded, so integrity is checked as in full, and
 * the mean of the block means is the image's mean to within rounding; the grey maps are decoded
 * at full size, since their rule looks at every pixel. WebP and interlaced PNG are decoded whole
 * first (img_rows), as is an image whose profile is converted (--icc convert and a usable non-sRGB
 * profile, rare): the conversion re-encodes the whole picture, and the checks then see the
 * converted pixels, as img_icc_apply says. Owns nothing; thread-safe (all state per call).
 */
#ifndef IMG_SCAN_H
#define IMG_SCAN_H

#include "img_check.h"
#include "img_decode.h"
#include "img_icc.h"

struct img_scan_out {
    struct img_info info;       /* as img_probe_fd fills it, also on failure */
    struct img_report report;   /* on IMG_OK; look at report.errors */
    struct img_icc_outcome icc; /* on IMG_OK (and IMG_PROFILE) */
    unsigned channels;          /* of the decoded image, on IMG_OK */
};

/*
 * Decodes and checks the regular file at fd (pread; offset untouched) as name says, against
 * limits, and applies the profile mode: when out->icc.action is not IMG_ICC_NONE, the file to
 * store instead of the input has been written to out_fd (img_icc_apply). Results: those of
 * img_decode_fd, IMG_PROFILE (reject mode), those of img_icc_apply.
 */
enum img_result img_scan_upload(int fd, const struct img_limits *limits,
                                const struct img_name *name, enum img_icc_mode mode, int out_fd,
                                struct img_scan_out *out);

#endif
