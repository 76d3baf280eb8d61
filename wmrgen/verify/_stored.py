"""Exact results kept between processes, like builds: a sympy computation is stored
under the build root by a digest of its input expressions, its name, the sympy
version and the source of this package, and a later verify of the same graphs
reads it instead of simplifying again (the paper's scenarios take about 30 s of
sympy cold).

The input is the expression the computation starts from (the V_dot residual, the
error rates), never the law's name: a changed law, path or plug-in gives another
expression and so another key. A result is written whole (one rename) as sympy's
``srepr``; one that cannot be read back is computed again and replaced, and a
store that cannot be written is computed each time. The store is trusted as the
build cache is (its libraries are loaded into the process).
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path
from typing import Callable

import mpmath
import sympy as sp

from .._io import atomic_write
from .._locations import default_build_root

#: The folder of the build root that holds the results.
FOLDER = "proofs"


def store_root() -> Path:
    """Where results are kept: ``proofs/`` of the default build root."""
    return default_build_root() / FOLDER


@lru_cache(maxsize=1)
def _code_digest() -> str:
    """A digest of every module of this package and of the versions it computes with."""
    digest = hashlib.sha256(f"sympy {sp.__version__} mpmath {mpmath.__version__}".encode())
    for path in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(b"\0" + path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


@lru_cache(maxsize=1)
def _namespace() -> dict:
    """The names ``srepr`` writes (sympy's classes, ``Dummy`` among them)."""
    return dict(vars(sp))


def stored(name: str, compute: Callable, *inputs):
    """``compute(*inputs)``, read from the store when these inputs were computed before.

    ``inputs`` and the result are sympy objects, numbers, strings, booleans, None and
    tuples, lists or dicts of them (what ``srepr`` writes and reads back exactly).
    """
    text = sp.srepr(inputs)
    key = hashlib.sha256(f"{name}\0{_code_digest()}\0{text}".encode()).hexdigest()[:32]
    path = store_root() / f"{name}-{key}.srepr"
    try:
        return eval(path.read_text(), _namespace())  # noqa: S307 -- written by stored()
    except Exception:  # noqa: BLE001 -- not stored yet, or damaged: computed below
        pass
    value = compute(*inputs)
    try:
        atomic_write(path, sp.srepr(value))
    except OSError:
        pass  # a read-only or full store: the result is still right, only not kept
    return value
