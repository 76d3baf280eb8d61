"""The ``wmrgen`` command (``python -m wmrgen``)."""

from ._main import main, parser

__all__ = ["main", "parser"]
