"""Leg-level kinematics shared by IK, forward displacement and the workspace.

Each leg i is a serial chain in local POE form (seed paper eq. 7-8) from the
base B to its leg end A_i; the platform pose T_B,A puts the anchors at
p_i = T_B,A p''_i (eq. 11). This module holds what every solver needs: joint
limits, leg-end points and their joint Jacobians, the anchors in the base,
the active / passive index sets, and wrapping revolute angles into limits.
"""
from __future__ import annotations

import numpy as np

from .. import poe
from .vec3 import cross, matvec

_TWO_PI = 2.0 * np.pi
#: a leg-end position error below this (m) counts as a solution
SOLVED_TOL = 1e-9


def leg_limits(robot, leg: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper joint limits (n,) of leg ``leg`` from Pinocchio's model."""
    L = robot.legs[leg]
    return (np.asarray(robot.model.lowerPositionLimit)[L.idx_q].astype(float),
            np.asarray(robot.model.upperPositionLimit)[L.idx_q].astype(float))


def leg_points_jacobians(chain: poe.Chain, Q, exps=None) -> tuple[np.ndarray, np.ndarray]:
    """Leg-end points p (m,3) of eq. (8) and their Jacobians dp/dq (m,3,n), batched.

    With T_B,j(q) = prod_{k<=j} T_k-1,k(0) e^{s_k q_k} = (R_j, o_j), the twist of
    joint j seen in the base is Ad_{T_B,j} s_j, so column j is

        dp/dq_j = (R_j w_j) x (p - o_j) + R_j v_j

    (revolute: w x r; prismatic: the axis R_j v_j). Example: one revolute joint
    about z with p' = (1, 0, 0) and q = pi/2 gives p = (0, 1, 0), dp/dq = (-1, 0, 0).
    ``exps`` (n,m,4,4): the joint exponentials if already known
    (:func:`modular_pkm.poe.chain_joint_exps`).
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


def leg_ends(robot, joints):
    """(m,k,3) leg ends p_i (eq. 8) for joint vectors (m,N)."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    return np.stack([poe.chain_points(L.chain, joints[:, sl])
                     for L, sl in zip(robot.legs, robot.joint_slices)], axis=1)


def anchors_in_base(robot, poses):
    """(m,k,3) anchors p_i = T_B,A p''_i (eq. 11) for poses (m,4,4)."""
    poses = np.asarray(poses, dtype=float)
    return np.einsum("mij,kj->mki", poses[:, :3, :3], robot.anchor_points) + poses[:, None, :3, 3]


def index_sets(robot):
    """Positions of the active and passive joints in a full joint vector, and per leg."""
    mask = robot.active_mask
    leg_pas = [np.flatnonzero(~mask[sl]) for sl in robot.joint_slices]
    return np.flatnonzero(mask), np.flatnonzero(~mask), leg_pas
