"""The paper's figures 2-11 and the comparison, from the runs of its scenarios.

Drawn by the general figure functions of :mod:`wmrgen.plots` (the same ones
``wmrgen plot`` and ``SimulationResult.plot()`` use for any run); this module
only chooses which run goes into which figure and how the figure is titled.
"""

from __future__ import annotations

from collections.abc import Iterable

from matplotlib.figure import Figure

from ..plots import (Run, comparison_figure, control_figure, disturbance_figure, error_figure,
                     trajectory_figure)
from ..spec import NORMALISED_ERROR, Signal

#: The paper's experiments (sections 4.1, 4.2) as scenario names.
STRAIGHT, CIRCLE, CONVENTIONAL = "straight_proposed", "circle_proposed", "circle_conventional"
#: The BFLBC's own signal as figs 3 and 8 show it beside e_D: the law's declaration
#: itself (it lives in wmrgen.spec, no CasADi), which labels it in runs saved without
#: signal declarations too.
PAPER_LAW_SIGNALS = (NORMALISED_ERROR,)


def paper_figures(runs: dict[str, Run],
                  signals: dict[str, Iterable[Signal]] | None = None) -> dict[str, Figure]:
    """Our figs 2-11 and the comparison, by file stem, from the runs present in ``runs``;
    ``signals`` may give a run's declared signals by its name (default: the BFLBC's)."""
    declared = lambda name: {**{s.name: s for s in PAPER_LAW_SIGNALS},
                             **{s.name: s for s in (signals or {}).get(name, ())}}
    makers = {
        STRAIGHT: [
            ("fig02_straight_control", control_figure, "Fig 2: control signals, straight path (proposed)"),
            ("fig03_straight_errors", error_figure, "Fig 3: posture error, straight path (proposed)"),
        ],
        CIRCLE: [
            ("fig04_circle_proposed_trajectory", trajectory_figure, "Fig 4: circle, proposed controller"),
            ("fig06_circle_proposed_control", control_figure, "Fig 6: control signals, circle (proposed)"),
            ("fig08_circle_proposed_errors", error_figure, "Fig 8: posture error, circle (proposed)"),
            ("fig10_ndob_D", _along("D"), "Fig 10: NDOB estimate along D, circle (proposed)"),
            ("fig11_ndob_L", _along("L"), "Fig 11: NDOB estimate along L, circle (proposed)"),
        ],
        CONVENTIONAL: [
            ("fig05_circle_conventional_trajectory", trajectory_figure, "Fig 5: circle, conventional BC"),
            ("fig07_circle_conventional_control", control_figure, "Fig 7: control signals, circle (conventional BC)"),
            ("fig09_circle_conventional_errors", error_figure, "Fig 9: posture error, circle (conventional BC)"),
        ],
    }
    figures = {}
    for scenario, entries in makers.items():
        if scenario in runs:
            for stem, make, title in entries:
                figures[stem] = make(runs[scenario], title, signals=declared(scenario))
                _name_scenario(figures[stem], scenario)
    if CIRCLE in runs and CONVENTIONAL in runs:
        figures["comparison_circle"] = comparison_figure(
            {"proposed (BFLBC + NDOB)": runs[CIRCLE], "conventional BC, eq (5)": runs[CONVENTIONAL]},
            f"Circle: proposed against conventional backstepping [{CIRCLE}, {CONVENTIONAL}]")
    return dict(sorted(figures.items()))


def _along(axis: str):
    return lambda run, title, signals: disturbance_figure(run, axis, title, signals=signals)


def _name_scenario(fig: Figure, scenario: str) -> None:
    """Append the scenario's name to the figure's title (suptitle or axes title)."""
    if fig.get_suptitle():
        fig.suptitle(f"{fig.get_suptitle()} [{scenario}]")
    else:
        ax = fig.axes[0]
        ax.set_title(f"{ax.get_title()} [{scenario}]")
