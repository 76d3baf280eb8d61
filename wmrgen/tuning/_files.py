"""The folder ``wmrgen tune`` writes, whole: each scenario tuned as a TOML file
(``<name>_tuned.toml``, with the cost before and after in its first lines),
``history.json`` (the result and IPOPT's iterations) and ``tune.png``."""

from __future__ import annotations

from pathlib import Path

from .._io import json_text, replace_directory, save_figure, staging_directory
from ..scenario._write import scenario_toml
from ._tune import TuneResult

HISTORY = "history.json"
FIGURE = "tune.png"


def _comment(result: TuneResult, name: str) -> str:
    costs = result.scenario_costs[name]
    tuned = ", ".join(f"{k} = {v:.6g} (was {result.start[k]:.6g})" for k, v in result.values.items())
    return (f"Tuned by wmrgen tune: {tuned}\n"
            f"cost {result.cost}: {costs['before']:.9g} before, {costs['after']:.9g} after"
            + (f"\nunder {', '.join(result.limits)}" if result.limits else "")
            + f"\nIPOPT: {result.status} after {result.iterations} iterations")


def write_tuning(result: TuneResult, directory: Path) -> list[Path]:
    """Write the tuning's folder ``directory`` (replaced whole); the files."""
    from ..plots._tune_figure import tune_figure

    directory = Path(directory)
    staging = staging_directory(directory)
    try:
        names = []
        for scenario in result.tuned:
            original = scenario.name.removesuffix("_tuned")
            name = f"{scenario.name}.toml"
            (staging / name).write_text(scenario_toml(scenario, _comment(result, original)))
            names.append(name)
        (staging / HISTORY).write_text(json_text(result.document()))
        figure = tune_figure(result.history, result.runs_before, result.runs_after,
                             [s.name for s in result.scenarios], result.cost)
        save_figure(figure, staging / FIGURE, dpi=120)
        replace_directory(staging, directory)
    finally:
        if staging.exists():
            import shutil
            shutil.rmtree(staging, ignore_errors=True)
    return [directory / n for n in (*names, HISTORY, FIGURE)]
