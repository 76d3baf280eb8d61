/* Careful hand-written C of the benchmark workload as an 8-lane SIMD batch, the
 * way a person would write a robustness sweep over initial poses: the model and
 * the RK4 of careful.c (BFLBC + composite compensation + NDOB + circle + "paper"
 * slip, `continuous` mode), 8 runs at a time in lane arrays double X[5][8], every
 * step one `#pragma omp simd` loop over the lanes, so GCC calls glibc's libmvec
 * (_ZGVeN8v_sin, _ZGVeN8v_cos, _ZGVeN8v_exp, _ZGVeN8vv_atan2) on zmm registers.
 *
 * Build (its own translation unit; link WITHOUT -ffast-math so crtfastmath.o,
 * which would set FTZ/DAZ for the whole process, is not linked in):
 *   cc -O3 -march=native -mprefer-vector-width=512 -ffast-math -fopenmp-simd \
 *      -fno-builtin-sin -fno-builtin-cos -fPIC -c careful_batch.c -o careful_batch.o
 *   cc -shared careful_batch.o -o careful_batch.so -lm      (libm.so pulls in libmvec)
 * -fno-builtin-sin/cos: GCC 12 otherwise merges sin(th), cos(th) into one cexpi
 * (sincos) call before the vectoriser, which cannot vectorise that (no simd clone
 * for it) and leaves the whole lane loop scalar; with them, each maps to its clone.
 *
 * careful_batch(X0, p, n_points, n_runs, k_first, metrics):
 *   X0: n_runs x 5 run-major (x, y, theta, z_x, z_y); p: ONE parameter vector shared
 *   by all runs (benchmarks/layout.py NAMES order; k1, k2, k3, use_bflbc, compensate,
 *   path_vx, path_vy ignored); n_runs a multiple of 8; metrics: n_runs x 6 run-major,
 *   (peak |v|, peak |w|, |e_D|, |e_L|, |e_theta| at the last grid point, RMS of
 *   sqrt(e_D^2 + e_L^2) over grid points k >= k_first). Nothing per grid point is
 *   stored. Returns 0, or -1 for bad sizes / no memory.
 * Besides what careful.c shares and hoists, the reference (which depends on t only)
 * is tabulated once per call at the 2 n_points - 1 stage times and read by all
 * runs; atan2 only at the last grid point (final |e_theta|). */
#include <math.h>
#include <stdlib.h>

enum { R, K1, K2, K3, KD, KL, KTH, TT, EE, SLOPE, LL, CX, CY, SCALE, BFL, COMP,
       PX0, PY0, PVX, PVY, PRAD, POM, PPH, DT };

#define W 8

/* Reference at one stage time, one cache line: x_d, y_d, cos/sin theta_d, v_r,
 * kL v_r, w_r, kD (1 - exp(-t/T)). */
typedef struct { double xd, yd, cd, sd, vr, klvr, wr, ramp; } Ref;

typedef struct { double a, ek, k, kth, l, cx, cy, r, inv_r, sv, sw; } Consts;

/* The closed-loop rate of one lane (careful.c's stage). */
static inline __attribute__((always_inline)) void rate(
    double x, double y, double th, double zx, double zy, const Ref *rf, const Consts *q,
    double *f0, double *f1, double *f2, double *f3, double *f4,
    double *u0o, double *u1o, double *eDo, double *eLo, double *ceo, double *seo) {
    double c = cos(th), s = sin(th);
    double ex = rf->xd - x, ey = rf->yd - y;
    double eD = c * ex + s * ey, eL = c * ey - s * ex;
    double ce = rf->cd * c + rf->sd * s, se = rf->sd * c - rf->cd * s;
    double e = exp(fmin(fmax(q->a * eD, -350.0), 350.0));   /* minpd/maxpd here */
    double n = q->ek * (e * e - 1.0) / ((e + q->k) * (1.0 + q->k * e));
    double u0 = rf->ramp * n + rf->vr * ce;
    double u1 = rf->wr + rf->klvr * eL + q->kth * se;
    double dhx = zx + q->l * x, dhy = zy + q->l * y;
    double cdx = q->cx * dhx, cdy = q->cy * dhy;
    u0 -= c * cdx + s * cdy;
    u1 += (s * cdx - c * cdy) * q->inv_r;
    double gx = c * u0 - q->r * s * u1, gy = s * u0 + q->r * c * u1;
    /* tanh(u) = 1 - 2/(1 + e^{2u}), 2u clamped to +-40 (tanh(+-20) == +-1 in double) */
    double a0 = fmin(fmax(2.0 * u0, -40.0), 40.0), a1 = fmin(fmax(2.0 * u1, -40.0), 40.0);
    double dv = q->sv * (1.0 - 2.0 / (1.0 + exp(a0)));
    double dw = q->sw * (1.0 - 2.0 / (1.0 + exp(a1)));
    *f0 = gx + (dv * c + dw * s);
    *f1 = gy + (dv * s - dw * c);
    *f2 = u1;
    *f3 = -q->l * (dhx + gx);
    *f4 = -q->l * (dhy + gy);
    *u0o = u0; *u1o = u1; *eDo = eD; *eLo = eL; *ceo = ce; *seo = se;
}

int careful_batch(const double *X0, const double *p, long n_points, long n_runs, long k_first,
                  double *metrics) {
    if (n_points < 1 || n_runs < 0 || n_runs % W) return -1;
    const long n_ref = 2 * (n_points - 1) + 1;
    Ref *tab = aligned_alloc(64, ((n_ref * sizeof(Ref) + 63) / 64) * 64);
    if (!tab) return -1;
    const double dt = p[DT], hdt = 0.5 * dt, dt6 = dt / 6.0;
    {   /* the reference, once per stage time for all runs */
        const double rad = p[PRAD], om = p[POM], ro = rad * om, roo = ro * om;
        const double inv_t = 1.0 / p[TT], kd = p[KD], kl = p[KL];
#pragma omp simd
        for (long j = 0; j < n_ref; ++j) {
            double t = (j >> 1) * dt + (j & 1) * hdt;
            double ang = om * t + p[PPH], c = cos(ang), s = sin(ang);
            double dx = ro * s, dy = -ro * c, ddx = roo * c, ddy = roo * s;
            double sq = dx * dx + dy * dy, vr = sqrt(sq), inv_vr = 1.0 / vr;
            tab[j].xd = p[PX0] - rad * c;
            tab[j].yd = p[PY0] - rad * s;
            tab[j].cd = dx * inv_vr;
            tab[j].sd = dy * inv_vr;
            tab[j].vr = vr;
            tab[j].klvr = kl * vr;
            tab[j].wr = (dx * ddy - dy * ddx) / sq;
            tab[j].ramp = kd * (1.0 - exp(-t * inv_t));
        }
    }
    Consts q;
    {
        double cen = 2.0 / p[SLOPE] * atanh(sqrt(1.0 - 2.0 / (p[EE] * p[SLOPE])));
        q.a = p[SLOPE]; q.k = exp(p[SLOPE] * cen); q.ek = p[EE] * q.k; q.kth = p[KTH];
        q.l = p[LL]; q.cx = p[CX]; q.cy = p[CY]; q.r = p[R]; q.inv_r = 1.0 / p[R];
        q.sv = p[SCALE]; q.sw = 0.2 * p[SCALE];
    }
    const long count = n_points - (k_first < 0 ? 0 : k_first);
    for (long g = 0; g < n_runs; g += W) {
        double X[5][W] __attribute__((aligned(64)));
        double pv[W] __attribute__((aligned(64))), pw[W] __attribute__((aligned(64)));
        double ss[W] __attribute__((aligned(64)));
        for (int l = 0; l < W; ++l) {
            for (int i = 0; i < 5; ++i) X[i][l] = X0[(g + l) * 5 + i];
            pv[l] = pw[l] = ss[l] = 0.0;
        }
        for (long k = 0; k + 1 < n_points; ++k) {
            const Ref *r0 = tab + 2 * k, *rh = r0 + 1, *r1 = r0 + 2;
            const double wgt = k >= k_first ? 1.0 : 0.0;
#pragma omp simd
            for (int l = 0; l < W; ++l) {
                double x = X[0][l], y = X[1][l], th = X[2][l], zx = X[3][l], zy = X[4][l];
                double f0, f1, f2, f3, f4, u0, u1, eD, eL, ce, se;
                /* stage 1 (grid point k): also the metrics */
                rate(x, y, th, zx, zy, r0, &q, &f0, &f1, &f2, &f3, &f4, &u0, &u1, &eD, &eL,
                     &ce, &se);
                pv[l] = fmax(pv[l], fabs(u0));
                pw[l] = fmax(pw[l], fabs(u1));
                ss[l] += wgt * (eD * eD + eL * eL);
                double a0 = f0, a1 = f1, a2 = f2, a3 = f3, a4 = f4;
                /* stage 2 */
                rate(x + hdt * f0, y + hdt * f1, th + hdt * f2, zx + hdt * f3, zy + hdt * f4,
                     rh, &q, &f0, &f1, &f2, &f3, &f4, &u0, &u1, &eD, &eL, &ce, &se);
                a0 += 2.0 * f0; a1 += 2.0 * f1; a2 += 2.0 * f2; a3 += 2.0 * f3; a4 += 2.0 * f4;
                /* stage 3 */
                rate(x + hdt * f0, y + hdt * f1, th + hdt * f2, zx + hdt * f3, zy + hdt * f4,
                     rh, &q, &f0, &f1, &f2, &f3, &f4, &u0, &u1, &eD, &eL, &ce, &se);
                a0 += 2.0 * f0; a1 += 2.0 * f1; a2 += 2.0 * f2; a3 += 2.0 * f3; a4 += 2.0 * f4;
                /* stage 4 */
                rate(x + dt * f0, y + dt * f1, th + dt * f2, zx + dt * f3, zy + dt * f4,
                     r1, &q, &f0, &f1, &f2, &f3, &f4, &u0, &u1, &eD, &eL, &ce, &se);
                X[0][l] = x + dt6 * (a0 + f0);
                X[1][l] = y + dt6 * (a1 + f1);
                X[2][l] = th + dt6 * (a2 + f2);
                X[3][l] = zx + dt6 * (a3 + f3);
                X[4][l] = zy + dt6 * (a4 + f4);
            }
        }
        {   /* the last grid point */
            const Ref *r0 = tab + 2 * (n_points - 1);
            const double wgt = n_points - 1 >= k_first ? 1.0 : 0.0;
#pragma omp simd
            for (int l = 0; l < W; ++l) {
                double f0, f1, f2, f3, f4, u0, u1, eD, eL, ce, se;
                rate(X[0][l], X[1][l], X[2][l], X[3][l], X[4][l], r0, &q, &f0, &f1, &f2, &f3,
                     &f4, &u0, &u1, &eD, &eL, &ce, &se);
                double *m = metrics + (g + l) * 6;
                m[0] = fmax(pv[l], fabs(u0));
                m[1] = fmax(pw[l], fabs(u1));
                m[2] = fabs(eD);
                m[3] = fabs(eL);
                m[4] = fabs(atan2(se, ce));
                m[5] = sqrt((ss[l] + wgt * (eD * eD + eL * eL)) / (double)count);
            }
        }
    }
    free(tab);
    return 0;
}
