"""Arguments that check themselves: a named range ``NAME=LO:HI`` (a sweep's varied key,
a range of the verifier's box), a whole-number count and a positive number.

The command line and the Python functions build the same objects: the text is parsed
here, once (:meth:`Range.parse`), and each rule is checked in one place, the
constructor, which raises :class:`~wmrgen.errors.ArgumentError`. The command line
shows that error as a usage mistake under its own option's name.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import ClassVar

from .errors import ArgumentError


def real(value) -> float | None:
    """``value`` as a float when it is a real number (not a bool, not text), else None."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    return float(value)


@dataclass(frozen=True)
class Range:
    """The closed range [low, high] of the quantity ``key``: finite numbers, low <= high.

    Subclasses name the text they read (:attr:`FORM`) and how a message names them
    (:attr:`LABEL`).
    """

    key: str
    low: float
    high: float
    #: The text :meth:`parse` reads, with an example.
    FORM: ClassVar[str] = "NAME=LO:HI, e.g. x=-1:1"
    #: How a message names the range (``{key}`` is filled in).
    LABEL: ClassVar[str] = "{key}"

    def __post_init__(self):
        if not isinstance(self.key, str) or not self.key:
            reason = f"a range needs a name, got {self.key!r}"
            raise ArgumentError(reason, reason)
        low, high = real(self.low), real(self.high)
        if low is None or high is None:
            reason = f"LO and HI must be numbers, got {self.low!r}, {self.high!r}"
        elif not (math.isfinite(low) and math.isfinite(high) and low <= high):
            reason = f"need finite LO <= HI, got {low!r}:{high!r}"
        else:
            object.__setattr__(self, "low", low)
            object.__setattr__(self, "high", high)
            return
        raise ArgumentError(f"{self.LABEL.format(key=self.key)}: {reason}", reason)

    @classmethod
    def parse(cls, text: str):
        """``NAME=LO:HI`` -> a range; the ArgumentError names the text."""
        key, eq, bounds = text.partition("=")
        low, colon, high = bounds.partition(":")
        if not (eq and colon and key):
            reason = f"expected {cls.FORM}"
            raise ArgumentError(f"{text!r}: {reason}", reason)
        try:
            lo, hi = float(low), float(high)
        except ValueError:
            reason = "LO and HI must be numbers"
            raise ArgumentError(f"{text!r}: {reason}", reason) from None
        try:
            return cls(key, lo, hi)
        except ArgumentError as exc:
            raise ArgumentError(f"{text!r}: {exc.reason}", exc.reason) from None

    @property
    def bounds(self) -> tuple[float, float]:
        return self.low, self.high

    @classmethod
    def all_of(cls, ranges) -> tuple:
        """``ranges`` as ranges of this kind: a dict ``{key: (low, high)}``, or ranges
        (given as they are); None is none."""
        if ranges is None:
            return ()
        if not isinstance(ranges, dict):
            return tuple(ranges)
        out = []
        for key, bounds in ranges.items():
            try:
                low, high = bounds
            except (TypeError, ValueError):
                reason = f"must be (low, high), got {bounds!r}"
                raise ArgumentError(f"{cls.LABEL.format(key=key)} {reason}", reason) from None
            out.append(cls(key, low, high))
        return tuple(out)


def whole_number(value, argument: str, least: int = 1, where: str = "sweep") -> int:
    """``value`` when it is a whole number >= ``least`` (an int, not a bool); else an
    ArgumentError naming ``argument`` of the call ``where``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        reason = f"must be a whole number >= {least}, got {value!r}"
        raise ArgumentError(f"{where}: {argument} {reason}", reason, argument)
    return int(value)


def positive_number(value, argument: str, where: str) -> float:
    """``value`` as a float when it is a finite real number > 0; else an ArgumentError
    naming ``argument`` of the call ``where``."""
    number = real(value)
    if number is None or not (math.isfinite(number) and number > 0):
        reason = f"must be a positive number, got {value!r}"
        raise ArgumentError(f"{where}: {argument} {reason}", reason, argument)
    return number
