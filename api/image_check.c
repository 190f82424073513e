/* One image file checked and committed as an upload is; see api_image_check.h. */
#include "api_image_check.h"

#include "img_scan.h"

#include "api_util.h"
#include "idm_json.h"
#include "img_decode.h"
#include "img_probe.h"

#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

char *
api_image_info_text(const struct img_report *rep, const struct img_icc_outcome *oc,
                    const char *sent, const char *stored)
{
    cJSON *info = cJSON_CreateObject();
    cJSON *mean = cJSON_AddObjectToObject(info, "mean");
    if (rep->channels >= 3) {
        cJSON_AddNumberToObject(mean, "Red", rep->mean_unit[0]);
        cJSON_AddNumberToObject(mean, "Green", rep->mean_unit[1]);
        cJSON_AddNumberToObject(mean, "Blue", rep->mean_unit[2]);
    } else {
        cJSON_AddNumberToObject(mean, "Grey", rep->mean_unit[0]);
    }
    if (rep->channels == 2 || rep->channels == 4)
        cJSON_AddNumberToObject(mean, "Alpha", rep->mean_unit[rep->channels - 1]);
    cJSON *warnings = cJSON_CreateArray();
    for (unsigned i = 0; i < rep->nfindings; i++) {
        if (rep->findings[i].severity != IMG_SEVERITY_WARNING)
            continue;
        cJSON *e = cJSON_CreateObject();
        cJSON_AddStringToObject(e, "rule", rep->findings[i].rule);
        cJSON_AddStringToObject(e, "message", rep->findings[i].message);
        cJSON_AddItemToArray(warnings, e);
    }
    if (oc->action != IMG_ICC_NONE) {
        cJSON *w = cJSON_CreateObject();
        cJSON_AddStringToObject(w, "rule", "R-TEX-3");
        cJSON_AddStringToObject(w, "message", oc->message);
        cJSON_AddItemToArray(warnings, w);
    }
    if (sent != NULL) {
        char message[320];
        snprintf(message, sizeof message,
                 "sent as '%.100s', stored as '%.40s': the spec's spelling <map>_<res>.<ext>, in "
                 "lower case, jpg for JPEG (any spelling finds it)",
                 sent, stored);
        cJSON *w = cJSON_CreateObject();
        cJSON_AddStringToObject(w, "rule", "R-TEX-5");
        cJSON_AddStringToObject(w, "message", message);
        cJSON_AddItemToArray(warnings, w);
    }
    cJSON_AddItemToObject(info, "warnings", warnings);
    static const char *const actions[] = {
        "none", "stripped", "stripped-non-srgb", "stripped-unusable", "converted", "rejected"};
    cJSON_AddStringToObject(info, "icc", actions[oc->action]);
    char *text = idm_json_print(info, NULL);
    cJSON_Delete(info);
    return text;
}

/* The verdict of an imaging failure, with the rule and status a single upload gets. */
static void
refused(struct api_image_outcome *out, enum img_result r, const struct api_ctx *ctx)
{
    out->verdict = API_IMAGE_REFUSED;
    out->status = 422;
    out->rule = img_result_rule(r) ? img_result_rule(r) : "R-TEX-1";
    const struct img_info *info = &out->info;
    switch (r) {
    case IMG_UNSUPPORTED:
        out->status = 415;
        out->rule = "R-TEX-1";
        snprintf(out->message, sizeof out->message, "%s: textures are JPEG, PNG or WebP",
                 img_result_message(r));
        return;
    case IMG_TOO_LARGE:
        out->rule = "R-API-IMAGE-SIZE";
        snprintf(out->message, sizeof out->message,
                 "the image is %" PRIu32 " x %" PRIu32 " pixels; this server takes at most %" PRIu64
                 " pixels and %" PRIu32 " per side",
                 info->width, info->height, ctx->max_image_pixels, ctx->max_image_edge);
        return;
    case IMG_TOO_COMPLEX:
        out->rule = "R-API-IMAGE-SCANS";
        break;
    case IMG_METADATA:
        out->rule = "R-API-IMAGE-METADATA";
        break;
    case IMG_NOMEM:
    case IMG_IO:
    case IMG_INVALID:
        out->verdict = API_IMAGE_FAILED;
        out->status = r == IMG_NOMEM ? 503 : 500;
        out->rule = NULL;
        break;
    default:
        break;
    }
    snprintf(out->message, sizeof out->message, "%s", img_result_message(r));
}

void
api_image_check_commit(const struct api_ctx *ctx, struct db_blob_tmp *tmp,
                       const struct img_name *name, const char *sent, bool unsynced,
                       struct api_image_outcome *out)
{
    memset(out, 0, sizeof *out);
    struct img_icc_outcome oc = {IMG_ICC_NONE, ""};
    struct db_blob_tmp conv = {.fd = -1};
    bool conv_open = false;
    struct img_limits limits = {.max_pixels = ctx->max_image_pixels,
                                .max_edge = ctx->max_image_edge,
                                .max_scans = IMG_DEFAULT_MAX_SCANS};
    enum db_result opened = db_blob_tmp_open(ctx->db, &conv);
    if (opened != DB_OK) {
        out->verdict = API_IMAGE_FAILED;
        out->status = api_db_status(opened);
        snprintf(out->message, sizeof out->message, "cannot open a temporary file");
        goto out;
    }
    conv_open = true;
    /* the same pass as an upload's: decoded row by row into the checks, a profile's rewrite
     * (if any) to conv */
    struct img_scan_out scan;
    enum img_result ir =
        img_scan_upload(tmp->fd, &limits, name, (enum img_icc_mode)ctx->icc_mode, conv.fd, &scan);
    out->info = scan.info;
    if (ir == IMG_PROFILE) {
        out->verdict = API_IMAGE_REFUSED;
        out->status = 422;
        out->rule = "R-TEX-3";
        snprintf(out->message, sizeof out->message,
                 "the image carries a colour profile and this server refuses them (--icc "
                 "reject): save it as sRGB without a profile");
        goto out;
    }
    if (ir != IMG_OK) {
        refused(out, ir, ctx);
        goto out;
    }
    out->rep = scan.report;
    oc = scan.icc;
    out->channels = scan.channels;
    if (out->rep.errors > 0) {
        out->verdict = API_IMAGE_REFUSED;
        out->status = 422;
        snprintf(out->message, sizeof out->message, "the image breaks %u rule%s", out->rep.errors,
                 out->rep.errors == 1 ? "" : "s");
        goto out;
    }
    struct db_blob_tmp *keep = tmp;
    if (oc.action != IMG_ICC_NONE) {
        if (db_blob_tmp_rehash(&conv) != DB_OK) {
            out->verdict = API_IMAGE_FAILED;
            out->status = 500;
            snprintf(out->message, sizeof out->message, "cannot read back the converted image");
            goto out;
        }
        keep = &conv;
    }
    const struct img_name stored = {name->map, name->res, out->info.format};
    img_name_print(&stored, out->file_name, sizeof out->file_name);
    out->info_json = api_image_info_text(&out->rep, &oc, sent, out->file_name);
    enum db_result r = unsynced ? db_blob_commit_unsynced(ctx->db, keep, &out->blob, NULL)
                                : db_blob_commit(ctx->db, keep, &out->blob, NULL);
    if (keep == &conv)
        conv_open = false;
    if (r != DB_OK || out->info_json == NULL) {
        out->verdict = API_IMAGE_FAILED;
        out->status = r != DB_OK ? api_db_status(r) : 503;
        snprintf(out->message, sizeof out->message, "the image could not be stored: %s",
                 db_result_name(r != DB_OK ? r : DB_NOMEM));
        goto out;
    }
    out->verdict = API_IMAGE_OK;
out:
    if (conv_open)
        db_blob_tmp_discard(&conv);
    db_blob_tmp_discard(tmp); /* committed (gone) or discarded */
}

void
api_image_outcome_cleanup(struct api_image_outcome *out)
{
    free(out->info_json);
    out->info_json = NULL;
}
