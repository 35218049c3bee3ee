"""The classical posture controller of Tikam (2018), one module per block of Figure 7.4.

No engine imports. :mod:`hexapod_gym.control.posture_controller` is the composite controller
(the compiled kernels of :mod:`hexapod_gym.core` over N robots; ``PostureController`` is it at
N = 1); the other modules state the blocks in numpy.
"""

from hexapod_gym.control.gait import GaitCommand, GaitOutput, TripodGait
from hexapod_gym.control.params import (
    PostureParams,
    Setpoints,
    params_for,
    replace_nested,
    standing_params,
    walking_params,
)
from hexapod_gym.control.posture_controller import (
    BatchPostureController,
    ControllerDiagnostics,
    PostureController,
)

__all__ = [
    "BatchPostureController",
    "ControllerDiagnostics",
    "GaitCommand",
    "GaitOutput",
    "PostureController",
    "PostureParams",
    "Setpoints",
    "TripodGait",
    "params_for",
    "replace_nested",
    "standing_params",
    "walking_params",
]
