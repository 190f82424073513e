/* R-NAME-1 and R-NAME-2 on the name primitives, table-driven. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <string.h>
#include <cmocka.h>

#include "idm_name.h"

struct name_case {
    const char *name;
    enum idm_name_fault want;
};

static void
test_name_check(void **state)
{
    char longest[IDM_NAME_MAX + 2];
    memset(longest, 'a', sizeof longest);
    longest[IDM_NAME_MAX] = '\0';
    char too_long[IDM_NAME_MAX + 2];
    memset(too_long, 'b', sizeof too_long);
    too_long[IDM_NAME_MAX + 1] = '\0';

    const struct name_case cases[] = {
        {"Oak", IDM_NAME_OK},
        {"oak_natural-01", IDM_NAME_OK},
        {"A", IDM_NAME_OK},
        {longest, IDM_NAME_OK},
        {too_long, IDM_NAME_TOO_LONG},
        {"", IDM_NAME_EMPTY},
        {"Eiche hell", IDM_NAME_BAD_CHAR},
        {"W\xc3\xa4lder", IDM_NAME_BAD_CHAR}, /* "Wälder" in UTF-8 */
        {"oak.tex", IDM_NAME_BAD_CHAR},
        {"a/b", IDM_NAME_BAD_CHAR},
        {"a%20b", IDM_NAME_BAD_CHAR},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        enum idm_name_fault got = idm_name_check(cases[i].name, strlen(cases[i].name));
        if (got != cases[i].want)
            fail_msg("name \"%s\": got fault %d, want %d", cases[i].name, got, cases[i].want);
    }
}

static void
test_name_check_embedded_nul(void **state)
{
    assert_int_equal(idm_name_check("ab\0cd", 5), IDM_NAME_BAD_CHAR);
}

static void
test_name_equal_folds_case(void **state)
{
    assert_true(idm_name_equal("Oak", "oak"));
    assert_true(idm_name_equal("OAK_1", "oak_1"));
    assert_false(idm_name_equal("Oak", "Oak1"));
    assert_false(idm_name_equal("Oak-", "Oak_"));
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_name_check),
        cmocka_unit_test(test_name_check_embedded_nul),
        cmocka_unit_test(test_name_equal_folds_case),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
