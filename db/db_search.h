/*
 * db_search: the search index of materials across projects (GET /v1/materials). For every
 * material it keeps the facts a search filters on, as plain values: its name words (full-text,
 * SQLite FTS5, with its project's name and title), the effective taxonomy (its own or its
 * metamaterial's, with the class's defaults), its profile, which maps it has and the texture
 * of its thumbnail, and its project's id and visibility.
 *
 * The facts are a function of the material's document and its metamaterial's, which is
 * model/'s business, not db/'s: the server hands db_open() a db_search_facts_fn
 * (db_options.search_facts) and db/ calls it, inside the write transaction, for every
 * material whose facts a write may change (the material itself; the materials of a written
 * metamaterial; all materials of a replaced index). Materials without facts (written by an
 * idmatd without the function, or before 0006) are indexed when the database is opened with
 * one. A project's visibility and title are copied by db_project_update(); deletions
 * cascade.
 *
 * Thread-safe (see db.h).
 */
#ifndef DB_SEARCH_H
#define DB_SEARCH_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "db.h"
#include "db_store.h"

/* The maps a material may have (its own or its metamaterial's map members), as bits. */
enum db_map_bit {
    DB_MAP_DIFFUSE = 1 << 0,
    DB_MAP_ROUGHNESS = 1 << 1,
    DB_MAP_METALNESS = 1 << 2,
    DB_MAP_NORMALS = 1 << 3,
    DB_MAP_SHEEN = 1 << 4,
    DB_MAP_ALPHA = 1 << 5,
    DB_MAP_DIFFUSE_DELTA = 1 << 6,
    DB_MAP_ROUGHNESS_DELTA = 1 << 7,
};

/* Numeric taxonomy properties, in this order in struct db_search_facts.num. */
enum db_tax_num { DB_TAX_ROU = 0, DB_TAX_BRI, DB_TAX_CON, DB_TAX_FRE, DB_TAX_REF, DB_TAX_NUM };

/* What a search knows of one material. Empty strings and NaN numbers mean "none". */
struct db_search_facts {
    char words[1024];                /* name words, space-separated */
    char cls[16], mat[8], coa[8];    /* taxonomy class ("wood"), mat and coa codes */
    double num[DB_TAX_NUM];          /* resolved numeric properties; NaN: not of its class */
    char profile[8];                 /* "phong" or "pbr" */
    unsigned maps;                   /* enum db_map_bit */
    char thumbnail[DB_NAME_MAX + 1]; /* the texture of its DiffuseMap, "" for none */
};

/* db_search_facts_fn (db.h) fills one: out arrives zeroed with every num NaN. */

/* What to search for; NULL strings, NaN bounds and 0 masks do not filter. */
struct db_search_query {
    const char *match; /* an FTS5 expression over the words (the caller builds it safely) */
    const char *cls, *mat, *coa, *profile;
    double min[DB_TAX_NUM], max[DB_TAX_NUM];
    unsigned maps;      /* every bit must be present */
    int64_t project_id; /* 0: every project */
    /* who asks: public projects, plus every private one (all_private) or that one */
    bool all_private;
    int64_t also_private;
    int64_t after; /* continue after this material (its id); 0 from the start */
};

/* One hit: valid during the callback only. */
struct db_search_hit {
    int64_t id; /* the cursor position */
    const char *project, *name;
    const char *cls, *mat, *coa, *profile, *thumbnail; /* "" for none */
    double num[DB_TAX_NUM];
    unsigned maps;
    int64_t revision;
};
typedef void db_search_fn(void *arg, const struct db_search_hit *hit);

/* Calls fn for up to limit materials matching q, in the order they were first stored (a
 * material's id: stable, and cheap to continue from); *more when further ones exist.
 * DB_REFUSED when the full-text index does not take q->match (a phrase of several tokens). */
enum db_result db_search(struct db *db, const struct db_search_query *q, size_t limit,
                         db_search_fn *fn, void *arg, bool *more);

#endif
