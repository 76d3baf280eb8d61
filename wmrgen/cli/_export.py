"""``wmrgen export-c`` and ``export-fmu``: the controller as standalone C and as an FMU."""

from __future__ import annotations

from pathlib import Path

from ..scenario import load_scenario
from ._common import set_options, with_sets

def _pose_option(sub) -> None:
    sub.add_argument("--pose", choices=("c", "axle"), default="c",
                     help="the point whose pose the controller reads: c, point C (robot.r "
                          "ahead of the axle midpoint; the default), or axle, the axle "
                          "midpoint (odometry's pose), which it moves robot.r ahead to C")
    sub.add_argument("--reference", choices=("path", "external"), default="path",
                     help="path: the scenario's path compiled in (the default); external: "
                          "the reference is an input of every sample, the planner's position "
                          "and its first two time derivatives (x_d, y_d, x_d', y_d', x_d'', "
                          "y_d'')")


def _export(args) -> int:
    from ..codegen._export import export_c
    from ..codegen._plan import export_structure

    from ..errors import ExportError, ForeignFolder

    scenario = with_sets(load_scenario(args.scenario), args)
    try:
        files = export_c(scenario, Path(args.out), args.compiler, force=args.force,
                         pose=args.pose, reference=args.reference)
    except ForeignFolder as exc:  # the option as this command names it
        raise ExportError(exc.worded("--force")) from None
    print(f"wrote {len(files)} files to {args.out}/ for {scenario.name} "
          f"({export_structure(scenario).label}); `make -C {args.out} run` builds the example")
    return 0

def add_export_c(commands) -> None:
    sub = commands.add_parser("export-c", help="standalone C99 controller + observer folder")
    sub.add_argument("scenario", help="scenario .toml file")
    set_options(sub)
    sub.add_argument("--out", required=True, help="folder to write")
    sub.add_argument("--compiler", default=None, help="C compiler for the size measurement")
    sub.add_argument("--force", action="store_true",
                     help="write into a non-empty folder export-c did not write (files of "
                          "the export's names are replaced, the others kept)")
    _pose_option(sub)
    sub.set_defaults(run=_export, usage=sub.format_usage)

def _export_fmu(args) -> int:
    from ..codegen._fmu import export_fmu

    scenario = with_sets(load_scenario(args.scenario), args)
    path = export_fmu(scenario, Path(args.out), args.closed_loop, args.compiler, pose=args.pose,
                      reference=args.reference, plant=args.plant)
    kind = ("controller and example plant" if args.closed_loop else
            f"plant ({scenario.structure.plant})" if args.plant else "controller")
    print(f"wrote {path} ({path.stat().st_size // 1024} kB): FMI 2.0 co-simulation FMU of the "
          f"{kind} of {scenario.name}, communication step {scenario.dt:g} s")
    return 0

def add_export_fmu(commands) -> None:
    sub = commands.add_parser("export-fmu", help="FMI 2.0 co-simulation FMU of the sampled "
                                                 "controller (or, --closed-loop, with the plant)")
    sub.add_argument("scenario", help="scenario .toml file")
    set_options(sub)
    sub.add_argument("--out", required=True, help="the .fmu file to write")
    sub.add_argument("--closed-loop", action="store_true",
                     help="the controller with the example plant: outputs the signals of sim")
    sub.add_argument("--plant", action="store_true",
                     help="the scenario's plant alone (v, w in; its pose and signals out), to "
                          "connect to the controller FMU in any FMI tool")
    sub.add_argument("--compiler", default=None, help="C compiler of the binary")
    _pose_option(sub)
    sub.set_defaults(run=_export_fmu, usage=sub.format_usage)
