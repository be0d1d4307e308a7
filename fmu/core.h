/* The machgust gust block stepper shared by the FMI 2 and FMI 3 wrappers.
 *
 * model.h (generated at export by machgust.fmu_export) holds the ZOH matrices and the gust-zone delays
 * of the DiscreteModel and the unit-sigma discrete turbulence filter. A, B, C, D are stored by column
 * segments (MG_A_SEGMENTS and MG_A_VALUES etc.): runs of columns packed column after column over the
 * band of rows, a multiple of 4, that holds all their nonzeros, so exact-zero blocks (e.g. lag states
 * that feed only themselves) cost nothing while every sum keeps its column order. One substep is exactly
 * machgust.discrete.Stepper.step: zone z sees (1 - f_z) w[n - d_z] + f_z w[n - d_z - 1],
 * y[n] = C x[n] + D u[n], x[n+1] = A x[n] + B u[n], u = [zones, other inputs].
 * With turbulence on, w[n] = sigma_w * C_f x_f[n] and x_f[n+1] = A_f x_f[n] + L_f eps[n] (eps standard
 * normal from rng.h); at initialisation the filter, the delay line and the aircraft state are drawn
 * together from their joint stationary covariance (machgust.timeseries.joint_system).
 */
#ifndef MACHGUST_CORE_H
#define MACHGUST_CORE_H

#include <stdint.h>

#include "model.h"
#include "rng.h"

typedef struct {
    double x[MG_NXP];         /* aeroelastic state x[n] (padded with zeros to MG_NXP) */
    double past[2 * MG_NP];   /* ring of past gusts, stored twice so that no index wraps:
                                 past[head + j - 1] = past[(head + j - 1) % MG_NP] = w[n - j], j = 1..MG_NP */
    int head;                 /* 0 .. MG_NP - 1 */
    double input[MG_NI];      /* external inputs as last set, w_gust_mps first [input units] */
    double xf[MG_NF];         /* turbulence filter state (unit sigma) */
    mg_rng rng;
    double time;              /* t_n [s] */
    int turbulence_on;
    double sigma_w_mps;
    int32_t seed;
} mg_core;

/* Set every parameter to its start value and every state to zero (instantiate / reset). */
MG_INTERNAL void mg_core_reset(mg_core *c);
/* Seed the RNG and, with turbulence on, draw the stationary start (exit of initialisation mode). */
MG_INTERNAL void mg_core_start(mg_core *c);
/* The gust at x = 0 that the next substep uses [m/s]. */
MG_INTERNAL double mg_core_gust(const mg_core *c);
/* y[n] (MG_NY) for the current state and inputs. */
MG_INTERNAL void mg_core_outputs(const mg_core *c, double *y);
/* Advance one internal step dt. */
MG_INTERNAL void mg_core_substep(mg_core *c);

#endif

/* Value references (the modelDescription.xml written by machgust.fmu_export uses the same numbers). */
#define MG_VR_TIME 0
#define MG_VR_INPUT0 1                    /* inputs MG_VR_INPUT0 .. + MG_NI - 1, w_gust_mps first */
#define MG_VR_TURBULENCE_ON (MG_NI + 1)
#define MG_VR_SIGMA_W (MG_NI + 2)
#define MG_VR_SEED (MG_NI + 3)
#define MG_VR_SCALE (MG_NI + 4)
#define MG_VR_OUTPUT0 (MG_NI + 5)         /* outputs MG_VR_OUTPUT0 .. + MG_NY - 1 */

/* Variable access shared by both FMI versions. Each returns NULL on success or a message for the log.
 * `fixed_ok` is nonzero while fixed parameters may still change (instantiated / initialisation mode). */
MG_INTERNAL const char *mg_get_real(const mg_core *c, unsigned vr, double *value, const double *y);
MG_INTERNAL const char *mg_set_real(mg_core *c, unsigned vr, double value, int fixed_ok);
MG_INTERNAL const char *mg_get_int(const mg_core *c, unsigned vr, int32_t *value);
MG_INTERNAL const char *mg_set_int(mg_core *c, unsigned vr, int32_t value, int fixed_ok);
MG_INTERNAL const char *mg_get_bool(const mg_core *c, unsigned vr, int *value);
MG_INTERNAL const char *mg_set_bool(mg_core *c, unsigned vr, int value, int fixed_ok);
/* Number of substeps for a communication step h [s], or a message when h is not k * dt, k >= 1. */
MG_INTERNAL const char *mg_substeps(double h, long *k);
