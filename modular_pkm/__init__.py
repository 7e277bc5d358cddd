"""modular-pkm: modular reconfigurable three-legged parallel robots.

Pipeline, one module per step: configuration (YAML) -> ``assembly`` -> xacro ->
URDF + sidecar -> ``robot`` (Pinocchio model + loop closures, and ``model``: the
plain kinematic model with the working mode) -> ``poe``
(local product of exponentials) -> ``kinematics`` -> ``calibration`` ->
``urdf_io`` write-back; ``viz`` and ``cli`` sit on top.

The names below are imported on first use (PEP 562 module ``__getattr__``), so
``import modular_pkm`` and ``modular-pkm --help`` do not load Pinocchio.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from modular_pkm.support.errors import UserError

#: public name -> module that defines it (imported when the name is first used)
_LAZY = {"Robot": "modular_pkm.model.robot", "load_robot": "modular_pkm.kinematics"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value          # later look-ups skip __getattr__
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:
    from modular_pkm.calibration import CalibrationResult
    from modular_pkm.model.kinematic_model import ModelLike


def calibrate(robot: ModelLike, measurements, **options) -> CalibrationResult:
    """Self-calibrate ``robot`` from joint readings; see :func:`modular_pkm.calibration.calibrate`."""
    from modular_pkm.calibration import calibrate as _calibrate

    return _calibrate(robot, measurements, **options)


__all__ = ["UserError", "Robot", "load_robot", "calibrate"]
from modular_pkm.support.version import __version__  # noqa: E402,F401
