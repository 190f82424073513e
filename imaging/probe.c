/*
 * Header probe: one visitor per format over the container walker (walk.c) fills struct img_info
 * and enforces the limits as soon as the size is known; see img_probe.h.
 */
#include "img_internal.h"

#include <fcntl.h>
#include <string.h>
#include <unistd.h>

struct probe {
    struct img_info *info;
    struct img_limits lim;
    unsigned chunks;
    bool header; /* IHDR, SOF or VP8X/VP8/VP8L seen */
    bool image;  /* the image data (IDAT, SOS, VP8/VP8L) was reached */
    bool vp8x;
};

struct img_limits
img_limits_resolve(const struct img_limits *limits)
{
    struct img_limits l = {0};
    if (limits != NULL)
        l = *limits;
    if (l.max_pixels == 0)
        l.max_pixels = IMG_DEFAULT_MAX_PIXELS;
    if (l.max_edge == 0)
        l.max_edge = IMG_DEFAULT_MAX_EDGE;
    if (l.max_scans == 0)
        l.max_scans = IMG_DEFAULT_MAX_SCANS;
    return l;
}

/* Records the size and checks it, before anything is allocated for it. */
static enum img_result
probe_size(struct probe *p, uint32_t width, uint32_t height)
{
    p->info->width = width;
    p->info->height = height;
    p->header = true;
    if (width == 0 || height == 0)
        return IMG_CORRUPT;
    if (width > p->lim.max_edge || height > p->lim.max_edge ||
        (uint64_t)width * height > p->lim.max_pixels)
        return IMG_TOO_LARGE;
    return IMG_OK;
}

static enum img_result
png_visit(void *ctx, const struct img_chunk *c, bool *stop)
{
    /* Channels of the decoded image by PNG colour type, and the bit depths each allows. */
    static const struct {
        unsigned channels;
        unsigned depths; /* bit d set: depth d allowed */
    } ctype[7] = {
        [0] = {1, 1u << 1 | 1u << 2 | 1u << 4 | 1u << 8 | 1u << 16},
        [2] = {3, 1u << 8 | 1u << 16},
        [3] = {3, 1u << 1 | 1u << 2 | 1u << 4 | 1u << 8},
        [4] = {2, 1u << 8 | 1u << 16},
        [6] = {4, 1u << 8 | 1u << 16},
    };
    struct probe *p = ctx;
    struct img_info *info = p->info;
    const unsigned char *h = c->head;

    if (!p->header) {
        if (c->id != IMG_FOURCC('I', 'H', 'D', 'R') || c->data_len != 13)
            return IMG_CORRUPT;
        unsigned depth = h[8], type = h[9];
        if (type > 6 || ctype[type].channels == 0 || depth > 16 ||
            !(ctype[type].depths & 1u << depth) || h[10] != 0 || h[11] != 0 || h[12] > 1)
            return IMG_CORRUPT;
        info->bit_depth = depth;
        info->channels = ctype[type].channels;
        info->palette = type == 3;
        info->interlaced = h[12] == 1;
        uint32_t w = img_be32(h), hh = img_be32(h + 4);
        if (w > 0x7fffffffu || hh > 0x7fffffffu)
            return IMG_CORRUPT;
        return probe_size(p, w, hh);
    }
    switch (c->id) {
    case IMG_FOURCC('I', 'D', 'A', 'T'):
        p->image = true;
        *stop = true;
        break;
    case IMG_FOURCC('I', 'E', 'N', 'D'):
        return IMG_CORRUPT;
    case IMG_FOURCC('t', 'R', 'N', 'S'):
        if (info->channels == 1 || info->channels == 3)
            info->channels++;
        break;
    case IMG_FOURCC('a', 'c', 'T', 'L'): /* APNG */
        info->animated = true;
        return IMG_ANIMATED;
    case IMG_FOURCC('i', 'C', 'C', 'P'):
        info->colour |= IMG_TAG_ICC;
        info->icc_size = c->data_len;
        break;
    case IMG_FOURCC('s', 'R', 'G', 'B'):
        info->colour |= IMG_TAG_SRGB;
        break;
    case IMG_FOURCC('g', 'A', 'M', 'A'):
        if (c->data_len != 4)
            return IMG_CORRUPT;
        info->colour |= IMG_TAG_GAMA;
        info->png_gama = img_be32(h);
        break;
    case IMG_FOURCC('c', 'H', 'R', 'M'):
        if (c->data_len != 32)
            return IMG_CORRUPT;
        info->colour |= IMG_TAG_CHRM;
        for (int i = 0; i < 8; i++)
            info->png_chrm[i] = img_be32(h + 4 * i);
        break;
    }
    return IMG_OK;
}

static enum img_result
jpeg_visit(void *ctx, const struct img_chunk *c, bool *stop)
{
    static const unsigned char icc_sig[14] = "ICC_PROFILE";
    struct probe *p = ctx;
    struct img_info *info = p->info;
    const unsigned char *h = c->head;
    unsigned m = c->id;

    if (m == 0xe2 && c->data_len >= 14 && memcmp(h, icc_sig, 12) == 0) {
        info->colour |= IMG_TAG_ICC;
        info->icc_size += c->data_len - 14;
    } else if (m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc) {
        if (p->header || c->data_len < 6)
            return IMG_CORRUPT;
        /* Baseline, extended, progressive, and their arithmetic-coded forms; lossless and
         * hierarchical JPEG have no decoder in libjpeg-turbo 2.1. */
        if (m != 0xc0 && m != 0xc1 && m != 0xc2 && m != 0xc9 && m != 0xca)
            return IMG_UNSUPPORTED;
        info->progressive = m == 0xc2 || m == 0xca;
        info->lossy = true;
        info->bit_depth = h[0];
        if (h[0] != 8)
            return IMG_UNSUPPORTED;
        enum img_result r = probe_size(p, img_be16(h + 3), img_be16(h + 1));
        if (r != IMG_OK)
            return r;
        if (h[5] == 4)
            return IMG_CMYK;
        if (h[5] != 1 && h[5] != 3)
            return IMG_UNSUPPORTED;
        info->channels = h[5];
    } else if (m == 0xda) {
        if (!p->header)
            return IMG_CORRUPT;
        p->image = true;
        *stop = true;
    }
    return IMG_OK;
}

static enum img_result
webp_visit(void *ctx, const struct img_chunk *c, bool *stop)
{
    struct probe *p = ctx;
    struct img_info *info = p->info;
    const unsigned char *h = c->head;
    uint32_t w, hh;

    switch (c->id) {
    case IMG_FOURCC('V', 'P', '8', 'X'):
        if (p->header || c->data_len < 10)
            return IMG_CORRUPT;
        p->vp8x = true;
        if (h[0] & 0x02) {
            info->animated = true;
            return IMG_ANIMATED;
        }
        if (h[0] & 0x10)
            info->channels = 4;
        return probe_size(p, img_le24(h + 4) + 1, img_le24(h + 7) + 1);
    case IMG_FOURCC('A', 'N', 'I', 'M'):
    case IMG_FOURCC('A', 'N', 'M', 'F'):
        info->animated = true;
        return IMG_ANIMATED;
    case IMG_FOURCC('I', 'C', 'C', 'P'):
        info->colour |= IMG_TAG_ICC;
        info->icc_size = c->data_len;
        return IMG_OK;
    case IMG_FOURCC('A', 'L', 'P', 'H'):
        info->channels = 4;
        return IMG_OK;
    case IMG_FOURCC('V', 'P', '8', ' '):
        /* frame tag (3 bytes, bit 0 clear for a key frame), start code 9d 01 2a, 14-bit sizes */
        if (c->data_len < 10 || (h[0] & 1) || h[3] != 0x9d || h[4] != 0x01 || h[5] != 0x2a)
            return IMG_CORRUPT;
        info->lossy = true;
        w = img_le16(h + 6) & 0x3fff;
        hh = img_le16(h + 8) & 0x3fff;
        break;
    case IMG_FOURCC('V', 'P', '8', 'L'): {
        /* signature 0x2f, then 14 bits width-1, 14 bits height-1, alpha bit, 3-bit version 0 */
        if (c->data_len < 5 || h[0] != 0x2f)
            return IMG_CORRUPT;
        uint32_t bits = img_le32(h + 1);
        if (bits >> 29 != 0)
            return IMG_CORRUPT;
        if (bits >> 28 & 1)
            info->channels = 4;
        w = (bits & 0x3fff) + 1;
        hh = (bits >> 14 & 0x3fff) + 1;
        break;
    }
    default:
        if (!p->header)
            return IMG_CORRUPT;
        return IMG_OK;
    }
    /* VP8 or VP8L: the image itself, which must match a VP8X canvas. */
    if (p->vp8x && (w != info->width || hh != info->height))
        return IMG_CORRUPT;
    p->image = true;
    *stop = true;
    return p->vp8x ? IMG_OK : probe_size(p, w, hh);
}

static const img_visit_fn visit_table[] = {
    [IMG_FORMAT_JPEG] = jpeg_visit,
    [IMG_FORMAT_PNG] = png_visit,
    [IMG_FORMAT_WEBP] = webp_visit,
};

static enum img_result
count_visit(void *ctx, const struct img_chunk *c, bool *stop)
{
    struct probe *p = ctx;
    if (++p->chunks > IMG_MAX_CHUNKS)
        return IMG_METADATA; /* not a texture but a CPU sink */
    return visit_table[p->info->format](ctx, c, stop);
}

enum img_result
img_probe_in(const struct img_in *in, const struct img_limits *limits, struct img_info *info)
{
    memset(info, 0, sizeof *info);
    info->file_size = in->size;
    unsigned char head[12];
    size_t n = in->size < sizeof head ? (size_t)in->size : sizeof head;
    enum img_result r = img_in_read(in, 0, head, n);
    if (r != IMG_OK)
        return r;
    info->format = img_sniff(head, n);
    if (info->format == IMG_FORMAT_UNKNOWN)
        return IMG_UNSUPPORTED;

    if (info->format == IMG_FORMAT_WEBP) { /* decoded as RGB, or RGBA when alpha is found */
        info->channels = 3;
        info->bit_depth = 8;
    }
    struct probe p = {.info = info, .lim = img_limits_resolve(limits)};
    r = img_walk(in, info->format, count_visit, &p);
    if (r == IMG_OK && !p.image)
        r = IMG_CORRUPT;
    return r;
}

enum img_result
img_probe_fd(int fd, const struct img_limits *limits, struct img_info *info)
{
    struct img_in in;
    enum img_result r = img_in_open(fd, &in);
    if (r != IMG_OK) {
        memset(info, 0, sizeof *info);
        return r;
    }
    return img_probe_in(&in, limits, info);
}

enum img_result
img_probe_path(const char *path, const struct img_limits *limits, struct img_info *info)
{
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        memset(info, 0, sizeof *info);
        return IMG_IO;
    }
    enum img_result r = img_probe_fd(fd, limits, info);
    close(fd);
    return r;
}
