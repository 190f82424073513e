/*
 * srv_args: the one argv parser of the subcommands besides serve (gc, check, token, derive,
 * healthcheck), driven by a table as serve's settings are (srv_config.h): each flag is bound
 * to a string, a switch or a number in a range; words that are not flags are the positional
 * arguments, in order ("-" counts as one: standard input or output); --help and -h ask for the
 * usage. Flags are spelt as serve spells them: "--flag VALUE" or "--flag=VALUE". Faults are
 * printed to stderr as "idmatd <command>: ..."; the caller prints its usage and exits 2.
 * Writes only the caller's variables; not thread-safe.
 */
#ifndef SRV_ARGS_H
#define SRV_ARGS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

enum srv_arg_type {
    SRV_ARG_STRING, /* out: const char **, pointing into argv */
    SRV_ARG_LONG,   /* out: long *, decimal within [min, max] */
    SRV_ARG_SWITCH, /* out: bool *, set true; takes no value */
};

struct srv_arg {
    const char *flag; /* without the leading "--" */
    enum srv_arg_type type;
    void *out;
    long min, max;    /* SRV_ARG_LONG */
    const char *what; /* SRV_ARG_LONG: what it takes, for "--grace takes <what>" */
};

/* Table rows. */
#define SRV_ARG_STR(f, p)                                                                          \
    {                                                                                              \
        .flag = (f), .type = SRV_ARG_STRING, .out = (p)                                            \
    }
#define SRV_ARG_NUM(f, p, lo, hi, w)                                                               \
    {                                                                                              \
        .flag = (f), .type = SRV_ARG_LONG, .out = (p), .min = (lo), .max = (hi), .what = (w)       \
    }
#define SRV_ARG_FLAG(f, p)                                                                         \
    {                                                                                              \
        .flag = (f), .type = SRV_ARG_SWITCH, .out = (p)                                            \
    }

/* What every command that opens the store takes: --data-dir, --blobs and --blob-cache (as
 * serve spells them; unset ones come from IDMATD_DATA_DIR, IDMATD_BLOBS, IDMATD_BLOB_CACHE). */
struct srv_store_args {
    const char *data_dir, *blobs, *blob_cache;
};
#define SRV_STORE_ARGS(a)                                                                          \
    SRV_ARG_STR("data-dir", &(a)->data_dir), SRV_ARG_STR("blobs", &(a)->blobs),                    \
        SRV_ARG_STR("blob-cache", &(a)->blob_cache)
/* The usage lines of those flags, for a command's help. */
#define SRV_STORE_USAGE                                                                            \
    "  --data-dir DIR     the data directory (default $IDMATD_DATA_DIR, then ./var)\n"             \
    "  --blobs URL        where the blobs are: s3://BUCKET?endpoint=URL&region=R[&prefix=P]\n"     \
    "                     (default $IDMATD_BLOBS; none: files under DIR/blobs); S3 keys from\n"    \
    "                     IDMATD_S3_ACCESS_KEY and IDMATD_S3_SECRET_KEY\n"                         \
    "  --blob-cache SIZE  bytes of DIR's cache of S3 objects (K, M, G, T; default\n"               \
    "                     $IDMATD_BLOB_CACHE, then 1G)\n"

enum srv_args_result {
    SRV_ARGS_OK = 0,
    SRV_ARGS_HELP,  /* --help or -h: print the usage to stdout, exit 0 */
    SRV_ARGS_USAGE, /* an unknown flag, a missing value, one positional too many: usage, exit 2 */
    SRV_ARGS_VALUE, /* a value out of range (said so on stderr): exit 2 */
};

/*
 * Parses argc words of argv for command ("gc", "token", ...) against the n flags of table.
 * Positional words go to pos[0..max_pos-1] in order; *n_pos says how many came (pos and
 * n_pos may be NULL with max_pos 0).
 */
enum srv_args_result srv_args_parse(const char *command, int argc, char **argv,
                                    const struct srv_arg *table, size_t n, const char **pos,
                                    size_t max_pos, size_t *n_pos);

/* What a command does with r: -1 to go on (SRV_ARGS_OK); else the exit status, after the usage
 * on stdout (help: 0) or stderr (a usage fault: 2); a bad value (said already) exits 2. */
int srv_args_exit(enum srv_args_result r, void (*usage)(FILE *out));

#endif
