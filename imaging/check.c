/* Texture conformance, statistics and spec file names; see img_check.h. */
#include "img_check.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* What each map needs from its pixels (R-PAR-1). */
enum need {
    NEED_NONE,
    NEED_GREY,  /* "grey texture": R = G = B */
    NEED_ALPHA, /* "alpha texture": an alpha channel */
};

static const struct {
    const char *name;
    enum need need;
} map_table[] = {
    [IMG_MAP_DIFFUSE] = {"diffuse", NEED_NONE},
    [IMG_MAP_DIFFUSE_DELTA] = {"diffuse_delta", NEED_NONE},
    [IMG_MAP_METALNESS] = {"metalness", NEED_GREY},
    [IMG_MAP_NORMALS] = {"normals", NEED_NONE},
    [IMG_MAP_ROUGHNESS] = {"roughness", NEED_GREY},
    [IMG_MAP_ROUGHNESS_DELTA] = {"roughness_delta", NEED_GREY},
    [IMG_MAP_SHEEN] = {"sheen", NEED_ALPHA},
    [IMG_MAP_ALPHA] = {"alpha", NEED_GREY},
};
#define NMAPS (sizeof map_table / sizeof map_table[0])

/* R-TEX-6 targets for the longer edge, by resolution (0 ends a list). */
static const struct {
    const char *name;
    uint32_t edge[2];
} res_table[] = {
    [IMG_RES_LOW] = {"low", {512, 0}},
    [IMG_RES_STD] = {"std", {1024, 2048}},
    [IMG_RES_HIGH] = {"high", {2048, 4096}},
};
#define NRES (sizeof res_table / sizeof res_table[0])

const char *
img_map_name(enum img_map map)
{
    return (unsigned)map < NMAPS ? map_table[map].name : NULL;
}

const char *
img_res_name(enum img_res res)
{
    return (unsigned)res < NRES ? res_table[res].name : NULL;
}

static bool
word_is(const char *s, size_t len, const char *word)
{
    return strlen(word) == len && strncasecmp(s, word, len) == 0;
}

enum img_name_fault
img_name_parse(const char *name, size_t len, struct img_name *out)
{
    const char *dot = NULL, *us = NULL;
    for (size_t i = 0; i < len; i++) {
        if (name[i] == '/' || name[i] == '\\' || name[i] == '\0')
            return IMG_NAME_BAD_SHAPE;
        if (name[i] == '.')
            dot = name + i;
    }
    if (dot == NULL)
        return IMG_NAME_BAD_SHAPE;
    for (const char *p = name; p < dot; p++)
        if (*p == '_')
            us = p;
    if (us == NULL || us == name)
        return IMG_NAME_BAD_SHAPE;

    struct img_name n;
    size_t m = 0, r = 0;
    while (m < NMAPS && !word_is(name, (size_t)(us - name), map_table[m].name))
        m++;
    if (m == NMAPS)
        return IMG_NAME_BAD_MAP;
    while (r < NRES && !word_is(us + 1, (size_t)(dot - us - 1), res_table[r].name))
        r++;
    if (r == NRES)
        return IMG_NAME_BAD_RES;
    enum img_format f = img_format_of_ext(dot + 1, (size_t)(name + len - dot - 1));
    if (f == IMG_FORMAT_UNKNOWN)
        return IMG_NAME_BAD_EXT;
    n.map = (enum img_map)m;
    n.res = (enum img_res)r;
    n.format = f;
    *out = n;
    return IMG_NAME_OK;
}

int
img_name_print(const struct img_name *name, char *buf, size_t len)
{
    const char *map = img_map_name(name->map), *res = img_res_name(name->res);
    const char *ext = img_format_ext(name->format); /* the spec's spelling: jpg, not jpeg */
    if (map == NULL || res == NULL || ext == NULL)
        return -1;
    return snprintf(buf, len, "%s_%s.%s", map, res, ext);
}

const char *
img_name_fault_message(enum img_name_fault fault)
{
    switch (fault) {
    case IMG_NAME_OK:
        return "ok";
    case IMG_NAME_BAD_SHAPE:
        return "image file names are <map>_<res>.<ext>";
    case IMG_NAME_BAD_MAP:
        return "unknown map: use diffuse, diffuse_delta, metalness, normals, roughness, "
               "roughness_delta, sheen or alpha";
    case IMG_NAME_BAD_RES:
        return "unknown resolution: use low, std or high";
    case IMG_NAME_BAD_EXT:
        return "unknown extension: use png, jpg, jpeg or webp";
    }
    return "unknown fault";
}

const char *
img_name_fault_rule(enum img_name_fault fault)
{
    return fault == IMG_NAME_OK ? NULL : "R-TEX-5";
}

static void add_finding(struct img_report *rep, enum img_severity sev, const char *rule,
                        const char *fmt, ...) __attribute__((format(printf, 4, 5)));

static void
add_finding(struct img_report *rep, enum img_severity sev, const char *rule, const char *fmt, ...)
{
    if (rep->nfindings == IMG_FINDINGS_MAX)
        return;
    struct img_finding *f = &rep->findings[rep->nfindings++];
    f->severity = sev;
    f->rule = rule;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(f->message, sizeof f->message, fmt, ap);
    va_end(ap);
    if (sev == IMG_SEVERITY_ERROR)
        rep->errors++;
}

void
img_check_begin(struct img_check_acc *acc, uint32_t width, unsigned channels)
{
    memset(acc, 0, sizeof *acc);
    acc->width = width;
    acc->channels = channels;
}

/* Sums and the largest R/G, G/B difference of n pixels of ch channels (3 or 4). Unsigned
 * arithmetic and separate per-row sums keep the inner loop free of branches, so that the
 * compiler vectorises it: this pass runs over every pixel of every upload. */
static void
measure_colour(const unsigned char *p, size_t n, unsigned ch, uint64_t sum[4], unsigned *diff)
{
    uint32_t s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    unsigned d = *diff;
    for (size_t i = 0; i < n; i++, p += ch) {
        unsigned r = p[0], g = p[1], b = p[2];
        s0 += r;
        s1 += g;
        s2 += b;
        if (ch == 4)
            s3 += p[3];
        unsigned rg = r > g ? r - g : g - r, gb = g > b ? g - b : b - g;
        unsigned m = rg > gb ? rg : gb;
        d = m > d ? m : d;
    }
    sum[0] += s0;
    sum[1] += s1;
    sum[2] += s2;
    sum[3] += s3;
    *diff = d;
}

/* measure_colour for RGB, which is most uploads. Stride-3 loads defeat the vectoriser, so the
 * row is taken as plain bytes in blocks of 16 pixels: per byte position in the block, a sum,
 * and the largest difference to the next byte, masked to the R-G and G-B positions. Every
 * loop is contiguous; the positions are folded into channels at the end. */
#define RGB_BLOCK 48
static void
measure_rgb(const unsigned char *p, size_t n, uint64_t sum[4], unsigned *diff)
{
    static const unsigned char pair[RGB_BLOCK] = {
        255, 255, 0,   255, 255, 0,   255, 255, 0,   255, 255, 0,   255, 255, 0,   255,
        255, 0,   255, 255, 0,   255, 255, 0,   255, 255, 0,   255, 255, 0,   255, 255,
        0,   255, 255, 0,   255, 255, 0,   255, 255, 0,   255, 255, 0,   255, 255, 0};
    uint64_t acc[RGB_BLOCK] = {0};
    unsigned char dmax[RGB_BLOCK] = {0};
    const size_t len = n * 3;
    size_t i = 0;
    while (i + RGB_BLOCK < len) {
        /* 16-bit sums, folded every 256 blocks (256 x 255 fits): twice the lanes a vector */
        uint16_t part[RGB_BLOCK] = {0};
        for (unsigned k = 0; k < 256 && i + RGB_BLOCK < len; k++, i += RGB_BLOCK) {
            const unsigned char *q = p + i; /* q[RGB_BLOCK] is read: hence strictly less */
            for (int j = 0; j < RGB_BLOCK; j++) {
                unsigned char a = q[j], b = q[j + 1];
                unsigned char d = (unsigned char)((a > b ? a - b : b - a) & pair[j]);
                part[j] = (uint16_t)(part[j] + a);
                dmax[j] = d > dmax[j] ? d : dmax[j];
            }
        }
        for (int j = 0; j < RGB_BLOCK; j++)
            acc[j] += part[j];
    }
    unsigned d = *diff;
    for (int j = 0; j < RGB_BLOCK; j++) {
        sum[j % 3] += acc[j];
        d = dmax[j] > d ? dmax[j] : d;
    }
    *diff = d;
    if (i < len)
        measure_colour(p + i, (len - i) / 3, 3, sum, diff);
}

void
img_check_rows(struct img_check_acc *acc, const unsigned char *rows, uint32_t n)
{
    const unsigned ch = acc->channels;
    const size_t stride = (size_t)acc->width * ch;
    /* per row, so that the 32-bit sums cannot overflow: 16384 x 255 fits */
    for (uint32_t y = 0; y < n; y++) {
        const unsigned char *p = rows + stride * y;
        if (ch == 3) {
            measure_rgb(p, acc->width, acc->sum, &acc->grey_diff);
        } else if (ch == 4) {
            measure_colour(p, acc->width, 4, acc->sum, &acc->grey_diff);
        } else {
            uint32_t s[2] = {0, 0};
            for (uint32_t x = 0; x < acc->width; x++)
                for (unsigned c = 0; c < ch; c++)
                    s[c] += p[(size_t)x * ch + c];
            acc->sum[0] += s[0];
            acc->sum[1] += s[1];
        }
    }
    acc->rows += n;
}

bool
img_check_per_pixel(const struct img_name *name)
{
    return name != NULL && (unsigned)name->map < NMAPS && map_table[name->map].need == NEED_GREY;
}

static bool
is_pow2(uint32_t v)
{
    return v != 0 && (v & (v - 1)) == 0;
}

static void
check_size(uint32_t width, uint32_t height, enum img_res res, struct img_report *rep)
{
    if (!is_pow2(width))
        add_finding(rep, IMG_SEVERITY_WARNING, "R-TEX-2", "width %u is not a power of two",
                    (unsigned)width);
    if (!is_pow2(height))
        add_finding(rep, IMG_SEVERITY_WARNING, "R-TEX-2", "height %u is not a power of two",
                    (unsigned)height);
    if (width != height)
        add_finding(rep, IMG_SEVERITY_WARNING, "R-TEX-2", "%ux%u is not square", (unsigned)width,
                    (unsigned)height);

    uint32_t edge = width > height ? width : height;
    const uint32_t *t = res_table[res].edge;
    for (int i = 0; i < 2 && t[i] != 0; i++)
        if (edge >= t[i] - t[i] / 4 && edge <= t[i] + t[i] / 4)
            return;
    if (t[1] != 0)
        add_finding(rep, IMG_SEVERITY_WARNING, "R-TEX-6",
                    "%s image edge %u is not near %u or %u pixels", res_table[res].name,
                    (unsigned)edge, (unsigned)t[0], (unsigned)t[1]);
    else
        add_finding(rep, IMG_SEVERITY_WARNING, "R-TEX-6", "%s image edge %u is not near %u pixels",
                    res_table[res].name, (unsigned)edge, (unsigned)t[0]);
}

enum img_result
img_check(const struct img_info *info, const struct img_pixels *px, const struct img_name *name,
          struct img_report *report)
{
    if (info == NULL || px == NULL || name == NULL || report == NULL || px->data == NULL ||
        px->width == 0 || px->height == 0 || px->channels < 1 || px->channels > 4)
        return IMG_INVALID;
    struct img_check_acc acc;
    img_check_begin(&acc, px->width, px->channels);
    img_check_rows(&acc, px->data, px->height);
    return img_check_end(&acc, info, name, report);
}

enum img_result
img_check_end(const struct img_check_acc *acc, const struct img_info *info,
              const struct img_name *name, struct img_report *report)
{
    if (acc == NULL || info == NULL || name == NULL || report == NULL || acc->rows == 0 ||
        acc->rows > UINT32_MAX || acc->width == 0 || acc->channels < 1 || acc->channels > 4 ||
        (unsigned)name->map >= NMAPS || (unsigned)name->res >= NRES)
        return IMG_INVALID;
    memset(report, 0, sizeof *report);
    const unsigned channels = acc->channels;
    const uint32_t width = acc->width, height = (uint32_t)acc->rows;
    const double n = (double)width * (double)height;
    report->channels = channels;
    report->grey_diff = channels >= 3 ? acc->grey_diff : 0;
    for (unsigned c = 0; c < channels; c++) {
        report->mean[c] = (double)acc->sum[c] / n;
        report->mean_unit[c] = report->mean[c] / 255.0;
    }
    const char *map = map_table[name->map].name;

    if (name->format != IMG_FORMAT_UNKNOWN && name->format != info->format)
        add_finding(report, IMG_SEVERITY_ERROR, "R-TEX-1", "file content is %s, the name says %s",
                    img_format_name(info->format), img_format_name(name->format));

    unsigned tolerance = info->lossy ? IMG_GREY_TOLERANCE_LOSSY : 0;
    if (map_table[name->map].need == NEED_GREY && report->grey_diff > tolerance)
        add_finding(report, IMG_SEVERITY_ERROR, "R-PAR-1",
                    "%s must be a grey texture (R = G = B): channels differ by up to %u%s", map,
                    report->grey_diff, info->lossy ? " (8 allowed for lossy formats)" : "");
    if (map_table[name->map].need == NEED_ALPHA && channels != 2 && channels != 4)
        add_finding(report, IMG_SEVERITY_ERROR, "R-PAR-1",
                    "%s must be an alpha texture (RGBA), the image has no alpha channel", map);

    if (name->map == IMG_MAP_NORMALS) {
        if (!info->lossy)
            add_finding(report, IMG_SEVERITY_WARNING, "R-TEX-4",
                        "material normal maps should be JPEG or lossy WebP, not %s%s",
                        info->format == IMG_FORMAT_WEBP ? "lossless " : "",
                        img_format_name(info->format));
        double m[3], dist = 0; /* grey images: R = G = B = mean[0] */
        for (int c = 0; c < 3; c++) {
            m[c] = report->mean[channels >= 3 ? c : 0];
            double d = m[c] - (c == 2 ? 255.0 : 128.0);
            dist += d * d;
        }
        if (sqrt(dist) > IMG_NORMAL_TOLERANCE)
            add_finding(report, IMG_SEVERITY_WARNING, "R-PAR-1",
                        "normal map mean (%.0f, %.0f, %.0f) is far from tangent-space blue "
                        "(128, 128, 255)",
                        m[0], m[1], m[2]);
    }
    check_size(info->width ? info->width : width, info->height ? info->height : height, name->res,
               report);
    return IMG_OK;
}
