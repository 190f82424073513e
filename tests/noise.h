/*
 * noise.h: the test suite's and the benchmarks' one source of cheap, reproducible noise, a
 * xorshift32 generator (Marsaglia): the same seed gives the same bytes on every machine.
 * Header only; no state but the caller's seed (which must not be 0).
 */
#ifndef IDMAT_NOISE_H
#define IDMAT_NOISE_H

#include <stddef.h>
#include <stdint.h>

/* The next value of the sequence *state advances through. */
static inline uint32_t
noise_next(uint32_t *state)
{
    uint32_t x = *state;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    return *state = x;
}

/* n noise bytes into buf, continuing *state. */
static inline void
noise_fill(uint32_t *state, void *buf, size_t n)
{
    unsigned char *p = buf;
    for (size_t i = 0; i < n; i++)
        p[i] = (unsigned char)noise_next(state);
}

#endif
