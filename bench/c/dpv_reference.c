/*
 * Plain C reference for one thesis DPV evaluation: the 6-10-2 network of examples/thesis/dpv.xml
 * (6 sensory + 1 bias inputs, 10 tanh hidden, 2 tanh outputs, forward and recurrent edges as in
 * the file) driving the NEAT double pole cart (RK4, h = 0.01 s, two steps per action) for up to
 * 100,000 steps. It is the yardstick of bench/double_pole_speed.py.
 *
 * Input file (raw float64, native order): Wf[19*19], Wr[19*19] (row = receiving neuron),
 * tau[19], theta1, max_steps, track_limit, repeats.
 * Output (stdout): balanced steps, the final state, then the best wall time in seconds.
 *
 *   gcc -O2 -o dpv_reference dpv_reference.c -lm
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define N 19
#define N_SENSORY 6
#define N_INPUT 7   /* sensory + bias */
#define H0 7
#define H1 17       /* hidden neurons H0 .. H1-1 */
#define O0 17
#define O1 19       /* output neurons O0 .. O1-1 */

static const double GRAVITY = -9.8, MASS_CART = 1.0, MASS_POLE_1 = 0.1, HALF_LENGTH_1 = 0.5;
static const double MASS_POLE_2 = 0.01, HALF_LENGTH_2 = 0.05, MUP = 0.000002;
static const double FORCE_MAG = 10.0, H = 0.01, FAILURE_ANGLE = 0.628329;

static void accelerations(double f, double t1, double w1, double t2, double w2, double *xacc,
                          double *a1, double *a2)
{
    double c1 = cos(t1), s1 = sin(t1), c2 = cos(t2), s2 = sin(t2);
    double gs1 = GRAVITY * s1, gs2 = GRAVITY * s2;
    double ml1 = HALF_LENGTH_1 * MASS_POLE_1, ml2 = HALF_LENGTH_2 * MASS_POLE_2;
    double fr1 = MUP * w1 / ml1, fr2 = MUP * w2 / ml2;
    double fi1 = ml1 * w1 * w1 * s1 + 0.75 * MASS_POLE_1 * c1 * (fr1 + gs1);
    double fi2 = ml2 * w2 * w2 * s2 + 0.75 * MASS_POLE_2 * c2 * (fr2 + gs2);
    double mi1 = MASS_POLE_1 * (1.0 - 0.75 * c1 * c1);
    double mi2 = MASS_POLE_2 * (1.0 - 0.75 * c2 * c2);
    *xacc = (f + fi1 + fi2) / (mi1 + mi2 + MASS_CART);
    *a1 = -0.75 * (*xacc * c1 + gs1 + fr1) / HALF_LENGTH_1;
    *a2 = -0.75 * (*xacc * c2 + gs2 + fr2) / HALF_LENGTH_2;
}

static void rk4_step(double *s, double f, double h)
{
    double x = s[0], v = s[1], t1 = s[2], w1 = s[3], t2 = s[4], w2 = s[5], hh = 0.5 * h;
    double a_1, b_1, c_1, a_2, b_2, c_2, a_3, b_3, c_3, a_4, b_4, c_4;
    accelerations(f, t1, w1, t2, w2, &a_1, &b_1, &c_1);
    double v2 = v + hh * a_1, w12 = w1 + hh * b_1, w22 = w2 + hh * c_1;
    accelerations(f, t1 + hh * w1, w12, t2 + hh * w2, w22, &a_2, &b_2, &c_2);
    double v3 = v + hh * a_2, w13 = w1 + hh * b_2, w23 = w2 + hh * c_2;
    accelerations(f, t1 + hh * w12, w13, t2 + hh * w22, w23, &a_3, &b_3, &c_3);
    double v4 = v + h * a_3, w14 = w1 + h * b_3, w24 = w2 + h * c_3;
    accelerations(f, t1 + h * w13, w14, t2 + h * w23, w24, &a_4, &b_4, &c_4);
    double h6 = h / 6.0;
    s[0] = x + h6 * (v + 2.0 * (v2 + v3) + v4);
    s[1] = v + h6 * (a_1 + 2.0 * (a_2 + a_3) + a_4);
    s[2] = t1 + h6 * (w1 + 2.0 * (w12 + w13) + w14);
    s[3] = w1 + h6 * (b_1 + 2.0 * (b_2 + b_3) + b_4);
    s[4] = t2 + h6 * (w2 + 2.0 * (w22 + w23) + w24);
    s[5] = w2 + h6 * (c_1 + 2.0 * (c_2 + c_3) + c_4);
}

/* v[r0..r1) += W[r0..r1, c0..c1) y[c0..c1) */
static void add_block(const double *w, int r0, int r1, int c0, int c1, double *v, const double *y)
{
    for (int k = r0; k < r1; k++) {
        double acc = 0.0;
        for (int j = c0; j < c1; j++)
            acc += w[k * N + j] * y[j];
        v[k] += acc;
    }
}

static long episode(const double *wf, const double *wr, const double *tau, double theta1,
                    long max_steps, double track_limit, double *s)
{
    static const double scale[6] = {4.8, 2.0, 0.52, 2.0, 0.52, 2.0};
    double v[N] = {0}, y[N] = {0};
    for (int i = 0; i < 6; i++)
        s[i] = 0.0;
    s[2] = theta1;
    for (long t = 0; t < max_steps; t++) {
        /* slot 0: input layer, linear; the bias neuron outputs 1 */
        for (int k = 0; k < N_SENSORY; k++) {
            v[k] += s[k] / scale[k];
            y[k] = v[k];
            v[k] *= tau[k];
        }
        for (int k = N_SENSORY; k < N_INPUT; k++)
            y[k] = 1.0;
        /* slot 1: forward input -> hidden, output */
        add_block(wf, H0, O1, 0, N_INPUT, v, y);
        /* slot 2: hidden tanh */
        for (int k = H0; k < H1; k++) {
            y[k] = tanh(v[k]);
            v[k] *= tau[k];
        }
        /* slot 3: forward hidden -> output */
        add_block(wf, O0, O1, H0, H1, v, y);
        /* slot 4: output tanh */
        for (int k = O0; k < O1; k++) {
            y[k] = tanh(v[k]);
            v[k] *= tau[k];
        }
        /* slot 5: every recurrent edge (zero weights on the diagonal) */
        add_block(wr, 0, N_INPUT, 0, N, v, y);
        add_block(wr, H0, H1, H0, N, v, y);
        add_block(wr, O0, O1, O0, N, v, y);
        double f = y[O0] >= y[O0 + 1] ? FORCE_MAG : -FORCE_MAG;
        rk4_step(s, f, H);
        rk4_step(s, f, H);
        if (fabs(s[0]) > track_limit || fabs(s[2]) > FAILURE_ANGLE || fabs(s[4]) > FAILURE_ANGLE)
            return t;
    }
    return max_steps;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s INPUT.f64\n", argv[0]);
        return 2;
    }
    double buf[2 * N * N + N + 4];
    FILE *fp = fopen(argv[1], "rb");
    if (!fp || fread(buf, sizeof(double), 2 * N * N + N + 4, fp) != 2 * N * N + N + 4) {
        fprintf(stderr, "%s: cannot read %d float64 values\n", argv[1], 2 * N * N + N + 4);
        return 2;
    }
    fclose(fp);
    const double *wf = buf, *wr = buf + N * N, *tau = buf + 2 * N * N, *rest = tau + N;
    double theta1 = rest[0], track_limit = rest[2];
    long max_steps = (long)rest[1], repeats = (long)rest[3];
    double s[6], best = 1e30;
    long steps = 0;
    for (long r = 0; r < repeats; r++) {
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        steps = episode(wf, wr, tau, theta1, max_steps, track_limit, s);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double dt = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
        if (dt < best)
            best = dt;
    }
    printf("%ld\n%.17g %.17g %.17g %.17g %.17g %.17g\n%.9f\n", steps, s[0], s[1], s[2], s[3],
           s[4], s[5], best);
    return 0;
}
