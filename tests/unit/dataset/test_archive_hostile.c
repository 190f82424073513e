/*
 * ds_archive reader on hostile archives: every refusal with its exact rule id and entry name,
 * all problems of an archive listed, nothing yielded before validation; a zip bomb refused from
 * its declared sizes, and one whose central directory lies about the size stopped by the actual
 * bytes while streaming.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <zlib.h>
#include <cmocka.h>

#include "ds_test.h"

/* The case table leaves the limits out where the defaults apply. */
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"

#define IDX                                                                                        \
    {                                                                                              \
        .name = "index.json", .data = "{\"Version\": \"1.2\"}"                                     \
    }
#define TEX                                                                                        \
    {                                                                                              \
        .name = "Oak.tex/diffuse_std.jpg", .data = "jpeg"                                          \
    }
#define END                                                                                        \
    {                                                                                              \
        .name = NULL                                                                               \
    }

struct want {
    const char *rule;
    const char *entry;
};

struct hcase {
    const char *what;
    enum t_format format;
    struct t_entry entries[8];
    struct want want[4];             /* exactly these problems, in any order */
    uint64_t max_entries, max_bytes; /* 0: default */
};

static const struct hcase cases[] = {
    {"dotdot", F_TGZ, {IDX, {.name = "../evil", .data = "x"}, END}, {{DS_RULE_PATH, "../evil"}}},
    {"dotdot inside",
     F_ZIP,
     {IDX, {.name = "Oak.tex/../../evil", .data = "x"}, END},
     {{DS_RULE_PATH, "Oak.tex/../../evil"}}},
    {"absolute", F_TGZ, {IDX, {.name = "/abs", .data = "x"}, END}, {{DS_RULE_PATH, "/abs"}}},
    {"drive letter",
     F_ZIP,
     {IDX, {.name = "C:evil", .data = "x"}, END},
     {{DS_RULE_PATH, "C:evil"}}},
    {"backslash", F_TGZ, {IDX, {.name = "a\\b", .data = "x"}, END}, {{DS_RULE_PATH, "a\\b"}}},
    {"control char", F_TGZ, {IDX, {.name = "a\001b", .data = "x"}, END}, {{DS_RULE_PATH, "a?b"}}},
    {"bad utf-8",
     F_TAR,
     {IDX, {.name = "a\xff.json", .data = "x"}, END},
     {{DS_RULE_PATH, "a\xff.json"}}},
    {"symlink",
     F_TGZ,
     {IDX, {.name = "Oak.tex", .type = T_SYMLINK, .link = "/etc"}, END},
     {{DS_RULE_LINK, "Oak.tex"}}},
    {"symlink zip",
     F_ZIP,
     {IDX, {.name = "l", .type = T_SYMLINK, .link = "../../x"}, END},
     {{DS_RULE_LINK, "l"}}},
    {"hardlink",
     F_TGZ,
     {IDX, {.name = "hard", .type = T_HARDLINK, .link = "index.json"}, END},
     {{DS_RULE_LINK, "hard"}}},
    {"device", F_TGZ, {IDX, {.name = "dev", .type = T_CHARDEV}, END}, {{DS_RULE_TYPE, "dev"}}},
    {"fifo", F_TAR, {IDX, {.name = "fifo", .type = T_FIFO}, END}, {{DS_RULE_TYPE, "fifo"}}},
    {"duplicates",
     F_TGZ,
     {IDX, TEX, TEX, {.name = "oak.tex/DIFFUSE_STD.JPG", .data = "x"}, END},
     {{DS_RULE_DUPLICATE, "Oak.tex/diffuse_std.jpg"},
      {DS_RULE_DUPLICATE, "oak.tex/DIFFUSE_STD.JPG"}}},
    {"duplicate via ./",
     F_ZIP,
     {IDX, {.name = "./index.json", .data = "{}"}, END},
     {{DS_RULE_DUPLICATE, "./index.json"}, {DS_RULE_INDEX, "./index.json"}}},
    {"two indexes",
     F_ZIP,
     {IDX, {.name = "other.JSON", .data = "{}"}, TEX, END},
     {{DS_RULE_INDEX, "other.JSON"}}},
    {"no index",
     F_TGZ,
     {TEX, {.name = "Oak.tex/x.json", .data = "{}"}, END},
     {{DS_RULE_INDEX, ""}}},
    {"too many entries",
     F_TGZ,
     {IDX, {.name = "a"}, {.name = "b"}, {.name = "c"}, {.name = "d"}, END},
     {{DS_RULE_ENTRIES, ""}},
     .max_entries = 3},
    {"declared bytes",
     F_ZIP,
     {IDX, {.name = "Oak.tex/diffuse_std.jpg", .size = 5000}, END},
     {{DS_RULE_BYTES, "Oak.tex/diffuse_std.jpg"}},
     .max_bytes = 4096},
    /* All problems of one archive, not only the first. */
    {"several",
     F_TGZ,
     {IDX,
      {.name = "../a", .data = "x"},
      {.name = "/b", .data = "x"},
      {.name = "l", .type = T_SYMLINK, .link = "x"},
      {.name = "d", .type = T_CHARDEV},
      END},
     {{DS_RULE_PATH, "../a"}, {DS_RULE_PATH, "/b"}, {DS_RULE_LINK, "l"}, {DS_RULE_TYPE, "d"}}},
};

static void
test_cases(void **state)
{
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        const struct hcase *hc = &cases[c];
        char *path = t_tmpname();
        t_write(path, hc->format, hc->entries);
        struct ds_limits lim;
        ds_limits_default(&lim);
        if (hc->max_entries)
            lim.max_entries = hc->max_entries;
        if (hc->max_bytes)
            lim.max_bytes = hc->max_bytes;
        struct ds_problems p;
        ds_problems_init(&p, 0);
        struct ds_reader *r = (struct ds_reader *)1;
        enum ds_result res = ds_reader_open(path, &lim, &p, &r);
        size_t nwant = 0;
        bool ok = res == DS_REFUSED && r == NULL;
        for (; nwant < 4 && hc->want[nwant].rule; nwant++)
            ok = ok && t_find(&p, hc->want[nwant].rule, hc->want[nwant].entry);
        if (!ok || p.count != nwant) {
            print_message("case %s: result %d, want %zu problem(s), got:\n", hc->what, res, nwant);
            t_dump(&p);
            fail();
        }
        ds_problems_cleanup(&p);
        unlink(path);
        free(path);
    }
}

/* Not an archive at all, or a format that is not enabled. */
static void
test_formats(void **state)
{
    static const char *const bodies[] = {
        "just some text, no archive", "", /* empty file */
    };
    for (size_t i = 0; i < 2; i++) {
        char *path = t_tmpname();
        FILE *f = fopen(path, "wb");
        fputs(bodies[i], f);
        fclose(f);
        struct ds_problems p;
        ds_problems_init(&p, 0);
        struct ds_reader *r = NULL;
        assert_int_equal(ds_reader_open(path, NULL, &p, &r), DS_REFUSED);
        if (!t_find(&p, DS_RULE_FORMAT, "")) {
            t_dump(&p);
            fail();
        }
        ds_problems_cleanup(&p);
        unlink(path);
        free(path);
    }
    /* A cpio archive: libarchive could read it, the reader does not. */
    char *path = t_tmpname();
    struct archive *a = archive_write_new();
    archive_write_set_format_cpio(a);
    archive_write_open_filename(a, path);
    struct archive_entry *e = archive_entry_new();
    archive_entry_set_pathname(e, "index.json");
    archive_entry_set_filetype(e, AE_IFREG);
    archive_entry_set_size(e, 2);
    archive_write_header(a, e);
    archive_write_data(a, "{}", 2);
    archive_entry_free(e);
    archive_write_close(a);
    archive_write_free(a);
    struct ds_problems p;
    ds_problems_init(&p, 0);
    struct ds_reader *r = NULL;
    assert_int_equal(ds_reader_open(path, NULL, &p, &r), DS_REFUSED);
    assert_non_null(t_find(&p, DS_RULE_FORMAT, ""));
    ds_problems_cleanup(&p);
    unlink(path);
    free(path);
}

/* The problem list is bounded; the total still counts everything. */
static void
test_problem_bound(void **state)
{
    struct t_entry many[40];
    char names[40][16];
    for (int i = 0; i < 39; i++) {
        snprintf(names[i], sizeof names[i], "/abs%d", i);
        many[i] = (struct t_entry){.name = names[i], .data = "x"};
    }
    many[39] = (struct t_entry){.name = NULL};
    char *path = t_tmpname();
    t_write(path, F_TGZ, many);
    struct ds_problems p;
    ds_problems_init(&p, 10);
    struct ds_reader *r = NULL;
    assert_int_equal(ds_reader_open(path, NULL, &p, &r), DS_REFUSED);
    assert_int_equal(p.count, 10);
    assert_int_equal(p.total, 39 + 1); /* 39 paths and no index */
    ds_problems_cleanup(&p);
    unlink(path);
    free(path);
}

/* ---- zip bombs ------------------------------------------------------------------------- */

#define BOMB_SIZE (1ull << 30)

/* Rewrites the uncompressed size of every entry named name to size, in the central directory
 * and in the local header (libarchive takes the local one when there is no data descriptor).
 * Returns how many headers were patched. */
static int
zip_lie(const char *path, const char *name, uint32_t size)
{
    FILE *f = fopen(path, "r+b");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    long len = ftell(f);
    unsigned char *buf = malloc((size_t)len);
    fseek(f, 0, SEEK_SET);
    assert_int_equal(fread(buf, 1, (size_t)len, f), (size_t)len);
    size_t nl = strlen(name);
    int patched = 0;
    for (long i = 0; i + 30 < len; i++) {
        if (memcmp(buf + i, "PK\003\004", 4) == 0) {
            unsigned lnl = buf[i + 26] | (unsigned)buf[i + 27] << 8;
            if (lnl == nl && i + 30 + (long)nl <= len && memcmp(buf + i + 30, name, nl) == 0) {
                for (int b = 0; b < 4; b++)
                    buf[i + 22 + b] = (unsigned char)(size >> (8 * b));
                patched++;
            }
            continue;
        }
        if (i + 46 >= len || memcmp(buf + i, "PK\001\002", 4) != 0)
            continue;
        unsigned fnl = buf[i + 28] | (unsigned)buf[i + 29] << 8;
        if (fnl != nl || i + 46 + (long)nl > len || memcmp(buf + i + 46, name, nl) != 0)
            continue;
        for (int b = 0; b < 4; b++)
            buf[i + 24 + b] = (unsigned char)(size >> (8 * b));
        patched++;
    }
    fseek(f, 0, SEEK_SET);
    assert_int_equal(fwrite(buf, 1, (size_t)len, f), (size_t)len);
    fclose(f);
    free(buf);
    return patched;
}

static bool
count_sink(void *ctx, const void *data, size_t len)
{
    *(uint64_t *)ctx += len;
    return true;
}

static enum ds_result streamed;

static enum ds_each
stream_all(void *ctx, struct ds_reader *r, const struct ds_entry *e)
{
    streamed = ds_reader_data(r, count_sink, ctx);
    return DS_EACH_NEXT;
}

/* A tar.gz bomb: validation stops at the header that breaks the ratio and does not go on to
 * skip its data (skipping in a tar.gz means decompressing it). The archive is one ustar header
 * declaring 1 GiB, then only 64 KiB of data: reading past the header would find the tar
 * truncated and add an R-API-ARCHIVE-FORMAT problem, so the single RATIO problem shows that the
 * reader stopped at the header. */
static void
test_tgz_bomb(void **state)
{
    unsigned char h[512] = {0};
    strcpy((char *)h, "Bomb.tex/diffuse_std.png");
    memcpy(h + 100, "0000644", 8);
    memcpy(h + 108, "0000000", 8);
    memcpy(h + 116, "0000000", 8);
    snprintf((char *)h + 124, 12, "%011llo", (unsigned long long)BOMB_SIZE);
    memcpy(h + 136, "14537266000", 12);
    h[156] = '0';
    memcpy(h + 257, "ustar", 6);
    memcpy(h + 263, "00", 2);
    memset(h + 148, ' ', 8);
    unsigned sum = 0;
    for (int i = 0; i < 512; i++)
        sum += h[i];
    snprintf((char *)h + 148, 8, "%06o", sum);
    h[155] = ' ';
    char *path = t_tmpname();
    gzFile gz = gzopen(path, "wb");
    assert_non_null(gz);
    assert_int_equal(gzwrite(gz, h, 512), 512);
    static unsigned char zeros[65536];
    assert_int_equal(gzwrite(gz, zeros, sizeof zeros), (int)sizeof zeros);
    assert_int_equal(gzclose(gz), Z_OK);

    struct ds_problems p;
    ds_problems_init(&p, 0);
    struct ds_reader *r = NULL;
    assert_int_equal(ds_reader_open(path, NULL, &p, &r), DS_REFUSED);
    if (p.count != 1 || !t_find(&p, DS_RULE_RATIO, "Bomb.tex/diffuse_std.png")) {
        t_dump(&p);
        fail();
    }
    ds_problems_cleanup(&p);
    unlink(path);
    free(path);
}

static void
test_zip_bomb(void **state)
{
    const struct t_entry bomb[] = {
        IDX,
        {.name = "Bomb.tex/diffuse_std.png", .size = BOMB_SIZE},
        END,
    };
    char *path = t_tmpname();
    t_write(path, F_ZIP, bomb);

    /* Declared: 1 GiB from about 1 MB, refused from the central directory alone. */
    struct ds_problems p;
    ds_problems_init(&p, 0);
    struct ds_reader *r = NULL;
    assert_int_equal(ds_reader_open(path, NULL, &p, &r), DS_REFUSED);
    assert_int_equal(p.count, 1);
    assert_non_null(t_find(&p, DS_RULE_RATIO, "Bomb.tex/diffuse_std.png"));
    ds_problems_cleanup(&p);

    /* Lying: the central directory says 1000 bytes. Validation passes; the stream stops at the
     * first chunk past the declared size, long before 1 GiB. */
    assert_true(zip_lie(path, "Bomb.tex/diffuse_std.png", 1000) >= 1);
    ds_problems_init(&p, 0);
    enum ds_result res = ds_reader_open(path, NULL, &p, &r);
    if (res != DS_OK)
        t_dump(&p);
    assert_int_equal(res, DS_OK);
    assert_int_equal(ds_reader_entry(r, 1)->size, 1000);
    uint64_t got = 0;
    assert_int_equal(ds_reader_each(r, stream_all, &got, &p), DS_REFUSED);
    assert_int_equal(streamed, DS_REFUSED);
    assert_true(got <= 1000);
    if (!t_find(&p, DS_RULE_BYTES, "Bomb.tex/diffuse_std.png")) {
        t_dump(&p);
        fail();
    }
    ds_reader_free(&r);
    ds_problems_cleanup(&p);
    unlink(path);
    free(path);
}

/* Actual bytes against max_bytes while streaming: a lying header claims less than it holds, the
 * total is stopped at max_bytes however the sizes were declared. */
static void
test_actual_bytes_bound(void **state)
{
    const struct t_entry entries[] = {
        IDX,
        {.name = "A.tex/diffuse_std.png", .size = 300000},
        {.name = "B.tex/diffuse_std.png", .size = 300000},
        END,
    };
    char *path = t_tmpname();
    t_write(path, F_ZIP, entries);
    /* B declares 100 bytes; together the declared sizes stay under the limit. */
    assert_true(zip_lie(path, "B.tex/diffuse_std.png", 100) >= 1);
    struct ds_limits lim;
    ds_limits_default(&lim);
    lim.max_bytes = 310000;
    struct ds_problems p;
    ds_problems_init(&p, 0);
    struct ds_reader *r = NULL;
    enum ds_result res = ds_reader_open(path, &lim, &p, &r);
    if (res != DS_OK)
        t_dump(&p);
    assert_int_equal(res, DS_OK);
    uint64_t got = 0;
    assert_int_equal(ds_reader_each(r, stream_all, &got, &p), DS_REFUSED);
    assert_true(got <= lim.max_bytes);
    if (p.count != 1 || strcmp(p.items[0].rule, DS_RULE_BYTES) != 0 ||
        strcmp(p.items[0].entry, "B.tex/diffuse_std.png") != 0) {
        t_dump(&p);
        fail();
    }
    ds_reader_free(&r);
    ds_problems_cleanup(&p);
    unlink(path);
    free(path);
}

/* A bomb hidden among incompressible data: the archive's ratio as a whole is harmless, the
 * entry's own (bytes out per compressed byte read) is not, and streaming stops it. */
static void
test_entry_ratio(void **state)
{
    const struct t_entry entries[] = {
        IDX,
        {.name = "A.tex/diffuse_std.png", .size = 4u << 20, .random = true},
        {.name = "B.tex/diffuse_std.png", .size = 64u << 20},
        END,
    };
    char *path = t_tmpname();
    t_write(path, F_ZIP, entries);
    struct ds_limits lim;
    ds_limits_default(&lim);
    lim.ratio_floor = 1u << 20;
    lim.max_ratio = 50;
    struct ds_problems p;
    ds_problems_init(&p, 0);
    struct ds_reader *r = NULL;
    enum ds_result res = ds_reader_open(path, &lim, &p, &r);
    if (res != DS_OK)
        t_dump(&p);
    assert_int_equal(res, DS_OK);
    uint64_t got = 0;
    assert_int_equal(ds_reader_each(r, stream_all, &got, &p), DS_REFUSED);
    assert_true(got < (4u << 20) + (8u << 20));
    if (p.count != 1 || !t_find(&p, DS_RULE_RATIO, "B.tex/diffuse_std.png")) {
        t_dump(&p);
        fail();
    }
    ds_reader_free(&r);
    ds_problems_cleanup(&p);
    unlink(path);
    free(path);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cases),         cmocka_unit_test(test_formats),
        cmocka_unit_test(test_problem_bound), cmocka_unit_test(test_zip_bomb),
        cmocka_unit_test(test_tgz_bomb),      cmocka_unit_test(test_actual_bytes_bound),
        cmocka_unit_test(test_entry_ratio),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
