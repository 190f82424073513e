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
 * `<Texture>.tex/<file>` for every stored image (and, when asked for, derivatives), written
 * as a stream by an export worker (see api_export_start).
 *
 * Thread-safe: calls share only ctx (read-only) and the database.
 */
#ifndef API_DATASET_H
#define API_DATASET_H

#include <stdatomic.h>
#include <stdbool.h>
#include <stdint.h>
#include <sys/types.h>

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

/* Which images an export takes: a bit per resolution (1 low, 2 std, 4 high), and one format
 * (1 jpeg, 2 png, 4 webp, or 0). Both 0: every stored image as stored, nothing derived.
 * Otherwise, for every map of a texture that has at least one stored image, every chosen
 * resolution (res 0: those stored for that map), each once (a data set holds one image per map
 * and resolution, R-TEX-5), as GET .../textures/{t}/images/<map>_<res>.<ext> answers it in the
 * chosen format (format 0: as GET .../images/<map>_<res> answers without Accept: the stored
 * image of that resolution, else a derivative in its source's format): the stored image when it
 * is exactly that, else the derivative, made once by the derivative pool and kept in its cache.
 * A map without any stored image has nothing to be made from: it is left out, as its GET is
 * 404; so is a derivative that cannot be made in the format (its GET is 422). */
struct api_dataset_filter {
    unsigned res, format;
};

/* Parses res ("low,std,high", any of them, any case) and format (one of jpg, jpeg, png, webp)
 * into *f; NULL strings leave that part at 0. False with the parameter at fault in *param and
 * a sentence in why. */
bool api_dataset_filter_parse(const char *res, const char *format, struct api_dataset_filter *f,
                              const char **param, char *why, size_t whylen);

/* The zip's entries: `index.json` (the text of GET .../index, deflated, its size written after
 * it), then the textures by name, each one's images by map, then resolution (low, std, high),
 * stored. Every entry has one mtime, so that one project at one
 * revision gives the same bytes, over HTTP and offline (with the same encoder settings).
 * Memory is bounded by a page of entities and one chunk of a blob, whatever the project's
 * size. A project written to while it is exported ends the export with a failure (a cut zip,
 * never a mix of two revisions). */

/* Writes the whole zip of project (id and stored name) to write, on the calling thread (the
 * offline `idmatd export`); derivatives are made by ctx->derive, which must be set when the
 * filter asks for any. *done (may be NULL) counts the entries written. True when the zip was
 * written whole. */
bool api_export_write(const struct api_ctx *ctx, int64_t project_id, const char *project,
                      const struct api_dataset_filter *filter, ds_write_fn write, void *arg,
                      atomic_size_t *done);

/* The export workers of the server: each makes one export's zip into a bounded buffer that
 * the HTTP response drains, so that neither the index, the blobs nor a derivative is read or
 * made on an I/O thread. An export is started only on an idle worker (none queue). */
struct api_work_pool_stats;
struct api_export_pool;
struct api_export_pool *api_export_pool_new(unsigned workers);
/* Ends the running exports (their readers see a failure; an export outlives the pool until its
 * reader lets go), joins the workers and frees the pool; sets *pool NULL. NULL-safe. Call
 * before the connections of the server close, and before ctx->derive is freed. */
void api_export_pool_free(struct api_export_pool **pool);
/* Counters for /metrics (queued is always 0: nothing waits for a worker). */
struct api_work_pool_stats *api_export_pool_stats(struct api_export_pool *pool);

struct api_export;

/* Starts the export on an idle worker of ctx->exports. NULL when every worker is busy (*busy
 * set: answer 503) or out of memory. The reader frees it with api_export_release. */
struct api_export *api_export_start(const struct api_ctx *ctx, int64_t project_id,
                                    const char *project, const struct api_dataset_filter *filter,
                                    bool *busy);

/* Up to max bytes of the zip into buf: the count, API_READ_END at its end, API_READ_ERROR on a
 * failure (a blob missing, the project changed meanwhile, memory), API_READ_WAIT when the
 * worker has not made the next bytes yet (then api_export_arm). Called by one reader thread. */
ssize_t api_export_read(struct api_export *e, char *buf, size_t max);

/* True when bytes (or the end) are ready now; else wake(arg) is called once, from the worker,
 * when they are. */
bool api_export_arm(struct api_export *e, void (*wake)(void *arg), void *arg);

/* The reader lets go (done, or the client went away): a worker still writing stops at its
 * next chunk; the last of the two frees everything. Sets *e NULL. NULL-safe. */
void api_export_release(struct api_export **e);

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
