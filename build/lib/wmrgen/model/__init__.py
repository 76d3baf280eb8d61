"""The symbolic model: components (paths, laws, observer) as CasADi graphs,
assembled per structure into the closed loop and its integrator.

Nothing here compiles or simulates; :mod:`wmrgen.codegen` turns the functions
of :func:`library_functions` into C.
"""

from . import normaliser, observer, plant, reference, tracking
from ._closed_loop import CHUNK_LENGTHS, simulator_name
from ._component import (INDEFINITE, SQUARE, Candidate, Component, Law, LawContext, Path,
                         Reference, Sector, Term, Values)
from ._functions import BLOCKS, library_functions
from ._registry import LAW_GROUP, LAWS, PATH_GROUP, PATHS, ComponentError
from ._structure import COMPENSATE, LAW, PATH_KIND, STRUCTURAL, Assembly, Structure
from ._time import CONTROL, CONTROL_MODES, DT, MAX_STEPS, T_END, n_steps

__all__ = ["Assembly", "BLOCKS", "CHUNK_LENGTHS", "COMPENSATE", "CONTROL", "CONTROL_MODES",
           "Candidate", "Component", "ComponentError", "DT", "INDEFINITE", "LAW", "LAWS",
           "LAW_GROUP", "Law", "LawContext", "MAX_STEPS", "PATHS", "PATH_GROUP", "PATH_KIND",
           "Path", "Reference", "SQUARE", "STRUCTURAL", "Sector", "Structure", "T_END", "Term",
           "Values", "library_functions", "n_steps", "normaliser", "observer", "plant",
           "reference", "simulator_name", "tracking"]
