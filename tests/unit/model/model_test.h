/*
 * Helpers for the model's unit tests: JSON written with ' for " (so that tables stay
 * readable), exact issue matching and JSON comparison with readable failures.
 * Include after <cmocka.h>.
 */
#ifndef MODEL_TEST_H
#define MODEL_TEST_H

#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "idm_entity.h"

/* Parses text with every ' read as "; fails the test when it is not JSON. Caller frees. */
static inline cJSON *
parse_q(const char *text)
{
    size_t len = strlen(text);
    char *copy = malloc(len + 1);
    assert_non_null(copy);
    for (size_t i = 0; i <= len; i++)
        copy[i] = text[i] == '\'' ? '"' : text[i];
    cJSON *doc = cJSON_Parse(copy);
    if (!doc)
        fail_msg("test JSON does not parse: %s", copy);
    free(copy);
    return doc;
}

/* Prints every issue, for failure messages. */
static inline void
dump_report(const struct idm_report *r)
{
    for (size_t i = 0; i < r->count; i++)
        print_message("  %s %s %s: %s\n", r->issues[i].severity == IDM_ERROR ? "error" : "warning",
                      r->issues[i].rule, r->issues[i].pointer, r->issues[i].message);
}

/* The issue with this severity, rule and pointer, or NULL. */
static inline const struct idm_issue *
find_issue(const struct idm_report *r, enum idm_severity severity, const char *rule,
           const char *pointer)
{
    for (size_t i = 0; i < r->count; i++)
        if (r->issues[i].severity == severity && strcmp(r->issues[i].rule, rule) == 0 &&
            strcmp(r->issues[i].pointer, pointer) == 0)
            return &r->issues[i];
    return NULL;
}

/* Fails unless r holds exactly one issue, of this severity, rule and pointer (rule NULL:
 * no issue at all). what names the case in the failure message. */
static inline void
expect_single(const struct idm_report *r, const char *what, enum idm_severity severity,
              const char *rule, const char *pointer)
{
    size_t want = rule ? 1 : 0;
    if (r->count == want && (!rule || find_issue(r, severity, rule, pointer)))
        return;
    print_message("case %s: want %s %s at '%s', got %zu issue(s):\n", what,
                  rule ? (severity == IDM_ERROR ? "error" : "warning") : "no issue",
                  rule ? rule : "", pointer ? pointer : "", r->count);
    dump_report(r);
    fail();
}

/* Fails unless r holds exactly one issue, with this message. */
static inline void
expect_message(const struct idm_report *r, const char *what, const char *message)
{
    if (r->count == 1 && strcmp(r->issues[0].message, message) == 0)
        return;
    print_message("case %s: want message \"%s\", got:\n", what, message);
    dump_report(r);
    fail();
}

/* Fails unless got equals the JSON text want_q (' for "). */
static inline void
expect_json(const cJSON *got, const char *want_q)
{
    cJSON *want = parse_q(want_q);
    if (!cJSON_Compare(got, want, true)) {
        char *g = cJSON_PrintUnformatted(got), *w = cJSON_PrintUnformatted(want);
        print_message("got  %s\nwant %s\n", g ? g : "(null)", w ? w : "(null)");
        cJSON_free(g);
        cJSON_free(w);
        cJSON_Delete(want);
        fail();
    }
    cJSON_Delete(want);
}

#endif
