/*
 * db_dataset: a whole data set (entities and image files) made visible in ONE write
 * transaction: the entity part is db_index_replace's (kept entities updated in place, others
 * inserted or deleted), then every image of the set is created or replaced, and in replace
 * mode the project's images that are not in the set are deleted. The blobs of the images must
 * have been made durable by db_blob_commit() before (a failed commit leaves only files without
 * rows, which db_gc() collects). When nothing at all would change (the same data set sent
 * again) the transaction is rolled back: no revision grows, no ETag changes.
 *
 * Thread-safe (see db.h); the caller's arrays are only read during the call.
 */
#ifndef DB_DATASET_H
#define DB_DATASET_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "db.h"
#include "db_blobs.h"
#include "db_images.h"
#include "db_store.h"

/* One image of the set: the texture's name (any case), what db_image_put stores, the blob. */
struct db_dataset_image {
    const char *texture;
    struct db_image_spec spec;
    struct db_blob blob;
};

struct db_dataset_changes {
    struct db_index_changes entities;
    size_t images_created, images_replaced, images_unchanged, images_deleted;
    bool changed; /* anything at all: false means the transaction was rolled back */
};

/*
 * Replaces the project's entities by items (as db_index_replace: names unique, references
 * closed within items) and writes images (each naming a texture of items). delete_others: the
 * project's images not in images are deleted (replace mode); otherwise kept (merge mode, in
 * which the caller passes the merged entity set). if_revision > 0: the project's revision
 * must be this (DB_PRECONDITION). Results as db_index_replace, plus DB_NOT_FOUND when an
 * image names no texture of the set (conflict->name says which). *new_revision: the revision
 * afterwards (the old one when nothing changed).
 */
enum db_result db_dataset_commit(struct db *db, int64_t project_id, int64_t if_revision,
                                 const char *extensions, const struct db_index_item *items,
                                 size_t n_items, const struct db_dataset_image *images,
                                 size_t n_images, bool delete_others, struct db_conflict *conflict,
                                 int64_t *new_revision, struct db_dataset_changes *changes);

/* Calls fn for every image of every texture of the project (the texture's stored name and
 * the image), in one read transaction. */
typedef void db_dataset_image_fn(void *arg, const char *texture, const struct db_image *im);
enum db_result db_dataset_images(struct db *db, int64_t project_id, db_dataset_image_fn *fn,
                                 void *arg);

#endif
