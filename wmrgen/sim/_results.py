"""A run to and from its folder (:mod:`wmrgen.sim._run_folder` owns the files).

:func:`run_to_folder` streams: the signals go to disk block by block (every
``every``-th grid point), so the memory of a run does not grow with its
length; before writing, the disk space the run needs is estimated and
checked. :func:`write_run` writes a run held in memory. Either way the folder
is swapped in whole, and a diverged run never replaces an earlier one.
:func:`load_run` reads a folder back as the :class:`SimulationResult` it was.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from .._arguments import whole_number
from .._metrics import METRIC_DEFINITIONS, STATUSES
from ..codegen import Library, load_library
from ..errors import RunError, SimulationDiverged
from ..scenario import Scenario
from ._reference_check import check_reference
from ._run_folder import (RunFolder, RunWriter, check_disk, metrics_document, read_run,
                          scenario_document)
from ._simulate import (RunBlocks, SimulationResult, divergence_message, finish, judge_for,
                        foreseen_instabilities, require_extras)


def write_run(result: SimulationResult, directory: Path) -> dict:
    """Write the files of an in-memory run into ``directory`` (swapped in whole); return
    its metrics. A diverged run is refused (nothing is written)."""
    if result.status == "diverged":
        raise SimulationDiverged(divergence_message(result), result)
    RunFolder(Path(directory), result.as_dict(),
              scenario_document(result.scenario, result.every, result.backend),
              metrics_document(result)).write()
    return result.metrics


def run_to_folder(scenario: Scenario, directory: Path, library: Library | None = None,
                  every: int = 1) -> SimulationResult:
    """Simulate ``scenario`` and stream its files into ``directory``.

    The returned result holds no signals (an empty array); its metrics and
    status are those of metrics.json. A diverged run raises SimulationDiverged
    and leaves ``directory`` as it was.
    """
    whole_number(every, "every", where="run_to_folder")
    directory = Path(directory)
    require_extras(scenario)
    library = library or load_library(scenario)
    names = scenario.assembly.signal_names
    n_kept = -(-(scenario.n_steps + 1) // every)
    check_disk(directory, n_kept * len(names))
    check_reference(scenario)
    for message in foreseen_instabilities(scenario):
        warnings.warn(message, RuntimeWarning, stacklevel=2)
    judge = judge_for(scenario, library)
    with RunWriter(directory, names, n_kept) as writer:
        blocks = RunBlocks(scenario, library)
        for start, signals in blocks:
            judge.update(start, signals)
            writer.append(signals[(-start) % every::every])
        result = finish(scenario, np.empty((0, len(names))), library.backend, judge, every,
                        blocks.reported)
        if result.status == "diverged":
            raise SimulationDiverged(divergence_message(result), result)
        writer.commit(metrics_document(result),
                      scenario_document(scenario, every, library.backend))
    return result


def load_run(directory: Path) -> SimulationResult:
    """The run saved in ``directory`` as a :class:`SimulationResult`: its scenario rebuilt
    from scenario.json, the kept samples of trajectory.npz, the figures and status of
    metrics.json (computed from every grid point). A folder without scenario.json or
    metrics.json, or whose columns are not its scenario's, raises :class:`RunError`."""
    run = read_run(directory, metrics=True)
    path = run.directory / "scenario.json"
    if run.document is None or not isinstance(run.document.get("given"), dict):
        raise RunError(f"{path}: cannot load the run: no such file, or written before it "
                       "recorded the scenario's given values; simulate it again")
    scenario = Scenario(run.name, run.description, run.document["given"], source=str(path))
    names = scenario.assembly.signal_names
    if set(run.signals) != set(names):
        raise RunError(f"{run.directory / 'trajectory.npz'}: its columns "
                       f"({', '.join(run.signals)}) are not those of its scenario "
                       f"({', '.join(names)})")
    if run.status not in STATUSES:
        raise RunError(f"{run.directory / 'metrics.json'}: cannot load the run: its status "
                       f"{run.status!r} is not one of {', '.join(STATUSES)}")
    t = run.signals["t"]
    every = run.every or (round((t[1] - t[0]) / scenario.dt) if len(t) > 1 else 1)
    metrics = {name: run.metrics.get(name) for name in METRIC_DEFINITIONS}
    return SimulationResult(scenario, np.column_stack([run.signals[n] for n in names]),
                            str(run.document.get("backend", "unrecorded")), metrics,
                            run.status, None, every)
