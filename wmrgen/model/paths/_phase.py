"""The rule of a path's angle w t + phi (circle, lemniscate): the time must show in it.

The angle is a double, so it holds about 16 digits: near a large phase its
neighbouring doubles are far apart, and ``w t + phi`` rounds the time away. The
doubles near the angle's largest magnitude |phi| + |w| t_end are at most
:data:`EPSILON` times it apart; where that exceeds
:data:`~wmrgen.model._reference.MOTION_TOLERANCE` of the angle's change over half a
step, |w| dt / 2 (RK4's finest reading of the path), the reference stands still for
a while and then jumps (``path.phase = 1e300`` never moves at all) although v_r says
it moves: the phase is refused.
"""

from __future__ import annotations

import numpy as np

from ...spec import Constraint, Parameter
from .._reference import MOTION_TOLERANCE
from .._time import DT, T_END

#: Relative spacing of doubles (2^-52): doubles near x are at most EPSILON |x| apart.
EPSILON = float(np.finfo(float).eps)


def _largest(t_end, omega, phase):
    """The angle's largest magnitude over the run [rad]."""
    return abs(phase) + abs(omega) * t_end


def _keeps_time(dt, t_end, omega, phase):
    # arithmetic only, so that the rule also holds on arrays (a sweep) and CasADi symbols;
    # an angle beyond the doubles (inf) compares False: refused
    return _largest(t_end, omega, phase) * EPSILON <= MOTION_TOLERANCE * abs(omega) * dt / 2


def _message(dt, t_end, omega, phase) -> str:
    largest = _largest(t_end, omega, phase)
    return (f"{phase:g} rounds the time away: doubles near the angle w t + phi (up to "
            f"{largest:.3g} rad) are up to {largest * EPSILON:.3g} rad apart, more than "
            f"{MOTION_TOLERANCE:g} of its change over half a step (|w| dt / 2 = "
            f"{abs(omega) * dt / 2:.3g} rad), so the reference would not move as v_r says; "
            "reduce the phase modulo 2 pi")


def phase_constraint(omega: Parameter, phase: Parameter) -> Constraint:
    """The rule of the module docstring for the keys ``omega`` and ``phase``."""
    return Constraint((DT.key, T_END.key, omega.key, phase.key), _keeps_time, _message,
                      f"(|phi| + |w| t_end) 2^-52 <= {MOTION_TOLERANCE:g} |w| dt / 2",
                      reported=phase.key)
