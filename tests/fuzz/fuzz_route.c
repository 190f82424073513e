/*
 * Fuzz target: the router and the request helpers on arbitrary paths and method tokens.
 * The first line of the input is the method, the rest the path.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "api.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char *text = malloc(size + 1);
    if (text == NULL)
        return 0;
    memcpy(text, data, size);
    text[size] = '\0';
    char *nl = strchr(text, '\n');
    char *path = nl ? nl + 1 : text;
    if (nl)
        *nl = '\0';
    struct api_match m;
    enum api_match_result r = api_route_match(api_method_of(text), path, &m);
    if (r == API_MATCH_OK && m.n_params > API_MAX_PARAMS)
        abort();
    struct api_response res = {0};
    if (r != API_MATCH_OK)
        api_answer_unmatched(r, &m, text, &res);
    api_response_cleanup(&res);
    free(text);
    return 0;
}
