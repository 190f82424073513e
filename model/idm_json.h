/*
 * idm_json: the server's own strict JSON reader and writer, over cJSON trees. The reader takes
 * RFC 8259 text and refuses what would not be stored exactly as sent: invalid UTF-8 (overlong
 * forms, UTF-8-encoded surrogates, code points past U+10FFFF, truncated sequences) and lone or
 * mismatched \u surrogate escapes, U+0000 in any string or member name (raw or \u0000), two
 * members of one object with the same name (I-JSON, RFC 7493), numbers beyond a finite double,
 * nesting deeper than a limit, more values than a limit. It works without recursion, and every
 * fault names where it is as an RFC 6901 JSON pointer. The writer prints compact JSON, member
 * order kept, strings minimally escaped and always valid UTF-8, every number in the shortest
 * form that parses back to the same double. No I/O, no global state: thread-safe. The trees are
 * plain cJSON trees (built with cJSON's allocator), freed with cJSON_Delete.
 */
#ifndef IDM_JSON_H
#define IDM_JSON_H

#include <cjson/cJSON.h>
#include <stdbool.h>
#include <stddef.h>

enum idm_json_fault {
    IDM_JSON_OK = 0,
    IDM_JSON_SYNTAX,    /* not RFC 8259 JSON (R-API-JSON) */
    IDM_JSON_UTF8,      /* invalid UTF-8 or a lone/mismatched surrogate escape (R-API-JSON-UTF8) */
    IDM_JSON_NUL,       /* U+0000 in a string or member name (R-API-JSON-NUL) */
    IDM_JSON_DUPLICATE, /* an object names a member twice (R-API-JSON-DUPLICATE) */
    IDM_JSON_NUMBER,    /* a number beyond the finite doubles, e.g. 1e400 (R-API-JSON-NUMBER) */
    IDM_JSON_DEPTH,     /* nested deeper than max_depth (R-API-JSON-DEPTH) */
    IDM_JSON_NODES,     /* more values than max_nodes (R-API-JSON-NODES) */
    IDM_JSON_NOMEM,     /* out of memory */
};

struct idm_json_limits {
    int max_depth;    /* deepest nesting: a scalar alone is depth 1, [1] depth 2; 0 = no limit */
    size_t max_nodes; /* most values (objects, arrays and scalars alike); 0 = no limit */
};

/* Where and what a fault is. pointer: the RFC 6901 pointer of the member or element being read
 * when the fault was found ("" for the document); for a fault inside a member name, the
 * object's pointer plus the name as far as it was read. Malloc'd (NULL when memory was short);
 * free with idm_json_error_cleanup(). */
struct idm_json_error {
    enum idm_json_fault fault;
    size_t offset;       /* byte offset of the fault in the text */
    size_t line, column; /* 1-based; the column counts bytes */
    char *pointer;
    char message[160]; /* what is wrong, in English, without the position */
};

/* Parses len bytes of text (need not be NUL-terminated) into *out; nothing but white space may
 * follow the value. On IDM_JSON_OK *out is the tree (caller frees with cJSON_Delete); otherwise
 * *out is NULL and err, when not NULL, says what and where (caller cleans it up). limits NULL:
 * no limits. */
enum idm_json_fault idm_json_parse(const char *text, size_t len,
                                   const struct idm_json_limits *limits, cJSON **out,
                                   struct idm_json_error *err);

/* Frees err->pointer and sets it to NULL. */
void idm_json_error_cleanup(struct idm_json_error *err);

/* The server's rule id of a fault ("R-API-JSON-UTF8", ...); NULL for IDM_JSON_OK and NOMEM. */
const char *idm_json_rule(enum idm_json_fault fault);

/* True when len bytes at s are valid UTF-8 (RFC 3629) without U+0000: what the reader takes
 * in a string, for text that arrives another way (a command-line argument). */
bool idm_json_utf8_valid(const char *s, size_t len);

/* Reads only some top-level members of a JSON object: the members of text (len bytes, an
 * object) whose names are among names[0..n-1] are parsed (within limits) into a new object
 * *out, in text order; every other member is skipped without building anything, so that the
 * cost is that of the members picked, however large the rest of the document is. Meant for
 * text this server printed (a stored document): a member name with an escape never matches.
 * IDM_JSON_SYNTAX when text is not an object or cannot be skipped through; a picked value's
 * own fault as idm_json_parse reports it (err's offset relative to that value). Caller frees
 * *out with cJSON_Delete. */
enum idm_json_fault idm_json_pick(const char *text, size_t len, const char *const *names, size_t n,
                                  const struct idm_json_limits *limits, cJSON **out,
                                  struct idm_json_error *err);

/* Prints item compactly. Returns a malloc'd NUL-terminated string (caller frees with free()),
 * its length in *len when len is not NULL; NULL when out of memory or item is NULL. Invalid
 * UTF-8 in a string of the tree is printed as U+FFFD, NaN and infinities as null, so that the
 * output is always valid JSON. */
char *idm_json_print(const cJSON *item, size_t *len);

/* d as JSON into buf, returning its length: an integer below 2^53 in plain digits
 * (1000000, not 1e6: integer decoders take it), any other number in the shortest %g form of
 * 15, 16 or 17 digits (fewer for subnormals) that strtod reads back as exactly d, the exponent
 * without '+' or leading zeros (1e-7, 1.2345678901234568e29); "-0" for -0, "null" for NaN and
 * infinities. Locale-independent. */
#define IDM_JSON_NUMBER_MAX 32
size_t idm_json_format_number(double d, char buf[IDM_JSON_NUMBER_MAX]);

#endif
