/*
 * dataset_bench: whole data sets through idmatd (PUT/GET /v1/projects/{p}/dataset) against
 * their floors. Makes N materials and N textures with one 1024 x 1024 photo-like JPEG each
 * (libjpeg, quality 90: about 100 MB for N = 500) as a folder, zips it with `zip -0 -r` (the
 * time of that is the export's yardstick), and measures:
 *   1. the decode floor: every image decoded once with libjpeg on 2 threads, in this process;
 *   2. the import (PUT of the zip; seconds, MB/s) and the server's peak memory (VmHWM), also
 *      for a set of N/4 on a fresh server, to see whether it grows with the archive;
 *   3. the re-import of the same zip (nothing decoded: the SHA-256s are the stored ones);
 *   4. the export (GET .../dataset; MB/s) against `zip -0 -r` of the same files, and the
 *      server's peak memory across it;
 *   5. the export of ?res=low&format=webp: N derivatives made, then the same from the cache.
 * Usage: dataset_bench [N] (default 500). Prints figures; asserts nothing.
 */
#include "bench_util.h"

#include <cjson/cJSON.h>
#include <jpeglib.h>
#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define EDGE 1024

struct master {
    unsigned char *data;
    unsigned long len;
};

static uint32_t
xorshift(uint32_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 17;
    *s ^= *s << 5;
    return *s;
}

/* The same photo-like pixels as upload_bench: gradients, a woven pattern, noise of +-10. */
static void
photo_pixels(unsigned char *rgb, int edge, uint32_t seed)
{
    double period = 6.0 + (double)(seed % 7);
    uint32_t rng = 2463534242u ^ (seed * 2654435761u);
    for (int y = 0; y < edge; y++) {
        double v = (double)y / edge, wy = 14.0 * sin(2 * M_PI * y / (period * 1.3) + 2.0 * seed);
        unsigned char *row = rgb + (size_t)y * edge * 3;
        for (int x = 0; x < edge; x++) {
            double u = (double)x / edge, wx = 18.0 * sin(2 * M_PI * x / period + seed);
            double weave = (x / 8 + y / 8) % 2 ? wx : wy;
            double c[3] = {70 + 110 * u + weave, 60 + 100 * v + 0.8 * weave,
                           50 + 60 * (u + v) / 2 + 0.5 * weave};
            for (int k = 0; k < 3; k++) {
                double val = c[k] + (double)(xorshift(&rng) % 21) - 10.0;
                row[x * 3 + k] = (unsigned char)(val < 0 ? 0 : val > 255 ? 255 : val);
            }
        }
    }
}

static void
make_master(struct master *m, const unsigned char *rgb)
{
    struct jpeg_compress_struct ci;
    struct jpeg_error_mgr err;
    ci.err = jpeg_std_error(&err);
    jpeg_create_compress(&ci);
    m->data = NULL;
    m->len = 0;
    jpeg_mem_dest(&ci, &m->data, &m->len);
    ci.image_width = ci.image_height = EDGE;
    ci.input_components = 3;
    ci.in_color_space = JCS_RGB;
    jpeg_set_defaults(&ci);
    jpeg_set_quality(&ci, 90, TRUE);
    jpeg_start_compress(&ci, TRUE);
    while (ci.next_scanline < ci.image_height) {
        JSAMPROW row = (JSAMPROW)rgb + (size_t)ci.next_scanline * EDGE * 3;
        jpeg_write_scanlines(&ci, &row, 1);
    }
    jpeg_finish_compress(&ci);
    jpeg_destroy_compress(&ci);
}

struct decode_share {
    const struct master *m;
    int n, next;
    pthread_mutex_t lock;
};

static void *
decode_worker(void *arg)
{
    struct decode_share *d = arg;
    unsigned char *rgb = malloc((size_t)EDGE * EDGE * 3);
    for (;;) {
        pthread_mutex_lock(&d->lock);
        int i = d->next++;
        pthread_mutex_unlock(&d->lock);
        if (i >= d->n)
            break;
        struct jpeg_decompress_struct ci;
        struct jpeg_error_mgr err;
        ci.err = jpeg_std_error(&err);
        jpeg_create_decompress(&ci);
        jpeg_mem_src(&ci, d->m[i].data, d->m[i].len);
        jpeg_read_header(&ci, TRUE);
        ci.out_color_space = JCS_RGB;
        jpeg_start_decompress(&ci);
        while (ci.output_scanline < ci.output_height) {
            JSAMPROW row = rgb + (size_t)ci.output_scanline * EDGE * 3;
            jpeg_read_scanlines(&ci, &row, 1);
        }
        jpeg_finish_decompress(&ci);
        jpeg_destroy_decompress(&ci);
    }
    free(rgb);
    return NULL;
}

/* Every image decoded once on 2 threads: the floor of an import. */
static double
decode_floor(const struct master *m, int n)
{
    struct decode_share d = {.m = m, .n = n};
    pthread_mutex_init(&d.lock, NULL);
    pthread_t t[2];
    double t0 = bench_now();
    for (int i = 0; i < 2; i++)
        pthread_create(&t[i], NULL, decode_worker, &d);
    for (int i = 0; i < 2; i++)
        pthread_join(t[i], NULL);
    return bench_now() - t0;
}

static void
write_file(const char *path, const void *data, size_t len)
{
    FILE *f = fopen(path, "wb");
    if (f == NULL || fwrite(data, 1, len, f) != len || fclose(f) != 0)
        bench_die("cannot write %s", path);
}

static char *
slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL)
        bench_die("cannot read %s", path);
    fseek(f, 0, SEEK_END);
    *len = (size_t)ftell(f);
    fseek(f, 0, SEEK_SET);
    char *p = malloc(*len ? *len : 1);
    if (p == NULL || fread(p, 1, *len, f) != *len)
        bench_die("cannot read %s", path);
    fclose(f);
    return p;
}

/* The folder of a data set of n textures (the first n masters), and its zip (zip -0 -r):
 * returns the seconds zip took. */
static double
make_set(const char *dir, const struct master *m, int n, const char *zip_path)
{
    char path[600];
    mkdir(dir, 0755);
    cJSON *index = cJSON_CreateObject();
    cJSON_AddStringToObject(index, "Version", "1.2");
    cJSON *mats = cJSON_AddArrayToObject(index, "Materials");
    cJSON *texs = cJSON_AddArrayToObject(index, "Textures");
    for (int i = 0; i < n; i++) {
        char name[32];
        snprintf(name, sizeof name, "T%d", i);
        cJSON *t = cJSON_CreateObject();
        cJSON_AddStringToObject(t, "Name", name);
        cJSON *ps = cJSON_AddObjectToObject(t, "PatchSize");
        cJSON_AddNumberToObject(ps, "Width", 0.5);
        cJSON_AddNumberToObject(ps, "Height", 0.5);
        cJSON_AddItemToArray(texs, t);
        cJSON *mat = cJSON_CreateObject();
        char mname[32];
        snprintf(mname, sizeof mname, "M%d", i);
        cJSON_AddStringToObject(mat, "Name", mname);
        cJSON_AddStringToObject(mat, "DiffuseMap", name);
        cJSON_AddItemToArray(mats, mat);
        snprintf(path, sizeof path, "%s/%s.tex", dir, name);
        mkdir(path, 0755);
        snprintf(path, sizeof path, "%s/%s.tex/diffuse_std.jpg", dir, name);
        write_file(path, m[i].data, m[i].len);
    }
    char *text = cJSON_PrintUnformatted(index);
    snprintf(path, sizeof path, "%s/index.json", dir);
    write_file(path, text, strlen(text));
    free(text);
    cJSON_Delete(index);
    char cmd[1400];
    snprintf(cmd, sizeof cmd, "cd '%s' && rm -f '%s' && zip -q -0 -r '%s' .", dir, zip_path,
             zip_path);
    double t0 = bench_now();
    if (system(cmd) != 0)
        bench_die("zip failed: %s", cmd);
    return bench_now() - t0;
}

static long
vm_hwm_kb(pid_t pid)
{
    char path[64], line[256];
    snprintf(path, sizeof path, "/proc/%d/status", (int)pid);
    FILE *f = fopen(path, "r");
    long kb = -1;
    while (f != NULL && fgets(line, sizeof line, f) != NULL)
        if (strncmp(line, "VmHWM:", 6) == 0)
            kb = atol(line + 6);
    if (f != NULL)
        fclose(f);
    return kb;
}

/* PUT the zip into project on s; returns seconds; *report gets the answer. */
static double
put_set(const struct bench_server *s, const char *project, const char *zip, size_t len,
        cJSON **report)
{
    char url[300];
    snprintf(url, sizeof url, "%s/v1/projects/%s/dataset", s->base, project);
    struct bench_buffer b = {0};
    double t0 = bench_now();
    long status = bench_request("PUT", url, s->token, zip, len, &b);
    double took = bench_now() - t0;
    if (status != 200)
        bench_die("PUT %s: %ld %.400s", url, status, b.data ? b.data : "");
    *report = cJSON_Parse(b.data);
    free(b.data);
    return took;
}

static void
new_project(const struct bench_server *s, const char *name)
{
    char url[300], body[100];
    snprintf(url, sizeof url, "%s/v1/projects", s->base);
    snprintf(body, sizeof body, "{\"Name\":\"%s\"}", name);
    if (bench_request("POST", url, s->token, body, strlen(body), NULL) != 201)
        bench_die("cannot create project %s", name);
}

static int
count(const cJSON *rep, const char *what, const char *key)
{
    return (int)cJSON_GetNumberValue(cJSON_GetObjectItem(cJSON_GetObjectItem(rep, what), key));
}

/* The report's own time: the import, from the archive on disk to the commit. */
static double
server_seconds(const cJSON *rep)
{
    return cJSON_GetNumberValue(cJSON_GetObjectItem(rep, "seconds"));
}

int
main(int argc, char **argv)
{
    bench_name = "dataset_bench";
    int n = argc > 1 ? atoi(argv[1]) : 500;
    if (n < 4)
        bench_die("N must be at least 4");
    const char *idmatd = getenv("IDMATD_BIN") ? getenv("IDMATD_BIN") : IDMATD_DEFAULT_BIN;
    char work[] = "/tmp/dataset_bench_XXXXXX";
    if (mkdtemp(work) == NULL)
        bench_die("mkdtemp failed");

    struct master *m = calloc((size_t)n, sizeof *m);
    unsigned char *rgb = malloc((size_t)EDGE * EDGE * 3);
    uint64_t bytes = 0;
    printf("making %d JPEGs of %dx%d ...\n", n, EDGE, EDGE);
    fflush(stdout);
    for (int i = 0; i < n; i++) {
        photo_pixels(rgb, EDGE, (uint32_t)i + 1);
        make_master(&m[i], rgb);
        bytes += m[i].len;
    }
    free(rgb);
    char dir_full[300], dir_quarter[300], zip_full[300], zip_quarter[300], out[300];
    snprintf(dir_full, sizeof dir_full, "%s/set", work);
    snprintf(dir_quarter, sizeof dir_quarter, "%s/quarter", work);
    snprintf(zip_full, sizeof zip_full, "%s/set.zip", work);
    snprintf(zip_quarter, sizeof zip_quarter, "%s/quarter.zip", work);
    snprintf(out, sizeof out, "%s/export.zip", work);
    double zip_s = make_set(dir_full, m, n, zip_full);
    make_set(dir_quarter, m, n / 4, zip_quarter);
    size_t zlen = 0, qlen = 0;
    char *zip = slurp(zip_full, &zlen), *quarter = slurp(zip_quarter, &qlen);
    double mb = (double)zlen / 1e6;
    printf("data set: %d materials, %d textures, %.1f MB of JPEG, zip %.1f MB\n", n, n,
           (double)bytes / 1e6, mb);

    double floor_s = decode_floor(m, n);
    printf("decode floor (libjpeg, 2 threads, in memory): %.2f s, %.1f MB/s\n", floor_s,
           mb / floor_s);

    struct bench_server q = {0};
    bench_server_start(&q, idmatd, 2, "dataset_bench_q");
    new_project(&q, "q");
    long hwm_q0 = vm_hwm_kb(q.pid);
    cJSON *rep = NULL;
    double q_s = put_set(&q, "q", quarter, qlen, &rep);
    long hwm_q = vm_hwm_kb(q.pid);
    cJSON_Delete(rep);
    bench_server_stop(&q);

    struct bench_server s = {0};
    bench_server_start(&s, idmatd, 2, "dataset_bench");
    new_project(&s, "acme");
    long hwm0 = vm_hwm_kb(s.pid);
    double imp_s = put_set(&s, "acme", zip, zlen, &rep);
    long hwm = vm_hwm_kb(s.pid);
    printf("import: %.2f s, %.1f MB/s (%.2f x the decode floor; %.2f s of it after the upload); "
           "images created %d\n",
           imp_s, mb / imp_s, imp_s / floor_s, server_seconds(rep),
           count(rep, "images", "created"));
    printf("  server peak memory: %ld MB after importing %.0f MB (%ld MB before); "
           "%ld MB after %.0f MB on a fresh server (%ld MB before)\n",
           hwm / 1024, mb, hwm0 / 1024, hwm_q / 1024, (double)qlen / 1e6, hwm_q0 / 1024);
    (void)q_s;
    cJSON_Delete(rep);
    double re_s = put_set(&s, "acme", zip, zlen, &rep);
    printf("re-import: %.2f s (%.1f %% of the import; %.2f s of it after the upload); images "
           "unchanged %d, changed: %s\n",
           re_s, 100.0 * re_s / imp_s, server_seconds(rep), count(rep, "images", "unchanged"),
           cJSON_IsTrue(cJSON_GetObjectItem(rep, "changed")) ? "yes" : "no");
    cJSON_Delete(rep);

    char url[300];
    snprintf(url, sizeof url, "%s/v1/projects/acme/dataset", s.base);
    struct bench_buffer b = {0};
    long hwm_e0 = vm_hwm_kb(s.pid);
    double t0 = bench_now();
    long status = bench_request("GET", url, s.token, NULL, 0, &b);
    double exp_s = bench_now() - t0;
    if (status != 200)
        bench_die("GET %s: %ld", url, status);
    long hwm_e = vm_hwm_kb(s.pid);
    write_file(out, b.data, b.len);
    printf("export: %.2f s, %.1f MB/s (%.1f MB); zip -0 -r of the same files: %.2f s, "
           "%.1f MB/s\n",
           exp_s, (double)b.len / 1e6 / exp_s, (double)b.len / 1e6, zip_s, mb / zip_s);
    printf("  server peak memory: %ld MB after the export (%ld MB before it)\n", hwm_e / 1024,
           hwm_e0 / 1024);
    free(b.data);

    /* every image as a derivative never uploaded: made by the derivative workers the first
     * time, from their cache the second */
    snprintf(url, sizeof url, "%s/v1/projects/acme/dataset?res=low&format=webp", s.base);
    double d_s[2];
    size_t d_len = 0;
    for (int i = 0; i < 2; i++) {
        struct bench_buffer d = {0};
        t0 = bench_now();
        status = bench_request("GET", url, s.token, NULL, 0, &d);
        d_s[i] = bench_now() - t0;
        if (status != 200)
            bench_die("GET %s: %ld", url, status);
        d_len = d.len;
        free(d.data);
    }
    printf("export ?res=low&format=webp: %.2f s the first time (%d derivatives made, %.1f ms "
           "each), %.2f s the second (cached, %.1f MB)\n",
           d_s[0], n, 1e3 * d_s[0] / n, d_s[1], (double)d_len / 1e6);
    bench_server_stop(&s);

    free(zip);
    free(quarter);
    for (int i = 0; i < n; i++)
        free(m[i].data);
    free(m);
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", work);
    if (system(cmd) != 0)
        fprintf(stderr, "dataset_bench: could not remove %s\n", work);
    return 0;
}
