"""Compile generated C into a shared library under ``<root>/<key>/``; a cache that checks itself.

The key is a hash of everything that shapes the library: the serialized
functions, the CasADi version, the code generation options, the generator,
the compiler's identity and its flags (``$CC`` and ``$CFLAGS`` included). A
build whose key matches a good folder does nothing.

A new build is written into a staging folder ``.build-<pid>-<host>-*`` beside
it and renamed into place only once its library exists, is not empty and
loads in a separate process (a broken library must not crash the caller), so
no process ever sees a half-written library. The manifest records the
library's SHA-256 and size; a reuse and every load (:func:`verify_build`)
compare the file with them before ctypes maps it (a truncated library mapped
into a process kills it with SIGBUS). A folder that fails the check
(truncated, garbage, replaced, no manifest or no library) is renamed aside to
``.stale-*`` atomically, removed and built again, with a one-line warning.
The next build in a root removes the staging folders of killed builds.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import inspect
import json
import os
import platform
import re
import secrets
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TypeVar

import casadi as ca

from ..errors import BuildError, CompilerNotFound, DamagedBuild
from .._io import atomic_write
from ._generate import CODEGEN_OPTIONS, generate_sources, with_fast_tanh
from ._templates import render

SOURCE_NAME = "wmrgen_generated"
#: Optimisation flags; -O3 without -ffast-math keeps results bit-comparable
#: with CasADi's own evaluation to about 1e-15. -fno-math-errno lets sqrt be one
#: instruction (no errno to set: same value). Hidden visibility, with CasADi's
#: export macro switched on for its API, lets GCC inline CasADi's helpers
#: (casadi_sq was called through the PLT 14 times per step).
DEFAULT_FLAGS = ("-O3", "-fno-math-errno", "-fvisibility=hidden", "-DGCC_HASCLASSVISIBILITY",
                 "-fPIC", "-shared")
COMPILER_CANDIDATES = ("cc", "gcc", "clang")
LIBRARY_NAME = "lib" + SOURCE_NAME + ".so"
MANIFEST_NAME = "manifest.json"
#: A staging folder older than this is a leftover even if a process of its pid
#: runs (pids are reused); a real build takes seconds.
STAGING_MAX_AGE = 3600.0  # s
#: The load test of a new library normally takes ~30 ms (a Python start-up).
LOAD_CHECK_TIMEOUT = 120.0  # s
#: What the load test runs in a fresh interpreter, with the library's path as argv[1].
LOAD_CHECK = "import ctypes, sys; ctypes.CDLL(sys.argv[1])"
STAGING_PREFIX, STALE_PREFIX = ".build-", ".stale-"
#: This machine's name as it appears in staging folder names (no '-': the name is parsed).
_HOST = re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname()) or "localhost"
_STAGING = re.compile(r"\.build-(?P<pid>\d+)-(?P<host>.+)-[a-z0-9_]+$")

T = TypeVar("T")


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


def _rewrite_digest() -> str:
    """Hash of what wmrgen does to CasADi's C after it is written (the tanh)."""
    text = inspect.getsource(with_fast_tanh) + render("tanh.c.in")
    return hashlib.sha256(text.encode()).hexdigest()[:16]


CASADI_GENERATOR = Generator(f"casadi-codegen tanh={_rewrite_digest()}",
                             lambda fs, d: generate_sources(fs, d, SOURCE_NAME)[0], LIBRARY_NAME)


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


def cache_key(functions, compiler_identity: str, flags: list[str], generator: str) -> str:
    """Hex digest over the functions, CasADi version, options, generator, compiler and flags."""
    digest = hashlib.sha256()
    header = {"casadi": ca.__version__, "options": CODEGEN_OPTIONS, "generator": generator,
              "compiler": compiler_identity, "flags": flags}
    digest.update(json.dumps(header, sort_keys=True, allow_nan=False).encode())
    for f in functions:
        digest.update(f.name().encode())
        digest.update(f.serialize().encode())
    return digest.hexdigest()[:16]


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
                  generator: Generator = CASADI_GENERATOR, about: dict | None = None,
                  source: str | None = None) -> Build:
    """Generate and compile ``functions`` unless a good build with the same key exists;
    ``about`` (e.g. the structure) is recorded in the manifest for people.

    ``functions`` may be a callable that makes them. ``source``, when given, is a
    digest of everything that makes them (the code and the choices): the key it
    led to last time is remembered under ``<root>/.keys/``, so a warm start skips
    building the graphs; a changed source, compiler, flag or generator misses.

    The compiler is ``compiler``, else the environment variable CC, else cc, gcc or
    clang; the flags are ``flags`` followed by those of the environment variable
    CFLAGS. Both enter the cache key: changing CC or CFLAGS builds a new library.
    A damaged folder of the key is set aside with a warning and built again.
    Raises BuildError (nothing cached) when the compiler fails, writes no library
    or one that does not load.
    """
    start = time.perf_counter()
    compiler = find_compiler(compiler)
    flags = [*flags, *environment_flags()]
    identity = compiler_identity(compiler)
    known = None if source is None else _known_key_path(root, source, identity, flags, generator)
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
    key = cache_key(functions, identity, flags, generator.identity)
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
    staging = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-{_HOST}-", dir=root))
    try:
        library = _compile(functions, staging, compiler, flags, generator)
        check_loads(library)
        sha = _sha256(library)
        manifest = {"key": key, "generator": generator.identity, "compiler": compiler,
                    "flags": flags, "functions": [f.name() for f in functions],
                    **(about or {}),
                    "library": {"file": library.name, "sha256": sha,
                                "bytes": library.stat().st_size}}
        (staging / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2, allow_nan=False) + "\n")
        staging.chmod(0o755)
        build = done(_install(staging, directory, generator.library_name, sha), False)
        _remember(known, key)
        return build
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


#: Folder of the remembered keys in a build root (see build_library's ``source``).
KNOWN_KEYS = ".keys"


def _known_key_path(root: Path, source: str, identity: str, flags, generator: Generator) -> Path:
    text = json.dumps([source, identity, flags, generator.identity, ca.__version__,
                       CODEGEN_OPTIONS], sort_keys=True, allow_nan=False)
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


def _compile(functions, staging: Path, compiler: str, flags: list[str],
             generator: Generator) -> Path:
    """Write the C into ``staging`` and compile it there; the library's path."""
    source = generator.write(functions, staging)
    output = staging / generator.library_name
    if generator.separate_link:
        objects = str(source.with_suffix(".o"))
        commands = [[compiler, *flags, "-c", "-o", objects, str(source)],
                    [compiler, "-shared", "-o", str(output), objects, "-lm"]]
    else:
        commands = [[compiler, *flags, "-o", str(output), str(source), "-lm"]]
    for command in commands:
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise BuildError(f"compiling {source.name} failed ({' '.join(command)}):\n"
                             f"{result.stderr or result.stdout}")
    if not output.is_file():
        said = (result.stderr or result.stdout).strip()
        raise BuildError(f"the compiler exited 0 but wrote no {output.name} "
                         f"({' '.join(commands[-1])})" + (f":\n{said}" if said else ""))
    return output


def check_loads(library: Path) -> None:
    """Raise BuildError unless ``library`` is a non-empty file that loads; the load is
    tried in a fresh interpreter, so a broken library cannot crash this process."""
    if not library.is_file():
        raise BuildError(f"no library {library}")
    if library.stat().st_size == 0:
        raise BuildError(f"the compiler wrote an empty {library.name}")
    command = [sys.executable, "-I", "-c", LOAD_CHECK, str(library)]
    try:
        result = subprocess.run(command, capture_output=True, text=True, check=False,
                                timeout=LOAD_CHECK_TIMEOUT)
    except subprocess.TimeoutExpired:
        raise BuildError(f"loading the new {library.name} did not finish in "
                         f"{LOAD_CHECK_TIMEOUT:.0f} s") from None
    if result.returncode == 0:
        return
    if result.returncode < 0:
        reason = f"the loader was killed by {signal.Signals(-result.returncode).name}"
    else:
        lines = result.stderr.strip().splitlines() or [f"exit status {result.returncode}"]
        reason = lines[-1]
    raise BuildError(f"the new {library.name} does not load: {reason}")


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


def _sha256(path: Path) -> str:
    with path.open("rb") as file:
        return hashlib.file_digest(file, "sha256").hexdigest()


def verify_build(directory: Path, library_name: str = LIBRARY_NAME) -> str:
    """The SHA-256 of the build's library after checking its size and digest against the
    manifest; raises DamagedBuild saying what is wrong. Only reads files: nothing is
    mapped or run, so a truncated library cannot crash the caller."""
    def damaged(problem: str) -> DamagedBuild:
        return DamagedBuild(directory, problem)

    try:
        manifest = json.loads((directory / MANIFEST_NAME).read_text())
    except (FileNotFoundError, NotADirectoryError):
        raise damaged(f"there is no {MANIFEST_NAME}") from None
    except (OSError, ValueError) as exc:  # ValueError: not JSON, not UTF-8
        raise damaged(f"its {MANIFEST_NAME} is unreadable ({exc})") from None
    record = manifest.get("library") if isinstance(manifest, dict) else None
    if not (isinstance(record, dict) and isinstance(record.get("sha256"), str)
            and isinstance(record.get("bytes"), int)):
        raise damaged(f"its {MANIFEST_NAME} records no SHA-256 of the library "
                      "(an older wmrgen built it)")
    if manifest.get("key") != directory.name:
        raise damaged(f"its {MANIFEST_NAME} is for key {manifest.get('key')!r}")
    try:
        with (directory / library_name).open("rb") as file:
            size = os.fstat(file.fileno()).st_size
            if size != record["bytes"]:
                raise damaged(f"{library_name} has {size} bytes, its manifest records "
                              f"{record['bytes']} (truncated or replaced)")
            digest = hashlib.file_digest(file, "sha256").hexdigest()
    except FileNotFoundError:
        raise damaged(f"there is no {library_name}") from None
    except OSError as exc:
        raise damaged(f"{library_name} cannot be read ({exc.strerror or exc})") from None
    if digest != record["sha256"]:
        raise damaged(f"the SHA-256 of {library_name} is not the one its manifest records "
                      "(corrupted or replaced)")
    return digest


def set_aside(directory: Path, library_name: str, problem: str) -> None:
    """Rename the damaged build folder ``directory`` to ``.stale-*`` (one atomic step: no
    reader sees it half-removed), remove it and warn in one line. Checked again under a
    lock on the root first, so a folder another process has just rebuilt stays."""
    root = directory.parent
    if not os.path.lexists(directory):
        return  # gone already (another process set it aside)
    with _locked(root):
        if not os.path.lexists(directory):
            return  # another process set it aside already
        try:
            verify_build(directory, library_name)
            return  # another process rebuilt it meanwhile
        except DamagedBuild as exc:
            problem = exc.problem
        aside = root / f"{STALE_PREFIX}{directory.name}-{os.getpid()}-{secrets.token_hex(4)}"
        try:
            os.rename(directory, aside)
        except OSError as exc:
            raise BuildError(f"cached build {directory} is damaged ({problem}) and cannot be "
                             f"moved aside: {exc.strerror or exc}") from exc
    warnings.warn(f"cached build {directory} is damaged: {problem}; rebuilding it",
                  RuntimeWarning, stacklevel=2)
    _remove(aside)


def built_and_loaded(make: Callable[[], Build], load: Callable[[Build], T]) -> T:
    """``load(make())``; when the load finds the library damaged (changed after the build
    checked it), the folder is set aside and built once more."""
    build = make()
    try:
        return load(build)
    except DamagedBuild as exc:
        set_aside(exc.directory, build.library.name, exc.problem)
    return load(make())


@contextmanager
def _locked(root: Path):
    """An exclusive flock on the root folder (best effort: some network file systems
    refuse it, and repairs then run unlocked)."""
    fd = os.open(root, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:
            pass
        yield
    finally:
        os.close(fd)  # releases the lock


def remove_leftovers(root: Path) -> None:
    """Remove the ``.stale-*`` folders of interrupted repairs and the staging folders of
    killed builds: those whose process (on this host) is gone, or older than an hour."""
    now = time.time()
    for path in root.iterdir():
        name = path.name
        if name.startswith(STALE_PREFIX):
            _remove(path)
        elif name.startswith(STAGING_PREFIX):
            match = _STAGING.match(name)
            gone = (match is not None and match["host"] == _HOST
                    and not _alive(int(match["pid"])))
            try:
                old = now - path.lstat().st_mtime > STAGING_MAX_AGE
            except FileNotFoundError:
                continue  # its build finished meanwhile
            if gone or old:
                _remove(path)


def _alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        try:
            path.unlink()
        except OSError:  # removed meanwhile, or not ours to remove: cleaning is best effort
            pass
