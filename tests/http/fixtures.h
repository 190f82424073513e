/*
 * fixtures: what the HTTP tests of the data model (projects, entities, the index) share on top
 * of the harness: requests that assert their status, ETags, JSON comparison with the index's
 * arrays in name order, temporary files, and the JSON Schema validator of tests/tools run on a
 * file. Every request goes through th_request(), so it carries the server's admin token when
 * there is one. Failures fail the calling cmocka test. Not thread-safe.
 */
#ifndef TESTS_FIXTURES_H
#define TESTS_FIXTURES_H

#include <cjson/cJSON.h>
#include <stdbool.h>
#include <stddef.h>

#include "harness.h"

/* A printf into new memory; the caller frees it. */
char *tf_printf(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/* Sends method to path with json as the body (NULL: none; Content-Type application/json when
 * given) and header as one more request header ("If-Match: \"1.2\"", NULL: none), and fails
 * the test unless the answer has status want. The answer goes to *out when out is not NULL
 * (the caller frees it with th_response_free), else it is freed here. */
void tf_call(const struct th_server *s, const char *method, const char *path, const char *json,
             const char *header, long want, struct th_response *out);

/* POST /v1/projects {Name: name}, expecting 201. */
void tf_project(const struct th_server *s, const char *name);

/* PUT /v1/projects/<project>/index with json, expecting want (200 or a 4xx). */
void tf_put_index(const struct th_server *s, const char *project, const char *json, long want);

/* The response's ETag copied into buf; fails the test when there is none. */
const char *tf_etag(const struct th_response *r, char *buf, size_t n);

/* GET path (expecting 200) parsed as JSON; the ETag into etag (may be NULL, size 64). The
 * caller frees the document with cJSON_Delete. */
cJSON *tf_get_json(const struct th_server *s, const char *path, char *etag);

/* The member key of the JSON object doc; fails the test when there is none. */
const cJSON *tf_member(const cJSON *doc, const char *key);

/* The string member key of doc; fails the test when there is none or it is not a string. */
const char *tf_str(const cJSON *doc, const char *key);

/* Sorts the Materials, Metamaterials, Mappings and Textures arrays of an index by Name under
 * ASCII case folding, in place, so that two indexes compare as sets. */
void tf_index_sort(cJSON *index);

/* Fails the test, printing both, unless a and b are equal JSON (object members in any order,
 * array elements in order). what names the comparison in the message. */
void tf_assert_json_equal(const cJSON *a, const cJSON *b, const char *what);

/* Writes len bytes of text to a new temporary file whose path goes to path (size n). */
void tf_write_temp(const char *text, size_t len, char *path, size_t n);

/* Runs `node tests/tools/validate-schema.mjs openapi/material-index.schema.json file` from
 * $IDMAT_SOURCE_DIR and returns its exit status (0 valid, 1 invalid, 2 a broken check); its
 * output goes to *output (malloc'd, caller frees) when output is not NULL. Fails the test when
 * node or the validator cannot be run at all (`make tools` installs it). */
int tf_validate_index_file(const char *file, char **output);

/* The same for n files in one run of the validator (node starts once): valid[i] tells whether
 * files[i] passed. Returns 0 when all did, 1 when one did not. */
int tf_validate_index_files(const char *const *files, size_t n, bool *valid, char **output);

/* A small file system for full-disk tests: a tmpfs of size ("6m") mounted on a new temporary
 * directory, whose path goes to dir (size n). Skips the test (cmocka skip) where mounting is
 * not permitted. Undo with tf_tmpfs_unmount. */
void tf_tmpfs_mount(const char *size, char *dir, size_t n);
void tf_tmpfs_unmount(const char *dir);

/* Fills the file system of dir with dir/ballast, then gives leave_free bytes of it back.
 * The ballast's path goes to ballast (size n); unlinking it frees the space. */
/* head, n bytes of 'p', tail, as a new string (malloc'd, caller frees): a JSON body of about n
 * bytes, the padding inside a string of Extensions, say. */
char *tf_padded(const char *head, size_t n, const char *tail);

/* On a full disk (tf_fill_disk): PUTs doc as materials Big0, Big1, ... of project until one
 * answers 507 with Retry-After (SQLite may find free pages for the first ones), failing the
 * test on any other answer than 201 and 507, or when 8 writes found room. */
void tf_put_until_full(const struct th_server *s, const char *project, const char *doc);

void tf_fill_disk(const char *dir, size_t leave_free, char *ballast, size_t n);

#endif
