/*
 * upload_bench: how fast idmatd takes in texture images, and how that compares with the least a
 * server that verifies pixels must spend on them. Starts idmatd on a temporary data directory
 * (or talks to --url), makes JPEG masters in memory with libjpeg (smooth gradients, a woven
 * pattern and per-pixel noise with a seed of their own, quality 90, so that the files have a
 * photograph's size and no two are alike: the blob store's deduplication never spares work),
 * then for 1024² and 4096²:
 *
 *   1. uploads N of them as diffuse_std.jpg (1K) or diffuse_high.jpg (4K) of N distinct
 *      textures, over C keep-alive connections at once (libcurl multi), once for each C of
 *      --connections, and prints MB/s and images/s;
 *   2. decodes the same files once in this process with libjpeg(-turbo) into RGB
 *      (jpeg_read_scanlines, the settings idmatd decodes with), on one thread;
 *   3. prints upload time / decode time: how far the server is from that floor.
 *
 * Each upload line says how many connections libcurl really opened; with its own server the
 * benchmark also prints the server's CPU time of each run and its busiest thread's share, and
 * the server's peak resident set (VmHWM) after each size. Every upload must answer 201 with the
 * image's width; any failure ends the run with status 1.
 * A benchmark prints figures and asserts no timings (design.md), so it is not a ctest test.
 * See bench/README.md.
 */
#define _GNU_SOURCE
#include <curl/curl.h>
#include <dirent.h>
#include <getopt.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#include <jpeglib.h>

#include "bench_util.h"

#ifndef IDMATD_DEFAULT_BIN
#define IDMATD_DEFAULT_BIN "idmatd"
#endif

#define MAX_RUNS 8

struct options {
    const char *url;    /* NULL: start our own idmatd */
    const char *idmatd; /* the binary to start */
    const char *token;  /* bearer token; with our own server, its admin.token */
    int images_1k, images_4k;
    int connections[MAX_RUNS]; /* one upload run per entry */
    int n_runs;
    int quality;
    int threads;      /* --threads for our own idmatd; 0 = its default */
    pid_t server_pid; /* with --url: the server's pid, for its CPU time and peak RSS */
};

/* One JPEG master in memory. */
struct master {
    unsigned char *data; /* malloc'd by libjpeg's memory destination; free() */
    unsigned long len;
};

/* VmHWM of process pid in MiB, or -1 when it cannot be read. */
static double
peak_rss_mib(pid_t pid)
{
    char path[64], line[256];
    snprintf(path, sizeof path, "/proc/%d/status", (int)pid);
    FILE *f = fopen(path, "r");
    if (f == NULL)
        return -1;
    long kib = -1;
    while (fgets(line, sizeof line, f) != NULL)
        if (sscanf(line, "VmHWM: %ld kB", &kib) == 1)
            break;
    fclose(f);
    return kib < 0 ? -1 : (double)kib / 1024.0;
}

#define MAX_TASKS 256

/* CPU time of each thread of a process, from /proc/<pid>/task/<tid>/stat (utime + stime). */
struct thread_cpu {
    int n;
    long tid[MAX_TASKS];
    long ticks[MAX_TASKS];
};

static void
thread_cpu_read(pid_t pid, struct thread_cpu *out)
{
    char dir[64];
    out->n = 0;
    snprintf(dir, sizeof dir, "/proc/%d/task", (int)pid);
    DIR *d = opendir(dir);
    if (d == NULL)
        return;
    struct dirent *e;
    while ((e = readdir(d)) != NULL && out->n < MAX_TASKS) {
        if (e->d_name[0] < '0' || e->d_name[0] > '9')
            continue;
        char path[400], line[1024];
        snprintf(path, sizeof path, "%s/%s/stat", dir, e->d_name);
        FILE *f = fopen(path, "r");
        if (f == NULL)
            continue;
        char *close_paren = NULL;
        if (fgets(line, sizeof line, f) != NULL)
            close_paren = strrchr(line, ')'); /* the command name may hold blanks */
        fclose(f);
        unsigned long utime, stime;
        /* after the name: state, then fields 4..13, then utime (14) and stime (15) */
        if (close_paren == NULL ||
            sscanf(close_paren + 2, "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %lu %lu", &utime,
                   &stime) != 2)
            continue;
        out->tid[out->n] = atol(e->d_name);
        out->ticks[out->n++] = (long)(utime + stime);
    }
    closedir(d);
}

/* The server's CPU seconds between two readings, and the busiest thread's share of them: all
 * of it on one thread means the connections were served one after the other. */
static void
thread_cpu_report(const struct thread_cpu *a, const struct thread_cpu *b)
{
    long total = 0, busiest = 0;
    for (int i = 0; i < b->n; i++) {
        long used = b->ticks[i];
        for (int j = 0; j < a->n; j++)
            if (a->tid[j] == b->tid[i])
                used -= a->ticks[j];
        total += used;
        if (used > busiest)
            busiest = used;
    }
    double hz = (double)sysconf(_SC_CLK_TCK);
    printf("    server CPU %.2f s, %.0f%% of it on its busiest thread\n", (double)total / hz,
           total > 0 ? 100.0 * (double)busiest / (double)total : 0.0);
}

/* ---- the JPEG masters ------------------------------------------------------------------ */

static uint32_t
xorshift(uint32_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 17;
    *s ^= *s << 5;
    return *s;
}

/* A photograph-like edge x edge RGB image for seed: gradients across the image, a woven
 * pattern of a period that depends on the seed, and uniform noise of +-10 per channel. */
static void
photo_pixels(unsigned char *rgb, int edge, uint32_t seed)
{
    static const double pi = 3.14159265358979323846;
    double *wx = malloc(sizeof *wx * (size_t)edge), *wy = malloc(sizeof *wy * (size_t)edge);
    if (wx == NULL || wy == NULL)
        bench_die("out of memory");
    double period = 6.0 + (double)(seed % 7);
    for (int i = 0; i < edge; i++) {
        wx[i] = 18.0 * sin(2 * pi * i / period + seed);
        wy[i] = 14.0 * sin(2 * pi * i / (period * 1.3) + 2.0 * seed);
    }
    uint32_t rng = 2463534242u ^ (seed * 2654435761u);
    for (int y = 0; y < edge; y++) {
        double v = (double)y / edge;
        unsigned char *row = rgb + (size_t)y * edge * 3;
        for (int x = 0; x < edge; x++) {
            double u = (double)x / edge;
            double weave = (x / 8 + y / 8) % 2 ? wx[x] : wy[y];
            double c[3] = {70 + 110 * u + weave, 60 + 100 * v + 0.8 * weave,
                           50 + 60 * (u + v) / 2 + 0.5 * weave};
            for (int k = 0; k < 3; k++) {
                double n = (double)(xorshift(&rng) % 21) - 10.0;
                double val = c[k] + n;
                row[x * 3 + k] = (unsigned char)(val < 0 ? 0 : val > 255 ? 255 : val);
            }
        }
    }
    free(wx);
    free(wy);
}

static void
make_master(struct master *m, const unsigned char *rgb, int edge, int quality)
{
    struct jpeg_compress_struct ci;
    struct jpeg_error_mgr err;
    ci.err = jpeg_std_error(&err); /* errors end the program: our own input cannot fail */
    jpeg_create_compress(&ci);
    m->data = NULL;
    m->len = 0;
    jpeg_mem_dest(&ci, &m->data, &m->len);
    ci.image_width = (JDIMENSION)edge;
    ci.image_height = (JDIMENSION)edge;
    ci.input_components = 3;
    ci.in_color_space = JCS_RGB;
    jpeg_set_defaults(&ci);
    jpeg_set_quality(&ci, quality, TRUE);
    jpeg_start_compress(&ci, TRUE);
    while (ci.next_scanline < ci.image_height) {
        JSAMPROW row = (JSAMPROW)rgb + (size_t)ci.next_scanline * (size_t)edge * 3;
        jpeg_write_scanlines(&ci, &row, 1);
    }
    jpeg_finish_compress(&ci);
    jpeg_destroy_compress(&ci);
}

/* n distinct masters of edge x edge; seeds start at first_seed. Returns the bytes in all. */
static uint64_t
make_masters(struct master *m, int n, int edge, uint32_t first_seed, int quality)
{
    unsigned char *rgb = malloc((size_t)edge * (size_t)edge * 3);
    if (rgb == NULL)
        bench_die("out of memory");
    uint64_t total = 0;
    for (int i = 0; i < n; i++) {
        photo_pixels(rgb, edge, first_seed + (uint32_t)i);
        make_master(&m[i], rgb, edge, quality);
        total += m[i].len;
    }
    free(rgb);
    return total;
}

/* Decodes every master once as idmatd does (RGB, libjpeg's default DCT, one scanline per call).
 * reuse: into one buffer touched before the clock starts (the floor); else into a new buffer
 * per image, as idmatd allocates one per upload (a large malloc is a fresh mapping, and its
 * page faults are part of the cost). Returns the seconds taken. */
static double
decode_all(const struct master *m, int n, int edge, bool reuse)
{
    size_t size = (size_t)edge * (size_t)edge * 3;
    unsigned char *rgb = NULL;
    if (reuse) {
        if ((rgb = malloc(size)) == NULL)
            bench_die("out of memory");
        memset(rgb, 0, size);
    }
    double t0 = bench_now();
    for (int i = 0; i < n; i++) {
        if (!reuse && (rgb = malloc(size)) == NULL)
            bench_die("out of memory");
        struct jpeg_decompress_struct ci;
        struct jpeg_error_mgr err;
        ci.err = jpeg_std_error(&err);
        jpeg_create_decompress(&ci);
        jpeg_mem_src(&ci, m[i].data, m[i].len);
        jpeg_read_header(&ci, TRUE);
        ci.out_color_space = JCS_RGB;
        jpeg_start_decompress(&ci);
        if ((int)ci.output_width != edge || (int)ci.output_height != edge)
            bench_die("decoded %ux%u, want %d²", ci.output_width, ci.output_height, edge);
        while (ci.output_scanline < ci.output_height) {
            JSAMPROW row = rgb + (size_t)ci.output_scanline * (size_t)edge * 3;
            jpeg_read_scanlines(&ci, &row, 1);
        }
        jpeg_finish_decompress(&ci);
        jpeg_destroy_decompress(&ci);
        if (!reuse) {
            free(rgb);
            rgb = NULL;
        }
    }
    double took = bench_now() - t0;
    free(rgb);
    return took;
}

/* ---- requests ------------------------------------------------------------------------ */

/* One JSON request; returns the status (an answer of 300 or above is also printed). */
static long
request(const char *method, const char *url, const char *token, const char *json)
{
    struct bench_buffer b = {0};
    long status = bench_request(method, url, token, json, json ? strlen(json) : 0, &b);
    if (status >= 300)
        fprintf(stderr, "upload_bench: %s %s: %ld %.300s\n", method, url, status,
                b.data ? b.data : "");
    free(b.data);
    return status;
}

/* ---- uploads over a few connections -------------------------------------------------- */

struct slot {
    CURL *easy;
    int item;
    char url[300];
    struct bench_buffer body;
};

struct upload_run {
    const char *base, *project, *token;
    const struct master *m;
    int n, edge, connections;
    const char *prefix; /* texture names: <prefix><i> */
    const char *file;   /* diffuse_std.jpg or diffuse_high.jpg */
};

static void
slot_start(CURLM *multi, struct slot *sl, const struct upload_run *u, int item)
{
    sl->item = item;
    free(sl->body.data);
    sl->body = (struct bench_buffer){0};
    snprintf(sl->url, sizeof sl->url, "%s/v1/projects/%s/textures/%s%d/images/%s", u->base,
             u->project, u->prefix, item, u->file);
    curl_easy_setopt(sl->easy, CURLOPT_URL, sl->url);
    curl_easy_setopt(sl->easy, CURLOPT_POSTFIELDS, u->m[item].data);
    curl_easy_setopt(sl->easy, CURLOPT_POSTFIELDSIZE_LARGE, (curl_off_t)u->m[item].len);
    curl_multi_add_handle(multi, sl->easy);
}

/* Uploads the n masters over u->connections connections at once; every answer must be 201 with
 * the right width. Returns the seconds taken, and in *used how many connections libcurl opened. */
static double
upload_all(const struct upload_run *u, int *used)
{
    CURLM *multi = curl_multi_init();
    curl_multi_setopt(multi, CURLMOPT_MAX_HOST_CONNECTIONS, (long)u->connections);
    struct curl_slist *h = bench_headers(u->token, "image/jpeg");
    struct slot *slots = calloc((size_t)u->connections, sizeof *slots);
    char want_width[32];
    snprintf(want_width, sizeof want_width, "\"width\":%d", u->edge);
    int next = 0, done = 0, running = 0, failures = 0;
    long ports[64];
    int n_ports = 0; /* connections actually used, by local port */
    for (int s = 0; s < u->connections; s++) {
        CURL *e = slots[s].easy = curl_easy_init();
        curl_easy_setopt(e, CURLOPT_HTTPHEADER, h);
        curl_easy_setopt(e, CURLOPT_CUSTOMREQUEST, "PUT");
        curl_easy_setopt(e, CURLOPT_WRITEFUNCTION, bench_collect);
        curl_easy_setopt(e, CURLOPT_WRITEDATA, &slots[s].body);
        curl_easy_setopt(e, CURLOPT_PRIVATE, &slots[s]);
        curl_easy_setopt(e, CURLOPT_NOSIGNAL, 1L);
        curl_easy_setopt(e, CURLOPT_TCP_NODELAY, 1L);
    }
    double start = bench_now();
    for (int s = 0; s < u->connections && next < u->n; s++)
        slot_start(multi, &slots[s], u, next++);
    while (done < u->n) {
        curl_multi_perform(multi, &running);
        CURLMsg *msg;
        int left;
        while ((msg = curl_multi_info_read(multi, &left)) != NULL) {
            if (msg->msg != CURLMSG_DONE)
                continue;
            struct slot *sl = NULL;
            curl_easy_getinfo(msg->easy_handle, CURLINFO_PRIVATE, (char **)&sl);
            long status = 0, port = 0;
            curl_easy_getinfo(sl->easy, CURLINFO_RESPONSE_CODE, &status);
            curl_easy_getinfo(sl->easy, CURLINFO_LOCAL_PORT, &port);
            bool seen = false;
            for (int p = 0; p < n_ports; p++)
                seen |= ports[p] == port;
            if (!seen && n_ports < 64)
                ports[n_ports++] = port;
            if (msg->data.result != CURLE_OK || status != 201 || sl->body.data == NULL ||
                strstr(sl->body.data, want_width) == NULL) {
                if (failures++ < 5)
                    fprintf(stderr, "upload_bench: PUT %s: %s, status %ld (want 201): %.300s\n",
                            sl->url, curl_easy_strerror(msg->data.result), status,
                            sl->body.data ? sl->body.data : "");
            }
            done++;
            curl_multi_remove_handle(multi, sl->easy);
            if (next < u->n)
                slot_start(multi, sl, u, next++);
        }
        if (done < u->n)
            curl_multi_poll(multi, NULL, 0, 100, NULL);
    }
    double took = bench_now() - start;
    for (int s = 0; s < u->connections; s++) {
        curl_easy_cleanup(slots[s].easy);
        free(slots[s].body.data);
    }
    free(slots);
    curl_slist_free_all(h);
    curl_multi_cleanup(multi);
    if (failures > 0)
        bench_die("%d of %d uploads failed", failures, u->n);
    *used = n_ports;
    return took;
}

static void
report(const char *what, int images, uint64_t bytes, double seconds)
{
    printf("%-44s %5d images %8.1f MB %8.3f s %8.1f MB/s %8.2f images/s\n", what, images,
           (double)bytes / 1e6, seconds, (double)bytes / 1e6 / seconds, images / seconds);
    fflush(stdout);
}

/* Uploads and decodes one size; prints its lines. */
static void
bench_size(const struct options *o, const char *base, const char *project, const char *label,
           int edge, int n, uint32_t first_seed, const char *file, pid_t pid)
{
    struct master *m = calloc((size_t)n, sizeof *m);
    if (m == NULL)
        bench_die("out of memory");
    double t0 = bench_now();
    uint64_t bytes = make_masters(m, n, edge, first_seed, o->quality);
    printf("%s: %d distinct %dx%d JPEG masters, quality %d, %.2f MB each on average "
           "(made in %.1f s)\n",
           label, n, edge, edge, o->quality, (double)bytes / n / 1e6, bench_now() - t0);

    double upload_s[MAX_RUNS];
    char url[400], what[96], prefix[32];
    for (int r = 0; r < o->n_runs; r++) {
        /* distinct textures for every run, made before the clock starts */
        snprintf(prefix, sizeof prefix, "T%sc%dr%d_", label, o->connections[r], r);
        for (int i = 0; i < n; i++) {
            snprintf(url, sizeof url, "%s/v1/projects/%s/textures/%s%d", base, project, prefix, i);
            if (request("PUT", url, o->token, "{}") != 201)
                bench_die("cannot create texture %s%d", prefix, i);
        }
        struct upload_run u = {.base = base,
                               .project = project,
                               .token = o->token,
                               .m = m,
                               .n = n,
                               .edge = edge,
                               .connections = o->connections[r],
                               .prefix = prefix,
                               .file = file};
        struct thread_cpu before, after;
        if (pid > 0)
            thread_cpu_read(pid, &before);
        int used = 0;
        upload_s[r] = upload_all(&u, &used);
        snprintf(what, sizeof what, "upload %s (%d connection%s)", label, o->connections[r],
                 o->connections[r] == 1 ? "" : "s");
        report(what, n, bytes, upload_s[r]);
        printf("    %d connection%s used\n", used, used == 1 ? "" : "s");
        if (pid > 0) {
            thread_cpu_read(pid, &after);
            thread_cpu_report(&before, &after);
        }
    }
    double decode_s = decode_all(m, n, edge, true);
    snprintf(what, sizeof what, "decode %s (libjpeg-turbo, 1 thread)", label);
    report(what, n, bytes, decode_s);
    double fresh_s = decode_all(m, n, edge, false);
    snprintf(what, sizeof what, "decode %s (same, new buffer per image)", label);
    report(what, n, bytes, fresh_s);
    for (int r = 0; r < o->n_runs; r++)
        printf("ratio upload/decode %s, %d connection%s: %.2f (%.1f ms vs %.1f ms per image)\n",
               label, o->connections[r], o->connections[r] == 1 ? "" : "s", upload_s[r] / decode_s,
               upload_s[r] * 1e3 / n, decode_s * 1e3 / n);
    if (pid > 0)
        printf("server peak RSS (VmHWM) after the %s runs: %.1f MiB\n", label, peak_rss_mib(pid));
    fflush(stdout);
    for (int i = 0; i < n; i++)
        free(m[i].data);
    free(m);
}

static void
usage(FILE *f)
{
    fprintf(f,
            "usage: upload_bench [--url URL [--token TOKEN]] [--idmatd PATH] [--threads N]\n"
            "                    [--images-1k N] [--images-4k N] [--connections LIST]\n"
            "                    [--quality Q] [--server-pid PID]\n"
            "LIST is comma-separated (default 1,2): one upload run for each.\n"
            "Without --url it starts PATH (default %s) on a temporary data directory;\n"
            "with --url, --server-pid names that server's process for its CPU time and peak RSS.\n",
            IDMATD_DEFAULT_BIN);
}

static bool
parse_connections(const char *arg, struct options *o)
{
    o->n_runs = 0;
    for (const char *p = arg; *p != '\0';) {
        char *end;
        long c = strtol(p, &end, 10);
        if (end == p || c < 1 || c > 64 || o->n_runs == MAX_RUNS)
            return false;
        o->connections[o->n_runs++] = (int)c;
        p = *end == ',' ? end + 1 : end;
        if (*end != ',' && *end != '\0')
            return false;
    }
    return o->n_runs > 0;
}

int
main(int argc, char **argv)
{
    bench_name = "upload_bench";
    struct options o = {.idmatd = IDMATD_DEFAULT_BIN,
                        .images_1k = 64,
                        .images_4k = 16,
                        .connections = {1, 2},
                        .n_runs = 2,
                        .quality = 90};
    static const struct option longopts[] = {
        {"url", required_argument, NULL, 'u'},
        {"token", required_argument, NULL, 'k'},
        {"idmatd", required_argument, NULL, 'b'},
        {"threads", required_argument, NULL, 't'},
        {"images-1k", required_argument, NULL, '1'},
        {"images-4k", required_argument, NULL, '4'},
        {"connections", required_argument, NULL, 'c'},
        {"quality", required_argument, NULL, 'q'},
        {"server-pid", required_argument, NULL, 'p'},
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
        case '1':
            o.images_1k = atoi(optarg);
            break;
        case '4':
            o.images_4k = atoi(optarg);
            break;
        case 'c':
            if (!parse_connections(optarg, &o)) {
                usage(stderr);
                return 2;
            }
            break;
        case 'q':
            o.quality = atoi(optarg);
            break;
        case 'p':
            o.server_pid = (pid_t)atol(optarg);
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            usage(stderr);
            return 2;
        }
    }
    if (o.images_1k < 0 || o.images_1k > 10000 || o.images_4k < 0 || o.images_4k > 1000 ||
        o.images_1k + o.images_4k == 0 || o.quality < 1 || o.quality > 100 || o.threads < 0 ||
        o.server_pid < 0) {
        usage(stderr);
        return 2;
    }
    curl_global_init(CURL_GLOBAL_DEFAULT);

    struct bench_server s = {0};
    const char *base = bench_connect(&s, o.url, &o.token, o.idmatd, o.threads, "upload-bench");
    printf("upload_bench: %d x 1K, %d x 4K; connections", o.images_1k, o.images_4k);
    for (int r = 0; r < o.n_runs; r++)
        printf("%s%d", r ? "," : " ", o.connections[r]);
    printf("; %s%s; %ld cores online\n", o.url ? "server " : "idmatd ", o.url ? o.url : o.idmatd,
           sysconf(_SC_NPROCESSORS_ONLN));
    pid_t pid = s.pid > 0 ? s.pid : o.server_pid;
    if (pid > 0)
        printf("server peak RSS (VmHWM) at start: %.1f MiB\n", peak_rss_mib(pid));

    char url[400], project[64], body[128];
    snprintf(project, sizeof project, "bench-upload-%ld-%d", (long)time(NULL), (int)getpid());
    snprintf(body, sizeof body, "{\"Name\":\"%s\",\"Visibility\":\"private\"}", project);
    snprintf(url, sizeof url, "%s/v1/projects", base);
    if (request("POST", url, o.token, body) != 201)
        bench_die("cannot create project %s", project);

    /* seeds: 1K from 1, 4K from 100001, so no two masters share their pixels */
    if (o.images_1k > 0)
        bench_size(&o, base, project, "1K", 1024, o.images_1k, 1, "diffuse_std.jpg", pid);
    if (o.images_4k > 0)
        bench_size(&o, base, project, "4K", 4096, o.images_4k, 100001, "diffuse_high.jpg", pid);

    snprintf(url, sizeof url, "%s/v1/projects/%s", base, project);
    if (request("DELETE", url, o.token, NULL) != 204)
        bench_die("cannot delete project %s", project);
    bench_server_stop(&s);
    curl_global_cleanup();
    return 0;
}
