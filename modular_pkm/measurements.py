"""Joint-reading files: one CSV row per pose, one column per leg joint (rad or m).

The header row names the joints (``robot.joint_names``: all legs' joints, leg by
leg, root to end, as in the URDF + sidecar); columns may come in any order on
reading. Values are written with full precision (``repr`` of each float).
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from .errors import file_error
from .urdf_io import write_text_atomic


def _names(robot_or_names) -> list[str]:
    if hasattr(robot_or_names, "joint_names"):
        return list(robot_or_names.joint_names)
    return [str(n) for n in robot_or_names]


def read_measurements(path, robot_or_names) -> np.ndarray:
    """Readings (m, N) in ``robot.joint_names`` order from the CSV at ``path``.

    UserError (``PATH: problem``) for a missing/unreadable file, no header or no
    rows, duplicate, unknown or missing columns (named), a row of the wrong
    length, or a value that is not a finite number (with its line and column).
    """
    path = Path(path)
    names = _names(robot_or_names)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise file_error(path, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise file_error(path, f"cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    rows = [(k + 1, r) for k, r in enumerate(csv.reader(io.StringIO(text))) if any(c.strip() for c in r)]
    if not rows:
        raise file_error(path, "empty file (expected a header row of joint names and one row per pose)")
    header = [c.strip() for c in rows[0][1]]
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise file_error(path, f"duplicate columns {dup}")
    unknown = [c for c in header if c not in names]
    missing = [n for n in names if n not in header]
    if unknown or missing:
        parts = []
        if unknown:
            parts.append(f"unknown columns {unknown}")
        if missing:
            parts.append(f"missing columns {missing}")
        raise file_error(path, "; ".join(parts) + " (the header must name the robot's leg joints)")
    if len(rows) == 1:
        raise file_error(path, "no readings below the header")
    order = [header.index(n) for n in names]
    out = np.empty((len(rows) - 1, len(names)))
    for i, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise file_error(path, f"line {line}: {len(row)} values, expected {len(header)}")
        for j, col in enumerate(order):
            cell = row[col].strip()
            try:
                v = float(cell)
            except ValueError:
                raise file_error(path, f"line {line}, column {header[col]}: {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise file_error(path, f"line {line}, column {header[col]}: {cell!r} is not a finite number")
            out[i, j] = v
    return out


def write_measurements(path, robot_or_names, readings) -> Path:
    """Write readings (m, N) with a header of joint names, atomically, full precision."""
    path = Path(path)
    names = _names(robot_or_names)
    R = np.atleast_2d(np.asarray(readings, dtype=float))
    if R.shape[1] != len(names):
        raise ValueError(f"{len(names)} joint names but readings of shape {R.shape}")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    for row in R:
        w.writerow([repr(float(v) + 0.0) for v in row])
    write_text_atomic(path, buf.getvalue())
    return path
