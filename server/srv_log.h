/*
 * srv_log: idmatd's log, one line per event on stderr, as text or as JSON (one object per
 * line). Each line is written with a single write(2), so lines from several threads never
 * interleave. Thread-safe after srv_log_init().
 */
#ifndef SRV_LOG_H
#define SRV_LOG_H

#include <stdint.h>

#include "srv_config.h"

enum srv_log_level { SRV_LOG_DEBUG = 0, SRV_LOG_INFO, SRV_LOG_WARN, SRV_LOG_ERROR };

void srv_log_init(enum srv_log_format format);

/* A free-form event. */
void srv_log(enum srv_log_level level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* One line per finished request. Strings may be NULL. */
struct srv_access {
    const char *request_id;
    const char *remote;
    const char *method;
    const char *target; /* path and query as sent */
    int status;
    uint64_t bytes_in;
    uint64_t bytes_out;
    double duration_ms;
    const char *user_agent;
    const char *outcome; /* "ok", or why the connection ended early */
};
void srv_log_access(const struct srv_access *a);

#endif
