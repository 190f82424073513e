/*
 * A small project for the render tests: textures with their images, mappings, and a lookup
 * over them (struct idm_render_lookup). Names compare case-tolerantly, as the server's do.
 * Include after model_test.h (needs parse_q) or define parse_q first.
 */
#ifndef RENDER_FIXTURE_H
#define RENDER_FIXTURE_H

#include <stdlib.h>

#include "idm_name.h"
#include "idm_render.h"

/* Images: Oak's std diffuse has the mean (0.6, 0.4, 0.2), its low one another, so that the
 * std one is seen to be preferred. */
static const struct idm_image_info oak_images[] = {
    {"diffuse", "low", 512, 512, true, {0.1, 0.1, 0.1}},
    {"diffuse", "std", 1024, 1024, true, {0.6, 0.4, 0.2}},
    {"roughness", "std", 1024, 1024, false, {0}},
    {"metalness", "std", 1024, 1024, false, {0}},
    {"normals", "std", 1024, 1024, false, {0}},
};
static const struct idm_image_info diffuse_image[] = {
    {"diffuse", "std", 1024, 512, false, {0}},
    {"roughness", "std", 1024, 512, false, {0}},
};
static const struct idm_image_info patch_images[] = {
    {"diffuse", "std", 2048, 2048, false, {0}},
    {"sheen", "std", 1024, 1024, false, {0}},
};
static const struct idm_image_info delta_images[] = {
    {"diffuse_delta", "std", 512, 512, false, {0}},
    {"roughness_delta", "std", 512, 512, false, {0}},
};
static const struct idm_image_info sheen_images[] = {
    {"sheen", "std", 1024, 1024, false, {0}},
    {"alpha", "std", 1024, 1024, false, {0}},
    {"normals", "low", 512, 512, false, {0}},
};

struct fixture_texture {
    const char *name;
    const char *doc_q; /* ' for " */
    const struct idm_image_info *images;
    size_t count;
};

#define IMAGES(a) a, sizeof(a) / sizeof((a)[0])
static const struct fixture_texture fixture_textures[] = {
    {"Oak", "{}", IMAGES(oak_images)},
    {"OakMapped", "{'Mapping': 'TexMap'}", IMAGES(diffuse_image)},
    {"OakInline", "{'Mapping': {'ScaleS': 3}}", IMAGES(diffuse_image)},
    {"Patch", "{'PatchSize': {'Width': 0.4, 'Height': 0.5}}", IMAGES(patch_images)},
    {"Delta", "{'Mapping': {'ScaleS': 7}}", IMAGES(delta_images)},
    {"Delta2", "{}", IMAGES(delta_images)},
    {"Sheen", "{}", IMAGES(sheen_images)},
    {"Empty", "{}", NULL, 0},
    {"Dangling", "{'Mapping': 'Nope'}", IMAGES(diffuse_image)},
};
#define FIXTURE_TEXTURES (sizeof(fixture_textures) / sizeof(fixture_textures[0]))

static const struct {
    const char *name;
    const char *doc_q;
} fixture_mappings[] = {
    {"MatMap", "{'Name': 'MatMap', 'ScaleS': 2, 'ScaleT': 2}"},
    {"TexMap", "{'Name': 'TexMap', 'TranslationS': 0.5}"},
    {"DeltaMap", "{'Name': 'DeltaMap', 'ScaleS': 10, 'ScaleT': 10}"},
    {"SheenMap1", "{'Name': 'SheenMap1', 'Rotation': 45}"},
};
#define FIXTURE_MAPPINGS (sizeof(fixture_mappings) / sizeof(fixture_mappings[0]))

struct fixture {
    struct idm_texture_info textures[FIXTURE_TEXTURES];
    cJSON *texture_docs[FIXTURE_TEXTURES];
    cJSON *mappings[FIXTURE_MAPPINGS];
};

static const struct idm_texture_info *
fixture_texture(void *ctx, const char *name)
{
    struct fixture *f = ctx;
    for (size_t i = 0; i < FIXTURE_TEXTURES; i++)
        if (idm_name_equal(f->textures[i].name, name))
            return &f->textures[i];
    return NULL;
}

static const cJSON *
fixture_mapping(void *ctx, const char *name)
{
    struct fixture *f = ctx;
    for (size_t i = 0; i < FIXTURE_MAPPINGS; i++)
        if (idm_name_equal(fixture_mappings[i].name, name))
            return f->mappings[i];
    return NULL;
}

static void
fixture_init(struct fixture *f)
{
    for (size_t i = 0; i < FIXTURE_TEXTURES; i++) {
        f->texture_docs[i] = parse_q(fixture_textures[i].doc_q);
        f->textures[i] =
            (struct idm_texture_info){fixture_textures[i].name, f->texture_docs[i],
                                      fixture_textures[i].images, fixture_textures[i].count};
    }
    for (size_t i = 0; i < FIXTURE_MAPPINGS; i++)
        f->mappings[i] = parse_q(fixture_mappings[i].doc_q);
}

static void
fixture_cleanup(struct fixture *f)
{
    for (size_t i = 0; i < FIXTURE_TEXTURES; i++)
        cJSON_Delete(f->texture_docs[i]);
    for (size_t i = 0; i < FIXTURE_MAPPINGS; i++)
        cJSON_Delete(f->mappings[i]);
}

static struct idm_render_lookup
fixture_lookup(struct fixture *f)
{
    return (struct idm_render_lookup){fixture_texture, fixture_mapping, f};
}

#endif
