"""vgtcore: the mechanics of variable-geometry trusses (Avilés et al., FEAD 34, 2000).

Model files, geometry, linear statics (eq 1), the active-link correction (eqs 2-30),
kinematics (eqs 31-37) and the position problems (eqs 38-79). No knowledge of placement.
"""

from .errors import (ConvergenceError, KinematicsError, ModelError, SingularStructureError,
                     VGTError)
from .model import (LoadCase, Model, PrecisionPoint, load_model, model_from_arrays,
                    model_from_dict, model_to_dict)
from .statics import Statics
from .correction import CorrectionResult, correct
from .influence import Influence, QuadraticForm

__all__ = [
    "VGTError", "ModelError", "SingularStructureError", "ConvergenceError", "KinematicsError",
    "Model", "LoadCase", "PrecisionPoint", "load_model", "model_from_arrays", "model_from_dict", "model_to_dict",
    "Statics", "correct", "CorrectionResult", "Influence", "QuadraticForm",
]
