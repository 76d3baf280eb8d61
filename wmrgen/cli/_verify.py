"""``wmrgen verify``: each law's Lyapunov claim checked per configuration."""

from __future__ import annotations

from pathlib import Path

from .._arguments import whole_number
from .._locations import VERIFY_JSON
from ..codegen import load_library
from ._common import (build_options, out_option, scenario_arguments, scenarios_of, set_options,
                      usage_errors)

def _verify(args) -> int:
    from ..sim import simulate
    from ..verify import (BoxRange, observer_identity, observer_rows, table_header, verify,
                          write_verdicts)

    with usage_errors("--box"):
        box = [BoxRange.parse(item) for item in args.box]
    with usage_errors():  # the library's rule of its seed, named by the option
        whole_number(args.seed, "seed", least=0, where="verify")
    scenarios = scenarios_of(args)
    results: dict = {}

    def run(scenario):
        """The scenario's run (once per scenario), on its compiled library."""
        if scenario not in results:
            library = load_library(scenario, root=Path(args.build_root), compiler=args.compiler)
            results[scenario] = simulate(scenario, library, allow_divergence=True)
        return results[scenario]

    print(table_header())
    verdicts = verify(scenarios, seed=args.seed, box_override=box, run=run)
    observer = "proved" if observer_identity() else "NOT proved"
    print(f"observer: d_hat' = L (d - d_hat) on the generated ndob_rate graph: {observer}")
    print("  (for any input u the observer reads, with d = xi' - g(theta) u: the slip itself "
          "when it reads the velocity the robot achieved, observer.input = \"achieved\"; "
          "the slip plus g (u_a - u) when it reads the command of a robot that lags)")
    for row in observer_rows(verdicts):
        print(row)
    path = write_verdicts(verdicts, Path(args.out) / VERIFY_JSON)
    print(f"wrote {path}")
    return 0

def add_verify(commands) -> None:
    sub = commands.add_parser("verify", help="check each law's Lyapunov claim per configuration")
    scenario_arguments(sub, default_paper=True)
    set_options(sub)
    out_option(sub, "where verify.json goes")
    sub.add_argument("--seed", type=int, default=0, help="seed of the counterexample search")
    sub.add_argument("--box", action="append", default=[], metavar="NAME=LO:HI",
                     help="override one range of the box, e.g. --box e_D=-5:5 or "
                          "--box gains.kD=2:4 (repeatable)")
    build_options(sub)
    sub.set_defaults(run=_verify, paper=True, usage=sub.format_usage)
