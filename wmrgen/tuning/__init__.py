"""Gain tuning with exact gradients through the compiled closed loop: :func:`tune`."""

from ._objective import DEFAULT_COST, SETTLE_WINDOW, TERMS, Cost, Limit, cost_of
from ._tune import TuneResult, tune

__all__ = ["DEFAULT_COST", "SETTLE_WINDOW", "TERMS", "Cost", "Limit", "TuneResult", "cost_of",
           "tune"]
