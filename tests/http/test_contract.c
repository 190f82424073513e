/*
 * A session of every route and every error kind, for the contract check: each route is
 * asked with HEAD and OPTIONS, a method it does not allow, a token in the query, a bad token,
 * anonymously, with a body where it takes none, a body too large and one of the wrong media
 * type, and malformed JSON. The harness records every exchange (IDMAT_CONTRACT_LOG) and
 * contract_responses validates them against openapi.yaml; the assertions here are only those
 * the contract alone cannot make (an OPTIONS is 204, a token in the query 400, ...).
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>

#include "harness.h"

static struct th_server server;

/* A JSON body limit small enough that 413 is cheap to provoke. */
static const char *const server_args[] = {"--max-json-bytes", "4096", NULL};

static int
start(void **state)
{
    return th_group_start(state, &server, server_args);
}

struct route {
    const char *path;
    const char *methods; /* the methods of its operations, as the route table has them */
    bool json_body;      /* PUT/PATCH/POST take JSON */
};

/* One concrete path per route of api/routes.c; the setup below makes them exist. */
static const struct route routes[] = {
    {"/healthz", "GET", false},
    {"/openapi.yaml", "GET", false},
    {"/material-index.schema.json", "GET", false},
    {"/v1", "GET", false},
    {"/", "GET", false},
    {"/catalog/app.css", "GET", false},
    {"/metrics", "GET", false},
    {"/v1/projects", "GET POST", true},
    {"/v1/projects/C", "GET PATCH DELETE", true},
    {"/v1/projects/C/index", "GET PUT", true},
    {"/v1/tokens", "GET POST", true},
    {"/v1/tokens/1", "GET DELETE", false},
    {"/v1/projects/C/materials", "GET", false},
    {"/v1/projects/C/materials/Oak", "GET PUT PATCH DELETE", true},
    {"/v1/projects/C/metamaterials", "GET", false},
    {"/v1/projects/C/metamaterials/Wood", "GET PUT PATCH DELETE", true},
    {"/v1/projects/C/mappings", "GET", false},
    {"/v1/projects/C/mappings/Plank", "GET PUT PATCH DELETE", true},
    {"/v1/projects/C/textures", "GET", false},
    {"/v1/projects/C/textures/Grain", "GET PUT PATCH DELETE", true},
    {"/v1/projects/C/textures/Grain/images", "GET", false},
    {"/v1/projects/C/textures/Grain/images/diffuse_std.png", "GET PUT DELETE", false},
};
#define N_ROUTES (sizeof routes / sizeof routes[0])

static long
ask(const char *token, const char *method, const char *path, const char *const *headers,
    const char *body)
{
    struct th_response r;
    if (th_request_as(&server, token, method, path, headers, body, body ? strlen(body) : 0, &r) !=
        0)
        fail_msg("%s %s: no answer", method, path);
    long status = r.status;
    char buf[256];
    if (th_header(&r, "X-Request-Id", buf, sizeof buf) == NULL)
        fail_msg("%s %s: no X-Request-Id", method, path);
    if (status == 405 && th_header(&r, "Allow", buf, sizeof buf) == NULL)
        fail_msg("%s %s: 405 without Allow", method, path);
    th_response_free(&r);
    return status;
}

static long
ask_json(const char *method, const char *path, const char *json)
{
    const char *hdrs[] = {"Content-Type: application/json", NULL};
    return ask(server.token, method, path, hdrs, json);
}

static void
make_project(void)
{
    assert_int_equal(ask_json("POST", "/v1/projects", "{\"Name\":\"C\"}"), 201);
    assert_int_equal(ask_json("PUT", "/v1/projects/C/mappings/Plank", "{\"ScaleS\":2}"), 201);
    assert_int_equal(ask_json("PUT", "/v1/projects/C/textures/Grain", "{\"Mapping\":\"Plank\"}"),
                     201);
    assert_int_equal(
        ask_json("PUT", "/v1/projects/C/metamaterials/Wood", "{\"Taxonomy\":{\"mat\":\"oak\"}}"),
        201);
    assert_int_equal(
        ask_json("PUT", "/v1/projects/C/materials/Oak",
                 "{\"Diffuse\":{\"Red\":0.5,\"Green\":0.4,\"Blue\":0.3},"
                 "\"Metamaterial\":\"Wood\",\"Mapping\":{\"ScaleS\":2,\"Rotation\":90},"
                 "\"Extensions\":{\"com.dealer\":{\"sku\":\"A1\"}}}"),
        201);
    assert_int_equal(ask_json("POST", "/v1/tokens", "{\"scope\":\"read\",\"name\":\"contract\"}"),
                     201);
}

static void
test_every_route_head_options_and_methods(void **state)
{
    make_project();
    static const char *const all[] = {"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE"};
    for (size_t i = 0; i < N_ROUTES; i++) {
        const struct route *rt = &routes[i];
        assert_int_equal(ask(server.token, "OPTIONS", rt->path, NULL, NULL), 204);
        long head = ask(server.token, "HEAD", rt->path, NULL, NULL);
        if (head == 405)
            fail_msg("HEAD %s: 405", rt->path);
        ask(server.token, "GET", rt->path, NULL, NULL);
        ask(NULL, "GET", rt->path, NULL, NULL);
        ask(NULL, "HEAD", rt->path, NULL, NULL);
        for (size_t m = 0; m < sizeof all / sizeof all[0]; m++) {
            if (strcmp(all[m], "HEAD") == 0 || strstr(rt->methods, all[m]) != NULL)
                continue;
            assert_int_equal(ask(server.token, all[m], rt->path, NULL, NULL), 405);
        }
        assert_int_equal(ask(server.token, "BREW", rt->path, NULL, NULL), 405);
    }
}

static void
test_every_operation_refuses_bad_credentials(void **state)
{
    static const char *const methods[] = {"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE"};
    const char *bearer_junk[] = {"Authorization: Basic Zm9vOmJhcg==", NULL};
    for (size_t i = 0; i < N_ROUTES; i++) {
        const struct route *rt = &routes[i];
        char path[512];
        snprintf(path, sizeof path, "%s?access_token=idmat_x", rt->path);
        for (size_t m = 0; m < sizeof methods / sizeof methods[0]; m++) {
            if (strcmp(methods[m], "HEAD") != 0 && strstr(rt->methods, methods[m]) == NULL)
                continue;
            if (strcmp(methods[m], "HEAD") == 0 && strstr(rt->methods, "GET") == NULL)
                continue;
            assert_int_equal(ask(NULL, methods[m], path, NULL, NULL), 400);
            assert_int_equal(ask("idmat_not-a-token", methods[m], rt->path, NULL, NULL), 401);
            assert_int_equal(ask(NULL, methods[m], rt->path, bearer_junk, NULL), 401);
        }
    }
}

static void
test_every_operation_refuses_bad_bodies(void **state)
{
    static const char *const methods[] = {"GET", "POST", "PUT", "PATCH", "DELETE"};
    char *big = malloc(8192);
    assert_non_null(big);
    memset(big, ' ', 8191);
    big[0] = '{';
    big[8190] = '}';
    big[8191] = '\0';
    const char *json[] = {"Content-Type: application/json", NULL};
    const char *text[] = {"Content-Type: text/plain", NULL};
    for (size_t i = 0; i < N_ROUTES; i++) {
        const struct route *rt = &routes[i];
        for (size_t m = 0; m < sizeof methods / sizeof methods[0]; m++) {
            const char *method = methods[m];
            if (strstr(rt->methods, method) == NULL)
                continue;
            bool takes_json =
                rt->json_body && strcmp(method, "GET") != 0 && strcmp(method, "DELETE") != 0;
            if (!takes_json) {
                /* a body where the route takes none; an image PUT takes any */
                if (strcmp(method, "PUT") != 0)
                    assert_int_equal(ask(server.token, method, rt->path, text, "x"), 413);
                continue;
            }
            assert_int_equal(ask(server.token, method, rt->path, json, big), 413);
            assert_int_equal(ask(server.token, method, rt->path, text, "{}"), 415);
            assert_int_equal(ask(server.token, method, rt->path, json, "{\"a\":"), 400);
            ask(server.token, method, rt->path, json, "{\"Name\":\"a\\u0000b\"}");
            ask(server.token, method, rt->path, json, "{\"Title\":\"x\",\"Title\":\"y\"}");
            ask(server.token, method, rt->path, json, "{\"Shininess\":1e999}");
            ask(server.token, method, rt->path, json, "{\"Title\":\"\\ud800\"}");
            ask(server.token, method, rt->path, json, "[]");
        }
    }
    free(big);
    /* paths that cannot be names, and one with a NUL */
    ask(server.token, "GET", "/v1/projects/C/materials/no%20such", NULL, NULL);
    ask_json("PUT", "/v1/projects/C/materials/bad%21name", "{}");
    ask(server.token, "GET", "/v1/projects/C/materials/a%00b", NULL, NULL);
    ask(server.token, "PUT", "/v1/projects/C/textures/Grain/images/notamap_std.png", NULL, "x");
}

static void
test_merge_patch_examples_are_accepted(void **state)
{
    /* the examples of openapi.yaml's <Kind>MergePatch request bodies */
    static const struct {
        const char *path, *patch;
    } cases[] = {
        {"/v1/projects/C/materials/Oak", "{\"Shininess\":16,\"Specular\":null}"},
        {"/v1/projects/C/metamaterials/Wood", "{\"DoNotRescale\":true,\"SheenMapping\":null}"},
        {"/v1/projects/C/mappings/Plank", "{\"ScaleS\":2,\"Rotation\":null}"},
        {"/v1/projects/C/textures/Grain",
         "{\"StdEdge\":2048,\"PatchSize\":{\"Width\":0.64,\"Height\":0.64}}"},
    };
    const char *hdrs[] = {"Content-Type: application/merge-patch+json", NULL};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        if (ask(server.token, "PATCH", cases[i].path, hdrs, cases[i].patch) != 200)
            fail_msg("PATCH %s %s was refused", cases[i].path, cases[i].patch);
    assert_int_equal(
        ask(server.token, "GET", "/v1/projects/C/materials/Oak?resolved=true", NULL, NULL), 200);
}

int
main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_route_head_options_and_methods),
        cmocka_unit_test(test_merge_patch_examples_are_accepted),
        cmocka_unit_test(test_every_operation_refuses_bad_credentials),
        cmocka_unit_test(test_every_operation_refuses_bad_bodies),
    };
    return th_run_group_tests(tests, start, th_group_stop);
}
