"""A saved run as the figures show it: its title and its legend entry.

The folders ``wmrgen sim`` writes are read by :func:`wmrgen.sim.read_run` (numpy
and json, no CasADi) into a :class:`~wmrgen.sim.RunFolder`; this module only
says how a run is named in a figure. A run written before scenario.json
existed is still drawn: its name is its folder's name and its columns are
labelled with their names where no declaration says more.
"""

from __future__ import annotations

import textwrap

from ..sim._run_folder import RunFolder
from ._style import plain_text

#: Characters of a run's description kept in a legend entry.
LEGEND_DESCRIPTION = 60


def run_title(name: str, description: str = "", with_name: bool = False) -> str:
    """A figure title (shown as written: no mathtext): the description, or the name
    where there is none; ``name: description`` when ``with_name``."""
    if not description:
        return plain_text(name)
    return plain_text(f"{name}: {description}" if with_name else description)


def figure_title(run: RunFolder, with_name: bool = False) -> str:
    """The run's description (its name where there is none), for figure titles;
    ``name: description`` when ``with_name``."""
    return run_title(run.name, run.description, with_name)


def legend(run: RunFolder) -> str:
    """Law, control mode and description (shortened), e.g. ``bflbc+ndob, continuous:
    Section 4.2 ...``; the folder's name for a run without scenario.json."""
    if run.document is None:
        return plain_text(run.directory.name)
    what = ", ".join(part for part in (run.law, run.mode) if part) or run.name
    if run.description:
        what += ": " + textwrap.shorten(run.description, LEGEND_DESCRIPTION, placeholder=" ...")
    return plain_text(what)


def legends(runs: list[RunFolder]) -> list[str]:
    """One legend entry per run, distinct: entries that coincide get the folder's path."""
    entries = [legend(run) for run in runs]
    return [f"{entry} [{plain_text(str(run.directory))}]" if entries.count(entry) > 1 else entry
            for entry, run in zip(entries, runs)]
