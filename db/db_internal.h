/*
 * db_internal: what the files of db/ share and nobody else sees: the connection handles and
 * the mapping of SQLite result codes (dbq.h speaks them on both engines). Only the files of db/
 * include this (it includes <sqlite3.h>).
 */
#ifndef DB_INTERNAL_H
#define DB_INTERNAL_H

#include <pthread.h>
#include "dbq.h"

#include "db.h"
#include "db_blobs.h"

/* Borrows a reader connection for the calling thread; returns NULL (and *result set) when none
 * can be opened. Give it back with db_reader_release() on every path. */
struct dbc *db_reader_acquire(struct db *db, enum db_result *result);
void db_reader_release(struct db *db, struct dbc *conn);

/* For tests: the writer connection itself, in autocommit (the open group, if any, is committed
 * first), until db_writer_unlock(). The server's writes go through db_write_begin(). */
struct dbc *db_writer_lock(struct db *db);
void db_writer_unlock(struct db *db);
/* For tests: how many threads wait in db_write_begin() (or db_writer_lock()) for the writer. */
unsigned db_writers_waiting(struct db *db);

/* Writes a sentence for an operator into err (NULL or errlen 0: nothing). */
void db_set_err(char *err, size_t errlen, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* The db_result for an SQLite result code (extended or primary). */
enum db_result db_result_of(int sqlite_rc);

/* The result of stepping a statement that should yield one row: DB_OK for a row, DB_NOT_FOUND
 * for none, the error otherwise. */
enum db_result db_row_result(int sqlite_rc);

/* The SQL for conn's engine where the dialects differ: SQLite's text, or PostgreSQL's. Names
 * are ASCII (R-NAME-1): SQLite's `x = y COLLATE NOCASE` is `lower(x) = lower(y)` there (the
 * unique indexes are on lower(name)), and its NOCASE order is `lower(x) COLLATE "C"`, byte
 * order of the folded names whatever the database's locale, so that pages and cursors are the
 * same on both engines. */
#define DB_SQL(conn, sqlite_sql, pg_sql) (dbc_dialect(conn) == DBQ_PG ? (pg_sql) : (sqlite_sql))

/* One integer from sql on conn (0 when no row), with text ?1 = arg when arg is not NULL; an
 * SQLite result code. */
int db_query_int(struct dbc *conn, const char *sql, const char *arg, int64_t *out);

/* Prepares (kept, as db_prepare) head "(?1, ..., ?cols), (...), ..." tail for n rows of cols
 * values each: one statement for many rows where a statement a row would cost a round trip a
 * row (PostgreSQL). */
enum db_result db_prepare_rows(struct dbc *conn, const char *head, int cols, size_t n,
                               const char *tail, struct dbq **st);

/* Steps an INSERT, UPDATE or DELETE ... RETURNING of one integer to its end: the value into
 * *value and true into *returned when a row came back (both may be NULL). Returns SQLITE_DONE or
 * the statement's failure, which SQLite may report only at the step after the row. */
int db_step_returning(struct dbq *st, int64_t *value, bool *returned);

/* Prepared statements are kept on their connection and reused: compiling SQL was a third of
 * the CPU of a cached image GET. db_prepare() hands out an idle statement of the same SQL
 * text on conn (reset, bindings cleared), or compiles one; db_finish() resets it for the next
 * user instead of finalizing it. A statement still in use is never handed out twice. */
int db_prepare(struct dbc *conn, const char *sql, struct dbq **st);
void db_finish(struct dbq *st);

/* Closes conn after finalizing every statement kept on it. */
void db_conn_close(struct dbc *conn);

/* Runs BEGIN IMMEDIATE / COMMIT / ROLLBACK on the writer. */
enum db_result db_exec(struct dbc *conn, const char *sql);

/* A write on the writer connection, all or nothing: db_write_begin() takes the writer and begins
 * the write (NULL and *r set when it cannot); db_write_end() keeps it when r is DB_OK, undoes it
 * otherwise, gives the writer back and returns the outcome once it is durable: DB_OK only after
 * the COMMIT of the write's group returned (DB_DANGLING when a deferred foreign key is left
 * violated; the COMMIT's failure when it failed). Writes are committed in groups (db.c): between
 * the two calls a thread must neither wait for another thread nor hold a lock another writer
 * may take, and the transaction is not the write's own (no BEGIN, COMMIT or ROLLBACK on w). */
struct dbc *db_write_begin(struct db *db, enum db_result *r);
/* db_write_begin() that does not wait for another thread's write: NULL and DB_BUSY then (also
 * while a group is open, whose COMMIT it would wait for); the write is committed alone, at its
 * db_write_end(), which waits for nothing but that COMMIT. */
struct dbc *db_write_try_begin(struct db *db, enum db_result *r);
enum db_result db_write_end(struct db *db, struct dbc *w, enum db_result r);

/* The search index's side of every write (search.c): which materials' facts to compute again,
 * on the writer w inside the write's transaction. */
enum db_reindex {
    DB_REINDEX_MATERIAL = 0, /* the material id */
    DB_REINDEX_METAMATERIAL, /* the materials whose Metamaterial is id */
    DB_REINDEX_PROJECT,      /* every material of project id */
    DB_REINDEX_MISSING,      /* every material without facts (id 0) */
};
enum db_result db_search_reindex(struct db *db, struct dbc *w, enum db_reindex scope, int64_t id);
/* Before material id (DB_REINDEX_MATERIAL) or every material of project id
 * (DB_REINDEX_PROJECT) is deleted: removes their words. The facts rows go with the entities
 * (a foreign key); the full-text rows cannot (a trigger may not write a virtual table while
 * the schema is untrusted), and an orphan would never match anyway (a search joins the facts),
 * but would take space. */
enum db_result db_search_forget(struct db *db, struct dbc *w, enum db_reindex scope, int64_t id);
/* After a project's visibility or title changed: copies them into its materials' facts. */
enum db_result db_search_project_changed(struct db *db, struct dbc *w, int64_t project_id);
/* db_options.search_facts (NULL: none); whether the schema has the index (0006). */
db_search_facts_fn *db_search_facts_of(const struct db *db);
bool db_search_ready(const struct db *db);

/* db_options.max_project_bytes (0: none). */
int64_t db_max_project_bytes(const struct db *db);

/* The blob store's part of struct db (blobs.c). */
struct db_blobstore {
    char *root;            /* <data-dir>/blobs */
    int lock_fd;           /* <data-dir>/blobs/.lock, flock()ed while a blob file is placed or
                              removed, so that `idmatd gc` and a server exclude each other */
    pthread_mutex_t lock;  /* the same between the threads of this process */
    bool ready;            /* opened: db_blobstore_close() has something to do */
    struct db_s3store *s3; /* NULL: the blobs are the files under root; else objects in S3 */
};

/* Creates <data_dir>/blobs and blobs/tmp (mode 0750) as needed and opens the lock file; with
 * blobs_url (an s3:// URL; NULL or "": local files) also opens the S3 store, checking that it
 * accepts our credentials. */
enum db_result db_blobstore_open(struct db_blobstore *bs, const char *data_dir,
                                 const char *blobs_url, uint64_t cache_bytes, char *err,
                                 size_t errlen);
void db_blobstore_close(struct db_blobstore *bs);
struct db_blobstore *db_blobstore(struct db *db);

/* The store lock: held around placing (rename) and removing (judge, then unlink) a blob file. */
void db_blobstore_lock(struct db_blobstore *bs);
void db_blobstore_unlock(struct db_blobstore *bs);

/* mkdir (mode 0750) that accepts an existing directory; *created (may be NULL) says whether it
 * made it. 0 or -1 (errno). */
int db_make_dir(const char *path, bool *created);

/* The store lock taken shared, by a writer of blobs that may run beside others (an S3 PUT): the
 * removers' db_blobstore_lock() excludes it, in this process and in others. *fd is the lock's
 * own descriptor, given back to db_blobstore_unlock_shared(); -1 when the lock file could not be
 * opened (the writer goes on unlocked, as without flock). */
void db_blobstore_lock_shared(struct db_blobstore *bs, int *fd);
void db_blobstore_unlock_shared(int fd);

/* Removes blob hex when it was last written at or before cutoff_ns (a file's mtime, an object's
 * Last-Modified), judged and removed under the store lock, so that a db_blob_commit() of the
 * same bytes is either before (the blob is young and stays) or after (it is written anew).
 * *removed and *bytes (may be NULL) say what went. DB_OK whether or not it went, DB_IO when it
 * could not be examined or removed. */
enum db_result db_blob_remove_if_old(struct db *db, const char *hex, int64_t cutoff_ns,
                                     bool *removed, uint64_t *bytes);

/* True when blob has been committed: its file (or object) is there with blob->bytes bytes. */
bool db_blob_committed(struct db *db, const struct db_blob *blob);

/* ---- the S3 store (blobs_s3.c) ---- */

/* Opens the store that url names (s3://...), its cache under <bs->root>/cache, and makes one
 * signed request: a refused credential, a missing bucket or an endpoint that does not answer
 * fails here with a sentence for the operator in err (never a secret). */
enum db_result db_s3store_open(struct db_s3store **out, const char *root, const char *url,
                               uint64_t cache_bytes, char *err, size_t errlen);
void db_s3store_free(struct db_s3store **s);
/* Stores tmp's bytes (validated by the caller: hex is their SHA-256) as the object of hex with a
 * PUT that returns once the object is stored, then keeps the file in the cache. tmp is left for
 * the caller to discard (its path is "" when the cache took it). *existed: the cache had it. */
enum db_result db_s3store_commit(struct db_blobstore *bs, struct db_blob_tmp *tmp, const char *hex,
                                 bool *existed);
/* db_blob_open() on the store: from the cache, else fetched (once for all who want it). */
enum db_result db_s3store_open_blob(struct db_s3store *s, const char *hex, int *fd,
                                    uint64_t *bytes);
/* The object's size and Last-Modified (ns) by HEAD; DB_NOT_FOUND when it is not there. */
enum db_result db_s3store_stat(struct db_s3store *s, const char *hex, uint64_t *bytes,
                               int64_t *mtime_ns);
/* Deletes the object and its cached copy (the caller holds the store lock). */
enum db_result db_s3store_delete(struct db_s3store *s, const char *hex);
/* The SHA-256 and length of the object's bytes, streamed from S3 (not through the cache). */
enum db_result db_s3store_hash(struct db_s3store *s, const char *hex, struct db_sha256 *hash,
                               uint64_t *bytes);
/* Receives each blob object of a listing: its name, size and Last-Modified. */
typedef enum db_result db_blob_each_fn(void *arg, const char *hex, uint64_t bytes,
                                       int64_t mtime_ns);
/* Lists the store's objects (ListObjectsV2 under its prefix); keys that are not blob names are
 * left alone. Stops at the first result of fn other than DB_OK, or once cancel is true. */
enum db_result db_s3store_each(struct db_s3store *s, db_blob_each_fn *fn, void *arg,
                               const atomic_bool *cancel);
/* Walks the tree root/ab/cd/<hex> (the local store, the S3 store's cache): fn gets every
 * regular file whose name matches its directories, with its size and mtime; other entries are
 * left alone. Stops at fn's first result other than DB_OK or once cancel (may be NULL) is true.
 * DB_IO when root cannot be read; *unreadable (may be NULL) counts subdirectories and files
 * that could not be examined. */
enum db_result db_blob_walk(const char *root, db_blob_each_fn *fn, void *arg,
                            const atomic_bool *cancel, uint64_t *unreadable);
void db_s3store_stats(struct db_s3store *s, struct db_blob_stats *out);
/* Trims the cache to its bound, least recently used first. */
void db_s3store_trim(struct db_s3store *s);
/* The key of blob hex ("PREFIX/ab/cd/<hex>"), for messages. */
void db_s3store_key(const struct db_s3store *s, const char *hex, char *buf, size_t len);

/* The modification time of sb in nanoseconds since the epoch. */
struct stat;
int64_t db_mtime_ns(const struct stat *sb);

/* fsync(2) of a directory, so that names made or removed in it are durable; 0 or -1 (errno). */
int db_fsync_dir(const char *path);

/* For tests only: when set, each group's COMMIT first calls it; an SQLite result code other than
 * SQLITE_OK fails the COMMIT with that code (the group is rolled back, as when the COMMIT's write
 * or fsync fails). */
extern int (*db_commit_fault)(void *arg);
extern void *db_commit_fault_arg;

/* For tests only: when set, db_gc() calls it with the path of each blob file it is about to
 * judge for removal (before it takes the store lock), so that a test can commit the same blob
 * again exactly there. */
extern void (*db_gc_before_remove)(void *arg, const char *path);
extern void *db_gc_before_remove_arg;

/* SHA-256 and length of everything in fd (read with pread from offset 0); DB_IO with *error set
 * when a read fails. */
enum db_result db_hash_fd(int fd, struct db_sha256 *hash, uint64_t *bytes, int *error);

/* Inserts the row of a blob that db_blob_commit() made durable, unless it exists; inside the
 * caller's write transaction on w. */
enum db_result db_blob_row_insert(struct dbc *w, const struct db_blob *blob);

/* db_index_replace inside the caller's write transaction on w (db_write_begin): the caller
 * commits or rolls back. Fills *changes (may be NULL). */
struct db_index_item;
struct db_conflict;
struct db_index_changes;
enum db_result db_index_replace_in(struct db *db, struct dbc *w, int64_t project_id,
                                   int64_t if_revision, const char *extensions,
                                   const struct db_index_item *items, size_t n_items,
                                   struct db_conflict *conflict, int64_t *new_revision,
                                   struct db_index_changes *changes);

#endif
