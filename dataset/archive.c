/* Data-set archives on libarchive: validation pass, streaming passes, zip writer; see
 * ds_archive.h. */
#include "ds_archive.h"
#include "idm_json.h"
#include "idm_name.h"

#include <archive.h>
#include <archive_entry.h>
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#if defined(__GNUC__)
#define DS_PRINTF(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define DS_PRINTF(fmt, args)
#endif

/* ---- problems ------------------------------------------------------------------------- */

void
ds_limits_default(struct ds_limits *limits)
{
    limits->max_entries = DS_MAX_ENTRIES_DEFAULT;
    limits->max_bytes = DS_MAX_BYTES_DEFAULT;
    limits->max_ratio = DS_MAX_RATIO_DEFAULT;
    limits->ratio_floor = DS_RATIO_FLOOR_DEFAULT;
}

void
ds_problems_init(struct ds_problems *p, size_t max)
{
    memset(p, 0, sizeof *p);
    p->max = max ? max : DS_PROBLEMS_MAX_DEFAULT;
}

void
ds_problems_cleanup(struct ds_problems *p)
{
    for (size_t i = 0; i < p->count; i++) {
        free(p->items[i].entry);
        free(p->items[i].message);
    }
    free(p->items);
    size_t max = p->max;
    ds_problems_init(p, max);
}

/* A name for a message: control bytes as '?', at most 256 bytes. */
static char *
printable(const char *s)
{
    size_t n = s ? strnlen(s, 256) : 0;
    char *out = malloc(n + 1);
    if (!out)
        return NULL;
    for (size_t i = 0; i < n; i++)
        out[i] = ((unsigned char)s[i] < 0x20 || s[i] == 0x7f) ? '?' : s[i];
    out[n] = '\0';
    return out;
}

static void problem_add(struct ds_problems *p, const char *entry, const char *rule, const char *fmt,
                        ...) DS_PRINTF(4, 5);

static void
problem_add(struct ds_problems *p, const char *entry, const char *rule, const char *fmt, ...)
{
    p->total++;
    if (p->count >= p->max)
        return;
    if (p->count == p->cap) {
        size_t cap = p->cap ? 2 * p->cap : 8;
        struct ds_problem *grown = realloc(p->items, cap * sizeof *grown);
        if (!grown) {
            p->nomem = true;
            return;
        }
        p->items = grown;
        p->cap = cap;
    }
    char msg[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    struct ds_problem *it = &p->items[p->count];
    it->entry = printable(entry ? entry : "");
    it->message = strdup(msg);
    it->rule = rule;
    if (!it->entry || !it->message) {
        free(it->entry);
        free(it->message);
        p->nomem = true;
        return;
    }
    p->count++;
}

const char *
ds_result_message(enum ds_result result)
{
    switch (result) {
    case DS_OK:
        return "done";
    case DS_REFUSED:
        return "the archive breaks a rule";
    case DS_SINK:
        return "stopped by the receiver";
    case DS_IO:
        return "the archive file could not be read or written";
    case DS_NOMEM:
        return "out of memory";
    case DS_BADARG:
        return "bad argument";
    }
    return "unknown result";
}

/* ---- names ---------------------------------------------------------------------------- */

/* Why name is refused (a sentence), or NULL; on success *out is the normalised name (leading
 * "./", "." and empty segments removed, no trailing '/'), malloc'd. */
static const char *
normalise(const char *name, char **out)
{
    *out = NULL;
    size_t len = strlen(name);
    if (len == 0)
        return "the entry has an empty name";
    if (len > DS_PATH_MAX)
        return "the entry name is longer than 1024 bytes";
    if (!idm_json_utf8_valid(name, len))
        return "the entry name is not valid UTF-8";
    for (size_t i = 0; i < len; i++) {
        unsigned char c = (unsigned char)name[i];
        if (c < 0x20 || c == 0x7f)
            return "the entry name contains a control character";
        if (c == '\\')
            return "the entry name contains a backslash";
    }
    if (name[0] == '/')
        return "the entry name is an absolute path";
    if (len >= 2 && name[1] == ':' &&
        ((name[0] >= 'A' && name[0] <= 'Z') || (name[0] >= 'a' && name[0] <= 'z')))
        return "the entry name starts with a drive letter";
    char *buf = malloc(len + 1);
    if (!buf)
        return NULL; /* reported as out of memory by the caller: *out stays NULL */
    size_t o = 0;
    for (const char *s = name; *s;) {
        const char *e = strchr(s, '/');
        size_t n = e ? (size_t)(e - s) : strlen(s);
        if (n == 2 && s[0] == '.' && s[1] == '.') {
            free(buf);
            return "the entry name contains a '..' segment";
        }
        if (n > 0 && !(n == 1 && s[0] == '.')) {
            if (o)
                buf[o++] = '/';
            memcpy(buf + o, s, n);
            o += n;
        }
        s += n;
        if (*s == '/')
            s++;
    }
    buf[o] = '\0';
    *out = buf;
    return NULL;
}

/* What archivers add on their own: __MACOSX/, AppleDouble "._x", .DS_Store, Thumbs.db. */
static bool
is_junk(const char *path)
{
    for (const char *s = path; *s;) {
        const char *e = strchr(s, '/');
        size_t n = e ? (size_t)(e - s) : strlen(s);
        if ((n == 8 && strncmp(s, "__MACOSX", 8) == 0) || (n >= 2 && s[0] == '.' && s[1] == '_'))
            return true;
        if (!e)
            return strcasecmp(s, ".DS_Store") == 0 || strcasecmp(s, "Thumbs.db") == 0 ||
                   strcasecmp(s, "desktop.ini") == 0;
        s = e + 1;
    }
    return false;
}

static bool
ends_with_ci(const char *s, size_t n, const char *suffix)
{
    size_t m = strlen(suffix);
    return n >= m && strncasecmp(s + n - m, suffix, m) == 0;
}

/* ---- reader --------------------------------------------------------------------------- */

/* What the first pass keeps of an entry beyond struct ds_entry. */
struct record {
    struct ds_entry e;
    char *original;
    char *norm; /* normalised, before stripping; path points into it */
    char *texture;
    bool junk;
    bool size_known;
};

struct ds_reader {
    int fd;
    bool own_fd;
    struct ds_limits lim;
    uint64_t archive_size;
    struct record *recs;
    size_t count, cap;
    size_t index_at;
    char *wrapper;
    /* pass state */
    struct archive *a;
    struct record *cur;
    bool cur_taken;
    uint64_t pass_bytes;
    struct ds_problems *problems;
    bool refused;
    bool stopped; /* a sink said stop */
    char *buf;
};

static struct archive *
open_archive(int fd)
{
    if (lseek(fd, 0, SEEK_SET) != 0)
        return NULL;
    struct archive *a = archive_read_new();
    if (!a)
        return NULL;
    archive_read_support_filter_gzip(a);
    archive_read_support_format_tar(a);
    archive_read_support_format_zip_seekable(a);
    if (archive_read_open_fd(a, fd, DS_CHUNK) != ARCHIVE_OK) {
        /* The format bid failed; the first header read reports it. */
    }
    return a;
}

static bool
format_allowed(struct archive *a)
{
    int f = archive_format(a) & ARCHIVE_FORMAT_BASE_MASK;
    return f == ARCHIVE_FORMAT_ZIP || f == ARCHIVE_FORMAT_TAR;
}

static int
rec_cmp(const void *x, const void *y)
{
    const struct record *const *a = x, *const *b = y;
    int r = strcasecmp((*a)->e.path, (*b)->e.path);
    return r ? r : ((*a)->e.ordinal > (*b)->e.ordinal) - ((*a)->e.ordinal < (*b)->e.ordinal);
}

static void
rec_free(struct record *r)
{
    free(r->original);
    free(r->norm);
    free(r->texture);
}

void
ds_reader_free(struct ds_reader **rp)
{
    if (!rp || !*rp)
        return;
    struct ds_reader *r = *rp;
    for (size_t i = 0; i < r->count; i++)
        rec_free(&r->recs[i]);
    free(r->recs);
    free(r->wrapper);
    free(r->buf);
    if (r->a)
        archive_read_free(r->a);
    if (r->own_fd)
        close(r->fd);
    free(r);
    *rp = NULL;
}

/* Strips the wrapper, classifies, finds duplicates and the index. False when out of memory. */
static bool
classify(struct ds_reader *r, struct ds_problems *p)
{
    /* One top-level folder holding everything but junk, and not itself a texture folder. */
    const char *first = NULL;
    size_t first_len = 0;
    bool wrapped = r->count > 0;
    for (size_t i = 0; i < r->count && wrapped; i++) {
        const struct record *rec = &r->recs[i];
        if (rec->junk)
            continue;
        const char *slash = strchr(rec->norm, '/');
        if (!slash) {
            wrapped = false;
            break;
        }
        size_t n = (size_t)(slash - rec->norm);
        if (!first) {
            first = rec->norm;
            first_len = n;
        } else if (n != first_len || strncmp(first, rec->norm, n) != 0) {
            wrapped = false;
        }
    }
    if (wrapped && first && !ends_with_ci(first, first_len, ".tex")) {
        r->wrapper = strndup(first, first_len);
        if (!r->wrapper)
            return false;
    }
    size_t wl = r->wrapper ? strlen(r->wrapper) : 0;
    size_t indexes = 0;
    for (size_t i = 0; i < r->count; i++) {
        struct record *rec = &r->recs[i];
        rec->e.path = rec->norm;
        if (r->wrapper && strncmp(rec->norm, r->wrapper, wl) == 0 && rec->norm[wl] == '/')
            rec->e.path = rec->norm + wl + 1;
        const char *path = rec->e.path;
        const char *slash = strchr(path, '/');
        size_t plen = strlen(path);
        rec->e.kind = DS_ENTRY_OTHER;
        if (rec->junk) {
            rec->e.kind = DS_ENTRY_IGNORED;
        } else if (!slash && ends_with_ci(path, plen, ".json") && plen > 5) {
            rec->e.kind = DS_ENTRY_INDEX;
            if (indexes++ == 0)
                r->index_at = i;
            else
                problem_add(p, rec->original, DS_RULE_INDEX,
                            "a second index JSON at the root: '%s' (the first is '%s'); a data "
                            "set has exactly one",
                            path, r->recs[r->index_at].e.path);
        } else if (slash && !strchr(slash + 1, '/') &&
                   ends_with_ci(path, (size_t)(slash - path), ".tex")) {
            size_t nl = (size_t)(slash - path) - 4;
            struct img_name file;
            if (idm_name_check(path, nl) == IDM_NAME_OK &&
                img_name_parse(slash + 1, strlen(slash + 1), &file) == IMG_NAME_OK) {
                rec->texture = strndup(path, nl);
                if (!rec->texture)
                    return false;
                rec->e.texture = rec->texture;
                rec->e.file = file;
                rec->e.kind = DS_ENTRY_TEXTURE;
            }
        }
    }
    if (indexes == 0)
        problem_add(p, "", DS_RULE_INDEX,
                    "the archive holds no index JSON (a *.json file at its root, R-IDX-1)");
    /* Duplicates, under ASCII case folding. */
    if (r->count > 1) {
        struct record **order = malloc(r->count * sizeof *order);
        if (!order)
            return false;
        for (size_t i = 0; i < r->count; i++)
            order[i] = &r->recs[i];
        qsort(order, r->count, sizeof *order, rec_cmp);
        for (size_t g = 0, i = 1; i < r->count; i++) {
            if (strcasecmp(order[g]->e.path, order[i]->e.path) != 0) {
                g = i;
                continue;
            }
            problem_add(p, order[i]->original, DS_RULE_DUPLICATE,
                        "'%s' is given twice (the earlier entry is '%s'; names are compared "
                        "case-insensitively)",
                        order[i]->e.path, order[g]->original);
        }
        free(order);
    }
    return true;
}

/* The first pass: every header, every rule. */
static enum ds_result
validate(struct ds_reader *r, struct ds_problems *p)
{
    size_t before = p->total;
    struct archive *a = open_archive(r->fd);
    if (!a)
        return DS_NOMEM;
    enum ds_result res = DS_OK;
    uint64_t entries = 0, bytes = 0;
    bool complete = false; /* every header was read */
    struct archive_entry *ae;
    for (;;) {
        int rc = archive_read_next_header(a, &ae);
        if (rc == ARCHIVE_EOF) {
            complete = true;
            break;
        }
        if (rc == ARCHIVE_RETRY)
            continue;
        if (rc < ARCHIVE_WARN) {
            const char *why = archive_error_string(a);
            if (entries)
                problem_add(p, "", DS_RULE_FORMAT, "the archive is damaged after %llu entries: %s",
                            (unsigned long long)entries, why ? why : "unknown error");
            else
                problem_add(p, "", DS_RULE_FORMAT,
                            "not a readable zip, tar or gzip-compressed tar archive: %s",
                            why ? why : "unknown error");
            break;
        }
        if (entries == 0 && !format_allowed(a)) {
            problem_add(p, "", DS_RULE_FORMAT, "only zip, tar and gzip-compressed tar are read");
            break;
        }
        if (++entries > r->lim.max_entries) {
            problem_add(p, "", DS_RULE_ENTRIES, "the archive holds more than %llu entries",
                        (unsigned long long)r->lim.max_entries);
            break;
        }
        const char *name = archive_entry_pathname_utf8(ae);
        if (!name)
            name = archive_entry_pathname(ae);
        if (!name) {
            problem_add(p, "", DS_RULE_PATH, "entry %llu has a name that cannot be read",
                        (unsigned long long)entries);
            continue;
        }
        char *norm;
        const char *why = normalise(name, &norm);
        if (why) {
            problem_add(p, name, DS_RULE_PATH, "%s", why);
            continue;
        }
        if (!norm) {
            res = DS_NOMEM;
            break;
        }
        mode_t type = archive_entry_filetype(ae);
        bool bad = true;
        if (type == AE_IFLNK)
            problem_add(p, name, DS_RULE_LINK, "symbolic links are not accepted");
        else if (archive_entry_hardlink(ae))
            problem_add(p, name, DS_RULE_LINK, "hard links are not accepted");
        else if (type != AE_IFREG && type != AE_IFDIR)
            problem_add(p, name, DS_RULE_TYPE,
                        "only regular files and directories are accepted (a device, fifo or "
                        "socket is not)");
        else if (archive_entry_is_encrypted(ae))
            problem_add(p, name, DS_RULE_FORMAT, "encrypted entries are not accepted");
        else
            bad = false;
        if (bad || type == AE_IFDIR || norm[0] == '\0') {
            if (!bad && type != AE_IFDIR)
                problem_add(p, name, DS_RULE_PATH, "a file entry needs a name");
            free(norm);
            continue;
        }
        bool known = archive_entry_size_is_set(ae) && archive_entry_size(ae) >= 0;
        uint64_t size = known ? (uint64_t)archive_entry_size(ae) : 0;
        bytes = size > UINT64_MAX - bytes ? UINT64_MAX : bytes + size;
        /* Both stop the pass: skipping the data of a tar.gz decompresses it, so the work of
         * this pass stays within the limits too. */
        if (bytes > r->lim.max_bytes) {
            problem_add(p, name, DS_RULE_BYTES,
                        "the entries' declared sizes exceed %llu bytes in all (at this entry)",
                        (unsigned long long)r->lim.max_bytes);
            free(norm);
            break;
        }
        if (bytes > r->lim.ratio_floor &&
            (double)bytes > r->lim.max_ratio * (double)r->archive_size) {
            problem_add(p, name, DS_RULE_RATIO,
                        "the entries declare %llu bytes (up to this one) from an archive of %llu "
                        "bytes, more than %g times its size",
                        (unsigned long long)bytes, (unsigned long long)r->archive_size,
                        r->lim.max_ratio);
            free(norm);
            break;
        }
        if (r->count == r->cap) {
            size_t cap = r->cap ? 2 * r->cap : 64;
            struct record *grown = realloc(r->recs, cap * sizeof *grown);
            if (!grown) {
                free(norm);
                res = DS_NOMEM;
                break;
            }
            r->recs = grown;
            r->cap = cap;
        }
        struct record *rec = &r->recs[r->count];
        memset(rec, 0, sizeof *rec);
        rec->original = strdup(name);
        rec->norm = norm;
        if (!rec->original) {
            free(norm);
            res = DS_NOMEM;
            break;
        }
        rec->e.original = rec->original;
        rec->e.ordinal = r->count;
        rec->e.size = size;
        rec->size_known = known;
        rec->junk = is_junk(norm);
        r->count++;
    }
    archive_read_free(a);
    if (res != DS_OK)
        return res;
    /* Layout rules (index, duplicates) only on the whole list: a partial one would report a
     * missing index that may lie beyond the point where reading stopped. */
    if (complete && !classify(r, p))
        return DS_NOMEM;
    if (p->nomem)
        return DS_NOMEM;
    return p->total > before ? DS_REFUSED : DS_OK;
}

enum ds_result
ds_reader_open_fd(int fd, const struct ds_limits *limits, struct ds_problems *problems,
                  struct ds_reader **out)
{
    if (!out || fd < 0 || !problems)
        return DS_BADARG;
    *out = NULL;
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode))
        return DS_IO;
    struct ds_reader *r = calloc(1, sizeof *r);
    if (!r)
        return DS_NOMEM;
    r->fd = fd;
    r->archive_size = (uint64_t)st.st_size;
    if (limits)
        r->lim = *limits;
    else
        ds_limits_default(&r->lim);
    enum ds_result res = validate(r, problems);
    if (res != DS_OK) {
        ds_reader_free(&r);
        return res;
    }
    *out = r;
    return DS_OK;
}

enum ds_result
ds_reader_open(const char *path, const struct ds_limits *limits, struct ds_problems *problems,
               struct ds_reader **out)
{
    if (!path || !out)
        return DS_BADARG;
    *out = NULL;
    int fd = open(path, O_RDONLY | O_CLOEXEC | O_NOCTTY);
    if (fd < 0)
        return DS_IO;
    enum ds_result res = ds_reader_open_fd(fd, limits, problems, out);
    if (res == DS_OK)
        (*out)->own_fd = true;
    else
        close(fd);
    return res;
}

size_t
ds_reader_count(const struct ds_reader *r)
{
    return r ? r->count : 0;
}

const struct ds_entry *
ds_reader_entry(const struct ds_reader *r, size_t i)
{
    return r && i < r->count ? &r->recs[i].e : NULL;
}

const struct ds_entry *
ds_reader_index(const struct ds_reader *r)
{
    return r && r->count ? &r->recs[r->index_at].e : NULL;
}

const char *
ds_reader_wrapper(const struct ds_reader *r)
{
    return r ? r->wrapper : NULL;
}

enum ds_result
ds_reader_each(struct ds_reader *r, ds_entry_fn fn, void *ctx, struct ds_problems *problems)
{
    if (!r || !fn || !problems || r->a)
        return DS_BADARG;
    if (!r->buf && !(r->buf = malloc(DS_CHUNK)))
        return DS_NOMEM;
    r->a = open_archive(r->fd);
    if (!r->a)
        return DS_NOMEM;
    r->pass_bytes = 0;
    r->problems = problems;
    r->refused = false;
    r->stopped = false;
    enum ds_result res = DS_OK;
    size_t k = 0;
    struct archive_entry *ae;
    for (;;) {
        int rc = archive_read_next_header(r->a, &ae);
        if (rc == ARCHIVE_EOF)
            break;
        if (rc == ARCHIVE_RETRY)
            continue;
        if (rc < ARCHIVE_WARN) {
            const char *why = archive_error_string(r->a);
            problem_add(problems, "", DS_RULE_FORMAT, "the archive cannot be read again: %s",
                        why ? why : "unknown error");
            res = DS_REFUSED;
            break;
        }
        if (archive_entry_filetype(ae) == AE_IFDIR)
            continue;
        const char *name = archive_entry_pathname_utf8(ae);
        if (!name)
            name = archive_entry_pathname(ae);
        struct record *rec = k < r->count ? &r->recs[k] : NULL;
        if (!rec || !name || strcmp(name, rec->original) != 0 ||
            (rec->size_known && archive_entry_size(ae) != (int64_t)rec->e.size)) {
            problem_add(problems, name, DS_RULE_FORMAT,
                        "the archive's entries changed between the validation and this pass");
            res = DS_REFUSED;
            break;
        }
        k++;
        r->cur = rec;
        r->cur_taken = false;
        enum ds_each next = fn(ctx, r, &rec->e);
        r->cur = NULL;
        if (r->refused) {
            res = DS_REFUSED;
            break;
        }
        if (r->stopped) {
            res = DS_SINK;
            break;
        }
        if (next == DS_EACH_STOP)
            break;
    }
    if (res == DS_OK && r->refused)
        res = DS_REFUSED;
    archive_read_free(r->a);
    r->a = NULL;
    r->problems = NULL;
    return res;
}

enum ds_result
ds_reader_data(struct ds_reader *r, ds_sink_fn sink, void *ctx)
{
    if (!r || !sink || !r->a || !r->cur || r->cur_taken)
        return DS_BADARG;
    r->cur_taken = true;
    struct record *rec = r->cur;
    struct ds_problems *p = r->problems;
    const struct ds_limits *lim = &r->lim;
    uint64_t got = 0;
    int64_t raw0 = archive_filter_bytes(r->a, -1);
    for (;;) {
        la_ssize_t n = archive_read_data(r->a, r->buf, DS_CHUNK);
        if (n == 0)
            break;
        if (n < 0) {
            const char *why = archive_error_string(r->a);
            problem_add(p, rec->original, DS_RULE_FORMAT, "the entry's data is damaged: %s",
                        why ? why : "unknown error");
            r->refused = true;
            return DS_REFUSED;
        }
        got += (uint64_t)n;
        r->pass_bytes += (uint64_t)n;
        if (rec->size_known && got > rec->e.size) {
            problem_add(p, rec->original, DS_RULE_BYTES,
                        "the entry yields more than its declared %llu bytes",
                        (unsigned long long)rec->e.size);
            r->refused = true;
            return DS_REFUSED;
        }
        if (r->pass_bytes > lim->max_bytes) {
            problem_add(p, rec->original, DS_RULE_BYTES,
                        "the archive expands to more than %llu bytes",
                        (unsigned long long)lim->max_bytes);
            r->refused = true;
            return DS_REFUSED;
        }
        int64_t raw = archive_filter_bytes(r->a, -1) - raw0;
        if (r->pass_bytes > lim->ratio_floor &&
            ((double)r->pass_bytes > lim->max_ratio * (double)r->archive_size ||
             (got > lim->ratio_floor && raw >= 0 &&
              (double)got > lim->max_ratio * (double)(raw + DS_CHUNK)))) {
            problem_add(p, rec->original, DS_RULE_RATIO,
                        "the entry expands more than %g times its compressed size", lim->max_ratio);
            r->refused = true;
            return DS_REFUSED;
        }
        if (!sink(ctx, r->buf, (size_t)n)) {
            r->stopped = true;
            return DS_SINK;
        }
    }
    if (rec->size_known && got != rec->e.size) {
        problem_add(p, rec->original, DS_RULE_FORMAT,
                    "the entry yields %llu bytes but declares %llu", (unsigned long long)got,
                    (unsigned long long)rec->e.size);
        r->refused = true;
        return DS_REFUSED;
    }
    return DS_OK;
}

/* ---- writer --------------------------------------------------------------------------- */

struct ds_writer {
    struct archive *a;
    ds_write_fn write;
    void *ctx;
    int64_t mtime;
    bool stopped; /* write said stop */
    bool discard; /* being freed unfinished: libarchive's closing bytes go nowhere */
    bool failed;
    char *buf;
};

static la_ssize_t
writer_write(struct archive *a, void *ctx, const void *buf, size_t len)
{
    struct ds_writer *w = ctx;
    if (w->discard)
        return (la_ssize_t)len;
    if (!w->write(w->ctx, buf, len)) {
        w->stopped = true;
        archive_set_error(a, EIO, "the receiver stopped");
        return -1;
    }
    return (la_ssize_t)len;
}

enum ds_result
ds_writer_new(ds_write_fn write, void *ctx, int64_t mtime, struct ds_writer **out)
{
    if (!write || !out)
        return DS_BADARG;
    *out = NULL;
    struct ds_writer *w = calloc(1, sizeof *w);
    if (!w)
        return DS_NOMEM;
    w->write = write;
    w->ctx = ctx;
    w->mtime = mtime;
    w->buf = malloc(DS_CHUNK);
    w->a = archive_write_new();
    if (!w->buf || !w->a || archive_write_set_format_zip(w->a) != ARCHIVE_OK ||
        archive_write_set_bytes_per_block(w->a, DS_CHUNK) != ARCHIVE_OK ||
        archive_write_set_bytes_in_last_block(w->a, 1) != ARCHIVE_OK ||
        archive_write_open(w->a, w, NULL, writer_write, NULL) != ARCHIVE_OK) {
        enum ds_result res = w->stopped ? DS_SINK : DS_NOMEM;
        ds_writer_free(&w);
        return res;
    }
    *out = w;
    return DS_OK;
}

static bool
writable_path(const char *path)
{
    if (!path || !path[0] || path[0] == '/' || strlen(path) > DS_PATH_MAX)
        return false;
    for (const char *s = path; *s; s++)
        if ((unsigned char)*s < 0x20 || (unsigned char)*s >= 0x7f || *s == '\\')
            return false;
    for (const char *s = path; *s;) {
        const char *e = strchr(s, '/');
        size_t n = e ? (size_t)(e - s) : strlen(s);
        if (n == 0 || (n == 1 && s[0] == '.') || (n == 2 && s[0] == '.' && s[1] == '.'))
            return false;
        s += n;
        if (*s == '/')
            s++;
    }
    return true;
}

enum ds_result
ds_writer_add(struct ds_writer *w, const char *path, uint64_t size, enum ds_method method,
              ds_source_fn source, void *ctx)
{
    bool known = size != DS_SIZE_UNKNOWN;
    if (!w || w->failed || !source || !writable_path(path) ||
        (known && size > (uint64_t)INT64_MAX) || (!known && method != DS_DEFLATE))
        return DS_BADARG;
    struct archive_entry *e = archive_entry_new();
    if (!e)
        return DS_NOMEM;
    archive_entry_set_pathname(e, path);
    if (known)
        archive_entry_set_size(e, (la_int64_t)size);
    archive_entry_set_filetype(e, AE_IFREG);
    archive_entry_set_perm(e, 0644);
    archive_entry_set_mtime(e, (time_t)w->mtime, 0);
    enum ds_result res = DS_OK;
    if (method == DS_STORE)
        archive_write_zip_set_compression_store(w->a);
    else
        archive_write_zip_set_compression_deflate(w->a);
    if (archive_write_header(w->a, e) != ARCHIVE_OK) {
        res = DS_IO;
        goto out;
    }
    uint64_t done = 0;
    for (;;) {
        long n = source(ctx, w->buf, DS_CHUNK);
        if (n < 0 || (known && (uint64_t)n > size - done)) {
            res = DS_IO;
            goto out;
        }
        if (n == 0)
            break;
        if (archive_write_data(w->a, w->buf, (size_t)n) != n) {
            res = DS_IO;
            goto out;
        }
        done += (uint64_t)n;
    }
    if ((known && done != size) || archive_write_finish_entry(w->a) != ARCHIVE_OK)
        res = DS_IO;
out:
    archive_entry_free(e);
    if (res != DS_OK) {
        w->failed = true;
        if (w->stopped)
            res = DS_SINK;
    }
    return res;
}

enum ds_result
ds_writer_finish(struct ds_writer *w)
{
    if (!w || w->failed)
        return DS_BADARG;
    w->failed = true; /* nothing may follow */
    if (archive_write_close(w->a) != ARCHIVE_OK)
        return w->stopped ? DS_SINK : DS_IO;
    return DS_OK;
}

void
ds_writer_free(struct ds_writer **wp)
{
    if (!wp || !*wp)
        return;
    struct ds_writer *w = *wp;
    w->discard = true;
    if (w->a)
        archive_write_free(w->a);
    free(w->buf);
    free(w);
    *wp = NULL;
}
