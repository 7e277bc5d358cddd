"""All legs at once: the leg-end kinematics of the calibration as one batch (eq. 7-8, 19-23).

The fit evaluates the leg ends, their parameter Jacobians (eq. 19) and joint
Jacobians of every leg at the same readings once per iteration, and the leg
ends alone for every damped trial step.  Leg by leg that is thousands of small
numpy calls; here the legs are padded to one joint count ``n`` (a missing
joint: identity frame, zero twist, reading 0, so it does not move and its
columns are dropped) and the poses of all ``k`` legs form one batch: arrays here
are leg-major, (k, m, ...).

* :class:`LegArrays` -- the fit's legs as arrays: frames ``T_{j-1,j}(0)`` (k, n, 4, 4),
  leg-end points ``p'`` (k, 3) and the anchor distances;
* :class:`JointMotion` -- what the readings fix for a whole fit: the joint
  exponentials ``exp(s_j^ q_j)`` as fixed matrices with per-reading coefficients, and
  the twists;
* :func:`leg_ends_by_leg` (trial steps: no frames) and :func:`pair_distances`;
* :func:`leg_frames` and :func:`frame_wrenches`, the one formula behind the parameter
  Jacobians: a force f at a leg end, seen in each leg frame as the wrench
  ``(R^T f, R^T ((p - o) x f))``, paired with a frame's error twist, is ``f . dp``;
  unit forces give the leg-end Jacobian (:func:`leg_end_jacobians_wrt_parameters`,
  eq. 19), the pairs' unit vectors the distance rows (:func:`distance_rows`,
  eq. 21-23) without forming the legs' J; the joint Jacobians are the kinematics'
  (:func:`~modular_pkm.kinematics.legs.jacobian_wrt_joints_from_frames`,
  :func:`~modular_pkm.kinematics.legs.distance_jacobian_wrt_joints`) on these frames;
* :func:`corrected` -- the update of eq. (30) for all frames;
  :func:`scale_direction` and :func:`leg_mobility` on the same arrays.

Thousands of poses are linearised in blocks (:data:`POSE_BLOCK`).

The per-chain functions of :mod:`.error_model` are these with ``k = 1`` or the
robot's legs, so each formula exists once.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.kinematics.legs import distance_jacobian_wrt_joints, jacobian_wrt_joints_from_frames, leg_ends_from_frames
from modular_pkm.kinematics.vec3 import cross
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import anchor_distances, anchor_pairs  # noqa: F401  (the examples use anchor_distances)
from modular_pkm.support.arrays import FloatArray, IntArray

# ---------------------------------------------------------------------------
# the model and the readings as padded arrays
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class LegArrays:
    """A robot's legs as arrays, padded to ``n`` joints: ``frames`` (k, n, 4, 4)
    ``T_{j-1,j}(0)`` (identity for a padded joint), ``tips`` (k, 3) the leg-end
    points ``p'`` in the last real joint's frame, and ``a`` the anchor distances."""

    frames: FloatArray
    tips: FloatArray
    a: FloatArray


@dataclass(frozen=True)
class JointMotion:
    """What the readings fix for a fit: each joint's motion ``exp(s_j^ q_j) = I + sum_t c_t K_t``
    (:func:`modular_pkm.model.poe.joint_exp_terms`) as ``coeffs`` (n, T, k, m) and ``screws``
    (n, T, k, 4, 4) (zero for a missing term and a padded joint), ``twists`` (n, k, 6) (zero
    when padded) and ``joints`` the real joint count of each leg."""

    coeffs: FloatArray
    screws: FloatArray
    twists: FloatArray
    joints: tuple[int, ...]

    @property
    def n_poses(self) -> int:
        return int(self.coeffs.shape[3])

    def poses(self, sl: slice) -> "JointMotion":
        """The motion of the poses ``sl`` (a view).

        >>> motion = joint_motion(paper_robot.kin.chains, [np.zeros((10, 3))] * 3)
        >>> motion.n_poses, motion.poses(slice(2, 5)).n_poses
        (10, 3)
        """
        return JointMotion(self.coeffs[..., sl], self.screws, self.twists, self.joints)


#: poses per block of a linearisation: bounds the per-pose temporaries (a few MB a block, however
#: many poses); at 5,000 poses 1,024 measured faster than smaller blocks and than none
POSE_BLOCK = 1024


def pose_blocks(m: int) -> list[slice]:
    """Slices of at most :data:`POSE_BLOCK` poses covering ``range(m)``.

    >>> pose_blocks(2500)
    [slice(0, 1024, None), slice(1024, 2048, None), slice(2048, 2500, None)]
    """
    return [slice(i, min(i + POSE_BLOCK, m)) for i in range(0, m, POSE_BLOCK)]


def leg_arrays(chains: Sequence[poe.Chain], a: npt.ArrayLike) -> LegArrays:
    """The :class:`LegArrays` of chains (padded with identity frames to the longest leg).

    >>> arrays = leg_arrays(paper_robot.kin.chains, anchor_distances(paper_robot))
    >>> arrays.frames.shape, arrays.tips.shape, bool(np.array_equal(arrays.frames[2], paper_robot.kin.chains[2].frames))
    ((3, 3, 4, 4), (3, 3), True)
    """
    n = max(c.n for c in chains)
    frames = np.broadcast_to(np.eye(4), (len(chains), n, 4, 4)).copy()
    for i, c in enumerate(chains):
        frames[i, :c.n] = c.frames
    tips = np.array([c.tip[:3, 3] for c in chains])
    return LegArrays(frames, tips, np.asarray(a, dtype=float).copy())


def joint_motion(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray]) -> JointMotion:
    """The :class:`JointMotion` of readings ``Qs`` (one (m, n_i) array per leg), each joint's
    terms by :func:`modular_pkm.model.poe.joint_exp_terms` (eq. 5-6).

    A revolute joint's ``exp(s^ q) = I + sin q K + (1 - cos q) K^2``: two terms.

    >>> motion = joint_motion(paper_robot.kin.chains, [np.array([[0.5, 0.0, 0.0]])] * 3)
    >>> motion.coeffs.shape, motion.n_poses, motion.joints
    ((3, 2, 3, 1), 1, (3, 3, 3))
    >>> np.round(motion.coeffs[0, :, 0, 0], 6).tolist()             # sin 0.5, 1 - cos 0.5
    [0.479426, 0.122417]
    """
    n, k = max(c.n for c in chains), len(chains)
    m = np.atleast_2d(Qs[0]).shape[0]
    # no pitched joint: two terms (the terms' matrices do not depend on the readings)
    terms = max(len(poe.joint_exp_terms(s, [0.0])) for c in chains for s in c.twists)
    coeffs, screws = np.zeros((n, terms, k, m)), np.zeros((n, terms, k, 4, 4))
    twists = np.zeros((n, k, 6))
    for i, (c, Qi) in enumerate(zip(chains, Qs)):
        Qi = np.atleast_2d(Qi)
        twists[:c.n, i] = c.twists
        for j in range(c.n):
            for t, (cf, K) in enumerate(poe.joint_exp_terms(c.twists[j], Qi[:, j])):
                coeffs[j, t, i], screws[j, t, i] = cf, K
    return JointMotion(coeffs, screws, twists, tuple(c.n for c in chains))


def chains_from_arrays(chains: Sequence[poe.Chain], arrays: LegArrays) -> list[poe.Chain]:
    """The chains with the frames and leg-end points of ``arrays`` (all else kept).

    >>> arrays = leg_arrays(paper_robot.kin.chains, anchor_distances(paper_robot))
    >>> back = chains_from_arrays(paper_robot.kin.chains, arrays)
    >>> bool(np.array_equal(back[0].tip, paper_robot.kin.chains[0].tip)), back[0].joint_names
    (True, ('leg1_q1', 'leg1_q2', 'leg1_q3'))
    """
    out = []
    for i, c in enumerate(chains):
        tip = c.tip.copy()
        tip[:3, 3] = arrays.tips[i]
        out.append(poe.replace_chain(c, frames=arrays.frames[i, :c.n], tip=tip))
    return out


# ---------------------------------------------------------------------------
# leg ends, frames and Jacobians (eq. 7-8, 19)
# ---------------------------------------------------------------------------


def leg_ends_by_leg(arrays: LegArrays, motion: JointMotion) -> FloatArray:
    """Leg ends ``p`` (k, m, 3) (eq. 8) without the frames (the fit's trial steps): ``p'``
    pushed from the tip to the base, ``x <- T_{j-1,j}(0) exp(s_j^ q_j) x`` for ``j = n..1``
    (homogeneous x; the exponential as ``x + sum_t c_t K_t x``, stacked (m, 4) @ (4, 4)
    products per leg): :func:`~modular_pkm.model.poe.chain_points` for all legs at once.

    The same points as the chain's own forward kinematics:

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> arrays, motion = leg_arrays(chains, anchor_distances(paper_robot)), joint_motion(chains, Qs)
    >>> P = leg_ends_by_leg(arrays, motion)
    >>> P.shape, bool(np.allclose(P[1], poe.chain_points(chains[1], Qs[1]), atol=1e-14))
    ((3, 4, 3), True)
    """
    F, C, K = arrays.frames, motion.coeffs, motion.screws
    k, m = F.shape[0], motion.n_poses
    x = np.ones((k, m, 4))
    x[..., :3] = arrays.tips[:, None, :]
    for j in range(F.shape[1] - 1, -1, -1):
        x = x + sum(C[j, t][..., None] * (x @ K[j, t].transpose(0, 2, 1)) for t in range(C.shape[1]))
        x = x @ F[:, j].transpose(0, 2, 1)
    P: FloatArray = x[..., :3]
    return P


def leg_frames(arrays: LegArrays, motion: JointMotion) -> FloatArray:
    """``T_{B,j}(q)`` for ``j = 0..n`` (``T_{B,0} = I``), every leg and pose: (n+1, k, m, 4, 4).

    ``T_{B,j} = M_j exp(s_j^ q_j) = M_j + sum_t c_t M_j K_t`` with ``M_j = T_{B,j-1} T_{j-1,j}(0)``
    (eq. 7, 12): per joint a few stacked (4m, 4) @ (4, 4) products per leg (a batched
    4x4 product per pose is slower).

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> arrays, motion = leg_arrays(chains, anchor_distances(paper_robot)), joint_motion(chains, Qs)
    >>> T = leg_frames(arrays, motion)
    >>> T.shape, bool(np.allclose(T[1:, 0, 2], poe.chain_frames(chains[0], Qs[0][2])[:3]))
    ((4, 3, 4, 4, 4), True)
    """
    F, C, K = arrays.frames, motion.coeffs, motion.screws
    k, n, m = F.shape[0], F.shape[1], motion.n_poses
    out = np.empty((n + 1, k, m, 4, 4))
    out[0] = np.eye(4)
    for j in range(n):
        M = F[:, j] if j == 0 else out[j].reshape(k, 4 * m, 4) @ F[:, j]          # (k, 4, 4) or (k, 4m, 4)
        Tj = out[j + 1]
        Tj[...] = M.reshape(k, -1, 4, 4)
        for t in range(C.shape[1]):
            Tj += C[j, t][..., None, None] * (M @ K[j, t]).reshape(k, -1, 4, 4)
    return out


def _leg_ends_of_frames(T: FloatArray, arrays: LegArrays) -> FloatArray:
    """Leg ends (k, m, 3) from the frames of :func:`leg_frames` (eq. 8,
    :func:`~modular_pkm.kinematics.legs.leg_ends_from_frames`).

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> arrays, motion = leg_arrays(chains, anchor_distances(paper_robot)), joint_motion(chains, Qs)
    >>> bool(np.allclose(_leg_ends_of_frames(leg_frames(arrays, motion), arrays), leg_ends_by_leg(arrays, motion)))
    True
    """
    return leg_ends_from_frames(T[-1], arrays.tips[:, None, :])


def frame_wrenches(T: FloatArray, P: FloatArray, F: FloatArray) -> FloatArray:
    """Forces ``F`` (k, m, c, 3) acting at the leg ends ``P`` (k, m, 3), as wrenches in every
    frame ``j = 0..n`` of :func:`leg_frames`: (n+1, k, m, c, 6), ``(f_j, tau_j)`` with

        f_j = R_j^T f,        tau_j = R_j^T ((p - o_j) x f)

    for ``T_{B,j} = (R_j, o_j)`` (``T_{B,0} = I``, as :func:`leg_frames` gives).  Paired with
    a twist ``xi = (v, w)`` in frame j, ``f_j.v + tau_j.w = f . dp`` is the work of f on the
    leg end's motion ``dp = R_j v + (R_j w) x (p - o_j)`` (the dual of the twist's adjoint
    map): with ``f`` a unit vector these are the rows of the leg-end Jacobian (eq. 19), with
    ``f = u_ik`` those of the distance Jacobian (eq. 21-23), per frame correction.

    The wrench in the base frame (j = 0) of a unit force along x at p is ``(e_x, p x e_x)``:

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> arrays, motion = leg_arrays(chains, anchor_distances(paper_robot)), joint_motion(chains, Qs)
    >>> T, P = leg_frames(arrays, motion), leg_ends_by_leg(arrays, motion)
    >>> W = frame_wrenches(T, P, np.broadcast_to([[1.0, 0.0, 0.0]], P.shape[:2] + (1, 3)))
    >>> bool(np.allclose(W[0, 0, 0, 0], np.r_[1.0, 0.0, 0.0, np.cross(P[0, 0], [1.0, 0.0, 0.0])]))
    True
    """
    R, o = T[..., :3, :3], T[..., :3, 3]
    n1, k, m, c = T.shape[0], T.shape[1], T.shape[2], F.shape[-2]
    Y = np.empty((n1, k, m, c, 2, 3))                                # per force: f, then tau (in B)
    Y[..., 0, :] = F
    Y[..., 1, :] = cross((P[None] - o)[:, :, :, None, :], F)
    W = np.empty(Y.shape)
    W[0] = Y[0]                                                      # T_{B,0} = I
    rows = (n1 - 1, k, m, 2 * c, 3)
    np.matmul(Y[1:].reshape(rows), R[1:], out=W[1:].reshape(rows))   # rows y^T R = (R^T y)^T
    out: FloatArray = W.reshape(n1, k, m, c, 6)
    return out


def parameter_rows(W: FloatArray) -> FloatArray:
    """The rows ``f . dp`` (k, m, c, 6n+3) in the error parameters of each leg (eq. 19 layout:
    ``dt_1 .. dt_n`` then ``dp'``) from the wrenches of :func:`frame_wrenches`: the correction
    of ``T_{j-1,j}(0)`` acts in frame j-1 (``W_{j-1}``, j = 1..n) and ``dp'`` in frame n.

    >>> W = np.arange(2 * 1 * 1 * 1 * 6, dtype=float).reshape(2, 1, 1, 1, 6)     # one joint: frames 0, 1
    >>> parameter_rows(W)[0, 0, 0].tolist()            # frame 0's wrench, then frame 1's force
    [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
    """
    n = W.shape[0] - 1
    k, m, c = W.shape[1:4]
    out = np.empty((k, m, c, 6 * n + 3))
    out[..., :6 * n].reshape(k, m, c, n, 6)[...] = np.moveaxis(W[:n], 0, -2)   # a view: blocks in place
    out[..., 6 * n:] = W[n, ..., :3]
    return out


def leg_end_jacobians_wrt_parameters(T: FloatArray, arrays: LegArrays) -> tuple[FloatArray, FloatArray]:
    """Leg ends ``p`` (k, m, 3) and ``J`` (k, m, 3, 6n+3) with ``dp = J dt`` (eq. 19), from the
    frames ``T`` of :func:`leg_frames`, by :func:`frame_wrenches` with unit forces.

    ``J = [T_{p_B}  R_{B,1} T_{p_1}  ...  R_{B,n-1} T_{p_{n-1}}  R_{B,n}]`` where ``p_j`` is the
    leg end in frame j and ``T_p = [I -p^]`` (eq. 16).  A padded joint's columns are there;
    :func:`per_leg` drops them. The joints' Jacobian is the kinematics'
    (:func:`modular_pkm.kinematics.leg_end_jacobian_wrt_joints`).

    The last block is ``R_{B,n}``: a leg-end correction dp' in the last frame moves p by R dp':

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> arrays, motion = leg_arrays(chains, anchor_distances(paper_robot)), joint_motion(chains, Qs)
    >>> T = leg_frames(arrays, motion)
    >>> P, J = leg_end_jacobians_wrt_parameters(T, arrays)
    >>> J.shape, bool(np.allclose(J[..., 18:], T[-1, ..., :3, :3]))
    ((3, 4, 3, 21), True)
    """
    P = _leg_ends_of_frames(T, arrays)
    W = frame_wrenches(T, P, np.broadcast_to(np.eye(3), P.shape[:2] + (3, 3)))
    return P, parameter_rows(W)


# ---------------------------------------------------------------------------
# leg-end distances and their Jacobians (eq. 20-23)
# ---------------------------------------------------------------------------


def pair_distances(P: FloatArray) -> FloatArray:
    """Leg-end distances (m, pairs) ``a_ik = |p_k - p_i|`` (eq. 20) of leg ends P (k, m, 3).

    >>> pair_distances(np.array([[[0.0, 0, 0]], [[3.0, 0, 0]], [[3.0, 4.0, 0]]]))     # a12, a23, a31
    array([[3., 4., 5.]])
    """
    first, second = _pair_legs(P.shape[0])
    diff = P[second] - P[first]                                      # (pairs, m, 3)
    d: FloatArray = np.sqrt((diff * diff).sum(axis=-1)).T
    return d


@functools.lru_cache(maxsize=16)
def _pair_legs(k: int) -> tuple[IntArray, IntArray]:
    """(first legs, second legs) of the anchor pairs, as index arrays."""
    pairs = np.array(anchor_pairs(k)).reshape(-1, 2)
    return pairs[:, 0], pairs[:, 1]


@functools.lru_cache(maxsize=16)
def _leg_pairs(k: int) -> tuple[IntArray, FloatArray]:
    """Per leg the pairs it is in (k, k-1) and its sign there (k, k-1, 1, 1): +1 as the pair's
    second leg (``d a_ik = u^T (dp_k - dp_i)``), -1 as its first."""
    first, second = _pair_legs(k)
    index = np.array([[r for r in range(len(first)) if leg in (first[r], second[r])] for leg in range(k)])
    sign = np.where(second[index] == np.arange(k)[:, None], 1.0, -1.0)
    return index, sign[..., None, None]


@functools.lru_cache(maxsize=16)
def _kept_columns(joints: tuple[int, ...], per_joint: int, per_tip: int) -> IntArray | None:
    """Columns of the legs' padded blocks (leg by leg, ``per_joint`` per joint then ``per_tip``)
    that belong to real joints, or None when no leg is padded."""
    n = max(joints)
    if all(j == n for j in joints):
        return None
    width = per_joint * n + per_tip
    cols = [i * width + np.r_[np.arange(per_joint * j), per_joint * n + np.arange(per_tip)]
            for i, j in enumerate(joints)]
    return np.concatenate(cols)


def distance_rows(T: FloatArray, arrays: LegArrays, motion: JointMotion,
                  joints: bool = False) -> tuple[FloatArray, ...]:
    """Distances ``d`` (m, pairs), their Jacobian (m, pairs, n_frame) in the leg parameters
    (eq. 21-23, the J of eq. 25) and, with ``joints``, in the joint readings (m, pairs, N),
    all legs' joints in ``robot.joint_names`` order; from the frames ``T`` of :func:`leg_frames`.

    ``d(a_ik) = u_ik^T (J_k dt_k - J_i dt_i)`` with ``u_ik = (p_k - p_i)/a_ik``: the force
    ``+u_ik`` at leg end k and ``-u_ik`` at leg end i, in the frames of each leg
    (:func:`frame_wrenches`), gives the rows without forming the legs' J.  The joint rows
    are the kinematics' distance Jacobian
    (:func:`~modular_pkm.kinematics.legs.distance_jacobian_wrt_joints`) of the legs' joint
    Jacobians on these frames.

    The rows are ``u^T (J_k - J_i)`` of the legs' J:

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> arrays, motion = leg_arrays(chains, anchor_distances(paper_robot)), joint_motion(chains, Qs)
    >>> T = leg_frames(arrays, motion)
    >>> P, J = leg_end_jacobians_wrt_parameters(T, arrays)
    >>> d, Jd = distance_rows(T, arrays, motion)
    >>> u = (P[1] - P[0]) / d[:, :1]                                 # a12: legs 1 and 2
    >>> bool(np.allclose(Jd[:, 0, 21:42], np.einsum("mi,mij->mj", u, J[1]))), Jd.shape
    (True, (4, 3, 63))
    """
    P = _leg_ends_of_frames(T, arrays)
    k = P.shape[0]
    first, second = _pair_legs(k)
    diff = P[second] - P[first]                                      # (pairs, m, 3)
    d = np.sqrt((diff * diff).sum(axis=-1))
    u = diff / d[..., None]
    index, sign = _leg_pairs(k)
    F = (u[index] * sign).transpose(0, 2, 1, 3)                      # (k, m, k-1, 3): each leg's forces
    W = frame_wrenches(T, P, F)
    Jd = _pairs_to_columns(parameter_rows(W), index, len(first), _kept_columns(motion.joints, 6, 3))
    if not joints:
        return d.T, Jd
    return d.T, Jd, _joint_rows(T, P, motion)


def distance_joint_rows(T: FloatArray, arrays: LegArrays, motion: JointMotion) -> tuple[FloatArray, FloatArray]:
    """Distances ``d`` (m, pairs) and their Jacobian (m, pairs, N) in the joint readings from the
    frames ``T`` of :func:`leg_frames`: :func:`distance_rows` without the parameter rows (what a
    streamed fit's first pass over the poses needs: the whitening and the residual).

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> arrays, motion = leg_arrays(chains, anchor_distances(paper_robot)), joint_motion(chains, Qs)
    >>> T = leg_frames(arrays, motion)
    >>> d, _, Jq = distance_rows(T, arrays, motion, joints=True)
    >>> [bool(np.array_equal(u, v)) for u, v in zip(distance_joint_rows(T, arrays, motion), (d, Jq))]
    [True, True]
    """
    P = _leg_ends_of_frames(T, arrays)
    return pair_distances(P), _joint_rows(T, P, motion)


def _joint_rows(T: FloatArray, P: FloatArray, motion: JointMotion) -> FloatArray:
    """The distances' joint Jacobian (m, pairs, N) at leg ends P (k, m, 3), frames T."""
    Jq = jacobian_wrt_joints_from_frames(T[1:], motion.twists[:, :, None, :], P)      # (k, m, 3, n)
    _, Jdq = distance_jacobian_wrt_joints(P, Jq, anchor_pairs(P.shape[0]), widths=motion.joints)
    out: FloatArray = Jdq
    return out


def _pairs_to_columns(G: FloatArray, index: IntArray, n_pairs: int, keep: Optional[IntArray]) -> FloatArray:
    """Per-leg rows (k, m, k-1, c) of the pairs ``index`` (k, k-1) -> (m, pairs, k*c): leg after
    leg, zero where a leg is not in the pair, padded columns dropped."""
    k, m, _, c = G.shape
    out = np.zeros((m, n_pairs, k, c))
    out[:, index, np.arange(k)[:, None]] = G.transpose(1, 0, 2, 3)
    flat: FloatArray = out.reshape(m, n_pairs, k * c)
    return flat if keep is None else flat[..., keep]


def per_leg(J: FloatArray, joints: Sequence[int]) -> list[FloatArray]:
    """The legs' parameter Jacobians (k, m, 3, 6n+3) of :func:`leg_end_jacobians_wrt_parameters` as one
    (m, 3, 6n_i+3) array per leg, a padded leg's padded columns dropped.

    A 2-joint leg padded to 3 joints loses the 6 columns of its padded frame:

    >>> [j.shape for j in per_leg(np.zeros((2, 5, 3, 21)), [3, 2])]
    [(5, 3, 21), (5, 3, 15)]
    """
    n = max(joints)
    return [J[i] if nj == n else J[i][..., np.r_[:6 * nj, 6 * n:6 * n + 3]] for i, nj in enumerate(joints)]


# ---------------------------------------------------------------------------
# the update of eq. (30)
# ---------------------------------------------------------------------------


def _exp6(dt: FloatArray) -> FloatArray:
    """``exp(dt^)`` (..., 4, 4) of error twists (..., 6) (v, w) by ``pinocchio.exp6``: for the few
    frames of a robot a loop over the C++ exponential is faster than any numpy batch."""
    flat = dt.reshape(-1, 6)
    out: FloatArray = np.array([pin.exp6(t).homogeneous for t in flat]).reshape(dt.shape[:-1] + (4, 4))
    return out


def corrected(arrays: LegArrays, x: npt.ArrayLike, layout: ParameterLayout) -> LegArrays:
    """The update of eq. (30) for every frame at once: ``T_new = exp(dt^) T_old``,
    ``p'_new = p'_old + dp'``, ``a_new = a_old + da*`` (``layout``: a
    :class:`~.parameters.ParameterLayout`).

    A rotation dw_z = 0.1 rad on leg 2's second frame, and 1 mm on a31:

    >>> from modular_pkm.calibration.parameters import ParameterLayout
    >>> arrays = leg_arrays(paper_robot.kin.chains, anchor_distances(paper_robot))
    >>> x = np.zeros(66); x[21 + 6 + 5], x[65] = 0.1, 1e-3
    >>> new = corrected(arrays, x, ParameterLayout((3, 3, 3)))
    >>> R = new.frames[1, 1, :3, :3] @ arrays.frames[1, 1, :3, :3].T
    >>> round(float(np.arctan2(R[1, 0], R[0, 0])), 12), round(float(new.a[2] - arrays.a[2]), 12)
    (0.1, 0.001)
    """
    x = np.asarray(x, dtype=float)
    k, n = arrays.frames.shape[:2]
    if all(nj == n for nj in layout.leg_sizes):                     # no padding: x is (k, 6n+3) leg by leg
        xl = x[:layout.n_frame].reshape(k, 6 * n + 3)
        dt, dp = xl[:, :6 * n].reshape(k, n, 6), xl[:, 6 * n:]
    else:
        dt, dp = np.zeros((k, n, 6)), np.empty((k, 3))
        for i, nj in enumerate(layout.leg_sizes):
            xi = x[layout.leg_slice(i)]
            dt[i, :nj] = xi[:6 * nj].reshape(nj, 6)
            dp[i] = xi[6 * nj:]
    return LegArrays(_exp6(dt) @ arrays.frames, arrays.tips + dp, arrays.a + x[layout.distance_slice])


# ---------------------------------------------------------------------------
# the scale direction and the legs' mobility
# ---------------------------------------------------------------------------


def scale_direction(arrays: LegArrays, layout: ParameterLayout) -> FloatArray:
    """The first-order uniform scaling of the robot about B as a parameter vector (eq. 27
    layout): each frame's translation grows by itself (``dv = t_{j-1,j}``: ``exp((eps t,
    0)^) T`` moves T's origin by ``eps t``), ``dp' = p'`` and ``da* = a``.

    >>> from modular_pkm.calibration.parameters import ParameterLayout
    >>> arrays = leg_arrays(paper_robot.kin.chains, anchor_distances(paper_robot))
    >>> s = scale_direction(arrays, ParameterLayout((3, 3, 3)))
    >>> bool(np.array_equal(s[:3], arrays.frames[0, 0, :3, 3])), bool(np.array_equal(s[63:], arrays.a))
    (True, True)
    """
    s = np.zeros(layout.n)
    for i, nj in enumerate(layout.leg_sizes):
        o = layout.leg_offsets[i]
        s[o:o + 6 * nj].reshape(nj, 6)[:, :3] = arrays.frames[i, :nj, :3, 3]
        s[o + 6 * nj:o + 6 * nj + 3] = arrays.tips[i]
    s[layout.distance_slice] = arrays.a
    return s


def leg_mobility(Jq: FloatArray, joints: Sequence[int]) -> FloatArray:
    """Per leg: the median over poses of ``|dd/dq_leg|_F`` (m per rad) from the distances'
    joint Jacobian ``Jq`` (m, pairs, N): how much the leg-end distances move with that
    leg's joints (0 when its leg end stops moving).

    >>> Jq = np.zeros((3, 3, 9)); Jq[:, 0, 0] = [1.0, 2.0, 3.0]; Jq[:, :, 4] = 1.0
    >>> leg_mobility(Jq, [3, 3, 3]).tolist()             # leg 1: median 2; leg 2: sqrt(3); leg 3: still
    [2.0, 1.7320508075688772, 0.0]
    """
    from modular_pkm.calibration.noise import column_medians

    return column_medians(leg_motion(Jq, joints))


def leg_motion(Jq: FloatArray, joints: Sequence[int]) -> FloatArray:
    """Per pose and leg ``|dd/dq_leg|_F`` (m, k) of the distances' joint Jacobian ``Jq`` (m, pairs,
    N): what :func:`leg_mobility` takes the medians of (a streamed fit keeps these, not Jq).

    >>> Jq = np.zeros((1, 3, 9)); Jq[0, :, 4] = 1.0
    >>> leg_motion(Jq, [3, 3, 3]).tolist()
    [[0.0, 1.7320508075688772, 0.0]]
    """
    per_joint = np.sum(Jq * Jq, axis=1)                              # (m, N)
    per_leg = np.add.reduceat(per_joint, np.concatenate([[0], np.cumsum(joints)[:-1]]), axis=1)
    out: FloatArray = np.sqrt(per_leg)
    return out
