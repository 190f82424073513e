/*
 * What clients render, over REST ("What clients render", points 1-3): GET .../materials/{m}/
 * resolved with hand-computed values (defaults, the metamaterial merge R-META-1, the mapping of
 * every map by rule: R-MAP-4, R-META-2, R-META-3, generated from Size and from PatchSize with
 * ?patch=, DoNotRescale R-META-4, Overlay R-META-5), the versioned image URLs at ?res= and
 * ?format=, the profile (R-PROF) on GET, PUT answers and listings, ?profile=phong, the
 * true-scale warning (R-PROF-1), ETags and 304, query errors (hostile patch values); and
 * .../gltf: the asset written to a file with its images fetched over HTTP and checked by the
 * Khronos glTF-Validator, the packed metallic-roughness derivative's pixels, ?embed=glb.
 * Images are made at run time by the imaging tests' generator.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cmocka.h>

#include "fixtures.h"
#include "gen.h"
#include "harness.h"
#include "img_decode.h"

#define P "/v1/projects/R"

static struct th_server server;

/* A w x h PNG of one colour (ch 1, 3 or 4 channels). */
static void
flat_png(uint32_t w, uint32_t h, unsigned ch, const unsigned char rgba[4], struct gen_buf *out)
{
    struct img_pixels px = {.width = w, .height = h, .channels = ch};
    px.data = malloc((size_t)w * h * ch);
    assert_non_null(px.data);
    for (size_t i = 0; i < (size_t)w * h; i++)
        memcpy(px.data + i * ch, rgba, ch);
    struct gen_png opts = {0};
    gen_png(&px, &opts, out);
    img_pixels_cleanup(&px);
}

static void
upload_flat(const char *texture, const char *file, unsigned ch, unsigned char r, unsigned char g,
            unsigned char b, unsigned char a)
{
    const unsigned char rgba[4] = {r, g, b, a};
    struct gen_buf buf = {0};
    flat_png(16, 16, ch, rgba, &buf);
    char *path = tf_printf(P "/textures/%s/images/%s", texture, file);
    struct th_response res;
    assert_int_equal(th_request(&server, "PUT", path, NULL, (const char *)buf.data, buf.len, &res),
                     0);
    if (res.status != 201 && res.status != 200)
        fail_msg("PUT %s: %ld %s", path, res.status, res.body);
    th_response_free(&res);
    free(path);
    gen_buf_free(&buf);
}

static void
put(const char *kind, const char *name, const char *json)
{
    char *path = tf_printf(P "/%s/%s", kind, name);
    struct th_response r;
    assert_int_equal(th_json_request(&server, "PUT", path, json, &r), 0);
    if (r.status != 201 && r.status != 200)
        fail_msg("PUT %s: %ld %s", path, r.status, r.body);
    th_response_free(&r);
    free(path);
}

static int
start(void **state)
{
    th_group_start(state, &server, NULL);
    tf_project(&server, "R");
    /* TexA: its own mapping; TexB: a patch size of 0.5 x 0.25 m; TexC: neither */
    put("mappings", "MapMat", "{\"ScaleS\":2}");
    put("mappings", "MapDelta", "{\"ScaleS\":3,\"Rotation\":90}");
    put("mappings", "MapSheen", "{\"ScaleT\":4}");
    put("textures", "TexA", "{\"Mapping\":{\"TranslationS\":0.25}}");
    put("textures", "TexB", "{\"PatchSize\":{\"Width\":0.5,\"Height\":0.25}}");
    put("textures", "TexC", "{}");
    upload_flat("TexA", "diffuse_std.png", 3, 51, 102, 153, 255);
    upload_flat("TexB", "diffuse_std.png", 3, 200, 100, 50, 255);
    upload_flat("TexB", "normals_std.png", 3, 128, 128, 255, 255);
    upload_flat("TexB", "diffuse_delta_std.png", 3, 128, 128, 128, 255);
    upload_flat("TexB", "sheen_std.png", 4, 40, 60, 80, 128);
    upload_flat("TexB", "roughness_std.png", 1, 64, 64, 64, 255);
    upload_flat("TexB", "metalness_std.png", 1, 192, 192, 192, 255);
    upload_flat("TexC", "diffuse_std.png", 3, 10, 20, 30, 255);
    upload_flat("TexC", "alpha_std.png", 1, 100, 100, 100, 255);
    return 0;
}

/* GET path, wanting 200, as JSON; the ETag into etag (64 bytes) when not NULL. */
static cJSON *
get_json(const char *path, char *etag)
{
    return tf_get_json(&server, path, etag);
}

static const cJSON *
at(const cJSON *doc, const char *pointer_path)
{
    /* "a/b/c": members by name */
    char buf[200];
    snprintf(buf, sizeof buf, "%s", pointer_path);
    const cJSON *o = doc;
    for (char *s = strtok(buf, "/"); s != NULL; s = strtok(NULL, "/")) {
        const cJSON *next = cJSON_GetObjectItemCaseSensitive(o, s);
        if (next == NULL) {
            char *text = cJSON_PrintUnformatted(doc);
            fail_msg("no %s in %s", pointer_path, text);
        }
        o = next;
    }
    return o;
}

static double
num(const cJSON *doc, const char *path)
{
    const cJSON *v = at(doc, path);
    if (!cJSON_IsNumber(v))
        fail_msg("%s is not a number", path);
    return v->valuedouble;
}

static const char *
str(const cJSON *doc, const char *path)
{
    const cJSON *v = at(doc, path);
    if (!cJSON_IsString(v))
        fail_msg("%s is not a string", path);
    return v->valuestring;
}

#define assert_near(a, b) assert_true(fabs((a) - (b)) < 1e-9)

/* The mapping of map entry e equals (ts, tt, rot, ss, st). */
static void
assert_mapping(const cJSON *e, double ts, double tt, double rot, double ss, double st)
{
    assert_near(num(e, "Mapping/TranslationS"), ts);
    assert_near(num(e, "Mapping/TranslationT"), tt);
    assert_near(num(e, "Mapping/Rotation"), rot);
    assert_near(num(e, "Mapping/ScaleS"), ss);
    assert_near(num(e, "Mapping/ScaleT"), st);
}

static int
warnings_with(const cJSON *answer, const char *rule, const char *pointer)
{
    int n = 0;
    const cJSON *w;
    cJSON_ArrayForEach(w, tf_member(answer, "warnings"))
    {
        if (strcmp(tf_str(w, "rule"), rule) == 0 && strcmp(tf_str(w, "pointer"), pointer) == 0)
            n++;
    }
    return n;
}

/* Defaults of absent parameters, and the metamaterial merged with the material winning. */
static void
test_defaults_and_merge(void **state)
{
    put("materials", "Plain", "{\"Diffuse\":{\"Red\":0.2,\"Green\":0.4,\"Blue\":0.6}}");
    cJSON *a = get_json(P "/materials/Plain/resolved", NULL);
    const cJSON *m = at(a, "resolved");
    assert_string_equal(str(a, "name"), "Plain");
    assert_near(num(m, "Alpha"), 1.0);
    assert_near(num(m, "Shininess"), 1.0);
    assert_near(num(m, "Emission/Red") + num(m, "Emission/Green") + num(m, "Emission/Blue"), 0);
    assert_near(num(m, "Specular/Red") + num(m, "Specular/Green") + num(m, "Specular/Blue"), 0);
    /* 0.3 * 0.2 + 0.59 * 0.4 + 0.11 * 0.6 = 0.06 + 0.236 + 0.066 */
    assert_near(num(m, "Ambient"), 0.362);
    assert_true(cJSON_IsFalse(at(m, "Overlay")));
    assert_true(cJSON_IsFalse(at(m, "DoNotRescale")));
    assert_string_equal(str(m, "Profile"), "phong");
    char *defaults = cJSON_PrintUnformatted(at(m, "Defaults"));
    assert_string_equal(defaults, "[\"Ambient\",\"Specular\",\"Shininess\",\"Emission\",\"Alpha\","
                                  "\"Overlay\",\"DoNotRescale\"]");
    free(defaults);
    assert_string_equal(str(a, "links/material"), P "/materials/Plain");
    cJSON_Delete(a);

    put("metamaterials", "Lacquer",
        "{\"Shininess\":20,\"Specular\":{\"Red\":0.1,\"Green\":0.2,\"Blue\":0.3},\"Alpha\":0.5,"
        "\"Overlay\":true,\"Taxonomy\":{\"mat\":\"oak\",\"coa\":\"pu\"}}");
    put("materials", "Lacquered",
        "{\"Metamaterial\":\"Lacquer\",\"Shininess\":30,\"Diffuse\":{\"Red\":1,\"Green\":1,"
        "\"Blue\":1}}");
    a = get_json(P "/materials/Lacquered/resolved", NULL);
    m = at(a, "resolved");
    assert_near(num(m, "Shininess"), 30); /* R-META-1: the material's own wins */
    assert_near(num(m, "Specular/Green"), 0.2);
    assert_near(num(m, "Alpha"), 0.5);
    assert_true(cJSON_IsTrue(at(m, "Overlay"))); /* R-META-5: passed through */
    /* R-TAX-1: wood's rou, bri, con take their defaults */
    assert_string_equal(str(m, "Taxonomy/mat"), "oak");
    assert_string_equal(str(m, "Taxonomy/coa"), "pu");
    assert_near(num(m, "Taxonomy/rou"), 0.5);
    assert_near(num(m, "Taxonomy/bri"), 0.5);
    assert_near(num(m, "Taxonomy/con"), 0.5);
    cJSON_Delete(a);
}

/* The mapping of every map, by rule, and the versioned URLs of its images. */
static void
test_mapping_per_rule(void **state)
{
    put("metamaterials", "Roles", "{\"DeltaMapping\":\"MapDelta\",\"SheenMapping\":\"MapSheen\"}");
    put("materials", "Mapped",
        "{\"Metamaterial\":\"Roles\",\"Mapping\":\"MapMat\",\"DiffuseMap\":\"TexA\","
        "\"NormalMap\":\"TexB\",\"DiffuseDeltaMap\":\"TexB\",\"SheenMap\":\"TexB\"}");
    cJSON *a = get_json(P "/materials/Mapped/resolved", NULL);
    const cJSON *m = at(a, "resolved");
    /* R-MAP-4: the texture's own mapping wins over the material's */
    assert_string_equal(str(m, "DiffuseMap/MappingSource"), "texture");
    assert_mapping(at(m, "DiffuseMap"), 0.25, 0, 0, 1, 1);
    /* a texture without one uses the material's */
    assert_string_equal(str(m, "NormalMap/MappingSource"), "material");
    assert_string_equal(str(m, "NormalMap/MappingName"), "MapMat");
    assert_mapping(at(m, "NormalMap"), 0, 0, 0, 2, 1);
    /* R-META-2: DeltaMapping, not chained with the material's (ScaleS 3, not 6) */
    assert_string_equal(str(m, "DiffuseDeltaMap/MappingSource"), "DeltaMapping");
    assert_mapping(at(m, "DiffuseDeltaMap"), 0, 0, 90, 3, 1);
    /* R-META-3: SheenMapping */
    assert_string_equal(str(m, "SheenMap/MappingSource"), "SheenMapping");
    assert_mapping(at(m, "SheenMap"), 0, 0, 0, 1, 4);
    assert_string_equal(str(m, "Profile"), "pbr");
    /* the URL of the std upload is the upload itself, by its sha256 */
    const char *url = str(m, "DiffuseMap/Url");
    assert_non_null(strstr(url, P "/textures/TexA/images/diffuse_std.png?v="));
    assert_int_equal(strlen(strstr(url, "?v=") + 3), 64);
    struct th_response r;
    assert_int_equal(th_request(&server, "GET", url, NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    char cc[128];
    assert_string_equal(th_header(&r, "Cache-Control", cc, sizeof cc),
                        "public, max-age=31536000, immutable");
    th_response_free(&r);
    cJSON_Delete(a);

    /* R-META-3: without a SheenMapping the DeltaMapping */
    put("metamaterials", "DeltaOnly", "{\"DeltaMapping\":\"MapDelta\"}");
    put("materials", "SheenDelta", "{\"Metamaterial\":\"DeltaOnly\",\"SheenMap\":\"TexB\"}");
    a = get_json(P "/materials/SheenDelta/resolved", NULL);
    assert_string_equal(str(a, "resolved/SheenMap/MappingSource"), "DeltaMapping");
    assert_mapping(at(a, "resolved/SheenMap"), 0, 0, 90, 3, 1);
    cJSON_Delete(a);

    /* ?res=low&format=webp: the derivative's versioned URL, served immutable as WebP */
    a = get_json(P "/materials/Mapped/resolved?res=low&format=webp", NULL);
    url = str(a, "resolved/NormalMap/Url");
    assert_non_null(strstr(url, P "/textures/TexB/images/normals_low.webp?v=d"));
    assert_int_equal(th_request(&server, "GET", url, NULL, NULL, 0, &r), 0);
    assert_int_equal(r.status, 200);
    char ct[64];
    assert_string_equal(th_header(&r, "Content-Type", ct, sizeof ct), "image/webp");
    assert_string_equal(th_header(&r, "Cache-Control", cc, sizeof cc),
                        "public, max-age=31536000, immutable");
    th_response_free(&r);
    cJSON_Delete(a);
}

/* ?patch=W,H: mappings generated from Size, else PatchSize (R-SIZE-1, R-TEX-7, R-MAP-3), not
 * with DoNotRescale (R-META-4); the true-scale warning of Phong materials (R-PROF-1). */
static void
test_generated_mappings(void **state)
{
    put("materials", "Sized", "{\"DiffuseMap\":\"TexB\",\"Size\":{\"Width\":1.0,\"Height\":0.5}}");
    cJSON *a = get_json(P "/materials/Sized/resolved?patch=0.5,0.25", NULL);
    /* ScaleS = 1.0 / 0.5, ScaleT = 0.5 / 0.25 */
    assert_string_equal(str(a, "resolved/DiffuseMap/MappingSource"), "generated");
    assert_string_equal(str(a, "resolved/DiffuseMap/GeneratedFrom"), "Size");
    assert_mapping(at(a, "resolved/DiffuseMap"), 0, 0, 0, 2, 2);
    cJSON_Delete(a);

    put("materials", "Patched", "{\"DiffuseMap\":\"TexB\"}");
    a = get_json(P "/materials/Patched/resolved?patch=0.25,1", NULL);
    /* TexB's PatchSize 0.5 x 0.25: ScaleS = 0.5 / 0.25, ScaleT = 0.25 / 1 */
    assert_string_equal(str(a, "resolved/DiffuseMap/GeneratedFrom"), "PatchSize");
    assert_mapping(at(a, "resolved/DiffuseMap"), 0, 0, 0, 2, 0.25);
    assert_int_equal(warnings_with(a, "R-PROF-1", "/DiffuseMap"), 0); /* PatchSize scales it */
    cJSON_Delete(a);
    a = get_json(P "/materials/Patched/resolved", NULL); /* no patch: the identity */
    assert_string_equal(str(a, "resolved/DiffuseMap/MappingSource"), "default");
    assert_mapping(at(a, "resolved/DiffuseMap"), 0, 0, 0, 1, 1);
    cJSON_Delete(a);

    put("metamaterials", "Unscaled", "{\"DoNotRescale\":true}");
    put("materials", "Fixed",
        "{\"Metamaterial\":\"Unscaled\",\"DiffuseMap\":\"TexB\",\"Size\":{\"Width\":1,"
        "\"Height\":1}}");
    a = get_json(P "/materials/Fixed/resolved?patch=0.5,0.25", NULL);
    assert_true(cJSON_IsTrue(at(a, "resolved/DoNotRescale")));
    assert_string_equal(str(a, "resolved/DiffuseMap/MappingSource"), "default");
    assert_mapping(at(a, "resolved/DiffuseMap"), 0, 0, 0, 1, 1);
    cJSON_Delete(a);

    /* a Phong material with a DiffuseMap and no way to true scale is warned about */
    put("materials", "Unscalable", "{\"DiffuseMap\":\"TexC\"}");
    a = get_json(P "/materials/Unscalable/resolved", NULL);
    assert_string_equal(str(a, "resolved/Profile"), "phong");
    assert_int_equal(warnings_with(a, "R-PROF-1", "/DiffuseMap"), 1);
    cJSON_Delete(a);
    put("materials", "Scalable", "{\"DiffuseMap\":\"TexC\",\"Size\":{\"Width\":1,\"Height\":1}}");
    a = get_json(P "/materials/Scalable/resolved", NULL);
    assert_int_equal(warnings_with(a, "R-PROF-1", "/DiffuseMap"), 0);
    cJSON_Delete(a);
}

/* The profile on every material envelope and listing item; ?profile=phong. */
static void
test_profile(void **state)
{
    put("materials", "PhongOne", "{\"DiffuseMap\":\"TexC\"}");
    put("metamaterials", "Bumpy", "{\"NormalMap\":\"TexB\"}");
    put("materials", "PbrByMeta", "{\"Metamaterial\":\"Bumpy\",\"DiffuseMap\":\"TexC\"}");
    put("materials", "PbrOwn", "{\"DiffuseMap\":\"TexB\",\"RoughnessMap\":\"TexB\"}");
    cJSON *e = get_json(P "/materials/PhongOne", NULL);
    assert_string_equal(str(e, "profile"), "phong");
    cJSON_Delete(e);
    e = get_json(P "/materials/PbrByMeta", NULL);
    assert_string_equal(str(e, "profile"), "pbr"); /* its metamaterial's NormalMap */
    cJSON_Delete(e);
    /* a PUT answer carries it too */
    struct th_response r;
    assert_int_equal(th_json_request(&server, "PUT", P "/materials/PbrOwn",
                                     "{\"DiffuseMap\":\"TexB\",\"MetalnessMap\":\"TexB\"}", &r),
                     0);
    assert_int_equal(r.status, 200);
    e = th_json(&r);
    assert_string_equal(str(e, "profile"), "pbr");
    cJSON_Delete(e);
    th_response_free(&r);

    /* listing items, across pages (the metamaterial read once per page and name) */
    const char *want[][2] = {{"PbrByMeta", "pbr"}, {"PbrOwn", "pbr"}, {"PhongOne", "phong"}};
    cJSON *page = get_json(P "/materials?q=P&limit=2", NULL);
    int seen = 0;
    for (int round = 0; round < 20; round++) {
        const cJSON *item;
        cJSON_ArrayForEach(item, tf_member(page, "items"))
        {
            for (size_t i = 0; i < 3; i++)
                if (strcmp(str(item, "name"), want[i][0]) == 0) {
                    assert_string_equal(str(item, "profile"), want[i][1]);
                    seen++;
                }
        }
        const cJSON *next = tf_member(page, "next");
        if (!cJSON_IsString(next))
            break;
        char *path = strdup(next->valuestring);
        cJSON_Delete(page);
        page = get_json(path, NULL);
        free(path);
    }
    cJSON_Delete(page);
    assert_int_equal(seen, 3);

    /* ?profile=phong: only the scalars and the DiffuseMap; the class stays pbr */
    cJSON *a = get_json(P "/materials/Mapped/resolved?profile=phong", NULL);
    const cJSON *m = at(a, "resolved");
    assert_string_equal(str(m, "Profile"), "pbr");
    assert_non_null(cJSON_GetObjectItemCaseSensitive(m, "DiffuseMap"));
    assert_null(cJSON_GetObjectItemCaseSensitive(m, "NormalMap"));
    assert_null(cJSON_GetObjectItemCaseSensitive(m, "SheenMap"));
    assert_null(cJSON_GetObjectItemCaseSensitive(m, "DiffuseDeltaMap"));
    cJSON_Delete(a);
}

/* The ETag follows what the answer depends on; If-None-Match gives 304. */
static void
test_etag(void **state)
{
    put("metamaterials", "Tint", "{\"Specular\":{\"Red\":0.1,\"Green\":0.1,\"Blue\":0.1}}");
    put("textures", "TexE", "{}");
    upload_flat("TexE", "diffuse_std.png", 3, 10, 10, 10, 255);
    put("materials", "Tagged", "{\"Metamaterial\":\"Tint\",\"DiffuseMap\":\"TexE\"}");
    char e1[64], e2[64], e3[64], hdr[100];
    cJSON_Delete(get_json(P "/materials/Tagged/resolved", e1));
    snprintf(hdr, sizeof hdr, "If-None-Match: %s", e1);
    tf_call(&server, "GET", P "/materials/Tagged/resolved", NULL, hdr, 304, NULL);
    /* the metamaterial changes: so does the answer */
    put("metamaterials", "Tint", "{\"Specular\":{\"Red\":0.2,\"Green\":0.1,\"Blue\":0.1}}");
    cJSON_Delete(get_json(P "/materials/Tagged/resolved", e2));
    assert_string_not_equal(e1, e2);
    tf_call(&server, "GET", P "/materials/Tagged/resolved", NULL, hdr, 200, NULL);
    /* a new image of the texture: a new URL */
    upload_flat("TexE", "diffuse_std.png", 3, 20, 20, 20, 255);
    cJSON_Delete(get_json(P "/materials/Tagged/resolved", e3));
    assert_string_not_equal(e2, e3);
    /* and a different query is a different answer */
    char e4[64];
    cJSON_Delete(get_json(P "/materials/Tagged/resolved?res=low", e4));
    assert_string_not_equal(e3, e4);
}

/* A new temporary directory into dir (size n). */
static void
temp_dir(char *dir, size_t n)
{
    snprintf(dir, n, "/tmp/idmat-gltf-XXXXXX");
    assert_non_null(mkdtemp(dir));
}

/* Removes dir and the files in it. */
static void
remove_dir(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    for (struct dirent *e; (e = readdir(d)) != NULL;) {
        if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
            continue;
        char *path = tf_printf("%s/%s", dir, e->d_name);
        unlink(path);
        free(path);
    }
    closedir(d);
    rmdir(dir);
}

static void
write_file(const char *path, const void *data, size_t len)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(data, 1, len, f), len);
    assert_int_equal(fclose(f), 0);
}

/* Runs the Khronos glTF-Validator (tests/tools/validate-gltf.mjs) on file; returns its exit
 * status (0: no errors) and prints its report. */
static int
validate_gltf(const char *file)
{
    const char *src = getenv("IDMAT_SOURCE_DIR");
    assert_non_null(src);
    char script[512], pkg[512];
    snprintf(script, sizeof script, "%s/tests/tools/validate-gltf.mjs", src);
    snprintf(pkg, sizeof pkg, "%s/tests/tools/node_modules/gltf-validator/package.json", src);
    if (access(pkg, R_OK) != 0)
        fail_msg("%s is missing: run `make tools` (npm ci in tests/tools) first", pkg);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        execlp("node", "node", script, file, (char *)NULL);
        _exit(127);
    }
    int status = 0;
    waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

/* GET url (a versioned image URL of the asset), wanting 200, immutable; the body into *out. */
static void
get_image(const char *url, struct th_response *out)
{
    assert_int_equal(th_request(&server, "GET", url, NULL, NULL, 0, out), 0);
    if (out->status != 200)
        fail_msg("GET %s: %ld %s", url, out->status, out->body);
    char cc[128];
    assert_string_equal(th_header(out, "Cache-Control", cc, sizeof cc),
                        "public, max-age=31536000, immutable");
}

/* The pixels of a PNG or JPEG body. */
static void
decode_body(const struct th_response *r, struct img_pixels *px)
{
    struct gen_buf b = {(unsigned char *)r->body, r->body_len, 0};
    int fd = gen_fd(&b);
    struct img_info info;
    struct img_decode_opts opts = {.scale_denom = 1};
    assert_int_equal(img_decode_fd(fd, NULL, &opts, &info, px), IMG_OK);
    close(fd);
}

/* An image URI of an asset at P "/materials/{name}/gltf", resolved against the asset's URL
 * as RFC 3986 (and every glTF loader) does: the URI must be relative to the asset,
 * "../../textures/...", so that a loader appending it to the asset's folder finds it too. */
static const char *
resolve_uri(const char *uri)
{
    static char resolved[4][1024];
    static int next;
    if (strncmp(uri, "../../", 6) != 0)
        fail_msg("image URI %s is not relative to the asset (../../...)", uri);
    char *out = resolved[next++ % 4];
    snprintf(out, sizeof resolved[0], P "/%s", uri + 6);
    return out;
}

/* The URI of the image a texture info of material 0 names (e.g. "normalTexture"), resolved
 * against the asset's URL. */
static const char *
texture_uri(const cJSON *gltf, const char *where, const char *info)
{
    const cJSON *m = cJSON_GetArrayItem(cJSON_GetObjectItem(gltf, "materials"), 0);
    const cJSON *owner = where ? at(m, where) : m;
    char index[80];
    snprintf(index, sizeof index, "%s/index", info);
    int tex = (int)num(owner, index);
    const cJSON *t = cJSON_GetArrayItem(cJSON_GetObjectItem(gltf, "textures"), tex);
    int img = (int)num(t, "source");
    return resolve_uri(str(cJSON_GetArrayItem(cJSON_GetObjectItem(gltf, "images"), img), "uri"));
}

/* Fetches every image of the asset over HTTP into dir, points the URIs at the files, writes
 * the asset as dir/asset.gltf and validates it. */
static void
validate_with_images(cJSON *gltf, const char *dir)
{
    cJSON *img;
    int i = 0;
    cJSON_ArrayForEach(img, cJSON_GetObjectItem(gltf, "images"))
    {
        const char *uri = resolve_uri(str(img, "uri")); /* a path on this server */
        assert_non_null(strstr(uri, "?v="));
        struct th_response r;
        get_image(uri, &r);
        char ct[64], name[32], *path;
        th_header(&r, "Content-Type", ct, sizeof ct);
        snprintf(name, sizeof name, "image%d.%s", i++,
                 strcmp(ct, "image/png") == 0 ? "png" : "jpg");
        path = tf_printf("%s/%s", dir, name);
        write_file(path, r.body, r.body_len);
        free(path);
        th_response_free(&r);
        cJSON_ReplaceItemInObject(img, "uri", cJSON_CreateString(name));
    }
    char *text = cJSON_PrintUnformatted(gltf), *file = tf_printf("%s/asset.gltf", dir);
    write_file(file, text, strlen(text));
    assert_int_equal(validate_gltf(file), 0);
    free(text);
    free(file);
}

/* The glTF asset of a PBR material: validated, its images at the server's versioned URLs, the
 * packed metallic-roughness derivative's pixels, 304, and the same as one .glb. */
static void
test_gltf(void **state)
{
    put("materials", "Gl",
        "{\"Diffuse\":{\"Red\":0.78,\"Green\":0.39,\"Blue\":0.2},\"DiffuseMap\":\"TexB\","
        "\"NormalMap\":\"TexB\",\"RoughnessMap\":\"TexB\",\"MetalnessMap\":\"TexB\","
        "\"SheenMap\":\"TexB\",\"Mapping\":\"MapMat\"}");
    struct th_response r;
    tf_call(&server, "GET", P "/materials/Gl/gltf", NULL, NULL, 200, &r);
    char ct[64], etag[64], hdr[100];
    assert_string_equal(th_header(&r, "Content-Type", ct, sizeof ct), "model/gltf+json");
    tf_etag(&r, etag, sizeof etag);
    cJSON *gltf = th_json(&r);
    th_response_free(&r);
    assert_string_equal(str(gltf, "asset/version"), "2.0");
    const cJSON *m = cJSON_GetArrayItem(cJSON_GetObjectItem(gltf, "materials"), 0);
    /* the DiffuseMap replaces Diffuse: a white factor, the texture carries the colour */
    const cJSON *bcf = at(m, "pbrMetallicRoughness/baseColorFactor");
    for (int c = 0; c < 4; c++)
        assert_near(cJSON_GetArrayItem(bcf, c)->valuedouble, 1.0);
    assert_non_null(strstr(texture_uri(gltf, "pbrMetallicRoughness", "baseColorTexture"),
                           P "/textures/TexB/images/diffuse_std.png?v="));
    assert_non_null(strstr(texture_uri(gltf, NULL, "normalTexture"),
                           P "/textures/TexB/images/normals_std.png?v="));
    assert_non_null(strstr(texture_uri(gltf, "extensions/KHR_materials_sheen", "sheenColorTexture"),
                           P "/textures/TexB/images/sheen_std.png?v="));
    /* the material's mapping MapMat (ScaleS 2) as KHR_texture_transform */
    const cJSON *scale = at(m, "normalTexture/extensions/KHR_texture_transform/scale");
    assert_near(cJSON_GetArrayItem(scale, 0)->valuedouble, 0.5);
    assert_near(cJSON_GetArrayItem(scale, 1)->valuedouble, 1.0);

    /* the packed derivative: roughness (64) in G, metalness (192) in B, R white */
    const char *mr = texture_uri(gltf, "pbrMetallicRoughness", "metallicRoughnessTexture");
    assert_non_null(strstr(mr, P "/materials/Gl/images/metallic_roughness_std.png?v=d"));
    get_image(mr, &r);
    assert_string_equal(th_header(&r, "Content-Type", ct, sizeof ct), "image/png");
    struct img_pixels px;
    decode_body(&r, &px);
    th_response_free(&r);
    assert_int_equal(px.channels, 3);
    assert_int_equal(px.width, 16);
    const size_t points[] = {0, 7 * 16 + 9, 16 * 16 - 1};
    for (size_t i = 0; i < 3; i++) {
        assert_int_equal(px.data[points[i] * 3 + 0], 255);
        assert_int_equal(px.data[points[i] * 3 + 1], 64);
        assert_int_equal(px.data[points[i] * 3 + 2], 192);
    }
    img_pixels_cleanup(&px);

    char dir[64];
    temp_dir(dir, sizeof dir);
    validate_with_images(gltf, dir);
    cJSON_Delete(gltf);

    /* 304 on If-None-Match */
    snprintf(hdr, sizeof hdr, "If-None-Match: %s", etag);
    tf_call(&server, "GET", P "/materials/Gl/gltf", NULL, hdr, 304, NULL);

    /* ?embed=glb: one binary file, images inside (made above, so ready) */
    tf_call(&server, "GET", P "/materials/Gl/gltf?embed=glb", NULL, NULL, 200, &r);
    assert_string_equal(th_header(&r, "Content-Type", ct, sizeof ct), "model/gltf-binary");
    assert_true(r.body_len > 12);
    assert_memory_equal(r.body, "glTF", 4);
    char *glb = tf_printf("%s/asset.glb", dir);
    write_file(glb, r.body, r.body_len);
    th_response_free(&r);
    assert_int_equal(validate_gltf(glb), 0);
    free(glb);
    remove_dir(dir);
}

/* An AlphaMap seam material: MASK on the server-made diffuse_alpha; the .glb answers 503 until
 * a derivative it needs is made, and the image's own GET (which waits for it) makes it. */
static void
test_gltf_alpha_and_glb_pending(void **state)
{
    put("materials", "Seam",
        "{\"DiffuseMap\":\"TexC\",\"AlphaMap\":\"TexC\",\"Overlay\":true,"
        "\"Size\":{\"Width\":1,\"Height\":1}}");
    /* never made before: the .glb cannot be answered yet */
    struct th_response r;
    tf_call(&server, "GET", P "/materials/Seam/gltf?embed=glb", NULL, NULL, 503, &r);
    char ra[16];
    assert_non_null(th_header(&r, "Retry-After", ra, sizeof ra));
    th_response_free(&r);

    cJSON *gltf = get_json(P "/materials/Seam/gltf", NULL);
    const cJSON *m = cJSON_GetArrayItem(cJSON_GetObjectItem(gltf, "materials"), 0);
    assert_string_equal(str(m, "alphaMode"), "MASK");
    const char *da = texture_uri(gltf, "pbrMetallicRoughness", "baseColorTexture");
    assert_non_null(strstr(da, P "/materials/Seam/images/diffuse_alpha_std.png?v=d"));
    get_image(da, &r); /* waits for the derivative */
    struct img_pixels px;
    decode_body(&r, &px);
    th_response_free(&r);
    assert_int_equal(px.channels, 4);
    /* TexC's diffuse (10, 20, 30) with its alpha map (100) in A */
    const unsigned char want[4] = {10, 20, 30, 100};
    assert_memory_equal(px.data + (5 * 16 + 5) * 4, want, 4);
    img_pixels_cleanup(&px);
    char dir[64];
    temp_dir(dir, sizeof dir);
    validate_with_images(gltf, dir);
    cJSON_Delete(gltf);
    tf_call(&server, "GET", P "/materials/Seam/gltf?embed=glb", NULL, NULL, 200, &r);
    char *glb = tf_printf("%s/asset.glb", dir);
    write_file(glb, r.body, r.body_len);
    th_response_free(&r);
    assert_int_equal(validate_gltf(glb), 0);
    free(glb);
    remove_dir(dir);

    /* a stale version of a packed image is 404, a bad name too */
    tf_call(&server, "GET", P "/materials/Seam/images/diffuse_alpha_std.png?v=dstale", NULL, NULL,
            404, NULL);
    tf_call(&server, "GET", P "/materials/Seam/images/roughness_std.png", NULL, NULL, 404, NULL);
    tf_call(&server, "GET", P "/materials/Plain/images/metallic_roughness_std.png", NULL, NULL, 404,
            NULL);
}

/* Bad query values: 400 R-API-QUERY naming the parameter; hostile patch values. */
static void
test_query_errors(void **state)
{
    static const struct {
        const char *query, *param;
    } cases[] = {
        {"res=medium", "res"},          {"format=gif", "format"},
        {"profile=gouraud", "profile"}, {"patch=1", "patch"},
        {"patch=0,1", "patch"},         {"patch=-1,1", "patch"},
        {"patch=1,-0.5", "patch"},      {"patch=nan,1", "patch"},
        {"patch=1,inf", "patch"},       {"patch=1e308,1", "patch"},
        {"patch=1e7,1", "patch"},       {"patch=1,1,1", "patch"},
        {"patch=0x10,1", "patch"},      {"patch=,", "patch"},
        {"patch=1.5.5,1", "patch"},     {"patch=99999999999999999999999999999999999,1", "patch"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char *path = tf_printf(P "/materials/Plain/resolved?%s", cases[i].query);
        struct th_response r;
        assert_int_equal(th_request(&server, "GET", path, NULL, NULL, 0, &r), 0);
        th_assert_problem(&r, 400, "R-API-QUERY", "query", cases[i].param);
        th_response_free(&r);
        free(path);
    }
    struct th_response r;
    /* glTF takes no WebP and no other embedding */
    assert_int_equal(
        th_request(&server, "GET", P "/materials/Plain/gltf?format=webp", NULL, NULL, 0, &r), 0);
    th_assert_problem(&r, 400, "R-API-QUERY", "query", "format");
    th_response_free(&r);
    assert_int_equal(
        th_request(&server, "GET", P "/materials/Plain/gltf?embed=zip", NULL, NULL, 0, &r), 0);
    th_assert_problem(&r, 400, "R-API-QUERY", "query", "embed");
    th_response_free(&r);
    /* a material that does not exist, and a texture's name */
    tf_call(&server, "GET", P "/materials/Nothing/resolved", NULL, NULL, 404, NULL);
    tf_call(&server, "GET", P "/materials/TexA/resolved", NULL, NULL, 404, NULL);
    /* many query arguments: refused before the handler (414) */
    struct {
        char *p;
        size_t len;
    } q = {malloc(8192), 0};
    q.len = (size_t)snprintf(q.p, 8192, P "/materials/Plain/resolved?");
    for (int i = 0; i < 100; i++)
        q.len += (size_t)snprintf(q.p + q.len, 8192 - q.len, "patch=%d,1&", i + 1);
    assert_int_equal(th_request(&server, "GET", q.p, NULL, NULL, 0, &r), 0);
    th_assert_problem(&r, 414, "R-API-URI-LENGTH", NULL, NULL);
    th_response_free(&r);
    free(q.p);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_and_merge),
        cmocka_unit_test(test_mapping_per_rule),
        cmocka_unit_test(test_generated_mappings),
        cmocka_unit_test(test_profile),
        cmocka_unit_test(test_etag),
        cmocka_unit_test(test_gltf),
        cmocka_unit_test(test_gltf_alpha_and_glb_pending),
        cmocka_unit_test(test_query_errors),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
