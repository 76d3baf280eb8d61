"""The symbolic model: components (paths, laws, observer, plants) as CasADi graphs,
assembled per structure into the closed loop and its integrator.

Nothing here compiles or simulates; :mod:`wmrgen.codegen` turns the functions
of :func:`library_functions` into C.
"""

from ._closed_loop import CHUNK_LENGTHS, simulator_name
from ._component import (INDEFINITE, SQUARE, Candidate, Component, EstimationError, Law,
                         LawContext, Path, Plant, Reference, Sector, State, Term, Values)
from ._functions import BLOCKS, library_functions
from ._lyapunov import lyapunov
from ._normaliser import BOUND, SLOPE, membership_centre, memberships, normalise, normalised
from ._observer import GAIN, NDOB
from ._plant import (DISTURBANCE_MODEL, DISTURBANCE_SCALE, INITIAL_POSE, R, disturbance,
                     input_matrix, plant_rhs)
from ._reference import path_derivatives, reference, reference_from
from ._registry import LAW_GROUP, LAWS, PATH_GROUP, PATHS, PLANT_GROUP, PLANTS
from ._structure import COMPENSATE, LAW, PATH_KIND, PLANT_KIND, STRUCTURAL, Assembly, Structure
from ._time import CONTROL, CONTROL_MODES, DT, MAX_STEPS, T_END, n_steps
from ._tracking import posture_error, posture_error_along, wrap_angle

__all__ = ["Assembly", "BLOCKS", "BOUND", "CHUNK_LENGTHS", "COMPENSATE", "CONTROL",
           "CONTROL_MODES", "Candidate", "Component", "DISTURBANCE_MODEL",
           "DISTURBANCE_SCALE", "DT", "EstimationError", "GAIN", "INDEFINITE", "INITIAL_POSE", "LAW", "LAWS",
           "LAW_GROUP", "Law", "LawContext", "MAX_STEPS", "NDOB", "PATHS", "PATH_GROUP",
           "PATH_KIND", "PLANTS", "PLANT_GROUP", "PLANT_KIND", "Path", "Plant", "R", "Reference", "SLOPE", "SQUARE", "STRUCTURAL", "Sector", "State",
           "Structure", "T_END", "Term", "Values", "disturbance", "input_matrix",
           "library_functions", "lyapunov", "membership_centre", "memberships", "n_steps",
           "normalise", "normalised", "path_derivatives", "plant_rhs", "posture_error",
           "posture_error_along", "reference", "reference_from", "simulator_name", "wrap_angle"]
