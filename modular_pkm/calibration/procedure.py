"""The robot-level calibration procedure: readings -> gauge -> fit -> report -> result."""
from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from modular_pkm.calibration.error_model import ParameterLayout
from modular_pkm.calibration.fit import (
    DEFAULT_MAX_ITER,
    POLISH_SIGMA,
    FitResult,
    fit_chains,
    fit_map,
    frame_corrections,
    nominal_linearisation,
    place_anchors,
)
from modular_pkm.calibration.identification import RANK_RTOL, choose_gauge, gauged_rank, structural_rank
from modular_pkm.calibration.noise import ROBUST_LOSSES
from modular_pkm.calibration.prior import tolerance_prior
from modular_pkm.calibration.report import build_report, holdout_report, warn_implausible
from modular_pkm.calibration.trust import trust_checks
from modular_pkm.calibration.uncertainty import data_covariance, uncertainty_report
from modular_pkm.kinematics.modes import with_geometry, with_readings_mode
from modular_pkm.model.kinematic_model import KinematicModel, ModelLike, anchor_distances, anchor_pair_names, as_model
from modular_pkm.model.readings import CalibrationWarning, check_measurements, count_distinct_rows
from modular_pkm.model.robot import Robot, with_kinematics, write_robot
from modular_pkm.support.blas import single_threaded_blas
from modular_pkm.support.errors import UserError

#: A measured anchor distance outside this range (m) is a typo, not a robot.
KNOWN_DISTANCE_RANGE_M = (1e-3, 100.0)


def _known_distance_dict(known, names) -> dict:
    """{pair index: metres} from {'a12': 0.71, ...} (or pair index keys)."""
    out = {}
    for key, val in (known or {}).items():
        k = names.index(key) if key in names else (int(key) if isinstance(key, int) else None)
        if k is None or not 0 <= k < len(names):
            raise UserError(f"known_distances: unknown anchor distance {key!r}; use one of {', '.join(names)}")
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
        """The calibrated :class:`~modular_pkm.model.robot.Robot`, built in memory from the
        nominal one (its URDF with the calibrated joint origins; nothing is written)."""
        if self._robot is None:
            if not isinstance(self.nominal, Robot):
                raise TypeError("the calibrated Robot needs a nominal Robot (with its URDF); use .model")
            self._robot = with_kinematics(self.nominal, self.model)
        return self._robot

    def write(self, path, force: bool = False, out=None, measurements=None) -> Path:
        """Write the calibrated URDF + sidecar (only the affected origins change; the
        sidecar keeps the working mode), atomically or into the
        :class:`~modular_pkm.io.outputs.OutputSet` ``out``.

        ``measurements``: the file the readings came from, named in the URDF's header.
        Refuses (UserError) when the calibration did not converge, unless ``force``.
        """
        if not self.converged and not force:
            raise UserError(f"{path}: not written: the calibration did not converge ({self.report['reason']})")
        of = f" of {Path(measurements).name}" if measurements else ""
        return write_robot(self.robot, path, note=f"calibrated from {self.report['n_poses_fit']} poses{of}", out=out)

    def write_report(self, path, out=None) -> Path:
        """Write the JSON report, atomically or into the OutputSet ``out``."""
        from modular_pkm.io.outputs import joined
        from modular_pkm.io.sidecar import sidecar_path
        nominal = getattr(self.nominal, "urdf_path", None)       # None: calibrated from a model
        inputs = [nominal, sidecar_path(nominal)] if nominal is not None else []
        with joined(out, inputs=inputs) as o:
            o.write_text(path, json.dumps(self.report, indent=2) + "\n")
        return Path(path)


@single_threaded_blas()
def calibrate(robot: ModelLike, measurements, known_distances=None, holdout: int = 0,
              max_iter: int = DEFAULT_MAX_ITER, label: str = "measurements", noise: Optional[float] = None,
              prior="catalogue", robust: str = "cauchy") -> CalibrationResult:
    """Calibrate ``robot`` (a loaded nominal Robot, or its kinematic model) from joint
    readings (m, N) in ``robot.joint_names`` order.

    ``known_distances``: {'a12': m, ...} pins the scale by measured anchor
    distances; otherwise the nominal perimeter pins it (all-revolute robots)
    or nothing does (scale observable through prismatic joints).
    ``holdout``: the last K poses are left out of the fit and their passive
    joints predicted through the forward displacement of the nominal and of
    the calibrated robot.

    Estimator (:mod:`.noise`, :mod:`.prior`, :func:`.fit.fit_map`): by default the
    errors-in-variables MAP fit -- each pose whitened by the noise its readings
    induce, the modules' assembly tolerances (``prior='catalogue'``, or a
    tolerances dict) as a Gaussian prior, a robust loss (``robust`` 'cauchy',
    'huber' or 'none') -- with the reading noise ``noise`` (rad, m) given or
    estimated.  ``prior='none'``: the paper's plain least squares (eq. 28-30).
    Either way the result is checked (:mod:`.trust`); a degenerate fit has
    ``converged`` False and the reason in the report.

    Raises UserError for input that cannot be calibrated; warns
    (CalibrationWarning) for doubtful input. The calibrated model keeps the
    nominal robot's working mode (the readings are the machine's, in that mode).
    """
    M = check_measurements(robot, measurements, label)
    robot = with_readings_mode(robot, M)      # a mode only guessed by the search yields to the readings'
    nominal = as_model(robot)
    k = len(nominal.legs)
    if k != 3:
        raise UserError(f"{nominal.source}: calibration needs three legs, the robot has {k}")
    if noise is not None and not (math.isfinite(float(noise)) and float(noise) > 0):
        raise UserError(f"--noise {noise}: must be a positive reading noise in rad (m for prismatic joints)")
    if robust not in ROBUST_LOSSES:
        raise UserError(f"--robust {robust}: choose from {', '.join(ROBUST_LOSSES)}")
    m_all = M.shape[0]
    holdout = int(holdout)
    if holdout < 0 or holdout >= m_all:
        raise UserError(f"holdout={holdout}: must be between 0 and the number of poses minus one ({m_all - 1})")
    fit_rows, held_rows = M[:m_all - holdout], M[m_all - holdout:]
    m = fit_rows.shape[0]
    Qs = [fit_rows[:, sl] for sl in nominal.joint_slices]
    chains0 = nominal.chains
    names = anchor_pair_names(k)
    a0 = anchor_distances(nominal)
    if isinstance(prior, str) and prior not in ("catalogue", "none"):
        raise UserError(f"--prior {prior}: choose 'catalogue' (module tolerances) or 'none' (the paper's method)")
    # the tolerances also bound the corrections of a plain fit (trust checks)
    tol_prior = tolerance_prior(nominal, prior if isinstance(prior, dict) else None)

    plain = isinstance(prior, str) and prior == "none"
    # the MAP fit's first linearisation also gives the gauge's scale visibility
    start = None if plain else nominal_linearisation(chains0, a0, Qs)
    gauge = choose_gauge(chains0, Qs, a0, _known_distance_dict(known_distances, names),
                         rows=None if start is None else start.distance_rows)
    r_struct = structural_rank(chains0, a0, gauge, Qs)
    n_distinct = count_distinct_rows(fit_rows)
    if 3 * n_distinct <= r_struct:
        raise UserError.at(label, f"{n_distinct} distinct poses give {3 * n_distinct} distance equations for "
                                f"{r_struct} identifiable parameters; measure at least {r_struct // 3 + 1} "
                                f"distinct poses (2-3 times that is better)")
    if n_distinct < r_struct:
        warnings.warn(f"{label}: only {n_distinct} distinct poses for {r_struct} identifiable parameters; "
                      f"the fit has little redundancy: measure {r_struct} poses or more", CalibrationWarning,
                      stacklevel=2)

    fit, rank0 = _run_fit(plain, chains0, a0, Qs, gauge, tol_prior, noise, robust, max_iter, start)
    if fit.gauged_rank < r_struct:
        warnings.warn(f"{label}: these poses identify only {fit.gauged_rank} of the {r_struct} parameter "
                      "combinations generic poses would; spread the poses over the workspace",
                      CalibrationWarning, stacklevel=2)
    corrections = frame_corrections(chains0, fit.chains)
    checks = trust_checks(fit, chains0, a0, Qs, prior=tol_prior, noise=noise, rank_initial=rank0,
                          leg_names=[leg.name for leg in nominal.legs], corrections=corrections)
    if plain:
        _plain_uncertainty(fit, checks, Qs, gauge, noise)
    warn_implausible(fit, corrections, a0, label)
    try:
        anchors = place_anchors(nominal.anchor_points, fit.a)
    except UserError as err:        # the distances form no triangle: a failed fit, not a user error
        checks.append({"check": "anchors", "ok": False, "text": str(err)})
        anchors = np.asarray(nominal.anchor_points, dtype=float)
    labels = ParameterLayout(tuple(c.n for c in chains0)).labels([leg.name for leg in nominal.legs],
                                                                [leg.joint_names for leg in nominal.legs])
    report = build_report(nominal, fit, gauge, names, a0, chains0, corrections, anchors, m, r_struct, holdout,
                          labels=labels)
    report.update(estimator=describe_estimator(plain, tol_prior, noise, robust), trust_checks=checks,
                  uncertainty=uncertainty_report(fit, fit.chains, Qs, labels, names),
                  outliers=outlier_report(fit))
    failures = [c for c in checks if not c["ok"]]
    if failures:
        why = "; ".join(c["text"] for c in failures)
        report.update(converged=False, failed_checks=[c["check"] for c in failures],
                      reason=f"not trustworthy: {why}" if fit.converged else f"{fit.reason}; {why}")
    try:
        model = with_geometry(nominal, chains=fit.chains, anchor_points=anchors, source=f"{nominal.source} (calibrated)")
    except UserError as exc:     # the calibrated robot cannot reach its home in the machine's mode
        model = nominal.replace(chains=fit.chains, anchor_points=anchors, source=f"{nominal.source} (calibrated)")
        failures.append({"check": "working_mode", "ok": False, "text": str(exc).split(": ", 1)[-1]})
        report.update(converged=False, failed_checks=[c["check"] for c in failures],
                      reason=f"not trustworthy: {failures[-1]['text']}")
    result = CalibrationResult(nominal=robot, model=model, distances=fit.a, report=report, fit=fit)
    if holdout and not any(c["check"] == "anchors" for c in failures):
        report["heldout_passive_rms_rad"] = holdout_report(nominal, model, held_rows)
    return result


def _run_fit(plain, chains0, a0, Qs, gauge, prior, noise, robust, max_iter, start=None):
    """(fit, gauge-fixed rank at the nominal model): the paper's plain iteration or the MAP fit
    (``start``: its first linearisation, :func:`.fit.nominal_linearisation`)."""
    if plain:
        return fit_chains(chains0, a0, Qs, gauge, max_iter=max_iter), gauged_rank(chains0, a0, Qs, gauge)
    fit = fit_map(chains0, a0, Qs, gauge, prior=prior, noise=noise, robust=robust, max_iter=max_iter, start=start)
    return fit, fit.gauged_rank_initial


def _plain_uncertainty(fit, checks, Qs, gauge, noise) -> None:
    """Noise level and covariance for a plain fit (which computes neither): the trust check's
    whitened estimate (or the stated noise) and sigma^2 (B^T B)^+ at the final model."""
    fit.sigma = noise if noise is not None else next(c["sigma"] for c in checks if c["check"] == "noise")
    fit.sigma_given = noise is not None
    fit.covariance = fit.covariance_data = data_covariance(fit.chains, fit.a, Qs, gauge, fit.sigma, RANK_RTOL)


def describe_estimator(plain: bool, prior, noise, robust) -> dict:
    if plain:
        return {"kind": "plain", "text": "the paper's least squares on leg-end distance errors (eq. 28-30), "
                                         "no noise model, no prior (--prior none)"}
    return {"kind": "map", "noise": {"sigma": noise, "given": noise is not None},
            "weighting": "each pose whitened by the covariance its reading noise induces (J_q J_q^T)",
            "prior": {"kind": "catalogue tolerances", "sources": prior.sources},
            "robust_loss": robust,
            "text": ("errors-in-variables MAP: pose residuals whitened by J_q J_q^T, assembly-tolerance prior "
                     f"from the catalogue, {robust} robust loss, noise "
                     + (f"given {noise:g}" if noise is not None else "estimated"))}


def outlier_report(fit) -> dict:
    """Poses whose whitened residual is beyond OUTLIER_SIGMAS (1-based pose numbers of the fit rows)."""
    from modular_pkm.calibration.noise import OUTLIER_SIGMAS
    t = fit.pose_t
    if t is None:
        t = np.zeros(0)
    # exact (simulated) readings: the residual is round-off, not Gaussian noise; nothing to flag
    bad = np.nonzero(t > OUTLIER_SIGMAS)[0] if not fit.sigma < POLISH_SIGMA else np.zeros(0, dtype=int)
    return {"threshold_sigmas": OUTLIER_SIGMAS, "flagged_poses": [int(i) + 1 for i in bad],
            "flagged_sigmas": [float(t[i]) for i in bad],
            "weights": None if fit.pose_weights is None else [float(v) for v in fit.pose_weights],
            "note": "pose numbers count the fit rows from 1 (the CSV's data rows); a flagged pose's "
                    "whitened residual is beyond the threshold; robust weights < 1 reduced its influence"}
