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

#: Characters of a legend line: a run's description is wrapped onto lines of this
#: length, whole (a figure's legend is one entry per run, below the plots).
LEGEND_LINE = 80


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
    """Law, control mode and the whole description, wrapped onto lines of LEGEND_LINE
    characters, e.g. ``bflbc+ndob, continuous: Section 4.2, proposed controller ...``;
    the folder's name for a run without scenario.json."""
    if run.document is None:
        return plain_text(run.directory.name)
    what = ", ".join(part for part in (run.law, run.mode) if part) or run.name
    if run.description:
        what += ": " + " ".join(run.description.split())
    return "\n".join(textwrap.wrap(plain_text(what), LEGEND_LINE))


def legend_lines(entries) -> int:
    """Lines the legend entries take (a wrapped entry takes several)."""
    return sum(entry.count("\n") + 1 for entry in entries)


def legends(runs: list[RunFolder]) -> list[str]:
    """One legend entry per run, distinct: entries that coincide get the folder's path."""
    entries = [legend(run) for run in runs]
    return [f"{entry} [{plain_text(str(run.directory))}]" if entries.count(entry) > 1 else entry
            for entry, run in zip(entries, runs)]
