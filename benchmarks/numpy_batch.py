"""Baseline: the closed loop as numpy RK4 vectorised over a whole batch.

What a user would write to simulate many initial poses at once without code
generation: every operation acts on arrays of shape (batch,). Same model and
conventions as wmrgen's ``continuous`` mode (plant eq 1-4, BFLBC eq 6 or BC
eq 5, compensation eq 11-13, NDOB eq 8-9). Returns the final states and the
metrics the sweep reports, as running reductions (no per-step storage).
"""

from __future__ import annotations

import numpy as np

from layout import NAMES as P


def _reference(t, q):
    a = q["path_omega"] * t + q["path_phase"]
    c, s = np.cos(a), np.sin(a)
    R, om = q["path_radius"], q["path_omega"]
    dx, dy = q["path_vx"] + R * om * s, q["path_vy"] - R * om * c
    ddx, ddy = R * om * om * c, R * om * om * s
    sq = dx * dx + dy * dy
    return (q["path_x0"] + q["path_vx"] * t - R * c, q["path_y0"] + q["path_vy"] * t - R * s,
            np.arctan2(dy, dx), np.sqrt(sq), (dx * ddy - dy * ddx) / sq)


def _control(t, X, q):
    x_d, y_d, th_d, v_r, w_r = _reference(t, q)
    c, s = np.cos(X[2]), np.sin(X[2])
    dx, dy, dth = x_d - X[0], y_d - X[1], th_d - X[2]
    e_D, e_L = c * dx + s * dy, -s * dx + c * dy
    e_th = np.arctan2(np.sin(dth), np.cos(dth))
    E, a = q["E"], q["slope"]
    centre = 2 / a * np.arctanh(np.sqrt(1 - 2 / (E * a)))
    n = E * 0.5 * (np.tanh(0.5 * a * (e_D - centre)) + np.tanh(0.5 * a * (e_D + centre)))
    ce, se = np.cos(e_th), np.sin(e_th)
    b = q["use_bflbc"]
    v = b * (q["kD"] * (1 - np.exp(-t / q["T"])) * n + v_r * ce) + (1 - b) * (q["k1"] * e_D + v_r * ce)
    w = b * (w_r + q["kL"] * v_r * e_L + q["ktheta"] * se) + (1 - b) * (
        w_r + q["k2"] * v_r * e_L + q["k3"] * v_r * se)
    dhx, dhy = X[3] + q["L"] * X[0], X[4] + q["L"] * X[1]
    on = q["compensate"]
    cdx, cdy = q["cx"] * dhx, q["cy"] * dhy
    v = v - on * (c * cdx + s * cdy)
    w = w + on * (s * cdx - c * cdy) / (on * q["r"] + 1 - on)
    return v, w, c, s, (e_D, e_L, e_th, dhx, dhy)


def _rate(t, X, q):
    v, w, c, s, _ = _control(t, X, q)
    dv, dw = q["disturbance_scale"] * np.tanh(v), q["disturbance_scale"] * 0.2 * np.tanh(w)
    gx, gy = c * v - q["r"] * s * w, s * v + q["r"] * c * w
    L = q["L"]
    return np.stack([gx + dv * c + dw * s, gy + dv * s - dw * c, w,
                     -L * X[3] - L * (L * X[0] + gx), -L * X[4] - L * (L * X[1] + gy)])


def simulate_batch(p: np.ndarray, poses: np.ndarray, n_points: int) -> dict[str, np.ndarray]:
    """RK4 of ``len(poses)`` runs sharing parameters ``p`` (layout.NAMES), poses (B, 3)."""
    q = dict(zip(P, p))
    dt = q["dt"]
    X = np.vstack([poses.T, -q["L"] * poses[:, 0], -q["L"] * poses[:, 1]])
    t_end = (n_points - 1) * dt
    peak_v = np.zeros(len(poses))
    peak_w = np.zeros(len(poses))
    sum_sq, count = np.zeros(len(poses)), 0
    for k in range(n_points):
        t = k * dt
        v, w, c, s, (e_D, e_L, e_th, _, _) = _control(t, X, q)
        peak_v = np.maximum(peak_v, np.abs(v))
        peak_w = np.maximum(peak_w, np.abs(w))
        if t >= t_end - 10.0 - 1e-9:
            sum_sq += e_D**2 + e_L**2
            count += 1
        if k == n_points - 1:
            break
        k1 = _rate(t, X, q)
        k2 = _rate(t + dt / 2, X + dt / 2 * k1, q)
        k3 = _rate(t + dt / 2, X + dt / 2 * k2, q)
        k4 = _rate(t + dt, X + dt * k3, q)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return {"X": X, "peak_abs_v": peak_v, "peak_abs_w": peak_w,
            "final_abs_e_D": np.abs(e_D), "final_abs_e_L": np.abs(e_L),
            "final_abs_e_theta": np.abs(e_th), "rms_pos_err_last10s": np.sqrt(sum_sq / count)}
