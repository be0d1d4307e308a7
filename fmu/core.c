/* See core.h. */
#include <math.h>
#include <string.h>

#include "core.h"

/* No contraction of a * b + c into a fused multiply-add, whatever the build flags (an importer's
 * rebuild with -std=gnu11 or -ffp-contract=fast included): every build and every clone below rounds
 * each product and each sum, in the order written, like machgust.discrete.Stepper. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#else
#pragma STDC FP_CONTRACT OFF
#endif

void mg_core_reset(mg_core *c) {
    memset(c, 0, sizeof(*c));
    c->turbulence_on = 0;
    c->sigma_w_mps = MG_SIGMA_W_START;
    c->seed = 0;
}

void mg_core_start(mg_core *c) {
    /* z = F eps ~ stationary [x_f, w[n-1] ... w[n-MG_NH], x_a] for unit sigma (the joint system of
     * machgust.timeseries); the delay line and the aircraft scale with sigma_w, x_f is unit-sigma. */
    enum { NJ = MG_NF + MG_NH + MG_NX };
    double eps[NJ], z[NJ];
    int i, j;
    mg_rng_seed(&c->rng, (uint64_t)(uint32_t)c->seed);
    if (!c->turbulence_on) return;  /* external gust: start at rest, like Stepper */
    for (j = 0; j < NJ; j++) eps[j] = mg_rng_normal(&c->rng);
    for (i = 0; i < NJ; i++) {
        double s = 0.0;
        for (j = 0; j < NJ; j++) s += MG_JOINT_FACTOR[(long)i * NJ + j] * eps[j];
        z[i] = s;
    }
    for (i = 0; i < MG_NF; i++) c->xf[i] = z[i];
    c->head = 0;
    for (j = 1; j <= MG_NP; j++) c->past[j - 1] = c->past[MG_NP + j - 1] = c->sigma_w_mps * z[MG_NF + j - 1];
    for (i = 0; i < MG_NX; i++) c->x[i] = c->sigma_w_mps * z[MG_NF + MG_NH + i];
}

double mg_core_gust(const mg_core *c) {
    double s = 0.0;
    int i;
    if (!c->turbulence_on) return c->input[0];
    for (i = 0; i < MG_NF; i++) s += MG_FILTER_C[i] * c->xf[i];
    return c->sigma_w_mps * s;
}

static double lag(const mg_core *c, double w_now, int j) {
    return j == 0 ? w_now : c->past[c->head + j - 1];  /* j <= MG_NP */
}

/* u = [zone gusts (MG_NZ), other inputs (MG_NI - 1)] */
static void full_input(const mg_core *c, double w_now, double *u) {
    int z, k;
    for (z = 0; z < MG_NZ; z++) {
        int d = MG_DELAY_INT[z];
        double f = MG_DELAY_FRAC[z];
        u[z] = (1.0 - f) * lag(c, w_now, d) + f * lag(c, w_now, d + 1);
    }
    for (k = 1; k < MG_NI; k++) u[MG_NZ + k - 1] = c->input[k];
}

/* out[0..R) += M v for a block of NC columns of R rows stored column after column (M[c * R + i]):
 * column-at-a-time (axpy) loops of constant length R that the compiler vectorises, four columns per
 * pass so that out[] is loaded and stored once per four. Each out[i] still adds c = 0, 1, ... in
 * order: the rounding does not depend on the blocking. */
#define MG_AXPY_BLOCK(R, NC, out, mt, v) do { \
        int i_, c_ = 0; \
        for (; c_ + 4 <= (NC); c_ += 4) { \
            const double *c0_ = (mt) + c_ * (R), *c1_ = c0_ + (R), *c2_ = c1_ + (R), *c3_ = c2_ + (R); \
            const double v0_ = (v)[c_], v1_ = (v)[c_ + 1], v2_ = (v)[c_ + 2], v3_ = (v)[c_ + 3]; \
            for (i_ = 0; i_ < (R); i_++) \
                (out)[i_] = (((out)[i_] + c0_[i_] * v0_) + c1_[i_] * v1_ + c2_[i_] * v2_) + c3_[i_] * v3_; \
        } \
        for (; c_ < (NC); c_++) { \
            const double *c0_ = (mt) + c_ * (R), v0_ = (v)[c_]; \
            for (i_ = 0; i_ < (R); i_++) (out)[i_] += c0_[i_] * v0_; \
        } \
    } while (0)

/* One segment of model.h's MG_<M>_SEGMENTS: columns j0 .. j0 + nc - 1 of a matrix, whose nonzeros all
 * lie in rows lo .. lo + rows - 1, times v[j0 ..]. The segments come in column order and skip only
 * exact zeros: a skipped term 0 * v[j] (v finite) would add +-0 to a sum that starts at +0.0 and so
 * is never -0 (round to nearest), which leaves the sum unchanged bit for bit. Adds into `out`. */
#define MG_SEGMENT(M, v, j0, nc, lo, rows, off) MG_AXPY_BLOCK(rows, nc, out + (lo), (M) + (off), (v) + (j0));

#if defined(_MSC_VER)
#define MG_RESTRICT __restrict
#else
#define MG_RESTRICT restrict
#endif

/* On x86-64 Linux with GCC, also build an AVX2 clone of the two kernels that the loader picks when
 * the CPU has it (ifunc); elsewhere, plain C99. With contraction off (above) both clones round
 * identically. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && __GNUC__ >= 11
#define MG_CLONES __attribute__((target_clones("default", "arch=x86-64-v3")))
#else
#define MG_CLONES
#endif

/* out = A x + B u (MG_NXP rows, padding rows stay 0). */
MG_CLONES static void state_update(double *MG_RESTRICT out, const double *MG_RESTRICT x, const double *MG_RESTRICT u) {
    int k;
    for (k = 0; k < MG_NXP; k++) out[k] = 0.0;
    MG_A_SEGMENTS(MG_SEGMENT, MG_A_VALUES, x)
    MG_B_SEGMENTS(MG_SEGMENT, MG_B_VALUES, u)
}

/* out = C x + D u (MG_NYP rows). */
MG_CLONES static void output_eval(double *MG_RESTRICT out, const double *MG_RESTRICT x, const double *MG_RESTRICT u) {
    int k;
    for (k = 0; k < MG_NYP; k++) out[k] = 0.0;
    MG_C_SEGMENTS(MG_SEGMENT, MG_C_VALUES, x)
    MG_D_SEGMENTS(MG_SEGMENT, MG_D_VALUES, u)
}

void mg_core_outputs(const mg_core *c, double *y) {
    double u[MG_NU], yp[MG_NYP];
    full_input(c, mg_core_gust(c), u);
    output_eval(yp, c->x, u);
    memcpy(y, yp, MG_NY * sizeof(double));
}

void mg_core_substep(mg_core *c) {
    double u[MG_NU], xn[MG_NXP];
    double w_now = mg_core_gust(c);
    int i, j;
    full_input(c, w_now, u);
    state_update(xn, c->x, u);
    memcpy(c->x, xn, sizeof(xn));
    c->head = (c->head + MG_NP - 1) % MG_NP;
    c->past[c->head] = c->past[c->head + MG_NP] = w_now;
    if (c->turbulence_on) {
        double eps[MG_NF], xfn[MG_NF];
        for (j = 0; j < MG_NF; j++) eps[j] = mg_rng_normal(&c->rng);
        for (i = 0; i < MG_NF; i++) {
            double s = 0.0;
            for (j = 0; j < MG_NF; j++) s += MG_FILTER_A[i * MG_NF + j] * c->xf[j] + MG_FILTER_L[i * MG_NF + j] * eps[j];
            xfn[i] = s;
        }
        memcpy(c->xf, xfn, sizeof(xfn));
    }
    c->time += MG_DT_S;
}


const char *mg_get_real(const mg_core *c, unsigned vr, double *value, const double *y) {
    if (vr == MG_VR_TIME) *value = c->time;
    else if (vr >= MG_VR_INPUT0 && vr < MG_VR_INPUT0 + MG_NI) *value = c->input[vr - MG_VR_INPUT0];
    else if (vr == MG_VR_SIGMA_W) *value = c->sigma_w_mps;
    else if (vr == MG_VR_SCALE) *value = MG_SCALE_M;
    else if (vr >= MG_VR_OUTPUT0 && vr < MG_VR_OUTPUT0 + MG_NY) *value = y[vr - MG_VR_OUTPUT0];
    else return "no Real/Float64 variable has this value reference";
    return 0;
}

const char *mg_set_real(mg_core *c, unsigned vr, double value, int fixed_ok) {
    if (vr >= MG_VR_INPUT0 && vr < MG_VR_INPUT0 + MG_NI) {
        if (!(value == value) || value - value != 0.0) return "input: value is NaN or infinite";
        c->input[vr - MG_VR_INPUT0] = value;
        return 0;
    }
    if (vr == MG_VR_SIGMA_W) {
        if (!fixed_ok) return "sigma_w_mps: fixed parameter, set it before exiting initialization mode";
        if (!(value >= 0.0) || value - value != 0.0) return "sigma_w_mps: must be finite and >= 0 [m/s]";
        c->sigma_w_mps = value;
        return 0;
    }
    if (vr == MG_VR_TIME || vr == MG_VR_SCALE || (vr >= MG_VR_OUTPUT0 && vr < MG_VR_OUTPUT0 + MG_NY))
        return "this variable is not settable (time, constant scale_m or an output)";
    return "no Real/Float64 variable has this value reference";
}

const char *mg_get_int(const mg_core *c, unsigned vr, int32_t *value) {
    if (vr != MG_VR_SEED) return "no Integer/Int32 variable has this value reference";
    *value = c->seed;
    return 0;
}

const char *mg_set_int(mg_core *c, unsigned vr, int32_t value, int fixed_ok) {
    if (vr != MG_VR_SEED) return "no Integer/Int32 variable has this value reference";
    if (!fixed_ok) return "seed: fixed parameter, set it before exiting initialization mode";
    c->seed = value;
    return 0;
}

const char *mg_get_bool(const mg_core *c, unsigned vr, int *value) {
    if (vr != MG_VR_TURBULENCE_ON) return "no Boolean variable has this value reference";
    *value = c->turbulence_on;
    return 0;
}

const char *mg_set_bool(mg_core *c, unsigned vr, int value, int fixed_ok) {
    if (vr != MG_VR_TURBULENCE_ON) return "no Boolean variable has this value reference";
    if (!fixed_ok) return "turbulence_on: fixed parameter, set it before exiting initialization mode";
    c->turbulence_on = value != 0;
    return 0;
}

const char *mg_substeps(double h, long *k) {
    double r;
    if (!(h > 0.0) || h - h != 0.0) return "doStep: communicationStepSize must be finite and > 0";
    r = h / MG_DT_S;
    if (r > 1e15) return "doStep: communicationStepSize is too large";
    *k = (long)(r + 0.5);
    if (*k < 1 || fabs(r - (double)*k) > 1e-9 * (r > 1.0 ? r : 1.0))
        return "doStep: communicationStepSize must be an integer multiple of the model step dt "
               "(see DefaultExperiment stepSize)";
    return 0;
}
