/*
 * test_s3_store: the S3 blob store (db_options.blobs = "s3://...") behind the db_blob_* API,
 * against the real Ceph RGW of scripts/test-s3.sh (label s3). Every test has a store of its
 * own under a prefix of its own in the one bucket: a commit is an object there, a read after
 * the local cache was dropped fetches it (once for eight threads), gc and check see the
 * bucket, and a refused credential fails db_open() with a sentence for the operator.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <cmocka.h>

#include "db_blobs.h"
#include "db_images.h"
#include "db_internal.h"
#include "db_s3.h"
#include "db_store.h"
#include "env_file.h"
#include "noise.h"
#include "unit/db/db_test.h"

static char g_base[1024]; /* IDMATD_BLOBS of the fixture: s3://BUCKET?endpoint=...&region=... */
static char g_run[48];    /* this run's prefix: runs never see each other's keys */

struct store {
    char dir[64];
    char url[1400];
    char prefix[96];
    uint64_t cache_bytes; /* 0: the default */
    struct db *db;
};

static void
store_open(struct store *s, const char *name)
{
    assert_int_equal(dt_make_dir(s->dir, sizeof s->dir, "idmat-s3store"), 0);
    snprintf(s->prefix, sizeof s->prefix, "%s/%s", g_run, name);
    snprintf(s->url, sizeof s->url, "%s&prefix=%s", g_base, s->prefix);
    struct db_options o = {.blobs = s->url, .blob_cache_bytes = s->cache_bytes};
    char err[512];
    enum db_result r = db_open(s->dir, &o, &s->db, err, sizeof err);
    if (r != DB_OK)
        fail_msg("db_open: %s", err);
}

static void
store_reopen(struct store *s)
{
    db_close(&s->db);
    struct db_options o = {.blobs = s->url, .blob_cache_bytes = s->cache_bytes};
    char err[512];
    if (db_open(s->dir, &o, &s->db, err, sizeof err) != DB_OK)
        fail_msg("db_open: %s", err);
}

static void
store_close(struct store *s)
{
    db_close(&s->db);
    dt_remove_dir(s->dir);
}

/* Drops the local cache of objects, as on a fresh node. */
static void
drop_cache(struct store *s)
{
    db_close(&s->db);
    char path[200];
    snprintf(path, sizeof path, "%s/blobs/cache", s->dir);
    dt_remove_dir(path);
    store_reopen(s);
}

/* Commits n pseudo-random bytes (seeded) as a blob. */
static void
commit(struct store *s, size_t n, unsigned seed, struct db_blob *out)
{
    unsigned char *data = malloc(n ? n : 1);
    assert_non_null(data);
    uint32_t x = seed * 2654435761u + 7;
    noise_fill(&x, data, n);
    struct db_blob_tmp tmp;
    assert_int_equal(db_blob_tmp_open(s->db, &tmp), DB_OK);
    assert_int_equal(db_blob_tmp_write(&tmp, data, n), DB_OK);
    assert_int_equal(db_blob_commit(s->db, &tmp, out, NULL), DB_OK);
    free(data);
}

/* The SHA-256 of everything fd holds, as hex. */
static void
fd_hex(int fd, char hex[DB_SHA256_HEX_LEN + 1], uint64_t *bytes)
{
    struct db_sha256 h;
    int error = 0;
    assert_int_equal(db_hash_fd(fd, &h, bytes, &error), DB_OK);
    unsigned char d[32];
    db_sha256_final(&h, d);
    db_sha256_hex(d, hex);
}

/* A client of the bucket itself, to look behind the store's back. */
static struct db_s3 *
bucket(void)
{
    struct db_s3 *s3 = NULL;
    struct db_s3_error err;
    assert_int_equal(db_s3_open(g_base, NULL, &s3, &err), DB_S3_OK);
    return s3;
}

static void
object_key(const struct store *s, const char *hex, char *key, size_t n)
{
    snprintf(key, n, "%s/%.2s/%.2s/%s", s->prefix, hex, hex + 2, hex);
}

static int64_t
make_texture(struct db *db, const char *name)
{
    struct db_project p;
    enum db_result r = db_project_get(db, "acme", &p);
    if (r == DB_NOT_FOUND)
        r = db_project_create(db, "acme", "", false, &p);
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

static void
put_image(struct db *db, const char *texture, const struct db_blob *blob)
{
    struct db_image_spec spec = {.map = "diffuse",
                                 .res = "std",
                                 .file_name = "diffuse_std.png",
                                 .format = "png",
                                 .width = 4,
                                 .height = 4,
                                 .channels = 3};
    assert_int_equal(db_image_put(db, make_texture(db, texture), &spec, blob, NULL, NULL, NULL),
                     DB_OK);
}

/* ---- tests ------------------------------------------------------------------------------------
 */

/* A committed blob is an object under the store's prefix; after the cache is dropped it is
 * fetched back byte-exact (a miss), and then served from the cache (a hit). */
static void
test_commit_then_open_without_cache(void **state)
{
    struct store s = {0};
    store_open(&s, "commit");
    struct db_blob b;
    commit(&s, 300000, 1, &b);

    struct db_s3 *s3 = bucket();
    char key[300];
    object_key(&s, b.sha256, key, sizeof key);
    uint64_t size = 0;
    struct db_s3_error err;
    assert_int_equal(db_s3_head(s3, key, &size, NULL, &err), DB_S3_OK);
    assert_int_equal(size, 300000);
    db_s3_free(&s3);

    drop_cache(&s);
    int fd = -1;
    uint64_t bytes = 0;
    assert_int_equal(db_blob_open(s.db, b.sha256, &fd, &bytes), DB_OK);
    assert_int_equal(bytes, 300000);
    char hex[DB_SHA256_HEX_LEN + 1];
    fd_hex(fd, hex, &bytes);
    assert_string_equal(hex, b.sha256);
    close(fd);
    struct db_blob_stats st;
    db_blob_stats(s.db, &st);
    assert_true(st.s3);
    assert_int_equal(st.cache_misses, 1);
    assert_int_equal(db_blob_open(s.db, b.sha256, &fd, &bytes), DB_OK);
    close(fd);
    db_blob_stats(s.db, &st);
    assert_int_equal(st.cache_misses, 1);
    assert_int_equal(st.cache_hits, 1);

    /* a blob nobody stored is not found, and the import's unsynced commit is durable at once */
    char absent[DB_SHA256_HEX_LEN + 1];
    memset(absent, 'e', DB_SHA256_HEX_LEN);
    absent[DB_SHA256_HEX_LEN] = '\0';
    assert_int_equal(db_blob_open(s.db, absent, &fd, NULL), DB_NOT_FOUND);
    struct db_blob_tmp tmp;
    struct db_blob u;
    assert_int_equal(db_blob_tmp_open(s.db, &tmp), DB_OK);
    assert_int_equal(db_blob_tmp_write(&tmp, "unsynced", 8), DB_OK);
    assert_int_equal(db_blob_commit_unsynced(s.db, &tmp, &u, NULL), DB_OK);
    assert_int_equal(db_blob_sync(s.db), DB_OK);
    drop_cache(&s);
    assert_int_equal(db_blob_open(s.db, u.sha256, &fd, &bytes), DB_OK);
    assert_int_equal(bytes, 8);
    close(fd);
    store_close(&s);
}

struct opener {
    struct db *db;
    const char *hex;
    pthread_barrier_t *go;
    enum db_result r;
    char got[DB_SHA256_HEX_LEN + 1];
};

static void *
open_one(void *arg)
{
    struct opener *o = arg;
    pthread_barrier_wait(o->go);
    int fd = -1;
    uint64_t bytes = 0;
    o->r = db_blob_open(o->db, o->hex, &fd, &bytes);
    if (o->r == DB_OK) {
        struct db_sha256 h;
        int error = 0;
        db_hash_fd(fd, &h, &bytes, &error);
        unsigned char d[32];
        db_sha256_final(&h, d);
        db_sha256_hex(d, o->got);
        close(fd);
    }
    return NULL;
}

/* Eight threads that want one missing object at once fetch it once, and each gets all of it. */
static void
test_single_flight(void **state)
{
    struct store s = {0};
    store_open(&s, "flight");
    struct db_blob b;
    commit(&s, 4u << 20, 2, &b);
    drop_cache(&s);
    struct db_blob_stats before, after;
    db_blob_stats(s.db, &before);

    enum { N = 8 };
    pthread_t t[N];
    struct opener o[N];
    pthread_barrier_t go;
    pthread_barrier_init(&go, NULL, N);
    for (int i = 0; i < N; i++) {
        o[i] = (struct opener){.db = s.db, .hex = b.sha256, .go = &go};
        assert_int_equal(pthread_create(&t[i], NULL, open_one, &o[i]), 0);
    }
    for (int i = 0; i < N; i++)
        pthread_join(t[i], NULL);
    pthread_barrier_destroy(&go);
    for (int i = 0; i < N; i++) {
        assert_int_equal(o[i].r, DB_OK);
        assert_string_equal(o[i].got, b.sha256);
    }
    db_blob_stats(s.db, &after);
    assert_int_equal(after.s3_requests - before.s3_requests, 1); /* one GET */
    assert_int_equal(after.cache_misses - before.cache_misses, 1);
    assert_int_equal(after.cache_hits - before.cache_hits, N - 1);
    store_close(&s);
}

/* gc: an object without a row past the grace period goes (and its cached copy), one an image
 * references stays, and so does a young one. */
static void
test_gc(void **state)
{
    struct store s = {0};
    store_open(&s, "gc");
    struct db_blob kept, orphan, young;
    commit(&s, 1000, 3, &kept);
    put_image(s.db, "Oak", &kept);
    commit(&s, 2000, 4, &orphan);
    sleep(3); /* S3 dates objects to the second: these two are now 3 s old */
    commit(&s, 3000, 5, &young);

    struct db_gc_stats st;
    assert_int_equal(db_gc(s.db, 2, NULL, &st), DB_OK);
    assert_int_equal(st.blobs, 1);
    assert_int_equal(st.blob_bytes, 2000);

    struct db_s3 *s3 = bucket();
    char key[300];
    struct db_s3_error err;
    object_key(&s, orphan.sha256, key, sizeof key);
    assert_int_equal(db_s3_head(s3, key, NULL, NULL, &err), DB_S3_NOT_FOUND);
    object_key(&s, kept.sha256, key, sizeof key);
    assert_int_equal(db_s3_head(s3, key, NULL, NULL, &err), DB_S3_OK);
    object_key(&s, young.sha256, key, sizeof key);
    assert_int_equal(db_s3_head(s3, key, NULL, NULL, &err), DB_S3_OK);
    db_s3_free(&s3);
    int fd = -1;
    assert_int_equal(db_blob_open(s.db, orphan.sha256, &fd, NULL), DB_NOT_FOUND);
    assert_int_equal(db_blob_open(s.db, kept.sha256, &fd, NULL), DB_OK);
    close(fd);
    store_close(&s);
}

static void
collect_fault(void *arg, const char *fault)
{
    char *all = arg;
    size_t n = strlen(all);
    snprintf(all + n, 4096 - n, "%s\n", fault);
}

/* check: a sound store passes; a deleted object and a damaged one are faults, and the damaged
 * one is refused by db_blob_open() too (never cached, never served). */
static void
test_check(void **state)
{
    struct store s = {0};
    store_open(&s, "check");
    struct db_blob a, b, c;
    commit(&s, 5000, 6, &a);
    commit(&s, 6000, 7, &b);
    commit(&s, 7000, 8, &c);
    put_image(s.db, "A", &a);
    put_image(s.db, "B", &b);
    put_image(s.db, "C", &c);
    char faults[4096] = "";
    struct db_check_stats st;
    assert_int_equal(db_check(s.db, collect_fault, faults, &st), DB_OK);
    assert_int_equal(st.blobs, 3);
    assert_int_equal(st.blob_bytes, 18000);

    struct db_s3 *s3 = bucket();
    char key[300];
    struct db_s3_error err;
    object_key(&s, a.sha256, key, sizeof key);
    assert_int_equal(db_s3_delete(s3, key, &err), DB_S3_OK);
    object_key(&s, b.sha256, key, sizeof key);
    char path[] = "/tmp/test_s3_store.XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    unlink(path);
    unsigned char junk[6000];
    memset(junk, 'x', sizeof junk);
    assert_int_equal(write(fd, junk, sizeof junk), (ssize_t)sizeof junk);
    assert_int_equal(db_s3_put_fd(s3, key, fd, sizeof junk, NULL, &err), DB_S3_OK);
    close(fd);
    db_s3_free(&s3);

    drop_cache(&s);
    assert_int_equal(db_check(s.db, collect_fault, faults, &st), DB_CORRUPT);
    assert_int_equal(st.faults, 2);
    char want[200];
    snprintf(want, sizeof want, "blob %s is missing", a.sha256);
    assert_non_null(strstr(faults, want));
    snprintf(want, sizeof want, "blob %s is damaged", b.sha256);
    assert_non_null(strstr(faults, want));
    assert_int_equal(db_blob_open(s.db, b.sha256, &fd, NULL), DB_CORRUPT);
    assert_int_equal(db_blob_open(s.db, b.sha256, &fd, NULL), DB_CORRUPT);
    store_close(&s);
}

static bool
cached(const struct store *s, const char *hex)
{
    char path[512];
    snprintf(path, sizeof path, "%s/blobs/cache/%.2s/%.2s/%.64s", s->dir, hex, hex + 2, hex);
    return access(path, F_OK) == 0;
}

/* The cached copy was last used `age` seconds ago. */
static void
age_cached(const struct store *s, const char *hex, int age)
{
    char path[512];
    snprintf(path, sizeof path, "%s/blobs/cache/%.2s/%.2s/%.64s", s->dir, hex, hex + 2, hex);
    struct timespec t[2];
    clock_gettime(CLOCK_REALTIME, &t[0]);
    t[0].tv_sec -= age;
    t[1] = t[0];
    assert_int_equal(utimensat(AT_FDCWD, path, t, 0), 0);
}

/* The cache keeps to its bound, least recently used out first; a blob larger than a quarter of
 * it is served without being kept. */
static void
test_cache_bound(void **state)
{
    struct store s = {.cache_bytes = 1000000};
    store_open(&s, "bound");
    struct db_blob b[6];
    for (int i = 0; i < 4; i++) {
        commit(&s, 200000, 20 + (unsigned)i, &b[i]);
        assert_true(cached(&s, b[i].sha256));
        age_cached(&s, b[i].sha256, 3600 * (4 - i)); /* b[0] the oldest */
    }
    int fd = -1;
    assert_int_equal(db_blob_open(s.db, b[0].sha256, &fd, NULL), DB_OK); /* used: now */
    close(fd);
    commit(&s, 200000, 24, &b[4]); /* 1 000 000 bytes: at the bound */
    commit(&s, 200000, 25, &b[5]); /* beyond: down to 90 %, the least recently used first */
    assert_true(cached(&s, b[0].sha256));
    assert_false(cached(&s, b[1].sha256));
    assert_false(cached(&s, b[2].sha256));
    for (int i = 3; i < 6; i++)
        assert_true(cached(&s, b[i].sha256));
    struct db_blob_stats st;
    db_blob_stats(s.db, &st);
    assert_int_equal(st.cache_bytes, 800000);
    assert_int_equal(db_blob_open(s.db, b[1].sha256, &fd, NULL), DB_OK); /* fetched again */
    close(fd);

    struct db_blob big;
    commit(&s, 400000, 26, &big);
    assert_false(cached(&s, big.sha256));
    uint64_t bytes = 0;
    char hex[DB_SHA256_HEX_LEN + 1];
    for (int i = 0; i < 2; i++) {
        db_blob_stats(s.db, &st);
        uint64_t misses = st.cache_misses;
        assert_int_equal(db_blob_open(s.db, big.sha256, &fd, &bytes), DB_OK);
        assert_int_equal(bytes, 400000);
        fd_hex(fd, hex, &bytes);
        assert_string_equal(hex, big.sha256);
        close(fd);
        assert_false(cached(&s, big.sha256));
        db_blob_stats(s.db, &st);
        assert_int_equal(st.cache_misses, misses + 1);
    }
    store_close(&s);
}

/* db_open() fails with a sentence an operator can act on, and never prints the secret. */
static void
test_refusals(void **state)
{
    char dir[64];
    assert_int_equal(dt_make_dir(dir, sizeof dir, "idmat-s3refused"), 0);
    char secret[200];
    snprintf(secret, sizeof secret, "%s", getenv("IDMATD_S3_SECRET_KEY"));
    struct {
        const char *url; /* "base": the fixture's URL; "base&...": with that appended */
        const char *secret;
        const char *want;
    } cases[] = {
        {"base", "not-the-secret-at-all-0001",
         "the S3 store refused the credentials in IDMATD_S3_ACCESS_KEY/IDMATD_S3_SECRET_KEY: "},
        {"no-such-bucket-idmat", NULL, "does not exist"},
        {"closed", NULL, "does not answer"},
        {"base&color=red", NULL, "unknown parameter 'color'"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char url[1400];
        if (strcmp(cases[i].url, "no-such-bucket-idmat") == 0) {
            const char *q = strchr(g_base, '?');
            snprintf(url, sizeof url, "s3://no-such-bucket-idmat%s", q);
        } else if (strcmp(cases[i].url, "closed") == 0) {
            snprintf(url, sizeof url, "s3://idmat-test?endpoint=http://127.0.0.1:1&region=r");
        } else {
            snprintf(url, sizeof url, "%s%s", g_base, cases[i].url + 4);
        }
        setenv("IDMATD_S3_SECRET_KEY", cases[i].secret ? cases[i].secret : secret, 1);
        struct db_options o = {.blobs = url};
        struct db *db = NULL;
        char err[1024] = "";
        assert_int_not_equal(db_open(dir, &o, &db, err, sizeof err), DB_OK);
        assert_null(db);
        if (strstr(err, cases[i].want) == NULL)
            fail_msg("case %zu: \"%s\" does not say \"%s\"", i, err, cases[i].want);
        assert_null(strstr(err, secret));
        assert_null(strstr(err, "not-the-secret-at-all-0001"));
    }
    setenv("IDMATD_S3_SECRET_KEY", secret, 1);
    dt_remove_dir(dir);
}

int
main(void)
{
    const char *env = getenv("IDMAT_S3_ENV");
    if (env == NULL || env_file_load(env) < 1 || getenv("IDMATD_BLOBS") == NULL) {
        fprintf(stderr, "test_s3_store: no environment at %s: did s3_server_start run?\n",
                env ? env : "(IDMAT_S3_ENV unset)");
        return 1;
    }
    snprintf(g_base, sizeof g_base, "%s", getenv("IDMATD_BLOBS"));
    snprintf(g_run, sizeof g_run, "store-%ld-%d", (long)time(NULL), (int)getpid());
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_commit_then_open_without_cache),
        cmocka_unit_test(test_single_flight),
        cmocka_unit_test(test_gc),
        cmocka_unit_test(test_check),
        cmocka_unit_test(test_cache_bound),
        cmocka_unit_test(test_refusals),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
