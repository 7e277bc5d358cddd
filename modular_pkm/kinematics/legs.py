"""Leg-level kinematics shared by IK, forward displacement and the workspace.

Each leg i is a serial chain in local POE form (seed paper eq. 7-8) from the
base B to its leg end A_i; the platform pose T_B,A puts the anchors at
p_i = T_B,A p''_i (eq. 11). This module holds what every solver needs: joint
limits, leg-end points and their joint Jacobians, the leg-end distances and
their joint Jacobian, the anchors in the base, the active / passive index sets,
and wrapping revolute angles into limits.
"""
from __future__ import annotations

import functools
from enum import IntEnum

import numpy as np

from modular_pkm.kinematics.vec3 import cross, dot, matvec
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import LegSet, LegsLike, as_legs

_TWO_PI = 2.0 * np.pi
#: a leg-end position error below this (m) counts as a solution
SOLVED_TOL = 1e-9


class Status(IntEnum):
    """Why an inverse kinematics or forward displacement result is (not) a solution:
    one code scheme for both (``0`` = ok); :data:`REASONS` says it in words."""

    OK = 0
    OUT_OF_REACH = 1
    OUTSIDE_LIMITS = 2
    NO_CONVERGENCE = 3
    NEWTON_FAILED = 4
    OTHER_BRANCH = 5
    FOLDED = 6
    SINGULAR = 7
    PASSIVE_OUTSIDE_LIMITS = 8


REASONS = {
    Status.OK: "",
    Status.OUT_OF_REACH: "out of reach",
    Status.OUTSIDE_LIMITS: "no solution within the joint limits",
    Status.NO_CONVERGENCE: "damped least squares did not converge (out of reach?)",
    Status.NEWTON_FAILED: "Newton iteration did not converge (no assembly for these active joints, or a bad guess)",
    Status.OTHER_BRANCH: "converged to another assembly branch than the guess's",
    Status.FOLDED: "converged to the folded self-motion (a leg end on its active joints' axes)",
    Status.SINGULAR: "converged to a singular leg configuration",
    Status.PASSIVE_OUTSIDE_LIMITS: "a passive joint is outside its limits at the solution",
}


def leg_limits(robot: LegsLike, leg: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper joint limits (n,) of leg ``leg``."""
    L = as_legs(robot).legs[leg]
    return np.array(L.lower), np.array(L.upper)


def leg_ends_from_frames(last_frames: np.ndarray, tips: np.ndarray) -> np.ndarray:
    """Leg ends p = R_B,n p' + o_B,n (eq. 8) from the last joint frames T_B,n (...,4,4)
    after the joints' motion and the leg-end points p' (...,3) in them (broadcast).

    Example: a last frame turned a quarter turn about z and moved to (0, 0, 1) carries
    p' = (1, 0, 0) to (0, 1, 1).
    """
    return matvec(last_frames[..., :3, :3], tips) + last_frames[..., :3, 3]


def jacobian_wrt_joints_from_frames(frames: np.ndarray, twists: np.ndarray, points: np.ndarray) -> np.ndarray:
    """dp/dq (...,3,n) of points p (...,3) carried by the last of n joints, from the joint
    frames T_B,j = (R_j, o_j) after each joint's motion, ``frames`` (n,...,4,4), and the
    joints' twists s_j = (v_j, w_j) in their own frames, ``twists`` (n,...,6) (broadcast
    against the frames' leading axes: (n,1,6) for one chain's m poses).

    Joint j's twist seen in the base is Ad_{T_B,j} s_j, so column j is

        dp/dq_j = (R_j w_j) x (p - o_j) + R_j v_j

    (revolute: w x r; prismatic: the axis R_j v_j); all joints at once, a term that no joint
    has (v of revolute joints, w of prismatic ones) skipped.
    """
    R, o = frames[..., :3, :3], frames[..., :3, 3]
    v, w = twists[..., :3], twists[..., 3:]
    columns = cross(matvec(R, w), points - o) if w.any() else np.zeros(np.broadcast_shapes(o.shape, points.shape))
    if v.any():
        columns = columns + matvec(R, v)
    return np.moveaxis(columns, 0, -1)                                # (n,...,3) -> (...,3,n)


def leg_end_jacobian_wrt_joints(chain: poe.Chain, Q, exps=None) -> tuple[np.ndarray, np.ndarray]:
    """Leg-end points p (m,3) of eq. (8) and their Jacobians dp/dq (m,3,n), batched: the
    frames T_B,j(q) = prod_{k<=j} T_k-1,k(0) e^{s_k q_k} (:func:`~modular_pkm.model.poe.chain_frames_batch`),
    :func:`leg_ends_from_frames` and :func:`jacobian_wrt_joints_from_frames`.

    Example: one revolute joint about z with p' = (1, 0, 0) and q = pi/2 gives
    p = (0, 1, 0), dp/dq = (-1, 0, 0). ``exps`` (n,m,4,4): the joint exponentials if
    already known (:func:`modular_pkm.model.poe.chain_joint_exps`).
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    Ts = poe.chain_frames_batch(chain, Q, exps)[1:]  # T_B,j for j = 1..n, (n, m, 4, 4)
    p = leg_ends_from_frames(Ts[-1], chain.tip[:3, 3])
    return p, jacobian_wrt_joints_from_frames(Ts, chain.twists[:, None, :], p)


def distance_jacobian_wrt_joints(points, jacobians, pairs, widths=None) -> tuple[np.ndarray, np.ndarray]:
    """Leg-end distances a (m,P) and their Jacobian da/dq (m,P,sum n_i) in the joints whose
    columns ``jacobians`` hold (eq. 9-10, 21-23), columns leg by leg.

    ``points``: the leg ends, (k,m,3) or one (m,3) per leg; ``jacobians``: their Jacobians,
    one (m,3,n_i) per leg (all of a leg's joints, or some of them), or (k,m,3,n) padded to
    n columns with ``widths`` the real ones per leg; ``pairs``: the leg pairs (a, b). For the
    pair (a, b), a_ab = |p_a - p_b| and with u = (p_a - p_b)/a_ab the row is u^T dp_a/dq in
    leg a's columns and -u^T dp_b/dq in leg b's: every pair at once.
    """
    P = np.asarray(points)
    if widths is None:
        widths = [J.shape[2] for J in jacobians]
        Js = _padded(jacobians, max(widths))
    else:
        Js = np.asarray(jacobians)
    k, m, n = P.shape[0], P.shape[1], Js.shape[3]
    first, second = _pair_indices(tuple(tuple(int(i) for i in pr) for pr in pairs))
    d = P[first] - P[second]                                        # (P, m, 3)
    a = np.sqrt(dot(d, d))
    u = d / a[..., None]
    by_leg = np.zeros((m, len(first), k, n))                        # each pair's row, in each leg's columns
    r = np.arange(len(first))
    by_leg[:, r, first] = _u_times(u, Js[first]).transpose(1, 0, 2)
    by_leg[:, r, second] = -_u_times(u, Js[second]).transpose(1, 0, 2)
    rows = by_leg.reshape(m, len(first), k * n)
    if any(w != n for w in widths):                                  # drop the padded columns
        rows = rows[..., np.concatenate([i * n + np.arange(w) for i, w in enumerate(widths)])]
    return a.T, rows


def _u_times(u, J):
    """u^T J (..., n) for u (..., 3) and J (..., 3, n), written out (no stacked matmul)."""
    return u[..., 0, None] * J[..., 0, :] + u[..., 1, None] * J[..., 1, :] + u[..., 2, None] * J[..., 2, :]


def _padded(jacobians, n: int) -> np.ndarray:
    """One (m,3,n_i) Jacobian per leg as (k,m,3,n), zero columns after each leg's own."""
    if all(J.shape[2] == n for J in jacobians):
        return np.stack(jacobians)
    out = np.zeros((len(jacobians),) + jacobians[0].shape[:2] + (n,))
    for i, J in enumerate(jacobians):
        out[i, ..., :J.shape[2]] = J
    return out


@functools.lru_cache(maxsize=16)
def _pair_indices(pairs: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The first and the second legs of ``pairs`` as index arrays."""
    arr = np.array(pairs, dtype=int).reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


def wrap_into_limits(Q, lo, hi, revolute):
    """Shift revolute angles by multiples of 2 pi towards the middle of their limits
    (never clipped); returns (Q', inside (m,): all joints within limits)."""
    Q = np.array(Q, dtype=float)
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    Q -= np.round((Q - mid) * (1.0 / _TWO_PI)) * np.where(revolute, _TWO_PI, 0.0)
    eps = 1e-12
    inside = ((Q >= lo - eps) & (Q <= hi + eps)).all(axis=-1)
    return Q, inside


def leg_ends(robot: LegsLike, joints) -> np.ndarray:
    """(m,k,3) leg ends p_i (eq. 8) of every leg for joint vectors (m,N)."""
    kin = as_legs(robot)
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    return np.stack([poe.chain_points(L.chain, joints[:, sl])
                     for L, sl in zip(kin.legs, kin.joint_slices)], axis=1)


def anchors_in_base(robot: LegsLike, poses) -> np.ndarray:
    """(m,k,3) anchors p_i = T_B,A p''_i (eq. 11) for poses (m,4,4)."""
    poses = np.asarray(poses, dtype=float)
    return np.einsum("mij,kj->mki", poses[:, :3, :3], as_legs(robot).anchor_points) + poses[:, None, :3, 3]


def index_sets(robot: LegsLike) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Positions of the active and passive joints in a full joint vector, and per leg the passive ones."""
    kin = as_legs(robot)
    mask = kin.active_mask
    leg_pas = [np.flatnonzero(~mask[sl]) for sl in kin.joint_slices]
    return np.flatnonzero(mask), np.flatnonzero(~mask), leg_pas


def leg_branch_signs(kin: LegSet, joints) -> np.ndarray:
    """(m,k) sign of det(dp_i/dq_i) per leg (0 where the leg Jacobian is not square):
    which side of its singularity each leg is on, the label of a working mode's branch."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    out = np.zeros((joints.shape[0], len(kin.legs)), dtype=int)
    for i, (L, sl) in enumerate(zip(kin.legs, kin.joint_slices)):
        if L.n == 3:
            _, J = leg_end_jacobian_wrt_joints(L.chain, joints[:, sl])
            out[:, i] = np.sign(np.linalg.det(J)).astype(int)
    return out
