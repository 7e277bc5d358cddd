"""Checks of a joint-reading table before calibration or validation."""
from __future__ import annotations

import math
import warnings

import numpy as np
import numpy.typing as npt

from modular_pkm.model.kinematic_model import ModelLike, as_model
from modular_pkm.support.errors import MeasurementError


class CalibrationWarning(UserWarning):
    """A doubtful input that calibration can still use (degrees, duplicates, few poses)."""


def check_measurements(robot: ModelLike, readings: npt.ArrayLike, label: str = "measurements") -> np.ndarray:
    """The (m, N) joint readings as floats, after the checks that need no model.

    UserError (one line): wrong shape, a NaN/inf.  CalibrationWarning:
    revolute readings beyond 2*pi (degrees?), duplicate poses.

    >>> check_measurements(paper_robot, np.zeros((2, 8)), "m.csv")
    Traceback (most recent call last):
    modular_pkm.support.errors.MeasurementError: m.csv: expected a table of 9 columns (leg1_q1, ...), got shape (2, 8)
    >>> M = np.zeros((2, 9)); M[1, 4] = np.nan
    >>> check_measurements(paper_robot, M, "m.csv")
    Traceback (most recent call last):
    modular_pkm.support.errors.MeasurementError: m.csv: pose 2, joint leg2_q2 is nan (1 non-finite readings); ...
    """
    try:
        M = np.array(readings, dtype=float)
    except (TypeError, ValueError):
        raise MeasurementError.at(label, "joint readings are not numbers") from None
    kin = as_model(robot)
    names = kin.joint_names
    if M.ndim != 2 or M.shape[1] != len(names):
        raise MeasurementError.at(label, f"expected a table of {len(names)} columns ({', '.join(names)}), "
                                f"got shape {M.shape}")
    if M.shape[0] == 0:
        raise MeasurementError.at(label, "no readings (a table of 0 poses)")
    bad = np.argwhere(~np.isfinite(M))
    if bad.size:
        i, j = bad[0]
        raise MeasurementError.at(label, f"pose {i + 1}, joint {names[j]} is {M[i, j]} ({len(bad)} non-finite "
                                "readings); remove or re-measure those poses")
    big = [names[j] for j in np.flatnonzero(kin.revolute_mask & (np.max(np.abs(M), axis=0) > 2 * math.pi))]
    if big:
        warnings.warn(f"{label}: joint readings of {', '.join(big)} exceed 2*pi: they look like degrees; "
                      "the CSV must hold radians (multiply degrees by pi/180)", CalibrationWarning, stacklevel=2)
    n_unique = count_distinct_rows(M)
    if n_unique < M.shape[0]:
        warnings.warn(f"{label}: {M.shape[0] - n_unique} of {M.shape[0]} poses repeat another pose and add "
                      "no information; measure distinct poses", CalibrationWarning, stacklevel=2)
    return M


def count_distinct_rows(M: npt.ArrayLike, decimals: int = 12) -> int:
    """How many different poses (rows of M rounded to ``decimals``) there are.

    The same count as ``np.unique(np.round(M, decimals), axis=0)`` without its import of
    numpy.ma (60-70 ms of every ``calibrate`` command): the rows' bytes sorted, then the
    changes between neighbours counted; -0.0 counts as 0.0.

    >>> count_distinct_rows([[0.0, 1.0], [-0.0, 1.0], [1.0, 1.0], [0.0, 1.0 + 1e-15]])
    2
    """
    R = np.ascontiguousarray(np.round(np.asarray(M, dtype=float), decimals) + 0.0)
    if R.shape[0] < 2:
        return int(R.shape[0])
    rows = np.sort(R.view(np.dtype((np.void, R.itemsize * R.shape[1]))).ravel())   # equal rows adjacent
    return 1 + int(np.count_nonzero(rows[1:] != rows[:-1]))
