/*
 * Helpers for the database's unit tests: a temporary data directory made and removed, and one
 * value read on a reader connection. Include after <cmocka.h>.
 */
#ifndef DB_TEST_H
#define DB_TEST_H

#include <ftw.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>

#include "db_internal.h"
#include "db_store.h"

static inline int
dt_remove_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    return remove(path);
}

/* Makes a new directory /tmp/<prefix>-XXXXXX, its path into dir (n bytes); 0, or -1. */
static inline int
dt_make_dir(char *dir, size_t n, const char *prefix)
{
    snprintf(dir, n, "/tmp/%s-XXXXXX", prefix);
    return mkdtemp(dir) != NULL ? 0 : -1;
}

/* Removes dir and everything below it; 0, or -1 (nftw). */
static inline int
dt_remove_dir(const char *dir)
{
    return nftw(dir, dt_remove_entry, 8, FTW_DEPTH | FTW_PHYS);
}

/* sql prepared on a reader connection of db (into *conn) and stepped to its first row; fails
 * the test when there is no row. Give both back with dt_query_end(). */
static inline struct dbq *
dt_query_begin(struct db *db, const char *sql, struct dbc **conn)
{
    enum db_result r;
    *conn = db_reader_acquire(db, &r);
    assert_non_null(*conn);
    struct dbq *st = NULL;
    assert_int_equal(dbq_prepare_v2(*conn, sql, -1, &st, NULL), SQLITE_OK);
    assert_int_equal(dbq_step(st), SQLITE_ROW);
    return st;
}

static inline void
dt_query_end(struct db *db, struct dbc *conn, struct dbq *st)
{
    dbq_finalize(st);
    db_reader_release(db, conn);
}

/* The first column of the first row of sql, as an integer. */
static inline long long
dt_query_int(struct db *db, const char *sql)
{
    struct dbc *c;
    struct dbq *st = dt_query_begin(db, sql, &c);
    long long v = dbq_column_int64(st, 0);
    dt_query_end(db, c, st);
    return v;
}

/* A new directory /tmp/<prefix>-XXXXXX (into dir) with a database holding one public project
 * called name (into *project); 0, or -1. Undo with dt_close_project(). */
static inline int
dt_open_project(char *dir, size_t n, const char *prefix, struct db **db, const char *name,
                struct db_project *project)
{
    if (dt_make_dir(dir, n, prefix) != 0)
        return -1;
    char err[256];
    if (db_open(dir, NULL, db, err, sizeof err) != DB_OK)
        return -1;
    return db_project_create(*db, name, "", false, project) == DB_OK ? 0 : -1;
}

static inline int
dt_close_project(const char *dir, struct db **db, struct db_project *project)
{
    db_project_cleanup(project);
    db_close(db);
    return dt_remove_dir(dir);
}

/* The first column of the first row of sql, as text copied into buf (n bytes); returns buf. */
static inline const char *
dt_query_text(struct db *db, const char *sql, char *buf, size_t n)
{
    struct dbc *c;
    struct dbq *st = dt_query_begin(db, sql, &c);
    snprintf(buf, n, "%s", (const char *)dbq_column_text(st, 0));
    dt_query_end(db, c, st);
    return buf;
}

#endif
