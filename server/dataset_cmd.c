/*
 * `idmatd import` and `idmatd export`: a whole data set into or out of a project of a data
 * directory, offline, with the same code as PUT/GET .../dataset (api/api_dataset.h): the same
 * validation, the same report, the same zip. On a terminal, stderr shows a progress line
 * updated in place. Exit 0 on success, 1 when the data set was refused or the work failed (the
 * problem is printed as JSON on stdout), 2 on bad usage.
 */
#include "srv_commands.h"
#include "srv_config.h"
#include "srv_gc.h"

#include "api.h"
#include "api_dataset.h"
#include "db.h"
#include "db_store.h"
#include "derive_pool.h"
#include "ds_archive.h"
#include "img_icc.h"
#include "img_probe.h"

#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

struct args {
    struct srv_store store;
    const char *project, *mode, *res, *format, *file;
};

static int
parse(const char *cmd, int argc, char **argv, struct args *a, void (*usage)(FILE *))
{
    memset(a, 0, sizeof *a);
    for (int i = 0; i < argc; i++) {
        const char *s = argv[i];
        const char **slot = strcmp(s, "--data-dir") == 0     ? &a->store.data_dir
                            : strcmp(s, "--database") == 0   ? &a->store.database
                            : strcmp(s, "--blobs") == 0      ? &a->store.blobs
                            : strcmp(s, "--blob-cache") == 0 ? &a->store.blob_cache
                            : strcmp(s, "--project") == 0    ? &a->project
                            : strcmp(s, "--mode") == 0       ? &a->mode
                            : strcmp(s, "--res") == 0        ? &a->res
                            : strcmp(s, "--format") == 0     ? &a->format
                                                             : NULL;
        if (strcmp(s, "--help") == 0 || strcmp(s, "-h") == 0) {
            usage(stdout);
            return 0;
        }
        if (slot != NULL && i + 1 < argc) {
            *slot = argv[++i];
        } else if (slot == NULL && s[0] != '-' && a->file == NULL) {
            a->file = s;
        } else {
            fprintf(stderr, "%s: unexpected argument \"%s\"\n\n", cmd, s);
            usage(stderr);
            return 2;
        }
    }
    if (a->project == NULL || a->file == NULL) {
        fprintf(stderr, "%s: --project and FILE are needed\n\n", cmd);
        usage(stderr);
        return 2;
    }
    return -1;
}

/* The context the api functions read: the server's defaults. */
static void
ctx_init(struct api_ctx *ctx, struct db *db)
{
    *ctx = (struct api_ctx){
        .db = db,
        .max_json_bytes = 33554432,
        .max_json_depth = 32,
        .max_json_nodes = 1000000,
        .max_entity_bytes = 1048576,
        .max_image_pixels = IMG_DEFAULT_MAX_PIXELS,
        .max_image_edge = IMG_DEFAULT_MAX_EDGE,
        .icc_mode = IMG_ICC_CONVERT,
    };
}

/* The progress line: "<what> 123/456 entries", redrawn in place while the work runs. */
struct progress_line {
    const char *what;
    atomic_size_t *done, *total;
    atomic_bool stop;
    pthread_t thread;
    bool on;
};

static void *
progress_run(void *arg)
{
    struct progress_line *p = arg;
    while (!atomic_load(&p->stop)) {
        if (atomic_load(p->total) > 0)
            fprintf(stderr, "\r%s %zu/%zu entries", p->what, atomic_load(p->done),
                    atomic_load(p->total));
        else
            fprintf(stderr, "\r%s %zu entries", p->what, atomic_load(p->done));
        fflush(stderr);
        struct timespec ts = {0, 200 * 1000000L};
        nanosleep(&ts, NULL);
    }
    if (atomic_load(p->total) > 0)
        fprintf(stderr, "\r%s %zu/%zu entries\n", p->what, atomic_load(p->done),
                atomic_load(p->total));
    else
        fprintf(stderr, "\r%s %zu entries\n", p->what, atomic_load(p->done));
    return NULL;
}

static void
progress_start(struct progress_line *p, const char *what, atomic_size_t *done, atomic_size_t *total)
{
    memset(p, 0, sizeof *p);
    p->what = what;
    p->done = done;
    p->total = total;
    p->on = isatty(STDERR_FILENO) && pthread_create(&p->thread, NULL, progress_run, p) == 0;
}

static void
progress_stop(struct progress_line *p)
{
    if (!p->on)
        return;
    atomic_store(&p->stop, true);
    pthread_join(p->thread, NULL);
}

static void
print_json(cJSON *doc)
{
    char *text = cJSON_Print(doc);
    if (text != NULL)
        puts(text);
    free(text);
}

/* ---- import ------------------------------------------------------------------------------- */

static void
import_usage(FILE *out)
{
    fputs("usage: idmatd import [--data-dir DIR] [--database URL] [--blobs URL]\n"
          "                     [--blob-cache SIZE] --project P [--mode replace|merge] FILE\n\n"
          "Imports the data-set archive FILE (zip, tar or tar.gz: one index JSON and\n"
          "<Name>.tex/<map>_<res>.<ext> files, or an OpenConfiguration JSON with its maps)\n"
          "into project P, all or nothing, as PUT /v1/projects/P/dataset does; P is created\n"
          "when it does not exist. Prints the report (or the problem) as JSON. --mode replace\n"
          "(default) makes the project exactly the data set; merge keeps what the archive\n"
          "does not name.\n" SRV_STORE_USAGE,
          out);
}

int
srv_cmd_import(int argc, char **argv)
{
    struct args a;
    int status = parse("idmatd import", argc, argv, &a, import_usage);
    if (status >= 0)
        return status;
    bool merge = a.mode != NULL && strcmp(a.mode, "merge") == 0;
    if (a.mode != NULL && !merge && strcmp(a.mode, "replace") != 0) {
        fprintf(stderr, "idmatd import: --mode is replace or merge\n");
        return 2;
    }
    int fd = open(a.file, O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        fprintf(stderr, "idmatd import: cannot open %s: %s\n", a.file, strerror(errno));
        return 2;
    }
    struct db *db = NULL;
    status = srv_open_existing("idmatd import", &a.store, &db);
    if (status != 0) {
        close(fd);
        return status;
    }
    struct db_project p;
    enum db_result r = db_project_lookup(db, a.project, &p);
    if (r == DB_NOT_FOUND) {
        r = db_project_create(db, a.project, "", false, &p);
        if (r == DB_OK)
            fprintf(stderr, "idmatd import: created project %s\n", p.name);
    }
    if (r != DB_OK) {
        fprintf(stderr, "idmatd import: project %s: %s\n", a.project, db_result_name(r));
        close(fd);
        db_close(&db);
        return r == DB_CONFLICT ? 2 : 1;
    }
    db_project_cleanup(&p);
    struct api_ctx ctx;
    ctx_init(&ctx, db);
    struct api_dataset_options opt = {.merge = merge, .threads = 2, .archive_name = a.file};
    ds_limits_default(&opt.limits);
    struct api_dataset_progress prog = {0};
    struct progress_line line;
    progress_start(&line, "idmatd import:", &prog.processed, &prog.total);
    struct api_dataset_result res;
    api_dataset_import(&ctx, a.project, fd, &opt, &prog, &res);
    progress_stop(&line);
    close(fd);
    if (res.status == 200) {
        print_json(res.report);
    } else {
        cJSON *doc = cJSON_CreateObject();
        cJSON_AddNumberToObject(doc, "status", res.status);
        cJSON_AddStringToObject(doc, "detail", res.detail);
        if (res.rule != NULL)
            cJSON_AddStringToObject(doc, "rule", res.rule);
        if (res.errors != NULL)
            cJSON_AddItemReferenceToObject(doc, "errors", res.errors);
        if (res.warnings != NULL)
            cJSON_AddItemReferenceToObject(doc, "warnings", res.warnings);
        print_json(doc);
        cJSON_Delete(doc);
        fprintf(stderr, "idmatd import: %s\n", res.detail);
    }
    status = res.status == 200 ? 0 : 1;
    api_dataset_result_cleanup(&res);
    db_close(&db);
    return status;
}

/* ---- export ------------------------------------------------------------------------------- */

static void
export_usage(FILE *out)
{
    fputs("usage: idmatd export [--data-dir DIR] [--database URL] [--blobs URL]\n"
          "                     [--blob-cache SIZE] --project P [--res low,std,high]\n"
          "                     [--format jpg|png|webp] FILE\n\n"
          "Writes project P as a data-set zip (index.json and <Texture>.tex/ folders of the\n"
          "stored images) to FILE (- for stdout), as GET /v1/projects/P/dataset does: the same\n"
          "bytes. --res and --format choose the images: every chosen resolution of every map\n"
          "(in the chosen format), made as the server makes derivatives where it was not\n"
          "uploaded so (and kept in the derivative cache), with the encoder settings of\n"
          "IDMATD_* as `idmatd serve` reads them.\n" SRV_STORE_USAGE,
          out);
}

static const char *
env_lookup(const char *name)
{
    return getenv(name);
}

static bool
file_write(void *arg, const void *data, size_t len)
{
    return fwrite(data, 1, len, arg) == len;
}

int
srv_cmd_export(int argc, char **argv)
{
    struct args a;
    int status = parse("idmatd export", argc, argv, &a, export_usage);
    if (status >= 0)
        return status;
    struct api_dataset_filter f;
    const char *param = NULL;
    char why[200];
    if (!api_dataset_filter_parse(a.res, a.format, &f, &param, why, sizeof why)) {
        fprintf(stderr, "idmatd export: --%s: %s\n", param, why);
        return 2;
    }
    /* the derivative settings and limits the server would use, so that the bytes are its */
    struct srv_config cfg;
    char err[512];
    if (srv_config_parse(&cfg, 0, NULL, env_lookup, err, sizeof err) != SRV_CONFIG_OK) {
        fprintf(stderr, "idmatd export: %s\n", err);
        return 2;
    }
    struct db *db = NULL;
    status = srv_open_existing("idmatd export", &a.store, &db);
    if (status != 0)
        return status;
    struct db_project p;
    enum db_result r = db_project_lookup(db, a.project, &p);
    if (r != DB_OK) {
        fprintf(stderr, "idmatd export: project %s: %s\n", a.project,
                r == DB_NOT_FOUND ? "no such project" : db_result_name(r));
        db_close(&db);
        return r == DB_NOT_FOUND ? 2 : 1;
    }
    struct api_ctx ctx;
    ctx_init(&ctx, db);
    ctx.max_image_pixels = (uint64_t)cfg.max_image_pixels;
    ctx.max_image_edge = (uint32_t)cfg.max_image_edge;
    ctx.jpeg_quality = (int)cfg.jpeg_quality;
    ctx.webp_quality = (int)cfg.webp_quality;
    ctx.png_level = (int)cfg.png_level;
    ctx.webp_method = (int)cfg.webp_method;
    struct img_limits limits = {.max_pixels = (uint64_t)cfg.max_image_pixels,
                                .max_edge = (uint32_t)cfg.max_image_edge};
    if (f.res != 0 || f.format != 0)
        ctx.derive =
            api_derive_pool_new(db, (unsigned)cfg.derive_workers, (unsigned)cfg.derive_queue,
                                (uint64_t)cfg.derive_cache_bytes, &limits, NULL, 0);
    bool to_stdout = strcmp(a.file, "-") == 0;
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s.partial", a.file);
    FILE *out = NULL;
    if ((f.res == 0 && f.format == 0) || ctx.derive != NULL)
        out = to_stdout ? stdout : fopen(tmp, "wb");
    if (out == NULL) {
        fprintf(stderr, "idmatd export: %s\n",
                ctx.derive == NULL && (f.res || f.format) ? "cannot start the derivative workers"
                                                          : strerror(errno));
        api_derive_pool_free(&ctx.derive);
        db_project_cleanup(&p);
        db_close(&db);
        return 1;
    }
    atomic_size_t done = 0, total = 0; /* total: not known before the end */
    struct progress_line line;
    progress_start(&line, "idmatd export:", &done, &total);
    bool ok = api_export_write(&ctx, p.id, p.name, &f, file_write, out, &done);
    progress_stop(&line);
    if (!to_stdout) {
        ok = fflush(out) == 0 && fsync(fileno(out)) == 0 && ok;
        ok = fclose(out) == 0 && ok;
        if (ok && rename(tmp, a.file) != 0)
            ok = false;
        if (!ok)
            unlink(tmp);
    } else {
        ok = fflush(out) == 0 && ok;
    }
    if (!ok)
        fprintf(stderr, "idmatd export: the zip could not be written completely\n");
    api_derive_pool_free(&ctx.derive);
    db_project_cleanup(&p);
    db_close(&db);
    return ok ? 0 : 1;
}
