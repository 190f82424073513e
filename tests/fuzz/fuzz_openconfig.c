/*
 * Fuzz target: an OpenConfiguration document as a client would import it — the strict JSON
 * reader, form detection, the converter to an index, the index validator on its result, and
 * the archive-path matching of the images it names. Must never crash, leak or hang.
 */
#include <cjson/cJSON.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "idm_index.h"
#include "idm_json.h"
#include "idm_openconfig.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const struct idm_json_limits limits = {32, 100000};
    cJSON *doc = NULL;
    if (idm_json_parse((const char *)data, size, &limits, &doc, NULL) != IDM_JSON_OK)
        return 0;
    (void)idm_doc_form_detect(doc);
    static const char *const reserved[] = {"Eiche", "Meta-1", "unnamed"};
    static const enum idm_kind kinds[] = {IDM_TEXTURE, IDM_METAMATERIAL, IDM_MATERIAL};
    /* the first byte decides whether the reserved names carry kinds (a merge) */
    const struct idm_oc_options opts = {"P", reserved, 3, size > 0 && (data[0] & 1) ? kinds : NULL};
    struct idm_report report;
    idm_report_init(&report, 50);
    struct idm_oc_result out;
    if (idm_oc_convert(doc, &opts, &out, &report) == IDM_OK) {
        if (out.index == NULL)
            abort(); /* IDM_OK promises an index */
        struct idm_report check;
        idm_report_init(&check, 50);
        (void)idm_index_validate(out.index, &check);
        idm_report_cleanup(&check);
        for (size_t i = 0; i < out.image_count; i++) {
            const char *p = out.images[i].path;
            if (idm_oc_image_match(&out, p, 0) > i)
                abort(); /* an image's own path must match it or an earlier one */
        }
        (void)idm_oc_image_match(&out, "Eiche.tex/standard.jpeg", 0);
        idm_oc_result_cleanup(&out);
    }
    idm_report_cleanup(&report);
    cJSON_Delete(doc);
    return 0;
}
