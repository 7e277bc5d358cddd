"""Joint-reading files: one CSV row per pose, one column per leg joint (rad or m).

The header row names the joints (``robot.joint_names``: all legs' joints, leg by
leg, root to end, as in the URDF + sidecar); columns may come in any order on
reading. Values are written with full precision (``repr`` of each float).

A file written for a robot starts with a comment naming it::

    # robot: paper_rrrs sha256:3f1c0a9b27de (written by modular-pkm)
    leg1_q1,leg1_q2,...

(:func:`robot_fingerprint`: a hash of the joint names, types, active flags and
axes, leg by leg), so another robot's readings are refused rather than read as
this robot's: every design uses the same joint names. ``numpy.loadtxt(path,
delimiter=",", comments="#", skiprows=2)`` still reads the numbers. A file
without the line (written by hand) is accepted; so is a file with the older
fingerprint of joint names and types only (:func:`legacy_fingerprint`), with a
:class:`MeasurementWarning`: that fingerprint still matched, and refusing it
while accepting no line at all would only make users delete the line.

A file of planned poses (``plan-poses``) says so in a comment below the header::

    # robot: paper_rrrs sha256:3f1c0a9b27de (written by modular-pkm)
    leg1_q1,leg1_q2,...
    # planned: passive joints are the nominal model's predictions; measure them

(below the header, not above it: ``skiprows=2`` counts comment lines too). Its
passive columns are what the nominal model predicts, so calibrating it would
"succeed" with zero corrections: :func:`read_measurements` refuses it where
measurements are needed (``measured=True``: calibrate, validate); view shows it.

Readings averaged from a recording (``modular-pkm readings``) carry, after the joints, the
columns ``samples`` (how many samples each pose averaged) and ``std_<joint>`` (their standard
deviation per joint): all of them or none; :func:`read_scatter` reads them and every other reader
passes over them, so files without them read as before.
"""
from __future__ import annotations

import csv
import hashlib
import io
import math
import os
import re
import warnings
from pathlib import Path
from typing import Any, Iterator, Optional, Sequence

import numpy as np
import numpy.typing as npt

from modular_pkm.io.inputs import read_text
from modular_pkm.io.outputs import OutputSet, joined
from modular_pkm.support.errors import MeasurementError
from modular_pkm.support.memory import require_memory
from modular_pkm.support.paths import StrPath

#: A robot as this module reads it (a layer below the model: duck-typed): ``name``, ``legs``
#: (each with ``name``, ``joint_names``, ``active``, ``chain``, ``idx_q``), ``joint_names``, ``model``
#: (Pinocchio's, for the limits), ``urdf_path``.
RobotLike = Any

#: How far (rad for revolute, m for prismatic joints) a reading may lie outside the
#: joint's limits before it is refused: encoder noise and calibration offsets, not typos.
LIMIT_MARGIN = {"revolute": 0.1, "prismatic": 0.01}

#: bytes reading a CSV takes per byte of it: the file's bytes and its text while decoding, then the
#: readings (8 bytes for every ~20 characters of a number): a file beyond the machine is refused unread
READ_BYTES_PER_BYTE = 2.5

_ROBOT_LINE = re.compile(r"#\s*robot:\s*(?P<name>.*?)\s*sha256:(?P<hash>[0-9a-fA-F]+)"
                         r"(?:\s+\(written by modular-pkm\))?\s*$")
#: What the robot line of a file modular-pkm wrote ends with: the mark that lets a later
#: command replace the file without --force. A user who adds the robot line to their own
#: readings (as the old-fingerprint warning asks) writes it without the mark, so their
#: file is never replaced silently (:func:`modular_pkm.io.outputs.written_by_modular_pkm`).
WRITTEN_MARK = "(written by modular-pkm)"
#: The comment line (below the header) of a file of planned poses, not measurements.
PLANNED_LINE = "# planned: passive joints are the nominal model's predictions; measure them"
_PLANNED = re.compile(r"#\s*planned:")


class MeasurementWarning(UserWarning):
    """A CSV that is read, but whose identity could not be fully checked."""


#: Decimals the joint axes are rounded to in the fingerprint: far above float round-off,
#: far below any difference between two designs' axes.
AXIS_DECIMALS = 6


def assembled_axis(chain: Any, j: int) -> np.ndarray:
    """Unit axis of moving joint ``j`` in the frame of the link it is mounted on, through
    the fixed joints only: ``R(fixed_before[j]) a_j``, with ``a_j`` the URDF ``<axis>``
    (``w`` of a revolute, ``v`` of a prismatic joint's twist, eq. 3).

    That frame is the previous moving joint's child link (the base B for ``j = 0``),
    so this is the axis as the modules were assembled (the connectors' rotations are
    the fixed joints). Calibration rewrites only the moving joints' own ``<origin>``
    (:func:`modular_pkm.model.poe_urdf.chain_joint_origins`), so a calibrated or simulated-actual
    robot keeps it; two designs whose URDF ``<axis>`` are all local z (ours) differ here.
    Example: paper_rrrs leg 1 joint 1 (mount at 240 deg, Ry(90)): (0.5, 0.866, 0).

    >>> assembled_axis(paper_robot.kin.legs[0].chain, 0).round(6) + 0.0
    array([0.5     , 0.866025, 0.      ])
    """
    s = chain.twists[j]
    a = s[3:] if chain.revolute[j] else s[:3]
    return np.asarray(chain.fixed_before[j][:3, :3] @ a)


def _axis_text(a: npt.ArrayLike) -> str:
    """``x,y,z`` rounded to :data:`AXIS_DECIMALS` (``-0`` made ``0``)."""
    return ",".join(f"{round(float(v), AXIS_DECIMALS) + 0.0:.{AXIS_DECIMALS}f}" for v in np.asarray(a, dtype=float))


def _fingerprint(robot: RobotLike, with_axes: bool) -> str:
    """The hash of :func:`robot_fingerprint` (``with_axes``) or :func:`legacy_fingerprint`."""
    parts = []
    for leg in robot.legs:
        types = list(leg.chain.joint_types)
        letters = "".join("P" if t == "prismatic" else "R" for t in types) + "S"
        joints = []
        for k, (name, kind, active) in enumerate(zip(leg.joint_names, types, leg.active)):
            text = f"{name}={kind}{'*' if active else ''}"
            joints.append(text + f"@{_axis_text(assembled_axis(leg.chain, k))}" if with_axes else text)
        parts.append(f"{leg.name}:{letters}:{','.join(joints)}")
    return hashlib.sha256(";".join(parts).encode()).hexdigest()[:12]


def robot_fingerprint(robot: RobotLike) -> str:
    """12 hex digits of the SHA-256 of the robot's legs, joint names, types and axes.

    ``leg1:RRRS:leg1_q1=revolute*@0.500000,0.866025,0.000000,leg1_q2=...;leg2:...``
    (``*``: active; ``@``: :func:`assembled_axis`, rounded to :data:`AXIS_DECIMALS`).
    Two robots whose CSV columns mean the same thing have the same fingerprint (a
    calibrated copy of a robot keeps it); an RRRS and a PRRS robot, which share the
    joint names, do not, nor do paper_rrrs and rrrs_roll, which share the joint types too.

    >>> robot_fingerprint(paper_robot) == robot_fingerprint(paper_robot.kin), len(robot_fingerprint(paper_robot))
    (True, 12)
    """
    return _fingerprint(robot, with_axes=True)


def legacy_fingerprint(robot: RobotLike) -> str:
    """The fingerprint CSVs were written with before it covered the axes: joint names,
    types and active flags only (``leg1:RRRS:leg1_q1=revolute*,...``).

    >>> legacy_fingerprint(paper_robot) != robot_fingerprint(paper_robot)
    True
    """
    return _fingerprint(robot, with_axes=False)


def robot_line(robot: RobotLike, written: bool = False) -> str:
    """The first line of a CSV of ``robot``'s readings (no newline; blanks in the name made
    ``_``); ``written``: followed by :data:`WRITTEN_MARK`, as in the files we write.

    >>> robot_line(paper_robot) == "# robot: paper_rrrs sha256:" + robot_fingerprint(paper_robot)
    True
    """
    name = "_".join(str(robot.name).split()) or "robot"
    return f"# robot: {name} sha256:{robot_fingerprint(robot)}" + (f" {WRITTEN_MARK}" if written else "")


def _names(robot_or_names: Any) -> list[str]:
    if hasattr(robot_or_names, "joint_names"):
        return list(robot_or_names.joint_names)
    return [str(n) for n in robot_or_names]


def read_measurements(path: StrPath, robot_or_names: Any, measured: bool = False) -> np.ndarray:
    """Readings (m, N) in ``robot.joint_names`` order from the CSV at ``path``.

    ``measured``: refuse a file of planned poses (its ``# planned:`` line, see the
    module docstring), whose passive joints were predicted, not read.

    MeasurementError (``PATH: problem``) for a missing/unreadable/binary file, no
    header or no rows, duplicate, unknown or missing columns (named), a row of the
    wrong length, or a value that is not a finite number (with its line and column).
    Given a robot (not just names), also for another robot's ``# robot:`` line and
    for a reading outside its joint's limits by more than :data:`LIMIT_MARGIN`.
    The scatter columns of averaged readings (:data:`SAMPLES_COLUMN`, ``std_<joint>``)
    are checked and left out: :func:`read_scatter` returns them.
    """
    return _read_table(path, robot_or_names, measured)[0]


def read_scatter(path: StrPath, robot_or_names: Any) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """(samples (m,), std (m, N)) of a CSV of averaged readings (``modular-pkm readings``): per
    pose how many samples were averaged (the fewest over its joints) and, per joint, their
    standard deviation; None for a CSV without these columns. Checked as :func:`read_measurements`.

    >>> p = write_measurements(tmp / "avg.csv", ["q1", "q2"], [[0.5, -1.0]], scatter=([150], [[1e-4, 2e-4]]))
    >>> p.read_text().splitlines()[0]
    'q1,q2,samples,std_q1,std_q2'
    >>> read_measurements(p, ["q1", "q2"]), read_scatter(p, ["q1", "q2"])
    (array([[ 0.5, -1. ]]), (array([150]), array([[0.0001, 0.0002]])))
    """
    return _read_table(path, robot_or_names, False)[1]


#: The column of a CSV of averaged readings that says how many samples each pose averaged; beside
#: it, ``std_<joint>`` holds the samples' standard deviation for each joint (:func:`read_scatter`).
SAMPLES_COLUMN = "samples"
STD_PREFIX = "std_"


def _scatter_columns(names: Sequence[str]) -> list[str]:
    return [SAMPLES_COLUMN] + [STD_PREFIX + n for n in names]


def _read_table(path: StrPath, robot_or_names: Any,
                measured: bool) -> tuple[np.ndarray, Optional[tuple[np.ndarray, np.ndarray]]]:
    """(readings, scatter or None) of :func:`read_measurements` and :func:`read_scatter`."""
    path = Path(path)
    names = _names(robot_or_names)
    require_memory(path, _size(path), READ_BYTES_PER_BYTE, "byte of the file", kind=MeasurementError,
                   advice="split the file and use part of it")
    text = read_text(path, MeasurementError)
    if hasattr(robot_or_names, "legs"):
        check_robot_line(path, text, robot_or_names)
    if measured and is_planned(text):
        raise MeasurementError.at(path, "planned poses (plan-poses), not measurements: its passive joints are the "
                         "nominal model's predictions; drive the robot to each pose, record all its joints and "
                         "give that file (or delete its '# planned:' line once the rows are readings)")
    # row by row into one array (a list of the rows' strings took ~1 kB a row: 1 GB for a million)
    rows = _content_rows(path, text)
    first = next(rows, None)
    if first is None:
        raise MeasurementError.at(path, "empty file (expected a header row of joint names and one row per pose)")
    header_line, header = first[0], [c.strip() for c in first[1]]
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise MeasurementError.at(path, f"duplicate columns {dup}")
    scatter_cols = [c for c in _scatter_columns(names) if c not in names]
    unknown = [c for c in header if c not in names and c not in scatter_cols]
    missing = [n for n in names if n not in header]
    if len(unknown) == len(header):          # not one joint named: say why rather than list them all
        check_header_form(path, header_line, header, names)
    if "" in header:                         # a spreadsheet's trailing comma, pandas' index column
        raise MeasurementError.at(path, f"line {header_line}: column {header.index('') + 1} of the header has no name "
                         "(a trailing comma, or pandas' index: write with to_csv(..., index=False))")
    if unknown or missing:
        parts = []
        if unknown:
            parts.append(f"unknown columns {unknown}")
        if missing:
            parts.append(f"missing columns {missing}")
        raise MeasurementError.at(path, "; ".join(parts) + " (the header must name the robot's leg joints)")
    has_scatter = [c for c in scatter_cols if c in header]
    if has_scatter and len(has_scatter) < len(scatter_cols):
        raise MeasurementError.at(path, f"scatter columns {[c for c in scatter_cols if c not in header]} missing: "
                                  f"a file of averaged readings has {SAMPLES_COLUMN} and {STD_PREFIX}<joint> for "
                                  "every joint, or none of them")
    order = [header.index(n) for n in names] + [header.index(c) for c in has_scatter]
    most = text.count("\n") + 1                  # at least the rows below the header
    out, lines = np.empty((most, len(order))), np.empty(most, dtype=np.int64)
    i = 0
    for line, row in rows:
        if len(row) != len(header):
            raise MeasurementError.at(path, f"line {line}: {len(row)} values, expected {len(header)}")
        try:
            vals = [float(row[col]) for col in order]
        except ValueError:
            vals = [_number(path, line, header[col], row[col]) for col in order]
        if not all(map(math.isfinite, vals)):
            col = order[[math.isfinite(v) for v in vals].index(False)]
            raise MeasurementError.at(path, f"line {line}, column {header[col]}: {row[col].strip()!r} is not a finite number")
        out[i], lines[i] = vals, line
        i += 1
    if i == 0:
        raise MeasurementError.at(path, "no readings below the header")
    out, lines = out[:i], lines[:i]
    joints = out[:, :len(names)]
    if hasattr(robot_or_names, "legs"):
        check_limits(path, robot_or_names, joints, lines)
    if not has_scatter:
        return joints, None
    samples, std = out[:, len(names)], out[:, len(names) + 1:]
    bad_n = np.flatnonzero((samples < 1) | (samples != np.round(samples)))
    if bad_n.size:
        raise MeasurementError.at(path, f"line {lines[int(bad_n[0])]}, column {SAMPLES_COLUMN}: "
                                  f"{samples[bad_n[0]]:g} is not a count of samples (an integer >= 1)")
    bad_s = np.argwhere(std < 0)
    if bad_s.size:
        i, j = bad_s[0]
        raise MeasurementError.at(path, f"line {lines[int(i)]}, column {STD_PREFIX}{names[j]}: "
                                  f"{std[i, j]:g} is not a standard deviation (>= 0)")
    return joints, (samples.astype(np.intp), std)


def text_lines(text: str) -> Iterator[str]:
    """The lines of ``text``, each with its ``\\n``, one at a time: neither a list of them all
    (``splitlines``) nor an ``io.StringIO`` copy (4 bytes a character) of a file's text.

    >>> list(text_lines("a,b\\n1,2\\n3"))
    ['a,b\\n', '1,2\\n', '3']
    """
    start = 0
    while start < len(text):
        end = text.find("\n", start)
        end = len(text) if end < 0 else end + 1
        yield text[start:end]
        start = end


def _size(path: Path) -> int:
    """The file's size in bytes (0 when it cannot be seen: reading it says why)."""
    try:
        return path.stat().st_size
    except OSError:
        return 0


def _content_rows(path: StrPath, text: str) -> Iterator[tuple[int, list[str]]]:
    """(line number, cells) of each CSV row of ``text`` that is neither blank nor a ``#`` comment."""
    try:
        for k, r in enumerate(csv.reader(text_lines(text))):
            if any(c.strip() for c in r) and not (r and r[0].lstrip().startswith("#")):
                yield k + 1, r
    except csv.Error as exc:
        raise MeasurementError.at(path, f"not a CSV file ({exc})") from None


def _number(path: StrPath, line: int, column: str, cell: str) -> float:
    """``float(cell)``, or the MeasurementError naming its line and column."""
    try:
        return float(cell)
    except ValueError:
        raise MeasurementError.at(path, f"line {line}, column {column}: {cell.strip()!r} is not a number") from None


def is_planned(text: str) -> bool:
    """Whether CSV ``text`` is a file of planned poses: a ``# planned:`` comment line
    before its first row of numbers (:data:`PLANNED_LINE`).

    >>> is_planned("q1,q2\\n" + PLANNED_LINE + "\\n0.1,0.2\\n"), is_planned("q1,q2\\n0.1,0.2\\n# planned: mine\\n")
    (True, False)
    """
    for line in text_lines(text):
        cell = line.strip()
        if _PLANNED.match(cell):
            return True
        if cell and not cell.startswith("#") and _is_number(cell.split(",", 1)[0].strip()):
            return False       # the readings began: a comment further down is the user's
    return False


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def check_header_form(path: StrPath, line: int, header: list[str], names: list[str]) -> None:
    """MeasurementError for a header row that names no joint because it is not one: a row of
    numbers (the header left out) or one column holding ``;``, tab or blank separated names."""
    if all(_is_number(c) for c in header):
        raise MeasurementError.at(path, f"line {line}: numbers where the header row of joint names goes "
                         f"(the first row names the columns: {','.join(names)})")
    seps = [s for s in (";", "\t", " ") if len(header) == 1 and s in header[0]]
    if seps:
        what = {";": "semicolons", "\t": "tabs", " ": "blanks"}[seps[0]]
        raise MeasurementError.at(path, f"line {line}: columns separated by {what}; separate them by commas")


def check_robot_line(path: StrPath, text: str, robot: RobotLike) -> None:
    """MeasurementError if ``text`` starts with a ``# robot:`` line of another robot;
    a :class:`MeasurementWarning` if the line has this robot's :func:`legacy_fingerprint`."""
    first = next(text_lines(text), "").strip()
    if not first.startswith("#") or "robot:" not in first:
        return
    m = _ROBOT_LINE.match(first)
    if m is None:
        raise MeasurementError.at(path, f"line 1: expected '# robot: NAME sha256:HEX', got {first[:80]!r}")
    got, want = m["hash"].lower(), robot_fingerprint(robot)
    if got == want:
        return
    if got == legacy_fingerprint(robot):
        warnings.warn(f"{path}: line 1 has the older robot fingerprint (joint names and types, not axes), "
                      f"so it cannot tell '{robot.name}' from a design with other joint axes; if these are "
                      f"its readings, make line 1 '{robot_line(robot)}'", MeasurementWarning, stacklevel=3)
        return
    raise MeasurementError.at(path, f"recorded from robot '{m['name']}' (sha256:{m['hash']}), not from "
                     f"{robot.urdf_path} ('{robot.name}', sha256:{want}): "
                     "its joints (names, types or axes) differ")


def check_limits(path: StrPath, robot: RobotLike, readings: np.ndarray,
                 lines: Optional[Sequence[int] | np.ndarray] = None) -> None:
    """MeasurementError naming the pose and joint of the first reading outside its joint's
    limits by more than :data:`LIMIT_MARGIN` (revolute angles count modulo 2 pi)."""
    lo = np.asarray(robot.model.lowerPositionLimit, dtype=float)
    hi = np.asarray(robot.model.upperPositionLimit, dtype=float)
    k = 0
    for leg in robot.legs:
        for j, (name, kind) in enumerate(zip(leg.joint_names, leg.chain.joint_types)):
            a, b = lo[leg.idx_q[j]], hi[leg.idx_q[j]]
            margin = LIMIT_MARGIN.get(kind, 0.0)
            v = readings[:, k]
            if kind == "revolute":     # the representative of v (mod 2 pi) nearest the middle
                mid = 0.5 * (a + b) if np.isfinite(a + b) else 0.0
                v = v - 2 * np.pi * np.round((v - mid) / (2 * np.pi))
            bad = np.flatnonzero((v < a - margin) | (v > b + margin))
            if bad.size:
                i = int(bad[0])
                line = f"line {lines[i]}, " if lines is not None else ""
                unit = "m" if kind == "prismatic" else "rad"
                raise MeasurementError.at(path, f"{line}pose {i + 1}, joint {name}: {readings[i, k]:.6g} {unit} is "
                                 f"outside its limits [{a:.6g}, {b:.6g}] by more than {margin:g} {unit}"
                                 + _unit_hint(readings[:, k], kind, a - margin, b + margin))
            k += 1


#: The unit a column was probably written in when, read in it, every value fits its limits.
UNIT_SLIPS = {"revolute": ("degrees", math.pi / 180.0, "rad"), "prismatic": ("mm", 1e-3, "m")}


def _unit_hint(column: np.ndarray, kind: str, lo: float, hi: float) -> str:
    """`` (degrees? readings are in rad)`` when most of the column lies outside the limits
    as written (not one typo) and all of it fits read as degrees (mm for a prismatic
    joint), else ``""``."""
    if kind not in UNIT_SLIPS or np.mean((column < lo) | (column > hi)) < 0.5:
        return ""
    what, scale, unit = UNIT_SLIPS[kind]
    v = column * scale
    if kind == "revolute":
        mid = 0.5 * (lo + hi) if np.isfinite(lo + hi) else 0.0
        v = v - 2 * np.pi * np.round((v - mid) / (2 * np.pi))
    return f" ({what}? readings are in {unit})" if np.all((v >= lo) & (v <= hi)) else ""


def write_measurements(path: StrPath, robot_or_names: Any, readings: npt.ArrayLike, out: Optional[OutputSet] = None,
                       planned: bool = False,
                       scatter: Optional[tuple[npt.ArrayLike, npt.ArrayLike]] = None) -> Path:
    """Write readings (m, N) with a header of joint names, full precision, atomically
    (or into the :class:`~modular_pkm.io.outputs.OutputSet` ``out``). Given a robot
    (not just names), the first line is its :func:`robot_line`. ``planned``: the
    rows are planned poses (passive joints predicted), said by :data:`PLANNED_LINE`
    below the header. ``scatter``: (samples (m,), std (m, N)) of averaged readings, written
    as the columns :data:`SAMPLES_COLUMN` and ``std_<joint>`` after the joints (:func:`read_scatter`).

    >>> p = write_measurements(tmp / "m.csv", ["q1", "q2"], [[0.5, -1.0]])
    >>> p.read_text()
    'q1,q2\\n0.5,-1.0\\n'
    >>> read_measurements(p, ["q2", "q1"])       # columns by name, in the order asked
    array([[-1. ,  0.5]])
    """
    path = Path(path)
    names = _names(robot_or_names)
    R = np.atleast_2d(np.asarray(readings, dtype=float))
    if R.shape[1] != len(names):
        raise ValueError(f"{len(names)} joint names but readings of shape {R.shape}")
    buf = io.StringIO()
    if hasattr(robot_or_names, "legs"):
        buf.write(robot_line(robot_or_names, written=True) + "\n")
    w = csv.writer(buf, lineterminator="\n")
    if scatter is not None:
        n, std = np.asarray(scatter[0]).reshape(-1, 1), np.asarray(scatter[1], dtype=float)
        if n.shape[0] != R.shape[0] or std.shape != R.shape:
            raise ValueError(f"scatter of shapes {n.shape}, {std.shape} for readings of shape {R.shape}")
        w.writerow(names + _scatter_columns(names))
    else:
        w.writerow(names)
    if planned:
        buf.write(PLANNED_LINE + "\n")
    for i, row in enumerate(R):
        cells = [repr(float(v) + 0.0) for v in row]
        if scatter is not None:
            cells += [str(int(n[i, 0]))] + [repr(float(v) + 0.0) for v in std[i]]
        w.writerow(cells)
    with joined(out) as o:
        o.write_text(path, buf.getvalue())
    return path


def read_readings(csv: str | os.PathLike[str], robot: Any) -> np.ndarray:
    """A robot's joint readings (m, N) from a measurement CSV, in ``robot.joint_names`` order:
    :func:`read_measurements` with every check (the ``# robot:`` line, the joint limits),
    refusing a file of planned poses (its passive joints were predicted, not read).

    >>> csv = write_readings(tmp / "readings.csv", paper_robot, paper_robot.kin.mode.home_joints[None])
    >>> read_readings(csv, paper_robot).shape
    (1, 9)
    """
    return read_measurements(csv, robot, measured=True)


def write_readings(csv: str | os.PathLike[str], robot: Any, readings: Any) -> Path:
    """Write joint readings (m, N) as a measurement CSV for ``robot`` (its ``# robot:`` line,
    a header of joint names, full precision), atomically: :func:`write_measurements`.

    >>> path = write_readings(tmp / "home.csv", paper_robot, paper_robot.kin.mode.home_joints[None])
    >>> path.read_text().splitlines()[1]
    'leg1_q1,leg1_q2,leg1_q3,leg2_q1,leg2_q2,leg2_q3,leg3_q1,leg3_q2,leg3_q3'
    """
    return write_measurements(csv, robot, readings)
