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

# -- what the commands write directly under their --out folder (default ``out/``) --------
FIGURES = "figures"                    # report: the paper's figures
REPORT_MD, REPORT_JSON = "report.md", "report.json"   # report
VERIFY_JSON = "verify.json"            # verify
REAL_PLANTS_JSON = "real_plants.json"  # real-plants
SAMPLE_TIMES_JSON = "sample_times.json"  # sample-times
TUNING_JSON = "tuning.json"            # tuning-study
COMPARE = "compare"                    # compare's default folder
BENCH_JSON = "bench.json"              # make bench
#: Every one of them: a run's folder (``out/<name>``) may not take one's place.
OUT_NAMES = (FIGURES, REPORT_MD, REPORT_JSON, VERIFY_JSON, REAL_PLANTS_JSON,
             SAMPLE_TIMES_JSON, TUNING_JSON, COMPARE, BENCH_JSON)
#: A sweep's folder is ``out/<name>`` followed by this, a tuning's by TUNE_SUFFIX.
SWEEP_SUFFIX = "-sweep"
TUNE_SUFFIX = "-tune"
#: Every suffix of a command's folder: a run's name may not end in one.
FOLDER_SUFFIXES = (SWEEP_SUFFIX, TUNE_SUFFIX)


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
