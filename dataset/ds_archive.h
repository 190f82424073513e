/*
 * ds_archive: IDM-3D.Material data sets as archives (R-IDX-1, R-TEX-5): a reader that takes a
 * zip, tar or gzip-compressed tar FILE (the server streams a request body to a temporary file
 * first), validates the whole archive from its headers before the caller sees a byte of data,
 * and then streams entries into caller-supplied sinks; and a writer that streams a zip to a
 * caller's write callback. Nothing here touches the file system beyond reading the archive:
 * entries are data, never paths to extract to. Built on libarchive (zip and tar formats, gzip
 * filter only; zip read through its central directory).
 *
 * Why its own folder (idmat_dataset): it is neither HTTP (api/, server/) nor a pure rule
 * (model/ does no I/O) nor pixels; the server (PUT/GET .../dataset) and the offline
 * `idmatd import/export` both link it. It depends on imaging/ (img_name_parse, the spec's file
 * names) and model/ (idm_name_check, UTF-8 check) only.
 *
 * Layout the reader understands, after normalising names (leading "./", empty and "."
 * segments removed) and stripping one top-level folder when every entry sits under it (and it is
 * not itself a `<Name>.tex` folder):
 *   <any>.json            DS_ENTRY_INDEX: the index; exactly one is required (R-API-ARCHIVE-INDEX)
 *   <Name>.tex/<file>     DS_ENTRY_TEXTURE when Name is a valid entity name (R-NAME-1) and file
 *                         a spec image name `<map>_<res>.<ext>` (R-TEX-5), any case
 *   __MACOSX/..., .DS_Store, Thumbs.db, desktop.ini, any segment starting "._":
 *                         DS_ENTRY_IGNORED (what archivers add on their own)
 *   anything else         DS_ENTRY_OTHER: the caller decides (an OpenConfiguration map path
 *                         such as `IG/Beds/Eiche.tex/standard.jpeg`, or a stray file to warn of)
 * Directories are never yielded.
 *
 * Refusals (each a struct ds_problem, all found listed up to a bound):
 *   R-API-ARCHIVE-FORMAT    not zip or tar(.gz), unreadable, encrypted, a header that changed
 *                           between passes
 *   R-API-ARCHIVE-PATH      empty name, absolute ("/x", "C:x"), "..", a backslash, a control
 *                           character or DEL, invalid UTF-8, longer than DS_PATH_MAX
 *   R-API-ARCHIVE-LINK      a symbolic or hard link
 *   R-API-ARCHIVE-TYPE      a device, fifo or socket: not a regular file or directory
 *   R-API-ARCHIVE-DUPLICATE a file name given twice, also when differing only in ASCII case
 *   R-API-ARCHIVE-ENTRIES   more than max_entries entries
 *   R-API-ARCHIVE-BYTES     more than max_bytes expanded, by declared sizes, or while streaming
 *                           by actual bytes; an entry yielding more than its declared size
 *   R-API-ARCHIVE-RATIO     expanded / archive size over max_ratio (declared and actual), and per
 *                           entry actual / compressed bytes read, once over ratio_floor bytes
 *   R-API-ARCHIVE-INDEX     no index JSON, or more than one
 * -FORMAT, -ENTRIES, -BYTES and -RATIO stop the validation where they are found (so that its
 * work stays within the limits); the index and duplicate rules are then not checked. All other
 * problems are collected over the whole archive.
 * The server answers 413 for -BYTES and 422 for all others.
 *
 * Thread-safety: a reader or writer is used by one thread at a time; separate ones are
 * independent (libarchive keeps no shared state).
 */
#ifndef DS_ARCHIVE_H
#define DS_ARCHIVE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "img_check.h"

enum ds_result {
    DS_OK = 0,
    DS_REFUSED, /* the archive breaks a rule: the problem list says which and where */
    DS_SINK,    /* the caller's sink or callback asked to stop */
    DS_IO,      /* the archive file could not be opened or read (not the archive's fault) */
    DS_NOMEM,   /* out of memory */
    DS_BADARG,  /* a NULL or unusable argument: a bug in the caller */
};

#define DS_RULE_FORMAT "R-API-ARCHIVE-FORMAT"
#define DS_RULE_PATH "R-API-ARCHIVE-PATH"
#define DS_RULE_LINK "R-API-ARCHIVE-LINK"
#define DS_RULE_TYPE "R-API-ARCHIVE-TYPE"
#define DS_RULE_DUPLICATE "R-API-ARCHIVE-DUPLICATE"
#define DS_RULE_ENTRIES "R-API-ARCHIVE-ENTRIES"
#define DS_RULE_BYTES "R-API-ARCHIVE-BYTES"
#define DS_RULE_RATIO "R-API-ARCHIVE-RATIO"
#define DS_RULE_INDEX "R-API-ARCHIVE-INDEX"

/* Defaults of --max-archive-entries, --max-archive-bytes, --max-archive-ratio. 100 000 entries
 * holds a catalogue of ~15 000 textures with every map and resolution; 16 GiB a large fabric
 * collection at 4K; textures are already compressed (ratio ~1) and index JSON deflates ~10:1,
 * so 100 only stops bombs. The ratio applies once expanded bytes exceed ratio_floor, so that a
 * small, highly compressible index alone is never refused. */
#define DS_MAX_ENTRIES_DEFAULT 100000u
#define DS_MAX_BYTES_DEFAULT (16ull << 30)
#define DS_MAX_RATIO_DEFAULT 100.0
#define DS_RATIO_FLOOR_DEFAULT (16ull << 20)
#define DS_PROBLEMS_MAX_DEFAULT 100u

/* Longest entry name accepted, in bytes, before normalising. */
#define DS_PATH_MAX 1024
/* Largest chunk a sink is given. */
#define DS_CHUNK 65536

struct ds_limits {
    uint64_t max_entries; /* entries of any kind, directories included */
    uint64_t max_bytes;   /* sum of the entries' sizes */
    double max_ratio;     /* expanded bytes per archive byte; per entry per compressed byte */
    uint64_t ratio_floor; /* the ratio is only checked above this many expanded bytes */
};

/* Fills limits with the defaults above. */
void ds_limits_default(struct ds_limits *limits);

struct ds_problem {
    char *entry;      /* the entry's name as in the archive (made printable: control bytes as
                         '?'), "" for the archive as a whole; owned by the list */
    const char *rule; /* DS_RULE_*, static storage */
    char *message;    /* English, one sentence; owned by the list */
};

/* Problems in the order found, at most max listed (the rest only counted in total). Storage the
 * caller owns: ds_problems_init, then ds_problems_cleanup. */
struct ds_problems {
    struct ds_problem *items;
    size_t count, cap;
    size_t total; /* found, also those not listed */
    size_t max;
    bool nomem; /* a problem was lost to out of memory */
};

/* max 0 means DS_PROBLEMS_MAX_DEFAULT. */
void ds_problems_init(struct ds_problems *p, size_t max);
void ds_problems_cleanup(struct ds_problems *p);

enum ds_entry_kind {
    DS_ENTRY_INDEX,
    DS_ENTRY_TEXTURE,
    DS_ENTRY_IGNORED,
    DS_ENTRY_OTHER,
};

/* One file entry of a validated archive. The strings belong to the reader and stay valid until
 * ds_reader_free. */
struct ds_entry {
    size_t ordinal;       /* position among the yielded entries, 0-based, archive order */
    const char *original; /* the name as in the archive */
    const char *path;     /* normalised, the wrapping folder stripped: "Oak.tex/diffuse_std.jpg" */
    enum ds_entry_kind kind; /* see the header comment */
    const char *texture;     /* DS_ENTRY_TEXTURE: "Oak" (as spelt in the archive); else NULL */
    struct img_name file;    /* DS_ENTRY_TEXTURE: the parsed file name; else zeroed */
    uint64_t size;           /* declared size in bytes */
};

struct ds_reader;

/*
 * Opens the archive file at path (or the open descriptor fd, which stays the caller's and must
 * be seekable and not be used by the caller while the reader lives) and validates it from its
 * headers (one pass; for tar.gz that decompresses the whole, for zip it reads the central
 * directory). limits NULL: the defaults. Every problem found goes to problems. Returns DS_OK and
 * *out (free with ds_reader_free), or DS_REFUSED (problems listed, *out NULL), DS_IO, DS_NOMEM,
 * DS_BADARG.
 */
enum ds_result ds_reader_open(const char *path, const struct ds_limits *limits,
                              struct ds_problems *problems, struct ds_reader **out);
enum ds_result ds_reader_open_fd(int fd, const struct ds_limits *limits,
                                 struct ds_problems *problems, struct ds_reader **out);

/* Frees the reader and sets *r to NULL; NULL and *r NULL are fine. */
void ds_reader_free(struct ds_reader **r);

/* The validated file entries (directories left out), in archive order; valid until free. */
size_t ds_reader_count(const struct ds_reader *r);
const struct ds_entry *ds_reader_entry(const struct ds_reader *r, size_t i);
/* The index JSON's entry (there is exactly one). */
const struct ds_entry *ds_reader_index(const struct ds_reader *r);
/* The wrapping folder that was stripped ("Lieferung-2024"), or NULL. */
const char *ds_reader_wrapper(const struct ds_reader *r);

/* A sink for entry data: chunks of at most DS_CHUNK bytes, in order. Return false to stop. */
typedef bool (*ds_sink_fn)(void *ctx, const void *data, size_t len);

enum ds_each {
    DS_EACH_NEXT, /* go on with the next entry */
    DS_EACH_STOP, /* end the pass now, successfully (e.g. the index was all that was wanted) */
};

/* Called per file entry during ds_reader_each; may call ds_reader_data once for this entry. */
typedef enum ds_each (*ds_entry_fn)(void *ctx, struct ds_reader *r, const struct ds_entry *e);

/*
 * One pass over the archive in archive order, calling fn for every file entry (ignored ones
 * too: the caller may skip them). May be called again for another pass (the index first, then
 * the textures: for tar.gz each pass decompresses again, for zip skipping is a seek). Returns
 * DS_OK, DS_SINK (a sink said stop), DS_REFUSED (a limit broken while streaming, or the archive
 * no longer matching its first pass: problems tells; the caller must then discard everything
 * it took from this archive), DS_IO, DS_NOMEM.
 */
enum ds_result ds_reader_each(struct ds_reader *r, ds_entry_fn fn, void *ctx,
                              struct ds_problems *problems);

/*
 * Streams the current entry's data (only inside fn of ds_reader_each, once per entry) to sink,
 * counting actual bytes against the entry's declared size, max_bytes and max_ratio. Returns
 * DS_OK, DS_SINK, DS_REFUSED (a limit broken, or the data corrupt or shorter than declared:
 * problem added; ds_reader_each then ends with DS_REFUSED), DS_NOMEM, DS_BADARG.
 */
enum ds_result ds_reader_data(struct ds_reader *r, ds_sink_fn sink, void *ctx);

/* ---- writer --------------------------------------------------------------------------- */

/* Receives the zip's bytes in order. Return false to fail the write (the client went away). */
typedef bool (*ds_write_fn)(void *ctx, const void *data, size_t len);

/* Fills buf with up to cap bytes of an entry's data; returns the count, 0 at the end, -1 on an
 * error. */
typedef long (*ds_source_fn)(void *ctx, void *buf, size_t cap);

enum ds_method {
    DS_STORE,   /* images: already compressed */
    DS_DEFLATE, /* the index JSON */
};

struct ds_writer;

#define DS_SIZE_UNKNOWN UINT64_MAX

/* A zip written entry by entry to write; mtime (seconds since the epoch) is given to every
 * entry, so that the same data set gives the same bytes. *out: free with ds_writer_free. */
enum ds_result ds_writer_new(ds_write_fn write, void *ctx, int64_t mtime, struct ds_writer **out);

/* Adds a regular file entry path ("Oak.tex/diffuse_std.jpg") of exactly size bytes, pulled from
 * source in chunks; a source that yields more or fewer bytes fails the entry (DS_IO). size
 * DS_SIZE_UNKNOWN (DS_DEFLATE only): whatever source yields, its sizes written after the data
 * (a text made while it is written, the index, needs no first pass to count it). path must
 * be a relative name without "..", backslashes or control characters (DS_BADARG otherwise).
 * Returns DS_OK, DS_SINK (write said stop), DS_IO, DS_NOMEM, DS_BADARG. After a failure the
 * writer only accepts ds_writer_free. */
enum ds_result ds_writer_add(struct ds_writer *w, const char *path, uint64_t size,
                             enum ds_method method, ds_source_fn source, void *ctx);

/* Writes the central directory. Returns DS_OK, DS_SINK, DS_IO. */
enum ds_result ds_writer_finish(struct ds_writer *w);

/* Frees the writer (without finishing it) and sets *w to NULL. */
void ds_writer_free(struct ds_writer **w);

/* The English sentence for a result, static storage. */
const char *ds_result_message(enum ds_result result);

#endif
