/*
 * img_sniff: the image format of a byte buffer, decided by its magic bytes (R-TEX-1), never by
 * a file name. Pure, thread-safe.
 */
#ifndef IMG_SNIFF_H
#define IMG_SNIFF_H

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

#endif
