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
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: Permissions of a new output file: what open() would give it.
FILE_MODE = 0o666 & ~_umask()


def atomic_write(path: Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file and one rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode() if isinstance(data, str) else data
    descriptor, staging = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(payload)
        os.chmod(staging, FILE_MODE)
        os.replace(staging, path)
    except BaseException:
        Path(staging).unlink(missing_ok=True)
        raise
    return path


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
