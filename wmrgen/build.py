"""Compile the generated C into a shared library under ``generated/<key>/``.

A build whose key matches an existing directory does nothing. A new build is
written into a temporary directory beside it and renamed into place, so no
process ever sees a half-written library.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from .codegen import SOURCE_NAME, cache_key, generate_sources

DEFAULT_BUILD_ROOT = Path(__file__).resolve().parents[1] / "generated"
#: Optimisation flags; -O3 without -ffast-math keeps results bit-comparable
#: with CasADi's own evaluation to about 1e-15.
DEFAULT_FLAGS = ("-O3", "-fPIC", "-shared")
COMPILER_CANDIDATES = ("cc", "gcc", "clang")
LIBRARY_NAME = "lib" + SOURCE_NAME + ".so"
MANIFEST_NAME = "manifest.json"


class BuildError(RuntimeError):
    """The C compiler failed; the message carries its own output."""


class CompilerNotFound(BuildError):
    """No C compiler could be found or run."""


@dataclass(frozen=True)
class Build:
    """A compiled library on disk and whether this call produced it."""

    directory: Path
    library: Path
    key: str
    reused: bool
    seconds: float


def find_compiler(compiler: str | None = None) -> str:
    """Path of the C compiler: ``compiler`` if given, else the first of cc, gcc, clang."""
    candidates = (compiler,) if compiler else COMPILER_CANDIDATES
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    raise CompilerNotFound(f"no C compiler found (looked for {', '.join(candidates)})")


def compiler_identity(compiler: str) -> str:
    """The compiler's path and the first line of ``--version``."""
    try:
        out = subprocess.run([compiler, "--version"], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise CompilerNotFound(f"C compiler {compiler} does not run: {exc}") from exc
    return f"{compiler} {out.stdout.splitlines()[0] if out.stdout else ''}"


def build_library(functions, root: Path = DEFAULT_BUILD_ROOT, compiler: str | None = None,
                  flags: tuple[str, ...] = DEFAULT_FLAGS) -> Build:
    """Generate and compile ``functions`` unless a build with the same key exists."""
    start = time.perf_counter()
    compiler = find_compiler(compiler)
    key = cache_key(functions, compiler_identity(compiler), list(flags))
    directory = root / key
    library = directory / LIBRARY_NAME
    if library.is_file() and (directory / MANIFEST_NAME).is_file():
        return Build(directory, library, key, True, time.perf_counter() - start)

    root.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    try:
        source, _ = generate_sources(functions, staging)
        command = [compiler, *flags, "-o", str(staging / LIBRARY_NAME), str(source), "-lm"]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise BuildError(f"compiling {source.name} failed ({' '.join(command[:1] + list(flags))}):\n"
                             f"{result.stderr or result.stdout}")
        manifest = {"key": key, "compiler": compiler, "flags": list(flags),
                    "functions": [f.name() for f in functions]}
        (staging / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2) + "\n")
        try:
            staging.rename(directory)
        except OSError:  # another process finished the same build first
            if not library.is_file():
                raise
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    return Build(directory, library, key, False, time.perf_counter() - start)
