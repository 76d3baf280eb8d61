/* Hand-written C of the closed loop that wmrgen generates: the practical speed
 * limit for the benchmark. Same model and conventions as wmrgen.closed_loop in
 * `continuous` mode: RK4 of the whole closed loop (plant eq 1-4, BFLBC eq 6 or
 * BC eq 5, compensation eq 11-13, NDOB eq 8-9), signals recorded per grid
 * point in wmrgen.parameters.SIGNAL_NAMES order. Parameters in
 * wmrgen.parameters.PARAMETER_NAMES order. */
#include <math.h>

enum { R, K1, K2, K3, KD, KL, KTH, TT, EE, SLOPE, LL, CX, CY, SCALE, BFL, COMP,
       PX0, PY0, PVX, PVY, PRAD, POM, PPH, DT };

typedef struct { double x_d, y_d, th_d, v_r, w_r; } Ref;

static Ref reference(double t, const double *p) {
    double a = p[POM] * t + p[PPH], c = cos(a), s = sin(a);
    double dx = p[PVX] + p[PRAD] * p[POM] * s, dy = p[PVY] - p[PRAD] * p[POM] * c;
    double ddx = p[PRAD] * p[POM] * p[POM] * c, ddy = p[PRAD] * p[POM] * p[POM] * s;
    double sq = dx * dx + dy * dy;
    Ref r = {p[PX0] + p[PVX] * t - p[PRAD] * c, p[PY0] + p[PVY] * t - p[PRAD] * s,
             atan2(dy, dx), sqrt(sq), (dx * ddy - dy * ddx) / sq};
    return r;
}

static double logistic(double x) { return 0.5 * (1.0 + tanh(0.5 * x)); }

/* u = eta + compensate * mu d_hat; fills errors and e_D_norm when asked. */
static void control(double t, const double *X, const double *p, const Ref *ref,
                    double *u, double *e, double *n_out, double *dh_out) {
    double c = cos(X[2]), s = sin(X[2]);
    double dx = ref->x_d - X[0], dy = ref->y_d - X[1], dth = ref->th_d - X[2];
    double eD = c * dx + s * dy, eL = -s * dx + c * dy, eth = atan2(sin(dth), cos(dth));
    double E = p[EE], a = p[SLOPE];
    double cen = 2.0 / a * atanh(sqrt(1.0 - 2.0 / (E * a)));
    double n = E * (logistic(a * (eD - cen)) - logistic(-a * (eD + cen)));
    double ce = cos(eth), se = sin(eth);
    double v_bfl = p[KD] * (1.0 - exp(-t / p[TT])) * n + ref->v_r * ce;
    double w_bfl = ref->w_r + p[KL] * ref->v_r * eL + p[KTH] * se;
    double v_bc = p[K1] * eD + ref->v_r * ce;
    double w_bc = ref->w_r + p[K2] * ref->v_r * eL + p[K3] * ref->v_r * se;
    double dhx = X[3] + p[LL] * X[0], dhy = X[4] + p[LL] * X[1];
    double cdx = p[CX] * dhx, cdy = p[CY] * dhy, on = p[COMP];
    double div = on * p[R] + (1.0 - on);
    u[0] = p[BFL] * v_bfl + (1.0 - p[BFL]) * v_bc - on * (c * cdx + s * cdy);
    u[1] = p[BFL] * w_bfl + (1.0 - p[BFL]) * w_bc + on * (s * cdx - c * cdy) / div;
    if (e) { e[0] = eD; e[1] = eL; e[2] = eth; *n_out = n; dh_out[0] = dhx; dh_out[1] = dhy; }
}

static void rhs(double t, const double *X, const double *p, double *f) {
    Ref ref = reference(t, p);
    double u[2];
    control(t, X, p, &ref, u, 0, 0, 0);
    double c = cos(X[2]), s = sin(X[2]);
    double dv = p[SCALE] * tanh(u[0]), dw = p[SCALE] * 0.2 * tanh(u[1]);
    double xd = c * u[0] - p[R] * s * u[1] + dv * c + dw * s;
    double yd = s * u[0] + p[R] * c * u[1] + dv * s - dw * c;
    double gx = c * u[0] - p[R] * s * u[1], gy = s * u[0] + p[R] * c * u[1];
    f[0] = xd; f[1] = yd; f[2] = u[1];
    f[3] = -p[LL] * X[3] - p[LL] * (p[LL] * X[0] + gx);
    f[4] = -p[LL] * X[4] - p[LL] * (p[LL] * X[1] + gy);
}

static void signals(double t, const double *X, const double *p, double *y) {
    Ref ref = reference(t, p);
    double u[2], e[3], n, dh[2];
    control(t, X, p, &ref, u, e, &n, dh);
    double c = cos(X[2]), s = sin(X[2]);
    double dv = p[SCALE] * tanh(u[0]), dw = p[SCALE] * 0.2 * tanh(u[1]);
    double out[19] = {t, X[0], X[1], X[2], u[0], u[1], ref.x_d, ref.y_d, ref.th_d, ref.v_r,
                      ref.w_r, e[0], e[1], e[2], n, dv * c + dw * s, dv * s - dw * c, dh[0], dh[1]};
    for (int i = 0; i < 19; ++i) y[i] = out[i];
}

/* Simulate n_points grid points from X0 (x, y, theta, z_x, z_y); y: n_points x 19. */
void hand_simulate(const double *X0, const double *p, long n_points, double *y) {
    double X[5], k1[5], k2[5], k3[5], k4[5], tmp[5], dt = p[DT];
    for (int i = 0; i < 5; ++i) X[i] = X0[i];
    for (long k = 0; k < n_points; ++k) {
        double t = k * dt;
        signals(t, X, p, y + 19 * k);
        rhs(t, X, p, k1);
        for (int i = 0; i < 5; ++i) tmp[i] = X[i] + 0.5 * dt * k1[i];
        rhs(t + 0.5 * dt, tmp, p, k2);
        for (int i = 0; i < 5; ++i) tmp[i] = X[i] + 0.5 * dt * k2[i];
        rhs(t + 0.5 * dt, tmp, p, k3);
        for (int i = 0; i < 5; ++i) tmp[i] = X[i] + dt * k3[i];
        rhs(t + dt, tmp, p, k4);
        for (int i = 0; i < 5; ++i) X[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}
