"""The robot-level calibration procedure: readings -> gauge -> fit -> report -> result."""
from __future__ import annotations

import json
import math
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..blas import single_threaded_blas
from ..errors import UserError, file_error
from .fit import DEFAULT_MAX_ITER, FitResult, fit_chains, frame_corrections, place_anchors
from .identification import choose_gauge, structural_rank
from .model import pair_names
from .readings import CalibrationWarning, check_measurements, count_distinct_rows
from .report import build_report, holdout_report, warn_implausible


def _known_distance_dict(known, names) -> dict:
    """{pair index: metres} from {'a12': 0.71, ...} (or pair index keys)."""
    out = {}
    for key, val in (known or {}).items():
        k = names.index(key) if key in names else (int(key) if isinstance(key, int) else None)
        if k is None or not 0 <= k < len(names):
            raise UserError(f"unknown anchor distance {key!r}: use one of {', '.join(names)}")
        v = float(val)
        if not (math.isfinite(v) and v > 0):
            raise UserError(f"known distance {key} = {val!r} must be a positive length in m")
        out[k] = v
    return out


@dataclass
class CalibrationResult:
    """A calibrated robot: ``chains`` and ``anchor_points`` to write back, the ``report``
    (the JSON of ``modular-pkm calibrate``) and the nominal robot it came from."""

    nominal: object
    chains: list
    anchor_points: np.ndarray
    distances: np.ndarray
    report: dict
    fit: FitResult
    _robot: object = None
    _tmp: object = None

    @property
    def converged(self) -> bool:
        return bool(self.report["converged"])

    @property
    def robot(self):
        """The calibrated model as a loaded :class:`~modular_pkm.robot.Robot`
        (written once to a private temporary folder and read back)."""
        if self._robot is None:
            from ..robot import load_robot, write_robot
            self._tmp = tempfile.TemporaryDirectory(prefix="modular-pkm-cal-")
            dst = Path(self._tmp.name) / self.nominal.urdf_path.name
            write_robot(self.nominal, self.chains, self.anchor_points, dst, note="calibrated")
            self._robot = load_robot(dst)
        return self._robot

    def write(self, path, force: bool = False) -> Path:
        """Write the calibrated URDF + sidecar (only the affected origins change).

        Refuses (UserError) when the calibration did not converge, unless ``force``.
        """
        from ..robot import write_robot
        if not self.converged and not force:
            raise UserError(f"{path}: not written: the calibration did not converge ({self.report['reason']})")
        return write_robot(self.nominal, self.chains, self.anchor_points, path,
                           note=f"calibrated from {self.report['n_poses_fit']} poses")

    def write_report(self, path) -> Path:
        from ..urdf_io import write_text_atomic
        write_text_atomic(path, json.dumps(self.report, indent=2) + "\n")
        return Path(path)


@single_threaded_blas()
def calibrate(robot, measurements, known_distances=None, holdout: int = 0,
              max_iter: int = DEFAULT_MAX_ITER, label: str = "measurements") -> CalibrationResult:
    """Calibrate ``robot`` (a loaded nominal Robot) from joint readings (m, N) in
    ``robot.joint_names`` order.

    ``known_distances``: {'a12': m, ...} pins the scale by measured anchor
    distances; otherwise the nominal perimeter pins it (all-revolute robots)
    or nothing does (scale observable through prismatic joints).
    ``holdout``: the last K poses are left out of the fit and their passive
    joints predicted through the forward displacement of the nominal and of
    the calibrated robot.  Raises UserError for input that cannot be
    calibrated; warns (CalibrationWarning) for doubtful input.
    """
    from ..robot import anchor_distances

    M = check_measurements(robot, measurements, label)
    k = len(robot.legs)
    if k != 3:
        raise UserError(f"{robot.urdf_path}: calibration needs three legs, the robot has {k}")
    m_all = M.shape[0]
    holdout = int(holdout)
    if holdout < 0 or holdout >= m_all:
        raise UserError(f"--holdout {holdout}: must be between 0 and the number of poses minus one ({m_all - 1})")
    fit_rows, held_rows = M[:m_all - holdout], M[m_all - holdout:]
    m = fit_rows.shape[0]
    Qs = [fit_rows[:, sl] for sl in robot.joint_slices]
    chains0 = [leg.chain for leg in robot.legs]
    names = pair_names(k)
    a0 = anchor_distances(robot)

    gauge = choose_gauge(chains0, Qs, a0, _known_distance_dict(known_distances, names))
    r_struct = structural_rank(chains0, a0, gauge, Qs)
    n_distinct = count_distinct_rows(fit_rows)
    if 3 * n_distinct <= r_struct:
        raise file_error(label, f"{n_distinct} distinct poses give {3 * n_distinct} distance equations for "
                                f"{r_struct} identifiable parameters; measure at least {r_struct // 3 + 1} "
                                f"distinct poses (2-3 times that is better)")
    if n_distinct < r_struct:
        warnings.warn(f"{label}: only {n_distinct} distinct poses for {r_struct} identifiable parameters; "
                      f"the fit has little redundancy: measure {r_struct} poses or more", CalibrationWarning,
                      stacklevel=2)

    fit = fit_chains(chains0, a0, Qs, gauge, max_iter=max_iter)
    if fit.gauged_rank < r_struct:
        warnings.warn(f"{label}: these poses identify only {fit.gauged_rank} of the {r_struct} parameter "
                      "combinations generic poses would; spread the poses over the workspace",
                      CalibrationWarning, stacklevel=2)
    corrections = frame_corrections(chains0, fit.chains)
    warn_implausible(fit, corrections, a0, label)
    anchors = place_anchors(robot.anchor_points, fit.a)
    report = build_report(robot, fit, gauge, names, a0, chains0, corrections, anchors, m, r_struct, holdout)
    result = CalibrationResult(nominal=robot, chains=fit.chains, anchor_points=anchors, distances=fit.a,
                               report=report, fit=fit)
    if holdout:
        report["heldout_passive_rms_rad"] = holdout_report(robot, result, fit_rows, held_rows)
    return result
