"""The signals a run records at every grid point: names (the CSV columns), units,
meaning, figure label, and where each comes from.

Every run has the core signals; a control law may add its own (BFLBC adds
the normalised error ``e_D_norm``), which sit after the posture errors. A
signal's ``source`` names the quantity of the closed loop it is read from
(:data:`SOURCES`): a scalar (``t``, a law's own value, recorded by name) or
element ``index`` of a vector (``ref[3]`` is v_r). The simulator's recorded
outputs, the exported C (struct members, CSV columns), the FMU's variables,
the README tables and the figures' labels are all derived from these
declarations. No CasADi here.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

#: The quantities of the closed loop a signal is read from, and what each is.
SOURCES = {
    "t": "grid time",
    "pose": "the robot's pose, the plant's state of eq (1)",
    "u": "the control command of eq (11)",
    "ref": "the reference generator's output, reading R4",
    "e": "the Kanayama posture error",
    "d": "the slip disturbance in the world frame, eq (2)-(4)",
    "d_hat": "the observer's disturbance estimate in the world frame, eq (8)",
    "law": "a value the control law records by name",
    "plant": "a value the plant records by name (wheel speeds, achieved velocity)",
    "sensor": "the pose the controller reads: measured, with noise, delayed",
}
#: Sources that are one scalar each (no index).
SCALAR_SOURCES = ("t", "law", "plant")


@dataclass(frozen=True)
class Signal:
    """One recorded signal: its column name, unit, meaning, a mathtext label, and
    its ``source`` (a key of :data:`SOURCES`) with the ``index`` of its element
    there (None for a scalar source). A law's own signals keep the default source;
    a plant's have source ``plant``."""

    name: str
    unit: str
    meaning: str
    label: str = ""  # for figures, e.g. r"$e_\theta$"
    source: str = "law"
    index: int | None = None

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ValueError(f"signal name {self.name!r} must be an identifier")
        if self.source not in SOURCES:
            raise ValueError(f"signal {self.name}: source must be one of {', '.join(SOURCES)}, "
                             f"got {self.source!r}")
        scalar = self.source in SCALAR_SOURCES
        if scalar != (self.index is None) or (self.index is not None and self.index < 0):
            raise ValueError(f"signal {self.name}: source {self.source!r} takes "
                             f"{'no index' if scalar else 'an index >= 0'}, got {self.index!r}")
        if not self.label:
            object.__setattr__(self, "label", self.name)


def _core(name, unit, meaning, label, source, index=None) -> Signal:
    return Signal(name, unit, meaning, label, source, index)


#: Core signals before the law's own ones, then after them (CSV column order).
CORE_SIGNALS: tuple[tuple[Signal, ...], tuple[Signal, ...]] = (
    (
        _core("t", "s", "time t = k dt on the grid", r"$t$", "t"),
        _core("x", "m", "position of point C, x", r"$x$", "pose", 0),
        _core("y", "m", "position of point C, y", r"$y$", "pose", 1),
        _core("theta", "rad", "heading of the robot", r"$\theta$", "pose", 2),
        _core("v", "m/s", "forward velocity command, eq (11)", r"$v$", "u", 0),
        _core("w", "rad/s", "angular velocity command, eq (11)", r"$\omega$", "u", 1),
        _core("x_d", "m", "reference position, x", r"$x_d$", "ref", 0),
        _core("y_d", "m", "reference position, y", r"$y_d$", "ref", 1),
        _core("theta_d", "rad", "reference heading atan2(y_d', x_d')", r"$\theta_d$", "ref", 2),
        _core("v_r", "m/s", "reference speed |p_d'|", r"$v_r$", "ref", 3),
        _core("w_r", "rad/s", "reference turn rate", r"$\omega_r$", "ref", 4),
        _core("e_D", "m", "posture error along the robot's heading", r"$e_D$", "e", 0),
        _core("e_L", "m", "posture error across the robot's heading", r"$e_L$", "e", 1),
        _core("e_theta", "rad", "heading error wrap(theta_d - theta)", r"$e_\theta$", "e", 2),
    ),
    (
        _core("d_x", "m/s", "slip disturbance, x, eq (2)-(4)", r"$d_x$", "d", 0),
        _core("d_y", "m/s", "slip disturbance, y, eq (2)-(4)", r"$d_y$", "d", 1),
        _core("d_hat_x", "m/s", "NDOB estimate of d_x, eq (8)", r"$\hat d_x$", "d_hat", 0),
        _core("d_hat_y", "m/s", "NDOB estimate of d_y, eq (8)", r"$\hat d_y$", "d_hat", 1),
    ),
)

#: The BFLBC law's own signal (figs 3 and 8 show it beside e_D). Declared here, with
#: no CasADi, so that the paper's figures label it from runs saved without declarations.
NORMALISED_ERROR = Signal("e_D_norm", "m", "normalised error n(e_D), reading R5", r"$n(e_D)$")


def core_signals() -> tuple[Signal, ...]:
    """Every core signal, in CSV column order (a law's own signals left out)."""
    before, after = CORE_SIGNALS
    return (*before, *after)


def elements(signals: Iterable[Signal], source: str) -> tuple[Signal, ...]:
    """The signals of vector ``source`` among ``signals``, in element order; raises
    ValueError unless they are its elements 0, 1, ... with none missing."""
    found = sorted((s for s in signals if s.source == source), key=lambda s: s.index)
    if [s.index for s in found] != list(range(len(found))):
        raise ValueError(f"the signals of {source} are elements {[s.index for s in found]}, "
                         "not 0, 1, ...")
    return tuple(found)

