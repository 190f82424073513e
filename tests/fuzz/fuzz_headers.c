/*
 * Fuzz target: the parsers of what a client sends besides its body — If-Match and
 * If-None-Match entity-tag lists, the cursor and limit query arguments (api/util.c), the Range
 * header (api/images.c) and the log's escaping and token redaction (server/log.c). The static
 * functions are reached by including the .c files under test (here and in fuzz_headers_range.c,
 * fuzz_headers_log.c), so production code is unchanged. The first byte of the input picks the
 * parser, the rest (up to a NUL) is the header or argument value. Must never crash, leak or
 * hang, and each parser's promise is checked.
 */
#include "util.c"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int fuzz_parse_range(const char *h, uint64_t size, uint64_t *first, uint64_t *last);
void fuzz_put_escaped(char *buf, size_t cap, size_t *used, const char *s);

/* The fake transport: every header and query argument asked for is in one of these. */
struct fake_conn {
    const char *if_match, *if_none_match, *limit, *cursor;
};

static const char *
fake_header(void *conn, const char *name)
{
    struct fake_conn *c = conn;
    if (strcasecmp(name, "If-Match") == 0)
        return c->if_match;
    if (strcasecmp(name, "If-None-Match") == 0)
        return c->if_none_match;
    return NULL;
}

static const char *
fake_query(void *conn, const char *key)
{
    struct fake_conn *c = conn;
    if (strcmp(key, "limit") == 0)
        return c->limit;
    if (strcmp(key, "cursor") == 0)
        return c->cursor;
    return NULL;
}

static void
check_tags(const struct api_ctx *ctx, const char *s)
{
    static const struct api_transport transport = {fake_header, fake_query};
    struct fake_conn conn = {.if_match = s};
    struct api_request req = {.ctx = ctx, .transport = &transport, .conn = &conn};
    int64_t rev = -1;
    enum api_precondition pre = api_if_match(&req, 7, &rev);
    if (pre == API_PRE_NONE || pre == API_PRE_ABSENT)
        abort(); /* If-Match is present */
    conn.if_match = NULL;
    conn.if_none_match = s;
    pre = api_if_match(&req, 7, &rev);
    if (pre != API_PRE_NONE && pre != API_PRE_ABSENT)
        abort(); /* If-None-Match alone asks for nothing but absence */
    char etag[64];
    api_etag(ctx, etag, sizeof etag, 7, 42);
    bool listed = api_not_modified(&req, etag);
    size_t n = strlen(etag);
    if (strncmp(s, etag, n) == 0 && strchr(", \t", s[n]) != NULL && !listed)
        abort(); /* a list that starts with the tag lists it */
}

static void
check_page(const struct api_ctx *ctx, const char *s, bool as_limit)
{
    static const struct api_transport transport = {fake_header, fake_query};
    struct fake_conn conn = {0};
    if (as_limit)
        conn.limit = s;
    else
        conn.cursor = s;
    struct api_request req = {.ctx = ctx, .transport = &transport, .conn = &conn};
    struct api_response res = {0};
    struct api_page page;
    if (api_page_params(&req, &res, &page)) {
        if (page.limit < 1 || page.limit > PAGE_MAX)
            abort();
        if (page.has_after) {
            /* a cursor taken is one this server gives out: it encodes back to itself */
            char again[sizeof page.after * 2];
            api_cursor(page.after, again, sizeof again);
            if (strcmp(again, s) != 0)
                abort();
        }
    } else if (res.status != 400) {
        abort();
    }
    api_response_cleanup(&res);
}

static void
check_range(const char *s)
{
    static const uint64_t sizes[] = {0, 1, 1000, UINT64_MAX};
    for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++) {
        uint64_t first = 0, last = 0;
        int r = fuzz_parse_range(s, sizes[i], &first, &last);
        if (r == 1 && (first > last || last >= sizes[i]))
            abort();
    }
}

static void
check_log(const char *s)
{
    char buf[96];
    size_t used = 0;
    fuzz_put_escaped(buf, sizeof buf, &used, s);
    if (used >= sizeof buf || strlen(buf) != used)
        abort();
    for (size_t i = 0; i < used; i++)
        if ((unsigned char)buf[i] < 0x20 || buf[i] == 0x7f)
            abort(); /* a client must not be able to write control characters into the log */
}

int
LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1)
        return 0;
    char *s = malloc(size);
    if (s == NULL)
        return 0;
    memcpy(s, data + 1, size - 1);
    s[size - 1] = '\0';
    static struct api_ctx ctx;
    for (size_t i = 0; i < sizeof ctx.etag_key; i++)
        ctx.etag_key[i] = (unsigned char)(i * 7 + 1);
    switch (data[0] % 5) {
    case 0:
        check_tags(&ctx, s);
        break;
    case 1:
        check_page(&ctx, s, false);
        break;
    case 2:
        check_page(&ctx, s, true);
        break;
    case 3:
        check_range(s);
        break;
    default:
        check_log(s);
        break;
    }
    free(s);
    return 0;
}
