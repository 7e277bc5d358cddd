"""modular-pkm: modular reconfigurable three-legged parallel robots.

Pipeline, one module per step: configuration (YAML) -> ``assembly`` -> xacro ->
URDF + sidecar -> ``robot`` (Pinocchio model + loop closures) -> ``poe``
(local product of exponentials) -> ``kinematics`` -> ``calibration`` ->
``urdf_io`` write-back; ``viz`` and ``cli`` sit on top.
"""
from .errors import UserError
from .robot import Robot, load_robot


def calibrate(robot, measurements, **options):
    """Self-calibrate ``robot`` from joint readings; see :func:`modular_pkm.calibration.calibrate`."""
    from .calibration import calibrate as _calibrate

    return _calibrate(robot, measurements, **options)


__all__ = ["UserError", "Robot", "load_robot", "calibrate"]
__version__ = "0.1.0"
