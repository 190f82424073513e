/* The upload's pass: decode rows into the checks, then the profile; see img_scan.h. */
#include "img_scan.h"
#include "img_internal.h"

#include <string.h>

/* The whole-image path, for a profile that is converted: decode, convert and re-encode,
 * check the converted pixels. */
static enum img_result
scan_whole(int fd, const struct img_limits *limits, const struct img_name *name,
           enum img_icc_mode mode, int out_fd, struct img_scan_out *out)
{
    struct img_pixels px;
    enum img_result r = img_decode_fd(fd, limits, NULL, &out->info, &px);
    if (r != IMG_OK)
        return r;
    r = img_icc_apply(fd, &out->info, &px, mode, out_fd, &out->icc);
    if (r == IMG_OK)
        r = img_check(&out->info, &px, name, &out->report);
    out->channels = px.channels;
    img_pixels_cleanup(&px);
    return r;
}

enum img_result
img_scan_upload(int fd, const struct img_limits *limits, const struct img_name *name,
                enum img_icc_mode mode, int out_fd, struct img_scan_out *out)
{
    memset(out, 0, sizeof *out);
    struct img_rows rows;
    /* A JPEG whose map needs only its mean colour is decoded at 1/8 in the DCT: every
     * coefficient is still entropy-decoded (a corrupt file fails as it would in full), but
     * no inverse transform runs, and the mean of the 8x8 block means is the image's mean. */
    const struct img_decode_opts opts = {.icc = true,
                                         .scale_denom = img_check_per_pixel(name) ? 1 : 8};
    enum img_result r = img_rows_open(fd, limits, &opts, &out->info, &rows);
    if (r != IMG_OK)
        goto out;
    /* what the profile code needs of the image: its profile and channels, no pixels */
    struct img_pixels meta = {.width = rows.width,
                              .height = rows.height,
                              .channels = rows.channels,
                              .icc = rows.whole.icc,
                              .icc_len = rows.whole.icc_len};
    bool converts = false;
    if ((r = img_icc_converts(&out->info, &meta, mode, &converts)) != IMG_OK)
        goto out;
    if (converts) {
        img_rows_cleanup(&rows);
        return scan_whole(fd, limits, name, mode, out_fd, out);
    }
    struct img_check_acc acc;
    img_check_begin(&acc, rows.width, rows.channels);
    if (rows.whole.data != NULL) { /* decoded whole already (WebP, interlaced PNG) */
        img_check_rows(&acc, rows.whole.data, rows.height);
        rows.next = rows.height;
    }
    while (rows.next < rows.height) {
        const unsigned char *row;
        if ((r = img_rows_next(&rows, &row)) != IMG_OK)
            goto out;
        img_check_rows(&acc, row, 1);
    }
    if ((r = img_rows_finish(&rows)) != IMG_OK)
        goto out;
    if ((r = img_icc_apply(fd, &out->info, &meta, mode, out_fd, &out->icc)) != IMG_OK)
        goto out;
    out->channels = rows.channels;
    r = img_check_end(&acc, &out->info, name, &out->report);
out:
    img_rows_cleanup(&rows);
    return r;
}
