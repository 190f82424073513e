/*
 * db_sha256: SHA-256 (FIPS 180-4), incremental, for token hashes and content addresses: Nettle's
 * (which GnuTLS, and so libmicrohttpd, brings along anyway), whose x86-64 code uses the SHA
 * instructions where the CPU has them: every upload's body is hashed as it arrives, and a
 * portable C SHA-256 took a sixth of an upload's CPU. A struct db_sha256 is plain storage the
 * caller owns; no allocation; thread-safe per object.
 */
#ifndef DB_SHA256_H
#define DB_SHA256_H

#include <stddef.h>
#include <stdint.h>

#include <nettle/sha2.h>

struct db_sha256 {
    struct sha256_ctx ctx;
};

void db_sha256_init(struct db_sha256 *s);
void db_sha256_update(struct db_sha256 *s, const void *data, size_t len);
void db_sha256_final(struct db_sha256 *s, unsigned char out[32]);

/* The digest of data in one call. */
void db_sha256(const void *data, size_t len, unsigned char out[32]);

/* 64 lower-case hex digits and a NUL. */
void db_sha256_hex(const unsigned char digest[32], char out[65]);

#endif
