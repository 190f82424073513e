/* Messages and rule ids of enum img_result; see img_result.h. */
#include "img_result.h"

#include <stddef.h>

static const struct {
    const char *message;
    const char *rule;
} result_table[] = {
    [IMG_OK] = {"ok", NULL},
    [IMG_UNSUPPORTED] = {"not a JPEG, PNG or WebP image this server can read", "R-TEX-1"},
    [IMG_CORRUPT] = {"image data is corrupt or truncated", NULL},
    [IMG_TOO_LARGE] = {"image is larger than the configured limits", NULL},
    [IMG_TOO_COMPLEX] = {"progressive JPEG has more scans than allowed", NULL},
    [IMG_METADATA] = {"image has more metadata chunks before its pixels than allowed", NULL},
    [IMG_ANIMATED] = {"animated images are not textures", NULL},
    [IMG_CMYK] = {"CMYK JPEG: texture pixels must be RGB", "R-TEX-3"},
    [IMG_PROFILE] = {"image carries a colour profile", "R-TEX-3"},
    [IMG_NOMEM] = {"out of memory", NULL},
    [IMG_IO] = {"I/O error or not a regular file", NULL},
    [IMG_INVALID] = {"invalid argument", NULL},
};

const char *
img_result_message(enum img_result result)
{
    if ((unsigned)result >= sizeof result_table / sizeof result_table[0])
        return "unknown result";
    return result_table[result].message;
}

const char *
img_result_rule(enum img_result result)
{
    if ((unsigned)result >= sizeof result_table / sizeof result_table[0])
        return NULL;
    return result_table[result].rule;
}
