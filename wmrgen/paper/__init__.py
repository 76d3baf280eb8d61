"""The paper: its scenarios (package data), figures 2-11, the claims report and
the README gallery. Numpy and matplotlib only; no CasADi."""

from ._figures import CIRCLE, CONVENTIONAL, STRAIGHT, paper_figures
from ._gallery import GALLERY, update_readme, write_gallery
from ._markdown import claims_table
from ._report import build_report, write_reproduction
from ._runs import load_runs, load_verify

__all__ = ["CIRCLE", "CONVENTIONAL", "GALLERY", "STRAIGHT", "build_report", "claims_table",
           "load_runs", "load_verify", "paper_figures", "update_readme", "write_gallery",
           "write_reproduction"]
