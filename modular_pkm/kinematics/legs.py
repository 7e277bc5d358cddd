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
from typing import Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

from modular_pkm.kinematics.vec3 import cross, dot, matvec
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import LegSet, LegsLike, as_legs

_TWO_PI = 2.0 * np.pi
#: a leg-end position error below this (m) counts as a solution
SOLVED_TOL = 1e-9


class Status(IntEnum):
    """Why an inverse kinematics or forward displacement result is (not) a solution:
    one code scheme for both (``0`` = ok); :data:`REASONS` says it in words.

    >>> Status(1), REASONS[Status.OUT_OF_REACH]
    (<Status.OUT_OF_REACH: 1>, 'out of reach')
    """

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
    """Lower and upper joint limits (n,) of leg ``leg``.

    >>> leg_limits(paper_robot, 0)                # the paper robot's elbows stop at +-2.6 rad
    (array([-3.14159, -3.14159, -2.6    ]), array([3.14159, 3.14159, 2.6    ]))
    """
    L = as_legs(robot).legs[leg]
    return np.array(L.lower), np.array(L.upper)


def leg_ends_from_frames(last_frames: np.ndarray, tips: np.ndarray) -> np.ndarray:
    """Leg ends p = R_B,n p' + o_B,n (eq. 8) from the last joint frames T_B,n (...,4,4)
    after the joints' motion and the leg-end points p' (...,3) in them (broadcast).

    A last frame turned a quarter turn about z and moved to (0, 0, 1) carries
    p' = (1, 0, 0) to (0, 1, 1):

    >>> T = poe.twist_exp([0, 0, 0, 0, 0, 1], np.pi / 2); T[2, 3] = 1.0
    >>> leg_ends_from_frames(T, np.array([1.0, 0.0, 0.0])).round(12)
    array([0., 1., 1.])
    """
    out: np.ndarray = matvec(last_frames[..., :3, :3], tips) + last_frames[..., :3, 3]
    return out


def jacobian_wrt_joints_from_frames(frames: np.ndarray, twists: np.ndarray, points: np.ndarray) -> np.ndarray:
    """dp/dq (...,3,n) of points p (...,3) carried by the last of n joints, from the joint
    frames T_B,j = (R_j, o_j) after each joint's motion, ``frames`` (n,...,4,4), and the
    joints' twists s_j = (v_j, w_j) in their own frames, ``twists`` (n,...,6) (broadcast
    against the frames' leading axes: (n,1,6) for one chain's m poses).

    Joint j's twist seen in the base is Ad_{T_B,j} s_j, so column j is

        dp/dq_j = (R_j w_j) x (p - o_j) + R_j v_j

    (revolute: w x r; prismatic: the axis R_j v_j); all joints at once, a term that no joint
    has (v of revolute joints, w of prismatic ones) skipped.

    A revolute joint about z at the origin and a point 1 m along x: it moves along y.
    A prismatic joint along x moves it along x, wherever it is:

    >>> I = np.eye(4)[None, None]
    >>> jacobian_wrt_joints_from_frames(I, np.array([[[0, 0, 0, 0, 0, 1]]]), np.array([[1.0, 0.0, 0.0]]))
    array([[[0.],
            [1.],
            [0.]]])
    >>> jacobian_wrt_joints_from_frames(I, np.array([[[1, 0, 0, 0, 0, 0]]]), np.array([[1.0, 0.0, 0.0]]))[..., 0]
    array([[1., 0., 0.]])
    """
    R, o = frames[..., :3, :3], frames[..., :3, 3]
    v, w = twists[..., :3], twists[..., 3:]
    columns = cross(matvec(R, w), points - o) if w.any() else np.zeros(np.broadcast_shapes(o.shape, points.shape))
    if v.any():
        columns = columns + matvec(R, v)
    return np.moveaxis(columns, 0, -1)                                # (n,...,3) -> (...,3,n)


def leg_end_jacobian_wrt_joints(chain: poe.Chain, Q: npt.ArrayLike,
                                exps: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """Leg-end points p (m,3) of eq. (8) and their Jacobians dp/dq (m,3,n), batched: the
    frames T_B,j(q) = prod_{k<=j} T_k-1,k(0) e^{s_k q_k} (:func:`~modular_pkm.model.poe.chain_frames_batch`),
    :func:`leg_ends_from_frames` and :func:`jacobian_wrt_joints_from_frames`.

    ``exps`` (n,m,4,4): the joint exponentials if already known
    (:func:`modular_pkm.model.poe.chain_joint_exps`). One revolute joint about z with
    p' = (1, 0, 0) at a quarter turn: p = (0, 1, 0), dp/dq = (-1, 0, 0):

    >>> T = np.eye(4); T[0, 3] = 1.0
    >>> arm = poe.Chain("B", "tip", ("q",), ("revolute",), frames=[np.eye(4)], twists=[[0, 0, 0, 0, 0, 1]], tip=T)
    >>> p, J = leg_end_jacobian_wrt_joints(arm, [[np.pi / 2]])
    >>> p.round(12), J[0, :, 0].round(12)
    (array([[0., 1., 0.]]), array([-1.,  0.,  0.]))
    """
    Ts = poe.chain_frames_batch(chain, np.atleast_2d(np.asarray(Q, dtype=float)), exps)[1:]  # T_B,j, j = 1..n
    p = leg_ends_from_frames(Ts[-1], chain.tip[:3, 3])
    return p, jacobian_wrt_joints_from_frames(Ts, chain.twists[:, None, :], p)


def distance_jacobian_wrt_joints(points: npt.ArrayLike, jacobians: Union[Sequence[np.ndarray], np.ndarray],
                                 pairs: Sequence[tuple[int, int]],
                                 widths: Optional[Sequence[int]] = None) -> tuple[np.ndarray, np.ndarray]:
    """Leg-end distances a (m,P) and their Jacobian da/dq (m,P,sum n_i) in the joints whose
    columns ``jacobians`` hold (eq. 9-10, 21-23), columns leg by leg.

    ``points``: the leg ends, (k,m,3) or one (m,3) per leg; ``jacobians``: their Jacobians,
    one (m,3,n_i) per leg (all of a leg's joints, or some of them), or (k,m,3,n) padded to
    n columns with ``widths`` the real ones per leg; ``pairs``: the leg pairs (a, b). For the
    pair (a, b), a_ab = |p_a - p_b| and with u = (p_a - p_b)/a_ab the row is u^T dp_a/dq in
    leg a's columns and -u^T dp_b/dq in leg b's: every pair at once.

    Two leg ends 2 m apart along x, each moved along x by its one joint: the distance
    grows with the first joint and shrinks with the second, 1 m per unit each:

    >>> a, J = distance_jacobian_wrt_joints([[[1.0, 0.0, 0.0]], [[-1.0, 0.0, 0.0]]],
    ...                                     [np.array([[[1.0], [0.0], [0.0]]])] * 2, [(0, 1)])
    >>> a, J
    (array([[2.]]), array([[[ 1., -1.]]]))
    """
    P = np.asarray(points)
    if widths is None:
        widths = [J.shape[2] for J in jacobians]
        Js = _padded(list(jacobians), max(widths))
    else:
        Js = np.asarray(jacobians)
    k, m, n = P.shape[0], P.shape[1], Js.shape[3]
    first, second = _pair_indices(tuple(map(tuple, pairs)))
    d = P[first] - P[second]                                        # (P, m, 3)
    a = np.sqrt(dot(d, d))
    u = d / a[..., None]
    by_leg = np.zeros((m, len(first), k, n))                        # each pair's row, in each leg's columns
    r = np.arange(len(first))
    by_leg[:, r, first] = _u_times(u, Js[first]).transpose(1, 0, 2)
    by_leg[:, r, second] = -_u_times(u, Js[second]).transpose(1, 0, 2)
    rows: np.ndarray = by_leg.reshape(m, len(first), k * n)
    if any(w != n for w in widths):                                  # drop the padded columns
        rows = rows[..., np.concatenate([i * n + np.arange(w) for i, w in enumerate(widths)])]
    return a.T, rows


def _u_times(u: np.ndarray, J: np.ndarray) -> np.ndarray:
    """u^T J (..., n) for u (..., 3) and J (..., 3, n), written out (no stacked matmul)."""
    out: np.ndarray = u[..., 0, None] * J[..., 0, :] + u[..., 1, None] * J[..., 1, :] + u[..., 2, None] * J[..., 2, :]
    return out


def _padded(jacobians: list[np.ndarray], n: int) -> np.ndarray:
    """One (m,3,n_i) Jacobian per leg as (k,m,3,n), zero columns after each leg's own."""
    if all(J.shape[2] == n for J in jacobians):
        return np.stack(jacobians)
    out = np.zeros((len(jacobians),) + jacobians[0].shape[:2] + (n,))
    for i, J in enumerate(jacobians):
        out[i, ..., :J.shape[2]] = J
    return out


@functools.lru_cache(maxsize=16)
def _pair_indices(pairs: tuple[tuple[int, int], ...]) -> tuple[np.ndarray, np.ndarray]:
    """The first and the second legs of ``pairs`` as index arrays."""
    arr = np.array(pairs, dtype=int).reshape(-1, 2)
    return arr[:, 0], arr[:, 1]


def wrap_into_limits(Q: npt.ArrayLike, lo: np.ndarray, hi: np.ndarray,
                     revolute: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shift revolute angles by multiples of 2 pi towards the middle of their limits
    (never clipped); returns (Q', inside (m,): all joints within limits).

    7 rad on a revolute joint limited to +-pi is 7 - 2 pi; on a prismatic joint it stays out:

    >>> wrap_into_limits([[7.0, 7.0]], np.array([-np.pi, -1.0]), np.array([np.pi, 1.0]), np.array([True, False]))
    (array([[0.71681469, 7.        ]]), array([False]))
    """
    out = np.array(Q, dtype=float)
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    out -= np.round((out - mid) * (1.0 / _TWO_PI)) * np.where(revolute, _TWO_PI, 0.0)
    eps = 1e-12
    inside = ((out >= lo - eps) & (out <= hi + eps)).all(axis=-1)
    return out, inside


def leg_ends(robot: LegsLike, joints: npt.ArrayLike) -> np.ndarray:
    """(m,k,3) leg ends p_i (eq. 8) of every leg for joint vectors (m,N).

    At home the paper robot's leg ends are its anchors (the loops close):

    >>> T, J = paper_robot.kin.mode.home_T_BA, paper_robot.kin.mode.home_joints
    >>> float(np.abs(leg_ends(paper_robot, J) - anchors_in_base(paper_robot, T[None])).max()) < 1e-12
    True
    """
    kin = as_legs(robot)
    Q = np.atleast_2d(np.asarray(joints, dtype=float))
    return np.stack([poe.chain_points(L.chain, Q[:, sl])
                     for L, sl in zip(kin.legs, kin.joint_slices)], axis=1)


def anchors_in_base(robot: LegsLike, poses: npt.ArrayLike) -> np.ndarray:
    """(m,k,3) anchors p_i = T_B,A p''_i (eq. 11) for poses (m,4,4).

    The platform raised 0.4 m: the first anchor 0.41 m out at 240 deg, 0.4 m up:

    >>> T = np.eye(4); T[2, 3] = 0.4
    >>> anchors_in_base(paper_robot, T[None])[0, 0].round(4)
    array([-0.205 , -0.3551,  0.4   ])
    """
    P = np.asarray(poses, dtype=float)
    out: np.ndarray = np.einsum("mij,kj->mki", P[:, :3, :3], as_legs(robot).anchor_points) + P[:, None, :3, 3]
    return out


def index_sets(robot: LegsLike) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Positions of the active and passive joints in a full joint vector, and per leg the passive ones.

    >>> act, pas, leg_pas = index_sets(paper_robot)            # the paper robot's elbows are passive
    >>> act, pas, leg_pas
    (array([0, 1, 3, 4, 6, 7]), array([2, 5, 8]), [array([2]), array([2]), array([2])])
    """
    kin = as_legs(robot)
    mask = kin.active_mask
    leg_pas = [np.flatnonzero(~mask[sl]) for sl in kin.joint_slices]
    return np.flatnonzero(mask), np.flatnonzero(~mask), leg_pas


def leg_branch_signs(kin: LegSet, joints: npt.ArrayLike) -> np.ndarray:
    """(m,k) sign of det(dp_i/dq_i) per leg (0 where the leg Jacobian is not square):
    which side of its singularity each leg is on, the label of a working mode's branch.

    The paper robot's home is on the +1 branch of every leg; leg 1's other IK solution at
    home (the shoulder turned the other way, q_12 = -1.2667) is on the -1 branch:

    >>> J = paper_robot.kin.mode.home_joints.copy()
    >>> other = J.copy(); other[:3] = (-0.1541, -1.2667, 0.2423)
    >>> J[:3].round(4), leg_branch_signs(paper_robot.kin, np.stack([J, other]))
    (array([1.6132, 1.2667, 0.2423]), array([[ 1,  1,  1],
           [-1,  1,  1]]))
    """
    Q = np.atleast_2d(np.asarray(joints, dtype=float))
    out = np.zeros((Q.shape[0], len(kin.legs)), dtype=int)
    for i, (L, sl) in enumerate(zip(kin.legs, kin.joint_slices)):
        if L.n == 3:
            _, J = leg_end_jacobian_wrt_joints(L.chain, Q[:, sl])
            out[:, i] = np.sign(np.linalg.det(J)).astype(int)
    return out
