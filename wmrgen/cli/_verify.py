"""``wmrgen verify``: each law's Lyapunov claim checked per configuration."""

from __future__ import annotations

import math
from pathlib import Path

from ..codegen import load_library
from ..errors import ScenarioError, UsageError
from ._common import DEFAULT_OUT, build_options, scenario_arguments, scenarios_of

def _parse_box(items: list[str]) -> dict:
    box = {}
    for item in items:
        name, _, bounds = item.partition("=")
        lo, sep, hi = bounds.partition(":")
        if not (name and sep):
            raise UsageError(f"--box {item!r}: expected NAME=LO:HI, e.g. e_D=-5:5")
        try:
            box[name] = (float(lo), float(hi))
        except ValueError:
            raise UsageError(f"--box {item!r}: LO and HI must be numbers") from None
        if not (math.isfinite(box[name][0]) and math.isfinite(box[name][1])
                and box[name][0] <= box[name][1]):
            raise UsageError(f"--box {item!r}: need finite LO <= HI")
    return box

def _verify(args) -> int:
    from ..sim import simulate
    from ..verify import (OBSERVER_BOUND_SLACK, observer_bound_excess, observer_identity,
                          table_header, verify, write_verdicts)

    box = _parse_box(args.box)
    scenarios = scenarios_of(args)
    results: dict = {}

    def run(scenario):
        """The scenario's run (once per scenario), on its compiled library."""
        if scenario not in results:
            library = load_library(scenario, root=Path(args.build_root), compiler=args.compiler)
            results[scenario] = simulate(scenario, library, allow_divergence=True)
        return results[scenario]

    print(table_header())
    try:
        verdicts = verify(scenarios, seed=args.seed, box_override=box, run=run)
    except ValueError as exc:
        raise ScenarioError(f"verify: {exc}") from None
    observer = "proved" if observer_identity() else "NOT proved"
    print(f"observer: d_hat' = L (d - d_hat) on the generated ndob_rate graph: {observer}")
    runs = [s for s in scenarios if s.structure.control == "continuous" and s.structure.slip]
    if runs:
        excess = observer_bound_excess(run(runs[0]))
        verdict = "holds" if excess <= OBSERVER_BOUND_SLACK else "VIOLATED"
        print(f"observer on a run of {runs[0].name}: |d_hat - d| <= exp(-L t)|e(0)| + "
              f"(1 - exp(-L t)) max|d'|/L {verdict} (worst excess {excess:.2e} m/s, "
              f"slack {OBSERVER_BOUND_SLACK:g})")
    path = write_verdicts(verdicts, Path(args.out) / "verify.json")
    print(f"wrote {path}")
    return 0

def add_verify(commands) -> None:
    sub = commands.add_parser("verify", help="check each law's Lyapunov claim per configuration")
    scenario_arguments(sub, default_paper=True)
    sub.add_argument("--out", default=str(DEFAULT_OUT), help="where verify.json goes (default: out)")
    sub.add_argument("--seed", type=int, default=0, help="seed of the counterexample search")
    sub.add_argument("--box", action="append", default=[], metavar="NAME=LO:HI",
                     help="override one range of the box, e.g. --box e_D=-5:5 or "
                          "--box gains.kD=2:4 (repeatable)")
    build_options(sub)
    sub.set_defaults(run=_verify, paper=True, usage=sub.format_usage)
