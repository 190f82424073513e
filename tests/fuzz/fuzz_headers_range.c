/* fuzz_headers: the Range parser of api/images.c, reached through the .c file. */
#include "images.c"

int fuzz_parse_range(const char *h, uint64_t size, uint64_t *first, uint64_t *last);

int
fuzz_parse_range(const char *h, uint64_t size, uint64_t *first, uint64_t *last)
{
    return parse_range(h, size, first, last);
}
