"""A run's C: ``wmrgen_simulate``, the loop over the generated ``step_core``, and
``wmrgen_reduce``, the Tracker of :mod:`wmrgen._metrics` folding the signals into
the run's figures and status as they are written; both appended to the library's C
(templates/simulate.c.in). One call simulates a whole block of a run and one call
judges it: no Python per step, no nested horizon functions, no signal read twice."""

from __future__ import annotations

from .. import _metrics
from ._templates import c_double, render, text_of

#: The loop's and the reducer's C symbols in every structure's library.
SIMULATE_SYMBOL = "wmrgen_simulate"
REDUCE_SYMBOL = "wmrgen_reduce"
#: The functions the loop calls, by name (model.simulation_functions).
LOOP_FUNCTIONS = ("timed_at", "derived", "step_core")
#: The reducer's state, in its order: the reductions of a Tracker (as the batch kernel
#: keeps them), the scales of the divergence bounds, and where the run first diverged
#: (grid index, its t, the index of the check in _metrics.DIVERGENCE_REASONS, the
#: signal's column or -1 for the position error, and its value).
RUN_STATE = ("v0", "w0", "e0", "peak_v", "peak_w", "sum_sq", "judged_sq", "dhat",
             "last_e_D", "last_e_L", "last_e_theta", "diverged", "v_scale", "w_scale",
             "e_scale", "diverged_at", "t", "reason", "signal", "value")
#: The signals the reducer reads.
READ = ("t", "v", "w", "v_r", "w_r", "e_D", "e_L", "e_theta", "d_x", "d_y", "d_hat_x",
        "d_hat_y")


def rule_data(names) -> dict:
    """What a kernel that judges runs is emitted from besides its graphs (JSON; it keys the
    build): the signal names in the step's output order and the divergence rule of
    :mod:`wmrgen._metrics`."""
    names = list(names)
    return {"signals": names,
            "demanded": {n: (d if d in names else n) for n, d in _metrics.DEMANDED.items()},
            "divergence_factor": _metrics.DIVERGENCE_FACTOR,
            "scale_floor": _metrics.SCALE_FLOOR}


def simulation_loop(functions, data: dict | None) -> str:
    """The C of the loop and the reducer for the library of ``functions`` and its
    :func:`rule_data` (empty when the functions hold no ``step_core``: a plant
    simulated outside the graphs)."""
    named = {f.name(): f for f in functions}
    if not all(name in named for name in LOOP_FUNCTIONS):
        return ""
    used = tuple(named[name] for name in LOOP_FUNCTIONS)
    core = used[2]
    if data is None:
        raise ValueError("the run's loop judges the run: build the library with "
                         "data=rule_data(signal names)")
    names = data["signals"]
    if len(names) != core.size1_out(2):
        raise ValueError(f"step_core records {core.size1_out(2)} signals, the data names "
                         f"{len(names)}")
    nr, nq = core.size1_in(1), core.size1_in(4)
    columns = {f"s_{n}": names.index(n) for n in READ}
    columns.update(s_v_asked=names.index(data["demanded"]["v"]),
                   s_w_asked=names.index(data["demanded"]["w"]))
    return render("simulate.c.in", symbol=SIMULATE_SYMBOL, reduce_symbol=REDUCE_SYMBOL,
                  nx=core.size1_in(0), nr=nr, nr_alloc=max(nr, 1), nq_alloc=max(nq, 1),
                  ny=core.size1_out(2),
                  nw=max(1, *(f.sz_w() for f in used)), niw=max(1, *(f.sz_iw() for f in used)),
                  narg=max(5, *(f.sz_arg() for f in used)),
                  nres=max(3, *(f.sz_res() for f in used)),
                  divergence_factor=c_double(data["divergence_factor"]),
                  scale_floor=c_double(data["scale_floor"]),
                  state=[{"name": n, "index": i} for i, n in enumerate(RUN_STATE)], **columns)


def template_text() -> str:
    """The template, unrendered (it enters the generator's identity)."""
    return text_of("simulate.c.in")
