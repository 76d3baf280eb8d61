"""How wmrgen's figures look: the palette, axis labels from the signal declarations,
titles, and angles drawn without false jumps.

Everything is set per figure and per axes (``Axes.set_prop_cycle``, explicit
colours), never through matplotlib's global ``rcParams`` or a style switch, so
drawing a wmrgen figure changes nothing in the caller's other figures.
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterable, Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..spec import CORE_SIGNALS, Signal

#: Okabe & Ito's colour-blind-safe palette (Okabe and Ito 2008, "Color Universal
#: Design"), by name.
OKABE_ITO = {"black": "#000000", "orange": "#E69F00", "sky blue": "#56B4E9",
             "bluish green": "#009E73", "yellow": "#F0E442", "blue": "#0072B2",
             "vermillion": "#D55E00", "reddish purple": "#CC79A7"}
#: The order lines take colours in: strong contrasts on white first, yellow (faint on
#: white) and black (kept for references) last.
CYCLE = tuple(OKABE_ITO[name] for name in ("blue", "vermillion", "bluish green",
                                           "reddish purple", "orange", "sky blue", "yellow",
                                           "black"))
REFERENCE_COLOR = OKABE_ITO["black"]
GRID_ALPHA = 0.3
#: Characters of a title line per inch of figure width at the default 12 pt title font.
TITLE_CHARS_PER_INCH = 10

#: Every core signal by name (the law's own signals come from a run's scenario).
CORE = {s.name: s for group in CORE_SIGNALS for s in group}


def color(index: int) -> str:
    """The ``index``-th colour of the palette (wrapping around)."""
    return CYCLE[index % len(CYCLE)]


#: Resolution of a figure shown in a notebook [dots per inch].
NOTEBOOK_DPI = 100


class ShownFigure(Figure):
    """A matplotlib Figure that a notebook shows by itself: IPython's rich display
    asks for ``_repr_png_``, so it needs no pyplot, no ``%matplotlib`` and no backend.
    Where the inline backend is on, its own printer of Figures is used instead."""

    def _repr_png_(self) -> bytes:
        import io

        buffer = io.BytesIO()
        self.savefig(buffer, format="png", dpi=NOTEBOOK_DPI)
        return buffer.getvalue()


def new_figure(size: tuple[float, float], rows: int = 1, columns: int = 1, **options):
    """A Figure (object API, constrained layout; shown by itself in a notebook) and its
    axes, each with the palette as its property cycle and a light grid."""
    fig = ShownFigure(figsize=size, layout="constrained")
    axes = fig.subplots(rows, columns, squeeze=False, **options)
    for ax in axes.flat:
        style_axes(ax)
    return fig, axes


def style_axes(ax: Axes) -> Axes:
    ax.set_prop_cycle(color=list(CYCLE))
    ax.grid(True, alpha=GRID_ALPHA)
    return ax


def signal_table(signals: Iterable[Signal] | Mapping[str, Signal] | None = None
                 ) -> dict[str, Signal]:
    """The core signals and ``signals`` (a law's own, e.g. from a run's scenario.json)
    by name; ``signals`` may also be a mapping of name to Signal."""
    extra = signals.values() if isinstance(signals, Mapping) else (signals or ())
    return {**CORE, **{s.name: s for s in extra}}


def label_of(name: str, table: Mapping[str, Signal]) -> str:
    """The mathtext label of a signal, or its column name when it is not declared."""
    return table[name].label if name in table else name


def unit_of(name: str, table: Mapping[str, Signal]) -> str:
    """The unit of a signal, or "" when it is not declared."""
    return table[name].unit if name in table else ""


def with_unit(text: str, unit: str) -> str:
    """An axis label: ``text [unit]``, or ``text`` alone when the unit is unknown."""
    return f"{text} [{unit}]" if unit else text


def axis_label(name: str, table: Mapping[str, Signal]) -> str:
    """e.g. ``$e_\\theta$ [rad]``."""
    return with_unit(label_of(name, table), unit_of(name, table))


#: The most characters of text from a file a figure shows (a description of 1 MB took
#: matplotlib minutes to lay out); longer text ends in an ellipsis.
DRAWN_CHARS = 300


def plain_text(text: str) -> str:
    """Text from a file (a scenario's name or description) shown as written: a dollar
    sign is not the start of mathtext; at most DRAWN_CHARS characters."""
    if len(text) > DRAWN_CHARS:
        text = text[:DRAWN_CHARS - 1] + "\u2026"
    return text.replace("$", r"\$")


def fit_title(title: str, fig: Figure, points: float = 12.0) -> str:
    """``title`` broken into lines that fit the figure's width at a font of ``points``
    (words are not split)."""
    width = max(20, int(fig.get_figwidth() * TITLE_CHARS_PER_INCH * 12.0 / points))
    return "\n".join(textwrap.fill(line, width, break_long_words=False,
                                   break_on_hyphens=False) for line in title.split("\n"))


def break_wraps(t: np.ndarray, angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An angle signal with its line broken where it wraps at +-pi.

    A step of more than pi between neighbouring points is a wrap (a continuous
    angle sampled on a grid does not turn that far in one step); a NaN point is
    inserted there, so the line ends at one edge and starts again at the other
    instead of drawing a vertical jump. Every other point is the recorded value
    (the plot shows the wrapped angle; it is not unwrapped).
    """
    angle = np.asarray(angle, dtype=float)
    t = np.asarray(t, dtype=float)
    where = np.flatnonzero(np.abs(np.diff(angle)) > np.pi) + 1
    if where.size == 0:
        return t, angle
    return np.insert(t, where, np.nan), np.insert(angle, where, np.nan)


def time_series(run: Mapping[str, np.ndarray], name: str, table: Mapping[str, Signal]
                ) -> tuple[np.ndarray, np.ndarray]:
    """(t, signal) as drawn: angles (unit rad) with their line broken at the wrap."""
    if unit_of(name, table) == "rad":
        return break_wraps(run["t"], run[name])
    return run["t"], run[name]
