"""``wmrgen codegen``: the C of each scenario's structure, compiled and cached; and
``wmrgen keys``: every scenario key the components declare."""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..codegen import CompilerNotFound, ensure_build
from ._common import build_options, relative, scenario_arguments, scenarios_of

def _codegen(args) -> int:
    from ..codegen._batch import load_batch

    structures = list(dict.fromkeys(s.structure for s in scenarios_of(args)))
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
            print(f"{kind:<8} {structure.label:<36} {action:<6} {relative(b.directory)} "
                  f"in {b.seconds:.2f} s")
    return 0

def add_codegen(commands) -> None:
    sub = commands.add_parser("codegen", help="generate the C of each scenario's structure "
                                              "and compile it (cached)")
    scenario_arguments(sub, default_paper=True)
    sub.add_argument("--batch", action="store_true",
                     help="also build the SIMD batch simulators that sweeps use")
    build_options(sub)
    sub.set_defaults(run=_codegen, paper=True, usage=sub.format_usage)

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

def add_keys(commands) -> None:
    sub = commands.add_parser("keys", help="every scenario key with its unit, default and range "
                                           "(installed plug-ins included)")
    sub.add_argument("--builtin", action="store_true",
                     help="only wmrgen's own components (the text of docs/SCENARIOS.md)")
    sub.add_argument("--write", metavar="FILE", help="write the Markdown to FILE instead")
    sub.set_defaults(run=_keys, usage=sub.format_usage)
