"""The run's C loop: ``wmrgen_simulate`` over the generated ``step_core``, appended to
the library's C (templates/simulate.c.in). One call simulates a whole block of a run:
no Python, no nested horizon functions, no copy of the signals between levels."""

from __future__ import annotations

from ._templates import render, text_of

#: The loop's C symbol in every structure's library.
SIMULATE_SYMBOL = "wmrgen_simulate"
#: The functions the loop calls, by name (model.simulation_functions).
LOOP_FUNCTIONS = ("timed_at", "derived", "step_core")


def simulation_loop(functions) -> str:
    """The C of the loop for the library of ``functions`` (empty when they hold no
    ``step_core``: a plant simulated outside the graphs)."""
    named = {f.name(): f for f in functions}
    if not all(name in named for name in LOOP_FUNCTIONS):
        return ""
    at_grid, derived, core = (named[name] for name in LOOP_FUNCTIONS)
    used = (at_grid, derived, core)
    nr, nq = core.size1_in(1), core.size1_in(4)
    return render("simulate.c.in", symbol=SIMULATE_SYMBOL, nx=core.size1_in(0),
                  nr=nr, nr_alloc=max(nr, 1), nq_alloc=max(nq, 1), ny=core.size1_out(2),
                  nw=max(1, *(f.sz_w() for f in used)), niw=max(1, *(f.sz_iw() for f in used)),
                  narg=max(5, *(f.sz_arg() for f in used)),
                  nres=max(3, *(f.sz_res() for f in used)))


def template_text() -> str:
    """The loop's template, unrendered (it enters the generator's identity)."""
    return text_of("simulate.c.in")
