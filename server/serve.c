/*
 * `idmatd serve`: configuration, data directory, database, HTTP, then wait for SIGTERM or
 * SIGINT and shut down in order: stop accepting, let requests in flight finish, stop HTTP,
 * close the database (checkpointing its WAL).
 */
#include "srv_commands.h"

#include "api_search.h"

#include "db.h"
#include "db_lease.h"
#include "db_tokens.h"
#include "derive_pool.h"
#include "api_dataset.h"
#include "work_pool.h"
#include "srv_config.h"
#include "srv_gc.h"
#include "srv_http.h"
#include "srv_log.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#ifndef IDMAT_VERSION
#define IDMAT_VERSION "0.0.0"
#endif

static const char *
env_lookup(const char *name)
{
    return getenv(name);
}

/* Creates dir and its parents as needed (mode 0750); 0 on success. */
static int
make_dirs(const char *dir)
{
    char path[4096];
    snprintf(path, sizeof path, "%s", dir);
    for (char *p = path + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = '\0';
        if (mkdir(path, 0750) != 0 && errno != EEXIST)
            return -1;
        *p = '/';
    }
    if (mkdir(path, 0750) != 0 && errno != EEXIST)
        return -1;
    struct stat sb;
    if (stat(path, &sb) != 0)
        return -1;
    if (!S_ISDIR(sb.st_mode)) {
        errno = ENOTDIR;
        return -1;
    }
    return access(path, W_OK | X_OK);
}

/* Writes text to path atomically: a new temporary file beside it (O_EXCL | O_NOFOLLOW: never
 * one that someone else made or a symlink planted there), then rename over path (which
 * replaces a symlink at path itself, never its target). A reader sees the whole text or
 * nothing. mode: of the new file. */
static int
write_file_atomically(const char *path, const char *text, mode_t mode)
{
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid());
    int fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, mode);
    if (fd < 0)
        return -1;
    size_t len = strlen(text);
    int ok = fchmod(fd, mode) == 0 && write(fd, text, len) == (ssize_t)len && fsync(fd) == 0;
    ok = close(fd) == 0 && ok;
    if (!ok || rename(tmp, path) != 0) {
        unlink(tmp);
        return -1;
    }
    return 0;
}

/* Writes the port atomically, so a reader never sees a partial number. */
static int
write_port_file(const char *file, unsigned port)
{
    char text[16];
    snprintf(text, sizeof text, "%u\n", port);
    return write_file_atomically(file, text, 0644);
}

/* On the first start (no token was ever made) creates an admin token for every project and
 * leaves it in <data-dir>/admin.token, readable by the owner only. */
static int
bootstrap_admin_token(struct db *db, const char *data_dir)
{
    int64_t count = 0;
    if (db_token_count(db, &count) != DB_OK)
        return -1;
    if (count > 0)
        return 0;
    char secret[DB_TOKEN_SECRET_MAX + 1], path[4200];
    struct db_token t;
    snprintf(path, sizeof path, "%s/admin.token", data_dir);
    if (db_token_create(db, DB_SCOPE_ADMIN, NULL, "initial admin", 0, secret, &t) != DB_OK)
        return -1;
    /* a new file of mode 0600, whatever was at the path before (an old file with a looser
     * mode, a symlink to somewhere else) */
    strcat(secret, "\n");
    int rc = write_file_atomically(path, secret, 0600);
    memset(secret, 0, sizeof secret);
    if (rc != 0) {
        int saved = errno;
        struct db_token gone;
        db_token_revoke(db, t.id, &gone); /* nobody can have it */
        errno = saved;
        return -1;
    }
    srv_log(SRV_LOG_INFO,
            "first start: created admin token %lld and wrote it to %s (mode 0600); keep it "
            "safe, make tokens for suppliers with it, then remove the file",
            (long long)t.id, path);
    return 0;
}

struct workers {
    struct api_work_pool *json;
    struct api_work_pool *uploads;
    struct api_work_pool *writes;    /* the other writing requests */
    struct api_work_pool *dataset;   /* PUT .../dataset */
    struct api_work_pool *fetch;     /* GETs whose blob comes from S3 first (--blobs s3://) */
    struct api_imports *imports;     /* ?async=1 */
    struct api_export_pool *exports; /* GET .../dataset */
    struct api_derive_pool *derive;
};

/* Before connections close: the upload, JSON and derivative workers stop, waking every request
 * they parked (the queued ones answered 503). The derivative pool goes last: an upload's
 * handler may queue derivatives (--warm). */
static void
stop_workers(void *arg)
{
    struct workers *w = arg;
    api_export_pool_free(&w->exports); /* before the derivative pool its producers wait on */
    api_imports_free(&w->imports);
    api_work_pool_free(&w->fetch);
    api_work_pool_free(&w->dataset);
    api_work_pool_free(&w->uploads);
    api_work_pool_free(&w->json);
    api_work_pool_free(&w->writes);
    api_derive_pool_free(&w->derive);
}

int
srv_cmd_serve(int argc, char **argv)
{
    struct srv_config cfg;
    char err[512];
    switch (srv_config_parse(&cfg, argc, argv, env_lookup, err, sizeof err)) {
    case SRV_CONFIG_HELP:
        srv_config_help(stdout);
        return 0;
    case SRV_CONFIG_ERROR:
        fprintf(stderr, "idmatd serve: %s\n", err);
        return 2;
    case SRV_CONFIG_OK:
        break;
    }
    srv_log_init(cfg.log_format);
    if (srv_log_access_open(cfg.access_log, err, sizeof err) != 0) {
        fprintf(stderr, "idmatd serve: %s\n", err);
        return 2;
    }

    if (make_dirs(cfg.data_dir) != 0) {
        fprintf(stderr, "idmatd serve: data directory %s is not usable: %s\n", cfg.data_dir,
                strerror(errno));
        return 2;
    }

    /* Signals are taken by sigwait() in this thread only; every thread started from here on
     * inherits the mask. */
    sigset_t stop_signals;
    sigemptyset(&stop_signals);
    sigaddset(&stop_signals, SIGTERM);
    sigaddset(&stop_signals, SIGINT);
    sigaddset(&stop_signals, SIGHUP); /* reopens --access-log FILE (after logrotate moved it) */
    pthread_sigmask(SIG_BLOCK, &stop_signals, NULL);
    signal(SIGPIPE, SIG_IGN);

    struct db_options dbo = {
        .busy_timeout_ms = (int)cfg.busy_timeout_ms,
        /* the HTTP threads and every write worker read (a look-up before the write) */
        .max_readers = (size_t)(cfg.threads * 2 + cfg.max_writes),
        .max_project_bytes = (int64_t)cfg.max_project_bytes,
        .search_facts = api_search_facts,
        .database = cfg.database,
        .blobs = cfg.blobs,
        .blob_cache_bytes = (uint64_t)cfg.blob_cache,
    };
    struct db *db = NULL;
    enum db_result dr = db_open(cfg.data_dir, &dbo, &db, err, sizeof err);
    if (dr != DB_OK) {
        fprintf(stderr, "idmatd serve: %s\n", err);
        return 2;
    }

    if (bootstrap_admin_token(db, cfg.data_dir) != 0) {
        fprintf(stderr, "idmatd serve: cannot create the initial admin token in %s: %s\n",
                cfg.data_dir, strerror(errno));
        db_close(&db);
        return 2;
    }

    unsigned char etag_key[32];
    dr = db_secret(db, "etag", etag_key);
    if (dr != DB_OK) {
        fprintf(stderr, "idmatd serve: cannot read the server's ETag key from the database: %s\n",
                db_result_name(dr));
        db_close(&db);
        return 2;
    }

    /* the leases this node holds on work shared with the other nodes of the store */
    struct db_lease_keeper *leases = db_lease_keeper_new(db, cfg.lease_ttl * 1000);
    if (leases == NULL) {
        fprintf(stderr, "idmatd serve: cannot start the lease keeper\n");
        db_close(&db);
        return 2;
    }
    struct img_limits limits = {.max_pixels = (uint64_t)cfg.max_image_pixels,
                                .max_edge = (uint32_t)cfg.max_image_edge};
    /* a job waits for another node's derivative long enough to see a dead holder's lease
     * expire, plus what a client waits for an answer */
    struct api_derive_pool *pool =
        api_derive_pool_new(db, (unsigned)cfg.derive_workers, (unsigned)cfg.derive_queue,
                            (uint64_t)cfg.derive_cache_bytes, &limits, leases,
                            (cfg.lease_ttl + cfg.connection_timeout) * 1000);
    if (pool == NULL) {
        fprintf(stderr, "idmatd serve: cannot start %ld derivative workers\n", cfg.derive_workers);
        db_lease_keeper_free(&leases);
        db_close(&db);
        return 2;
    }
    struct workers workers = {.derive = pool};
    const struct api_work_pool_opts upload_opts = {
        .workers = (unsigned)cfg.max_decodes,
        .queue = (unsigned)cfg.upload_queue,
        .wait_ms = cfg.decode_wait * 1000,
        .what = "decoding uploads",
    };
    const struct api_work_pool_opts json_opts = {
        .workers = (unsigned)cfg.max_parses,
        .queue = (unsigned)cfg.parse_queue,
        .wait_ms = -1,
        .what = "parsing large JSON bodies",
    };
    const struct api_work_pool_opts write_opts = {
        .workers = (unsigned)cfg.max_writes,
        .queue = (unsigned)cfg.write_queue,
        .wait_ms = -1,
        .what = "writing",
    };
    workers.uploads = api_work_pool_new(&upload_opts);
    workers.json = api_work_pool_new(&json_opts);
    workers.writes = api_work_pool_new(&write_opts);
    if (workers.uploads == NULL || workers.json == NULL || workers.writes == NULL) {
        fprintf(stderr, "idmatd serve: cannot start %ld upload and %ld JSON parse workers\n",
                cfg.max_decodes, cfg.max_parses);
        stop_workers(&workers);
        db_lease_keeper_free(&leases);
        db_close(&db);
        return 2;
    }
    /* one archive imported at a time (each checks its images on two threads), a few waiting */
    const struct api_work_pool_opts dataset_opts = {
        .workers = 1, .queue = 8, .wait_ms = -1, .what = "importing data sets"};
    workers.dataset = api_work_pool_new(&dataset_opts);
    workers.imports = api_imports_new(1, 8);
    workers.exports = api_export_pool_new((unsigned)cfg.max_exports);
    /* with the blobs in S3, a GET whose object is not in the local cache waits for its fetch
     * here, not on an HTTP thread: waiting on the network, so more workers than cores */
    const struct api_work_pool_opts fetch_opts = {
        .workers = 16, .queue = 1024, .wait_ms = -1, .what = "fetching blobs from S3"};
    if (cfg.blobs[0] != '\0' && (workers.fetch = api_work_pool_new(&fetch_opts)) == NULL) {
        fprintf(stderr, "idmatd serve: cannot start the S3 fetch workers\n");
        stop_workers(&workers);
        db_close(&db);
        return 2;
    }
    if (workers.dataset == NULL || workers.imports == NULL || workers.exports == NULL) {
        fprintf(stderr, "idmatd serve: cannot start the data-set import workers\n");
        stop_workers(&workers);
        db_lease_keeper_free(&leases);
        db_close(&db);
        return 2;
    }
    struct api_ctx ctx = {
        .json_pool = workers.json,
        .write_pool = workers.writes,
        .dataset_pool = workers.dataset,
        .imports = workers.imports,
        .exports = workers.exports,
        .max_archive_entries = (uint64_t)cfg.max_archive_entries,
        .max_archive_bytes = (uint64_t)cfg.max_archive_bytes,
        .max_archive_ratio = (double)cfg.max_archive_ratio,
        .max_json_nodes = (size_t)cfg.max_json_nodes,
        .max_entity_bytes = (size_t)cfg.max_entity_bytes,
        .upload_pool = workers.uploads,
        .fetch_pool = workers.fetch,
        .derive = pool,
        .jpeg_quality = (int)cfg.jpeg_quality,
        .webp_quality = (int)cfg.webp_quality,
        .png_level = (int)cfg.png_level,
        .webp_method = (int)cfg.webp_method,
        .warm = cfg.warm,
        .db = db,
        .max_json_bytes = (size_t)cfg.max_json_bytes,
        .max_json_depth = (int)cfg.max_json_depth,
        .max_upload_bytes = (uint64_t)cfg.max_upload_bytes,
        .max_image_pixels = (uint64_t)cfg.max_image_pixels,
        .max_image_edge = (uint32_t)cfg.max_image_edge,
        .icc_mode = cfg.icc_mode,
        .version = IDMAT_VERSION,
    };
    memcpy(ctx.etag_key, etag_key, sizeof etag_key);
    static struct api_server_stats server_stats;
    ctx.server_stats = &server_stats;
    if (!api_derive_settings_record(&ctx))
        srv_log(SRV_LOG_WARN, "cannot record the derivative settings: gc keeps derivatives made "
                              "with other settings until they are recorded at a start");
    struct srv_http *http = NULL;
    if (srv_http_start(&cfg, &ctx, &http, err, sizeof err) != 0) {
        fprintf(stderr, "idmatd serve: %s\n", err);
        stop_workers(&workers);
        db_lease_keeper_free(&leases);
        db_close(&db);
        return 2;
    }
    unsigned port = srv_http_port(http);
    srv_log(SRV_LOG_INFO,
            "idmatd %s listening on %s port %u, data in %s, blobs in %s, schema version %d, "
            "%ld threads, max %ld connections (%ld per IP), timeout %lds",
            IDMAT_VERSION, cfg.listen, port, cfg.data_dir,
            cfg.blobs[0] != '\0' ? cfg.blobs : "the data directory", db_schema_version(db),
            cfg.threads, cfg.max_connections, cfg.max_connections_per_ip, cfg.connection_timeout);
    srv_log(SRV_LOG_INFO, "node %s: holds its leases for %ld s, renewed every %ld s",
            db_lease_node(), cfg.lease_ttl, cfg.lease_ttl > 2 ? cfg.lease_ttl / 3 : 1);
    if (cfg.port_file[0] != '\0' && write_port_file(cfg.port_file, port) != 0) {
        fprintf(stderr, "idmatd serve: cannot write --port-file %s: %s\n", cfg.port_file,
                strerror(errno));
        srv_http_stop_with(&http, 0, stop_workers, &workers);
        db_lease_keeper_free(&leases);
        db_close(&db);
        return 2;
    }

    struct srv_gc *gc = NULL;
    if (srv_gc_start(db, cfg.gc_interval, cfg.gc_grace, (uint64_t)cfg.derive_cache_bytes,
                     cfg.tombstone_days, leases, &gc) != 0)
        srv_log(SRV_LOG_WARN, "cannot start the periodic gc (%s): run idmatd gc from cron instead",
                strerror(errno));

    int sig = 0;
    while (sigwait(&stop_signals, &sig) == 0 && sig == SIGHUP)
        if (srv_log_access_reopen(err, sizeof err) != 0)
            srv_log(SRV_LOG_WARN, "SIGHUP: %s; the access log goes on where it was", err);
    srv_log(SRV_LOG_INFO, "%s received, shutting down", sig == SIGINT ? "SIGINT" : "SIGTERM");
    srv_gc_stop(&gc);
    srv_http_stop_with(&http, cfg.shutdown_timeout, stop_workers, &workers);
    db_lease_keeper_free(&leases);
    db_close(&db);
    srv_log(SRV_LOG_INFO, "stopped cleanly");
    return 0;
}
