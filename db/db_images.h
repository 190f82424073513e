/*
 * db_images: the uploaded images of texture entities, one per (texture, map, resolution): which
 * blob holds the file, its format, size and what the imaging checks found (info, JSON). Map,
 * resolution and format are plain strings here ("diffuse", "std", "jpeg"); their meaning is
 * imaging's. An image row is written in one transaction with the row of its blob, after
 * db_blob_commit() made the file durable, so no row names a missing file; a replaced or deleted
 * image's blob stays until db_gc() collects it.
 *
 * Writing or deleting an image is a change of its texture: the project's revision grows and the
 * texture takes it as its own (its ETag and the index's change), as for any entity write.
 *
 * Thread-safe (see db.h). Strings in a struct db_image are owned by it and freed by
 * db_image_cleanup().
 */
#ifndef DB_IMAGES_H
#define DB_IMAGES_H

#include <stdbool.h>
#include <stdint.h>

#include "db.h"
#include "db_blobs.h"

#define DB_IMAGE_MAP_MAX 31
#define DB_IMAGE_FILE_NAME_MAX 255
/* if_sha256 of db_image_put()/db_image_delete(): any existing image (If-Match: *). */
#define DB_IMAGE_ANY "*"

struct db_image {
    int64_t id;
    int64_t entity_id;
    char map[DB_IMAGE_MAP_MAX + 1];             /* "diffuse", "roughness_delta", ... */
    char res[8];                                /* "low", "std" or "high" */
    char file_name[DB_IMAGE_FILE_NAME_MAX + 1]; /* the spec's spelling, e.g. "diffuse_std.jpg" */
    char format[8];                             /* "jpeg", "png" or "webp" */
    char sha256[DB_SHA256_HEX_LEN + 1];         /* the blob */
    uint64_t bytes;
    int64_t width, height;
    int channels;
    char *info; /* JSON object: mean colour, warnings, ICC action */
    int64_t created_at;
};
void db_image_cleanup(struct db_image *im);

/* What db_image_put() stores; the strings are the caller's. */
struct db_image_spec {
    const char *map, *res, *file_name, *format;
    int64_t width, height;
    int channels;
    const char *info; /* JSON object; NULL = "{}" */
};

/*
 * Creates or replaces the (spec->map, spec->res) image of texture entity_id with blob (just made
 * durable by db_blob_commit()), inserting the blob's row in the same transaction. if_sha256:
 * NULL unconditional; "" the image must not exist yet (If-None-Match: *); DB_IMAGE_ANY it must
 * exist (If-Match: *); otherwise the current image must have this blob (If-Match), else
 * DB_PRECONDITION. DB_NOT_FOUND when entity_id is not
 * a texture; DB_CONFLICT when the schema refuses a value (resolution, format); DB_ERROR for a
 * misuse (a blob whose file is not in place with its size, a value too long). Fills *out (may
 * be NULL) and *replaced (may be NULL). On failure nothing is written; the blob file stays for
 * db_gc().
 */
enum db_result db_image_put(struct db *db, int64_t entity_id, const struct db_image_spec *spec,
                            const struct db_blob *blob, const char *if_sha256, struct db_image *out,
                            bool *replaced);

/* The (map, res) image of entity_id; DB_NOT_FOUND when there is none. */
enum db_result db_image_get(struct db *db, int64_t entity_id, const char *map, const char *res,
                            struct db_image *out);

/* Calls fn for every image of entity_id, by map, then resolution (low, std, high). The image is
 * valid during the call only. */
typedef void db_image_fn(void *arg, const struct db_image *im);
enum db_result db_image_list(struct db *db, int64_t entity_id, db_image_fn *fn, void *arg);

/* Calls fn for every image of one map of entity_id, smallest longer edge first (what the
 * derivative picker needs: the first one at least as large as the target). */
enum db_result db_images_of_map(struct db *db, int64_t entity_id, const char *map, db_image_fn *fn,
                                void *arg);

/* Calls fn once for every image of every texture that entity from_id refers to, in one query,
 * by role, map and size (smallest longer edge first): role is the referring member
 * ("NormalMap"), texture the texture's stored name and revision (which grows with each image
 * written or deleted); im is NULL for a texture that has no image at all (one call for it).
 * Everything passed is valid during the call only. */
typedef void db_ref_image_fn(void *arg, const char *role, const char *texture,
                             int64_t texture_revision, const struct db_image *im);
enum db_result db_images_referenced(struct db *db, int64_t from_id, db_ref_image_fn *fn, void *arg);

/* Deletes the (map, res) image; if_sha256 as for db_image_put() (NULL: unconditional).
 * DB_NOT_FOUND when there is none. The blob stays for db_gc(). */
enum db_result db_image_delete(struct db *db, int64_t entity_id, const char *map, const char *res,
                               const char *if_sha256);

#endif
