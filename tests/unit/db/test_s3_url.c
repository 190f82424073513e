/*
 * test_s3_url: what `--blobs s3://BUCKET?endpoint=URL&region=R` accepts and how it reads it
 * (db_s3_url_parse), and that a handle is refused without credentials. No server needed.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "db_s3.h"

struct url_case {
    const char *url;
    const char *bucket;   /* NULL: refused */
    const char *endpoint; /* expected, or the word the refusal must name */
    const char *region;
};

static const struct url_case cases[] = {
    {"s3://idmat?endpoint=http://127.0.0.1:7480&region=eu-central-1", "idmat",
     "http://127.0.0.1:7480", "eu-central-1"},
    /* percent-encoded, a trailing slash, the default region, parameters in any order */
    {"s3://my.bucket-1?endpoint=https%3A%2F%2Fs3.example.com%2F", "my.bucket-1",
     "https://s3.example.com", "us-east-1"},
    {"s3://abc/?region=r1&endpoint=http://h:1/", "abc", "http://h:1", "r1"},
    {"s3://abc?endpoint=http://h:1/path/", "abc", "http://h:1/path", "us-east-1"},
    /* refused, with what the message must name */
    {"http://abc?endpoint=http://h", NULL, "s3://", NULL},
    {"s3://ab?endpoint=http://h", NULL, "bucket", NULL},
    {"s3://Upper?endpoint=http://h", NULL, "bucket", NULL},
    {"s3://-abc?endpoint=http://h", NULL, "bucket", NULL},
    {"s3://abc", NULL, "endpoint", NULL},
    {"s3://abc?region=r", NULL, "endpoint", NULL},
    {"s3://abc?endpoint=ftp://h", NULL, "http", NULL},
    {"s3://abc?endpoint=http://user:pw@h", NULL, "user", NULL},
    {"s3://abc?endpoint=http://h&secret=x", NULL, "unknown parameter 'secret'", NULL},
    {"s3://abc?endpoint", NULL, "no value", NULL},
    {"s3://abc?endpoint=http://h%2", NULL, "malformed", NULL},
    {"s3://abc?endpoint=http://h&region=a/b", NULL, "region", NULL},
    {"s3://abc/key?endpoint=http://h", NULL, "after the bucket", NULL},
};

static void
test_url_cases(void **state)
{
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
        const struct url_case *c = &cases[i];
        struct db_s3_url u;
        struct db_s3_error err;
        enum db_s3_result r = db_s3_url_parse(c->url, &u, &err);
        if (c->bucket != NULL) {
            if (r != DB_S3_OK) {
                fail_msg("%s: refused: %s", c->url, err.message);
            }
            assert_string_equal(u.bucket, c->bucket);
            assert_string_equal(u.endpoint, c->endpoint);
            assert_string_equal(u.region, c->region);
        } else {
            if (r != DB_S3_OTHER) {
                fail_msg("%s: accepted", c->url);
            }
            if (strstr(err.message, c->endpoint) == NULL) {
                fail_msg("%s: the message '%s' does not name '%s'", c->url, err.message,
                         c->endpoint);
            }
        }
    }
}

static void
test_open_needs_credentials(void **state)
{
    unsetenv("IDMATD_S3_ACCESS_KEY");
    setenv("IDMATD_S3_SECRET_KEY", "s", 1);
    struct db_s3 *s3 = NULL;
    struct db_s3_error err;
    assert_int_equal(db_s3_open("s3://abc?endpoint=http://h", NULL, &s3, &err), DB_S3_OTHER);
    assert_null(s3);
    assert_non_null(strstr(err.message, "IDMATD_S3_ACCESS_KEY"));

    setenv("IDMATD_S3_ACCESS_KEY", "AK", 1);
    assert_int_equal(db_s3_open("s3://abc?endpoint=http://h", NULL, &s3, &err), DB_S3_OK);
    assert_non_null(s3);
    db_s3_free(&s3);
    assert_null(s3);
    db_s3_free(&s3); /* NULL is fine */
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_url_cases),
        cmocka_unit_test(test_open_needs_credentials),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
