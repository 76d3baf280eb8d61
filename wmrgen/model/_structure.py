"""The structure of a closed loop and the components it is assembled from.

A :class:`Structure` is the set of structural choices of a scenario (law,
compensation on or off, path kind, control mode, slip model, plant kind): each gives one
graph and one build. Its :class:`Assembly` holds the chosen components, the
runtime parameters in vector order (the layout of ``p``), the constraints
and the recorded signals. Numbers never enter a structure.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from ..errors import ComponentError
from ..spec import CORE_SIGNALS, Constraint, Entry, Parameter, Signal, choice, entries_of, slices
from . import _time
from ._component import Law, Path, Plant, Values
from ._registry import LAWS, PATHS, PLANTS
from .laws import COMPENSATE, Composite
from ._observer import BOUNDED, INPUT as OBSERVER_INPUT, NDOB
from ._plant import DISTURBANCE_MODEL, DISTURBANCE_SCALE, R
from ._sensor import DELAY, NOISE, SIGNALS as SENSOR_SIGNALS, Sensor
from ._shaping import SHAPING, CommandShaper

LAW = choice("controller.law", "bflbc", LAWS.names, "the control law eta", "eq (5), (6), point law")
PATH_KIND = choice("path.kind", "circle", PATHS.names, "shape of the reference path")
PLANT_KIND = choice("plant.kind", "kinematic", PLANTS.names, "the robot the controller drives",
                    "eq (1)-(4), docs/PLANTS.md")
#: Structural parameters, each a field of :class:`Structure`.
STRUCTURAL = {"law": LAW, "compensate": COMPENSATE, "path": PATH_KIND, "control": _time.CONTROL,
              "disturbance": DISTURBANCE_MODEL, "plant": PLANT_KIND, "noise": NOISE,
              "delay": DELAY, "bounded": BOUNDED, "observer_input": OBSERVER_INPUT,
              "shaping": SHAPING}


@dataclass(frozen=True)
class Structure:
    """The structural choices of a scenario; one graph and one build each."""

    law: str = LAW.default
    compensate: bool = COMPENSATE.default
    path: str = PATH_KIND.default
    control: str = _time.CONTROL.default
    disturbance: str = DISTURBANCE_MODEL.default
    plant: str = PLANT_KIND.default
    noise: bool = NOISE.default
    delay: int = 0  # samples
    bounded: bool = BOUNDED.default
    observer_input: str = OBSERVER_INPUT.default
    shaping: bool = SHAPING.default
    #: The path's structural values (waypoints, expressions): ``Path.shape``.
    path_shape: tuple = ()

    @classmethod
    def from_values(cls, value_of) -> "Structure":
        """The structure of a scenario; ``value_of(key)`` gives a key's value."""
        choices = {name: value_of(p.key) for name, p in STRUCTURAL.items()}
        choices["delay"] = int(choices["delay"])
        return cls(**choices, path_shape=PATHS.get(choices["path"]).shape(value_of))

    @property
    def slip(self) -> bool:
        return self.disturbance != "none"

    @property
    def label(self) -> str:
        """Short text, e.g. ``bflbc+ndob circle continuous`` (``... on actuated`` for a
        plant other than the kinematic one)."""
        law = self.law + ("+ndob" if self.compensate else "")
        plant = "" if self.plant == PLANT_KIND.default else f" on {self.plant}"
        sensor = (" noisy" if self.noise else "") + (f" delay {self.delay}" if self.delay else "")
        sensor += " bounded" if self.bounded else ""
        sensor += " achieved-input" if self.observer_input == "achieved" else ""
        sensor += " shaped" if self.shaping else ""
        return (f"{law} {self.path} {self.control}" + ("" if self.slip else " no-slip") + plant
                + sensor)

    def as_dict(self) -> dict:
        """The structural choices by key (the path's shape is in the scenario's values)."""
        return {p.key: getattr(self, name) for name, p in STRUCTURAL.items()}

    def assemble(self) -> "Assembly":
        return _assemble(self)


@lru_cache(maxsize=None)
def _assemble(structure: Structure) -> "Assembly":
    law = LAWS.get(structure.law)
    composite = Composite() if structure.compensate and not law.own_compensation else None
    path = PATHS.get(structure.path).configured(structure.path_shape)
    return Assembly(structure, law, path, composite, NDOB(structure.bounded),
                    PLANTS.get(structure.plant),
                    Sensor(structure.noise, structure.delay),
                    CommandShaper() if structure.shaping else None)


def _unique(parameters) -> tuple[Parameter, ...]:
    """Parameters in order, each key once; two different declarations of a key clash."""
    seen: dict[str, Parameter] = {}
    for p in parameters:
        if p.key in seen and seen[p.key] != p:
            raise ComponentError(f"two components declare {p.key} differently: "
                                 f"{seen[p.key]} and {p}")
        seen.setdefault(p.key, p)
    return tuple(seen.values())


@dataclass(frozen=True)
class Assembly:
    """The components of one structure and what derives from them."""

    structure: Structure
    law: Law
    path: Path
    composite: Composite | None
    observer: NDOB
    plant: Plant
    sensor: Sensor
    shaper: CommandShaper | None = None

    @property
    def components(self) -> tuple:
        sensor = self.sensor if self.sensor.active else None
        return tuple(c for c in (self.path, self.law, self.composite, self.observer, self.plant,
                                 sensor, self.shaper) if c)

    @cached_property
    def parameters(self) -> tuple[Parameter, ...]:
        """Runtime parameters in the order of the vector p."""
        plant = (R, DISTURBANCE_SCALE) if self.structure.slip else (R,)
        own = [p for c in self.components for p in c.parameters if p.role == "runtime"]
        return _unique([*plant, _time.DT, *own])

    @cached_property
    def entries(self) -> tuple[Entry, ...]:
        """The scalars of p, in order: ``robot.r``, ..., ``observer.C[0]``, ..."""
        return tuple(entries_of(self.parameters))

    @cached_property
    def constraints(self) -> tuple[Constraint, ...]:
        return (*_time.CONSTRAINTS, *(k for c in self.components for k in c.constraints),
                *self.plant.mode_constraints(self.structure.control))

    @cached_property
    def signals(self) -> tuple[Signal, ...]:
        """Recorded signals in CSV column order: the core ones, the law's after the
        errors, the plant's last."""
        before, after = CORE_SIGNALS
        own = tuple(Signal(s.name, s.unit, s.meaning, source="law")
                    for s in self.controller_states)
        shaper = self.shaper.signals if self.shaper else ()
        signals = (*before, *self.law.signals, *own, *shaper, *after, *self.plant.signals,
                   *(SENSOR_SIGNALS if self.sensor.active else ()))
        names = [s.name for s in signals]
        clash = sorted({n for n in names if names.count(n) > 1})
        if clash:
            raise ComponentError(f"law {self.law.name} and plant {self.plant.name} both record "
                                 f"{', '.join(clash)}")
        return signals

    @property
    def signal_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.signals)

    @property
    def n_states(self) -> int:
        """Closed-loop state: pose (x, y, theta), the plant's states, the observer's state,
        the sensor's delayed measurements."""
        return (3 + len(self.plant.states) + self.observer.n_states
                + len(self.controller_states) + self.sensor.n_states)

    @property
    def controller_states(self) -> tuple:
        """The controller's own states beside the observer's: the law's, then the command
        shaper's (:class:`~wmrgen.model._component.State` each)."""
        return (*self.law.states, *(self.shaper.states if self.shaper else ()))

    def split(self, X) -> tuple:
        """(pose, plant state, observer state, the controller's states (the law's, then
        the shaper's), delayed measurements) of a closed-loop X."""
        n = 3 + len(self.plant.states)
        m = n + self.observer.n_states
        q = m + len(self.controller_states)
        return X[0:3], X[3:n], X[n:m], X[m:q], X[q:]

    def values(self, p) -> Values:
        """The named view of a parameter vector symbol ``p`` (length ``len(entries)``)."""
        return Values({parameter.key: p[start] if parameter.kind != "list" else p[start:stop]
                       for parameter, start, stop in slices(self.parameters)})

    def symbols(self) -> tuple[ca.SX, Values]:
        p = ca.SX.sym("p", len(self.entries))
        return p, self.values(p)

    def vector(self, value_of) -> np.ndarray:
        """The runtime vector p from ``value_of(key)``; shape (len(entries),)."""
        values = []
        for parameter in self.parameters:
            value = value_of(parameter.key)
            values += list(value) if parameter.kind == "list" else [value]
        return np.array(values, dtype=float)
