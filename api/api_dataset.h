/*
 * api_dataset: whole data sets in and out of a project, for PUT/GET .../dataset and the
 * offline `idmatd import` / `idmatd export`.
 *
 * Import (all or nothing): the archive (dataset/ds_archive.h: zip, tar, tar.gz; hostile
 * archives refused from their headers) is validated whole: its index JSON (or an
 * OpenConfiguration document, converted by model/idm_openconfig.h with every conversion a
 * warning) by the index rules, every `<Name>.tex` folder against the index's textures, every
 * file name, and every image through the upload's check sequence (api_image_check.h), on
 * `threads` threads. An image whose SHA-256 equals the stored one for its texture, map and
 * resolution is not decoded again. Blobs are made durable first, then ONE transaction
 * (db_dataset_commit) makes the data set visible; on any problem nothing changes and every
 * problem is listed with its archive entry and rule id. Nothing is extracted: entries are
 * streamed into blob temporary files in the data directory.
 *
 * Export: a zip of `index.json` (the index as GET .../index gives it) and
 * `<Texture>.tex/<file>` for every stored image, written as a stream.
 *
 * Thread-safe: calls share only ctx (read-only) and the database.
 */
#ifndef API_DATASET_H
#define API_DATASET_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>

#include "api.h"
#include "ds_archive.h"

struct cJSON;

/* Watched by another thread while an import runs (GET .../imports/{id}, a progress line). */
struct api_dataset_progress {
    atomic_size_t processed; /* archive entries done */
    atomic_size_t total;     /* archive entries, once the headers were read */
    atomic_bool cancel;      /* set to end the import early (nothing is committed then) */
};

struct api_dataset_options {
    bool merge;               /* merge mode; false: replace (the project becomes the set) */
    unsigned threads;         /* images checked at once; 0: 2 */
    struct ds_limits limits;  /* the archive's bounds */
    const char *archive_name; /* for messages; may be NULL */
};

/* What an import answers: status 200 with report, or a problem (status, rule, detail, errors:
 * [{entry, rule, message[, pointer]}]). The cJSON trees are the result's. */
struct api_dataset_result {
    int status;
    const char *rule; /* a single rule for the whole answer, or NULL */
    char detail[300];
    struct cJSON *errors;   /* problem: every fault found */
    struct cJSON *warnings; /* problem: the should-rules found so far; may be NULL */
    struct cJSON *report;   /* 200: counts, warnings, seconds */
    char retry_after[8];    /* "" or seconds to send as Retry-After */
};

/* Imports the archive open at fd (seekable; stays the caller's) into project. progress may be
 * NULL. Fills *out (api_dataset_result_cleanup frees it). */
void api_dataset_import(const struct api_ctx *ctx, const char *project, int fd,
                        const struct api_dataset_options *options,
                        struct api_dataset_progress *progress, struct api_dataset_result *out);

void api_dataset_result_cleanup(struct api_dataset_result *r);

/* Which stored images an export takes: a bit per resolution (1 low, 2 std, 4 high) and per
 * format (1 jpeg, 2 png, 4 webp); 0 means all. */
struct api_dataset_filter {
    unsigned res, format;
};

/* Parses "low,std,high" / "jpg,png,webp" into *f; false (with the bad word in bad) when a
 * word is not one of them. NULL strings leave that part at "all". */
bool api_dataset_filter_parse(const char *res, const char *format, struct api_dataset_filter *f,
                              char *bad, size_t badlen);

struct api_export;

/* Starts an export of project (id and stored name): the zip is produced by api_export_read
 * pieces at a time. *out: free with api_export_free. DB results on failure. */
enum db_result api_export_new(const struct api_ctx *ctx, int64_t project_id, const char *project,
                              const struct api_dataset_filter *filter, struct api_export **out);

/* Up to max bytes of the zip into buf: the count, 0 at the end, -1 on a failure (a blob
 * missing, the project changed meanwhile, memory). Reads one entry at a time. */
long api_export_read(struct api_export *e, char *buf, size_t max);

/* How many entries (index + images) the export holds, and how many were written so far. */
size_t api_export_total(const struct api_export *e);
size_t api_export_done(const struct api_export *e);

void api_export_free(struct api_export **e);

/* ---- imports started with ?async=1 -------------------------------------------------------- */

/* The server's asynchronous imports: a queue run by its own workers, and the records of the
 * last API_IMPORTS_KEPT imports (in memory: a restart forgets them, and an import a restart
 * cut short left the project as it was). Thread-safe. */
#define API_IMPORTS_KEPT 100
struct api_imports;

/* workers threads run queued imports; queue of them may wait. NULL on failure. */
struct api_imports *api_imports_new(unsigned workers, unsigned queue);

/* Cancels the running imports (nothing of them is committed), answers the queued ones as
 * failed, joins the workers and frees everything; sets *im NULL. NULL-safe. */
void api_imports_free(struct api_imports **im);

#endif
