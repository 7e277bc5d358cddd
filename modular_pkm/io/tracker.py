"""External-measurement files: what a laser tracker or a camera saw of the platform, per pose.

One CSV row per measured pose, keyed to the joint-reading CSV by ``pose`` (its 1-based row
number there, so the tracker may have measured a subset of the poses), in the tracker's
world frame W, SI units::

    # robot: paper_rrrs sha256:3f1c0a9b27de (written by modular-pkm)
    # tracker: point; noise 5e-05 m
    pose,x,y,z
    1,1.2093,-0.3310,0.9127
    ...

``x,y,z`` (m) is the position of a target on the platform (a tracker's reflector: kind
``point``); ``pose,x,y,z,rx,ry,rz`` also gives the target frame's orientation as a rotation
vector (rad; axis times angle, R = exp([r]x): kind ``pose``, a 6-D tracker or a camera's
marker). The ``# tracker:`` line is optional and says the kind and the measurement noise
(standard deviation per coordinate: ``noise SIGMA m`` for positions, ``, SIGMA rad`` for
orientations); without it the calibration estimates the noise. The ``# robot:`` line is the
measurement CSV's (:func:`~modular_pkm.io.measurements.robot_line`): another robot's file is
refused. ``numpy.loadtxt(path, delimiter=",", comments="#", skiprows=3)`` reads the numbers.
"""
from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np
import numpy.typing as npt

from modular_pkm.io.inputs import read_text
from modular_pkm.io.measurements import check_robot_line, robot_line
from modular_pkm.io.outputs import OutputSet, joined
from modular_pkm.support.errors import MeasurementError
from modular_pkm.support.paths import StrPath

#: the columns of each kind of tracker file
COLUMNS = {"point": ("pose", "x", "y", "z"), "pose": ("pose", "x", "y", "z", "rx", "ry", "rz")}
#: a tracker coordinate beyond this (m) is a value in mm, not a position in a lab
MAX_COORDINATE_M = 100.0

_TRACKER_LINE = re.compile(r"#\s*tracker:\s*(?P<kind>\w+)\s*(?:;\s*noise\s+(?P<m>\S+)\s*m"
                           r"(?:\s*,\s*(?P<rad>\S+)\s*rad)?)?\s*$")


@dataclass(frozen=True, eq=False)
class TrackerData:
    """Tracker readings: ``kind`` 'point' or 'pose'; ``poses`` (n,) the 1-based rows of the
    joint-reading CSV they were taken at; ``values`` (n,3) positions (m) or (n,6) positions and
    rotation vectors (rad), in the tracker's world frame; ``noise_m`` / ``noise_rad``: the
    measurement noise (standard deviation per coordinate), None if not known.

    >>> TrackerData("point", np.array([1, 2]), np.zeros((2, 3)), 5e-5)
    TrackerData(point, 2 poses, noise 5e-05 m)
    """

    kind: str
    poses: np.ndarray
    values: np.ndarray
    noise_m: Optional[float] = None
    noise_rad: Optional[float] = None

    @property
    def n(self) -> int:
        return int(self.poses.shape[0])

    @property
    def dim(self) -> int:
        """Coordinates per pose: 3 (point) or 6 (pose)."""
        return 3 if self.kind == "point" else 6

    def take(self, rows: npt.ArrayLike) -> "TrackerData":
        """The readings of the given rows (indices into ``poses``)."""
        r = np.asarray(rows, dtype=int)
        return TrackerData(self.kind, self.poses[r], self.values[r], self.noise_m, self.noise_rad)

    def __repr__(self) -> str:
        noise = "noise unknown" if self.noise_m is None else f"noise {self.noise_m:g} m" + (
            f", {self.noise_rad:g} rad" if self.noise_rad is not None else "")
        return f"TrackerData({self.kind}, {self.n} poses, {noise})"


def tracker_line(data: TrackerData) -> str:
    """The ``# tracker:`` comment line of ``data`` (kind and noise, if known).

    >>> tracker_line(TrackerData("pose", np.array([1]), np.zeros((1, 6)), 5e-5, 5e-4))
    '# tracker: pose; noise 5e-05 m, 0.0005 rad'
    """
    if data.noise_m is None:
        return f"# tracker: {data.kind}"
    rad = f", {data.noise_rad!r} rad" if data.kind == "pose" and data.noise_rad is not None else ""
    return f"# tracker: {data.kind}; noise {data.noise_m!r} m{rad}"


def write_tracker(path: StrPath, robot: Any, data: TrackerData, out: Optional[OutputSet] = None) -> Path:
    """Write tracker readings as a CSV for ``robot`` (its ``# robot:`` line, the ``# tracker:``
    line, full precision), atomically or into the :class:`~modular_pkm.io.outputs.OutputSet` ``out``.

    >>> data = TrackerData("point", np.array([2, 5]), np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]]), 5e-5)
    >>> p = write_tracker(tmp / "tracker.csv", paper_robot, data)
    >>> p.read_text().splitlines()[1:4]
    ['# tracker: point; noise 5e-05 m', 'pose,x,y,z', '2,0.1,0.2,0.3']
    >>> read_tracker(p, paper_robot).values[1].tolist()
    [0.4, 0.5, 0.6]
    """
    buf = io.StringIO()
    buf.write(robot_line(robot, written=True) + "\n" + tracker_line(data) + "\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS[data.kind])
    for pose, row in zip(data.poses, np.asarray(data.values, dtype=float)):
        w.writerow([str(int(pose))] + [repr(float(v) + 0.0) for v in row])
    with joined(out) as o:
        o.write_text(path, buf.getvalue())
    return Path(path)


def read_tracker(path: StrPath, robot: Any = None, n_poses: Optional[int] = None) -> TrackerData:
    """Tracker readings from the CSV at ``path`` (module docstring).

    MeasurementError (``PATH: problem``) for a missing or unreadable file, another robot's
    ``# robot:`` line (given ``robot``), a bad ``# tracker:`` line, a header that is neither
    kind's columns, a row of the wrong length, a value that is not a finite number, a pose
    number that is not a whole number from 1 (to ``n_poses``, the joint-reading file's rows,
    if given) or appears twice, a coordinate beyond :data:`MAX_COORDINATE_M` (mm?) or a
    rotation vector longer than pi.

    >>> (tmp / "t.csv").write_text("pose,x,y,z\\n1,0.1,0.2,0.3\\n1,0.1,0.2,0.3\\n")
    39
    >>> read_tracker(tmp / "t.csv")
    Traceback (most recent call last):
    modular_pkm.support.errors.MeasurementError: ...t.csv: line 3: pose 1 measured twice
    """
    text = read_text(path, MeasurementError)
    if robot is not None:
        check_robot_line(path, text, robot)
    kind_line, noise_m, noise_rad = None, None, None
    rows: list[tuple[int, list[str]]] = []
    try:
        for k, row in enumerate(csv.reader(io.StringIO(text))):
            if row and row[0].lstrip().startswith("#"):
                comment = ",".join(row).strip()
                if re.match(r"#\s*tracker:", comment):
                    kind_line, noise_m, noise_rad = _tracker_line(path, k + 1, comment)
                continue
            if any(c.strip() for c in row):
                rows.append((k + 1, row))
    except csv.Error as exc:
        raise MeasurementError.at(path, f"not a CSV file ({exc})") from None
    if not rows:
        raise MeasurementError.at(path, "empty file (expected a header 'pose,x,y,z' or 'pose,x,y,z,rx,ry,rz' "
                                        "and one row per measured pose)")
    header = tuple(c.strip() for c in rows[0][1])
    kind = next((k for k, cols in COLUMNS.items() if sorted(cols) == sorted(header)), None)
    if kind is None:
        raise MeasurementError.at(path, f"line {rows[0][0]}: columns {','.join(header)}; expected "
                                        f"{','.join(COLUMNS['point'])} (a target point) or "
                                        f"{','.join(COLUMNS['pose'])} (a target frame)")
    if kind_line is not None and kind_line != kind:
        raise MeasurementError.at(path, f"the # tracker: line says {kind_line}, the columns are a {kind}'s")
    if len(rows) == 1:
        raise MeasurementError.at(path, "no readings below the header")
    order = [header.index(c) for c in COLUMNS[kind]]
    poses: list[int] = []
    values: list[list[float]] = []
    seen: dict[int, int] = {}
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise MeasurementError.at(path, f"line {line}: {len(row)} values, expected {len(header)}")
        cells = [row[c].strip() for c in order]
        try:
            pose = int(cells[0])
        except ValueError:
            raise MeasurementError.at(path, f"line {line}, column pose: {cells[0]!r} is not a pose number "
                                            "(the row of the joint-reading CSV, from 1)") from None
        if pose < 1 or (n_poses is not None and pose > n_poses):
            within = f" 1 to {n_poses} (the joint-reading file's poses)" if n_poses is not None else " 1 or more"
            raise MeasurementError.at(path, f"line {line}: pose {pose} is not one of{within}")
        if pose in seen:
            raise MeasurementError.at(path, f"line {line}: pose {pose} measured twice")
        seen[pose] = line
        vals = []
        for name, cell in zip(COLUMNS[kind][1:], cells[1:]):
            try:
                v = float(cell)
            except ValueError:
                raise MeasurementError.at(path, f"line {line}, column {name}: {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise MeasurementError.at(path, f"line {line}, column {name}: {cell!r} is not a finite number")
            vals.append(v)
        if max(abs(v) for v in vals[:3]) > MAX_COORDINATE_M:
            raise MeasurementError.at(path, f"line {line}: a coordinate beyond {MAX_COORDINATE_M:g} m "
                                            "(mm? tracker positions are in m)")
        if kind == "pose" and np.linalg.norm(vals[3:]) > math.pi + 1e-9:
            raise MeasurementError.at(path, f"line {line}: rotation vector longer than pi rad "
                                            "(degrees? rx,ry,rz are axis x angle in rad)")
        poses.append(pose)
        values.append(vals)
    return TrackerData(kind, np.array(poses, dtype=int), np.array(values, dtype=float), noise_m,
                       noise_rad if kind == "pose" else None)


def _tracker_line(path: StrPath, line: int, text: str) -> tuple[str, Optional[float], Optional[float]]:
    """(kind, noise m, noise rad) of a ``# tracker:`` line; MeasurementError when malformed."""
    m = _TRACKER_LINE.match(text)
    if m is None or m["kind"] not in COLUMNS:
        raise MeasurementError.at(path, f"line {line}: expected '# tracker: point|pose[; noise SIGMA m[, SIGMA rad]]', "
                                        f"got {text[:80]!r}")
    out: list[Optional[float]] = []
    for key, unit in (("m", "m"), ("rad", "rad")):
        if m[key] is None:
            out.append(None)
            continue
        try:
            v = float(m[key])
        except ValueError:
            v = float("nan")
        if not (math.isfinite(v) and v >= 0):
            raise MeasurementError.at(path, f"line {line}: noise {m[key]!r} {unit} must be a number >= 0")
        out.append(v)
    if m["kind"] == "pose" and out[0] is not None and out[1] is None:
        raise MeasurementError.at(path, f"line {line}: a pose tracker's noise needs both: 'noise SIGMA m, SIGMA rad'")
    return str(m["kind"]), out[0], out[1]
