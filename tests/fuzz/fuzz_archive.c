/*
 * Fuzz target: a data-set archive as PUT .../dataset receives it — ds_reader_open_fd on the
 * input (a memfd), then one pass over the entries streaming each one's data into a sink that
 * discards it, with small limits so that bombs are refused quickly. Must never crash, leak or
 * hang.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <unistd.h>

#include "ds_archive.h"
#include "fuzz_fd.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

struct pass {
    uint64_t bytes;
};

static bool
discard(void *ctx, const void *data, size_t len)
{
    struct pass *p = ctx;
    if (len > DS_CHUNK)
        abort(); /* the header promises chunks of at most DS_CHUNK */
    p->bytes += len;
    return true;
}

static enum ds_each
each(void *ctx, struct ds_reader *r, const struct ds_entry *e)
{
    if (e->path == NULL || e->original == NULL ||
        (e->kind == DS_ENTRY_TEXTURE) != (e->texture != NULL))
        abort();
    (void)ds_reader_data(r, discard, ctx);
    return DS_EACH_NEXT;
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    int fd = fuzz_fd(data, size);
    if (fd < 0)
        return 0;
    const struct ds_limits limits = {64, 1u << 20, 100.0, 64u << 10};
    struct ds_problems problems;
    ds_problems_init(&problems, 8);
    struct ds_reader *r = NULL;
    if (ds_reader_open_fd(fd, &limits, &problems, &r) == DS_OK) {
        size_t n = ds_reader_count(r);
        for (size_t i = 0; i < n; i++)
            if (ds_reader_entry(r, i)->ordinal != i)
                abort();
        if (ds_reader_index(r) == NULL)
            abort(); /* a validated archive has exactly one index */
        (void)ds_reader_wrapper(r);
        struct pass p = {0};
        if (ds_reader_each(r, each, &p, &problems) == DS_OK && p.bytes > limits.max_bytes)
            abort();
        ds_reader_free(&r);
    }
    ds_problems_cleanup(&problems);
    close(fd);
    return 0;
}
