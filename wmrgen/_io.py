"""The one way wmrgen writes an output file: whole, or not at all.

Each file is written under a temporary name in its own folder and renamed
over the target, so a reader (or a killed run) never sees half a file, and
it gets the permissions the user's umask gives a new file. JSON is strict:
a non-finite number is an error here, never an ``Infinity`` token on disk.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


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
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, staging = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(descriptor, mode, **({} if "b" in mode else {"newline": ""})) as handle:
            yield handle
        os.chmod(staging, FILE_MODE)
        os.replace(staging, path)
    except BaseException:
        Path(staging).unlink(missing_ok=True)
        raise


def atomic_write(path: Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file and one rename."""
    with atomic_writer(path, "wb") as handle:
        handle.write(data.encode() if isinstance(data, str) else data)
    return Path(path)


def json_text(value) -> str:
    """Strict, indented JSON text of ``value`` (raises ValueError on NaN or infinity)."""
    return json.dumps(value, indent=2, allow_nan=False) + "\n"


def write_json(path: Path, value) -> Path:
    return atomic_write(path, json_text(value))


def save_figure(figure, path: Path, **options) -> Path:
    """Render a matplotlib figure into memory, then write it atomically; the format
    follows the suffix."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format=Path(path).suffix.lstrip("."), **options)
    return atomic_write(path, buffer.getvalue())
