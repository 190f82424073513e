/*
 * Fuzz target: a material index as a client would PUT it — JSON parse, index validation, and
 * for valid input the references and the rebuilt index. Must never crash, leak or hang.
 */
#include <cjson/cJSON.h>
#include <stddef.h>
#include <stdint.h>

#include "idm_index.h"
#include "idm_json.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const struct idm_json_limits limits = {32, 0}; /* the server's default depth */
    cJSON *doc = NULL;
    if (idm_json_parse((const char *)data, size, &limits, &doc, NULL) != IDM_JSON_OK)
        return 0;
    struct idm_report report;
    idm_report_init(&report, 50);
    if (idm_index_validate(doc, &report) == IDM_OK) {
        for (int k = 0; k < IDM_KIND_COUNT; k++) {
            const cJSON *el;
            cJSON_ArrayForEach(el, cJSON_GetObjectItemCaseSensitive(doc, idm_kind_key(k)))
            {
                struct idm_refs refs;
                if (idm_entity_refs((enum idm_kind)k, el, "/x", &refs) == IDM_OK)
                    idm_refs_cleanup(&refs);
            }
        }
    }
    idm_report_cleanup(&report);
    cJSON_Delete(doc);
    return 0;
}
