/*
 * img_icc: R-TEX-3 ("linear RGB without embedded colour profiles"), so that a stored file never
 * carries colour metadata. Colour metadata is an embedded ICC profile (JPEG APP2 ICC_PROFILE,
 * PNG iCCP, WebP ICCP) or PNG sRGB/gAMA/cHRM chunks. Whether it means sRGB is measured, not
 * read from its name: the profile (lcms2) is transformed to lcms2's built-in sRGB on a grid of
 * colours and counts as sRGB when no channel moves by more than 1% of full scale (a grey
 * profile is compared with a grey sRGB-curve profile). A PNG sRGB chunk is sRGB; gAMA alone (or
 * with cHRM at the sRGB primaries, +-0.01) counts as sRGB when it is 1/2.2 +-1% (45000..45910),
 * as the spec recommends gamma 2.2; other gAMA/cHRM values are turned into an lcms2 profile.
 *
 * Modes:
 * - IMG_ICC_STRIP: metadata is removed losslessly from the file bytes, pixels untouched (JPEG:
 *   APP2 ICC_PROFILE segments before the first scan dropped, every other byte copied; PNG:
 *   iCCP/sRGB/gAMA/cHRM chunks dropped, data after IEND too; WebP: ICCP chunk dropped, VP8X ICC
 *   flag cleared, RIFF size fixed). A non-sRGB profile is stripped too, and the outcome says
 *   so (IMG_ICC_STRIPPED_NON_SRGB, a warning that colours will shift): strip promises never to
 *   re-encode, and convert is there for colour fidelity.
 * - IMG_ICC_CONVERT: sRGB metadata is stripped losslessly as above; anything else is converted
 *   to sRGB with lcms2 (relative colorimetric), in place in the caller's pixels, and re-encoded
 *   without metadata: JPEG quality 95 without chroma subsampling, PNG 8-bit, WebP lossless when
 *   the source was lossless, else quality 95.
 * - IMG_ICC_REJECT: any colour metadata is IMG_PROFILE.
 * In strip and convert mode, a profile that lcms2 cannot read or that does not fit the pixels
 * (an RGB profile on a grey JPEG) is stripped with a warning (IMG_ICC_STRIPPED_UNUSABLE); so is
 * one larger than IMG_MAX_ICC_BYTES (the decoders do not read it) and one whose transform lcms2
 * cannot build within a fixed budget (8 MiB, 4000 allocations; measuring sRGB takes about
 * 450 kB): a few-kB profile whose CLUT claims 199 MB costs nothing.
 *
 * Owns nothing; thread-safe (an lcms2 context is created per call, with a memory plugin that
 * enforces the budget of the calling thread; no global plugins are registered).
 */
#ifndef IMG_ICC_H
#define IMG_ICC_H

#include <stdbool.h>
#include <stddef.h>

#include "img_decode.h"

enum img_icc_mode {
    IMG_ICC_STRIP,
    IMG_ICC_CONVERT,
    IMG_ICC_REJECT,
};

enum img_icc_action {
    IMG_ICC_NONE,              /* no colour metadata: nothing written, keep the input file */
    IMG_ICC_STRIPPED,          /* sRGB metadata removed, pixels identical */
    IMG_ICC_STRIPPED_NON_SRGB, /* strip mode, non-sRGB profile removed: colours shift (warn) */
    IMG_ICC_STRIPPED_UNUSABLE, /* unreadable or mismatched profile removed (warn) */
    IMG_ICC_CONVERTED,         /* pixels converted to sRGB and re-encoded (warn: re-encoded) */
    IMG_ICC_REJECTED,          /* reject mode refused the file (with IMG_PROFILE) */
};

/* Every action but IMG_ICC_NONE changed the file: report message as an R-TEX-3 warning. */
struct img_icc_outcome {
    enum img_icc_action action;
    char message[160]; /* English, e.g. "sRGB ICC profile removed; pixels unchanged" */
};

/*
 * Sets *srgb to whether the ICC profile icc (len bytes) means sRGB for an image of channels
 * channels (1 or 2 need a grey profile, 3 or 4 an RGB one). Results: IMG_OK;
 * IMG_CORRUPT when lcms2 cannot read it or its colour space does not fit; IMG_NOMEM.
 */
enum img_result img_icc_is_srgb(const unsigned char *icc, size_t len, unsigned channels,
                                bool *srgb);

/*
 * Applies mode to the file open at in_fd, which img_decode_fd decoded into info and px. When the
 * outcome is a STRIPPED or CONVERTED action, the new file is written to out_fd sequentially from
 * its current offset; for IMG_ICC_NONE and on failure nothing useful is in out_fd (discard it).
 * IMG_ICC_CONVERTED rewrites px->data in place to the converted pixels (compute statistics
 * afterwards; for a JPEG output they differ from the stored file by the quality-95 error).
 * Only a conversion needs px->data: px may come without pixels (data NULL, icc and channels
 * set) when img_icc_converts said no, as the upload check's streaming pass has none.
 * Results: IMG_OK; IMG_PROFILE (reject mode); IMG_CORRUPT (the file changed under us);
 * IMG_IO; IMG_NOMEM; IMG_INVALID (also a conversion without px->data).
 */
enum img_result img_icc_apply(int in_fd, const struct img_info *info, struct img_pixels *px,
                              enum img_icc_mode mode, int out_fd, struct img_icc_outcome *out);

/* Sets *converts to whether img_icc_apply(mode) would convert the pixels (IMG_ICC_CONVERTED):
 * convert mode and usable colour metadata that is not sRGB. Needs px->icc and px->channels,
 * not px->data, so that a caller can decide before decoding whether it must hold the whole
 * image. Results: IMG_OK, IMG_NOMEM, IMG_INVALID. */
enum img_result img_icc_converts(const struct img_info *info, const struct img_pixels *px,
                                 enum img_icc_mode mode, bool *converts);

#endif
