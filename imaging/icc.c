/*
 * Colour metadata (R-TEX-3): sRGB measurement with lcms2, lossless strip over the container
 * walker, conversion to sRGB and re-encode; see img_icc.h. Every lcms2 object lives in a
 * context made per call whose allocator enforces a budget (ICC_MEM_BUDGET bytes live,
 * ICC_MEM_ALLOCS allocations): a small hostile profile (a CLUT with huge grid, thousands of
 * processing elements) makes the open or the transform fail cheaply instead of costing memory
 * and, through lcms2's grid sampling, CPU.
 */
#include "img_icc.h"
#include "img_internal.h"

#include <lcms2.h>
#include <lcms2_plugin.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SRGB_TOLERANCE 655 /* 1% of 65535: the largest channel move that still counts as sRGB */
#define GRID 17            /* samples per channel for the measurement */

/* What lcms2 may take for one call: measuring a profile against sRGB (two profiles, a 16-bit
 * transform) peaks at about 450 kB live in some 360 allocations; the profile itself is at most
 * IMG_MAX_ICC_BYTES. The allocation count also bounds the pipeline stages that lcms2 samples
 * on its 33^3 grid when it optimises a transform. */
#define ICC_MEM_BUDGET (8u * 1024u * 1024u)
#define ICC_MEM_ALLOCS 4000u

/* The budget of the lcms2 calls running on this thread (NULL: none, allocations pass). Set for
 * the duration of one public call; lcms2's allocator callbacks get no pointer of ours that
 * would survive cmsCreateContext (the context itself is allocated through them first). */
struct icc_budget {
    size_t live;
    unsigned allocs;
    bool over; /* an allocation was refused for the budget */
};
static _Thread_local struct icc_budget *icc_budget_now;

union icc_block { /* before every block: its size, for free and realloc */
    size_t size;
    max_align_t align;
};

static void *
icc_malloc(cmsContext ctx, cmsUInt32Number size)
{
    struct icc_budget *b = icc_budget_now;
    if (b != NULL && (size > ICC_MEM_BUDGET - b->live || ++b->allocs > ICC_MEM_ALLOCS)) {
        b->over = true;
        return NULL;
    }
    union icc_block *h = malloc(sizeof *h + size);
    if (h == NULL)
        return NULL;
    h->size = size;
    if (b != NULL)
        b->live += size;
    return h + 1;
}

static void
icc_free(cmsContext ctx, void *ptr)
{
    if (ptr == NULL)
        return;
    union icc_block *h = (union icc_block *)ptr - 1;
    struct icc_budget *b = icc_budget_now;
    if (b != NULL)
        b->live -= h->size < b->live ? h->size : b->live;
    free(h);
}

static void *
icc_realloc(cmsContext ctx, void *ptr, cmsUInt32Number size)
{
    void *n = icc_malloc(ctx, size);
    if (n == NULL || ptr == NULL)
        return n;
    size_t old = ((union icc_block *)ptr - 1)->size;
    memcpy(n, ptr, old < size ? old : size);
    icc_free(ctx, ptr);
    return n;
}

static void
icc_log(cmsContext ctx, cmsUInt32Number code, const char *text)
{
    /* lcms2 reports and returns failure; nothing here may print or abort */
}

/* A fresh lcms2 context on the budget (NULL when out of memory); cmsDeleteContext after the
 * last object made in it is freed. */
static cmsContext
icc_context(void)
{
    static cmsPluginMemHandler mem = {
        .base = {cmsPluginMagicNumber, 2060, cmsPluginMemHandlerSig, NULL},
        .MallocPtr = icc_malloc,
        .FreePtr = icc_free,
        .ReallocPtr = icc_realloc,
    };
    cmsContext ctx = cmsCreateContext(&mem, NULL);
    if (ctx != NULL)
        cmsSetLogErrorHandlerTHR(ctx, icc_log);
    return ctx;
}

/* The sRGB transfer curve as an ICC parametric curve (type 4). */
static cmsToneCurve *
srgb_curve(cmsContext ctx)
{
    static const cmsFloat64Number p[5] = {2.4, 1 / 1.055, 0.055 / 1.055, 1 / 12.92, 0.04045};
    return cmsBuildParametricToneCurve(ctx, 4, p);
}

/* sRGB for channels: lcms2's built-in sRGB, or a grey profile with the sRGB curve. */
static cmsHPROFILE
srgb_for(cmsContext ctx, unsigned channels)
{
    if (channels >= 3)
        return cmsCreate_sRGBProfileTHR(ctx);
    cmsToneCurve *curve = srgb_curve(ctx);
    if (curve == NULL)
        return NULL;
    cmsHPROFILE p = cmsCreateGrayProfileTHR(ctx, cmsD50_xyY(), curve);
    cmsFreeToneCurve(curve);
    return p;
}

static cmsUInt32Number
pixel_type(unsigned channels)
{
    static const cmsUInt32Number types[5] = {0, TYPE_GRAY_8, TYPE_GRAYA_8, TYPE_RGB_8, TYPE_RGBA_8};
    return types[channels];
}

/* IMG_OK with *same, IMG_CORRUPT when src does not fit channels, IMG_NOMEM. */
static enum img_result
measure_srgb(cmsContext ctx, cmsHPROFILE src, unsigned channels, bool *same)
{
    cmsHPROFILE dst = srgb_for(ctx, channels);
    if (dst == NULL)
        return IMG_NOMEM;
    bool grey = channels < 3;
    cmsUInt32Number fmt = grey ? TYPE_GRAY_16 : TYPE_RGB_16;
    cmsHTRANSFORM t =
        cmsCreateTransformTHR(ctx, src, fmt, dst, fmt, INTENT_RELATIVE_COLORIMETRIC, 0);
    cmsCloseProfile(dst);
    if (t == NULL)
        return IMG_CORRUPT;
    unsigned worst = 0;
    for (unsigned i = 0; i < (grey ? GRID : GRID * GRID * GRID); i++) {
        cmsUInt16Number in[3], out[3];
        in[0] = (cmsUInt16Number)(i % GRID * 65535 / (GRID - 1));
        in[1] = (cmsUInt16Number)(i / GRID % GRID * 65535 / (GRID - 1));
        in[2] = (cmsUInt16Number)(i / (GRID * GRID) * 65535 / (GRID - 1));
        cmsDoTransform(t, in, out, 1);
        for (unsigned c = 0; c < (grey ? 1u : 3u); c++) {
            unsigned d = (unsigned)abs((int)out[c] - (int)in[c]);
            if (d > worst)
                worst = d;
        }
    }
    cmsDeleteTransform(t);
    *same = worst <= SRGB_TOLERANCE;
    return IMG_OK;
}

enum img_result
img_icc_is_srgb(const unsigned char *icc, size_t len, unsigned channels, bool *srgb)
{
    if (icc == NULL || len == 0 || len > UINT32_MAX || channels < 1 || channels > 4 || srgb == NULL)
        return IMG_INVALID;
    if (len > IMG_MAX_ICC_BYTES)
        return IMG_CORRUPT;
    struct icc_budget budget = {0};
    icc_budget_now = &budget;
    cmsContext ctx = icc_context();
    enum img_result r = ctx == NULL ? IMG_NOMEM : IMG_CORRUPT;
    cmsHPROFILE p = ctx == NULL ? NULL : cmsOpenProfileFromMemTHR(ctx, icc, (cmsUInt32Number)len);
    if (p != NULL) {
        r = measure_srgb(ctx, p, channels, srgb);
        cmsCloseProfile(p);
    }
    if (ctx != NULL)
        cmsDeleteContext(ctx);
    icc_budget_now = NULL;
    return r;
}

/* PNG gAMA/cHRM without iCCP or sRGB: gamma 1/2.2 (+-1%) at the sRGB primaries is sRGB. */
static bool
png_tags_srgb(const struct img_info *info)
{
    static const uint32_t srgb_chrm[8] = {31270, 32900, 64000, 33000, 30000, 60000, 15000, 6000};
    if ((info->colour & IMG_TAG_GAMA) && (info->png_gama < 45000 || info->png_gama > 45910))
        return false;
    if (info->colour & IMG_TAG_CHRM)
        for (int i = 0; i < 8; i++)
            if (abs((int)info->png_chrm[i] - (int)srgb_chrm[i]) > 1000)
                return false;
    return true;
}

/* The profile PNG gAMA/cHRM describe: missing gamma is the sRGB curve, missing cHRM sRGB's. */
static cmsHPROFILE
png_tags_profile(cmsContext ctx, const struct img_info *info, unsigned channels)
{
    cmsCIExyY white = {0.3127, 0.3290, 1.0};
    cmsCIExyYTRIPLE prim = {{0.64, 0.33, 1.0}, {0.30, 0.60, 1.0}, {0.15, 0.06, 1.0}};
    if (info->colour & IMG_TAG_CHRM) {
        const uint32_t *c = info->png_chrm;
        white = (cmsCIExyY){c[0] / 1e5, c[1] / 1e5, 1.0};
        prim = (cmsCIExyYTRIPLE){{c[2] / 1e5, c[3] / 1e5, 1.0},
                                 {c[4] / 1e5, c[5] / 1e5, 1.0},
                                 {c[6] / 1e5, c[7] / 1e5, 1.0}};
    }
    if ((info->colour & IMG_TAG_GAMA) && info->png_gama == 0)
        return NULL;
    cmsToneCurve *curve =
        (info->colour & IMG_TAG_GAMA) ? cmsBuildGamma(ctx, 1e5 / info->png_gama) : srgb_curve(ctx);
    if (curve == NULL)
        return NULL;
    cmsToneCurve *curves[3] = {curve, curve, curve};
    cmsHPROFILE p = channels >= 3 ? cmsCreateRGBProfileTHR(ctx, &white, &prim, curves)
                                  : cmsCreateGrayProfileTHR(ctx, &white, curve);
    cmsFreeToneCurve(curve);
    return p;
}

/* --- lossless strip over the walker --- */

struct strip {
    const struct img_in *in;
    enum img_format format;
    int out_fd;       /* -1: only count what would be dropped */
    uint64_t dropped; /* bytes of dropped chunks */
};

static bool
strip_drops(enum img_format format, const struct img_chunk *c)
{
    switch (format) {
    case IMG_FORMAT_PNG:
        return c->id == IMG_FOURCC('i', 'C', 'C', 'P') || c->id == IMG_FOURCC('s', 'R', 'G', 'B') ||
               c->id == IMG_FOURCC('g', 'A', 'M', 'A') || c->id == IMG_FOURCC('c', 'H', 'R', 'M');
    case IMG_FORMAT_JPEG:
        return c->id == 0xe2 && c->head_len >= 12 && memcmp(c->head, "ICC_PROFILE", 12) == 0;
    case IMG_FORMAT_WEBP:
        return c->id == IMG_FOURCC('I', 'C', 'C', 'P');
    case IMG_FORMAT_UNKNOWN:
        break;
    }
    return false;
}

static enum img_result
strip_visit(void *ctx, const struct img_chunk *c, bool *stop)
{
    struct strip *s = ctx;
    if (strip_drops(s->format, c)) {
        s->dropped += c->size;
        return IMG_OK;
    }
    if (s->out_fd < 0)
        return IMG_OK;
    if (s->format == IMG_FORMAT_WEBP && c->id == IMG_FOURCC('V', 'P', '8', 'X') && c->size <= 32) {
        unsigned char vp8x[32];
        enum img_result r = img_in_read(s->in, c->off, vp8x, (size_t)c->size);
        if (r != IMG_OK)
            return r;
        vp8x[8] &= (unsigned char)~0x20u; /* the ICC flag */
        return img_write_all(s->out_fd, vp8x, (size_t)c->size);
    }
    return img_in_copy(s->in, c->off, c->size, s->out_fd);
}

static enum img_result
strip_file(const struct img_in *in, enum img_format format, int out_fd)
{
    struct strip s = {.in = in, .format = format, .out_fd = -1};
    unsigned char head[12];
    uint64_t start = img_walk_start(format);
    enum img_result r = img_in_read(in, 0, head, (size_t)start);
    if (r != IMG_OK)
        return r;
    if (format == IMG_FORMAT_WEBP) { /* the RIFF size shrinks by what is dropped */
        if ((r = img_walk(in, format, strip_visit, &s)) != IMG_OK)
            return r;
        uint32_t size = img_le32(head + 4) - (uint32_t)s.dropped;
        for (int i = 0; i < 4; i++)
            head[4 + i] = (unsigned char)(size >> (8 * i));
    }
    if ((r = img_write_all(out_fd, head, (size_t)start)) != IMG_OK)
        return r;
    s.out_fd = out_fd;
    s.dropped = 0;
    return img_walk(in, format, strip_visit, &s);
}

/* --- convert --- */

static enum img_result
convert_pixels(cmsContext ctx, cmsHPROFILE src, struct img_pixels *px)
{
    cmsHPROFILE dst = srgb_for(ctx, px->channels);
    if (dst == NULL)
        return IMG_NOMEM;
    cmsUInt32Number fmt = pixel_type(px->channels);
    cmsUInt32Number flags = px->channels % 2 == 0 ? cmsFLAGS_COPY_ALPHA : 0;
    cmsHTRANSFORM t =
        cmsCreateTransformTHR(ctx, src, fmt, dst, fmt, INTENT_RELATIVE_COLORIMETRIC, flags);
    cmsCloseProfile(dst);
    if (t == NULL)
        return IMG_NOMEM; /* the profile was already measured against these pixels */
    size_t stride = (size_t)px->width * px->channels;
    for (uint32_t y = 0; y < px->height; y++) /* in place: same pixel size in and out */
        cmsDoTransform(t, px->data + stride * y, px->data + stride * y, px->width);
    cmsDeleteTransform(t);
    return IMG_OK;
}

static enum img_result
convert_file(cmsContext ctx, cmsHPROFILE src, const struct img_info *info, struct img_pixels *px,
             int out_fd)
{
    enum img_result r = convert_pixels(ctx, src, px);
    if (r != IMG_OK)
        return r;
    struct img_encode_opts opts = {
        .format = info->format, .quality = 95, .lossless = !info->lossy, .no_subsampling = true};
    return img_encode(px, &opts, out_fd);
}

/* --- apply --- */

enum kind {
    KIND_SRGB,
    KIND_OTHER,
    KIND_UNUSABLE,
};

/* What the metadata means; for KIND_OTHER *src is the profile to convert from (caller closes). */
static enum img_result
classify(cmsContext ctx, const struct img_info *info, const struct img_pixels *px, enum kind *kind,
         cmsHPROFILE *src)
{
    *src = NULL;
    *kind = KIND_SRGB;
    if (info->colour & IMG_TAG_ICC) {
        *kind = KIND_UNUSABLE;
        if (px->icc == NULL || px->icc_len > IMG_MAX_ICC_BYTES ||
            (*src = cmsOpenProfileFromMemTHR(ctx, px->icc, (cmsUInt32Number)px->icc_len)) == NULL)
            return IMG_OK;
    } else if (info->colour & IMG_TAG_SRGB) {
        return IMG_OK;
    } else if (png_tags_srgb(info)) {
        return IMG_OK;
    } else if ((*src = png_tags_profile(ctx, info, px->channels)) == NULL) {
        *kind = KIND_UNUSABLE;
        return IMG_OK;
    }
    bool same = false;
    enum img_result r = measure_srgb(ctx, *src, px->channels, &same);
    if (r == IMG_NOMEM && icc_budget_now != NULL && icc_budget_now->over)
        r = IMG_CORRUPT; /* a profile that costs more than the budget is unusable */
    if (r == IMG_NOMEM)
        return r;
    *kind = r != IMG_OK ? KIND_UNUSABLE : same ? KIND_SRGB : KIND_OTHER;
    if (*kind != KIND_OTHER) {
        cmsCloseProfile(*src);
        *src = NULL;
    }
    return IMG_OK;
}

static const char *
describe(unsigned colour)
{
    if (colour & IMG_TAG_ICC)
        return "ICC profile";
    if (colour & IMG_TAG_SRGB)
        return "PNG sRGB chunk";
    return "PNG gAMA/cHRM chunks";
}

enum img_result
img_icc_apply(int in_fd, const struct img_info *info, struct img_pixels *px, enum img_icc_mode mode,
              int out_fd, struct img_icc_outcome *out)
{
    if (out == NULL)
        return IMG_INVALID;
    memset(out, 0, sizeof *out);
    if (info == NULL || px == NULL || px->channels < 1 || px->channels > 4 ||
        (unsigned)mode > IMG_ICC_REJECT)
        return IMG_INVALID;
    const char *what = describe(info->colour);
    if (info->colour == 0) {
        snprintf(out->message, sizeof out->message, "no colour profile");
        return IMG_OK;
    }
    if (mode == IMG_ICC_REJECT) {
        out->action = IMG_ICC_REJECTED;
        snprintf(out->message, sizeof out->message, "image carries a %s; upload it without", what);
        return IMG_PROFILE;
    }
    struct img_in in;
    enum img_result r = img_in_open(in_fd, &in);
    if (r != IMG_OK)
        return r;
    struct icc_budget budget = {0};
    icc_budget_now = &budget;
    cmsContext ctx = icc_context();
    enum kind kind;
    cmsHPROFILE src = NULL;
    if (ctx == NULL)
        r = IMG_NOMEM;
    else
        r = classify(ctx, info, px, &kind, &src);
    if (r != IMG_OK)
        goto out;

    if (kind == KIND_OTHER && mode == IMG_ICC_CONVERT) {
        r = px->data != NULL ? convert_file(ctx, src, info, px, out_fd) : IMG_INVALID;
        out->action = IMG_ICC_CONVERTED;
        snprintf(out->message, sizeof out->message,
                 "non-sRGB %s converted to sRGB; image re-encoded as %s%s", what,
                 img_format_name(info->format),
                 info->format == IMG_FORMAT_PNG ? ""
                 : info->lossy                  ? " quality 95"
                                                : " lossless");
    } else {
        static const struct {
            enum img_icc_action action;
            const char *adjective, *result;
        } strip_table[] = {
            [KIND_SRGB] = {IMG_ICC_STRIPPED, "sRGB", "pixels unchanged"},
            [KIND_OTHER] = {IMG_ICC_STRIPPED_NON_SRGB, "non-sRGB",
                            "not converted, colours will shift"},
            [KIND_UNUSABLE] = {IMG_ICC_STRIPPED_UNUSABLE, "unusable", "pixels unchanged"},
        };
        r = strip_file(&in, info->format, out_fd);
        out->action = strip_table[kind].action;
        snprintf(out->message, sizeof out->message, "%s %s removed; %s",
                 strip_table[kind].adjective, what, strip_table[kind].result);
    }
out:
    if (src != NULL)
        cmsCloseProfile(src);
    if (ctx != NULL)
        cmsDeleteContext(ctx);
    icc_budget_now = NULL;
    return r;
}

enum img_result
img_icc_converts(const struct img_info *info, const struct img_pixels *px, enum img_icc_mode mode,
                 bool *converts)
{
    if (info == NULL || px == NULL || converts == NULL || px->channels < 1 || px->channels > 4)
        return IMG_INVALID;
    *converts = false;
    if (info->colour == 0 || mode != IMG_ICC_CONVERT)
        return IMG_OK;
    struct icc_budget budget = {0};
    icc_budget_now = &budget;
    cmsContext ctx = icc_context();
    enum kind kind = KIND_SRGB;
    cmsHPROFILE src = NULL;
    enum img_result r = ctx == NULL ? IMG_NOMEM : classify(ctx, info, px, &kind, &src);
    *converts = r == IMG_OK && kind == KIND_OTHER;
    if (src != NULL)
        cmsCloseProfile(src);
    if (ctx != NULL)
        cmsDeleteContext(ctx);
    icc_budget_now = NULL;
    return r;
}
