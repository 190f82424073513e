/*
 * search_bench: the latency of GET /v1/materials over a large catalogue. Generates (once) a
 * database of --projects projects of --per-project materials each (default 2000 x 500 =
 * 1 000 000) directly through db/: db_project_create() and one db_index_replace() per project,
 * the same write path a PUT …/index takes after validation, with the server's search facts
 * function (api_search_facts), so the search index is the one the server keeps. The documents
 * are valid by construction, so model validation is skipped: that is the whole difference to
 * loading over HTTP, and what makes a million materials a matter of minutes.
 *
 * Then it starts the idmatd of this build on that directory and measures, over one keep-alive
 * connection as an anonymous caller, --requests requests each of: a name word (q), a taxonomy
 * filter (mat and a rou range), and both; it prints p50, p99 and max in milliseconds, the hits
 * of the median request, and the size of the database files. Every answer must be 200 with
 * items. A benchmark prints figures; it asserts no timings (design.md), so it is no ctest test.
 * See bench/README.md.
 */
#define _GNU_SOURCE
#include <curl/curl.h>
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "api_search.h"
#include "bench_util.h"
#include "db.h"
#include "db_store.h"

#ifndef IDMATD_DEFAULT_BIN
#define IDMATD_DEFAULT_BIN "idmatd"
#endif

struct options {
    const char *dir;    /* kept between runs: dir/data holds the database */
    const char *idmatd; /* the binary to start */
    int projects, per_project, requests, limit, threads;
};

/* Names are two words of these and a number: "OakNatural_0417". */
static const char *const first[] = {"Oak",    "Beech",  "Pine",   "Maple",   "Teak",
                                    "Walnut", "Cherry", "Ash",    "Elm",     "Birch",
                                    "Steel",  "Brass",  "Copper", "Chrome",  "Marble",
                                    "Slate",  "Linen",  "Velvet", "Leather", "Wool"};
static const char *const second[] = {"Natural", "Dark",    "Light",   "Brushed", "Polished",
                                     "Rough",   "Smoked",  "White",   "Grey",    "Black",
                                     "Rustic",  "Antique", "Matt",    "Gloss",   "Satin",
                                     "Vintage", "Nordic",  "Classic", "Modern",  "Raw"};
#define N_FIRST (sizeof first / sizeof first[0])
#define N_SECOND (sizeof second / sizeof second[0])

/* The metamaterials of every project: their taxonomies spread the materials over classes. */
static const char *const metas[][2] = {
    {"WoodOak", "{\"Taxonomy\":{\"mat\":\"oak\",\"coa\":\"oi\",\"rou\":0.3}}"},
    {"WoodBeech", "{\"Taxonomy\":{\"mat\":\"beech\",\"coa\":\"wa\"}}"},
    {"WoodPine", "{\"Taxonomy\":{\"mat\":\"pine\",\"rou\":0.7,\"bri\":0.6}}"},
    {"MetalIron", "{\"Taxonomy\":{\"mat\":\"iron\",\"coa\":\"pc\",\"rou\":0.8}}"},
    {"MetalAlu", "{\"Taxonomy\":{\"mat\":\"alu\",\"coa\":\"an\"}}"},
    {"CoverLeather", "{\"Taxonomy\":{\"mat\":\"leath\",\"fre\":1.4}}"},
    {"CoverFabric", "{\"Taxonomy\":{\"mat\":\"fabri\",\"rou\":0.9}}"},
    {"Stone", "{\"Taxonomy\":{\"mat\":\"marbl\"}}"},
};
#define N_METAS (sizeof metas / sizeof metas[0])

static void
usage(FILE *out)
{
    fprintf(out,
            "usage: search_bench [--dir DIR] [--projects N] [--per-project N] [--requests N]\n"
            "                    [--limit N] [--threads N] [--idmatd PATH]\n"
            "DIR keeps the generated database between runs (default $TMPDIR/idmat-search-bench);\n"
            "it is generated when DIR/data has none.\n");
}

/* Makes the catalogue in dir/data through db/. */
static void
generate(const struct options *o, const char *data)
{
    char err[512];
    struct db *db = NULL;
    struct db_options dbo = {.search_facts = api_search_facts};
    if (db_open(data, &dbo, &db, err, sizeof err) != DB_OK)
        bench_die("db_open %s: %s", data, err);
    size_t n = (size_t)o->per_project + N_METAS + 2;
    struct db_index_item *items = calloc(n, sizeof *items);
    struct db_ref *refs = calloc((size_t)o->per_project * 3, sizeof *refs);
    char(*names)[32] = calloc((size_t)o->per_project, sizeof *names);
    char(*docs)[160] = calloc((size_t)o->per_project, sizeof *docs);
    if (items == NULL || refs == NULL || names == NULL || docs == NULL)
        bench_die("out of memory");
    double t0 = bench_now();
    unsigned seed = 1;
    for (int p = 0; p < o->projects; p++) {
        char pname[32], title[64];
        snprintf(pname, sizeof pname, "Supplier%04d", p);
        snprintf(title, sizeof title, "%s Collection %d", second[p % N_SECOND], 2000 + p % 27);
        struct db_project pr;
        if (db_project_create(db, pname, title, p % 10 == 9, &pr) != DB_OK)
            bench_die("project %s", pname);
        size_t k = 0;
        for (size_t m = 0; m < N_METAS; m++)
            items[k++] = (struct db_index_item){
                .kind = DB_METAMATERIAL, .name = metas[m][0], .doc = metas[m][1]};
        items[k++] = (struct db_index_item){.kind = DB_TEXTURE, .name = "Grain", .doc = "{}"};
        items[k++] = (struct db_index_item){.kind = DB_TEXTURE, .name = "Bumps", .doc = "{}"};
        for (int i = 0; i < o->per_project; i++) {
            seed = seed * 1103515245u + 12345u;
            unsigned r = seed >> 8;
            snprintf(names[i], sizeof names[i], "%s%s_%04d", first[r % N_FIRST],
                     second[(r / N_FIRST) % N_SECOND], i);
            bool normals = (r >> 12) % 3 == 0;
            snprintf(docs[i], sizeof docs[i],
                     "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3},\"DiffuseMap\":"
                     "\"Grain\",%s\"Metamaterial\":\"%s\"}",
                     normals ? "\"NormalMap\":\"Bumps\"," : "", metas[(r >> 16) % N_METAS][0]);
            struct db_ref *rf = &refs[(size_t)i * 3];
            size_t nr = 0;
            rf[nr++] = (struct db_ref){"DiffuseMap", "Grain", DB_TEXTURE};
            if (normals)
                rf[nr++] = (struct db_ref){"NormalMap", "Bumps", DB_TEXTURE};
            rf[nr++] =
                (struct db_ref){"Metamaterial", metas[(r >> 16) % N_METAS][0], DB_METAMATERIAL};
            items[k++] = (struct db_index_item){
                .kind = DB_MATERIAL, .name = names[i], .doc = docs[i], .refs = rf, .n_refs = nr};
        }
        struct db_conflict c;
        int64_t rev = 0;
        enum db_result r = db_index_replace(db, pr.id, 0, NULL, items, k, &c, &rev);
        if (r != DB_OK)
            bench_die("index of %s: %s at %s", pname, db_result_name(r), c.name);
        db_project_cleanup(&pr);
        if ((p + 1) % 200 == 0)
            fprintf(stderr, "%s: %d projects, %d materials, %.0f s\n", bench_name, p + 1,
                    (p + 1) * o->per_project, bench_now() - t0);
    }
    printf("generated %d projects x %d materials in %.1f s (%.0f materials/s)\n", o->projects,
           o->per_project, bench_now() - t0,
           (double)o->projects * o->per_project / (bench_now() - t0));
    free(items);
    free(refs);
    free(names);
    free(docs);
    db_close(&db);
}

static int
cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static long long
file_size(const char *dir, const char *name)
{
    char path[600];
    struct stat sb;
    snprintf(path, sizeof path, "%s/%s", dir, name);
    return stat(path, &sb) == 0 ? (long long)sb.st_size : 0;
}

/* Runs o->requests searches whose query the i-th call of make() writes; prints the figures. */
static void
measure(CURL *h, const char *base, const struct options *o, const char *what,
        void (*make)(char *q, size_t n, unsigned i))
{
    double *ms = calloc((size_t)o->requests, sizeof *ms);
    long *hits = calloc((size_t)o->requests, sizeof *hits);
    struct bench_buffer body = {0};
    char url[512], q[256];
    for (int i = 0; i < o->requests; i++) {
        make(q, sizeof q, (unsigned)i);
        snprintf(url, sizeof url, "%s/v1/materials?%s&limit=%d", base, q, o->limit);
        body.len = 0;
        curl_easy_setopt(h, CURLOPT_URL, url);
        curl_easy_setopt(h, CURLOPT_WRITEDATA, &body);
        double t = bench_now();
        CURLcode rc = curl_easy_perform(h);
        ms[i] = (bench_now() - t) * 1e3;
        long status = 0;
        curl_easy_getinfo(h, CURLINFO_RESPONSE_CODE, &status);
        if (rc != CURLE_OK || status != 200 || body.data == NULL || body.len == 0 ||
            strncmp(body.data, "{\"items\":[", 10) != 0)
            bench_die("GET %s: %s, status %ld: %.300s", url, curl_easy_strerror(rc), status,
                      body.data ? body.data : "");
        long n = 0;
        for (const char *p = body.data; (p = strstr(p, "{\"project\":")) != NULL; p++)
            n++;
        hits[i] = n;
    }
    double *sorted = malloc((size_t)o->requests * sizeof *sorted);
    memcpy(sorted, ms, (size_t)o->requests * sizeof *sorted);
    qsort(sorted, (size_t)o->requests, sizeof *sorted, cmp_double);
    long total = 0;
    for (int i = 0; i < o->requests; i++)
        total += hits[i];
    size_t p50 = (size_t)(o->requests * 0.50), p99 = (size_t)ceil(o->requests * 0.99) - 1;
    printf("%-28s %6d requests  p50 %6.2f ms  p99 %6.2f ms  max %6.2f ms  (%.1f hits/page)\n", what,
           o->requests, sorted[p50], sorted[p99], sorted[o->requests - 1],
           (double)total / o->requests);
    free(sorted);
    free(ms);
    free(hits);
    free(body.data);
}

static void
q_word(char *q, size_t n, unsigned i)
{
    /* a first word, or a second (camelCase part), sometimes as a typed prefix */
    const char *w = i % 2 ? second[(i / 2) % N_SECOND] : first[(i / 2) % N_FIRST];
    if (i % 5 == 4)
        snprintf(q, n, "q=%.3s*", w);
    else
        snprintf(q, n, "q=%s", w);
}

/* A prefix longer than the prefix indexes (2, 3): FTS5 merges every word it begins. */
static void
q_long_prefix(char *q, size_t n, unsigned i)
{
    const char *w = i % 2 ? second[(i / 2) % N_SECOND] : first[(i / 2) % N_FIRST];
    snprintf(q, n, "q=%.5s*", w);
}

/* Filters nothing matches, the worst case: every candidate of the driving index is looked at
 * (all 125 000 marble materials; all 50 000 with the word). */
static void
q_no_hit(char *q, size_t n, unsigned i)
{
    snprintf(q, n, "%s", i % 2 ? "mat=marbl&rou_min=0.1" : "q=oak&class=transparent");
}

static void
q_taxonomy(char *q, size_t n, unsigned i)
{
    static const char *const filters[] = {
        "mat=oak",
        "class=metal&rou_min=0.6",
        "mat=leath&fre_min=1.2",
        "class=wood&rou_max=0.4",
        "mat=fabri&has_map=normals",
        "coa=an",
        "class=cover&profile=pbr",
        "mat=pine&bri_min=0.55",
    };
    snprintf(q, n, "%s", filters[i % (sizeof filters / sizeof filters[0])]);
}

static void
q_both(char *q, size_t n, unsigned i)
{
    static const char *const filters[] = {"mat=oak", "class=metal", "class=cover&rou_min=0.5",
                                          "has_map=normals&class=wood"};
    snprintf(q, n, "q=%s&%s", i % 2 ? second[(i / 2) % N_SECOND] : first[(i / 2) % N_FIRST],
             filters[i % 4]);
}

int
main(int argc, char **argv)
{
    bench_name = "search_bench";
    const char *tmp = getenv("TMPDIR");
    static char default_dir[300];
    snprintf(default_dir, sizeof default_dir, "%s/idmat-search-bench", tmp ? tmp : "/tmp");
    struct options o = {.dir = default_dir,
                        .idmatd = IDMATD_DEFAULT_BIN,
                        .projects = 2000,
                        .per_project = 500,
                        .requests = 1000,
                        .limit = 20,
                        .threads = 0};
    static const struct option longopts[] = {{"dir", required_argument, NULL, 'd'},
                                             {"projects", required_argument, NULL, 'p'},
                                             {"per-project", required_argument, NULL, 'm'},
                                             {"requests", required_argument, NULL, 'r'},
                                             {"limit", required_argument, NULL, 'l'},
                                             {"threads", required_argument, NULL, 't'},
                                             {"idmatd", required_argument, NULL, 'i'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    int c;
    while ((c = getopt_long(argc, argv, "", longopts, NULL)) != -1) {
        switch (c) {
        case 'd':
            o.dir = optarg;
            break;
        case 'p':
            o.projects = atoi(optarg);
            break;
        case 'm':
            o.per_project = atoi(optarg);
            break;
        case 'r':
            o.requests = atoi(optarg);
            break;
        case 'l':
            o.limit = atoi(optarg);
            break;
        case 't':
            o.threads = atoi(optarg);
            break;
        case 'i':
            o.idmatd = optarg;
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            usage(stderr);
            return 2;
        }
    }
    if (o.projects < 1 || o.per_project < 1 || o.per_project > 100000 || o.requests < 1 ||
        o.limit < 1 || o.limit > 1000)
        bench_die("bad arguments (see --help)");
    char data[400];
    snprintf(data, sizeof data, "%s/data", o.dir);
    mkdir(o.dir, 0750);
    mkdir(data, 0750);
    if (file_size(data, "idmat.db") == 0)
        generate(&o, data);
    else
        printf("using the database in %s (delete it to generate again)\n", data);
    printf("database: idmat.db %.1f MB, idmat.db-wal %.1f MB\n", file_size(data, "idmat.db") / 1e6,
           file_size(data, "idmat.db-wal") / 1e6);

    struct bench_server s = {0};
    bench_server_start_in(&s, o.idmatd, o.threads, o.dir);
    curl_global_init(CURL_GLOBAL_DEFAULT);
    CURL *h = curl_easy_init();
    curl_easy_setopt(h, CURLOPT_WRITEFUNCTION, bench_collect);
    /* warm-up: the first requests read the pages from disk into the page cache */
    struct options warm = o;
    warm.requests = 200;
    measure(h, s.base, &warm, "(warm-up, q)", q_word);
    measure(h, s.base, &o, "name word (q)", q_word);
    measure(h, s.base, &o, "taxonomy filter", q_taxonomy);
    measure(h, s.base, &o, "name word + taxonomy", q_both);
    measure(h, s.base, &o, "(long prefix, q=xxxxx*)", q_long_prefix);
    struct options few = o;
    few.requests = o.requests / 10 > 0 ? o.requests / 10 : 1;
    measure(h, s.base, &few, "(no hit: a full candidate scan)", q_no_hit);
    curl_easy_cleanup(h);
    curl_global_cleanup();
    bench_server_stop(&s);
    return 0;
}
