"""The C compiler: which one (``--compiler``, CC, or the first of cc, gcc, clang),
its identity for cache keys, the flags of CFLAGS, and the one way every build
runs it (the library, the batch kernel, the export's measurement, the FMU)."""

from __future__ import annotations

import os
import platform
import shlex
import shutil
import tempfile
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path

from .._children import run_child
from ..errors import BuildError, CompilerNotFound

COMPILER_CANDIDATES = ("cc", "gcc", "clang")


def find_compiler(compiler: str | None = None) -> str:
    """Path of the C compiler: ``compiler`` (``--compiler``) if given, else the program
    the environment variable CC names, else the first of cc, gcc, clang on PATH.

    CC names one program (a name on PATH or a path); its flags belong in CFLAGS.
    The compiler's path and version enter the cache key, so another CC builds and
    keeps its own libraries.
    """
    wanted = compiler or os.environ.get("CC", "").strip() or None
    candidates = (wanted,) if wanted else COMPILER_CANDIDATES
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    if wanted and len(wanted.split()) > 1:
        origin = "--compiler" if compiler else "CC"
        raise BuildError(f"{origin}={wanted!r} is not one program: wmrgen runs the compiler "
                         "as one program; put its flags in CFLAGS")
    looked = f"CC={wanted}" if wanted and not compiler else ", ".join(candidates)
    raise CompilerNotFound(f"no C compiler found (looked for {looked})")


def environment_flags() -> list[str]:
    """The flags of the environment variable CFLAGS, split as a shell would; every build
    appends them to its default flags (so they enter the cache key)."""
    try:
        return shlex.split(os.environ.get("CFLAGS", ""))
    except ValueError as exc:
        raise BuildError(f"CFLAGS={os.environ['CFLAGS']!r} cannot be split into flags: "
                         f"{exc}") from None


@lru_cache(maxsize=None)
def compiler_identity(compiler: str) -> str:
    """The compiler's path, the first line of ``--version`` and the CPU it targets
    (flags such as -march=native make a library specific to the processor)."""
    try:
        out = run_child([compiler, "--version"], capture_output=True, text=True)
    except OSError as exc:
        raise CompilerNotFound(f"C compiler {compiler} does not run: {exc}") from exc
    if out.returncode != 0:
        raise CompilerNotFound(f"C compiler {compiler} does not run: `{compiler} --version` "
                               f"exited with status {out.returncode}")
    return f"{compiler} {out.stdout.splitlines()[0] if out.stdout else ''} {_processor()}"


def _processor() -> str:
    try:
        cpuinfo = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.machine()
    lines = [line for line in cpuinfo.splitlines() if line.startswith(("model name", "flags"))]
    return platform.machine() + " " + " | ".join(sorted(set(lines)))


#: Lines of a failed compiler's output in the error (strict CFLAGS such as -Wall -Wextra
#: -Werror -Wconversion made 280); the whole output goes to a log file it names.
SHOWN_LINES = 20


def shortened(output: str, command: str) -> str:
    """The compiler's ``output``: whole when short, else its first SHOWN_LINES lines (the
    first errors) and the name of a log file that keeps all of it."""
    lines = output.rstrip().splitlines()
    if len(lines) <= SHOWN_LINES:
        return output
    try:
        handle = tempfile.NamedTemporaryFile("w", prefix="wmrgen-compile-", suffix=".log",
                                             delete=False)
        with handle:
            handle.write(command + "\n\n" + output)
        kept = f"the whole output is in {handle.name}"
    except OSError:
        kept = "the whole output could not be kept in a file"
    return "\n".join([*lines[:SHOWN_LINES], f"... {len(lines) - SHOWN_LINES} more lines; {kept}"])


def compile_c(compiler: str, flags: Iterable[str], sources: Iterable, output: Path, *,
              what: str, libraries: Iterable[str] = ("-lm",), cwd: Path | None = None,
              error: type[Exception] = BuildError) -> Path:
    """Run ``compiler flags -o output sources libraries`` (an argument list, no shell);
    return ``output``. Raises ``error`` ("``what`` failed", with the command and the
    compiler's own output) when the compiler fails or exits 0 without writing ``output``."""
    output = Path(output)
    command = [compiler, *flags, "-o", str(output), *map(str, sources), *libraries]
    result = run_child(command, capture_output=True, text=True, cwd=cwd)
    if result.returncode != 0:
        said = shortened(result.stderr or result.stdout, " ".join(command))
        raise error(f"{what} failed ({' '.join(command)}):\n{said}")
    if not (output if cwd is None else Path(cwd) / output).is_file():
        said = (result.stderr or result.stdout).strip()
        raise error(f"the compiler exited 0 but wrote no {output.name} ({' '.join(command)})"
                    + (f":\n{said}" if said else ""))
    return output
