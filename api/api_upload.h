/*
 * api_upload: what a streamed body is inside api/: a temporary blob file, complete and hashed
 * when the handler runs. Internal to api/.
 */
#ifndef API_UPLOAD_H
#define API_UPLOAD_H

#include "db_blobs.h"

struct api_upload {
    struct db_blob_tmp tmp;
};

#endif
