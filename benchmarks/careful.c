/* Careful hand-written C of the benchmark workload (single run): what a capable
 * performance engineer would write for exactly one configuration of the closed
 * loop of hand_written.c, namely BFLBC law (eq 6) + composite compensation
 * (eq 11-13, compensate = 1) + NDOB (eq 8-9) + circle path + "paper" slip
 * disturbance, in `continuous` mode (classical RK4 of the whole loop).
 *
 * Build:  cc -O3 -march=native -fno-math-errno -fPIC -shared careful.c -o careful.so -lm
 * (IEEE arithmetic: no -ffast-math, so no reassociation, no FTZ/DAZ.)
 *
 * Same parameter vector as hand_written.c (benchmarks/layout.py NAMES); the
 * entries k1, k2, k3, use_bflbc, compensate, path_vx, path_vy are ignored (this
 * is the BFLBC + compensation + circle code only). Same numbers as hand_simulate
 * up to rounding; what differs is only how they are computed:
 *  - sin/cos(theta) once per RK4 stage (one sincos call), shared by the errors,
 *    the law, the compensation, the slip disturbance and the plant;
 *  - cos/sin(e_theta) = cos/sin(theta_d - theta) by the angle-difference identity
 *    from cos theta_d = dx_r/v_r, sin theta_d = dy_r/v_r, so the law needs neither
 *    atan2 nor another sincos; atan2 (theta_d and e_theta) only for the recorded
 *    signals, once per grid point;
 *  - the reference (one sincos, one exp, one sqrt) once per distinct time: t+dt/2
 *    for stages 2 and 3, and t+dt for stage 4, which is kept as stage 1 of the
 *    next step (times are k*dt and k*dt + dt/2);
 *  - the normaliser's two logistics from ONE exp: with q = exp(a e_D) and the
 *    hoisted K = exp(a c), c = (2/a) atanh(sqrt(1 - 2/(E a))),
 *      n = E (logistic(a(e_D - c)) - logistic(-a(e_D + c)))
 *        = E K (q^2 - 1) / ((q + K)(1 + K q)),  a e_D clamped to +-350 (where
 *    both logistics are already exactly 0 or 1 in double), one division;
 *  - tanh(u) of the disturbance as 1 - 2/(1 + exp(2u)) (exact limits at +-inf,
 *    absolute error of a few ulp, like tanh's own);
 *  - parameter-only constants hoisted (c, K, 1/r, 1/T, kL, scale, 0.2 scale, L,
 *    dt/2, dt/6), the NDOB rate as -L (d_hat + g) with d_hat = z + L p shared with
 *    the compensation;
 *  - the 19 signals of grid point k taken from RK4 stage 1 (no recomputation);
 *    no RK4 step after the last grid point.
 * Per RK4 step: 4 sincos(theta) + 12 exp in the stages, 2 sincos + 2 exp (+2 sqrt)
 * for the reference, 2 atan2 for the signals. */
#include <math.h>

enum { R, K1, K2, K3, KD, KL, KTH, TT, EE, SLOPE, LL, CX, CY, SCALE, BFL, COMP,
       PX0, PY0, PVX, PVY, PRAD, POM, PPH, DT };

/* Reference at one time: position, cos/sin of theta_d, v_r, w_r, kD (1 - exp(-t/T)). */
typedef struct { double xd, yd, dx, dy, cd, sd, vr, wr, ramp; } Ref;

/* Parameter-only constants. */
typedef struct {
    double rad, om, ph, x0, y0, kd, inv_t;              /* reference */
    double a, e, ek, k, kl, kth;                        /* law */
    double l, cx, cy, r, inv_r, sv, sw;                 /* observer, plant, disturbance */
} Consts;

static inline __attribute__((always_inline)) void reference(double t, const Consts *q, Ref *f) {
    double ang = q->om * t + q->ph, c = cos(ang), s = sin(ang);  /* one sincos */
    double ro = q->rad * q->om, roo = ro * q->om;
    double dx = ro * s, dy = -ro * c, ddx = roo * c, ddy = roo * s;
    double sq = dx * dx + dy * dy, vr = sqrt(sq), inv_vr = 1.0 / vr;
    f->xd = q->x0 - q->rad * c;
    f->yd = q->y0 - q->rad * s;
    f->dx = dx;
    f->dy = dy;
    f->cd = dx * inv_vr;
    f->sd = dy * inv_vr;
    f->vr = vr;
    f->wr = (dx * ddy - dy * ddx) / sq;
    f->ramp = q->kd * (1.0 - exp(-t * q->inv_t));
}

/* One closed-loop rate evaluation; with y != 0 also the 19 signals at time t. */
static inline __attribute__((always_inline)) void stage(const double *X, const Ref *rf,
                                                        const Consts *q, double *F,
                                                        double t, double *y) {
    double c = cos(X[2]), s = sin(X[2]);                 /* one sincos, shared */
    double ex = rf->xd - X[0], ey = rf->yd - X[1];
    double eD = c * ex + s * ey, eL = c * ey - s * ex;
    double ce = rf->cd * c + rf->sd * s;                  /* cos(theta_d - theta) */
    double se = rf->sd * c - rf->cd * s;                  /* sin(theta_d - theta) */
    double z = q->a * eD;
    z = z < -350.0 ? -350.0 : z > 350.0 ? 350.0 : z;      /* minsd/maxsd, not fmin/fmax calls */
    double e = exp(z);
    double n = q->ek * (e * e - 1.0) / ((e + q->k) * (1.0 + q->k * e));
    double v = rf->ramp * n + rf->vr * ce;
    double w = rf->wr + q->kl * rf->vr * eL + q->kth * se;
    double dhx = X[3] + q->l * X[0], dhy = X[4] + q->l * X[1];
    double cdx = q->cx * dhx, cdy = q->cy * dhy;
    double u0 = v - (c * cdx + s * cdy);
    double u1 = w + (s * cdx - c * cdy) * q->inv_r;
    double gx = c * u0 - q->r * s * u1, gy = s * u0 + q->r * c * u1;
    double dv = q->sv * (1.0 - 2.0 / (1.0 + exp(2.0 * u0)));   /* scale tanh(u0) */
    double dw = q->sw * (1.0 - 2.0 / (1.0 + exp(2.0 * u1)));   /* 0.2 scale tanh(u1) */
    double ddx = dv * c + dw * s, ddy = dv * s - dw * c;
    F[0] = gx + ddx;
    F[1] = gy + ddy;
    F[2] = u1;
    F[3] = -q->l * (dhx + gx);
    F[4] = -q->l * (dhy + gy);
    if (y) {
        y[0] = t; y[1] = X[0]; y[2] = X[1]; y[3] = X[2]; y[4] = u0; y[5] = u1;
        y[6] = rf->xd; y[7] = rf->yd; y[8] = atan2(rf->dy, rf->dx); y[9] = rf->vr;
        y[10] = rf->wr; y[11] = eD; y[12] = eL; y[13] = atan2(se, ce); y[14] = n;
        y[15] = ddx; y[16] = ddy; y[17] = dhx; y[18] = dhy;
    }
}

static void constants(const double *p, Consts *q) {
    q->rad = p[PRAD]; q->om = p[POM]; q->ph = p[PPH]; q->x0 = p[PX0]; q->y0 = p[PY0];
    q->kd = p[KD]; q->inv_t = 1.0 / p[TT];
    q->a = p[SLOPE]; q->e = p[EE];
    double cen = 2.0 / p[SLOPE] * atanh(sqrt(1.0 - 2.0 / (p[EE] * p[SLOPE])));
    q->k = exp(p[SLOPE] * cen); q->ek = p[EE] * q->k;
    q->kl = p[KL]; q->kth = p[KTH];
    q->l = p[LL]; q->cx = p[CX]; q->cy = p[CY]; q->r = p[R]; q->inv_r = 1.0 / p[R];
    q->sv = p[SCALE]; q->sw = 0.2 * p[SCALE];
}

/* Simulate n_points grid points from X0 (x, y, theta, z_x, z_y); y: n_points x 19. */
void careful_simulate(const double *X0, const double *p, long n_points, double *y) {
    if (n_points <= 0) return;
    Consts q;
    constants(p, &q);
    const double dt = p[DT], hdt = 0.5 * dt, dt6 = dt / 6.0;
    double X[5], T[5], k1[5], k2[5], k3[5], k4[5];
    for (int i = 0; i < 5; ++i) X[i] = X0[i];
    Ref r0, rh;
    reference(0.0, &q, &r0);
    for (long k = 0; k + 1 < n_points; ++k) {
        double t = k * dt, t1 = (k + 1) * dt;
        stage(X, &r0, &q, k1, t, y + 19 * k);
        reference(t + hdt, &q, &rh);
        for (int i = 0; i < 5; ++i) T[i] = X[i] + hdt * k1[i];
        stage(T, &rh, &q, k2, 0.0, 0);
        for (int i = 0; i < 5; ++i) T[i] = X[i] + hdt * k2[i];
        stage(T, &rh, &q, k3, 0.0, 0);
        reference(t1, &q, &r0);                           /* stage 4 now, stage 1 next */
        for (int i = 0; i < 5; ++i) T[i] = X[i] + dt * k3[i];
        stage(T, &r0, &q, k4, 0.0, 0);
        for (int i = 0; i < 5; ++i) X[i] += dt6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    long k = n_points - 1;
    stage(X, &r0, &q, k1, k * dt, y + 19 * k);
}
