"""modular-pkm: modular reconfigurable three-legged parallel robots.

The workflow, one name per step (``import modular_pkm as mp``)::

    paths  = mp.generate("paper_rrrs", "out")            # configuration -> URDF + sidecar folder
    robot  = mp.load_robot(paths["urdf"])                # a Robot: Pinocchio model + kinematic model
    sim    = mp.simulate(robot, 50, seed=0)              # readings of an "actual" robot (Table I errors)
    mp.write_readings("readings.csv", robot, sim.readings)
    result = mp.calibrate(robot, mp.read_readings("readings.csv", robot))
    mp.validate(result.model, sim.readings)              # passive joints predicted vs read
    mp.write_robot(result.robot, "calibrated.urdf")
    mp.view(robot, poses=sim.readings, compare=result.robot, html="view.html")
    mp.Viewer(robot).play(sim.readings, dt=0.5).write_html("poses.html")   # as Pinocchio's visualizers

The layers below (one folder each, imports only go down): ``support`` < ``io`` <
``description`` < ``model`` < ``kinematics`` < ``experiment`` < ``calibration`` <
``design`` / ``export`` < ``viz`` < ``cli``. Units are SI (m, rad).

The names are imported on first use (PEP 562 module ``__getattr__``), so
``import modular_pkm`` and ``modular-pkm --help`` do not load Pinocchio.

>>> sim = mp.simulate(paper_robot, 50, seed=1)
>>> result = mp.calibrate(paper_robot, sim.readings)
>>> result.converged, result.rank_gauged
(True, 41)
>>> bool(mp.validate(result.model, sim.readings).rms < 1e-9)    # exact readings: predicted exactly
True
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional

from modular_pkm.support.errors import UserError
from modular_pkm.support.version import __version__

#: public name -> (module that defines it, its name there), imported when the name is first used
_LAZY = {
    "Robot": ("modular_pkm.model.robot", "Robot"),
    "KinematicModel": ("modular_pkm.model.kinematic_model", "KinematicModel"),
    "WorkingMode": ("modular_pkm.model.working_mode", "WorkingMode"),
    "load_robot": ("modular_pkm.kinematics.modes", "load_robot"),
    "write_robot": ("modular_pkm.model.robot", "write_robot"),
    "read_readings": ("modular_pkm.io.measurements", "read_readings"),
    "write_readings": ("modular_pkm.io.measurements", "write_readings"),
    "simulate": ("modular_pkm.experiment.simulation", "simulate"),
    "Simulation": ("modular_pkm.experiment.simulation", "Simulation"),
    "validate": ("modular_pkm.experiment.validation", "validate"),
    "Validation": ("modular_pkm.experiment.validation", "Validation"),
    "calibrate": ("modular_pkm.calibration.procedure", "calibrate"),
    "CalibrationResult": ("modular_pkm.calibration.result", "CalibrationResult"),
    "calibrate_tool": ("modular_pkm.calibration.tool", "calibrate_tool"),
    "ToolCalibration": ("modular_pkm.calibration.tool", "ToolCalibration"),
    "view": ("modular_pkm.viz.scene", "show"),
    "Viewer": ("modular_pkm.viz.viewer", "Viewer"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        value = getattr(importlib.import_module(module), attribute)
        globals()[name] = value          # later look-ups skip __getattr__
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:   # what a type checker and an editor see: the real objects and their signatures
    from modular_pkm.calibration.procedure import calibrate
    from modular_pkm.calibration.result import CalibrationResult
    from modular_pkm.calibration.tool import ToolCalibration, calibrate_tool
    from modular_pkm.experiment.simulation import Simulation, simulate
    from modular_pkm.experiment.validation import Validation, validate
    from modular_pkm.io.measurements import read_readings, write_readings
    from modular_pkm.kinematics.modes import load_robot
    from modular_pkm.model.kinematic_model import KinematicModel
    from modular_pkm.model.robot import Robot, write_robot
    from modular_pkm.model.working_mode import WorkingMode
    from modular_pkm.viz.scene import show as view
    from modular_pkm.viz.viewer import Viewer


def generate(config: str | os.PathLike[str], out_dir: str | os.PathLike[str], *, force: bool = False,
             ros_package: Optional[str] = None) -> dict[str, Path]:
    """Write a self-contained robot description folder ``out_dir`` from a configuration.

    ``config``: a configuration YAML, or the name of a shipped example (``"paper_rrrs"``;
    ``modular-pkm configs`` lists them). The folder gets ``robot.urdf``, its sidecar
    ``robot.yaml`` (legs, loops and the working mode, searched once here) and
    ``robot.urdf.xacro`` with the macros it uses; with ``ros_package`` it is a ROS 2
    description package of that name instead. All files are written or none; a file
    modular-pkm did not write is not replaced unless ``force``. Returns the paths
    (``urdf``, ``sidecar``, ``xacro``, ``macros``; ``package`` for a ROS package):
    :func:`modular_pkm.design.generate.generate`.
    """
    from modular_pkm.description.modules import resolve_config
    from modular_pkm.design.generate import generate as generate_folder

    return generate_folder(resolve_config(config), out_dir, force=force, ros_package=ros_package)


__all__ = ["generate", "load_robot", "read_readings", "write_readings", "simulate", "calibrate", "validate",
           "write_robot", "view", "Viewer", "Robot", "KinematicModel", "WorkingMode", "CalibrationResult", "Simulation",
           "calibrate_tool", "ToolCalibration",
           "Validation", "UserError", "__version__"]
