/* SHA-256 through Nettle; see db_sha256.h. */
#include "db_sha256.h"

#include <string.h>

void
db_sha256_init(struct db_sha256 *s)
{
    sha256_init(&s->ctx);
}

void
db_sha256_update(struct db_sha256 *s, const void *data, size_t len)
{
    sha256_update(&s->ctx, len, data);
}

void
db_sha256_final(struct db_sha256 *s, unsigned char out[32])
{
    sha256_digest(&s->ctx, SHA256_DIGEST_SIZE, out);
}

void
db_sha256(const void *data, size_t len, unsigned char out[32])
{
    struct db_sha256 s;
    db_sha256_init(&s);
    db_sha256_update(&s, data, len);
    db_sha256_final(&s, out);
}

void
db_sha256_hex(const unsigned char digest[32], char out[65])
{
    static const char hex[] = "0123456789abcdef";
    for (int i = 0; i < 32; i++) {
        out[2 * i] = hex[digest[i] >> 4];
        out[2 * i + 1] = hex[digest[i] & 15];
    }
    out[64] = '\0';
}
