/* The sink of streamed request bodies (a temporary file in the blob store), and the slots that
 * bound how many uploads are decoded at once; see api.h. */
#include "api.h"
#include "api_upload.h"

#include <errno.h>
#include <semaphore.h>
#include <stdlib.h>
#include <time.h>

struct api_slots {
    sem_t sem;
};

struct api_slots *
api_slots_new(unsigned n)
{
    struct api_slots *s = calloc(1, sizeof *s);
    if (s != NULL && sem_init(&s->sem, 0, n) != 0) {
        free(s);
        s = NULL;
    }
    return s;
}

void
api_slots_free(struct api_slots **s)
{
    if (s == NULL || *s == NULL)
        return;
    sem_destroy(&(*s)->sem);
    free(*s);
    *s = NULL;
}

bool
api_slots_take(struct api_slots *s, long timeout_ms)
{
    if (s == NULL)
        return true;
    struct timespec until;
    clock_gettime(CLOCK_REALTIME, &until);
    until.tv_sec += timeout_ms / 1000;
    until.tv_nsec += (timeout_ms % 1000) * 1000000L;
    if (until.tv_nsec >= 1000000000L) {
        until.tv_sec++;
        until.tv_nsec -= 1000000000L;
    }
    int rc;
    while ((rc = sem_timedwait(&s->sem, &until)) != 0 && errno == EINTR)
        ;
    return rc == 0;
}

void
api_slots_give(struct api_slots *s)
{
    if (s != NULL)
        sem_post(&s->sem);
}

struct api_upload *
api_upload_begin(const struct api_ctx *ctx)
{
    struct api_upload *u = calloc(1, sizeof *u);
    if (u == NULL)
        return NULL;
    if (db_blob_tmp_open(ctx->db, &u->tmp) != DB_OK) {
        free(u);
        return NULL;
    }
    return u;
}

bool
api_upload_write(struct api_upload *u, const void *data, size_t len)
{
    return db_blob_tmp_write(&u->tmp, data, len) == DB_OK;
}

void
api_upload_abort(struct api_upload **u)
{
    if (u == NULL || *u == NULL)
        return;
    db_blob_tmp_discard(&(*u)->tmp);
    free(*u);
    *u = NULL;
}
