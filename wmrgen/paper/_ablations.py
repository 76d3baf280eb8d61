"""The ablation runs the claims and the inconsistencies quote. Numpy only (no CasADi)."""

from __future__ import annotations

from ..sim._run_folder import RunFolder
from ._measures import converged

Runs = dict[str, RunFolder]

#: The same law (BFLBC, no compensation, no slip) on the circle for r = 1 and r = 0:
#: the pair isolates the effect of r.
R_TWINS = ("circle_bflbc_no_ndob_no_disturbance", "circle_bflbc_r0_no_disturbance")


def r_explains_offset(runs: Runs) -> bool:
    """True when the r = 1 twin stays off the circle and the r = 0 twin converges."""
    return (all(name in runs for name in R_TWINS) and not converged(runs[R_TWINS[0]].signals)
            and converged(runs[R_TWINS[1]].signals))
