"""``wmrgen sim``, ``sweep``, ``sample-times`` and ``real-plants``: runs of scenarios on the
compiled code."""

from __future__ import annotations

import os
from pathlib import Path

from .._locations import SAMPLE_TIMES_JSON, SWEEP_SUFFIX, bundled_scenarios
from ..codegen import BACKENDS, load_library
from ..scenario import load_scenario
from ._common import (build_options, out_option, relative, scenario_arguments, scenarios_of,
                      set_options, with_sets,
                      usage_errors)

def _sim(args) -> int:
    from ..sim import run_to_folder
    from ..sim._simulate import require_extras

    from ..sim._run_folder import check_replaces

    scenarios = scenarios_of(args)
    width = max(len(s.name) for s in scenarios)
    if not args.force:  # before any run: a different experiment is never replaced silently
        for scenario in scenarios:
            check_replaces(Path(args.out) / scenario.name, scenario)
    for scenario in scenarios:
        require_extras(scenario)  # before a build: one line naming a missing extra
        library = load_library(scenario, args.backend, Path(args.build_root), args.compiler)
        directory = Path(args.out) / scenario.name
        with usage_errors():  # --every is checked before anything runs or is written
            result = run_to_folder(scenario, directory, library, args.every)
        m = result.metrics
        print(f"{scenario.name:<{width}}  {scenario.structure.label:<34}  {result.status:<13}  "
              f"peak|v|={m['peak_abs_v']:7.3f} m/s  v0={m['v0']:6.3f}  "
              f"final |e_D|={m['final_abs_e_D']:.2e} |e_L|={m['final_abs_e_L']:.2e} "
              f"|e_th|={m['final_abs_e_theta']:.2e}  rms10={m['rms_pos_err_last10s']:.3e} m"
              f"  -> {directory}")
    return 0

def add_sim(commands) -> None:
    sub = commands.add_parser("sim", help="simulate scenario files and write out/<name>/")
    scenario_arguments(sub, default_paper=False)
    set_options(sub)
    sub.add_argument("--force", action="store_true",
                     help="replace a run of the same name whose scenario values differ")
    out_option(sub)
    sub.add_argument("--backend", choices=BACKENDS, default="compiled",
                     help="compiled C (default) or CasADi's virtual machine")
    sub.add_argument("--every", type=int, default=1, metavar="K",
                     help="keep every K-th grid point in the files (metrics use all; default 1)")
    build_options(sub)
    sub.set_defaults(run=_sim, usage=sub.format_usage)

def _real_plants(args) -> int:
    from ..sim._real_plants import write_real_plants

    say = lambda name, plant: print(f"  {name} on {plant}", flush=True)
    path = write_real_plants(Path(args.out), progress=say)
    print(f"wrote {relative(path)}")
    return 0


def add_real_plants(commands) -> None:
    sub = commands.add_parser("real-plants", help="the paper's law, BC and the point law on "
                                                  "the actuated, dynamic and MuJoCo plants: "
                                                  "out/real_plants.json for the report")
    out_option(sub)
    sub.set_defaults(run=_real_plants, usage=sub.format_usage)


#: Draws per grid cell of ``wmrgen sweep --vary ...`` without ``--n``.
DEFAULT_DRAWS = 100

def _sweep(args) -> int:
    from ..sim import GridAxis, Variation, sweep
    from ..sim._sweep import sweep_arguments
    from ..sim._sweep_files import PERCENTILES, SUMMARY_METRICS

    with usage_errors("--vary"):
        variations = [Variation.parse(text) for text in args.vary]
    with usage_errors("--grid"):
        grid = [GridAxis.parse(text) for text in args.grid]
    with usage_errors():  # sweep's own check of its arguments, before anything is said
        n = args.n if args.n is not None or not variations else DEFAULT_DRAWS
        spec = sweep_arguments(variations, grid, n, args.seed, args.threads)
    scenario = with_sets(load_scenario(args.scenario), args)
    if not args.force:  # before any run: another experiment's sweep is never replaced silently
        from ..sim._run_folder import check_replaces

        check_replaces(Path(args.out) / f"{scenario.name}{SWEEP_SUFFIX}", scenario, "summary.json",
                       "sweep")
    where = "on " + (f"the Dask scheduler {args.dask}" if args.dask not in (None, "local")
                     else f"a local Dask cluster of {args.threads} workers" if args.dask
                     else f"{args.threads} thread(s)")
    draws = f"{spec.n} draws" if spec.variations else ""
    print(f"sweep {scenario.name}: " + draws + (" x " if draws and grid else "")
          + (" x ".join(f"{len(a.values)} {a.key}" for a in grid)) + f", seed {spec.seed}, {where}")
    client = cluster = None
    if args.dask:
        from ..sim._sweep_dask import connect
        client, cluster = connect(None if args.dask == "local" else args.dask, args.threads)
    try:
        result = sweep(scenario, spec.variations, spec.n, spec.seed, args.threads, Path(args.out),
                       grid=spec.axes, client=client, keep=False, progress=True,
                       root=Path(args.build_root), compiler=args.compiler)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    cells = result.summary.get("cells")
    if cells and len(cells) <= SHOWN_CELLS:
        _print_cells(cells, spec)
    else:
        table = result.summary["percentiles"]
        print(f"{'metric':<22}" + "".join(f"{'p' + str(q):>12}" for q in PERCENTILES)
              + ("   (all cells pooled; cells.md has each)" if cells else ""))
        for name in SUMMARY_METRICS:
            row = table[name] or {}
            print(f"{name:<22}" + "".join(f"{row.get('p' + str(q), float('nan')):>12.4g}"
                                          for q in PERCENTILES))
    counts = ", ".join(f"{count} {status}" for status, count in result.summary["statuses"].items())
    files = "runs.csv, runs.parquet, summary.json, " + ("cells.csv, cells.md, " if cells else "")
    print(f"{counts}; {result.seconds:.2f} s; wrote {result.directory}/{files}sweep.png")
    return 0


#: Grid cells printed one per line after a sweep (a larger grid: the pooled percentiles).
SHOWN_CELLS = 24
#: The cell figures printed (median over the cell's runs).
CELL_COLUMNS = (("rms_pos_err_last10s", "rms err [m]"), ("peak_abs_v", "peak |v|"),
                ("peak_abs_w", "peak |w|"))


def _print_cells(cells: list[dict], spec) -> None:
    """One line per grid cell: its values, diverged runs, and medians."""
    keys = [a.key for a in spec.axes]
    width = {k: max(len(k), *(len(_text(c["point"][k])) for c in cells)) for k in keys}
    print("  ".join(f"{k:<{width[k]}}" for k in keys) + f"  {'diverged':>8}"
          + "".join(f"{label:>13}" for _, label in CELL_COLUMNS)
          + ("   (medians over each cell's runs)" if spec.runs_per_cell > 1 else ""))
    for cell in cells:
        figures = [(cell["percentiles"][name] or {}).get("p50", float("nan"))
                   for name, _ in CELL_COLUMNS]
        print("  ".join(f"{_text(cell['point'][k]):<{width[k]}}" for k in keys)
              + f"  {cell['statuses']['diverged']:>8}" + "".join(f"{x:>13.4g}" for x in figures))


def _text(value) -> str:
    return value if isinstance(value, str) else f"{value:g}"

def add_sweep(commands) -> None:
    sub = commands.add_parser("sweep", help="many runs: seeded random draws, a grid, or both")
    sub.add_argument("scenario", help="scenario .toml file")
    set_options(sub)
    sub.add_argument("--n", type=int, default=None,
                     help=f"random draws (per grid cell; default: {DEFAULT_DRAWS} with --vary)")
    sub.add_argument("--vary", action="append", default=[], metavar="KEY=LO:HI",
                     help="draw KEY uniformly in [LO, HI], e.g. robot.initial_pose[0]=-2:2 "
                          "(repeatable)")
    sub.add_argument("--grid", action="append", default=[], metavar="KEY=LO:HI:N|KEY=V1,V2",
                     help="a grid axis: N evenly spaced values, or a list (numbers or names, "
                          "e.g. controller.law=bc,point); any key, time.dt included; "
                          "repeatable: the runs are the product, times --n draws")
    sub.add_argument("--dask", nargs="?", const="local", default=None, metavar="ADDRESS",
                     help="run on Dask: a scheduler's ADDRESS, or without one a local "
                          "cluster of --threads worker processes (needs wmrgen[dask])")
    sub.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    sub.add_argument("--force", action="store_true",
                     help="replace a sweep of the same name whose scenario values differ")
    sub.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                     help="threads (default: all cores)")
    out_option(sub)
    build_options(sub)
    sub.set_defaults(run=_sweep, usage=sub.format_usage)

def _sample_times(args) -> int:
    from .._io import save_figure, write_json
    from ..plots import sample_time_figure
    from ..sim._sample_times import TRACKING_GROWTH, sample_time_study

    folder = Path(args.scenarios) if args.scenarios else bundled_scenarios()
    print(f"sample-time study of the paper's circle (zoh), scenarios from {relative(folder)}")
    with usage_errors():  # --threads, as its sweeps check it before their first run
        study = sample_time_study(folder, args.threads)
    out = Path(args.out)
    write_json(out / SAMPLE_TIMES_JSON, study)
    save_figure(sample_time_figure(study, TRACKING_GROWTH), Path(args.figure), dpi=110)
    for law, row in study.items():
        best = row["largest_tracking_dt"]
        print(f"{law:<26} tracks up to dt = {best:g} s" if best is not None
              else f"{law:<26} does not track at dt = {row['dt'][0]:g} s")
    print(f"wrote {out / SAMPLE_TIMES_JSON} and {args.figure}")
    return 0

def add_sample_times(commands) -> None:
    sub = commands.add_parser("sample-times", help="the largest zoh sample time at which each "
                                                   "law still tracks the paper's circle")
    sub.add_argument("--scenarios", default=None,
                     help="folder of circle_proposed/conventional/point.toml (default: the "
                          "bundled ones)")
    out_option(sub, "where sample_times.json goes")
    sub.add_argument("--figure", default="docs/sample_times.png", help="the figure to write")
    sub.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="threads")
    sub.set_defaults(run=_sample_times, usage=sub.format_usage)
