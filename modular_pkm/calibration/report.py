"""The calibration report (the JSON of ``modular-pkm calibrate``) and its plausibility checks."""
from __future__ import annotations

import warnings

import numpy as np

from modular_pkm.calibration.error_model import ParameterLayout
from modular_pkm.calibration.fit import FitResult
from modular_pkm.calibration.identification import RANK_RTOL
from modular_pkm.model.kinematic_model import KinematicModel
from modular_pkm.model.readings import CalibrationWarning

#: corrections beyond these are not assembly errors: wrong units, wrong robot or wrong columns
PLAUSIBLE_TRANSLATION = 0.05    # fraction of the mean anchor distance
PLAUSIBLE_ROTATION = 0.2        # rad


def warn_implausible(fit: FitResult, corr, a0, label) -> None:
    """Warn when the calibrated model moved further from the nominal than assembly errors can."""
    t = max([abs(v) for c in corr for v in c.get("dv_m", c.get("dp_m"))] + [float(np.max(np.abs(fit.a - a0)))])
    w = max(abs(v) for c in corr for v in c.get("dw_rad", ()))
    if t > PLAUSIBLE_TRANSLATION * float(np.mean(a0)) or w > PLAUSIBLE_ROTATION:
        warnings.warn(f"{label}: the calibration moved the model by up to {t * 1e3:.0f} mm / {w:.2f} rad, "
                      "more than assembly errors do; check the units (rad, m), the joint columns and the "
                      "robot before using the result", CalibrationWarning, stacklevel=3)


def _per_pose_rms(d, a) -> list:
    return np.sqrt(np.mean((np.asarray(a)[None, :] - d) ** 2, axis=1)).tolist()


def build_report(model: KinematicModel, fit: FitResult, gauge, names, a0, chains0, per_leg, anchors, m, r_struct, holdout,
                 labels=None):
    """The report's fit, rank, gauge and corrections sections; ``labels``: the layout's
    parameter labels, if already made."""
    layout = ParameterLayout(tuple(c.n for c in chains0))
    labels = labels or layout.labels([leg.name for leg in model.legs], [leg.joint_names for leg in model.legs])
    res_by_label = {(lb["leg"], lb["dyad"], lb["component"]): float(v) for lb, v in zip(labels, fit.resolution)}
    corrections = []
    n_per = [c.n + 1 for c in chains0]
    starts = np.concatenate([[0], np.cumsum(n_per)[:-1]])
    for leg, s0, n in zip(model.legs, starts, n_per):
        for entry in per_leg[s0:s0 + n]:
            comps = ("dv_x", "dv_y", "dv_z", "dw_x", "dw_y", "dw_z") if entry["dyad"] != "end" else ("dp_x", "dp_y", "dp_z")
            entry = {"leg": leg.name, **entry,
                     "resolution": [res_by_label[(leg.name, entry["dyad"], c)] for c in comps]}
            corrections.append(entry)
    for k, nm in enumerate(names):
        corrections.append({"leg": None, "dyad": None, "distance": nm, "nominal_m": float(a0[k]),
                            "calibrated_m": float(fit.a[k]), "da_m": float(fit.a[k] - a0[k]),
                            "resolution": [float(fit.resolution[layout.n_frame + k])]})
    fi, fn = fit.initial, fit.final
    return {
        "robot": model.source,
        "converged": bool(fit.converged),
        "reason": fit.reason,
        "iterations": fit.iterations,
        "step_halvings": fit.halvings,
        "rms_history_m": [float(v) for v in fit.rms_history],
        "step_norms": [float(v) for v in fit.step_norms],
        "n_poses_fit": int(m),
        "n_poses_heldout": int(holdout),
        "n_parameters": layout.n,
        "rank": int(fn["rank"]),
        "rank_initial": int(fi["rank"]),
        "rank_gauged": int(fit.gauged_rank),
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
        # of the identifiable part of the problem as solved (gauge pinned): s_1 / s_r of A N
        "condition_number": float(fit.gauged_singular_values[0] / fit.gauged_singular_values[fit.gauged_rank - 1]),
        "condition_number_ungauged": fn["condition_number"],
        "condition_number_ungauged_initial": fi["condition_number"],
        "observability_index": fn["observability_index"],
        "gauge": gauge.describe(names),
        "leg_end_distances_m": {nm: float(v) for nm, v in zip(names, fit.a)},
        "nominal_leg_end_distances_m": {nm: float(v) for nm, v in zip(names, a0)},
        "anchor_points_m": anchors.tolist(),
        "pose_rms_before_m": _per_pose_rms(fit.d_initial, a0),
        "pose_rms_after_m": _per_pose_rms(fit.d_final, fit.a),
        "corrections": corrections,
        "corrections_note": ("total corrections (calibrated vs nominal, section 4.4). Only their combined "
                             "effect on leg-end distances is identified; resolution = squared component "
                             "of each parameter in the identified subspace (1: identified on its own, "
                             "0: not at all). The minimum-norm steps pick one representative."),
    }


def holdout_report(nominal: KinematicModel, calibrated: KinematicModel, held: np.ndarray) -> dict:
    """Passive joints of held-out poses predicted from their active ones (nominal vs
    calibrated), each started from the working mode's home (:func:`modular_pkm.experiment.validation.validate`)."""
    from modular_pkm.experiment.validation import predict_passive  # validation builds on calibration's reading checks

    before = predict_passive(nominal, held)
    after = predict_passive(calibrated, held)
    return {"before": before["rms"], "after": after["rms"],
            "failed_before": before["failed"], "failed_after": after["failed"],
            "unit": before["unit"], "n_poses": int(held.shape[0])}
