"""The calibration report's sections (the JSON of ``modular-pkm calibrate``) and its plausibility checks."""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from modular_pkm.calibration.fit import POLISH_SIGMA, FitResult
from modular_pkm.calibration.identification import RANK_RTOL, Gauge
from modular_pkm.calibration.noise import OUTLIER_SIGMAS
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.experiment.validation import predict_passive
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import KinematicModel
from modular_pkm.model.readings import CalibrationWarning
from modular_pkm.support.arrays import BoolArray, FloatArray

#: corrections beyond these are not assembly errors: wrong units, wrong robot or wrong columns
PLAUSIBLE_TRANSLATION = 0.05    # fraction of the mean anchor distance
PLAUSIBLE_ROTATION = 0.2        # rad


@dataclass(frozen=True)
class HeldOut:
    """Passive joints of the held-out poses predicted from their active ones, by the nominal
    and by the calibrated model (RMS in ``unit``, and the poses each failed on).

    >>> HeldOut(10, "rad", 1e-2, 1e-9, 0, 0).to_dict()["after"]
    1e-09
    """

    n_poses: int
    unit: str
    nominal_rms: float
    calibrated_rms: float
    nominal_failed: int
    calibrated_failed: int
    #: per held-out pose and passive joint: the calibrated model's error, its predicted std
    #: (:func:`.uncertainty.passive_reading_std`) and whether it is inside its 95 % interval
    errors: Optional[FloatArray] = field(default=None, repr=False)
    std: Optional[FloatArray] = field(default=None, repr=False)
    within: Optional[BoolArray] = field(default=None, repr=False)
    solved: Optional[BoolArray] = field(default=None, repr=False)     # (n,) poses the calibrated model solved

    @property
    def coverage(self) -> float:
        """Fraction of the solved held-out poses' passive errors inside their 95 % intervals
        (NaN without intervals or solved poses)."""
        if self.within is None:
            return float("nan")
        w = self.within if self.solved is None else self.within[self.solved]
        return float(np.mean(w)) if w.size else float("nan")

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"before": self.nominal_rms, "after": self.calibrated_rms,
                               "failed_before": self.nominal_failed, "failed_after": self.calibrated_failed,
                               "unit": self.unit, "n_poses": self.n_poses}
        if self.std is not None and self.errors is not None and self.within is not None:
            out.update(errors=self.errors.tolist(), std=self.std.tolist(), within_95=self.within.tolist(),
                       coverage_95=self.coverage, n_inside_95=int(np.sum(self.within)),
                       n_intervals=int(self.within.size if self.solved is None else self.within[self.solved].size),
                       note="errors: calibrated prediction minus reading per held-out pose and passive joint; "
                            "std: its predicted standard deviation (recommended covariance and reading noise); "
                            "within_95: |error| <= 1.96 std (about 95 % of them should be)")
        return out


@dataclass(frozen=True, eq=False)
class Outliers:
    """Poses whose whitened residual is beyond ``threshold_sigmas`` (``flagged_poses``:
    1-based numbers of the fit rows, the CSV's data rows; ``flagged_sigmas``: by how
    much), each pose's robust weight (``weights``, 1 = a good pose; None for the
    plain fit) and each pose's whitened residual norm in sigma (``residual_sigmas``,
    what is compared with the threshold; None when the residual is at round-off).

    >>> Outliers(4.03, (7,), (12.5,), None).to_dict()["flagged_poses"]
    [7]
    """

    threshold_sigmas: float
    flagged_poses: tuple[int, ...]
    flagged_sigmas: tuple[float, ...]
    weights: Optional[FloatArray]
    residual_sigmas: Optional[FloatArray] = None

    NOTE = ("pose numbers count the fit rows from 1 (the CSV's data rows); a flagged pose's "
            "whitened residual is beyond the threshold; robust weights < 1 reduced its influence")

    def to_dict(self) -> dict[str, Any]:
        return {"threshold_sigmas": self.threshold_sigmas, "flagged_poses": list(self.flagged_poses),
                "flagged_sigmas": list(self.flagged_sigmas),
                "weights": None if self.weights is None else self.weights.tolist(),
                "residual_sigmas": None if self.residual_sigmas is None else self.residual_sigmas.tolist(),
                "note": self.NOTE}


def warn_implausible(fit: FitResult, corr: Sequence[Mapping[str, Any]], a0: FloatArray, label: str) -> None:
    """Warn (CalibrationWarning) when the calibrated model moved further from the nominal than
    assembly errors can: a translation beyond :data:`PLAUSIBLE_TRANSLATION` of the mean
    anchor distance or a rotation beyond :data:`PLAUSIBLE_ROTATION`.

    >>> import warnings
    >>> fit = FitResult.__new__(FitResult); fit.a = np.array([0.8, 0.71, 0.71])
    >>> with warnings.catch_warnings(record=True) as seen:
    ...     warnings.simplefilter("always")
    ...     warn_implausible(fit, [{"dp_m": [0.0, 0.0, 0.0]}], np.array([0.71, 0.71, 0.71]), "m.csv")
    >>> print(seen[0].message)                  # a12 grew by 90 mm: not an assembly error
    m.csv: the calibration moved the model by up to 90 mm / 0.00 rad, more than assembly errors do;
    check the units (rad, m), the joint columns and the robot before using the result
    """
    t = max([abs(v) for c in corr for v in c.get("dv_m", c.get("dp_m"))] + [float(np.max(np.abs(fit.a - a0)))])
    w = max([abs(v) for c in corr for v in c.get("dw_rad", ())], default=0.0)
    if t > PLAUSIBLE_TRANSLATION * float(np.mean(a0)) or w > PLAUSIBLE_ROTATION:
        warnings.warn(f"{label}: the calibration moved the model by up to {t * 1e3:.0f} mm / {w:.2f} rad, "
                      "more than assembly errors do; check the units (rad, m), the joint columns and the "
                      "robot before using the result", CalibrationWarning, stacklevel=4)


def per_pose_rms(d: FloatArray, a: FloatArray) -> list[float]:
    """Each pose's RMS leg-end distance error (m) for distances d (m, k) against a (k,).

    >>> per_pose_rms(np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.3]]), np.ones(3))
    [0.0, 0.17320508075688776]
    """
    rms: list[float] = np.sqrt(np.mean((np.asarray(a)[None, :] - d) ** 2, axis=1)).tolist()
    return rms


def report_details(model: KinematicModel, fit: FitResult, gauge: Gauge, names: Sequence[str], a0: FloatArray,
                   chains0: Sequence[poe.Chain], per_leg: Sequence[Mapping[str, Any]], anchors: FloatArray,
                   r_struct: int, labels: Optional[Sequence[Mapping[str, Any]]] = None) -> dict[str, Any]:
    """The report's sections that are no field of :class:`~.result.CalibrationResult`: the
    fit's steps, ranks, singular values, gauge, anchors, per-pose errors and the
    corrections (``per_leg``: :func:`.corrections.frame_corrections`, with each parameter's
    resolution added). ``labels``: the layout's parameter labels, if already made.

    >>> result = mp.calibrate(paper_robot, mp.simulate(paper_robot, 50, seed=7).readings)
    >>> d = result.details
    >>> d["gauge"]["kind"], len(d["corrections"]), len(d["pose_rms_after_m"]), d["rank_generic_poses"]
    ('perimeter', 15, 50, 41)
    """
    layout = ParameterLayout(tuple(c.n for c in chains0))
    labels = labels or layout.labels([leg.name for leg in model.legs], [leg.joint_names for leg in model.legs])
    res_by_label = {(lb["leg"], lb["dyad"], lb["component"]): float(v) for lb, v in zip(labels, fit.resolution)}
    corrections = []
    n_per = [c.n + 1 for c in chains0]
    starts = np.concatenate([[0], np.cumsum(n_per)[:-1]])
    for leg, s0, n in zip(model.legs, starts, n_per):
        for entry in per_leg[s0:s0 + n]:
            comps = ("dv_x", "dv_y", "dv_z", "dw_x", "dw_y", "dw_z") if entry["dyad"] != "end" else ("dp_x", "dp_y", "dp_z")
            corrections.append({"leg": leg.name, **entry,
                                "resolution": [res_by_label[(leg.name, entry["dyad"], c)] for c in comps]})
    for k, nm in enumerate(names):
        corrections.append({"leg": None, "dyad": None, "distance": nm, "nominal_m": float(a0[k]),
                            "calibrated_m": float(fit.a[k]), "da_m": float(fit.a[k] - a0[k]),
                            "resolution": [float(fit.resolution[layout.n_frame + k])]})
    fi, fn = fit.initial, fit.final
    return {
        "robot": model.source,
        "step_halvings": fit.halvings,
        "step_norms": [float(v) for v in fit.step_norms],
        "rank_initial": int(fi["rank"]),
        "rank_generic_poses": int(r_struct),
        "scale_direction_gain": {"initial": fi["scale_gain"], "final": fn["scale_gain"]},
        "rank_note": ("rank/rank_initial: the stacked [J -I] (eq. 28) at the final/first model, gauge-free. "
                      "With angle readings only, the scale direction is seen only through the residual "
                      "(scale_direction_gain ~ relative residual): it counts at the nominal model and, with "
                      "noisy data, at the final one too; rank_gauged is what the pinned problem identifies."),
        "rank_tolerance": {"relative": RANK_RTOL, "absolute_final": fn["tolerance"],
                           "rule": "s > 1e-9 * s_max of A with rotation columns scaled by the length scale",
                           "length_scale_m": fit.length_scale},
        "singular_values": [float(v) for v in fn["singular_values"]],
        "singular_values_initial": [float(v) for v in fi["singular_values"]],
        "singular_values_gauged": [float(v) for v in fit.gauged_singular_values],
        "condition_number_ungauged": fn["condition_number"],
        "condition_number_ungauged_initial": fi["condition_number"],
        "gauge": gauge.describe(names),
        "anchor_points_m": anchors.tolist(),
        "pose_rms_before_m": per_pose_rms(_given(fit.d_initial), a0),
        "pose_rms_after_m": per_pose_rms(_given(fit.d_final), fit.a),
        "corrections": corrections,
        "corrections_note": ("total corrections (calibrated vs nominal, section 4.4). Only their combined "
                             "effect on leg-end distances is identified; resolution = squared component "
                             "of each parameter in the identified subspace (1: identified on its own, "
                             "0: not at all). The minimum-norm steps pick one representative."),
    }


def _given(d: Optional[FloatArray]) -> FloatArray:
    assert d is not None, "a fit records its distances at the first and the final model"
    return d


def gauged_condition_number(fit: FitResult) -> float:
    """``s_1 / s_r`` of the identifiable part of the problem as solved (gauge pinned: A N).

    >>> fit = FitResult.__new__(FitResult)
    >>> fit.gauged_singular_values, fit.gauged_rank = np.array([4.0, 2.0, 1e-20]), 2
    >>> gauged_condition_number(fit)
    2.0
    """
    s = fit.gauged_singular_values
    return float(s[0] / s[fit.gauged_rank - 1])


def flag_outliers(fit: FitResult) -> Outliers:
    """The poses whose whitened residual is beyond :data:`~.noise.OUTLIER_SIGMAS`, and the
    robust weights: the report's ``outliers``. Exact (simulated) readings leave a residual
    at round-off, not Gaussian noise: nothing is flagged then.

    >>> fit = FitResult.__new__(FitResult)
    >>> fit.sigma, fit.pose_t, fit.pose_weights = 1e-4, np.array([0.5, 9.0, 1.2]), None
    >>> flag_outliers(fit).flagged_poses
    (2,)
    """
    t = fit.pose_t if fit.pose_t is not None else np.zeros(0)
    noisy = not fit.sigma < POLISH_SIGMA
    bad = np.nonzero(t > OUTLIER_SIGMAS)[0] if noisy else np.zeros(0, dtype=int)
    return Outliers(threshold_sigmas=OUTLIER_SIGMAS, flagged_poses=tuple(int(i) + 1 for i in bad),
                    flagged_sigmas=tuple(float(t[i]) for i in bad),
                    weights=None if fit.pose_weights is None else np.asarray(fit.pose_weights, dtype=float),
                    residual_sigmas=np.asarray(t, dtype=float) if noisy and fit.pose_t is not None else None)


def holdout_report(nominal: KinematicModel, calibrated: KinematicModel, held: FloatArray,
                   std: Optional[FloatArray] = None) -> HeldOut:
    """Passive joints of held-out poses predicted from their active ones (nominal vs
    calibrated), each started from the working mode's home (:func:`modular_pkm.experiment.validation.validate`);
    ``std`` (n, passive joints): each calibrated prediction error's std, for its 95 % interval.

    >>> home = paper_robot.kin.mode.home_joints[None]
    >>> holdout_report(paper_robot.kin, paper_robot.kin, home)
    HeldOut(n_poses=1, unit='rad', nominal_rms=0.0, calibrated_rms=0.0, nominal_failed=0, calibrated_failed=0)
    """
    before = predict_passive(nominal, held)
    after = predict_passive(calibrated, held)
    if std is not None:
        after = after.with_intervals(std)
    return HeldOut(n_poses=int(held.shape[0]), unit=before.unit, nominal_rms=before.rms, calibrated_rms=after.rms,
                   nominal_failed=before.failed, calibrated_failed=after.failed, errors=after.errors, std=after.std,
                   within=after.within, solved=after.ok)
