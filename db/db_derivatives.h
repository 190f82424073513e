/*
 * db_derivatives: the cache of computed texture derivatives. A derivative is a blob found by
 * its cache key, which names everything that determines its bytes (source blob, map, target
 * edge, format, encoder settings, pipeline id), so a key is computed once and valid forever;
 * nothing here ever has to be invalidated. Thread-safe (see db.h).
 */
#ifndef DB_DERIVATIVES_H
#define DB_DERIVATIVES_H

#include <stdint.h>

#include "db.h"
#include "db_blobs.h"

#define DB_CACHE_KEY_MAX 512

struct db_derivative {
    char sha256[DB_SHA256_HEX_LEN + 1]; /* the blob */
    uint32_t width, height;
};

/* The derivative stored under key; DB_NOT_FOUND when it was never computed. */
enum db_result db_derivative_get(struct db *db, const char *key, struct db_derivative *out);

/* Records blob (made durable by db_blob_commit()) as the derivative under key, with its blob
 * row, in one transaction. A key stored already keeps its first blob (same bytes by
 * construction). */
enum db_result db_derivative_put(struct db *db, const char *key, const struct db_blob *blob,
                                 uint32_t width, uint32_t height);

#endif
