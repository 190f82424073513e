/* Format detection by magic bytes; see img_sniff.h. */
#include "img_sniff.h"

#include <string.h>
#include <strings.h>

/* The table of formats: one row per format, its extensions canonical first. */
static const struct {
    enum img_format format;
    const char *name, *mime;
    const char *ext[2]; /* accepted extensions, the canonical one first; NULL ends */
} formats[] = {
    {IMG_FORMAT_JPEG, "jpeg", "image/jpeg", {"jpg", "jpeg"}},
    {IMG_FORMAT_PNG, "png", "image/png", {"png", NULL}},
    {IMG_FORMAT_WEBP, "webp", "image/webp", {"webp", NULL}},
};
#define NFORMATS (sizeof formats / sizeof formats[0])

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
    for (size_t i = 0; i < NFORMATS; i++)
        if (formats[i].format == format)
            return formats[i].name;
    return "unknown";
}

enum img_format
img_format_of_name(const char *name)
{
    for (size_t i = 0; name != NULL && i < NFORMATS; i++)
        if (strcmp(formats[i].name, name) == 0)
            return formats[i].format;
    return IMG_FORMAT_UNKNOWN;
}

const char *
img_format_mime(enum img_format format)
{
    for (size_t i = 0; i < NFORMATS; i++)
        if (formats[i].format == format)
            return formats[i].mime;
    return "application/octet-stream";
}

const char *
img_format_ext(enum img_format format)
{
    for (size_t i = 0; i < NFORMATS; i++)
        if (formats[i].format == format)
            return formats[i].ext[0];
    return NULL;
}

enum img_format
img_format_of_ext(const char *ext, size_t len)
{
    for (size_t i = 0; ext != NULL && i < NFORMATS; i++)
        for (size_t e = 0; e < 2 && formats[i].ext[e] != NULL; e++)
            if (strlen(formats[i].ext[e]) == len && strncasecmp(formats[i].ext[e], ext, len) == 0)
                return formats[i].format;
    return IMG_FORMAT_UNKNOWN;
}
