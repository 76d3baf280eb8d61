"""What the report reads: the run folders under ``out/`` and ``out/verify.json``.

A run's figures (peaks, initial values, final errors, RMS) come from its
metrics.json, which ``wmrgen sim`` computes from every grid point; only what
metrics.json does not hold is measured on the saved samples, which
``--every K`` may have thinned. Numpy and json only.
"""

from __future__ import annotations

from pathlib import Path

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
    return runs


def load_verify(directory: Path) -> list | None:
    """verify.json of ``directory``, or None when verify has not run there;
    :class:`RunError` naming it, and the command that writes it, when it is damaged."""
    try:
        return read_document(Path(directory) / "verify.json", kind=list)
    except RunError as exc:
        raise RunError(f"{exc}; run `wmrgen verify --out {directory}` again") from None
