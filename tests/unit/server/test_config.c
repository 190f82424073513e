/* The settings parser: precedence flag > environment > default, ranges, and the messages. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <string.h>
#include <cmocka.h>

#include "srv_config.h"

static const char *const *fake_env;

static const char *
env_fn(const char *name)
{
    for (size_t i = 0; fake_env != NULL && fake_env[i] != NULL; i += 2)
        if (strcmp(fake_env[i], name) == 0)
            return fake_env[i + 1];
    return NULL;
}

static enum srv_config_result
parse(struct srv_config *cfg, const char *const *env, char *err, int argc, ...)
{
    char *argv[16];
    va_list ap;
    va_start(ap, argc);
    for (int i = 0; i < argc; i++)
        argv[i] = va_arg(ap, char *);
    va_end(ap);
    fake_env = env;
    return srv_config_parse(cfg, argc, argv, env_fn, err, 256);
}

static void
test_defaults(void **state)
{
    struct srv_config cfg;
    char err[256];
    assert_int_equal(parse(&cfg, NULL, err, 0), SRV_CONFIG_OK);
    assert_string_equal(cfg.listen, "127.0.0.1");
    assert_int_equal(cfg.port, 8080);
    assert_string_equal(cfg.data_dir, "./var");
    assert_string_equal(cfg.database, ""); /* SQLite in the data directory */
    assert_true(cfg.threads >= 1); /* 0 means one per core */
    assert_int_equal(cfg.log_format, SRV_LOG_TEXT);
    assert_int_equal(cfg.max_connections, 1024);
    assert_int_equal(cfg.max_connections_per_ip, 64);
    assert_int_equal(cfg.connection_timeout, 30);
    assert_int_equal(cfg.max_json_bytes, 32 * 1024 * 1024);
}

static void
test_precedence(void **state)
{
    const char *env[] = {"IDMATD_PORT", "9000", "IDMATD_LOG_FORMAT", "json", NULL};
    struct srv_config cfg;
    char err[256];
    assert_int_equal(parse(&cfg, env, err, 0), SRV_CONFIG_OK);
    assert_int_equal(cfg.port, 9000);
    assert_int_equal(cfg.log_format, SRV_LOG_JSON);
    assert_int_equal(parse(&cfg, env, err, 2, "--port", "9100"), SRV_CONFIG_OK);
    assert_int_equal(cfg.port, 9100);
    assert_int_equal(parse(&cfg, env, err, 1, "--port=9200"), SRV_CONFIG_OK);
    assert_int_equal(cfg.port, 9200);
    /* the store's database: the variable, beaten by the flag */
    const char *pg[] = {"IDMATD_DATABASE", "postgresql:///env?host=/run", NULL};
    assert_int_equal(parse(&cfg, pg, err, 0), SRV_CONFIG_OK);
    assert_string_equal(cfg.database, "postgresql:///env?host=/run");
    assert_int_equal(parse(&cfg, pg, err, 2, "--database", "postgres://db.example/idmat"),
                     SRV_CONFIG_OK);
    assert_string_equal(cfg.database, "postgres://db.example/idmat");
    /* an empty variable counts as unset */
    const char *empty[] = {"IDMATD_PORT", "", NULL};
    assert_int_equal(parse(&cfg, empty, err, 0), SRV_CONFIG_OK);
    assert_int_equal(cfg.port, 8080);
}

struct bad_case {
    const char *flag;
    const char *value;
    const char *message_part;
};

static void
test_errors_name_the_flag(void **state)
{
    const struct bad_case cases[] = {
        {"--port", "65536", "--port: 65536 is out of range"},
        {"--port", "-1", "--port: -1 is out of range"},
        {"--port", "80x", "--port: \"80x\" is not a whole number"},
        {"--threads", "", "--threads: \"\" is not a whole number"},
        {"--connection-timeout", "0", "--connection-timeout: 0 is out of range"},
        {"--log-format", "yaml", "--log-format: \"yaml\" is not text or json"},
        {"--max-connections", "0", "--max-connections: 0 is out of range"},
        {"--bogus", "1", "unknown flag --bogus"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct srv_config cfg;
        char err[256] = "";
        if (parse(&cfg, NULL, err, 2, cases[i].flag, cases[i].value) != SRV_CONFIG_ERROR)
            fail_msg("%s %s accepted", cases[i].flag, cases[i].value);
        if (strstr(err, cases[i].message_part) == NULL)
            fail_msg("%s %s: message \"%s\" lacks \"%s\"", cases[i].flag, cases[i].value, err,
                     cases[i].message_part);
    }
    const char *env[] = {"IDMATD_MAX_JSON_DEPTH", "1", NULL};
    struct srv_config cfg;
    char err[256];
    assert_int_equal(parse(&cfg, env, err, 0), SRV_CONFIG_ERROR);
    assert_non_null(strstr(err, "IDMATD_MAX_JSON_DEPTH"));
    assert_int_equal(parse(&cfg, NULL, err, 1, "--port"), SRV_CONFIG_ERROR);
    assert_non_null(strstr(err, "--port needs a value"));
    assert_int_equal(parse(&cfg, NULL, err, 1, "stray"), SRV_CONFIG_ERROR);
    assert_int_equal(parse(&cfg, NULL, err, 1, "--help"), SRV_CONFIG_HELP);
}

static void
test_long_string_refused(void **state)
{
    char big[5000];
    memset(big, 'a', sizeof big - 1);
    big[sizeof big - 1] = '\0';
    struct srv_config cfg;
    char err[256];
    assert_int_equal(parse(&cfg, NULL, err, 2, "--data-dir", big), SRV_CONFIG_ERROR);
    assert_non_null(strstr(err, "--data-dir"));
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults),
        cmocka_unit_test(test_precedence),
        cmocka_unit_test(test_errors_name_the_flag),
        cmocka_unit_test(test_long_string_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
