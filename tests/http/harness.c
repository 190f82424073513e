/* The HTTP test harness; see harness.h. */
#define _GNU_SOURCE
#include "harness.h"

#include "backend.h"

#include <arpa/inet.h>
#include <curl/curl.h>

/* How many times slower than a plain build this one runs (tests/http/CMakeLists.txt). */
#ifndef IDMAT_TEST_SLOWDOWN
#define IDMAT_TEST_SLOWDOWN 1
#endif
#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <limits.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cmocka.h>

static const char *
idmatd_bin(void)
{
    const char *bin = getenv("IDMATD_BIN");
    if (bin == NULL)
        fail_msg("IDMATD_BIN is not set: run the HTTP tests through ctest");
    return bin;
}

/* $IDMAT_DAEMON_WRAPPER: a command the daemons are started under ("valgrind --leak-check=full
 * ..."), split at white space (no quoting); NULL when unset or empty. */
static const char *
wrapper(void)
{
    const char *w = getenv("IDMAT_DAEMON_WRAPPER");
    return w != NULL && w[strspn(w, " \t")] != '\0' ? w : NULL;
}

bool
th_wrapped(void)
{
    return wrapper() != NULL;
}

/* How much longer everything takes under a wrapper: valgrind runs a program 20 to 50 times
 * slower. Scales the harness's waits for start-up, shutdown and answers. */
static int
slowdown(void)
{
    return (wrapper() != NULL ? 10 : 1) * IDMAT_TEST_SLOWDOWN;
}

static void
sleep_ms(long ms)
{
    struct timespec ts = {ms / 1000, (ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

static void
read_admin_token(struct th_server *s)
{
    char path[320];
    snprintf(path, sizeof path, "%s/admin.token", s->data_dir);
    FILE *f = fopen(path, "r");
    s->token[0] = '\0';
    if (f == NULL)
        return;
    if (fgets(s->token, sizeof s->token, f) == NULL)
        s->token[0] = '\0';
    s->token[strcspn(s->token, "\r\n")] = '\0';
    fclose(f);
}

/* The daemons th_server_start() started and whose exit has not been judged yet: a copy of what
 * judging needs, since a test that fails half-way may leave its struct th_server behind on a
 * stack that is gone. */
#define TRACKED_MAX 64
static struct tracked {
    pid_t pid; /* 0: a free slot */
    int expect_status;
    char log_path[300];
    char data_dir[256];
} tracked[TRACKED_MAX];

/* Daemon failures judged since the last th_run_group_tests() folded them into its result;
 * at_exit() turns any left into exit status 1. */
static int unreported;
static bool at_exit_registered;
static pid_t at_exit_owner; /* a child forked by a test that exits leaves the daemons alone */

static struct tracked *
tracked_of(pid_t pid)
{
    for (size_t i = 0; pid > 0 && i < TRACKED_MAX; i++)
        if (tracked[i].pid == pid)
            return &tracked[i];
    return NULL;
}

/* True when the line is part of a report of ASan, LSan or UBSan (or another sanitizer). */
static bool
sanitizer_line(const char *line)
{
    if (strstr(line, ": runtime error: ") != NULL)
        return true;
    return strstr(line, "Sanitizer") != NULL &&
           (strstr(line, "ERROR: ") != NULL || strstr(line, "SUMMARY: ") != NULL ||
            strstr(line, "WARNING: ") != NULL);
}

/* Prints the log from its first sanitizer line on (at most 60 lines); false when it has none. */
static bool
print_sanitizer_report(const char *log_path)
{
    FILE *f = fopen(log_path, "r");
    if (f == NULL)
        return false;
    char line[2048];
    int printed = -1; /* -1: no report seen yet */
    while (fgets(line, sizeof line, f) != NULL && printed < 60) {
        if (printed < 0 && sanitizer_line(line)) {
            fprintf(stderr, "---- sanitizer report in %s ----\n", log_path);
            printed = 0;
        }
        if (printed >= 0) {
            fputs(line, stderr);
            printed++;
        }
    }
    fclose(f);
    if (printed >= 0)
        fprintf(stderr, "---- end of report ----\n");
    return printed >= 0;
}

/* Prints the last lines of the log (at most 30), for a daemon that exited as it should not. */
static void
print_log_tail(const char *log_path)
{
    FILE *f = fopen(log_path, "r");
    if (f == NULL)
        return;
    static char lines[30][1024];
    size_t n = 0;
    while (fgets(lines[n % 30], sizeof lines[0], f) != NULL)
        n++;
    fclose(f);
    fprintf(stderr, "---- last lines of idmatd log (%s) ----\n", log_path);
    for (size_t i = n > 30 ? n - 30 : 0; i < n; i++)
        fputs(lines[i % 30], stderr);
    fprintf(stderr, "---- end of log ----\n");
}

/* Judges a daemon the harness reaped with this wait status (-1: reaped by somebody else, so
 * unknown): a status other than the expected one, or a sanitizer report in its log, is a
 * failure, printed now and counted for the program's exit status. Forgets the daemon. */
static bool
judge_exit(pid_t pid, int status)
{
    struct tracked *t = tracked_of(pid);
    if (t == NULL)
        return true;
    bool ok = true;
    if (status != t->expect_status) {
        if (status < 0)
            fprintf(stderr,
                    "harness: idmatd (pid %ld) was reaped outside the harness: its exit "
                    "was not checked; use th_server_stop/kill/wait\n",
                    (long)pid);
        else
            fprintf(stderr, "harness: idmatd (pid %ld) exited with status %d, want %d\n", (long)pid,
                    status, t->expect_status);
        ok = false;
    }
    if (print_sanitizer_report(t->log_path)) {
        fprintf(stderr, "harness: idmatd (pid %ld) reported a sanitizer error\n", (long)pid);
        ok = false;
    } else if (!ok) {
        print_log_tail(t->log_path);
    }
    if (!ok)
        unreported++;
    memset(t, 0, sizeof *t);
    return ok;
}

static int
status_of(int wstatus)
{
    return WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + WTERMSIG(wstatus);
}

/* Waits up to timeout_ms for pid to exit: its status, -1 when still running, -2 when it is not
 * our child (any more). */
static int
wait_exit(pid_t pid, int timeout_ms)
{
    for (int waited = 0;; waited += 10) {
        int wstatus;
        pid_t got = waitpid(pid, &wstatus, WNOHANG);
        if (got == pid)
            return status_of(wstatus);
        if (got < 0 && errno == ECHILD)
            return -2;
        if (waited >= timeout_ms)
            return -1;
        sleep_ms(10);
    }
}

/* A test that forgot its server, or failed before stopping it: stopped and judged here, and any
 * failure not yet part of a th_run_group_tests() result becomes exit status 1. */
static void
at_exit(void)
{
    if (getpid() != at_exit_owner)
        return;
    for (size_t i = 0; i < TRACKED_MAX; i++) {
        pid_t pid = tracked[i].pid;
        if (pid <= 0)
            continue;
        kill(pid, SIGTERM);
        int status = wait_exit(pid, 30000 * slowdown());
        if (status == -1) {
            kill(pid, SIGKILL);
            status = wait_exit(pid, 30000 * slowdown());
        }
        judge_exit(pid, status == -2 ? -1 : status);
    }
    thb_cleanup(); /* the daemons are gone: their databases may be dropped */
    if (unreported > 0) {
        fprintf(stderr, "harness: %d idmatd failure(s) above: exit status 1\n", unreported);
        fflush(NULL);
        _exit(1);
    }
}

static void
register_at_exit(void)
{
    if (!at_exit_registered) {
        at_exit_owner = getpid();
        atexit(at_exit);
        at_exit_registered = true;
    }
}

static void
track(const struct th_server *s)
{
    register_at_exit();
    struct tracked *t = NULL;
    for (size_t i = 0; t == NULL && i < TRACKED_MAX; i++)
        if (tracked[i].pid == 0)
            t = &tracked[i];
    if (t == NULL)
        fail_msg("the harness tracks at most %d running servers", TRACKED_MAX);
    t->pid = s->pid;
    t->expect_status = 0;
    snprintf(t->log_path, sizeof t->log_path, "%s", s->log_path);
    snprintf(t->data_dir, sizeof t->data_dir, "%s", s->data_dir);
}

/* Starts `[wrap...] idmatd ARGS... [store flags]` (wrap: words split at white space, or NULL;
 * the store's flags of backend mode, backend.h) with env ("NAME=value", NULL-terminated, or
 * NULL) set in the child only, its stdout on out_fd and its stderr on err_fd (-1: this
 * process's). Returns the pid. */
static pid_t
spawn(const char *wrap, const char *const *args, const char *const *env, int out_fd, int err_fd)
{
    register_at_exit(); /* before a store is made: its database is dropped there */
    char *words = strdup(wrap != NULL ? wrap : "");
    if (words == NULL)
        fail_msg("out of memory");
    const char *argv[128];
    size_t n = 0;
    for (char *save = NULL, *w = strtok_r(words, " \t", &save); w != NULL && n < 32;
         w = strtok_r(NULL, " \t", &save))
        argv[n++] = w;
    argv[n++] = idmatd_bin();
    for (size_t i = 0; args[i] != NULL && n < 123; i++)
        argv[n++] = args[i];
    const char *database, *blobs;
    if (thb_store_flags(args, &database, &blobs)) {
        argv[n++] = "--database";
        argv[n++] = database;
        if (blobs != NULL) {
            argv[n++] = "--blobs";
            argv[n++] = blobs;
        }
    }
    argv[n] = NULL;
    pid_t pid = fork();
    if (pid < 0)
        fail_msg("fork: %s", strerror(errno));
    if (pid == 0) {
        for (size_t i = 0; env != NULL && env[i] != NULL; i++)
            putenv((char *)env[i]);
        if (out_fd >= 0)
            dup2(out_fd, STDOUT_FILENO);
        if (err_fd >= 0)
            dup2(err_fd, STDERR_FILENO);
        execvp(argv[0], (char *const *)argv);
        _exit(127);
    }
    free(words);
    return pid;
}

pid_t
th_spawn(const char *const *args, const char *const *env, int out_fd, int err_fd)
{
    return spawn(NULL, args, env, out_fd, err_fd);
}

/* th_server_start, its port file and log named <data-dir><tag>.port and .log, so that several
 * daemons may share one data directory. */
static void
start_tagged(struct th_server *s, const char *data_dir, const char *tag, const char *const *extra)
{
    memset(s, 0, sizeof *s);
    if (data_dir == NULL) {
        const char *tmp = getenv("TMPDIR");
        snprintf(s->data_dir, sizeof s->data_dir, "%s/idmatd-test-XXXXXX", tmp ? tmp : "/tmp");
        if (mkdtemp(s->data_dir) == NULL)
            fail_msg("mkdtemp: %s", strerror(errno));
        s->own_dir = true;
    } else {
        snprintf(s->data_dir, sizeof s->data_dir, "%s", data_dir);
    }
    char port_file[300];
    snprintf(port_file, sizeof port_file, "%s%s.port", s->data_dir, tag);
    unlink(port_file);
    snprintf(s->log_path, sizeof s->log_path, "%s%s.log", s->data_dir, tag);

    const char *args[80];
    size_t n = 0;
    const char *own[] = {"serve",     "--port",    "0", "--port-file", port_file, "--data-dir",
                         s->data_dir, "--threads", "2"};
    for (size_t i = 0; i < sizeof own / sizeof own[0]; i++)
        args[n++] = own[i];
    for (size_t i = 0; extra != NULL && extra[i] != NULL && n < 79; i++)
        args[n++] = extra[i];
    args[n] = NULL;
    /* a log that cannot be made (a read-only place): the daemon writes to the test's output */
    int log = open(s->log_path, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    pid_t pid = spawn(wrapper(), args, NULL, log, log);
    if (log >= 0)
        close(log);
    s->pid = pid;
    track(s);
    for (int waited = 0; waited < 10000 * slowdown(); waited += 10) {
        FILE *f = fopen(port_file, "r");
        if (f != NULL) {
            int port = 0;
            int got = fscanf(f, "%d", &port);
            fclose(f);
            if (got == 1 && port > 0) {
                s->port = port;
                unlink(port_file);
                read_admin_token(s);
                return;
            }
        }
        int status = wait_exit(pid, 0);
        if (status != -1) {
            s->pid = 0;
            th_dump_log(s);
            judge_exit(pid, status == -2 ? -1 : status);
            fail_msg("idmatd exited during start-up (status %d)", status);
        }
        sleep_ms(10);
    }
    th_dump_log(s);
    fail_msg("idmatd did not write its port file within %d s", 10 * slowdown());
}

void
th_server_start(struct th_server *s, const char *data_dir, const char *const *extra)
{
    start_tagged(s, data_dir, "", extra);
}

void
th_server_start_peer(struct th_server *s, const struct th_server *a, int n,
                     const char *const *extra)
{
    char tag[16];
    snprintf(tag, sizeof tag, ".node%d", n);
    if (th_backend_pgs3()) {
        /* the store is outside the data directory: a node has a directory of its own */
        char dir[256];
        const char *tmp = getenv("TMPDIR");
        snprintf(dir, sizeof dir, "%s/idmatd-node-XXXXXX", tmp ? tmp : "/tmp");
        if (mkdtemp(dir) == NULL)
            fail_msg("mkdtemp: %s", strerror(errno));
        thb_share(dir, a->data_dir);
        start_tagged(s, dir, tag, extra);
        s->own_dir = true; /* its directory is removed; the store stays a's */
    } else {
        start_tagged(s, a->data_dir, tag, extra);
    }
    s->peer = true;
    /* the store's admin token, whoever wrote the file */
    if (s->token[0] == '\0')
        snprintf(s->token, sizeof s->token, "%s", a->token);
}

void
th_server_expect_exit(struct th_server *s, int status)
{
    struct tracked *t = tracked_of(s->pid);
    if (t != NULL)
        t->expect_status = status;
}

int
th_server_wait(struct th_server *s, int timeout_ms)
{
    if (s->pid <= 0)
        return -1;
    int status = wait_exit(s->pid, timeout_ms);
    if (status == -1)
        return -1;
    judge_exit(s->pid, status == -2 ? -1 : status);
    s->pid = 0;
    return status == -2 ? -1 : status;
}

int
th_server_stop(struct th_server *s)
{
    if (s->pid <= 0)
        return -1;
    kill(s->pid, SIGTERM);
    int status = th_server_wait(s, 30000 * slowdown());
    if (s->pid <= 0)
        return status;
    kill(s->pid, SIGKILL);
    th_server_wait(s, 30000 * slowdown());
    fail_msg("idmatd did not stop within %d s of SIGTERM", 30 * slowdown());
    return -1;
}

int
th_server_kill(struct th_server *s)
{
    if (s->pid <= 0)
        return -1;
    th_server_expect_exit(s, 128 + SIGKILL);
    kill(s->pid, SIGKILL);
    return th_server_wait(s, 30000 * slowdown());
}

/* Runs `idmatd ARGS...` to completion with its stdout on out_fd and its stderr on err_fd;
 * returns the exit status (or 128+signal). */
static int
run_idmatd(const char *const *args, int out_fd, int err_fd)
{
    pid_t pid = spawn(NULL, args, NULL, out_fd, err_fd);
    int status = 0;
    waitpid(pid, &status, 0);
    return status_of(status);
}

int
th_run(const char *const *args, char **out)
{
    char path[] = "/tmp/idmatd-run-XXXXXX";
    int fd = mkstemp(path);
    if (fd < 0)
        fail_msg("mkstemp: %s", strerror(errno));
    int rc = run_idmatd(args, fd, fd);
    if (out != NULL) {
        off_t len = lseek(fd, 0, SEEK_END);
        *out = calloc(1, (size_t)len + 1);
        if (pread(fd, *out, (size_t)len, 0) != len)
            fail_msg("cannot read the output of idmatd");
    }
    close(fd);
    unlink(path);
    return rc;
}

/* Reads all of fd into a malloc'd, NUL-terminated string. */
static char *
read_all(int fd)
{
    size_t len = 0, cap = 4096;
    char *buf = malloc(cap);
    if (buf == NULL)
        fail_msg("out of memory");
    for (;;) {
        if (len + 1 == cap) {
            char *grown = realloc(buf, cap *= 2);
            if (grown == NULL)
                fail_msg("out of memory");
            buf = grown;
        }
        ssize_t n = read(fd, buf + len, cap - len - 1);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0)
            break;
        len += (size_t)n;
    }
    buf[len] = '\0';
    return buf;
}

int
th_run_split(const char *const *args, char **out, char **err)
{
    /* Files, not pipes: a child that fills one pipe while the parent reads the other would
     * block for good. */
    char opath[] = "/tmp/idmatd-out-XXXXXX", epath[] = "/tmp/idmatd-err-XXXXXX";
    int ofd = mkstemp(opath), efd = mkstemp(epath);
    if (ofd < 0 || efd < 0)
        fail_msg("mkstemp: %s", strerror(errno));
    unlink(opath);
    unlink(epath);
    int rc = run_idmatd(args, ofd, efd);
    lseek(ofd, 0, SEEK_SET);
    lseek(efd, 0, SEEK_SET);
    if (out != NULL)
        *out = read_all(ofd);
    if (err != NULL)
        *err = read_all(efd);
    close(ofd);
    close(efd);
    return rc;
}

static int
remove_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    return remove(path);
}

void
th_server_cleanup(struct th_server *s)
{
    if (s->pid > 0)
        th_server_stop(s);
    if (s->own_dir) {
        nftw(s->data_dir, remove_entry, 16, FTW_DEPTH | FTW_PHYS);
        unlink(s->log_path);
        /* a daemon still running on its store (a restart under another struct, another node)
         * keeps the database until the exit */
        bool in_use = false;
        for (size_t i = 0; i < TRACKED_MAX; i++)
            in_use =
                in_use || (tracked[i].pid > 0 && thb_same_store(tracked[i].data_dir, s->data_dir));
        if (!in_use)
            thb_forget(s->data_dir);
    } else if (s->peer) {
        unlink(s->log_path);
    }
}

int
th_group_start(void **state, struct th_server *s, const char *const *extra)
{
    *state = s; /* first: the teardown cleans up after a start that fails half-way */
    th_server_start(s, NULL, extra);
    return 0;
}

int
th_group_stop(void **state)
{
    struct th_server *s = *state;
    if (s == NULL)
        return -1;
    int rc = th_server_stop(s);
    th_server_cleanup(s);
    return rc == 0 ? 0 : -1;
}

/* The group teardown of the running th_run_group(), and whether it failed: cmocka 1.1 prints
 * "[  FAILED  ] GROUP TEARDOWN" but leaves it out of its result. */
static int (*group_teardown)(void **state);
static bool group_teardown_failed;

static int
judged_teardown(void **state)
{
    int rc = group_teardown != NULL ? group_teardown(state) : 0;
    if (rc != 0)
        group_teardown_failed = true;
    return rc;
}

int
th_run_group(const char *name, const struct CMUnitTest *tests, size_t n, int (*setup)(void **state),
             int (*teardown)(void **state))
{
    group_teardown = teardown;
    group_teardown_failed = false;
    thb_in_group(true);
    int failed = _cmocka_run_group_tests(name, tests, n, setup, judged_teardown);
    thb_in_group(false);
    group_teardown = NULL;
    if (group_teardown_failed) {
        fprintf(stderr, "harness: the teardown of group %s failed\n", name);
        failed++;
    }
    if (unreported > 0) {
        fprintf(stderr, "harness: %d idmatd failure(s) in group %s (see above)\n", unreported,
                name);
        failed += unreported;
        unreported = 0;
    }
    return failed;
}

int
th_connect(const struct th_server *s)
{
    return th_connect_from(s, NULL);
}

int
th_connect_from(const struct th_server *s, const char *src)
{
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0)
        return -1;
    struct sockaddr_in from = {.sin_family = AF_INET};
    if (src != NULL && (inet_pton(AF_INET, src, &from.sin_addr) != 1 ||
                        bind(fd, (struct sockaddr *)&from, sizeof from) != 0)) {
        close(fd);
        return -1;
    }
    struct sockaddr_in sin = {.sin_family = AF_INET, .sin_port = htons((uint16_t)s->port)};
    sin.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd, (struct sockaddr *)&sin, sizeof sin) != 0) {
        close(fd);
        return -1;
    }
    return fd;
}

bool
th_closed_by_server(int fd)
{
    struct pollfd p = {.fd = fd, .events = POLLIN};
    if (poll(&p, 1, 0) <= 0)
        return false;
    char c;
    return recv(fd, &c, 1, MSG_DONTWAIT) <= 0;
}

char *
th_raw_exchange(const struct th_server *s, const char *raw, size_t len, int timeout_ms,
                bool *closed)
{
    int fd = th_connect(s);
    assert_true(fd >= 0);
    size_t off = 0;
    while (off < len) {
        ssize_t n = send(fd, raw + off, len - off, MSG_NOSIGNAL);
        if (n <= 0)
            break; /* the server may answer and close before it has all of it */
        off += (size_t)n;
    }
    size_t cap = 65536, used = 0;
    char *out = malloc(cap + 1);
    assert_non_null(out);
    *closed = false;
    for (;;) {
        struct pollfd p = {.fd = fd, .events = POLLIN};
        if (poll(&p, 1, timeout_ms) <= 0)
            break;
        ssize_t n = recv(fd, out + used, cap - used, 0);
        if (n <= 0) {
            *closed = true;
            break;
        }
        used += (size_t)n;
        if (used == cap) {
            cap *= 2;
            out = realloc(out, cap + 1);
            assert_non_null(out);
        }
    }
    out[used] = '\0';
    close(fd);
    return out;
}

void
th_raw_response(const char *answer, struct th_response *out)
{
    memset(out, 0, sizeof *out);
    const char *end = strstr(answer, "\r\n\r\n"), *eol = strstr(answer, "\r\n");
    if (strncmp(answer, "HTTP/1.", 7) != 0 || strlen(answer) < 12 || end == NULL)
        fail_msg("no HTTP answer: %.200s", answer);
    out->status = strtol(answer + 9, NULL, 10);
    out->headers = strndup(eol + 2, (size_t)(end + 2 - (eol + 2)));
    out->body = strdup(end + 4);
    if (out->headers == NULL || out->body == NULL)
        fail_msg("out of memory");
    out->body_len = strlen(out->body);
}

static bool
log_has(const char *path, const char *needle, const char *also)
{
    FILE *f = fopen(path, "r");
    if (f == NULL)
        return false;
    char line[4096];
    bool found = false;
    while (!found && fgets(line, sizeof line, f) != NULL)
        found = strstr(line, needle) != NULL && (also == NULL || strstr(line, also) != NULL);
    fclose(f);
    return found;
}

bool
th_log_wait(const struct th_server *s, const char *needle, const char *also, int timeout_ms)
{
    for (int waited = 0;; waited += 10) {
        if (log_has(s->log_path, needle, also))
            return true;
        if (waited >= timeout_ms)
            return false;
        sleep_ms(10);
    }
}

void
th_dump_log(const struct th_server *s)
{
    FILE *f = fopen(s->log_path, "r");
    if (f == NULL)
        return;
    char line[2048];
    fprintf(stderr, "---- idmatd log (%s) ----\n", s->log_path);
    while (fgets(line, sizeof line, f) != NULL)
        fputs(line, stderr);
    fprintf(stderr, "---- end of log ----\n");
    fclose(f);
}

struct buffer {
    char *data;
    size_t len, cap;
};

static size_t
collect(char *ptr, size_t size, size_t nmemb, void *userdata)
{
    struct buffer *b = userdata;
    size_t n = size * nmemb;
    if (b->len + n + 1 > b->cap) {
        /* doubled, not grown by each piece: a body of many megabytes is copied a few times,
         * not once per piece (which under ASan made a 30 MB download take a minute) */
        size_t cap = b->cap ? b->cap : 4096;
        while (cap < b->len + n + 1)
            cap *= 2;
        char *grown = realloc(b->data, cap);
        if (grown == NULL)
            return 0;
        b->data = grown;
        b->cap = cap;
    }
    memcpy(b->data + b->len, ptr, n);
    b->len += n;
    b->data[b->len] = '\0';
    return n;
}

/* Keeps only the header block of the last response (after a 100 Continue, say). */
static size_t
collect_headers(char *ptr, size_t size, size_t nmemb, void *userdata)
{
    struct buffer *b = userdata;
    size_t n = size * nmemb;
    if (n >= 5 && strncmp(ptr, "HTTP/", 5) == 0)
        b->len = 0;
    return collect(ptr, size, nmemb, userdata);
}

/* Contract recording: when $IDMAT_CONTRACT_LOG names a directory, every exchange of
 * th_request_url() is appended to <dir>/<program>.<pid>.jsonl as one JSON line, for
 * tests/tools/check-contract.mjs to validate against openapi.yaml. Bodies are base64 (they may
 * hold any byte); image bodies are left out, their length kept. One write() per line under a
 * mutex, so lines of concurrent requests never interleave. */
static pthread_mutex_t record_lock = PTHREAD_MUTEX_INITIALIZER;

static char *
base64(const char *data, size_t len)
{
    static const char tab[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    char *out = malloc(4 * ((len + 2) / 3) + 1), *o = out;
    if (out == NULL)
        fail_msg("out of memory");
    const unsigned char *in = (const unsigned char *)data;
    for (size_t i = 0; i < len; i += 3) {
        unsigned v = (unsigned)in[i] << 16 | (i + 1 < len ? (unsigned)in[i + 1] << 8 : 0) |
                     (i + 2 < len ? in[i + 2] : 0);
        *o++ = tab[v >> 18 & 63];
        *o++ = tab[v >> 12 & 63];
        *o++ = i + 1 < len ? tab[v >> 6 & 63] : '=';
        *o++ = i + 2 < len ? tab[v & 63] : '=';
    }
    *o = '\0';
    return out;
}

static void
record_exchange(const char *url, const char *method, const char *const *headers, bool with_token,
                const char *body, size_t body_len, const struct th_response *r)
{
    const char *dir = getenv("IDMAT_CONTRACT_LOG");
    if (dir == NULL || dir[0] == '\0' || r->status == 0)
        return;
    const char *path = strstr(url, "://");
    path = path ? strchr(path + 3, '/') : NULL;
    cJSON *line = cJSON_CreateObject();
    cJSON_AddStringToObject(line, "program", program_invocation_short_name);
    cJSON_AddStringToObject(line, "method", method);
    cJSON_AddStringToObject(line, "path", path ? path : "/");
    cJSON *req = cJSON_AddArrayToObject(line, "request_headers");
    for (size_t i = 0; headers != NULL && headers[i] != NULL; i++)
        cJSON_AddItemToArray(req, cJSON_CreateString(strncasecmp(headers[i], "Authorization:", 14)
                                                         ? headers[i]
                                                         : "Authorization: (not recorded)"));
    cJSON_AddBoolToObject(line, "token", with_token);
    cJSON_AddNumberToObject(line, "request_body_len", (double)(body ? body_len : 0));
    cJSON_AddNumberToObject(line, "status", (double)r->status);
    cJSON_AddStringToObject(line, "headers", r->headers);
    char ct[256];
    bool image =
        th_header(r, "Content-Type", ct, sizeof ct) != NULL && strncmp(ct, "image/", 6) == 0;
    cJSON_AddNumberToObject(line, "body_len", (double)r->body_len);
    if (!image) {
        char *b64 = base64(r->body, r->body_len);
        cJSON_AddStringToObject(line, "body_base64", b64);
        free(b64);
    }
    char *text = cJSON_PrintUnformatted(line);
    cJSON_Delete(line);
    if (text == NULL)
        fail_msg("out of memory");
    char file[PATH_MAX];
    snprintf(file, sizeof file, "%s/%s.%ld.jsonl", dir, program_invocation_short_name,
             (long)getpid());
    size_t len = strlen(text);
    text[len] = '\n'; /* replaces the NUL: written with its length below */
    pthread_mutex_lock(&record_lock);
    int fd = open(file, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    bool ok = fd >= 0 && write(fd, text, len + 1) == (ssize_t)(len + 1);
    if (fd >= 0)
        close(fd);
    pthread_mutex_unlock(&record_lock);
    free(text);
    if (!ok)
        fail_msg("cannot append to the contract log %s: %s", file, strerror(errno));
}

int
th_request(const struct th_server *s, const char *method, const char *path,
           const char *const *headers, const char *body, size_t body_len, struct th_response *out)
{
    return th_request_as(s, s->token[0] ? s->token : NULL, method, path, headers, body, body_len,
                         out);
}

int
th_json_request(const struct th_server *s, const char *method, const char *path, const char *json,
                struct th_response *out)
{
    const char *hdrs[] = {"Content-Type: application/json", NULL};
    return th_request(s, method, path, hdrs, json, json ? strlen(json) : 0, out);
}

int
th_request_as(const struct th_server *s, const char *token, const char *method, const char *path,
              const char *const *headers, const char *body, size_t body_len,
              struct th_response *out)
{
    size_t size = strlen(path) + 32; /* any length: a test may send a target of any size */
    char *url = malloc(size);
    if (url == NULL)
        fail_msg("out of memory");
    snprintf(url, size, "http://127.0.0.1:%d%s", s->port, path);
    int rc = th_request_url(url, token, NULL, method, headers, body, body_len, out);
    free(url);
    return rc;
}

/* th_keep_alive(): this thread's handle, kept with its connections between requests. */
static _Thread_local CURL *kept;
static _Thread_local bool keep;

void
th_keep_alive(bool on)
{
    keep = on;
    if (!on && kept != NULL) {
        curl_easy_cleanup(kept);
        kept = NULL;
    }
}

int
th_request_url(const char *url, const char *token, const char *cainfo, const char *method,
               const char *const *headers, const char *body, size_t body_len,
               struct th_response *out)
{
    memset(out, 0, sizeof *out);
    CURL *c = keep && kept != NULL ? kept : curl_easy_init();
    if (c == NULL)
        fail_msg("curl_easy_init failed");
    if (keep && kept == c)
        curl_easy_reset(c); /* the options go, the connection stays */
    else if (keep)
        kept = c;
    struct buffer hb = {0}, bb = {0};
    struct curl_slist *hl = NULL;
    for (size_t i = 0; headers != NULL && headers[i] != NULL; i++)
        hl = curl_slist_append(hl, headers[i]);
    hl = curl_slist_append(hl, "Expect:");
    if (token != NULL) {
        char auth[200];
        snprintf(auth, sizeof auth, "Authorization: Bearer %s", token);
        hl = curl_slist_append(hl, auth);
    }
    curl_easy_setopt(c, CURLOPT_URL, url);
    curl_easy_setopt(c, CURLOPT_CUSTOMREQUEST, method);
    if (strcmp(method, "HEAD") == 0)
        curl_easy_setopt(c, CURLOPT_NOBODY, 1L);
    if (body != NULL) {
        curl_easy_setopt(c, CURLOPT_POSTFIELDS, body);
        curl_easy_setopt(c, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)body_len);
    }
    curl_easy_setopt(c, CURLOPT_HTTPHEADER, hl);
    curl_easy_setopt(c, CURLOPT_WRITEFUNCTION, collect);
    curl_easy_setopt(c, CURLOPT_WRITEDATA, &bb);
    curl_easy_setopt(c, CURLOPT_HEADERFUNCTION, collect_headers);
    curl_easy_setopt(c, CURLOPT_HEADERDATA, &hb);
    curl_easy_setopt(c, CURLOPT_TIMEOUT, 60L * slowdown());
    curl_easy_setopt(c, CURLOPT_NOSIGNAL, 1L);
    if (cainfo != NULL)
        curl_easy_setopt(c, CURLOPT_CAINFO, cainfo);
    CURLcode rc = curl_easy_perform(c);
    if (rc == CURLE_OK)
        curl_easy_getinfo(c, CURLINFO_RESPONSE_CODE, &out->status);
    curl_slist_free_all(hl);
    if (!keep)
        curl_easy_cleanup(c);
    out->headers = hb.data ? hb.data : strdup("");
    out->body = bb.data ? bb.data : strdup("");
    out->body_len = bb.len;
    if (rc == CURLE_OK)
        record_exchange(url, method, headers, token != NULL, body, body_len, out);
    return rc == CURLE_OK ? 0 : -1;
}

const char *
th_header(const struct th_response *r, const char *name, char *buf, size_t n)
{
    size_t nl = strlen(name);
    for (const char *line = r->headers; line && *line;) {
        const char *eol = strstr(line, "\r\n");
        size_t len = eol ? (size_t)(eol - line) : strlen(line);
        if (len > nl && line[nl] == ':' && strncasecmp(line, name, nl) == 0) {
            const char *v = line + nl + 1;
            while (*v == ' ')
                v++;
            size_t vl = len - (size_t)(v - line);
            snprintf(buf, n, "%.*s", (int)vl, v);
            return buf;
        }
        line = eol ? eol + 2 : NULL;
    }
    return NULL;
}

cJSON *
th_json(const struct th_response *r)
{
    cJSON *doc = cJSON_Parse(r->body);
    if (doc == NULL)
        fail_msg("response body is not JSON: %.300s", r->body);
    return doc;
}

void
th_response_free(struct th_response *r)
{
    free(r->headers);
    free(r->body);
    memset(r, 0, sizeof *r);
}

void
th_assert_problem(const struct th_response *r, long status, const char *rule, const char *location,
                  const char *where)
{
    char ct[128];
    if (r->status != status)
        fail_msg("status %ld, want %ld; body: %.500s", r->status, status, r->body);
    if (th_header(r, "Content-Type", ct, sizeof ct) == NULL ||
        strcmp(ct, "application/problem+json") != 0)
        fail_msg("Content-Type is %s, want application/problem+json",
                 th_header(r, "Content-Type", ct, sizeof ct) ? ct : "(none)");
    cJSON *doc = th_json(r);
    cJSON *st = cJSON_GetObjectItemCaseSensitive(doc, "status");
    if (!cJSON_IsNumber(st) || st->valuedouble != (double)status)
        fail_msg("problem status member is not %ld: %.300s", status, r->body);
    if (!cJSON_IsString(cJSON_GetObjectItemCaseSensitive(doc, "type")) ||
        !cJSON_IsString(cJSON_GetObjectItemCaseSensitive(doc, "title")))
        fail_msg("problem lacks type or title: %.300s", r->body);
    if (rule != NULL) {
        bool found = false;
        const cJSON *e;
        cJSON_ArrayForEach(e, cJSON_GetObjectItemCaseSensitive(doc, "errors"))
        {
            const cJSON *ru = cJSON_GetObjectItemCaseSensitive(e, "rule");
            if (!cJSON_IsString(ru) || strcmp(ru->valuestring, rule) != 0)
                continue;
            if (location != NULL) {
                const cJSON *w = cJSON_GetObjectItemCaseSensitive(e, location);
                if (!cJSON_IsString(w) || (where != NULL && strcmp(w->valuestring, where) != 0))
                    continue;
            }
            found = true;
        }
        if (!found)
            fail_msg("no error with rule %s%s%s%s%s in: %.800s", rule, location ? " and " : "",
                     location ? location : "", location ? " = " : "", where ? where : "", r->body);
    }
    cJSON_Delete(doc);
}

long
th_proc_kb(pid_t pid, const char *field)
{
    char path[64], line[256];
    snprintf(path, sizeof path, "/proc/%d/status", (int)pid);
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    long kb = -1;
    size_t n = strlen(field);
    while (fgets(line, sizeof line, f) != NULL)
        if (strncmp(line, field, n) == 0 && line[n] == ':')
            kb = strtol(line + n + 1, NULL, 10);
    fclose(f);
    if (kb < 0)
        fail_msg("no %s in %s", field, path);
    return kb;
}

long long
th_metric(const struct th_server *s, const char *name)
{
    struct th_response r;
    assert_int_equal(th_request(s, "GET", "/metrics", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    long long v = -1;
    size_t n = strlen(name);
    for (const char *p = r.body; p && *p; p = strchr(p, '\n') ? strchr(p, '\n') + 1 : NULL)
        if (strncmp(p, name, n) == 0 && p[n] == ' ')
            v = strtoll(p + n + 1, NULL, 10);
    th_response_free(&r);
    return v;
}
