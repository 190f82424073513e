/* Helpers shared by the model's sources; see idm_util.h. */
#include "idm_util.h"

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

char *
idm_str_cat(const char *a, const char *b)
{
    size_t la = strlen(a), lb = strlen(b);
    char *s = malloc(la + lb + 1);
    if (s) {
        memcpy(s, a, la);
        memcpy(s + la, b, lb + 1);
    }
    return s;
}

void *
idm_grow(void *items, size_t *cap, size_t count, size_t size)
{
    if (count < *cap)
        return items;
    size_t want = *cap ? 2 * *cap : 16;
    if (want < *cap || want > SIZE_MAX / size)
        return NULL;
    void *grown = realloc(items, want * size);
    if (grown)
        *cap = want;
    return grown;
}

size_t
idm_pointer_escape(char *dst, const char *seg)
{
    size_t len = 0;
    for (; *seg; seg++) {
        if (*seg == '~' || *seg == '/') {
            dst[len++] = '~';
            dst[len++] = *seg == '~' ? '0' : '1';
        } else {
            dst[len++] = *seg;
        }
    }
    dst[len] = '\0';
    return len;
}

const char *
idm_echo(struct idm_echo *e, const char *s)
{
    size_t len = strlen(s);
    if (len <= IDM_ECHO_MAX)
        return s;
    len = IDM_ECHO_MAX;
    while (len > 0 && ((unsigned char)s[len] & 0xC0) == 0x80)
        len--;
    memcpy(e->text, s, len);
    memcpy(e->text + len, "...", 4);
    return e->text;
}

bool
idm_json_add(cJSON *object, const char *key, cJSON *value)
{
    if (!value)
        return false;
    if (!cJSON_AddItemToObject(object, key, value)) {
        cJSON_Delete(value);
        return false;
    }
    return true;
}
