/*
 * daemon_hooks: test-only faults, linked with server/main.c into idmatd_test_hooks, a copy of
 * idmatd that the harness tests (label harness) run to prove that the harness fails a test
 * program whose daemon misbehaves. Nothing here is in idmatd itself: the release binary has no
 * hook, no flag and reads no variable of these.
 *
 * $IDMAT_TEST_HOOK chooses the fault, at the process's normal exit (after `serve` has stopped
 * cleanly on SIGTERM):
 *   leak-on-exit  allocates 64 bytes and loses the pointer: LeakSanitizer reports a leak
 *   exit-3        the exit status becomes 3
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* The lost allocation, its address disguised so that no scan of memory finds it. */
static volatile uintptr_t lost;

static void
leak_on_exit(void)
{
    char *p = malloc(64);
    if (p != NULL)
        memset(p, 0x5a, 64);
    lost = (uintptr_t)p ^ UINTPTR_MAX;
}

static void
exit_3(void)
{
    _exit(3);
}

/* Before main, after the sanitizer runtime has registered its own exit check: an atexit handler
 * registered here runs before LeakSanitizer looks. */
__attribute__((constructor)) static void
hooks_install(void)
{
    const char *hook = getenv("IDMAT_TEST_HOOK");
    if (hook == NULL)
        return;
    if (strcmp(hook, "leak-on-exit") == 0)
        atexit(leak_on_exit);
    else if (strcmp(hook, "exit-3") == 0)
        atexit(exit_3);
}
