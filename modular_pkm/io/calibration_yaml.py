"""Calibration files: YAML data of corrected joint origins, and the xacro argument made of them.

A generated ``robot.urdf.xacro`` replaces the nominal ``<origin>`` of every joint a
calibration lists, given as numbers on its command line (not as the file: see below)::

    xacro robot.urdf.xacro "$(modular-pkm check-calibration C.calibration.yaml --xacro-arg)"   # = C.urdf's origins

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

A calibration file is data, and may come from someone else; xacro is never given it.
xacro's file readers evaluate what they read (``xacro.load_yaml`` runs the text of a
``!radians`` / ``!degrees`` tag as a Python expression, an included file is xacro code), so
the generated xacro takes the numbers on the command line instead: :func:`read_calibration`
reads a file with the project's safe YAML loader and refuses anything but plain numbers,
:func:`xacro_argument` writes them as the one ``calibration:=...`` argument (what
``modular-pkm check-calibration FILE --xacro-arg`` prints)::

    xacro robot.urdf.xacro "$(modular-pkm check-calibration C.calibration.yaml --xacro-arg)"
"""
from __future__ import annotations

import datetime
import math
import re
from pathlib import Path
from typing import Any

from modular_pkm.io.safe_yaml import dump_yaml, load_yaml_text
from modular_pkm.io.sidecar import GENERATED_MARK
from modular_pkm.support.errors import ConfigError
from modular_pkm.support.paths import StrPath

#: ``{joint: (xyz, rpy)}``: URDF joint origins as their attribute values (m, rad)
Origins = dict[str, tuple[list[float], list[float]]]

SUFFIX = ".calibration.yaml"
#: A robot or joint name in a calibration file (the names modular-pkm generates: a letter,
#: then letters, digits and ``_``); nothing else can reach the xacro argument.
NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,199}")
#: The keys a calibration file may hold (``robot`` and ``joint_origins`` are required).
KEYS = {"robot", "units", "source", "date", "joint_origins"}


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
            "# Apply: xacro robot.urdf.xacro \"$(modular-pkm check-calibration THIS_FILE --xacro-arg)\"\n"
            "# (xacro is not given this file: it would evaluate its tags). Joints not listed keep\n"
            "# their nominal origin.\n")
    return head + dump_yaml(data, sort_keys=False, default_flow_style=None, width=120)


def check_calibration(data: Any, label: object) -> tuple[str, Origins]:
    """``(robot, {joint: (xyz, rpy)})`` of calibration-file ``data`` (parsed YAML) if it is
    plain data of the format above, else a :class:`~modular_pkm.support.errors.ConfigError`
    naming ``label`` and the first problem: keys other than :data:`KEYS`, a robot or joint
    name that is not a :data:`NAME`, an origin that is not ``{xyz: [3 numbers], rpy: [3
    numbers]}`` of finite ints or floats (no strings, ``.nan``, ``.inf`` or booleans), units
    other than m and rad, ``source``/``date`` that are not plain strings and numbers.

    >>> check_calibration({"robot": "r", "joint_origins": {"j": {"xyz": [0, 0, 1], "rpy": [0.0, 0, 0]}}}, "C")
    ('r', {'j': ([0.0, 0.0, 1.0], [0.0, 0.0, 0.0])})
    >>> check_calibration({"robot": "r", "joint_origins": {"j": {"xyz": [0, 0, .1], "rpy": [float("nan"), 0, 0]}}}, "C")
    Traceback (most recent call last):
    modular_pkm.support.errors.ConfigError: C: joint_origins: j: rpy: nan is not a finite number
    """
    if not isinstance(data, dict):
        raise ConfigError.at(label, "not a calibration file (a mapping with robot and joint_origins)")
    extra = sorted(map(str, set(data) - KEYS))
    if extra:
        raise ConfigError.at(label, f"unknown key {extra[0]!r} (a calibration file holds {', '.join(sorted(KEYS))})")
    for key in ("robot", "joint_origins"):
        if key not in data:
            raise ConfigError.at(label, f"no {key!r}: not a calibration file written by modular-pkm calibrate")
    robot = data["robot"]
    if not isinstance(robot, str) or not NAME.fullmatch(robot):
        raise ConfigError.at(label, f"robot: {robot!r} is not a robot name")
    units = data.get("units", {"xyz": "m", "rpy": "rad"})
    if not (isinstance(units, dict) and set(units) == {"xyz", "rpy"} and units["xyz"] == "m"
            and isinstance(units["rpy"], str) and units["rpy"].split(" ")[0] == "rad"):
        raise ConfigError.at(label, "units: must be {xyz: m, rpy: rad} (SI units)")
    source = data.get("source", {})
    if not isinstance(source, dict) or not all(isinstance(k, str) and _plain(v) for k, v in source.items()):
        raise ConfigError.at(label, "source: must map names to plain strings or numbers")
    if not isinstance(data.get("date", ""), str):
        raise ConfigError.at(label, "date: must be a string")
    origins_data = data["joint_origins"]
    if not isinstance(origins_data, dict):
        raise ConfigError.at(label, "joint_origins: must map joint names to {xyz: [..], rpy: [..]}")
    origins: Origins = {}
    for joint, origin in origins_data.items():
        if not isinstance(joint, str) or not NAME.fullmatch(joint):
            raise ConfigError.at(label, f"joint_origins: {joint!r} is not a joint name")
        if not isinstance(origin, dict) or set(origin) != {"xyz", "rpy"}:
            raise ConfigError.at(label, f"joint_origins: {joint}: must be {{xyz: [x, y, z], rpy: [roll, pitch, yaw]}}")
        values = []
        for attr in ("xyz", "rpy"):
            v = origin[attr]
            if not isinstance(v, list) or len(v) != 3:
                raise ConfigError.at(label, f"joint_origins: {joint}: {attr}: must be a list of 3 numbers")
            for x in v:
                if isinstance(x, bool) or not isinstance(x, (int, float)):
                    raise ConfigError.at(label, f"joint_origins: {joint}: {attr}: {x!r} is not a number")
                if not math.isfinite(x):
                    raise ConfigError.at(label, f"joint_origins: {joint}: {attr}: {x!r} is not a finite number")
            values.append([float(x) + 0.0 for x in v])
        origins[joint] = (values[0], values[1])
    return robot, origins


def _plain(v: Any) -> bool:
    return isinstance(v, str) or (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v))


def read_calibration(path: StrPath) -> tuple[str, Origins]:
    """:func:`check_calibration` of the calibration file ``path``, read with the project's one
    YAML loader (:mod:`modular_pkm.io.safe_yaml`: no tags, bounded aliases, no duplicate keys,
    a regular file of at most 1 MB); every problem is one :class:`ConfigError` line."""
    from modular_pkm.io.inputs import read_text
    from modular_pkm.io.safe_yaml import MAX_BYTES

    return check_calibration(load_yaml_text(read_text(path, ConfigError, limit=MAX_BYTES), path, ConfigError), path)


def xacro_argument(robot: str, origins: Origins) -> str:
    """The xacro argument ``calibration:=robot=NAME JOINT=x,y,z,roll,pitch,yaw ...`` that gives a
    generated ``robot.urdf.xacro`` the joint origins ``origins`` (m, rad; ``repr`` of each float:
    full precision, so the expanded URDF has exactly these numbers).

    >>> xacro_argument("r", {"j": ([0.0, 0.0, 0.1], [0.0, 1.5, -2e-05])})
    'calibration:=robot=r j=0.0,0.0,0.1,0.0,1.5,-2e-05'
    """
    items = [f"robot={robot}"] + [f"{j}=" + ",".join(repr(float(x) + 0.0) for x in (*xyz, *rpy))
                                   for j, (xyz, rpy) in origins.items()]
    return "calibration:=" + " ".join(items)
