"""The ``wmrgen`` command (``python -m wmrgen``)."""

from ._commands import main, parser

__all__ = ["main", "parser"]
