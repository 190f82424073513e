/*
 * The web catalog's files, bundled from web/src at build time (web/build.mjs) and carried in
 * the binary: api/catalog.c serves them from memory at / and /catalog/{asset}.
 */
#ifndef CATALOG_H
#define CATALOG_H

#include <stddef.h>

struct catalog_asset {
    const char *name;         /* "app.js": the {asset} of /catalog/{asset} */
    const char *content_type; /* with its charset where it is text */
    const unsigned char *data;
    size_t len;
    const char *etag; /* strong: a digest of the bytes, quoted */
};

extern const struct catalog_asset catalog_assets[];
extern const size_t catalog_assets_count;

#endif
