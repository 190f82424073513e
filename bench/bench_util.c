/* What the benchmarks share; see bench_util.h. */
#define _GNU_SOURCE
#include "bench_util.h"

#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

const char *bench_name = "bench";

void
bench_die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "%s: ", bench_name);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(1);
}

double
bench_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
}

static void
sleep_ms(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

/* ---- our own idmatd ------------------------------------------------------------------ */

void
bench_server_start(struct bench_server *s, const char *idmatd, int threads, const char *prefix)
{
    const char *tmp = getenv("TMPDIR");
    snprintf(s->dir, sizeof s->dir, "%s/%s-XXXXXX", tmp ? tmp : "/tmp", prefix);
    if (mkdtemp(s->dir) == NULL)
        bench_die("mkdtemp: %s", strerror(errno));
    bench_server_start_in(s, idmatd, threads, s->dir);
    s->keep = false;
}

void
bench_server_start_in(struct bench_server *s, const char *idmatd, int threads, const char *dir)
{
    if (dir != s->dir)
        snprintf(s->dir, sizeof s->dir, "%s", dir);
    s->keep = true;
    char data[300], port_file[300], log_path[300], threads_arg[16];
    snprintf(data, sizeof data, "%s/data", s->dir);
    snprintf(port_file, sizeof port_file, "%s/port", s->dir);
    snprintf(log_path, sizeof log_path, "%s/idmatd.log", s->dir);
    snprintf(threads_arg, sizeof threads_arg, "%d", threads);
    unlink(port_file); /* a kept directory's, from the last run */
    s->pid = fork();
    if (s->pid < 0)
        bench_die("fork: %s", strerror(errno));
    if (s->pid == 0) {
        int log = open(log_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (log >= 0) {
            dup2(log, STDOUT_FILENO);
            dup2(log, STDERR_FILENO);
        }
        execl(idmatd, idmatd, "serve", "--port", "0", "--port-file", port_file, "--data-dir", data,
              "--threads", threads_arg, "--log-format", "json", (char *)NULL);
        _exit(127);
    }
    for (int waited = 0; waited < 10000; waited += 10) {
        FILE *f = fopen(port_file, "r");
        int port = 0;
        if (f != NULL) {
            if (fscanf(f, "%d", &port) != 1)
                port = 0;
            fclose(f);
        }
        if (port > 0) {
            snprintf(s->base, sizeof s->base, "http://127.0.0.1:%d", port);
            char tok_path[320];
            snprintf(tok_path, sizeof tok_path, "%s/admin.token", data);
            FILE *t = fopen(tok_path, "r");
            if (t != NULL) {
                if (fgets(s->token, sizeof s->token, t) == NULL)
                    s->token[0] = '\0';
                s->token[strcspn(s->token, "\r\n")] = '\0';
                fclose(t);
            }
            return;
        }
        int status;
        if (waitpid(s->pid, &status, WNOHANG) == s->pid)
            bench_die("%s exited during start-up; see %s", idmatd, log_path);
        sleep_ms(10);
    }
    bench_die("%s did not start within 10 s; see %s", idmatd, log_path);
}

static int
remove_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    return remove(path);
}

void
bench_server_stop(struct bench_server *s)
{
    if (s->pid <= 0)
        return;
    kill(s->pid, SIGTERM);
    waitpid(s->pid, NULL, 0);
    s->pid = 0;
    if (!s->keep)
        nftw(s->dir, remove_entry, 16, FTW_DEPTH | FTW_PHYS);
}

const char *
bench_connect(struct bench_server *s, const char *url, const char **token, const char *idmatd,
              int threads, const char *prefix)
{
    if (*token == NULL)
        *token = getenv("IDMAT_TOKEN");
    if (url != NULL)
        return url;
    bench_server_start(s, idmatd, threads, prefix);
    if (*token == NULL && s->token[0] != '\0')
        *token = s->token;
    return s->base;
}

/* ---- requests ------------------------------------------------------------------------ */

size_t
bench_collect(char *ptr, size_t size, size_t nmemb, void *userdata)
{
    struct bench_buffer *b = userdata;
    size_t n = size * nmemb;
    char *grown = realloc(b->data, b->len + n + 1);
    if (grown == NULL)
        return 0;
    memcpy(grown + b->len, ptr, n);
    b->data = grown;
    b->len += n;
    b->data[b->len] = '\0';
    return n;
}

struct curl_slist *
bench_headers(const char *token, const char *content_type)
{
    char ct[96];
    snprintf(ct, sizeof ct, "Content-Type: %s", content_type);
    struct curl_slist *h = curl_slist_append(NULL, ct);
    h = curl_slist_append(h, "Expect:");
    if (token != NULL && token[0] != '\0') {
        char auth[200];
        snprintf(auth, sizeof auth, "Authorization: Bearer %s", token);
        h = curl_slist_append(h, auth);
    }
    return h;
}

long
bench_request(const char *method, const char *url, const char *token, const char *data, size_t len,
              struct bench_buffer *body)
{
    CURL *c = curl_easy_init();
    struct curl_slist *h = bench_headers(token, "application/json");
    struct bench_buffer b = {0};
    curl_easy_setopt(c, CURLOPT_URL, url);
    curl_easy_setopt(c, CURLOPT_CUSTOMREQUEST, method);
    curl_easy_setopt(c, CURLOPT_HTTPHEADER, h);
    curl_easy_setopt(c, CURLOPT_WRITEFUNCTION, bench_collect);
    curl_easy_setopt(c, CURLOPT_WRITEDATA, &b);
    curl_easy_setopt(c, CURLOPT_NOSIGNAL, 1L);
    if (data != NULL) {
        curl_easy_setopt(c, CURLOPT_POSTFIELDS, data);
        curl_easy_setopt(c, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)len);
    }
    long status = 0;
    CURLcode rc = curl_easy_perform(c);
    if (rc != CURLE_OK)
        bench_die("%s %s: %s", method, url, curl_easy_strerror(rc));
    curl_easy_getinfo(c, CURLINFO_RESPONSE_CODE, &status);
    curl_slist_free_all(h);
    curl_easy_cleanup(c);
    if (body != NULL)
        *body = b;
    else
        free(b.data);
    return status;
}
