/*
 * backend: what harness.c asks of the backend mode (harness.h, "Backend mode"): the stores of
 * the data directories, one fresh PostgreSQL database and S3 key prefix each, made on the
 * throwaway engines of the pg_server and s3_server fixtures and dropped when the harness is
 * done with them. Not thread-safe: called from the test thread only.
 */
#ifndef TESTS_HTTP_BACKEND_H
#define TESTS_HTTP_BACKEND_H

#include <stdbool.h>

/* For the idmatd command line args (after the binary's name): the --database and --blobs (NULL
 * in the mode pg: local blobs) to add, when args name a data directory (--data-dir) with a store,
 * made here for `serve` on a directory without one (a daemon's), and args name no store of their
 * own. False (and both NULL) otherwise, and always outside backend mode. The strings stay valid
 * until the store is forgotten. Fails the test when a store cannot be made. */
bool thb_store_flags(const char *const *args, const char **database, const char **blobs);

/* Gives the data directory dir the store of with (which must have one): a second node's. It
 * is not dropped with dir, only with with. Fails the test when it cannot. */
void thb_share(const char *dir, const char *with);

/* Whether the data directories a and b have one store (the same directory, or shared). */
bool thb_same_store(const char *a, const char *b);

/* The harness removed data_dir: its store (if any) is dropped, unless it is shared. */
void thb_forget(const char *data_dir);

/* At exit, once every daemon has stopped: drops every store left. */
void thb_cleanup(void);

/* Whether th_run_group() is running a group's tests (th_require_local_store skips the test
 * then, else the program). */
void thb_in_group(bool on);

#endif
