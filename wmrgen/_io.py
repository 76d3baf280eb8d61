"""The one way wmrgen writes its outputs: whole, or not at all.

Each file is written under a temporary name in its own folder and renamed
over the target, so a reader (or a killed run) never sees half a file, and
it gets the permissions the user's umask gives a new file. A folder of
outputs that belong together (a run, a sweep) is written complete beside its
target and swapped in with one rename. JSON is strict: a non-finite number is
an error here, never an ``Infinity`` token on disk.
"""

from __future__ import annotations

import ctypes
import errno
import io
import json
import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import RunError


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: Permissions of a new output file: what open() would give it.
FILE_MODE = 0o666 & ~_umask()


@contextmanager
def atomic_writer(path: Path, mode: str = "w"):
    """A file handle on a temporary file beside ``path``, renamed over ``path`` when
    the block ends without an error (and removed when it raises)."""
    path = Path(path)
    with naming(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        descriptor, staging = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with naming(path, Path(staging)):
            with os.fdopen(descriptor, mode, **({} if "b" in mode else {"newline": ""})) as handle:
                yield handle
            os.chmod(staging, FILE_MODE)
            os.replace(staging, path)
    except BaseException:
        Path(staging).unlink(missing_ok=True)
        raise


@contextmanager
def naming(path: Path, staging: Path | None = None):
    """An OSError of the block names ``path`` where it names no file (a full disk fails
    a write with no name), and ``path`` in place of ``staging`` where it names a file
    of the staging folder: the user reads the output they asked for."""
    try:
        yield
    except OSError as exc:
        name = exc.filename
        if name and staging is not None and str(name).startswith(str(staging)):
            name = str(path) + str(name)[len(str(staging)):]
        if name == exc.filename and name:
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), str(name or path)) from None


def write_text(path: Path, text: str) -> Path:
    """``path.write_text(text)``, an OSError naming ``path``."""
    with naming(path):
        path.write_text(text)
    return path


def atomic_write(path: Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file and one rename."""
    with atomic_writer(path, "wb") as handle:
        handle.write(data.encode() if isinstance(data, str) else data)
    return Path(path)


def json_text(value) -> str:
    """Strict, indented JSON text of ``value`` (raises ValueError on NaN or infinity)."""
    return json.dumps(value, indent=2, allow_nan=False) + "\n"


def read_json_if_present(path: Path):
    """The JSON value in ``path``, or None when there is no such file;
    :class:`~wmrgen.errors.RunError` (a ValueError) naming the file when it cannot be
    read (outputs of earlier commands: a run's documents, verify.json, report.json)."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise RunError(f"{path}: cannot read: {exc}") from None
    except RecursionError:  # a 100 000-deep array: no file wmrgen writes
        raise RunError(f"{path}: cannot read: JSON nested too deeply") from None


def write_json(path: Path, value) -> Path:
    return atomic_write(path, json_text(value))


def save_figure(figure, path: Path, **options) -> Path:
    """Render a matplotlib figure into memory, then write it atomically; the format
    follows the suffix."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format=Path(path).suffix.lstrip("."), **options)
    return atomic_write(path, buffer.getvalue())


# -- whole folders -----------------------------------------------------------------

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    error = ctypes.get_errno()
    if error in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(error, os.strerror(error), str(b))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def staging_directory(target: Path) -> Path:
    """A new empty folder beside ``target`` to write a whole output into, for
    :func:`replace_directory`. Folders left by processes that died before
    swapping theirs in are removed first."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    for stale in target.parent.glob(f".{target.name}.*.tmp"):
        # .<name>.<pid>.<random>.tmp: not another output's (<name>.75 matches the glob)
        match = re.fullmatch(r"(\d+)\.[A-Za-z0-9_]+", stale.name[len(target.name) + 2:-4])
        if match and not _alive(int(match[1])):
            shutil.rmtree(stale, ignore_errors=True)
    # the process id (for that clean-up) and a part of its own: two writers of one
    # target in one process (threads) stage apart too
    return Path(tempfile.mkdtemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp",
                                 dir=target.parent))


def replace_directory(staging: Path, target: Path) -> None:
    """Put the complete folder ``staging`` in place of ``target``.

    On Linux one atomic exchange: a reader, or a kill at any moment, sees either
    the old complete folder or the new one. Elsewhere two renames, with the old
    folder kept under a hidden name until the new one is in place.
    """
    staging, target = Path(staging), Path(target)
    os.chmod(staging, 0o777 & ~_umask())
    if not target.exists():
        os.rename(staging, target)
        return
    if not target.is_dir():
        raise OSError(errno.ENOTDIR, "exists and is not a folder", str(target))
    if _exchange(staging, target):
        shutil.rmtree(staging)  # now the old folder
        return
    old = target.parent / f".{target.name}.{os.getpid()}.old"
    os.rename(target, old)
    os.rename(staging, target)
    shutil.rmtree(old)
