/* Decode and encode entry points: probe, then the per-format code; see img_decode.h. */
#include "img_internal.h"

#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

enum img_result
img_decode_fd(int fd, const struct img_limits *limits, const struct img_decode_opts *opts,
              struct img_info *info, struct img_pixels *px)
{
    memset(px, 0, sizeof *px);
    struct img_limits lim = img_limits_resolve(limits);
    unsigned denom = opts != NULL && opts->scale_denom != 0 ? opts->scale_denom : 1;
    struct img_in in;
    enum img_result r = img_in_open(fd, &in);
    if (r != IMG_OK) {
        memset(info, 0, sizeof *info);
        return r;
    }
    if ((r = img_probe_in(&in, &lim, info)) != IMG_OK)
        return r;
    if (denom != 1 && denom != 2 && denom != 4 && denom != 8)
        return IMG_INVALID;
    switch (info->format) {
    case IMG_FORMAT_PNG:
        r = img_png_decode(&in, info, px);
        break;
    case IMG_FORMAT_JPEG:
        r = img_jpeg_decode(&in, info, &lim, denom, px);
        break;
    case IMG_FORMAT_WEBP:
        r = img_webp_decode(&in, info, px);
        break;
    case IMG_FORMAT_UNKNOWN:
        r = IMG_UNSUPPORTED;
        break;
    }
    if (r != IMG_OK)
        img_pixels_cleanup(px);
    return r;
}

enum img_result
img_decode_path(const char *path, const struct img_limits *limits,
                const struct img_decode_opts *opts, struct img_info *info, struct img_pixels *px)
{
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        memset(info, 0, sizeof *info);
        memset(px, 0, sizeof *px);
        return IMG_IO;
    }
    enum img_result r = img_decode_fd(fd, limits, opts, info, px);
    close(fd);
    return r;
}

void
img_pixels_cleanup(struct img_pixels *px)
{
    if (px == NULL)
        return;
    free(px->data);
    free(px->icc);
    memset(px, 0, sizeof *px);
}

unsigned
img_jpeg_scale_denom(uint32_t width, uint32_t height, uint32_t target_edge)
{
    uint64_t edge = width > height ? width : height;
    for (unsigned d = 8; d > 1; d /= 2)
        if ((edge + d - 1) / d >= 2 * (uint64_t)target_edge)
            return d;
    return 1;
}

static bool
encode_opts_valid(const struct img_encode_opts *opts, unsigned channels)
{
    if (opts == NULL || opts->quality < 0 || opts->quality > 100 || opts->png_level < 0 ||
        opts->png_level > 9 || opts->webp_method < 0 || opts->webp_method > 6)
        return false;
    switch (opts->format) {
    case IMG_FORMAT_PNG:
    case IMG_FORMAT_WEBP:
        return channels >= 1 && channels <= 4;
    case IMG_FORMAT_JPEG:
        return channels == 1 || channels == 3;
    case IMG_FORMAT_UNKNOWN:
        break;
    }
    return false;
}

enum img_result
img_writer_open(struct img_writer *wr, const struct img_encode_opts *opts, uint32_t width,
                uint32_t height, unsigned channels, int out_fd)
{
    memset(wr, 0, sizeof *wr);
    if (!encode_opts_valid(opts, channels) || width == 0 || height == 0)
        return IMG_INVALID;
    wr->format = opts->format;
    wr->width = width;
    wr->height = height;
    wr->channels = channels;
    switch (opts->format) {
    case IMG_FORMAT_JPEG:
        return img_jpeg_writer_open(wr, opts, out_fd);
    case IMG_FORMAT_PNG:
        return img_png_writer_open(wr, opts, out_fd);
    case IMG_FORMAT_WEBP:
        return img_webp_writer_open(wr, opts, out_fd);
    case IMG_FORMAT_UNKNOWN:
        break;
    }
    return IMG_INVALID;
}

enum img_result
img_writer_put(struct img_writer *wr, const unsigned char *row)
{
    if (wr->job == NULL || wr->next >= wr->height)
        return IMG_INVALID;
    enum img_result r = IMG_INVALID;
    switch (wr->format) {
    case IMG_FORMAT_JPEG:
        r = img_jpeg_writer_put(wr, row);
        break;
    case IMG_FORMAT_PNG:
        r = img_png_writer_put(wr, row);
        break;
    case IMG_FORMAT_WEBP:
        r = img_webp_writer_put(wr, row);
        break;
    case IMG_FORMAT_UNKNOWN:
        break;
    }
    if (r == IMG_OK)
        wr->next++;
    return r;
}

enum img_result
img_writer_finish(struct img_writer *wr)
{
    if (wr->job == NULL || wr->next != wr->height)
        return IMG_INVALID;
    switch (wr->format) {
    case IMG_FORMAT_JPEG:
        return img_jpeg_writer_finish(wr);
    case IMG_FORMAT_PNG:
        return img_png_writer_finish(wr);
    case IMG_FORMAT_WEBP:
        return img_webp_writer_finish(wr);
    case IMG_FORMAT_UNKNOWN:
        break;
    }
    return IMG_INVALID;
}

void
img_writer_cleanup(struct img_writer *wr)
{
    switch (wr->format) {
    case IMG_FORMAT_JPEG:
        img_jpeg_writer_cleanup(wr);
        break;
    case IMG_FORMAT_PNG:
        img_png_writer_cleanup(wr);
        break;
    case IMG_FORMAT_WEBP:
        img_webp_writer_cleanup(wr);
        break;
    case IMG_FORMAT_UNKNOWN:
        break;
    }
    wr->job = NULL;
}

enum img_result
img_encode(const struct img_pixels *px, const struct img_encode_opts *opts, int out_fd)
{
    if (px == NULL || px->data == NULL)
        return IMG_INVALID;
    struct img_writer wr;
    enum img_result r = img_writer_open(&wr, opts, px->width, px->height, px->channels, out_fd);
    const size_t stride = (size_t)px->width * px->channels;
    for (uint32_t y = 0; r == IMG_OK && y < px->height; y++)
        r = img_writer_put(&wr, px->data + stride * y);
    if (r == IMG_OK)
        r = img_writer_finish(&wr);
    img_writer_cleanup(&wr);
    return r;
}

enum img_result
img_rows_open(int fd, const struct img_limits *limits, const struct img_decode_opts *opts,
              struct img_info *info, struct img_rows *rows)
{
    memset(rows, 0, sizeof *rows);
    struct img_limits lim = img_limits_resolve(limits);
    unsigned denom = opts != NULL && opts->scale_denom != 0 ? opts->scale_denom : 1;
    enum img_result r = img_in_open(fd, &rows->in);
    if (r != IMG_OK) {
        memset(info, 0, sizeof *info);
        return r;
    }
    if ((r = img_probe_in(&rows->in, &lim, info)) != IMG_OK)
        return r;
    if (denom != 1 && denom != 2 && denom != 4 && denom != 8)
        return IMG_INVALID;
    bool want_icc = opts != NULL && opts->icc;
    rows->format = info->format;
    switch (info->format) {
    case IMG_FORMAT_JPEG:
        return img_jpeg_rows_open(rows, info, &lim, denom, want_icc);
    case IMG_FORMAT_PNG:
        if (!info->interlaced)
            return img_png_rows_open(rows, info, want_icc);
        r = img_png_decode(&rows->in, info, &rows->whole);
        break;
    case IMG_FORMAT_WEBP:
        r = img_webp_decode(&rows->in, info, &rows->whole);
        break;
    case IMG_FORMAT_UNKNOWN:
        return IMG_UNSUPPORTED;
    }
    if (r != IMG_OK)
        return r;
    rows->width = rows->whole.width;
    rows->height = rows->whole.height;
    rows->channels = rows->whole.channels;
    return IMG_OK;
}

enum img_result
img_rows_next(struct img_rows *rows, const unsigned char **row)
{
    if (rows->next >= rows->height)
        return IMG_INVALID;
    enum img_result r;
    if (rows->whole.data != NULL) {
        *row = rows->whole.data + (size_t)rows->next * rows->width * rows->channels;
        r = IMG_OK;
    } else if (rows->job == NULL) {
        r = IMG_INVALID;
    } else {
        r = rows->format == IMG_FORMAT_JPEG ? img_jpeg_rows_next(rows, row)
                                            : img_png_rows_next(rows, row);
    }
    if (r == IMG_OK)
        rows->next++;
    return r;
}

enum img_result
img_rows_finish(struct img_rows *rows)
{
    if (rows->next != rows->height)
        return IMG_INVALID;
    if (rows->whole.data != NULL)
        return IMG_OK; /* decoded and checked whole */
    if (rows->job == NULL)
        return IMG_INVALID;
    return rows->format == IMG_FORMAT_JPEG ? img_jpeg_rows_finish(rows) : img_png_rows_finish(rows);
}

void
img_rows_cleanup(struct img_rows *rows)
{
    if (rows->format == IMG_FORMAT_JPEG)
        img_jpeg_rows_cleanup(rows);
    else if (rows->format == IMG_FORMAT_PNG)
        img_png_rows_cleanup(rows);
    img_pixels_cleanup(&rows->whole);
}
