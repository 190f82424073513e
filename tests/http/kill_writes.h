/*
 * kill_writes: writes that run while a daemon is killed, and the check that none acknowledged
 * was lost. Four threads write at once to one server: image uploads (three textures of project
 * k), new materials (project k, each written once), index replacements (project ix) and data-set
 * imports (project ds). Each place remembers the last value acknowledged (2xx) and the one in
 * flight at the kill, which may have landed too; kw_verify() reads every place back, from the
 * same server after a restart or from another node of the same store, and fails the test unless
 * it holds one of the two. Used by test_faults (SIGKILL rounds on one node) and test_cluster
 * (a node killed, read back through the other). Include after <cmocka.h>; one struct
 * kill_writes per test, its threads only between kw_start() and kw_stop().
 */
#ifndef KILL_WRITES_H
#define KILL_WRITES_H

#include <pthread.h>
#include <stdatomic.h>
#include <stddef.h>

#include "gen.h"
#include "harness.h"

#define KW_POOL 6     /* distinct JPEGs the writers choose from */
#define KW_SLOTS 3    /* textures K0..K2 of project k, each with one diffuse_low.jpg */
#define KW_VARIANTS 3 /* data sets the importer alternates */
#define KW_NONE (-1)

/* What one place holds: the last value acknowledged (2xx) and the one in flight at the kill,
 * which may have landed too. Values are small numbers (a pool index, a sequence number). */
struct kw_place {
    int acked, inflight;
};

struct kill_writes {
    struct th_server *s; /* where the writes go */
    atomic_bool stop;
    struct gen_buf jpeg[KW_POOL];
    struct gen_buf variant[KW_VARIANTS];
    unsigned seed;
    int round;
    struct kw_place image[KW_SLOTS];
    struct kw_place index;   /* the sequence number named by ix's one material */
    struct kw_place dataset; /* the variant ds holds */
    /* materials W<round>_<seq> of project k, each written once: the acknowledged ones */
    pthread_mutex_t lock;
    char (*created)[32];
    size_t n_created, cap_created;
    char failure[300]; /* the first unexpected answer a writer saw */
    atomic_uint acked; /* writes answered 2xx, over all rounds */
    unsigned cut;      /* writes in flight at a kill */
    unsigned landed;   /* ... of which the read back found applied */
    pthread_t threads[4];
};

/* Makes the images and data sets, nothing acknowledged yet; writes go to s. */
void kw_init(struct kill_writes *w, struct th_server *s);
/* Creates the projects k, ix, ds and the textures K0..K2 on s. */
void kw_create_projects(const struct th_server *s);
/* Starts the four writers for round (seed: what they choose), and kw_stop() stops them, after
 * the kill: fails the test when a write was answered other than 2xx or 503. */
void kw_start(struct kill_writes *w, int round, unsigned seed);
void kw_stop(struct kill_writes *w);
/* Reads every place back from reader (the restarted server, or another node). */
void kw_verify(struct kill_writes *w, const struct th_server *reader);
void kw_cleanup(struct kill_writes *w);

/* Data set variant v: material V<v> on texture Oak, whose diffuse_low.jpg is img. */
void kw_variant(struct gen_buf *out, int v, const struct gen_buf *img);

/* The seed of a run: $IDMAT_KILL_SEED, or one from the time and pid (print it, for a replay). */
unsigned kw_seed(void);

/* Sleeps ms milliseconds. */
void kw_pause_ms(unsigned ms);

/* Runs `idmatd check --data-dir dir` and fails the test, saying when, unless it is clean. */
void kw_check_clean(const char *dir, const char *when);

#endif
