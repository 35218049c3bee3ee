"""The classical posture controller of Tikam (2018), one module per block of Figure 7.4.

numpy only (no PyBullet). See :mod:`hexapod_gym.control.posture_controller` for the composite
controller and the other modules for the blocks.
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
from hexapod_gym.control.posture_controller import ControllerDiagnostics, PostureController

__all__ = [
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
