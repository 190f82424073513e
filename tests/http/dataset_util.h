/*
 * dataset_util: what the data-set HTTP tests share: archives built at run time with
 * libarchive's writer (any entry type and name, so hostile ones too), data sets of n textures
 * with generated JPEGs (gen.c), and comparisons of a project's index and images. Include after
 * <cmocka.h>. Not thread-safe (cmocka).
 */
#ifndef DATASET_UTIL_H
#define DATASET_UTIL_H

#include <archive.h>
#include <archive_entry.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "gen.h"
#include "harness.h"

enum du_format { DU_ZIP, DU_TGZ, DU_TAR };
enum du_type { DU_FILE, DU_SYMLINK, DU_HARDLINK, DU_FIFO, DU_DIR };

struct du_archive {
    struct archive *a;
    char path[64];
};

static inline void
du_open(struct du_archive *z, enum du_format f)
{
    snprintf(z->path, sizeof z->path, "/tmp/du_arc_XXXXXX");
    int fd = mkstemp(z->path);
    assert_true(fd >= 0);
    close(fd);
    z->a = archive_write_new();
    if (f == DU_ZIP) {
        assert_int_equal(archive_write_set_format_zip(z->a), ARCHIVE_OK);
    } else {
        assert_int_equal(archive_write_set_format_pax_restricted(z->a), ARCHIVE_OK);
        if (f == DU_TGZ)
            assert_int_equal(archive_write_add_filter_gzip(z->a), ARCHIVE_OK);
    }
    assert_int_equal(archive_write_open_filename(z->a, z->path), ARCHIVE_OK);
}

static inline void
du_entry(struct du_archive *z, const char *name, enum du_type type, const void *data, size_t len,
         const char *link)
{
    struct archive_entry *e = archive_entry_new();
    archive_entry_set_pathname(e, name);
    archive_entry_set_perm(e, 0644);
    archive_entry_set_mtime(e, 1700000000, 0);
    switch (type) {
    case DU_FILE:
        archive_entry_set_filetype(e, AE_IFREG);
        archive_entry_set_size(e, (la_int64_t)len);
        break;
    case DU_SYMLINK:
        archive_entry_set_filetype(e, AE_IFLNK);
        archive_entry_set_symlink(e, link);
        break;
    case DU_HARDLINK:
        archive_entry_set_filetype(e, AE_IFREG);
        archive_entry_set_hardlink(e, link);
        archive_entry_set_size(e, 0);
        break;
    case DU_FIFO:
        archive_entry_set_filetype(e, AE_IFIFO);
        break;
    case DU_DIR:
        archive_entry_set_filetype(e, AE_IFDIR);
        break;
    }
    assert_true(archive_write_header(z->a, e) >= ARCHIVE_WARN);
    if (type == DU_FILE && len > 0)
        assert_int_equal(archive_write_data(z->a, data, len), (la_ssize_t)len);
    archive_entry_free(e);
}

static inline void
du_file(struct du_archive *z, const char *name, const void *data, size_t len)
{
    du_entry(z, name, DU_FILE, data, len, NULL);
}

static inline void
du_text(struct du_archive *z, const char *name, const char *text)
{
    du_file(z, name, text, strlen(text));
}

/* Closes the archive and reads it into *out (gen_buf_free); the file is removed. */
static inline void
du_close(struct du_archive *z, struct gen_buf *out)
{
    assert_int_equal(archive_write_close(z->a), ARCHIVE_OK);
    archive_write_free(z->a);
    int fd = open(z->path, O_RDONLY);
    assert_true(fd >= 0);
    memset(out, 0, sizeof *out);
    gen_slurp(fd, out);
    close(fd);
    unlink(z->path);
}

/* A JPEG of w x h pixels; seed varies the pattern's size so that files differ. */
static inline void
du_jpeg(struct gen_buf *out, uint32_t w, uint32_t h, long cut)
{
    struct gen_recipe r = {
        .format = IMG_FORMAT_JPEG, .w = w, .h = h, .ch = 3, .pattern = GEN_COLOUR, .cut = cut};
    gen_make(&r, out, NULL);
}

/* The index of a data set of n textures "T<i>" and n materials "M<i>" using them. */
static inline char *
du_index(unsigned n, const char *extra_material)
{
    size_t cap = 256 + (size_t)n * 300 + (extra_material ? strlen(extra_material) : 0);
    char *s = malloc(cap);
    assert_non_null(s);
    size_t len = (size_t)snprintf(s, cap, "{\"Version\":\"1.2\",\"Materials\":[");
    for (unsigned i = 0; i < n; i++)
        len += (size_t)snprintf(s + len, cap - len,
                                "%s{\"Name\":\"M%u\",\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,"
                                "\"Blue\":0.5},\"DiffuseMap\":\"T%u\"}",
                                i ? "," : "", i, i);
    if (extra_material)
        len += (size_t)snprintf(s + len, cap - len, "%s%s", n ? "," : "", extra_material);
    len += (size_t)snprintf(s + len, cap - len, "],\"Textures\":[");
    for (unsigned i = 0; i < n; i++)
        len += (size_t)snprintf(s + len, cap - len,
                                "%s{\"Name\":\"T%u\",\"PatchSize\":{\"Width\":0.5,\"Height\":0.5}}",
                                i ? "," : "", i);
    snprintf(s + len, cap - len, "]}");
    return s;
}

/* A zip of one material `material` on texture Oak, whose diffuse_low.jpg is img. */
static inline void
du_one_texture(struct gen_buf *out, const char *material, const struct gen_buf *img)
{
    struct du_archive z;
    du_open(&z, DU_ZIP);
    char index[300];
    snprintf(index, sizeof index,
             "{\"Version\":\"1.2\",\"Materials\":[{\"Name\":\"%s\",\"DiffuseMap\":\"Oak\"}],"
             "\"Textures\":[{\"Name\":\"Oak\",\"PatchSize\":{\"Width\":1,\"Height\":1}}]}",
             material);
    du_text(&z, "index.json", index);
    du_file(&z, "Oak.tex/diffuse_low.jpg", img->data, img->len);
    du_close(&z, out);
}

/* PUT the archive to .../dataset (query: "" or "?mode=merge" ...); the answer into *r. */
static inline void
du_put(const struct th_server *s, const char *project, const char *query, const struct gen_buf *b,
       struct th_response *r)
{
    char path[256];
    snprintf(path, sizeof path, "/v1/projects/%s/dataset%s", project, query ? query : "");
    assert_int_equal(th_request(s, "PUT", path, NULL, (const char *)b->data, b->len, r), 0);
}

/* GET path, asserting 200; the body into *r. */
static inline void
du_get(const struct th_server *s, const char *path, struct th_response *r)
{
    assert_int_equal(th_request(s, "GET", path, NULL, NULL, 0, r), 0);
    if (r->status != 200)
        fail_msg("GET %s: %ld %s", path, r->status, r->body);
}

/* The number member key of object (fails when absent). */
static inline double
du_num(const cJSON *obj, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(obj, key);
    if (!cJSON_IsNumber(v))
        fail_msg("no number '%s'", key);
    return v->valuedouble;
}

/* A whole project as text to compare: its index without Project and every image's list. */
static inline char *
du_snapshot(const struct th_server *s, const char *project)
{
    char path[256];
    struct th_response r;
    snprintf(path, sizeof path, "/v1/projects/%s/index", project);
    du_get(s, path, &r);
    cJSON *index = th_json(&r);
    th_response_free(&r);
    cJSON_DeleteItemFromObjectCaseSensitive(index, "Project");
    cJSON *images = cJSON_CreateObject();
    const cJSON *t;
    cJSON_ArrayForEach(t, cJSON_GetObjectItemCaseSensitive(index, "Textures"))
    {
        const char *name = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(t, "Name"));
        snprintf(path, sizeof path, "/v1/projects/%s/textures/%s/images", project, name);
        du_get(s, path, &r);
        cJSON *list = th_json(&r);
        th_response_free(&r);
        cJSON *files = cJSON_CreateArray();
        const cJSON *im;
        cJSON_ArrayForEach(im, cJSON_GetObjectItemCaseSensitive(list, "items"))
        {
            char line[200];
            snprintf(line, sizeof line, "%s %s",
                     cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(im, "file")),
                     cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(im, "sha256")));
            cJSON_AddItemToArray(files, cJSON_CreateString(line));
        }
        cJSON_AddItemToObject(images, name, files);
        cJSON_Delete(list);
    }
    cJSON_AddItemToObject(index, "images", images);
    char *text = cJSON_PrintUnformatted(index);
    cJSON_Delete(index);
    return text;
}

/* The problem r is 'status' and lists an error of rule at entry. */
static inline void
du_assert_error(const struct th_response *r, long status, const char *rule, const char *entry)
{
    if (r->status != status)
        fail_msg("status %ld, want %ld: %s", r->status, status, r->body);
    cJSON *doc = th_json(r);
    const cJSON *e;
    bool found = false;
    cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(doc, "errors"))
    {
        const char *er = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(e, "rule"));
        const char *en = cJSON_GetStringValue(cJSON_GetObjectItemCaseSensitive(e, "entry"));
        if (er && strcmp(er, rule) == 0 && (entry == NULL || (en && strcmp(en, entry) == 0)))
            found = true;
    }
    cJSON_Delete(doc);
    if (!found)
        fail_msg("no error %s at '%s' in %s", rule, entry ? entry : "*", r->body);
}

/* Hostile data-set archives, each refused from the archive's headers with its rule: links,
 * paths out of the archive, device entries, duplicate names, too many entries (built against
 * --max-archive-entries 50), too many bytes (--max-archive-bytes 30000000: 413), a
 * compression bomb, no or two index files, something that is no archive. Shared by
 * test_dataset_hostile.c and the bad-input suite (test_badinput.c). */
enum du_hostile_build {
    DU_H_SYMLINK,
    DU_H_DOTDOT,
    DU_H_ABSOLUTE,
    DU_H_HARDLINK,
    DU_H_FIFO,
    DU_H_DUPLICATE,
    DU_H_ENTRIES,
    DU_H_BYTES,
    DU_H_BOMB,
    DU_H_TWO_INDEXES,
    DU_H_NO_INDEX,
    DU_H_NOT_ARCHIVE,
};

struct du_hostile {
    const char *what;
    enum du_hostile_build build;
    long status;
    const char *rule;
    const char *entry; /* NULL: any */
};

static const struct du_hostile du_hostile_cases[] = {
    {"symbolic link", DU_H_SYMLINK, 422, "R-API-ARCHIVE-LINK", "T0.tex/diffuse_low.jpg"},
    {"../ path", DU_H_DOTDOT, 422, "R-API-ARCHIVE-PATH", NULL},
    {"absolute path", DU_H_ABSOLUTE, 422, "R-API-ARCHIVE-PATH", NULL},
    {"hard link", DU_H_HARDLINK, 422, "R-API-ARCHIVE-LINK", "T0.tex/diffuse_low.jpg"},
    {"fifo", DU_H_FIFO, 422, "R-API-ARCHIVE-TYPE", "T0.tex/diffuse_high.jpg"},
    {"names equal but for case", DU_H_DUPLICATE, 422, "R-API-ARCHIVE-DUPLICATE", NULL},
    {"more entries than --max-archive-entries", DU_H_ENTRIES, 422, "R-API-ARCHIVE-ENTRIES", NULL},
    {"more bytes than --max-archive-bytes", DU_H_BYTES, 413, "R-API-ARCHIVE-BYTES", NULL},
    {"compression bomb", DU_H_BOMB, 422, "R-API-ARCHIVE-RATIO", NULL},
    {"two index files", DU_H_TWO_INDEXES, 422, "R-API-ARCHIVE-INDEX", NULL},
    {"no index file", DU_H_NO_INDEX, 422, "R-API-ARCHIVE-INDEX", NULL},
    {"not an archive", DU_H_NOT_ARCHIVE, 422, "R-API-ARCHIVE-FORMAT", NULL},
};
#define DU_N_HOSTILE (sizeof du_hostile_cases / sizeof du_hostile_cases[0])

/* The archive of case b into *out (gen_buf_free). */
static inline void
du_hostile_build(enum du_hostile_build b, struct gen_buf *out)
{
    if (b == DU_H_NOT_ARCHIVE) {
        static const char text[] = "this is a plain text file, not a zip or a tar\n";
        out->data = malloc(sizeof text);
        memcpy(out->data, text, sizeof text);
        out->len = sizeof text - 1;
        out->cap = 0;
        return;
    }
    struct du_archive z;
    /* zip has no hard links, fifos or devices: those go in a tar, as does the 31 MB of zeros
     * (stored, so that it is too many bytes, not a bomb) */
    du_open(&z, b == DU_H_BYTES || b == DU_H_FIFO || b == DU_H_HARDLINK ? DU_TAR : DU_ZIP);
    char *index = du_index(1, NULL);
    if (b != DU_H_NO_INDEX)
        du_text(&z, "index.json", index);
    if (b == DU_H_TWO_INDEXES)
        du_text(&z, "other.json", index);
    free(index);
    struct gen_buf jpg;
    du_jpeg(&jpg, 64, 64, 0);
    du_file(&z, "T0.tex/diffuse_std.jpg", jpg.data, jpg.len);
    gen_buf_free(&jpg);
    switch (b) {
    case DU_H_SYMLINK:
        du_entry(&z, "T0.tex/diffuse_low.jpg", DU_SYMLINK, NULL, 0, "/etc/passwd");
        break;
    case DU_H_DOTDOT:
        du_text(&z, "../evil_dataset_entry.jpg", "x");
        break;
    case DU_H_ABSOLUTE:
        du_text(&z, "/tmp/evil_dataset_entry.jpg", "x");
        break;
    case DU_H_HARDLINK:
        du_entry(&z, "T0.tex/diffuse_low.jpg", DU_HARDLINK, NULL, 0, "T0.tex/diffuse_std.jpg");
        break;
    case DU_H_FIFO:
        du_entry(&z, "T0.tex/diffuse_high.jpg", DU_FIFO, NULL, 0, NULL);
        break;
    case DU_H_DUPLICATE:
        du_text(&z, "t0.TEX/Diffuse_Std.jpg", "x");
        break;
    case DU_H_ENTRIES:
        for (int i = 0; i < 60; i++) {
            char name[64];
            snprintf(name, sizeof name, "extra/file%d.txt", i);
            du_text(&z, name, "x");
        }
        break;
    case DU_H_BYTES:
    case DU_H_BOMB: {
        size_t n = b == DU_H_BYTES ? 31000000 : 25000000;
        char *zeros = calloc(1, n);
        du_file(&z, "T0.tex/diffuse_high.jpg", zeros, n);
        free(zeros);
        break;
    }
    default:
        break;
    }
    du_close(&z, out);
}

#endif
