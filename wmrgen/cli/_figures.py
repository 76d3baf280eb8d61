"""``wmrgen report``, ``gallery``, ``plot``, ``compare`` and ``animate``: figures and
reports from saved runs."""

from __future__ import annotations

import sys
from pathlib import Path

from .._locations import COMPARE, FIGURES, REPORT_JSON, REPORT_MD
from ..errors import UsageError
from ._common import DEFAULT_OUT, out_option, usage_errors

def _read_runs(names: list[str], metrics: bool = False) -> list:
    """The run folders named on the command line, all read before anything is written;
    a missing or damaged one stops with one line naming its file."""
    from ..sim import read_run

    return [read_run(Path(name), metrics=metrics) for name in names]

def _report(args) -> int:
    from ..paper import write_reproduction

    out = Path(args.out)
    written = write_reproduction(out)
    figures = sum(p.suffix == ".png" for p in written)
    print(f"wrote {figures} figures to {out / FIGURES} and {out / REPORT_MD}, "
          f"{out / REPORT_JSON}")
    return 0

def add_report(commands) -> None:
    sub = commands.add_parser("report", help="figures and the claims report from saved runs "
                                             "of the paper's scenarios")
    sub.add_argument("--out", default=str(DEFAULT_OUT), help="directory of the runs (default: out)")
    sub.set_defaults(run=_report, usage=sub.format_usage)

def _plot(args) -> int:
    from ..plots import figure_title, run_figures, save_figures

    for run in _read_runs(args.runs):
        target = Path(args.out) / run.directory.name if args.out else run.directory / "figures"
        title = figure_title(run, with_name=args.name)
        written = save_figures(run_figures(run.signals, title, signals=run.declared), target)
        print(f"wrote {len(written)} files to {target}")
    return 0

def add_plot(commands) -> None:
    sub = commands.add_parser("plot", help="figures of any saved run: inputs, errors, trajectory, "
                                           "observer (PNG and SVG)")
    sub.add_argument("runs", nargs="+", metavar="RUN_DIR", help="folders written by `wmrgen sim`")
    sub.add_argument("--out", default=None,
                     help="write into OUT/<run folder name>/ (default: RUN_DIR/figures/)")
    sub.add_argument("--name", action="store_true",
                     help="put the scenario's name in the titles (default: its description only)")
    sub.set_defaults(run=_plot, usage=sub.format_usage)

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

def add_compare(commands) -> None:
    sub = commands.add_parser("compare", help="several saved runs overlaid (trajectories, "
                                              "errors, inputs) and a table of their metrics")
    sub.add_argument("runs", nargs="+", metavar="RUN_DIR",
                     help="two or more folders written by `wmrgen sim`")
    out_option(sub, "where the figures, compare.md and compare.csv go", DEFAULT_OUT / COMPARE)
    sub.set_defaults(run=_compare, usage=sub.format_usage)

def _animate(args) -> int:
    import time

    from tqdm import tqdm

    from ..plots import figure_title, frame_indices, render_animation

    (run,) = _read_runs([args.run_dir])
    out = Path(args.out) if args.out else run.directory / "animation.gif"
    start = time.perf_counter()
    with usage_errors():  # the library's rules of --fps, --speed and --duration
        frames = frame_indices(run.signals["t"], args.fps,
                               1.0 if args.speed is None else args.speed, args.duration)
    with tqdm(total=len(frames), desc=out.name, unit="frame", file=sys.stderr,
              disable=None, leave=False) as bar:
        title = figure_title(run, with_name=args.name)
        render_animation(run.signals, out, args.fps, offset=run.offset, title=title,
                         frames=frames, progress=bar.update)
    print(f"wrote {out}: {len(frames)} frames at {args.fps} fps, "
          f"{out.stat().st_size / 1e6:.2f} MB in {time.perf_counter() - start:.1f} s")
    return 0

def add_animate(commands) -> None:
    sub = commands.add_parser("animate", help="an animation of a saved run: the robot, its "
                                              "heading, point C and the reference (GIF or MP4)")
    sub.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `wmrgen sim`")
    sub.add_argument("--out", default=None, metavar="FILE",
                     help="FILE.gif, or FILE.mp4 when ffmpeg is on PATH "
                          "(default: RUN_DIR/animation.gif)")
    sub.add_argument("--fps", type=int, default=20, help="frames per second (default: 20)")
    sub.add_argument("--name", action="store_true",
                     help="put the scenario's name in the titles (default: its description only)")
    playback = sub.add_mutually_exclusive_group()
    playback.add_argument("--speed", type=float, default=None,
                          help="run seconds per animation second (default: 1, real time; "
                               "2 plays a 40 s run in 20 s)")
    playback.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                          help="length of the animation, whatever the run's (instead of --speed)")
    sub.set_defaults(run=_animate, usage=sub.format_usage)

def _gallery(args) -> int:
    from ..paper import update_readme, write_gallery

    out = Path(args.out)
    written = write_gallery(out, Path(args.docs))
    update_readme(Path(args.readme), out / REPORT_JSON)
    print(f"wrote {len(written)} figures to {args.docs} and the claims table to {args.readme}")
    return 0

def add_gallery(commands) -> None:
    sub = commands.add_parser("gallery", help="README figures (docs/) and claims table from out/")
    sub.add_argument("--out", default=str(DEFAULT_OUT), help="directory of the runs (default: out)")
    sub.add_argument("--docs", default="docs", help="where the PNGs go (default: docs)")
    sub.add_argument("--readme", default="README.md", help="README to update (default: README.md)")
    sub.set_defaults(run=_gallery, usage=sub.format_usage)
