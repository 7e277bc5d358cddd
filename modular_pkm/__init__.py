"""modular-pkm: modular reconfigurable three-legged parallel robots.

Pipeline, one module per step: configuration (YAML) -> ``assembly`` -> xacro ->
URDF + sidecar -> ``robot`` (Pinocchio model + loop closures, and ``model``: the
plain kinematic model with the working mode) -> ``poe``
(local product of exponentials) -> ``kinematics`` -> ``calibration`` ->
``urdf_io`` write-back; ``viz`` and ``cli`` sit on top.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from .errors import UserError
from .robot import Robot, load_robot

if TYPE_CHECKING:
    from .calibration import CalibrationResult
    from .model import ModelLike


def calibrate(robot: ModelLike, measurements, **options) -> CalibrationResult:
    """Self-calibrate ``robot`` from joint readings; see :func:`modular_pkm.calibration.calibrate`."""
    from .calibration import calibrate as _calibrate

    return _calibrate(robot, measurements, **options)


__all__ = ["UserError", "Robot", "load_robot", "calibrate"]
__version__ = "0.1.0"
