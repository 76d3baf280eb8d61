"""The paper's plant: eq (1)-(4), every command achieved at once."""

from __future__ import annotations

from .._component import Plant


class Kinematic(Plant):
    """Eq (1) with the slip of eq (2)-(4): u_a = u, no state of its own."""

    name = "kinematic"
    description = "kinematic robot of eq (1)-(4): every command achieved at once"

    def held(self, s, u, p, dt):
        """Over a held sample it achieves u itself (and has no state)."""
        return u, s
