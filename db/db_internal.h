/*
 * db_internal: what the files of db/ share and nobody else sees: the connection handles and
 * the mapping of SQLite result codes. Only the files of db/ include this (it includes <sqlite3.h>).
 */
#ifndef DB_INTERNAL_H
#define DB_INTERNAL_H

#include <pthread.h>
#include <sqlite3.h>

#include "db.h"

/* Borrows a reader connection for the calling thread; returns NULL (and *result set) when none
 * can be opened. Give it back with db_reader_release() on every path. */
sqlite3 *db_reader_acquire(struct db *db, enum db_result *result);
void db_reader_release(struct db *db, sqlite3 *conn);

/* Takes the writer connection; only one thread holds it at a time. */
sqlite3 *db_writer_lock(struct db *db);
void db_writer_unlock(struct db *db);

/* The db_result for an SQLite result code (extended or primary). */
enum db_result db_result_of(int sqlite_rc);

/* Runs BEGIN IMMEDIATE / COMMIT / ROLLBACK on the writer. */
enum db_result db_exec(sqlite3 *conn, const char *sql);

#endif
