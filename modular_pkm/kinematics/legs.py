"""Leg-level kinematics shared by IK, forward displacement and the workspace.

Each leg i is a serial chain in local POE form (seed paper eq. 7-8) from the
base B to its leg end A_i; the platform pose T_B,A puts the anchors at
p_i = T_B,A p''_i (eq. 11). This module holds what every solver needs: joint
limits, leg-end points and their joint Jacobians, the anchors in the base,
the active / passive index sets, and wrapping revolute angles into limits.
"""
from __future__ import annotations

from enum import IntEnum

import numpy as np

from modular_pkm.kinematics.vec3 import cross, matvec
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


def leg_end_jacobian_wrt_joints(chain: poe.Chain, Q, exps=None) -> tuple[np.ndarray, np.ndarray]:
    """Leg-end points p (m,3) of eq. (8) and their Jacobians dp/dq (m,3,n), batched.

    With T_B,j(q) = prod_{k<=j} T_k-1,k(0) e^{s_k q_k} = (R_j, o_j), the twist of
    joint j seen in the base is Ad_{T_B,j} s_j, so column j is

        dp/dq_j = (R_j w_j) x (p - o_j) + R_j v_j

    (revolute: w x r; prismatic: the axis R_j v_j). Example: one revolute joint
    about z with p' = (1, 0, 0) and q = pi/2 gives p = (0, 1, 0), dp/dq = (-1, 0, 0).
    ``exps`` (n,m,4,4): the joint exponentials if already known
    (:func:`modular_pkm.model.poe.chain_joint_exps`).
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    m, n = Q.shape
    Ts = poe.chain_frames_batch(chain, Q, exps)[1:]  # T_B,j for j = 1..n, (n, m, 4, 4)
    T = Ts[-1]
    p = matvec(T[:, :3, :3], chain.tip[:3, 3]) + T[:, :3, 3]
    J = np.empty((m, 3, n))
    for j, Tj in enumerate(Ts):
        R, o = Tj[:, :3, :3], Tj[:, :3, 3]
        J[:, :, j] = cross(matvec(R, chain.twists[j, 3:]), p - o) + matvec(R, chain.twists[j, :3])
    return p, J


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
    model = as_legs(robot)
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    return np.stack([poe.chain_points(L.chain, joints[:, sl])
                     for L, sl in zip(model.legs, model.joint_slices)], axis=1)


def anchors_in_base(robot: LegsLike, poses) -> np.ndarray:
    """(m,k,3) anchors p_i = T_B,A p''_i (eq. 11) for poses (m,4,4)."""
    poses = np.asarray(poses, dtype=float)
    return np.einsum("mij,kj->mki", poses[:, :3, :3], as_legs(robot).anchor_points) + poses[:, None, :3, 3]


def index_sets(robot: LegsLike) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Positions of the active and passive joints in a full joint vector, and per leg the passive ones."""
    model = as_legs(robot)
    mask = model.active_mask
    leg_pas = [np.flatnonzero(~mask[sl]) for sl in model.joint_slices]
    return np.flatnonzero(mask), np.flatnonzero(~mask), leg_pas


def leg_branch_signs(model: LegSet, joints) -> np.ndarray:
    """(m,k) sign of det(dp_i/dq_i) per leg (0 where the leg Jacobian is not square):
    which side of its singularity each leg is on, the label of a working mode's branch."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    out = np.zeros((joints.shape[0], len(model.legs)), dtype=int)
    for i, (L, sl) in enumerate(zip(model.legs, model.joint_slices)):
        if L.n == 3:
            _, J = leg_end_jacobian_wrt_joints(L.chain, joints[:, sl])
            out[:, i] = np.sign(np.linalg.det(J)).astype(int)
    return out
