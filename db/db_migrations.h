/*
 * db_migrations: the schema migrations compiled into the binary (generated from
 * migrations/NNNN_name.sql by cmake/embed.cmake) and the record type db_open() takes.
 */
#ifndef DB_MIGRATIONS_H
#define DB_MIGRATIONS_H

#include <stddef.h>

struct db_migration {
    int version;      /* 1, 2, 3, ...: becomes PRAGMA user_version once applied */
    const char *name; /* the file name's part after NNNN_ */
    const char *sql;  /* one or more statements, NUL-terminated */
};

extern const struct db_migration db_embedded_migrations[];
extern const size_t db_embedded_migrations_count;
/* The same for PostgreSQL (migrations/postgres/NNNN_name.sql). */
extern const struct db_migration db_embedded_pg_migrations[];
extern const size_t db_embedded_pg_migrations_count;

#endif
