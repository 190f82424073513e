/*
 * idm_name: entity names of IDM-3D.Material 1.2 (R-NAME-1, R-NAME-2).
 *
 * Pure functions, no allocation, thread-safe. A name is 1..IDM_NAME_MAX bytes of A-Z, a-z,
 * 0-9, '_' and '-': the characters are R-NAME-1, the length limit is the server's own
 * (R-API-NAME-LENGTH). Since names are ASCII, case-insensitive comparison (R-NAME-2) is ASCII
 * case folding, which is what SQLite's NOCASE collation does too.
 */
#ifndef IDM_NAME_H
#define IDM_NAME_H

#include <stdbool.h>
#include <stddef.h>

#define IDM_NAME_MAX 128

enum idm_name_fault {
    IDM_NAME_OK = 0,
    IDM_NAME_EMPTY,    /* zero length */
    IDM_NAME_TOO_LONG, /* longer than IDM_NAME_MAX */
    IDM_NAME_BAD_CHAR, /* a byte outside [A-Za-z0-9_-] */
};

/* Checks name (len bytes, need not be NUL-terminated). */
enum idm_name_fault idm_name_check(const char *name, size_t len);

/* A one-sentence English explanation of fault, static storage. */
const char *idm_name_fault_message(enum idm_name_fault fault);

/* The rule a fault breaks, static storage: "R-API-NAME-LENGTH" for IDM_NAME_TOO_LONG (the
 * spec sets no length limit; IDM_NAME_MAX is the server's own), "R-NAME-1" otherwise. */
const char *idm_name_fault_rule(enum idm_name_fault fault);

/* True when a and b (NUL-terminated) are equal under ASCII case folding. */
bool idm_name_equal(const char *a, const char *b);

#endif
