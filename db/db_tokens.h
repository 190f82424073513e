/*
 * db_tokens: bearer tokens. A token's secret ("idmat_" and 32 base64url characters, 192 bits
 * from the OS random source) is shown once, when it is created; the database keeps only its
 * SHA-256, so a copy of the database gives nobody access. Thread-safe (see db.h).
 */
#ifndef DB_TOKENS_H
#define DB_TOKENS_H

#include <stdbool.h>
#include <stdint.h>

#include "db.h"

#define DB_TOKEN_PREFIX "idmat_"
#define DB_TOKEN_SECRET_MAX 64

/* read < write < admin, each including the ones before. metrics stands aside: it reads
 * GET /metrics (which admin may too) and includes nothing else, so that a Prometheus scraper
 * holds no right to any project. */
enum db_scope { DB_SCOPE_READ = 1, DB_SCOPE_WRITE, DB_SCOPE_ADMIN, DB_SCOPE_METRICS };

/* "read", "write", "admin", "metrics"; static storage. */
const char *db_scope_name(enum db_scope scope);
/* The scope for its name; false when unknown. */
bool db_scope_of(const char *name, enum db_scope *out);
/* True when a token of scope have may do what needs scope need. */
bool db_scope_includes(enum db_scope have, enum db_scope need);

struct db_token {
    int64_t id;
    char label[129];
    enum db_scope scope;
    int64_t project_id; /* 0: every project */
    char project[129];  /* the project's name, "" for every project */
    int64_t created_at;
    int64_t expires_at; /* 0: never */
    int64_t revoked_at; /* 0: not revoked */
};

/* Creates a token; project NULL binds it to every project (DB_NOT_FOUND when the project
 * does not exist); expires_at 0 = never. The secret goes to secret (only there, only now). */
enum db_result db_token_create(struct db *db, enum db_scope scope, const char *project,
                               const char *label, int64_t expires_at,
                               char secret[DB_TOKEN_SECRET_MAX], struct db_token *out);

/* Finds the token whose secret this is (revoked and expired ones too: the caller decides).
 * DB_NOT_FOUND for an unknown secret. */
enum db_result db_token_lookup(struct db *db, const char *secret, struct db_token *out);

/* Calls fn for every token, newest first; project_id > 0 keeps that project's only. */
typedef void db_token_fn(void *arg, const struct db_token *t);
enum db_result db_token_list(struct db *db, int64_t project_id, db_token_fn *fn, void *arg);

/* Marks the token revoked (idempotent). DB_NOT_FOUND when there is no such id. */
enum db_result db_token_revoke(struct db *db, int64_t id, struct db_token *out);

/* How many tokens were ever made (revoked ones count). */
enum db_result db_token_count(struct db *db, int64_t *count);

#endif
