/*
 * `idmatd backup --data-dir DIR DEST`: a consistent copy of a data directory (db_backup.h)
 * that `idmatd serve --data-dir DEST` serves as it was at the moment the backup began. May run
 * while a server serves and writes DIR. A progress line on a terminal; a summary on stdout;
 * exit 0 when the copy is complete and checked, 1 when it failed, 2 on bad usage.
 */
#include "srv_args.h"
#include "srv_commands.h"
#include "srv_gc.h"

#include "db.h"
#include "db_backup.h"

#include <stdbool.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static void
usage(FILE *out)
{
    fputs("usage: idmatd backup [--data-dir DIR] [--database URL] [--blobs URL] DEST\n\n"
          "Copies the database of DIR (SQLite's online backup: one consistent moment, while a\n"
          "server goes on writing) and every blob it references into DEST, a new or empty\n"
          "directory: hard links when DEST is on the same file system, else copies made\n"
          "durable; every blob is read back and its SHA-256 checked. idmat.db is put in place\n"
          "last, so a DEST without it is an unfinished backup. Restore by serving DEST:\n"
          "idmatd serve --data-dir DEST. The admin.token file is not copied (tokens work as\n"
          "before: the database keeps their hashes). For the SQLite store with local blobs\n"
          "only: back a PostgreSQL database up with pg_dump and an S3 bucket with the store's\n"
          "versioning or replication (README).\n" SRV_STORE_USAGE,
          out);
}

/* The progress line, redrawn at most five times a second, on a terminal only. */
struct progress {
    bool on;
    double last;
};

static double
now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / 1e9;
}

static void
show(void *arg, enum db_backup_phase phase, uint64_t done, uint64_t total)
{
    struct progress *p = arg;
    double now = now_s();
    if (!p->on || (done < total && now - p->last < 0.2))
        return;
    p->last = now;
    fprintf(stderr, "\r%s %llu/%llu %s%s", phase == DB_BACKUP_DATABASE ? "database" : "blobs",
            (unsigned long long)done, (unsigned long long)total,
            phase == DB_BACKUP_DATABASE ? "pages" : "blobs", done == total ? "\n" : "");
    fflush(stderr);
}

int
srv_cmd_backup(int argc, char **argv)
{
    const char *dest = NULL;
    struct srv_store store = {0};
    const struct srv_arg args[] = {SRV_STORE_ARGS(&store)};
    size_t n_pos = 0;
    int exit_status = srv_args_exit(
        srv_args_parse("backup", argc, argv, args, sizeof args / sizeof args[0], &dest, 1, &n_pos),
        usage);
    if (exit_status >= 0)
        return exit_status;
    if (n_pos != 1 || dest[0] == '\0') {
        fprintf(stderr, "idmatd backup: DEST, the directory to back up into, is needed\n\n");
        usage(stderr);
        return 2;
    }
    struct db_options o = {0};
    char why[1024];
    if (!srv_store_resolve(&store, &o, why, sizeof why)) {
        fprintf(stderr, "idmatd backup: %s\n", why);
        return 2;
    }
    if ((o.database != NULL && o.database[0] != '\0') || (o.blobs != NULL && o.blobs[0] != '\0')) {
        fprintf(stderr, "idmatd backup: copies an SQLite store only; back a PostgreSQL "
                        "database up with pg_dump and its blobs with the object store's "
                        "versioning or replication (see the README)\n");
        return 2;
    }
    struct db *db = NULL;
    int status = srv_open_existing("idmatd backup", &store, &db);
    if (status != 0)
        return status;
    struct progress p = {.on = isatty(STDERR_FILENO) != 0};
    struct db_backup_stats st;
    char err[600] = "";
    double t0 = now_s();
    enum db_result r = db_backup(db, dest, show, &p, &st, err, sizeof err);
    db_close(&db);
    if (r != DB_OK) {
        if (p.on)
            fputc('\n', stderr);
        fprintf(stderr, "idmatd backup: %s\n", err[0] ? err : db_result_name(r));
        return r == DB_CONFLICT ? 2 : 1;
    }
    printf("backed up %llu database pages and %llu blobs (%llu bytes; %llu linked, %llu copied) "
           "into %s in %.1f s\n",
           (unsigned long long)st.pages, (unsigned long long)st.blobs,
           (unsigned long long)st.blob_bytes, (unsigned long long)st.linked,
           (unsigned long long)st.copied, dest, now_s() - t0);
    return 0;
}
