/* `idmatd derive` as a user runs it: exit codes (0 done, 1 bad input or output, 2 bad usage),
 * nothing on stdout, one line on stderr, the real output size, OUT complete or untouched. The
 * input images are made at run time by the imaging tests' generator. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <dirent.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "gen.h"
#include "harness.h"
#include "img_probe.h"

static char dir[64];

static void
put_file(const char *name, const struct gen_buf *b)
{
    char path[256];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    if (f == NULL || fwrite(b->data, 1, b->len, f) != b->len || fclose(f) != 0)
        fail_msg("cannot write %s", path);
}

static void
put_image(const char *name, const struct gen_recipe *r)
{
    struct gen_buf b;
    gen_make(r, &b, NULL);
    put_file(name, &b);
    gen_buf_free(&b);
}

static int
setup(void **state)
{
    snprintf(dir, sizeof dir, "/tmp/idmat-derive-XXXXXX");
    if (mkdtemp(dir) == NULL)
        return -1;
    put_image("wide.jpg", &(struct gen_recipe){IMG_FORMAT_JPEG, 600, 400, 3, GEN_COLOUR});
    put_image("small.png", &(struct gen_recipe){IMG_FORMAT_PNG, 300, 200, 3, GEN_COLOUR});
    put_image("grey.png", &(struct gen_recipe){IMG_FORMAT_PNG, 256, 256, 3, GEN_GREY});
    put_image("sheen.png", &(struct gen_recipe){IMG_FORMAT_PNG, 64, 64, 4, GEN_COLOUR});
    put_image("normals.webp", &(struct gen_recipe){IMG_FORMAT_WEBP, 128, 128, 3, GEN_NORMAL_FLAT,
                                                   .webp = {.quality = 95}});
    put_image("cut.jpg",
              &(struct gen_recipe){IMG_FORMAT_JPEG, 256, 256, 3, GEN_COLOUR, .cut = -500});
    struct gen_buf text = {(unsigned char *)"hello, not an image\n", 20};
    put_file("text.jpg", &text);
    return 0;
}

static int
teardown(void **state)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    char path[512];
    while (d != NULL && (e = readdir(d)) != NULL) {
        if (e->d_name[0] == '.')
            continue;
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        unlink(path);
    }
    if (d != NULL)
        closedir(d);
    rmdir(dir);
    return 0;
}

/* Files in dir whose name contains needle. */
static int
count_files(const char *needle)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    int n = 0;
    while (d != NULL && (e = readdir(d)) != NULL)
        if (strstr(e->d_name, needle) != NULL)
            n++;
    if (d != NULL)
        closedir(d);
    return n;
}

struct cli_case {
    const char *what;
    const char *args[16]; /* "@" at the start of an argument stands for the temporary dir */
    int want_status;
};

static int
run(const char *const *args, char **out, char **err)
{
    char buf[16][256];
    const char *argv[17];
    size_t n = 0;
    for (; args[n] != NULL && n < 16; n++) {
        if (args[n][0] == '@') {
            snprintf(buf[n], sizeof buf[n], "%s%s", dir, args[n] + 1);
            argv[n] = buf[n];
        } else {
            argv[n] = args[n];
        }
    }
    argv[n] = NULL;
    return th_run_split(argv, out, err);
}

static void
test_derive_usage_and_input_errors(void **state)
{
    const struct cli_case cases[] = {
        {"no arguments", {"derive"}, 2},
        {"help", {"derive", "--help"}, 0},
        {"no OUT", {"derive", "--map", "diffuse", "--res", "low", "@/wide.jpg"}, 2},
        {"no map", {"derive", "--res", "low", "@/wide.jpg", "@/o.jpg"}, 2},
        {"unknown map", {"derive", "--map", "bump", "--res", "low", "@/wide.jpg", "@/o.jpg"}, 2},
        {"unknown res",
         {"derive", "--map", "diffuse", "--res", "medium", "@/wide.jpg", "@/o.jpg"},
         2},
        {"std-edge 0",
         {"derive", "--map", "diffuse", "--res", "std", "--std-edge", "0", "@/wide.jpg", "@/o.jpg"},
         2},
        {"std-edge text",
         {"derive", "--map", "diffuse", "--res", "std", "--std-edge", "big", "@/wide.jpg",
          "@/o.jpg"},
         2},
        {"quality 101",
         {"derive", "--map", "diffuse", "--res", "low", "--quality", "101", "@/wide.jpg",
          "@/o.jpg"},
         2},
        {"quality 0",
         {"derive", "--map", "diffuse", "--res", "low", "--quality", "0", "@/wide.jpg", "@/o.jpg"},
         2},
        {"gif output", {"derive", "--map", "diffuse", "--res", "low", "@/wide.jpg", "@/o.gif"}, 2},
        {"no extension", {"derive", "--map", "diffuse", "--res", "low", "@/wide.jpg", "@/o"}, 2},
        {"unknown option",
         {"derive", "--map", "diffuse", "--res", "low", "--fast", "@/wide.jpg", "@/o.jpg"},
         2},
        {"three files",
         {"derive", "--map", "diffuse", "--res", "low", "@/wide.jpg", "@/o.jpg", "@/p.jpg"},
         2},
        {"missing input",
         {"derive", "--map", "diffuse", "--res", "low", "@/none.jpg", "@/o.jpg"},
         1},
        {"not an image",
         {"derive", "--map", "diffuse", "--res", "low", "@/text.jpg", "@/o.jpg"},
         1},
        {"truncated jpeg",
         {"derive", "--map", "diffuse", "--res", "low", "@/cut.jpg", "@/o.jpg"},
         1},
        {"sheen alpha to jpeg",
         {"derive", "--map", "sheen", "--res", "low", "@/sheen.png", "@/o.jpg"},
         1},
        {"output directory missing",
         {"derive", "--map", "diffuse", "--res", "low", "@/wide.jpg", "@/no/such/dir/o.jpg"},
         1},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char *out = NULL, *err = NULL;
        int status = run(cases[i].args, &out, &err);
        if (status != cases[i].want_status)
            fail_msg("%s: exit %d, want %d; stderr: %s", cases[i].what, status,
                     cases[i].want_status, err);
        if (status != 0 && err[0] == '\0')
            fail_msg("%s: failed without a message", cases[i].what);
        if (status == 1 && strstr(err, "idmatd derive: ") == NULL)
            fail_msg("%s: message \"%s\" does not say who speaks", cases[i].what, err);
        free(out);
        free(err);
    }
    /* Nothing was written for any of them: no o.jpg, no temporary file left behind. */
    assert_int_equal(count_files("o."), 0);
    assert_int_equal(count_files(".tmp."), 0);
}

struct ok_case {
    const char *what;
    const char *args[16];
    const char *out; /* relative to dir */
    enum img_format format;
    uint32_t w, h;
    unsigned channels;
};

static void
test_derive_outputs(void **state)
{
    const struct ok_case cases[] = {
        {"low jpeg",
         {"derive", "--map", "diffuse", "--res", "low", "@/wide.jpg", "@/low.jpg"},
         "low.jpg",
         IMG_FORMAT_JPEG,
         512,
         341,
         3},
        {"std at 128 png",
         {"derive", "--map", "diffuse", "--res", "std", "--std-edge", "128", "@/wide.jpg",
          "@/std.PNG"},
         "std.PNG",
         IMG_FORMAT_PNG,
         128,
         85,
         3},
        {"high at 200 is 400, webp",
         {"derive", "--map", "diffuse_delta", "--res", "high", "--std-edge", "200", "--quality",
          "70", "@/wide.jpg", "@/high.webp"},
         "high.webp",
         IMG_FORMAT_WEBP,
         400,
         267,
         3},
        {"never upscaled",
         {"derive", "--map", "diffuse", "--res", "std", "@/small.png", "@/big.jpeg"},
         "big.jpeg",
         IMG_FORMAT_JPEG,
         300,
         200,
         3},
        {"grey map is grey",
         {"derive", "--map", "roughness", "--res", "low", "--std-edge", "64", "@/grey.png",
          "@/r.png"},
         "r.png",
         IMG_FORMAT_PNG,
         256,
         256,
         1},
        {"normals, exact",
         {"derive", "--map", "normals", "--res", "low", "--exact", "@/normals.webp", "@/n.jpg"},
         "n.jpg",
         IMG_FORMAT_JPEG,
         128,
         128,
         3},
        {"sheen keeps alpha",
         {"derive", "--map", "sheen", "--res", "std", "--std-edge", "32", "@/sheen.png",
          "@/s.webp"},
         "s.webp",
         IMG_FORMAT_WEBP,
         32,
         32,
         4},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char *out = NULL, *err = NULL;
        int status = run(cases[i].args, &out, &err);
        if (status != 0)
            fail_msg("%s: exit %d; stderr: %s", cases[i].what, status, err);
        assert_string_equal(out, "");
        char size[32];
        snprintf(size, sizeof size, " %ux%u ", cases[i].w, cases[i].h);
        const char *nl = strchr(err, '\n');
        if (strstr(err, size) == NULL || nl == NULL || nl[1] != '\0')
            fail_msg("%s: stderr \"%s\" is not one line with%s", cases[i].what, err, size);
        char path[256];
        snprintf(path, sizeof path, "%s/%s", dir, cases[i].out);
        struct img_info info;
        assert_int_equal(img_probe_path(path, NULL, &info), IMG_OK);
        if (info.format != cases[i].format || info.width != cases[i].w ||
            info.height != cases[i].h || info.channels != cases[i].channels || info.colour != 0)
            fail_msg("%s: %s %ux%ux%u colour %#x", cases[i].what, img_format_name(info.format),
                     info.width, info.height, info.channels, info.colour);
        struct stat st; /* the mode a plain new file gets, not mkstemp's 0600 */
        assert_int_equal(stat(path, &st), 0);
        mode_t mask = umask(0);
        umask(mask);
        assert_int_equal(st.st_mode & 0777, 0666 & ~mask);
        free(out);
        free(err);
    }
    assert_int_equal(count_files(".tmp."), 0);
}

/* A failed run leaves an existing OUT as it was. */
static void
test_derive_keeps_old_output(void **state)
{
    struct gen_buf old = {(unsigned char *)"old bytes", 9};
    put_file("keep.jpg", &old);
    const char *args[] = {"derive", "--map",     "diffuse",    "--res",
                          "low",    "@/cut.jpg", "@/keep.jpg", NULL};
    assert_int_equal(run(args, NULL, NULL), 1);
    char path[256];
    snprintf(path, sizeof path, "%s/keep.jpg", dir);
    int fd = open(path, O_RDONLY);
    assert_true(fd >= 0);
    struct gen_buf got;
    gen_slurp(fd, &got);
    close(fd);
    assert_int_equal(got.len, 9);
    assert_memory_equal(got.data, "old bytes", 9);
    gen_buf_free(&got);
    assert_int_equal(count_files(".tmp."), 0);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_derive_usage_and_input_errors),
        cmocka_unit_test(test_derive_outputs),
        cmocka_unit_test(test_derive_keeps_old_output),
    };
    return th_run_group_tests(tests, setup, teardown);
}
