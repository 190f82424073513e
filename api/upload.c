/* The sink of streamed request bodies (a temporary file in the blob store); see api.h. */
#include "api.h"
#include "api_upload.h"

#include <errno.h>
#include <stdlib.h>

struct api_upload *
api_upload_begin(const struct api_ctx *ctx, const struct api_route *route)
{
    struct api_upload *u = calloc(1, sizeof *u);
    if (u == NULL)
        return NULL;
    if (db_blob_tmp_open(ctx->db, &u->tmp) != DB_OK) {
        free(u);
        return NULL;
    }
    u->tmp.unhashed =
        route != NULL && route->body == API_BODY_STREAM && route->arg == API_STREAM_UNHASHED;
    return u;
}

bool
api_upload_write(struct api_upload *u, const void *data, size_t len)
{
    return db_blob_tmp_write(&u->tmp, data, len) == DB_OK;
}

int
api_upload_fault_status(const struct api_upload *u)
{
    return u->tmp.error == ENOSPC || u->tmp.error == EDQUOT ? 507 : 503;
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
