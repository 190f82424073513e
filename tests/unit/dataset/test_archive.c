/*
 * ds_archive reader on well-formed data sets: zip and tar.gz, the wrapping folder, entry kinds,
 * streaming the data in bounded chunks; and the zip writer, read back by the reader and checked
 * by `unzip -t` where unzip is installed.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "ds_test.h"

#define INDEX_JSON "{\"Version\": \"1.2\"}"

struct collect {
    char *data;
    size_t len, cap;
    size_t chunks, max_chunk;
};

static bool
collect_sink(void *ctx, const void *data, size_t len)
{
    struct collect *c = ctx;
    if (c->len + len > c->cap) {
        c->cap = (c->len + len) * 2;
        c->data = realloc(c->data, c->cap);
        assert_non_null(c->data);
    }
    memcpy(c->data + c->len, data, len);
    c->len += len;
    c->chunks++;
    if (len > c->max_chunk)
        c->max_chunk = len;
    return true;
}

/* Per pass: every entry's content, by ordinal. */
struct pass {
    struct collect got[16];
    size_t seen;
};

static enum ds_each
take_all(void *ctx, struct ds_reader *r, const struct ds_entry *e)
{
    struct pass *p = ctx;
    assert_true(e->ordinal < 16);
    p->seen++;
    assert_int_equal(ds_reader_data(r, collect_sink, &p->got[e->ordinal]), DS_OK);
    return DS_EACH_NEXT;
}

static void
pass_cleanup(struct pass *p)
{
    for (size_t i = 0; i < 16; i++)
        free(p->got[i].data);
}

static const struct t_entry good[] = {
    {.name = "Oak.tex/", .type = T_DIR},
    {.name = "Oak.tex/diffuse_std.jpg", .data = "jpeg bytes"},
    {.name = "Oak.tex/Normals_STD.PNG", .data = "png bytes"},
    {.name = "index.json", .data = INDEX_JSON},
    {.name = "__MACOSX/._index.json", .data = "apple double"},
    {.name = "notes.txt", .data = "hello"},
    {.name = "Oak.tex/standard.jpeg", .data = "old name"},
    {.name = NULL},
};

static void
check_good(const char *path, const char *wrapper)
{
    struct ds_problems p;
    ds_problems_init(&p, 0);
    struct ds_reader *r = NULL;
    enum ds_result res = ds_reader_open(path, NULL, &p, &r);
    if (res != DS_OK)
        t_dump(&p);
    assert_int_equal(res, DS_OK);
    assert_int_equal(p.count, 0);
    if (wrapper)
        assert_string_equal(ds_reader_wrapper(r), wrapper);
    else
        assert_null(ds_reader_wrapper(r));
    assert_int_equal(ds_reader_count(r), 6); /* the directory is not an entry */
    static const struct {
        const char *path;
        enum ds_entry_kind kind;
    } want[] = {
        {"Oak.tex/diffuse_std.jpg", DS_ENTRY_TEXTURE},
        {"Oak.tex/Normals_STD.PNG", DS_ENTRY_TEXTURE},
        {"index.json", DS_ENTRY_INDEX},
        {"__MACOSX/._index.json", DS_ENTRY_IGNORED},
        {"notes.txt", DS_ENTRY_OTHER},
        {"Oak.tex/standard.jpeg", DS_ENTRY_OTHER},
    };
    for (size_t i = 0; i < 6; i++) {
        const struct ds_entry *e = ds_reader_entry(r, i);
        assert_string_equal(e->path, want[i].path);
        assert_int_equal(e->kind, want[i].kind);
        assert_int_equal(e->ordinal, i);
    }
    const struct ds_entry *tex = ds_reader_entry(r, 1);
    assert_string_equal(tex->texture, "Oak");
    assert_int_equal(tex->file.map, IMG_MAP_NORMALS);
    assert_int_equal(tex->file.res, IMG_RES_STD);
    assert_int_equal(tex->file.format, IMG_FORMAT_PNG);
    assert_int_equal(tex->size, 9);
    assert_string_equal(ds_reader_index(r)->path, "index.json");

    /* Two passes read the same bytes. */
    for (int round = 0; round < 2; round++) {
        struct pass pass = {0};
        struct ds_problems p2;
        ds_problems_init(&p2, 0);
        assert_int_equal(ds_reader_each(r, take_all, &pass, &p2), DS_OK);
        assert_int_equal(pass.seen, 6);
        assert_int_equal(pass.got[2].len, strlen(INDEX_JSON));
        assert_memory_equal(pass.got[2].data, INDEX_JSON, strlen(INDEX_JSON));
        assert_memory_equal(pass.got[0].data, "jpeg bytes", 10);
        pass_cleanup(&pass);
        ds_problems_cleanup(&p2);
    }
    ds_reader_free(&r);
    assert_null(r);
    ds_problems_cleanup(&p);
}

static void
test_zip(void **state)
{
    char *path = t_tmpname();
    t_write(path, F_ZIP, good);
    check_good(path, NULL);
    unlink(path);
    free(path);
}

static void
test_tgz_wrapped(void **state)
{
    struct t_entry wrapped[16];
    char names[16][128];
    size_t n = 0;
    for (const struct t_entry *t = good; t->name; t++, n++) {
        wrapped[n] = *t;
        /* __MACOSX sits outside the wrapper, as macOS's archiver puts it; "./" as tar writes it */
        if (strncmp(t->name, "__MACOSX", 8) == 0)
            snprintf(names[n], sizeof names[n], "%s", t->name);
        else
            snprintf(names[n], sizeof names[n], "./Lieferung 2024//%s", t->name);
        wrapped[n].name = names[n];
    }
    wrapped[n] = (struct t_entry){.name = NULL};
    char *path = t_tmpname();
    t_write(path, F_TGZ, wrapped);
    check_good(path, "Lieferung 2024");
    unlink(path);
    free(path);
}

/* A callback that stops after the index: the importer's first pass. */
static enum ds_each
index_only(void *ctx, struct ds_reader *r, const struct ds_entry *e)
{
    if (e->kind != DS_ENTRY_INDEX)
        return DS_EACH_NEXT;
    assert_int_equal(ds_reader_data(r, collect_sink, ctx), DS_OK);
    return DS_EACH_STOP;
}

static void
test_index_first(void **state)
{
    char *path = t_tmpname();
    t_write(path, F_TAR, good);
    struct ds_problems p;
    ds_problems_init(&p, 0);
    struct ds_reader *r = NULL;
    assert_int_equal(ds_reader_open(path, NULL, &p, &r), DS_OK);
    struct collect c = {0};
    assert_int_equal(ds_reader_each(r, index_only, &c, &p), DS_OK);
    assert_int_equal(c.len, strlen(INDEX_JSON));
    free(c.data);
    ds_reader_free(&r);
    ds_problems_cleanup(&p);
    unlink(path);
    free(path);
}

/* A large entry reaches the sink in chunks of at most DS_CHUNK: memory stays bounded. */
static void
test_large_entry_chunks(void **state)
{
    const struct t_entry big[] = {
        {.name = "index.json", .data = INDEX_JSON},
        {.name = "Big.tex/diffuse_std.png", .size = 40u << 20},
        {.name = NULL},
    };
    for (int f = F_ZIP; f <= F_TGZ; f++) {
        char *path = t_tmpname();
        t_write(path, (enum t_format)f, big);
        struct ds_problems p;
        ds_problems_init(&p, 0);
        struct ds_reader *r = NULL;
        struct ds_limits lim; /* zeros deflate 1000:1; the ratio is the hostile test's */
        ds_limits_default(&lim);
        lim.max_ratio = 1e6;
        assert_int_equal(ds_reader_open(path, &lim, &p, &r), DS_OK);
        struct pass pass = {0};
        assert_int_equal(ds_reader_each(r, take_all, &pass, &p), DS_OK);
        assert_int_equal(pass.got[1].len, 40u << 20);
        assert_true(pass.got[1].max_chunk <= DS_CHUNK);
        assert_true(pass.got[1].chunks >= (40u << 20) / DS_CHUNK);
        pass_cleanup(&pass);
        ds_reader_free(&r);
        ds_problems_cleanup(&p);
        unlink(path);
        free(path);
    }
}

static bool
refuse_sink(void *ctx, const void *data, size_t len)
{
    ++*(int *)ctx;
    return false;
}

static enum ds_each
take_refusing(void *ctx, struct ds_reader *r, const struct ds_entry *e)
{
    assert_int_equal(ds_reader_data(r, refuse_sink, ctx), DS_SINK);
    /* Data is taken once per entry. */
    assert_int_equal(ds_reader_data(r, refuse_sink, ctx), DS_BADARG);
    return DS_EACH_NEXT;
}

/* A sink that says stop ends the pass with DS_SINK; outside a pass there is no data. */
static void
test_sink_stops(void **state)
{
    char *path = t_tmpname();
    t_write(path, F_ZIP, good);
    struct ds_problems p;
    ds_problems_init(&p, 0);
    struct ds_reader *r = NULL;
    assert_int_equal(ds_reader_open(path, NULL, &p, &r), DS_OK);
    int calls = 0;
    assert_int_equal(ds_reader_each(r, take_refusing, &calls, &p), DS_SINK);
    assert_int_equal(calls, 1);
    assert_int_equal(p.count, 0);
    assert_int_equal(ds_reader_data(r, refuse_sink, &calls), DS_BADARG);
    ds_reader_free(&r);
    ds_problems_cleanup(&p);
    unlink(path);
    free(path);
}

/* ---- writer ----------------------------------------------------------------------------- */

static bool
file_write(void *ctx, const void *data, size_t len)
{
    return fwrite(data, 1, len, ctx) == len;
}

struct source {
    const char *data; /* NULL: pseudo-random bytes */
    size_t size, done;
    uint32_t seed;
};

static long
source_read(void *ctx, void *buf, size_t cap)
{
    struct source *s = ctx;
    size_t n = s->size - s->done < cap ? s->size - s->done : cap;
    for (size_t i = 0; i < n; i++) {
        if (s->data) {
            ((char *)buf)[i] = s->data[s->done + i];
        } else {
            s->seed = s->seed * 1103515245u + 12345u;
            ((unsigned char *)buf)[i] = (unsigned char)(s->seed >> 16);
        }
    }
    s->done += n;
    return (long)n;
}

static bool
has_unzip(void)
{
    return access("/usr/bin/unzip", X_OK) == 0;
}

static void
test_writer(void **state)
{
    char *path = t_tmpname();
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    struct ds_writer *w = NULL;
    assert_int_equal(ds_writer_new(file_write, f, 1700000000, &w), DS_OK);
    /* A compressible index of 200 kB and two incompressible "images". */
    size_t json_len = 200000;
    char *json = malloc(json_len + 1);
    for (size_t i = 0; i < json_len; i++)
        json[i] = "{\"Version\":\"1.2\"} "[i % 18];
    json[json_len] = '\0';
    struct source idx = {.data = json, .size = json_len};
    struct source img1 = {.size = 3u << 20, .seed = 1}, img2 = {.size = 1000, .seed = 2};
    assert_int_equal(ds_writer_add(w, "index.json", json_len, DS_DEFLATE, source_read, &idx),
                     DS_OK);
    assert_int_equal(
        ds_writer_add(w, "Oak.tex/diffuse_std.jpg", img1.size, DS_STORE, source_read, &img1),
        DS_OK);
    assert_int_equal(
        ds_writer_add(w, "Oak.tex/normals_std.png", img2.size, DS_STORE, source_read, &img2),
        DS_OK);
    /* Refused names never reach the archive. */
    struct source none = {.data = "", .size = 0};
    assert_int_equal(ds_writer_add(w, "../evil", 0, DS_STORE, source_read, &none), DS_BADARG);
    assert_int_equal(ds_writer_add(w, "/abs", 0, DS_STORE, source_read, &none), DS_BADARG);
    assert_int_equal(ds_writer_finish(w), DS_OK);
    ds_writer_free(&w);
    assert_null(w);
    assert_int_equal(fclose(f), 0);

    /* Stored images, deflated index: the archive is about the images' size. */
    FILE *g = fopen(path, "rb");
    fseek(g, 0, SEEK_END);
    long size = ftell(g);
    fclose(g);
    assert_true(size > (long)(img1.size + img2.size));
    assert_true(size < (long)(img1.size + img2.size + json_len / 2));

    if (has_unzip()) {
        char cmd[4200];
        snprintf(cmd, sizeof cmd, "unzip -tqq '%s'", path);
        assert_int_equal(system(cmd), 0);
        snprintf(cmd, sizeof cmd, "unzip -v '%s' | grep -q 'Stored.*diffuse_std.jpg'", path);
        assert_int_equal(system(cmd), 0);
        snprintf(cmd, sizeof cmd, "unzip -v '%s' | grep -q 'Defl.*index.json'", path);
        assert_int_equal(system(cmd), 0);
    } else {
        print_message("unzip not installed: skipping the unzip -t check\n");
    }

    struct ds_problems p;
    ds_problems_init(&p, 0);
    struct ds_reader *r = NULL;
    assert_int_equal(ds_reader_open(path, NULL, &p, &r), DS_OK);
    assert_int_equal(ds_reader_count(r), 3);
    struct pass pass = {0};
    assert_int_equal(ds_reader_each(r, take_all, &pass, &p), DS_OK);
    assert_int_equal(pass.got[0].len, json_len);
    assert_memory_equal(pass.got[0].data, json, json_len);
    struct source again = {.size = 3u << 20, .seed = 1};
    char *want = malloc(again.size);
    assert_int_equal(source_read(&again, want, again.size), (long)again.size);
    assert_int_equal(pass.got[1].len, again.size);
    assert_memory_equal(pass.got[1].data, want, again.size);
    free(want);
    pass_cleanup(&pass);
    ds_reader_free(&r);
    ds_problems_cleanup(&p);
    free(json);
    unlink(path);
    free(path);
}

/* A source that yields fewer bytes than declared fails the entry. */
static void
test_writer_short_source(void **state)
{
    char *path = t_tmpname();
    FILE *f = fopen(path, "wb");
    struct ds_writer *w = NULL;
    assert_int_equal(ds_writer_new(file_write, f, 0, &w), DS_OK);
    struct source s = {.data = "abc", .size = 3};
    assert_int_equal(ds_writer_add(w, "a.json", 10, DS_DEFLATE, source_read, &s), DS_IO);
    assert_int_equal(ds_writer_finish(w), DS_BADARG);
    ds_writer_free(&w);
    fclose(f);
    unlink(path);
    free(path);
}

static bool
gone_write(void *ctx, const void *data, size_t len)
{
    return false; /* the client went away */
}

/* A receiver that stops fails the entry with DS_SINK; freeing the unfinished writer sends
 * nothing more. */
static void
test_writer_receiver_gone(void **state)
{
    struct ds_writer *w = NULL;
    assert_int_equal(ds_writer_new(gone_write, NULL, 0, &w), DS_OK);
    struct source s = {.size = 1u << 20, .seed = 3};
    assert_int_equal(ds_writer_add(w, "A.tex/diffuse_std.jpg", s.size, DS_STORE, source_read, &s),
                     DS_SINK);
    assert_int_equal(ds_writer_add(w, "index.json", 0, DS_DEFLATE, source_read, &s), DS_BADARG);
    ds_writer_free(&w);
    assert_null(w);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_zip),
        cmocka_unit_test(test_tgz_wrapped),
        cmocka_unit_test(test_index_first),
        cmocka_unit_test(test_large_entry_chunks),
        cmocka_unit_test(test_sink_stops),
        cmocka_unit_test(test_writer),
        cmocka_unit_test(test_writer_short_source),
        cmocka_unit_test(test_writer_receiver_gone),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
