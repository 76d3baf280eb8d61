"""The wmrgen command: generate and compile (codegen), simulate scenarios (sim), the
reproduction report (report, gallery), check the laws' Lyapunov claims (verify),
parameter sweeps (sweep), gains tuned with exact gradients (tune), standalone C and FMUs for a robot (export-c, export-fmu),
figures of any run (plot), several runs compared (compare), an animation of a run
(animate), and the scenario keys (keys).

Exit status: 0 on success, 1 when a scenario, a build or a run fails (one line
``wmrgen: error: ...``), 2 for a command-line mistake (with the usage).
"""

from __future__ import annotations

import argparse
import logging
import sys
import warnings

from .._children import stops_in_order
from ..errors import Terminated, UsageError, WmrgenError
from . import _build, _export, _figures, _runs, _tune, _verify

#: The commands in the order ``wmrgen --help`` lists them.
COMMANDS = (_build.add_codegen, _runs.add_sim, _figures.add_report, _runs.add_sweep,
            _runs.add_sample_times, _runs.add_real_plants, _tune.add_tune, _tune.add_tuning_study, _export.add_export_c, _export.add_export_fmu,
            _figures.add_plot, _figures.add_compare, _figures.add_animate, _figures.add_gallery,
            _verify.add_verify, _build.add_keys)


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="wmrgen", description=__doc__,
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
    top.add_argument("--version", action="version", version=f"wmrgen {_version()}")
    commands = top.add_subparsers(dest="command", required=True)
    for add in COMMANDS:
        add(commands)
    return top


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"wmrgen: warning: {message}\n"


class _BuildMessages(logging.Handler):
    """The build's start and end lines (``wmrgen.build``) on stderr, looked up when
    written: a caller (or a test) may have redirected it."""

    def emit(self, record: logging.LogRecord) -> None:
        print(f"wmrgen: {record.getMessage()}", file=sys.stderr, flush=True)


def _build_messages_on() -> tuple[logging.Handler, int]:
    """The handler added and the level the build log had before."""
    handler, build_log = _BuildMessages(logging.INFO), logging.getLogger("wmrgen.build")
    level = build_log.level
    build_log.addHandler(handler)
    build_log.setLevel(logging.INFO)
    return handler, level


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("wmrgen")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "(not installed)"


#: The exit status of a command stopped by Ctrl-C (128 + SIGINT, as shells report it).
INTERRUPTED = 130
#: The exit status of a command stopped by SIGTERM (128 + SIGTERM).
TERMINATED = 143


def main(argv: list[str] | None = None) -> int:
    args, unknown = parser().parse_known_args(argv)
    if unknown:  # the subcommand's usage, not the top level's, names what it takes
        print(f"{args.usage()}wmrgen {args.command}: error: unrecognized arguments: "
              f"{' '.join(unknown)}", file=sys.stderr)
        return 2
    if args.command in ("codegen", "verify") and args.scenarios:
        args.paper = False  # named scenarios replace the default set
    previous = warnings.formatwarning
    warnings.formatwarning = _one_line_warning  # the command speaks in one-line messages
    handler, level = _build_messages_on()
    try:
        with stops_in_order():
            return args.run(args)
    except UsageError as exc:
        print(f"{args.usage()}wmrgen {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except WmrgenError as exc:
        print(f"wmrgen: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # an output folder that cannot be created or written
        where = f" {exc.filename}" if exc.filename else ""
        print(f"wmrgen: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C: outputs are swapped in whole, so nothing is half done
        print(f"\nwmrgen {args.command}: interrupted; earlier outputs are as they were",
              file=sys.stderr)
        return INTERRUPTED
    except Terminated:  # SIGTERM: the same, staging files and compilers removed
        print(f"wmrgen {args.command}: terminated; earlier outputs are as they were",
              file=sys.stderr)
        return TERMINATED
    finally:  # a caller of main in its own process keeps its own warning format and log
        warnings.formatwarning = previous
        logging.getLogger("wmrgen.build").removeHandler(handler)
        logging.getLogger("wmrgen.build").setLevel(level)
