"""Calibration the ROS way: a YAML file of corrected joint origins that the xacro reads.

As UR's description reads ``default_kinematics.yaml``, a generated
``robot.urdf.xacro`` takes ``calibration:=FILE`` and replaces the nominal
``<origin>`` of every joint FILE lists::

    xacro robot.urdf.xacro calibration:=C.calibration.yaml   # = the joint origins of C.urdf

``modular-pkm calibrate -o C.urdf`` writes ``C.calibration.yaml`` beside
``C.urdf``. Its format (SI units, URDF conventions)::

    robot: paper_rrrs
    units: {xyz: m, rpy: rad}
    source: {nominal: robot.urdf, calibrated: C.urdf, measurements: m.csv, poses: 50}
    date: '2025-01-01T12:00:00Z'
    joint_origins:
      leg1_q1: {xyz: [0.09, 0.0, 0.0], rpy: [0.0, 1.5707963267948966, 0.0]}

``xyz`` is the joint origin's translation (m) and ``rpy`` its roll, pitch, yaw
(rad, R = Rz(yaw) Ry(pitch) Rx(roll)), relative to the parent link: exactly the
URDF ``<origin>`` attributes, written with full float precision.
"""
from __future__ import annotations

import datetime
from pathlib import Path
from typing import Any

from modular_pkm.io.safe_yaml import dump_yaml
from modular_pkm.io.sidecar import GENERATED_MARK
from modular_pkm.support.paths import StrPath

#: ``{joint: (xyz, rpy)}``: URDF joint origins as their attribute values (m, rad)
Origins = dict[str, tuple[list[float], list[float]]]

SUFFIX = ".calibration.yaml"


def calibration_path(urdf_path: StrPath) -> Path:
    """``C.urdf`` -> ``C.calibration.yaml`` (same folder).

    >>> calibration_path("out/C.urdf").name
    'C.calibration.yaml'
    """
    p = Path(urdf_path)
    return p.with_name(p.stem + SUFFIX)


def joint_origins(urdf: Any) -> Origins:
    """``{joint: (xyz, rpy)}`` of every top-level ``<joint>`` of a URDF (path or text);
    a missing ``<origin>`` or attribute is zero, as in URDF.

    >>> joint_origins('<robot name="r"><joint name="j" type="fixed"><origin xyz="1 2 3"/></joint></robot>')
    {'j': ([1.0, 2.0, 3.0], [0.0, 0.0, 0.0])}
    """
    from modular_pkm.io.urdf import parse_urdf

    _, robot = parse_urdf(urdf)
    out: Origins = {}
    for joint in robot.findall("joint"):
        origin = joint.find("origin")
        values = []
        for attr in ("xyz", "rpy"):
            text = origin.get(attr) if origin is not None else None
            values.append([float(v) for v in text.split()] if text else [0.0, 0.0, 0.0])
        out[joint.get("name")] = (values[0], values[1])
    return out


def changed_joint_origins(nominal_urdf: Any, calibrated_urdf: Any) -> Origins:
    """The joints of ``calibrated_urdf`` whose origin differs from ``nominal_urdf``'s, with
    their calibrated origin (every joint of the calibrated robot must exist in the nominal).

    >>> changed_joint_origins('<robot name="r"><joint name="a"/><joint name="b"/></robot>',
    ...                       '<robot name="r"><joint name="a"/><joint name="b"><origin rpy="0 0 1"/></joint></robot>')
    {'b': ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])}
    """
    nominal, calibrated = joint_origins(nominal_urdf), joint_origins(calibrated_urdf)
    return {j: o for j, o in calibrated.items() if nominal.get(j) != o}


def calibration_yaml(robot_name: str, origins: Origins, source: dict[str, Any], date: str | None = None) -> str:
    """The calibration file text for ``origins`` (``{joint: (xyz, rpy)}``, m and rad).

    ``source`` says what it was computed from (file names, number of poses), ``date``
    defaults to now (UTC, ISO 8601); ``""`` leaves it out (a file that must not change
    from one run to the next, like a generated package's nominal calibration).
    """
    if date is None:
        date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    data = {
        "robot": str(robot_name),
        "units": {"xyz": "m", "rpy": "rad (URDF roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll))"},
        "source": {k: (v if isinstance(v, (int, float)) else str(v)) for k, v in source.items()},
        **({"date": date} if date else {}),
        "joint_origins": {str(j): {"xyz": [float(v) + 0.0 for v in xyz], "rpy": [float(v) + 0.0 for v in rpy]}
                          for j, (xyz, rpy) in origins.items()},
    }
    head = (f"# {GENERATED_MARK}: corrected joint origins (URDF <origin> of each joint listed).\n"
            "# Apply: xacro robot.urdf.xacro calibration:=THIS_FILE  (a relative path is found beside\n"
            "# robot.urdf.xacro). Joints not listed keep their nominal origin.\n")
    return head + dump_yaml(data, sort_keys=False, default_flow_style=None, width=120)
