/* The derivative cache's bookkeeping (db_derivatives.h): used_at written at most once an hour
 * per entry, least-recently-used eviction down to a byte budget (never the entry just made,
 * rows before files, young files left to gc), derivatives of settings the server no longer
 * runs with collected by gc, and migration 0003 filling the new columns from existing keys.
 * White-box where it fakes ages (db_internal.h, SQL on the writer). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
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
    if (dt_make_dir(dir, sizeof dir, "idmat-dcache") != 0)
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

static void
exec_sql(const char *fmt, ...)
{
    char sql[1024];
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
store(const char *data, struct db_blob *out)
{
    struct db_blob_tmp tmp;
    assert_int_equal(db_blob_tmp_open(db, &tmp), DB_OK);
    assert_int_equal(db_blob_tmp_write(&tmp, data, strlen(data)), DB_OK);
    assert_int_equal(db_blob_commit(db, &tmp, out, NULL), DB_OK);
}

static bool
blob_exists(const char *hex)
{
    char path[DB_BLOB_PATH_MAX];
    assert_int_equal(db_blob_path(db, hex, path, sizeof path), DB_OK);
    struct stat sb;
    return stat(path, &sb) == 0;
}

static void
age_blob_file(const char *hex, int age)
{
    char path[DB_BLOB_PATH_MAX];
    assert_int_equal(db_blob_path(db, hex, path, sizeof path), DB_OK);
    struct timespec t[2] = {{.tv_sec = time(NULL) - age}, {.tv_sec = time(NULL) - age}};
    assert_int_equal(utimensat(AT_FDCWD, path, t, 0), 0);
}

static long long
used_at(const char *key)
{
    char sql[700];
    snprintf(sql, sizeof sql, "SELECT used_at FROM derivatives WHERE cache_key = '%s'", key);
    return dt_query_int(db, sql);
}

static bool
has_key(const char *key)
{
    char sql[700];
    snprintf(sql, sizeof sql, "SELECT count(*) FROM derivatives WHERE cache_key = '%s'", key);
    return dt_query_int(db, sql) == 1;
}

/* A derivative under key, its blob holding data, made with settings, from source. */
static void
put(const char *key, const char *data, const char *source, const char *settings,
    struct db_blob *blob)
{
    store(data, blob);
    struct db_derivative_id id = {key, source, settings};
    assert_int_equal(db_derivative_put(db, &id, blob, 8, 8), DB_OK);
}

/* A hit writes used_at only when it is an hour old or more: a popular derivative costs one
 * write an hour, and the LRU order is kept to the hour. */
static void
test_used_at_at_most_once_an_hour(void **state)
{
    struct db_blob b;
    put("k", "derivative", "src", "jpeg q90|derive/1", &b);
    long long t0 = used_at("k");
    static const struct {
        long long after; /* seconds after t0 of the hit */
        long long want;  /* used_at afterwards, relative to t0 */
    } cases[] = {
        {0, 0},
        {10, 0},
        {DB_DERIVATIVE_TOUCH_S - 1, 0},
        {DB_DERIVATIVE_TOUCH_S, 3600},
        {3600 + 5, 3600},
        {7199, 3600},
        {7200, 7200},
        {100000, 100000},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct db_derivative d;
        assert_int_equal(db_derivative_get_at(db, "k", t0 + cases[i].after, &d), DB_OK);
        assert_string_equal(d.sha256, b.sha256);
        if (used_at("k") != t0 + cases[i].want)
            fail_msg("case %zu: used_at %lld, want %lld", i, used_at("k") - t0, cases[i].want);
    }
}

/* Over budget, the least recently used go first, rows and then files; the entry just made
 * stays even when it is the oldest; a young file stays for gc while its row goes. */
static void
test_evicts_least_recently_used(void **state)
{
    struct db_blob a, b, c, d;
    put("a", "aaaaaaaaaa", "s", "x", &a); /* 10 bytes each */
    put("b", "bbbbbbbbbb", "s", "x", &b);
    put("c", "cccccccccc", "s", "x", &c);
    put("d", "dddddddddd", "s", "x", &d);
    exec_sql("UPDATE derivatives SET used_at = used_at - 400 WHERE cache_key = 'a'");
    exec_sql("UPDATE derivatives SET used_at = used_at - 300 WHERE cache_key = 'b'");
    exec_sql("UPDATE derivatives SET used_at = used_at - 200 WHERE cache_key = 'c'");
    exec_sql("UPDATE derivatives SET used_at = used_at - 500 WHERE cache_key = 'd'");
    age_blob_file(a.sha256, 3600);
    age_blob_file(b.sha256, 3600);

    struct db_evict_stats st;
    assert_int_equal(db_derivative_evict(db, 0, NULL, &st), DB_OK); /* 0: no limit */
    assert_int_equal(st.derivatives, 0);
    assert_int_equal(db_derivative_evict(db, 40, NULL, &st), DB_OK); /* within budget */
    assert_int_equal(st.derivatives, 0);
    assert_int_equal(st.cache_bytes, 40);

    /* 20 bytes: two go. d is the oldest but was just made (keep), so a and b go. */
    assert_int_equal(db_derivative_evict(db, 20, "d", &st), DB_OK);
    assert_int_equal(st.derivatives, 2);
    assert_int_equal(st.bytes, 20);
    assert_int_equal(st.cache_bytes, 20);
    assert_false(has_key("a"));
    assert_false(has_key("b"));
    assert_true(has_key("c"));
    assert_true(has_key("d"));
    assert_false(blob_exists(a.sha256)); /* old files: gone at once */
    assert_false(blob_exists(b.sha256));
    struct db_derivative got;
    assert_int_equal(db_derivative_get(db, "a", &got), DB_NOT_FOUND);

    /* 10 bytes, nothing kept: d, the least recently used, goes; its file is young, so it stays
     * (without a row) for gc, which takes it once it is past the grace period */
    assert_int_equal(db_derivative_evict(db, 10, NULL, &st), DB_OK);
    assert_int_equal(st.derivatives, 1);
    assert_int_equal(st.blobs, 0);
    assert_false(has_key("d"));
    assert_true(has_key("c"));
    assert_true(blob_exists(d.sha256));
    struct db_check_stats cs;
    assert_int_equal(db_check(db, NULL, NULL, &cs), DB_OK);
    assert_int_equal(cs.orphans, 1);
    age_blob_file(d.sha256, 3600);
    exec_sql("UPDATE blobs SET created_at = created_at - 3600");
    assert_int_equal(db_gc(db, 60, NULL, NULL), DB_OK);
    assert_false(blob_exists(d.sha256));
}

/* A blob that an image uses too is not removed with the derivative row. */
static void
test_eviction_keeps_blobs_images_use(void **state)
{
    struct db_project p;
    assert_int_equal(db_project_create(db, "acme", "", false, &p), DB_OK);
    struct db_entity e;
    struct db_conflict conflict;
    bool created;
    assert_int_equal(
        db_entity_put(db, p.id, DB_TEXTURE, "Oak", "{}", NULL, NULL, 0, 0, &e, &created, &conflict),
        DB_OK);
    struct db_blob shared, other;
    put("shared", "same bytes as an upload", "s", "x", &shared);
    put("other", "0123456789", "s", "x", &other);
    exec_sql("UPDATE derivatives SET used_at = used_at - 100 WHERE cache_key = 'shared'");
    struct db_image_spec spec = {.map = "diffuse",
                                 .res = "std",
                                 .file_name = "diffuse_std.png",
                                 .format = "png",
                                 .width = 8,
                                 .height = 8,
                                 .channels = 3};
    assert_int_equal(db_image_put(db, e.id, &spec, &shared, NULL, NULL, NULL), DB_OK);
    age_blob_file(shared.sha256, 3600);
    struct db_evict_stats st;
    assert_int_equal(db_derivative_evict(db, 10, NULL, &st), DB_OK);
    assert_int_equal(st.derivatives, 1);
    assert_false(has_key("shared"));
    assert_true(blob_exists(shared.sha256));
    assert_int_equal(db_check(db, NULL, NULL, NULL), DB_OK);
    db_entity_cleanup(&e);
    db_project_cleanup(&p);
}

/* gc collects the derivatives made with settings the server no longer records, once they
 * have not been used for the grace period; with no settings recorded it judges none. */
static void
test_gc_collects_stale_settings(void **state)
{
    struct db_project p;
    assert_int_equal(db_project_create(db, "acme", "", false, &p), DB_OK);
    struct db_entity e;
    struct db_conflict conflict;
    bool created;
    assert_int_equal(
        db_entity_put(db, p.id, DB_TEXTURE, "Oak", "{}", NULL, NULL, 0, 0, &e, &created, &conflict),
        DB_OK);
    struct db_blob src, cur, old;
    store("the source", &src);
    struct db_image_spec spec = {.map = "diffuse",
                                 .res = "high",
                                 .file_name = "diffuse_high.png",
                                 .format = "png",
                                 .width = 8,
                                 .height = 8,
                                 .channels = 3};
    assert_int_equal(db_image_put(db, e.id, &spec, &src, NULL, NULL, NULL), DB_OK);
    put("cur", "made with q90", src.sha256, "jpeg q90 420|derive/1", &cur);
    put("old", "made with q80", src.sha256, "jpeg q80 420|derive/1", &old);

    struct db_gc_stats gs;
    assert_int_equal(db_gc(db, 0, NULL, &gs), DB_OK); /* nothing recorded: nothing judged */
    assert_int_equal(gs.derivatives, 0);

    const char *now[] = {"jpeg q90 420|derive/1", "png z2|derive/1"};
    assert_int_equal(db_derive_settings_set(db, now, 2), DB_OK);
    assert_int_equal(db_gc(db, 3600, NULL, &gs), DB_OK); /* used within the grace period */
    assert_int_equal(gs.derivatives, 0);
    assert_int_equal(db_gc(db, 0, NULL, &gs), DB_OK);
    assert_int_equal(gs.derivatives, 1);
    assert_true(has_key("cur"));
    assert_false(has_key("old"));
    assert_false(blob_exists(old.sha256));
    assert_true(blob_exists(cur.sha256));

    /* recorded again at the next start: the set is replaced, not added to */
    const char *later[] = {"jpeg q80 420|derive/1"};
    assert_int_equal(db_derive_settings_set(db, later, 1), DB_OK);
    assert_int_equal(dt_query_int(db, "SELECT count(*) FROM derive_settings"), 1);
    db_entity_cleanup(&e);
    db_project_cleanup(&p);
}

/* Migration 0003 fills source_sha256 and settings of the rows it finds from their keys. */
static void
test_migration_backfills_from_keys(void **state)
{
    db_close(&db);
    assert_int_equal(dt_remove_dir(dir), 0);
    assert_int_equal(dt_make_dir(dir, sizeof dir, "idmat-dcache"), 0);
    size_t mine = 0;
    while (mine < db_embedded_migrations_count &&
           strcmp(db_embedded_migrations[mine].name, "derivative_cache") != 0)
        mine++;
    assert_true(mine < db_embedded_migrations_count);
    struct db_options before = {.migrations = db_embedded_migrations, .n_migrations = mine};
    char err[256];
    assert_int_equal(db_open(dir, &before, &db, err, sizeof err), DB_OK);
    const char *src = "0123456789abcdef0123456789abcdef0123456789abcdef0123456789abcdef";
    exec_sql("INSERT INTO blobs VALUES ('%s', 1, 0)", src);
    exec_sql("INSERT INTO derivatives VALUES ('%s|normals|1024|jpeg q90 444|derive/1 "
             "jpeg-turbo/2.1.5 png/1.6.39', '%s', 1, 1, 0, 0)",
             src, src);
    db_close(&db);
    assert_int_equal(db_open(dir, NULL, &db, err, sizeof err), DB_OK);
    char buf[200];
    assert_string_equal(dt_query_text(db, "SELECT source_sha256 FROM derivatives", buf, sizeof buf),
                        src);
    assert_string_equal(dt_query_text(db, "SELECT settings FROM derivatives", buf, sizeof buf),
                        "jpeg q90 444|derive/1 jpeg-turbo/2.1.5 png/1.6.39");
}

int
main(void)
{
#define T(name) cmocka_unit_test_setup_teardown(name, setup, teardown)
    const struct CMUnitTest tests[] = {
        T(test_used_at_at_most_once_an_hour),    T(test_evicts_least_recently_used),
        T(test_eviction_keeps_blobs_images_use), T(test_gc_collects_stale_settings),
        T(test_migration_backfills_from_keys),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
