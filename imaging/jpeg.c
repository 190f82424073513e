/*
 * JPEG decode and encode with libjpeg(-turbo). Every libjpeg error and every warning that can
 * mean damaged pixels (premature end of file, bad Huffman code, ...) longjmps back to the setjmp
 * of this call: a file decodes completely or not at all. A progress monitor counts scans and
 * stops past the cap (libjpeg-turbo 2.1 has no scan limit of its own). No marker is saved by
 * libjpeg (the ICC profile is read from the file by offset, capped), so every APPn and COM
 * segment, wherever it is, is skipped unread; libjpeg's whole-image buffers are capped by what
 * the header's size needs. All state lives in a heap job struct; libjpeg's message output is
 * silenced.
 */
#include "img_internal.h"

#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jerror.h>
#include <jpeglib.h>

struct jpeg_job {
    struct jpeg_error_mgr err;
    struct jpeg_progress_mgr progress;
    jmp_buf jmp;
    enum img_result fail; /* set before the longjmp */
    unsigned max_scans;
    union {
        struct jpeg_decompress_struct d;
        struct jpeg_compress_struct c;
    } ci;
    union {
        struct jpeg_source_mgr src;
        struct jpeg_destination_mgr dst;
    } io;
    int out_fd;
    bool created;         /* row reader/writer: the libjpeg object exists (destroy it) */
    bool broken;          /* row reader/writer: libjpeg failed; only destroy is allowed */
    unsigned char *row;   /* row reader: the scanline handed out */
    struct img_reader rd; /* decode: input window; encode: rd.buf is the output buffer */
};

static void
job_fail(j_common_ptr ci, enum img_result why)
{
    struct jpeg_job *job = ci->client_data;
    if (job->fail == IMG_OK)
        job->fail = why;
    longjmp(job->jmp, 1);
}

static void
job_error_exit(j_common_ptr ci)
{
    job_fail(ci, ci->err->msg_code == JERR_OUT_OF_MEMORY ? IMG_NOMEM : IMG_CORRUPT);
}

static void
job_emit_message(j_common_ptr ci, int level)
{
    /* Negative levels are warnings. These three concern metadata only; every other warning
     * (JWRN_JPEG_EOF, JWRN_HIT_MARKER, JWRN_HUFF_BAD_CODE, ...) means damaged pixels. */
    int code = ci->err->msg_code;
    if (level < 0 && code != JWRN_JFIF_MAJOR && code != JWRN_ADOBE_XFORM && code != JWRN_BOGUS_ICC)
        job_fail(ci, IMG_CORRUPT);
}

static void
job_output_message(j_common_ptr ci)
{
}

static void
job_progress(j_common_ptr ci)
{
    struct jpeg_job *job = ci->client_data;
    if (ci->is_decompressor && (unsigned)((j_decompress_ptr)ci)->input_scan_number > job->max_scans)
        job_fail(ci, IMG_TOO_COMPLEX);
}

static void
src_init(j_decompress_ptr ci)
{
}

static boolean
src_fill(j_decompress_ptr ci)
{
    static const JOCTET eoi[2] = {0xff, JPEG_EOI};
    struct jpeg_job *job = ci->client_data;
    size_t n = img_reader_fill(&job->rd);
    if (n == 0) {
        if (job->rd.io != IMG_OK)
            job->fail = IMG_IO;
        WARNMS(ci, JWRN_JPEG_EOF); /* longjmps via job_emit_message */
        ci->src->next_input_byte = eoi;
        ci->src->bytes_in_buffer = 2;
        return TRUE;
    }
    ci->src->next_input_byte = job->rd.buf;
    ci->src->bytes_in_buffer = n;
    return TRUE;
}

static void
src_skip(j_decompress_ptr ci, long count)
{
    struct jpeg_job *job = ci->client_data;
    if (count <= 0)
        return;
    if ((size_t)count <= ci->src->bytes_in_buffer) {
        ci->src->next_input_byte += count;
        ci->src->bytes_in_buffer -= (size_t)count;
        return;
    }
    job->rd.next += (size_t)count - ci->src->bytes_in_buffer; /* seek: the next fill reads there */
    ci->src->bytes_in_buffer = 0;
}

static void
src_term(j_decompress_ptr ci)
{
}

/* libjpeg's error manager and our callbacks, shared by decode and encode. */
static struct jpeg_error_mgr *
job_errors(struct jpeg_job *job)
{
    jpeg_std_error(&job->err);
    job->err.error_exit = job_error_exit;
    job->err.emit_message = job_emit_message;
    job->err.output_message = job_output_message;
    return &job->err;
}

/* The APP2 ICC_PROFILE segments before the first scan, by sequence number (1..count). */
struct icc_parts {
    unsigned count; /* what the segments say (all must agree); 0 while none was seen */
    bool bad;       /* a segment out of range, repeated or disagreeing: no profile */
    uint64_t total; /* profile bytes */
    struct {
        uint64_t off; /* of the profile bytes in the file; 0: not seen */
        uint32_t len;
    } part[256];
};

static enum img_result
icc_part_visit(void *ctx, const struct img_chunk *c, bool *stop)
{
    struct icc_parts *p = ctx;
    if (c->id == 0xda) { /* the first scan: an ICC profile comes before it */
        *stop = true;
        return IMG_OK;
    }
    if (c->id != 0xe2 || c->data_len < 14 || memcmp(c->head, "ICC_PROFILE", 12) != 0)
        return IMG_OK;
    unsigned seq = c->head[12], count = c->head[13];
    if (seq == 0 || seq > count || (p->count != 0 && count != p->count) || p->part[seq].off != 0) {
        p->bad = true;
        return IMG_OK;
    }
    p->count = count;
    p->part[seq].off = c->data_off + 14;
    p->part[seq].len = c->data_len - 14;
    p->total += c->data_len - 14;
    return IMG_OK;
}

/*
 * The embedded ICC profile into px->icc, assembled as jpeg_read_icc_profile does (all segments
 * present and consistent, else none), but read by offset from the file and only when it is at
 * most IMG_MAX_ICC_BYTES: libjpeg's jpeg_save_markers would keep every APP2 segment of the file
 * in memory, up to 64 KiB each. No profile, a malformed or a too large one leaves px->icc NULL.
 */
static enum img_result
jpeg_take_icc(const struct img_in *in, struct img_pixels *px)
{
    struct icc_parts *p = calloc(1, sizeof *p);
    if (p == NULL)
        return IMG_NOMEM;
    enum img_result r = img_walk(in, IMG_FORMAT_JPEG, icc_part_visit, p);
    bool usable = r == IMG_OK && !p->bad && p->total > 0 && p->total <= IMG_MAX_ICC_BYTES;
    for (unsigned seq = 1; usable && seq <= p->count; seq++)
        usable = p->part[seq].off != 0;
    if (usable) {
        if ((px->icc = malloc((size_t)p->total)) == NULL)
            r = IMG_NOMEM;
        size_t at = 0;
        for (unsigned seq = 1; r == IMG_OK && seq <= p->count; seq++) {
            r = img_in_read(in, p->part[seq].off, px->icc + at, p->part[seq].len);
            at += p->part[seq].len;
        }
        px->icc_len = (size_t)p->total;
        if (r != IMG_OK) {
            free(px->icc);
            px->icc = NULL;
            px->icc_len = 0;
        }
    }
    free(p);
    return r;
}

/* Creates the decompressor and reads the header up to the output size (inside the caller's
 * setjmp). */
static void
jpeg_decode_setup(struct jpeg_job *job, const struct img_info *info, unsigned scale_denom)
{
    j_decompress_ptr ci = &job->ci.d;
    ci->client_data = job; /* kept by jpeg_create_decompress, needed if it fails */
    jpeg_create_decompress(ci);
    job->io.src = (struct jpeg_source_mgr){.init_source = src_init,
                                           .fill_input_buffer = src_fill,
                                           .skip_input_data = src_skip,
                                           .resync_to_restart = jpeg_resync_to_restart,
                                           .term_source = src_term};
    ci->src = &job->io.src;
    job->progress.progress_monitor = job_progress;
    ci->progress = &job->progress;

    if (jpeg_read_header(ci, TRUE) != JPEG_HEADER_OK || ci->image_width != info->width ||
        ci->image_height != info->height)
        job_fail((j_common_ptr)ci, IMG_CORRUPT);
    /* A progressive or multi-scan file makes libjpeg buffer the whole image's coefficients
     * (2 bytes a sample, each component at most full size, rows and columns padded to whole
     * MCUs); everything else is a few rows. Without a backing store libjpeg refuses
     * (JERR_NO_BACKING_STORE) what does not fit under this cap. */
    uint64_t coef = ((uint64_t)info->width + 64) * ((uint64_t)info->height + 64) * 2u *
                    (unsigned)ci->num_components;
    ci->mem->max_memory_to_use = (long)(coef + 16u * 1024u * 1024u);
    if (ci->num_components == 4 || ci->jpeg_color_space == JCS_CMYK ||
        ci->jpeg_color_space == JCS_YCCK)
        job_fail((j_common_ptr)ci, IMG_CMYK);
    ci->out_color_space = ci->num_components == 1 ? JCS_GRAYSCALE : JCS_RGB;
    ci->scale_num = 1;
    ci->scale_denom = scale_denom;
}

/* jpeg_start_decompress and the output size check (inside the caller's setjmp). */
static void
jpeg_decode_start(struct jpeg_job *job, const struct img_info *info)
{
    j_decompress_ptr ci = &job->ci.d;
    jpeg_start_decompress(ci); /* a progressive file is read whole here, scans counted */
    if ((unsigned)ci->output_components != info->channels)
        job_fail((j_common_ptr)ci, IMG_CORRUPT);
}

static enum img_result
jpeg_decode_job(struct jpeg_job *job, const struct img_info *info, unsigned scale_denom,
                struct img_pixels *px)
{
    j_decompress_ptr ci = &job->ci.d;
    ci->err = job_errors(job);
    if (setjmp(job->jmp)) {
        jpeg_destroy_decompress(ci);
        return job->fail != IMG_OK ? job->fail : IMG_CORRUPT;
    }
    jpeg_decode_setup(job, info, scale_denom);
    jpeg_decode_start(job, info);
    px->width = ci->output_width;
    px->height = ci->output_height;
    px->channels = (unsigned)ci->output_components;
    size_t stride = (size_t)px->width * px->channels;
    if ((px->data = malloc(stride * px->height)) == NULL)
        job_fail((j_common_ptr)ci, IMG_NOMEM);
    while (ci->output_scanline < ci->output_height) {
        JSAMPROW row = px->data + stride * ci->output_scanline;
        jpeg_read_scanlines(ci, &row, 1);
    }
    jpeg_finish_decompress(ci); /* reads to EOI: a cut tail is a warning, hence an error */
    jpeg_destroy_decompress(ci);
    return IMG_OK;
}

enum img_result
img_jpeg_decode(const struct img_in *in, const struct img_info *info,
                const struct img_limits *limits, unsigned scale_denom, struct img_pixels *px)
{
    struct jpeg_job *job = calloc(1, sizeof *job);
    if (job == NULL)
        return IMG_NOMEM;
    job->max_scans = limits->max_scans;
    img_reader_init(&job->rd, in, 0);
    enum img_result r = jpeg_decode_job(job, info, scale_denom, px);
    free(job);
    if (r == IMG_OK && (info->colour & IMG_TAG_ICC))
        r = jpeg_take_icc(in, px);
    return r;
}

/*
 * The row reader: the job lives on the heap between calls, and every call that enters libjpeg
 * sets its own setjmp first (a longjmp may only return into a frame that is still active).
 * After a failure the decompressor is only destroyed.
 */
enum img_result
img_jpeg_rows_open(struct img_rows *rows, const struct img_info *info,
                   const struct img_limits *limits, unsigned scale_denom, bool want_icc)
{
    struct jpeg_job *job = calloc(1, sizeof *job);
    if (job == NULL)
        return IMG_NOMEM;
    rows->job = job;
    job->max_scans = limits->max_scans;
    img_reader_init(&job->rd, &rows->in, 0);
    j_decompress_ptr ci = &job->ci.d;
    ci->err = job_errors(job);
    if (setjmp(job->jmp)) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_CORRUPT;
    }
    job->created = true;
    jpeg_decode_setup(job, info, scale_denom);
    jpeg_decode_start(job, info);
    rows->width = ci->output_width;
    rows->height = ci->output_height;
    rows->channels = (unsigned)ci->output_components;
    if ((job->row = malloc((size_t)rows->width * rows->channels)) == NULL)
        job_fail((j_common_ptr)ci, IMG_NOMEM);
    if (want_icc && (info->colour & IMG_TAG_ICC))
        return jpeg_take_icc(&rows->in, &rows->whole);
    return IMG_OK;
}

enum img_result
img_jpeg_rows_next(struct img_rows *rows, const unsigned char **row)
{
    struct jpeg_job *job = rows->job;
    if (job->broken)
        return IMG_INVALID;
    if (setjmp(job->jmp)) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_CORRUPT;
    }
    JSAMPROW r = job->row;
    if (jpeg_read_scanlines(&job->ci.d, &r, 1) != 1)
        job_fail((j_common_ptr)&job->ci.d, IMG_CORRUPT);
    *row = job->row;
    return IMG_OK;
}

enum img_result
img_jpeg_rows_finish(struct img_rows *rows)
{
    struct jpeg_job *job = rows->job;
    if (job->broken)
        return IMG_INVALID;
    if (setjmp(job->jmp)) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_CORRUPT;
    }
    jpeg_finish_decompress(&job->ci.d); /* reads to EOI: a cut tail is refused */
    return IMG_OK;
}

void
img_jpeg_rows_cleanup(struct img_rows *rows)
{
    struct jpeg_job *job = rows->job;
    if (job == NULL)
        return;
    if (job->created)
        jpeg_destroy_decompress(&job->ci.d);
    free(job->row);
    free(job);
    rows->job = NULL;
}

static void
dst_init(j_compress_ptr ci)
{
    struct jpeg_job *job = ci->client_data;
    ci->dest->next_output_byte = job->rd.buf;
    ci->dest->free_in_buffer = sizeof job->rd.buf;
}

static boolean
dst_empty(j_compress_ptr ci)
{
    struct jpeg_job *job = ci->client_data;
    if (img_write_all(job->out_fd, job->rd.buf, sizeof job->rd.buf) != IMG_OK)
        job_fail((j_common_ptr)ci, IMG_IO);
    dst_init(ci);
    return TRUE;
}

static void
dst_term(j_compress_ptr ci)
{
    struct jpeg_job *job = ci->client_data;
    size_t n = sizeof job->rd.buf - ci->dest->free_in_buffer;
    if (img_write_all(job->out_fd, job->rd.buf, n) != IMG_OK)
        job_fail((j_common_ptr)ci, IMG_IO);
}

/* The row writer: the same discipline as the row reader (a setjmp per call). */
enum img_result
img_jpeg_writer_open(struct img_writer *wr, const struct img_encode_opts *opts, int out_fd)
{
    struct jpeg_job *job = calloc(1, sizeof *job);
    if (job == NULL)
        return IMG_NOMEM;
    wr->job = job;
    job->out_fd = out_fd;
    j_compress_ptr ci = &job->ci.c;
    ci->err = job_errors(job);
    if (setjmp(job->jmp)) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_INVALID;
    }
    ci->client_data = job;
    job->created = true;
    jpeg_create_compress(ci);
    job->io.dst = (struct jpeg_destination_mgr){.init_destination = dst_init,
                                                .empty_output_buffer = dst_empty,
                                                .term_destination = dst_term};
    ci->dest = &job->io.dst;
    ci->image_width = wr->width;
    ci->image_height = wr->height;
    ci->input_components = (int)wr->channels;
    ci->in_color_space = wr->channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
    jpeg_set_defaults(ci);
    jpeg_set_quality(ci, opts->quality != 0 ? opts->quality : 95, TRUE);
    /* Optimised Huffman tables make libjpeg buffer the whole image's coefficients for a
     * second pass; standard tables stream. */
    ci->optimize_coding = !opts->standard_huffman;
    if (opts->no_subsampling)
        for (int i = 0; i < ci->num_components; i++)
            ci->comp_info[i].h_samp_factor = ci->comp_info[i].v_samp_factor = 1;
    jpeg_start_compress(ci, TRUE);
    return IMG_OK;
}

enum img_result
img_jpeg_writer_put(struct img_writer *wr, const unsigned char *row)
{
    struct jpeg_job *job = wr->job;
    if (job->broken)
        return IMG_INVALID;
    if (setjmp(job->jmp)) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_INVALID;
    }
    JSAMPROW r = (JSAMPROW)row; /* libjpeg only reads it */
    jpeg_write_scanlines(&job->ci.c, &r, 1);
    return IMG_OK;
}

enum img_result
img_jpeg_writer_finish(struct img_writer *wr)
{
    struct jpeg_job *job = wr->job;
    if (job->broken)
        return IMG_INVALID;
    if (setjmp(job->jmp)) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_INVALID;
    }
    jpeg_finish_compress(&job->ci.c);
    return IMG_OK;
}

void
img_jpeg_writer_cleanup(struct img_writer *wr)
{
    struct jpeg_job *job = wr->job;
    if (job == NULL)
        return;
    if (job->created)
        jpeg_destroy_compress(&job->ci.c);
    free(job);
    wr->job = NULL;
}
