/*
 * Fuzz target: the image pipeline on an arbitrary file. The first byte picks the path (low two
 * bits) and its option (the rest): 0 probe, 1 full decode (JPEG scale 1, 2, 4 or 8), 2 the
 * upload's pass img_scan_upload (ICC strip, convert or reject; the name's map and format), 3
 * full decode then img_icc_apply (strip, convert or reject). The rest is the file, on a memfd.
 * Limits are small so that a run spends its time in parsers, not in big pixel buffers. Must
 * never crash, leak or hang.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <unistd.h>

#include "fuzz_fd.h"
#include "img_check.h"
#include "img_decode.h"
#include "img_icc.h"
#include "img_probe.h"
#include "img_scan.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1)
        return 0;
    const unsigned op = data[0] & 3, arg = data[0] >> 2;
    const struct img_limits limits = {1u << 18, 2048, 20};
    int fd = fuzz_fd(data + 1, size - 1);
    int out_fd = fuzz_fd(NULL, 0);
    if (fd < 0 || out_fd < 0)
        goto out;
    struct img_info info;
    struct img_pixels px = {0};
    switch (op) {
    case 0:
        (void)img_probe_fd(fd, &limits, &info);
        break;
    case 1: {
        const struct img_decode_opts opts = {1u << (arg & 3), false};
        if (img_decode_fd(fd, &limits, &opts, &info, &px) == IMG_OK &&
            (px.data == NULL || px.width == 0 || px.height == 0 || px.channels < 1 ||
             px.channels > 4))
            abort(); /* IMG_OK promises pixels */
        img_pixels_cleanup(&px);
        break;
    }
    case 2: {
        static const char *const names[] = {"diffuse_std.jpg", "normals_std.png", "alpha_low.webp",
                                            "roughness_high.png"};
        const char *n = names[arg & 3];
        struct img_name name;
        size_t len = 0;
        while (n[len] != '\0')
            len++;
        if (img_name_parse(n, len, &name) != IMG_NAME_OK)
            abort();
        struct img_scan_out so;
        (void)img_scan_upload(fd, &limits, &name, (enum img_icc_mode)((arg >> 2) % 3), out_fd, &so);
        break;
    }
    default:
        if (img_decode_fd(fd, &limits, NULL, &info, &px) == IMG_OK) {
            struct img_icc_outcome oc;
            (void)img_icc_apply(fd, &info, &px, (enum img_icc_mode)(arg % 3), out_fd, &oc);
        }
        img_pixels_cleanup(&px);
        break;
    }
out:
    if (fd >= 0)
        close(fd);
    if (out_fd >= 0)
        close(out_fd);
    return 0;
}
