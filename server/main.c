/* idmatd: the IDM-3D.Material database server. Dispatches to the subcommands. */
#include "srv_commands.h"

#include <stdio.h>
#include <string.h>

#ifndef IDMAT_VERSION
#define IDMAT_VERSION "0.0.0"
#endif

struct command {
    const char *name;
    int (*run)(int argc, char **argv);
    const char *summary;
};

static const struct command commands[] = {
    {"serve", srv_cmd_serve, "serve the database over HTTP (idmatd serve --help)"},
    {"token", srv_cmd_token, "create, list and revoke bearer tokens (idmatd token --help)"},
    {"healthcheck", srv_cmd_healthcheck, "exit 0 when the local server answers /healthz"},
    {"gc", srv_cmd_gc, "remove unreferenced blobs and stale temporary files (idmatd gc --help)"},
    {"check", srv_cmd_check, "verify the database and every blob; exit 1 on any fault"},
    {"derive", srv_cmd_derive, "make one texture derivative from a file (idmatd derive --help)"},
    {"import", srv_cmd_import, "import a data-set archive into a project (idmatd import --help)"},
    {"export", srv_cmd_export, "write a project as a data-set zip (idmatd export --help)"},
    {"backup", srv_cmd_backup,
     "copy the data directory consistently, online (idmatd backup --help)"},
    {"migrate", srv_cmd_migrate,
     "copy an SQLite installation into PostgreSQL and S3 (idmatd migrate --help)"},
};

static void
usage(FILE *out)
{
    fprintf(out, "usage: idmatd COMMAND [ARGS]\n\n"
                 "idmatd " IDMAT_VERSION " stores and serves IDM-3D.Material 1.2 data sets.\n\n"
                 "commands:\n");
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        fprintf(out, "  %-12s %s\n", commands[i].name, commands[i].summary);
    fprintf(out, "  %-12s %s\n  %-12s %s\n", "help", "show this text", "version",
            "print the version");
}

int
main(int argc, char **argv)
{
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    const char *cmd = argv[1];
    if (strcmp(cmd, "help") == 0 || strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0) {
        usage(stdout);
        return 0;
    }
    if (strcmp(cmd, "version") == 0 || strcmp(cmd, "--version") == 0) {
        puts("idmatd " IDMAT_VERSION);
        return 0;
    }
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        if (strcmp(cmd, commands[i].name) == 0)
            return commands[i].run(argc - 2, argv + 2);
    fprintf(stderr, "idmatd: unknown command \"%s\"\n\n", cmd);
    usage(stderr);
    return 2;
}
