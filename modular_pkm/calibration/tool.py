"""The end-effector calibration of a robot: :func:`calibrate_tool` and its :class:`ToolCalibration`.

The math is :mod:`.end_effector`; here the tracker's poses are matched to the joint
readings, the fit is run on the self-calibrated mechanism (and, for comparison, on the
nominal one), the covariances are carried to the unknowns and to the tool at held-out
poses, and the calibrated robot gets its ``world`` and ``tool`` frames.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Optional, Sequence, Union

import numpy as np

from modular_pkm.calibration import end_effector as ee_math
from modular_pkm.calibration.end_effector import EndEffector, ToolFit
from modular_pkm.calibration.result import CalibrationResult
from modular_pkm.calibration.uncertainty import estimate_covariance
from modular_pkm.io.measurements import read_readings
from modular_pkm.io.tracker import TrackerData, read_tracker
from modular_pkm.io.urdf import origin_to_xyz_rpy
from modular_pkm.model.end_effector import with_end_effector
from modular_pkm.model.kinematic_model import KinematicModel, ModelLike, as_model
from modular_pkm.model.robot import Robot, with_kinematics
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.errors import MeasurementError

#: the whitened tracker Jacobian's condition number beyond which the poses do not determine the unknowns
MAX_CONDITION = 1e6


@dataclass(frozen=True, eq=False)
class ToolCalibration:
    """An end-effector calibration (:func:`calibrate_tool`).

    ``world_to_base`` T_W,B and ``platform_to_tool`` T_A,tool (4x4, SI), ``scale`` (1 when not
    identified: ``scale_identified``); ``parameter_names``, their ``covariance`` (SI: rad for the
    rotation vectors of the perturbations, m, 1 for the scale) and ``parameter_std``;
    ``mechanism``: the kinematic model the tool is on (the self-calibrated one, every length
    times ``scale``); ``kind`` 'point' or 'pose'; ``noise_m`` / ``noise_rad`` of the tracker
    (``noise_given`` or estimated) and ``joint_noise``; ``n_fit`` / ``n_heldout`` tracker poses;
    ``fit_rms_m`` (and ``fit_rms_rad``) the residual; ``heldout``: the absolute tool errors at
    the held-out poses (``report`` lists them), None without held-out poses.
    """

    kind: str
    world_to_base: FloatArray
    platform_to_tool: FloatArray
    scale: float
    scale_identified: bool
    parameter_names: tuple[str, ...]
    covariance: FloatArray
    mechanism: KinematicModel
    noise_m: float
    noise_rad: Optional[float]
    noise_given: bool
    joint_noise: float
    n_fit: int
    n_heldout: int
    fit_rms_m: float
    fit_rms_rad: Optional[float]
    heldout: Optional[dict[str, Any]]

    @property
    def parameter_std(self) -> FloatArray:
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))

    def std(self, name: str) -> float:
        """The standard deviation of one unknown (``parameter_names``)."""
        return float(self.parameter_std[self.parameter_names.index(name)])

    def predict(self, readings: Any) -> FloatArray:
        """What the tracker should read (m, 3|6) at joint readings (m, N): the tool's position (and
        rotation vector) in the world frame, from this ``mechanism`` and the identified frames."""
        Q = np.atleast_2d(np.asarray(readings, dtype=float))
        m = self.mechanism
        T_BA = ee_math.platform_poses(m.chains, m.anchor_points, Q, m.joint_slices)
        return ee_math.predict(EndEffector(self.world_to_base, self.platform_to_tool, 1.0), T_BA, self.kind)

    def placed(self, nominal: Robot) -> Robot:
        """The calibrated :class:`~modular_pkm.model.robot.Robot`: ``nominal`` with this
        ``mechanism`` (:func:`~modular_pkm.model.robot.with_kinematics`) standing in the tracker's
        ``world`` frame and carrying the ``tool`` frame
        (:func:`~modular_pkm.model.end_effector.with_end_effector`)."""
        return with_end_effector(with_kinematics(nominal, self.mechanism), self.world_to_base, self.platform_to_tool)

    @property
    def report(self) -> dict[str, Any]:
        """The report's ``end_effector`` section (plain values, SI units)."""
        std = dict(zip(self.parameter_names, self.parameter_std.tolist()))
        out: dict[str, Any] = {"kind": self.kind, "n_poses_fit": self.n_fit, "n_poses_heldout": self.n_heldout,
                               "noise": {"position_m": self.noise_m, "rotation_rad": self.noise_rad,
                                         "given": self.noise_given, "joint_readings": self.joint_noise}}
        for key, T, prefix in (("world_to_base", self.world_to_base, "world"),
                               ("platform_to_tool", self.platform_to_tool, "tool")):
            xyz, rpy = origin_to_xyz_rpy(T)
            out[key] = {"xyz_m": xyz.tolist(), "rpy_rad": rpy.tolist(),
                        "std_xyz_m": [std[f"{prefix}_{c}"] for c in "xyz"]}
            if f"{prefix}_rx" in std:
                out[key]["std_rotation_rad"] = [std[f"{prefix}_r{c}"] for c in "xyz"]
        out["scale"] = {"value": self.scale, "identified": self.scale_identified,
                        "std": std.get("scale", 0.0),
                        "text": ("the lengths the joint readings cannot see (the perimeter gauge), from the tracker"
                                 if self.scale_identified else "not identified: fixed by the self-calibration")}
        out["fit_rms_m"] = self.fit_rms_m
        if self.fit_rms_rad is not None:
            out["fit_rms_rad"] = self.fit_rms_rad
        if self.heldout is not None:
            out["heldout"] = self.heldout
        return out

    def __repr__(self) -> str:
        held = ""
        if self.heldout is not None:
            h = self.heldout["position_rms_m"]
            held = f"; held-out tool error {h['after']:.3g} m (predicted {h['predicted_after']:.3g} m)"
        return (f"ToolCalibration({self.kind}, {self.n_fit} poses, scale {self.scale:.9f}, fit RMS "
                f"{self.fit_rms_m:.3g} m{held})")


Mechanism = Union[CalibrationResult, ModelLike]


def calibrate_tool(mechanism: Mechanism, readings: Any, tracker: Union[TrackerData, str, os.PathLike[str]], *,
                   holdout: int = 0, scale: Optional[bool] = None, joint_noise: Optional[float] = None,
                   label: Optional[str] = None) -> ToolCalibration:
    """Identify T_W,B, the tool and the scale from tracker readings (:mod:`.end_effector`).

    ``mechanism``: a :class:`~.result.CalibrationResult` (its calibrated model, its reading
    noise and covariance, its nominal for the "before" figures; the scale is identified when
    its gauge pinned it by the nominal perimeter), or a robot / kinematic model taken as exact.
    ``readings`` (m, N) or a measurement CSV: the poses the tracker rows point to (``pose``,
    1-based). ``tracker``: :class:`~modular_pkm.io.tracker.TrackerData` or its CSV (read with
    the robot's checks). The last ``holdout`` tracker poses are left out of the fit and
    predicted: the absolute tool error before (the nominal mechanism with its own end-effector
    fit) and after, and the predicted error (the covariances carried through).

    MeasurementError (``LABEL: problem``) for fewer than
    :func:`~.end_effector.minimum_poses` fit poses, or poses that do not determine the
    unknowns (a platform that never turns).

    On exact readings of a simulated robot, its own model recovers the tracker's frame:

    >>> sim = mp.simulate(paper_robot, 12, seed=4)
    >>> from modular_pkm.experiment.tracker import simulate_tracker
    >>> tr = simulate_tracker(sim, noise=0.0, seed=4)
    >>> tool = calibrate_tool(sim.actual, sim.readings, tr.data, holdout=4)
    >>> bool(np.abs(tool.world_to_base - tr.world_to_base).max() < 1e-9), tool.heldout["position_rms_m"]["after"] < 1e-12
    (True, True)
    """
    result = mechanism if isinstance(mechanism, CalibrationResult) else None
    model = result.model if result is not None else as_model(mechanism)     # type: ignore[arg-type]
    robot_like = result.nominal if result is not None else mechanism
    if isinstance(readings, (str, os.PathLike)):
        label = str(readings) if label is None else label
        readings = read_readings(readings, robot_like)
    Q = np.atleast_2d(np.asarray(readings, dtype=float))
    if not isinstance(tracker, TrackerData):
        label = str(tracker)
        tracker = read_tracker(tracker, robot_like, n_poses=Q.shape[0])
    label = "tracker" if label is None else label
    if int(tracker.poses.max()) > Q.shape[0]:
        raise MeasurementError.at(label, f"pose {int(tracker.poses.max())} is beyond the {Q.shape[0]} poses "
                                         "of the joint readings")
    scale = (result is not None and result.gauge == "perimeter") if scale is None else bool(scale)
    sigma_q = float(joint_noise if joint_noise is not None else (result.noise if result is not None else 0.0))
    names = ee_math.parameter_names(tracker.kind, scale)
    need = ee_math.minimum_poses(tracker.kind, scale)
    holdout = int(holdout)
    n_fit = tracker.n - holdout
    if holdout < 0 or n_fit < need:
        raise MeasurementError.at(label, f"{max(n_fit, 0)} tracker poses to fit ({tracker.n} measured, {holdout} held "
                                         f"out) for the {len(names)} unknowns of a {tracker.kind} target: measure at "
                                         f"least {need} poses ({3 * need} or more is better), turned about different "
                                         "axes")
    fit_rows, held_rows = tracker.take(range(n_fit)), tracker.take(range(n_fit, tracker.n))
    chains, anchors, slices = model.chains, model.anchor_points, model.joint_slices
    Qf = Q[fit_rows.poses - 1]
    T_f = ee_math.platform_poses(chains, anchors, Qf, slices)
    fit, Jq_f = _fit(chains, anchors, Qf, slices, T_f, fit_rows, scale, sigma_q)
    _check_determined(fit, names, label, n_fit)
    P = fit.solve
    cov_data = np.linalg.inv(fit.information)
    cov = cov_data
    # how the self-calibrated mechanism scatters with the readings' noise (the MAP estimate's own
    # covariance); the directions distances cannot see (where the base stands, the scale) are what
    # T_W,B and s take up, so they drop out of the tool's error
    Sm = None if result is None else estimate_covariance(result.fit)
    Jm_f = None
    if Sm is not None and result is not None:
        nominal_anchors = as_model(result.nominal).anchor_points
        Jm_f = ee_math.mechanism_jacobian(chains, result.distances, nominal_anchors, Qf, slices, fit.ee,
                                          tracker.kind).reshape(n_fit * tracker.dim, -1)
        G = P @ Jm_f
        cov = cov_data + G @ Sm @ G.T
    held = None
    if holdout:
        held = _heldout(result, model, Q, fit_rows, held_rows, fit, cov_data, Sm, Jm_f, scale, sigma_q)
    r = fit.residuals
    ee = fit.ee
    return ToolCalibration(
        kind=tracker.kind, world_to_base=ee.world_to_base, platform_to_tool=ee.platform_to_tool, scale=ee.scale,
        scale_identified=scale, parameter_names=names, covariance=cov,
        mechanism=ee_math.scaled_mechanism(model, ee.scale), noise_m=fit.noise_m, noise_rad=fit.noise_rad,
        noise_given=fit.noise_given, joint_noise=sigma_q, n_fit=n_fit, n_heldout=holdout,
        fit_rms_m=_rms(r[:, :3]), fit_rms_rad=_rms(r[:, 3:]) if tracker.kind == "pose" else None, heldout=held)


def _fit(chains: Any, anchors: FloatArray, Q: FloatArray, slices: Sequence[slice], T_BA: FloatArray, data: TrackerData,
         scale: bool, sigma_q: float) -> tuple[ToolFit, FloatArray]:
    """The weighted fit, twice: the readings' Jacobian (and so the weights) depends on T_W,B and
    the tool, so it is taken at the first fit's estimate and the fit run again."""
    ee = ee_math.initial_guess(T_BA, data.values, data.kind)
    fit = None
    for _ in range(2):
        Jq = ee_math.joint_jacobian(chains, anchors, Q, slices, ee if fit is None else fit.ee, data.kind)
        fit = ee_math.fit_end_effector(T_BA, data.values, data.kind, scale, Jq, sigma_q, data.noise_m, data.noise_rad)
    assert fit is not None
    return fit, Jq


def _check_determined(fit: ToolFit, names: tuple[str, ...], label: str, n: int) -> None:
    """MeasurementError when the whitened information is near singular, naming the unknowns of
    its weakest direction."""
    d = np.sqrt(np.maximum(np.diag(fit.information), 1e-300))
    w, V = np.linalg.eigh(fit.information / np.outer(d, d))
    if w[0] <= 0 or w[-1] / w[0] > MAX_CONDITION ** 2:
        weak = [names[i] for i in np.argsort(-np.abs(V[:, 0]))[:3]]
        raise MeasurementError.at(label, f"these {n} tracker poses do not determine {', '.join(weak)}: move and turn "
                                         "the platform about more than one axis between the poses")


def _heldout(result: Optional[CalibrationResult], model: KinematicModel, Q: FloatArray, fit_rows: TrackerData,
             held: TrackerData, fit: ToolFit, cov_data: FloatArray, Sm: Optional[FloatArray],
             Jm_f: Optional[FloatArray], scale: bool, sigma_q: float) -> dict[str, Any]:
    """The absolute tool errors at the held-out poses: measured (after; before: the nominal
    mechanism with its own fit) and predicted from the covariances (module docstring of
    :mod:`.end_effector`): the tool's own accuracy and, with the tracker's noise, the RMS
    the held-out residual should have."""
    kind, chains, anchors, slices = held.kind, model.chains, model.anchor_points, model.joint_slices
    Qh = Q[held.poses - 1]
    T_h = ee_math.platform_poses(chains, anchors, Qh, slices)
    r = ee_math.residuals(fit.ee, T_h, held.values, kind)
    J_h = ee_math.jacobian(fit.ee, T_h, kind, scale).reshape(held.n * held.dim, -1)
    Jq_h = ee_math.joint_jacobian(chains, anchors, Qh, slices, fit.ee, kind)
    S = J_h @ cov_data @ J_h.T
    if Sm is not None and Jm_f is not None and result is not None:      # (Sm comes with a result)
        Jm_h = ee_math.mechanism_jacobian(chains, result.distances, as_model(result.nominal).anchor_points, Qh,
                                          slices, fit.ee, kind).reshape(held.n * held.dim, -1)
        A = Jm_h - J_h @ fit.solve @ Jm_f
        S = S + A @ Sm @ A.T
    blocks = np.array([S[i * held.dim:(i + 1) * held.dim, i * held.dim:(i + 1) * held.dim] for i in range(held.n)])
    blocks = blocks + sigma_q ** 2 * (Jq_h @ np.swapaxes(Jq_h, 1, 2))
    pos_var = max(float(np.mean(np.trace(blocks[:, :3, :3], axis1=1, axis2=2))), 0.0)    # (round-off)
    out: dict[str, Any] = {"n_poses": held.n, "position_rms_m": {
        "after": _rms(r[:, :3]), "predicted_after": math.sqrt(pos_var),
        "expected_residual": math.sqrt(pos_var + 3 * fit.noise_m ** 2)}}
    if kind == "pose":
        rot_var = max(float(np.mean(np.trace(blocks[:, 3:, 3:], axis1=1, axis2=2))), 0.0)
        out["orientation_rms_rad"] = {"after": _rms(r[:, 3:]), "predicted_after": math.sqrt(rot_var),
                                      "expected_residual": math.sqrt(rot_var + 3 * (fit.noise_rad or 0.0) ** 2)}
    if result is not None:          # before: the nominal mechanism, its own end-effector fit
        nominal = as_model(result.nominal)
        nc, na = nominal.chains, nominal.anchor_points
        Qf = Q[fit_rows.poses - 1]
        nfit, _ = _fit(nc, na, Qf, nominal.joint_slices, ee_math.platform_poses(nc, na, Qf, nominal.joint_slices),
                       fit_rows, False, sigma_q)
        rn = ee_math.residuals(nfit.ee, ee_math.platform_poses(nc, na, Qh, nominal.joint_slices), held.values, kind)
        out["position_rms_m"]["before"] = _rms(rn[:, :3])
        if kind == "pose":
            out["orientation_rms_rad"]["before"] = _rms(rn[:, 3:])
    out["text"] = ("RMS of |measured - predicted| over the held-out tracker poses; before: the nominal mechanism "
                   "with its own world and tool fit; predicted_after: the tool's predicted error (the covariances "
                   "of the tracker, of the readings and of the self-calibrated mechanism carried through); "
                   "expected_residual: that with the tracker's own noise, what 'after' should be")
    return out


def _rms(r: FloatArray) -> float:
    """sqrt(mean over rows of |row|^2)."""
    return float(np.sqrt(np.mean(np.sum(np.asarray(r) ** 2, axis=1)))) if np.size(r) else 0.0

