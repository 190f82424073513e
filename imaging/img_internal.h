/*
 * img_internal: private to imaging/, never included from another folder. The byte source over
 * a descriptor (pread, so the caller's offset is untouched), a buffered sequential reader for
 * the decoders, the write side, the one container walker per format (JPEG segments, PNG chunks,
 * WebP RIFF chunks) that probe and ICC strip share, the per-format decode/encode entry points
 * behind img_decode.h and img_encode.h, and the row streaming (struct img_rows, struct
 * img_writer) that derivatives use so that no whole image is held. Everything here is per call
 * or per object; thread-safe.
 */
#ifndef IMG_INTERNAL_H
#define IMG_INTERNAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "img_decode.h"
#include "img_encode.h"

#define IMG_FOURCC(a, b, c, d)                                                                     \
    (((uint32_t)(a) << 24) | ((uint32_t)(b) << 16) | ((uint32_t)(c) << 8) | (uint32_t)(d))

/* A regular file read with pread. */
struct img_in {
    int fd;
    uint64_t size;
};

/* Fills *in for fd; IMG_IO unless fd is an open regular file. */
enum img_result img_in_open(int fd, struct img_in *in);
/* Exactly len bytes at off: IMG_CORRUPT when the file ends first (truncation), IMG_IO. */
enum img_result img_in_read(const struct img_in *in, uint64_t off, void *buf, size_t len);
/* Copies len bytes at off to out_fd. */
enum img_result img_in_copy(const struct img_in *in, uint64_t off, uint64_t len, int out_fd);

/* A buffered sequential reader over an img_in, for libpng and libjpeg. */
#define IMG_READER_BUF (64u * 1024u)
struct img_reader {
    const struct img_in *in;
    uint64_t next;      /* file offset of the byte after buf[len] */
    size_t pos;         /* first unread byte in buf */
    size_t len;         /* valid bytes in buf */
    enum img_result io; /* IMG_IO after a read error, else IMG_OK */
    unsigned char buf[IMG_READER_BUF];
};
void img_reader_init(struct img_reader *r, const struct img_in *in, uint64_t start);
/* Refills buf from the file (pos = 0); returns the bytes now available, 0 at end or error. */
size_t img_reader_fill(struct img_reader *r);
/* Copies up to n bytes to dst; returns how many (fewer only at end of file or error). */
size_t img_reader_read(struct img_reader *r, void *dst, size_t n);

/* Writes all of buf to fd (EINTR retried). */
enum img_result img_write_all(int fd, const void *buf, size_t len);

/* One JPEG segment, PNG chunk or WebP chunk. */
struct img_chunk {
    uint64_t off;      /* first byte of its header in the file */
    uint64_t size;     /* on disk: header, data, PNG CRC, WebP pad; JPEG SOS: up to end of file */
    uint64_t data_off; /* first data byte */
    uint32_t data_len; /* data bytes (JPEG: segment length - 2; SOS: its header only) */
    uint32_t id;       /* PNG/WebP: IMG_FOURCC of the type; JPEG: the marker byte (0xe2 APP2) */
    size_t head_len;   /* bytes in head: min(data_len, sizeof head) */
    unsigned char head[32]; /* the first data bytes */
};

/* Visits one chunk; set *stop to end the walk early. A non-IMG_OK result ends it too. */
typedef enum img_result (*img_visit_fn)(void *ctx, const struct img_chunk *chunk, bool *stop);

/* Bytes before the first chunk: PNG signature 8, JPEG SOI 2, WebP RIFF header 12. */
uint64_t img_walk_start(enum img_format format);

/*
 * Calls visit for each chunk of the file in order. PNG: up to and including IEND (what follows
 * is ignored); JPEG: every marker segment up to the first SOS, which comes last and spans the
 * rest of the file; WebP: every chunk inside the RIFF size. IMG_CORRUPT when a chunk overruns
 * the file (truncation) or the structure is broken.
 */
enum img_result img_walk(const struct img_in *in, enum img_format format, img_visit_fn visit,
                         void *ctx);

/* Probe from the walker (probe.c), shared by img_probe_fd and img_decode_fd. */
enum img_result img_probe_in(const struct img_in *in, const struct img_limits *limits,
                             struct img_info *info);
/* limits with every zero field replaced by its default. */
struct img_limits img_limits_resolve(const struct img_limits *limits);

/* Per-format decoders: info is the successful probe; px is empty on entry and on failure. */
enum img_result img_png_decode(const struct img_in *in, const struct img_info *info,
                               struct img_pixels *px);
enum img_result img_jpeg_decode(const struct img_in *in, const struct img_info *info,
                                const struct img_limits *limits, unsigned scale_denom,
                                struct img_pixels *px);
enum img_result img_webp_decode(const struct img_in *in, const struct img_info *info,
                                struct img_pixels *px);

/*
 * Row streaming, for derivatives (no whole image in memory on either side).
 *
 * struct img_rows hands out decoded rows one at a time: JPEG and non-interlaced PNG straight
 * from the decoder; WebP and interlaced PNG are decoded whole first (held in whole) and then
 * handed out. img_rows_finish must follow the last row: it reads the rest of the file, so that
 * a cut or damaged tail is refused as by img_decode_fd. The struct must not move between open
 * and cleanup (the decoder points into it).
 */
struct img_rows {
    enum img_format format;
    uint32_t width; /* of the decoded rows (JPEG: after the DCT scale) */
    uint32_t height;
    unsigned channels;
    uint32_t next; /* rows handed out so far */
    struct img_in in;
    struct img_pixels whole; /* the decoded image when not streamed (whole.data NULL when
                                streamed; whole.icc the profile asked for either way) */
    void *job;               /* the per-format decoder between calls */
};

/* Probes fd against limits and opens the decoder; *info as from img_decode_fd. On failure
 * rows needs img_rows_cleanup all the same (safe on every state). */
enum img_result img_rows_open(int fd, const struct img_limits *limits,
                              const struct img_decode_opts *opts, struct img_info *info,
                              struct img_rows *rows);
/* The next row (width * channels bytes), valid until the next call. IMG_INVALID past the end. */
enum img_result img_rows_next(struct img_rows *rows, const unsigned char **row);
/* After the last row: the file's tail checked. */
enum img_result img_rows_finish(struct img_rows *rows);
void img_rows_cleanup(struct img_rows *rows);

/* want_icc: the embedded profile into rows->whole.icc, as img_decode_fd reads it. */
enum img_result img_jpeg_rows_open(struct img_rows *rows, const struct img_info *info,
                                   const struct img_limits *limits, unsigned scale_denom,
                                   bool want_icc);
enum img_result img_jpeg_rows_next(struct img_rows *rows, const unsigned char **row);
enum img_result img_jpeg_rows_finish(struct img_rows *rows);
void img_jpeg_rows_cleanup(struct img_rows *rows);
enum img_result img_png_rows_open(struct img_rows *rows, const struct img_info *info,
                                  bool want_icc);
enum img_result img_png_rows_next(struct img_rows *rows, const unsigned char **row);
enum img_result img_png_rows_finish(struct img_rows *rows);
void img_png_rows_cleanup(struct img_rows *rows);

/*
 * struct img_writer takes the rows of an image in order and encodes them: JPEG and PNG are
 * written to the descriptor as rows come; WebP collects them into its picture and encodes at
 * finish. img_encode is this over a whole image. After a failure only cleanup is allowed
 * (and safe on every state).
 */
struct img_writer {
    enum img_format format;
    uint32_t width;
    uint32_t height;
    unsigned channels;
    uint32_t next; /* rows taken so far */
    void *job;     /* the per-format encoder between calls */
};

/* Checks opts and the size as img_encode does (IMG_INVALID) and starts the file. */
enum img_result img_writer_open(struct img_writer *wr, const struct img_encode_opts *opts,
                                uint32_t width, uint32_t height, unsigned channels, int out_fd);
/* The next row (width * channels bytes; read only during the call). */
enum img_result img_writer_put(struct img_writer *wr, const unsigned char *row);
/* After the last row: the end of the file (WebP: the whole file) written. */
enum img_result img_writer_finish(struct img_writer *wr);
void img_writer_cleanup(struct img_writer *wr);

/* Per-format writers behind img_writer (opts and size already validated; wr's size set). */
enum img_result img_jpeg_writer_open(struct img_writer *wr, const struct img_encode_opts *opts,
                                     int out_fd);
enum img_result img_jpeg_writer_put(struct img_writer *wr, const unsigned char *row);
enum img_result img_jpeg_writer_finish(struct img_writer *wr);
void img_jpeg_writer_cleanup(struct img_writer *wr);
enum img_result img_png_writer_open(struct img_writer *wr, const struct img_encode_opts *opts,
                                    int out_fd);
enum img_result img_png_writer_put(struct img_writer *wr, const unsigned char *row);
enum img_result img_png_writer_finish(struct img_writer *wr);
void img_png_writer_cleanup(struct img_writer *wr);
enum img_result img_webp_writer_open(struct img_writer *wr, const struct img_encode_opts *opts,
                                     int out_fd);
enum img_result img_webp_writer_put(struct img_writer *wr, const unsigned char *row);
enum img_result img_webp_writer_finish(struct img_writer *wr);
void img_webp_writer_cleanup(struct img_writer *wr);

/* A growing malloc'd byte buffer (free(data) when done). */
struct img_membuf {
    unsigned char *data;
    size_t len;
    size_t cap;
};
/* img_encode of a WebP into memory: *out (empty on entry) holds the file on IMG_OK; on failure
 * it is freed and emptied. For the derivative's choice between lossy and lossless WebP. */
enum img_result img_webp_encode_mem(const struct img_pixels *px, const struct img_encode_opts *opts,
                                    struct img_membuf *out);

/* Big- and little-endian loads. */
static inline uint32_t
img_be32(const unsigned char *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

static inline uint32_t
img_be16(const unsigned char *p)
{
    return ((uint32_t)p[0] << 8) | p[1];
}

static inline uint32_t
img_le32(const unsigned char *p)
{
    return ((uint32_t)p[3] << 24) | ((uint32_t)p[2] << 16) | ((uint32_t)p[1] << 8) | p[0];
}

static inline uint32_t
img_le16(const unsigned char *p)
{
    return ((uint32_t)p[1] << 8) | p[0];
}

static inline uint32_t
img_le24(const unsigned char *p)
{
    return ((uint32_t)p[2] << 16) | ((uint32_t)p[1] << 8) | p[0];
}

#endif
