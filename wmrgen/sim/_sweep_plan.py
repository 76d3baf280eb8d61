"""The runs of a sweep on its scenario: the cells of a :class:`~._sweep_spec.SweepSpec`
and their chunks of seeded draws, every value checked against the scenario before
the first run.

The runs are the cells of the grid (its Cartesian product, the first axis
slowest), each with ``n`` random draws of the varied keys from one seeded
generator read in run order; without variations each cell is one run. A grid
axis may be any scenario key, structural ones (``controller.law``,
``time.control``) and ``time.dt`` included: a cell is a scenario of its own,
validated as a file would be, and the runs are grouped by its structure and
time grid. A varied key must be a runtime number of each cell's graph, a grid
axis a key that some cell reads, and every drawn value must keep its
declaration's rule and the structure's constraints.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ScenarioError
from ..model import LAWS, PLANTS
from ..model._sensor import STREAM
from ..model._plant import INITIAL_POSE
from ..scenario import Scenario
from ..spec import slices, split_element
from ._reference_check import check_reference, first_bad_reference
from ._sweep_spec import SweepSpec, Variation

#: Runs per chunk of the check of every drawn value before the first run (the same
#: draws as the runs', whatever the chunk: one seeded generator, read in order).
CHECK_CHUNK = 1 << 16


def varied_columns(scenario: Scenario, variations: Sequence[Variation]) -> list[tuple[str, int]]:
    """Where each varied key goes: (``"p"``, entry index) or (``"pose"``, element index)."""
    names = [e.name for e in scenario.assembly.entries]
    places = []
    for v in variations:
        if v.key in names:
            places.append(("p", names.index(v.key)))
            continue
        base, index = split_element(v.key)
        if base == INITIAL_POSE.key and index is not None and index < len(INITIAL_POSE.default):
            places.append(("pose", index))
            continue
        raise ScenarioError(f"the varied key {v.key}: not a number of this scenario's graph "
                            f"(its runtime keys: {', '.join(names)}; and "
                            "robot.initial_pose[0..2])")
    return places


def sweep_inputs(scenario: Scenario, variations: Sequence[Variation], values: np.ndarray,
                 first: int = 0, check_paths: bool = True):
    """(poses (n, 3), P (n, n_p)) of every run, each drawn value checked by its
    declaration's rule, the structure's constraints and, where the sweep varies the
    path, the run's reference (all runs at once, in that order). With a
    noisy sensor, run ``first + i`` draws the noise stream ``first + i`` (unless the
    sweep varies ``sensor.stream`` itself). ``check_paths=False`` skips the check of
    each varied path's reference (the costliest), for values checked before."""
    places = varied_columns(scenario, variations)
    n = len(values)
    P = np.tile(scenario.parameter_vector(), (n, 1))
    poses = np.tile(np.array(scenario.initial_pose, dtype=float), (n, 1))
    entries = scenario.assembly.entries
    names = [e.name for e in entries]
    if STREAM.key in names and ("p", names.index(STREAM.key)) not in places:
        P[:, names.index(STREAM.key)] = first + np.arange(n)  # run i draws noise stream i
    for (target, index), column in zip(places, values.T):
        if target == "p":
            P[:, index] = column
        else:
            poses[:, index] = column
    for (target, index), v in zip(places, variations):
        if target == "p":
            rule = entries[index].parameter.rule
            _first_failure(variations, values, ~np.asarray(rule.test(P[:, index]), dtype=bool),
                           v.key, f"must be {rule.text}", first)
    by_key = _columns_by_key(scenario, P)
    value_of = lambda key: by_key.get(key, scenario[key])
    for constraint in scenario.assembly.constraints:
        if not any(key in by_key for key in constraint.keys):
            continue
        args = [value_of(k) for k in constraint.keys]
        bad = ~np.broadcast_to(np.asarray(constraint.test(*args), dtype=bool), (n,))
        if bad.any():
            i = int(np.argmax(bad))
            message = constraint.message(*(_row(a, i) for a in args))
            _first_failure(variations, values, bad, constraint.reported, message, first)
    # last, the costliest, after the constraints (which name their key: path.phase)
    path_keys = {q.key for q in scenario.assembly.path.parameters}
    if check_paths and any(entries[index].parameter.key in path_keys
                           for (target, index) in places if target == "p"):
        bad = first_bad_reference(scenario, P)
        if bad is not None:
            _first_failure(variations, values, np.arange(n) == bad[0], "path", bad[1], first)
    return poses, P


def _columns_by_key(scenario: Scenario, P: np.ndarray) -> dict:
    """Each runtime parameter's values over the runs: a column, or a tuple of columns."""
    return {parameter.key: tuple(P[:, start:stop].T) if parameter.kind == "list" else P[:, start]
            for parameter, start, stop in slices(scenario.assembly.parameters)}


def _row(value, i):
    if isinstance(value, tuple):
        return tuple(_row(v, i) for v in value)
    return float(value[i]) if np.ndim(value) else value


def _first_failure(variations, values, bad: np.ndarray, key: str, message: str,
                   first: int = 0) -> None:
    if not bad.any():
        return
    i = int(np.argmax(bad))
    drawn = ", ".join(f"{v.key}={x:g}" for v, x in zip(variations, values[i]))
    where = f"sweep run {first + i}" + (f" ({drawn})" if drawn else "")
    raise ScenarioError(f"{where}: {key}: {message}; narrow the ranges drawn from")


@dataclass(frozen=True)
class Cell:
    """One point of the grid: its values, its scenario, and its runs first:first + n."""

    point: tuple  # ((key, value), ...) in grid order
    scenario: Scenario
    first: int
    n: int

    def label(self) -> str:
        return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                         for k, v in self.point)


def plan(scenario: Scenario, spec: SweepSpec) -> list[Cell]:
    """The cells of the sweep, each scenario validated (a bad grid value stops here, with
    the key and the cell named) and its varied keys checked."""
    runs = spec.runs_per_cell
    cells = []
    for values in itertools.product(*(a.values for a in spec.axes)):
        point = tuple(zip((a.key for a in spec.axes), values))
        cell = Cell(point, scenario, len(cells) * runs, runs)
        try:
            cell_scenario = scenario.with_values(dict(point), by="the grid") if point \
                else scenario
            varied_columns(cell_scenario, spec.variations)
            check_reference(cell_scenario)
        except ScenarioError as exc:
            if not point:
                raise
            raise ScenarioError(f"sweep cell {cell.label()}: {exc}") from None
        cells.append(Cell(point, cell_scenario, cell.first, runs))
    for axis in spec.axes:
        _refuse_unread(axis.key, cells)
    return cells


def _refuse_unread(key: str, cells: list[Cell]) -> None:
    """An axis no cell reads would sweep identical runs and report them as a study of
    its key: refused, naming the components of the cells and those that read it. An
    axis some cells read is a study of those cells (the others repeat along it)."""
    base = split_element(key)[0]
    if any(base in cell.scenario.read_keys() for cell in cells):
        return
    for kind, registry in (("law", LAWS), ("plant", PLANTS)):
        readers = [name for name, c in registry.all().items()
                   if any(p.key == base for p in c.parameters)]
        if readers:
            used = sorted({getattr(cell.scenario.structure, kind) for cell in cells})
            cells_use = (f"the {kind} {used[0]} of its cells does" if len(used) == 1 else
                         f"the {kind}s {', '.join(used)} of its cells do")
            raise ScenarioError(
                f"sweep: the grid axis {key}: no cell reads it ({cells_use} not declare it; "
                f"{kind} {', '.join(readers)} does); drop the axis, or put a {kind} that "
                "reads it on the grid too")
    raise ScenarioError(f"sweep: the grid axis {key}: no cell reads it (no component of its "
                        "cells declares it); drop the axis")


@dataclass(frozen=True)
class Chunk:
    """Runs first:first + len(values) of one cell: their drawn values, poses and p."""

    first: int
    cell: Cell
    values: np.ndarray  # (m, n_varied)
    poses: np.ndarray   # (m, 3)
    P: np.ndarray       # (m, n_p)


def chunks(cells: list[Cell], spec: SweepSpec, size: int, check_paths: bool = True):
    """The checked chunks of every cell in run order, drawn from one seeded generator
    (the same values whatever ``size``); ``check_paths``: see :func:`sweep_inputs`."""
    variations = spec.variations
    rng = np.random.default_rng(spec.seed)
    lows = np.array([v.low for v in variations])
    highs = np.array([v.high for v in variations])
    for cell in cells:
        for a in range(0, cell.n, size):
            m = min(size, cell.n - a)
            values = rng.uniform(lows, highs, size=(m, len(variations)))
            try:
                poses, P = sweep_inputs(cell.scenario, variations, values, cell.first + a,
                                        check_paths)
            except ScenarioError as exc:
                if not cell.point:
                    raise
                raise ScenarioError(f"sweep cell {cell.label()}: {exc}") from None
            yield Chunk(cell.first + a, cell, values, poses, P)


