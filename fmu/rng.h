/* Portable pseudo-random normal deviates for the FMU's internal turbulence.
 *
 * Generator: xoshiro256** (Blackman & Vigna, "Scrambled linear pseudorandom number generators",
 * ACM TOMS 47(4), 2021), 256-bit state, period 2^256 - 1, seeded by expanding the 64-bit seed with
 * splitmix64 (Steele, Lea & Flood, OOPSLA 2014) as its authors recommend. Uniforms use the top 53 bits,
 * (k + 0.5) / 2^53, so they lie in (0, 1) and log() never sees 0. Normals: the basic Box-Muller
 * transform (Box & Muller 1958), both deviates of each pair used, the second cached in the state so
 * that a saved FMU state reproduces the stream exactly. Only uint64_t arithmetic, log, sqrt, cos, sin:
 * the same seed gives the same stream on every C99 platform up to the last bits of libm.
 */
#ifndef MACHGUST_RNG_H
#define MACHGUST_RNG_H

#include <stdint.h>

/* The FMU exports only the fmi2* / fmi3* functions: its internal mg_* functions are hidden (no clash
 * between two FMUs in one process, and direct rather than PLT calls inside the library). */
#ifndef MG_INTERNAL
#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#define MG_INTERNAL __attribute__((visibility("hidden")))
#else
#define MG_INTERNAL
#endif
#endif

typedef struct {
    uint64_t s[4];
    double cached;   /* second Box-Muller deviate */
    int has_cached;
} mg_rng;

MG_INTERNAL void mg_rng_seed(mg_rng *r, uint64_t seed);
MG_INTERNAL uint64_t mg_rng_next(mg_rng *r);
MG_INTERNAL double mg_rng_uniform(mg_rng *r);
MG_INTERNAL double mg_rng_normal(mg_rng *r);

#endif
