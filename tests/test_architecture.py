"""docs/ARCHITECTURE.md stays true: imports flow one way through the layers, and
every file and module the page names exists."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "wmrgen"
#: The layers in the order they build on each other; a layer imports only earlier ones.
LAYERS = ("spec", "model", "scenario", "codegen", "sim", "tuning", "verify", "plots", "paper",
          "cli")
#: Modules every layer may import (they import no layer themselves but spec).
LEAVES = ("errors", "_arguments", "_children", "_io", "_locations", "_metrics")
#: What the CasADi-free layers may take from the layers before them.
NARROW = {"plots": {"sim": ("_run_folder",)}, "paper": {"sim": ("_run_folder",)}}
#: The one way up: a result of sim draws itself (``SimulationResult.plot``, a sweep's
#: sweep.png) by calling plots, imported inside the function when it is called.
DEFERRED = {"sim": {"plots"}, "tuning": {"plots"}}


def _imports(path: Path, deferred: bool = True) -> list[tuple[str, str]]:
    """(top-level part of wmrgen, the module below it or '') of each import in ``path``:
    all of them, or only those at module level (``deferred=False``)."""
    module = path.relative_to(ROOT).with_suffix("").parts
    tree = ast.parse(path.read_text())
    inside = {id(inner) for f in ast.walk(tree)
              if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
              for inner in ast.walk(f) if inner is not f}
    nodes = [n for n in ast.walk(tree) if deferred or id(n) not in inside]
    found = []
    for node in nodes:
        if isinstance(node, ast.ImportFrom) and node.level:
            base = list(module[:len(module) - node.level])
            target = base + (node.module.split(".") if node.module else [])
            names = [a.name for a in node.names]
            for name in names if not node.module and len(target) == 1 else [None]:
                parts = target + ([name] if name else [])
                if len(parts) > 1:
                    found.append((parts[1], parts[2] if len(parts) > 2 else ""))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "wmrgen" and len(parts) > 1:
                    found.append((parts[1], parts[2] if len(parts) > 2 else ""))
    return found


@pytest.mark.parametrize("layer", LAYERS)
def test_a_layer_imports_only_the_layers_before_it(layer):
    allowed = set(LAYERS[:LAYERS.index(layer) + 1]) | set(LEAVES)
    for path in sorted((PACKAGE / layer).rglob("*.py")):
        module_level = set(_imports(path, deferred=False))
        for top, below in _imports(path):
            up = top in DEFERRED.get(layer, ()) and (top, below) not in module_level
            assert top in allowed or up, f"{path.relative_to(ROOT)} imports wmrgen.{top}"
            narrow = NARROW.get(layer, {}).get(top)
            if narrow and below:
                assert below in narrow, f"{path.relative_to(ROOT)} imports wmrgen.{top}.{below}"


@pytest.mark.parametrize("leaf", LEAVES)
def test_the_leaves_import_no_layer_but_spec(leaf):
    for top, _ in _imports(PACKAGE / f"{leaf}.py"):
        assert top in {*LEAVES, "spec"}, f"wmrgen/{leaf}.py imports wmrgen.{top}"


def test_every_path_the_page_names_exists():
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    named = set(re.findall(r"`((?:wmrgen/)?[a-z_]+/[A-Za-z_./*]+)`", text))
    assert named, "the page names no paths: the pattern is broken"
    for name in named:
        path = name if name.startswith("wmrgen/") else f"wmrgen/{name}"
        matches = list(ROOT.glob(path.rstrip("/"))) or list(ROOT.glob(name.rstrip("/")))
        assert matches, f"docs/ARCHITECTURE.md names {name}, which does not exist"
