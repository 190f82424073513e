/*
 * idmat_bench: how fast idmatd takes in and gives out a large project. Starts idmatd on a
 * temporary data directory (or talks to --url), then measures, for a project of N materials
 * referring to a handful of textures and mappings:
 *
 *   1. load through one PUT …/index of the whole project,
 *   2. load through N single PUT …/materials/{name} (after the textures and mappings), sent
 *      over C keep-alive connections at once (libcurl multi),
 *   3. read back the index with one GET …/index,
 *   4. read back each material with N GETs over C connections,
 *
 * and prints entities per second for each. Every answer is checked (status, and the count of
 * the index read back); any failure ends the run with status 1. A benchmark prints figures; it
 * asserts no timings (design.md), so it is not a ctest test. See bench/README.md.
 */
#define _GNU_SOURCE
#include <cjson/cJSON.h>
#include <curl/curl.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "bench_util.h"

#ifndef IDMATD_DEFAULT_BIN
#define IDMATD_DEFAULT_BIN "idmatd"
#endif

struct options {
    const char *url;    /* NULL: start our own idmatd */
    const char *idmatd; /* the binary to start */
    const char *token;  /* bearer token; with our own server, its admin.token */
    int materials, textures, mappings;
    int connections;
    int threads; /* --threads for our own idmatd; 0 = its default */
};

/* ---- requests ------------------------------------------------------------------------ */

static size_t
discard(char *ptr, size_t size, size_t nmemb, void *userdata)
{
    *(size_t *)userdata += size * nmemb;
    return size * nmemb;
}

static void
expect(long got, long want, const char *what, const struct bench_buffer *body)
{
    if (got != want)
        bench_die("%s: status %ld, want %ld: %.500s", what, got, want,
                  body && body->data ? body->data : "");
}

/* ---- the project --------------------------------------------------------------------- */

static void
material_doc(char *out, size_t n, int i, const struct options *o)
{
    snprintf(out, n,
             "{\"Diffuse\":{\"Red\":%.3f,\"Green\":%.3f,\"Blue\":%.3f},\"Specular\":{\"Red\":0.1,"
             "\"Green\":0.1,\"Blue\":0.1},\"Shininess\":%d,\"DiffuseMap\":\"Tex%d\","
             "\"NormalMap\":\"Tex%d\",\"Mapping\":\"Map%d\",\"Size\":{\"Width\":0.5,"
             "\"Height\":0.5}}",
             (i % 97) / 96.0, (i % 89) / 88.0, (i % 83) / 82.0, 1 + i % 64, i % o->textures,
             (i + 1) % o->textures, i % o->mappings);
}

/* The whole project as one index document. Caller frees. */
static char *
index_doc(const struct options *o)
{
    size_t cap = (size_t)(o->materials + o->textures + o->mappings) * 400 + 256, len = 0;
    char *doc = malloc(cap), one[512];
    len += (size_t)snprintf(doc + len, cap - len, "{\"Version\":\"1.2\",\"Mappings\":[");
    for (int i = 0; i < o->mappings; i++)
        len += (size_t)snprintf(doc + len, cap - len, "%s{\"Name\":\"Map%d\",\"ScaleS\":%d}",
                                i ? "," : "", i, i + 1);
    len += (size_t)snprintf(doc + len, cap - len, "],\"Textures\":[");
    for (int i = 0; i < o->textures; i++)
        len += (size_t)snprintf(doc + len, cap - len,
                                "%s{\"Name\":\"Tex%d\",\"Mapping\":\"Map%d\",\"StdEdge\":1024}",
                                i ? "," : "", i, i % o->mappings);
    len += (size_t)snprintf(doc + len, cap - len, "],\"Materials\":[");
    for (int i = 0; i < o->materials; i++) {
        material_doc(one, sizeof one, i, o);
        /* the index form carries the Name: insert it after the opening brace */
        len += (size_t)snprintf(doc + len, cap - len, "%s{\"Name\":\"Mat%05d\",%s", i ? "," : "", i,
                                one + 1);
    }
    snprintf(doc + len, cap - len, "]}");
    return doc;
}

/* ---- many requests over a few connections -------------------------------------------- */

struct slot {
    CURL *easy;
    int item;
    char url[256];
    char body[512];
    size_t received;
};

/* Sends requests 0..n-1 over `connections` handles at once: fill(i, url, body) says what
 * request i is (body "" for a GET); each must answer `want`. Returns the seconds taken. */
static double
run_many(const char *method, int n, int connections, long want, const char *token,
         void (*fill)(int i, char *url, size_t ul, char *body, size_t bl, const void *arg),
         const void *arg)
{
    CURLM *multi = curl_multi_init();
    curl_multi_setopt(multi, CURLMOPT_MAX_HOST_CONNECTIONS, (long)connections);
    struct curl_slist *h = bench_headers(token, "application/json");
    struct slot *slots = calloc((size_t)connections, sizeof *slots);
    int next = 0, done = 0, running = 0, failures = 0;
    double start = bench_now();
    for (int s = 0; s < connections && next < n; s++) {
        slots[s].easy = curl_easy_init();
        curl_easy_setopt(slots[s].easy, CURLOPT_HTTPHEADER, h);
        curl_easy_setopt(slots[s].easy, CURLOPT_CUSTOMREQUEST, method);
        curl_easy_setopt(slots[s].easy, CURLOPT_WRITEFUNCTION, discard);
        curl_easy_setopt(slots[s].easy, CURLOPT_WRITEDATA, &slots[s].received);
        curl_easy_setopt(slots[s].easy, CURLOPT_PRIVATE, &slots[s]);
        curl_easy_setopt(slots[s].easy, CURLOPT_NOSIGNAL, 1L);
        curl_easy_setopt(slots[s].easy, CURLOPT_TCP_NODELAY, 1L);
    }
    /* hands request `next` to slot s and adds it to the multi handle */
    for (int s = 0; s < connections && next < n; s++) {
        struct slot *sl = &slots[s];
        sl->item = next;
        fill(next++, sl->url, sizeof sl->url, sl->body, sizeof sl->body, arg);
        curl_easy_setopt(sl->easy, CURLOPT_URL, sl->url);
        if (sl->body[0] != '\0') {
            curl_easy_setopt(sl->easy, CURLOPT_POSTFIELDS, sl->body);
            curl_easy_setopt(sl->easy, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)strlen(sl->body));
        }
        curl_multi_add_handle(multi, sl->easy);
    }
    while (done < n) {
        curl_multi_perform(multi, &running);
        CURLMsg *msg;
        int left;
        while ((msg = curl_multi_info_read(multi, &left)) != NULL) {
            if (msg->msg != CURLMSG_DONE)
                continue;
            struct slot *sl = NULL;
            curl_easy_getinfo(msg->easy_handle, CURLINFO_PRIVATE, (char **)&sl);
            long status = 0;
            curl_easy_getinfo(sl->easy, CURLINFO_RESPONSE_CODE, &status);
            if (msg->data.result != CURLE_OK || status != want) {
                if (failures++ < 5)
                    fprintf(stderr, "idmat_bench: %s %s: %s, status %ld (want %ld)\n", method,
                            sl->url, curl_easy_strerror(msg->data.result), status, want);
            }
            done++;
            curl_multi_remove_handle(multi, sl->easy);
            if (next < n) {
                sl->item = next;
                fill(next++, sl->url, sizeof sl->url, sl->body, sizeof sl->body, arg);
                curl_easy_setopt(sl->easy, CURLOPT_URL, sl->url);
                if (sl->body[0] != '\0') {
                    curl_easy_setopt(sl->easy, CURLOPT_POSTFIELDS, sl->body);
                    curl_easy_setopt(sl->easy, CURLOPT_POSTFIELDSIZE_LARGE,
                                     (curl_off_t)strlen(sl->body));
                }
                curl_multi_add_handle(multi, sl->easy);
            }
        }
        if (done < n)
            curl_multi_poll(multi, NULL, 0, 100, NULL);
    }
    double took = bench_now() - start;
    for (int s = 0; s < connections; s++)
        if (slots[s].easy != NULL)
            curl_easy_cleanup(slots[s].easy);
    free(slots);
    curl_slist_free_all(h);
    curl_multi_cleanup(multi);
    if (failures > 0)
        bench_die("%d of %d %s requests failed", failures, n, method);
    return took;
}

struct target {
    const char *base, *project;
    const struct options *o;
};

static void
fill_put(int i, char *url, size_t ul, char *body, size_t bl, const void *arg)
{
    const struct target *t = arg;
    snprintf(url, ul, "%s/v1/projects/%s/materials/Mat%05d", t->base, t->project, i);
    material_doc(body, bl, i, t->o);
}

static void
fill_get(int i, char *url, size_t ul, char *body, size_t bl, const void *arg)
{
    const struct target *t = arg;
    snprintf(url, ul, "%s/v1/projects/%s/materials/mat%05d", t->base, t->project, i);
    body[0] = '\0';
}

static void
report(const char *what, long entities, double seconds)
{
    printf("%-48s %7ld entities %8.3f s %10.0f entities/s\n", what, entities, seconds,
           (double)entities / seconds);
    fflush(stdout);
}

static void
usage(FILE *f)
{
    fprintf(f,
            "usage: idmat_bench [--url URL [--token TOKEN]] [--idmatd PATH] [--threads N]\n"
            "                   [--materials N] [--textures N] [--mappings N] "
            "[--connections N]\n"
            "Without --url it starts PATH (default %s) on a temporary data directory.\n",
            IDMATD_DEFAULT_BIN);
}

int
main(int argc, char **argv)
{
    bench_name = "idmat_bench";
    struct options o = {.idmatd = IDMATD_DEFAULT_BIN,
                        .materials = 10000,
                        .textures = 8,
                        .mappings = 4,
                        .connections = 8};
    static const struct option longopts[] = {
        {"url", required_argument, NULL, 'u'},
        {"token", required_argument, NULL, 'k'},
        {"idmatd", required_argument, NULL, 'b'},
        {"threads", required_argument, NULL, 't'},
        {"materials", required_argument, NULL, 'n'},
        {"textures", required_argument, NULL, 'x'},
        {"mappings", required_argument, NULL, 'm'},
        {"connections", required_argument, NULL, 'c'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    int ch;
    while ((ch = getopt_long(argc, argv, "", longopts, NULL)) != -1) {
        switch (ch) {
        case 'u':
            o.url = optarg;
            break;
        case 'k':
            o.token = optarg;
            break;
        case 'b':
            o.idmatd = optarg;
            break;
        case 't':
            o.threads = atoi(optarg);
            break;
        case 'n':
            o.materials = atoi(optarg);
            break;
        case 'x':
            o.textures = atoi(optarg);
            break;
        case 'm':
            o.mappings = atoi(optarg);
            break;
        case 'c':
            o.connections = atoi(optarg);
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            usage(stderr);
            return 2;
        }
    }
    if (o.materials < 1 || o.materials > 99999 || o.textures < 1 || o.mappings < 1 ||
        o.connections < 1 || o.connections > 64 || o.threads < 0) {
        usage(stderr);
        return 2;
    }
    curl_global_init(CURL_GLOBAL_DEFAULT);

    struct bench_server s = {0};
    const char *base = bench_connect(&s, o.url, &o.token, o.idmatd, o.threads, "idmat-bench");
    printf("idmat_bench: %d materials, %d textures, %d mappings; %d connections; %s%s\n",
           o.materials, o.textures, o.mappings, o.connections, o.url ? "server " : "idmatd ",
           o.url ? o.url : o.idmatd);

    char url[512], name_bulk[64], name_single[64], what[96];
    snprintf(name_bulk, sizeof name_bulk, "bench-index-%ld-%d", (long)time(NULL), (int)getpid());
    snprintf(name_single, sizeof name_single, "bench-single-%ld-%d", (long)time(NULL),
             (int)getpid());
    const char *projects[] = {name_bulk, name_single};
    for (int i = 0; i < 2; i++) {
        char body[128];
        snprintf(body, sizeof body, "{\"Name\":\"%s\",\"Visibility\":\"private\"}", projects[i]);
        snprintf(url, sizeof url, "%s/v1/projects", base);
        struct bench_buffer b = {0};
        expect(bench_request("POST", url, o.token, body, strlen(body), &b), 201,
               "POST /v1/projects", &b);
        free(b.data);
    }
    long entities = (long)o.materials + o.textures + o.mappings;

    /* 1. one PUT of the whole index */
    char *doc = index_doc(&o);
    snprintf(url, sizeof url, "%s/v1/projects/%s/index", base, name_bulk);
    struct bench_buffer b = {0};
    double t0 = bench_now();
    long st = bench_request("PUT", url, o.token, doc, strlen(doc), &b);
    double took = bench_now() - t0;
    expect(st, 200, "PUT …/index", &b);
    free(b.data);
    snprintf(what, sizeof what, "load: PUT index (1 request, %zu KiB)", strlen(doc) / 1024);
    report(what, entities, took);
    free(doc);

    /* 2. single PUTs: the textures and mappings first, then every material */
    for (int i = 0; i < o.mappings; i++) {
        char body[64];
        snprintf(url, sizeof url, "%s/v1/projects/%s/mappings/Map%d", base, name_single, i);
        snprintf(body, sizeof body, "{\"ScaleS\":%d}", i + 1);
        expect(bench_request("PUT", url, o.token, body, strlen(body), NULL), 201, "PUT a mapping",
               NULL);
    }
    for (int i = 0; i < o.textures; i++) {
        char body[96];
        snprintf(url, sizeof url, "%s/v1/projects/%s/textures/Tex%d", base, name_single, i);
        snprintf(body, sizeof body, "{\"Mapping\":\"Map%d\",\"StdEdge\":1024}", i % o.mappings);
        expect(bench_request("PUT", url, o.token, body, strlen(body), NULL), 201, "PUT a texture",
               NULL);
    }
    struct target single = {base, name_single, &o};
    took = run_many("PUT", o.materials, o.connections, 201, o.token, fill_put, &single);
    snprintf(what, sizeof what, "load: PUT each material (%d connections)", o.connections);
    report(what, o.materials, took);

    /* 3. the index back, in one GET; it must hold everything */
    const char *names[] = {name_bulk, name_single};
    for (int p = 0; p < 2; p++) {
        snprintf(url, sizeof url, "%s/v1/projects/%s/index", base, names[p]);
        b = (struct bench_buffer){0};
        t0 = bench_now();
        st = bench_request("GET", url, o.token, NULL, 0, &b);
        took = bench_now() - t0;
        expect(st, 200, "GET …/index", &b);
        cJSON *index = cJSON_Parse(b.data);
        long got = (long)cJSON_GetArraySize(cJSON_GetObjectItem(index, "Materials")) +
                   cJSON_GetArraySize(cJSON_GetObjectItem(index, "Textures")) +
                   cJSON_GetArraySize(cJSON_GetObjectItem(index, "Mappings"));
        cJSON_Delete(index);
        if (got != entities)
            bench_die("GET …/index of %s holds %ld entities, want %ld", names[p], got, entities);
        snprintf(what, sizeof what, "read: GET index (1 request, %zu KiB)%s", b.len / 1024,
                 p ? ", singles" : "");
        report(what, entities, took);
        free(b.data);
    }

    /* 4. every material on its own */
    struct target bulk = {base, name_bulk, &o};
    took = run_many("GET", o.materials, o.connections, 200, o.token, fill_get, &bulk);
    snprintf(what, sizeof what, "read: GET each material (%d connections)", o.connections);
    report(what, o.materials, took);

    for (int i = 0; i < 2; i++) {
        snprintf(url, sizeof url, "%s/v1/projects/%s", base, projects[i]);
        expect(bench_request("DELETE", url, o.token, NULL, 0, NULL), 204, "DELETE the project",
               NULL);
    }
    bench_server_stop(&s);
    curl_global_cleanup();
    return 0;
}
