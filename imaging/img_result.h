/*
 * img_result: the one result code of every imaging/ function, with a fixed message and, where
 * the spec is the reason, the rule id. Which HTTP status a result becomes is the caller's
 * business; the comments say what the server is expected to answer. Pure, thread-safe; the
 * strings are static.
 */
#ifndef IMG_RESULT_H
#define IMG_RESULT_H

enum img_result {
    IMG_OK = 0,
    IMG_UNSUPPORTED, /* not JPEG, PNG or WebP, or a variant no decoder here reads (12-bit or
                        lossless JPEG): 415, R-TEX-1 */
    IMG_CORRUPT,     /* malformed or truncated, including libjpeg warnings: 422 */
    IMG_TOO_LARGE,   /* over a struct img_limits bound (edge, pixels, WebP data): 413 or 422 */
    IMG_TOO_COMPLEX, /* progressive JPEG with more scans than img_limits.max_scans: 422 */
    IMG_METADATA,    /* more chunks or marker segments before the image data than anyone needs
                        (IMG_MAX_CHUNKS): a CPU sink, not a texture: 422 */
    IMG_ANIMATED,    /* animated WebP or APNG: a texture is one still image: 422 */
    IMG_CMYK,        /* CMYK or YCCK JPEG: pixels must be RGB (R-TEX-3): 422 */
    IMG_PROFILE,     /* IMG_ICC_REJECT and the file carries colour metadata (R-TEX-3): 422 */
    IMG_NOMEM,       /* out of memory: 503 */
    IMG_IO,          /* read or write error on a descriptor, or not a regular file: 500 */
    IMG_INVALID,     /* bad argument (programming error): 500 */
};

/* A short English sentence for result, e.g. "image data is corrupt or truncated". */
const char *img_result_message(enum img_result result);

/* The rule id behind result ("R-TEX-1", "R-TEX-3"), or NULL where no spec rule is the reason. */
const char *img_result_rule(enum img_result result);

#endif
