"""A plug-in package as a test installs it: a module and a dist-info with entry points,
in a folder put on PYTHONPATH (no pip, no network)."""

from __future__ import annotations

import os
from pathlib import Path


def plugin_site(root: Path, module: str, source: str, entry_points: str) -> dict:
    """Write ``module``.py holding ``source`` and its dist-info (``entry_points`` is the
    text of entry_points.txt) under ``root / "site"`` (beside any package written there
    before); return an environment that finds it."""
    site = root / "site"
    site.mkdir(parents=True, exist_ok=True)
    (site / f"{module}.py").write_text(source)
    info = site / f"{module}-0.1.dist-info"
    info.mkdir()
    name = module.replace("_", "-")
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(entry_points)
    return dict(os.environ, PYTHONPATH=str(site))
