/* The derivative pipeline: decode with DCT pre-shrink, channel layout, resample, encode; see
 * img_derive.h. */
#include "img_derive.h"

#include "img_encode.h"
#include "img_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <jpeglib.h>
#include <png.h>
#include <webp/encode.h>
#include <zlib.h>

uint32_t
img_derive_edge(enum img_res res, uint32_t std_edge)
{
    if (std_edge == 0)
        std_edge = IMG_DERIVE_STD_EDGE;
    switch (res) {
    case IMG_RES_LOW:
        return IMG_DERIVE_LOW_EDGE;
    case IMG_RES_STD:
        return std_edge;
    case IMG_RES_HIGH:
        return 2 * std_edge;
    }
    return std_edge;
}

static bool
map_is_grey(enum img_map map)
{
    return map == IMG_MAP_ROUGHNESS || map == IMG_MAP_METALNESS || map == IMG_MAP_ALPHA ||
           map == IMG_MAP_ROUGHNESS_DELTA;
}

static bool
opts_valid(enum img_map map, const struct img_derive_opts *o)
{
    return o != NULL && img_map_name(map) != NULL &&
           (o->format == IMG_FORMAT_JPEG || o->format == IMG_FORMAT_PNG ||
            o->format == IMG_FORMAT_WEBP) &&
           o->quality >= 0 && o->quality <= 100 && o->png_level >= 0 && o->png_level <= 9 &&
           o->webp_method >= 0 && o->webp_method <= 6;
}

static struct img_encode_opts encode_opts(enum img_map map, const struct img_derive_opts *o);

/* One run of the pipeline: rows from the decoder, converted to the map's layout, through the
 * resampler, to the writer (when wr is not NULL) or into *px. */
struct run {
    struct img_rows rows;
    struct img_resampler *rs;
    struct img_writer *wr;
    unsigned char *scratch; /* a source row in the converted layout */
};

static enum img_result
emit_to_writer(void *ctx, uint32_t y, const unsigned char *row)
{
    return img_writer_put(ctx, row);
}

static enum img_result
derive_run(int in_fd, enum img_map map, uint32_t target_edge, const struct img_derive_opts *opts,
           int out_fd, struct img_pixels *px, struct img_derive_out *out)
{
    memset(px, 0, sizeof *px);
    memset(out, 0, sizeof *out);
    if (!opts_valid(map, opts))
        return IMG_INVALID;

    /* The probe says how large the file is before anything is decoded: the DCT scale and the
     * output size both come from the stored size, so pre-shrinking does not change the size. */
    struct img_info *info = &out->source;
    enum img_result r = img_probe_fd(in_fd, opts->limits, info);
    if (r != IMG_OK)
        return r;
    if (opts->format == IMG_FORMAT_JPEG && map == IMG_MAP_SHEEN &&
        (info->channels == 2 || info->channels == 4))
        return IMG_UNSUPPORTED; /* sheen roughness lives in alpha: JPEG would lose it */
    uint32_t w, h;
    img_resample_size(info->width, info->height, target_edge, &w, &h);
    struct img_decode_opts dopts = {.scale_denom = 1};
    if (info->format == IMG_FORMAT_JPEG && !opts->exact && target_edge != 0)
        dopts.scale_denom = img_jpeg_scale_denom(info->width, info->height, target_edge);
    out->scale_denom = dopts.scale_denom;

    struct run run = {0};
    struct img_writer writer = {0};
    if ((r = img_rows_open(in_fd, opts->limits, &dopts, info, &run.rows)) != IMG_OK)
        goto out;
    /* Only JPEG honours the scale, and it rounds up: the decoded rows are never smaller than
     * the target unless the file lied in its header. */
    if (run.rows.width < w || run.rows.height < h) {
        r = IMG_CORRUPT;
        goto out;
    }
    const unsigned in_ch = run.rows.channels;
    unsigned ch = in_ch;
    bool grey = map_is_grey(map) && ch >= 3;
    if (grey)
        ch -= 2;
    bool drop_alpha = opts->format == IMG_FORMAT_JPEG && (ch == 2 || ch == 4);
    if (drop_alpha)
        ch -= 1;
    if ((r = img_resampler_new(run.rows.width, run.rows.height, ch, map, w, h, &run.rs)) != IMG_OK)
        goto out;
    if (ch != in_ch && (run.scratch = malloc((size_t)run.rows.width * in_ch)) == NULL) {
        r = IMG_NOMEM;
        goto out;
    }
    if (out_fd >= 0) {
        struct img_encode_opts e = encode_opts(map, opts);
        if ((r = img_writer_open(&writer, &e, w, h, ch, out_fd)) != IMG_OK)
            goto out;
        run.wr = &writer;
        img_resampler_set_emit(run.rs, emit_to_writer, &writer);
    }

    for (uint32_t y = 0; y < run.rows.height; y++) {
        const unsigned char *row;
        if ((r = img_rows_next(&run.rows, &row)) != IMG_OK)
            goto out;
        if (run.scratch != NULL) {
            struct img_pixels line = {
                .data = run.scratch, .width = run.rows.width, .height = 1, .channels = in_ch};
            memcpy(run.scratch, row, (size_t)run.rows.width * in_ch);
            if (grey)
                img_pixels_to_grey(&line);
            if (drop_alpha)
                img_pixels_drop_alpha(&line);
            row = run.scratch;
        }
        if ((r = img_resampler_push(run.rs, row)) != IMG_OK)
            goto out;
    }
    if ((r = img_rows_finish(&run.rows)) != IMG_OK ||
        (r = img_resampler_finish(run.rs, px)) != IMG_OK)
        goto out;
    if (run.wr != NULL && (r = img_writer_finish(run.wr)) != IMG_OK)
        goto out;
    out->width = w;
    out->height = h;
    out->channels = ch;
out:
    img_writer_cleanup(&writer);
    img_resampler_free(&run.rs);
    free(run.scratch);
    img_rows_cleanup(&run.rows);
    if (r != IMG_OK)
        img_pixels_cleanup(px);
    return r;
}

enum img_result
img_derive_pixels(int in_fd, enum img_map map, uint32_t target_edge,
                  const struct img_derive_opts *opts, struct img_pixels *px,
                  struct img_derive_out *out)
{
    return derive_run(in_fd, map, target_edge, opts, -1, px, out);
}

/* Order-0 entropy, in bits, of one histogram of n samples. */
static double
entropy_bits(const uint32_t hist[256], size_t n)
{
    double bits = 0.0;
    for (unsigned i = 0; i < 256; i++)
        if (hist[i] != 0)
            bits -= hist[i] * log2((double)hist[i] / (double)n);
    return bits;
}

/* A cheap estimate of the lossless WebP size of px: per channel, the entropy of the residuals
 * of the best of the left, top and gradient predictors (VP8L predicts per block and adds
 * backward references, so it usually does at least this well on natural data). */
static uint64_t
lossless_estimate(const struct img_pixels *px)
{
    const unsigned ch = px->channels;
    const size_t stride = (size_t)px->width * ch, n = (size_t)px->width * px->height;
    uint32_t(*hist)[3][256] = calloc(ch, sizeof *hist);
    if (hist == NULL)
        return UINT64_MAX;
    for (uint32_t y = 0; y < px->height; y++) {
        const unsigned char *row = px->data + stride * y;
        const unsigned char *up = y > 0 ? row - stride : NULL;
        for (uint32_t x = 0; x < px->width; x++)
            for (unsigned c = 0; c < ch; c++) {
                int v = row[(size_t)x * ch + c];
                int l = x > 0 ? row[(size_t)(x - 1) * ch + c] : up != NULL ? up[c] : 0;
                int t = up != NULL ? up[(size_t)x * ch + c] : l;
                int tl = up != NULL && x > 0 ? up[(size_t)(x - 1) * ch + c] : t;
                int g = l + t - tl;
                g = g < 0 ? 0 : g > 255 ? 255 : g;
                hist[c][0][(v - l) & 255]++;
                hist[c][1][(v - t) & 255]++;
                hist[c][2][(v - g) & 255]++;
            }
    }
    double bits = 0.0;
    for (unsigned c = 0; c < ch; c++) {
        double best = HUGE_VAL;
        for (unsigned p = 0; p < 3; p++) {
            double b = entropy_bits(hist[c][p], n);
            if (b < best)
                best = b;
        }
        bits += best;
    }
    free(hist);
    return (uint64_t)(bits / 8.0) + 64;
}

static struct img_encode_opts
encode_opts(enum img_map map, const struct img_derive_opts *o)
{
    struct img_encode_opts e = {
        .format = o->format,
        .quality = o->quality != 0 ? o->quality : IMG_DERIVE_QUALITY,
        .no_subsampling = map == IMG_MAP_NORMALS,
        .standard_huffman = true, /* one streaming pass; see img_derive.h */
        .png_level = o->png_level != 0 ? o->png_level : IMG_DERIVE_PNG_LEVEL,
        .webp_method = o->webp_method != 0 ? o->webp_method : IMG_DERIVE_WEBP_METHOD,
    };
    return e;
}

/* WebP of a grey map: lossy, or lossless when smaller (see img_derive.h). */
static enum img_result
write_webp_grey(const struct img_pixels *px, const struct img_encode_opts *e, int out_fd,
                struct img_derive_out *out)
{
    struct img_membuf lossy = {0}, lossless = {0};
    enum img_result r = img_webp_encode_mem(px, e, &lossy);
    if (r != IMG_OK)
        return r;
    const struct img_membuf *pick = &lossy;
    if (lossless_estimate(px) < lossy.len / 4 * 5) {
        struct img_encode_opts l = *e;
        l.lossless = true;
        l.quality = IMG_DERIVE_WEBP_LOSSLESS_EFFORT;
        if ((r = img_webp_encode_mem(px, &l, &lossless)) != IMG_OK)
            goto out;
        if (lossless.len < lossy.len)
            pick = &lossless;
    }
    out->lossless = pick == &lossless;
    r = img_write_all(out_fd, pick->data, pick->len);
out:
    free(lossy.data);
    free(lossless.data);
    return r;
}

enum img_result
img_derive_fd(int in_fd, enum img_map map, uint32_t target_edge, const struct img_derive_opts *opts,
              int out_fd, struct img_derive_out *out)
{
    if (out_fd < 0) {
        memset(out, 0, sizeof *out);
        return IMG_INVALID;
    }
    struct img_pixels px;
    enum img_result r;
    off_t before = lseek(out_fd, 0, SEEK_CUR);
    if (opts != NULL && opts->format == IMG_FORMAT_WEBP && map_is_grey(map)) {
        /* The lossless choice needs the whole derivative (small: one channel). */
        if ((r = derive_run(in_fd, map, target_edge, opts, -1, &px, out)) != IMG_OK)
            return r;
        struct img_encode_opts e = encode_opts(map, opts);
        r = write_webp_grey(&px, &e, out_fd, out);
        img_pixels_cleanup(&px);
    } else {
        /* Everything else streams: decoder rows to resampler to encoder. */
        r = derive_run(in_fd, map, target_edge, opts, out_fd, &px, out);
    }
    if (r != IMG_OK)
        return r;
    if (opts->format == IMG_FORMAT_WEBP && out->channels < 3)
        out->channels += 2; /* grey written as RGB */
    off_t after = lseek(out_fd, 0, SEEK_CUR);
    out->bytes = before >= 0 && after >= before ? (uint64_t)(after - before) : 0;
    return IMG_OK;
}

int
img_derive_settings(enum img_map map, const struct img_derive_opts *opts, char *buf, size_t len)
{
    if (!opts_valid(map, opts))
        return -1;
    struct img_encode_opts e = encode_opts(map, opts);
    const char *exact = opts->exact ? " exact" : "";
    switch (opts->format) {
    case IMG_FORMAT_JPEG:
        return snprintf(buf, len, "jpeg q%d %s%s", e.quality, e.no_subsampling ? "444" : "420",
                        exact);
    case IMG_FORMAT_PNG:
        return snprintf(buf, len, "png z%d%s", e.png_level, exact);
    case IMG_FORMAT_WEBP:
        return snprintf(buf, len, "webp q%d m%d%s%s", e.quality, e.webp_method,
                        map_is_grey(map) ? " ll-auto" : "", exact);
    case IMG_FORMAT_UNKNOWN:
        break;
    }
    return -1;
}

int
img_derive_pipeline_id(char *buf, size_t len)
{
    /* libjpeg-turbo 2.1 reports no version at run time; the one built against is used. */
    unsigned jt = LIBJPEG_TURBO_VERSION_NUMBER;
    int wv = WebPGetEncoderVersion();
    return snprintf(buf, len, "derive/%d jpeg-turbo/%u.%u.%u png/%s zlib/%s webp/%d.%d.%d",
                    IMG_DERIVE_PIPELINE_VERSION, jt / 1000000, jt / 1000 % 1000, jt % 1000,
                    png_get_libpng_ver(NULL), zlibVersion(), wv >> 16, (wv >> 8) & 255, wv & 255);
}
