/* The strict JSON reader and the shortest-number writer; see idm_json.h. */
#include "idm_json.h"

#include <errno.h>
#include <float.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- UTF-8 ---------------------------------------------------------------------------- */

/* Length of the valid UTF-8 sequence at s (avail bytes readable), 0 when it is not one:
 * RFC 3629, so no overlong forms, no surrogates, nothing past U+10FFFF. */
static size_t
utf8_length(const unsigned char *s, size_t avail)
{
    unsigned c = s[0];
    if (c < 0x80)
        return 1;
    if (c < 0xC2)
        return 0;
    if (c < 0xE0)
        return avail >= 2 && (s[1] & 0xC0) == 0x80 ? 2 : 0;
    unsigned lo = 0x80, hi = 0xBF;
    if (c < 0xF0) {
        if (c == 0xE0)
            lo = 0xA0; /* overlong below U+0800 */
        else if (c == 0xED)
            hi = 0x9F; /* U+D800..U+DFFF */
        return avail >= 3 && s[1] >= lo && s[1] <= hi && (s[2] & 0xC0) == 0x80 ? 3 : 0;
    }
    if (c < 0xF5) {
        if (c == 0xF0)
            lo = 0x90; /* overlong below U+10000 */
        else if (c == 0xF4)
            hi = 0x8F; /* past U+10FFFF */
        return avail >= 4 && s[1] >= lo && s[1] <= hi && (s[2] & 0xC0) == 0x80 &&
                       (s[3] & 0xC0) == 0x80
                   ? 4
                   : 0;
    }
    return 0;
}

static size_t
utf8_encode(unsigned long cp, char *out)
{
    if (cp < 0x80) {
        out[0] = (char)cp;
        return 1;
    }
    if (cp < 0x800) {
        out[0] = (char)(0xC0 | (cp >> 6));
        out[1] = (char)(0x80 | (cp & 0x3F));
        return 2;
    }
    if (cp < 0x10000) {
        out[0] = (char)(0xE0 | (cp >> 12));
        out[1] = (char)(0x80 | ((cp >> 6) & 0x3F));
        out[2] = (char)(0x80 | (cp & 0x3F));
        return 3;
    }
    out[0] = (char)(0xF0 | (cp >> 18));
    out[1] = (char)(0x80 | ((cp >> 12) & 0x3F));
    out[2] = (char)(0x80 | ((cp >> 6) & 0x3F));
    out[3] = (char)(0x80 | (cp & 0x3F));
    return 4;
}

/* ---- growing byte buffer --------------------------------------------------------------- */

struct buf {
    char *b;
    size_t len, cap;
    bool oom;
};

static bool
buf_reserve(struct buf *b, size_t more)
{
    if (b->oom)
        return false;
    if (b->cap - b->len > more)
        return true;
    size_t cap = b->cap ? b->cap : 256;
    while (cap - b->len <= more) {
        if (cap > ((size_t)-1) / 2) {
            b->oom = true;
            return false;
        }
        cap *= 2;
    }
    char *n = realloc(b->b, cap);
    if (n == NULL) {
        b->oom = true;
        return false;
    }
    b->b = n;
    b->cap = cap;
    return true;
}

static void
buf_put(struct buf *b, const void *data, size_t n)
{
    if (buf_reserve(b, n)) {
        memcpy(b->b + b->len, data, n);
        b->len += n;
    }
}

static void
buf_putc(struct buf *b, char c)
{
    if (b->cap - b->len > 1 || buf_reserve(b, 1))
        b->b[b->len++] = c;
}

/* ---- the reader ------------------------------------------------------------------------ */

/* An open object or array. Containers are attached to their parent when they close, so every
 * frame's current member or element is the one being read. */
struct frame {
    cJSON *node;
    char *key;        /* object: the name of the member being read (cJSON_malloc'd, owned) */
    const char *name; /* object: that name (for the fault pointer) */
    size_t count;     /* members or elements attached so far */
    bool reading;     /* a member or element is being read (else: between them) */
};

struct parser {
    const char *text, *p, *end;
    const struct idm_json_limits *limits;
    struct frame *stack;
    size_t depth, cap;
    size_t nodes;
    struct buf scratch;     /* the string or number being read */
    struct member *members; /* the duplicate check's sort space */
    size_t members_cap;
    struct idm_json_error *err;
    enum idm_json_fault fault;
};

static void
pointer_segment(struct buf *b, const char *s)
{
    buf_putc(b, '/');
    for (; *s; s++) {
        if (*s == '~')
            buf_put(b, "~0", 2);
        else if (*s == '/')
            buf_put(b, "~1", 2);
        else
            buf_putc(b, *s);
    }
}

/* The pointer of what is being read; tail, when not NULL, names the top frame's member
 * instead (a member name read in part, or the duplicate). */
static char *
make_pointer(const struct parser *ps, const char *tail)
{
    struct buf b = {0};
    buf_reserve(&b, 64);
    for (size_t i = 0; i < ps->depth; i++) {
        const struct frame *f = &ps->stack[i];
        if (i + 1 == ps->depth && tail != NULL) {
            pointer_segment(&b, tail);
        } else if (!f->reading) {
            continue; /* between members: the fault is the container's */
        } else if (cJSON_IsArray(f->node)) {
            char idx[24];
            snprintf(idx, sizeof idx, "%zu", f->count);
            pointer_segment(&b, idx);
        } else if (f->name != NULL) {
            pointer_segment(&b, f->name);
        }
    }
    buf_putc(&b, '\0');
    if (b.oom) {
        free(b.b);
        return NULL;
    }
    return b.b;
}

static enum idm_json_fault
fail(struct parser *ps, enum idm_json_fault fault, const char *at, const char *tail,
     const char *fmt, ...)
{
    ps->fault = fault;
    struct idm_json_error *e = ps->err;
    if (e == NULL)
        return fault;
    e->fault = fault;
    e->offset = (size_t)(at - ps->text);
    e->line = 1;
    e->column = 1;
    for (const char *c = ps->text; c < at; c++) {
        if (*c == '\n') {
            e->line++;
            e->column = 1;
        } else {
            e->column++;
        }
    }
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e->message, sizeof e->message, fmt, ap);
    va_end(ap);
    free(e->pointer);
    e->pointer = fault == IDM_JSON_NOMEM ? NULL : make_pointer(ps, tail);
    return fault;
}

static enum idm_json_fault
out_of_memory(struct parser *ps)
{
    return fail(ps, IDM_JSON_NOMEM, ps->p, NULL, "out of memory");
}

static void
skip_space(struct parser *ps)
{
    while (ps->p < ps->end && (*ps->p == ' ' || *ps->p == '\t' || *ps->p == '\n' || *ps->p == '\r'))
        ps->p++;
}

static enum idm_json_fault
unexpected(struct parser *ps, const char *expected)
{
    if (ps->p >= ps->end)
        return fail(ps, IDM_JSON_SYNTAX, ps->p, NULL, "unexpected end of the text, expected %s",
                    expected);
    unsigned char c = (unsigned char)*ps->p;
    if (c >= 0x21 && c < 0x7F)
        return fail(ps, IDM_JSON_SYNTAX, ps->p, NULL, "unexpected '%c', expected %s", c, expected);
    return fail(ps, IDM_JSON_SYNTAX, ps->p, NULL, "unexpected byte 0x%02X, expected %s", c,
                expected);
}

static int
hex4(const char *p)
{
    int v = 0;
    for (int i = 0; i < 4; i++) {
        char c = p[i];
        v <<= 4;
        if (c >= '0' && c <= '9')
            v |= c - '0';
        else if (c >= 'a' && c <= 'f')
            v |= c - 'a' + 10;
        else if (c >= 'A' && c <= 'F')
            v |= c - 'A' + 10;
        else
            return -1;
    }
    return v;
}

/* Reads the string at ps->p (at its opening quote) into ps->scratch, NUL-terminated. A fault
 * in a member name names the name as far as it was read. */
static enum idm_json_fault
read_string(struct parser *ps, bool is_key)
{
    struct buf *s = &ps->scratch;
    s->len = 0;
    const char *p = ps->p + 1, *end = ps->end;
#define PARTIAL (is_key ? (buf_putc(s, '\0'), s->oom ? "" : s->b) : NULL)
    for (;;) {
        const char *run = p;
        while (p < end && (unsigned char)*p >= 0x20 && (unsigned char)*p < 0x80 && *p != '"' &&
               *p != '\\')
            p++;
        buf_put(s, run, (size_t)(p - run));
        if (p >= end) {
            ps->p = p;
            return fail(ps, IDM_JSON_SYNTAX, p, PARTIAL,
                        "unexpected end of the text inside a string");
        }
        unsigned char c = (unsigned char)*p;
        if (c == '"') {
            ps->p = p + 1;
            buf_putc(s, '\0');
            return s->oom ? out_of_memory(ps) : IDM_JSON_OK;
        }
        if (c == 0)
            return fail(ps, IDM_JSON_NUL, p, PARTIAL, "a %s contains U+0000 (NUL)",
                        is_key ? "member name" : "string");
        if (c < 0x20)
            return fail(ps, IDM_JSON_SYNTAX, p, PARTIAL,
                        "control character 0x%02X in a string: it must be escaped (\\u%04X)", c, c);
        if (c >= 0x80) {
            size_t n = utf8_length((const unsigned char *)p, (size_t)(end - p));
            if (n == 0)
                return fail(ps, IDM_JSON_UTF8, p, PARTIAL, "a %s is not valid UTF-8 (byte 0x%02X)",
                            is_key ? "member name" : "string", c);
            buf_put(s, p, n);
            p += n;
            continue;
        }
        /* a backslash */
        if (end - p < 2)
            return fail(ps, IDM_JSON_SYNTAX, p, PARTIAL, "unexpected end of the text in an escape");
        char e = p[1], out = 0;
        switch (e) {
        case '"':
            out = '"';
            break;
        case '\\':
            out = '\\';
            break;
        case '/':
            out = '/';
            break;
        case 'b':
            out = '\b';
            break;
        case 'f':
            out = '\f';
            break;
        case 'n':
            out = '\n';
            break;
        case 'r':
            out = '\r';
            break;
        case 't':
            out = '\t';
            break;
        case 'u':
            break;
        default:
            return fail(ps, IDM_JSON_SYNTAX, p, PARTIAL, "invalid escape '\\%c' in a string",
                        (unsigned char)e >= 0x21 && (unsigned char)e < 0x7F ? e : '?');
        }
        if (out != 0) {
            buf_putc(s, out);
            p += 2;
            continue;
        }
        int u = end - p >= 6 ? hex4(p + 2) : -1;
        if (u < 0)
            return fail(ps, IDM_JSON_SYNTAX, p, PARTIAL, "\\u must be followed by four hex digits");
        unsigned long cp = (unsigned long)u;
        if (cp == 0)
            return fail(ps, IDM_JSON_NUL, p, PARTIAL, "a %s contains \\u0000 (NUL)",
                        is_key ? "member name" : "string");
        if (cp >= 0xDC00 && cp <= 0xDFFF)
            return fail(ps, IDM_JSON_UTF8, p, PARTIAL,
                        "\\u%04lX is a low surrogate without a high one before it", cp);
        if (cp >= 0xD800 && cp <= 0xDBFF) {
            int lo = end - p >= 12 && p[6] == '\\' && p[7] == 'u' ? hex4(p + 8) : -1;
            if (lo < 0xDC00 || lo > 0xDFFF)
                return fail(ps, IDM_JSON_UTF8, p, PARTIAL,
                            "\\u%04lX is a high surrogate without a low one after it", cp);
            cp = 0x10000 + ((cp - 0xD800) << 10) + ((unsigned long)lo - 0xDC00);
            p += 6;
        }
        char enc[4];
        buf_put(s, enc, utf8_encode(cp, enc));
        p += 6;
    }
#undef PARTIAL
}

static enum idm_json_fault
read_number(struct parser *ps, double *out)
{
    const char *p = ps->p, *end = ps->end, *start = p;
    if (p < end && *p == '-')
        p++;
    if (p < end && *p == '0') {
        p++;
    } else if (p < end && *p >= '1' && *p <= '9') {
        while (p < end && *p >= '0' && *p <= '9')
            p++;
    } else {
        ps->p = p;
        return unexpected(ps, "a digit");
    }
    if (p < end && *p == '.') {
        p++;
        if (p >= end || *p < '0' || *p > '9') {
            ps->p = p;
            return unexpected(ps, "a digit after the decimal point");
        }
        while (p < end && *p >= '0' && *p <= '9')
            p++;
    }
    if (p < end && (*p == 'e' || *p == 'E')) {
        p++;
        if (p < end && (*p == '+' || *p == '-'))
            p++;
        if (p >= end || *p < '0' || *p > '9') {
            ps->p = p;
            return unexpected(ps, "a digit in the exponent");
        }
        while (p < end && *p >= '0' && *p <= '9')
            p++;
    }
    struct buf *s = &ps->scratch;
    s->len = 0;
    buf_put(s, start, (size_t)(p - start));
    buf_putc(s, '\0');
    if (s->oom)
        return out_of_memory(ps);
    char *stop;
    double d = strtod(s->b, &stop);
    if (*stop != '\0') { /* a locale whose decimal point is not '.' */
        char *dot = strchr(s->b, '.');
        const char *lp = localeconv()->decimal_point;
        if (dot != NULL && lp != NULL && lp[0] != '\0' && lp[1] == '\0') {
            *dot = lp[0];
            d = strtod(s->b, &stop);
        }
    }
    if (isinf(d))
        return fail(ps, IDM_JSON_NUMBER, start, NULL,
                    "the number %.40s%s is beyond the largest double (about 1.8e308)", s->b,
                    s->len > 41 ? "..." : "");
    ps->p = p;
    *out = d;
    return IDM_JSON_OK;
}

static bool
literal(struct parser *ps, const char *word, size_t n)
{
    if ((size_t)(ps->end - ps->p) < n || memcmp(ps->p, word, n) != 0)
        return false;
    ps->p += n;
    return true;
}

struct member {
    const cJSON *item;
    size_t at; /* its position in the object */
};

static int
member_order(const void *a, const void *b)
{
    const struct member *x = a, *y = b;
    int c = strcmp(x->item->string, y->item->string);
    if (c != 0)
        return c;
    return (x->at > y->at) - (x->at < y->at);
}

/* The first member (in document order) whose name an earlier member of obj already has, or
 * NULL. Small objects are compared pairwise, larger ones sorted: O(n log n). */
static const cJSON *
first_duplicate(struct parser *ps, const cJSON *obj, size_t n, bool *oom)
{
    *oom = false;
    if (n < 2)
        return NULL;
    if (n <= 16) {
        for (const cJSON *b = obj->child->next; b != NULL; b = b->next)
            for (const cJSON *a = obj->child; a != b; a = a->next)
                if (strcmp(a->string, b->string) == 0)
                    return b;
        return NULL;
    }
    if (ps->members_cap < n) {
        struct member *m = realloc(ps->members, n * sizeof *m);
        if (m == NULL) {
            *oom = true;
            return NULL;
        }
        ps->members = m;
        ps->members_cap = n;
    }
    size_t i = 0;
    for (const cJSON *c = obj->child; c != NULL && i < n; c = c->next, i++)
        ps->members[i] = (struct member){c, i};
    qsort(ps->members, i, sizeof *ps->members, member_order);
    /* in a run of equal names the second is the duplicate; of those, the first */
    const struct member *best = NULL;
    for (size_t k = 1; k < i; k++)
        if (strcmp(ps->members[k].item->string, ps->members[k - 1].item->string) == 0 &&
            (k < 2 ||
             strcmp(ps->members[k - 1].item->string, ps->members[k - 2].item->string) != 0) &&
            (best == NULL || ps->members[k].at < best->at))
            best = &ps->members[k];
    return best ? best->item : NULL;
}

static enum idm_json_fault
push(struct parser *ps, cJSON *node)
{
    if (ps->depth == ps->cap) {
        size_t cap = ps->cap ? ps->cap * 2 : 16;
        struct frame *s = realloc(ps->stack, cap * sizeof *s);
        if (s == NULL) {
            cJSON_Delete(node);
            return out_of_memory(ps);
        }
        ps->stack = s;
        ps->cap = cap;
    }
    ps->stack[ps->depth++] = (struct frame){.node = node};
    return IDM_JSON_OK;
}

/* Attaches a finished value to the open container (or makes it the document). */
static void
attach(struct parser *ps, cJSON *item, cJSON **root)
{
    if (ps->depth == 0) {
        *root = item;
        return;
    }
    struct frame *f = &ps->stack[ps->depth - 1];
    if (cJSON_IsObject(f->node)) {
        item->string = f->key; /* cJSON_malloc'd: cJSON_Delete frees it */
        f->key = NULL;
    }
    cJSON_AddItemToArray(f->node, item);
    f->count++;
    f->reading = false;
}

static void
parser_cleanup(struct parser *ps)
{
    for (size_t i = ps->depth; i-- > 0;) {
        cJSON_free(ps->stack[i].key);
        cJSON_Delete(ps->stack[i].node);
    }
    free(ps->stack);
    free(ps->scratch.b);
    free(ps->members);
}

/* Reads a member name and its colon; leaves ps->p at the value. */
static enum idm_json_fault
read_key(struct parser *ps)
{
    struct frame *f = &ps->stack[ps->depth - 1];
    if (ps->p >= ps->end || *ps->p != '"')
        return unexpected(ps, "a member name in double quotes");
    enum idm_json_fault r = read_string(ps, true);
    if (r != IDM_JSON_OK)
        return r;
    char *key = cJSON_malloc(ps->scratch.len);
    if (key == NULL)
        return out_of_memory(ps);
    memcpy(key, ps->scratch.b, ps->scratch.len);
    f->key = key;
    f->name = key;
    f->reading = true;
    skip_space(ps);
    if (ps->p >= ps->end || *ps->p != ':')
        return unexpected(ps, "':' after the member name");
    ps->p++;
    return IDM_JSON_OK;
}

static enum idm_json_fault
parse(struct parser *ps, cJSON **root)
{
    const struct idm_json_limits *lim = ps->limits;
    enum idm_json_fault r;
    for (;;) {
        /* a value */
        skip_space(ps);
        if (lim->max_depth > 0 && ps->depth + 1 > (size_t)lim->max_depth)
            return fail(ps, IDM_JSON_DEPTH, ps->p, NULL, "the document nests deeper than %d levels",
                        lim->max_depth);
        if (lim->max_nodes > 0 && ps->nodes >= lim->max_nodes)
            return fail(ps, IDM_JSON_NODES, ps->p, NULL, "the document has more than %zu values",
                        lim->max_nodes);
        ps->nodes++;
        cJSON *item = NULL;
        char c = ps->p < ps->end ? *ps->p : '\0';
        if (c == '{' || c == '[') {
            item = c == '{' ? cJSON_CreateObject() : cJSON_CreateArray();
            if (item == NULL)
                return out_of_memory(ps);
            if ((r = push(ps, item)) != IDM_JSON_OK)
                return r;
            ps->p++;
            skip_space(ps);
            if (ps->p < ps->end && *ps->p == (c == '{' ? '}' : ']')) {
                ps->p++;
                goto close;
            }
            if (c == '{' && (r = read_key(ps)) != IDM_JSON_OK)
                return r;
            ps->stack[ps->depth - 1].reading = true;
            continue;
        }
        if (c == '"') {
            if ((r = read_string(ps, false)) != IDM_JSON_OK)
                return r;
            item = cJSON_CreateString(ps->scratch.b);
        } else if (c == '-' || (c >= '0' && c <= '9')) {
            double d = 0;
            if ((r = read_number(ps, &d)) != IDM_JSON_OK)
                return r;
            item = cJSON_CreateNumber(d);
        } else if (literal(ps, "true", 4)) {
            item = cJSON_CreateTrue();
        } else if (literal(ps, "false", 5)) {
            item = cJSON_CreateFalse();
        } else if (literal(ps, "null", 4)) {
            item = cJSON_CreateNull();
        } else {
            return unexpected(ps, "a value");
        }
        if (item == NULL)
            return out_of_memory(ps);
        attach(ps, item, root);
        /* after a value: the next member or element, or the end of containers */
        for (;;) {
            if (ps->depth == 0)
                return IDM_JSON_OK;
            skip_space(ps);
            struct frame *f = &ps->stack[ps->depth - 1];
            bool is_object = cJSON_IsObject(f->node);
            if (ps->p < ps->end && *ps->p == ',') {
                ps->p++;
                if (is_object) {
                    skip_space(ps);
                    if ((r = read_key(ps)) != IDM_JSON_OK)
                        return r;
                }
                f->reading = true;
                break;
            }
            if (ps->p >= ps->end || *ps->p != (is_object ? '}' : ']'))
                return unexpected(ps, is_object ? "',' or '}'" : "',' or ']'");
            ps->p++;
        close:
            f = &ps->stack[ps->depth - 1];
            if (cJSON_IsObject(f->node)) {
                bool oom;
                const cJSON *dup = first_duplicate(ps, f->node, f->count, &oom);
                if (oom)
                    return out_of_memory(ps);
                if (dup != NULL)
                    return fail(ps, IDM_JSON_DUPLICATE, ps->p - 1, dup->string,
                                "the object names the member \"%.60s\" more than once",
                                dup->string);
            }
            item = f->node;
            ps->depth--;
            attach(ps, item, root);
        }
    }
}

enum idm_json_fault
idm_json_parse(const char *text, size_t len, const struct idm_json_limits *limits, cJSON **out,
               struct idm_json_error *err)
{
    static const struct idm_json_limits none = {0, 0};
    *out = NULL;
    if (err != NULL) {
        err->fault = IDM_JSON_OK;
        err->pointer = NULL;
        err->message[0] = '\0';
        err->offset = 0;
        err->line = err->column = 1;
    }
    struct parser ps = {
        .text = text,
        .p = text,
        .end = text + len,
        .limits = limits ? limits : &none,
        .err = err,
    };
    cJSON *root = NULL;
    enum idm_json_fault r = parse(&ps, &root);
    if (r == IDM_JSON_OK) {
        skip_space(&ps);
        if (ps.p != ps.end)
            r = fail(&ps, IDM_JSON_SYNTAX, ps.p, NULL, "unexpected text after the JSON value");
    }
    parser_cleanup(&ps);
    if (r != IDM_JSON_OK) {
        cJSON_Delete(root);
        return r;
    }
    *out = root;
    return IDM_JSON_OK;
}

void
idm_json_error_cleanup(struct idm_json_error *err)
{
    free(err->pointer);
    err->pointer = NULL;
}

const char *
idm_json_rule(enum idm_json_fault fault)
{
    switch (fault) {
    case IDM_JSON_SYNTAX:
        return "R-API-JSON";
    case IDM_JSON_UTF8:
        return "R-API-JSON-UTF8";
    case IDM_JSON_NUL:
        return "R-API-JSON-NUL";
    case IDM_JSON_DUPLICATE:
        return "R-API-JSON-DUPLICATE";
    case IDM_JSON_NUMBER:
        return "R-API-JSON-NUMBER";
    case IDM_JSON_DEPTH:
        return "R-API-JSON-DEPTH";
    case IDM_JSON_NODES:
        return "R-API-JSON-NODES";
    case IDM_JSON_OK:
    case IDM_JSON_NOMEM:
        break;
    }
    return NULL;
}

bool
idm_json_utf8_valid(const char *s, size_t len)
{
    const unsigned char *p = (const unsigned char *)s, *end = p + len;
    while (p < end) {
        if (*p == 0)
            return false;
        size_t n = utf8_length(p, (size_t)(end - p));
        if (n == 0)
            return false;
        p += n;
    }
    return true;
}

/* ---- the writer ------------------------------------------------------------------------ */

/* %.*g of d in the C locale's form, with the exponent shortened ("1e+15" -> "1e15",
 * "1e-05" -> "1e-5"); true when strtod reads it back as d. */
static bool
format_g(double d, int precision, char *out, size_t *len)
{
    char tmp[IDM_JSON_NUMBER_MAX];
    int n = snprintf(tmp, sizeof tmp, "%.*g", precision, d);
    if (n <= 0 || (size_t)n >= sizeof tmp)
        return false;
    bool same = strtod(tmp, NULL) == d; /* in the locale snprintf wrote in */
    size_t o = 0;
    for (int i = 0; i < n; i++) {
        char c = tmp[i];
        if (c == 'e') {
            out[o++] = 'e';
            i++;
            if (tmp[i] == '-')
                out[o++] = '-';
            else if (tmp[i] != '+')
                i--;
            while (tmp[i + 1] == '0' && tmp[i + 2] != '\0')
                i++;
            continue;
        }
        out[o++] = (c >= '0' && c <= '9') || c == '-' ? c : '.';
    }
    out[o] = '\0';
    *len = o;
    return same;
}

size_t
idm_json_format_number(double d, char buf[IDM_JSON_NUMBER_MAX])
{
    if (!isfinite(d)) {
        memcpy(buf, "null", 5);
        return 4;
    }
    if (d == 0) {
        const char *z = signbit(d) ? "-0" : "0";
        size_t n = strlen(z);
        memcpy(buf, z, n + 1);
        return n;
    }
    /* integers below 2^53 as plain digits, whatever their length: decoders into integer types
     * refuse 1e6; every one of them is exact */
    if (d == floor(d) && fabs(d) < 9007199254740992.0) {
        char digits[IDM_JSON_NUMBER_MAX];
        unsigned long long v = (unsigned long long)fabs(d);
        size_t n = 0, o = 0;
        do {
            digits[n++] = (char)('0' + v % 10);
            v /= 10;
        } while (v != 0);
        if (d < 0)
            buf[o++] = '-';
        while (n > 0)
            buf[o++] = digits[--n];
        buf[o] = '\0';
        return o;
    }
    size_t len = 0;
    int precision = 15;
    /* 15 digits always read back for a normal double when fewer would; subnormals have less
     * precision and may need fewer */
    if (fabs(d) < DBL_MIN)
        precision = 1;
    while (!format_g(d, precision, buf, &len) && precision < 17)
        precision++;
    return len;
}

static void
write_string(struct buf *b, const char *s)
{
    static const char hex[] = "0123456789abcdef";
    buf_putc(b, '"');
    if (s != NULL) {
        size_t n = strlen(s);
        const unsigned char *p = (const unsigned char *)s, *end = p + n;
        while (p < end) {
            const unsigned char *run = p;
            while (p < end && *p >= 0x20 && *p < 0x80 && *p != '"' && *p != '\\')
                p++;
            buf_put(b, run, (size_t)(p - run));
            if (p >= end)
                break;
            unsigned c = *p;
            if (c >= 0x80) {
                size_t len = utf8_length(p, (size_t)(end - p));
                if (len == 0) {
                    buf_put(b, "\xEF\xBF\xBD", 3); /* U+FFFD for a byte that is not UTF-8 */
                    p++;
                } else {
                    buf_put(b, p, len);
                    p += len;
                }
                continue;
            }
            char esc[6] = {'\\', 0};
            size_t en = 2;
            switch (c) {
            case '"':
                esc[1] = '"';
                break;
            case '\\':
                esc[1] = '\\';
                break;
            case '\b':
                esc[1] = 'b';
                break;
            case '\f':
                esc[1] = 'f';
                break;
            case '\n':
                esc[1] = 'n';
                break;
            case '\r':
                esc[1] = 'r';
                break;
            case '\t':
                esc[1] = 't';
                break;
            default:
                esc[1] = 'u';
                esc[2] = '0';
                esc[3] = '0';
                esc[4] = hex[c >> 4];
                esc[5] = hex[c & 15];
                en = 6;
            }
            buf_put(b, esc, en);
            p++;
        }
    }
    buf_putc(b, '"');
}

static void
write_scalar(struct buf *b, const cJSON *item)
{
    switch (item->type & 0xFF) {
    case cJSON_False:
        buf_put(b, "false", 5);
        break;
    case cJSON_True:
        buf_put(b, "true", 4);
        break;
    case cJSON_Number: {
        char num[IDM_JSON_NUMBER_MAX];
        buf_put(b, num, idm_json_format_number(item->valuedouble, num));
        break;
    }
    case cJSON_String:
        write_string(b, item->valuestring);
        break;
    case cJSON_Raw:
        if (item->valuestring != NULL) {
            buf_put(b, item->valuestring, strlen(item->valuestring));
            break;
        }
        /* fall through */
    default:
        buf_put(b, "null", 4);
        break;
    }
}

char *
idm_json_print(const cJSON *item, size_t *len)
{
    if (item == NULL)
        return NULL;
    struct buf b = {0};
    buf_reserve(&b, 256);
    const cJSON **stack = NULL; /* the open containers */
    size_t depth = 0, cap = 0;
    const cJSON *cur = item;
    while (!b.oom) {
        if (depth > 0 && cJSON_IsObject(stack[depth - 1])) {
            write_string(&b, cur->string);
            buf_putc(&b, ':');
        }
        bool is_object = cJSON_IsObject(cur);
        if (is_object || cJSON_IsArray(cur)) {
            buf_putc(&b, is_object ? '{' : '[');
            if (cur->child != NULL) {
                if (depth == cap) {
                    size_t ncap = cap ? cap * 2 : 16;
                    const cJSON **s = realloc(stack, ncap * sizeof *s);
                    if (s == NULL) {
                        b.oom = true;
                        break;
                    }
                    stack = s;
                    cap = ncap;
                }
                stack[depth++] = cur;
                cur = cur->child;
                continue;
            }
            buf_putc(&b, is_object ? '}' : ']');
        } else {
            write_scalar(&b, cur);
        }
        /* the next sibling, or close containers until one has one */
        while (depth > 0 && cur->next == NULL) {
            cur = stack[--depth];
            buf_putc(&b, cJSON_IsObject(cur) ? '}' : ']');
        }
        if (depth == 0)
            break;
        buf_putc(&b, ',');
        cur = cur->next;
    }
    free(stack);
    buf_putc(&b, '\0');
    if (b.oom) {
        free(b.b);
        return NULL;
    }
    if (len != NULL)
        *len = b.len - 1;
    return b.b;
}

/* ---- picking members without building the rest ---------------------------------------- */

static const char *
pick_space(const char *p, const char *end)
{
    while (p < end && (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r'))
        p++;
    return p;
}

/* Past the string that starts at p (at its '"'); NULL when it does not end. */
static const char *
pick_string_end(const char *p, const char *end)
{
    for (p++; p < end; p++) {
        if (*p == '\\')
            p++;
        else if (*p == '"')
            return p + 1;
    }
    return NULL;
}

/* Past the value that starts at p; NULL when it cannot be skipped. Only brackets and strings
 * are followed: the value's own syntax is checked when it is picked, not when it is skipped. */
static const char *
pick_value_end(const char *p, const char *end)
{
    if (p >= end)
        return NULL;
    if (*p == '"')
        return pick_string_end(p, end);
    if (*p != '{' && *p != '[') {
        while (p < end && *p != ',' && *p != '}' && *p != ']' && *p != ' ' && *p != '\t' &&
               *p != '\n' && *p != '\r')
            p++;
        return p;
    }
    size_t depth = 0;
    while (p < end) {
        if (*p == '"') {
            p = pick_string_end(p, end);
            if (p == NULL)
                return NULL;
            continue;
        }
        if (*p == '{' || *p == '[')
            depth++;
        else if ((*p == '}' || *p == ']') && --depth == 0)
            return p + 1;
        p++;
    }
    return NULL;
}

enum idm_json_fault
idm_json_pick(const char *text, size_t len, const char *const *names, size_t n,
              const struct idm_json_limits *limits, cJSON **out, struct idm_json_error *err)
{
    *out = NULL;
    const char *p = pick_space(text, text + len), *end = text + len;
    if (p >= end || *p != '{')
        return IDM_JSON_SYNTAX;
    cJSON *obj = cJSON_CreateObject();
    if (obj == NULL)
        return IDM_JSON_NOMEM;
    p = pick_space(p + 1, end);
    if (p < end && *p == '}')
        p = NULL; /* empty: done */
    while (p != NULL) {
        if (p >= end || *p != '"')
            goto syntax;
        const char *name = p + 1, *name_end = pick_string_end(p, end);
        if (name_end == NULL)
            goto syntax;
        size_t name_len = (size_t)(name_end - 1 - name);
        p = pick_space(name_end, end);
        if (p >= end || *p != ':')
            goto syntax;
        const char *value = pick_space(p + 1, end), *value_end = pick_value_end(value, end);
        if (value_end == NULL)
            goto syntax;
        for (size_t i = 0; i < n; i++) {
            if (strlen(names[i]) != name_len || memcmp(names[i], name, name_len) != 0 ||
                memchr(name, '\\', name_len) != NULL)
                continue;
            cJSON *v = NULL;
            enum idm_json_fault f =
                idm_json_parse(value, (size_t)(value_end - value), limits, &v, err);
            if (f != IDM_JSON_OK) {
                cJSON_Delete(obj);
                return f;
            }
            if (cJSON_GetObjectItemCaseSensitive(obj, names[i]) != NULL ||
                !cJSON_AddItemToObject(obj, names[i], v)) {
                cJSON_Delete(v); /* a second member of that name: the first stands */
                if (cJSON_GetObjectItemCaseSensitive(obj, names[i]) == NULL) {
                    cJSON_Delete(obj);
                    return IDM_JSON_NOMEM;
                }
            }
            break;
        }
        p = pick_space(value_end, end);
        if (p < end && *p == ',') {
            p = pick_space(p + 1, end);
        } else if (p < end && *p == '}') {
            p = NULL;
        } else {
            goto syntax;
        }
    }
    *out = obj;
    return IDM_JSON_OK;
syntax:
    cJSON_Delete(obj);
    return IDM_JSON_SYNTAX;
}
