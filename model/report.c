/* The problem report of every validator; see idm_entity.h. */
#include "idm_entity.h"
#include "idm_util.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void
idm_report_init(struct idm_report *report, size_t max_per_severity)
{
    memset(report, 0, sizeof *report);
    report->max = max_per_severity ? max_per_severity : IDM_REPORT_MAX;
}

void
idm_report_cleanup(struct idm_report *report)
{
    for (size_t i = 0; i < report->count; i++) {
        free(report->issues[i].pointer);
        free(report->issues[i].message);
    }
    free(report->issues);
    memset(report, 0, sizeof *report);
}

/* A printf into fresh memory; NULL when out of memory or fmt is broken. */
static char *format_new(const char *fmt, va_list ap) IDM_PRINTF(1, 0);

static char *
format_new(const char *fmt, va_list ap)
{
    va_list again;
    va_copy(again, ap);
    int len = vsnprintf(NULL, 0, fmt, ap);
    char *s = len < 0 ? NULL : malloc((size_t)len + 1);
    if (s)
        vsnprintf(s, (size_t)len + 1, fmt, again);
    va_end(again);
    return s;
}

/* Lists one issue; takes message over (NULL: it could not be formatted for lack of memory). */
static enum idm_result
store(struct idm_report *report, enum idm_severity severity, const char *rule, const char *pointer,
      char *message)
{
    struct idm_issue *grown =
        idm_grow(report->issues, &report->capacity, report->count, sizeof *grown);
    char *copy = idm_str_cat(pointer ? pointer : "", "");
    if (!grown || !copy || !message) {
        if (grown)
            report->issues = grown;
        free(copy);
        free(message);
        report->nomem = true;
        return IDM_NOMEM;
    }
    report->issues = grown;
    report->issues[report->count++] =
        (struct idm_issue){.severity = severity, .rule = rule, .pointer = copy, .message = message};
    return IDM_OK;
}

enum idm_result
idm_report_vadd(struct idm_report *report, enum idm_severity severity, const char *rule,
                const char *pointer, const char *fmt, va_list ap)
{
    size_t *found = severity == IDM_ERROR ? &report->errors : &report->warnings;
    ++*found;
    if (*found <= report->max)
        return store(report, severity, rule, pointer, format_new(fmt, ap));
    if (*found > report->max + 1)
        return IDM_OK;
    /* the first one past the cap stands for all the rest */
    char text[96];
    snprintf(text, sizeof text, "more than %zu %s; the rest are not listed", report->max,
             severity == IDM_ERROR ? "errors" : "warnings");
    return store(report, severity, IDM_RULE_LIMIT, "", idm_str_cat(text, ""));
}

enum idm_result
idm_report_add(struct idm_report *report, enum idm_severity severity, const char *rule,
               const char *pointer, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    enum idm_result res = idm_report_vadd(report, severity, rule, pointer, fmt, ap);
    va_end(ap);
    return res;
}
