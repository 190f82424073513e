/*
 * Fuzz target: the strict JSON reader and the writer. Any input is read (with the server's
 * default depth limit); what is taken is printed, read again and printed again, and both
 * prints must be the same bytes: what the server stores reads back as itself. Must never
 * crash, leak or hang.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "idm_json.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const struct idm_json_limits limits = {32, 100000};
    struct idm_json_error err;
    cJSON *doc = NULL;
    if (idm_json_parse((const char *)data, size, &limits, &doc, &err) != IDM_JSON_OK) {
        idm_json_error_cleanup(&err);
        return 0;
    }
    size_t len = 0, len2 = 0;
    char *text = idm_json_print(doc, &len);
    cJSON *again = NULL;
    if (text != NULL && idm_json_parse(text, len, &limits, &again, &err) != IDM_JSON_OK)
        abort(); /* the writer wrote what the reader refuses */
    char *text2 = again ? idm_json_print(again, &len2) : NULL;
    if (text2 != NULL && (len2 != len || memcmp(text, text2, len) != 0))
        abort(); /* not a fixed point */
    free(text);
    free(text2);
    cJSON_Delete(again);
    cJSON_Delete(doc);
    return 0;
}
