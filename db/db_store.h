/*
 * db_store: projects and their entities (materials, metamaterials, mappings, textures) with
 * the references between them. The schema does the enforcing: names are unique per project
 * case-insensitively across kinds (R-NAME-2), references stay inside their project and
 * cannot dangle (R-ENT-2). This module maps those constraints to results the API can answer
 * with, and runs every write in one BEGIN IMMEDIATE transaction on the writer connection.
 *
 * Look-ups by name are case-tolerant; rows keep the spelling they were created with.
 * Thread-safe (see db.h). Strings in result structs are owned by the struct and freed by its
 * *_cleanup function.
 */
#ifndef DB_STORE_H
#define DB_STORE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "db.h"

#define DB_NAME_MAX 128

enum db_kind { DB_MATERIAL = 0, DB_METAMATERIAL, DB_MAPPING, DB_TEXTURE };
#define DB_KIND_COUNT 4

/* "material", ...; static storage. */
const char *db_kind_name(enum db_kind kind);

/* ---- projects --------------------------------------------------------------------------- */

struct db_project {
    int64_t id;
    char name[DB_NAME_MAX + 1];
    char *title;
    bool is_private;
    int64_t revision;
    int64_t created_at, updated_at; /* Unix seconds */
    int64_t counts[DB_KIND_COUNT];  /* entities per kind (filled by db_project_get) */
};
void db_project_cleanup(struct db_project *p);

/* DB_CONFLICT when the name is taken (case-insensitively). */
enum db_result db_project_create(struct db *db, const char *name, const char *title,
                                 bool is_private, struct db_project *out);

/* DB_NOT_FOUND when there is no such project. Fills counts too (a count over the project's
 * entities: for showing the project, not for every request). */
enum db_result db_project_get(struct db *db, const char *name, struct db_project *out);

/* db_project_get without the counts (they stay 0): the cheap look-up every request makes. */
enum db_result db_project_lookup(struct db *db, const char *name, struct db_project *out);

/* Sets title (when not NULL) and visibility (when set_private is not NULL). if_revision 0
 * means unconditional; otherwise DB_PRECONDITION unless the revision matches. */
enum db_result db_project_update(struct db *db, const char *name, int64_t if_revision,
                                 const char *title, const bool *set_private,
                                 struct db_project *out);

/* Deletes the project and everything in it. */
enum db_result db_project_delete(struct db *db, const char *name, int64_t if_revision);

/* Calls fn for up to limit projects whose names sort after `after` (NULL: from the start),
 * in name order (case-insensitive): the public ones, and private ones too when all_private,
 * or that one when its id is also_private. *more is set when further projects exist. */
typedef void db_project_fn(void *arg, const struct db_project *p);
enum db_result db_project_list(struct db *db, const char *after, size_t limit, bool all_private,
                               int64_t also_private, db_project_fn *fn, void *arg, bool *more);

/* ---- entities --------------------------------------------------------------------------- */

struct db_entity {
    int64_t id;
    enum db_kind kind;
    char name[DB_NAME_MAX + 1];
    char *doc;      /* canonical JSON of the document, without Name */
    char *warnings; /* JSON array */
    int64_t revision;
    int64_t created_at, updated_at;
};
void db_entity_cleanup(struct db_entity *e);

/* A reference an entity makes: the member (role), the target's name and required kind. */
struct db_ref {
    const char *role;
    const char *target;
    enum db_kind kind;
};

/* What stood in the way of a write: DB_CONFLICT (name taken, or entity still referenced),
 * DB_DANGLING (a reference names nothing of the right kind). */
struct db_conflict {
    char name[DB_NAME_MAX + 1]; /* the existing entity with the name, or the referrer */
    enum db_kind kind;
    const char *role;        /* DB_DANGLING: the reference at fault (from the input) */
    bool wrong_kind;         /* DB_DANGLING: the target exists with another kind */
    enum db_kind found_kind; /* ... and this is its kind */
    /* DB_CONFLICT on delete: up to 16 referrers "name (kind) via Role" */
    size_t n_referrers;
    struct {
        char name[DB_NAME_MAX + 1];
        enum db_kind kind;
        char role[32];
    } referrers[16];
    size_t total_referrers;
};

/* Any kind, by name (case-insensitive). */
enum db_result db_entity_get(struct db *db, int64_t project_id, const char *name,
                             struct db_entity *out);

/*
 * Creates or replaces the entity `name` of kind in the project, with its references. A
 * replacement keeps the stored spelling of the name and increments the revision.
 * if_revision: 0 unconditional; > 0 the current revision must be this (DB_PRECONDITION);
 * -1 the entity must not exist yet (If-None-Match: *). *created tells which happened.
 * DB_CONFLICT: another entity (of another kind) has the name (conflict says which).
 * DB_DANGLING: a reference's target is missing or of another kind (conflict says which).
 */
enum db_result db_entity_put(struct db *db, int64_t project_id, enum db_kind kind, const char *name,
                             const char *doc, const char *warnings, const struct db_ref *refs,
                             size_t n_refs, int64_t if_revision, struct db_entity *out,
                             bool *created, struct db_conflict *conflict);

/*
 * A rule the written entity must keep with the entities it is related to by one reference
 * role, checked inside the write transaction on what is committed there (one writer), so that
 * no concurrent write slips between check and write: outgoing, the entities it refers to as
 * role (a material's metamaterial); incoming, those that refer to it as role (the materials
 * of a metamaterial), in name order. fn is called once per related entity, valid during the
 * call; when any call returned false, the write is rolled back with DB_REFUSED (fn's arg keeps
 * the reasons).
 */
struct db_put_check {
    const char *role;
    bool incoming;
    bool (*fn)(void *arg, const struct db_entity *related);
    void *arg;
};

/* db_entity_put with check (NULL: none) run after the references are in place. */
enum db_result db_entity_put_checked(struct db *db, int64_t project_id, enum db_kind kind,
                                     const char *name, const char *doc, const char *warnings,
                                     const struct db_ref *refs, size_t n_refs, int64_t if_revision,
                                     const struct db_put_check *check, struct db_entity *out,
                                     bool *created, struct db_conflict *conflict);

/* Deletes the entity of kind. DB_CONFLICT (with the referrers) while anything refers to it. */
enum db_result db_entity_delete(struct db *db, int64_t project_id, enum db_kind kind,
                                const char *name, int64_t if_revision,
                                struct db_conflict *conflict);

/* Calls fn for up to limit entities of kind, in name order after `after` (NULL: from the
 * start); q (NULL: all) keeps names containing it, case-insensitively. */
typedef void db_entity_fn(void *arg, const struct db_entity *e);
enum db_result db_entity_list(struct db *db, int64_t project_id, enum db_kind kind,
                              const char *after, const char *q, size_t limit, db_entity_fn *fn,
                              void *arg, bool *more);

/* Every entity of the project, all kinds, and the project's revision they belong to, in one
 * read transaction (for the index). *extensions: the index's root Extensions as stored (JSON,
 * caller frees) or NULL. */
enum db_result db_entity_all(struct db *db, int64_t project_id, db_entity_fn *fn, void *arg,
                             int64_t *project_revision, char **extensions);

/* A page of the project for reading it in pieces (the index, streamed): up to limit entities
 * of kind whose names sort after `after` (NULL: from the start), in name order, and in the same
 * read transaction the project's revision and, when extensions is not NULL, its root
 * Extensions (as db_entity_all). A revision that differs from the previous page's says that
 * the project changed in between. limit 0 reads only the revision (and extensions). */
enum db_result db_entity_page(struct db *db, int64_t project_id, enum db_kind kind,
                              const char *after, size_t limit, db_entity_fn *fn, void *arg,
                              bool *more, int64_t *project_revision, char **extensions);

/* One entity of a whole-project replacement. */
struct db_index_item {
    enum db_kind kind;
    const char *name;
    const char *doc;
    const char *warnings;
    const struct db_ref *refs;
    size_t n_refs;
};

/*
 * Replaces the project's entities by items, atomically: an entity whose name (and kind) is
 * kept is updated in place (its revision grows only when its document changed), others are
 * inserted, and entities not in items are deleted. Names must be unique and references
 * closed within items (the caller validated them): otherwise DB_CONFLICT or DB_DANGLING and
 * nothing changes. if_revision > 0: the project's revision must be this (DB_PRECONDITION).
 * extensions: the index's root Extensions (JSON text) or NULL for none.
 * *new_revision: the project's revision afterwards.
 */
/* What a whole-project replacement changed (db_index_replace_in, db_dataset_commit). */
struct db_index_changes {
    size_t created, updated, unchanged, deleted;
    bool extensions_changed;
};

enum db_result db_index_replace(struct db *db, int64_t project_id, int64_t if_revision,
                                const char *extensions, const struct db_index_item *items,
                                size_t n_items, struct db_conflict *conflict,
                                int64_t *new_revision);

#endif
