"""vgtcore: the mechanics of variable-geometry trusses (Avilés et al., FEAD 34, 2000).

Model files, geometry, linear statics (eq 1), the active-link correction (eqs 2-30), the
sign-off checks of a corrected truss (reactions, rod forces, utilization), kinematics
(eqs 31-37) and the position problems (eqs 38-79). No knowledge of placement.
The example models that the tests and benchmarks share are built by :mod:`vgtexamples.models`
(imported on its own: ``from vgtexamples.models import warren``).
"""

from .correction.direct import CorrectionResult, correct
from .correction.influence import Influence, QuadraticForm
from .errors import (
                     ConvergenceError,
                     KinematicsError,
                     ModelError,
                     NothingToCorrect,
                     SingularStructureError,
                     VGTError,
)
from .kinematics import mobility, solve_kinematics
from .member_checks import MemberChecks, member_checks
from .model import (
                     LoadCase,
                     Model,
                     ModelBuilder,
                     PrecisionPoint,
                     load_model,
                     model_from_arrays,
                     model_from_dict,
                     model_schema,
                     model_to_dict,
                     parse_combination,
                     write_model,
)
from .position import solve_direct, solve_direct_sequence, solve_inverse, solve_inverse_sequence
from .reduced import ReducedPair, place_full_model
from .statics import Statics

__all__ = [
    "VGTError", "ModelError", "SingularStructureError", "ConvergenceError", "KinematicsError",
    "NothingToCorrect",
    "Model", "LoadCase", "PrecisionPoint", "load_model", "model_from_arrays", "model_from_dict",
    "model_to_dict", "ModelBuilder", "write_model", "model_schema", "parse_combination",
    "Statics", "correct", "CorrectionResult", "Influence", "QuadraticForm",
    "member_checks", "MemberChecks",
    "mobility", "solve_kinematics", "solve_direct", "solve_direct_sequence", "solve_inverse",
    "solve_inverse_sequence", "ReducedPair", "place_full_model",
]
