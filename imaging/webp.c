/*
 * WebP decode and encode with libwebp. The RIFF payload is read into memory whole (libwebp
 * decodes from memory; bounded so that a small image cannot make us read a huge file) and
 * decoded straight into our own pixel buffer; the ICCP chunk is found with the walker.
 */
#include "img_internal.h"

#include <stdlib.h>
#include <string.h>

#include <webp/decode.h>
#include <webp/encode.h>

/* More than this is not plausible for the pixel count (lossless worst case is ~4 per pixel). */
#define WEBP_MAX_BYTES(pixels) (8u * (uint64_t)(pixels) + 32u * 1024u * 1024u)

static enum img_result
iccp_visit(void *ctx, const struct img_chunk *c, bool *stop)
{
    if (c->id == IMG_FOURCC('I', 'C', 'C', 'P')) {
        *(struct img_chunk *)ctx = *c;
        *stop = true;
    }
    return IMG_OK;
}

static enum img_result
webp_take_icc(const struct img_in *in, struct img_pixels *px)
{
    struct img_chunk c = {0};
    enum img_result r = img_walk(in, IMG_FORMAT_WEBP, iccp_visit, &c);
    if (r != IMG_OK || c.data_len == 0)
        return r;
    if ((px->icc = malloc(c.data_len)) == NULL)
        return IMG_NOMEM;
    px->icc_len = c.data_len;
    return img_in_read(in, c.data_off, px->icc, c.data_len);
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

enum img_result
img_webp_decode(const struct img_in *in, const struct img_info *info, struct img_pixels *px)
{
    unsigned char riff[8];
    enum img_result r = img_in_read(in, 0, riff, sizeof riff);
    if (r != IMG_OK)
        return r;
    uint64_t len = 8u + (uint64_t)img_le32(riff + 4);
    if (len > WEBP_MAX_BYTES((uint64_t)info->width * info->height))
        return IMG_TOO_LARGE;
    if (len > in->size)
        return IMG_CORRUPT;
    unsigned char *file = malloc(len);
    if (file == NULL)
        return IMG_NOMEM;
    WebPDecoderConfig cfg;
    if ((r = img_in_read(in, 0, file, len)) != IMG_OK)
        goto out;
    r = IMG_INVALID;
    if (!WebPInitDecoderConfig(&cfg))
        goto out;
    if ((r = webp_status(WebPGetFeatures(file, len, &cfg.input))) != IMG_OK)
        goto out;
    r = IMG_ANIMATED;
    if (cfg.input.has_animation)
        goto out;
    r = IMG_CORRUPT;
    if ((uint32_t)cfg.input.width != info->width || (uint32_t)cfg.input.height != info->height)
        goto out;

    px->width = info->width;
    px->height = info->height;
    px->channels = info->channels;
    size_t stride = (size_t)px->width * px->channels;
    r = IMG_NOMEM;
    if ((px->data = malloc(stride * px->height)) == NULL)
        goto out;
    cfg.output.colorspace = px->channels == 4 ? MODE_RGBA : MODE_RGB;
    cfg.output.is_external_memory = 1;
    cfg.output.u.RGBA.rgba = px->data;
    cfg.output.u.RGBA.stride = (int)stride;
    cfg.output.u.RGBA.size = stride * px->height;
    r = webp_status(WebPDecode(file, len, &cfg));
    WebPFreeDecBuffer(&cfg.output);
    if (r == IMG_OK && (info->colour & IMG_TAG_ICC))
        r = webp_take_icc(in, px);
out:
    free(file);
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
