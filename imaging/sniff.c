/* Format detection by magic bytes; see img_sniff.h. */
#include "img_sniff.h"

#include <string.h>

enum img_format
img_sniff(const unsigned char *head, size_t len)
{
    static const unsigned char png_sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    if (len >= 3 && head[0] == 0xff && head[1] == 0xd8 && head[2] == 0xff)
        return IMG_FORMAT_JPEG;
    if (len >= 8 && memcmp(head, png_sig, 8) == 0)
        return IMG_FORMAT_PNG;
    if (len >= 12 && memcmp(head, "RIFF", 4) == 0 && memcmp(head + 8, "WEBP", 4) == 0)
        return IMG_FORMAT_WEBP;
    return IMG_FORMAT_UNKNOWN;
}

const char *
img_format_name(enum img_format format)
{
    switch (format) {
    case IMG_FORMAT_JPEG:
        return "jpeg";
    case IMG_FORMAT_PNG:
        return "png";
    case IMG_FORMAT_WEBP:
        return "webp";
    case IMG_FORMAT_UNKNOWN:
        break;
    }
    return "unknown";
}
