/* Operations, as an operator and a Prometheus scraper meet them on a real server: GET /metrics
 * parses as the Prometheus text format (a small parser below checks what a scraper checks),
 * its request counters go up by route pattern and status, its histograms are cumulative; the
 * metrics scope reads /metrics and nothing more; the JSON access log carries the right fields
 * and stays JSON whatever a client sends; `idmatd backup` taken while a server writes is a data
 * directory that a second server serves with everything acknowledged before it began. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "dataset_util.h"
#include "gen.h"
#include "harness.h"

static struct th_server server;

static int
start(void **state)
{
    return th_group_start(state, &server, NULL);
}

/* ---- a Prometheus text format parser, as strict as a scraper ------------------------------ */

struct sample {
    char name[128];
    char labels[512]; /* as written, without the braces: a="x",b="y" */
    char le[32];      /* the le label of a _bucket sample, else "" */
    double value;
};

struct family {
    char name[128];
    char type[16];
    bool help;
};

struct exposition {
    struct sample *samples;
    size_t n;
    struct family families[256];
    size_t n_families;
};

static bool
name_ok(const char *s, size_t n)
{
    if (n == 0 || !(isalpha((unsigned char)s[0]) || s[0] == '_' || s[0] == ':'))
        return false;
    for (size_t i = 1; i < n; i++)
        if (!(isalnum((unsigned char)s[i]) || s[i] == '_' || s[i] == ':'))
            return false;
    return true;
}

static struct family *
family_of(struct exposition *e, const char *name)
{
    for (size_t i = 0; i < e->n_families; i++)
        if (strcmp(e->families[i].name, name) == 0)
            return &e->families[i];
    return NULL;
}

/* The family a sample name belongs to: itself, or without a histogram's suffix. */
static struct family *
family_of_sample(struct exposition *e, const char *name)
{
    struct family *f = family_of(e, name);
    if (f != NULL)
        return f;
    static const char *const suffixes[] = {"_bucket", "_sum", "_count"};
    for (size_t i = 0; i < 3; i++) {
        size_t n = strlen(name), k = strlen(suffixes[i]);
        if (n > k && strcmp(name + n - k, suffixes[i]) == 0) {
            char base[128];
            snprintf(base, sizeof base, "%.*s", (int)(n - k), name);
            f = family_of(e, base);
            if (f != NULL && strcmp(f->type, "histogram") == 0)
                return f;
        }
    }
    return NULL;
}

/* Parses text into *e; fails the test, naming the line, at anything a scraper would refuse. */
static void
parse_exposition(const char *text, struct exposition *e)
{
    memset(e, 0, sizeof *e);
    size_t cap = 0;
    int lineno = 0;
    for (const char *line = text; *line != '\0';) {
        lineno++;
        const char *nl = strchr(line, '\n');
        if (nl == NULL)
            fail_msg("line %d does not end in a newline", lineno);
        size_t len = (size_t)(nl - line);
        char buf[2048];
        assert_true(len < sizeof buf);
        memcpy(buf, line, len);
        buf[len] = '\0';
        line = nl + 1;
        if (strncmp(buf, "# HELP ", 7) == 0 || strncmp(buf, "# TYPE ", 7) == 0) {
            char *name = buf + 7, *sp = strchr(name, ' ');
            if (sp == NULL || !name_ok(name, (size_t)(sp - name)))
                fail_msg("line %d: bad metric name: %s", lineno, buf);
            *sp = '\0';
            struct family *f = family_of(e, name);
            if (f == NULL) {
                assert_true(e->n_families < sizeof e->families / sizeof e->families[0]);
                f = &e->families[e->n_families++];
                snprintf(f->name, sizeof f->name, "%.127s", name);
            }
            if (buf[2] == 'H') {
                if (f->help)
                    fail_msg("line %d: a second HELP for %s", lineno, name);
                f->help = true;
                continue;
            }
            const char *type = sp + 1;
            if (f->type[0] != '\0')
                fail_msg("line %d: a second TYPE for %s", lineno, name);
            if (strcmp(type, "counter") != 0 && strcmp(type, "gauge") != 0 &&
                strcmp(type, "histogram") != 0 && strcmp(type, "summary") != 0 &&
                strcmp(type, "untyped") != 0)
                fail_msg("line %d: unknown type %s", lineno, type);
            snprintf(f->type, sizeof f->type, "%.15s", type);
            if (strcmp(type, "counter") == 0 && strlen(name) > 6 &&
                strcmp(name + strlen(name) - 6, "_total") != 0)
                fail_msg("line %d: the counter %s does not end in _total", lineno, name);
            continue;
        }
        if (buf[0] == '#')
            fail_msg("line %d: a comment that is neither HELP nor TYPE: %s", lineno, buf);
        if (e->n == cap) {
            cap = cap ? cap * 2 : 256;
            e->samples = realloc(e->samples, cap * sizeof *e->samples);
            assert_non_null(e->samples);
        }
        struct sample *s = &e->samples[e->n];
        memset(s, 0, sizeof *s);
        size_t nl_len = strcspn(buf, "{ ");
        if (!name_ok(buf, nl_len) || nl_len >= sizeof s->name)
            fail_msg("line %d: bad sample name: %s", lineno, buf);
        memcpy(s->name, buf, nl_len);
        const char *p = buf + nl_len;
        if (*p == '{') {
            const char *lstart = ++p;
            for (;;) {
                size_t k = strcspn(p, "=");
                if (!name_ok(p, k) || p[k] != '=' || p[k + 1] != '"')
                    fail_msg("line %d: bad label: %s", lineno, buf);
                bool is_le = k == 2 && strncmp(p, "le", 2) == 0;
                p += k + 2;
                char value[512];
                size_t v = 0;
                for (; *p != '"'; p++) {
                    if (*p == '\0' || *p == '\n')
                        fail_msg("line %d: unterminated label value", lineno);
                    if (*p == '\\') {
                        p++;
                        if (*p != '\\' && *p != '"' && *p != 'n')
                            fail_msg("line %d: bad escape in a label value", lineno);
                    }
                    if (v + 1 < sizeof value)
                        value[v++] = *p;
                }
                value[v] = '\0';
                if (is_le)
                    snprintf(s->le, sizeof s->le, "%.31s", value);
                p++;
                if (*p == ',') {
                    p++;
                    continue;
                }
                if (*p != '}')
                    fail_msg("line %d: labels do not end in }", lineno);
                snprintf(s->labels, sizeof s->labels, "%.*s", (int)(p - lstart), lstart);
                p++;
                break;
            }
        }
        if (*p != ' ')
            fail_msg("line %d: no value: %s", lineno, buf);
        char *end;
        s->value = strtod(p + 1, &end);
        if (end == p + 1 || (*end != '\0' && *end != ' '))
            fail_msg("line %d: the value is not a number: %s", lineno, buf);
        struct family *f = family_of_sample(e, s->name);
        if (f == NULL || f->type[0] == '\0')
            fail_msg("line %d: the sample %s comes before (or without) its TYPE", lineno, s->name);
        e->n++;
    }
}

/* The labels of s without its le label, to group a histogram's series. */
static void
series_key(const struct sample *s, char *out, size_t n)
{
    const char *le = strstr(s->labels, "le=\"");
    if (le == NULL) {
        snprintf(out, n, "%s", s->labels);
        return;
    }
    const char *after = strchr(le + 4, '"') + 1;
    if (*after == ',')
        after++;
    int head = (int)(le - s->labels);
    if (head > 0 && s->labels[head - 1] == ',')
        head--;
    snprintf(out, n, "%.*s%s%s", head, s->labels, head > 0 && *after ? "," : "", after);
}

/* Every histogram series: le ascending, counts cumulative (never falling), +Inf last and equal
 * to _count. Returns how many series were checked. */
static size_t
check_histograms(const struct exposition *e)
{
    size_t series = 0;
    for (size_t f = 0; f < e->n_families; f++) {
        if (strcmp(e->families[f].type, "histogram") != 0)
            continue;
        char bucket[160], count[160];
        snprintf(bucket, sizeof bucket, "%s_bucket", e->families[f].name);
        snprintf(count, sizeof count, "%s_count", e->families[f].name);
        for (size_t i = 0; i < e->n; i++) {
            if (strcmp(e->samples[i].name, count) != 0)
                continue;
            char key[512];
            series_key(&e->samples[i], key, sizeof key);
            double last_le = -INFINITY, last = 0;
            bool inf = false;
            size_t buckets = 0;
            for (size_t j = 0; j < e->n; j++) {
                char k2[512];
                if (strcmp(e->samples[j].name, bucket) != 0)
                    continue;
                series_key(&e->samples[j], k2, sizeof k2);
                if (strcmp(k2, key) != 0)
                    continue;
                assert_false(inf); /* nothing after +Inf */
                double le = strcmp(e->samples[j].le, "+Inf") == 0 ? INFINITY
                                                                  : strtod(e->samples[j].le, NULL);
                inf = isinf(le);
                if (!(le > last_le))
                    fail_msg("%s{%s}: le %s does not ascend", bucket, key, e->samples[j].le);
                if (e->samples[j].value < last)
                    fail_msg("%s{%s}: the bucket le=%s holds fewer than the one before", bucket,
                             key, e->samples[j].le);
                last_le = le;
                last = e->samples[j].value;
                buckets++;
            }
            if (!inf || buckets < 2)
                fail_msg("%s{%s}: no +Inf bucket", bucket, key);
            if (last != e->samples[i].value)
                fail_msg("%s{%s}: +Inf is %g, _count %g", bucket, key, last, e->samples[i].value);
            series++;
        }
    }
    return series;
}

/* The value of the sample name{labels}; -1 when absent. */
static double
sample_value(const struct exposition *e, const char *name, const char *labels)
{
    for (size_t i = 0; i < e->n; i++)
        if (strcmp(e->samples[i].name, name) == 0 && strcmp(e->samples[i].labels, labels) == 0)
            return e->samples[i].value;
    return -1;
}

/* GET /metrics as token (the admin when NULL), wanting 200, parsed. The caller frees
 * e->samples and *text (may be NULL). */
static void
scrape(const char *token, struct exposition *e, char **text)
{
    struct th_response r;
    assert_int_equal(
        th_request_as(&server, token ? token : server.token, "GET", "/metrics", NULL, NULL, 0, &r),
        0);
    if (r.status != 200)
        fail_msg("GET /metrics: %ld %s", r.status, r.body);
    char ct[100];
    assert_non_null(th_header(&r, "Content-Type", ct, sizeof ct));
    assert_non_null(strstr(ct, "text/plain"));
    assert_non_null(strstr(ct, "version=0.0.4"));
    parse_exposition(r.body, e);
    if (text != NULL)
        *text = strdup(r.body);
    th_response_free(&r);
}

static long
status_of(const char *token, const char *method, const char *path, const char *json)
{
    struct th_response r;
    const char *h[] = {"Content-Type: application/json", NULL};
    assert_int_equal(th_request_as(&server, token, method, path, json ? h : NULL, json,
                                   json ? strlen(json) : 0, &r),
                     0);
    long status = r.status;
    th_response_free(&r);
    return status;
}

#define V1_OK "method=\"GET\",route=\"/v1\",status=\"200\""
#define PROJECT_404 "method=\"GET\",route=\"/v1/projects/{project}\",status=\"404\""

static void
test_metrics_parse_and_count(void **state)
{
    struct exposition before, after;
    scrape(NULL, &before, NULL);
    double v1 = sample_value(&before, "idmatd_http_requests_total", V1_OK);
    double p404 = sample_value(&before, "idmatd_http_requests_total", PROJECT_404);
    for (int i = 0; i < 5; i++)
        assert_int_equal(status_of(NULL, "GET", "/v1", NULL), 200);
    for (int i = 0; i < 3; i++)
        assert_int_equal(status_of(NULL, "GET", "/v1/projects/NoSuchProjectXq7", NULL), 404);
    assert_int_equal(status_of(NULL, "GET", "/no/route/here", NULL), 404);
    /* a request is counted when it completes, which may be just after the client read its
     * answer: scrape until the counts are there (or 5 s have passed; the asserts then say) */
    const double want_v1 = (v1 < 0 ? 0 : v1) + 5, want_404 = (p404 < 0 ? 0 : p404) + 3;
    char *text = NULL;
    for (int tries = 0;; tries++) {
        scrape(NULL, &after, &text);
        if (tries == 200 ||
            (sample_value(&after, "idmatd_http_requests_total", V1_OK) >= want_v1 &&
             sample_value(&after, "idmatd_http_requests_total", PROJECT_404) >= want_404 &&
             sample_value(&after, "idmatd_http_requests_total",
                          "method=\"\",route=\"unmatched\",status=\"404\"") >= 1))
            break;
        free(text);
        free(after.samples);
        usleep(25000);
    }

    assert_true(after.n > 20);
    assert_int_equal((int)sample_value(&after, "idmatd_http_requests_total", V1_OK), (int)want_v1);
    assert_int_equal((int)sample_value(&after, "idmatd_http_requests_total", PROJECT_404),
                     (int)want_404);
    assert_true(sample_value(&after, "idmatd_http_requests_total",
                             "method=\"\",route=\"unmatched\",status=\"404\"") >= 1);
    /* the route pattern, never the path: the name asked for is nowhere */
    assert_null(strstr(text, "NoSuchProjectXq7"));
    assert_null(strstr(text, "/no/route/here"));

    /* the latency histogram of /v1 counted the five */
    double count = sample_value(&after, "idmatd_http_request_duration_seconds_count",
                                "method=\"GET\",route=\"/v1\"");
    assert_true(count >= 5);
    assert_true(check_histograms(&after) >= 2);
    /* what else an operator looks for is there */
    const char *names[] = {"idmatd_derive_cache_hits_total",
                           "idmatd_derive_cache_misses_total",
                           "idmatd_derive_queued",
                           "idmatd_db_bytes",
                           "idmatd_blob_bytes",
                           "idmatd_imports_started_total",
                           "idmatd_imports_in_progress",
                           "idmatd_imports_bytes_total",
                           "idmatd_http_connections_open"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (sample_value(&after, names[i], "") < 0)
            fail_msg("%s is missing", names[i]);
    assert_true(sample_value(&after, "idmatd_db_bytes", "") > 0);
    free(text);
    free(before.samples);
    free(after.samples);
}

/* The import counters: a committed import adds its entries and bytes, a refused one counts
 * as failed, and none is left in progress. */
static void
test_metrics_imports(void **state)
{
    assert_int_equal(status_of(server.token, "POST", "/v1/projects", "{\"Name\":\"Imp\"}"), 201);
    struct du_archive z;
    du_open(&z, DU_ZIP);
    char *index = du_index(2, NULL);
    du_text(&z, "imp.json", index);
    free(index);
    for (unsigned i = 0; i < 2; i++) {
        struct gen_buf jpg;
        char name[64];
        du_jpeg(&jpg, 64 + i, 64, 0);
        snprintf(name, sizeof name, "T%u.tex/diffuse_std.jpg", i);
        du_file(&z, name, jpg.data, jpg.len);
        gen_buf_free(&jpg);
    }
    struct gen_buf good;
    du_close(&z, &good);

    struct exposition before, after;
    scrape(NULL, &before, NULL);
    struct th_response r;
    du_put(&server, "Imp", "", &good, &r);
    if (r.status != 200)
        fail_msg("import: %ld %s", r.status, r.body);
    th_response_free(&r);
    struct gen_buf bad = {0};
    bad.data = (unsigned char *)"this is no archive";
    bad.len = strlen((const char *)bad.data);
    du_put(&server, "Imp", "", &bad, &r);
    assert_true(r.status >= 400 && r.status < 500);
    th_response_free(&r);
    scrape(NULL, &after, NULL);

#define DELTA(name) (sample_value(&after, name, "") - sample_value(&before, name, ""))
    assert_int_equal((int)DELTA("idmatd_imports_started_total"), 2);
    assert_int_equal((int)DELTA("idmatd_imports_succeeded_total"), 1);
    assert_int_equal((int)DELTA("idmatd_imports_failed_total"), 1);
    assert_int_equal((int)DELTA("idmatd_imports_entries_total"), 3); /* the index, two images */
    assert_int_equal((long long)DELTA("idmatd_imports_bytes_total"), (long long)good.len);
    assert_int_equal((int)sample_value(&after, "idmatd_imports_in_progress", ""), 0);
#undef DELTA
    gen_buf_free(&good);
    free(before.samples);
    free(after.samples);
}

/* A token of scope (and project, NULL for all) made by the admin; the secret into out. */
static long
make_token(const char *scope, const char *project, char *out, size_t n)
{
    char body[200];
    if (project != NULL)
        snprintf(body, sizeof body, "{\"scope\":\"%s\",\"project\":\"%s\",\"name\":\"%s token\"}",
                 scope, project, scope);
    else
        snprintf(body, sizeof body, "{\"scope\":\"%s\",\"name\":\"%s token\"}", scope, scope);
    struct th_response r;
    assert_int_equal(th_json_request(&server, "POST", "/v1/tokens", body, &r), 0);
    long status = r.status;
    if (status == 201) {
        cJSON *doc = th_json(&r);
        const cJSON *secret = cJSON_GetObjectItemCaseSensitive(doc, "token");
        assert_true(cJSON_IsString(secret));
        snprintf(out, n, "%s", secret->valuestring);
        assert_string_equal(cJSON_GetObjectItemCaseSensitive(doc, "scope")->valuestring, scope);
        cJSON_Delete(doc);
    }
    th_response_free(&r);
    return status;
}

static void
test_metrics_scope(void **state)
{
    /* a private project and a public one, with a material each */
    assert_int_equal(status_of(server.token, "POST", "/v1/projects",
                               "{\"Name\":\"Secret\",\"Visibility\":\"private\"}"),
                     201);
    assert_int_equal(status_of(server.token, "POST", "/v1/projects",
                               "{\"Name\":\"Open\",\"Visibility\":\"public\"}"),
                     201);
    assert_int_equal(status_of(server.token, "PUT", "/v1/projects/Secret/materials/M", "{}"), 201);
    assert_int_equal(status_of(server.token, "PUT", "/v1/projects/Open/materials/M", "{}"), 201);

    char metrics[128], reader[128];
    assert_int_equal(make_token("metrics", NULL, metrics, sizeof metrics), 201);
    assert_int_equal(make_token("read", NULL, reader, sizeof reader), 201);
    /* bound to a project it would mean nothing: refused, naming the field */
    struct th_response r;
    assert_int_equal(th_json_request(&server, "POST", "/v1/tokens",
                                     "{\"scope\":\"metrics\",\"project\":\"Open\"}", &r),
                     0);
    th_assert_problem(&r, 422, "R-API-SCHEMA", "pointer", "/project");
    th_response_free(&r);

    struct exposition e;
    scrape(metrics, &e, NULL); /* 200 */
    free(e.samples);
    assert_int_equal(status_of(NULL, "GET", "/metrics", NULL), 401);
    assert_int_equal(status_of(reader, "GET", "/metrics", NULL), 403);

    /* nothing it could not do anonymously */
    assert_int_equal(status_of(metrics, "PUT", "/v1/projects/Open/materials/N", "{}"), 403);
    assert_int_equal(status_of(metrics, "POST", "/v1/projects", "{\"Name\":\"Mine\"}"), 403);
    assert_int_equal(status_of(metrics, "GET", "/v1/tokens", NULL), 403);
    assert_int_equal(status_of(metrics, "GET", "/v1/projects/Secret/materials/M", NULL), 404);
    assert_int_equal(status_of(NULL, "GET", "/v1/projects/Secret/materials/M", NULL), 404);
    assert_int_equal(status_of(metrics, "GET", "/v1/projects/Open/materials/M", NULL), 200);
    struct th_response list;
    assert_int_equal(th_request_as(&server, metrics, "GET", "/v1/projects", NULL, NULL, 0, &list),
                     0);
    assert_int_equal(list.status, 200);
    assert_null(strstr(list.body, "Secret"));
    th_response_free(&list);
    assert_int_equal(
        th_request_as(&server, metrics, "GET", "/v1/materials?q=M", NULL, NULL, 0, &list), 0);
    assert_int_equal(list.status, 200);
    assert_null(strstr(list.body, "Secret"));
    th_response_free(&list);
}

/* ---- the access log ------------------------------------------------------------------------ */

/* True when the n bytes at s are well-formed UTF-8. */
static bool
utf8_ok(const unsigned char *s, size_t n)
{
    for (size_t i = 0; i < n;) {
        unsigned c = s[i];
        size_t k = c < 0x80                 ? 1
                   : c >= 0xc2 && c <= 0xdf ? 2
                   : c >= 0xe0 && c <= 0xef ? 3
                   : c >= 0xf0 && c <= 0xf4 ? 4
                                            : 0;
        if (k == 0 || i + k > n)
            return false;
        for (size_t j = 1; j < k; j++)
            if ((s[i + j] & 0xc0) != 0x80)
                return false;
        i += k;
    }
    return true;
}

/* Every line of the file at path: valid UTF-8 and a JSON object. Returns them as an array. */
static cJSON *
read_access_log(const char *path)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    cJSON *lines = cJSON_CreateArray();
    char *line = NULL;
    size_t cap = 0;
    ssize_t n;
    while ((n = getline(&line, &cap, f)) > 0) {
        if (!utf8_ok((const unsigned char *)line, (size_t)n))
            fail_msg("an access line is not UTF-8: %s", line);
        cJSON *doc = cJSON_Parse(line);
        if (!cJSON_IsObject(doc))
            fail_msg("an access line is not a JSON object: %s", line);
        cJSON_AddItemToArray(lines, doc);
    }
    free(line);
    fclose(f);
    return lines;
}

static const cJSON *
line_of(const cJSON *lines, const char *request_id)
{
    const cJSON *l;
    cJSON_ArrayForEach(l, lines)
    {
        const cJSON *id = cJSON_GetObjectItemCaseSensitive(l, "request_id");
        if (cJSON_IsString(id) && strcmp(id->valuestring, request_id) == 0)
            return l;
    }
    return NULL;
}

static const char *
str_of(const cJSON *l, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(l, key);
    if (!cJSON_IsString(v))
        fail_msg("the access line has no string %s", key);
    return v->valuestring;
}

static double
num_of(const cJSON *l, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(l, key);
    if (!cJSON_IsNumber(v))
        fail_msg("the access line has no number %s", key);
    return v->valuedouble;
}

/* Waits until the file at path holds a line with needle (the line comes after the answer). */
static void
wait_for(const char *path, const char *needle)
{
    for (int i = 0; i < 250; i++) {
        FILE *f = fopen(path, "rb");
        if (f != NULL) {
            char buf[8192];
            bool found = false;
            while (!found && fgets(buf, sizeof buf, f) != NULL)
                found = strstr(buf, needle) != NULL;
            fclose(f);
            if (found)
                return;
        }
        usleep(20000);
    }
    fail_msg("no access line with %s in %s", needle, path);
}

static void
test_access_log(void **state)
{
    struct th_server s;
    char log[300];
    snprintf(log, sizeof log, "/tmp/idmatd-access-%d.log", (int)getpid());
    unlink(log);
    const char *extra[] = {"--access-log", log, NULL};
    th_server_start(&s, NULL, extra);

    struct th_response r;
    const char *h1[] = {"X-Request-Id: log-plain", "User-Agent: ops-test/1", NULL};
    assert_int_equal(th_request(&s, "GET", "/v1/projects/Nope/materials/M", h1, NULL, 0, &r), 0);
    assert_int_equal(r.status, 404);
    size_t answer_bytes = r.body_len;
    th_response_free(&r);
    /* hostile: quotes, backslashes, control bytes, bytes that are no UTF-8, a token */
    const char *h2[] = {
        "X-Request-Id: log-hostile",
        "User-Agent: a\"b\\c\x01\x7f\xff\xc3\x28 idmat_AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA", NULL};
    assert_int_equal(
        th_request_as(&s, NULL, "GET", "/v1/projects/%22q%22%0A%ff%5C", h2, NULL, 0, &r), 0);
    th_response_free(&r);
    const char *h3[] = {"X-Request-Id: log-anon", NULL};
    assert_int_equal(th_request_as(&s, NULL, "GET", "/v1?x=\"y\"", h3, NULL, 0, &r), 0);
    th_response_free(&r);
    /* a raw request line with a quote and invalid UTF-8 in the path itself */
    int fd = th_connect(&s);
    assert_true(fd >= 0);
    static const char raw[] = "GET /v1/projects/a\"b\xff\xfe HTTP/1.1\r\nHost: x\r\n"
                              "X-Request-Id: log-raw\r\nConnection: close\r\n\r\n";
    assert_int_equal(write(fd, raw, sizeof raw - 1), (ssize_t)(sizeof raw - 1));
    char buf[4096];
    while (read(fd, buf, sizeof buf) > 0)
        ;
    close(fd);
    /* a line is written when its request completes, which may be after the client has read
     * the answer: wait for each */
    wait_for(log, "log-plain");
    wait_for(log, "log-hostile");
    wait_for(log, "log-anon");
    wait_for(log, "log-raw");

    cJSON *lines = read_access_log(log);
    const cJSON *l = line_of(lines, "log-plain");
    assert_non_null(l);
    assert_string_equal(str_of(l, "msg"), "access");
    assert_string_equal(str_of(l, "method"), "GET");
    assert_string_equal(str_of(l, "route"), "/v1/projects/{project}/materials/{name}");
    assert_string_equal(str_of(l, "path"), "/v1/projects/Nope/materials/M");
    assert_int_equal((int)num_of(l, "status"), 404);
    assert_int_equal((size_t)num_of(l, "bytes_out"), answer_bytes);
    assert_true(num_of(l, "duration_ms") >= 0);
    assert_string_equal(str_of(l, "remote"), "127.0.0.1");
    assert_string_equal(str_of(l, "token"), "initial admin");
    assert_string_equal(str_of(l, "user_agent"), "ops-test/1");
    assert_non_null(strstr(str_of(l, "ts"), "T"));

    l = line_of(lines, "log-hostile");
    assert_non_null(l);
    assert_string_equal(str_of(l, "token"), "-");
    assert_string_equal(str_of(l, "path"), "/v1/projects/%22q%22%0A%ff%5C");
    assert_string_equal(str_of(l, "user_agent"), "a\"b\\c\x01\x7f\\xFF\\xC3( idmat_REDACTED");
    l = line_of(lines, "log-anon");
    assert_non_null(l);
    assert_string_equal(str_of(l, "route"), "/v1");
    assert_string_equal(str_of(l, "path"), "/v1?x=\"y\"");
    l = line_of(lines, "log-raw");
    assert_non_null(l);
    assert_string_equal(str_of(l, "path"), "/v1/projects/a\"b\\xFF\\xFE");
    cJSON_Delete(lines);

    /* the token secret is nowhere in the file */
    FILE *f = fopen(log, "rb");
    assert_non_null(f);
    size_t secret_seen = 0;
    while (fgets(buf, sizeof buf, f) != NULL)
        secret_seen += strstr(buf, s.token + 6) != NULL;
    fclose(f);
    assert_int_equal(secret_seen, 0);
    /* and nothing of it went to stderr */
    assert_false(th_log_wait(&s, "\"msg\":\"access\"", NULL, 0));

    /* log rotation: the file moved away, SIGHUP, and the next lines go to a new file */
    char rotated[320];
    snprintf(rotated, sizeof rotated, "%s.1", log);
    assert_int_equal(rename(log, rotated), 0);
    assert_int_equal(kill(s.pid, SIGHUP), 0);
    const char *h6[] = {"X-Request-Id: log-rotated", NULL};
    for (int i = 0; i < 250 && access(log, F_OK) != 0; i++) {
        assert_int_equal(th_request(&s, "GET", "/v1", h6, NULL, 0, &r), 0);
        th_response_free(&r);
        usleep(20000);
    }
    assert_int_equal(th_request(&s, "GET", "/v1", h6, NULL, 0, &r), 0); /* after the reopen */
    th_response_free(&r);
    wait_for(log, "log-rotated");
    lines = read_access_log(rotated);
    assert_non_null(line_of(lines, "log-plain"));
    cJSON_Delete(lines);
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
    unlink(log);
    unlink(rotated);

    /* off: no access lines anywhere */
    const char *off[] = {"--access-log", "off", NULL};
    th_server_start(&s, NULL, off);
    const char *h4[] = {"X-Request-Id: log-off", NULL};
    assert_int_equal(th_request(&s, "GET", "/v1", h4, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&s), 0);
    assert_false(th_log_wait(&s, "log-off", NULL, 0));
    th_server_cleanup(&s);

    /* the default: stderr */
    th_server_start(&s, NULL, NULL);
    const char *h5[] = {"X-Request-Id: log-stderr", NULL};
    assert_int_equal(th_request(&s, "GET", "/v1", h5, NULL, 0, &r), 0);
    th_response_free(&r);
    assert_true(th_log_wait(&s, "\"request_id\":\"log-stderr\"", "\"route\":\"/v1\"", 5000));
    assert_int_equal(th_server_stop(&s), 0);
    th_server_cleanup(&s);
}

/* ---- backup and restore ------------------------------------------------------------------- */

struct writer {
    struct th_server *s;
    atomic_int acked; /* materials W0..W(acked-1) were answered 201 */
    atomic_bool stop;
    int failures;
    long status;    /* of the failed write */
    char body[300]; /* its answer */
};

static void *
writer_main(void *arg)
{
    struct writer *w = arg;
    for (int i = 0; !atomic_load(&w->stop) && i < 100000; i++) {
        char path[100], body[200];
        snprintf(path, sizeof path, "/v1/projects/acme/materials/W%d", i);
        snprintf(body, sizeof body, "{\"Alpha\":%g}", (double)(i % 100) / 100);
        struct th_response r;
        const char *h[] = {"Content-Type: application/json", NULL};
        if (th_request(w->s, "PUT", path, h, body, strlen(body), &r) != 0) {
            w->failures++;
            break;
        }
        if (r.status != 201) {
            w->failures++;
            w->status = r.status;
            snprintf(w->body, sizeof w->body, "%s", r.body);
            th_response_free(&r);
            break;
        }
        th_response_free(&r);
        atomic_store(&w->acked, i + 1);
    }
    return NULL;
}

static void
upload_png(struct th_server *s, const char *tex, uint32_t edge)
{
    struct gen_buf b;
    struct gen_recipe rec = {
        .format = IMG_FORMAT_PNG, .w = edge, .h = edge, .ch = 3, .pattern = GEN_COLOUR};
    gen_make(&rec, &b, NULL);
    char path[200];
    snprintf(path, sizeof path, "/v1/projects/acme/textures/%s/images/diffuse_std.png", tex);
    struct th_response r;
    assert_int_equal(th_request(s, "PUT", path, NULL, (const char *)b.data, b.len, &r), 0);
    if (r.status != 201)
        fail_msg("PUT %s: %ld %s", path, r.status, r.body);
    th_response_free(&r);
    gen_buf_free(&b);
}

/* GET path on a and on b: both 200 with the same body. */
static void
same_on_both(struct th_server *a, struct th_server *b, const char *path)
{
    struct th_response ra, rb;
    assert_int_equal(th_request(a, "GET", path, NULL, NULL, 0, &ra), 0);
    assert_int_equal(th_request(b, "GET", path, NULL, NULL, 0, &rb), 0);
    if (ra.status != 200 || rb.status != 200)
        fail_msg("GET %s: %ld on the original, %ld on the restored copy: %s", path, ra.status,
                 rb.status, rb.body);
    assert_int_equal(ra.body_len, rb.body_len);
    assert_memory_equal(ra.body, rb.body, ra.body_len);
    th_response_free(&ra);
    th_response_free(&rb);
}

static int
run_backup(const char *data_dir, const char *dest, char **out)
{
    const char *args[] = {"backup", "--data-dir", data_dir, dest, NULL};
    return th_run(args, out);
}

static void
test_backup_while_writing(void **state)
{
    th_require_local_store(
        "idmatd backup copies the SQLite store; pg_dump and the bucket's versioning "
        "back this one up");
    struct th_server a, b;
    th_server_start(&a, NULL, NULL);
    struct th_response r;
    assert_int_equal(th_json_request(&a, "POST", "/v1/projects",
                                     "{\"Name\":\"acme\",\"Visibility\":\"private\"}", &r),
                     0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    const char *textures[] = {"Oak", "Ash", "Elm"};
    for (size_t i = 0; i < 3; i++) {
        char path[100];
        snprintf(path, sizeof path, "/v1/projects/acme/textures/%s", textures[i]);
        assert_int_equal(
            th_json_request(&a, "PUT", path, "{\"PatchSize\":{\"Width\":0.5,\"Height\":0.5}}", &r),
            0);
        assert_int_equal(r.status, 201);
        th_response_free(&r);
        upload_png(&a, textures[i], 64 + 32 * (uint32_t)i);
    }

    struct writer w = {.s = &a};
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, writer_main, &w), 0);
    while (atomic_load(&w.acked) < 20 && w.failures == 0)
        usleep(2000);
    int acked_before = atomic_load(&w.acked); /* acknowledged before the backup began */

    char dest[300];
    snprintf(dest, sizeof dest, "%s.backup", a.data_dir);
    char *out = NULL;
    int status = run_backup(a.data_dir, dest, &out);
    int acked_during = atomic_load(&w.acked);
    atomic_store(&w.stop, true);
    pthread_join(t, NULL);
    if (status != 0)
        fail_msg("idmatd backup exited %d: %s", status, out);
    if (w.failures != 0)
        fail_msg("a write failed: %ld %s", w.status, w.body);
    assert_non_null(strstr(out, "backed up"));
    assert_non_null(strstr(out, ", 0 copied")); /* the same file system: linked */
    free(out);
    print_message("backup: %d writes acknowledged before it began, %d when it ended\n",
                  acked_before, acked_during);

    /* the copy is sound */
    const char *check[] = {"check", "--data-dir", dest, NULL};
    out = NULL;
    status = th_run(check, &out);
    if (status != 0)
        fail_msg("idmatd check of the backup exited %d: %s", status, out);
    free(out);
    /* a second backup into the same place is refused: it is not empty */
    out = NULL;
    assert_int_equal(run_backup(a.data_dir, dest, &out), 2);
    assert_non_null(strstr(out, "not empty"));
    free(out);

    /* restored: a server on the copy serves what was acknowledged before the backup began */
    th_server_start(&b, dest, NULL);
    snprintf(b.token, sizeof b.token, "%s", a.token); /* admin.token is not copied */
    for (int i = 0; i < acked_before; i++) {
        char path[100];
        snprintf(path, sizeof path, "/v1/projects/acme/materials/W%d", i);
        same_on_both(&a, &b, path);
    }
    for (size_t i = 0; i < 3; i++) {
        char path[120];
        snprintf(path, sizeof path, "/v1/projects/acme/textures/%s/images/diffuse_std.png",
                 textures[i]);
        same_on_both(&a, &b, path);
        snprintf(path, sizeof path, "/v1/projects/acme/textures/%s", textures[i]);
        same_on_both(&a, &b, path);
    }
    /* and it is a working data directory: it takes writes */
    assert_int_equal(
        th_json_request(&b, "PUT", "/v1/projects/acme/materials/AfterRestore", "{}", &r), 0);
    assert_int_equal(r.status, 201);
    th_response_free(&r);
    assert_int_equal(th_server_stop(&b), 0);

    /* onto another file system the blobs are copied, not linked */
    struct stat sa, sb;
    if (stat(a.data_dir, &sa) == 0 && stat("/dev/shm", &sb) == 0 && sa.st_dev != sb.st_dev) {
        char other[300];
        snprintf(other, sizeof other, "/dev/shm/idmatd-backup-%d", (int)getpid());
        out = NULL;
        status = run_backup(a.data_dir, other, &out);
        if (status != 0)
            fail_msg("idmatd backup to /dev/shm exited %d: %s", status, out);
        assert_non_null(strstr(out, "; 0 linked, "));
        free(out);
        const char *check2[] = {"check", "--data-dir", other, NULL};
        out = NULL;
        assert_int_equal(th_run(check2, &out), 0);
        free(out);
        char rm[400];
        snprintf(rm, sizeof rm, "rm -rf '%s'", other);
        assert_int_equal(system(rm), 0);
    }
    assert_int_equal(th_server_stop(&a), 0);
    th_server_cleanup(&a);
    char rm[400];
    snprintf(rm, sizeof rm, "rm -rf '%s'", dest);
    assert_int_equal(system(rm), 0);
}

int
main(void)
{
    const struct CMUnitTest shared[] = {
        cmocka_unit_test(test_metrics_parse_and_count),
        cmocka_unit_test(test_metrics_scope),
        cmocka_unit_test(test_metrics_imports),
    };
    const struct CMUnitTest own[] = {
        cmocka_unit_test(test_access_log),
        cmocka_unit_test(test_backup_while_writing),
    };
    return th_run_group_tests(shared, start, th_group_stop) + th_run_group_tests(own, NULL, NULL);
}
