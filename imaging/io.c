/* Descriptor I/O for imaging/: pread source, buffered reader, writes; see img_internal.h. */
#include "img_internal.h"

#include <errno.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

enum img_result
img_in_open(int fd, struct img_in *in)
{
    struct stat st;
    if (fd < 0 || fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))
        return IMG_IO;
    in->fd = fd;
    in->size = (uint64_t)st.st_size;
    return IMG_OK;
}

/* Up to len bytes at off; *got is short only at end of file. */
static enum img_result
in_pread(const struct img_in *in, uint64_t off, void *buf, size_t len, size_t *got)
{
    size_t done = 0;
    while (done < len) {
        ssize_t n = pread(in->fd, (char *)buf + done, len - done, (off_t)(off + done));
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0)
            return IMG_IO;
        if (n == 0)
            break;
        done += (size_t)n;
    }
    *got = done;
    return IMG_OK;
}

enum img_result
img_in_read(const struct img_in *in, uint64_t off, void *buf, size_t len)
{
    size_t got;
    enum img_result r = in_pread(in, off, buf, len, &got);
    if (r == IMG_OK && got < len)
        r = IMG_CORRUPT;
    return r;
}

enum img_result
img_in_copy(const struct img_in *in, uint64_t off, uint64_t len, int out_fd)
{
    unsigned char buf[IMG_READER_BUF];
    while (len > 0) {
        size_t n = len < sizeof buf ? (size_t)len : sizeof buf;
        enum img_result r = img_in_read(in, off, buf, n);
        if (r == IMG_OK)
            r = img_write_all(out_fd, buf, n);
        if (r != IMG_OK)
            return r;
        off += n;
        len -= n;
    }
    return IMG_OK;
}

void
img_reader_init(struct img_reader *r, const struct img_in *in, uint64_t start)
{
    r->in = in;
    r->next = start;
    r->pos = 0;
    r->len = 0;
    r->io = IMG_OK;
}

size_t
img_reader_fill(struct img_reader *r)
{
    size_t got = 0;
    r->pos = 0;
    r->len = 0;
    if (r->io != IMG_OK)
        return 0;
    r->io = in_pread(r->in, r->next, r->buf, sizeof r->buf, &got);
    if (r->io != IMG_OK)
        return 0;
    r->next += got;
    r->len = got;
    return got;
}

size_t
img_reader_read(struct img_reader *r, void *dst, size_t n)
{
    size_t done = 0;
    while (done < n) {
        if (r->pos == r->len && img_reader_fill(r) == 0)
            break;
        size_t take = r->len - r->pos;
        if (take > n - done)
            take = n - done;
        memcpy((unsigned char *)dst + done, r->buf + r->pos, take);
        r->pos += take;
        done += take;
    }
    return done;
}

enum img_result
img_write_all(int fd, const void *buf, size_t len)
{
    const unsigned char *p = buf;
    while (len > 0) {
        ssize_t n = write(fd, p, len);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0)
            return IMG_IO;
        p += n;
        len -= (size_t)n;
    }
    return IMG_OK;
}
