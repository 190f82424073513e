/*
 * `idmatd token create|list|revoke`: token management on the database directly, for the
 * operator (the same as /v1/tokens over HTTP for admins). `create` prints the new token on
 * stdout and nothing else there, so that `TOKEN=$(idmatd token create ...)` works.
 */
#include "srv_args.h"
#include "srv_commands.h"
#include "srv_gc.h"

#include "db.h"
#include "db_tokens.h"
#include "idm_json.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static void
usage(FILE *out)
{
    fputs("usage: idmatd token create --data-dir DIR --scope read|write|admin|metrics\n"
          "                           [--project NAME] [--name LABEL] [--expires DAYS]\n"
          "       idmatd token list   --data-dir DIR\n"
          "       idmatd token revoke --data-dir DIR ID\n"
          "(each also with --database URL)\n\n"
          "A token without --project is good for every project. The secret is printed once\n"
          "and only its hash is kept. A metrics token reads GET /metrics and nothing else (for\n"
          "a Prometheus scraper).\n" SRV_STORE_USAGE,
          out);
}

static void
print_token(void *arg, const struct db_token *t)
{
    char created[32], expires[32];
    time_t c = (time_t)t->created_at, e = (time_t)t->expires_at;
    strftime(created, sizeof created, "%Y-%m-%dT%H:%M:%SZ", gmtime(&c));
    if (t->expires_at)
        strftime(expires, sizeof expires, "%Y-%m-%dT%H:%M:%SZ", gmtime(&e));
    else
        snprintf(expires, sizeof expires, "never");
    printf("%-6lld %-6s %-20s %-24s %-21s %-21s %s\n", (long long)t->id, db_scope_name(t->scope),
           t->project[0] ? t->project : "*", t->label[0] ? t->label : "-", created, expires,
           t->revoked_at ? "revoked" : "active");
}

int
srv_cmd_token(int argc, char **argv)
{
    if (argc < 1 || strcmp(argv[0], "--help") == 0 || strcmp(argv[0], "-h") == 0) {
        usage(argc < 1 ? stderr : stdout);
        return argc < 1 ? 2 : 0;
    }
    const char *action = argv[0];
    struct srv_store store = {0};
    const char *scope_name = NULL, *project = NULL, *label = "", *id_text = NULL;
    long days = 0;
    const struct srv_arg args[] = {
        SRV_STORE_ARGS(&store),
        SRV_ARG_STR("scope", &scope_name),
        SRV_ARG_STR("project", &project),
        SRV_ARG_STR("name", &label),
        SRV_ARG_NUM("expires", &days, 1, 36500, "a number of days, 1 to 36500"),
    };
    int exit_status = srv_args_exit(srv_args_parse("token", argc - 1, argv + 1, args,
                                                   sizeof args / sizeof args[0], &id_text, 1, NULL),
                                    usage);
    if (exit_status >= 0)
        return exit_status;
    struct db_options o = {0};
    char why[1024];
    if (!srv_store_resolve(&store, &o, why, sizeof why)) {
        fprintf(stderr, "idmatd token: %s\n", why);
        return 2;
    }
    o.blobs = NULL; /* tokens are rows only: no need to reach the blob store */
    /* what POST /v1/tokens takes for a name, so that the token list stays valid JSON */
    if (!idm_json_utf8_valid(label, strlen(label)) || strlen(label) > 128) {
        fprintf(stderr, "idmatd token: --name must be valid UTF-8 of at most 128 bytes\n");
        return 2;
    }

    enum db_scope scope = DB_SCOPE_READ;
    if (strcmp(action, "create") == 0 && !db_scope_of(scope_name, &scope)) {
        fprintf(stderr, "idmatd token create: --scope must be read, write, admin or metrics\n");
        return 2;
    }
    if (scope == DB_SCOPE_METRICS && project != NULL) {
        fprintf(stderr, "idmatd token create: a metrics token is bound to no project (it reads "
                        "the server's /metrics only); leave --project out\n");
        return 2;
    }
    if (strcmp(action, "create") != 0 && strcmp(action, "list") != 0 &&
        strcmp(action, "revoke") != 0) {
        fprintf(stderr, "idmatd token: unknown action \"%s\"\n\n", action);
        usage(stderr);
        return 2;
    }
    char *end = NULL;
    long long id = id_text ? strtoll(id_text, &end, 10) : 0;
    if (strcmp(action, "revoke") == 0 && (id_text == NULL || *end != '\0' || id <= 0)) {
        fprintf(stderr, "idmatd token revoke: give the token's ID (see idmatd token list)\n");
        return 2;
    }

    struct db *db = NULL;
    char err[512];
    if (db_open(store.data_dir, &o, &db, err, sizeof err) != DB_OK) {
        fprintf(stderr, "idmatd token: %s\n", err);
        return 2;
    }
    int status = 0;
    struct db_token t;
    if (strcmp(action, "create") == 0) {
        char secret[DB_TOKEN_SECRET_MAX];
        int64_t expires = days ? (int64_t)time(NULL) + (int64_t)days * 86400 : 0;
        enum db_result r = db_token_create(db, scope, project, label, expires, secret, &t);
        if (r == DB_OK) {
            printf("%s\n", secret);
            fprintf(stderr, "created token %lld (%s, %s)\n", (long long)t.id, db_scope_name(scope),
                    project ? project : "every project");
        } else {
            fprintf(stderr, "idmatd token create: %s\n",
                    r == DB_NOT_FOUND ? "no such project" : db_result_name(r));
            status = r == DB_NOT_FOUND ? 2 : 1;
        }
    } else if (strcmp(action, "list") == 0) {
        printf("%-6s %-6s %-20s %-24s %-21s %-21s %s\n", "ID", "SCOPE", "PROJECT", "NAME",
               "CREATED", "EXPIRES", "STATE");
        status = db_token_list(db, 0, print_token, NULL) == DB_OK ? 0 : 1;
    } else {
        enum db_result r = db_token_revoke(db, id, &t);
        if (r == DB_OK)
            fprintf(stderr, "revoked token %lld\n", id);
        else
            fprintf(stderr, "idmatd token revoke: %s\n",
                    r == DB_NOT_FOUND ? "no such token" : db_result_name(r));
        status = r == DB_OK ? 0 : r == DB_NOT_FOUND ? 2 : 1;
    }
    db_close(&db);
    return status;
}
