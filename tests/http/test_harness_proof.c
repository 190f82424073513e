/*
 * The harness's own proof (label harness): a tiny HTTP test program whose one test passes,
 * run by ctest against idmatd_test_hooks with a fault chosen in $IDMAT_TEST_HOOK
 * (daemon_hooks.c). The test ignores how its server stops, as a careless test would; the
 * harness must still make the program exit non-zero when the daemon exits non-zero or reports
 * a sanitizer error (tests/http/CMakeLists.txt checks that with expect-failure.sh).
 *
 *   test_harness_proof            stops the server with th_server_cleanup(), status unread
 *   test_harness_proof leave      leaves it running: the harness stops and judges it at exit
 *   test_harness_proof expect=N   declares exit status N expected: the program passes
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "harness.h"

static const char *mode = "";

static void
test_serves_and_stops(void **state)
{
    struct th_server s;
    th_server_start(&s, NULL, NULL);
    struct th_response r;
    assert_int_equal(th_request(&s, "GET", "/healthz", NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    if (strncmp(mode, "expect=", 7) == 0)
        th_server_expect_exit(&s, atoi(mode + 7));
    if (strcmp(mode, "leave") != 0)
        th_server_cleanup(&s);
}

int
main(int argc, char **argv)
{
    if (argc > 1)
        mode = argv[1];
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_serves_and_stops),
    };
    return th_run_group_tests(tests, NULL, NULL);
}
