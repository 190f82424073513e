/* Derivatives packed from two maps for glTF; see img_pack.h. */
#include "img_pack.h"

#include "img_encode.h"
#include "img_resample.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const char *const names[] = {
    [IMG_PACK_METALLIC_ROUGHNESS] = "metallic_roughness",
    [IMG_PACK_DIFFUSE_ALPHA] = "diffuse_alpha",
    [IMG_PACK_ALPHA] = "alpha",
};

const char *
img_pack_name(enum img_pack kind)
{
    return kind > IMG_PACK_NONE && kind <= IMG_PACK_ALPHA ? names[kind] : NULL;
}

enum img_pack
img_pack_of(const char *name)
{
    for (int k = IMG_PACK_METALLIC_ROUGHNESS; name != NULL && k <= IMG_PACK_ALPHA; k++)
        if (strcmp(names[k], name) == 0)
            return (enum img_pack)k;
    return IMG_PACK_NONE;
}

void
img_pack_maps(enum img_pack kind, enum img_map *a, enum img_map *b)
{
    *a = kind == IMG_PACK_METALLIC_ROUGHNESS ? IMG_MAP_ROUGHNESS : IMG_MAP_DIFFUSE;
    *b = kind == IMG_PACK_METALLIC_ROUGHNESS ? IMG_MAP_METALNESS : IMG_MAP_ALPHA;
}

int
img_pack_settings(enum img_pack kind, const struct img_derive_opts *opts, char *buf, size_t len)
{
    if (img_pack_name(kind) == NULL || opts == NULL || opts->format != IMG_FORMAT_PNG)
        return -1;
    char png[64];
    if (img_derive_settings(IMG_MAP_DIFFUSE, opts, png, sizeof png) < 0)
        return -1;
    return snprintf(buf, len, "pack/%d %s", IMG_PACK_VERSION, png);
}

/* px brought to exactly w x h (never larger: the common size is the smaller one). */
static enum img_result
fit(struct img_pixels *px, enum img_map map, uint32_t w, uint32_t h)
{
    if (px->data == NULL || (px->width == w && px->height == h))
        return IMG_OK;
    struct img_pixels small;
    enum img_result r = img_resample_to(px, map, w, h, &small);
    if (r != IMG_OK)
        return r;
    img_pixels_cleanup(px);
    *px = small;
    return IMG_OK;
}

/* Sample c of pixel i of px as grey or colour, 255 when px is empty. */
static unsigned char
sample(const struct img_pixels *px, size_t i, unsigned c)
{
    if (px->data == NULL)
        return 255;
    unsigned ch = px->channels;
    unsigned colour = ch >= 3 ? 3 : 1; /* grey (with or without alpha) repeats its one value */
    return px->data[i * ch + (colour == 1 ? 0 : c)];
}

enum img_result
img_pack_fd(enum img_pack kind, int fd_a, int fd_b, uint32_t target_edge,
            const struct img_derive_opts *opts, int out_fd, struct img_derive_out *out)
{
    memset(out, 0, sizeof *out);
    if (img_pack_name(kind) == NULL || opts == NULL || opts->format != IMG_FORMAT_PNG ||
        out_fd < 0 || (fd_a < 0 && fd_b < 0) || (kind == IMG_PACK_ALPHA && fd_b < 0))
        return IMG_INVALID;
    if (kind == IMG_PACK_ALPHA)
        fd_a = -1;
    enum img_map map_a, map_b;
    img_pack_maps(kind, &map_a, &map_b);
    struct img_pixels a = {0}, b = {0}, packed = {0};
    struct img_derive_out oa, ob;
    enum img_result r = IMG_OK;
    if (fd_a >= 0 && (r = img_derive_pixels(fd_a, map_a, target_edge, opts, &a, &oa)) != IMG_OK)
        goto out;
    if (fd_b >= 0 && (r = img_derive_pixels(fd_b, map_b, target_edge, opts, &b, &ob)) != IMG_OK)
        goto out;
    uint32_t w = a.data ? a.width : b.width, h = a.data ? a.height : b.height;
    if (b.data != NULL && b.width < w)
        w = b.width;
    if (b.data != NULL && b.height < h)
        h = b.height;
    if ((r = fit(&a, map_a, w, h)) != IMG_OK || (r = fit(&b, map_b, w, h)) != IMG_OK)
        goto out;
    unsigned ch = kind == IMG_PACK_METALLIC_ROUGHNESS ? 3 : 4;
    packed = (struct img_pixels){.width = w, .height = h, .channels = ch};
    if ((packed.data = malloc((size_t)w * h * ch)) == NULL) {
        r = IMG_NOMEM;
        goto out;
    }
    for (size_t i = 0, n = (size_t)w * h; i < n; i++) {
        unsigned char *o = packed.data + i * ch;
        if (kind == IMG_PACK_METALLIC_ROUGHNESS) {
            o[0] = 255;              /* occlusion: none */
            o[1] = sample(&a, i, 0); /* roughness */
            o[2] = sample(&b, i, 0); /* metalness */
        } else {
            for (unsigned c = 0; c < 3; c++)
                o[c] = sample(&a, i, c);
            o[3] = sample(&b, i, 0);
        }
    }
    struct img_encode_opts e = {
        .format = IMG_FORMAT_PNG,
        .png_level = opts->png_level != 0 ? opts->png_level : IMG_DERIVE_PNG_LEVEL,
    };
    off_t before = lseek(out_fd, 0, SEEK_CUR);
    if ((r = img_encode(&packed, &e, out_fd)) != IMG_OK)
        goto out;
    off_t after = lseek(out_fd, 0, SEEK_CUR);
    out->bytes = before >= 0 && after >= before ? (uint64_t)(after - before) : 0;
    out->width = w;
    out->height = h;
    out->channels = ch;
    out->source = fd_a >= 0 ? oa.source : ob.source;
out:
    img_pixels_cleanup(&a);
    img_pixels_cleanup(&b);
    img_pixels_cleanup(&packed);
    return r;
}
