"""``wmrgen tune``: gains tuned by IPOPT with the exact gradient of the compiled run."""

from __future__ import annotations

from pathlib import Path

from .._arguments import Range
from .._locations import TUNE_SUFFIX
from ..scenario import load_scenario
from ._common import build_options, out_option, relative, usage_errors, with_sets, set_options


def _tune(args) -> int:
    from ..tuning import tune
    from ..tuning._files import write_tuning

    with usage_errors("--bounds"):
        bounds = {r.key: (r.low, r.high) for r in (Range.parse(b) for b in args.bounds)}
    scenario = with_sets(load_scenario(args.scenario), args)
    result = tune(scenario, args.keys, bounds, args.cost, args.limit, args.scenarios,
                  args.aggregate, args.max_iter, progress=True, root=Path(args.build_root),
                  max_seconds=args.max_seconds)
    directory = Path(args.out) / f"{scenario.name}{TUNE_SUFFIX}"
    write_tuning(result, directory)
    print(f"tuned {', '.join(result.keys)} of {scenario.name}: cost {result.cost_before:.6g} "
          f"-> {result.cost_after:.6g} ({result.status}, {result.iterations} iterations, "
          f"{result.rollouts} rollouts and {result.jacobians} Jacobians in "
          f"{result.seconds:.1f} s)")
    for key, value in result.values.items():
        print(f"  {key} = {value:.9g}  (was {result.start[key]:.9g})")
    print(f"  active at the end: {', '.join(result.active) or 'none'}")
    print(f"wrote {relative(directory)}/ ({scenario.name}_tuned.toml, history.json, tune.png)")
    return 0


def add_tune(commands) -> None:
    sub = commands.add_parser("tune", help="tune runtime keys (gains) with IPOPT and the exact "
                                           "gradient of the compiled run")
    sub.add_argument("scenario", help="scenario .toml file")
    set_options(sub)
    sub.add_argument("--keys", required=True,
                     help="runtime keys to tune, comma-separated, e.g. gains.kD,gains.kL")
    sub.add_argument("--bounds", action="append", default=[], metavar="KEY=LO:HI",
                     help="a tuned key's range, within its declared one (repeatable)")
    sub.add_argument("--cost", default="tracking + 0.001*command",
                     help="weighted terms: tracking, transient, heading, command "
                          "(default: tracking + 0.001*command)")
    sub.add_argument("--limit", action="append", default=[], metavar="peak_abs_SIGNAL<=VALUE",
                     help="|signal| <= value at every grid point, a constraint (repeatable)")
    sub.add_argument("--scenarios", nargs="+", default=[], metavar="FILE",
                     help="more scenarios tuned together (other poses, plants, disturbances)")
    sub.add_argument("--aggregate", choices=("mean", "worst"), default="mean",
                     help="of several scenarios' costs (default: mean)")
    sub.add_argument("--max-iter", type=int, default=200, help="IPOPT's iterations at most")
    sub.add_argument("--max-seconds", type=float, default=600.0,
                     help="the longest the tuning may take; IPOPT then stops with what it has")
    out_option(sub, "output directory: writes OUT/<name>-tune/")
    build_options(sub)
    sub.set_defaults(run=_tune, usage=sub.format_usage)


def _tuning_study(args) -> int:
    from ..tuning._study import write_tuning_study

    path = write_tuning_study(Path(args.out), progress=lambda text: print(f"  {text}",
                                                                          flush=True))
    print(f"wrote {relative(path)}")
    return 0


def add_tuning_study(commands) -> None:
    sub = commands.add_parser("tuning-study", help="the report's tuning study: each law tuned "
                                                   "under |w|, |v| <= 5 (out/tuning.json)")
    out_option(sub)
    sub.set_defaults(run=_tuning_study, usage=sub.format_usage)
