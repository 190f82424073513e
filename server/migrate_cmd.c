/*
 * `idmatd migrate --from DIR --database postgres://... --blobs s3://...`: copies a single-node
 * installation (SQLite and local blobs in DIR) into PostgreSQL and S3 (db_migrate.h): every
 * blob, verified by hash, then every row in one transaction. A progress line on a terminal; a
 * summary on stdout; exit 0 when everything was copied, 1 when the copy failed (run it again:
 * it resumes), 2 on bad usage or a target that holds data already.
 */
#include "srv_args.h"
#include "srv_commands.h"
#include "srv_gc.h"

#include "db.h"
#include "db_migrate.h"

#include <errno.h>
#include <limits.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

static void
usage(FILE *out)
{
    fputs("usage: idmatd migrate --from DIR [--data-dir DIR] --database URL --blobs URL\n"
          "                      [--blob-cache SIZE]\n\n"
          "Copies the installation of --from DIR (its SQLite database and blob files) into the\n"
          "PostgreSQL database of --database and the S3 bucket of --blobs: every blob first,\n"
          "hashed and checked against its name, then every row (projects, documents, images,\n"
          "derivatives, tokens, the change log, the search index, the ETag secret) in one\n"
          "transaction, ids kept. The database must be new (no project, token, blob or change\n"
          "yet): idmatd migrate refuses one that holds data. Interrupted, it leaves the database\n"
          "empty: run it again, it skips the objects already stored. Stop the writes to DIR\n"
          "first: the copy is of the moment it began. --data-dir is this run's scratch directory\n"
          "(made when missing), not DIR. DIR is left as it is: keep it as the "
          "fallback.\n" SRV_STORE_USAGE,
          out);
}

/* The progress line, redrawn at most five times a second, on a terminal only. */
struct progress {
    bool on;
    double last;
    enum db_migrate_phase phase;
};

static double
now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
}

static void
show(void *arg, enum db_migrate_phase phase, const char *table, uint64_t done, uint64_t total)
{
    struct progress *p = arg;
    double now = now_s();
    bool changed = phase != p->phase;
    p->phase = phase;
    if (!p->on || (done < total && !changed && now - p->last < 0.2))
        return;
    p->last = now;
    if (phase == DB_MIGRATE_BLOBS)
        fprintf(stderr, "\rblobs %llu/%llu%s", (unsigned long long)done, (unsigned long long)total,
                done == total ? "\n" : "");
    else
        fprintf(stderr, "\rrows %llu/%llu (%s)          %s", (unsigned long long)done,
                (unsigned long long)total, table, done == total ? "\n" : "");
    fflush(stderr);
}

/* Opens the source: DIR/idmat.db with its local blobs, whatever the environment says. */
static int
open_source(const char *dir, struct db **out)
{
    char path[PATH_MAX + 16], err[1024];
    struct stat sb;
    snprintf(path, sizeof path, "%s/idmat.db", dir);
    if (stat(path, &sb) != 0) {
        fprintf(stderr, "idmatd migrate: no database in %s (%s): is --from right?\n", dir,
                strerror(errno));
        return 2;
    }
    struct db_options o = {0};
    enum db_result r = db_open(dir, &o, out, err, sizeof err);
    if (r != DB_OK) {
        fprintf(stderr, "idmatd migrate: the source: %s\n", err);
        return r == DB_CORRUPT ? 1 : 2;
    }
    return 0;
}

/* Opens the target: the store of the flags, with the scratch directory made when missing. */
static int
open_target(struct srv_store *store, const char *from, struct db **out)
{
    struct db_options o = {0};
    char err[1024];
    if (!srv_store_resolve(store, &o, err, sizeof err)) {
        fprintf(stderr, "idmatd migrate: %s\n", err);
        return 2;
    }
    if (!db_is_pg_url(o.database) || o.blobs == NULL || strncmp(o.blobs, "s3://", 5) != 0) {
        fprintf(stderr, "idmatd migrate: --database postgres://... and --blobs s3://... (or "
                        "IDMATD_DATABASE and IDMATD_BLOBS) name the target\n");
        return 2;
    }
    if (mkdir(store->data_dir, 0750) != 0 && errno != EEXIST) {
        fprintf(stderr, "idmatd migrate: --data-dir %s: %s\n", store->data_dir, strerror(errno));
        return 2;
    }
    char a[PATH_MAX], b[PATH_MAX];
    if (realpath(store->data_dir, a) != NULL && realpath(from, b) != NULL && strcmp(a, b) == 0) {
        fprintf(stderr, "idmatd migrate: --data-dir is the target's scratch directory: give one "
                        "other than --from\n");
        return 2;
    }
    enum db_result r = db_open(store->data_dir, &o, out, err, sizeof err);
    if (r != DB_OK) {
        fprintf(stderr, "idmatd migrate: the target: %s\n", err);
        return 2;
    }
    return 0;
}

static void
summary(const struct db_migrate_stats *st, double seconds)
{
    printf("migrated %llu rows:", (unsigned long long)st->rows);
    for (size_t i = 0; i < st->n_tables; i++)
        printf(" %s %llu%s", st->tables[i].name, (unsigned long long)st->tables[i].rows,
               i + 1 < st->n_tables ? "," : "\n");
    printf("migrated %llu blobs (%llu bytes): %llu stored (%llu bytes), %llu already there; "
           "in %.1f s\n",
           (unsigned long long)st->blobs, (unsigned long long)st->blob_bytes,
           (unsigned long long)st->blobs_put, (unsigned long long)st->bytes_put,
           (unsigned long long)st->blobs_skipped, seconds);
}

int
srv_cmd_migrate(int argc, char **argv)
{
    const char *from = NULL;
    struct srv_store store = {0};
    const struct srv_arg args[] = {SRV_ARG_STR("from", &from), SRV_STORE_ARGS(&store)};
    int exit_status = srv_args_exit(
        srv_args_parse("migrate", argc, argv, args, sizeof args / sizeof args[0], NULL, 0, NULL),
        usage);
    if (exit_status >= 0)
        return exit_status;
    if (from == NULL || from[0] == '\0') {
        fprintf(stderr, "idmatd migrate: --from DIR, the data directory to copy, is needed\n\n");
        usage(stderr);
        return 2;
    }
    struct db *source = NULL, *target = NULL;
    int status = open_source(from, &source);
    if (status == 0)
        status = open_target(&store, from, &target);
    if (status != 0) {
        db_close(&source);
        return status;
    }
    struct progress p = {.on = isatty(STDERR_FILENO) != 0, .phase = DB_MIGRATE_BLOBS};
    struct db_migrate_stats st;
    char err[1024] = "";
    double t0 = now_s();
    enum db_result r = db_migrate(source, target, show, &p, &st, err, sizeof err);
    double seconds = now_s() - t0;
    db_close(&target);
    db_close(&source);
    if (r != DB_OK) {
        if (p.on)
            fputc('\n', stderr);
        fprintf(stderr, "idmatd migrate: %s\n", err[0] ? err : db_result_name(r));
        if (r != DB_CONFLICT)
            fprintf(stderr,
                    "idmatd migrate: the target database is as it was (%llu blobs were "
                    "stored in the bucket): run it again once the cause is fixed\n",
                    (unsigned long long)st.blobs_put);
        return r == DB_CONFLICT ? 2 : 1;
    }
    summary(&st, seconds);
    return 0;
}
