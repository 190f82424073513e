/* The settings table and its parser; see srv_config.h. */
#include "srv_config.h"

#include <errno.h>
#include <limits.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

enum opt_type { OPT_LONG, OPT_STRING, OPT_LIST, OPT_LOG_FORMAT, OPT_ICC, OPT_BOOL, OPT_SIZE };

struct option_def {
    const char *flag; /* without the leading "--" */
    const char *env;
    enum opt_type type;
    size_t offset;
    size_t size; /* of a string field */
    const char *def;
    long min, max;
    const char *help;
};

#define LONG_OPT(f, e, field, d, lo, hi, h)                                                        \
    {                                                                                              \
        f, e, OPT_LONG, offsetof(struct srv_config, field), 0, d, lo, hi, h                        \
    }
#define STR_OPT(f, e, field, d, h)                                                                 \
    {                                                                                              \
        f, e, OPT_STRING, offsetof(struct srv_config, field),                                      \
            sizeof(((struct srv_config *)0)->field), d, 0, 0, h                                    \
    }

static const struct option_def options[] = {
    STR_OPT("listen", "IDMATD_LISTEN", listen, "127.0.0.1",
            "address to listen on (IPv4 or IPv6 literal; 0.0.0.0 or :: for all)"),
    LONG_OPT("port", "IDMATD_PORT", port, "8080", 0, 65535, "TCP port; 0 = any free port"),
    STR_OPT("port-file", "IDMATD_PORT_FILE", port_file, "",
            "write the bound port to this file once listening"),
    STR_OPT("data-dir", "IDMATD_DATA_DIR", data_dir, "./var",
            "directory of the database and the blobs (created if missing); with --database, "
            "of the temporary files and the local cache"),
    STR_OPT("database", "IDMATD_DATABASE", database, "",
            "a PostgreSQL database (postgres://... or postgresql://..., libpq's URI) instead of "
            "the SQLite file in --data-dir; a password in it is never logged"),
    STR_OPT("blobs", "IDMATD_BLOBS", blobs, "",
            "where the blobs are: none = files under the data directory; "
            "s3://BUCKET?endpoint=URL&region=R[&prefix=P] = objects in an S3 bucket (keys from "
            "IDMATD_S3_ACCESS_KEY and IDMATD_S3_SECRET_KEY, never a flag)"),
    {"blob-cache", "IDMATD_BLOB_CACHE", OPT_SIZE, offsetof(struct srv_config, blob_cache), 0, "1G",
     1 << 20, LONG_MAX,
     "with --blobs s3://...: bytes the local cache of objects may take (K, M, G, T suffixes), "
     "least recently used evicted beyond"},
    LONG_OPT("threads", "IDMATD_THREADS", threads, "0", 0, 1024,
             "HTTP worker threads; 0 = one per CPU core"),
    {"log-format", "IDMATD_LOG_FORMAT", OPT_LOG_FORMAT, offsetof(struct srv_config, log_format), 0,
     "text", 0, 0, "log lines as text or json"},
    STR_OPT("access-log", "IDMATD_ACCESS_LOG", access_log, "stderr",
            "where the access log goes, one JSON line per request: stderr, a file (appended "
            "to; reopened on SIGHUP), or off"),
    {"cors-origin", "IDMATD_CORS_ORIGIN", OPT_LIST, offsetof(struct srv_config, cors_origins),
     sizeof(((struct srv_config *)0)->cors_origins), "", 0, 0,
     "an origin browsers may call from (https://dealer.example); repeatable, or comma-separated"},
    STR_OPT("tls-cert", "IDMATD_TLS_CERT", tls_cert, "",
            "PEM certificate (chain) file: serve HTTPS (with --tls-key)"),
    STR_OPT("tls-key", "IDMATD_TLS_KEY", tls_key, "", "PEM private key file of --tls-cert"),
    LONG_OPT("max-connections", "IDMATD_MAX_CONNECTIONS", max_connections, "1024", 1, 1000000,
             "open connections at most"),
    LONG_OPT("max-connections-per-ip", "IDMATD_MAX_CONNECTIONS_PER_IP", max_connections_per_ip,
             "64", 1, 1000000, "open connections per client address at most"),
    LONG_OPT("connection-timeout", "IDMATD_CONNECTION_TIMEOUT", connection_timeout, "30", 1, 86400,
             "seconds an idle connection is kept (never 0)"),
    LONG_OPT("header-timeout", "IDMATD_HEADER_TIMEOUT", header_timeout, "10", 1, 3600,
             "seconds a request head (request line and headers) may take in all; slower "
             "connections are closed"),
    LONG_OPT("min-body-rate", "IDMATD_MIN_BODY_RATE", min_body_rate, "1024", 0, 1073741824,
             "bytes per second a request body must keep up over each --header-timeout window; "
             "0 = no minimum"),
    LONG_OPT("connection-memory", "IDMATD_CONNECTION_MEMORY", connection_memory, "131072", 16384,
             16777216, "bytes per connection for the request line, headers and buffers"),
    LONG_OPT("max-json-bytes", "IDMATD_MAX_JSON_BYTES", max_json_bytes, "33554432", 1024,
             1073741824, "largest JSON request body in bytes (413 beyond)"),
    LONG_OPT("max-json-depth", "IDMATD_MAX_JSON_DEPTH", max_json_depth, "32", 4, 1000,
             "deepest nesting of a JSON request body"),
    LONG_OPT("max-json-nodes", "IDMATD_MAX_JSON_NODES", max_json_nodes, "1000000", 1000, 100000000,
             "most values (objects, arrays, scalars) in a JSON request body (413 beyond); each "
             "costs about 100 bytes of memory while the body is read"),
    LONG_OPT("max-entity-bytes", "IDMATD_MAX_ENTITY_BYTES", max_entity_bytes, "1048576", 1024,
             1073741824,
             "largest stored document of one entity, as printed canonically (413 beyond)"),
    LONG_OPT("max-project-bytes", "IDMATD_MAX_PROJECT_BYTES", max_project_bytes, "268435456", 0,
             (long)1 << 40,
             "most bytes of stored documents in one project (507 beyond); 0 = no limit"),
    LONG_OPT("max-parses", "IDMATD_MAX_PARSES", max_parses, "0", 0, 1024,
             "JSON bodies of 64 KiB or more parsed, validated and stored at once, off the HTTP "
             "threads; 0 = one per core"),
    LONG_OPT("parse-queue", "IDMATD_PARSE_QUEUE", parse_queue, "64", 1, 100000,
             "large JSON bodies that may wait for a parse worker (503 with Retry-After beyond)"),
    LONG_OPT("max-writes", "IDMATD_MAX_WRITES", max_writes, "32", 1, 1024,
             "writing requests (PUT, PATCH, POST, DELETE) handled at once, off the HTTP threads; "
             "the writes waiting while one commits are committed together, so this bounds the "
             "writes of one commit"),
    LONG_OPT("write-queue", "IDMATD_WRITE_QUEUE", write_queue, "1024", 1, 100000,
             "writing requests that may wait for a write worker (503 with Retry-After beyond)"),
    LONG_OPT("max-upload-bytes", "IDMATD_MAX_UPLOAD_BYTES", max_upload_bytes, "536870912", 1024,
             (long)1 << 40, "largest image upload in bytes (413 beyond, before it is read)"),
    LONG_OPT("max-archive-entries", "IDMATD_MAX_ARCHIVE_ENTRIES", max_archive_entries, "100000", 1,
             100000000, "most entries of a data-set archive (PUT .../dataset; 422 beyond)"),
    LONG_OPT("max-archive-bytes", "IDMATD_MAX_ARCHIVE_BYTES", max_archive_bytes, "17179869184",
             1024, (long)1 << 50,
             "most bytes a data-set archive may expand to (413 beyond); its upload is bounded by "
             "--max-upload-bytes"),
    LONG_OPT("max-archive-ratio", "IDMATD_MAX_ARCHIVE_RATIO", max_archive_ratio, "100", 1, 100000,
             "most expanded bytes per archive byte of a data-set archive beyond 16 MiB (422)"),
    LONG_OPT("max-image-pixels", "IDMATD_MAX_IMAGE_PIXELS", max_image_pixels, "67108864", 1,
             (long)1 << 32, "largest image in pixels (width x height), checked from the header"),
    LONG_OPT("max-image-edge", "IDMATD_MAX_IMAGE_EDGE", max_image_edge, "16384", 1, 65535,
             "largest image width or height, checked from the header"),
    {"icc", "IDMATD_ICC", OPT_ICC, offsetof(struct srv_config, icc_mode), 0, "convert", 0, 0,
     "embedded colour profiles: strip, convert (to sRGB) or reject (R-TEX-3)"},
    LONG_OPT("shutdown-timeout", "IDMATD_SHUTDOWN_TIMEOUT", shutdown_timeout, "30", 0, 3600,
             "seconds in-flight requests may take to finish on SIGTERM/SIGINT"),
    LONG_OPT("busy-timeout", "IDMATD_BUSY_TIMEOUT", busy_timeout_ms, "5000", 1, 600000,
             "milliseconds a database statement waits for a lock"),
    LONG_OPT("derive-workers", "IDMATD_DERIVE_WORKERS", derive_workers, "0", 0, 256,
             "threads computing derivatives; 0 = one per CPU core"),
    LONG_OPT("derive-queue", "IDMATD_DERIVE_QUEUE", derive_queue, "64", 1, 100000,
             "derivative jobs that may wait for a worker (503 with Retry-After beyond)"),
    LONG_OPT("derive-cache-bytes", "IDMATD_DERIVE_CACHE_BYTES", derive_cache_bytes, "4294967296", 0,
             (long)1 << 50,
             "bytes the cached derivatives may take; beyond, the least recently used are evicted "
             "(0 = no limit)"),
    LONG_OPT("max-decodes", "IDMATD_MAX_DECODES", max_decodes, "0", 0, 1024,
             "upload workers: uploads decoded, checked and stored at once, off the HTTP threads; "
             "0 = one per core"),
    LONG_OPT("upload-queue", "IDMATD_UPLOAD_QUEUE", upload_queue, "16", 0, 100000,
             "received uploads that may wait for an upload worker (503 with Retry-After beyond)"),
    LONG_OPT("decode-wait", "IDMATD_DECODE_WAIT", decode_wait, "30", 0, 3600,
             "seconds a received upload may wait for an upload worker before it is answered 503 "
             "with Retry-After; 0 = taken only when a worker is idle"),
    LONG_OPT("max-exports", "IDMATD_MAX_EXPORTS", max_exports, "2", 1, 64,
             "data-set exports (GET .../dataset) made at once, each by a worker of its own; "
             "beyond, 503 with Retry-After"),
    LONG_OPT("jpeg-quality", "IDMATD_JPEG_QUALITY", jpeg_quality, "90", 1, 100,
             "JPEG quality of derivatives"),
    LONG_OPT("webp-quality", "IDMATD_WEBP_QUALITY", webp_quality, "90", 1, 100,
             "WebP quality of lossy derivatives"),
    LONG_OPT("webp-method", "IDMATD_WEBP_METHOD", webp_method, "4", 1, 6,
             "WebP encoder effort of derivatives (1 fast .. 6 small)"),
    LONG_OPT("png-level", "IDMATD_PNG_LEVEL", png_level, "2", 1, 9,
             "zlib level of PNG derivatives (1 fast .. 9 small)"),
    {"warm", "IDMATD_WARM", OPT_BOOL, offsetof(struct srv_config, warm), 0, "false", 0, 0,
     "compute the low, std and high derivatives right after each upload (--warm or --warm=true)"},
    LONG_OPT("gc-interval", "IDMATD_GC_INTERVAL", gc_interval, "3600", 0, 31536000,
             "seconds between garbage collection passes over the blob store; 0 = off"),
    LONG_OPT("gc-grace", "IDMATD_GC_GRACE", gc_grace, "86400", 60, 31536000,
             "seconds an unreferenced blob or a stale temporary file is kept before gc"),
    LONG_OPT("lease-ttl", "IDMATD_LEASE_TTL", lease_ttl, "30", 1, 3600,
             "seconds a node's lease on shared work (a derivative being made, a gc pass) lasts "
             "unless renewed; a node that dies holding one delays that work on the others this "
             "long at most"),
    LONG_OPT("tombstone-days", "IDMATD_TOMBSTONE_DAYS", tombstone_days, "90", 0, 36500,
             "days a deletion stays listed in GET .../changes; a mirror that last synced before "
             "a pruned deletion gets 410 and reloads the index (pruned by the gc pass)"),
};
#define N_OPTIONS (sizeof options / sizeof options[0])

static void set_err(char *err, size_t errlen, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

static void
set_err(char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
}

/* Stores value into the field of opt; source names where it came from, for the message. */
static bool
apply(struct srv_config *cfg, const struct option_def *opt, const char *value, const char *source,
      char *err, size_t errlen)
{
    char *field = (char *)cfg + opt->offset;
    switch (opt->type) {
    case OPT_LONG: {
        char *end = NULL;
        errno = 0;
        long v = strtol(value, &end, 10);
        if (errno != 0 || end == value || *end != '\0') {
            set_err(err, errlen, "%s: \"%s\" is not a whole number", source, value);
            return false;
        }
        if (v < opt->min || v > opt->max) {
            set_err(err, errlen, "%s: %ld is out of range (%ld to %ld)", source, v, opt->min,
                    opt->max);
            return false;
        }
        memcpy(field, &v, sizeof v);
        return true;
    }
    case OPT_SIZE: {
        long v;
        if (!srv_parse_size(value, &v)) {
            set_err(err, errlen, "%s: \"%s\" is not a size (bytes, or a number with K, M, G or T)",
                    source, value);
            return false;
        }
        if (v < opt->min) {
            set_err(err, errlen, "%s: %ld is less than %ld", source, v, opt->min);
            return false;
        }
        memcpy(field, &v, sizeof v);
        return true;
    }
    case OPT_STRING:
        if (strlen(value) >= opt->size) {
            set_err(err, errlen, "%s: value is longer than %zu bytes", source, opt->size - 1);
            return false;
        }
        strcpy(field, value);
        return true;
    case OPT_LIST: {
        size_t used = strlen(field);
        if (used + 1 + strlen(value) >= opt->size) {
            set_err(err, errlen, "%s: the list is longer than %zu bytes", source, opt->size - 1);
            return false;
        }
        if (used > 0 && value[0] != '\0')
            field[used++] = ',';
        strcpy(field + used, value);
        return true;
    }
    case OPT_BOOL: {
        bool b;
        if (strcmp(value, "true") == 0 || strcmp(value, "1") == 0 || strcmp(value, "yes") == 0) {
            b = true;
        } else if (strcmp(value, "false") == 0 || strcmp(value, "0") == 0 ||
                   strcmp(value, "no") == 0) {
            b = false;
        } else {
            set_err(err, errlen, "%s: \"%s\" is not true or false", source, value);
            return false;
        }
        memcpy(field, &b, sizeof b);
        return true;
    }
    case OPT_ICC: {
        static const char *const modes[] = {"strip", "convert", "reject"};
        for (int m = 0; m < 3; m++)
            if (strcmp(value, modes[m]) == 0) {
                memcpy(field, &m, sizeof m);
                return true;
            }
        set_err(err, errlen, "%s: \"%s\" is not strip, convert or reject", source, value);
        return false;
    }
    case OPT_LOG_FORMAT: {
        enum srv_log_format f;
        if (strcmp(value, "text") == 0) {
            f = SRV_LOG_TEXT;
        } else if (strcmp(value, "json") == 0) {
            f = SRV_LOG_JSON;
        } else {
            set_err(err, errlen, "%s: \"%s\" is not text or json", source, value);
            return false;
        }
        memcpy(field, &f, sizeof f);
        return true;
    }
    }
    return false;
}

bool
srv_parse_size(const char *s, long *out)
{
    char *end = NULL;
    errno = 0;
    if (s == NULL || !(*s >= '0' && *s <= '9'))
        return false;
    unsigned long long v = strtoull(s, &end, 10);
    if (errno != 0)
        return false;
    int shift = 0;
    if (*end != '\0') {
        const char *units = "KMGT";
        const char *u = strchr(units, *end == 'k' ? 'K' : *end);
        if (u == NULL || end[1] != '\0')
            return false;
        shift = 10 * (int)(u - units + 1);
    }
    if (v > (unsigned long long)LONG_MAX >> shift)
        return false;
    *out = (long)(v << shift);
    return true;
}

static const struct option_def *
find_flag(const char *name, size_t len)
{
    for (size_t i = 0; i < N_OPTIONS; i++)
        if (strlen(options[i].flag) == len && strncmp(options[i].flag, name, len) == 0)
            return &options[i];
    return NULL;
}

enum srv_config_result
srv_config_parse(struct srv_config *cfg, int argc, char **argv, srv_getenv_fn *getenv_fn, char *err,
                 size_t errlen)
{
    memset(cfg, 0, sizeof *cfg);
    bool given[N_OPTIONS] = {false};
    char source[96];

    for (int i = 0; i < argc; i++) {
        const char *arg = argv[i];
        if (strcmp(arg, "--help") == 0 || strcmp(arg, "-h") == 0)
            return SRV_CONFIG_HELP;
        if (strncmp(arg, "--", 2) != 0) {
            set_err(err, errlen, "unexpected argument \"%s\" (see idmatd serve --help)", arg);
            return SRV_CONFIG_ERROR;
        }
        const char *name = arg + 2;
        const char *eq = strchr(name, '=');
        size_t len = eq ? (size_t)(eq - name) : strlen(name);
        const struct option_def *opt = find_flag(name, len);
        if (opt == NULL) {
            set_err(err, errlen, "unknown flag --%.*s (see idmatd serve --help)", (int)len, name);
            return SRV_CONFIG_ERROR;
        }
        const char *value = eq ? eq + 1 : NULL;
        if (value == NULL && opt->type == OPT_BOOL)
            value = "true"; /* --warm alone switches it on */
        if (value == NULL) {
            if (i + 1 >= argc) {
                set_err(err, errlen, "--%s needs a value", opt->flag);
                return SRV_CONFIG_ERROR;
            }
            value = argv[++i];
        }
        snprintf(source, sizeof source, "--%s", opt->flag);
        if (!apply(cfg, opt, value, source, err, errlen))
            return SRV_CONFIG_ERROR;
        given[opt - options] = true;
    }
    for (size_t i = 0; i < N_OPTIONS; i++) {
        if (given[i])
            continue;
        const char *value = getenv_fn ? getenv_fn(options[i].env) : NULL;
        const char *src = options[i].env;
        if (value == NULL || value[0] == '\0') {
            value = options[i].def;
            snprintf(source, sizeof source, "default of --%s", options[i].flag);
            src = source;
        }
        if (!apply(cfg, &options[i], value, src, err, errlen))
            return SRV_CONFIG_ERROR;
    }
    if ((cfg->tls_cert[0] == '\0') != (cfg->tls_key[0] == '\0')) {
        set_err(err, errlen, "--tls-cert and --tls-key go together: give both or neither");
        return SRV_CONFIG_ERROR;
    }
    if (cfg->max_decodes == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        cfg->max_decodes = n > 0 ? n : 1;
    }
    if (cfg->max_parses == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        cfg->max_parses = n > 0 ? n : 1;
    }
    if (cfg->derive_workers == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        cfg->derive_workers = n > 0 ? n : 1;
    }
    if (cfg->threads == 0) {
        long n = sysconf(_SC_NPROCESSORS_ONLN);
        cfg->threads = n > 0 ? n : 1;
    }
    return SRV_CONFIG_OK;
}

void
srv_config_help(FILE *out)
{
    fputs("usage: idmatd serve [--flag VALUE | --flag=VALUE]...\n\n"
          "Serves the IDM-3D material database over HTTP. Every flag can also be set through\n"
          "the environment variable shown; a flag beats the variable, which beats the default.\n\n",
          out);
    for (size_t i = 0; i < N_OPTIONS; i++) {
        const struct option_def *o = &options[i];
        fprintf(out, "  --%-24s %s\n  %-26s %s (default: %s)\n", o->flag, o->help, "", o->env,
                o->def[0] ? o->def : "none");
    }
}
