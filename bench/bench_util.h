/*
 * bench_util: what the benchmark programs share: ending the run with the program's name on the
 * message, a monotonic clock, the idmatd of this build started on a temporary data directory
 * (with the admin token it writes), and libcurl plumbing (a growing response buffer, request
 * headers, one request). Not thread-safe; a benchmark is one thread that drives libcurl.
 */
#ifndef BENCH_UTIL_H
#define BENCH_UTIL_H

#include <curl/curl.h>
#include <stdbool.h>
#include <stddef.h>
#include <sys/types.h>

/* The program's name, put before bench_die()'s messages: set it first thing in main(). */
extern const char *bench_name;

/* Prints "<bench_name>: <message>" on stderr and ends the run with status 1. */
void bench_die(const char *fmt, ...) __attribute__((format(printf, 1, 2), noreturn));

/* Seconds on the monotonic clock. */
double bench_now(void);

/* The server a benchmark started, if any (pid 0: none). */
struct bench_server {
    pid_t pid;
    char dir[256];   /* the temporary directory: data/, port, idmatd.log */
    char base[64];   /* http://127.0.0.1:<port> */
    char token[160]; /* the admin token it wrote to data/admin.token; "" when none */
    bool keep;       /* the directory was the caller's: bench_server_stop() leaves it */
};

/* Starts `idmatd serve --port 0 --threads threads --log-format json` on a new directory
 * $TMPDIR/<prefix>-XXXXXX (its output goes to idmatd.log there) and waits up to 10 s for the
 * port it listens on. Ends the run when it does not come up. */
void bench_server_start(struct bench_server *s, const char *idmatd, int threads,
                        const char *prefix);

/* bench_server_start() on the caller's directory dir (the data directory is dir/data, made by
 * the server if missing), which bench_server_stop() leaves in place. */
void bench_server_start_in(struct bench_server *s, const char *idmatd, int threads,
                           const char *dir);

/* Sends SIGTERM, waits, and removes the directory unless it was the caller's (keep); nothing
 * when no server was started. */
void bench_server_stop(struct bench_server *s);

/* The base URL to talk to: url when not NULL, else that of idmatd started into s (see
 * bench_server_start). *token, when NULL, becomes $IDMAT_TOKEN and, failing that, the admin
 * token of the server started. */
const char *bench_connect(struct bench_server *s, const char *url, const char **token,
                          const char *idmatd, int threads, const char *prefix);

/* A response body, NUL-terminated once anything came; the owner frees data. */
struct bench_buffer {
    char *data;
    size_t len;
};

/* A CURLOPT_WRITEFUNCTION that appends to the struct bench_buffer in userdata. */
size_t bench_collect(char *ptr, size_t size, size_t nmemb, void *userdata);

/* Content-Type: content_type, an empty Expect: (no 100 Continue round trip) and, when token is
 * neither NULL nor "", Authorization: Bearer token. The caller frees the list. */
struct curl_slist *bench_headers(const char *token, const char *content_type);

/* One request with a JSON body of len bytes (data NULL: none). Ends the run when no HTTP answer
 * comes; returns the status, and the body in *body (caller frees body->data) when body is not
 * NULL. */
long bench_request(const char *method, const char *url, const char *token, const char *data,
                   size_t len, struct bench_buffer *body);

#endif
