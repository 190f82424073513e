/*
 * `idmatd check`: verifies the database and the blob store (db_check()): SQLite's integrity and
 * foreign keys, every blob's file present with the right size and SHA-256, every image's and
 * derivative's blob row present. One line per fault on stdout, then a summary; exit 0 when all
 * is sound, 1 on any fault, 2 on bad usage. Read-only; may run next to a server.
 */
#include "srv_args.h"
#include "srv_commands.h"
#include "srv_gc.h"

#include "db.h"
#include "db_blobs.h"

#include <stdio.h>
#include <string.h>

static void
usage(FILE *out)
{
    fputs("usage: idmatd check [--data-dir DIR] [--database URL] [--blobs URL] [--blob-cache "
          "SIZE]\n\n"
          "Verifies the database (integrity, foreign keys) and every blob (present, right size,\n"
          "right SHA-256: every file is read). Prints one line per fault and a summary; exits 0\n"
          "when everything is sound, 1 on any fault. Files without a database row are not\n"
          "faults: idmatd gc removes them. With --blobs s3://... every object is checked with\n"
          "HEAD and read from the bucket (not from the cache).\n" SRV_STORE_USAGE,
          out);
}

static void
print_fault(void *arg, const char *fault)
{
    printf("fault: %s\n", fault);
    fflush(stdout);
}

int
srv_cmd_check(int argc, char **argv)
{
    struct srv_store store = {0};
    const struct srv_arg args[] = {SRV_STORE_ARGS(&store)};
    int exit_status = srv_args_exit(
        srv_args_parse("check", argc, argv, args, sizeof args / sizeof args[0], NULL, 0, NULL),
        usage);
    if (exit_status >= 0)
        return exit_status;
    struct db *db = NULL;
    int status = srv_open_existing("idmatd check", &store, &db);
    if (status != 0)
        return status;
    struct db_check_stats st;
    enum db_result r = db_check(db, print_fault, NULL, &st);
    printf("checked %llu blobs (%llu bytes), %llu images, %llu derivatives: %llu faults; "
           "%llu files without a row (%llu bytes) and %llu temporary files, for idmatd gc\n",
           (unsigned long long)st.blobs, (unsigned long long)st.blob_bytes,
           (unsigned long long)st.images, (unsigned long long)st.derivatives,
           (unsigned long long)st.faults, (unsigned long long)st.orphans,
           (unsigned long long)st.orphan_bytes, (unsigned long long)st.tmp_files);
    if (r != DB_OK && r != DB_CORRUPT)
        fprintf(stderr, "idmatd check: the check could not finish: %s\n", db_result_name(r));
    db_close(&db);
    return r == DB_OK ? 0 : 1;
}
