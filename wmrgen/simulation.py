"""Run a scenario through the generated horizon simulators.

The horizon of n_steps + 1 grid points is covered by calls of the generated
chunk simulators (lengths :data:`~wmrgen.closed_loop.CHUNK_LENGTHS`), each
writing its signals straight into the result array. Parameters are passed
once per call, never per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .closed_loop import CHUNK_LENGTHS, N_STATES
from .library import simulator_name
from .parameters import SIGNAL_NAMES, Scenario
from .runtime import Library, load_library
from .scenario import check_runnable

SIGNAL_INDEX = {name: i for i, name in enumerate(SIGNAL_NAMES)}


class SimulationDiverged(RuntimeError):
    """The run produced a non-finite value; the message names the time and signal."""


@dataclass(frozen=True)
class SimulationResult:
    """Signals of one run at every grid point, named like the CSV columns.

    ``result.t``, ``result.e_D`` ... are 1-D arrays of length n_steps + 1;
    ``signals`` is the (n_points, 19) array in :data:`SIGNAL_NAMES` order.
    """

    scenario: Scenario
    signals: np.ndarray
    backend: str

    def __getattr__(self, name: str) -> np.ndarray:
        index = SIGNAL_INDEX.get(name)
        if index is None:
            raise AttributeError(f"SimulationResult has no signal {name!r}")
        return self.signals[:, index]

    def as_dict(self) -> dict[str, np.ndarray]:
        return {name: self.signals[:, i] for i, name in enumerate(SIGNAL_NAMES)}


def chunk_plan(n_points: int) -> list[int]:
    """Chunk lengths, longest first, that add up to ``n_points``."""
    plan = []
    for length in CHUNK_LENGTHS:
        count, n_points = divmod(n_points, length)
        plan += [length] * count
    return plan


def simulate(scenario: Scenario, library: Library | None = None) -> SimulationResult:
    """Simulate ``scenario`` on the generated code; raises SimulationDiverged on NaN/Inf."""
    check_runnable(scenario)
    library = library or load_library()
    mode = scenario.time.control
    p = scenario.parameter_vector()
    n_points = scenario.time.n_steps + 1
    (X,) = library.function(f"initial_state_{mode}")(np.array(scenario.robot.initial_pose), p)
    signals = np.empty((n_points, len(SIGNAL_NAMES)))
    start = 0
    for length in chunk_plan(n_points):
        states = np.empty((length, N_STATES))  # column-major N_STATES x length
        simulator = library.function(simulator_name(mode, length))
        simulator.call_into([X, float(start), p],
                            [states, signals[start:start + length]])
        X = states[-1]
        start += length
    _check_finite(scenario, signals)
    return SimulationResult(scenario, signals, library.backend)


def _check_finite(scenario: Scenario, signals: np.ndarray) -> None:
    bad = ~np.isfinite(signals)
    if bad.any():
        row, column = np.argwhere(bad)[0]
        t = row * scenario.time.dt
        raise SimulationDiverged(
            f"scenario {scenario.name!r}: the run diverged at t = {t:.4g} s "
            f"({SIGNAL_NAMES[column]} is {signals[row, column]}); try a smaller time.dt "
            f"or check the gains")
