"""SemiQuad: virtual holonomic constraints and transverse linearization for planar walkers.

The computation library of SemiQuad Studio; it never imports the studio or viser.
"""

from semiquad.errors import CodegenError, ModelError, ParameterError, SemiQuadError
from semiquad.floating import FloatingModel
from semiquad.params import DEFAULT_ROBOT, RobotParams, load_params
from semiquad.robot import Robot

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_ROBOT",
    "CodegenError",
    "FloatingModel",
    "ModelError",
    "ParameterError",
    "Robot",
    "RobotParams",
    "SemiQuadError",
    "load_params",
]
