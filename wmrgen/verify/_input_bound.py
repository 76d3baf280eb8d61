"""An a-priori bound on |v| and |w| for a law that declares its velocity's parts.

A law may write (v, r w), the commanded velocity of point C in the robot frame
(g(theta) = R(theta) diag(1, r)), as a sum of parts with their lengths
(:meth:`~wmrgen.model.Law.velocity_parts`). The verifier proves exactly (sympy,
on the graphs) that the parts add up to the law's output and that each length
is the part's norm, then bounds each length over the box by outward-rounded
intervals. By the triangle inequality |(v, r w)| <= B = sum of the bounds, so
|v| <= B and |w| <= B / min |r|. For the point law B = max v_r + max kP E +
max |d_hat|: the normaliser keeps the feedback's length below kP E.

A law that declares no parts is bounded where its controller uses the bounded
estimate (``observer.bounded``): the estimate it sees lies in the disc
|d| <= d_max by construction of the projection, so the box's d_hat ranges are
the square around that disc, and one outward-rounded interval evaluation of
v and of w over the box bounds them (the parts of the compensation's sum are
not needed: the intervals take the law and eq (13) together).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import mpmath

from ..model._observer import D_MAX
from ..model._plant import R
from ._algebra import to_interval
from ._error_dynamics import Configuration, Setting
from ._identity import check_zero


@dataclass
class InputBound:
    """|v| <= v_max [m/s] and |w| <= w_max [rad/s] on the box, when ``proved``."""

    proved: bool
    v_max: float | None = None
    w_max: float | None = None
    steps: list[str] = field(default_factory=list)
    runs: list[dict] = field(default_factory=list)  # peaks of the runs, checked against it

    def check(self, name: str, peak_v: float, peak_w: float) -> bool:
        within = self.proved and peak_v <= self.v_max and peak_w <= self.w_max
        self.runs.append({"scenario": name, "peak_abs_v": peak_v, "peak_abs_w": peak_w,
                          "within": within})
        return within

    def as_dict(self) -> dict:
        return {"proved": self.proved, "v_max": self.v_max, "w_max": self.w_max,
                "steps": self.steps, "runs": self.runs}


def _upper(setting: Setting, expression, box: dict, name: str) -> mpmath.mpf:
    """sup |expression| over the box, by one outward-rounded interval evaluation."""
    pairs = [(n, s) for n, s in zip(setting.names, setting.inputs)
             if ca.depends_on(expression, s)]
    if not pairs:
        value = float(ca.Function(name, [], [expression])()["o0"])
        return mpmath.mpf(abs(value))
    f = ca.Function(name, [s for _, s in pairs], [expression], [n for n, _ in pairs], ["value"])
    (value,) = to_interval(f, [[mpmath.iv.mpf(list(box[n]))] for n, _ in pairs])[0]
    return max(abs(value.a), abs(value.b))


def input_bound(config: Configuration, box: dict) -> InputBound | None:
    """The bound of ``config`` on ``box``, or None for a law that declares no parts."""
    setting = Setting(config)
    context = setting.context()
    parts = config.component.velocity_parts(context)
    if parts is None:
        return interval_bound(setting, box) if config.bounded else None
    u = setting.control()
    r = setting.p[R]
    total = sum((vector for _, vector, _ in parts), ca.SX.zeros(2))
    steps = []
    if not check_zero(setting, ca.sumsqr(ca.vertcat(u[0], r * u[1]) - total)):
        return InputBound(False, steps=["the parts do not add up to (v, r w)"])
    steps.append(f"(v, r w) = {' + '.join(n for n, _, _ in parts)} (exact)")
    bound = mpmath.mpf(0)
    for name, vector, length in parts:
        if not check_zero(setting, ca.sumsqr(vector) - length**2):
            return InputBound(False, steps=[*steps, f"|{name}| is not its declared length"])
        upper = _upper(setting, length, box, f"length_{len(steps)}")
        bound += upper
        steps.append(f"|{name}| = its declared length (exact) <= {float(upper):.6g} on the box "
                     "(intervals)")
    r_lo, r_hi = box.get(R.key, (config.r, config.r))
    smallest = min(abs(r_lo), abs(r_hi)) if r_lo * r_hi > 0 else 0.0
    if smallest == 0:
        return InputBound(False, steps=[*steps, "r may be 0 on the box: no bound on w"])
    v_max = float(mpmath.iv.mpf(bound).b)
    w_max = float((mpmath.iv.mpf(bound) / mpmath.iv.mpf(smallest)).b)
    steps.append(f"|v| <= |(v, r w)| <= {v_max:.6g} m/s and |w| <= {v_max:.6g} / {smallest:g} "
                 f"= {w_max:.6g} rad/s (triangle inequality)")
    return InputBound(True, v_max, w_max, steps)


def interval_bound(setting: Setting, box: dict) -> InputBound:
    """|v|, |w| of the configuration's u bounded by intervals over the box, where the
    controller's estimate is bounded (the box's d_hat spans the disc |d| <= d_max)."""
    u = setting.control()
    d_max = box[D_MAX.key][1]
    steps = [f"|d_used| <= observer.d_max <= {d_max:g} m/s (the projection, docs/PLANTS.md): "
             f"d_hat on the box spans [-{d_max:g}, {d_max:g}]^2"]
    v_max = float(mpmath.iv.mpf(_upper(setting, u[0], box, "v_bound")).b)
    w_max = float(mpmath.iv.mpf(_upper(setting, u[1], box, "w_bound")).b)
    if not (mpmath.isfinite(v_max) and mpmath.isfinite(w_max)):
        return InputBound(False, steps=[*steps, "the intervals of v or w are unbounded"])
    steps.append(f"|v| <= {v_max:.6g} m/s and |w| <= {w_max:.6g} rad/s: the law and eq (13) "
                 "by one outward-rounded interval evaluation each over the box")
    return InputBound(True, v_max, w_max, steps)
