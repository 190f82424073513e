/*
 * Hostile files (ctest labels unit, hostile): a 64 x 64 image with megabytes of everything but
 * pixels (zTXt bombs, thousands of text chunks or marker segments, huge EXIF or ICC chunks, a
 * forged size, a profile whose CLUT claims 199 MB). Each is decoded (and its profile handled,
 * and a derivative made) in a forked child whose peak resident size is measured: it must stay
 * within a few MB of where it started, and the result must be what a user would expect.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cmocka.h>

#include "gen.h"
#include "img_decode.h"
#include "img_derive.h"
#include "img_icc.h"
#include "img_scan.h"

/* The most a decode of a 64 x 64 file may raise the peak RSS, in KiB: the pixels are 12 KiB;
 * the rest is the libraries' fixed state and first-use pages. Without the bounds these files
 * cost from 4 MB to 2.2 GB. */
#define MAX_GROWTH_KIB (3 * 1024)

/* Under AddressSanitizer every allocation also costs its shadow, an eighth of its size: the
 * pixel buffer a forged header claims is allocated (never touched) before the data runs out. */
#if defined(__SANITIZE_ADDRESS__)
#define SHADOW_KIB(bytes) ((long)((bytes) / 8 / 1024) + 1024)
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SHADOW_KIB(bytes) ((long)((bytes) / 8 / 1024) + 1024)
#endif
#endif
#ifndef SHADOW_KIB
#define SHADOW_KIB(bytes) 0L
#endif

/* What the child does with the file and reports. */
enum op {
    OP_DECODE, /* img_decode_fd, then img_icc_apply in strip mode when it has colour tags */
    OP_DERIVE, /* img_derive_fd to a 32-pixel PNG */
    OP_SCAN,   /* img_scan_upload in strip mode, the upload's pass (rows into the checks) */
};

struct outcome {
    enum img_result result;
    enum img_result icc_result;
    enum img_icc_action icc_action;
    bool icc_read; /* the decoder handed out a profile */
    long growth_kib;
};

static long
status_kib(const char *field)
{
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long kib = -1;
    size_t n = strlen(field);
    while (f != NULL && fgets(line, sizeof line, f) != NULL)
        if (strncmp(line, field, n) == 0 && line[n] == ':')
            kib = strtol(line + n + 1, NULL, 10);
    if (f != NULL)
        fclose(f);
    return kib;
}

struct job {
    enum op op;
    int fd;
};

static void
run_op(const void *arg, struct outcome *o)
{
    enum op op = ((const struct job *)arg)->op;
    int fd = ((const struct job *)arg)->fd;
    if (op == OP_DERIVE) {
        int out = open("/dev/null", O_WRONLY | O_CLOEXEC);
        struct img_derive_opts dopts = {.format = IMG_FORMAT_PNG};
        struct img_derive_out dout;
        o->result = img_derive_fd(fd, IMG_MAP_DIFFUSE, 32, &dopts, out, &dout);
        close(out);
        return;
    }
    if (op == OP_SCAN) {
        int out = open("/dev/null", O_WRONLY | O_CLOEXEC);
        struct img_name name = {IMG_MAP_DIFFUSE, IMG_RES_HIGH, IMG_FORMAT_UNKNOWN};
        struct img_scan_out so;
        o->result = img_scan_upload(fd, NULL, &name, IMG_ICC_STRIP, out, &so);
        o->icc_action = so.icc.action;
        close(out);
        return;
    }
    struct img_info info;
    struct img_pixels px;
    o->result = img_decode_fd(fd, NULL, NULL, &info, &px);
    if (o->result != IMG_OK)
        return;
    o->icc_read = px.icc != NULL;
    if (info.colour != 0) {
        int out = open("/dev/null", O_WRONLY | O_CLOEXEC);
        struct img_icc_outcome oc;
        o->icc_result = img_icc_apply(fd, &info, &px, IMG_ICC_STRIP, out, &oc);
        o->icc_action = oc.action;
        close(out);
    }
    img_pixels_cleanup(&px);
}

/* Runs fn(arg, o) in a child process and returns what it put in o, with the growth of the
 * child's peak RSS over its RSS at the start (the high-water mark is reset first where the
 * kernel allows, else it starts at the parent's). */
static struct outcome
in_child(void (*fn)(const void *arg, struct outcome *o), const void *arg)
{
    int p[2];
    assert_int_equal(pipe(p), 0);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        close(p[0]);
        int cr = open("/proc/self/clear_refs", O_WRONLY | O_CLOEXEC);
        if (cr >= 0) {
            if (write(cr, "5", 1) != 1) { /* reset VmHWM to VmRSS */
            }
            close(cr);
        }
        struct outcome o = {0};
        long before = status_kib("VmHWM");
        fn(arg, &o);
        o.growth_kib = status_kib("VmHWM") - before;
        _exit(write(p[1], &o, sizeof o) == sizeof o ? 0 : 1);
    }
    close(p[1]);
    struct outcome o = {0};
    ssize_t n = read(p[0], &o, sizeof o);
    int status = 0;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    close(p[0]);
    if (n != (ssize_t)sizeof o || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
        fail_msg("the child died (status %#x)", status);
    return o;
}

enum maker {
    MAKE_PNG,
    MAKE_JPEG,
    MAKE_WEBP,
};

struct hostile_case {
    const char *what;
    enum maker maker;
    struct gen_png_extra png;
    struct gen_jpeg_extra jpeg;
    struct gen_webp_extra webp;
    enum gen_profile profile; /* embedded as the ICC chunk */
    enum img_result want;
    enum img_icc_action icc_action; /* IMG_ICC_NONE: no colour tags */
};

static void
make(const struct hostile_case *c, struct gen_buf *file)
{
    struct gen_buf icc = {0};
    gen_profile(c->profile, &icc);
    const struct gen_buf *iccp = icc.len > 0 ? &icc : NULL;
    switch (c->maker) {
    case MAKE_PNG: {
        struct gen_png_extra o = c->png;
        o.icc = iccp;
        gen_png_extra(64, 64, &o, file);
        break;
    }
    case MAKE_JPEG:
        gen_jpeg_extra(64, 64, &c->jpeg, file);
        break;
    case MAKE_WEBP: {
        struct gen_webp_extra o = c->webp;
        o.icc = iccp;
        gen_webp_extra(64, 64, &o, file);
        break;
    }
    }
    gen_buf_free(&icc);
}

static const struct hostile_case cases[] = {
    /* the file: 2.3 MB of 300 zTXt chunks inflating to 7.5 MB each */
    {"png 300 zTXt bombs", MAKE_PNG, .png = {.ztxt = 300, .ztxt_bytes = 7500000}, .want = IMG_OK},
    {"png 5000 tEXt before IDAT", MAKE_PNG, .png = {.text_before = 5000}, .want = IMG_METADATA},
    {"png 1000 tEXt before, 50000 after IDAT", MAKE_PNG,
     .png = {.text_before = 1000, .text_after = 50000}, .want = IMG_OK},
    {"png 8 MB after IEND", MAKE_PNG, .png = {.tail = 8u << 20}, .want = IMG_OK},
    {"png one IDAT chunk a byte", MAKE_PNG, .png = {.idat_split = 1}, .want = IMG_OK},
    {"png IDAT going on for 64 MB past the pixels", MAKE_PNG, .png = {.idat_bomb = true},
     .want = IMG_CORRUPT},
    {"png hostile iCCP", MAKE_PNG, .profile = GEN_PROFILE_HOSTILE, .want = IMG_OK,
     .icc_action = IMG_ICC_STRIPPED_UNUSABLE},
    {"jpeg 3000 APP2 before the scan", MAKE_JPEG, .jpeg = {.app_before = 3000, .app_bytes = 100},
     .want = IMG_METADATA},
    {"jpeg 300 full APP2 segments", MAKE_JPEG, .jpeg = {.app_before = 300, .app_bytes = 65533},
     .want = IMG_OK},
    {"jpeg 300 full APP13 segments", MAKE_JPEG,
     .jpeg = {.app_before = 300, .app_marker = 0xed, .app_bytes = 65533}, .want = IMG_OK},
    {"jpeg progressive, 3000 COM before each scan", MAKE_JPEG,
     .jpeg = {.progressive = true, .com_between = 3000}, .want = IMG_OK},
    {"jpeg 16 MB ICC profile in 255 APP2", MAKE_JPEG, .jpeg = {.icc_parts = 255}, .want = IMG_OK,
     .icc_action = IMG_ICC_STRIPPED_UNUSABLE},
    {"webp VP8L forged to 8000 x 8000", MAKE_WEBP, .webp = {.claim_w = 8000, .claim_h = 8000},
     .want = IMG_CORRUPT},
    {"webp 24 MB EXIF", MAKE_WEBP, .webp = {.exif_bytes = 24u << 20}, .want = IMG_OK},
    {"webp hostile ICCP", MAKE_WEBP, .profile = GEN_PROFILE_HOSTILE, .want = IMG_OK,
     .icc_action = IMG_ICC_STRIPPED_UNUSABLE},
};

static void
test_hostile_decode(void **state)
{
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct hostile_case *c = &cases[i];
        struct gen_buf file;
        make(c, &file);
        struct job job = {OP_DECODE, gen_fd(&file)};
        struct outcome o = in_child(run_op, &job);
        print_message("%-45s %9zu bytes: %s, peak +%ld KiB\n", c->what, file.len,
                      img_result_message(o.result), o.growth_kib);
        if (o.result != c->want)
            fail_msg("%s: %s, want %s", c->what, img_result_message(o.result),
                     img_result_message(c->want));
        if (o.result == IMG_OK && o.icc_action != c->icc_action)
            fail_msg("%s: colour outcome %d, want %d", c->what, o.icc_action, c->icc_action);
        if (o.result == IMG_OK && c->icc_action != IMG_ICC_NONE && o.icc_result != IMG_OK)
            fail_msg("%s: img_icc_apply: %s", c->what, img_result_message(o.icc_result));
        long max = MAX_GROWTH_KIB + SHADOW_KIB((uint64_t)c->webp.claim_w * c->webp.claim_h * 3);
        if (o.growth_kib > max)
            fail_msg("%s: decoding raised the peak RSS by %ld KiB", c->what, o.growth_kib);
        /* the upload's pass gives the same answer and pays no more */
        enum img_result decoded = o.result;
        enum img_icc_action action = o.icc_action;
        job.op = OP_SCAN;
        o = in_child(run_op, &job);
        if (o.result != decoded)
            fail_msg("%s: scan: %s, decode: %s", c->what, img_result_message(o.result),
                     img_result_message(decoded));
        if (o.result == IMG_OK && o.icc_action != action)
            fail_msg("%s: scan colour outcome %d, decode %d", c->what, o.icc_action, action);
        if (o.growth_kib > max)
            fail_msg("%s: scanning raised the peak RSS by %ld KiB", c->what, o.growth_kib);
        /* the derivative path (streamed rows) pays no more */
        if (c->want == IMG_OK) {
            job.op = OP_DERIVE;
            o = in_child(run_op, &job);
            if (o.result != IMG_OK)
                fail_msg("%s: derive: %s", c->what, img_result_message(o.result));
            if (o.growth_kib > MAX_GROWTH_KIB)
                fail_msg("%s: deriving raised the peak RSS by %ld KiB", c->what, o.growth_kib);
        }
        close(job.fd);
        gen_buf_free(&file);
    }
}

/* The upload's pass over a 4096 x 4096 JPEG or PNG holds no full-size buffer: its peak is
 * the decoder's rows, where a whole decode pays 48 MiB. */
static void
test_scan_memory_flat(void **state)
{
    const enum img_format formats[] = {IMG_FORMAT_JPEG, IMG_FORMAT_PNG};
    for (size_t i = 0; i < sizeof formats / sizeof formats[0]; i++) {
        struct gen_recipe r = {
            .format = formats[i], .w = 4096, .h = 4096, .ch = 3, .pattern = GEN_COLOUR};
        struct gen_buf file;
        gen_make(&r, &file, NULL);
        struct job job = {OP_DECODE, gen_fd(&file)};
        struct outcome whole = in_child(run_op, &job);
        job.op = OP_SCAN;
        struct outcome scan = in_child(run_op, &job);
        print_message("%s 4096 x 4096: decode peak +%ld KiB, scan peak +%ld KiB\n",
                      img_format_name(formats[i]), whole.growth_kib, scan.growth_kib);
        assert_int_equal(scan.result, IMG_OK);
        assert_true(whole.growth_kib >= 4096L * 4096 * 3 / 1024);
        if (scan.growth_kib > MAX_GROWTH_KIB)
            fail_msg("%s: scanning raised the peak RSS by %ld KiB", img_format_name(formats[i]),
                     scan.growth_kib);
        close(job.fd);
        gen_buf_free(&file);
    }
}

/* A big but real profile is still read and measured; one over IMG_MAX_ICC_BYTES is not. */
static void
test_icc_size_cap(void **state)
{
    struct gen_buf icc;
    gen_profile(GEN_PROFILE_SRGB_BIG, &icc);
    bool srgb = false;
    assert_int_equal(img_icc_is_srgb(icc.data, icc.len, 3, &srgb), IMG_OK);
    assert_true(srgb);
    gen_buf_free(&icc);

    unsigned char *big = calloc(1, IMG_MAX_ICC_BYTES + 1);
    assert_non_null(big);
    assert_int_equal(img_icc_is_srgb(big, IMG_MAX_ICC_BYTES + 1, 3, &srgb), IMG_CORRUPT);
    free(big);
}

/* lcms2 on the hostile profile: refused within its budget, not after 199 MB. */
static void
hostile_is_srgb(const void *icc, struct outcome *o)
{
    bool srgb;
    const struct gen_buf *b = icc;
    o->result = img_icc_is_srgb(b->data, b->len, 3, &srgb);
}

static void
test_hostile_profile(void **state)
{
    struct gen_buf icc;
    gen_profile(GEN_PROFILE_HOSTILE, &icc);
    struct outcome o = in_child(hostile_is_srgb, &icc);
    gen_buf_free(&icc);
    print_message("hostile profile: %s, peak +%ld KiB\n", img_result_message(o.result),
                  o.growth_kib);
    assert_int_equal(o.result, IMG_CORRUPT);
    assert_true(o.growth_kib <= MAX_GROWTH_KIB);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_hostile_decode),
        cmocka_unit_test(test_scan_memory_flat),
        cmocka_unit_test(test_icc_size_cap),
        cmocka_unit_test(test_hostile_profile),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
