"""Where wmrgen keeps its builds and finds its bundled scenarios.

Inside a checkout (an editable install) builds go to the checkout's
``generated/``; an installed package keeps them in the user's cache directory
(platformdirs: ``$XDG_CACHE_HOME/wmrgen`` or ``~/.cache/wmrgen`` on Linux),
never inside site-packages.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

import platformdirs

_CHECKOUT = Path(__file__).resolve().parents[1]


def in_checkout() -> bool:
    """True when this package is the ``wmrgen/`` folder of a source checkout."""
    return (_CHECKOUT / "pyproject.toml").is_file() and (_CHECKOUT / "generated" / "README.md").is_file()


def default_build_root() -> Path:
    """``generated/`` of the checkout, or the user cache directory of an installed package."""
    if in_checkout():
        return _CHECKOUT / "generated"
    return Path(platformdirs.user_cache_dir("wmrgen", appauthor=False))


def bundled_scenarios() -> Path:
    """The folder of the paper's scenario files shipped with the package."""
    return Path(str(files("wmrgen") / "paper" / "scenarios"))
