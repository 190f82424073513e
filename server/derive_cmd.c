/*
 * `idmatd derive`: one derivative made from a file, with exactly the pipeline the server uses
 * for on-demand derivatives (img_derive.h), for operators, scripts and benchmarks. The output
 * format follows OUT's extension; the file is written beside OUT under a temporary name and
 * renamed into place, so OUT is either complete or untouched. Prints one line to stderr on
 * success (the real output size, never upscaled); exit 0, 1 for an input or output that fails,
 * 2 for bad usage.
 */
#include "srv_args.h"
#include "srv_commands.h"

#include "img_derive.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

static void
usage(FILE *out)
{
    fputs("usage: idmatd derive --map MAP --res low|std|high [--std-edge N] [--quality Q]\n"
          "                     [--exact] IN OUT\n\n"
          "Makes the derivative the server would serve: IN (a JPEG, PNG or WebP file) resampled\n"
          "by what MAP's pixels mean to the longer edge of RES (low 512, std --std-edge, default\n"
          "1024, high twice that; never upscaled) and written to OUT, whose extension (.jpg,\n"
          ".jpeg, .png, .webp) chooses the format.\n"
          "MAP: diffuse, diffuse_delta, metalness, normals, roughness, roughness_delta, sheen,\n"
          "alpha. --quality (1..100, default 90) applies to JPEG and lossy WebP. --exact skips\n"
          "the JPEG DCT pre-shrink (slower; for comparisons).\n",
          out);
}

static int
parse_map(const char *s, enum img_map *map)
{
    for (int m = 0; img_map_name((enum img_map)m) != NULL; m++)
        if (strcasecmp(s, img_map_name((enum img_map)m)) == 0) {
            *map = (enum img_map)m;
            return 0;
        }
    return -1;
}

static int
parse_res(const char *s, enum img_res *res)
{
    for (int r = 0; img_res_name((enum img_res)r) != NULL; r++)
        if (strcasecmp(s, img_res_name((enum img_res)r)) == 0) {
            *res = (enum img_res)r;
            return 0;
        }
    return -1;
}

static enum img_format
format_of(const char *path)
{
    const char *dot = strrchr(path, '.');
    const char *slash = strrchr(path, '/');
    if (dot == NULL || (slash != NULL && dot < slash))
        return IMG_FORMAT_UNKNOWN;
    return img_format_of_ext(dot + 1, strlen(dot + 1));
}

int
srv_cmd_derive(int argc, char **argv)
{
    const char *map_name = NULL, *res_name = NULL, *in_path = NULL, *out_path = NULL;
    long std_edge = IMG_DERIVE_STD_EDGE, quality = 0;
    bool exact = false;
    char edge_what[64];
    snprintf(edge_what, sizeof edge_what, "a number of pixels, 1 to %u", IMG_DEFAULT_MAX_EDGE);
    const struct srv_arg args[] = {
        SRV_ARG_STR("map", &map_name),
        SRV_ARG_STR("res", &res_name),
        SRV_ARG_NUM("std-edge", &std_edge, 1, IMG_DEFAULT_MAX_EDGE, edge_what),
        SRV_ARG_NUM("quality", &quality, 1, 100, "a number from 1 to 100"),
        SRV_ARG_FLAG("exact", &exact),
    };
    const char *files[2] = {NULL, NULL};
    int exit_status = srv_args_exit(
        srv_args_parse("derive", argc, argv, args, sizeof args / sizeof args[0], files, 2, NULL),
        usage);
    if (exit_status >= 0)
        return exit_status;
    in_path = files[0];
    out_path = files[1];
    if (map_name == NULL || res_name == NULL || in_path == NULL || out_path == NULL) {
        usage(stderr);
        return 2;
    }
    enum img_map map;
    enum img_res res;
    if (parse_map(map_name, &map) != 0) {
        fprintf(stderr, "idmatd derive: unknown map \"%s\"\n", map_name);
        return 2;
    }
    if (parse_res(res_name, &res) != 0) {
        fprintf(stderr, "idmatd derive: --res is low, std or high, not \"%s\"\n", res_name);
        return 2;
    }
    struct img_derive_opts opts = {
        .format = format_of(out_path), .quality = (int)quality, .exact = exact};
    if (opts.format == IMG_FORMAT_UNKNOWN) {
        fprintf(stderr, "idmatd derive: %s: the extension must be .jpg, .jpeg, .png or .webp\n",
                out_path);
        return 2;
    }

    int status = 1;
    char *tmp = NULL;
    int in_fd = -1, out_fd = -1;
    if ((in_fd = open(in_path, O_RDONLY | O_CLOEXEC)) < 0) {
        fprintf(stderr, "idmatd derive: %s: %s\n", in_path, strerror(errno));
        goto out;
    }
    size_t tmp_len = strlen(out_path) + sizeof ".tmp.XXXXXX";
    if ((tmp = malloc(tmp_len)) == NULL) {
        fprintf(stderr, "idmatd derive: out of memory\n");
        goto out;
    }
    snprintf(tmp, tmp_len, "%s.tmp.XXXXXX", out_path);
    if ((out_fd = mkstemp(tmp)) < 0) {
        fprintf(stderr, "idmatd derive: %s: %s\n", tmp, strerror(errno));
        free(tmp);
        tmp = NULL;
        goto out;
    }
    mode_t mask = umask(0);
    umask(mask);
    (void)fchmod(out_fd, 0666 & ~mask); /* mkstemp makes 0600; a derivative is no secret */

    struct img_derive_out made;
    enum img_result r =
        img_derive_fd(in_fd, map, img_derive_edge(res, (uint32_t)std_edge), &opts, out_fd, &made);
    if (r != IMG_OK) {
        fprintf(stderr, "idmatd derive: %s: %s\n", r == IMG_IO ? out_path : in_path,
                img_result_message(r));
        goto out;
    }
    if (close(out_fd) != 0 || (out_fd = -1, rename(tmp, out_path) != 0)) {
        out_fd = -1;
        fprintf(stderr, "idmatd derive: %s: %s\n", out_path, strerror(errno));
        goto out;
    }
    free(tmp);
    tmp = NULL;
    fprintf(stderr, "%s: %ux%u %s%s, %llu bytes (from %ux%u %s)\n", out_path, made.width,
            made.height, img_format_name(opts.format), made.lossless ? " lossless" : "",
            (unsigned long long)made.bytes, made.source.width, made.source.height,
            img_format_name(made.source.format));
    status = 0;
out:
    if (out_fd >= 0)
        close(out_fd);
    if (tmp != NULL) {
        unlink(tmp);
        free(tmp);
    }
    if (in_fd >= 0)
        close(in_fd);
    return status;
}
