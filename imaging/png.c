/*
 * PNG decode and encode with libpng. Errors come back through a longjmp to the setjmp in the
 * function that started the libpng call; all state lives in a heap job struct, never in locals
 * changed after setjmp. libpng's default handlers print to stderr: ours stay silent. Every
 * ancillary chunk but iCCP (when the profile is wanted) is skipped unread by libpng, so that
 * text chunks are neither inflated nor kept: a file costs its pixels and its bytes.
 */
#include "img_internal.h"

#include <png.h>
#include <stdlib.h>
#include <string.h>

struct png_job {
    enum img_result fail; /* set before libpng longjmps: IMG_IO, IMG_NOMEM, or IMG_CORRUPT */
    int out_fd;
    struct img_pixels *px;
    png_bytep *rows;
    /* Row reader and writer: the libpng objects live between calls; after a failure they are
     * only destroyed. */
    png_structp png;
    png_infop pi;
    bool broken;
    unsigned char *row;
    /* IDAT bytes read, and where they stood once the last row was decoded: what follows is
     * the end of the zlib stream, which libpng inflates whole to check it. */
    uint32_t height;
    uint64_t idat;
    uint64_t idat_at_end;
    bool pixels_done;
    struct img_reader rd;
};

/* IDAT data allowed after the last row: the zlib stream's end is a few bytes; more is data
 * no pixel needs, which libpng would still inflate (up to 1032 bytes per byte). */
#define PNG_IDAT_TAIL_MAX (16u * 1024u)

static void
png_job_error(png_structp png, png_const_charp msg)
{
    struct png_job *job = png_get_error_ptr(png);
    if (job->fail == IMG_OK)
        job->fail = strstr(msg, "memory") != NULL ? IMG_NOMEM : IMG_CORRUPT;
    png_longjmp(png, 1);
}

static void
png_job_warning(png_structp png, png_const_charp msg)
{
    /* Warnings (bad ancillary CRC, benign errors) leave the pixels intact: ignored. */
}

static void
png_job_read(png_structp png, png_bytep data, size_t len)
{
    struct png_job *job = png_get_io_ptr(png);
    if ((png_get_io_state(png) & PNG_IO_MASK_LOC) == PNG_IO_CHUNK_DATA &&
        png_get_io_chunk_type(png) == IMG_FOURCC('I', 'D', 'A', 'T')) {
        /* libpng finishes the zlib stream from within the call that decodes the last row: past
         * the last pass (interlaced) or the last row (not) */
        if (!job->pixels_done && (png_get_current_pass_number(png) >= 7 ||
                                  png_get_current_row_number(png) >= job->height)) {
            job->pixels_done = true;
            job->idat_at_end = job->idat;
        }
        job->idat += len;
        if (job->pixels_done && job->idat - job->idat_at_end > PNG_IDAT_TAIL_MAX) {
            job->fail = IMG_CORRUPT;
            png_error(png, "image data past the last row");
        }
    }
    if (img_reader_read(&job->rd, data, len) < len) {
        job->fail = job->rd.io != IMG_OK ? IMG_IO : IMG_CORRUPT;
        png_error(png, "truncated");
    }
}

static void
png_job_write(png_structp png, png_bytep data, size_t len)
{
    struct png_job *job = png_get_io_ptr(png);
    if (img_write_all(job->out_fd, data, len) != IMG_OK) {
        job->fail = IMG_IO;
        png_error(png, "write failed");
    }
}

static void
png_job_flush(png_structp png)
{
}

/* Takes a copy of the inflated iCCP profile, which libpng keeps only while png lives. */
static void
png_take_icc(png_structp png, png_infop pi, struct png_job *job)
{
    png_charp name;
    int compression;
    png_bytep profile;
    png_uint_32 len;
    if (!png_get_iCCP(png, pi, &name, &compression, &profile, &len) || len == 0)
        return;
    if ((job->px->icc = malloc(len)) == NULL) {
        job->fail = IMG_NOMEM;
        png_error(png, "out of memory");
    }
    memcpy(job->px->icc, profile, len);
    job->px->icc_len = len;
}

/*
 * What libpng may spend besides the pixels. By default it inflates every zTXt/iTXt chunk (up
 * to 8 MB each) and keeps every text chunk (up to 1000): a 2 MB file of zTXt chunks cost
 * gigabytes. Here every chunk libpng knows, except the critical ones and tRNS, is discarded
 * after its CRC is checked, unread (NEVER: no inflate, no copy); iCCP alone is processed when
 * want_icc, its inflated profile capped at IMG_MAX_ICC_BYTES (a larger one is dropped with a
 * warning, so the image decodes without it). The cache limit bounds what is kept should a
 * chunk still be stored.
 */
static void
png_job_bound(png_structp png, bool want_icc)
{
    static const png_byte iccp[] = "iCCP";
    png_set_keep_unknown_chunks(png, PNG_HANDLE_CHUNK_NEVER, NULL, -1);
    if (want_icc)
        png_set_keep_unknown_chunks(png, PNG_HANDLE_CHUNK_AS_DEFAULT, iccp, 1);
    png_set_chunk_cache_max(png, 32);
    png_set_chunk_malloc_max(png, IMG_MAX_ICC_BYTES);
}

static enum img_result
png_decode_job(struct png_job *job, const struct img_info *info)
{
    png_structp png =
        png_create_read_struct(PNG_LIBPNG_VER_STRING, job, png_job_error, png_job_warning);
    if (png == NULL)
        return IMG_NOMEM;
    png_infop pi = png_create_info_struct(png);
    if (pi == NULL) {
        png_destroy_read_struct(&png, NULL, NULL);
        return IMG_NOMEM;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_read_struct(&png, &pi, NULL);
        return job->fail != IMG_OK ? job->fail : IMG_CORRUPT;
    }
    png_set_read_fn(png, job, png_job_read);
    png_set_user_limits(png, info->width, info->height); /* the file cannot grow past the probe */
    png_job_bound(png, (info->colour & IMG_TAG_ICC) != 0);
    png_read_info(png, pi);
    png_take_icc(png, pi, job);

    png_set_expand(png);   /* palette to RGB, grey below 8 bits to 8, tRNS to alpha */
    png_set_scale_16(png); /* 16 to 8 bits, rounded */
    png_set_interlace_handling(png);
    png_read_update_info(png, pi);

    struct img_pixels *px = job->px;
    px->width = png_get_image_width(png, pi);
    px->height = png_get_image_height(png, pi);
    px->channels = png_get_channels(png, pi);
    size_t stride = (size_t)px->width * px->channels;
    if (px->width != info->width || px->height != info->height || px->channels != info->channels ||
        png_get_rowbytes(png, pi) != stride) {
        job->fail = IMG_CORRUPT; /* e.g. a malformed tRNS that libpng dropped */
        png_error(png, "inconsistent header");
    }
    px->data = malloc(stride * px->height);
    job->rows = malloc(sizeof *job->rows * px->height);
    if (px->data == NULL || job->rows == NULL) {
        job->fail = IMG_NOMEM;
        png_error(png, "out of memory");
    }
    for (uint32_t y = 0; y < px->height; y++)
        job->rows[y] = px->data + stride * y;
    png_read_image(png, job->rows);
    png_read_end(png, NULL); /* trailing chunks, CRCs and IEND: a cut file is refused */
    png_destroy_read_struct(&png, &pi, NULL);
    return IMG_OK;
}

enum img_result
img_png_decode(const struct img_in *in, const struct img_info *info, struct img_pixels *px)
{
    struct png_job *job = calloc(1, sizeof *job);
    if (job == NULL)
        return IMG_NOMEM;
    job->px = px;
    job->height = info->height;
    img_reader_init(&job->rd, in, 0);
    enum img_result r = png_decode_job(job, info);
    free(job->rows);
    free(job);
    return r;
}

/*
 * The row reader, for non-interlaced files (an interlaced one needs the whole image: the
 * caller decodes it whole instead). Every call that enters libpng sets its own setjmp.
 */
enum img_result
img_png_rows_open(struct img_rows *rows, const struct img_info *info, bool want_icc)
{
    struct png_job *job = calloc(1, sizeof *job);
    if (job == NULL)
        return IMG_NOMEM;
    rows->job = job;
    job->height = info->height;
    if (want_icc && (info->colour & IMG_TAG_ICC))
        job->px = &rows->whole; /* where png_take_icc puts the profile */
    img_reader_init(&job->rd, &rows->in, 0);
    job->png = png_create_read_struct(PNG_LIBPNG_VER_STRING, job, png_job_error, png_job_warning);
    if (job->png == NULL || (job->pi = png_create_info_struct(job->png)) == NULL)
        return IMG_NOMEM;
    png_structp png = job->png;
    png_infop pi = job->pi;
    if (setjmp(png_jmpbuf(png))) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_CORRUPT;
    }
    png_set_read_fn(png, job, png_job_read);
    png_set_user_limits(png, info->width, info->height);
    png_job_bound(png, job->px != NULL); /* derivatives need no profile; the upload check does */
    png_read_info(png, pi);
    if (job->px != NULL)
        png_take_icc(png, pi, job);
    png_set_expand(png);
    png_set_scale_16(png);
    png_read_update_info(png, pi);
    rows->width = png_get_image_width(png, pi);
    rows->height = png_get_image_height(png, pi);
    rows->channels = png_get_channels(png, pi);
    size_t stride = (size_t)rows->width * rows->channels;
    if (rows->width != info->width || rows->height != info->height ||
        rows->channels != info->channels || png_get_rowbytes(png, pi) != stride ||
        png_get_interlace_type(png, pi) != PNG_INTERLACE_NONE) {
        job->fail = IMG_CORRUPT;
        png_error(png, "inconsistent header");
    }
    if ((job->row = malloc(stride)) == NULL) {
        job->fail = IMG_NOMEM;
        png_error(png, "out of memory");
    }
    return IMG_OK;
}

enum img_result
img_png_rows_next(struct img_rows *rows, const unsigned char **row)
{
    struct png_job *job = rows->job;
    if (job->broken)
        return IMG_INVALID;
    if (setjmp(png_jmpbuf(job->png))) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_CORRUPT;
    }
    png_read_row(job->png, job->row, NULL);
    *row = job->row;
    return IMG_OK;
}

enum img_result
img_png_rows_finish(struct img_rows *rows)
{
    struct png_job *job = rows->job;
    if (job->broken)
        return IMG_INVALID;
    if (setjmp(png_jmpbuf(job->png))) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_CORRUPT;
    }
    png_read_end(job->png, NULL); /* trailing chunks, CRCs and IEND: a cut file is refused */
    return IMG_OK;
}

void
img_png_rows_cleanup(struct img_rows *rows)
{
    struct png_job *job = rows->job;
    if (job == NULL)
        return;
    if (job->png != NULL)
        png_destroy_read_struct(&job->png, job->pi != NULL ? &job->pi : NULL, NULL);
    free(job->row);
    free(job);
    rows->job = NULL;
}

/* The row writer: the same discipline. */
enum img_result
img_png_writer_open(struct img_writer *wr, const struct img_encode_opts *opts, int out_fd)
{
    static const int colour_type[5] = {0, PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA,
                                       PNG_COLOR_TYPE_RGB, PNG_COLOR_TYPE_RGB_ALPHA};
    struct png_job *job = calloc(1, sizeof *job);
    if (job == NULL)
        return IMG_NOMEM;
    wr->job = job;
    job->out_fd = out_fd;
    job->png = png_create_write_struct(PNG_LIBPNG_VER_STRING, job, png_job_error, png_job_warning);
    if (job->png == NULL || (job->pi = png_create_info_struct(job->png)) == NULL)
        return IMG_NOMEM;
    png_structp png = job->png;
    if (setjmp(png_jmpbuf(png))) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_INVALID;
    }
    png_set_write_fn(png, job, png_job_write, png_job_flush);
    png_set_compression_buffer_size(png, IMG_READER_BUF); /* fewer, larger IDAT writes */
    if (opts->png_level != 0)
        png_set_compression_level(png, opts->png_level);
    png_set_IHDR(png, job->pi, wr->width, wr->height, 8, colour_type[wr->channels],
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, job->pi);
    return IMG_OK;
}

enum img_result
img_png_writer_put(struct img_writer *wr, const unsigned char *row)
{
    struct png_job *job = wr->job;
    if (job->broken)
        return IMG_INVALID;
    if (setjmp(png_jmpbuf(job->png))) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_INVALID;
    }
    png_write_row(job->png, row);
    return IMG_OK;
}

enum img_result
img_png_writer_finish(struct img_writer *wr)
{
    struct png_job *job = wr->job;
    if (job->broken)
        return IMG_INVALID;
    if (setjmp(png_jmpbuf(job->png))) {
        job->broken = true;
        return job->fail != IMG_OK ? job->fail : IMG_INVALID;
    }
    png_write_end(job->png, NULL);
    return IMG_OK;
}

void
img_png_writer_cleanup(struct img_writer *wr)
{
    struct png_job *job = wr->job;
    if (job == NULL)
        return;
    if (job->png != NULL)
        png_destroy_write_struct(&job->png, job->pi != NULL ? &job->pi : NULL);
    free(job);
    wr->job = NULL;
}
