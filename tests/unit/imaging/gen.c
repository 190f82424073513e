/* Test image generators; see gen.h. */
#include "gen.h"

#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <jpeglib.h>
#include <lcms2.h>
#include <png.h>
#include <webp/encode.h>
#include <webp/mux.h>

void
gen_buf_free(struct gen_buf *b)
{
    free(b->data);
    b->data = NULL;
    b->len = 0;
    b->cap = 0;
}

/* Grows geometrically: the hostile files are made of 100000 small appends. */
static void
buf_append(struct gen_buf *b, const void *p, size_t n)
{
    if (b->len + n > b->cap) {
        size_t cap = 2 * (b->len + n);
        unsigned char *d = realloc(b->data, cap);
        if (d == NULL)
            fail_msg("gen: out of memory");
        b->data = d;
        b->cap = cap;
    }
    memcpy(b->data + b->len, p, n);
    b->len += n;
}

void
gen_pattern(struct img_pixels *px, uint32_t w, uint32_t h, unsigned ch, enum gen_pattern pattern)
{
    static const unsigned char few[8][4] = {
        {0, 0, 0, 255},   {255, 0, 0, 255},   {0, 255, 0, 128}, {0, 0, 255, 255},
        {255, 255, 0, 0}, {10, 200, 30, 255}, {90, 90, 90, 64}, {250, 250, 250, 255}};
    memset(px, 0, sizeof *px);
    px->width = w;
    px->height = h;
    px->channels = ch;
    if ((px->data = malloc((size_t)w * h * ch)) == NULL)
        fail_msg("gen: out of memory");
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            unsigned char v[4];
            switch (pattern) {
            case GEN_COLOUR:
                v[0] = (unsigned char)(w > 1 ? x * 255 / (w - 1) : 0);
                v[1] = (unsigned char)(h > 1 ? y * 255 / (h - 1) : 0);
                v[2] = (unsigned char)((x + y) * 255 / (w + h));
                v[3] = (unsigned char)(255 - v[0] / 2);
                break;
            case GEN_GREY:
                v[0] = v[1] = v[2] = (unsigned char)(x * 160 / w + ((x / 2 + y / 2) % 2) * 60);
                v[3] = (unsigned char)(255 - y * 255 / h);
                break;
            case GEN_NEAR_GREY: {
                int g = (int)(x * 160 / w + ((x / 2 + y / 2) % 2) * 60);
                int r = g + (int)((x * 7 + y * 3) % 7) - 3;
                v[0] = (unsigned char)(r < 0 ? 0 : r > 255 ? 255 : r);
                v[1] = v[2] = (unsigned char)g;
                v[3] = 255;
                break;
            }
            case GEN_FEW_COLOURS:
                memcpy(v, few[(x / 2 + y / 2 * 3) % 8], 4);
                break;
            case GEN_NORMAL_FLAT:
                v[0] = v[1] = 128;
                v[2] = v[3] = 255;
                break;
            }
            unsigned char *d = px->data + ((size_t)y * w + x) * ch;
            if (ch <= 2) { /* grey from the red channel, alpha from the fourth */
                d[0] = v[0];
                if (ch == 2)
                    d[1] = v[3];
            } else {
                memcpy(d, v, ch);
            }
        }
}

void
gen_profile(enum gen_profile which, struct gen_buf *out)
{
    static const cmsFloat64Number srgb_params[5] = {2.4, 1 / 1.055, 0.055 / 1.055, 1 / 12.92,
                                                    0.04045};
    cmsCIExyY d65 = {0.3127, 0.3290, 1.0};
    cmsCIExyYTRIPLE srgb = {{0.64, 0.33, 1.0}, {0.30, 0.60, 1.0}, {0.15, 0.06, 1.0}};
    cmsCIExyYTRIPLE adobe = {{0.64, 0.33, 1.0}, {0.21, 0.71, 1.0}, {0.15, 0.06, 1.0}};
    cmsHPROFILE p = NULL;
    cmsToneCurve *curve = NULL;
    memset(out, 0, sizeof *out);
    switch (which) {
    case GEN_PROFILE_NONE:
        return;
    case GEN_PROFILE_SRGB:
        p = cmsCreate_sRGBProfile();
        break;
    case GEN_PROFILE_SRGB_TABLE: {
        cmsUInt16Number table[1024];
        for (int i = 0; i < 1024; i++) {
            double v = i / 1023.0;
            v = v <= 0.04045 ? v / 12.92 : pow((v + 0.055) / 1.055, 2.4);
            table[i] = (cmsUInt16Number)(v * 65535 + 0.5);
        }
        curve = cmsBuildTabulatedToneCurve16(NULL, 1024, table);
        p = cmsCreateRGBProfile(&d65, &srgb, (cmsToneCurve *[3]){curve, curve, curve});
        cmsMLU *desc = cmsMLUalloc(NULL, 1);
        cmsMLUsetASCII(desc, "en", "US", "Vendor RGB working space");
        cmsWriteTag(p, cmsSigProfileDescriptionTag, desc);
        cmsMLUfree(desc);
        break;
    }
    case GEN_PROFILE_SRGB_BIG: {
        static unsigned char big[150000];
        memset(big, 0x42, sizeof big);
        p = cmsCreate_sRGBProfile();
        cmsWriteRawTag(p, (cmsTagSignature)0x74657374 /* 'test' */, big, sizeof big);
        break;
    }
    case GEN_PROFILE_GAMMA18:
    case GEN_PROFILE_ADOBE:
        curve = cmsBuildGamma(NULL, which == GEN_PROFILE_GAMMA18 ? 1.8 : 2.2);
        p = cmsCreateRGBProfile(&d65, which == GEN_PROFILE_GAMMA18 ? &srgb : &adobe,
                                (cmsToneCurve *[3]){curve, curve, curve});
        break;
    case GEN_PROFILE_GREY_SRGB:
        curve = cmsBuildParametricToneCurve(NULL, 4, srgb_params);
        p = cmsCreateGrayProfile(cmsD50_xyY(), curve);
        break;
    case GEN_PROFILE_HOSTILE: {
        static const cmsFloat32Number table[8 * 3] = {0};
        p = cmsCreate_sRGBProfile();
        cmsPipeline *lut = cmsPipelineAlloc(NULL, 3, 3);
        cmsPipelineInsertStage(lut, cmsAT_END, cmsStageAllocCLutFloat(NULL, 2, 3, 3, table));
        cmsWriteTag(p, cmsSigDToB0Tag, lut);
        cmsWriteTag(p, cmsSigDToB1Tag, lut);
        cmsPipelineFree(lut);
        break;
    }
    case GEN_PROFILE_GARBAGE:
        out->len = 200;
        out->data = malloc(out->len);
        for (size_t i = 0; i < out->len; i++)
            out->data[i] = (unsigned char)(i * 37);
        return;
    }
    if (curve != NULL)
        cmsFreeToneCurve(curve);
    cmsUInt32Number n = 0;
    if (p == NULL || !cmsSaveProfileToMem(p, NULL, &n) || (out->data = malloc(n)) == NULL ||
        !cmsSaveProfileToMem(p, out->data, &n))
        fail_msg("gen: profile %d", which);
    out->len = n;
    cmsCloseProfile(p);
    if (which != GEN_PROFILE_HOSTILE)
        return;
    /* each 'clut' element: signature, reserved, 2 + 2 channel counts, then 16 grid sizes */
    static const unsigned char clut[12] = {'c', 'l', 'u', 't', 0, 0, 0, 0, 0, 3, 0, 3};
    int patched = 0;
    for (size_t i = 0; i + 15 <= out->len; i++)
        if (memcmp(out->data + i, clut, sizeof clut) == 0) {
            memset(out->data + i + 12, 255, 3);
            patched++;
        }
    if (patched != 2)
        fail_msg("gen: hostile profile: %d CLUT elements found", patched);
}

/* --- PNG --- */

static void
png_to_buf(png_structp png, png_bytep data, size_t len)
{
    buf_append(png_get_io_ptr(png), data, len);
}

static void
png_flush_none(png_structp png)
{
}

static void
png_gen_error(png_structp png, png_const_charp msg)
{
    fail_msg("gen: libpng: %s", msg);
}

void
gen_png(const struct img_pixels *px, const struct gen_png *opts, struct gen_buf *out)
{
    static const int types[5] = {0, PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA,
                                 PNG_COLOR_TYPE_RGB, PNG_COLOR_TYPE_RGB_ALPHA};
    const unsigned ch = px->channels;
    const unsigned depth = opts->bit_depth ? opts->bit_depth : 8;
    memset(out, 0, sizeof *out);
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, png_gen_error, NULL);
    png_infop pi = png_create_info_struct(png);
    png_set_write_fn(png, out, png_to_buf, png_flush_none);

    png_color pal[256];
    png_byte trns[256];
    int npal = 0;
    unsigned char *index = NULL;
    if (opts->palette) { /* one palette entry per distinct colour */
        index = malloc((size_t)px->width * px->height);
        for (size_t i = 0; i < (size_t)px->width * px->height; i++) {
            const unsigned char *s = px->data + i * ch;
            int k = 0;
            while (k < npal && !(pal[k].red == s[0] && pal[k].green == s[1] &&
                                 pal[k].blue == s[2] && (ch < 4 || trns[k] == s[3])))
                k++;
            if (k == npal) {
                if (npal == 256)
                    fail_msg("gen: too many colours for a palette");
                pal[k] = (png_color){s[0], s[1], s[2]};
                trns[k] = ch == 4 ? s[3] : 255;
                npal++;
            }
            index[i] = (unsigned char)k;
        }
        png_set_IHDR(png, pi, px->width, px->height, 8, PNG_COLOR_TYPE_PALETTE, PNG_INTERLACE_NONE,
                     PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
        png_set_PLTE(png, pi, pal, npal);
        if (ch == 4)
            png_set_tRNS(png, pi, trns, npal, NULL);
    } else {
        png_set_IHDR(png, pi, px->width, px->height, (int)depth, types[ch],
                     opts->interlace ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE,
                     PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    }
    if (opts->icc != NULL)
        png_set_iCCP(png, pi, "test", 0, opts->icc->data, (png_uint_32)opts->icc->len);
    if (opts->srgb)
        png_set_sRGB(png, pi, PNG_sRGB_INTENT_PERCEPTUAL);
    if (opts->gama != 0)
        png_set_gAMA_fixed(png, pi, (png_fixed_point)opts->gama);
    const double *c = opts->chrm;
    if (c != NULL)
        png_set_cHRM(png, pi, c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]);
    png_write_info(png, pi);
    if (opts->actl) { /* one frame, played once */
        static const png_byte actl[8] = {0, 0, 0, 1, 0, 0, 0, 0};
        png_write_chunk(png, (png_const_bytep) "acTL", actl, sizeof actl);
    }

    size_t bytes = depth == 16 ? 2 : 1;
    unsigned char *row = malloc((size_t)px->width * ch * bytes);
    int passes = opts->interlace ? png_set_interlace_handling(png) : 1;
    for (int pass = 0; pass < passes; pass++)
        for (uint32_t y = 0; y < px->height; y++) {
            const unsigned char *s = px->data + (size_t)y * px->width * ch;
            if (opts->palette) {
                png_write_row(png, index + (size_t)y * px->width);
                continue;
            }
            memset(row, 0, (size_t)px->width * ch * bytes);
            for (size_t i = 0; i < (size_t)px->width * ch; i++) {
                if (depth == 16) {
                    row[2 * i] = s[i]; /* v * 257: both bytes v */
                    row[2 * i + 1] = s[i];
                } else if (depth == 1) {
                    row[i / 8] |= (unsigned char)((s[i] >= 128) << (7 - i % 8));
                } else {
                    row[i] = s[i];
                }
            }
            png_write_row(png, row);
        }
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &pi);
    free(row);
    free(index);
}

static uint32_t
crc32_png(const unsigned char *p, size_t n)
{
    uint32_t c = 0xffffffffu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        for (int k = 0; k < 8; k++)
            c = c & 1 ? 0xedb88320u ^ (c >> 1) : c >> 1;
    }
    return c ^ 0xffffffffu;
}

static void
put_be32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

/* Appends one PNG chunk with its CRC. */
static void
png_chunk(struct gen_buf *out, const char type[4], const unsigned char *data, uint32_t len)
{
    unsigned char head[8], crc[4];
    unsigned char *typed = malloc(4 + (size_t)len);
    put_be32(head, len);
    memcpy(head + 4, type, 4);
    memcpy(typed, type, 4);
    if (len > 0)
        memcpy(typed + 4, data, len);
    put_be32(crc, crc32_png(typed, 4 + (size_t)len));
    buf_append(out, head, 8);
    if (len > 0)
        buf_append(out, data, len);
    buf_append(out, crc, 4);
    free(typed);
}

void
gen_png_header(uint32_t w, uint32_t h, struct gen_buf *out)
{
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    unsigned char ihdr[13] = {0};
    put_be32(ihdr, w);
    put_be32(ihdr + 4, h);
    ihdr[8] = 8; /* 8-bit RGB */
    ihdr[9] = 2;
    memset(out, 0, sizeof *out);
    buf_append(out, sig, sizeof sig);
    png_chunk(out, "IHDR", ihdr, sizeof ihdr);
    png_chunk(out, "IDAT", NULL, 0); /* no pixel data at all */
    png_chunk(out, "IEND", NULL, 0);
}

void
gen_webp_shorten(struct gen_buf *b, size_t n)
{
    /* The last chunk is the image bitstream in the files gen_webp writes without ICC. */
    size_t off = 12, last = 12;
    while (off + 8 <= b->len) {
        last = off;
        uint32_t len = (uint32_t)b->data[off + 4] | (uint32_t)b->data[off + 5] << 8 |
                       (uint32_t)b->data[off + 6] << 16 | (uint32_t)b->data[off + 7] << 24;
        off += 8 + len + (len & 1);
    }
    uint32_t len = (uint32_t)(b->len - n - last - 8);
    b->len -= n;
    for (int i = 0; i < 4; i++) {
        b->data[last + 4 + i] = (unsigned char)(len >> (8 * i));
        b->data[4 + i] = (unsigned char)((b->len - 8) >> (8 * i));
    }
}

/* The chunk of a PNG at off: type and data length; returns the offset of the next. */
static size_t
png_next_chunk(const struct gen_buf *b, size_t off, char type[5], uint32_t *len)
{
    if (off + 12 > b->len)
        fail_msg("gen: PNG chunk at %zu overruns the file", off);
    const unsigned char *p = b->data + off;
    *len = (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3];
    memcpy(type, p + 4, 4);
    type[4] = '\0';
    return off + 12 + *len;
}

/* One zTXt chunk (with its frame) of bytes letters, compressed by libpng. */
static void
png_ztxt_chunk(size_t bytes, struct gen_buf *chunk)
{
    struct img_pixels px;
    gen_pattern(&px, 1, 1, 3, GEN_COLOUR);
    char *text = malloc(bytes + 1);
    memset(text, 'z', bytes);
    text[bytes] = '\0';
    struct gen_buf b = {0};
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, png_gen_error, NULL);
    png_infop pi = png_create_info_struct(png);
    png_set_write_fn(png, &b, png_to_buf, png_flush_none);
    png_set_IHDR(png, pi, 1, 1, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_text t = {.compression = PNG_TEXT_COMPRESSION_zTXt,
                  .key = "Comment",
                  .text = text,
                  .text_length = bytes};
    png_set_text(png, pi, &t, 1);
    png_write_info(png, pi);
    png_write_row(png, px.data);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &pi);
    free(text);
    img_pixels_cleanup(&px);
    memset(chunk, 0, sizeof *chunk);
    char type[5];
    uint32_t len;
    for (size_t off = 8, next; off < b.len; off = next) {
        next = png_next_chunk(&b, off, type, &len);
        if (strcmp(type, "zTXt") == 0)
            buf_append(chunk, b.data + off, next - off);
    }
    gen_buf_free(&b);
    if (chunk->len == 0)
        fail_msg("gen: libpng wrote no zTXt chunk");
}

/* The file of an 8192 x 8192 black grey PNG, whose IDAT stream inflates to 64 MB of zeros. */
static void
png_black_8192(struct gen_buf *out)
{
    const uint32_t edge = 8192;
    unsigned char *row = calloc(1, edge);
    memset(out, 0, sizeof *out);
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, png_gen_error, NULL);
    png_infop pi = png_create_info_struct(png);
    png_set_write_fn(png, out, png_to_buf, png_flush_none);
    png_set_IHDR(png, pi, edge, edge, 8, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_filter(png, 0, PNG_FILTER_NONE);
    png_write_info(png, pi);
    for (uint32_t y = 0; y < edge; y++)
        png_write_row(png, row);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &pi);
    free(row);
}

void
gen_png_extra(uint32_t w, uint32_t h, const struct gen_png_extra *opts, struct gen_buf *out)
{
    struct img_pixels px;
    gen_pattern(&px, w, h, 3, GEN_COLOUR);
    struct gen_buf plain, idat = {0}, ztxt = {0};
    if (opts->idat_bomb) { /* the big file's stream behind a w x h grey header */
        struct gen_buf big;
        png_black_8192(&big);
        memset(&plain, 0, sizeof plain);
        buf_append(&plain, big.data, 8);
        unsigned char ihdr[13] = {0};
        put_be32(ihdr, w);
        put_be32(ihdr + 4, h);
        ihdr[8] = 8; /* 8-bit grey */
        png_chunk(&plain, "IHDR", ihdr, sizeof ihdr);
        buf_append(&plain, big.data + 33, big.len - 33); /* after the signature and IHDR */
        gen_buf_free(&big);
    } else {
        gen_png(&px, &(struct gen_png){.icc = opts->icc}, &plain);
    }
    img_pixels_cleanup(&px);
    if (opts->ztxt > 0)
        png_ztxt_chunk(opts->ztxt_bytes, &ztxt);
    unsigned char text[64];
    memcpy(text, "Comment\0", 8);
    memset(text + 8, 't', sizeof text - 8);

    memset(out, 0, sizeof *out);
    buf_append(out, plain.data, 8);
    char type[5];
    uint32_t len;
    size_t off = 8, next;
    for (; off < plain.len; off = next) { /* IHDR and whatever gen_png put before the image */
        next = png_next_chunk(&plain, off, type, &len);
        if (strcmp(type, "IDAT") == 0)
            break;
        buf_append(out, plain.data + off, next - off);
    }
    for (unsigned i = 0; i < opts->ztxt; i++)
        buf_append(out, ztxt.data, ztxt.len);
    for (unsigned i = 0; i < opts->text_before; i++)
        png_chunk(out, "tEXt", text, sizeof text);
    for (; off < plain.len; off = next) {
        next = png_next_chunk(&plain, off, type, &len);
        if (strcmp(type, "IDAT") == 0)
            buf_append(&idat, plain.data + off + 8, len);
    }
    size_t piece = opts->idat_split > 0 ? opts->idat_split : idat.len;
    for (size_t at = 0; at < idat.len; at += piece)
        png_chunk(out, "IDAT", idat.data + at,
                  (uint32_t)(idat.len - at < piece ? idat.len - at : piece));
    for (unsigned i = 0; i < opts->text_after; i++)
        png_chunk(out, "tEXt", text, sizeof text);
    png_chunk(out, "IEND", NULL, 0);
    for (size_t i = 0; i < opts->tail; i++) {
        unsigned char g = (unsigned char)(i * 131 + 7);
        buf_append(out, &g, 1);
    }
    gen_buf_free(&plain);
    gen_buf_free(&idat);
    gen_buf_free(&ztxt);
}

/* --- JPEG --- */

static void
jpeg_gen_error(j_common_ptr ci)
{
    char msg[JMSG_LENGTH_MAX];
    ci->err->format_message(ci, msg);
    fail_msg("gen: libjpeg: %s", msg);
}

void
gen_jpeg(const struct img_pixels *px, const struct gen_jpeg *opts, struct gen_buf *out)
{
    struct jpeg_compress_struct ci;
    struct jpeg_error_mgr err;
    unsigned char *mem = NULL;
    unsigned long mem_len = 0;
    ci.err = jpeg_std_error(&err);
    err.error_exit = jpeg_gen_error;
    jpeg_create_compress(&ci);
    jpeg_mem_dest(&ci, &mem, &mem_len);
    ci.image_width = px->width;
    ci.image_height = px->height;
    ci.input_components = (int)px->channels;
    ci.in_color_space = opts->cmyk ? JCS_CMYK : px->channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
    jpeg_set_defaults(&ci);
    jpeg_set_quality(&ci, opts->quality ? opts->quality : 90, TRUE);
    if (opts->progressive)
        jpeg_simple_progression(&ci);
    jpeg_scan_info *scans = NULL;
    if (opts->spectral_scans) {
        int nc = ci.num_components, n = 0;
        scans = calloc((size_t)(1 + 63 * nc), sizeof *scans);
        scans[n].comps_in_scan = nc;
        for (int c = 0; c < nc; c++)
            scans[n].component_index[c] = c;
        n++;
        for (int c = 0; c < nc; c++)
            for (int k = 1; k < 64; k++, n++) {
                scans[n].comps_in_scan = 1;
                scans[n].component_index[0] = c;
                scans[n].Ss = scans[n].Se = k;
            }
        ci.scan_info = scans;
        ci.num_scans = n;
    }
    jpeg_start_compress(&ci, TRUE);
    if (opts->icc != NULL)
        jpeg_write_icc_profile(&ci, opts->icc->data, (unsigned)opts->icc->len);
    while (ci.next_scanline < ci.image_height) {
        JSAMPROW row = px->data + (size_t)ci.next_scanline * px->width * px->channels;
        jpeg_write_scanlines(&ci, &row, 1);
    }
    jpeg_finish_compress(&ci);
    jpeg_destroy_compress(&ci);
    free(scans);
    memset(out, 0, sizeof *out);
    buf_append(out, mem, mem_len);
    free(mem);
}

/* Appends a JPEG marker segment: ff, marker, length, payload (at most 65533 bytes). */
static void
jpeg_segment(struct gen_buf *out, unsigned char marker, const unsigned char *data, size_t len)
{
    unsigned char head[4] = {0xff, marker, (unsigned char)((len + 2) >> 8),
                             (unsigned char)(len + 2)};
    buf_append(out, head, sizeof head);
    buf_append(out, data, len);
}

void
gen_jpeg_extra(uint32_t w, uint32_t h, const struct gen_jpeg_extra *opts, struct gen_buf *out)
{
    struct img_pixels px;
    gen_pattern(&px, w, h, 3, GEN_COLOUR);
    struct gen_buf plain;
    gen_jpeg(&px, &(struct gen_jpeg){.progressive = opts->progressive}, &plain);
    img_pixels_cleanup(&px);
    unsigned char *pad = calloc(1, 65533);
    for (size_t i = 0; i < 65533; i++)
        pad[i] = (unsigned char)(i * 7 + 1);

    /* the segments before the first SOS as they are, the extras in front of the SOS */
    size_t i = 2;
    while (i + 4 <= plain.len && plain.data[i] == 0xff && plain.data[i + 1] != 0xda)
        i += 2 + ((size_t)plain.data[i + 2] << 8 | plain.data[i + 3]);
    memset(out, 0, sizeof *out);
    buf_append(out, plain.data, i);
    for (unsigned k = 0; k < opts->app_before; k++) {
        jpeg_segment(out, opts->app_marker ? opts->app_marker : 0xe2, pad, opts->app_bytes);
    }
    for (unsigned k = 0; k < opts->icc_parts; k++) {
        memcpy(pad, "ICC_PROFILE", 12);
        pad[12] = (unsigned char)(k + 1);
        pad[13] = (unsigned char)opts->icc_parts;
        jpeg_segment(out, 0xe2, pad, 65533);
    }
    /* the scans: COM segments before every SOS but the first */
    static unsigned char com[1000];
    memset(com, 'c', sizeof com);
    size_t from = i;
    for (size_t j = i + 2; j + 1 < plain.len; j++) {
        if (plain.data[j] != 0xff || plain.data[j + 1] != 0xda)
            continue;
        buf_append(out, plain.data + from, j - from);
        for (unsigned k = 0; k < opts->com_between; k++)
            jpeg_segment(out, 0xfe, com, sizeof com);
        from = j;
    }
    buf_append(out, plain.data + from, plain.len - from);
    free(pad);
    gen_buf_free(&plain);
}

/* --- WebP --- */

void
gen_webp(const struct img_pixels *px, const struct gen_webp *opts, struct gen_buf *out)
{
    const unsigned ch = px->channels;
    const unsigned och = ch == 2 || ch == 4 ? 4 : 3;
    unsigned char *rgb = malloc((size_t)px->width * px->height * och);
    for (size_t i = 0; i < (size_t)px->width * px->height; i++) {
        const unsigned char *s = px->data + i * ch;
        unsigned char *d = rgb + i * och;
        d[0] = s[0];
        d[1] = ch >= 3 ? s[1] : s[0];
        d[2] = ch >= 3 ? s[2] : s[0];
        if (och == 4)
            d[3] = s[ch - 1];
    }
    WebPConfig cfg;
    WebPPicture pic;
    WebPMemoryWriter wr;
    WebPConfigInit(&cfg);
    cfg.lossless = opts->lossless;
    cfg.quality = (float)(opts->quality ? opts->quality : 90);
    cfg.exact = 1;
    WebPPictureInit(&pic);
    pic.width = (int)px->width;
    pic.height = (int)px->height;
    pic.use_argb = 1;
    WebPMemoryWriterInit(&wr);
    pic.writer = WebPMemoryWrite;
    pic.custom_ptr = &wr;
    int ok = och == 4 ? WebPPictureImportRGBA(&pic, rgb, (int)(px->width * 4))
                      : WebPPictureImportRGB(&pic, rgb, (int)(px->width * 3));
    if (!ok || !WebPEncode(&cfg, &pic))
        fail_msg("gen: WebPEncode failed (%d)", pic.error_code);
    WebPPictureFree(&pic);
    free(rgb);
    memset(out, 0, sizeof *out);
    if (opts->icc == NULL) {
        buf_append(out, wr.mem, wr.size);
        WebPMemoryWriterClear(&wr);
        return;
    }
    WebPData image = {wr.mem, wr.size}, icc = {opts->icc->data, opts->icc->len}, assembled;
    WebPMux *mux = WebPMuxCreate(&image, 1);
    if (mux == NULL || WebPMuxSetChunk(mux, "ICCP", &icc, 1) != WEBP_MUX_OK ||
        WebPMuxAssemble(mux, &assembled) != WEBP_MUX_OK)
        fail_msg("gen: WebPMux failed");
    buf_append(out, assembled.bytes, assembled.size);
    WebPDataClear(&assembled);
    WebPMuxDelete(mux);
    WebPMemoryWriterClear(&wr);
}

/* Appends a RIFF chunk (with its pad byte). */
static void
riff_chunk(struct gen_buf *out, const char id[4], const unsigned char *data, size_t len)
{
    unsigned char head[8];
    memcpy(head, id, 4);
    for (int i = 0; i < 4; i++)
        head[4 + i] = (unsigned char)(len >> (8 * i));
    buf_append(out, head, sizeof head);
    buf_append(out, data, len);
    if (len & 1)
        buf_append(out, "", 1);
}

void
gen_webp_extra(uint32_t w, uint32_t h, const struct gen_webp_extra *opts, struct gen_buf *out)
{
    struct img_pixels px;
    gen_pattern(&px, w, h, 3, GEN_COLOUR);
    struct gen_buf plain;
    gen_webp(&px, &(struct gen_webp){.lossless = true}, &plain);
    img_pixels_cleanup(&px);
    if (plain.len < 25 || memcmp(plain.data + 12, "VP8L", 4) != 0)
        fail_msg("gen: libwebp wrote no simple lossless file");
    size_t vp8l_len = (size_t)plain.data[16] | (size_t)plain.data[17] << 8 |
                      (size_t)plain.data[18] << 16 | (size_t)plain.data[19] << 24;
    unsigned char *vp8l = plain.data + 20;
    uint32_t cw = opts->claim_w ? opts->claim_w : w, chh = opts->claim_h ? opts->claim_h : h;
    if (opts->claim_w || opts->claim_h) { /* 14 bits width - 1, 14 bits height - 1, then 4 more */
        uint32_t bits = (uint32_t)vp8l[1] | (uint32_t)vp8l[2] << 8 | (uint32_t)vp8l[3] << 16 |
                        (uint32_t)vp8l[4] << 24;
        bits = (bits & 0xf0000000u) | ((chh - 1) & 0x3fff) << 14 | ((cw - 1) & 0x3fff);
        for (int i = 0; i < 4; i++)
            vp8l[1 + i] = (unsigned char)(bits >> (8 * i));
    }
    /* flags (ICC 0x20, EXIF 0x08), 3 reserved bytes, canvas width and height less one */
    unsigned char vp8x[10] = {
        (unsigned char)((opts->icc ? 0x20 : 0) | (opts->exif_bytes ? 0x08 : 0))};
    for (int i = 0; i < 3; i++) {
        vp8x[4 + i] = (unsigned char)((cw - 1) >> (8 * i));
        vp8x[7 + i] = (unsigned char)((chh - 1) >> (8 * i));
    }
    struct gen_buf body = {0};
    buf_append(&body, "WEBP", 4);
    riff_chunk(&body, "VP8X", vp8x, sizeof vp8x);
    if (opts->icc != NULL)
        riff_chunk(&body, "ICCP", opts->icc->data, opts->icc->len);
    if (opts->exif_bytes > 0) {
        unsigned char *exif = malloc(opts->exif_bytes);
        for (size_t i = 0; i < opts->exif_bytes; i++)
            exif[i] = (unsigned char)(i * 13 + 5);
        riff_chunk(&body, "EXIF", exif, opts->exif_bytes);
        free(exif);
    }
    riff_chunk(&body, "VP8L", vp8l, vp8l_len);
    memset(out, 0, sizeof *out);
    unsigned char head[8] = {'R', 'I', 'F', 'F'};
    for (int i = 0; i < 4; i++)
        head[4 + i] = (unsigned char)(body.len >> (8 * i));
    buf_append(out, head, sizeof head);
    buf_append(out, body.data, body.len);
    gen_buf_free(&body);
    gen_buf_free(&plain);
}

void
gen_webp_animated(struct gen_buf *out)
{
    WebPAnimEncoderOptions eo;
    WebPConfig cfg;
    WebPPicture pic;
    WebPData data;
    WebPAnimEncoderOptionsInit(&eo);
    WebPConfigInit(&cfg);
    WebPPictureInit(&pic);
    pic.width = pic.height = 16;
    pic.use_argb = 1;
    WebPPictureAlloc(&pic);
    WebPAnimEncoder *enc = WebPAnimEncoderNew(16, 16, &eo);
    for (int frame = 0; frame < 2; frame++) {
        for (int i = 0; i < 16 * 16; i++)
            pic.argb[i] = frame ? 0xff00ff00u : 0xffff0000u;
        if (!WebPAnimEncoderAdd(enc, &pic, frame * 100, &cfg))
            fail_msg("gen: WebPAnimEncoderAdd");
    }
    WebPAnimEncoderAdd(enc, NULL, 200, NULL);
    if (!WebPAnimEncoderAssemble(enc, &data))
        fail_msg("gen: WebPAnimEncoderAssemble");
    memset(out, 0, sizeof *out);
    buf_append(out, data.bytes, data.size);
    WebPDataClear(&data);
    WebPAnimEncoderDelete(enc);
    WebPPictureFree(&pic);
}

/* --- files --- */

int
gen_fd(const struct gen_buf *b)
{
    const char *dir = getenv("TMPDIR");
    char path[4096];
    snprintf(path, sizeof path, "%s/idmat-img-XXXXXX", dir != NULL && *dir ? dir : "/tmp");
    int fd = mkstemp(path);
    if (fd < 0)
        fail_msg("gen: mkstemp %s", path);
    unlink(path);
    if (b != NULL && b->len > 0 && write(fd, b->data, b->len) != (ssize_t)b->len)
        fail_msg("gen: write");
    lseek(fd, 0, SEEK_SET);
    return fd;
}

void
gen_slurp(int fd, struct gen_buf *out)
{
    unsigned char chunk[65536];
    ssize_t n;
    off_t off = 0;
    memset(out, 0, sizeof *out);
    while ((n = pread(fd, chunk, sizeof chunk, off)) > 0) {
        buf_append(out, chunk, (size_t)n);
        off += n;
    }
}

void
gen_make(const struct gen_recipe *r, struct gen_buf *out, struct img_pixels *px)
{
    struct img_pixels src;
    struct gen_buf icc = {0}, file;
    gen_pattern(&src, r->w, r->h, r->ch, r->pattern);
    gen_profile(r->profile, &icc);
    const struct gen_buf *picc = r->profile != GEN_PROFILE_NONE ? &icc : NULL;
    switch (r->format) {
    case IMG_FORMAT_PNG: {
        struct gen_png o = r->png;
        o.icc = picc;
        gen_png(&src, &o, &file);
        break;
    }
    case IMG_FORMAT_JPEG: {
        struct gen_jpeg o = r->jpeg;
        o.icc = picc;
        gen_jpeg(&src, &o, &file);
        break;
    }
    case IMG_FORMAT_WEBP: {
        struct gen_webp o = r->webp;
        o.icc = picc;
        gen_webp(&src, &o, &file);
        break;
    }
    default:
        fail_msg("gen: no format");
    }
    gen_buf_free(&icc);
    *out = file;
    size_t cut = r->cut < 0 ? (size_t)-r->cut : (size_t)r->cut;
    if (cut >= out->len)
        fail_msg("gen: cut %ld of a %zu-byte file", r->cut, out->len);
    if (r->cut > 0)
        out->len = cut;
    else if (r->cut < 0)
        out->len -= cut;
    if (px != NULL)
        *px = src;
    else
        img_pixels_cleanup(&src);
}

double
gen_mean_abs_diff(const struct img_pixels *a, const struct img_pixels *b)
{
    size_t n = (size_t)a->width * a->height * a->channels;
    double sum = 0;
    for (size_t i = 0; i < n; i++)
        sum += abs(a->data[i] - b->data[i]);
    return sum / (double)n;
}
