/*
 * srv_log: idmatd's log, one line per event on stderr, as text or as JSON (one object per
 * line), and the access log: one JSON object per finished request, on stderr, in a file
 * (--access-log FILE) or nowhere (--access-log off). Each line is written with a single
 * write(2), so lines from several threads never interleave. Strings are escaped for JSON
 * (quotes, control bytes; bytes that are not UTF-8 become the text \xNN) and anything shaped
 * like a token is written idmat_REDACTED. Thread-safe after srv_log_init() and
 * srv_log_access_open().
 */
#ifndef SRV_LOG_H
#define SRV_LOG_H

#include <stdint.h>

#include "srv_config.h"

enum srv_log_level { SRV_LOG_DEBUG = 0, SRV_LOG_INFO, SRV_LOG_WARN, SRV_LOG_ERROR };

void srv_log_init(enum srv_log_format format);

/* A free-form event. */
void srv_log(enum srv_log_level level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Where access lines go: "stderr" (or "" or "-"), "off", or a file opened for appending
 * (created mode 0640). Once at start-up; -1 with err set when the file cannot be opened. */
int srv_log_access_open(const char *dest, char *err, size_t errlen);

/* Opens the access log file anew (for log rotation, on SIGHUP) and puts it in place of the old
 * one with dup2(2), so that a line being written goes to one file or the other, never to a
 * closed descriptor. Nothing to do for stderr or off; -1 with err set when it cannot open. */
int srv_log_access_reopen(char *err, size_t errlen);

/* One line per finished request. Strings may be NULL. */
struct srv_access {
    const char *request_id;
    const char *remote;
    const char *method;
    const char *route;  /* the route pattern matched; NULL: none */
    const char *target; /* path and query as sent (a token in the query redacted) */
    const char *token;  /* the name of the caller's token (never its secret); NULL: none */
    int status;
    uint64_t bytes_in;
    uint64_t bytes_out;
    double duration_ms;
    const char *user_agent;
    const char *outcome; /* "ok", or why the connection ended early */
};
void srv_log_access(const struct srv_access *a);

#endif
