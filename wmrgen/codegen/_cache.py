"""The build cache checks itself: a build folder's library against its manifest, the
repair of a damaged folder, and the clean-up of what killed builds leave behind.

A manifest records the library's SHA-256 and size; a reuse and every load
(:func:`verify_build`) compare the file with them before ctypes maps it (a
truncated library mapped into a process kills it with SIGBUS). A folder that
fails the check (truncated, garbage, replaced, no manifest or no library) is
renamed aside to ``.stale-*`` atomically, removed and built again, with a
one-line warning (:func:`set_aside`). The next build in a root removes the
staging folders of killed builds (:func:`remove_leftovers`).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import re
import secrets
import shutil
import socket
import time
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from ..errors import BuildError, DamagedBuild

if TYPE_CHECKING:
    from ._build import Build

MANIFEST_NAME = "manifest.json"
#: A staging folder older than this is a leftover even if a process of its pid
#: runs (pids are reused); a real build takes seconds.
STAGING_MAX_AGE = 3600.0  # s
STAGING_PREFIX, STALE_PREFIX = ".build-", ".stale-"
#: This machine's name as it appears in staging folder names (no '-': the name is parsed).
_HOST = re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname()) or "localhost"
_STAGING = re.compile(r"\.build-(?P<pid>\d+)-(?P<host>.+)-[a-z0-9_]+$")

T = TypeVar("T")


def staging_prefix() -> str:
    """The name start of this process's staging folders (its pid and host: see
    :func:`remove_leftovers`)."""
    return f"{STAGING_PREFIX}{os.getpid()}-{_HOST}-"


def sha256_of(path: Path) -> str:
    with path.open("rb") as file:
        return hashlib.file_digest(file, "sha256").hexdigest()


def verify_build(directory: Path, library_name: str) -> str:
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
