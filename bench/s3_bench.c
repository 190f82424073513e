/*
 * s3_bench: PUT and GET throughput of the S3 client (db/db_s3.h) against an S3 server, next to
 * the curl command line with --aws-sigv4 (what a user would pick), in the same run, on the same
 * objects. Every object read back is checked by SHA-256 (ours) or by size (curl's), so a run
 * that prints figures also stored and read the bytes correctly.
 *
 *   eval "$(scripts/test-s3.sh start /tmp/rgw)"; build/bench/s3_bench [--reps-1m N] [--reps-64m N]
 *
 * The server and credentials come from the environment test-s3.sh prints (IDMATD_BLOBS,
 * IDMATD_S3_ENDPOINT, IDMATD_S3_REGION, IDMATD_S3_BUCKET, IDMATD_S3_ACCESS_KEY,
 * IDMATD_S3_SECRET_KEY). bench/s3_bench.sh does all of it, with the gateway's start-up time and
 * memory.
 */
#include <fcntl.h>
#include <inttypes.h>
#include <spawn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "bench_util.h"
#include "db_s3.h"
#include "db_sha256.h"
#include "noise.h"

extern char **environ;

#define EMPTY_SHA256_HEX "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"

static const char *
env_or_die(const char *name)
{
    const char *v = getenv(name);
    if (v == NULL || v[0] == '\0') {
        bench_die("%s is not set: eval \"$(scripts/test-s3.sh env DIR)\" first", name);
    }
    return v;
}

/* A file of size pseudo-random bytes at path; its hex SHA-256 in hex. */
static int
make_file(const char *path, uint64_t size, char hex[65])
{
    int fd = open(path, O_RDWR | O_CREAT | O_TRUNC, 0600);
    if (fd < 0) {
        bench_die("cannot create %s", path);
    }
    static unsigned char chunk[1 << 16];
    uint32_t x = 2463534242u;
    struct db_sha256 s;
    db_sha256_init(&s);
    for (uint64_t done = 0; done < size;) {
        size_t n = size - done < sizeof(chunk) ? (size_t)(size - done) : sizeof(chunk);
        noise_fill(&x, chunk, n);
        if (write(fd, chunk, n) != (ssize_t)n) {
            bench_die("writing %s", path);
        }
        db_sha256_update(&s, chunk, n);
        done += n;
    }
    unsigned char d[32];
    db_sha256_final(&s, d);
    db_sha256_hex(d, hex);
    return fd;
}

static int
discard_sink(void *ctx, const void *data, size_t len)
{
    *(uint64_t *)ctx += len;
    return 0;
}

static int
hash_sink(void *ctx, const void *data, size_t len)
{
    db_sha256_update(ctx, data, len);
    return 0;
}

/* Runs curl with args, its output to /dev/null; ends the run when it fails. */
static void
run_curl(char *const argv[])
{
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    pid_t pid;
    if (posix_spawnp(&pid, "curl", &fa, NULL, argv, environ) != 0) {
        bench_die("cannot run curl");
    }
    posix_spawn_file_actions_destroy(&fa);
    int st;
    if (waitpid(pid, &st, 0) < 0 || !WIFEXITED(st) || WEXITSTATUS(st) != 0) {
        bench_die("curl failed (status %d)", WIFEXITED(st) ? WEXITSTATUS(st) : -1);
    }
}

static void
report(const char *what, const char *tool, uint64_t size, int reps, double seconds)
{
    printf("%-22s %-30s %8.1f MB/s  %8.2f ms/object\n", what, tool,
           (double)size * reps / seconds / 1e6, seconds * 1e3 / reps);
}

struct bench {
    struct db_s3 *s3;
    const char *endpoint, *bucket, *sigv4, *user;
};

static void
bench_size(struct bench *b, const char *label, uint64_t size, int reps, uint64_t threshold)
{
    char path[] = "/tmp/s3_bench.XXXXXX";
    int tmp = mkstemp(path);
    if (tmp < 0) {
        bench_die("mkstemp");
    }
    close(tmp);
    char hex[65];
    int fd = make_file(path, size, hex);
    struct db_s3_error err;
    char key[128], url[1024], hashhdr[128];
    snprintf(key, sizeof(key), "bench/%s", label);
    for (char *c = key; *c != '\0'; c++) {
        *c = *c == ' ' ? '-' : *c; /* curl's URL stays valid as it is */
    }

    /* ours: PUT with the hash known (the blob store hashes as the upload arrives) */
    double t0 = bench_now();
    for (int i = 0; i < reps; i++) {
        enum db_s3_result r = db_s3_put_fd(b->s3, key, fd, size, hex, &err);
        if (r != DB_S3_OK) {
            bench_die("PUT: %s", err.message);
        }
    }
    char what[64];
    snprintf(what, sizeof(what), "PUT %s", label);
    report(what, size > threshold ? "db_s3_put_fd (multipart)" : "db_s3_put_fd (single PUT)", size,
           reps, bench_now() - t0);

    t0 = bench_now();
    for (int i = 0; i < reps; i++) {
        struct db_sha256 s;
        db_sha256_init(&s);
        if (db_s3_get(b->s3, key, 0, 0, hash_sink, &s, &err) != DB_S3_OK) {
            bench_die("GET: %s", err.message);
        }
        unsigned char d[32];
        char got[65];
        db_sha256_final(&s, d);
        db_sha256_hex(d, got);
        if (strcmp(got, hex) != 0) {
            bench_die("GET %s: other bytes than were put", key);
        }
    }
    snprintf(what, sizeof(what), "GET %s", label);
    report(what, "db_s3_get (+ SHA-256)", size, reps, bench_now() - t0);

    /* the same, discarding the bytes as curl > /dev/null does */
    t0 = bench_now();
    for (int i = 0; i < reps; i++) {
        uint64_t got = 0;
        if (db_s3_get(b->s3, key, 0, 0, discard_sink, &got, &err) != DB_S3_OK || got != size) {
            bench_die("GET %s: %s (%" PRIu64 " bytes)", key, err.message, got);
        }
    }
    report(what, "db_s3_get (discarded)", size, reps, bench_now() - t0);

    /* curl: one process per object, as a script would, with the same x-amz-content-sha256
     * (curl does not add it), so that the server checks the same hash for both. */
    snprintf(url, sizeof(url), "%s/%s/%s-curl", b->endpoint, b->bucket, key);
    snprintf(hashhdr, sizeof(hashhdr), "x-amz-content-sha256: %s", hex);
    char *put[] = {"curl",        "-sSf",
                   "--aws-sigv4", (char *)b->sigv4,
                   "--user",      (char *)b->user,
                   "-H",          hashhdr,
                   "-T",          path,
                   url,           NULL};
    t0 = bench_now();
    for (int i = 0; i < reps; i++) {
        run_curl(put);
    }
    snprintf(what, sizeof(what), "PUT %s", label);
    report(what, "curl --aws-sigv4 -T", size, reps, bench_now() - t0);

    char *get[] = {
        "curl",  "-sSf", "--aws-sigv4", (char *)b->sigv4, "--user", (char *)b->user, "-H",
        hashhdr, url,    NULL};
    t0 = bench_now();
    for (int i = 0; i < reps; i++) {
        run_curl(get);
    }
    snprintf(what, sizeof(what), "GET %s", label);
    report(what, "curl --aws-sigv4 > /dev/null", size, reps, bench_now() - t0);

    uint64_t hsize = 0;
    snprintf(url, sizeof(url), "%s-curl", key);
    if (db_s3_head(b->s3, url, &hsize, NULL, &err) != DB_S3_OK || hsize != size) {
        bench_die("curl's object: %s (size %" PRIu64 ")", err.message, hsize);
    }
    (void)db_s3_delete(b->s3, url, &err);
    (void)db_s3_delete(b->s3, key, &err);
    close(fd);
    unlink(path);
}

int
main(int argc, char **argv)
{
    bench_name = "s3_bench";
    int reps_1m = 50, reps_64m = 4;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--reps-1m") == 0 && i + 1 < argc) {
            reps_1m = atoi(argv[++i]);
        } else if (strcmp(argv[i], "--reps-64m") == 0 && i + 1 < argc) {
            reps_64m = atoi(argv[++i]);
        } else {
            bench_die("usage: s3_bench [--reps-1m N] [--reps-64m N]");
        }
    }
    curl_global_init(CURL_GLOBAL_DEFAULT);
    struct bench b;
    char sigv4[96], user[512];
    snprintf(sigv4, sizeof(sigv4), "aws:amz:%s:s3", env_or_die("IDMATD_S3_REGION"));
    snprintf(user, sizeof(user), "%s:%s", env_or_die("IDMATD_S3_ACCESS_KEY"),
             env_or_die("IDMATD_S3_SECRET_KEY"));
    b.endpoint = env_or_die("IDMATD_S3_ENDPOINT");
    b.bucket = env_or_die("IDMATD_S3_BUCKET");
    b.sigv4 = sigv4;
    b.user = user;
    struct db_s3_options o;
    db_s3_options_default(&o);
    struct db_s3_error err;
    if (db_s3_open(env_or_die("IDMATD_BLOBS"), &o, &b.s3, &err) != DB_S3_OK) {
        bench_die("%s", err.message);
    }
    printf("%-22s %-30s %13s  %17s\n", "operation", "tool", "throughput", "latency");
    bench_size(&b, "1 MB", 1000000, reps_1m, o.multipart_threshold);
    bench_size(&b, "64 MB", 64000000, reps_64m, o.multipart_threshold);
    /* The same 64 MB in one PUT (threshold raised), to show what multipart costs or gains. */
    db_s3_free(&b.s3);
    o.multipart_threshold = UINT64_MAX;
    if (db_s3_open(env_or_die("IDMATD_BLOBS"), &o, &b.s3, &err) != DB_S3_OK) {
        bench_die("%s", err.message);
    }
    bench_size(&b, "64 MB one PUT", 64000000, reps_64m, o.multipart_threshold);
    db_s3_free(&b.s3);
    curl_global_cleanup();
    return 0;
}
