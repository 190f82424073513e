/*
 * PNG decode and encode with libpng. Errors come back through a longjmp to the setjmp in the
 * function that started the libpng call; all state lives in a heap job struct, never in locals
 * changed after setjmp. libpng's default handlers print to stderr: ours stay silent.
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
    struct img_reader rd;
};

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
    img_reader_init(&job->rd, in, 0);
    enum img_result r = png_decode_job(job, info);
    free(job->rows);
    free(job);
    return r;
}

static enum img_result
png_encode_job(struct png_job *job, const struct img_pixels *px)
{
    static const int colour_type[5] = {0, PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA,
                                       PNG_COLOR_TYPE_RGB, PNG_COLOR_TYPE_RGB_ALPHA};
    png_structp png =
        png_create_write_struct(PNG_LIBPNG_VER_STRING, job, png_job_error, png_job_warning);
    if (png == NULL)
        return IMG_NOMEM;
    png_infop pi = png_create_info_struct(png);
    if (pi == NULL) {
        png_destroy_write_struct(&png, NULL);
        return IMG_NOMEM;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &pi);
        return job->fail != IMG_OK ? job->fail : IMG_INVALID;
    }
    png_set_write_fn(png, job, png_job_write, png_job_flush);
    png_set_compression_buffer_size(png, IMG_READER_BUF); /* fewer, larger IDAT writes */
    png_set_IHDR(png, pi, px->width, px->height, 8, colour_type[px->channels], PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, pi);
    size_t stride = (size_t)px->width * px->channels;
    for (uint32_t y = 0; y < px->height; y++)
        png_write_row(png, px->data + stride * y);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &pi);
    return IMG_OK;
}

/* The job is on the heap: it holds a 64 KiB reader, and callers may run on small stacks. */
enum img_result
img_png_encode(const struct img_pixels *px, int out_fd)
{
    struct png_job *job = calloc(1, sizeof *job);
    if (job == NULL)
        return IMG_NOMEM;
    job->out_fd = out_fd;
    enum img_result r = png_encode_job(job, px);
    free(job);
    return r;
}
