/*
 * db: idmatd's persistence. Opens <data-dir>/idmat.db (SQLite, WAL, synchronous=FULL,
 * foreign_keys=ON, busy timeout), brings its schema up to date with the migrations compiled
 * into the binary, and hands out connections: one writer, serialised by a mutex, and a pool of
 * readers so that every thread that reads has a connection of its own while it works.
 *
 * This header exposes no SQLite type, so that another backend can sit behind it. A struct db
 * is thread-safe once opened; db_close() must not race with other calls.
 */
#ifndef DB_H
#define DB_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "db_migrations.h"

struct db;

enum db_result {
    DB_OK = 0,
    DB_NOT_FOUND,    /* no such row */
    DB_CONFLICT,     /* a uniqueness or reference constraint */
    DB_BUSY,         /* the database stayed locked past the busy timeout */
    DB_TOO_NEW,      /* the schema was written by a newer idmatd */
    DB_NOMEM,        /* out of memory */
    DB_IO,           /* the file system failed (disk full, permissions, ...) */
    DB_CORRUPT,      /* the file is not a database or is damaged */
    DB_PRECONDITION, /* a conditional write's revision did not match */
    DB_DANGLING,     /* a reference names nothing of the right kind */
    DB_ERROR,        /* anything else (a bug: SQL error, misuse) */
    DB_REFUSED,      /* the caller's check inside the write refused it (db_put_check) */
    DB_FULL,         /* no space left: the disk or the database file is full */
    DB_QUOTA,        /* the write would take its project past max_project_bytes */
};

/* Computes the search facts (db_search.h) of material `name` from its stored document and its
 * metamaterial's (NULL: none). False when it cannot (out of memory): the write then fails
 * with DB_NOMEM. Must be pure: it runs inside write transactions. */
struct db_search_facts;
typedef bool db_search_facts_fn(const char *name, const char *doc, const char *metamaterial_doc,
                                struct db_search_facts *out);

struct db_options {
    /* Where the metadata is: NULL or "": SQLite, <data_dir>/idmat.db; "postgres://..." or
     * "postgresql://...": PostgreSQL (a libpq connection URI), migrated with the migrations of
     * migrations/postgres. The data directory is needed either way (the blob store's). */
    const char *database;
    int busy_timeout_ms; /* how long a statement waits for a lock; 0 = 5000 */
    size_t max_readers;  /* reader connections kept open at most; 0 = 16 */
    /* Most bytes of stored documents per project (entity documents and the index's root
     * Extensions): a write that would grow a project past it fails with DB_QUOTA; 0 = none. */
    int64_t max_project_bytes;
    /* How the search index learns a material's facts; NULL: writes leave their materials
     * out of the index, to be indexed by the next db_open() with a function. */
    db_search_facts_fn *search_facts;
    /* The migrations to apply, in version order; NULL = db_embedded_migrations (SQLite's; on
     * PostgreSQL always db_embedded_pg_migrations). */
    const struct db_migration *migrations;
    size_t n_migrations;
    /* Where the blobs are: NULL or "" = files under <data-dir>/blobs; "s3://BUCKET[/PREFIX]
     * ?endpoint=URL&region=R[&prefix=PREFIX]" = objects in that bucket, every key under PREFIX
     * (credentials from IDMATD_S3_ACCESS_KEY and IDMATD_S3_SECRET_KEY; see db_blobs.h). */
    const char *blobs;
    /* With S3: bytes the local cache of objects (<data-dir>/blobs/cache) may take; 0 = 1 GiB. */
    uint64_t blob_cache_bytes;
};

/* Opens (creating if needed) <data_dir>/idmat.db and applies pending migrations, each in a
 * transaction of its own. On failure returns the cause, writes a sentence for an operator
 * into err and leaves *out NULL. The caller frees the handle with db_close(). */
enum db_result db_open(const char *data_dir, const struct db_options *options, struct db **out,
                       char *err, size_t errlen);

/* Closes every connection (checkpointing the WAL) and sets *db to NULL. NULL-safe. */
void db_close(struct db **db);

/* DB_OK when a reader connection answers a query. */
enum db_result db_ping(struct db *db);

/* Writes are committed in groups (db.c: group commit): the writes that wait for the writer
 * while a COMMIT runs share the next transaction, one COMMIT and one fsync, and each is answered
 * after it. These count what was committed since db_open(). */
struct db_write_stats {
    uint64_t groups;        /* COMMITs of at least one write: one fsync of the WAL each */
    uint64_t writes;        /* writes committed in them */
    uint64_t failed_groups; /* groups whose COMMIT (or transaction) failed: all their writes */
    uint64_t largest_group; /* most writes one COMMIT committed */
};
void db_write_stats(struct db *db, struct db_write_stats *out);

/* True when url names PostgreSQL (postgres:// or postgresql://). */
bool db_is_pg_url(const char *url);
/* True when db keeps its metadata in PostgreSQL. */
bool db_is_pg(const struct db *db);

/* The schema version in force (PRAGMA user_version). */
int db_schema_version(const struct db *db);

/* The 32-byte server secret called name (e.g. "etag"), made at random by the first call and
 * kept in the database from then on, so that every restart (and every node) gets the same. */
enum db_result db_secret(struct db *db, const char *name, unsigned char out[32]);

/* A stable lower-case name for r ("ok", "busy", ...); static storage. */
const char *db_result_name(enum db_result r);

#endif
