/*
 * fuzz_fd: the fuzz input as a file descriptor, for the modules that read files (imaging/,
 * dataset/). A memfd is a regular file, so pread, fstat and lseek behave as on disk. Needs
 * _GNU_SOURCE (tests/fuzz/CMakeLists.txt defines it for the targets that include this).
 */
#ifndef FUZZ_FD_H
#define FUZZ_FD_H

#include <stddef.h>
#include <stdint.h>
#include <sys/mman.h>
#include <unistd.h>

/* A new memfd holding data, offset 0, or -1; the caller closes it. */
static inline int
fuzz_fd(const uint8_t *data, size_t size)
{
    int fd = memfd_create("fuzz", MFD_CLOEXEC);
    if (fd < 0)
        return -1;
    size_t done = 0;
    while (done < size) {
        ssize_t n = write(fd, data + done, size - done);
        if (n <= 0) {
            close(fd);
            return -1;
        }
        done += (size_t)n;
    }
    if (lseek(fd, 0, SEEK_SET) != 0) {
        close(fd);
        return -1;
    }
    return fd;
}

#endif
