"""The wmrgen command: generate and compile (codegen), simulate scenarios (sim), the
reproduction report (report, gallery), check the laws' Lyapunov claims (verify),
parameter sweeps (sweep), standalone C for a robot (export-c), figures of any
run (plot), several runs compared (compare), an animation of a run (animate),
and the scenario keys (keys).

Exit status: 0 on success, 1 when a scenario, a build or a run fails (one line
``wmrgen: error: ...``), 2 for a command-line mistake (with the usage).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from .._locations import bundled_scenarios, default_build_root
from ..codegen import (BACKENDS, BuildError, CodegenError, CompilerNotFound, ensure_build,
                       load_library)
from ..model import ComponentError
from ..scenario import ScenarioError, load_scenario
from ..sim import OutputError, SimulationDiverged

DEFAULT_OUT = Path("out")


class UsageError(Exception):
    """A command-line mistake: printed with the command's usage, exit status 2."""


def _expand(paths: list[str]) -> list[Path]:
    """Scenario files; a directory stands for the ``*.toml`` files in it."""
    files = []
    for name in paths:
        path = Path(name)
        if path.is_dir():
            found = sorted(path.glob("*.toml"))
            if not found:
                raise ScenarioError(f"{path}: no *.toml scenario files in this directory")
            files += found
        else:
            files.append(path)
    return files


def _scenarios(args) -> list:
    """The scenarios named on the command line (``--paper``: the bundled ones too), validated."""
    paths = list(args.scenarios)
    if getattr(args, "paper", False):
        paths.append(str(bundled_scenarios()))
    if not paths:
        raise UsageError("give scenario files or directories, or --paper for the paper's")
    scenarios = [load_scenario(path) for path in _expand(paths)]
    names = [s.name for s in scenarios]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ScenarioError(f"two scenario files share the name {duplicates[0]!r}; "
                            "their outputs would overwrite each other")
    return scenarios


def _relative(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _codegen(args) -> int:
    from ..codegen._batch import load_batch

    structures = list(dict.fromkeys(s.structure for s in _scenarios(args)))
    root = Path(args.build_root)
    work = lambda structure: ensure_build(structure, root, args.compiler)
    try:
        with ThreadPoolExecutor(os.cpu_count() or 1) as pool:  # the compilers run in parallel
            builds = list(pool.map(work, structures))
            batches = list(pool.map(lambda s: load_batch(s, root, args.compiler).build,
                                    structures)) if args.batch else []
    except CompilerNotFound as exc:
        print(f"wmrgen: warning: {exc}; nothing compiled: sim and verify will run the same "
              "functions on CasADi's virtual machine (sweep and export-c need a compiler)",
              file=sys.stderr)
        return 0
    for kind, found in (("library", builds), ("batch", batches)):
        for structure, b in zip(structures, found):
            action = "reused" if b.reused else "built"
            print(f"{kind:<8} {structure.label:<36} {action:<6} {_relative(b.directory)} "
                  f"in {b.seconds:.2f} s")
    return 0


def _sim(args) -> int:
    from ..sim import run_to_folder

    if args.every < 1:
        raise UsageError(f"--every must be at least 1, got {args.every}")
    scenarios = _scenarios(args)
    width = max(len(s.name) for s in scenarios)
    for scenario in scenarios:
        library = load_library(scenario, args.backend, Path(args.build_root), args.compiler)
        directory = Path(args.out) / scenario.name
        result = run_to_folder(scenario, directory, library, args.every)
        m = result.metrics
        print(f"{scenario.name:<{width}}  {scenario.structure.label:<34}  {result.status:<13}  "
              f"peak|v|={m['peak_abs_v']:7.3f} m/s  v0={m['v0']:6.3f}  "
              f"final |e_D|={m['final_abs_e_D']:.2e} |e_L|={m['final_abs_e_L']:.2e} "
              f"|e_th|={m['final_abs_e_theta']:.2e}  rms10={m['rms_pos_err_last10s']:.3e} m"
              f"  -> {directory}")
    return 0


def _report(args) -> int:
    from ..paper import write_reproduction

    out = Path(args.out)
    try:
        written = write_reproduction(out)
    except ValueError as exc:
        raise ScenarioError(f"{out}: {exc}; run `wmrgen sim --paper --out {out}` first") from None
    figures = sum(p.suffix == ".png" for p in written)
    print(f"wrote {figures} figures to {out / 'figures'} and {out / 'report.md'}, "
          f"{out / 'report.json'}")
    return 0


def _read_runs(names: list[str], metrics: bool = False) -> list:
    """The run folders named on the command line, all read before anything is written;
    a missing or damaged one stops with one line naming its file."""
    from ..plots import RunError, read_run

    try:
        return [read_run(Path(name), metrics=metrics) for name in names]
    except RunError as exc:
        raise ScenarioError(str(exc)) from None


def _plot(args) -> int:
    from ..plots import run_figures, save_figures

    for run in _read_runs(args.runs):
        target = Path(args.out) / run.directory.name if args.out else run.directory / "figures"
        title = run.named_title if args.name else run.title
        written = save_figures(run_figures(run.signals, title, signals=run.declared), target)
        print(f"wrote {len(written)} files to {target}")
    return 0


def _compare(args) -> int:
    from ..plots import write_comparison

    if len(args.runs) < 2:
        raise UsageError("give at least two run folders to compare")
    runs = _read_runs(args.runs, metrics=True)
    out = Path(args.out)
    written = write_comparison(runs, out)
    figures = sum(p.suffix == ".png" for p in written)
    print(f"compared {len(runs)} runs: wrote {figures} figures (PNG and SVG), "
          f"{out / 'compare.md'} and {out / 'compare.csv'}")
    return 0


def _animate(args) -> int:
    import time

    from tqdm import tqdm

    from ..plots import AnimationError, frame_indices, render_animation

    if args.fps <= 0:
        raise UsageError(f"--fps must be positive, got {args.fps}")
    for name in ("speed", "duration"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"--{name} must be a positive number, got {value}")
    (run,) = _read_runs([args.run_dir])
    out = Path(args.out) if args.out else run.directory / "animation.gif"
    start = time.perf_counter()
    try:
        frames = frame_indices(run.signals["t"], args.fps, args.speed or 1.0, args.duration)
        with tqdm(total=len(frames), desc=out.name, unit="frame", file=sys.stderr,
                  disable=None, leave=False) as bar:
            title = run.named_title if args.name else run.title
            render_animation(run.signals, out, args.fps, offset=run.offset, title=title,
                             frames=frames, progress=bar.update)
    except AnimationError as exc:
        raise ScenarioError(str(exc)) from None
    print(f"wrote {out}: {len(frames)} frames at {args.fps} fps, "
          f"{out.stat().st_size / 1e6:.2f} MB in {time.perf_counter() - start:.1f} s")
    return 0


def _gallery(args) -> int:
    from ..paper import update_readme, write_gallery

    out = Path(args.out)
    try:
        written = write_gallery(out, Path(args.docs))
        update_readme(Path(args.readme), out / "report.json")
    except (ValueError, FileNotFoundError) as exc:
        raise ScenarioError(f"gallery: {exc}") from None
    print(f"wrote {len(written)} figures to {args.docs} and the claims table to {args.readme}")
    return 0


def _sweep(args) -> int:
    from ..sim._sweep import PERCENTILES, SUMMARY_METRICS, parse_grid, parse_variation, sweep

    if not args.vary and not args.grid:
        raise UsageError("nothing to vary: give --vary KEY=LO:HI or --grid KEY=LO:HI:N")
    if args.n is not None and args.n < 1:
        raise UsageError(f"--n must be at least 1, got {args.n}")
    if args.n is not None and not args.vary:
        raise UsageError(f"--n {args.n} without --vary would repeat identical runs; give --vary "
                         "for random draws (a grid alone runs each cell once)")
    if args.threads < 1:
        raise UsageError(f"--threads must be at least 1, got {args.threads}")
    if args.seed < 0:
        raise UsageError(f"--seed must be >= 0, got {args.seed}")
    try:
        variations = [parse_variation(text) for text in args.vary]
        grid = [parse_grid(text) for text in args.grid]
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    n = (args.n or 100) if variations else None
    scenario = load_scenario(args.scenario)
    where = "on " + (f"the Dask scheduler {args.dask}" if args.dask not in (None, "local")
                     else f"a local Dask cluster of {args.threads} workers" if args.dask
                     else f"{args.threads} thread(s)")
    print(f"sweep {scenario.name}: " + (f"{n} draws" if n else "") + (" x " if n and grid else "")
          + (" x ".join(f"{len(a.values)} {a.key}" for a in grid)) + f", seed {args.seed}, {where}")
    client = cluster = None
    if args.dask:
        from ..sim._sweep_dask import connect
        client, cluster = connect(None if args.dask == "local" else args.dask, args.threads)
    try:
        result = sweep(scenario, variations, n, args.seed, args.threads, Path(args.out),
                       grid=grid, client=client, keep=False, progress=True,
                       root=Path(args.build_root), compiler=args.compiler)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    table = result.summary["percentiles"]
    print(f"{'metric':<22}" + "".join(f"{'p' + str(q):>12}" for q in PERCENTILES))
    for name in SUMMARY_METRICS:
        row = table[name] or {}
        print(f"{name:<22}" + "".join(f"{row.get('p' + str(q), float('nan')):>12.4g}"
                                      for q in PERCENTILES))
    counts = ", ".join(f"{count} {status}" for status, count in result.summary["statuses"].items())
    print(f"{counts}; {result.seconds:.2f} s; wrote {result.directory}/runs.csv, runs.parquet, "
          "summary.json, sweep.png")
    return 0


def _sample_times(args) -> int:
    from .._io import save_figure, write_json
    from ..sim._sample_times import sample_time_figure, sample_time_study

    if args.threads < 1:
        raise UsageError(f"--threads must be at least 1, got {args.threads}")
    folder = Path(args.scenarios) if args.scenarios else bundled_scenarios()
    print(f"sample-time study of the paper's circle (zoh), scenarios from {_relative(folder)}")
    study = sample_time_study(folder, args.threads)
    out = Path(args.out)
    write_json(out / "sample_times.json", study)
    save_figure(sample_time_figure(study), Path(args.figure), dpi=110)
    for law, row in study.items():
        best = row["largest_tracking_dt"]
        print(f"{law:<26} tracks up to dt = {best:g} s" if best is not None
              else f"{law:<26} does not track at dt = {row['dt'][0]:g} s")
    print(f"wrote {out / 'sample_times.json'} and {args.figure}")
    return 0


def _export(args) -> int:
    from ..codegen._export import ExportError, export_c, export_structure

    scenario = load_scenario(args.scenario)
    try:
        files = export_c(scenario, Path(args.out), args.compiler, force=args.force)
    except (ExportError, OSError) as exc:
        raise BuildError(f"export-c: {exc}") from None
    print(f"wrote {len(files)} files to {args.out}/ for {scenario.name} "
          f"({export_structure(scenario).label}); `make -C {args.out} run` builds the example")
    return 0


def _export_fmu(args) -> int:
    from ..codegen._export import ExportError
    from ..codegen._fmu import export_fmu

    scenario = load_scenario(args.scenario)
    try:
        path = export_fmu(scenario, Path(args.out), args.closed_loop, args.compiler)
    except (ExportError, OSError) as exc:
        raise BuildError(f"export-fmu: {exc}") from None
    kind = "controller and example plant" if args.closed_loop else "controller"
    print(f"wrote {path} ({path.stat().st_size // 1024} kB): FMI 2.0 co-simulation FMU of the "
          f"{kind} of {scenario.name}, communication step {scenario.dt:g} s")
    return 0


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
    scenarios = _scenarios(args)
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


def _keys(args) -> int:
    from .._io import atomic_write
    from ..scenario import scenario_reference

    text = scenario_reference(builtin_only=args.builtin)
    if args.write:
        atomic_write(Path(args.write), text)
        print(f"wrote {args.write}")
    else:
        print(text, end="")
    return 0


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="wmrgen", description=__doc__,
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = top.add_subparsers(dest="command", required=True)

    def build_options(sub):
        sub.add_argument("--build-root", default=str(default_build_root()),
                         help="directory of cached builds (default: the checkout's generated/, "
                              "or the user cache directory of an installed package)")
        sub.add_argument("--compiler", default=None, help="C compiler (default: cc, gcc or clang)")

    def scenario_arguments(sub, default_paper: bool):
        sub.add_argument("scenarios", nargs="*", default=[],
                         help="scenario .toml files or directories of them")
        if not default_paper:
            sub.add_argument("--paper", action="store_true",
                             help="also the paper's scenarios that ship with wmrgen")

    codegen = commands.add_parser("codegen", help="generate the C of each scenario's structure "
                                                  "and compile it (cached)")
    scenario_arguments(codegen, default_paper=True)
    codegen.add_argument("--batch", action="store_true",
                         help="also build the SIMD batch simulators that sweeps use")
    build_options(codegen)
    codegen.set_defaults(run=_codegen, paper=True, usage=codegen.format_usage)

    sim = commands.add_parser("sim", help="simulate scenario files and write out/<name>/")
    scenario_arguments(sim, default_paper=False)
    sim.add_argument("--out", default=str(DEFAULT_OUT), help="output directory (default: out)")
    sim.add_argument("--backend", choices=BACKENDS, default="compiled",
                     help="compiled C (default) or CasADi's virtual machine")
    sim.add_argument("--every", type=int, default=1, metavar="K",
                     help="keep every K-th grid point in the files (metrics use all; default 1)")
    build_options(sim)
    sim.set_defaults(run=_sim, usage=sim.format_usage)

    report = commands.add_parser("report", help="figures and the claims report from saved runs "
                                                "of the paper's scenarios")
    report.add_argument("--out", default=str(DEFAULT_OUT), help="directory of the runs (default: out)")
    report.set_defaults(run=_report, usage=report.format_usage)

    sweep = commands.add_parser("sweep", help="many runs: seeded random draws, a grid, or both")
    sweep.add_argument("scenario", help="scenario .toml file")
    sweep.add_argument("--n", type=int, default=None,
                       help="random draws (per grid cell; default: 100 with --vary)")
    sweep.add_argument("--vary", action="append", default=[], metavar="KEY=LO:HI",
                       help="draw KEY uniformly in [LO, HI], e.g. robot.initial_pose[0]=-2:2 "
                            "(repeatable)")
    sweep.add_argument("--grid", action="append", default=[], metavar="KEY=LO:HI:N|KEY=V1,V2",
                       help="a grid axis: N evenly spaced values, or a list (numbers or names, "
                            "e.g. controller.law=bc,point); any key, time.dt included; "
                            "repeatable: the runs are the product, times --n draws")
    sweep.add_argument("--dask", nargs="?", const="local", default=None, metavar="ADDRESS",
                       help="run on Dask: a scheduler's ADDRESS, or without one a local "
                            "cluster of --threads worker processes (needs wmrgen[dask])")
    sweep.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    sweep.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                       help="threads (default: all cores)")
    sweep.add_argument("--out", default=str(DEFAULT_OUT), help="output directory (default: out)")
    build_options(sweep)
    sweep.set_defaults(run=_sweep, usage=sweep.format_usage)

    sample = commands.add_parser("sample-times", help="the largest zoh sample time at which each "
                                                      "law still tracks the paper's circle")
    sample.add_argument("--scenarios", default=None,
                        help="folder of circle_proposed/conventional/point.toml (default: the "
                             "bundled ones)")
    sample.add_argument("--out", default=str(DEFAULT_OUT), help="where sample_times.json goes")
    sample.add_argument("--figure", default="docs/sample_times.png", help="the figure to write")
    sample.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="threads")
    sample.set_defaults(run=_sample_times, usage=sample.format_usage)

    export = commands.add_parser("export-c", help="standalone C99 controller + observer folder")
    export.add_argument("scenario", help="scenario .toml file")
    export.add_argument("--out", required=True, help="folder to write")
    export.add_argument("--compiler", default=None, help="C compiler for the size measurement")
    export.add_argument("--force", action="store_true",
                        help="write into a non-empty folder export-c did not write (files of "
                             "the export's names are replaced, the others kept)")
    export.set_defaults(run=_export, usage=export.format_usage)

    fmu = commands.add_parser("export-fmu", help="FMI 2.0 co-simulation FMU of the sampled "
                                                 "controller (or, --closed-loop, with the plant)")
    fmu.add_argument("scenario", help="scenario .toml file")
    fmu.add_argument("--out", required=True, help="the .fmu file to write")
    fmu.add_argument("--closed-loop", action="store_true",
                     help="the controller with the example plant: outputs the signals of sim")
    fmu.add_argument("--compiler", default=None, help="C compiler of the binary")
    fmu.set_defaults(run=_export_fmu, usage=fmu.format_usage)

    plot = commands.add_parser("plot", help="figures of any saved run: inputs, errors, trajectory, "
                                            "observer (PNG and SVG)")
    plot.add_argument("runs", nargs="+", metavar="RUN_DIR", help="folders written by `wmrgen sim`")
    plot.add_argument("--out", default=None,
                      help="write into OUT/<run folder name>/ (default: RUN_DIR/figures/)")
    plot.add_argument("--name", action="store_true",
                      help="put the scenario's name in the titles (default: its description only)")
    plot.set_defaults(run=_plot, usage=plot.format_usage)

    compare = commands.add_parser("compare", help="several saved runs overlaid (trajectories, "
                                                  "errors, inputs) and a table of their metrics")
    compare.add_argument("runs", nargs="+", metavar="RUN_DIR",
                         help="two or more folders written by `wmrgen sim`")
    compare.add_argument("--out", default=str(DEFAULT_OUT / "compare"),
                         help="where the figures, compare.md and compare.csv go "
                              "(default: out/compare)")
    compare.set_defaults(run=_compare, usage=compare.format_usage)

    animate = commands.add_parser("animate", help="an animation of a saved run: the robot, its "
                                                  "heading, point C and the reference (GIF or MP4)")
    animate.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `wmrgen sim`")
    animate.add_argument("--out", default=None, metavar="FILE",
                         help="FILE.gif, or FILE.mp4 when ffmpeg is on PATH "
                              "(default: RUN_DIR/animation.gif)")
    animate.add_argument("--fps", type=int, default=20, help="frames per second (default: 20)")
    animate.add_argument("--name", action="store_true",
                         help="put the scenario's name in the titles (default: its description only)")
    playback = animate.add_mutually_exclusive_group()
    playback.add_argument("--speed", type=float, default=None,
                          help="run seconds per animation second (default: 1, real time; "
                               "2 plays a 40 s run in 20 s)")
    playback.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                          help="length of the animation, whatever the run's (instead of --speed)")
    animate.set_defaults(run=_animate, usage=animate.format_usage)

    gallery = commands.add_parser("gallery", help="README figures (docs/) and claims table from out/")
    gallery.add_argument("--out", default=str(DEFAULT_OUT), help="directory of the runs (default: out)")
    gallery.add_argument("--docs", default="docs", help="where the PNGs go (default: docs)")
    gallery.add_argument("--readme", default="README.md", help="README to update (default: README.md)")
    gallery.set_defaults(run=_gallery, usage=gallery.format_usage)

    check = commands.add_parser("verify", help="check each law's Lyapunov claim per configuration")
    scenario_arguments(check, default_paper=True)
    check.add_argument("--out", default=str(DEFAULT_OUT), help="where verify.json goes (default: out)")
    check.add_argument("--seed", type=int, default=0, help="seed of the counterexample search")
    check.add_argument("--box", action="append", default=[], metavar="NAME=LO:HI",
                       help="override one range of the box, e.g. --box e_D=-5:5 or "
                            "--box gains.kD=2:4 (repeatable)")
    build_options(check)
    check.set_defaults(run=_verify, paper=True, usage=check.format_usage)

    keys = commands.add_parser("keys", help="every scenario key with its unit, default and range "
                                            "(installed plug-ins included)")
    keys.add_argument("--builtin", action="store_true",
                      help="only wmrgen's own components (the text of docs/SCENARIOS.md)")
    keys.add_argument("--write", metavar="FILE", help="write the Markdown to FILE instead")
    keys.set_defaults(run=_keys, usage=keys.format_usage)
    return top


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"wmrgen: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.command in ("codegen", "verify") and args.scenarios:
        args.paper = False  # named scenarios replace the default set
    warnings.formatwarning = _one_line_warning  # the command speaks in one-line messages
    try:
        return args.run(args)
    except UsageError as exc:
        print(f"{args.usage()}wmrgen {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (ScenarioError, SimulationDiverged, BuildError, CodegenError, ComponentError,
            OutputError) as exc:
        print(f"wmrgen: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # an output folder that cannot be created or written
        where = f" {exc.filename}" if exc.filename else ""
        print(f"wmrgen: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 1
