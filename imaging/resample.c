/*
 * Map-aware Lanczos-3 downscaling; see img_resample.h.
 *
 * Layout of the work: every source row is decoded once (bytes to float through a per-channel
 * table: sRGB EOTF or value/255) and filtered horizontally into a ring of as many out_w-wide
 * rows as the vertical filter spans; for each output row, the vertical pass combines the
 * ring's rows, and the result is encoded back to bytes (sRGB inverse, plain rounding, or
 * renormalised normals). RGB and RGBA pixels are kept as 4 floats (RGB padded with a zero), so
 * one tap of the horizontal filter is one 4-wide multiply-add; grey rows are filtered as dot
 * products of 4 taps at a time. Horizontal first keeps the ring small (13 rows of 2048 RGB
 * pixels are 416 KiB for 4096 -> 2048, where source-wide rows would be twice that and fall
 * out of L2: measured 146 ms against 80 ms for that case).
 */
#include "img_resample.h"

#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

/* Four floats in one SSE/NEON register; loads from float arrays go through memcpy, so no
 * alignment or aliasing assumption is made. */
typedef float v4f __attribute__((vector_size(16)));

static inline v4f
v4f_load(const float *p)
{
    v4f v;
    memcpy(&v, p, sizeof v);
    return v;
}

static inline void
v4f_store(float *p, v4f v)
{
    memcpy(p, &v, sizeof v);
}

static inline v4f
v4f_splat(float f)
{
    return (v4f){f, f, f, f};
}

#define LANCZOS_A 3.0
#define SRGB_BUCKETS 4096

/* The weights of one axis: output i reads taps inputs from start[i] with weights w[i * taps]. */
struct axis {
    uint32_t n_in;
    uint32_t n_out;
    unsigned taps;
    uint32_t *start;
    float *w;
};

static double
lanczos3(double x)
{
    if (x == 0.0)
        return 1.0;
    if (x <= -LANCZOS_A || x >= LANCZOS_A)
        return 0.0;
    double px = M_PI * x;
    return LANCZOS_A * sin(px) * sin(px / LANCZOS_A) / (px * px);
}

static void
axis_cleanup(struct axis *a)
{
    free(a->start);
    free(a->w);
    memset(a, 0, sizeof *a);
}

/* The input range [*lo, *hi] (clamped to the image) that output i of the axis reads. */
static void
axis_span(uint32_t n_in, double scale, double support, uint32_t i, long *lo, long *hi,
          double *centre)
{
    double c = ((double)i + 0.5) * scale - 0.5;
    long l = (long)floor(c - support) + 1;
    long h = (long)ceil(c + support) - 1;
    *lo = l < 0 ? 0 : l >= (long)n_in ? (long)n_in - 1 : l;
    *hi = h < 0 ? 0 : h >= (long)n_in ? (long)n_in - 1 : h;
    *centre = c;
}

/*
 * Precomputes the weights for n_in -> n_out samples (n_out <= n_in). The filter is stretched
 * by the scale factor (support 3 * scale), taps outside the image are added to the edge sample
 * (clamping), and each output's weights are normalised to sum to 1. taps is the widest window,
 * rounded up to a multiple of align; a window is moved left to end at n_in where it can, else
 * it runs past the end (the caller pads its rows with zeros: the weights there are 0).
 */
static enum img_result
axis_init(struct axis *a, uint32_t n_in, uint32_t n_out, unsigned align)
{
    memset(a, 0, sizeof *a);
    a->n_in = n_in;
    a->n_out = n_out;
    double scale = (double)n_in / n_out;
    double fscale = scale > 1.0 ? scale : 1.0;
    double support = LANCZOS_A * fscale;
    unsigned taps = 1;
    long lo, hi;
    double c;
    for (uint32_t i = 0; i < n_out; i++) {
        axis_span(n_in, scale, support, i, &lo, &hi, &c);
        if ((unsigned)(hi - lo + 1) > taps)
            taps = (unsigned)(hi - lo + 1);
    }
    taps = (taps + align - 1) / align * align;
    a->taps = taps;
    double *acc = malloc(taps * sizeof *acc);
    a->start = malloc((size_t)n_out * sizeof *a->start);
    a->w = calloc((size_t)n_out * taps, sizeof *a->w);
    if (acc == NULL || a->start == NULL || a->w == NULL) {
        free(acc);
        axis_cleanup(a);
        return IMG_NOMEM;
    }
    for (uint32_t i = 0; i < n_out; i++) {
        axis_span(n_in, scale, support, i, &lo, &hi, &c);
        long start = lo;
        if (start + (long)taps > (long)n_in)
            start = (long)n_in >= (long)taps ? (long)n_in - (long)taps : 0;
        for (unsigned k = 0; k < taps; k++)
            acc[k] = 0.0;
        double sum = 0.0;
        long first = (long)floor(c - support) + 1, last = (long)ceil(c + support) - 1;
        if (scale == 1.0) /* identity: one tap, no rounding noise from sin(pi * k) */
            first = last = (long)i;
        for (long j = first; j <= last; j++) {
            double wj = scale == 1.0 ? 1.0 : lanczos3(((double)j - c) / fscale);
            long idx = j < 0 ? 0 : j >= (long)n_in ? (long)n_in - 1 : j;
            acc[idx - start] += wj;
            sum += wj;
        }
        a->start[i] = (uint32_t)start;
        for (unsigned k = 0; k < taps; k++)
            a->w[(size_t)i * taps + k] = (float)(acc[k] / sum);
    }
    free(acc);
    return IMG_OK;
}

/* How the bytes of one channel are decoded to floats and encoded back. */
enum transfer {
    TF_PLAIN,  /* value / 255 */
    TF_SRGB,   /* sRGB EOTF to linear light */
    TF_NORMAL, /* value / 255 in, the vector renormalised out (channels 0 to 2 together) */
};

struct tables {
    enum transfer tf[4];
    float dec[4][256];
    float srgb_threshold[256];             /* linear value where code k rounds up to k + 1 */
    unsigned char srgb_base[SRGB_BUCKETS]; /* codes below the bucket's lower bound */
};

static double
srgb_eotf(double v)
{
    return v <= 0.04045 ? v / 12.92 : pow((v + 0.055) / 1.055, 2.4);
}

static void
tables_init(struct tables *t, enum img_map map, unsigned channels)
{
    bool has_alpha = channels == 2 || channels == 4;
    unsigned colour = has_alpha ? channels - 1 : channels;
    for (unsigned c = 0; c < 4; c++) {
        enum transfer tf = TF_PLAIN;
        if (c < colour && (map == IMG_MAP_DIFFUSE || map == IMG_MAP_SHEEN))
            tf = TF_SRGB;
        else if (c < 3 && colour == 3 && map == IMG_MAP_NORMALS)
            tf = TF_NORMAL;
        t->tf[c] = tf;
        for (unsigned v = 0; v < 256; v++)
            t->dec[c][v] = (float)(tf == TF_SRGB ? srgb_eotf(v / 255.0) : v / 255.0);
    }
    for (unsigned k = 0; k < 255; k++)
        t->srgb_threshold[k] = (float)srgb_eotf((k + 0.5) / 255.0);
    t->srgb_threshold[255] = 2.0f;
    /* The sRGB curve rises by at most 12.92 * 255 / 4096 < 1 code per bucket, so one
     * comparison after the bucket's base finds the correctly rounded code. */
    unsigned code = 0;
    for (unsigned b = 0; b < SRGB_BUCKETS; b++) {
        float lower = (float)b / SRGB_BUCKETS;
        while (code < 255 && t->srgb_threshold[code] <= lower)
            code++;
        t->srgb_base[b] = (unsigned char)code;
    }
}

/* A filtered normal shorter than 1/64 (two 8-bit steps) has no direction worth keeping: where
 * opposite normals cancel, the surface is flat at this scale. */
#define NORMAL_MIN_LEN2 (1.0f / 4096.0f)

/* Filtered bytes/255 of a normal map's R, G, B to the encoded unit vector. */
static inline void
encode_normal(const float *f, unsigned char *d)
{
    float x = 2.0f * f[0] - 1.0f, y = 2.0f * f[1] - 1.0f, z = 2.0f * f[2] - 1.0f;
    float len2 = x * x + y * y + z * z;
    if (!(len2 > NORMAL_MIN_LEN2)) {
        x = y = 0.0f;
        z = 1.0f;
    } else {
        float inv = 1.0f / sqrtf(len2);
        x *= inv;
        y *= inv;
        z *= inv;
    }
    float v[3] = {x, y, z};
    for (int c = 0; c < 3; c++) {
        float e = (v[c] + 1.0f) * 127.5f + 0.5f;
        d[c] = (unsigned char)(e <= 0.0f ? 0 : e >= 255.0f ? 255 : (int)e);
    }
}

/* One source row of bytes into floats, stride floats per pixel (padding channels zero). */
static void
decode_row(const struct tables *t, const unsigned char *s, uint32_t width, unsigned ch,
           unsigned stride, float *d)
{
    switch (ch) {
    case 1:
        for (uint32_t x = 0; x < width; x++)
            d[x] = t->dec[0][s[x]];
        break;
    case 2:
        for (uint32_t x = 0; x < width; x++) {
            d[2 * x] = t->dec[0][s[2 * x]];
            d[2 * x + 1] = t->dec[1][s[2 * x + 1]];
        }
        break;
    case 3:
        for (uint32_t x = 0; x < width; x++, s += 3, d += stride) {
            d[0] = t->dec[0][s[0]];
            d[1] = t->dec[1][s[1]];
            d[2] = t->dec[2][s[2]];
            d[3] = 0.0f;
        }
        break;
    default:
        for (uint32_t x = 0; x < width; x++, s += 4, d += stride) {
            d[0] = t->dec[0][s[0]];
            d[1] = t->dec[1][s[1]];
            d[2] = t->dec[2][s[2]];
            d[3] = t->dec[3][s[3]];
        }
        break;
    }
}

/* acc[0..n) = sum over k < taps of w[k] * rows[k][0..n); n is a multiple of 4. */
static void
vertical_pass(float *restrict acc, const float *const *rows, const float *w, unsigned taps,
              size_t n)
{
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        v4f a0 = v4f_splat(0.0f), a1 = v4f_splat(0.0f);
        for (unsigned k = 0; k < taps; k++) {
            v4f wk = v4f_splat(w[k]);
            a0 += wk * v4f_load(rows[k] + i);
            a1 += wk * v4f_load(rows[k] + i + 4);
        }
        v4f_store(acc + i, a0);
        v4f_store(acc + i + 4, a1);
    }
    for (; i < n; i += 4) {
        v4f a0 = v4f_splat(0.0f);
        for (unsigned k = 0; k < taps; k++)
            a0 += v4f_splat(w[k]) * v4f_load(rows[k] + i);
        v4f_store(acc + i, a0);
    }
}

/* Horizontal pass over one row of 4-float pixels. */
static void
horizontal_pass4(float *restrict out, const float *in, const struct axis *ax)
{
    const unsigned taps = ax->taps;
    for (uint32_t x = 0; x < ax->n_out; x++) {
        const float *s = in + (size_t)ax->start[x] * 4;
        const float *w = ax->w + (size_t)x * taps;
        v4f a0 = v4f_splat(0.0f), a1 = v4f_splat(0.0f);
        unsigned k = 0;
        for (; k + 2 <= taps; k += 2) {
            a0 += v4f_splat(w[k]) * v4f_load(s + 4 * k);
            a1 += v4f_splat(w[k + 1]) * v4f_load(s + 4 * k + 4);
        }
        if (k < taps)
            a0 += v4f_splat(w[k]) * v4f_load(s + 4 * k);
        v4f_store(out + 4 * (size_t)x, a0 + a1);
    }
}

/* Horizontal pass over one grey row: taps is a multiple of 4, the row padded past its end. */
static void
horizontal_pass1(float *restrict out, const float *in, const struct axis *ax)
{
    const unsigned taps = ax->taps;
    for (uint32_t x = 0; x < ax->n_out; x++) {
        const float *s = in + ax->start[x];
        const float *w = ax->w + (size_t)x * taps;
        v4f a = v4f_splat(0.0f);
        for (unsigned k = 0; k < taps; k += 4)
            a += v4f_load(w + k) * v4f_load(s + k);
        out[x] = (a[0] + a[2]) + (a[1] + a[3]);
    }
}

/* Horizontal pass over one grey+alpha row (rare: scalar). */
static void
horizontal_pass2(float *restrict out, const float *in, const struct axis *ax)
{
    const unsigned taps = ax->taps;
    for (uint32_t x = 0; x < ax->n_out; x++) {
        const float *s = in + (size_t)ax->start[x] * 2;
        const float *w = ax->w + (size_t)x * taps;
        float a0 = 0.0f, a1 = 0.0f;
        for (unsigned k = 0; k < taps; k++) {
            a0 += w[k] * s[2 * k];
            a1 += w[k] * s[2 * k + 1];
        }
        out[2 * x] = a0;
        out[2 * x + 1] = a1;
    }
}

/* sRGB encode (linear float to code) without branches: clamped, one table look-up, one
 * comparison (srgb_threshold[255] is past 1, so code 255 never moves on). */
static inline unsigned char
encode_srgb(const struct tables *t, float v)
{
    v = v > 0.0f ? v : 0.0f; /* also NaN */
    v = v < 0.99999994f ? v : 0.99999994f;
    unsigned code = t->srgb_base[(unsigned)(v * SRGB_BUCKETS)];
    code += v >= t->srgb_threshold[code];
    return (unsigned char)code;
}

static inline unsigned char
encode_plain(float v)
{
    v = v > 0.0f ? v : 0.0f;
    v = v < 1.0f ? v : 1.0f;
    return (unsigned char)(int)(v * 255.0f + 0.5f);
}

/* The loop of encode_row, for constant arguments (inlined per case): the first nsrgb channels
 * are sRGB, or the first three a normal when normal, the rest plain. */
static inline __attribute__((always_inline)) void
encode_row_as(const struct tables *t, const float *f, uint32_t width, unsigned ch, unsigned stride,
              unsigned nsrgb, bool normal, unsigned char *d)
{
    for (uint32_t x = 0; x < width; x++, f += stride, d += ch) {
        unsigned c = 0;
        if (normal) {
            encode_normal(f, d);
            c = 3;
        }
        for (; c < nsrgb; c++)
            d[c] = encode_srgb(t, f[c]);
        for (; c < ch; c++)
            d[c] = encode_plain(f[c]);
    }
}

/* One filtered row of floats back to bytes. */
static void
encode_row(const struct tables *t, const float *f, uint32_t width, unsigned ch, unsigned stride,
           unsigned char *d)
{
    unsigned nsrgb = 0;
    while (nsrgb < ch && t->tf[nsrgb] == TF_SRGB)
        nsrgb++;
    bool normal = t->tf[0] == TF_NORMAL;
    switch (normal ? 10 + ch : nsrgb * 10 + ch) {
    case 13:
        encode_row_as(t, f, width, 3, 4, 0, true, d);
        break;
    case 14:
        encode_row_as(t, f, width, 4, 4, 0, true, d);
        break;
    case 11:
        encode_row_as(t, f, width, 1, 1, 1, false, d);
        break;
    case 12:
        encode_row_as(t, f, width, 2, 2, 1, false, d);
        break;
    case 33:
        encode_row_as(t, f, width, 3, 4, 3, false, d);
        break;
    case 34:
        encode_row_as(t, f, width, 4, 4, 3, false, d);
        break;
    case 1:
        encode_row_as(t, f, width, 1, 1, 0, false, d);
        break;
    case 2:
        encode_row_as(t, f, width, 2, 2, 0, false, d);
        break;
    case 3:
        encode_row_as(t, f, width, 3, 4, 0, false, d);
        break;
    default:
        encode_row_as(t, f, width, 4, 4, 0, false, d);
        break;
    }
}

void
img_resample_size(uint32_t width, uint32_t height, uint32_t target_edge, uint32_t *out_w,
                  uint32_t *out_h)
{
    uint32_t longer = width > height ? width : height;
    if (target_edge == 0 || target_edge >= longer) {
        *out_w = width;
        *out_h = height;
        return;
    }
    uint64_t shorter = width > height ? height : width;
    uint32_t s = (uint32_t)((2 * shorter * target_edge + longer) / (2 * (uint64_t)longer));
    if (s < 1)
        s = 1;
    *out_w = width >= height ? target_edge : s;
    *out_h = width >= height ? s : target_edge;
}

struct img_resampler {
    uint32_t src_w, src_h;
    unsigned ch;
    unsigned stride;   /* floats per pixel in the work rows: 4 for RGB(A), else ch */
    bool copy;         /* same size: rows are copied */
    uint32_t next_in;  /* source rows pushed so far */
    uint32_t next_out; /* output rows written so far */
    struct axis h, v;
    size_t ring_len;        /* floats per ring row, a multiple of 4 */
    float *line;            /* one decoded source row, zero-padded past its end */
    float *ring;            /* v.taps horizontally filtered rows */
    float *vout;            /* one output row of floats */
    const float **rows;     /* the ring's rows in window order, for the vertical pass */
    img_resample_emit emit; /* when set, output rows go there (through orow), not to out */
    void *emit_ctx;
    unsigned char *orow;
    struct img_pixels out; /* out.data is allocated at the first row when there is no emit */
    struct tables t;
};

void
img_resampler_free(struct img_resampler **rsp)
{
    struct img_resampler *rs = *rsp;
    if (rs == NULL)
        return;
    axis_cleanup(&rs->h);
    axis_cleanup(&rs->v);
    free(rs->line);
    free(rs->ring);
    free(rs->vout);
    free(rs->rows);
    free(rs->orow);
    img_pixels_cleanup(&rs->out);
    free(rs);
    *rsp = NULL;
}

enum img_result
img_resampler_new(uint32_t src_w, uint32_t src_h, unsigned channels, enum img_map map,
                  uint32_t out_w, uint32_t out_h, struct img_resampler **out)
{
    *out = NULL;
    if (src_w == 0 || src_h == 0 || channels < 1 || channels > 4 || out_w == 0 || out_h == 0 ||
        out_w > src_w || out_h > src_h)
        return IMG_INVALID;
    struct img_resampler *rs = calloc(1, sizeof *rs); /* on the heap: the tables are 6 KiB */
    if (rs == NULL)
        return IMG_NOMEM;
    rs->src_w = src_w;
    rs->src_h = src_h;
    rs->ch = channels;
    rs->stride = channels >= 3 ? 4 : channels;
    rs->copy = out_w == src_w && out_h == src_h;
    rs->out.width = out_w;
    rs->out.height = out_h;
    rs->out.channels = channels;
    enum img_result r = IMG_NOMEM;
    if ((rs->orow = malloc((size_t)out_w * channels)) == NULL)
        goto fail;
    if (rs->copy) {
        *out = rs;
        return IMG_OK;
    }
    if ((r = axis_init(&rs->h, src_w, out_w, channels == 1 ? 4 : 1)) != IMG_OK ||
        (r = axis_init(&rs->v, src_h, out_h, 1)) != IMG_OK)
        goto fail;
    tables_init(&rs->t, map, channels);
    /* The source line is padded with zeros for grey windows that run past its end. */
    size_t line_len = (size_t)src_w * rs->stride + rs->h.taps;
    rs->ring_len = ((size_t)out_w * rs->stride + 3) / 4 * 4;
    r = IMG_NOMEM;
    if ((rs->line = calloc(line_len, sizeof *rs->line)) == NULL ||
        (rs->ring = calloc(rs->v.taps * rs->ring_len, sizeof *rs->ring)) == NULL ||
        (rs->vout = calloc(rs->ring_len, sizeof *rs->vout)) == NULL ||
        (rs->rows = malloc(rs->v.taps * sizeof *rs->rows)) == NULL)
        goto fail;
    *out = rs;
    return IMG_OK;
fail:
    img_resampler_free(&rs);
    return r;
}

/*
 * Source row n goes through the horizontal pass into ring slot n % taps; then every output row
 * whose window [start, start + taps) is complete is made. A slot is overwritten only by a row
 * taps later, when every output row that reads the old one has been made (windows move down
 * monotonically and all span exactly taps rows).
 */
void
img_resampler_set_emit(struct img_resampler *rs, img_resample_emit emit, void *ctx)
{
    rs->emit = emit;
    rs->emit_ctx = ctx;
}

enum img_result
img_resampler_push(struct img_resampler *rs, const unsigned char *row)
{
    if (rs->next_in >= rs->src_h)
        return IMG_INVALID;
    const unsigned ch = rs->ch;
    const size_t out_stride = (size_t)rs->out.width * ch;
    if (rs->emit == NULL && rs->out.data == NULL &&
        (rs->out.data = malloc(out_stride * rs->out.height)) == NULL)
        return IMG_NOMEM;
    const uint32_t n = rs->next_in++;
    if (rs->copy) {
        rs->next_out++;
        if (rs->emit != NULL)
            return rs->emit(rs->emit_ctx, n, row);
        memcpy(rs->out.data + out_stride * n, row, out_stride);
        return IMG_OK;
    }
    const unsigned taps = rs->v.taps;
    float *slot = rs->ring + (n % taps) * rs->ring_len;
    decode_row(&rs->t, row, rs->src_w, ch, rs->stride, rs->line);
    if (rs->stride == 4)
        horizontal_pass4(slot, rs->line, &rs->h);
    else if (rs->stride == 2)
        horizontal_pass2(slot, rs->line, &rs->h);
    else
        horizontal_pass1(slot, rs->line, &rs->h);
    while (rs->next_out < rs->out.height && rs->v.start[rs->next_out] + taps <= n + 1) {
        uint32_t y = rs->next_out++, first = rs->v.start[y];
        for (unsigned k = 0; k < taps; k++)
            rs->rows[k] = rs->ring + ((first + k) % taps) * rs->ring_len;
        vertical_pass(rs->vout, rs->rows, rs->v.w + (size_t)y * taps, taps, rs->ring_len);
        unsigned char *d = rs->emit != NULL ? rs->orow : rs->out.data + out_stride * y;
        encode_row(&rs->t, rs->vout, rs->out.width, ch, rs->stride, d);
        if (rs->emit != NULL) {
            enum img_result r = rs->emit(rs->emit_ctx, y, d);
            if (r != IMG_OK)
                return r;
        }
    }
    return IMG_OK;
}

enum img_result
img_resampler_finish(struct img_resampler *rs, struct img_pixels *dst)
{
    memset(dst, 0, sizeof *dst);
    if (rs->next_in != rs->src_h || rs->next_out != rs->out.height)
        return IMG_INVALID;
    if (rs->emit != NULL)
        return IMG_OK;
    *dst = rs->out;
    memset(&rs->out, 0, sizeof rs->out);
    return IMG_OK;
}

enum img_result
img_resample_to(const struct img_pixels *src, enum img_map map, uint32_t out_w, uint32_t out_h,
                struct img_pixels *dst)
{
    memset(dst, 0, sizeof *dst);
    if (src == NULL || src->data == NULL)
        return IMG_INVALID;
    struct img_resampler *rs;
    enum img_result r =
        img_resampler_new(src->width, src->height, src->channels, map, out_w, out_h, &rs);
    const size_t stride = (size_t)src->width * src->channels;
    for (uint32_t y = 0; r == IMG_OK && y < src->height; y++)
        r = img_resampler_push(rs, src->data + stride * y);
    if (r == IMG_OK)
        r = img_resampler_finish(rs, dst);
    img_resampler_free(&rs);
    return r;
}

enum img_result
img_resample(const struct img_pixels *src, enum img_map map, uint32_t target_edge,
             struct img_pixels *dst)
{
    if (src == NULL) {
        memset(dst, 0, sizeof *dst);
        return IMG_INVALID;
    }
    uint32_t w, h;
    img_resample_size(src->width, src->height, target_edge, &w, &h);
    return img_resample_to(src, map, w, h, dst);
}

void
img_pixels_to_grey(struct img_pixels *px)
{
    if (px->channels < 3)
        return;
    const unsigned ch = px->channels, och = ch - 2;
    size_t n = (size_t)px->width * px->height;
    const unsigned char *s = px->data;
    unsigned char *d = px->data;
    for (size_t i = 0; i < n; i++, s += ch, d += och) {
        unsigned sum = (unsigned)s[0] + s[1] + s[2];
        unsigned char a = ch == 4 ? s[3] : 0;
        d[0] = (unsigned char)((sum + 1) / 3);
        if (ch == 4)
            d[1] = a;
    }
    px->channels = och;
}

void
img_pixels_drop_alpha(struct img_pixels *px)
{
    if (px->channels != 2 && px->channels != 4)
        return;
    const unsigned ch = px->channels, och = ch - 1;
    size_t n = (size_t)px->width * px->height;
    const unsigned char *s = px->data;
    unsigned char *d = px->data;
    for (size_t i = 0; i < n; i++, s += ch, d += och)
        memmove(d, s, och);
    px->channels = och;
}
