"""Run a scenario through the generated horizon simulators of its structure.

The horizon of n_steps + 1 grid points is covered by calls of the generated
chunk simulators (lengths :data:`~wmrgen.model.CHUNK_LENGTHS`), each writing
its signals straight into the result array. Parameters are passed once per
call, never per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..codegen import Library, load_library
from ..model import CHUNK_LENGTHS, simulator_name
from ..scenario import Scenario


class SimulationDiverged(RuntimeError):
    """The run produced a non-finite value; the message names the time and signal."""


@dataclass(frozen=True)
class SimulationResult:
    """Signals of one run at every grid point, named like the CSV columns.

    ``result.t``, ``result.e_D`` ... are 1-D arrays of length n_steps + 1;
    ``signals`` is the (n_points, n_signals) array in ``names`` order.
    """

    scenario: Scenario
    signals: np.ndarray
    backend: str

    @property
    def names(self) -> tuple[str, ...]:
        return self.scenario.assembly.signal_names

    def __getattr__(self, name: str) -> np.ndarray:
        if name.startswith("_"):
            raise AttributeError(name)
        try:
            index = self.names.index(name)
        except ValueError:
            raise AttributeError(f"SimulationResult has no signal {name!r} "
                                 f"(signals: {', '.join(self.names)})") from None
        return self.signals[:, index]

    def as_dict(self) -> dict[str, np.ndarray]:
        return {name: self.signals[:, i] for i, name in enumerate(self.names)}


def chunk_plan(n_points: int) -> list[int]:
    """Chunk lengths, longest first, that add up to ``n_points``."""
    plan = []
    for length in CHUNK_LENGTHS:
        count, n_points = divmod(n_points, length)
        plan += [length] * count
    return plan


def simulate(scenario: Scenario, library: Library | None = None) -> SimulationResult:
    """Simulate ``scenario`` on the generated code of its structure; raises
    SimulationDiverged on NaN/Inf."""
    if not isinstance(scenario, Scenario):
        raise TypeError(f"simulate: scenario must be a wmrgen.Scenario, got "
                        f"{type(scenario).__name__}")
    library = library or load_library(scenario)
    if library.structure != scenario.structure:
        raise ValueError(f"simulate: the library is built for {library.structure.label}, the "
                         f"scenario needs {scenario.structure.label}")
    p = scenario.parameter_vector()
    n_points = scenario.n_steps + 1
    (X,) = library.function("initial_state")(np.array(scenario.initial_pose), p)
    signals = np.empty((n_points, len(scenario.assembly.signals)))
    n_states = scenario.assembly.n_states
    start = 0
    for length in chunk_plan(n_points):
        states = np.empty((length, n_states))  # column-major n_states x length
        simulator = library.function(simulator_name(length))
        simulator.call_into([X, float(start), p], [states, signals[start:start + length]])
        X = states[-1]
        start += length
    result = SimulationResult(scenario, signals, library.backend)
    _check_finite(result)
    return result


def _check_finite(result: SimulationResult) -> None:
    bad = ~np.isfinite(result.signals)
    if bad.any():
        row, column = np.argwhere(bad)[0]
        t = row * result.scenario.dt
        raise SimulationDiverged(
            f"scenario {result.scenario.name!r}: the run diverged at t = {t:.4g} s "
            f"({result.names[column]} is {result.signals[row, column]}); try a smaller time.dt "
            f"or check the gains")
