/*
 * api_search: what the search of materials (GET /v1/materials, api/search.c) gives the rest of
 * the server: the function that computes a material's search facts from its document and its
 * metamaterial's (model/ rules: the effective taxonomy with defaults, the profile, the maps),
 * for db_options.search_facts. Pure and thread-safe.
 */
#ifndef API_SEARCH_H
#define API_SEARCH_H

#include <stdbool.h>

#include "db_search.h"

/* A db_search_facts_fn (db.h): fills *out (zeroed, numbers NaN) for material name. False only
 * when memory ran out. */
bool api_search_facts(const char *name, const char *doc, const char *metamaterial_doc,
                      struct db_search_facts *out);

#endif
