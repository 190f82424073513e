/*
 * img_sniff: the image format of a byte buffer, decided by its magic bytes (R-TEX-1), never by
 * a file name; and the one table of formats: each format's name (as stored and reported), MIME
 * type, canonical file extension and the extensions accepted for it. Every other module asks
 * here instead of spelling "image/jpeg" or "jpg" itself. Pure, thread-safe.
 */
#ifndef IMG_SNIFF_H
#define IMG_SNIFF_H

#include <stdbool.h>
#include <stddef.h>

enum img_format {
    IMG_FORMAT_UNKNOWN = 0,
    IMG_FORMAT_JPEG,
    IMG_FORMAT_PNG,
    IMG_FORMAT_WEBP,
};

/* The format of the first len bytes of a file; 12 bytes are enough to decide. */
enum img_format img_sniff(const unsigned char *head, size_t len);

/* "jpeg", "png", "webp" or "unknown"; static storage. */
const char *img_format_name(enum img_format format);

/* The format of a name img_format_name gives ("jpeg", "png", "webp"); IMG_FORMAT_UNKNOWN for
 * anything else. */
enum img_format img_format_of_name(const char *name);

/* "image/jpeg", "image/png", "image/webp"; "application/octet-stream" for IMG_FORMAT_UNKNOWN.
 * Static storage. */
const char *img_format_mime(enum img_format format);

/* The canonical file extension without its dot, the spec's spelling: "jpg", "png", "webp";
 * NULL for IMG_FORMAT_UNKNOWN. Static storage. */
const char *img_format_ext(enum img_format format);

/* The format an extension (len bytes, no dot, no NUL needed) stands for, case-insensitively:
 * jpg and jpeg are JPEG, png, webp; IMG_FORMAT_UNKNOWN for any other. */
enum img_format img_format_of_ext(const char *ext, size_t len);

#endif
