/* The reference stepping of SPEC §4 written in plain C, as the yardstick for ehsa's
 * numba core (src/ehsa/core/stepping.py) with the reference first-order spool: same
 * blocks, same order, same metrics (the summary the core computes on every step).
 *
 * Two builds (bench_core.py makes both):
 * - same work (`cc -O3`): the friction law chosen at run time and the traces recorded,
 *   as the unspecialised core did;
 * - the limit (`cc -O3 -march=native -DLIMIT`): the stick-slip law fixed at compile
 *   time, no traces and the step command read as the constant it is: the least a
 *   loop of this stepping can do.
 *
 * Usage: stepping STEPS EVERY REPEATS MODEL STOP_RULE COM FR dt
 *                 GAP CorMax GM KFS TS XSM GP GQ PS FSJ FDJ CHV eta_opp eta_aid AJ MJ CJ XJM
 * Prints: best seconds per run, final_error, sign-change index, rest index, reversals,
 * friction work, the step response's rise start and end, overshoot, settling index and
 * peak speed. Built by bench_core.py with `cc -O3`.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#ifdef LIMIT  /* the step command and constant load at their one value: no per-step arrays read */
#define AT(signal, i) ((signal)[0])
#else
#define AT(signal, i) ((signal)[i])
#endif

enum { NONE = 0, STICK_SLIP = 1, LOAD_SENSITIVE = 2, DISCONTINUOUS = 3, HYPERVISCOUS = 4 };
enum { CHANNELS = 10 };

typedef struct { double GAP, CorMax, GM, KFS, TS, XSM, GP, GQ, PS;
                 double FSJ, FDJ, CHV, eta_opp, eta_aid, AJ, MJ, CJ, XJM; } Coeffs;
typedef struct { double final_error, work, overshoot, peak_speed;
                 long sign_change, rest, reversals, diverged, rise_start, rise_end, settled; } Metrics;

/* max and min as compare-and-select, as numba compiles Python's (fmax/fmin also order NaNs) */
static double larger(double a, double b) { return a > b ? a : b; }
static double smaller(double a, double b) { return a < b ? a : b; }
static double clamp(double x, double lo, double hi) { return smaller(larger(x, lo), hi); }
static double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

static double coulomb(double v, double fatt, double fs, double fd) {
    if (v != 0.0) return fd * sgn(v);
    if (fabs(fatt) <= fs) return fatt;
    return fs * sgn(fatt);
}

static double friction(int model, double v, double fatt, double fr, const Coeffs *c) {
#ifdef LIMIT
    (void)model; (void)fr;
    return coulomb(v, fatt, c->FSJ, c->FDJ);
#endif
    switch (model) {
    case STICK_SLIP: return coulomb(v, fatt, c->FSJ, c->FDJ);
    case LOAD_SENSITIVE: {
        double d = v != 0.0 ? sgn(v) : sgn(fatt);
        double dF = fr * d > 0.0 ? (1.0 / c->eta_opp - 1.0) * fabs(fr) : (1.0 - c->eta_aid) * fabs(fr);
        return coulomb(v, fatt, c->FSJ + dF, c->FDJ + dF);
    }
    case DISCONTINUOUS: return c->FDJ * sgn(v);
    case HYPERVISCOUS: return clamp(c->CHV * v, -c->FDJ, c->FDJ);
    default: return 0.0;
    }
}

static Metrics run(const double *com, const double *fr, long n, long every, double dt,
                   int model, int stop_rule, const Coeffs *c, double *traces) {
    double xs = 0.0, xj = 0.0, v = 0.0, last_err = 0.0, power = 0.0;
    long row = 0, next_row = 0, sign_change = -1, rest_start = 0, reversals = 0, diverged = -1;
    double x0 = xj, target = com[n], way = target != x0 ? 1.0 / (target - x0) : 0.0;
    double band = 0.02 * fabs(target - x0), overshoot = 0.0, peak_speed = 0.0;
    long rise_start = -1, rise_end = -1, settled = 0;
#ifdef LIMIT
    (void)every; (void)traces; (void)row; (void)next_row;
#endif
    for (long i = 0; i <= n; i++) {
        double err = AT(com, i) - xj;
        if (sign_change < 0 && err * last_err < 0.0) sign_change = i;
        if (err != 0.0) last_err = err;
        if (v != 0.0) rest_start = i + 1;
        double covered = (xj - x0) * way;
        if (rise_start < 0 && covered >= 0.1) rise_start = i;
        if (rise_end < 0 && covered >= 0.9) rise_end = i;
        overshoot = larger(overshoot, covered - 1.0);
        if (fabs(xj - target) > band) settled = i + 1;
        peak_speed = larger(peak_speed, fabs(v));

        double cor = clamp(c->GAP * err, -c->CorMax, c->CorMax);
        double xs_next = clamp(xs + dt * (c->GM / c->KFS * cor - xs) / c->TS, -c->XSM, c->XSM);
        double p12 = clamp(c->GP * (xs_next - c->AJ * v / c->GQ), -c->PS, c->PS);
        double fatt = c->AJ * p12 - AT(fr, i) - c->CJ * v;
        int pressed = v == 0.0 && ((xj >= c->XJM && fatt > 0.0) || (xj <= -c->XJM && fatt < 0.0));
        double ff = pressed ? 0.0 : friction(model, v, fatt, AT(fr, i), c);

#ifndef LIMIT
        if (i == next_row || i == n) {
            double *r = traces + row * CHANNELS;
            r[0] = com[i]; r[1] = xj; r[2] = v; r[3] = xs; r[4] = p12;
            r[5] = c->AJ * v; r[6] = cor; r[7] = fr[i]; r[8] = fatt; r[9] = ff;
            row++;
            next_row += every;
        }
#endif
        if (i == n) break;

        double v_next = v + dt * (fatt - ff) / c->MJ;
        if (!isfinite(v_next)) { diverged = i; break; }
        if (stop_rule && v != 0.0 && v_next * v <= 0.0) v_next = 0.0;
        double xj_next = xj + dt * v_next;
        if (xj_next > c->XJM) { xj_next = c->XJM; v_next = smaller(v_next, 0.0); }
        else if (xj_next < -c->XJM) { xj_next = -c->XJM; v_next = larger(v_next, 0.0); }

        if (v * v_next < 0.0) reversals++;
        power += ff * v;
        xs = xs_next; xj = xj_next; v = v_next;
    }
    Metrics m = { target - xj, power * dt, way != 0.0 ? overshoot : 0.0, peak_speed, sign_change,
                  v == 0.0 ? rest_start : -1, reversals, diverged, rise_start, rise_end, settled };
    return m;
}

int main(int argc, char **argv) {
    if (argc != 27) { fprintf(stderr, "stepping: expected 26 arguments\n"); return 2; }
    long n = atol(argv[1]), every = atol(argv[2]), repeats = atol(argv[3]);
    int model = atoi(argv[4]), stop_rule = atoi(argv[5]);
    double com_value = atof(argv[6]), fr_value = atof(argv[7]), dt = atof(argv[8]);
    double *p = malloc(18 * sizeof *p);
    for (int j = 0; j < 18; j++) p[j] = atof(argv[9 + j]);
    Coeffs c = { p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8],
                 p[9], p[10], p[11], p[12], p[13], p[14], p[15], p[16], p[17] };
    double *com = malloc((n + 1) * sizeof *com), *fr = malloc((n + 1) * sizeof *fr);
    for (long i = 0; i <= n; i++) { com[i] = com_value; fr[i] = fr_value; }
    long rows = n / every + 1 + (n % every ? 1 : 0);
    double best = INFINITY;
    Metrics m = {0};
    for (long k = 0; k < repeats; k++) {
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        double *traces = malloc(rows * CHANNELS * sizeof *traces);
        m = run(com, fr, n, every, dt, model, stop_rule, &c, traces);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        free(traces);
        double s = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
        if (s < best) best = s;
    }
    printf("%.9g %.17g %ld %ld %ld %.17g %ld %ld %.17g %ld %.17g\n", best, m.final_error, m.sign_change,
           m.rest, m.reversals, m.work, m.rise_start, m.rise_end, m.overshoot, m.settled, m.peak_speed);
    return 0;
}
