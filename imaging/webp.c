/*
 * WebP decode and encode with libwebp. Only the image chunks (VP8 or VP8L, and ALPH next to a
 * VP8) reach libwebp: they are found with the walker and fed to its incremental decoder in
 * IMG_READER_BUF pieces, behind a RIFF header made up for them, straight into our own pixel
 * buffer; EXIF, XMP, unknown chunks and trailing data are never read, and feeding stops once
 * the image is complete. The ICCP chunk is read by offset, capped at IMG_MAX_ICC_BYTES.
 */
#include "img_internal.h"

#include <stdlib.h>
#include <string.h>

#include <webp/decode.h>
#include <webp/encode.h>

/* More than this is no plausible encoding of the pixel count (lossless worst case is ~4 per
 * pixel): refused before libwebp, which holds what it has been fed, sees a byte. */
#define WEBP_MAX_BITSTREAM(pixels) (8u * (uint64_t)(pixels) + 1024u * 1024u)
#define WEBP_MAX_ALPH(pixels) (2u * (uint64_t)(pixels) + 1024u * 1024u)

/* The chunks of a still WebP that decoding needs, up to the image bitstream. */
struct webp_parts {
    bool vp8x;
    struct img_chunk alph;  /* data_off 0: none */
    struct img_chunk iccp;  /* data_off 0: none */
    struct img_chunk image; /* VP8 or VP8L */
};

static enum img_result
parts_visit(void *ctx, const struct img_chunk *c, bool *stop)
{
    struct webp_parts *p = ctx;
    switch (c->id) {
    case IMG_FOURCC('V', 'P', '8', 'X'):
        p->vp8x = true;
        break;
    case IMG_FOURCC('A', 'L', 'P', 'H'):
        if (p->alph.data_off == 0)
            p->alph = *c;
        break;
    case IMG_FOURCC('I', 'C', 'C', 'P'):
        if (p->iccp.data_off == 0)
            p->iccp = *c;
        break;
    case IMG_FOURCC('V', 'P', '8', ' '):
    case IMG_FOURCC('V', 'P', '8', 'L'):
        p->image = *c;
        *stop = true;
        break;
    }
    return IMG_OK;
}

/* The profile into px->icc when there is one of at most IMG_MAX_ICC_BYTES (else none). */
static enum img_result
webp_take_icc(const struct img_in *in, const struct webp_parts *parts, struct img_pixels *px)
{
    const struct img_chunk *c = &parts->iccp;
    if (c->data_off == 0 || c->data_len == 0 || c->data_len > IMG_MAX_ICC_BYTES)
        return IMG_OK;
    if ((px->icc = malloc(c->data_len)) == NULL)
        return IMG_NOMEM;
    px->icc_len = c->data_len;
    return img_in_read(in, c->data_off, px->icc, c->data_len);
}

static enum img_result
webp_status(VP8StatusCode status)
{
    switch (status) {
    case VP8_STATUS_OK:
        return IMG_OK;
    case VP8_STATUS_OUT_OF_MEMORY:
        return IMG_NOMEM;
    case VP8_STATUS_UNSUPPORTED_FEATURE:
        return IMG_UNSUPPORTED;
    default: /* NOT_ENOUGH_DATA (truncated), BITSTREAM_ERROR, ... */
        return IMG_CORRUPT;
    }
}

static void
put_le32(unsigned char *p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        p[i] = (unsigned char)(v >> (8 * i));
}

/* Chunk c of the file fed to idec: its header, data in pieces, pad byte. *done once libwebp
 * has the whole image (the rest is not read). */
static enum img_result
feed_chunk(WebPIDecoder *idec, const struct img_in *in, const struct img_chunk *c,
           unsigned char *buf, bool *done)
{
    unsigned char head[8];
    for (int i = 0; i < 4; i++)
        head[i] = (unsigned char)(c->id >> (24 - 8 * i));
    put_le32(head + 4, c->data_len);
    VP8StatusCode st = WebPIAppend(idec, head, sizeof head);
    for (uint64_t at = 0; st == VP8_STATUS_SUSPENDED && at < c->data_len;) {
        size_t n = c->data_len - at < IMG_READER_BUF ? (size_t)(c->data_len - at) : IMG_READER_BUF;
        enum img_result r = img_in_read(in, c->data_off + at, buf, n);
        if (r != IMG_OK)
            return r;
        st = WebPIAppend(idec, buf, n);
        at += n;
    }
    static const uint8_t pad = 0;
    if (st == VP8_STATUS_SUSPENDED && (c->data_len & 1u))
        st = WebPIAppend(idec, &pad, 1);
    *done = st == VP8_STATUS_OK;
    return st == VP8_STATUS_SUSPENDED ? IMG_OK : webp_status(st);
}

/* The image chunks fed to libwebp's incremental decoder, which writes into px. */
static enum img_result
webp_feed(const struct img_in *in, const struct img_info *info, const struct webp_parts *parts,
          struct img_pixels *px)
{
    const bool alpha = parts->vp8x && parts->alph.data_off != 0 &&
                       parts->image.id == IMG_FOURCC('V', 'P', '8', ' ');
    const uint32_t w = info->width - 1, h = info->height - 1;
    uint64_t riff = 4u + 8u + parts->image.data_len + (parts->image.data_len & 1u);
    if (alpha)
        riff += 18u + 8u + parts->alph.data_len + (parts->alph.data_len & 1u);
    /* RIFF, then a VP8X chunk (10 bytes: the alpha flag, the canvas size less one) */
    unsigned char head[30] = "RIFF\0\0\0\0WEBPVP8X\x0a\0\0\0\x10";
    for (int i = 0; i < 3; i++) {
        head[24 + i] = (unsigned char)(w >> (8 * i));
        head[27 + i] = (unsigned char)(h >> (8 * i));
    }
    put_le32(head + 4, (uint32_t)riff);

    WebPDecoderConfig cfg;
    if (!WebPInitDecoderConfig(&cfg))
        return IMG_INVALID;
    size_t stride = (size_t)px->width * px->channels;
    cfg.output.colorspace = px->channels == 4 ? MODE_RGBA : MODE_RGB;
    cfg.output.is_external_memory = 1;
    cfg.output.u.RGBA.rgba = px->data;
    cfg.output.u.RGBA.stride = (int)stride;
    cfg.output.u.RGBA.size = stride * px->height;
    WebPIDecoder *idec = WebPIDecode(NULL, 0, &cfg);
    unsigned char *buf = malloc(IMG_READER_BUF);
    enum img_result r = IMG_NOMEM;
    bool done = false;
    if (idec == NULL || buf == NULL)
        goto out;
    VP8StatusCode st = WebPIAppend(idec, head, alpha ? sizeof head : 12);
    if (st != VP8_STATUS_SUSPENDED) {
        r = webp_status(st);
        goto out;
    }
    r = IMG_OK;
    if (alpha)
        r = feed_chunk(idec, in, &parts->alph, buf, &done);
    if (r == IMG_OK && !done)
        r = feed_chunk(idec, in, &parts->image, buf, &done);
    if (r == IMG_OK && !done)
        r = IMG_CORRUPT; /* the bitstream ended before the image */
out:
    if (idec != NULL)
        WebPIDelete(idec);
    WebPFreeDecBuffer(&cfg.output);
    free(buf);
    return r;
}

enum img_result
img_webp_decode(const struct img_in *in, const struct img_info *info, struct img_pixels *px)
{
    struct webp_parts parts = {0};
    enum img_result r = img_walk(in, IMG_FORMAT_WEBP, parts_visit, &parts);
    if (r != IMG_OK)
        return r;
    uint64_t pixels = (uint64_t)info->width * info->height;
    if (parts.image.data_off == 0 || parts.image.data_len > WEBP_MAX_BITSTREAM(pixels) ||
        parts.alph.data_len > WEBP_MAX_ALPH(pixels))
        return IMG_CORRUPT;

    px->width = info->width;
    px->height = info->height;
    px->channels = info->channels;
    if ((px->data = malloc((size_t)px->width * px->channels * px->height)) == NULL)
        return IMG_NOMEM;
    if ((r = webp_feed(in, info, &parts, px)) == IMG_OK && (info->colour & IMG_TAG_ICC))
        r = webp_take_icc(in, &parts, px);
    return r;
}

static int
webp_writer(const uint8_t *data, size_t size, const WebPPicture *pic)
{
    return img_write_all(*(const int *)pic->custom_ptr, data, size) == IMG_OK;
}

static int
webp_mem_writer(const uint8_t *data, size_t size, const WebPPicture *pic)
{
    struct img_membuf *b = pic->custom_ptr;
    if (size > b->cap - b->len) {
        size_t cap = b->cap ? b->cap : 64 * 1024;
        while (cap - b->len < size)
            cap *= 2;
        unsigned char *d = realloc(b->data, cap);
        if (d == NULL)
            return 0;
        b->data = d;
        b->cap = cap;
    }
    memcpy(b->data + b->len, data, size);
    b->len += size;
    return 1;
}

struct webp_job {
    WebPConfig cfg;
    WebPPicture pic;
    bool pic_alloc;
    int out_fd;
    struct img_membuf *mem; /* when not NULL, the file goes here instead of out_fd */
};

/* The row writer: rows are converted into the picture's ARGB as they come (grey as RGB,
 * missing alpha opaque); the file is encoded and written at finish. */
static enum img_result
webp_writer_open(struct img_writer *wr, const struct img_encode_opts *opts, int out_fd,
                 struct img_membuf *mem)
{
    struct webp_job *job = calloc(1, sizeof *job);
    if (job == NULL)
        return IMG_NOMEM;
    wr->job = job;
    job->out_fd = out_fd;
    job->mem = mem;
    if (!WebPConfigInit(&job->cfg) || !WebPPictureInit(&job->pic))
        return IMG_INVALID;
    job->cfg.quality = (float)(opts->quality != 0 ? opts->quality : 95);
    job->cfg.lossless = opts->lossless;
    if (opts->webp_method != 0)
        job->cfg.method = opts->webp_method;
    job->cfg.exact = 1; /* keep RGB under alpha 0: sheen RGB is not premultiplied */
    if (!WebPValidateConfig(&job->cfg) || wr->width > WEBP_MAX_DIMENSION ||
        wr->height > WEBP_MAX_DIMENSION)
        return IMG_INVALID;
    job->pic.width = (int)wr->width;
    job->pic.height = (int)wr->height;
    job->pic.use_argb = 1;
    if (!WebPPictureAlloc(&job->pic))
        return IMG_NOMEM;
    job->pic_alloc = true;
    return IMG_OK;
}

enum img_result
img_webp_writer_open(struct img_writer *wr, const struct img_encode_opts *opts, int out_fd)
{
    return webp_writer_open(wr, opts, out_fd, NULL);
}

enum img_result
img_webp_writer_put(struct img_writer *wr, const unsigned char *s)
{
    struct webp_job *job = wr->job;
    const unsigned ch = wr->channels;
    uint32_t *d = job->pic.argb + (size_t)wr->next * (size_t)job->pic.argb_stride;
    for (uint32_t x = 0; x < wr->width; x++, s += ch) {
        uint32_t r = s[0], g = ch >= 3 ? s[1] : s[0], b = ch >= 3 ? s[2] : s[0];
        uint32_t a = ch == 2 ? s[1] : ch == 4 ? s[3] : 255;
        d[x] = a << 24 | r << 16 | g << 8 | b;
    }
    return IMG_OK;
}

enum img_result
img_webp_writer_finish(struct img_writer *wr)
{
    struct webp_job *job = wr->job;
    if (job->mem != NULL) {
        job->pic.writer = webp_mem_writer;
        job->pic.custom_ptr = job->mem;
    } else {
        job->pic.writer = webp_writer;
        job->pic.custom_ptr = &job->out_fd;
    }
    if (WebPEncode(&job->cfg, &job->pic))
        return IMG_OK;
    switch (job->pic.error_code) {
    case VP8_ENC_ERROR_OUT_OF_MEMORY:
        return IMG_NOMEM;
    case VP8_ENC_ERROR_BAD_WRITE:
        return job->mem != NULL ? IMG_NOMEM : IMG_IO; /* in memory only realloc can fail */
    default:
        return IMG_INVALID;
    }
}

void
img_webp_writer_cleanup(struct img_writer *wr)
{
    struct webp_job *job = wr->job;
    if (job == NULL)
        return;
    if (job->pic_alloc)
        WebPPictureFree(&job->pic);
    free(job);
    wr->job = NULL;
}

enum img_result
img_webp_encode_mem(const struct img_pixels *px, const struct img_encode_opts *opts,
                    struct img_membuf *out)
{
    struct img_writer wr = {.format = IMG_FORMAT_WEBP,
                            .width = px->width,
                            .height = px->height,
                            .channels = px->channels};
    enum img_result r = webp_writer_open(&wr, opts, -1, out);
    const size_t stride = (size_t)px->width * px->channels;
    for (uint32_t y = 0; r == IMG_OK && y < px->height; y++, wr.next++)
        r = img_webp_writer_put(&wr, px->data + stride * y);
    if (r == IMG_OK)
        r = img_webp_writer_finish(&wr);
    img_webp_writer_cleanup(&wr);
    if (r != IMG_OK) {
        free(out->data);
        memset(out, 0, sizeof *out);
    }
    return r;
}
