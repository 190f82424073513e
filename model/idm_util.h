/*
 * idm_util: small helpers shared by the model's sources; internal to model/, not API.
 *
 * Pure functions, thread-safe.
 */
#ifndef IDM_UTIL_H
#define IDM_UTIL_H

#include <stdbool.h>
#include <stddef.h>

#include <cjson/cJSON.h>

/* a followed by b in fresh memory (the caller frees it), NULL when out of memory. */
char *idm_str_cat(const char *a, const char *b);

/* Room for one more element in an array of count used and *cap allocated elements of size
 * bytes: returns items, grown (doubling, from 16) when full, and updates *cap; NULL when out
 * of memory or the size would overflow (items and *cap are then untouched). */
void *idm_grow(void *items, size_t *cap, size_t count, size_t size);

/* Writes seg escaped by RFC 6901 (~ as ~0, / as ~1) to dst, which has room for
 * 2 * strlen(seg) + 1 bytes; returns the length written, without the NUL. */
size_t idm_pointer_escape(char *dst, const char *seg);

/* A value from a document, shortened for a message: at most IDM_ECHO_MAX bytes, cut at a
 * UTF-8 boundary and marked "...". Returns s itself or e's text. */
#define IDM_ECHO_MAX 64
struct idm_echo {
    char text[IDM_ECHO_MAX + 4];
};
const char *idm_echo(struct idm_echo *e, const char *s);

/* Adds value to object under key (copied) and takes value over: on failure (value NULL, out
 * of memory) it is deleted and false returned. */
bool idm_json_add(cJSON *object, const char *key, cJSON *value);

#endif
