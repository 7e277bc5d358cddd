"""The robot-level calibration procedure: readings -> gauge -> fit -> checks -> :class:`~.result.CalibrationResult`."""
from __future__ import annotations

import math
import os
import warnings
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from modular_pkm.calibration.corrections import frame_corrections, place_anchors
from modular_pkm.calibration.fit import DEFAULT_MAX_ITER, FitResult, fit_chains, fit_map
from modular_pkm.calibration.identification import RANK_RTOL, Gauge, choose_gauge, gauged_rank, structural_rank
from modular_pkm.calibration.linearisation import Linearisation, nominal_linearisation
from modular_pkm.calibration.noise import ROBUST_LOSSES, joint_noise
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.calibration.pose_rows import streams
from modular_pkm.calibration.prior import Prior, tolerance_prior
from modular_pkm.calibration.report import (
    flag_outliers,
    gauged_condition_number,
    holdout_report,
    report_details,
    warn_implausible,
)
from modular_pkm.calibration.result import CalibrationResult
from modular_pkm.calibration.trust import TrustCheck, trust_checks
from modular_pkm.calibration.uncertainty import data_covariance, fit_uncertainty, passive_reading_std
from modular_pkm.io.measurements import read_readings
from modular_pkm.kinematics.modes import as_robot, with_geometry, with_readings_mode
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import ModelLike, anchor_distances, anchor_pair_names, as_model
from modular_pkm.model.readings import CalibrationWarning, check_measurements, count_distinct_rows
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.blas import single_threaded_blas
from modular_pkm.support.errors import MeasurementError, UserError
from modular_pkm.support.memory import require_memory

#: bytes a fitted pose takes at calibrate()'s peak, the fit's rows kept (the plain method, and the MAP
#: fit up to STREAM_POSES; 50,000 poses: 579 MB traced) and streamed (the MAP fit beyond; the slope
#: from 10,000 to 50,000 poses: 680 B); a size beyond what the machine has is refused before any work
DENSE_BYTES_PER_POSE = 12_000.0
STREAMED_BYTES_PER_POSE = 1_000.0

#: A measured anchor distance outside this range (m) is a typo, not a robot.
KNOWN_DISTANCE_RANGE_M = (1e-3, 100.0)

#: ``prior``: the catalogue's assembly tolerances, none (the paper's plain method), or tolerances
#: in the catalogue's form ({'rotary_actuator': {'position': m, 'angle': rad, ...}, ...})
PriorChoice = Union[str, Mapping[str, Any]]


def known_distance_dict(known: Optional[Mapping[Any, Any]], names: Sequence[str]) -> dict[int, float]:
    """{pair index: metres} from {'a12': 0.71, ...} (or pair index keys), each checked to be a
    length in :data:`KNOWN_DISTANCE_RANGE_M`.

    >>> known_distance_dict({"a23": 0.712}, ["a12", "a23", "a31"])
    {1: 0.712}
    >>> known_distance_dict({"a13": 0.7}, ["a12", "a23", "a31"])
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: known_distances: unknown anchor distance 'a13'; use one of a12, a23, a31
    """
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


@single_threaded_blas()
def check_max_iter(max_iter: Any) -> int:
    """``max_iter`` if it is a whole number of iterations >= 1, else the UserError the
    command line shows for ``--max-iter``.

    >>> check_max_iter(0)
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: --max-iter: must be at least 1, got 0
    """
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise UserError(f"--max-iter: must be at least 1, got {max_iter!r}")
    return int(max_iter)


def calibrate(robot: ModelLike, readings: Any, *, known_distances: Optional[Mapping[str, float]] = None,
              holdout: int = 0, max_iter: int = DEFAULT_MAX_ITER, noise: Union[None, float, str, Mapping[str, float]] = None,
              prior: PriorChoice = "catalogue", robust: str = "cauchy",
              label: Optional[str] = None) -> CalibrationResult:
    """Calibrate ``robot`` (a loaded nominal Robot, its kinematic model, or its URDF path) from joint
    readings: an (m, N) array in ``robot.joint_names`` order, or the path of a
    measurement CSV (read with the robot's checks, :func:`~modular_pkm.io.measurements.read_readings`).

    ``known_distances``: {'a12': m, ...} pins the scale by measured anchor
    distances; otherwise the nominal perimeter pins it (all-revolute robots)
    or nothing does (scale observable through prismatic joints).
    ``holdout``: the last K poses are left out of the fit and their passive
    joints predicted through the forward displacement of the nominal and of
    the calibrated robot (``result.heldout``).

    Estimator (:mod:`.noise`, :mod:`.prior`, :func:`.fit.fit_map`): by default the
    errors-in-variables MAP fit -- each pose whitened by the noise its readings
    induce, the modules' assembly tolerances (``prior='catalogue'``, or a
    tolerances dict) as a Gaussian prior, a robust loss (``robust`` 'cauchy',
    'huber' or 'none') -- with the reading noise ``noise`` (rad, m) given or
    estimated; given per joint or kind, ``'active=1e-5,passive=1e-4'`` or
    ``{'leg1_q3': 2e-4, ...}`` (:func:`.noise.joint_noise`), each pose is whitened by
    the noise of its own joints.  ``prior='none'``: the paper's plain least squares (eq. 28-30).
    Either way the result is checked (:mod:`.trust`); a degenerate fit has
    ``converged`` False and the reason in ``result.reason``.

    Raises UserError for input that cannot be calibrated; warns
    (CalibrationWarning) for doubtful input, naming ``label`` (default: the CSV's
    path, else 'measurements'). The calibrated model keeps the nominal robot's
    working mode (the readings are the machine's, in that mode).

    Table I errors, 42 exact readings: the fit converges to round-off and the
    calibrated model predicts the passive joints of 8 held-out poses exactly.

    >>> sim = mp.simulate(paper_robot, 50, seed=0)
    >>> result = mp.calibrate(paper_robot, sim.readings, holdout=8)
    >>> result
    CalibrationResult('paper_rrrs': converged; RMS ... m after 4 iterations, rank 41 of 66, 42 poses,
                      reading noise ... (estimated))
    >>> bool(result.rms < 1e-12), bool(result.heldout.calibrated_rms < 1e-9 < result.heldout.nominal_rms)
    (True, True)

    The perimeter gauge keeps the nominal perimeter; the true robot's distances are 2 mm longer each:

    >>> float(np.round(result.distances.sum() - result.nominal_distances.sum(), 12))
    0.0
    """
    robot = as_robot(robot)              # a Robot, a model, or a URDF path
    check_max_iter(max_iter)
    if isinstance(readings, (str, os.PathLike)):
        label = str(readings) if label is None else label
        readings = read_readings(readings, robot)
    label = "measurements" if label is None else label
    M = check_measurements(robot, readings, label)
    robot = with_readings_mode(robot, M)      # a mode only guessed by the search yields to the readings'
    nominal = as_model(robot)
    k = len(nominal.legs)
    if k != 3:
        raise UserError(f"{nominal.source}: calibration needs three legs, the robot has {k}")
    noise_spec = noise
    noise, joint_scale = joint_noise(noise, list(nominal.joint_names), nominal.active_mask, nominal.revolute_mask)
    if robust not in ROBUST_LOSSES:
        raise UserError(f"--robust {robust}: choose from {', '.join(ROBUST_LOSSES)}")
    m_all = M.shape[0]
    holdout = int(holdout)
    if holdout < 0 or holdout >= m_all:
        raise UserError(f"holdout={holdout}: must be between 0 and the number of poses minus one ({m_all - 1})")
    fit_rows, held_rows = M[:m_all - holdout], M[m_all - holdout:]
    m = fit_rows.shape[0]
    plain = isinstance(prior, str) and prior == "none"
    require_memory(label, m, STREAMED_BYTES_PER_POSE if streams(m) and not plain else DENSE_BYTES_PER_POSE, "pose",
                   advice="calibrate from a subset of the poses (beyond a few thousand spread over the "
                          "workspace they add little)" + ("" if not plain else "; or the default --prior, "
                                                          "whose fit streams its rows"), kind=MeasurementError)
    Qs = [fit_rows[:, sl] for sl in nominal.joint_slices]
    chains0 = nominal.chains
    names = anchor_pair_names(k)
    a0 = anchor_distances(nominal)
    if isinstance(prior, str) and prior not in ("catalogue", "none"):
        raise UserError(f"--prior {prior}: choose 'catalogue' (module tolerances) or 'none' (the paper's method)")
    # the tolerances also bound the corrections of a plain fit (trust checks)
    tol_prior = tolerance_prior(nominal, prior if isinstance(prior, dict) else None)

    # the MAP fit's first linearisation also gives the gauge's scale visibility
    # (not when the fit streams its rows: it makes them block by block, :mod:`.pose_rows`)
    start = None if plain or streams(m) else nominal_linearisation(chains0, a0, Qs)
    gauge = choose_gauge(chains0, Qs, a0, known_distance_dict(known_distances, names),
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
                      stacklevel=3)

    fit, rank0 = _run_fit(plain, chains0, a0, Qs, gauge, tol_prior, noise, robust, max_iter, start, joint_scale)
    if fit.gauged_rank < r_struct:
        warnings.warn(f"{label}: these poses identify only {fit.gauged_rank} of the {r_struct} parameter "
                      "combinations generic poses would; spread the poses over the workspace",
                      CalibrationWarning, stacklevel=3)
    corrections = frame_corrections(chains0, fit.chains)
    checks = trust_checks(fit, chains0, a0, Qs, prior=tol_prior, noise=noise, rank_initial=rank0,
                          leg_names=[leg.name for leg in nominal.legs], corrections=corrections, gauge=gauge,
                          joint_names=[n for leg in nominal.legs for n in leg.joint_names], joint_scale=joint_scale,
                          active=nominal.active_mask)
    if plain:
        _plain_uncertainty(fit, checks, Qs, gauge, noise)
    split = next((c.figures.get("kinds_differ") for c in checks if c.name == "noise"), None)
    if split:                       # passive-only noise, say: the fit is sound, its weights and intervals are not
        warnings.warn(f"{label}: {split}", CalibrationWarning, stacklevel=3)
    warn_implausible(fit, corrections, a0, label)
    try:
        anchors = place_anchors(nominal.anchor_points, fit.a)
    except UserError as err:        # the distances form no triangle: a failed fit, not a user error
        checks.append(TrustCheck("anchors", False, str(err)))
        anchors = np.asarray(nominal.anchor_points, dtype=float)
    labels = ParameterLayout(tuple(c.n for c in chains0)).labels([leg.name for leg in nominal.legs],
                                                                [leg.joint_names for leg in nominal.legs])
    details = report_details(nominal, fit, gauge, names, a0, chains0, corrections, anchors, r_struct, labels=labels)
    details["estimator"] = describe_estimator(plain, tol_prior, noise, robust)
    if joint_scale is not None and noise is not None:
        details["estimator"]["noise"]["per_joint"] = dict(zip(nominal.joint_names, (noise * joint_scale).tolist()))
        details["estimator"]["noise"]["stated"] = str(noise_spec)
    failures = [(c.name, c.text) for c in checks if not c.ok]
    try:
        model = with_geometry(nominal, chains=fit.chains, anchor_points=anchors, source=f"{nominal.source} (calibrated)")
    except UserError as exc:     # the calibrated robot cannot reach its home in the machine's mode
        model = nominal.replace(chains=fit.chains, anchor_points=anchors, source=f"{nominal.source} (calibrated)")
        failures.append(("working_mode", str(exc).split(": ", 1)[-1]))
    reason = fit.reason
    if failures:
        why = "; ".join(text for _, text in failures)
        reason = f"not trustworthy: {why}" if fit.converged else f"{fit.reason}; {why}"
    uncertainty = fit_uncertainty(fit, fit.chains, Qs, labels, names, passive=~np.asarray(nominal.active_mask))
    heldout = None
    if holdout and not any(name == "anchors" for name, _ in failures):
        assert uncertainty.covariance_recommended is not None
        std = passive_reading_std(model, held_rows, uncertainty.covariance_recommended, uncertainty.sigma, joint_scale)
        heldout = holdout_report(nominal, model, held_rows, std=std)
    return CalibrationResult(
        nominal=robot, model=model, fit=fit, converged=bool(fit.converged) and not failures, reason=reason,
        distance_names=tuple(names), distances=np.asarray(fit.a, dtype=float), nominal_distances=a0,
        rms_history=tuple(float(v) for v in fit.rms_history), n_poses=int(m), n_heldout=holdout,
        n_parameters=ParameterLayout(tuple(c.n for c in chains0)).n, rank=int(fit.final["rank"]),
        rank_gauged=int(fit.gauged_rank), condition_number=gauged_condition_number(fit),
        observability_index=float(fit.final["observability_index"]),
        uncertainty=uncertainty, trust_checks=tuple(checks),
        failed_checks=tuple(name for name, _ in failures), outliers=flag_outliers(fit), heldout=heldout,
        details=details)


def _run_fit(plain: bool, chains0: Sequence[poe.Chain], a0: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
             prior: Prior, noise: Optional[float], robust: str, max_iter: int,
             start: Optional[Linearisation] = None,
             joint_scale: Optional[FloatArray] = None) -> tuple[FitResult, int]:
    """(fit, gauge-fixed rank at the nominal model): the paper's plain iteration or the MAP fit
    (``start``: its first linearisation, :func:`.fit.nominal_linearisation`; ``joint_scale``:
    the joints' relative noise)."""
    if plain:
        return fit_chains(chains0, a0, Qs, gauge, max_iter=max_iter), gauged_rank(chains0, a0, Qs, gauge)
    fit = fit_map(chains0, a0, Qs, gauge, prior=prior, noise=noise, robust=robust, max_iter=max_iter, start=start,
                  joint_scale=joint_scale)
    return fit, fit.gauged_rank_initial


def _plain_uncertainty(fit: FitResult, checks: Sequence[TrustCheck], Qs: Sequence[FloatArray], gauge: Gauge,
                       noise: Optional[float]) -> None:
    """Noise level and covariance for a plain fit (which computes neither): the trust check's
    whitened estimate (or the stated noise) and sigma^2 (B^T B)^+ at the final model."""
    fit.sigma = noise if noise is not None else float(next(c.figures["sigma"] for c in checks if c.name == "noise"))
    fit.sigma_given = noise is not None
    cov = data_covariance(fit.chains, fit.a, Qs, gauge, fit.sigma, RANK_RTOL)
    fit.covariance = fit.covariance_data = fit.covariance_sandwich = cov     # an unbiased estimator: one covariance


def describe_estimator(plain: bool, prior: Prior, noise: Optional[float], robust: str) -> dict[str, Any]:
    """The report's ``estimator`` section: which fit ran, with what noise, prior and loss.

    >>> describe_estimator(True, None, None, "cauchy")["kind"]
    'plain'
    """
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
