/* The subcommands' argv parser; see srv_args.h. */
#include "srv_args.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const struct srv_arg *
find(const struct srv_arg *table, size_t n, const char *name, size_t len)
{
    for (size_t i = 0; i < n; i++)
        if (strlen(table[i].flag) == len && strncmp(table[i].flag, name, len) == 0)
            return &table[i];
    return NULL;
}

enum srv_args_result
srv_args_parse(const char *command, int argc, char **argv, const struct srv_arg *table, size_t n,
               const char **pos, size_t max_pos, size_t *n_pos)
{
    size_t got = 0;
    if (n_pos != NULL)
        *n_pos = 0;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0)
            return SRV_ARGS_HELP;
        if (a[0] != '-' || strcmp(a, "-") == 0) {
            if (got == max_pos) {
                fprintf(stderr, "idmatd %s: unexpected argument \"%s\"\n\n", command, a);
                return SRV_ARGS_USAGE;
            }
            pos[got++] = a;
            if (n_pos != NULL)
                *n_pos = got;
            continue;
        }
        const char *name = strncmp(a, "--", 2) == 0 ? a + 2 : a;
        const char *eq = strchr(name, '=');
        size_t len = eq != NULL ? (size_t)(eq - name) : strlen(name);
        const struct srv_arg *opt = name != a ? find(table, n, name, len) : NULL;
        if (opt == NULL) {
            fprintf(stderr, "idmatd %s: unexpected argument \"%s\"\n\n", command, a);
            return SRV_ARGS_USAGE;
        }
        if (opt->type == SRV_ARG_SWITCH) {
            if (eq != NULL) {
                fprintf(stderr, "idmatd %s: --%s takes no value\n\n", command, opt->flag);
                return SRV_ARGS_USAGE;
            }
            *(bool *)opt->out = true;
            continue;
        }
        const char *v = eq != NULL ? eq + 1 : i + 1 < argc ? argv[++i] : NULL;
        if (v == NULL) {
            fprintf(stderr, "idmatd %s: --%s needs a value\n\n", command, opt->flag);
            return SRV_ARGS_USAGE;
        }
        if (opt->type == SRV_ARG_STRING) {
            *(const char **)opt->out = v;
            continue;
        }
        char *end = NULL;
        errno = 0;
        long l = strtol(v, &end, 10);
        if (errno != 0 || end == v || *end != '\0' || l < opt->min || l > opt->max) {
            fprintf(stderr, "idmatd %s: --%s takes %s\n", command, opt->flag, opt->what);
            return SRV_ARGS_VALUE;
        }
        *(long *)opt->out = l;
    }
    return SRV_ARGS_OK;
}

int
srv_args_exit(enum srv_args_result r, void (*usage)(FILE *out))
{
    switch (r) {
    case SRV_ARGS_OK:
        return -1;
    case SRV_ARGS_HELP:
        usage(stdout);
        return 0;
    case SRV_ARGS_USAGE:
        usage(stderr);
        return 2;
    case SRV_ARGS_VALUE:
        break;
    }
    return 2;
}
