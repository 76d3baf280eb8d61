"""The paper's figures 2-11 and the comparison, from the runs of its scenarios.

Drawn by the general figure functions of :mod:`wmrgen.plots`; this module only
chooses which run goes into which figure and how the figure is titled.
"""

from __future__ import annotations

from matplotlib.figure import Figure

from ..plots import (Run, comparison_figure, control_figure, disturbance_figure, error_figure,
                     trajectory_figure)

#: The paper's experiments (sections 4.1, 4.2) as scenario names.
STRAIGHT, CIRCLE, CONVENTIONAL = "straight_proposed", "circle_proposed", "circle_conventional"


def paper_figures(runs: dict[str, Run]) -> dict[str, Figure]:
    """Our figs 2-11 and the comparison, by file stem, from the runs present in ``runs``."""
    makers = {
        STRAIGHT: [
            ("fig02_straight_control", lambda r: control_figure(r, "Fig 2: control signals, straight path (proposed)")),
            ("fig03_straight_errors", lambda r: error_figure(r, "Fig 3: posture error, straight path (proposed)")),
        ],
        CIRCLE: [
            ("fig04_circle_proposed_trajectory", lambda r: trajectory_figure(r, "Fig 4: circle, proposed controller")),
            ("fig06_circle_proposed_control", lambda r: control_figure(r, "Fig 6: control signals, circle (proposed)")),
            ("fig08_circle_proposed_errors", lambda r: error_figure(r, "Fig 8: posture error, circle (proposed)")),
            ("fig10_ndob_D", lambda r: disturbance_figure(r, "D", "Fig 10: NDOB estimate along D, circle (proposed)")),
            ("fig11_ndob_L", lambda r: disturbance_figure(r, "L", "Fig 11: NDOB estimate along L, circle (proposed)")),
        ],
        CONVENTIONAL: [
            ("fig05_circle_conventional_trajectory", lambda r: trajectory_figure(r, "Fig 5: circle, conventional BC")),
            ("fig07_circle_conventional_control", lambda r: control_figure(r, "Fig 7: control signals, circle (conventional BC)")),
            ("fig09_circle_conventional_errors", lambda r: error_figure(r, "Fig 9: posture error, circle (conventional BC)")),
        ],
    }
    figures = {}
    for scenario, entries in makers.items():
        if scenario in runs:
            for stem, make in entries:
                figures[stem] = make(runs[scenario])
                _name_scenario(figures[stem], scenario)
    if CIRCLE in runs and CONVENTIONAL in runs:
        figures["comparison_circle"] = comparison_figure(
            {"proposed (BFLBC + NDOB)": runs[CIRCLE], "conventional BC, eq (5)": runs[CONVENTIONAL]},
            f"Circle: proposed against conventional backstepping [{CIRCLE}, {CONVENTIONAL}]")
    return dict(sorted(figures.items()))


def _name_scenario(fig: Figure, scenario: str) -> None:
    """Append the scenario's name to the figure's title (suptitle or axes title)."""
    if fig.get_suptitle():
        fig.suptitle(f"{fig.get_suptitle()} [{scenario}]")
    else:
        ax = fig.axes[0]
        ax.set_title(f"{ax.get_title()} [{scenario}]")
