/*
 * harness: what the HTTP tests share. Starts the real idmatd binary (path in $IDMATD_BIN) as
 * `idmatd serve --port 0 --port-file ... --data-dir ...` on a temporary data directory, waits
 * until it listens, and talks to it with libcurl. Not thread-safe: one test thread per process,
 * except th_request(), which may run from several threads at once.
 *
 * With $IDMAT_CONTRACT_LOG set to a directory, every exchange of th_request*() is appended to
 * <dir>/<program>.<pid>.jsonl for the contract check (tests/tools/check-contract.mjs); ctest
 * sets it for every HTTP test. Raw connections (th_connect) are not recorded.
 *
 * Every daemon th_server_start() starts is tracked until the harness reaps it (th_server_stop,
 * th_server_kill, th_server_wait, th_server_cleanup, or at exit for one a test left running).
 * It then judges it: an exit status other than the expected one (0, unless the test declared
 * another with th_server_expect_exit(); th_server_kill() expects SIGKILL's 137), or a sanitizer
 * report in its log (lines "ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "SUMMARY: ...
 * Sanitizer", ": runtime error: " of UBSan), is a failure, printed at once with the report. A
 * failure makes the test program exit non-zero even when every test passed: run the groups with
 * th_run_group_tests(), which adds them (and a failed group teardown, which cmocka 1.1 leaves
 * out of its result) to the count it returns, and an atexit handler exits 1 for any failure
 * judged after the last group. A daemon reaped by the test itself (waitpid) is a failure too:
 * its exit was not checked. Runs of th_run()/th_run_split() are not judged: the test asserts
 * their exit status (a sanitizer report makes it non-zero).
 *
 * With $IDMAT_DAEMON_WRAPPER set ("valgrind --leak-check=full --error-exitcode=99 ..."), every
 * daemon th_server_start() starts runs under that command (split at white space), and the
 * harness waits ten times longer for it; the wrapper's exit status is judged as the daemon's
 * (tests/valgrind.sh). th_run() is not wrapped.
 *
 * Backend mode. With $IDMAT_TEST_BACKEND=pgs3 (the _pgs3 copies of the HTTP tests, label pgs3)
 * the daemons run on PostgreSQL + S3: the harness reads the env files of the fixtures
 * ($IDMAT_PG_ENV of scripts/test-postgres.sh, $IDMAT_S3_ENV of scripts/test-s3.sh) and gives
 * every data directory a daemon is started on (`serve`, by th_server_start, th_spawn or th_run)
 * a store of its own: a fresh database on the test cluster (CREATE DATABASE) and a fresh key
 * prefix in the test bucket, passed as --database and --blobs to every idmatd the harness runs
 * on that data directory (a restart, `idmatd check --data-dir ...`, ...) unless the command
 * names its own. A command on a data directory no daemon ran on gets no store flags. The S3
 * credentials are in the environment every idmatd inherits; the data directory stays, for the
 * temporary files and the local cache. The database is dropped when th_server_cleanup()
 * removes a data directory the harness made, and every other one at exit. A test or program
 * that cannot apply there calls th_require_local_store(why). $IDMAT_TEST_BACKEND=pg (for a
 * run by hand, with $IDMAT_PG_ENV) does the same with the database only: no --blobs.
 */
#ifndef TESTS_HARNESS_H
#define TESTS_HARNESS_H

#include <cjson/cJSON.h>
#include <stdbool.h>
#include <stddef.h>
#include <sys/types.h>

struct th_server {
    pid_t pid;
    int port;
    char data_dir[256]; /* removed by th_server_cleanup() when the harness made it */
    char log_path[300]; /* the server's stderr */
    bool own_dir;
    bool peer;       /* started by th_server_start_peer(): its log is removed, not the data dir (in
                        backend mode, its own data dir is; the store stays a's) */
    char token[128]; /* the admin token the server wrote to <data-dir>/admin.token, if any:
                        th_request() sends it */
};

/* Starts idmatd. data_dir NULL makes a fresh temporary one. extra is a NULL-terminated list of
 * further arguments (may be NULL). Fails the test (cmocka) when the server does not come up. */
void th_server_start(struct th_server *s, const char *data_dir, const char *const *extra);

/* Starts another node of a's store, as th_server_start() does: a second `idmatd serve` that
 * serves the same data (n, from 1, tells its port file and log apart). With SQLite and local
 * blobs (the default) it runs on a's data directory; a mode that keeps the store outside the
 * data directory (--database, --blobs) gives it a data directory of its own and a's store. It
 * uses a's admin token. th_server_cleanup() of it leaves the store to a's. */
void th_server_start_peer(struct th_server *s, const struct th_server *a, int n,
                          const char *const *extra);

/* True when the daemons run under $IDMAT_DAEMON_WRAPPER: their peak RSS is then the wrapper's
 * (valgrind's shadow memory), no measure of idmatd's. */
bool th_wrapped(void);

/* Sends SIGTERM and waits; returns the exit status (or 128+signal), which is judged (above). */
int th_server_stop(struct th_server *s);

/* Sends SIGKILL and waits, for a test of a crash; returns the status, 137 when the kill ended it
 * (one that had died otherwise before is still a failure). */
int th_server_kill(struct th_server *s);

/* Waits up to timeout_ms for the server to exit by itself (after a signal the test sent, say),
 * without sending anything; returns its status, judged, or -1 while it is still running. */
int th_server_wait(struct th_server *s, int timeout_ms);

/* Declares that the running server s is to exit with status (e.g. 3), not 0: that status is
 * then no failure, any other is. */
void th_server_expect_exit(struct th_server *s, int status);

/* Runs `idmatd ARGS...` to completion; returns the exit status; the output (stdout and stderr
 * together) goes into out (malloc'd, caller frees) when out is not NULL. */
int th_run(const char *const *args, char **out);

/* th_run with stdout and stderr apart: each (malloc'd, caller frees) goes to out and err when
 * not NULL. */
int th_run_split(const char *const *args, char **out, char **err);

/* Starts `idmatd ARGS...` (with the store flags of backend mode) and returns at once: its pid,
 * for a test that waits for it itself (it is not tracked or judged). env, when not NULL, is a
 * NULL-terminated list of "NAME=value" set in the child only (the strings must outlive the
 * call); stdout goes to out_fd and stderr to err_fd, each -1 for this process's. Every idmatd a
 * test runs goes through here or the functions above. */
pid_t th_spawn(const char *const *args, const char *const *env, int out_fd, int err_fd);

/* True in backend mode (above): the daemons run on PostgreSQL (+ S3). */
bool th_backend_pgs3(void);

/* For what needs the local store (SQLite in the data directory, blob files on its disk): in
 * backend mode prints why it cannot apply there and skips, the test (cmocka's skip) when called
 * from a test of th_run_group_tests(), else the whole program (exit 77, which ctest counts as
 * skipped); does nothing otherwise. */
void th_require_local_store(const char *why);

/* Runs SQL on the store of data_dir, for a test that changes it behind a stopped daemon's back
 * (an expiry moved into the past, say): sqlite_sql on <data_dir>/idmat.db, or in backend mode
 * pg_sql on its database (the same schema, in PostgreSQL's dialect). Returns the rows it
 * returned (of a SELECT, or of one statement with RETURNING); fails the test on an error. */
int th_store_exec(const char *data_dir, const char *sqlite_sql, const char *pg_sql);

/* Copies the data directory from, whose daemon is stopped, into to (an empty directory): its
 * files, and in backend mode its store: a copy of its database (CREATE DATABASE ... TEMPLATE)
 * sharing its key prefix, since objects are named by their content and never changed (and the
 * harness deletes none). Fails the test when it cannot. */
void th_store_copy(const char *from, const char *to);

/* In backend mode writes the whole database of the store of data_dir to path as SQL (pg_dump),
 * for a test that looks at everything the store keeps at rest; returns true. Outside it does
 * nothing and returns false: <data_dir>/idmat.db is the database. */
bool th_store_dump(const char *data_dir, const char *path);

/* The --database of the store of data_dir in backend mode (for a test that reads the database
 * itself); NULL when it has none or outside backend mode. */
const char *th_store_database(const char *data_dir);

/* Removes the data directory if the harness made it. */
void th_server_cleanup(struct th_server *s);

/* cmocka group fixtures for a test file whose tests share one server:
 *     static int start(void **state) { return th_group_start(state, &server, NULL); }
 *     ... cmocka_run_group_tests(tests, start, th_group_stop);
 * th_group_start() makes s the group's state and starts it as th_server_start(s, NULL, extra)
 * does; returns 0. th_group_stop() stops the group's server and cleans up after it
 * (th_server_stop, th_server_cleanup); returns 0 when it stopped with status 0, else -1. */
int th_group_start(void **state, struct th_server *s, const char *const *extra);
int th_group_stop(void **state);

/* cmocka_run_group_tests() that also fails on what cmocka leaves out: a failed group teardown
 * and the daemon failures judged while the group ran (see above). Returns their count with the
 * failed tests; main returns it. */
struct CMUnitTest;
int th_run_group(const char *name, const struct CMUnitTest *tests, size_t n,
                 int (*setup)(void **state), int (*teardown)(void **state));
#define th_run_group_tests_name(name, tests, setup, teardown)                                      \
    th_run_group(name, tests, sizeof(tests) / sizeof((tests)[0]), setup, teardown)
#define th_run_group_tests(tests, setup, teardown)                                                 \
    th_run_group_tests_name(#tests, tests, setup, teardown)

/* A raw TCP connection to the server (127.0.0.1, s->port), for requests that libcurl cannot
 * send (half a request, say); the caller closes it. -1 when it cannot be made. */
int th_connect(const struct th_server *s);

/* th_connect from the loopback address src ("127.0.0.2", ...; NULL: the default), so that a
 * test can be several clients for --max-connections-per-ip. */
int th_connect_from(const struct th_server *s, const char *src);

/* True when the server has closed fd (a read sees the end, or the connection was reset); does
 * not wait. */
bool th_closed_by_server(int fd);

/* Sends raw on a fresh connection (th_connect) and reads the answer until the server closes
 * the connection (*closed true) or timeout_ms passes without data; returns the bytes read
 * (malloc'd, NUL-terminated; the caller frees). Not recorded for the contract check. */
char *th_raw_exchange(const struct th_server *s, const char *raw, size_t len, int timeout_ms,
                      bool *closed);

/* A raw answer (th_raw_exchange) as a struct th_response: status, header block, body up to
 * its first NUL. Fails the test when answer is no HTTP response. Free with th_response_free. */
struct th_response;
void th_raw_response(const char *answer, struct th_response *out);

/* True when a line of the server's log contains needle (and also, when not NULL, also);
 * waits up to timeout_ms for it, since the access line is written after the answer. */
bool th_log_wait(const struct th_server *s, const char *needle, const char *also, int timeout_ms);

/* The value of the line "name value" of the server's GET /metrics (as its admin); -1 when no
 * such line is there. Fails the test when /metrics does not answer 200. */
long long th_metric(const struct th_server *s, const char *name);

/* A field of /proc/<pid>/status in kB ("VmHWM": the peak resident set, "VmRSS"); fails the
 * test when the process or the field is not there. */
long th_proc_kb(pid_t pid, const char *field);

/* Appends the server's log to the test output, for a failing test. */
void th_dump_log(const struct th_server *s);

struct th_response {
    long status;
    char *headers; /* the raw header block of the final response */
    char *body;    /* NUL-terminated */
    size_t body_len;
};

/* One request, as the server's admin (s->token) when there is one. headers is a
 * NULL-terminated list of "Name: value" strings (may be NULL); body may be NULL. Returns 0,
 * or -1 when no HTTP answer came (connection refused, reset). */
int th_request(const struct th_server *s, const char *method, const char *path,
               const char *const *headers, const char *body, size_t body_len,
               struct th_response *out);

/* th_request with the bearer token given (NULL: anonymous, no Authorization header). */
int th_request_as(const struct th_server *s, const char *token, const char *method,
                  const char *path, const char *const *headers, const char *body, size_t body_len,
                  struct th_response *out);

/* From now on this thread's requests (th_request*) reuse one connection, kept alive between
 * them, as a client with a connection of its own does; th_keep_alive(false) closes it and goes
 * back to a connection per request (the default). */
void th_keep_alive(bool on);

/* th_request_as against an absolute URL, http:// or https://. cainfo, when not NULL, is the PEM
 * file of the certificates to trust (a self-signed server certificate, say); peer and host
 * name are verified as libcurl does by default. */
int th_request_url(const char *url, const char *token, const char *cainfo, const char *method,
                   const char *const *headers, const char *body, size_t body_len,
                   struct th_response *out);

/* th_request with a NUL-terminated JSON body and Content-Type: application/json. */
int th_json_request(const struct th_server *s, const char *method, const char *path,
                    const char *json, struct th_response *out);

/* The value of response header name (case-insensitive) copied into buf; NULL when absent. */
const char *th_header(const struct th_response *r, const char *name, char *buf, size_t n);

/* The body parsed as JSON; fails the test when it is not JSON. Caller frees with cJSON_Delete. */
cJSON *th_json(const struct th_response *r);

void th_response_free(struct th_response *r);

/* Asserts that r is an RFC 9457 problem with this status whose errors[] name rule (and, when
 * location is not NULL, carry a member location == where, e.g. "pointer" = "/Shininess"; any
 * string member location when where is NULL). */
void th_assert_problem(const struct th_response *r, long status, const char *rule,
                       const char *location, const char *where);

#endif
