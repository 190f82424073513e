/* The blob store (db_blobs.h) and image rows (db_images.h): streaming and hashing, durable
 * commit, deduplication, garbage collection, the check, and what a crash leaves. White-box
 * where it fakes ages or damage (db_internal.h, SQL on the writer). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "db_blobs.h"
#include "db_derivatives.h"
#include "db_images.h"
#include "db_internal.h"
#include "db_store.h"
#include "db_test.h"

static char dir[64];
static struct db *db;

static int
setup(void **state)
{
    if (dt_make_dir(dir, sizeof dir, "idmat-blobtest") != 0)
        return -1;
    char err[256];
    return db_open(dir, NULL, &db, err, sizeof err) == DB_OK ? 0 : -1;
}

static int
teardown(void **state)
{
    db_close(&db);
    return dt_remove_dir(dir);
}

/* ---- helpers ------------------------------------------------------------------------------- */

static void
exec_sql(const char *fmt, ...)
{
    char sql[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(sql, sizeof sql, fmt, ap);
    va_end(ap);
    struct dbc *w = db_writer_lock(db);
    char *msg = NULL;
    int rc = dbc_exec(w, sql, NULL, NULL, &msg);
    db_writer_unlock(db);
    if (rc != SQLITE_OK)
        fail_msg("%s: %s", sql, msg);
}

static void
fill(unsigned char *buf, size_t len, unsigned seed)
{
    uint32_t x = seed * 2654435761u + 1;
    for (size_t i = 0; i < len; i++) {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        buf[i] = (unsigned char)x;
    }
}

static void
hex_of(const void *data, size_t len, char hex[65])
{
    unsigned char d[32];
    db_sha256(data, len, d);
    db_sha256_hex(d, hex);
}

/* Streams data into a temporary file and commits it. */
static void
store(const void *data, size_t len, struct db_blob *out, bool *existed)
{
    struct db_blob_tmp tmp;
    assert_int_equal(db_blob_tmp_open(db, &tmp), DB_OK);
    assert_int_equal(db_blob_tmp_write(&tmp, data, len), DB_OK);
    assert_int_equal(db_blob_commit(db, &tmp, out, existed), DB_OK);
    assert_int_equal(tmp.fd, -1);
}

/* Reads a whole file (caller frees); *len its size. NULL when it does not exist. */
static unsigned char *
slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *buf = malloc((size_t)n + 1);
    assert_non_null(buf);
    assert_int_equal(fread(buf, 1, (size_t)n, f), (size_t)n);
    fclose(f);
    *len = (size_t)n;
    return buf;
}

static size_t
count_files(const char *sub)
{
    char path[512];
    snprintf(path, sizeof path, "%s/blobs/%s", dir, sub);
    size_t n = 0;
    DIR *d = opendir(path);
    assert_non_null(d);
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        n += e->d_name[0] != '.';
    closedir(d);
    return n;
}

static bool
exists(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0;
}

static void
blob_file(const char *hex, char path[DB_BLOB_PATH_MAX])
{
    assert_int_equal(db_blob_path(db, hex, path, DB_BLOB_PATH_MAX), DB_OK);
}

/* Sets the modification time of path to age seconds ago. */
static void
age_file(const char *path, int age)
{
    struct timespec t[2] = {{.tv_sec = time(NULL) - age}, {.tv_sec = time(NULL) - age}};
    assert_int_equal(utimensat(AT_FDCWD, path, t, 0), 0);
}

/* Backdates a blob: its row and its file. */
static void
age_blob(const char *hex, int age)
{
    char path[DB_BLOB_PATH_MAX];
    blob_file(hex, path);
    age_file(path, age);
    exec_sql("UPDATE blobs SET created_at = created_at - %d WHERE sha256 = '%s'", age, hex);
}

static int64_t
make_texture(const char *project, const char *name)
{
    struct db_project p;
    enum db_result r = db_project_get(db, project, &p);
    if (r == DB_NOT_FOUND)
        r = db_project_create(db, project, "", false, &p);
    assert_int_equal(r, DB_OK);
    struct db_entity e;
    struct db_conflict conflict;
    bool created;
    assert_int_equal(
        db_entity_put(db, p.id, DB_TEXTURE, name, "{}", NULL, NULL, 0, 0, &e, &created, &conflict),
        DB_OK);
    int64_t id = e.id;
    db_entity_cleanup(&e);
    db_project_cleanup(&p);
    return id;
}

static struct db_image_spec
image_spec(const char *map, const char *res, const char *file_name, int64_t edge)
{
    return (struct db_image_spec){.map = map,
                                  .res = res,
                                  .file_name = file_name,
                                  .format = "png",
                                  .width = edge,
                                  .height = edge,
                                  .channels = 3};
}

static void
put_image(int64_t entity, const char *map, const char *res, const struct db_blob *blob,
          int64_t edge, bool *replaced)
{
    char file_name[64];
    snprintf(file_name, sizeof file_name, "%s_%s.png", map, res);
    struct db_image_spec spec = image_spec(map, res, file_name, edge);
    spec.info = "{\"mean\":[1,2,3]}";
    assert_int_equal(db_image_put(db, entity, &spec, blob, NULL, NULL, replaced), DB_OK);
}

/* ---- streaming, commit, dedup -----------------------------------------------------------------
 */

/* The FIPS 180-4 example vectors, one-shot and (a million 'a') streamed in odd pieces: the
 * content addresses of stored blobs and token hashes depend on them. */
static void
test_sha256_known_answers(void **state)
{
    const struct {
        const char *text;
        const char *want;
    } cases[] = {
        {"", "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"},
        {"abc", "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"},
        {"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq",
         "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"},
    };
    char hex[65];
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        hex_of(cases[i].text, strlen(cases[i].text), hex);
        assert_string_equal(hex, cases[i].want);
    }
    static char million[1000000];
    memset(million, 'a', sizeof million);
    struct db_sha256 s;
    db_sha256_init(&s);
    for (size_t at = 0, n = 1; at < sizeof million; at += n, n = n * 7 % 1000 + 1)
        db_sha256_update(&s, million + at, at + n > sizeof million ? sizeof million - at : n);
    unsigned char d[32];
    db_sha256_final(&s, d);
    db_sha256_hex(d, hex);
    assert_string_equal(hex, "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

static void
test_streamed_hash_equals_one_shot(void **state)
{
    static const struct {
        size_t chunk, total;
    } cases[] = {
        {1, 100000}, {7, 300001}, {4096, 1 << 20}, {65536 + 3, 3 << 20}, {1 << 20, (5 << 20) + 17},
        {1, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        size_t total = cases[i].total;
        unsigned char *data = malloc(total + 1);
        assert_non_null(data);
        fill(data, total, (unsigned)i);
        struct db_blob_tmp tmp;
        assert_int_equal(db_blob_tmp_open(db, &tmp), DB_OK);
        for (size_t off = 0; off < total; off += cases[i].chunk) {
            size_t n = total - off < cases[i].chunk ? total - off : cases[i].chunk;
            assert_int_equal(db_blob_tmp_write(&tmp, data + off, n), DB_OK);
        }
        char want[65], got[65];
        hex_of(data, total, want);
        db_blob_tmp_digest(&tmp, got);
        assert_string_equal(got, want);
        assert_int_equal(tmp.bytes, total);

        struct db_blob blob;
        assert_int_equal(db_blob_commit(db, &tmp, &blob, NULL), DB_OK);
        assert_string_equal(blob.sha256, want);
        assert_int_equal(blob.bytes, total);
        char path[DB_BLOB_PATH_MAX];
        blob_file(want, path);
        size_t len = 0;
        unsigned char *back = slurp(path, &len);
        assert_non_null(back);
        assert_int_equal(len, total);
        assert_memory_equal(back, data, total);
        free(back);
        free(data);
    }
    assert_int_equal(count_files("tmp"), 0);
}

static void
test_commit_places_file_by_hash(void **state)
{
    static const char text[] = "hello, blob store";
    char want[65];
    hex_of(text, strlen(text), want);
    struct db_blob_tmp tmp;
    assert_int_equal(db_blob_tmp_open(db, &tmp), DB_OK);
    assert_int_equal(count_files("tmp"), 1);
    assert_int_equal(db_blob_tmp_write(&tmp, text, strlen(text)), DB_OK);
    struct db_blob blob;
    bool existed = true;
    assert_int_equal(db_blob_commit(db, &tmp, &blob, &existed), DB_OK);
    assert_false(existed);
    assert_int_equal(count_files("tmp"), 0);

    char expect[DB_BLOB_PATH_MAX];
    snprintf(expect, sizeof expect, "%s/blobs/%.2s/%.2s/%s", dir, want, want + 2, want);
    char path[DB_BLOB_PATH_MAX];
    blob_file(want, path);
    assert_string_equal(path, expect);
    size_t len;
    unsigned char *back = slurp(path, &len);
    assert_non_null(back);
    assert_int_equal(len, strlen(text));
    assert_memory_equal(back, text, len);
    free(back);

    /* db_blob_open hands out a read-only descriptor with the size */
    int fd = -1;
    uint64_t bytes = 0;
    assert_int_equal(db_blob_open(db, want, &fd, &bytes), DB_OK);
    assert_int_equal(bytes, strlen(text));
    assert_int_equal(write(fd, "x", 1), -1);
    close(fd);
    /* no row yet: the caller's transaction writes it */
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM blobs"), 0);
}

static void
test_same_content_is_stored_once(void **state)
{
    static const char text[] = "the same bytes twice";
    struct db_blob a, b;
    bool existed = true;
    store(text, strlen(text), &a, &existed);
    assert_false(existed);
    store(text, strlen(text), &b, &existed);
    assert_true(existed);
    assert_string_equal(a.sha256, b.sha256);
    char path[DB_BLOB_PATH_MAX];
    blob_file(a.sha256, path);
    char sub[16];
    snprintf(sub, sizeof sub, "%.2s/%.2s", a.sha256, a.sha256 + 2);
    assert_int_equal(count_files(sub), 1);
    assert_int_equal(count_files("tmp"), 0);
    size_t len;
    unsigned char *back = slurp(path, &len);
    assert_int_equal(len, strlen(text));
    free(back);
}

/* A file written through tmp.fd (an encoder) must be rehashed; committing it without is a
 * misuse the store notices. */
static void
test_rehash_after_writing_through_fd(void **state)
{
    static const char text[] = "written by someone else";
    struct db_blob_tmp tmp;
    struct db_blob blob;
    assert_int_equal(db_blob_tmp_open(db, &tmp), DB_OK);
    assert_int_equal(write(tmp.fd, text, strlen(text)), (ssize_t)strlen(text));
    assert_int_equal(db_blob_commit(db, &tmp, &blob, NULL), DB_ERROR);
    assert_int_equal(count_files("tmp"), 0);

    assert_int_equal(db_blob_tmp_open(db, &tmp), DB_OK);
    assert_int_equal(write(tmp.fd, text, strlen(text)), (ssize_t)strlen(text));
    assert_int_equal(db_blob_tmp_rehash(&tmp), DB_OK);
    assert_int_equal(db_blob_commit(db, &tmp, &blob, NULL), DB_OK);
    char want[65];
    hex_of(text, strlen(text), want);
    assert_string_equal(blob.sha256, want);
    assert_int_equal(blob.bytes, strlen(text));
}

/* A write the file system refuses (here: the file size limit, as a full disk would) fails,
 * sticks, and the commit leaves nothing behind. In a child, since the limit is per process. */
static void
test_refused_write_sticks_and_leaves_nothing(void **state)
{
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        signal(SIGXFSZ, SIG_IGN);
        struct rlimit lim = {.rlim_cur = 4096, .rlim_max = 4096};
        setrlimit(RLIMIT_FSIZE, &lim);
        unsigned char buf[8192] = {0};
        struct db_blob_tmp tmp;
        struct db_blob blob;
        int fails = 0;
        fails += db_blob_tmp_open(db, &tmp) != DB_OK;
        fails += db_blob_tmp_write(&tmp, buf, sizeof buf) != DB_IO;
        fails += tmp.error != EFBIG;
        fails += db_blob_tmp_write(&tmp, buf, 1) != DB_IO;
        fails += db_blob_commit(db, &tmp, &blob, NULL) != DB_IO;
        _exit(fails);
    }
    int status = 0;
    assert_int_equal(waitpid(pid, &status, 0), pid);
    assert_true(WIFEXITED(status));
    assert_int_equal(WEXITSTATUS(status), 0);
    assert_int_equal(count_files("tmp"), 0);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM blobs"), 0);
}

static void
test_blob_names_are_checked(void **state)
{
    char path[DB_BLOB_PATH_MAX];
    int fd;
    const char *bad[] = {"", "../../etc/passwd",
                         "ABCDEF0000000000000000000000000000000000000000000000000000000000",
                         "abcdef000000000000000000000000000000000000000000000000000000000",
                         "abcdef00000000000000000000000000000000000000000000000000000000000"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_false(db_blob_name_ok(bad[i]));
        assert_int_equal(db_blob_path(db, bad[i], path, sizeof path), DB_ERROR);
        assert_int_equal(db_blob_open(db, bad[i], &fd, NULL), DB_ERROR);
    }
    const char *absent = "abcdef0000000000000000000000000000000000000000000000000000000000";
    assert_true(db_blob_name_ok(absent));
    assert_int_equal(db_blob_open(db, absent, &fd, NULL), DB_NOT_FOUND);
    assert_int_equal(db_blob_path(db, absent, path, 10), DB_ERROR); /* too small */
}

/* ---- images -----------------------------------------------------------------------------------
 */

struct seen {
    size_t n;
    char names[8][64];
    int64_t ids[8];
};

static void
collect(void *arg, const struct db_image *im)
{
    struct seen *s = arg;
    if (s->n < 8) {
        snprintf(s->names[s->n], sizeof s->names[0], "%s_%s", im->map, im->res);
        s->ids[s->n] = im->id;
    }
    s->n++;
}

static void
test_image_put_get_list_replace_delete(void **state)
{
    int64_t oak = make_texture("acme", "Oak");
    struct db_blob a, b, c;
    store("aaaa", 4, &a, NULL);
    store("bbbbbb", 6, &b, NULL);
    store("cc", 2, &c, NULL);
    long long rev0 = dt_query_int(db, "SELECT revision FROM entities WHERE name = 'Oak'");

    bool replaced = true;
    put_image(oak, "diffuse", "std", &a, 1024, &replaced);
    assert_false(replaced);
    assert_true(dt_query_int(db, "SELECT revision FROM entities WHERE name = 'Oak'") > rev0);
    struct db_image im;
    assert_int_equal(db_image_get(db, oak, "diffuse", "std", &im), DB_OK);
    assert_string_equal(im.sha256, a.sha256);
    assert_string_equal(im.file_name, "diffuse_std.png");
    assert_string_equal(im.format, "png");
    assert_int_equal(im.bytes, 4);
    assert_int_equal(im.width, 1024);
    assert_int_equal(im.channels, 3);
    assert_string_equal(im.info, "{\"mean\":[1,2,3]}");
    int64_t first_id = im.id;
    db_image_cleanup(&im);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM blobs"), 1); /* the row came with it */

    /* replacing keeps one row per (map, res) */
    put_image(oak, "diffuse", "std", &b, 1024, &replaced);
    assert_true(replaced);
    assert_int_equal(db_image_get(db, oak, "diffuse", "std", &im), DB_OK);
    assert_string_equal(im.sha256, b.sha256);
    assert_int_equal(im.bytes, 6);
    assert_int_equal(im.id, first_id);
    db_image_cleanup(&im);

    put_image(oak, "diffuse", "high", &c, 2048, NULL);
    put_image(oak, "diffuse", "low", &a, 512, NULL);
    put_image(oak, "alpha", "std", &a, 1024, NULL);
    struct seen all = {0};
    assert_int_equal(db_image_list(db, oak, collect, &all), DB_OK);
    assert_int_equal(all.n, 4);
    assert_string_equal(all.names[0], "alpha_std");
    assert_string_equal(all.names[1], "diffuse_low");
    assert_string_equal(all.names[2], "diffuse_std");
    assert_string_equal(all.names[3], "diffuse_high");
    struct seen diffuse = {0};
    assert_int_equal(db_images_of_map(db, oak, "diffuse", collect, &diffuse), DB_OK);
    assert_int_equal(diffuse.n, 3);
    assert_string_equal(diffuse.names[0], "diffuse_low");
    assert_string_equal(diffuse.names[2], "diffuse_high");

    /* conditions: If-None-Match: * and If-Match by blob */
    struct db_image_spec spec = image_spec("diffuse", "std", "diffuse_std.png", 1);
    assert_int_equal(db_image_put(db, oak, &spec, &c, "", NULL, NULL), DB_PRECONDITION);
    assert_int_equal(db_image_put(db, oak, &spec, &c, a.sha256, NULL, NULL), DB_PRECONDITION);
    assert_int_equal(db_image_put(db, oak, &spec, &c, b.sha256, &im, &replaced), DB_OK);
    assert_string_equal(im.sha256, c.sha256);
    assert_string_equal(im.info, "{}");
    db_image_cleanup(&im);
    spec.res = "low";
    spec.map = "normals";
    assert_int_equal(db_image_put(db, oak, &spec, &c, "", NULL, &replaced), DB_OK);
    assert_false(replaced);

    /* the schema refuses what is not a resolution or format */
    spec.res = "huge";
    assert_int_equal(db_image_put(db, oak, &spec, &c, NULL, NULL, NULL), DB_CONFLICT);

    /* only textures have images */
    struct db_project p;
    assert_int_equal(db_project_get(db, "acme", &p), DB_OK);
    struct db_entity e;
    struct db_conflict conflict;
    bool created;
    assert_int_equal(db_entity_put(db, p.id, DB_MATERIAL, "Wood", "{}", NULL, NULL, 0, 0, &e,
                                   &created, &conflict),
                     DB_OK);
    spec.res = "std";
    assert_int_equal(db_image_put(db, e.id, &spec, &c, NULL, NULL, NULL), DB_NOT_FOUND);
    assert_int_equal(db_image_put(db, 999999, &spec, &c, NULL, NULL, NULL), DB_NOT_FOUND);
    /* a blob that was never committed cannot be named */
    struct db_blob never = {.bytes = 4};
    hex_of("never", 5, never.sha256);
    assert_int_equal(db_image_put(db, oak, &spec, &never, NULL, NULL, NULL), DB_ERROR);
    db_entity_cleanup(&e);
    db_project_cleanup(&p);

    /* delete */
    assert_int_equal(db_image_delete(db, oak, "diffuse", "std", a.sha256), DB_PRECONDITION);
    assert_int_equal(db_image_delete(db, oak, "diffuse", "std", c.sha256), DB_OK);
    assert_int_equal(db_image_get(db, oak, "diffuse", "std", &im), DB_NOT_FOUND);
    assert_int_equal(db_image_delete(db, oak, "diffuse", "std", NULL), DB_NOT_FOUND);
    assert_int_equal(db_image_delete(db, oak, "alpha", "std", NULL), DB_OK);
    /* blob rows stay for the collector */
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM blobs"), 3);
}

/* Deleting the texture takes its images along; their blobs wait for gc. */
static void
test_texture_delete_cascades_images(void **state)
{
    int64_t oak = make_texture("acme", "Oak");
    struct db_blob a;
    store("aaaa", 4, &a, NULL);
    put_image(oak, "diffuse", "std", &a, 1024, NULL);
    struct db_project p;
    assert_int_equal(db_project_get(db, "acme", &p), DB_OK);
    struct db_conflict conflict;
    assert_int_equal(db_entity_delete(db, p.id, DB_TEXTURE, "Oak", 0, &conflict), DB_OK);
    db_project_cleanup(&p);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM images"), 0);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM blobs"), 1);
    struct db_gc_stats gs;
    assert_int_equal(db_gc(db, 0, NULL, &gs), DB_OK);
    assert_int_equal(gs.rows, 1);
    assert_int_equal(gs.blobs, 1);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM blobs"), 0);
}

/* ---- gc ---------------------------------------------------------------------------------------
 */

static void
write_file(const char *path, const char *text)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

static void
test_gc_removes_only_old_unreferenced(void **state)
{
    const int day = 86400, grace = 3600;
    int64_t oak = make_texture("acme", "Oak");
    struct db_blob used, old_free, young_free, rowless_old, rowless_young, recommitted;
    store("used", 4, &used, NULL);
    store("old and free", 12, &old_free, NULL);
    store("young and free", 14, &young_free, NULL);
    store("no row, old", 11, &rowless_old, NULL);
    store("no row, young", 13, &rowless_young, NULL);
    store("recommitted", 11, &recommitted, NULL);
    put_image(oak, "diffuse", "std", &used, 1024, NULL);
    put_image(oak, "diffuse", "low", &old_free, 512, NULL);
    put_image(oak, "diffuse", "high", &young_free, 2048, NULL);
    put_image(oak, "alpha", "std", &recommitted, 1024, NULL);
    assert_int_equal(db_image_delete(db, oak, "diffuse", "low", NULL), DB_OK);
    assert_int_equal(db_image_delete(db, oak, "diffuse", "high", NULL), DB_OK);
    assert_int_equal(db_image_delete(db, oak, "alpha", "std", NULL), DB_OK);
    age_blob(used.sha256, day);
    age_blob(old_free.sha256, day);
    age_blob(recommitted.sha256, day);
    char path[DB_BLOB_PATH_MAX];
    blob_file(rowless_old.sha256, path);
    age_file(path, day);
    /* an old row whose file was just committed again (an upload of the same bytes, its row
     * about to come): the row may go, the file must stay */
    store("recommitted", 11, &recommitted, NULL);

    char tmp_old[512], tmp_young[512];
    snprintf(tmp_old, sizeof tmp_old, "%s/blobs/tmp/crashed-upload", dir);
    snprintf(tmp_young, sizeof tmp_young, "%s/blobs/tmp/running-upload", dir);
    write_file(tmp_old, "half an upl");
    write_file(tmp_young, "an upload in progr");
    age_file(tmp_old, day);

    struct db_gc_stats gs;
    assert_int_equal(db_gc(db, grace, NULL, &gs), DB_OK);
    assert_int_equal(gs.rows, 2);  /* old_free, recommitted */
    assert_int_equal(gs.blobs, 2); /* old_free's file, rowless_old */
    assert_int_equal(gs.blob_bytes, 12 + 11);
    assert_int_equal(gs.tmp_files, 1);
    assert_int_equal(gs.tmp_bytes, 11);
    assert_int_equal(gs.failures, 0);

    const struct {
        const struct db_blob *blob;
        bool file, row;
    } expect[] = {
        {&used, true, true},          {&old_free, false, false},     {&young_free, true, true},
        {&rowless_old, false, false}, {&rowless_young, true, false}, {&recommitted, true, false},
    };
    for (size_t i = 0; i < sizeof expect / sizeof expect[0]; i++) {
        blob_file(expect[i].blob->sha256, path);
        char sql[160];
        snprintf(sql, sizeof sql, "SELECT count(*) FROM blobs WHERE sha256 = '%s'",
                 expect[i].blob->sha256);
        if (exists(path) != expect[i].file || (dt_query_int(db, sql) == 1) != expect[i].row)
            fail_msg("case %zu: file %d row %d", i, exists(path), (int)dt_query_int(db, sql));
    }
    assert_false(exists(tmp_old));
    assert_true(exists(tmp_young));

    /* what is left is consistent */
    struct db_check_stats cs;
    assert_int_equal(db_check(db, NULL, NULL, &cs), DB_OK);
    assert_int_equal(cs.orphans, 2); /* rowless_young, recommitted */
    assert_int_equal(cs.tmp_files, 1);

    /* and a second pass with nothing to do does nothing */
    assert_int_equal(db_gc(db, grace, NULL, &gs), DB_OK);
    assert_int_equal(gs.rows + gs.blobs + gs.tmp_files, 0);
}

/* A derivative whose source (its source_sha256) no image uses any more is collected with its
 * blob; one whose source is still an image stays. */
static void
test_gc_removes_derivatives_of_gone_sources(void **state)
{
    int64_t oak = make_texture("acme", "Oak");
    struct db_blob src_kept, src_gone, d_kept, d_gone;
    store("kept source", 11, &src_kept, NULL);
    store("gone source", 11, &src_gone, NULL);
    store("kept derivative", 15, &d_kept, NULL);
    store("gone derivative", 15, &d_gone, NULL);
    put_image(oak, "diffuse", "high", &src_kept, 2048, NULL);
    put_image(oak, "normals", "high", &src_gone, 2048, NULL);
    /* gc reads the source from its column, not off the key: these keys do not start with it */
    const char *key_kept = "kept|diffuse|1024|jpeg q90|derive/1";
    const char *key_gone = "gone|normals|1024|jpeg q90 444|derive/1";
    struct db_derivative_id id_kept = {key_kept, src_kept.sha256, "jpeg q90|derive/1"};
    struct db_derivative_id id_gone = {key_gone, src_gone.sha256, "jpeg q90 444|derive/1"};
    assert_int_equal(db_derivative_put(db, &id_kept, &d_kept, 1024, 1024), DB_OK);
    assert_int_equal(db_derivative_put(db, &id_gone, &d_gone, 1024, 1024), DB_OK);
    assert_int_equal(db_image_delete(db, oak, "normals", "high", NULL), DB_OK);

    struct db_gc_stats gs;
    assert_int_equal(db_gc(db, 0, NULL, &gs), DB_OK);
    assert_int_equal(gs.derivatives, 1);
    struct db_derivative d;
    assert_int_equal(db_derivative_get(db, key_kept, &d), DB_OK);
    assert_string_equal(d.sha256, d_kept.sha256);
    assert_int_equal(db_derivative_get(db, key_gone, &d), DB_NOT_FOUND);
    char path[DB_BLOB_PATH_MAX];
    blob_file(d_gone.sha256, path);
    assert_false(exists(path)); /* and its blob went in the same pass */
    blob_file(d_kept.sha256, path);
    assert_true(exists(path));
    assert_int_equal(db_check(db, NULL, NULL, NULL), DB_OK);
}

/* A cancelled pass stops between files (the server's shutdown does this). */
static void
test_gc_stops_when_cancelled(void **state)
{
    struct db_blob blob;
    store("garbage", 7, &blob, NULL);
    char path[DB_BLOB_PATH_MAX], tmp[512];
    blob_file(blob.sha256, path);
    age_file(path, 86400);
    snprintf(tmp, sizeof tmp, "%s/blobs/tmp/crashed-upload", dir);
    write_file(tmp, "half");
    age_file(tmp, 86400);
    atomic_bool cancel;
    atomic_init(&cancel, true);
    struct db_gc_stats gs;
    assert_int_equal(db_gc(db, 3600, &cancel, &gs), DB_OK);
    assert_int_equal(gs.blobs + gs.tmp_files, 0);
    assert_true(exists(path));
    assert_true(exists(tmp));
    atomic_store(&cancel, false);
    assert_int_equal(db_gc(db, 3600, &cancel, &gs), DB_OK);
    assert_int_equal(gs.blobs, 1);
    assert_int_equal(gs.tmp_files, 1);
}

/* The moment that matters, made to happen: an upload commits the very blob the collector has
 * just judged garbage, and then references it. For a blob with an old unreferenced row (the row
 * pass) and for an old file without a row (the file pass), the collector must keep the file. */
struct recommit {
    const char *path, *text;
    int64_t entity;
    const char *res;
    int done;
};

static void
recommit_now(void *arg, const char *path)
{
    struct recommit *rc = arg;
    if (rc->done || strcmp(path, rc->path) != 0)
        return;
    rc->done = 1;
    struct db_blob blob;
    store(rc->text, strlen(rc->text), &blob, NULL);
    put_image(rc->entity, "diffuse", rc->res, &blob, 1024, NULL);
}

static void
test_gc_keeps_a_blob_committed_while_it_decides(void **state)
{
    static const char *const texts[] = {"an old unreferenced row", "an old file without a row"};
    static const char *const res[] = {"std", "low"};
    int64_t oak = make_texture("acme", "Oak");
    for (int pass = 0; pass < 2; pass++) {
        struct db_blob blob;
        store(texts[pass], strlen(texts[pass]), &blob, NULL);
        if (pass == 0) { /* a row, referenced once, no longer */
            put_image(oak, "alpha", "std", &blob, 1024, NULL);
            assert_int_equal(db_image_delete(db, oak, "alpha", "std", NULL), DB_OK);
        }
        age_blob(blob.sha256, 86400);
        char path[DB_BLOB_PATH_MAX];
        blob_file(blob.sha256, path);
        struct recommit rc = {.path = path, .text = texts[pass], .entity = oak, .res = res[pass]};
        db_gc_before_remove = recommit_now;
        db_gc_before_remove_arg = &rc;
        struct db_gc_stats gs;
        enum db_result r = db_gc(db, 3600, NULL, &gs);
        db_gc_before_remove = NULL;
        assert_int_equal(r, DB_OK);
        assert_true(rc.done);
        assert_int_equal(gs.blobs, 0);
        assert_true(exists(path));
        struct db_check_stats cs;
        assert_int_equal(db_check(db, NULL, NULL, &cs), DB_OK);
        assert_int_equal(cs.images, (uint64_t)pass + 1);
    }
}

/* Uploads of two alternating contents into one image slot while the collector runs with a
 * short grace: each replacement leaves the other blob unreferenced, so the collector keeps
 * trying to take the very blob the next upload commits again. Nothing may end up with a row
 * but no file. */
struct race {
    int64_t entity;
    atomic_int stop;
    atomic_int failures;
};

static void *
uploader(void *arg)
{
    struct race *rc = arg;
    for (int i = 0; i < 150; i++) {
        const char *text = i % 2 ? "content one" : "content two";
        struct db_blob_tmp tmp;
        struct db_blob blob;
        struct db_image_spec spec = image_spec("diffuse", "std", "diffuse_std.png", 8);
        if (db_blob_tmp_open(db, &tmp) != DB_OK ||
            db_blob_tmp_write(&tmp, text, strlen(text)) != DB_OK ||
            db_blob_commit(db, &tmp, &blob, NULL) != DB_OK ||
            db_image_put(db, rc->entity, &spec, &blob, NULL, NULL, NULL) != DB_OK)
            rc->failures++;
        if (i % 10 == 0) { /* let both blobs grow older than the grace period */
            exec_sql("UPDATE blobs SET created_at = created_at - 10");
            for (int k = 0; k < 2; k++) {
                const char *t = k ? "content one" : "content two";
                char hex[65], path[DB_BLOB_PATH_MAX];
                hex_of(t, strlen(t), hex);
                blob_file(hex, path);
                struct timespec old[2] = {{.tv_sec = time(NULL) - 10}, {.tv_sec = time(NULL) - 10}};
                utimensat(AT_FDCWD, path, old, 0); /* may be gone: collected */
            }
        }
    }
    rc->stop = 1;
    return NULL;
}

static void *
collector(void *arg)
{
    struct race *rc = arg;
    while (!rc->stop) {
        struct db_gc_stats gs;
        if (db_gc(db, 1, NULL, &gs) != DB_OK)
            rc->failures++;
    }
    return NULL;
}

static void
test_gc_is_safe_against_concurrent_uploads(void **state)
{
    struct race rc = {.entity = make_texture("acme", "Oak")};
    pthread_t up, gc;
    pthread_create(&up, NULL, uploader, &rc);
    pthread_create(&gc, NULL, collector, &rc);
    pthread_join(up, NULL);
    pthread_join(gc, NULL);
    assert_int_equal(rc.failures, 0);
    struct db_check_stats cs;
    assert_int_equal(db_check(db, NULL, NULL, &cs), DB_OK);
    assert_int_equal(cs.images, 1);
}

/* ---- check ------------------------------------------------------------------------------------
 */

struct faults {
    size_t n;
    char first[512];
};

static void
on_fault(void *arg, const char *fault)
{
    struct faults *f = arg;
    if (f->n++ == 0)
        snprintf(f->first, sizeof f->first, "%s", fault);
}

static void
damage_truncate(const char *path, const char *hex)
{
    assert_int_equal(truncate(path, 3), 0);
}

static void
damage_content(const char *path, const char *hex)
{
    write_file(path, "IMAGE CONTENT"); /* the same length, other bytes */
}

static void
damage_unlink(const char *path, const char *hex)
{
    assert_int_equal(unlink(path), 0);
}

static void
damage_blob_row(const char *path, const char *hex)
{
    struct dbc *w = db_writer_lock(db);
    assert_int_equal(dbc_exec(w,
                              "PRAGMA foreign_keys = OFF; DELETE FROM blobs; "
                              "PRAGMA foreign_keys = ON;",
                              NULL, NULL, NULL),
                     SQLITE_OK);
    db_writer_unlock(db);
}

static void
test_check_clean_and_faults(void **state)
{
    static const struct {
        void (*damage)(const char *path, const char *hex);
        const char *says;
    } cases[] = {
        {NULL, NULL},
        {damage_truncate, "3 bytes long"},
        {damage_content, "damaged"},
        {damage_unlink, "missing"},
        {damage_blob_row, "no row in blobs"},
    };
    static const char text[] = "image content";
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        exec_sql("DELETE FROM images; DELETE FROM blobs; DELETE FROM entities; "
                 "DELETE FROM projects");
        int64_t oak = make_texture("acme", "Oak");
        struct db_blob blob;
        store(text, strlen(text), &blob, NULL);
        put_image(oak, "diffuse", "std", &blob, 1024, NULL);
        char path[DB_BLOB_PATH_MAX];
        blob_file(blob.sha256, path);
        if (cases[i].damage != NULL)
            cases[i].damage(path, blob.sha256);

        struct faults f = {0};
        struct db_check_stats cs;
        enum db_result r = db_check(db, on_fault, &f, &cs);
        if (cases[i].says == NULL) {
            assert_int_equal(r, DB_OK);
            assert_int_equal(f.n, 0);
            assert_int_equal(cs.blobs, 1);
            assert_int_equal(cs.blob_bytes, strlen(text));
            assert_int_equal(cs.images, 1);
            assert_int_equal(cs.orphans, 0);
            continue;
        }
        if (r != DB_CORRUPT || f.n != 1 || strstr(f.first, cases[i].says) == NULL ||
            strstr(f.first, blob.sha256) == NULL)
            fail_msg("case %zu: %s, %zu faults, first: %s", i, db_result_name(r), f.n, f.first);
        assert_int_equal(cs.faults, 1);
        /* repair: the same bytes again make the file whole */
        if (cases[i].damage != damage_blob_row) {
            store(text, strlen(text), &blob, NULL);
            assert_int_equal(db_check(db, NULL, NULL, &cs), DB_OK);
        }
    }
}

/* ---- crash safety -----------------------------------------------------------------------------
 */

/* A process killed in the middle of an upload leaves a temporary file and nothing else; killed
 * after the commit of the file but before its row, a file without a row. Neither is a fault,
 * and the collector removes both. */
static void
test_killed_upload_leaves_no_row_and_no_blob(void **state)
{
    for (int after_commit = 0; after_commit <= 1; after_commit++) {
        pid_t pid = fork();
        assert_true(pid >= 0);
        if (pid == 0) {
            unsigned char buf[100000];
            fill(buf, sizeof buf, 42);
            struct db_blob_tmp tmp;
            struct db_blob blob;
            if (db_blob_tmp_open(db, &tmp) != DB_OK ||
                db_blob_tmp_write(&tmp, buf, sizeof buf / 2) != DB_OK)
                _exit(1);
            if (after_commit && db_blob_commit(db, &tmp, &blob, NULL) != DB_OK)
                _exit(1);
            kill(getpid(), SIGKILL);
            _exit(1);
        }
        int status = 0;
        assert_int_equal(waitpid(pid, &status, 0), pid);
        assert_true(WIFSIGNALED(status));
        assert_int_equal(WTERMSIG(status), SIGKILL);

        assert_int_equal(dt_query_int(db, "SELECT count(*) FROM blobs"), 0);
        struct faults f = {0};
        struct db_check_stats cs;
        assert_int_equal(db_check(db, on_fault, &f, &cs), DB_OK);
        assert_int_equal(f.n, 0);
        assert_int_equal(cs.tmp_files, after_commit ? 0 : 1);
        assert_int_equal(cs.orphans, after_commit ? 1 : 0);
        assert_int_equal(count_files("tmp"), after_commit ? 0 : 1);

        struct db_gc_stats gs;
        assert_int_equal(db_gc(db, 0, NULL, &gs), DB_OK);
        assert_int_equal(gs.tmp_files, after_commit ? 0 : 1);
        assert_int_equal(gs.tmp_bytes, after_commit ? 0 : 50000);
        assert_int_equal(gs.blobs, after_commit ? 1 : 0);
        assert_int_equal(count_files("tmp"), 0);
        assert_int_equal(db_check(db, NULL, NULL, &cs), DB_OK);
        assert_int_equal(cs.orphans + cs.tmp_files, 0);
    }
}

int
main(void)
{
#define T(name) cmocka_unit_test_setup_teardown(name, setup, teardown)
    const struct CMUnitTest tests[] = {
        T(test_sha256_known_answers),
        T(test_streamed_hash_equals_one_shot),
        T(test_commit_places_file_by_hash),
        T(test_same_content_is_stored_once),
        T(test_rehash_after_writing_through_fd),
        T(test_refused_write_sticks_and_leaves_nothing),
        T(test_blob_names_are_checked),
        T(test_image_put_get_list_replace_delete),
        T(test_texture_delete_cascades_images),
        T(test_gc_removes_only_old_unreferenced),
        T(test_gc_removes_derivatives_of_gone_sources),
        T(test_gc_stops_when_cancelled),
        T(test_gc_keeps_a_blob_committed_while_it_decides),
        T(test_gc_is_safe_against_concurrent_uploads),
        T(test_check_clean_and_faults),
        T(test_killed_upload_leaves_no_row_and_no_blob),
    };
#undef T
    return cmocka_run_group_tests(tests, NULL, NULL);
}
