/*
 * Stored is what was sent (issue 9): bodies with U+0000, invalid UTF-8, duplicate member names
 * or numbers beyond a double are refused at the pointer of the fault, so is %00 in the path
 * or query; and whatever is taken comes back exactly: a property test PUTs random JSON values
 * under a material's Extensions and GETs them back (seed in IDMAT_JSON_SEED to replay one).
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <cmocka.h>

#include <inttypes.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fixtures.h"
#include "harness.h"

static struct th_server server;

static int
start(void **state)
{
    if (th_group_start(state, &server, NULL) != 0)
        return -1;
    tf_project(&server, "Strict");
    return 0;
}

/* Valid UTF-8 by decoding (an independent check of what the server writes). */
static bool
utf8_ok(const char *text, size_t len)
{
    const unsigned char *s = (const unsigned char *)text;
    for (size_t i = 0; i < len;) {
        unsigned c = s[i];
        size_t n = c < 0x80             ? 1
                   : (c & 0xE0) == 0xC0 ? 2
                   : (c & 0xF0) == 0xE0 ? 3
                   : (c & 0xF8) == 0xF0 ? 4
                                        : 0;
        if (n == 0 || i + n > len)
            return false;
        uint32_t cp = n == 1 ? c : n == 2 ? c & 0x1F : n == 3 ? c & 0x0F : c & 0x07;
        for (size_t k = 1; k < n; k++) {
            if ((s[i + k] & 0xC0) != 0x80)
                return false;
            cp = cp << 6 | (s[i + k] & 0x3F);
        }
        static const uint32_t least[] = {0, 0, 0x80, 0x800, 0x10000};
        if (cp < least[n] || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF))
            return false;
        i += n;
    }
    return true;
}

static void
put_refused(const char *path, const char *body, size_t len, long status, const char *rule,
            const char *pointer)
{
    struct th_response r;
    const char *hdrs[] = {"Content-Type: application/json", NULL};
    assert_int_equal(th_request(&server, "PUT", path, hdrs, body, len, &r), 0);
    th_assert_problem(&r, status, rule, "pointer", pointer);
    th_response_free(&r);
}

/* The examples, and each kind of refusal: nothing is stored. */
static void
test_refused_bodies(void **state)
{
    (void)state;
    static const struct {
        const char *body;
        size_t len; /* 0: strlen */
        long status;
        const char *rule, *pointer;
    } cases[] = {
        {"{\"DiffuseMap\":\"NulTex\\u0000junk\"}", 0, 422, "R-API-JSON-NUL", "/DiffuseMap"},
        {"{\"DiffuseMap\":\"NulTex\0junk\"}", 28, 422, "R-API-JSON-NUL", "/DiffuseMap"},
        {"{\"Extensions\":{\"a\\u0000b\":1,\"a\":2}}", 0, 422, "R-API-JSON-NUL", "/Extensions/a"},
        {"{\"Extensions\":{\"a\":1,\"a\":2}}", 0, 422, "R-API-JSON-DUPLICATE", "/Extensions/a"},
        {"{\"Alpha\":1,\"Alpha\":0.5}", 0, 422, "R-API-JSON-DUPLICATE", "/Alpha"},
        {"{\"Extensions\":{\"t\":\"\xC3(\"}}", 0, 400, "R-API-JSON-UTF8", "/Extensions/t"},
        {"{\"Extensions\":{\"\xED\xA0\x80\":1}}", 0, 400, "R-API-JSON-UTF8", "/Extensions/"},
        {"{\"Extensions\":{\"s\":[\"\\uD83D\"]}}", 0, 400, "R-API-JSON-UTF8", "/Extensions/s/0"},
        {"{\"Extensions\":{\"n\":1e400}}", 0, 422, "R-API-JSON-NUMBER", "/Extensions/n"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        put_refused("/v1/projects/Strict/materials/Refused", cases[i].body,
                    cases[i].len ? cases[i].len : strlen(cases[i].body), cases[i].status,
                    cases[i].rule, cases[i].pointer);
        tf_call(&server, "GET", "/v1/projects/Strict/materials/Refused", NULL, NULL, 404, NULL);
    }
}

/* %00 in the path would cut the name at the NUL: PUT .../Nul%00x must not write Nul. */
static void
test_nul_in_url(void **state)
{
    (void)state;
    struct th_response r;
    const char *hdrs[] = {"Content-Type: application/json", NULL};
    assert_int_equal(
        th_request(&server, "PUT", "/v1/projects/Strict/materials/Nul%00x", hdrs, "{}", 2, &r), 0);
    th_assert_problem(&r, 400, "R-API-PATH", "path", "/v1/projects/Strict/materials/Nul%00x");
    th_response_free(&r);
    tf_call(&server, "GET", "/v1/projects/Strict/materials/Nul", NULL, NULL, 404, NULL);
    cJSON *list = tf_get_json(&server, "/v1/projects/Strict/materials", NULL);
    char *text = cJSON_PrintUnformatted(list);
    assert_null(strstr(text, "Nul"));
    free(text);
    cJSON_Delete(list);

    assert_int_equal(th_request(&server, "GET", "/v1/projects/Strict/materials?limit=5&q=Nu%00l",
                                NULL, NULL, 0, &r),
                     0);
    th_assert_problem(&r, 400, "R-API-QUERY", "query", "q");
    th_response_free(&r);
    /* an encoded character that is not NUL still works */
    tf_call(&server, "GET", "/v1/projects/Strict/materials?q=%4Eul", NULL, NULL, 200, NULL);
}

/* A project Title and a token name in invalid UTF-8 are refused over HTTP and on the command
 * line; the public project list stays valid UTF-8 and keeps real non-ASCII text. */
static void
test_invalid_utf8_names(void **state)
{
    (void)state;
    struct th_response r;
    const char *hdrs[] = {"Content-Type: application/json", NULL};
    const char bad_project[] = "{\"Name\":\"BadTitle\",\"Title\":\"Caf\xE9\"}"; /* Latin-1 é */
    assert_int_equal(
        th_request(&server, "POST", "/v1/projects", hdrs, bad_project, strlen(bad_project), &r), 0);
    th_assert_problem(&r, 400, "R-API-JSON-UTF8", "pointer", "/Title");
    th_response_free(&r);
    tf_call(&server, "GET", "/v1/projects/BadTitle", NULL, NULL, 404, NULL);
    tf_call(&server, "PATCH", "/v1/projects/Strict", "{\"Title\":\"\xF4\x90\x80\x80\"}", NULL, 400,
            NULL);

    const char bad_token[] = "{\"scope\":\"read\",\"name\":\"\xC0\xAF\"}"; /* overlong '/' */
    assert_int_equal(
        th_request(&server, "POST", "/v1/tokens", hdrs, bad_token, strlen(bad_token), &r), 0);
    th_assert_problem(&r, 400, "R-API-JSON-UTF8", "pointer", "/name");
    th_response_free(&r);

    char *out = NULL;
    const char *create[] = {"token",         "create",      "--data-dir",
                            server.data_dir, "--scope",     "read",
                            "--name",        "bad\xFFname", NULL};
    assert_int_equal(th_run(create, &out), 2);
    assert_non_null(strstr(out, "UTF-8"));
    free(out);
    const char *list[] = {"token", "list", "--data-dir", server.data_dir, NULL};
    assert_int_equal(th_run(list, &out), 0);
    assert_null(strstr(out, "bad"));
    free(out);

    const char *title = "W\xC3\xA4lder \xE2\x82\xAC \xF0\x9F\x98\x80 \\\" \\n";
    char *good =
        tf_printf("{\"Name\":\"GoodTitle\",\"Title\":\"%s\",\"Visibility\":\"public\"}", title);
    tf_call(&server, "POST", "/v1/projects", good, NULL, 201, NULL);
    free(good);
    assert_int_equal(th_request_as(&server, NULL, "GET", "/v1/projects", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    assert_true(utf8_ok(r.body, r.body_len));
    assert_non_null(strstr(r.body, "W\xC3\xA4lder \xE2\x82\xAC \xF0\x9F\x98\x80 \\\" \\n"));
    th_response_free(&r);
}

/* Numbers come back in the shortest form that reads back as the same double. */
static void
test_numbers_round_trip(void **state)
{
    (void)state;
    tf_call(&server, "PUT", "/v1/projects/Strict/materials/Numbers",
            "{\"Extensions\":{\"a\":0.30000000000000004,\"b\":5e-324,\"c\":1.7976931348623157e308,"
            "\"d\":-0,\"e\":123456789012345678901234567890,\"f\":9007199254740993,\"g\":1E2,"
            "\"h\":0.1}}",
            NULL, 201, NULL);
    struct th_response r;
    assert_int_equal(
        th_request(&server, "GET", "/v1/projects/Strict/materials/Numbers", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    assert_non_null(strstr(r.body, "\"Extensions\":{\"a\":0.30000000000000004,\"b\":5e-324,"
                                   "\"c\":1.7976931348623157e308,\"d\":-0,"
                                   "\"e\":1.2345678901234568e29,\"f\":9007199254740992,"
                                   "\"g\":100,\"h\":0.1}"));
    th_response_free(&r);
}

/* ---- the property test ---------------------------------------------------------------- */

static uint64_t rng;

static uint64_t
next(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
}

static unsigned
pick(unsigned n)
{
    return (unsigned)(next() % n);
}

struct text {
    char *b;
    size_t len, cap;
};

static void
put(struct text *t, const char *s, size_t n)
{
    if (t->len + n + 1 > t->cap) {
        t->cap = (t->len + n + 1) * 2;
        t->b = realloc(t->b, t->cap);
        assert_non_null(t->b);
    }
    memcpy(t->b + t->len, s, n);
    t->len += n;
    t->b[t->len] = '\0';
}

static void
puts_(struct text *t, const char *s)
{
    put(t, s, strlen(s));
}

static size_t
encode(uint32_t cp, char *out)
{
    if (cp < 0x80) {
        out[0] = (char)cp;
        return 1;
    }
    if (cp < 0x800) {
        out[0] = (char)(0xC0 | cp >> 6);
        out[1] = (char)(0x80 | (cp & 0x3F));
        return 2;
    }
    if (cp < 0x10000) {
        out[0] = (char)(0xE0 | cp >> 12);
        out[1] = (char)(0x80 | (cp >> 6 & 0x3F));
        out[2] = (char)(0x80 | (cp & 0x3F));
        return 3;
    }
    out[0] = (char)(0xF0 | cp >> 18);
    out[1] = (char)(0x80 | (cp >> 12 & 0x3F));
    out[2] = (char)(0x80 | (cp >> 6 & 0x3F));
    out[3] = (char)(0x80 | (cp & 0x3F));
    return 4;
}

/* A random code point other than U+0000: ASCII, the characters JSON escapes, controls, BMP,
 * the edges of the planes, astral. */
static uint32_t
random_char(void)
{
    static const uint32_t special[] = {'"',    '\\',   '/',    '\b',    '\f',    '\n',
                                       '\r',   '\t',   0x01,   0x1F,    0x7F,    0x80,
                                       0xE9,   0x7FF,  0x800,  0x20AC,  0x2028,  0xD7FF,
                                       0xE000, 0xFFFD, 0xFFFF, 0x10000, 0x1F600, 0x10FFFF};
    switch (pick(4)) {
    case 0:
        return 0x20 + pick(0x5F);
    case 1:
        return special[pick(sizeof special / sizeof special[0])];
    case 2: {
        uint32_t cp = 1 + pick(0xFFFF);
        return cp >= 0xD800 && cp <= 0xDFFF ? cp - 0x800 : cp;
    }
    default:
        return 0x10000 + pick(0x100000);
    }
}

/* A random string, written to t with a random choice of escapes; its bytes go to value. */
static void
random_string(struct text *t, struct text *value)
{
    unsigned n = pick(4) == 0 ? 0 : pick(12);
    puts_(t, "\"");
    put(value, "", 0);
    for (unsigned i = 0; i < n; i++) {
        uint32_t cp = random_char();
        char enc[4], esc[16];
        put(value, enc, encode(cp, enc));
        const char *shortesc = cp == '"'    ? "\\\""
                               : cp == '\\' ? "\\\\"
                               : cp == '\b' ? "\\b"
                               : cp == '\f' ? "\\f"
                               : cp == '\n' ? "\\n"
                               : cp == '\r' ? "\\r"
                               : cp == '\t' ? "\\t"
                               : cp == '/'  ? "\\/"
                                            : NULL;
        bool must = cp < 0x20 || cp == '"' || cp == '\\';
        unsigned how = pick(3);
        if (shortesc != NULL && (how == 0 || (must && how == 1))) {
            puts_(t, shortesc);
        } else if (must || how == 1) {
            if (cp >= 0x10000) {
                uint32_t v = cp - 0x10000;
                snprintf(esc, sizeof esc, pick(2) ? "\\u%04X\\u%04X" : "\\u%04x\\u%04x",
                         0xD800 + (v >> 10), 0xDC00 + (v & 0x3FF));
            } else {
                snprintf(esc, sizeof esc, pick(2) ? "\\u%04X" : "\\u%04x", cp);
            }
            puts_(t, esc);
        } else {
            put(t, enc, encode(cp, enc));
        }
    }
    puts_(t, "\"");
}

/* A random number written in one of JSON's forms; its double goes to *d. */
static void
random_number(struct text *t, double *d)
{
    char s[64];
    uint64_t bits;
    switch (pick(9)) {
    case 0:
        snprintf(s, sizeof s, "%d", (int)pick(2001) - 1000);
        break;
    case 1: /* near 2^53 */
        snprintf(s, sizeof s, "%s%" PRId64, pick(2) ? "-" : "",
                 (int64_t)9007199254740992 - 3 + (int64_t)pick(7));
        break;
    case 2:
        snprintf(s, sizeof s, "%.17g", ldexp((double)(next() >> 11), 900 + (int)pick(70)));
        break;
    case 3:
        snprintf(s, sizeof s, "%.17g", ldexp((double)(next() >> 11), -1100 - (int)pick(20)));
        break;
    case 4:
        snprintf(s, sizeof s, "%s", pick(2) ? "-0" : "-0.0e0");
        break;
    case 5:
        do {
            bits = next();
            memcpy(d, &bits, sizeof *d);
        } while (!isfinite(*d));
        snprintf(s, sizeof s, pick(2) ? "%.17g" : "%.17E", *d);
        break;
    case 6:
        snprintf(s, sizeof s, "%.*f", (int)pick(6), (double)(int)pick(100000) / 1000.0 - 50);
        break;
    case 7:
        snprintf(s, sizeof s, "%de%s%d", 1 + (int)pick(9), pick(2) ? "-" : "+", (int)pick(300));
        break;
    default:
        snprintf(s, sizeof s, "0.%017" PRIu64, next() % UINT64_C(100000000000000000));
        break;
    }
    /* %g may write inf or nan for none of these; keep the text as JSON */
    puts_(t, s);
    *d = strtod(s, NULL);
}

/* A random value at depth, written to t and built as want. */
static cJSON *
random_value(struct text *t, int depth)
{
    unsigned kind = depth >= 4 ? 2 + pick(4) : pick(6);
    struct text v = {0};
    cJSON *want = NULL;
    switch (kind) {
    case 0:
    case 1: {
        bool object = kind == 0;
        want = object ? cJSON_CreateObject() : cJSON_CreateArray();
        puts_(t, object ? "{" : "[");
        unsigned n = pick(5);
        for (unsigned i = 0; i < n; i++) {
            if (i > 0)
                puts_(t, pick(4) ? "," : " ,\n\t");
            char *key = NULL;
            if (object) {
                struct text kt = {0}, kv = {0};
                random_string(&kt, &kv);
                /* names must differ: the index makes them so */
                char suffix[16];
                snprintf(suffix, sizeof suffix, "#%u", i);
                put(&kv, suffix, strlen(suffix));
                kt.len--; /* the closing quote */
                puts_(&kt, suffix);
                puts_(&kt, "\"");
                puts_(t, kt.b);
                puts_(t, pick(3) ? ":" : " : ");
                key = kv.b;
                free(kt.b);
            }
            cJSON *item = random_value(t, depth + 1);
            if (object)
                cJSON_AddItemToObject(want, key, item);
            else
                cJSON_AddItemToArray(want, item);
            free(key);
        }
        puts_(t, object ? "}" : "]");
        break;
    }
    case 2:
        random_string(t, &v);
        want = cJSON_CreateString(v.b);
        break;
    case 3: {
        double d;
        random_number(t, &d);
        want = cJSON_CreateNumber(d);
        break;
    }
    case 4:
        puts_(t, pick(2) ? "true" : "false");
        want = cJSON_CreateBool(t->b[t->len - 1] == 'e' && t->b[t->len - 2] == 'u');
        break;
    default:
        puts_(t, "null");
        want = cJSON_CreateNull();
        break;
    }
    free(v.b);
    return want;
}

/* Equal as stored: same types, object members in the same order, numbers the same double
 * (-0 is not 0), strings the same bytes. Says where they differ in where. */
static bool
same(const cJSON *a, const cJSON *b, char *where, size_t n)
{
    if ((a->type & 0xFF) != (b->type & 0xFF)) {
        snprintf(where, n, "type %d vs %d", a->type & 0xFF, b->type & 0xFF);
        return false;
    }
    if (cJSON_IsNumber(a) && memcmp(&a->valuedouble, &b->valuedouble, sizeof(double)) != 0) {
        snprintf(where, n, "number %.17g vs %.17g", a->valuedouble, b->valuedouble);
        return false;
    }
    if (cJSON_IsString(a) && strcmp(a->valuestring, b->valuestring) != 0) {
        snprintf(where, n, "string [%s] vs [%s]", a->valuestring, b->valuestring);
        return false;
    }
    const cJSON *x = a->child, *y = b->child;
    for (; x != NULL && y != NULL; x = x->next, y = y->next) {
        if (cJSON_IsObject(a) && strcmp(x->string, y->string) != 0) {
            snprintf(where, n, "member [%s] vs [%s]", x->string, y->string);
            return false;
        }
        if (!same(x, y, where, n))
            return false;
    }
    if (x != NULL || y != NULL) {
        snprintf(where, n, "a different number of members or elements");
        return false;
    }
    return true;
}

static void
test_property_round_trip(void **state)
{
    (void)state;
    const char *env = getenv("IDMAT_JSON_SEED");
    uint64_t seed = env ? strtoull(env, NULL, 0) : (uint64_t)time(NULL) * 2654435761u;
    if (seed == 0)
        seed = 1;
    rng = seed;
    enum { ROUNDS = 200 };
    for (int i = 0; i < ROUNDS; i++) {
        struct text body = {0};
        puts_(&body, "{\"Extensions\":{\"v\":");
        cJSON *want = cJSON_CreateObject();
        cJSON_AddItemToObject(want, "v", random_value(&body, 0));
        puts_(&body, "}}");
        char path[64];
        snprintf(path, sizeof path, "/v1/projects/Strict/materials/P%d", i);
        struct th_response r;
        assert_int_equal(th_json_request(&server, "PUT", path, body.b, &r), 0);
        if (r.status != 201 && r.status != 200)
            fail_msg("seed %" PRIu64 " round %d: PUT answered %ld %s\nbody: %s", seed, i, r.status,
                     r.body, body.b);
        th_response_free(&r);
        assert_int_equal(th_request(&server, "GET", path, NULL, NULL, 0, &r), 0);
        assert_int_equal(r.status, 200);
        if (!utf8_ok(r.body, r.body_len))
            fail_msg("seed %" PRIu64 " round %d: the answer is not UTF-8", seed, i);
        cJSON *got = th_json(&r);
        const cJSON *doc = cJSON_GetObjectItemCaseSensitive(got, "document");
        const cJSON *ext = cJSON_GetObjectItemCaseSensitive(doc, "Extensions");
        char where[512] = "no Extensions";
        if (ext == NULL || !same(want, ext, where, sizeof where))
            fail_msg("seed %" PRIu64 " round %d (replay: IDMAT_JSON_SEED=%" PRIu64
                     "): %s\nsent: %s\ngot:  %s",
                     seed, i, seed, where, body.b, r.body);
        cJSON_Delete(got);
        cJSON_Delete(want);
        th_response_free(&r);
        free(body.b);
    }
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_refused_bodies),      cmocka_unit_test(test_nul_in_url),
        cmocka_unit_test(test_invalid_utf8_names),  cmocka_unit_test(test_numbers_round_trip),
        cmocka_unit_test(test_property_round_trip),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
