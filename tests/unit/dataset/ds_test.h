/*
 * Helpers for the data-set archive tests: archives built at run time with libarchive's writer
 * (any entry type, any name, so hostile ones too), temporary files, problem matching.
 * Include after <cmocka.h>.
 */
#ifndef DS_TEST_H
#define DS_TEST_H

#include <archive.h>
#include <archive_entry.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "ds_archive.h"

enum t_type { T_FILE = 0, T_DIR, T_SYMLINK, T_HARDLINK, T_CHARDEV, T_FIFO };

struct t_entry {
    const char *name;
    enum t_type type;
    const char *data; /* T_FILE: content (NULL: size bytes of zeros) */
    size_t size;      /* T_FILE with data NULL */
    const char *link; /* T_SYMLINK, T_HARDLINK: target */
    bool random;      /* T_FILE with data NULL: pseudo-random bytes instead of zeros */
};

enum t_format { F_ZIP, F_TGZ, F_TAR };

/* A fresh temporary file name under TMPDIR (or /tmp); the caller unlinks and frees it. */
static inline char *
t_tmpname(void)
{
    const char *dir = getenv("TMPDIR");
    char *path = malloc(4096);
    assert_non_null(path);
    snprintf(path, 4096, "%s/ds_test_XXXXXX", dir && *dir ? dir : "/tmp");
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    return path;
}

/* Writes the entries (up to one with name NULL) as an archive of format to path. zip entries
 * are deflated. */
static inline void
t_write(const char *path, enum t_format format, const struct t_entry *entries)
{
    struct archive *a = archive_write_new();
    assert_non_null(a);
    if (format == F_ZIP) {
        assert_int_equal(archive_write_set_format_zip(a), ARCHIVE_OK);
    } else {
        assert_int_equal(archive_write_set_format_pax_restricted(a), ARCHIVE_OK);
        if (format == F_TGZ)
            assert_int_equal(archive_write_add_filter_gzip(a), ARCHIVE_OK);
    }
    assert_int_equal(archive_write_open_filename(a, path), ARCHIVE_OK);
    static char zeros[65536];
    for (const struct t_entry *t = entries; t->name; t++) {
        struct archive_entry *e = archive_entry_new();
        archive_entry_set_pathname(e, t->name);
        archive_entry_set_perm(e, 0644);
        archive_entry_set_mtime(e, 1700000000, 0);
        size_t size = t->data ? strlen(t->data) : t->size;
        switch (t->type) {
        case T_FILE:
            archive_entry_set_filetype(e, AE_IFREG);
            archive_entry_set_size(e, (la_int64_t)size);
            break;
        case T_DIR:
            archive_entry_set_filetype(e, AE_IFDIR);
            break;
        case T_SYMLINK:
            archive_entry_set_filetype(e, AE_IFLNK);
            archive_entry_set_symlink(e, t->link);
            break;
        case T_HARDLINK:
            archive_entry_set_filetype(e, AE_IFREG);
            archive_entry_set_hardlink(e, t->link);
            archive_entry_set_size(e, 0);
            break;
        case T_CHARDEV:
            archive_entry_set_filetype(e, AE_IFCHR);
            archive_entry_set_rdev(e, 0x0103); /* /dev/null's numbers */
            break;
        case T_FIFO:
            archive_entry_set_filetype(e, AE_IFIFO);
            break;
        }
        assert_true(archive_write_header(a, e) >= ARCHIVE_WARN);
        if (t->type == T_FILE && t->data) {
            assert_int_equal(archive_write_data(a, t->data, size), (la_ssize_t)size);
        } else if (t->type == T_FILE) {
            static unsigned char noise[65536];
            uint32_t seed = 7;
            for (size_t done = 0; done < size;) {
                size_t n = size - done < sizeof zeros ? size - done : sizeof zeros;
                for (size_t i = 0; t->random && i < n; i++) {
                    seed = seed * 1103515245u + 12345u;
                    noise[i] = (unsigned char)(seed >> 16);
                }
                const void *chunk = t->random ? (const void *)noise : (const void *)zeros;
                assert_int_equal(archive_write_data(a, chunk, n), (la_ssize_t)n);
                done += n;
            }
        }
        archive_entry_free(e);
    }
    assert_int_equal(archive_write_close(a), ARCHIVE_OK);
    archive_write_free(a);
}

static inline void
t_dump(const struct ds_problems *p)
{
    for (size_t i = 0; i < p->count; i++)
        print_message("  %s '%s': %s\n", p->items[i].rule, p->items[i].entry, p->items[i].message);
}

/* The problem with this rule and entry, or NULL. */
static inline const struct ds_problem *
t_find(const struct ds_problems *p, const char *rule, const char *entry)
{
    for (size_t i = 0; i < p->count; i++)
        if (strcmp(p->items[i].rule, rule) == 0 && strcmp(p->items[i].entry, entry) == 0)
            return &p->items[i];
    return NULL;
}

#endif
