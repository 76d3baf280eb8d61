"""What the report reads: the run folders under ``out/`` and ``out/verify.json``.

A run's figures (peaks, initial values, final errors, RMS) come from its
metrics.json, which ``wmrgen sim`` computes from every grid point; only what
metrics.json does not hold is measured on the saved samples, which
``--every K`` may have thinned. Numpy and json only.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from .._locations import VERIFY_JSON, bundled_scenarios
from .._metrics import Tracker, as_figures
from ..errors import RunError
from ..sim._run_folder import RunFolder, read_document, read_runs
from ._figures import CIRCLE, CONVENTIONAL, STRAIGHT

#: The runs the report needs: the paper's experiments of sections 4.1 and 4.2.
PAPER_RUNS = (STRAIGHT, CIRCLE, CONVENTIONAL)


def figures_of(run: RunFolder) -> dict:
    """The run's metrics.json (figures of every grid point, and the status); for a
    folder written without one, the same figures computed from its saved samples."""
    if run.metrics is not None:
        return run.metrics
    signals = run.signals
    tracker = Tracker(float(signals["t"][-1]))
    tracker.update(signals)
    return {**as_figures(tracker.metric_arrays()), "status": str(tracker.statuses()[()])}


def load_runs(directory: Path) -> dict[str, RunFolder]:
    """The runs saved under ``directory``; :class:`RunError` naming the file, and the
    command that writes the runs, when one is damaged or one of the paper's is missing."""
    hint = f"run `wmrgen sim --paper --out {directory}` first"
    try:
        runs = read_runs(directory)
    except RunError as exc:
        raise RunError(f"{exc}; {hint}") from None
    missing = [name for name in PAPER_RUNS if name not in runs]
    if missing:
        raise RunError(f"{directory}: the report needs the paper's scenarios; missing runs: "
                       f"{', '.join(missing)}; {hint}")
    return GradedRuns(runs, directory)


class GradedRuns(dict):
    """The runs by name. A run read by its name, as a claim reads the run it grades, is
    checked to be the bundled scenario of that name (:func:`check_bundled`) the first
    time; iterating over the runs (the table of every run's metrics) checks nothing."""

    def __init__(self, runs: dict, directory: Path):
        super().__init__(runs)
        self._directory, self._checked = Path(directory), set()

    def __getitem__(self, name):
        run = super().__getitem__(name)
        if name not in self._checked:
            check_bundled(run, self._directory)
            self._checked.add(name)
        return run

    def get(self, name, default=None):
        return self[name] if name in self else default


def bundled_values(name: str) -> dict | None:
    """The values the bundled scenario file ``name`` gives, by key (as scenario.json's
    ``given`` holds them); None when no bundled scenario has that name."""
    path = bundled_scenarios() / f"{name}.toml"
    if not path.is_file():
        return None
    document = tomllib.loads(path.read_text())
    return {f"{section}.{key}": value for section, table in document.items()
            if isinstance(table, dict) for key, value in table.items()}


def check_bundled(run: RunFolder, directory: Path) -> None:
    """A run named like a bundled scenario is graded as that scenario: refuse
    (:class:`RunError`) one whose scenario.json gives other values (a copied file
    run under the bundled name with ``--force``), naming the keys and the file."""
    expected = bundled_values(run.name)
    given = (run.document or {}).get("given")
    if expected is None or not isinstance(given, dict):
        return
    differ = sorted(k for k in set(expected) | set(given) if given.get(k) != expected.get(k))
    if differ:
        shown = ", ".join(f"{k} = {given.get(k)!r} (bundled: {expected.get(k)!r})"
                          for k in differ[:3]) + (", ..." if len(differ) > 3 else "")
        source = (run.document or {}).get("source", "another file")
        raise RunError(f"{run.directory}: is not the bundled scenario {run.name} ({shown}; run "
                       f"from {source}), and the report grades the paper's scenarios; run "
                       f"`wmrgen sim --paper --force --out {directory}` to put them back, and "
                       "give your variant its own name (--name)")


def load_verify(directory: Path) -> list | None:
    """verify.json of ``directory``, or None when verify has not run there;
    :class:`RunError` naming it, and the command that writes it, when it is damaged."""
    try:
        return read_document(Path(directory) / VERIFY_JSON, kind=list)
    except RunError as exc:
        raise RunError(f"{exc}; run `wmrgen verify --out {directory}` again") from None
