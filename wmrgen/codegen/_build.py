"""Compile generated C into a shared library under ``<root>/<key>/``.

The key is a hash of everything that shapes the library: the serialized
functions, the data besides them that the generator reads, the CasADi
version, the code generation options, the generator, the compiler's identity
and its flags (``$CC`` and ``$CFLAGS`` included). A build whose key matches a
good folder does nothing.

A new build is written into a staging folder ``.build-<pid>-<host>-*`` beside
it and renamed into place only once its library exists, is not empty and
loads in a separate process (a broken library must not crash the caller), so
no process ever sees a half-written library. Its manifest records the
library's SHA-256 and size, which :mod:`._cache` checks on every reuse and
load.
"""

from __future__ import annotations

import errno
import hashlib
import inspect
import json
import logging
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from .._children import run_child
from ..errors import BuildError, DamagedBuild
from .._io import atomic_write, json_text
from ._cache import (MANIFEST_NAME, remove_leftovers, set_aside, sha256_of, staging_prefix,
                     verify_build)
from ._compiler import compile_c, compiler_identity, environment_flags, find_compiler
from . import _simulate_loop
from ..model._normaliser import normalise_one_exp
from ._generate import CODEGEN_OPTIONS, generate_sources, with_fast_tanh
from ._templates import text_of

#: One line when a compile starts and one when it ends (INFO): the command line prints
#: them (a first build of a structure takes seconds); the Python API logs them.
log = logging.getLogger("wmrgen.build")

SOURCE_NAME = "wmrgen_generated"
#: Optimisation flags; -O3 without -ffast-math keeps results bit-comparable
#: with CasADi's own evaluation to about 1e-15. -fno-math-errno lets sqrt be one
#: instruction (no errno to set: same value). Hidden visibility, with CasADi's
#: export macro switched on for its API, lets GCC inline CasADi's helpers
#: (casadi_sq was called through the PLT 14 times per step).
DEFAULT_FLAGS = ("-O3", "-fno-math-errno", "-fvisibility=hidden", "-DGCC_HASCLASSVISIBILITY",
                 "-fPIC", "-shared")
LIBRARY_NAME = "lib" + SOURCE_NAME + ".so"
#: The load test of a new library normally takes ~30 ms (a Python start-up).
LOAD_CHECK_TIMEOUT = 120.0  # s
#: What the load test runs in a fresh interpreter, with the library's path as argv[1].
LOAD_CHECK = Path(__file__).with_name("_load_check.py")
#: Where the load test evaluates a function: each input element from these values in
#: turn (moderate numbers of either sign, none zero: no 0/0 where a law divides).
CHECK_POINT = (0.3, -0.7, 1.1, 0.45, -1.3)
#: How far the new library may differ from CasADi's VM at that point, relative to
#: max(1, |value|): the codegen rewrites (tanh, the normaliser's one exp) and -O3 give
#: differences of a few ulp; a library built with -Dreturn= or -Dcasadi_real=int is
#: wrong in the first digits.
CHECK_RTOL = 1e-9


@dataclass(frozen=True)
class Generator:
    """How C is written for a set of functions: ``write(functions, directory, data) ->
    source``, ``data`` being what build_library was given besides the functions.

    ``identity`` enters the cache key (it must change whenever the C would).
    """

    identity: str
    write: Callable
    library_name: str
    #: Compile to an object first, then link it without the compile flags: with
    #: -ffast-math on the link line GCC 12 adds crtfastmath.o, which switches the
    #: whole process (numpy included) to flush-to-zero when the library loads.
    separate_link: bool = False
    #: The library has CasADi's C API for each of the functions: the load test then
    #: evaluates the first and the last against CasADi's VM.
    casadi_api: bool = False


def _rewrite_digest() -> str:
    """Hash of what wmrgen does to CasADi's C after it is written (the tanh), adds to it
    (the run's loop) and rewrites in the graphs it generates (the normaliser's one exp)."""
    text = (inspect.getsource(with_fast_tanh) + text_of("tanh.c.in")
            + inspect.getsource(_simulate_loop) + _simulate_loop.template_text()
            + inspect.getsource(normalise_one_exp))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


#: Flags added for the unit of the functions the run's loop does not call (the plant,
#: the law, the observer ... one at a time from Python, where the ctypes call costs more
#: than their arithmetic): -O0 compiles them in 0.37 s against 1.25 s at -O3 (the
#: circle's library), and without -ffast-math both give the same IEEE results.
REST_FLAGS = ("-O0",)
REST_NAME = SOURCE_NAME + "_rest"


def _library_source(functions, directory: Path, data) -> list[tuple[Path, tuple[str, ...]]]:
    """CasADi's C of ``functions`` with the run's loop appended (:mod:`._simulate_loop`),
    as (source, extra flags) units: where the library has the loop, one unit of the loop
    and the functions it calls, compiled with the build's flags, and one of the rest,
    compiled with REST_FLAGS besides; else one unit."""
    loop = _simulate_loop.simulation_loop(functions, data)
    hot = [f for f in functions if f.name() in _simulate_loop.LOOP_FUNCTIONS] if loop else []
    rest = [f for f in functions if f not in hot]
    source = generate_sources(hot or functions, directory, SOURCE_NAME)[0]
    if loop:
        with source.open("a") as handle:
            handle.write(loop)
    if not (hot and rest):
        return [(source, ())]
    return [(source, ()), (generate_sources(rest, directory, REST_NAME)[0], REST_FLAGS)]


CASADI_GENERATOR = Generator(f"casadi-codegen tanh+loop={_rewrite_digest()} "
                             f"rest={' '.join(REST_FLAGS)}", _library_source, LIBRARY_NAME,
                             casadi_api=True)


@dataclass(frozen=True)
class Build:
    """A compiled library on disk and whether this call produced it."""

    directory: Path
    library: Path
    key: str
    reused: bool
    seconds: float
    #: The library's SHA-256, as its manifest records it.
    sha256: str = ""


def cache_key(functions, compiler_identity: str, flags: list[str], generator: str,
              data: dict | None = None) -> str:
    """Hex digest over the functions, the generator's ``data`` (JSON), CasADi version,
    options, generator, compiler and flags."""
    digest = hashlib.sha256()
    header = {"casadi": ca.__version__, "options": CODEGEN_OPTIONS, "generator": generator,
              "compiler": compiler_identity, "flags": flags, **({"data": data} if data else {})}
    digest.update(json.dumps(header, sort_keys=True, allow_nan=False).encode())
    for f in functions:
        digest.update(f.name().encode())
        digest.update(f.serialize().encode())
    return digest.hexdigest()[:16]


def build_library(functions, root: Path, compiler: str | None = None,
                  flags: tuple[str, ...] = DEFAULT_FLAGS,
                  generator: Generator = CASADI_GENERATOR, about: dict | None = None,
                  source: str | None = None, data: dict | None = None,
                  check_at: dict | None = None) -> Build:
    """Generate and compile ``functions`` unless a good build with the same key exists;
    ``about`` (e.g. the structure) is recorded in the manifest for people.

    ``data`` (JSON) is what the generator reads besides the functions (the batch
    kernel's signal layout and divergence rule): it is handed to ``generator.write``
    and enters the key.

    ``functions`` may be a callable that makes them. ``source``, when given, is a
    digest of everything that makes them (the code and the choices): the key it
    led to last time is remembered under ``<root>/.keys/``, so a warm start skips
    building the graphs; a changed source, compiler, flag or generator misses.

    The compiler is ``compiler``, else the environment variable CC, else cc, gcc or
    clang; the flags are ``flags`` followed by those of the environment variable
    CFLAGS. Both enter the cache key: changing CC or CFLAGS builds a new library.
    A damaged folder of the key is set aside with a warning and built again.
    Raises BuildError (nothing cached) when the compiler fails, writes no library
    or one that does not load. ``check_at`` ({function name: inputs}) is where the load
    test evaluates a function instead of CHECK_POINT (a whole run, whose rounding would
    grow at arbitrary inputs, is checked at its scenario's).
    """
    start = time.perf_counter()
    compiler = find_compiler(compiler)
    flags = [*flags, *environment_flags()]
    identity = compiler_identity(compiler)
    known = None if source is None else _known_key_path(root, source, identity, flags, generator,
                                                        data)
    key = _recall(known)
    if key is not None and os.path.lexists(root / key):
        try:
            sha = verify_build(root / key, generator.library_name)
            return Build(root / key, root / key / generator.library_name, key, True,
                         time.perf_counter() - start, sha)
        except DamagedBuild:
            pass  # the full path below sets it aside and builds it again
    if callable(functions):
        functions = functions()
    key = cache_key(functions, identity, flags, generator.identity, data)
    directory = root / key
    done = lambda sha, reused: Build(directory, directory / generator.library_name, key, reused,
                                     time.perf_counter() - start, sha)
    damage = None
    if os.path.lexists(directory):
        try:
            build = done(verify_build(directory, generator.library_name), True)
            _remember(known, key)
            return build
        except DamagedBuild as exc:
            damage = exc.problem

    root.mkdir(parents=True, exist_ok=True)
    remove_leftovers(root)
    if damage:
        set_aside(directory, generator.library_name, damage)
    staging = Path(tempfile.mkdtemp(prefix=staging_prefix(), dir=root))
    what = _what(about)
    log.info("building %s …", what)
    try:
        library = _compile(functions, data, staging, compiler, flags, generator)
        check_loads(library, _checked(functions) if generator.casadi_api else (), check_at)
        sha = sha256_of(library)
        manifest = {"key": key, "generator": generator.identity, "compiler": compiler,
                    "flags": flags, "functions": [f.name() for f in functions],
                    **(about or {}),
                    "library": {"file": library.name, "sha256": sha,
                                "bytes": library.stat().st_size}}
        (staging / MANIFEST_NAME).write_text(json_text(manifest))
        staging.chmod(0o755)
        build = done(_install(staging, directory, generator.library_name, sha), False)
        _remember(known, key)
        log.info("built %s in %.1f s", what, build.seconds)
        return build
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def _checked(functions) -> list:
    """The functions the load test evaluates: the first and the last (in a library of
    two units, one of each)."""
    return list({id(f): f for f in (functions[0], functions[-1])}.values()) if functions else []


def _what(about: dict | None) -> str:
    """``library bflbc+ndob circle continuous``: what a build is for, in its messages."""
    about = about or {}
    return " ".join(str(about[k]) for k in ("kind", "label") if k in about) or "library"


#: Folder of the remembered keys in a build root (see build_library's ``source``).
KNOWN_KEYS = ".keys"


def _known_key_path(root: Path, source: str, identity: str, flags, generator: Generator,
                    data: dict | None) -> Path:
    text = json.dumps([source, identity, flags, generator.identity, ca.__version__,
                       CODEGEN_OPTIONS, *([data] if data else [])], sort_keys=True,
                      allow_nan=False)
    return root / KNOWN_KEYS / hashlib.sha256(text.encode()).hexdigest()[:24]


def _recall(path: Path | None) -> str | None:
    try:
        key = path.read_text().strip() if path else None
    except OSError:
        return None
    return key if key and re.fullmatch(r"[0-9a-f]{16}", key) else None


def _remember(path: Path | None, key: str) -> None:
    if path is None:
        return
    try:
        atomic_write(path, key + "\n")
    except OSError:
        pass  # only a faster next start is lost


def _compile(functions, data: dict | None, staging: Path, compiler: str, flags: list[str],
             generator: Generator) -> Path:
    """Write the C into ``staging`` and compile it there; the library's path. A generator
    that writes several units ((source, extra flags) pairs) has them compiled to objects
    side by side, one compiler process each, then linked."""
    written = generator.write(functions, staging, data)
    units = [(written, ())] if isinstance(written, Path) else list(written)
    output = staging / generator.library_name
    if len(units) == 1 and not generator.separate_link:
        (source, extra), = units
        return compile_c(compiler, [*flags, *extra], [source], output,
                         what=f"compiling {source.name}")
    objects_flags = [f for f in flags if f != "-shared"] + ["-c"]
    with ThreadPoolExecutor(len(units)) as pool:  # each waits on its own compiler process
        objects = list(pool.map(lambda unit: compile_c(
            compiler, [*objects_flags, *unit[1]], [unit[0]], unit[0].with_suffix(".o"),
            what=f"compiling {unit[0].name}", libraries=()), units))
    return compile_c(compiler, ["-shared"], objects, output,
                     what=f"linking {generator.library_name}")


def check_loads(library: Path, functions=(), check_at: dict | None = None) -> None:
    """Raise BuildError unless ``library`` is a non-empty file that loads and whose
    ``functions`` (CasADi Functions it holds) give what CasADi's VM gives at
    CHECK_POINT (or at ``check_at[name]``, the inputs of each); the test runs in a
    fresh interpreter (_load_check.py), so a broken library cannot crash this process."""
    if not library.is_file():
        raise BuildError(f"no library {library}")
    if library.stat().st_size == 0:
        raise BuildError(f"the compiler wrote an empty {library.name}")
    at = check_at or {}
    requests = [(f.name(), [np.ravel(v).tolist() for v in at[f.name()]] if f.name() in at
                 else _point(f)) for f in functions]
    command = [sys.executable, "-I", str(LOAD_CHECK), str(library)]
    try:
        result = run_child(command, capture_output=True, text=True,  # finite inputs only
                           input=json.dumps(requests, allow_nan=False),
                           timeout=LOAD_CHECK_TIMEOUT)
    except subprocess.TimeoutExpired:
        raise BuildError(f"loading the new {library.name} did not finish in "
                         f"{LOAD_CHECK_TIMEOUT:.0f} s") from None
    if result.returncode < 0:
        reason = f"the loader was killed by {signal.Signals(-result.returncode).name}"
    elif result.returncode != 0:
        lines = result.stderr.strip().splitlines() or [f"exit status {result.returncode}"]
        reason = lines[-1]
    else:
        reason = _differs(functions, requests, result.stdout)
    if reason:
        raise BuildError(f"the new {library.name} does not load: {reason}")


def _point(function: ca.Function) -> list[list[float]]:
    """CHECK_POINT's values as the nonzeros of each input of ``function``."""
    values, k = [], 0
    for i in range(function.n_in()):
        n = function.nnz_in(i)
        values.append([CHECK_POINT[(k + j) % len(CHECK_POINT)] for j in range(n)])
        k += n
    return values


def _differs(functions, requests, stdout: str) -> str:
    """Why the library's outputs (``stdout``) are not CasADi's VM's, or ''."""
    try:
        compiled = json.loads(stdout)
    except ValueError:
        return "its load test printed no outputs"
    for f, (name, inputs), outputs in zip(functions, requests, compiled):
        expected = f.call([ca.DM(f.sparsity_in(i), v) for i, v in enumerate(inputs)])
        for i, (want, got) in enumerate(zip(expected, outputs)):
            want = want.nonzeros()
            for j, (a, b) in enumerate(zip(want, got)):
                same = a == b or (a != a and b != b) or abs(a - b) <= CHECK_RTOL * max(1.0, abs(a))
                if not same:
                    return (f"{name} computes {f.name_out(i)}[{j}] = {b!r} where the "
                            f"symbolic function gives {a!r} (are CFLAGS redefining C?)")
            if len(got) != len(want):
                return f"{name} gives {len(got)} values for {f.name_out(i)}, not {len(want)}"
    return ""


def _install(staging: Path, directory: Path, library_name: str, sha: str) -> str:
    """Rename ``staging`` to ``directory``; the SHA-256 of the library now in place
    (another process's identical build when it got there first)."""
    for _ in range(3):
        try:
            staging.rename(directory)
            return sha
        except OSError as exc:
            if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR):
                raise BuildError(f"cannot move the build into {directory}: {exc}") from exc
        try:  # another process finished the same build first
            return verify_build(directory, library_name)
        except DamagedBuild as exc:
            set_aside(directory, library_name, exc.problem)
    raise BuildError(f"could not move the build into {directory}: it keeps being replaced")
