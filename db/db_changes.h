/*
 * db_changes: the change log of each project, for mirrors that sync incrementally (GET
 * /v1/projects/{p}/changes). Triggers of migration 0005 write it in the transaction of every
 * write of an entity or an image, so it cannot miss one: each entity and each image file of a
 * project has one row, the revision and operation (created, replaced, deleted) of its last
 * change. Rows of deletions (tombstones) are pruned after a while (db_changes_prune); the
 * project then remembers the highest revision pruned (its floor), below which a client's
 * "since" can no longer be answered completely.
 *
 * Thread-safe (see db.h). Results are plain values, valid during the callback only.
 */
#ifndef DB_CHANGES_H
#define DB_CHANGES_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "db.h"
#include "db_images.h"
#include "db_store.h"

struct db_change {
    int64_t id;                 /* the row: with revision, the position in the log (the cursor) */
    int64_t revision;           /* the project revision of the change */
    char kind[16];              /* "material", ..., "texture", or "image" */
    char name[DB_NAME_MAX + 1]; /* the entity; for an image its texture */
    char file[DB_IMAGE_FILE_NAME_MAX + 1]; /* an image's file name; "" for entities */
    char op[12];                           /* "created", "replaced" or "deleted" */
};

/* Where a page of the log continues: after the change (revision, id); {0, 0} from the start. */
struct db_change_pos {
    int64_t revision, id;
};

typedef void db_change_fn(void *arg, const struct db_change *c);

/*
 * Calls fn for up to limit changes of project_id with a revision above since, in revision
 * order (then row order), after the position after; *more is set when further changes exist.
 * In the same read transaction: *revision, the project's current revision, and *floor, the
 * highest revision of a pruned tombstone (0: none pruned). DB_NOT_FOUND without the project.
 */
enum db_result db_changes_list(struct db *db, int64_t project_id, int64_t since,
                               struct db_change_pos after, size_t limit, db_change_fn *fn,
                               void *arg, bool *more, int64_t *revision, int64_t *floor);

/* Deletes every tombstone written at or before the Unix time `before` (in all projects),
 * raising each project's floor to the highest revision it pruned. *pruned: how many went. */
enum db_result db_changes_prune(struct db *db, int64_t before, uint64_t *pruned);

#endif
