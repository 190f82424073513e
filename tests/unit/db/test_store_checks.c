/*
 * db_store's checked write and db_images' read of referenced textures: the check sees the
 * entities related by one role as committed (outgoing and incoming), a refusal rolls the whole
 * write back, and db_images_referenced reports every referenced texture once without images
 * and each image of it, with the role and the texture's stored name and revision.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "db_blobs.h"
#include "db_images.h"
#include "db_store.h"
#include "db_test.h"

static char dir[64];
static struct db *db;
static struct db_project project;

static int
setup(void **state)
{
    return dt_open_project(dir, sizeof dir, "idmat-storetest", &db, "acme", &project);
}

static int
teardown(void **state)
{
    return dt_close_project(dir, &db, &project);
}

static int64_t
put(enum db_kind kind, const char *name, const char *doc, const struct db_ref *refs, size_t n,
    const struct db_put_check *check, enum db_result want)
{
    struct db_entity e;
    struct db_conflict c;
    bool created;
    enum db_result r = db_entity_put_checked(db, project.id, kind, name, doc, NULL, refs, n, 0,
                                             check, &e, &created, &c);
    if (r != want)
        fail_msg("put %s: %s, want %s", name, db_result_name(r), db_result_name(want));
    int64_t id = r == DB_OK ? e.id : 0;
    if (r == DB_OK)
        db_entity_cleanup(&e);
    return id;
}

/* What a check saw, and whether it refuses the entity named `refuse`. */
struct seen {
    char names[8][DB_NAME_MAX + 1];
    char docs[8][64];
    size_t n;
    const char *refuse;
};

static bool
record(void *arg, const struct db_entity *e)
{
    struct seen *s = arg;
    if (s->n < 8) {
        snprintf(s->names[s->n], sizeof s->names[s->n], "%s", e->name);
        snprintf(s->docs[s->n], sizeof s->docs[s->n], "%s", e->doc);
        s->n++;
    }
    return s->refuse == NULL || strcmp(s->refuse, e->name) != 0;
}

static void
test_checked_put(void **state)
{
    put(DB_METAMATERIAL, "Raised", "{\"Overlay\":true}", NULL, 0, NULL, DB_OK);
    const struct db_ref to_meta = {"Metamaterial", "raised", DB_METAMATERIAL};
    struct seen s = {0};
    struct db_put_check out = {.role = "Metamaterial", .fn = record, .arg = &s};
    /* outgoing: the metamaterial the material names, as stored */
    put(DB_MATERIAL, "S2", "{\"a\":2}", &to_meta, 1, &out, DB_OK);
    assert_int_equal(s.n, 1);
    assert_string_equal(s.names[0], "Raised");
    assert_string_equal(s.docs[0], "{\"Overlay\":true}");
    put(DB_MATERIAL, "s1", "{\"a\":1}", &to_meta, 1, NULL, DB_OK);
    put(DB_MATERIAL, "Other", "{}", NULL, 0, NULL, DB_OK);

    /* incoming: every material that names it, in name order, and no other */
    memset(&s, 0, sizeof s);
    struct db_put_check in = {.role = "Metamaterial", .incoming = true, .fn = record, .arg = &s};
    put(DB_METAMATERIAL, "Raised", "{\"Overlay\":true,\"x\":1}", NULL, 0, &in, DB_OK);
    assert_int_equal(s.n, 2);
    assert_string_equal(s.names[0], "s1");
    assert_string_equal(s.names[1], "S2");
    /* a role nobody uses finds nothing */
    memset(&s, 0, sizeof s);
    struct db_put_check none = {.role = "NormalMap", .incoming = true, .fn = record, .arg = &s};
    put(DB_METAMATERIAL, "Raised", "{\"Overlay\":true,\"x\":2}", NULL, 0, &none, DB_OK);
    assert_int_equal(s.n, 0);

    /* a refusal: every related entity is still seen, and nothing is written */
    struct db_entity before, after;
    assert_int_equal(db_entity_get(db, project.id, "Raised", &before), DB_OK);
    memset(&s, 0, sizeof s);
    s.refuse = "s1";
    put(DB_METAMATERIAL, "Raised", "{}", NULL, 0, &in, DB_REFUSED);
    assert_int_equal(s.n, 2);
    assert_int_equal(db_entity_get(db, project.id, "Raised", &after), DB_OK);
    assert_string_equal(after.doc, before.doc);
    assert_int_equal(after.revision, before.revision);
    db_entity_cleanup(&after);
    /* a refused new entity does not exist afterwards, its references neither */
    memset(&s, 0, sizeof s);
    s.refuse = "Raised";
    put(DB_MATERIAL, "S3", "{}", &to_meta, 1, &out, DB_REFUSED);
    assert_int_equal(db_entity_get(db, project.id, "S3", &after), DB_NOT_FOUND);
    struct db_project p;
    assert_int_equal(db_project_get(db, "acme", &p), DB_OK);
    assert_int_equal(p.revision, project.revision + 6); /* the six writes that were taken */
    db_project_cleanup(&p);
    db_entity_cleanup(&before);
    /* a dangling reference is answered before the check runs */
    memset(&s, 0, sizeof s);
    const struct db_ref gone = {"Metamaterial", "Gone", DB_METAMATERIAL};
    put(DB_MATERIAL, "S4", "{}", &gone, 1, &out, DB_DANGLING);
    assert_int_equal(s.n, 0);
}

struct row {
    char role[32], texture[DB_NAME_MAX + 1], map[32], res[8];
    int64_t revision;
};

struct rows {
    struct row r[8];
    size_t n;
};

static void
collect(void *arg, const char *role, const char *texture, int64_t revision,
        const struct db_image *im)
{
    struct rows *rows = arg;
    if (rows->n == 8)
        return;
    struct row *r = &rows->r[rows->n++];
    snprintf(r->role, sizeof r->role, "%s", role);
    snprintf(r->texture, sizeof r->texture, "%s", texture);
    snprintf(r->map, sizeof r->map, "%s", im ? im->map : "-");
    snprintf(r->res, sizeof r->res, "%s", im ? im->res : "-");
    r->revision = revision;
}

static void
image(int64_t texture, const char *map, const char *res, uint32_t edge, const char *content)
{
    struct db_blob_tmp tmp;
    struct db_blob blob;
    assert_int_equal(db_blob_tmp_open(db, &tmp), DB_OK);
    assert_int_equal(db_blob_tmp_write(&tmp, content, strlen(content)), DB_OK);
    assert_int_equal(db_blob_commit(db, &tmp, &blob, NULL), DB_OK);
    char file[64];
    snprintf(file, sizeof file, "%s_%s.png", map, res);
    struct db_image_spec spec = {.map = map,
                                 .res = res,
                                 .file_name = file,
                                 .format = "png",
                                 .width = edge,
                                 .height = edge,
                                 .channels = 3};
    assert_int_equal(db_image_put(db, texture, &spec, &blob, NULL, NULL, NULL), DB_OK);
}

static void
test_images_referenced(void **state)
{
    int64_t oak = put(DB_TEXTURE, "Oak", "{}", NULL, 0, NULL, DB_OK);
    put(DB_TEXTURE, "Bare", "{}", NULL, 0, NULL, DB_OK);
    put(DB_MAPPING, "Big", "{}", NULL, 0, NULL, DB_OK);
    image(oak, "diffuse", "std", 1024, "a");
    image(oak, "diffuse", "low", 512, "b");
    image(oak, "normals", "std", 1024, "c");
    const struct db_ref refs[] = {{"DiffuseMap", "oak", DB_TEXTURE},
                                  {"NormalMap", "BARE", DB_TEXTURE},
                                  {"Mapping", "Big", DB_MAPPING}};
    int64_t mat = put(DB_MATERIAL, "Chair", "{}", refs, 3, NULL, DB_OK);
    struct rows rows = {0};
    assert_int_equal(db_images_referenced(db, mat, collect, &rows), DB_OK);
    /* by role, map and size; a texture without images once, with NULL; no mapping */
    assert_int_equal(rows.n, 4);
    static const char *const want[][4] = {{"DiffuseMap", "Oak", "diffuse", "low"},
                                          {"DiffuseMap", "Oak", "diffuse", "std"},
                                          {"DiffuseMap", "Oak", "normals", "std"},
                                          {"NormalMap", "Bare", "-", "-"}};
    struct db_entity tex;
    assert_int_equal(db_entity_get(db, project.id, "Oak", &tex), DB_OK);
    for (size_t i = 0; i < 4; i++) {
        assert_string_equal(rows.r[i].role, want[i][0]);
        assert_string_equal(rows.r[i].texture, want[i][1]);
        assert_string_equal(rows.r[i].map, want[i][2]);
        assert_string_equal(rows.r[i].res, want[i][3]);
    }
    /* the texture's revision is that of its last image write */
    assert_int_equal(rows.r[0].revision, tex.revision);
    db_entity_cleanup(&tex);
    /* an entity that refers to nothing gets no call */
    memset(&rows, 0, sizeof rows);
    int64_t plain = put(DB_MATERIAL, "Plain", "{}", NULL, 0, NULL, DB_OK);
    assert_int_equal(db_images_referenced(db, plain, collect, &rows), DB_OK);
    assert_int_equal(rows.n, 0);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_checked_put, setup, teardown),
        cmocka_unit_test_setup_teardown(test_images_referenced, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
