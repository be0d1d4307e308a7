/* Timing host of `machgust bench` (machgust.fmu_bench): dlopen()s an FMI 2.0 co-simulation binary,
 * instantiates it with the external gust input and times the co-simulation loop. Not part of the FMU.
 *
 * usage: bench_host LIB.so GUID VR_W VR_Y0 NY DT N_STEPS REPEATS
 * prints, for each of REPEATS repeats (after one warm-up repeat):
 *   "step <rep> <wall_s> <cpu_s>"    N_STEPS x (fmi2SetReal(w_gust_mps), fmi2DoStep(dt), fmi2GetReal(NY outputs))
 *   "substep <rep> <wall_s> <cpu_s>" one fmi2DoStep(N_STEPS * dt): the same internal steps, no host calls
 * then "checksum <sum of the last outputs>" (finite when the run is sane). Exit status 0 on success.
 * The gust is w[n] = sin(0.05 n) + 0.3 cos(0.31 n), precomputed so the loop times the FMU only.
 */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String cat,
                   fmi2String msg, ...) {
    va_list ap;
    (void)env; (void)cat;
    fprintf(stderr, "[%s %d] ", name, (int)status);
    va_start(ap, msg);
    vfprintf(stderr, msg, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static double seconds(clockid_t clk) {
    struct timespec t;
    clock_gettime(clk, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 3; }

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vr_w, vr_y[256];
    double dt, y[256], *w, t = 0.0, sum = 0.0;
    long n, n_steps, rep, repeats;
    int ny, i;
    void *lib;
    fmi2Component c;
    if (argc != 9) { fprintf(stderr, "usage: bench_host LIB.so GUID VR_W VR_Y0 NY DT N_STEPS REPEATS\n"); return 2; }
    vr_w = (fmi2ValueReference)atol(argv[3]);
    ny = atoi(argv[5]);
    dt = atof(argv[6]);
    n_steps = atol(argv[7]);
    repeats = atol(argv[8]);
    if (ny < 1 || ny > 256 || !(dt > 0.0) || n_steps < 1 || repeats < 1) { fprintf(stderr, "bad arguments\n"); return 2; }
    for (i = 0; i < ny; i++) vr_y[i] = (fmi2ValueReference)(atol(argv[4]) + i);
    w = (double *)malloc((size_t)n_steps * sizeof(double));
    if (!w) return 3;
    for (n = 0; n < n_steps; n++) w[n] = sin(0.05 * (double)n) + 0.3 * cos(0.31 * (double)n);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen failed: %s\n", dlerror()); return 3; }
    {
        LOAD(fmi2Instantiate) LOAD(fmi2FreeInstance) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2SetReal) LOAD(fmi2Terminate)
        c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c) { fprintf(stderr, "instantiate failed\n"); return 3; }
        if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK || fmi2EnterInitializationMode(c) != fmi2OK
            || fmi2ExitInitializationMode(c) != fmi2OK) { fprintf(stderr, "initialisation failed\n"); return 3; }
        for (rep = -1; rep < repeats; rep++) {  /* rep -1: warm-up, not printed */
            double w0, c0, w1, c1;
            w0 = seconds(CLOCK_MONOTONIC); c0 = seconds(CLOCK_PROCESS_CPUTIME_ID);
            for (n = 0; n < n_steps; n++) {
                if (fmi2SetReal(c, &vr_w, 1, &w[n]) != fmi2OK || fmi2DoStep(c, t, dt, fmi2True) != fmi2OK
                    || fmi2GetReal(c, vr_y, (size_t)ny, y) != fmi2OK) { fprintf(stderr, "step failed\n"); return 4; }
                t += dt;
            }
            w1 = seconds(CLOCK_MONOTONIC); c1 = seconds(CLOCK_PROCESS_CPUTIME_ID);
            if (rep >= 0) printf("step %ld %.9g %.9g\n", rep, w1 - w0, c1 - c0);
            w0 = seconds(CLOCK_MONOTONIC); c0 = seconds(CLOCK_PROCESS_CPUTIME_ID);
            if (fmi2DoStep(c, t, (double)n_steps * dt, fmi2True) != fmi2OK) { fprintf(stderr, "doStep failed\n"); return 4; }
            w1 = seconds(CLOCK_MONOTONIC); c1 = seconds(CLOCK_PROCESS_CPUTIME_ID);
            t += (double)n_steps * dt;
            if (rep >= 0) printf("substep %ld %.9g %.9g\n", rep, w1 - w0, c1 - c0);
        }
        if (fmi2GetReal(c, vr_y, (size_t)ny, y) != fmi2OK) return 4;
        for (i = 0; i < ny; i++) sum += y[i];
        printf("checksum %.17g\n", sum);
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
    dlclose(lib);
    free(w);
    return 0;
}
