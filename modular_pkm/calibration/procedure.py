"""The robot-level calibration procedure: readings -> gauge -> fit -> report -> result."""
from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from ..blas import single_threaded_blas
from ..errors import UserError, file_error
from ..model import KinematicModel, ModelLike, anchor_distances, anchor_pair_names, as_model
from ..robot import Robot, with_kinematics, write_robot
from .fit import DEFAULT_MAX_ITER, FitResult, fit_chains, frame_corrections, place_anchors
from .identification import choose_gauge, structural_rank
from .readings import CalibrationWarning, check_measurements, count_distinct_rows
from .report import build_report, holdout_report, warn_implausible


#: A measured anchor distance outside this range (m) is a typo, not a robot.
KNOWN_DISTANCE_RANGE_M = (1e-3, 100.0)


def _known_distance_dict(known, names) -> dict:
    """{pair index: metres} from {'a12': 0.71, ...} (or pair index keys)."""
    out = {}
    for key, val in (known or {}).items():
        k = names.index(key) if key in names else (int(key) if isinstance(key, int) else None)
        if k is None or not 0 <= k < len(names):
            raise UserError(f"unknown anchor distance {key!r}: use one of {', '.join(names)}")
        v = float(val)
        lo, hi = KNOWN_DISTANCE_RANGE_M
        if not (math.isfinite(v) and lo <= v <= hi):
            raise UserError(f"known distance {key} = {val!r} m: must be a length between {lo:g} m and {hi:g} m")
        out[k] = v
    return out


@dataclass
class CalibrationResult:
    """A calibration: the calibrated kinematic ``model`` (in memory, with the nominal
    robot's working mode), the ``report`` (the JSON of ``modular-pkm calibrate``),
    the ``fit`` and the ``nominal`` robot it came from."""

    nominal: ModelLike
    model: KinematicModel
    distances: np.ndarray
    report: dict
    fit: FitResult
    _robot: Optional[Robot] = field(default=None, repr=False)

    @property
    def converged(self) -> bool:
        return bool(self.report["converged"])

    @property
    def chains(self) -> list:
        """The calibrated legs as local-POE chains."""
        return self.model.chains

    @property
    def anchor_points(self) -> np.ndarray:
        """The calibrated anchors p''_i (k,3)."""
        return self.model.anchor_points

    @property
    def robot(self) -> Robot:
        """The calibrated :class:`~modular_pkm.robot.Robot`, built in memory from the
        nominal one (its URDF with the calibrated joint origins; nothing is written)."""
        if self._robot is None:
            if not isinstance(self.nominal, Robot):
                raise TypeError("the calibrated Robot needs a nominal Robot (with its URDF); use .model")
            self._robot = with_kinematics(self.nominal, self.model)
        return self._robot

    def write(self, path, force: bool = False, out=None) -> Path:
        """Write the calibrated URDF + sidecar (only the affected origins change; the
        sidecar keeps the working mode), atomically or into the
        :class:`~modular_pkm.outputs.OutputSet` ``out``.

        Refuses (UserError) when the calibration did not converge, unless ``force``.
        """
        if not self.converged and not force:
            raise UserError(f"{path}: not written: the calibration did not converge ({self.report['reason']})")
        return write_robot(self.robot, path, note=f"calibrated from {self.report['n_poses_fit']} poses", out=out)

    def write_report(self, path, out=None) -> Path:
        """Write the JSON report, atomically or into the OutputSet ``out``."""
        from ..outputs import joined
        from ..sidecar import sidecar_path
        nominal = getattr(self.nominal, "urdf_path", None)       # None: calibrated from a model
        inputs = [nominal, sidecar_path(nominal)] if nominal is not None else []
        with joined(out, inputs=inputs) as o:
            o.write_text(path, json.dumps(self.report, indent=2) + "\n")
        return Path(path)


@single_threaded_blas()
def calibrate(robot: ModelLike, measurements, known_distances=None, holdout: int = 0,
              max_iter: int = DEFAULT_MAX_ITER, label: str = "measurements") -> CalibrationResult:
    """Calibrate ``robot`` (a loaded nominal Robot, or its kinematic model) from joint
    readings (m, N) in ``robot.joint_names`` order.

    ``known_distances``: {'a12': m, ...} pins the scale by measured anchor
    distances; otherwise the nominal perimeter pins it (all-revolute robots)
    or nothing does (scale observable through prismatic joints).
    ``holdout``: the last K poses are left out of the fit and their passive
    joints predicted through the forward displacement of the nominal and of
    the calibrated robot.  Raises UserError for input that cannot be
    calibrated; warns (CalibrationWarning) for doubtful input. The calibrated
    model keeps the nominal robot's working mode (the readings are the
    machine's, in that mode).
    """
    nominal = as_model(robot)
    M = check_measurements(nominal, measurements, label)
    k = len(nominal.legs)
    if k != 3:
        raise UserError(f"{nominal.source}: calibration needs three legs, the robot has {k}")
    m_all = M.shape[0]
    holdout = int(holdout)
    if holdout < 0 or holdout >= m_all:
        raise UserError(f"holdout {holdout}: must be between 0 and the number of poses minus one ({m_all - 1})")
    fit_rows, held_rows = M[:m_all - holdout], M[m_all - holdout:]
    m = fit_rows.shape[0]
    Qs = [fit_rows[:, sl] for sl in nominal.joint_slices]
    chains0 = nominal.chains
    names = anchor_pair_names(k)
    a0 = anchor_distances(nominal)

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
    anchors = place_anchors(nominal.anchor_points, fit.a)
    report = build_report(nominal, fit, gauge, names, a0, chains0, corrections, anchors, m, r_struct, holdout)
    model = nominal.replace(chains=fit.chains, anchor_points=anchors, source=f"{nominal.source} (calibrated)")
    result = CalibrationResult(nominal=robot, model=model, distances=fit.a, report=report, fit=fit)
    if holdout:
        report["heldout_passive_rms_rad"] = holdout_report(nominal, model, held_rows)
    return result
