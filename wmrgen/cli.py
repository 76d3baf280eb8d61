"""The wmrgen command: generate and compile (codegen), simulate scenarios (sim), figures and
the claims report (report, gallery), check Theorem 1 (verify), parameter sweeps (sweep) and
standalone C for a robot (export-c)."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

from .build import DEFAULT_BUILD_ROOT, BuildError, CompilerNotFound
from .codegen import CodegenError
from .runtime import BACKENDS, ensure_build, load_library
from .scenario import ScenarioError, load_scenario
from .simulation import SimulationDiverged, simulate

DEFAULT_OUT = Path("out")


def _codegen(args) -> int:
    from .batch import load_batch

    try:
        build = ensure_build(Path(args.build_root), args.compiler)
    except CompilerNotFound as exc:
        print(f"wmrgen: warning: {exc}; nothing compiled: sim and verify will run the same "
              "functions on CasADi's virtual machine (sweep and export-c need a compiler)",
              file=sys.stderr)
        return 0
    batch = load_batch(Path(args.build_root), args.compiler).build
    for name, b in (("CasADi codegen", build), ("batch (SIMD)", batch)):
        action = "reused" if b.reused else "built"
        print(f"{name}: {action} {_relative(b.library)} (key {b.key}) in {b.seconds:.2f} s")
    return 0


def _relative(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _describe(scenario) -> str:
    c = scenario.controller
    law = c.law + ("+ndob" if c.ndob else "")
    return f"{scenario.time.control:<10} {law:<10} r={scenario.robot.r:g}"


def _sim(args) -> int:
    scenarios = [load_scenario(path) for path in _expand(args.scenarios)]
    names = [s.name for s in scenarios]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ScenarioError(f"two scenario files share the name {duplicates[0]!r}; "
                            "their outputs would overwrite each other")
    from .results import write_run  # after validation: nothing is written for a bad file
    library = load_library(args.backend, Path(args.build_root), args.compiler)
    width = max(len(n) for n in names)
    for scenario in scenarios:
        result = simulate(scenario, library)
        directory = Path(args.out) / scenario.name
        m = write_run(result, directory)
        print(f"{scenario.name:<{width}}  {_describe(scenario)}  "
              f"peak|v|={m['peak_abs_v']:7.3f} m/s  v0={m['v0']:6.3f}  "
              f"final |e_D|={m['final_abs_e_D']:.2e} |e_L|={m['final_abs_e_L']:.2e} "
              f"|e_th|={m['final_abs_e_theta']:.2e}  rms10={m['rms_pos_err_last10s']:.3e} m"
              f"  -> {directory}")
    if _has_paper_runs(Path(args.out)):
        _write_reproduction(Path(args.out))
    return 0


def _has_paper_runs(out: Path) -> bool:
    from .plots import CIRCLE, CONVENTIONAL, STRAIGHT
    return all((out / name / "trajectory.npz").is_file() for name in (STRAIGHT, CIRCLE, CONVENTIONAL))


def _write_reproduction(out: Path) -> None:
    from .report import write_reproduction
    written = write_reproduction(out)
    figures = sum(p.suffix == ".png" for p in written)
    print(f"wrote {figures} figures to {out / 'figures'} and {out / 'report.md'}, {out / 'report.json'}")


def _report(args) -> int:
    out = Path(args.out)
    if not _has_paper_runs(out):
        raise ScenarioError(f"{out}: the report needs runs of straight_proposed, circle_proposed "
                            "and circle_conventional; run `wmrgen sim` on scenarios/ first")
    _write_reproduction(out)
    return 0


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


def _gallery(args) -> int:
    from .gallery import update_readme, write_gallery

    out = Path(args.out)
    try:
        written = write_gallery(out, Path(args.docs))
        update_readme(Path(args.readme), out / "report.json")
    except (ValueError, FileNotFoundError) as exc:
        raise ScenarioError(f"gallery: {exc}") from None
    print(f"wrote {len(written)} figures to {args.docs} and the claims table to {args.readme}")
    return 0


def _sweep(args) -> int:
    from .sweep import PERCENTILES, SUMMARY_METRICS, parse_variation, run_sweep

    scenario = load_scenario(args.scenario)
    variations = [parse_variation(text) for text in args.vary]
    if not variations:
        raise ScenarioError("sweep: give at least one --vary KEY=LO:HI")
    print(f"sweep {scenario.name}: {args.n} runs, seed {args.seed}, {args.threads} thread(s)")
    result = run_sweep(scenario, variations, args.n, args.seed, args.threads, Path(args.out))
    table = result.summary["percentiles"]
    print(f"{'metric':<22}" + "".join(f"{'p' + str(q):>12}" for q in PERCENTILES))
    for name in SUMMARY_METRICS:
        row = table[name] or {}
        print(f"{name:<22}" + "".join(f"{row.get('p' + str(q), float('nan')):>12.4g}" for q in PERCENTILES))
    print(f"{int(result.diverged.sum())} diverged; {result.seconds:.2f} s; wrote {result.directory}/"
          "runs.csv, summary.json, sweep.png")
    return 0


def _export(args) -> int:
    from .export import ExportError, export_c

    scenario = load_scenario(args.scenario)
    try:
        files = export_c(scenario, Path(args.out), args.compiler)
    except (ExportError, OSError) as exc:
        raise BuildError(f"export-c: {exc}") from None
    print(f"wrote {len(files)} files to {args.out}/ for {scenario.name} "
          f"({scenario.controller.law}{'+ndob' if scenario.controller.ndob else ''}, "
          f"{scenario.path.kind}); `make -C {args.out} run` builds the example")
    return 0


def _parse_box(items: list[str]) -> dict:
    box = {}
    for item in items:
        name, _, bounds = item.partition("=")
        lo, sep, hi = bounds.partition(":")
        if not (name and sep):
            raise ScenarioError(f"--box {item!r}: expected NAME=LO:HI")
        try:
            box[name] = (float(lo), float(hi))
        except ValueError:
            raise ScenarioError(f"--box {item!r}: LO and HI must be numbers") from None
    return box


def _verify(args) -> int:
    from .verify import (OBSERVER_BOUND_SLACK, observer_bound_excess, observer_identity,
                         table_header, verify, write_json)

    scenarios = [load_scenario(path) for path in _expand(args.scenarios)]
    print(table_header())
    try:
        verdicts = verify(scenarios, seed=args.seed, box_override=_parse_box(args.box))
    except ValueError as exc:
        raise ScenarioError(f"verify: {exc}") from None
    observer = "proved" if observer_identity() else "NOT proved"
    print(f"observer: d_hat' = L (d - d_hat) on the generated ndob_rate graph: {observer}")
    runs = [s for s in scenarios if s.time.control == "continuous" and s.disturbance.effective_scale]
    if runs:
        excess = observer_bound_excess(simulate(runs[0], load_library()))
        verdict = "holds" if excess <= OBSERVER_BOUND_SLACK else "VIOLATED"
        print(f"observer on a run of {runs[0].name}: |d_hat - d| <= exp(-L t)|e(0)| + "
              f"(1 - exp(-L t)) max|d'|/L {verdict} (worst excess {excess:.2e} m/s, "
              f"slack {OBSERVER_BOUND_SLACK:g})")
    path = Path(args.out) / "verify.json"
    write_json(verdicts, path)
    print(f"wrote {path}")
    if args.report and _has_paper_runs(Path(args.out)):
        _write_reproduction(Path(args.out))
    return 0


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="wmrgen", description=__doc__)
    commands = top.add_subparsers(dest="command", required=True)

    def common(sub):
        sub.add_argument("--build-root", default=str(DEFAULT_BUILD_ROOT),
                         help="directory of cached builds (default: the project's generated/)")
        sub.add_argument("--compiler", default=None, help="C compiler (default: cc, gcc or clang)")

    codegen = commands.add_parser("codegen", help="generate the C and compile it (cached)")
    common(codegen)
    codegen.set_defaults(run=_codegen)

    sim = commands.add_parser("sim", help="simulate scenario files and write out/<name>/")
    sim.add_argument("scenarios", nargs="+", help="scenario .toml files or directories of them")
    sim.add_argument("--out", default=str(DEFAULT_OUT), help="output directory (default: out)")
    sim.add_argument("--backend", choices=BACKENDS, default="compiled",
                     help="compiled C (default) or CasADi's virtual machine")
    common(sim)
    sim.set_defaults(run=_sim)

    report = commands.add_parser("report", help="figures and the claims report from saved runs")
    report.add_argument("--out", default=str(DEFAULT_OUT), help="directory of the runs (default: out)")
    report.set_defaults(run=_report)

    sweep = commands.add_parser("sweep", help="many runs with seeded random parameters")
    sweep.add_argument("scenario", help="scenario .toml file")
    sweep.add_argument("--n", type=int, default=100, help="number of runs (default: 100)")
    sweep.add_argument("--vary", action="append", default=[], metavar="KEY=LO:HI",
                       help="draw KEY uniformly in [LO, HI], e.g. robot.initial_pose[0]=-2:2 (repeatable)")
    sweep.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    sweep.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                       help="threads (default: all cores)")
    sweep.add_argument("--out", default=str(DEFAULT_OUT), help="output directory (default: out)")
    sweep.set_defaults(run=_sweep)

    export = commands.add_parser("export-c", help="standalone C99 controller + observer folder")
    export.add_argument("scenario", help="scenario .toml file")
    export.add_argument("--out", required=True, help="folder to write")
    export.add_argument("--compiler", default=None, help="C compiler for the size measurement")
    export.set_defaults(run=_export)

    gallery = commands.add_parser("gallery", help="README figures (docs/) and claims table from out/")
    gallery.add_argument("--out", default=str(DEFAULT_OUT), help="directory of the runs (default: out)")
    gallery.add_argument("--docs", default="docs", help="where the PNGs go (default: docs)")
    gallery.add_argument("--readme", default="README.md", help="README to update (default: README.md)")
    gallery.set_defaults(run=_gallery)

    check = commands.add_parser("verify", help="check Theorem 1 (V_dot <= 0) per configuration")
    check.add_argument("scenarios", nargs="*", default=["scenarios"],
                       help="scenario files or directories (default: scenarios)")
    check.add_argument("--out", default=str(DEFAULT_OUT), help="where verify.json goes (default: out)")
    check.add_argument("--seed", type=int, default=0, help="seed of the counterexample search")
    check.add_argument("--box", action="append", default=[], metavar="NAME=LO:HI",
                       help="override one range of the box, e.g. --box e_D=-5:5 (repeatable)")
    check.add_argument("--report", action="store_true",
                       help="then refresh the reproduction report (its claim C8) from saved runs")
    check.set_defaults(run=_verify)
    return top


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"wmrgen: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    warnings.formatwarning = _one_line_warning  # the command speaks in one-line messages
    try:
        return args.run(args)
    except (ScenarioError, SimulationDiverged, BuildError, CodegenError) as exc:
        print(f"wmrgen: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output folder that cannot be created or written
        where = f" {exc.filename}" if exc.filename else ""
        print(f"wmrgen: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
