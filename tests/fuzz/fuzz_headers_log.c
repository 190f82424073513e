/* fuzz_headers: the escaping and token redaction of server/log.c, reached through the .c file. */
#include "log.c"

void fuzz_put_escaped(char *buf, size_t cap, size_t *used, const char *s);

void
fuzz_put_escaped(char *buf, size_t cap, size_t *used, const char *s)
{
    put_escaped(buf, cap, used, s);
}
