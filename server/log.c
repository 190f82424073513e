/* Log lines as text or JSON; see srv_log.h. */
#include "srv_log.h"

#include <ctype.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <time.h>
#include <unistd.h>

#define LINE_MAX_BYTES 4096

static enum srv_log_format log_format = SRV_LOG_TEXT;

static const char *const level_names[] = {"debug", "info", "warn", "error"};

void
srv_log_init(enum srv_log_format format)
{
    log_format = format;
}

/* Appends printf output at *used, never past cap; the line is cut, never overflowed. */
static void put(char *buf, size_t cap, size_t *used, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static void
put(char *buf, size_t cap, size_t *used, const char *fmt, ...)
{
    if (*used >= cap)
        return;
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(buf + *used, cap - *used, fmt, ap);
    va_end(ap);
    if (n > 0)
        *used += (size_t)n < cap - *used ? (size_t)n : cap - *used - 1;
}

/* Length of the token prefix "idmat_" at s (its '_' also as %5F, any case), or 0. */
static size_t
token_prefix(const char *s)
{
    if (strncasecmp(s, "idmat", 5) != 0)
        return 0;
    if (s[5] == '_')
        return 6;
    return s[5] == '%' && s[6] == '5' && (s[7] == 'f' || s[7] == 'F') ? 8 : 0;
}

/* Length of the run of token characters (base64url, or any %XX) at s. */
static size_t
token_body(const char *s)
{
    size_t n = 0;
    for (;;) {
        unsigned char c = (unsigned char)s[n];
        if (isalnum(c) || c == '-' || c == '_')
            n++;
        else if (c == '%' && isxdigit((unsigned char)s[n + 1]) && isxdigit((unsigned char)s[n + 2]))
            n += 3;
        else
            return n;
    }
}

/* Appends s as the inside of a JSON string (quotes and control characters escaped). Text
 * lines use the same escaping, so that a client cannot forge log lines with a newline.
 * Anything shaped like a token (idmat_ and what follows), wherever a client put it (a query,
 * a path, a User-Agent), is written as idmat_REDACTED: the log never carries a secret. */
static void
put_escaped(char *buf, size_t cap, size_t *used, const char *s)
{
    for (; s != NULL && *s != '\0' && *used + 7 < cap; s++) {
        size_t prefix = token_prefix(s);
        if (prefix > 0 && token_body(s + prefix) > 0) {
            put(buf, cap, used, "idmat_REDACTED");
            s += prefix + token_body(s + prefix) - 1;
            continue;
        }
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            put(buf, cap, used, "\\%c", c);
        else if (c < 0x20 || c == 0x7f)
            put(buf, cap, used, "\\u%04x", c);
        else
            buf[(*used)++] = (char)c;
    }
    buf[*used < cap ? *used : cap - 1] = '\0';
}

static void
put_time(char *buf, size_t cap, size_t *used)
{
    struct timespec ts;
    struct tm tm;
    clock_gettime(CLOCK_REALTIME, &ts);
    gmtime_r(&ts.tv_sec, &tm);
    put(buf, cap, used, "%04d-%02d-%02dT%02d:%02d:%02d.%03ldZ", tm.tm_year + 1900, tm.tm_mon + 1,
        tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ts.tv_nsec / 1000000);
}

static void
emit(char *buf, size_t used)
{
    buf[used++] = '\n';
    ssize_t ignored = write(STDERR_FILENO, buf, used);
    (void)ignored;
}

void
srv_log(enum srv_log_level level, const char *fmt, ...)
{
    char msg[LINE_MAX_BYTES / 2];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);

    char line[LINE_MAX_BYTES];
    size_t used = 0, cap = sizeof line - 1; /* room for the newline */
    if (log_format == SRV_LOG_JSON) {
        put(line, cap, &used, "{\"ts\":\"");
        put_time(line, cap, &used);
        put(line, cap, &used, "\",\"level\":\"%s\",\"msg\":\"", level_names[level]);
        put_escaped(line, cap, &used, msg);
        put(line, cap, &used, "\"}");
    } else {
        put_time(line, cap, &used);
        put(line, cap, &used, " %-5s ", level_names[level]);
        put_escaped(line, cap, &used, msg);
    }
    emit(line, used);
}

void
srv_log_access(const struct srv_access *a)
{
    char line[LINE_MAX_BYTES];
    size_t used = 0, cap = sizeof line - 1;
    if (log_format == SRV_LOG_JSON) {
        put(line, cap, &used, "{\"ts\":\"");
        put_time(line, cap, &used);
        put(line, cap, &used, "\",\"level\":\"info\",\"msg\":\"access\",\"request_id\":\"");
        put_escaped(line, cap, &used, a->request_id);
        put(line, cap, &used, "\",\"remote\":\"");
        put_escaped(line, cap, &used, a->remote);
        put(line, cap, &used, "\",\"method\":\"");
        put_escaped(line, cap, &used, a->method);
        put(line, cap, &used, "\",\"target\":\"");
        put_escaped(line, cap, &used, a->target);
        put(line, cap, &used,
            "\",\"status\":%d,\"bytes_in\":%llu,\"bytes_out\":%llu,\"duration_ms\":%.3f,"
            "\"user_agent\":\"",
            a->status, (unsigned long long)a->bytes_in, (unsigned long long)a->bytes_out,
            a->duration_ms);
        put_escaped(line, cap, &used, a->user_agent);
        put(line, cap, &used, "\",\"outcome\":\"");
        put_escaped(line, cap, &used, a->outcome);
        put(line, cap, &used, "\"}");
    } else {
        put_time(line, cap, &used);
        put(line, cap, &used, " info  access id=");
        put_escaped(line, cap, &used, a->request_id);
        put(line, cap, &used, " remote=");
        put_escaped(line, cap, &used, a->remote);
        put(line, cap, &used, " \"");
        put_escaped(line, cap, &used, a->method);
        put(line, cap, &used, " ");
        put_escaped(line, cap, &used, a->target);
        put(line, cap, &used, "\" %d in=%llu out=%llu %.3fms outcome=%s ua=\"", a->status,
            (unsigned long long)a->bytes_in, (unsigned long long)a->bytes_out, a->duration_ms,
            a->outcome ? a->outcome : "-");
        put_escaped(line, cap, &used, a->user_agent);
        put(line, cap, &used, "\"");
    }
    emit(line, used);
}
