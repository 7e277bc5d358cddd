"""The actuation Jacobian and its condition number: how active joint rates move the platform,
and how far a pose is from a singularity."""
from __future__ import annotations

from typing import Optional

import numpy as np
import numpy.typing as npt

from modular_pkm.kinematics.forward import sensor_forward_displacement_batch
from modular_pkm.kinematics.legs import index_sets, leg_end_jacobian_wrt_joints
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import LegSet, LegsLike, as_legs


def actuation_jacobian(robot: LegsLike, joints: npt.ArrayLike, poses: Optional[npt.ArrayLike] = None) -> np.ndarray:
    """K (m,6,n_active): active joint rates -> platform twist (v at A's origin, w; base frame).

    Each closure i asks the leg-end velocity to equal the anchor's:
    J_i,a qd_i,a + J_i,p qd_i,p = v - [r_i]x w, r_i = R p''_i. Collect the passive
    rates and the twist as unknowns, C [qd_p; t] = -B qd_a, so K = -(C^-1 B)[twist rows]
    (the passive joints eliminated through the closures). K is the inverse of the
    actuation Jacobian (twist -> active rates); both have the same condition
    number. Rows with C singular (the folded self-motion, a direct singularity)
    come back as NaN.

    Checked by a finite difference of the forward displacement: leg 1's first active
    joint turned by 1e-6 rad moves the platform origin by K[:3, 0] 1e-6 m:

    >>> from modular_pkm.kinematics.forward import forward_displacement
    >>> J, T = paper_robot.kin.mode.home_joints, paper_robot.kin.mode.home_T_BA
    >>> K = actuation_jacobian(paper_robot, J)[0]
    >>> step = J[paper_robot.active_mask]; step[0] += 1e-6
    >>> moved = forward_displacement(paper_robot, step, J).T_BA
    >>> K.shape, bool(np.allclose((moved[:3, 3] - T[:3, 3]) / 1e-6, K[:3, 0], atol=1e-5))
    ((6, 6), True)
    """
    kin = as_legs(robot)
    Q = np.atleast_2d(np.asarray(joints, dtype=float))
    m = Q.shape[0]
    T = sensor_forward_displacement_batch(kin, Q)[0] if poses is None else np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    act, pas, _ = index_sets(kin)
    k = len(kin.legs)
    r = np.einsum("mij,kj->mki", T[:, :3, :3], kin.anchor_points)
    C = np.zeros((m, 3 * k, len(pas) + 6))
    B = np.zeros((m, 3 * k, len(act)))
    ca = cp = 0
    for i, (L, sl) in enumerate(zip(kin.legs, kin.joint_slices)):
        _, J = leg_end_jacobian_wrt_joints(L.chain, Q[:, sl])
        a_mask = L.active_mask
        rows = slice(3 * i, 3 * i + 3)
        B[:, rows, ca:ca + a_mask.sum()] = J[:, :, a_mask]
        C[:, rows, cp:cp + (~a_mask).sum()] = J[:, :, ~a_mask]
        ca += a_mask.sum()
        cp += (~a_mask).sum()
        C[:, rows, len(pas):len(pas) + 3] = -np.eye(3)
        C[:, rows, len(pas) + 3:] = poe.skew(r[:, i])   # -(-[r]x)
    s = np.linalg.svd(C, compute_uv=False)
    bad = ~(s[:, -1] > 1e-12 * s[:, 0])
    C[bad] = np.eye(C.shape[1], C.shape[2])
    if C.shape[1] == C.shape[2]:
        Y = np.linalg.solve(C, B)
    else:
        Y = np.linalg.pinv(C) @ B
    K = -Y[:, len(pas):, :]
    K[bad] = np.nan
    return K


def _length_scale(kin: LegSet) -> float:
    """RMS anchor radius about the platform origin (m): makes twists and rates commensurate."""
    return float(np.sqrt(np.mean(np.sum(kin.anchor_points ** 2, axis=1)))) or 1.0


def actuation_condition_batch(robot: LegsLike, joints: npt.ArrayLike, poses: Optional[npt.ArrayLike] = None) -> np.ndarray:
    """Condition numbers (m,) of the actuation Jacobian; inf at a singularity.

    Made dimensionless with the length L = RMS anchor radius: the twist as
    (v, L w), prismatic rates divided by L (revolute rates in rad/s).

    The paper robot at home (1.6046: the condition its two mirrored homes tie at) and at
    the level, yaw-0 pose of the same height (a direct singularity):

    >>> from modular_pkm.kinematics import level_pose, platform_ik_batch
    >>> T = np.stack([paper_robot.kin.mode.home_T_BA, level_pose(paper_robot, [0.3848])[0]])
    >>> J, ok = platform_ik_batch(paper_robot, T)
    >>> ok, actuation_condition_batch(paper_robot, J, T).round(4)
    (array([ True,  True]), array([1.6046,    inf]))
    """
    kin = as_legs(robot)
    K = actuation_jacobian(kin, joints, poses)
    L = _length_scale(kin)
    K[:, 3:, :] *= L
    K[:, :, kin.prismatic_mask[kin.active_mask]] *= L
    out = np.full(K.shape[0], np.inf)
    good = np.all(np.isfinite(K), axis=(1, 2))
    if good.any():
        s = np.linalg.svd(K[good], compute_uv=False)
        with np.errstate(divide="ignore"):
            out[good] = np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)
    return out


def actuation_condition(robot: LegsLike, joints: npt.ArrayLike) -> float:
    """Condition number sigma_max / sigma_min of the actuation Jacobian (a singularity
    measure: 1 is isotropic, inf singular), made dimensionless as in
    :func:`actuation_condition_batch` (twist at the platform origin). The pose
    comes from the sensor-based forward displacement of ``joints``.

    >>> round(actuation_condition(paper_robot, paper_robot.kin.mode.home_joints), 6)
    1.604616
    """
    return float(actuation_condition_batch(robot, np.asarray(joints, dtype=float)[None])[0])
