/* Log lines as text or JSON; see srv_log.h. */
#include "srv_log.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <time.h>
#include <unistd.h>

#define LINE_MAX_BYTES 4096
/* The most bytes of a request target an access line carries (a longer one is cut, and its
 * length is given as path_bytes), so that a line always has room for every member. */
#define ACCESS_PATH_MAX 1024

static enum srv_log_format log_format = SRV_LOG_TEXT;
static int access_fd = STDERR_FILENO; /* -1: the access log is off */
static char access_path[4096];        /* the file, "" for stderr or off */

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

/* Length of the well-formed UTF-8 sequence at s (a lead byte >= 0x80), 0 when it is none:
 * overlong forms, surrogates and code points past U+10FFFF are refused, as RFC 3629 says. */
static size_t
utf8_sequence(const char *s)
{
    const unsigned char *u = (const unsigned char *)s;
    size_t n;
    unsigned lo = 0x80, hi = 0xbf;
    if (u[0] >= 0xc2 && u[0] <= 0xdf)
        n = 2;
    else if (u[0] >= 0xe0 && u[0] <= 0xef) {
        n = 3;
        lo = u[0] == 0xe0 ? 0xa0 : 0x80;
        hi = u[0] == 0xed ? 0x9f : 0xbf;
    } else if (u[0] >= 0xf0 && u[0] <= 0xf4) {
        n = 4;
        lo = u[0] == 0xf0 ? 0x90 : 0x80;
        hi = u[0] == 0xf4 ? 0x8f : 0xbf;
    } else
        return 0;
    if (u[1] < lo || u[1] > hi)
        return 0;
    for (size_t i = 2; i < n; i++)
        if (u[i] < 0x80 || u[i] > 0xbf)
            return 0;
    return n;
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
        size_t n = c >= 0x80 ? utf8_sequence(s) : 1;
        if (c == '"' || c == '\\')
            put(buf, cap, used, "\\%c", c);
        else if (c < 0x20 || c == 0x7f)
            put(buf, cap, used, "\\u%04x", c);
        else if (n == 0) /* not UTF-8: the byte as the text \xNN, so the line stays JSON */
            put(buf, cap, used, "\\\\x%02X", c);
        else if (*used + n + 7 < cap) {
            memcpy(buf + *used, s, n);
            *used += n;
            s += n - 1;
        } else
            break;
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
emit(int fd, char *buf, size_t used)
{
    buf[used++] = '\n';
    ssize_t ignored = write(fd, buf, used);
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
    emit(STDERR_FILENO, line, used);
}

int
srv_log_access_open(const char *dest, char *err, size_t errlen)
{
    if (dest == NULL || dest[0] == '\0' || strcmp(dest, "stderr") == 0 || strcmp(dest, "-") == 0) {
        access_fd = STDERR_FILENO;
        return 0;
    }
    if (strcmp(dest, "off") == 0) {
        access_fd = -1;
        return 0;
    }
    int fd = open(dest, O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC | O_NOCTTY, 0640);
    if (fd < 0) {
        snprintf(err, errlen, "--access-log %s: %s", dest, strerror(errno));
        return -1;
    }
    access_fd = fd;
    snprintf(access_path, sizeof access_path, "%s", dest);
    return 0;
}

int
srv_log_access_reopen(char *err, size_t errlen)
{
    if (access_path[0] == '\0')
        return 0;
    int fd = open(access_path, O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC | O_NOCTTY, 0640);
    if (fd < 0 || dup2(fd, access_fd) < 0 || fcntl(access_fd, F_SETFD, FD_CLOEXEC) != 0) {
        snprintf(err, errlen, "cannot reopen --access-log %s: %s", access_path, strerror(errno));
        if (fd >= 0)
            close(fd);
        return -1;
    }
    close(fd);
    return 0;
}

/* A "name":"value" member, the value escaped; "-" for NULL, as the text format had it. */
static void
put_member(char *buf, size_t cap, size_t *used, const char *name, const char *value)
{
    put(buf, cap, used, ",\"%s\":\"", name);
    put_escaped(buf, cap, used, value ? value : "-");
    put(buf, cap, used, "\"");
}

void
srv_log_access(const struct srv_access *a)
{
    if (access_fd < 0)
        return;
    char line[LINE_MAX_BYTES], path[ACCESS_PATH_MAX + 1];
    size_t used = 0, cap = sizeof line - 1;
    const char *target = a->target ? a->target : "-";
    size_t len = strlen(target);
    snprintf(path, sizeof path, "%s", target); /* bounded: the rest of a long one is dropped */
    put(line, cap, &used, "{\"ts\":\"");
    put_time(line, cap, &used);
    put(line, cap, &used, "\",\"level\":\"info\",\"msg\":\"access\"");
    put_member(line, cap, &used, "request_id", a->request_id);
    put_member(line, cap, &used, "remote", a->remote);
    put_member(line, cap, &used, "method", a->method);
    put_member(line, cap, &used, "route", a->route);
    put_member(line, cap, &used, "path", path);
    if (len > ACCESS_PATH_MAX)
        put(line, cap, &used, ",\"path_bytes\":%zu", len);
    put(line, cap, &used,
        ",\"status\":%d,\"bytes_in\":%llu,\"bytes_out\":%llu,\"duration_ms\":%.3f", a->status,
        (unsigned long long)a->bytes_in, (unsigned long long)a->bytes_out, a->duration_ms);
    put_member(line, cap, &used, "token", a->token);
    put_member(line, cap, &used, "user_agent", a->user_agent);
    put_member(line, cap, &used, "outcome", a->outcome);
    put(line, cap, &used, "}");
    emit(access_fd, line, used);
}
