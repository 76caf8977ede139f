/*
 * Timing of the generated C core and of this machine's scalar floating-point rates.
 *
 *   timing core REPS P1 ... P39     (runtime-mode core: the parameter record on argv)
 *   timing folded REPS              (folded core: parameters baked in)
 *   timing rates REPS
 *
 * prints one JSON object: nanoseconds per call, the best of several rounds (other processes
 * only ever slow a round down). The core is compiled in its own translation unit, so no call
 * here can be inlined or hoisted out of its loop.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "eom_core.h"

#define ROUNDS 5

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* keeps a result alive without a store the compiler could drop */
static volatile double sink;

static const double inputs[EOM_N_INPUTS] = {0.3, -0.2, 0.1, 0.01, 0.0, -0.02, -0.001};

#ifdef EOM_FOLDED
#define DERIVATIVES(b, xdot) eom_derivatives((b)->x, inputs, xdot)
#define INIT(b, p) ((void)(p), eom_block_init(b))
#else
#define DERIVATIVES(b, xdot) eom_derivatives((b)->p, (b)->d, (b)->x, inputs, xdot)
#define INIT(b, p) eom_block_init(b, p)
#endif

static double ns_derivatives(const eom_block *b, long reps)
{
    double xdot[EOM_N_STATES], best = 1e300;
    int r;
    long i;
    for (r = 0; r < ROUNDS; ++r) {
        double t0 = now();
        for (i = 0; i < reps; ++i)
            DERIVATIVES(b, xdot);
        double t = (now() - t0) / reps;
        if (t < best) best = t;
        sink = xdot[3];
    }
    return 1e9 * best;
}

/* one sample as a simulation loop takes it: the outputs, then the update */
static double ns_sample(const double *p, long reps, int with_outputs)
{
    eom_block b;
    double y[EOM_N_OUTPUTS], best = 1e300;
    int r;
    long i;
    for (r = 0; r < ROUNDS; ++r) {
        INIT(&b, p);
        double t0 = now();
        for (i = 0; i < reps; ++i) {
            if (with_outputs) eom_block_outputs(&b, inputs, y);
            eom_block_update(&b, inputs, 0.01);
        }
        double t = (now() - t0) / reps;
        if (t < best) best = t;
        sink = b.x[0] + y[0];
    }
    return 1e9 * best;
}

static void time_core(const double *p, long reps)
{
    eom_block b;
    INIT(&b, p);
    printf("{\"derivatives_ns\": %.6g, \"update_ns\": %.6g, \"sample_ns\": %.6g}\n",
           ns_derivatives(&b, reps), ns_sample(p, reps / 50 + 1, 0),
           ns_sample(p, reps / 50 + 1, 1));
}

/*
 * Scalar rates. "independent": 16 chains of a = a * m + c (a multiply and an add each, no
 * FMA: the core is compiled with -ffp-contract=off) -- enough chains to cover the latency of
 * two multiply and two add pipes; "dependent": one such chain (latency bound); division and
 * square root: 8 independent chains each. Built with vectorisation off.
 */
#define CHAINS(OP) do { OP(a0); OP(a1); OP(a2); OP(a3); OP(a4); OP(a5); OP(a6); OP(a7); } while (0)
#define CHAINS16(OP) do { CHAINS(OP); OP(b0); OP(b1); OP(b2); OP(b3); OP(b4); OP(b5); OP(b6); \
                          OP(b7); } while (0)
#define MULADD(a) a = a * m + c
#define DIVIDE(a) a = c / a
#define ROOT(a) a = sqrt(a)

static double best_of(double (*f)(long), long reps)
{
    double best = 1e300;
    int r;
    for (r = 0; r < ROUNDS; ++r) {
        double t = f(reps);
        if (t < best) best = t;
    }
    return best;
}

static volatile double seed_m = 0.999999, seed_c = 1e-6, seed_one = 1.0, seed_two = 2.0;

static double independent(long reps)
{
    double m = seed_m, c = seed_c, a0 = 1, a1 = 2, a2 = 3, a3 = 4, a4 = 5, a5 = 6, a6 = 7, a7 = 8;
    double b0 = 9, b1 = 10, b2 = 11, b3 = 12, b4 = 13, b5 = 14, b6 = 15, b7 = 16;
    long i;
    double t0 = now();
    for (i = 0; i < reps; ++i) CHAINS16(MULADD);
    double t = now() - t0;
    sink = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + b0 + b1 + b2 + b3 + b4 + b5 + b6 + b7;
    return t / (32.0 * reps);  /* seconds per flop */
}

static double dependent(long reps)
{
    double m = seed_m, c = seed_c, a0 = 1;
    long i;
    double t0 = now();
    for (i = 0; i < reps; ++i) { MULADD(a0); MULADD(a0); MULADD(a0); MULADD(a0); }
    double t = now() - t0;
    sink = a0;
    return t / (8.0 * reps);
}

static double division(long reps)
{
    double c = seed_two, a0 = 1, a1 = 2, a2 = 4, a3 = 0.5, a4 = 1, a5 = 2, a6 = 4, a7 = 0.5;
    long i;
    double t0 = now();
    for (i = 0; i < reps; ++i) CHAINS(DIVIDE);
    double t = now() - t0;
    sink = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7;
    return t / (8.0 * reps);
}

static double root(long reps)
{
    /* the chains approach 1 from above and stay normal, inexact values */
    double s = seed_two, a0 = s, a1 = s + 1, a2 = s + 2, a3 = s + 3, a4 = s + 4, a5 = s + 5,
           a6 = s + 6, a7 = s + 7;
    long i;
    double t0 = now();
    for (i = 0; i < reps; ++i) {
        CHAINS(ROOT);
        if ((i & 31) == 31) { a0 += s; a1 += s; a2 += s; a3 += s; a4 += s; a5 += s; a6 += s; a7 += s; }
    }
    double t = now() - t0;
    sink = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7 + seed_one;
    return t / (8.0 * reps);
}

static void time_rates(long reps)
{
    printf("{\"muladd_independent_gflops\": %.6g, \"muladd_dependent_gflops\": %.6g, "
           "\"div_ns\": %.6g, \"sqrt_ns\": %.6g}\n",
           1e-9 / best_of(independent, reps), 1e-9 / best_of(dependent, reps),
           1e9 * best_of(division, reps / 4), 1e9 * best_of(root, reps / 4));
}

int main(int argc, char **argv)
{
    if (argc >= 3 && !strcmp(argv[1], "rates")) {
        time_rates(atol(argv[2]));
        return 0;
    }
#ifdef EOM_FOLDED
    if (argc == 3 && !strcmp(argv[1], "folded")) {
        time_core(NULL, atol(argv[2]));
        return 0;
    }
#else
    if (argc == 3 + EOM_N_PARAMETERS && !strcmp(argv[1], "core")) {
        double p[EOM_N_PARAMETERS];
        int k;
        for (k = 0; k < EOM_N_PARAMETERS; ++k) p[k] = strtod(argv[3 + k], NULL);
        time_core(p, atol(argv[2]));
        return 0;
    }
#endif
    fprintf(stderr, "usage: timing rates REPS | core REPS P1 ... (the parameter record) | folded REPS\n");
    return 2;
}
