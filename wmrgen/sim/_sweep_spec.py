"""What a sweep varies, as typed values that check themselves.

:class:`Variation` is a key drawn uniformly in [low, high] (``--vary KEY=LO:HI``,
``vary={key: (low, high)}``), :class:`GridAxis` a key's values (``--grid
KEY=LO:HI:N`` or ``KEY=V1,V2,...``, ``grid={key: [values]}``), and
:class:`SweepSpec` the axes, the variations, the number of draws and the seed,
checked together. The command line and :func:`wmrgen.sweep` build the same
objects; the text is parsed here, once, and every rule that needs no scenario is
checked in these constructors (each raising
:class:`~wmrgen.errors.ArgumentError`). What needs the scenario (is the key a
number of its graph? is a drawn value inside its declaration?) is checked when
the sweep is planned (:mod:`._sweep_plan`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .._arguments import Range, real, whole_number
from ..errors import ArgumentError

#: Most cells a grid may have (a typo in N should not plan a billion builds).
MAX_CELLS = 100_000


class Variation(Range):
    """One varied key of a sweep, drawn uniformly in [low, high]: a runtime number of
    the scenario's graph, or an element of ``robot.initial_pose``."""

    FORM = "KEY=LO:HI, e.g. gains.kD=2:4"
    LABEL = "sweep: vary[{key!r}]"


def _cells_allowed(count: int) -> None:
    if count > MAX_CELLS:
        reason = f"the grid has {count} cells, more than {MAX_CELLS}"
        raise ArgumentError(f"sweep: {reason}", reason)


@dataclass(frozen=True)
class GridAxis:
    """One grid key and its values: numbers (floats, finite) or names (e.g. laws), each
    once, at least one."""

    key: str
    values: tuple

    def __post_init__(self):
        if not isinstance(self.key, str) or not self.key:
            reason = f"a grid axis needs a key, got {self.key!r}"
            raise ArgumentError(f"sweep: {reason}", reason)
        label = f"sweep: grid[{self.key!r}]"
        if isinstance(self.values, (str, bytes)) or not isinstance(self.values, Iterable):
            reason = f"must be a list of values, got {self.values!r}"
            raise ArgumentError(f"{label} {reason}", reason)
        values = tuple(self.values)
        for value in values:
            reason = _refusal(value)
            if reason:
                raise ArgumentError(f"{label}: {reason}", reason)
        values = tuple(v if isinstance(v, str) else float(v) for v in values)
        if not values:
            reason = "needs at least one value"
        elif len(set(values)) != len(values):
            reason = "a value appears twice"
        else:
            reason = None
        if reason:
            raise ArgumentError(f"{label}: {reason}", reason)
        _cells_allowed(len(values))
        object.__setattr__(self, "values", values)

    @classmethod
    def spaced(cls, key: str, low: float, high: float, count: int) -> GridAxis:
        """``count`` evenly spaced numbers from ``low`` to ``high``, ends included."""
        span = Range(key, low, high)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1 or (
                count == 1 and span.low != span.high):
            reason = "N must be >= 2 (or 1 with LO = HI)"
            raise ArgumentError(f"sweep: grid[{key!r}]: {reason}, got {count!r}", reason)
        _cells_allowed(count)  # before the values are made
        return cls(key, tuple(float(x) for x in np.linspace(span.low, span.high, count)))

    @classmethod
    def parse(cls, text: str) -> GridAxis:
        """``KEY=LO:HI:N`` (N evenly spaced numbers, ends included) or ``KEY=V1,V2,...``
        (numbers or names) -> GridAxis; the ArgumentError names the text."""
        key, eq, spec = text.partition("=")
        reason = "expected KEY=LO:HI:N or KEY=V1,V2,..., e.g. time.dt=0.01:0.05:5"
        parts = spec.split(":")
        if not (eq and key and spec) or len(parts) not in (1, 3):
            raise ArgumentError(f"{text!r}: {reason}", reason)
        try:
            if len(parts) == 3:
                try:
                    low, high, count = float(parts[0]), float(parts[1]), int(parts[2])
                except ValueError:
                    reason = "LO and HI must be numbers and N a whole number"
                    raise ArgumentError(f"{text!r}: {reason}", reason) from None
                return cls.spaced(key, low, high, count)
            return cls(key, tuple(_value(v.strip()) for v in spec.split(",")))
        except ArgumentError as exc:
            raise ArgumentError(f"{text!r}: {exc.reason}", exc.reason) from None

    @property
    def numeric(self) -> bool:
        return all(isinstance(v, float) for v in self.values)


def _value(text: str):
    """A grid value's text as a number, or a name when it is none."""
    try:
        return float(text)
    except ValueError:
        return text


def _refusal(value) -> str | None:
    """Why ``value`` cannot be a grid value, or None."""
    if isinstance(value, str):
        return "an empty value" if not value else None
    number = real(value)
    if number is None:
        return f"a value must be a number or a name, got {value!r}"
    if not math.isfinite(number):
        return f"{number!r} is not a finite number"
    return None


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs: the cells of the grid (the product of ``axes``, the first axis
    slowest), each with ``n`` draws of the ``variations`` from one generator seeded with
    ``seed`` (one run per cell without variations, ``n`` then None or 1)."""

    axes: tuple[GridAxis, ...] = ()
    variations: tuple[Variation, ...] = ()
    n: int | None = None
    seed: int = 0

    def __post_init__(self):
        axes, variations = tuple(self.axes), tuple(self.variations)
        for name, items, kind in (("grid", axes, GridAxis), ("vary", variations, Variation)):
            wrong = [x for x in items if not isinstance(x, kind)]
            if wrong:
                reason = f"{name} holds {kind.__name__}s, got {wrong[0]!r}"
                raise ArgumentError(f"sweep: {reason}", reason)
        keys = [a.key for a in axes] + [v.key for v in variations]
        twice = sorted({k for k in keys if keys.count(k) > 1})
        if twice:
            raise ArgumentError.between(
                "sweep", twice[0] + " is given twice (grid axes and {vary} keys must differ)",
                vary=None)
        if not keys:
            raise ArgumentError.between(
                "sweep", "nothing to vary; give {vary} (keys drawn at random) or {grid} "
                         "(a grid of values)", vary=None, grid=None)
        if self.n is not None:
            whole_number(self.n, "n")
        if not variations and self.n not in (None, 1):
            raise ArgumentError.between(
                "sweep", "{n=} without {vary} would repeat identical runs; give {vary} for "
                         "random draws, or leave {n} out for one run per cell",
                n=self.n, vary=None)
        if variations and self.n is None:
            raise ArgumentError.between("sweep", "give {n}, the number of draws (per grid cell)",
                                        n=None)
        whole_number(self.seed, "seed", least=0)
        _cells_allowed(math.prod(len(a.values) for a in axes))
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "variations", variations)

    @classmethod
    def of(cls, vary=None, grid=None, n: int | None = None, seed: int = 0) -> SweepSpec:
        """The spec of :func:`wmrgen.sweep`'s arguments: ``vary`` a dict ``{key: (low,
        high)}`` or Variations, ``grid`` a dict ``{key: [values]}`` or GridAxes."""
        return cls(_axes(grid), Variation.all_of(vary), n, seed)

    @property
    def runs_per_cell(self) -> int:
        return self.n if self.variations else 1

    @property
    def keys(self) -> list[str]:
        """The columns of the runs: the grid's keys, then the varied ones."""
        return [a.key for a in self.axes] + [v.key for v in self.variations]

    @property
    def numeric(self) -> list[bool]:
        """Whether each column of :attr:`keys` holds numbers (else names)."""
        return [a.numeric for a in self.axes] + [True] * len(self.variations)


def _axes(grid) -> tuple:
    if grid is None:
        return ()
    if not isinstance(grid, dict):
        return tuple(grid)
    return tuple(GridAxis(key, values) for key, values in grid.items())
