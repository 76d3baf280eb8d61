"""The figure of a tuning (``tune.png``): the cost at each of IPOPT's iterations, and
each scenario's path with the robot before and after."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ._style import color, new_figure, plain_text


def tune_figure(history: list[dict], before: list[dict], after: list[dict],
                names: list[str], cost: str) -> Figure:
    """``history``: IPOPT's iterations (``cost`` each); ``before``/``after``: each
    scenario's run (signal -> array) with the gains before and after."""
    fig, axes = new_figure((11.0, 4.6), 1, 2)
    ax = axes[0, 0]
    costs = np.array([np.nan if entry["cost"] is None else entry["cost"] for entry in history],
                     dtype=float)
    ax.plot(np.arange(costs.size), costs, marker="o", markersize=3, color=color(0))
    shown = costs[np.isfinite(costs)]
    if shown.size and np.all(shown > 0) and shown.max() > 10 * shown.min():
        ax.set_yscale("log")
    ax.set_xlabel("IPOPT iteration")
    ax.set_ylabel(plain_text(f"cost: {cost}"))
    ax.set_title("cost at each iteration")
    ax = axes[0, 1]
    for i, (name, run0, run1) in enumerate(zip(names, before, after)):
        label = plain_text(name) if len(names) > 1 else ""
        if i == 0:
            ax.plot(run0["x_d"], run0["y_d"], color="0.6", linestyle=":", label="reference")
        ax.plot(run0["x"], run0["y"], color=color(2 * i + 1), alpha=0.8,
                label=f"before {label}".strip())
        ax.plot(run1["x"], run1["y"], color=color(2 * i), label=f"after {label}".strip())
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("point C before and after")
    ax.legend(fontsize="small")
    return fig
