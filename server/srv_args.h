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
