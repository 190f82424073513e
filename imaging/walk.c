/*
 * The container walker: one loop over JPEG segments, PNG chunks and WebP RIFF chunks, with the
 * framing of each format in a small table; see img_internal.h. Only headers and the first bytes
 * of each chunk are read, data is skipped by offset.
 */
#include "img_internal.h"

/* Reads the framing of the chunk at off into *c (not head) and sets *last for the final one. */
typedef enum img_result (*frame_fn)(const struct img_in *in, uint64_t off, uint64_t end,
                                    struct img_chunk *c, bool *last);

static enum img_result
png_frame(const struct img_in *in, uint64_t off, uint64_t end, struct img_chunk *c, bool *last)
{
    unsigned char h[8];
    enum img_result r = img_in_read(in, off, h, sizeof h);
    if (r != IMG_OK)
        return r;
    uint32_t len = img_be32(h);
    if (len > 0x7fffffffu)
        return IMG_CORRUPT;
    c->id = img_be32(h + 4);
    c->data_off = off + 8;
    c->data_len = len;
    c->size = 12u + (uint64_t)len;
    *last = c->id == IMG_FOURCC('I', 'E', 'N', 'D');
    return IMG_OK;
}

/* A JPEG marker: fill bytes 0xff, the marker byte, then a 16-bit length for most markers. */
static enum img_result
jpeg_frame(const struct img_in *in, uint64_t off, uint64_t end, struct img_chunk *c, bool *last)
{
    unsigned char b;
    uint64_t p = off;
    enum img_result r = img_in_read(in, p, &b, 1);
    if (r != IMG_OK)
        return r;
    if (b != 0xff)
        return IMG_CORRUPT;
    do {
        if ((r = img_in_read(in, ++p, &b, 1)) != IMG_OK)
            return r;
    } while (b == 0xff);
    c->id = b;
    if (b == 0x00 || b == 0xd8 || b == 0xd9) /* stuffing, SOI or EOI before any scan */
        return IMG_CORRUPT;
    if (b == 0x01 || (b >= 0xd0 && b <= 0xd7)) { /* TEM, RSTn: no length */
        c->data_off = p + 1;
        c->data_len = 0;
        c->size = p + 1 - off;
        return IMG_OK;
    }
    unsigned char l[2];
    if ((r = img_in_read(in, p + 1, l, 2)) != IMG_OK)
        return r;
    uint32_t len = img_be16(l);
    if (len < 2)
        return IMG_CORRUPT;
    c->data_off = p + 3;
    c->data_len = len - 2;
    c->size = p + 1 - off + len;
    if (b == 0xda) { /* SOS: entropy-coded data follows; the rest of the file is one piece */
        *last = true;
        if (c->data_off + c->data_len > end)
            return IMG_CORRUPT;
        c->size = end - off;
    }
    return IMG_OK;
}

static enum img_result
webp_frame(const struct img_in *in, uint64_t off, uint64_t end, struct img_chunk *c, bool *last)
{
    unsigned char h[8];
    enum img_result r = img_in_read(in, off, h, sizeof h);
    if (r != IMG_OK)
        return r;
    uint32_t len = img_le32(h + 4);
    c->id = img_be32(h);
    c->data_off = off + 8;
    c->data_len = len;
    c->size = 8u + (uint64_t)len + (len & 1u);
    if (off + c->size > end && off + 8u + len == end) /* missing pad byte at the very end */
        c->size = end - off;
    *last = off + c->size >= end;
    return IMG_OK;
}

static const struct {
    enum img_format format;
    uint64_t start;
    frame_fn frame;
    bool needs_last; /* the walk must end at the last chunk (IEND, SOS), not at end of data */
} walk_table[] = {
    {IMG_FORMAT_PNG, 8, png_frame, true},
    {IMG_FORMAT_JPEG, 2, jpeg_frame, true},
    {IMG_FORMAT_WEBP, 12, webp_frame, false},
};

uint64_t
img_walk_start(enum img_format format)
{
    for (size_t i = 0; i < sizeof walk_table / sizeof walk_table[0]; i++)
        if (walk_table[i].format == format)
            return walk_table[i].start;
    return 0;
}

enum img_result
img_walk(const struct img_in *in, enum img_format format, img_visit_fn visit, void *ctx)
{
    size_t t = 0;
    while (t < sizeof walk_table / sizeof walk_table[0] && walk_table[t].format != format)
        t++;
    if (t == sizeof walk_table / sizeof walk_table[0])
        return IMG_INVALID;

    uint64_t end = in->size;
    if (format == IMG_FORMAT_WEBP) { /* the RIFF size bounds the chunks; more is trailing data */
        unsigned char riff[8];
        enum img_result r = img_in_read(in, 0, riff, sizeof riff);
        if (r != IMG_OK)
            return r;
        end = 8u + (uint64_t)img_le32(riff + 4);
        if (end > in->size)
            return IMG_CORRUPT;
    }

    uint64_t off = walk_table[t].start;
    for (;;) {
        if (off >= end)
            return walk_table[t].needs_last ? IMG_CORRUPT : IMG_OK;
        struct img_chunk c;
        bool last = false, stop = false;
        enum img_result r = walk_table[t].frame(in, off, end, &c, &last);
        if (r != IMG_OK)
            return r;
        if (off + c.size > end)
            return IMG_CORRUPT;
        c.off = off;
        c.head_len = c.data_len < sizeof c.head ? c.data_len : sizeof c.head;
        if ((r = img_in_read(in, c.data_off, c.head, c.head_len)) != IMG_OK)
            return r;
        if ((r = visit(ctx, &c, &stop)) != IMG_OK || stop || last)
            return r;
        off += c.size;
    }
}
