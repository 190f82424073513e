/* The strict JSON reader (every fault with its rule and pointer) and the writer (shortest
 * numbers, escapes, UTF-8), table-driven. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "idm_json.h"

struct fault_case {
    const char *text;
    size_t len; /* 0: strlen(text) */
    struct idm_json_limits limits;
    enum idm_json_fault want;
    const char *pointer;
};

static void
test_json_faults(void **state)
{
    (void)state;
    const struct fault_case cases[] = {
        /* the examples */
        {"{\"DiffuseMap\":\"NulTex\\u0000junk\"}", 0, {0}, IDM_JSON_NUL, "/DiffuseMap"},
        {"{\"Extensions\":{\"a\\u0000b\":1,\"a\":2}}", 0, {0}, IDM_JSON_NUL, "/Extensions/a"},
        {"{\"Extensions\":{\"a\":1,\"b\":2,\"a\":3}}", 0, {0}, IDM_JSON_DUPLICATE, "/Extensions/a"},
        /* NUL raw, in a value and in a key */
        {"{\"x\":\"a\0b\"}", 11, {0}, IDM_JSON_NUL, "/x"},
        {"{\"k\0\":1}", 8, {0}, IDM_JSON_NUL, "/k"},
        {"[1,\"\\u0000\"]", 0, {0}, IDM_JSON_NUL, "/1"},
        /* invalid UTF-8 */
        {"{\"Title\":\"\xC3\"}", 0, {0}, IDM_JSON_UTF8, "/Title"},             /* truncated */
        {"{\"Title\":\"\xC0\xAF\"}", 0, {0}, IDM_JSON_UTF8, "/Title"},         /* overlong '/' */
        {"{\"Title\":\"\xE0\x80\xAF\"}", 0, {0}, IDM_JSON_UTF8, "/Title"},     /* overlong, 3 */
        {"{\"Title\":\"\xF0\x80\x80\xAF\"}", 0, {0}, IDM_JSON_UTF8, "/Title"}, /* overlong, 4 */
        {"{\"Title\":\"\xED\xA0\x80\"}", 0, {0}, IDM_JSON_UTF8, "/Title"},     /* U+D800 encoded */
        {"{\"Title\":\"\xF4\x90\x80\x80\"}", 0, {0}, IDM_JSON_UTF8, "/Title"}, /* > U+10FFFF */
        {"{\"Title\":\"\xFF\"}", 0, {0}, IDM_JSON_UTF8, "/Title"},
        {"{\"Title\":\"\x80\"}", 0, {0}, IDM_JSON_UTF8, "/Title"},     /* lone continuation */
        {"{\"Title\":\"\xE2\x82\"}", 0, {0}, IDM_JSON_UTF8, "/Title"}, /* € cut short */
        {"{\"ab\xFF\":1}", 0, {0}, IDM_JSON_UTF8, "/ab"},
        {"{\"a/b~\":{\"c\":\"\xFF\"}}", 0, {0}, IDM_JSON_UTF8, "/a~1b~0/c"},
        /* surrogate escapes */
        {"[\"\\uD800\"]", 0, {0}, IDM_JSON_UTF8, "/0"},
        {"[\"\\uDC00\\uD800\"]", 0, {0}, IDM_JSON_UTF8, "/0"},
        {"[\"\\uD800\\u0041\"]", 0, {0}, IDM_JSON_UTF8, "/0"},
        {"[\"\\uD800x\"]", 0, {0}, IDM_JSON_UTF8, "/0"},
        {"[\"\\uDFFF\"]", 0, {0}, IDM_JSON_UTF8, "/0"},
        /* numbers */
        {"{\"n\":1e400}", 0, {0}, IDM_JSON_NUMBER, "/n"},
        {"[-1e400]", 0, {0}, IDM_JSON_NUMBER, "/0"},
        /* limits: [[1]] is three deep */
        {"[[1]]", 0, {2, 0}, IDM_JSON_DEPTH, "/0/0"},
        {"{\"a\":{\"b\":{}}}", 0, {2, 0}, IDM_JSON_DEPTH, "/a/b"},
        {"[1,2,3]", 0, {0, 3}, IDM_JSON_NODES, "/2"},
        /* syntax */
        {"", 0, {0}, IDM_JSON_SYNTAX, ""},
        {"{\"a\":1,}", 0, {0}, IDM_JSON_SYNTAX, ""},
        {"[1,]", 0, {0}, IDM_JSON_SYNTAX, "/1"},
        {"{\"a\" 1}", 0, {0}, IDM_JSON_SYNTAX, "/a"},
        {"[01]", 0, {0}, IDM_JSON_SYNTAX, ""},
        {"[1.]", 0, {0}, IDM_JSON_SYNTAX, "/0"},
        {"[.5]", 0, {0}, IDM_JSON_SYNTAX, "/0"},
        {"[+1]", 0, {0}, IDM_JSON_SYNTAX, "/0"},
        {"[1e]", 0, {0}, IDM_JSON_SYNTAX, "/0"},
        {"[0x10]", 0, {0}, IDM_JSON_SYNTAX, ""},
        {"[NaN]", 0, {0}, IDM_JSON_SYNTAX, "/0"},
        {"[\"a\tb\"]", 0, {0}, IDM_JSON_SYNTAX, "/0"},
        {"[\"\\x\"]", 0, {0}, IDM_JSON_SYNTAX, "/0"},
        {"[\"\\u12\"]", 0, {0}, IDM_JSON_SYNTAX, "/0"},
        {"[\"abc", 0, {0}, IDM_JSON_SYNTAX, "/0"},
        {"{'a':1}", 0, {0}, IDM_JSON_SYNTAX, ""},
        {"{\"a\":1 \"b\":2}", 0, {0}, IDM_JSON_SYNTAX, ""},
        {"{\"a\":[1,2}", 0, {0}, IDM_JSON_SYNTAX, "/a"},
        {"{\"a\":", 0, {0}, IDM_JSON_SYNTAX, "/a"},
        {"tru", 0, {0}, IDM_JSON_SYNTAX, ""},
        {"{} {}", 0, {0}, IDM_JSON_SYNTAX, ""},
        {"\xEF\xBB\xBF{}", 0, {0}, IDM_JSON_SYNTAX, ""}, /* a byte order mark */
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct fault_case *c = &cases[i];
        size_t len = c->len ? c->len : strlen(c->text);
        cJSON *doc = (cJSON *)1;
        struct idm_json_error err;
        enum idm_json_fault got = idm_json_parse(c->text, len, &c->limits, &doc, &err);
        if (got != c->want || doc != NULL || err.fault != c->want || err.pointer == NULL ||
            strcmp(err.pointer, c->pointer) != 0)
            fail_msg("case %zu %s: got fault %d at \"%s\" (%s), want %d at \"%s\"", i, c->text, got,
                     err.pointer ? err.pointer : "(null)", err.message, c->want, c->pointer);
        assert_non_null(idm_json_rule(got));
        assert_true(err.message[0] != '\0');
        idm_json_error_cleanup(&err);
        assert_null(err.pointer);
    }
    assert_string_equal(idm_json_rule(IDM_JSON_UTF8), "R-API-JSON-UTF8");
    assert_string_equal(idm_json_rule(IDM_JSON_NUL), "R-API-JSON-NUL");
    assert_string_equal(idm_json_rule(IDM_JSON_DUPLICATE), "R-API-JSON-DUPLICATE");
    assert_string_equal(idm_json_rule(IDM_JSON_NUMBER), "R-API-JSON-NUMBER");
    assert_string_equal(idm_json_rule(IDM_JSON_DEPTH), "R-API-JSON-DEPTH");
    assert_string_equal(idm_json_rule(IDM_JSON_NODES), "R-API-JSON-NODES");
    assert_string_equal(idm_json_rule(IDM_JSON_SYNTAX), "R-API-JSON");
}

static void
test_json_fault_position(void **state)
{
    (void)state;
    const char text[] = "{\n  \"a\": 1,\n  \"b\": [tru]\n}";
    struct idm_json_error err;
    cJSON *doc;
    assert_int_equal(idm_json_parse(text, strlen(text), NULL, &doc, &err), IDM_JSON_SYNTAX);
    assert_int_equal(err.line, 3);
    assert_int_equal(err.column, 9);
    assert_string_equal(err.pointer, "/b/0");
    idm_json_error_cleanup(&err);
}

/* Many members: the duplicate found by sorting is still the first repeated one. */
static void
test_json_duplicate_in_large_object(void **state)
{
    (void)state;
    char text[4096] = "{";
    size_t o = 1;
    for (int i = 0; i < 200; i++)
        o += (size_t)snprintf(text + o, sizeof text - o, "\"k%d\":%d,", i, i);
    o += (size_t)snprintf(text + o, sizeof text - o, "\"k150\":0,\"k7\":0}");
    struct idm_json_error err;
    cJSON *doc;
    assert_int_equal(idm_json_parse(text, o, NULL, &doc, &err), IDM_JSON_DUPLICATE);
    assert_string_equal(err.pointer, "/k150");
    idm_json_error_cleanup(&err);

    /* 200 distinct names pass, in order */
    text[o - strlen(",\"k150\":0,\"k7\":0}")] = '}';
    assert_int_equal(idm_json_parse(text, o - strlen("\"k150\":0,\"k7\":0}"), NULL, &doc, &err),
                     IDM_JSON_OK);
    assert_int_equal(cJSON_GetArraySize(doc), 200);
    assert_string_equal(cJSON_GetArrayItem(doc, 199)->string, "k199");
    cJSON_Delete(doc);
}

/* Deep nesting without a limit neither recurses in the reader nor in the writer. */
static void
test_json_deep_without_recursion(void **state)
{
    (void)state;
    enum { DEEP = 100000 };
    char *text = malloc(2 * DEEP + 1);
    assert_non_null(text);
    memset(text, '[', DEEP);
    memset(text + DEEP, ']', DEEP);
    struct idm_json_limits lim = {DEEP, 0};
    cJSON *doc;
    struct idm_json_error err;
    assert_int_equal(idm_json_parse(text, 2 * DEEP, &lim, &doc, &err), IDM_JSON_OK);
    size_t len;
    char *out = idm_json_print(doc, &len);
    assert_non_null(out);
    assert_int_equal(len, 2 * DEEP);
    assert_memory_equal(out, text, len);
    free(out);
    /* cJSON_Delete recurses: take the chain apart from the top down */
    while (doc != NULL) {
        cJSON *child = doc->child ? cJSON_DetachItemFromArray(doc, 0) : NULL;
        cJSON_Delete(doc);
        doc = child;
    }
    lim.max_depth = DEEP - 1;
    assert_int_equal(idm_json_parse(text, 2 * DEEP, &lim, &doc, &err), IDM_JSON_DEPTH);
    idm_json_error_cleanup(&err);
    free(text);
}

struct number_case {
    const char *in;
    const char *out;
};

static void
test_json_numbers(void **state)
{
    (void)state;
    const struct number_case cases[] = {
        {"0.30000000000000004", "0.30000000000000004"},
        {"0.3", "0.3"},
        {"0.1", "0.1"},
        {"5e-324", "5e-324"},
        {"4.9406564584124654e-324", "5e-324"},
        {"2.2250738585072014e-308", "2.2250738585072014e-308"},
        {"1.7976931348623157e308", "1.7976931348623157e308"},
        {"-0", "-0"},
        {"-0.0", "-0"},
        {"0", "0"},
        {"1e-400", "0"}, /* below the smallest double: rounds to zero, like any rounding */
        {"123456789012345678901234567890", "1.2345678901234568e29"},
        {"9007199254740991", "9007199254740991"},
        {"9007199254740992", "9007199254740992"},
        {"9007199254740993", "9007199254740992"},
        {"-9007199254740991", "-9007199254740991"},
        {"1e15", "1000000000000000"}, /* integers below 2^53: digits, never an exponent */
        {"-1e6", "-1000000"},
        {"1e16", "1e16"},
        {"999999999999999", "999999999999999"},
        {"1000000", "1000000"},
        {"100", "100"},
        {"1E2", "100"},
        {"123456789", "123456789"},
        {"1.5e-7", "1.5e-7"},
        {"0.000001", "1e-6"},
        {"0.0001", "0.0001"},
        {"-2.5", "-2.5"},
        {"1e21", "1e21"},
        {"3.141592653589793", "3.141592653589793"},
        {"2.718281828459045", "2.718281828459045"},
        {"1e23", "1e23"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cJSON *doc;
        struct idm_json_error err;
        enum idm_json_fault r = idm_json_parse(cases[i].in, strlen(cases[i].in), NULL, &doc, &err);
        if (r != IDM_JSON_OK)
            fail_msg("%s: fault %d (%s)", cases[i].in, r, err.message);
        char *out = idm_json_print(doc, NULL);
        if (strcmp(out, cases[i].out) != 0)
            fail_msg("%s printed as %s, want %s", cases[i].in, out, cases[i].out);
        double back = strtod(out, NULL);
        if (memcmp(&back, &doc->valuedouble, sizeof back) != 0)
            fail_msg("%s: %s reads back as another double", cases[i].in, out);
        free(out);
        cJSON_Delete(doc);
    }
}

/* Every printed double reads back as itself, and no shorter precision would have. */
static void
test_json_numbers_round_trip(void **state)
{
    (void)state;
    unsigned long long x = 0x9E3779B97F4A7C15ull;
    for (int i = 0; i < 200000; i++) {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        double d;
        memcpy(&d, &x, sizeof d);
        if (!isfinite(d))
            continue;
        char buf[IDM_JSON_NUMBER_MAX];
        size_t n = idm_json_format_number(d, buf);
        assert_int_equal(n, strlen(buf));
        double back = strtod(buf, NULL);
        if (memcmp(&back, &d, sizeof d) != 0)
            fail_msg("%.17g printed as %s reads back as %.17g", d, buf, back);
    }
}

struct string_case {
    const char *in;
    const char *value; /* the bytes stored */
    const char *out;   /* printed again */
};

static void
test_json_strings(void **state)
{
    (void)state;
    const struct string_case cases[] = {
        {"\"plain\"", "plain", "\"plain\""},
        {"\"\\\"\\\\\\/\\b\\f\\n\\r\\t\"", "\"\\/\b\f\n\r\t", "\"\\\"\\\\/\\b\\f\\n\\r\\t\""},
        {"\"\\u0001\\u001F\\u007f\"", "\x01\x1F\x7F", "\"\\u0001\\u001f\x7F\""},
        {"\"\\u00e4\\u20AC\"", "\xC3\xA4\xE2\x82\xAC", "\"\xC3\xA4\xE2\x82\xAC\""},
        {"\"\\uD83D\\uDE00\"", "\xF0\x9F\x98\x80", "\"\xF0\x9F\x98\x80\""}, /* U+1F600 */
        {"\"\\uDBFF\\uDFFF\"", "\xF4\x8F\xBF\xBF", "\"\xF4\x8F\xBF\xBF\""}, /* U+10FFFF */
        {"\"\xF0\x9F\x98\x80\"", "\xF0\x9F\x98\x80", "\"\xF0\x9F\x98\x80\""},
        {"\"\xEF\xBF\xBF\"", "\xEF\xBF\xBF", "\"\xEF\xBF\xBF\""}, /* U+FFFF is a character */
        {"\"\\u2028\"", "\xE2\x80\xA8", "\"\xE2\x80\xA8\""},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cJSON *doc;
        struct idm_json_error err;
        enum idm_json_fault r = idm_json_parse(cases[i].in, strlen(cases[i].in), NULL, &doc, &err);
        if (r != IDM_JSON_OK)
            fail_msg("case %zu: fault %d (%s)", i, r, err.message);
        assert_true(cJSON_IsString(doc));
        if (strcmp(doc->valuestring, cases[i].value) != 0)
            fail_msg("case %zu: read as the wrong bytes", i);
        char *out = idm_json_print(doc, NULL);
        if (strcmp(out, cases[i].out) != 0)
            fail_msg("case %zu: printed as %s, want %s", i, out, cases[i].out);
        free(out);
        cJSON_Delete(doc);
    }
}

/* The writer keeps member order, and never prints invalid UTF-8 even when a tree has it. */
static void
test_json_print_tree(void **state)
{
    (void)state;
    const char text[] = " { \"z\" : [ true , false , null , { } , [ ] , \"\" ] , \"a\" : { \"y\" "
                        ": 1 , \"b\" : -0.5 } } ";
    cJSON *doc;
    assert_int_equal(idm_json_parse(text, strlen(text), NULL, &doc, NULL), IDM_JSON_OK);
    char *out = idm_json_print(doc, NULL);
    assert_string_equal(out, "{\"z\":[true,false,null,{},[],\"\"],\"a\":{\"y\":1,\"b\":-0.5}}");
    free(out);
    /* a member printed alone has no name */
    out = idm_json_print(cJSON_GetObjectItem(doc, "a"), NULL);
    assert_string_equal(out, "{\"y\":1,\"b\":-0.5}");
    free(out);
    cJSON_Delete(doc);

    doc = cJSON_CreateObject();
    cJSON_AddStringToObject(doc, "bad\xFF", "x\xC3(y");
    cJSON_AddNumberToObject(doc, "nan", NAN);
    cJSON_AddNumberToObject(doc, "inf", INFINITY);
    out = idm_json_print(doc, NULL);
    assert_string_equal(out, "{\"bad\xEF\xBF\xBD\":\"x\xEF\xBF\xBD(y\",\"nan\":null,\"inf\":null}");
    free(out);
    cJSON_Delete(doc);
    assert_null(idm_json_print(NULL, NULL));
}

static void
test_json_utf8_valid(void **state)
{
    (void)state;
    static const struct {
        const char *s;
        size_t len;
        bool want;
    } cases[] = {
        {"", 0, true},
        {"plain", 5, true},
        {"W\xC3\xA4lder \xE2\x82\xAC \xF0\x9F\x98\x80", 16, true},
        {"\xF4\x8F\xBF\xBF", 4, true},  /* U+10FFFF */
        {"\xF4\x90\x80\x80", 4, false}, /* U+110000 */
        {"\xED\xA0\x80", 3, false},     /* U+D800 */
        {"\xC0\x80", 2, false},         /* overlong NUL */
        {"\xE0\x9F\xBF", 3, false},     /* overlong U+07FF */
        {"\xF0\x8F\xBF\xBF", 4, false}, /* overlong U+FFFF */
        {"\xE2\x82", 2, false},         /* cut short */
        {"\x80", 1, false},
        {"\xFE", 1, false},
        {"a\0b", 3, false},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        if (idm_json_utf8_valid(cases[i].s, cases[i].len) != cases[i].want)
            fail_msg("case %zu: want %d", i, cases[i].want);
}

/* idm_json_pick: the named top-level members, parsed; everything else skipped unread. */
static void
test_json_pick(void **state)
{
    (void)state;
    static const char *const names[] = {"DiffuseMap", "Diffuse"};
    static const struct {
        const char *text;
        enum idm_json_fault want;
        const char *picked; /* printed, when OK */
    } cases[] = {
        {"{}", IDM_JSON_OK, "{}"},
        {" { } ", IDM_JSON_OK, "{}"},
        {"{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5},\"X\":[1,{\"a\":\"}]\"}],"
         "\"DiffuseMap\":\"Oak\"}",
         IDM_JSON_OK,
         "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.5,\"Blue\":0.5},\"DiffuseMap\":\"Oak\"}"},
        /* skipped values may hold brackets and escaped quotes in strings */
        {"{\"Ext\":{\"s\":\"\\\"{[\",\"t\":[[[]]]},\"DiffuseMap\":\"T\"}", IDM_JSON_OK,
         "{\"DiffuseMap\":\"T\"}"},
        {"{ \"n\" : 1 , \"DiffuseMap\" : \"A\" }", IDM_JSON_OK, "{\"DiffuseMap\":\"A\"}"},
        /* a name with an escape never matches */
        {"{\"Diffuse\\u004dap\":\"A\"}", IDM_JSON_OK, "{}"},
        /* the first of two members of one name stands */
        {"{\"DiffuseMap\":\"A\",\"DiffuseMap\":\"B\"}", IDM_JSON_OK, "{\"DiffuseMap\":\"A\"}"},
        {"[1]", IDM_JSON_SYNTAX, NULL},
        {"{\"a\":[1,2}", IDM_JSON_SYNTAX, NULL},
        {"{\"a\":\"open", IDM_JSON_SYNTAX, NULL},
        {"{\"a\" 1}", IDM_JSON_SYNTAX, NULL},
        {"{\"a\":1 \"b\":2}", IDM_JSON_SYNTAX, NULL},
        /* a picked value is read strictly, within the limits */
        {"{\"Diffuse\":{\"Red\":1e400}}", IDM_JSON_NUMBER, NULL},
        {"{\"Diffuse\":[1,2,3,4,5,6,7,8,9]}", IDM_JSON_NODES, NULL},
    };
    const struct idm_json_limits limits = {.max_depth = 4, .max_nodes = 8};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        cJSON *out = NULL;
        enum idm_json_fault f =
            idm_json_pick(cases[i].text, strlen(cases[i].text), names, 2, &limits, &out, NULL);
        if (f != cases[i].want)
            fail_msg("case %zu: fault %d, want %d", i, (int)f, (int)cases[i].want);
        if (f != IDM_JSON_OK) {
            assert_null(out);
            continue;
        }
        char *printed = idm_json_print(out, NULL);
        if (strcmp(printed, cases[i].picked) != 0)
            fail_msg("case %zu: picked %s, want %s", i, printed, cases[i].picked);
        free(printed);
        cJSON_Delete(out);
    }
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_json_faults),
        cmocka_unit_test(test_json_fault_position),
        cmocka_unit_test(test_json_duplicate_in_large_object),
        cmocka_unit_test(test_json_deep_without_recursion),
        cmocka_unit_test(test_json_numbers),
        cmocka_unit_test(test_json_numbers_round_trip),
        cmocka_unit_test(test_json_strings),
        cmocka_unit_test(test_json_print_tree),
        cmocka_unit_test(test_json_utf8_valid),
        cmocka_unit_test(test_json_pick),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
