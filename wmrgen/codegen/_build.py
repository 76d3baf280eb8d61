"""Compile generated C into a shared library under ``<root>/<key>/``.

The key is a hash of everything that shapes the library: the serialized
functions, the CasADi version, the code generation options, the generator,
the compiler's identity and its flags. A build whose key matches an existing
directory does nothing. A new build is written into a temporary directory
beside it and renamed into place, so no process ever sees a half-written
library.
"""

from __future__ import annotations

import hashlib
import json
import platform
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import casadi as ca

from ._generate import CODEGEN_OPTIONS, generate_sources

SOURCE_NAME = "wmrgen_generated"
#: Optimisation flags; -O3 without -ffast-math keeps results bit-comparable
#: with CasADi's own evaluation to about 1e-15.
DEFAULT_FLAGS = ("-O3", "-fPIC", "-shared")
COMPILER_CANDIDATES = ("cc", "gcc", "clang")
LIBRARY_NAME = "lib" + SOURCE_NAME + ".so"
MANIFEST_NAME = "manifest.json"


@dataclass(frozen=True)
class Generator:
    """How C is written for a set of functions: ``write(functions, directory) -> source``.

    ``identity`` enters the cache key (it must change whenever the C would).
    """

    identity: str
    write: Callable
    library_name: str
    #: Compile to an object first, then link it without the compile flags: with
    #: -ffast-math on the link line GCC 12 adds crtfastmath.o, which switches the
    #: whole process (numpy included) to flush-to-zero when the library loads.
    separate_link: bool = False


CASADI_GENERATOR = Generator("casadi-codegen",
                             lambda fs, d: generate_sources(fs, d, SOURCE_NAME)[0], LIBRARY_NAME)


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


def cache_key(functions, compiler_identity: str, flags: list[str], generator: str) -> str:
    """Hex digest over the functions, CasADi version, options, generator, compiler and flags."""
    digest = hashlib.sha256()
    header = {"casadi": ca.__version__, "options": CODEGEN_OPTIONS, "generator": generator,
              "compiler": compiler_identity, "flags": flags}
    digest.update(json.dumps(header, sort_keys=True).encode())
    for f in functions:
        digest.update(f.name().encode())
        digest.update(f.serialize().encode())
    return digest.hexdigest()[:16]


def find_compiler(compiler: str | None = None) -> str:
    """Path of the C compiler: ``compiler`` if given, else the first of cc, gcc, clang."""
    candidates = (compiler,) if compiler else COMPILER_CANDIDATES
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    raise CompilerNotFound(f"no C compiler found (looked for {', '.join(candidates)})")


def compiler_identity(compiler: str) -> str:
    """The compiler's path, the first line of ``--version`` and the CPU it targets
    (flags such as -march=native make a library specific to the processor)."""
    try:
        out = subprocess.run([compiler, "--version"], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise CompilerNotFound(f"C compiler {compiler} does not run: {exc}") from exc
    return f"{compiler} {out.stdout.splitlines()[0] if out.stdout else ''} {_processor()}"


def _processor() -> str:
    try:
        cpuinfo = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.machine()
    lines = [line for line in cpuinfo.splitlines() if line.startswith(("model name", "flags"))]
    return platform.machine() + " " + " | ".join(sorted(set(lines)))


def build_library(functions, root: Path, compiler: str | None = None,
                  flags: tuple[str, ...] = DEFAULT_FLAGS,
                  generator: Generator = CASADI_GENERATOR, about: dict | None = None) -> Build:
    """Generate and compile ``functions`` unless a build with the same key exists;
    ``about`` (e.g. the structure) is recorded in the manifest for people."""
    start = time.perf_counter()
    compiler = find_compiler(compiler)
    key = cache_key(functions, compiler_identity(compiler), list(flags), generator.identity)
    directory = root / key
    library = directory / generator.library_name
    if library.is_file() and (directory / MANIFEST_NAME).is_file():
        return Build(directory, library, key, True, time.perf_counter() - start)

    root.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    try:
        source = generator.write(functions, staging)
        output = str(staging / generator.library_name)
        if generator.separate_link:
            objects = str(source.with_suffix(".o"))
            commands = [[compiler, *flags, "-c", "-o", objects, str(source)],
                        [compiler, "-shared", "-o", output, objects, "-lm"]]
        else:
            commands = [[compiler, *flags, "-o", output, str(source), "-lm"]]
        for command in commands:
            result = subprocess.run(command, capture_output=True, text=True)
            if result.returncode != 0:
                raise BuildError(f"compiling {source.name} failed ({' '.join(command)}):\n"
                                 f"{result.stderr or result.stdout}")
        manifest = {"key": key, "generator": generator.identity, "compiler": compiler,
                    "flags": list(flags), "functions": [f.name() for f in functions],
                    **(about or {})}
        (staging / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2, allow_nan=False) + "\n")
        staging.chmod(0o755)
        try:
            staging.rename(directory)
        except OSError:  # another process finished the same build first
            if not library.is_file():
                raise
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    return Build(directory, library, key, False, time.perf_counter() - start)
