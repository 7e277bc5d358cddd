"""End-effector calibration: the seed paper's second step, with an external measuring device.

Self-calibration (:func:`~modular_pkm.calibration.procedure.calibrate`) fixes the
mechanism from its own joint readings up to what leg-end distances cannot see: where the
robot stands (a rigid motion of the base frame B) and, when every joint is revolute, its
scale (the gauge, pinned by the nominal perimeter). A tracker in its own world frame W,
reading a target on the platform, sees exactly those. Section 1 of the paper: "only the
kinematic errors in the fixed transformations from the robot world frame to robot base
frame and from the mobile platform frame to the end-effector frame need to be identified".

Measurement model at pose j, with T_B,A(q_j) = (R_j, p_j) the platform pose of the
self-calibrated mechanism from all its joint readings (sensor forward displacement, sec.
3.2.1) and s the scale of every length of the mechanism (s = 1 when it is not identified)::

    point target  y_j = R_WB (s p_j + R_j t) + p_WB                        (3 values)
    target frame  R_j^W = R_WB R_j R_AT, with the point above               (6 values)

Unknowns: T_W,B = (R_WB, p_WB) (6), the tool t (3) and, for a frame target, R_AT (3), and s
(1): 10 or 13. The Jacobians of the prediction, for the perturbations R_WB <- exp(dr) R_WB,
p_WB <- p_WB + dp, t <- t + dt, R_AT <- R_AT exp(dphi), s <- s + ds, with u = s p_j + R_j t::

    d y   = -[R_WB u]x dr + dp + R_WB R_j dt + R_WB p_j ds
    d rot =  dr + R_j^W dphi        (rotation error log(R_meas R^T), world frame)

Weighted Gauss-Newton: pose j weighs by Sigma_j^-1, Sigma_j = diag(sigma_m^2 I, sigma_rad^2 I)
+ sigma_q^2 J_q J_q^T (the tracker's noise and what the joint-reading noise sigma_q does to
the prediction, J_q = dy/dq by central differences). The covariance of the unknowns is
(J^T W J)^-1 + P J_m Sigma_m J_m^T P^T, P = (J^T W J)^-1 J^T W: the tracker and reading noise,
and the self-calibrated mechanism's own covariance Sigma_m (its 66 corrections, J_m = dy/dx
by central differences) carried through the fit. A tool prediction at a held-out pose h errs
by J_h P eps + (J_m,h - J_h P J_m) dx + J_q,h dq_h, whose covariance is what
:mod:`.tool_result` reports as the predicted accuracy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import pinocchio as pin

from modular_pkm.calibration import batch
from modular_pkm.calibration.corrections import place_anchors
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.kinematics import fit_platform, rotvec_to_matrix, with_geometry
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import KinematicModel
from modular_pkm.support.arrays import FloatArray

#: relative step of the central differences (of the readings, in rad or m; of the corrections)
FD_STEP = 1e-6
#: Gauss-Newton stops when a step moves the prediction by less than this fraction of its noise
STEP_TOL_SIGMAS = 1e-9
MAX_ITER = 30
#: m, rad: the least tracker noise the weights assume (exact readings weigh as this)
NOISE_FLOOR = 1e-12


@dataclass(frozen=True, eq=False)
class EndEffector:
    """The transforms around a mechanism: ``world_to_base`` T_W,B (4x4), ``platform_to_tool``
    T_A,tool (4x4; its rotation stays the identity for a point target) and ``scale`` s."""

    world_to_base: FloatArray
    platform_to_tool: FloatArray
    scale: float = 1.0


def parameter_names(kind: str, scale: bool) -> tuple[str, ...]:
    """The unknowns in the order of the Jacobian's columns.

    >>> parameter_names("point", True)
    ('world_rx', 'world_ry', 'world_rz', 'world_x', 'world_y', 'world_z', 'tool_x', 'tool_y', 'tool_z', 'scale')
    """
    names = ["world_rx", "world_ry", "world_rz", "world_x", "world_y", "world_z", "tool_x", "tool_y", "tool_z"]
    if kind == "pose":
        names += ["tool_rx", "tool_ry", "tool_rz"]
    return tuple(names + (["scale"] if scale else []))


def minimum_poses(kind: str, scale: bool) -> int:
    """Tracker poses the fit needs: more equations (3 or 6 per pose) than unknowns, so that
    the residual says something about the noise.

    >>> minimum_poses("point", True), minimum_poses("point", False), minimum_poses("pose", True)
    (4, 4, 3)
    """
    return len(parameter_names(kind, scale)) // (3 if kind == "point" else 6) + 1


def platform_poses(chains: list[poe.Chain], anchors: FloatArray, readings: FloatArray,
                   slices: Sequence[slice]) -> FloatArray:
    """T_B,A (m,4,4) of a mechanism from all its joint readings (m,N): the leg ends (eq. 8)
    and the rigid fit of the anchors onto them (sensor forward displacement, sec. 3.2.1)."""
    P = np.stack([poe.chain_points(c, readings[:, sl]) for c, sl in zip(chains, slices)], axis=1)
    return fit_platform(anchors, P)[0]


def predict(ee: EndEffector, T_BA: FloatArray, kind: str) -> FloatArray:
    """The tracker's reading (m,3) or (m,6) predicted at platform poses T_B,A (module docstring).

    The platform at the base origin, unturned: the tool lands at T_W,B t.

    >>> T = np.eye(4); T[:3, 3] = (1.0, 0.0, 0.0)
    >>> tool = np.eye(4); tool[:3, 3] = (0.0, 0.0, 0.1)
    >>> predict(EndEffector(T, tool), np.eye(4)[None], "point")
    array([[1. , 0. , 0.1]])
    """
    R, p = T_BA[:, :3, :3], T_BA[:, :3, 3]
    Rw, pw = ee.world_to_base[:3, :3], ee.world_to_base[:3, 3]
    u = ee.scale * p + R @ ee.platform_to_tool[:3, 3]
    y: FloatArray = u @ Rw.T + pw
    if kind == "point":
        return y
    Rt = Rw @ R @ ee.platform_to_tool[:3, :3]
    out: FloatArray = np.hstack([y, np.array([pin.log3(r) for r in Rt])])
    return out


def residuals(ee: EndEffector, T_BA: FloatArray, values: FloatArray, kind: str) -> FloatArray:
    """Measured minus predicted (m, 3|6): positions, and the rotation error log(R_meas R^T)."""
    pred = predict(ee, T_BA, kind)
    r = values[:, :3] - pred[:, :3]
    if kind == "point":
        return r
    Rm, Rp = rotvec_to_matrix(values[:, 3:]), rotvec_to_matrix(pred[:, 3:])
    rot = np.array([pin.log3(a @ b.T) for a, b in zip(Rm, Rp)])
    return np.hstack([r, rot])


def jacobian(ee: EndEffector, T_BA: FloatArray, kind: str, scale: bool) -> FloatArray:
    """d(prediction)/d(unknowns) (m, 3|6, n) for the perturbations of the module docstring."""
    R, p = T_BA[:, :3, :3], T_BA[:, :3, 3]
    Rw = ee.world_to_base[:3, :3]
    m = len(T_BA)
    u = ee.scale * p + R @ ee.platform_to_tool[:3, 3]
    w = u @ Rw.T
    n = len(parameter_names(kind, scale))
    dim = 3 if kind == "point" else 6
    J = np.zeros((m, dim, n))
    J[:, 0, 1], J[:, 0, 2] = w[:, 2], -w[:, 1]           # -[w]x
    J[:, 1, 0], J[:, 1, 2] = -w[:, 2], w[:, 0]
    J[:, 2, 0], J[:, 2, 1] = w[:, 1], -w[:, 0]
    J[:, :3, 3:6] = np.eye(3)
    J[:, :3, 6:9] = Rw @ R
    if kind == "pose":
        J[:, 3:, 0:3] = np.eye(3)
        J[:, 3:, 9:12] = Rw @ R @ ee.platform_to_tool[:3, :3]
    if scale:
        J[:, :3, -1] = p @ Rw.T
    return J


def updated(ee: EndEffector, step: FloatArray, kind: str, scale: bool) -> EndEffector:
    """``ee`` moved by ``step`` (the perturbations of the module docstring)."""
    W = np.eye(4)
    W[:3, :3] = rotvec_to_matrix(step[None, 0:3])[0] @ ee.world_to_base[:3, :3]
    W[:3, 3] = ee.world_to_base[:3, 3] + step[3:6]
    T = ee.platform_to_tool.copy()
    T[:3, 3] += step[6:9]
    if kind == "pose":
        T[:3, :3] = T[:3, :3] @ rotvec_to_matrix(step[None, 9:12])[0]
    return EndEffector(W, T, ee.scale + (float(step[-1]) if scale else 0.0))


def initial_guess(T_BA: FloatArray, values: FloatArray, kind: str) -> EndEffector:
    """A start for Gauss-Newton: T_W,B from the rigid fit (Kabsch) of the platform origins onto
    the measured positions (the tool offset is small next to the platform's travel), the tool at
    the platform origin; for a target frame, R_AT from the first pose."""
    W, _ = fit_platform(T_BA[:, :3, 3], values[None, :, :3])
    T = np.eye(4)
    if kind == "pose":
        Rm = rotvec_to_matrix(values[:1, 3:])[0]
        T[:3, :3] = (W[0, :3, :3] @ T_BA[0, :3, :3]).T @ Rm
    return EndEffector(W[0], T, 1.0)


def joint_jacobian(chains: list[poe.Chain], anchors: FloatArray, readings: FloatArray, slices: Sequence[slice],
                   ee: EndEffector, kind: str) -> FloatArray:
    """d(prediction)/d(readings) (m, 3|6, N) by central differences of step :data:`FD_STEP`
    (for the rotation rows, the world-frame rotation error)."""
    m, N = readings.shape
    dim = 3 if kind == "point" else 6
    out = np.zeros((m, dim, N))
    for c in range(N):
        d = np.zeros(N)
        d[c] = FD_STEP
        out[:, :, c] = _difference(ee, kind, platform_poses(chains, anchors, readings + d, slices),
                                   platform_poses(chains, anchors, readings - d, slices)) / (2 * FD_STEP)
    return out


def mechanism_jacobian(chains: list[poe.Chain], a: FloatArray, nominal_anchors: FloatArray, readings: FloatArray,
                       slices: Sequence[slice], ee: EndEffector, kind: str) -> FloatArray:
    """d(prediction)/d(corrections x) (m, 3|6, n_x) of the self-calibrated mechanism (its
    chains and anchor distances ``a``; anchors placed as calibrate places them, on
    ``nominal_anchors``), by central differences of the corrections of eq. (30)
    (:func:`.batch.corrected`): what its covariance is carried through."""
    layout = ParameterLayout(tuple(c.n for c in chains))
    arrays = batch.leg_arrays(chains, a)
    m = readings.shape[0]
    out = np.zeros((m, 3 if kind == "point" else 6, layout.n))
    for k in range(layout.n):
        x = np.zeros(layout.n)
        x[k] = FD_STEP
        poses = []
        for sign in (1.0, -1.0):
            t = batch.corrected(arrays, sign * x, layout)
            poses.append(platform_poses(batch.chains_from_arrays(chains, t), place_anchors(nominal_anchors, t.a),
                                        readings, slices))
        out[:, :, k] = _difference(ee, kind, poses[0], poses[1]) / (2 * FD_STEP)
    return out


def _difference(ee: EndEffector, kind: str, T_plus: FloatArray, T_minus: FloatArray) -> FloatArray:
    """prediction(T_plus) - prediction(T_minus), rotations as the world-frame rotation between."""
    a, b = predict(ee, T_plus, kind), predict(ee, T_minus, kind)
    if kind == "point":
        return a - b
    Ra, Rb = rotvec_to_matrix(a[:, 3:]), rotvec_to_matrix(b[:, 3:])
    return np.hstack([a[:, :3] - b[:, :3], np.array([pin.log3(x @ y.T) for x, y in zip(Ra, Rb)])])


def pose_covariances(Jq: FloatArray, joint_noise: float, noise_m: float, noise_rad: Optional[float]) -> FloatArray:
    """Sigma_j (m, d, d) of each pose's residual: the tracker's noise and the readings' through J_q
    (a tracker noise below :data:`NOISE_FLOOR` counts as that: exact simulated readings)."""
    d = Jq.shape[1]
    S = joint_noise ** 2 * (Jq @ np.swapaxes(Jq, 1, 2))
    S[:, :3, :3] += max(noise_m, NOISE_FLOOR) ** 2 * np.eye(3)
    if d == 6:
        S[:, 3:, 3:] += max(noise_rad or 0.0, NOISE_FLOOR) ** 2 * np.eye(3)
    return S


@dataclass(frozen=True, eq=False)
class ToolFit:
    """What :func:`fit_end_effector` found: ``ee``, the final residuals (m, d), the information
    J^T W J (n, n) and the solve P = (J^T W J)^-1 J^T W (n, m d), the noise used and the
    iterations."""

    ee: EndEffector
    residuals: FloatArray
    information: FloatArray
    solve: FloatArray
    noise_m: float
    noise_rad: Optional[float]
    noise_given: bool
    iterations: int


def fit_end_effector(T_BA: FloatArray, values: FloatArray, kind: str, scale: bool, Jq: FloatArray,
                     joint_noise: float, noise_m: Optional[float], noise_rad: Optional[float]) -> ToolFit:
    """Weighted Gauss-Newton for the unknowns (module docstring) from platform poses T_B,A
    (m,4,4) and tracker readings ``values`` (m, 3|6), ``Jq`` the readings' Jacobian
    (:func:`joint_jacobian`). A noise not given (None) is estimated with the fit: per block
    (positions, rotations), sigma^2 = the block's residual power per degree of freedom minus
    what the reading noise explains (at least 1e-6 of it)."""
    given = noise_m is not None and (kind == "point" or noise_rad is not None)
    sm = noise_m if noise_m is not None else 1e-4
    sr = noise_rad if noise_rad is not None else 1e-4
    ee = initial_guess(T_BA, values, kind)
    m, d = values.shape
    n = len(parameter_names(kind, scale))
    it = 0
    for it in range(1, MAX_ITER + 1):
        S = pose_covariances(Jq, joint_noise, sm, sr if kind == "pose" else None)
        Wc = np.linalg.cholesky(np.linalg.inv(S))          # W = Wc Wc^T per pose
        J = jacobian(ee, T_BA, kind, scale)
        r = residuals(ee, T_BA, values, kind)
        A = (np.swapaxes(Wc, 1, 2) @ J).reshape(m * d, n)
        b = (np.swapaxes(Wc, 1, 2) @ r[..., None])[..., 0].reshape(-1)
        step = np.linalg.lstsq(A, b, rcond=None)[0]
        ee = updated(ee, step, kind, scale)
        moved = float(np.linalg.norm(A @ step)) / math.sqrt(m * d)
        if not given:
            sm, sr = _noise_estimate(residuals(ee, T_BA, values, kind), Jq, joint_noise, m * d - n, sm, sr)
        if moved < STEP_TOL_SIGMAS and it > 1:
            break
    S = pose_covariances(Jq, joint_noise, sm, sr if kind == "pose" else None)
    Wf = np.linalg.inv(S)
    J = jacobian(ee, T_BA, kind, scale)
    info = np.einsum("mai,mab,mbj->ij", J, Wf, J)
    JW = np.einsum("mai,mab->imb", J, Wf).reshape(n, m * d)
    solve = np.linalg.solve(info, JW)
    return ToolFit(ee, residuals(ee, T_BA, values, kind), info, solve, sm, sr if kind == "pose" else None, given, it)


def _noise_estimate(r: FloatArray, Jq: FloatArray, joint_noise: float, dof: int, sm: float,
                    sr: float) -> tuple[float, float]:
    """Per block: sigma^2 = mean squared residual x (m d / dof) - the reading noise's share."""
    m, d = r.shape
    gain = m * d / max(dof, 1)
    q = joint_noise ** 2 * np.einsum("mai,mai->ma", Jq, Jq)           # the diagonal of sigma_q^2 Jq Jq^T
    out = []
    for blk, prev in ((slice(0, 3), sm), (slice(3, 6), sr)):
        if blk.start >= d:
            out.append(prev)
            continue
        power = float(np.mean(r[:, blk] ** 2)) * gain
        explained = float(np.mean(q[:, blk]))
        out.append(math.sqrt(max(power - explained, 1e-6 * power, 1e-30)))
    return out[0], out[1]


def scaled_mechanism(model: KinematicModel, s: float) -> KinematicModel:
    """``model`` with every length times ``s`` (frames' and leg ends' translations, anchors):
    the same joint readings then give platform poses (R, s p). Kept in its working mode
    (:func:`~modular_pkm.kinematics.with_geometry`).

    >>> big = scaled_mechanism(paper_robot.kin, 1.01)
    >>> bool(np.allclose(big.anchor_points, 1.01 * paper_robot.anchor_points))
    True
    """
    if s == 1.0:
        return model
    chains = []
    for c in model.chains:
        F = np.array(c.frames)
        F[:, :3, 3] *= s
        tip = np.array(c.tip)
        tip[:3, 3] *= s
        chains.append(poe.replace_chain(c, frames=F, tip=tip))
    return with_geometry(model, chains=chains, anchor_points=model.anchor_points * s,
                         source=f"{model.source} (scaled by {s:.9f})")
