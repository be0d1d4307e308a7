/* Batch simulation of a discrete LTI system for machgust.discrete.simulate_lti, and the single step of
 * machgust.discrete.Stepper for co-simulation loops.
 *
 * Both compute, per step, with the same arithmetic as the exported FMU's core (fmu/core.c):
 *   y = (0 + C x) + D u,   x <- (0 + A x) + B u,
 * each sum adding the columns in order j = 0, 1, ... (no FMA contraction, see the build flags), so a
 * batch run, a run step by step and the FMU give the same bits for the same inputs. Matrices are
 * given transposed (mt[j * rows + i] = M[i][j]) so the inner loops run over contiguous memory. */
#include <stddef.h>
#include <string.h>

/* out[i] += sum_j mt[j * rows + i] * v[j], j in order. Four columns per pass so that out[] is loaded
 * and stored once per four; each out[i] still adds j = 0, 1, 2, ... in order, so the rounding does not
 * depend on the blocking. */
static inline void acc_mv(long rows, long cols, const double *restrict mt, const double *restrict v,
                          double *restrict out)
{
    long j = 0;
    for (; j + 4 <= cols; j += 4) {
        const double *c0 = mt + j * rows, *c1 = c0 + rows, *c2 = c1 + rows, *c3 = c2 + rows;
        const double v0 = v[j], v1 = v[j + 1], v2 = v[j + 2], v3 = v[j + 3];
        for (long i = 0; i < rows; ++i) out[i] = (((out[i] + c0[i] * v0) + c1[i] * v1) + c2[i] * v2) + c3[i] * v3;
    }
    for (; j < cols; ++j) {
        const double *c0 = mt + j * rows, v0 = v[j];
        for (long i = 0; i < rows; ++i) out[i] += c0[i] * v0;
    }
}

/* y = C x + D u and x <- A x + B u (work: nx doubles). */
static inline void lti_step(long nx, long nu, long ny, const double *at, const double *bt, const double *ct,
                            const double *dtr, const double *u, double *y, double *x, double *work)
{
    for (long i = 0; i < ny; ++i) y[i] = 0.0;
    acc_mv(ny, nx, ct, x, y);
    acc_mv(ny, nu, dtr, u, y);
    for (long i = 0; i < nx; ++i) work[i] = 0.0;
    acc_mv(nx, nx, at, x, work);
    acc_mv(nx, nu, bt, u, work);
    memcpy(x, work, (size_t)nx * sizeof(double));
}

/* The whole simulation without storing the state history, k = 0 .. n-1; x holds x[n] on return.
 * at (nx*nx), bt (nu*nx), ct (nx*ny), dtr (nu*ny) are A, B, C, D transposed; u (n*nu) and y (n*ny)
 * row-major; work holds nx doubles. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void mg_lti_y(long n, long nx, long nu, long ny, const double *at, const double *bt, const double *ct,
              const double *dtr, const double *u, double *y, double *x, double *work)
{
    for (long k = 0; k < n; ++k) lti_step(nx, nu, ny, at, bt, ct, dtr, u + k * nu, y + k * ny, x, work);
}

/* One step of machgust.discrete.Stepper.step: the gust w enters the delay line hist (hist[nh-1]
 * newest), zone z sees (1 - f_z) hist[i0_z] + f_z hist[i0_z - 1]; u = [zones, other]; then lti_step. */
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void mg_step(long nx, long nz, long no, long ny, long nh, const double *at, const double *bt,
             const double *ct, const double *dtr, const long *i0, const double *f, double w,
             const double *other, double *hist, double *x, double *y, double *u, double *work)
{
    memmove(hist, hist + 1, (size_t)(nh - 1) * sizeof(double));
    hist[nh - 1] = w;
    for (long z = 0; z < nz; ++z) u[z] = (1.0 - f[z]) * hist[i0[z]] + f[z] * hist[i0[z] - 1];
    for (long j = 0; j < no; ++j) u[nz + j] = other[j];
    lti_step(nx, nz + no, ny, at, bt, ct, dtr, u, y, x, work);
}

/* The recursion in modal (eigenvector) coordinates, for long turbulence records, its inputs already
 * multiplied (bu = U B^T, n * ns, row-major, by BLAS). The state s = [r (nr real modes), Re z, Im z (np, one of
 * each complex-conjugate pair)] evolves as r_j <- lr_j r_j + bu_j, z_j <- lp_j z_j + bu_{nr+j} + i bu_{nr+np+j};
 * sout[k] = s before step k's update (the outputs C s + D u are taken there, by BLAS). s is updated in place. */
void mg_modal_states(long n, long nr, long np, const double *lr, const double *lpr, const double *lpi,
                     const double *bu, double *sout, double *s)
{
    const long ns = nr + 2 * np;
    double *zr = s + nr, *zi = s + nr + np;
    for (long k = 0; k < n; ++k) {
        const double *bk = bu + k * ns;
        double *ok = sout + k * ns;
        for (long j = 0; j < ns; ++j) ok[j] = s[j];
        for (long j = 0; j < nr; ++j) s[j] = lr[j] * s[j] + bk[j];
        for (long j = 0; j < np; ++j) {
            const double a = zr[j], b = zi[j];
            zr[j] = (lpr[j] * a - lpi[j] * b) + bk[nr + j];
            zi[j] = (lpr[j] * b + lpi[j] * a) + bk[nr + np + j];
        }
    }
}
