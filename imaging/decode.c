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

enum img_result
img_encode(const struct img_pixels *px, const struct img_encode_opts *opts, int out_fd)
{
    if (px == NULL || opts == NULL || px->data == NULL || px->width == 0 || px->height == 0 ||
        px->channels < 1 || px->channels > 4 || opts->quality < 0 || opts->quality > 100)
        return IMG_INVALID;
    switch (opts->format) {
    case IMG_FORMAT_PNG:
        return img_png_encode(px, out_fd);
    case IMG_FORMAT_JPEG:
        if (px->channels != 1 && px->channels != 3)
            return IMG_INVALID;
        return img_jpeg_encode(px, opts, out_fd);
    case IMG_FORMAT_WEBP:
        return img_webp_encode(px, opts, out_fd);
    case IMG_FORMAT_UNKNOWN:
        break;
    }
    return IMG_INVALID;
}
