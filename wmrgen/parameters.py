"""Scenario parameters as frozen dataclasses, and the runtime parameter vector.

Every number a scenario can change reaches the generated code through one
vector ``p`` whose layout, :data:`PARAMETER_NAMES`, is defined here once. The
defaults are the paper's (section 3) on the circle of section 4.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Layout of the runtime parameter vector ``p`` (one scalar each).
PARAMETER_NAMES: tuple[str, ...] = (
    "r",  # distance configuration centre - wheel centre [m], eq (1)
    "k1", "k2", "k3",  # conventional backstepping gains, eq (5)
    "kD", "kL", "ktheta", "T",  # BFLBC gains and ramp time constant [s], eq (6)
    "E", "slope",  # normaliser bound [m] and membership slope [1/m] (reading R5)
    "L",  # observer gain [1/s], eq (10), (20)
    "cx", "cy",  # compensation gains, eq (13)
    "disturbance_scale",  # 0 switches the slip model of eq (2)-(4) off
    "use_bflbc",  # 1: BFLBC eq (6); 0: conventional BC eq (5)
    "compensate",  # 1: composite law eq (11); 0: no disturbance compensation
    # reference path x_d = x0 + vx t - R cos(w t + phi), y_d = y0 + vy t - R sin(w t + phi)
    "path_x0", "path_y0", "path_vx", "path_vy",
    "path_radius", "path_omega", "path_phase",
    "dt",  # integrator / controller sample step [s]
)
PARAMETER_INDEX: dict[str, int] = {name: i for i, name in enumerate(PARAMETER_NAMES)}
N_PARAMETERS = len(PARAMETER_NAMES)

#: Path parameters, in the order the reference generator takes them.
PATH_PARAMETER_NAMES: tuple[str, ...] = PARAMETER_NAMES[
    PARAMETER_INDEX["path_x0"]: PARAMETER_INDEX["path_phase"] + 1
]

#: Closed-loop state: pose (x, y, theta) and observer internal state z.
STATE_NAMES: tuple[str, ...] = ("x", "y", "theta", "z_x", "z_y")

#: Signals recorded at every grid point, in CSV column order.
SIGNAL_NAMES: tuple[str, ...] = (
    "t", "x", "y", "theta", "v", "w",
    "x_d", "y_d", "theta_d", "v_r", "w_r",
    "e_D", "e_L", "e_theta", "e_D_norm",
    "d_x", "d_y", "d_hat_x", "d_hat_y",
)

CONTROL_MODES = ("continuous", "zoh")
LAWS = ("bflbc", "bc")
DISTURBANCE_MODELS = ("paper", "none")


@dataclass(frozen=True)
class TimeGrid:
    """Simulation horizon [s], step [s] and how the controller is run (reading R6)."""

    t_end: float = 40.0
    dt: float = 0.01
    control: str = "continuous"

    @property
    def n_steps(self) -> int:
        """Number of steps; the grid has ``n_steps + 1`` points, t = 0 included."""
        return int(round(self.t_end / self.dt))


@dataclass(frozen=True)
class LinePath:
    """Straight path x_d = start + velocity * t (section 4.1)."""

    start: tuple[float, float] = (10.0, 10.0)
    velocity: tuple[float, float] = (1.0, 0.0)
    kind: str = field(default="line", init=False)

    def vector(self) -> list[float]:
        return [*self.start, *self.velocity, 0.0, 0.0, 0.0]


@dataclass(frozen=True)
class CirclePath:
    """Circle x_d = cx - R cos(w t + phi), y_d = cy - R sin(w t + phi), eq (21)."""

    center: tuple[float, float] = (15.0, 15.0)
    radius: float = 2.0
    omega: float = 1.0
    phase: float = math.pi / 2
    kind: str = field(default="circle", init=False)

    def vector(self) -> list[float]:
        return [*self.center, 0.0, 0.0, self.radius, self.omega, self.phase]


@dataclass(frozen=True)
class Robot:
    """Geometry r [m] (r = 0: ordinary unicycle) and initial pose (x, y, theta)."""

    r: float = 1.0
    initial_pose: tuple[float, float, float] = (0.0, 0.6, 0.0)


@dataclass(frozen=True)
class Disturbance:
    """Slip model: ``paper`` is eq (2)-(4) times ``scale``; ``none`` is zero."""

    model: str = "paper"
    scale: float = 1.0

    @property
    def effective_scale(self) -> float:
        return self.scale if self.model == "paper" else 0.0


@dataclass(frozen=True)
class Controller:
    """Which law, eq (5) ``bc`` or eq (6) ``bflbc``, and NDOB compensation eq (11)."""

    law: str = "bflbc"
    ndob: bool = True


@dataclass(frozen=True)
class Gains:
    """Controller gains of section 3; ``T`` in seconds."""

    k1: float = 4.0
    k2: float = 2.5
    k3: float = 1.0
    kD: float = 3.0
    kL: float = 1.0
    ktheta: float = 1.5
    T: float = 1.0


@dataclass(frozen=True)
class Normaliser:
    """Fuzzy normaliser: output bound E [m] and membership slope [1/m], slope*E > 2."""

    E: float = 1.0
    slope: float = 4.0


@dataclass(frozen=True)
class Observer:
    """NDOB gain L [1/s] (l = diag(L, L), eq 20) and compensation gains C, eq (13)."""

    L: float = 28.0
    C: tuple[float, float] = (1.3, 1.3)


@dataclass(frozen=True)
class Scenario:
    """One experiment: everything that shapes a run. Defaults: section 4.2, proposed."""

    name: str = "circle_proposed"
    description: str = ""
    time: TimeGrid = TimeGrid()
    path: LinePath | CirclePath = CirclePath()
    robot: Robot = Robot()
    disturbance: Disturbance = Disturbance()
    controller: Controller = Controller()
    gains: Gains = Gains()
    normaliser: Normaliser = Normaliser()
    observer: Observer = Observer()

    def parameter_vector(self) -> np.ndarray:
        """The runtime vector ``p`` in :data:`PARAMETER_NAMES` order, shape (N_PARAMETERS,)."""
        g = self.gains
        values = {
            "r": self.robot.r,
            "k1": g.k1, "k2": g.k2, "k3": g.k3,
            "kD": g.kD, "kL": g.kL, "ktheta": g.ktheta, "T": g.T,
            "E": self.normaliser.E, "slope": self.normaliser.slope,
            "L": self.observer.L, "cx": self.observer.C[0], "cy": self.observer.C[1],
            "disturbance_scale": self.disturbance.effective_scale,
            "use_bflbc": 1.0 if self.controller.law == "bflbc" else 0.0,
            "compensate": 1.0 if self.controller.ndob else 0.0,
            "dt": self.time.dt,
        }
        values.update(zip(PATH_PARAMETER_NAMES, self.path.vector()))
        return np.array([float(values[name]) for name in PARAMETER_NAMES])
