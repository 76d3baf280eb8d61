"""The signals a run records at every grid point: names (the CSV columns), units, meaning.

Every run has the core signals; a control law may add its own (BFLBC adds
the normalised error ``e_D_norm``), which sit after the posture errors.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Signal:
    """One recorded signal: its column name, unit, meaning and a mathtext label."""

    name: str
    unit: str
    meaning: str
    label: str = ""  # for figures, e.g. r"$e_\theta$"

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ValueError(f"signal name {self.name!r} must be an identifier")
        if not self.label:
            object.__setattr__(self, "label", self.name)


#: Core signals before the law's own ones, then after them (CSV column order).
CORE_SIGNALS: tuple[tuple[Signal, ...], tuple[Signal, ...]] = (
    (
        Signal("t", "s", "time", r"$t$"),
        Signal("x", "m", "position of point C, x", r"$x$"),
        Signal("y", "m", "position of point C, y", r"$y$"),
        Signal("theta", "rad", "heading", r"$\theta$"),
        Signal("v", "m/s", "forward velocity command, eq (11)", r"$v$"),
        Signal("w", "rad/s", "angular velocity command, eq (11)", r"$\omega$"),
        Signal("x_d", "m", "reference position, x", r"$x_d$"),
        Signal("y_d", "m", "reference position, y", r"$y_d$"),
        Signal("theta_d", "rad", "reference heading atan2(y_d', x_d')", r"$\theta_d$"),
        Signal("v_r", "m/s", "reference speed |p_d'|", r"$v_r$"),
        Signal("w_r", "rad/s", "reference turn rate", r"$\omega_r$"),
        Signal("e_D", "m", "posture error along the robot's heading", r"$e_D$"),
        Signal("e_L", "m", "posture error across the robot's heading", r"$e_L$"),
        Signal("e_theta", "rad", "heading error wrap(theta_d - theta)", r"$e_\theta$"),
    ),
    (
        Signal("d_x", "m/s", "slip disturbance, x, eq (2)-(4)", r"$d_x$"),
        Signal("d_y", "m/s", "slip disturbance, y, eq (2)-(4)", r"$d_y$"),
        Signal("d_hat_x", "m/s", "NDOB estimate of d_x, eq (8)", r"$\hat d_x$"),
        Signal("d_hat_y", "m/s", "NDOB estimate of d_y, eq (8)", r"$\hat d_y$"),
    ),
)
