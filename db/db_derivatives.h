/*
 * db_derivatives: the cache of computed texture derivatives. A derivative is a blob found by
 * its cache key, which names everything that determines its bytes (source blob, map, target
 * edge, format, encoder settings, pipeline id), so a key is computed once and valid for as long
 * as its source and settings are. Its row also says, in columns of its own, which source blob
 * and which settings made it (what db_gc() collects by: a source no image uses any more,
 * settings the server no longer runs with), and when it was last used (what
 * db_derivative_evict() orders by).
 *
 * Thread-safe (see db.h).
 */
#ifndef DB_DERIVATIVES_H
#define DB_DERIVATIVES_H

#include <stddef.h>
#include <stdint.h>

#include "db.h"
#include "db_blobs.h"

#define DB_CACHE_KEY_MAX 512
#define DB_DERIVE_SETTINGS_MAX 256
/* used_at is written at most this often per entry (a hit writes nothing in between): LRU to
 * the hour, and a popular derivative costs one write an hour, not one a request. */
#define DB_DERIVATIVE_TOUCH_S 3600

struct db_derivative {
    char sha256[DB_SHA256_HEX_LEN + 1]; /* the blob */
    uint32_t width, height;
    int64_t used_at; /* Unix seconds, to DB_DERIVATIVE_TOUCH_S */
};

/* What names a derivative; the strings are the caller's. */
struct db_derivative_id {
    const char *key;      /* the cache key */
    const char *source;   /* the source blob's SHA-256 (hex) */
    const char *settings; /* "settings|pipeline", as db_derive_settings_set() records them */
};

/* The derivative stored under key; DB_NOT_FOUND when it is not (never computed, or evicted).
 * A hit marks the entry used: when its used_at is DB_DERIVATIVE_TOUCH_S or more before now, it
 * becomes now. That write is skipped, never waited for, while another write holds the
 * database (the next hit makes it). db_derivative_get() is db_derivative_get_at(time(NULL)). */
enum db_result db_derivative_get(struct db *db, const char *key, struct db_derivative *out);
enum db_result db_derivative_get_at(struct db *db, const char *key, int64_t now,
                                    struct db_derivative *out);

/* Records blob (made durable by db_blob_commit()) as the derivative id, with its blob row, in
 * one transaction. A key stored already keeps its first blob (same bytes by construction). */
enum db_result db_derivative_put(struct db *db, const struct db_derivative_id *id,
                                 const struct db_blob *blob, uint32_t width, uint32_t height);

/* Replaces the set of settings the running server makes derivatives with (n strings
 * "settings|pipeline"); db_gc() collects the derivatives made with any other. */
enum db_result db_derive_settings_set(struct db *db, const char *const *settings, size_t n);

struct db_evict_stats {
    uint64_t derivatives; /* rows removed */
    uint64_t blobs;       /* blob files removed */
    uint64_t bytes;       /* bytes of the rows removed */
    uint64_t cache_bytes; /* what the cache holds afterwards */
};

/*
 * Evicts least recently used derivatives (used_at, then created_at) until the blobs of the
 * cache hold at most max_bytes; keep_key (may be NULL) is never evicted (the derivative just
 * made, which its requester is about to read). max_bytes 0: no limit, nothing happens.
 *
 * Safe next to concurrent GETs: the rows (the derivative's, and its blob's when nothing else
 * names that blob) are deleted and committed first, so no new reader finds the file; then the
 * file is unlinked, so a reader that opened it already reads it to the end. A blob file
 * modified in the last DB_EVICT_YOUNG_S seconds is left for db_gc() (it may be the same bytes
 * committed again by a worker that is about to insert its row). Fills *out (may be NULL).
 */
#define DB_EVICT_YOUNG_S 60
enum db_result db_derivative_evict(struct db *db, uint64_t max_bytes, const char *keep_key,
                                   struct db_evict_stats *out);

#endif
