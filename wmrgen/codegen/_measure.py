"""The stack use and code size of an exported controller, for its README.

The objects of ``wmr.c`` and the generated unit are compiled with
``-fstack-usage`` by the compiler every build runs (:func:`~._compiler.compile_c`),
and measured with ``size``; without a compiler or ``size`` nothing is measured.
The same sources with the same compiler measure the same: a process measures
them once (re-exports of one structure, an FMU and its C folder).
"""

from __future__ import annotations

import copy
import hashlib
import re
import shutil
import tempfile
from pathlib import Path

from .._children import run_child
from ..errors import CompilerNotFound, ExportError
from ._compiler import compile_c, find_compiler
from ._plan import GENERATED

#: The flags of the measured objects (also shown in the README).
MEASURE_FLAGS = ("-O2", "-std=c99")

_BOILERPLATE = re.compile(r"_(checkout|release|incref|decref|n_in|n_out|name_in|name_out|"
                          r"sparsity_in|sparsity_out|default_in|work|work_bytes|"
                          r"casadi_int_size|casadi_real_size)$")


#: The measured sources, in the order they are compiled.
MEASURED = ("wmr.c", f"{GENERATED}_unit.c")
#: Measurements of this process by the digest of what shapes them (sources, compiler,
#: flags, size); a re-export of the same C does not compile it again.
_measured: dict[str, dict] = {}


def measure(directory: Path, compiler: str | None = None) -> dict:
    """Stack use (-fstack-usage) and code size (size) of the controller objects."""
    try:
        cc = find_compiler(compiler)
    except CompilerNotFound:
        return {}
    size = shutil.which("size")
    if not size:
        return {}
    digest = hashlib.sha256("\0".join([_program(cc), _program(size), *MEASURE_FLAGS]).encode())
    for path in sorted([*directory.glob("*.c"), *directory.glob("*.h")]):  # what they include
        digest.update(b"\0" + path.name.encode() + b"\0" + path.read_bytes())
    key = digest.hexdigest()
    if key not in _measured:
        _measured[key] = _measure(directory, cc, size)
    return copy.deepcopy(_measured[key])


def _program(name: str) -> str:
    """A program's path with its size and modification time: a changed compiler is a
    new key (its own version is not asked: a compiler that does not run must fail
    where it is run, in the measurement, with its own output)."""
    path = shutil.which(name) or name
    try:
        stat = Path(path).stat()
    except OSError:
        return path
    return f"{path} {stat.st_size} {stat.st_mtime_ns}"


def _measure(directory: Path, cc: str, size: str) -> dict:
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        objects = []
        for source in MEASURED:
            objects.append(compile_c(cc, [*MEASURE_FLAGS, "-fstack-usage", "-c"],
                                     [directory / source], scratch / source.replace(".c", ".o"),
                                     what=f"measuring {source} with {cc}", libraries=(),
                                     cwd=scratch, error=ExportError))
        stack = {}
        for su in scratch.glob("*.su"):
            for line in su.read_text().splitlines():
                location, amount, kind = line.rsplit("\t", 2)
                stack[location.rsplit(":", 1)[-1]] = (int(amount), kind)
        out = run_child([size, *map(str, objects)], capture_output=True, text=True)
        if out.returncode != 0:
            raise ExportError(f"measuring the code size: {size} failed: {out.stderr.strip()}")
        rows = [line.split() for line in out.stdout.splitlines()[1:]]
        sizes = {Path(r[5]).name: {"text": int(r[0]), "data": int(r[1]), "bss": int(r[2])}
                 for r in rows}
    stack = {name: v for name, v in stack.items() if not _BOILERPLATE.search(name)}
    frame = lambda *names: sum(stack[n][0] for n in names if n in stack)
    # wmr_step calls the check chain, then the controller chain; the largest generated
    # body is added to the deeper one (the compiler may inline some frames: the sum
    # then over-counts, never under-counts)
    body = max((v[0] for n, v in stack.items() if n.startswith(GENERATED + "_f")), default=0)
    chain = frame("wmr_step") + max(frame("run_wmr_controller", "wmr_controller"),
                                    frame("wmr_params_check", "run_wmr_params_valid",
                                          "wmr_params_valid"),
                                    frame("wmr_params_check", "check_failure"),
                                    frame("all_finite")) + body
    return {"compiler": Path(cc).name, "flags": " ".join(MEASURE_FLAGS), "stack": stack,
            "sizes": sizes, "wmr_step_chain_bytes": chain}
