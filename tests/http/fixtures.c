/* Shared fixtures of the data-model HTTP tests; see fixtures.h. */
#define _GNU_SOURCE
#include "fixtures.h"

#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmocka.h>

char *
tf_printf(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    char *out = NULL;
    if (vasprintf(&out, fmt, ap) < 0)
        fail_msg("out of memory");
    va_end(ap);
    return out;
}

void
tf_call(const struct th_server *s, const char *method, const char *path, const char *json,
        const char *header, long want, struct th_response *out)
{
    const char *hdrs[3] = {NULL, NULL, NULL};
    size_t n = 0;
    if (json != NULL)
        hdrs[n++] = "Content-Type: application/json";
    if (header != NULL)
        hdrs[n++] = header;
    struct th_response r;
    if (th_request(s, method, path, hdrs, json, json ? strlen(json) : 0, &r) != 0)
        fail_msg("%s %s: no answer", method, path);
    if (r.status != want)
        fail_msg("%s %s%s%s: status %ld, want %ld; body: %.800s", method, path,
                 header ? " with " : "", header ? header : "", r.status, want, r.body);
    if (out != NULL)
        *out = r;
    else
        th_response_free(&r);
}

void
tf_project(const struct th_server *s, const char *name)
{
    char body[256];
    snprintf(body, sizeof body, "{\"Name\":\"%s\",\"Title\":\"test\",\"Visibility\":\"public\"}",
             name);
    tf_call(s, "POST", "/v1/projects", body, NULL, 201, NULL);
}

void
tf_put_index(const struct th_server *s, const char *project, const char *json, long want)
{
    char path[256];
    snprintf(path, sizeof path, "/v1/projects/%s/index", project);
    tf_call(s, "PUT", path, json, NULL, want, NULL);
}

const char *
tf_etag(const struct th_response *r, char *buf, size_t n)
{
    if (th_header(r, "ETag", buf, n) == NULL)
        fail_msg("no ETag in the answer: %.300s", r->headers);
    return buf;
}

cJSON *
tf_get_json(const struct th_server *s, const char *path, char *etag)
{
    struct th_response r;
    tf_call(s, "GET", path, NULL, NULL, 200, &r);
    if (etag != NULL)
        tf_etag(&r, etag, 64);
    cJSON *doc = th_json(&r);
    th_response_free(&r);
    return doc;
}

const cJSON *
tf_member(const cJSON *doc, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(doc, key);
    if (v == NULL)
        fail_msg("no member %s", key);
    return v;
}

const char *
tf_str(const cJSON *doc, const char *key)
{
    const cJSON *v = tf_member(doc, key);
    if (!cJSON_IsString(v))
        fail_msg("member %s is not a string", key);
    return v->valuestring;
}

static int
by_name(const void *a, const void *b)
{
    const cJSON *x = *(const cJSON *const *)a, *y = *(const cJSON *const *)b;
    const cJSON *nx = cJSON_GetObjectItemCaseSensitive(x, "Name");
    const cJSON *ny = cJSON_GetObjectItemCaseSensitive(y, "Name");
    return strcasecmp(cJSON_IsString(nx) ? nx->valuestring : "",
                      cJSON_IsString(ny) ? ny->valuestring : "");
}

void
tf_index_sort(cJSON *index)
{
    static const char *const keys[] = {"Materials", "Metamaterials", "Mappings", "Textures"};
    for (size_t k = 0; k < sizeof keys / sizeof keys[0]; k++) {
        cJSON *arr = cJSON_GetObjectItemCaseSensitive(index, keys[k]);
        int n = cJSON_GetArraySize(arr);
        if (n < 2)
            continue;
        cJSON **items = calloc((size_t)n, sizeof *items);
        for (int i = 0; i < n; i++)
            items[i] = cJSON_DetachItemFromArray(arr, 0);
        qsort(items, (size_t)n, sizeof *items, by_name);
        for (int i = 0; i < n; i++)
            cJSON_AddItemToArray(arr, items[i]);
        free(items);
    }
}

void
tf_assert_json_equal(const cJSON *a, const cJSON *b, const char *what)
{
    if (cJSON_Compare(a, b, true))
        return;
    char *ta = cJSON_PrintUnformatted(a), *tb = cJSON_PrintUnformatted(b);
    fprintf(stderr, "%s differ:\n  got  %.2000s\n  want %.2000s\n", what, ta, tb);
    free(ta);
    free(tb);
    fail_msg("%s differ", what);
}

void
tf_write_temp(const char *text, size_t len, char *path, size_t n)
{
    const char *tmp = getenv("TMPDIR");
    snprintf(path, n, "%s/idmat-fixture-XXXXXX", tmp ? tmp : "/tmp");
    int fd = mkstemp(path);
    if (fd < 0)
        fail_msg("mkstemp: %s", strerror(errno));
    for (size_t done = 0; done < len;) {
        ssize_t w = write(fd, text + done, len - done);
        if (w <= 0)
            fail_msg("cannot write %s: %s", path, strerror(errno));
        done += (size_t)w;
    }
    close(fd);
}

/* True when a line of out starts with "file: ": the validator's report of a fault in it. */
static bool
faults_in(const char *out, const char *file)
{
    size_t n = strlen(file);
    for (const char *line = out; line && *line;
         line = strchr(line, '\n') ? strchr(line, '\n') + 1 : NULL)
        if (strncmp(line, file, n) == 0 && line[n] == ':')
            return true;
    return false;
}

int
tf_validate_index_files(const char *const *files, size_t n, bool *valid, char **output)
{
    const char *src = getenv("IDMAT_SOURCE_DIR");
    if (src == NULL)
        fail_msg("IDMAT_SOURCE_DIR is not set: run the HTTP tests through ctest");
    char script[512], schema[512], ajv[512], out_path[300];
    snprintf(script, sizeof script, "%s/tests/tools/validate-schema.mjs", src);
    snprintf(schema, sizeof schema, "%s/openapi/material-index.schema.json", src);
    snprintf(ajv, sizeof ajv, "%s/tests/tools/node_modules/ajv/package.json", src);
    if (access(ajv, R_OK) != 0)
        fail_msg("%s is missing: run `make tools` (npm ci in tests/tools) first", ajv);
    tf_write_temp("", 0, out_path, sizeof out_path);
    const char **argv = calloc(n + 4, sizeof *argv);
    argv[0] = "node";
    argv[1] = script;
    argv[2] = schema;
    for (size_t i = 0; i < n; i++)
        argv[3 + i] = files[i];
    pid_t pid = fork();
    if (pid < 0)
        fail_msg("fork: %s", strerror(errno));
    if (pid == 0) {
        int fd = open(out_path, O_WRONLY | O_TRUNC);
        if (fd >= 0) {
            dup2(fd, STDOUT_FILENO);
            dup2(fd, STDERR_FILENO);
        }
        execvp("node", (char *const *)argv);
        _exit(127);
    }
    free(argv);
    int status = 0;
    waitpid(pid, &status, 0);
    int rc = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    FILE *f = fopen(out_path, "r");
    size_t cap = 1 << 20;
    char *text = calloc(1, cap);
    size_t got = f ? fread(text, 1, cap - 1, f) : 0;
    text[got] = '\0';
    if (f != NULL)
        fclose(f);
    unlink(out_path);
    if (rc != 0 && rc != 1)
        fail_msg("the schema check could not run (exit %d): %.2000s", rc, text);
    for (size_t i = 0; valid != NULL && i < n; i++)
        valid[i] = !faults_in(text, files[i]);
    if (output != NULL)
        *output = text;
    else
        free(text);
    return rc;
}

int
tf_validate_index_file(const char *file, char **output)
{
    return tf_validate_index_files(&file, 1, NULL, output);
}

void
tf_tmpfs_mount(const char *size, char *dir, size_t n)
{
    snprintf(dir, n, "/tmp/idmat-tmpfs-XXXXXX");
    assert_non_null(mkdtemp(dir));
    char opts[64];
    snprintf(opts, sizeof opts, "size=%s", size);
    if (mount("tmpfs", dir, "tmpfs", 0, opts) != 0) {
        int saved = errno;
        rmdir(dir);
        print_message("cannot mount a tmpfs here (%s): skipped\n", strerror(saved));
        skip();
    }
}

void
tf_tmpfs_unmount(const char *dir)
{
    umount2(dir, MNT_DETACH);
    rmdir(dir);
}

void
tf_fill_disk(const char *dir, size_t leave_free, char *ballast, size_t n)
{
    snprintf(ballast, n, "%s/ballast", dir);
    FILE *f = fopen(ballast, "w");
    assert_non_null(f);
    static char block[65536];
    size_t wrote = 0;
    while (fwrite(block, 1, sizeof block, f) == sizeof block && fflush(f) == 0)
        wrote += sizeof block;
    fclose(f);
    assert_int_equal(truncate(ballast, (off_t)(wrote > leave_free ? wrote - leave_free : 0)), 0);
}

char *
tf_padded(const char *head, size_t n, const char *tail)
{
    size_t len = strlen(head);
    char *doc = malloc(len + n + strlen(tail) + 1);
    assert_non_null(doc);
    memcpy(doc, head, len);
    memset(doc + len, 'p', n);
    strcpy(doc + len + n, tail);
    return doc;
}

void
tf_put_until_full(const struct th_server *s, const char *project, const char *doc)
{
    long status = 0;
    for (int i = 0; i < 8 && status != 507; i++) {
        char path[160];
        snprintf(path, sizeof path, "/v1/projects/%s/materials/Big%d", project, i);
        struct th_response r;
        assert_int_equal(th_json_request(s, "PUT", path, doc, &r), 0);
        status = r.status;
        if (status != 507 && status != 201)
            fail_msg("a write on a full disk answered %ld: %s", status, r.body);
        if (status == 507) {
            th_assert_problem(&r, 507, NULL, NULL, NULL);
            char ra[32];
            if (th_header(&r, "Retry-After", ra, sizeof ra) == NULL)
                fail_msg("507 on a full disk without Retry-After");
        }
        th_response_free(&r);
    }
    if (status != 507)
        fail_msg("8 writes of %zu bytes found room on the full disk", strlen(doc));
}
