/*
 * api_image_check: the check sequence of one uploaded image file, as PUT .../images/{file} runs
 * it (api/images.c), for callers that check many files at once (the data-set import): probe
 * and full decode (limits first), colour profiles per --icc (R-TEX-3), the pixel checks
 * (img_check: R-PAR-1, R-TEX-1/2/4/6), the mean colour, and the blob made durable. images.c
 * keeps its own copy of this sequence for now (another change generalises it there); the two
 * must stay identical, step for step.
 *
 * Thread-safe: all state is per call; the decode slots of ctx bound how many run at once.
 */
#ifndef API_IMAGE_CHECK_H
#define API_IMAGE_CHECK_H

#include <stdbool.h>

#include "api.h"
#include "db_blobs.h"
#include "img_check.h"
#include "img_icc.h"

enum api_image_verdict {
    API_IMAGE_OK = 0,  /* checked and committed: blob, info_json, file_name are set */
    API_IMAGE_REFUSED, /* the file breaks a rule: rule and message, or rep's error findings */
    API_IMAGE_FAILED,  /* the server could not check it (memory, disk): status and message */
};

struct api_image_outcome {
    enum api_image_verdict verdict;
    int status;       /* what a single upload would answer: 415, 422, 500, 503 */
    const char *rule; /* REFUSED without findings: the rule; static storage */
    char message[300];
    struct img_report rep; /* the findings (errors when REFUSED with rep.errors > 0) */
    struct img_info info;
    unsigned channels;
    struct db_blob blob;
    char file_name[40]; /* the spec's spelling: "diffuse_std.jpg" */
    char *info_json;    /* what db_image_spec.info takes; malloc'd, the caller frees */
};

/*
 * Runs the sequence on the file in tmp (complete and hashed), named name as sent (sent: the
 * name as the client spelt it, NULL when it was the spec's). The temporary file is consumed on
 * every path: committed as the blob, or discarded. How many run at once is the caller's to
 * bound (an import checks on two threads of its own). unsynced: the blob is placed with
 * db_blob_commit_unsynced (the caller runs db_blob_sync before any row names it), for many images
 * at once. Fills *out (api_image_outcome_cleanup frees it).
 */
void api_image_check_commit(const struct api_ctx *ctx, struct db_blob_tmp *tmp,
                            const struct img_name *name, const char *sent, bool unsynced,
                            struct api_image_outcome *out);

void api_image_outcome_cleanup(struct api_image_outcome *out);

/* The info JSON recorded with an image (an upload's or an import's): mean colour, warnings,
 * what was done to a profile, and the spelling it was sent as when that was not the spec's
 * (sent NULL when it was); stored is the spec's spelling. malloc'd, caller frees; NULL when
 * memory is short. */
char *api_image_info_text(const struct img_report *rep, const struct img_icc_outcome *oc,
                          const char *sent, const char *stored);

#endif
