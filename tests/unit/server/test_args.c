/* srv_args_parse, the subcommands' argv parser: a table of cases, each a command line and
 * what it must give. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "srv_args.h"

struct args_case {
    const char *argv[6];
    enum srv_args_result want;
    const char *dir;    /* --data-dir on SRV_ARGS_OK (NULL: not given) */
    long grace;         /* --grace on SRV_ARGS_OK */
    bool fast;          /* --fast on SRV_ARGS_OK */
    const char *pos[2]; /* positional words on SRV_ARGS_OK */
};

static void
test_args_table(void **state)
{
    (void)state;
    const struct args_case cases[] = {
        {{NULL}, SRV_ARGS_OK, NULL, 7},
        {{"--data-dir", "/d", "--grace", "90", NULL}, SRV_ARGS_OK, "/d", 90},
        {{"--data-dir=/d", "--grace=60", NULL}, SRV_ARGS_OK, "/d", 60},
        {{"in.jpg", "--fast", "-", NULL}, SRV_ARGS_OK, NULL, 7, true, {"in.jpg", "-"}},
        {{"--grace", "59", NULL}, SRV_ARGS_VALUE},
        {{"--grace", "soon", NULL}, SRV_ARGS_VALUE},
        {{"--grace", "", NULL}, SRV_ARGS_VALUE},
        {{"--grace", NULL}, SRV_ARGS_USAGE},
        {{"--fast=yes", NULL}, SRV_ARGS_USAGE},
        {{"--bogus", NULL}, SRV_ARGS_USAGE},
        {{"-x", NULL}, SRV_ARGS_USAGE},
        {{"a", "b", "c", NULL}, SRV_ARGS_USAGE},
        {{"--data-dir", "/d", "--help", NULL}, SRV_ARGS_HELP},
        {{"-h", NULL}, SRV_ARGS_HELP},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        const struct args_case *c = &cases[i];
        const char *dir = NULL, *pos[2] = {NULL, NULL};
        long grace = 7;
        bool fast = false;
        const struct srv_arg table[] = {
            SRV_ARG_STR("data-dir", &dir),
            SRV_ARG_NUM("grace", &grace, 60, 1000, "a number of seconds, 60 to 1000"),
            SRV_ARG_FLAG("fast", &fast),
        };
        int argc = 0;
        while (c->argv[argc] != NULL)
            argc++;
        size_t n_pos = 0;
        enum srv_args_result r =
            srv_args_parse("test", argc, (char **)c->argv, table, 3, pos, 2, &n_pos);
        if (r != c->want)
            fail_msg("case %zu: result %d, want %d", i, r, c->want);
        if (r != SRV_ARGS_OK)
            continue;
        assert_true(dir == c->dir || (dir && c->dir && strcmp(dir, c->dir) == 0));
        assert_int_equal(grace, c->grace);
        assert_int_equal(fast, c->fast);
        for (size_t k = 0; k < 2; k++)
            assert_true(pos[k] == c->pos[k] ||
                        (pos[k] && c->pos[k] && strcmp(pos[k], c->pos[k]) == 0));
        assert_int_equal(n_pos, (size_t)(c->pos[0] != NULL) + (c->pos[1] != NULL));
    }
}

int
main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_args_table)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
