"""Units as SI exponents: what an FMI ``<BaseUnit>`` says of a unit's name.

A unit is written as the specification writes it: symbols separated by spaces
(a product), at most one ``/`` (what follows divides), integer powers with
``^`` (``kg m^2``, ``rad/s^2``, ``N m s/rad``, ``1/m^2``). The symbols are
those of :data:`SYMBOLS`; ``-`` is a number without unit. Radians count as a
base unit, as FMI 2.0 counts them (section 2.2.2), so rad/s and 1/s differ.
"""

from __future__ import annotations

import re

from ..errors import UnitError

#: The base units of FMI 2.0's <BaseUnit>, in its attribute order.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: Each symbol the specification uses, as exponents of the base units.
SYMBOLS = {"kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1},
           "N": {"kg": 1, "m": 1, "s": -2}, "samples": {}}
#: Units of numbers without a physical unit.
DIMENSIONLESS = ("", "-")
_FACTOR = re.compile(r"^(?P<symbol>[A-Za-z]+|1)(\^(?P<power>-?\d+))?$")


def exponents(unit: str) -> dict[str, int]:
    """The nonzero SI exponents of ``unit`` by base unit (empty: dimensionless)."""
    if unit in DIMENSIONLESS:
        return {}
    numerator, _, denominator = unit.partition("/")
    if "/" in denominator:
        raise UnitError(f"unit {unit!r}: at most one '/'")
    total: dict[str, int] = {}
    for part, sign in ((numerator, 1), (denominator, -1)):
        for factor in part.split():
            match = _FACTOR.match(factor)
            if match is None or (match["symbol"] != "1" and match["symbol"] not in SYMBOLS):
                raise UnitError(f"unit {unit!r}: {factor!r} is not one of "
                                f"{', '.join(SYMBOLS)} with an integer power")
            if match["symbol"] == "1":
                continue
            power = sign * int(match["power"] or 1)
            for base, exponent in SYMBOLS[match["symbol"]].items():
                total[base] = total.get(base, 0) + power * exponent
    return {base: total[base] for base in BASE_UNITS if total.get(base)}


def element_unit(unit: str, index: int | None) -> str:
    """The unit of element ``index`` of a list whose unit is ``unit``: one unit for all,
    or one per element, comma-separated (``m, m, rad``)."""
    parts = [u.strip() for u in unit.split(",")]
    if index is None or len(parts) == 1:
        return unit
    return parts[index]
