"""What a tuning minimises and what it holds: the cost, a weighted sum of a run's
terms, and the limits, bounds on a signal at every grid point.

The terms are means over the run's grid points (``t = k dt``, k = 0 ... N), the
same whether they are taken of the symbolic rollout (:func:`cost_expression`) or
of a run's signals (:func:`cost_of`, which ``wmrgen sim`` reproduces):

- ``tracking``: e_D^2 + e_L^2 [m^2] over the last SETTLE_WINDOW seconds: the
  squared distance of point C from the reference point (e_D, e_L are its
  components along and across the robot's heading, eq (5));
- ``transient``: e_D^2 + e_L^2 [m^2] over the whole run;
- ``heading``: e_theta^2 [rad^2] over the last SETTLE_WINDOW seconds;
- ``command``: v^2 + w^2 [(m/s)^2 + (rad/s)^2] over the whole run.

A cost is written ``tracking + 0.001*command`` (DEFAULT_COST): terms joined by
``+``, each with an optional non-negative weight. A limit is written
``peak_abs_w<=5``: |w| <= 5 at every grid point, for any signal of the run.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from ..errors import ArgumentError

#: The window of the settled terms [s]: the last 10 s of the run (all of a shorter run).
SETTLE_WINDOW = 10.0
DEFAULT_COST = "tracking + 0.001*command"
#: Each term: the signals it squares and whether it is taken over the settle window.
TERMS = {"tracking": (("e_D", "e_L"), True), "transient": (("e_D", "e_L"), False),
         "heading": (("e_theta",), True), "command": (("v", "w"), False)}
_LIMIT = re.compile(r"^peak_abs_(?P<signal>[A-Za-z_][A-Za-z0-9_]*)\s*<=\s*(?P<value>\S+)$")


@dataclass(frozen=True)
class Cost:
    """``sum(weight * term)`` over ``parts`` ((weight, term name) pairs)."""

    parts: tuple[tuple[float, str], ...]

    @classmethod
    def parse(cls, text: str) -> "Cost":
        """``tracking + 0.001*command`` -> Cost; ArgumentError naming ``--cost`` else."""
        parts = []
        for piece in str(text).split("+"):
            weight, _, term = piece.strip().rpartition("*")
            term = term.strip()
            if term not in TERMS:
                raise ArgumentError(f"--cost {text!r}: unknown term {term!r} (terms: "
                                    f"{', '.join(TERMS)})", "unknown term")
            try:
                w = float(weight) if weight.strip() else 1.0
            except ValueError:
                raise ArgumentError(f"--cost {text!r}: the weight of {term} is not a number",
                                    "weight") from None
            if not (math.isfinite(w) and w >= 0):
                raise ArgumentError(f"--cost {text!r}: the weight of {term} must be finite "
                                    "and >= 0", "weight")
            parts.append((w, term))
        return cls(tuple(parts))

    def __str__(self) -> str:
        return " + ".join(term if w == 1 else f"{w:g}*{term}" for w, term in self.parts)

    @property
    def signals(self) -> set[str]:
        return {name for _, term in self.parts for name in TERMS[term][0]}


@dataclass(frozen=True)
class Limit:
    """|``signal``| <= ``bound`` at every grid point."""

    signal: str
    bound: float

    @classmethod
    def parse(cls, text: str) -> "Limit":
        match = _LIMIT.match(str(text).strip())
        if not match:
            raise ArgumentError(f"--limit {text!r}: write peak_abs_SIGNAL<=VALUE, e.g. "
                                "peak_abs_w<=5", "limit")
        try:
            bound = float(match["value"])
        except ValueError:
            bound = math.nan
        if not (math.isfinite(bound) and bound > 0):
            raise ArgumentError(f"--limit {text!r}: the bound must be a finite number > 0",
                                "limit")
        return cls(match["signal"], bound)

    def __str__(self) -> str:
        return f"peak_abs_{self.signal}<={self.bound:g}"


def settle_start(n_points: int, dt: float) -> int:
    """The first grid point of the settle window of a run of ``n_points`` points."""
    return max(0, n_points - 1 - int(round(SETTLE_WINDOW / dt)))


def term_values(rows, n_points: int, dt: float, mean, square, window) -> dict:
    """Each term from ``rows`` (signal -> row of the run), with the array operations
    given (``mean``, ``square``, ``window(row, first)``): one formula for the graph
    and for numpy."""
    first = settle_start(n_points, dt)
    values = {}
    for term, (names, settled) in TERMS.items():
        total = sum(square(rows[name]) for name in names)
        values[term] = mean(window(total, first) if settled else total)
    return values


def cost_of(signals: dict, dt: float, cost: Cost) -> tuple[float, dict]:
    """The cost of a run's signals (name -> array over the grid) and its terms."""
    n = len(signals["t"])
    terms = term_values(signals, n, dt, lambda a: float(np.mean(a)), np.square,
                        lambda a, first: a[first:])
    return sum(w * terms[t] for w, t in cost.parts), {t: terms[t] for _, t in cost.parts}
