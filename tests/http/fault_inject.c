/*
 * fault_inject: test-only I/O faults, linked with server/main.c into idmatd_faults, the copy of
 * idmatd that the fault tests (label fault, test_faults_io.c) run. Nothing here is in idmatd
 * itself: the release binary has no shim, no hook and reads no variable of these.
 *
 * Two layers fail on command:
 *   - SQLite: a VFS wrapping the default unix VFS, registered as the default before main, whose
 *     xWrite, xSync and xTruncate fail with SQLITE_IOERR_* or SQLITE_FULL;
 *   - the blob store: write(), fsync(), syncfs() and rename() of our own code (the static
 *     libraries are linked with -Wl,--wrap=write,... so SQLite's and libmicrohttpd's calls are
 *     not touched) fail with EIO or ENOSPC, or write only part of what was asked, when the file
 *     is under a blobs/ directory.
 *
 * The command is the first line of the file named by $IDMAT_FAULT_FILE, read again whenever
 * the file changes; no file (or an empty one) means no fault. The line is "WHERE WHAT":
 *   WHERE  sqlite-write, sqlite-sync, sqlite-truncate, sqlite (all three), blob-write,
 *          blob-fsync (fsync and syncfs), blob-rename, blob (all three)
 *   WHAT   eio, enospc, short (sqlite: half the page is written, then SQLITE_FULL; blob: a
 *          write writes half of what it was given, at least one byte, and succeeds), stall
 *          (blob-write only: the write waits until the command changes, then writes; a test
 *          holds a derivative's computation still, say, to kill the node making it)
 * Every injected fault is counted, and the first few after each change of the command are
 * logged on stderr ("fault-inject: sqlite-write eio"), so a test can tell that it fired.
 */
#define _GNU_SOURCE 1 /* syncfs */
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <sqlite3.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

enum fi_where {
    FI_NONE = 0,
    FI_SQLITE_WRITE = 1,
    FI_SQLITE_SYNC = 2,
    FI_SQLITE_TRUNCATE = 4,
    FI_BLOB_WRITE = 8,
    FI_BLOB_FSYNC = 16,
    FI_BLOB_RENAME = 32
};
enum fi_what { FI_EIO, FI_ENOSPC, FI_SHORT, FI_STALL };

struct fi_command {
    unsigned where; /* a set of enum fi_where */
    enum fi_what what;
};

/* The command in force, cached by the control file's identity and modification time. */
static struct {
    pthread_mutex_t lock;
    struct stat seen; /* of the file last read; st_ino 0: none */
    struct fi_command cmd;
    unsigned logged; /* faults logged since the command last changed */
} state = {.lock = PTHREAD_MUTEX_INITIALIZER};

static const struct {
    const char *name;
    unsigned where;
} wheres[] = {
    {"sqlite-write", FI_SQLITE_WRITE},
    {"sqlite-sync", FI_SQLITE_SYNC},
    {"sqlite-truncate", FI_SQLITE_TRUNCATE},
    {"sqlite", FI_SQLITE_WRITE | FI_SQLITE_SYNC | FI_SQLITE_TRUNCATE},
    {"blob-write", FI_BLOB_WRITE},
    {"blob-fsync", FI_BLOB_FSYNC},
    {"blob-rename", FI_BLOB_RENAME},
    {"blob", FI_BLOB_WRITE | FI_BLOB_FSYNC | FI_BLOB_RENAME},
};

static struct fi_command
parse(const char *line)
{
    struct fi_command c = {FI_NONE, FI_EIO};
    char where[32], what[16];
    if (sscanf(line, "%31s %15s", where, what) != 2)
        return c;
    for (size_t i = 0; i < sizeof wheres / sizeof wheres[0]; i++)
        if (strcmp(where, wheres[i].name) == 0)
            c.where = wheres[i].where;
    if (strcmp(what, "enospc") == 0)
        c.what = FI_ENOSPC;
    else if (strcmp(what, "short") == 0)
        c.what = FI_SHORT;
    else if (strcmp(what, "stall") == 0)
        c.what = FI_STALL;
    else if (strcmp(what, "eio") != 0)
        c.where = FI_NONE;
    return c;
}

/* The command for an operation at where: true and *out filled when it is to fail. */
static bool
armed(unsigned where, struct fi_command *out)
{
    const char *file = getenv("IDMAT_FAULT_FILE");
    struct stat sb;
    if (file == NULL || stat(file, &sb) != 0)
        memset(&sb, 0, sizeof sb);
    pthread_mutex_lock(&state.lock);
    if (sb.st_ino != state.seen.st_ino || sb.st_size != state.seen.st_size ||
        sb.st_mtim.tv_sec != state.seen.st_mtim.tv_sec ||
        sb.st_mtim.tv_nsec != state.seen.st_mtim.tv_nsec) {
        char line[64] = "";
        FILE *f = sb.st_ino != 0 ? fopen(file, "r") : NULL;
        if (f != NULL) {
            if (fgets(line, sizeof line, f) == NULL)
                line[0] = '\0';
            fclose(f);
        }
        state.cmd = parse(line);
        state.seen = sb;
        state.logged = 0;
    }
    bool on = (state.cmd.where & where) != 0;
    if (on) {
        *out = state.cmd;
        if (state.logged++ < 3) {
            const char *name = "?";
            for (size_t i = 0; i < sizeof wheres / sizeof wheres[0]; i++)
                if (wheres[i].where == where)
                    name = wheres[i].name;
            static const char *const whats[] = {"eio", "enospc", "short", "stall"};
            fprintf(stderr, "fault-inject: %s %s\n", name, whats[out->what]);
        }
    }
    pthread_mutex_unlock(&state.lock);
    return on;
}

/* ---- SQLite: a VFS over the default one ------------------------------------------------------ */

struct fi_file {
    sqlite3_file base;
    sqlite3_file *real; /* follows this struct in the same allocation */
};

static sqlite3_vfs *real_vfs;

static int
fi_close(sqlite3_file *f)
{
    struct fi_file *p = (struct fi_file *)f;
    return p->real->pMethods->xClose(p->real);
}

static int
fi_read(sqlite3_file *f, void *buf, int amt, sqlite3_int64 off)
{
    struct fi_file *p = (struct fi_file *)f;
    return p->real->pMethods->xRead(p->real, buf, amt, off);
}

static int
fi_write(sqlite3_file *f, const void *buf, int amt, sqlite3_int64 off)
{
    struct fi_file *p = (struct fi_file *)f;
    struct fi_command c;
    if (armed(FI_SQLITE_WRITE, &c)) {
        if (c.what == FI_EIO)
            return SQLITE_IOERR_WRITE;
        if (c.what == FI_SHORT && amt > 1) /* a torn page: what a full disk may leave */
            (void)p->real->pMethods->xWrite(p->real, buf, amt / 2, off);
        return SQLITE_FULL;
    }
    return p->real->pMethods->xWrite(p->real, buf, amt, off);
}

static int
fi_truncate(sqlite3_file *f, sqlite3_int64 size)
{
    struct fi_file *p = (struct fi_file *)f;
    struct fi_command c;
    if (armed(FI_SQLITE_TRUNCATE, &c))
        return c.what == FI_EIO ? SQLITE_IOERR_TRUNCATE : SQLITE_FULL;
    return p->real->pMethods->xTruncate(p->real, size);
}

static int
fi_sync(sqlite3_file *f, int flags)
{
    struct fi_file *p = (struct fi_file *)f;
    struct fi_command c;
    if (armed(FI_SQLITE_SYNC, &c))
        return c.what == FI_EIO ? SQLITE_IOERR_FSYNC : SQLITE_FULL;
    return p->real->pMethods->xSync(p->real, flags);
}

#define FORWARD(name, params, args)                                                                \
    static int fi_##name params                                                                    \
    {                                                                                              \
        struct fi_file *p = (struct fi_file *)f;                                                   \
        return p->real->pMethods->x##name args;                                                    \
    }
FORWARD(FileSize, (sqlite3_file * f, sqlite3_int64 *size), (p->real, size))
FORWARD(Lock, (sqlite3_file * f, int lock), (p->real, lock))
FORWARD(Unlock, (sqlite3_file * f, int lock), (p->real, lock))
FORWARD(CheckReservedLock, (sqlite3_file * f, int *out), (p->real, out))
FORWARD(FileControl, (sqlite3_file * f, int op, void *arg), (p->real, op, arg))
FORWARD(SectorSize, (sqlite3_file * f), (p->real))
FORWARD(DeviceCharacteristics, (sqlite3_file * f), (p->real))
FORWARD(ShmMap, (sqlite3_file * f, int pg, int pgsz, int extend, void volatile **pp),
        (p->real, pg, pgsz, extend, pp))
FORWARD(ShmLock, (sqlite3_file * f, int offset, int n, int flags), (p->real, offset, n, flags))
FORWARD(ShmUnmap, (sqlite3_file * f, int del), (p->real, del))
FORWARD(Fetch, (sqlite3_file * f, sqlite3_int64 off, int amt, void **pp), (p->real, off, amt, pp))
FORWARD(Unfetch, (sqlite3_file * f, sqlite3_int64 off, void *ptr), (p->real, off, ptr))
#undef FORWARD

static void
fi_ShmBarrier(sqlite3_file *f)
{
    struct fi_file *p = (struct fi_file *)f;
    p->real->pMethods->xShmBarrier(p->real);
}

static const sqlite3_io_methods fi_methods = {
    .iVersion = 3,
    .xClose = fi_close,
    .xRead = fi_read,
    .xWrite = fi_write,
    .xTruncate = fi_truncate,
    .xSync = fi_sync,
    .xFileSize = fi_FileSize,
    .xLock = fi_Lock,
    .xUnlock = fi_Unlock,
    .xCheckReservedLock = fi_CheckReservedLock,
    .xFileControl = fi_FileControl,
    .xSectorSize = fi_SectorSize,
    .xDeviceCharacteristics = fi_DeviceCharacteristics,
    .xShmMap = fi_ShmMap,
    .xShmLock = fi_ShmLock,
    .xShmBarrier = fi_ShmBarrier,
    .xShmUnmap = fi_ShmUnmap,
    .xFetch = fi_Fetch,
    .xUnfetch = fi_Unfetch,
};

static int
fi_open(sqlite3_vfs *vfs, const char *name, sqlite3_file *f, int flags, int *out_flags)
{
    (void)vfs;
    struct fi_file *p = (struct fi_file *)f;
    p->real = (sqlite3_file *)(p + 1);
    int rc = real_vfs->xOpen(real_vfs, name, p->real, flags, out_flags);
    /* the unix VFS's files are version 3; anything else is passed through unwrapped */
    p->base.pMethods = p->real->pMethods == NULL          ? NULL
                       : p->real->pMethods->iVersion >= 3 ? &fi_methods
                                                          : NULL;
    if (p->real->pMethods != NULL && p->base.pMethods == NULL) {
        p->real->pMethods->xClose(p->real);
        return SQLITE_CANTOPEN;
    }
    return rc;
}

static sqlite3_vfs fi_vfs;

/* Before main: every connection idmatd opens (it names no VFS) goes through the shim. */
__attribute__((constructor)) static void
fi_install(void)
{
    real_vfs = sqlite3_vfs_find(NULL);
    if (real_vfs == NULL)
        abort();
    fi_vfs = *real_vfs;
    fi_vfs.zName = "fault-inject";
    fi_vfs.szOsFile = (int)sizeof(struct fi_file) + real_vfs->szOsFile;
    fi_vfs.xOpen = fi_open;
    if (sqlite3_vfs_register(&fi_vfs, 1) != SQLITE_OK)
        abort();
}

/* ---- the blob store: our own write, fsync, syncfs and rename --------------------------------- */

ssize_t __real_write(int fd, const void *buf, size_t len);
int __real_fsync(int fd);
int __real_syncfs(int fd);
int __real_rename(const char *from, const char *to);
ssize_t __wrap_write(int fd, const void *buf, size_t len);
int __wrap_fsync(int fd);
int __wrap_syncfs(int fd);
int __wrap_rename(const char *from, const char *to);

static bool
in_blobs(const char *path)
{
    return strstr(path, "/blobs/") != NULL ||
           (strlen(path) >= 6 && strcmp(path + strlen(path) - 6, "/blobs") == 0);
}

/* True when fd is a file or directory of the blob store. */
static bool
fd_in_blobs(int fd)
{
    char link[64], path[4096];
    snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
    ssize_t n = readlink(link, path, sizeof path - 1);
    if (n <= 0)
        return false;
    path[n] = '\0';
    return in_blobs(path);
}

static int
fail_errno(const struct fi_command *c)
{
    errno = c->what == FI_ENOSPC ? ENOSPC : EIO;
    return -1;
}

ssize_t
__wrap_write(int fd, const void *buf, size_t len)
{
    struct fi_command c;
    if (fd > 2 && fd_in_blobs(fd) && armed(FI_BLOB_WRITE, &c)) {
        while (c.what == FI_STALL) {
            struct timespec nap = {0, 20 * 1000000};
            nanosleep(&nap, NULL);
            if (!armed(FI_BLOB_WRITE, &c))
                return __real_write(fd, buf, len); /* the stall is over */
        }
        if (c.what != FI_SHORT)
            return fail_errno(&c);
        if (len > 1)
            len /= 2;
    }
    return __real_write(fd, buf, len);
}

int
__wrap_fsync(int fd)
{
    struct fi_command c;
    if (fd_in_blobs(fd) && armed(FI_BLOB_FSYNC, &c) && c.what != FI_SHORT)
        return fail_errno(&c);
    return __real_fsync(fd);
}

int
__wrap_syncfs(int fd)
{
    struct fi_command c;
    if (fd_in_blobs(fd) && armed(FI_BLOB_FSYNC, &c) && c.what != FI_SHORT)
        return fail_errno(&c);
    return __real_syncfs(fd);
}

int
__wrap_rename(const char *from, const char *to)
{
    struct fi_command c;
    if (in_blobs(to) && armed(FI_BLOB_RENAME, &c) && c.what != FI_SHORT)
        return fail_errno(&c);
    return __real_rename(from, to);
}
