/*
 * srv_config: the settings of `idmatd serve`, from flags, then IDMATD_* environment variables,
 * then defaults (a flag beats the environment, which beats the default). One table in
 * config.c lists every setting with its flag, variable, default, range and help line; the
 * parser, the help text and the start-up log all read that table.
 *
 * Not thread-safe while parsing; the parsed struct is read-only afterwards.
 */
#ifndef SRV_CONFIG_H
#define SRV_CONFIG_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

enum srv_log_format { SRV_LOG_TEXT = 0, SRV_LOG_JSON };

struct srv_config {
    char listen[64];
    long port;
    char port_file[4096];
    char data_dir[4096];
    char database[4096]; /* "": SQLite in data_dir; else a PostgreSQL URL (db_options) */
    char blobs[2048];    /* "" = files under data_dir/blobs; "s3://..." = an S3 bucket */
    long blob_cache;     /* bytes of the local cache of S3 objects */
    long threads;
    enum srv_log_format log_format;
    char access_log[4096];   /* "stderr", "off" or a file */
    char cors_origins[2048]; /* comma-separated; the flag is repeatable */
    char tls_cert[4096];
    char tls_key[4096];

    /* limits */
    long max_connections;
    long max_connections_per_ip;
    long connection_timeout; /* seconds, >= 1 */
    long header_timeout;     /* seconds a request head may take, from accept or the last answer */
    long min_body_rate;      /* bytes a second a body must keep up, per header_timeout window */
    long connection_memory;  /* bytes per connection for headers and buffers */
    long max_json_bytes;
    long max_json_depth;
    long max_json_nodes;    /* values in one JSON body */
    long max_entity_bytes;  /* stored document of one entity */
    long max_project_bytes; /* stored documents of one project, together */
    long max_parses;        /* large JSON bodies handled at once; 0 = one per core */
    long parse_queue;       /* large JSON bodies that may wait; more get 503 */
    long max_writes;        /* writing requests handled at once (group commit); 0 = 32 */
    long write_queue;       /* writing requests that may wait for a write worker */
    long max_upload_bytes;  /* image uploads (413 beyond, before the body is read) */
    /* data-set archives (PUT .../dataset): entries, expanded bytes, expansion ratio */
    long max_archive_entries, max_archive_bytes, max_archive_ratio;
    long max_image_pixels;
    long max_image_edge;
    int icc_mode;          /* 0 strip, 1 convert, 2 reject */
    long shutdown_timeout; /* seconds in-flight requests get on SIGTERM */
    long busy_timeout_ms;
    long gc_interval;        /* seconds between blob store gc passes; 0 = off */
    long derive_workers;     /* threads computing derivatives; 0 = one per core */
    long derive_queue;       /* derivative jobs that may wait; more get 503 */
    long derive_cache_bytes; /* what cached derivatives may take, LRU beyond; 0 = no limit */
    long max_decodes;        /* upload workers (uploads decoded at once); 0 = one per core */
    long upload_queue;       /* received uploads that may wait for a worker; more get 503 */
    long max_exports;        /* export workers (GET .../dataset made at once); more get 503 */
    long decode_wait;        /* seconds one may wait for a worker, then 503 */
    long jpeg_quality, webp_quality, webp_method, png_level; /* of derivatives */
    bool warm;           /* compute the standard derivatives right after every upload */
    long gc_grace;       /* seconds what gc removes must have been there */
    long tombstone_days; /* days deletions stay in GET .../changes (pruned by the gc pass) */
    long lease_ttl;      /* seconds a lease lasts unrenewed (db_lease.h; renewed every third) */
};

enum srv_config_result {
    SRV_CONFIG_OK = 0,
    SRV_CONFIG_HELP,  /* --help was asked for: print srv_config_help() and exit 0 */
    SRV_CONFIG_ERROR, /* err says what; exit 2 */
};

/* Looks up an environment variable; getenv in the daemon, a table in tests. */
typedef const char *srv_getenv_fn(const char *name);

/* Fills cfg from argv (the arguments after "serve"), then env, then defaults. On error writes
 * one sentence naming the flag or variable into err. */
enum srv_config_result srv_config_parse(struct srv_config *cfg, int argc, char **argv,
                                        srv_getenv_fn *getenv_fn, char *err, size_t errlen);

/* Parses a size in bytes: digits with an optional binary suffix K, M, G or T (KiB ...), as
 * --blob-cache takes it. False when s is not one, or is beyond LONG_MAX. */
bool srv_parse_size(const char *s, long *out);

/* Writes the usage of `idmatd serve`, one line per setting, to out. */
void srv_config_help(FILE *out);

#endif
