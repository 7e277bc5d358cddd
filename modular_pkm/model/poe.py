"""Local product-of-exponentials (local POE) kinematics of serial chains.

Yang, Chen et al., "Self-calibration of three-legged modular reconfigurable
parallel robots based on leg-end distance errors", section 3.1.  A chain of
``n`` moving joints is described by

* the initial poses ``T_{j-1,j}(0)`` of each joint frame in the previous one
  (eq. 1-2; ``T_{B,1}(0) = T_{B,0} T_{0,1}(0)`` for the first, eq. 12),
* the twist coordinates ``s_j = (v_j, w_j)`` of each joint expressed in its own
  frame (eq. 3-4): ``(0, w)`` for a revolute joint, ``(v, 0)`` for a prismatic
  one, with a unit axis,
* the pose of the tip in the last joint frame (the leg end ``p'`` of eq. 8).

Then ``T_{B,n}(q) = prod_j T_{j-1,j}(0) exp(s_j^ q_j)`` (eq. 7-8).

Style: one small pure function per concept, numpy arrays in and out, in the
manner of Lynch & Park's ``modern_robotics/core.py``.  The only object is the
frozen :class:`Chain` record.  This module is the math alone; a chain is read
from a URDF, and mapped back to URDF joint origins, by :mod:`.poe_urdf`.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np
import numpy.typing as npt

__all__ = [
    "Chain",
    "skew",
    "twist_hat",
    "twist_exp",
    "twist_exp_batch",
    "inv_se3",
    "chain_fk",
    "chain_frames",
    "chain_points",
    "chain_joint_exps",
    "joint_exp_terms",
    "chain_frames_batch",
    "replace_chain",
]

#: Joint types a chain may contain (URDF ``continuous`` is stored as revolute).
MOVING_TYPES = ("revolute", "prismatic")

_EYE4 = np.eye(4)


# ---------------------------------------------------------------------------
# the chain record
# ---------------------------------------------------------------------------


def _frozen_array(a: npt.ArrayLike, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.array(a, dtype=float, copy=True)
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {arr.shape}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Chain:
    """A serial chain in local POE form (eq. 1, 7, 8, 12).

    Attributes
    ----------
    root, tip_link : names of the base link B and of the tip link.
    joint_names : URDF names of the ``n`` moving joints, base to tip.
    joint_types : ``'revolute'`` or ``'prismatic'`` for each moving joint.
    frames : (n,4,4) ``T_{j-1,j}(0)``; ``frames[0] = T_{B,1}(0)`` includes every
        fixed joint between the root and the first moving joint (eq. 12),
        ``frames[j]`` the fixed joints between moving joint ``j-1``'s child
        link and moving joint ``j``.
    twists : (n,6) twist coordinates ``s_j = (v, w)`` in frame ``j`` (eq. 3).
    tip : (4,4) pose of the tip link in the last moving joint's frame
        (fixed joints folded); ``tip[:3, 3]`` is the paper's ``p'``.
    fixed_before : (n,4,4) product of the fixed joints preceding moving joint
        ``j``'s own ``<origin>``: ``frames[j] = fixed_before[j] @ origin_j``.
    tip_joint : the last fixed joint (whose child is the tip link), or None
        if the tip link is the last moving joint's child.
    tip_fixed_before : (4,4) product of the fixed joints between the last
        moving joint and ``tip_joint``'s origin:
        ``tip = tip_fixed_before @ origin(tip_joint)``.

    A one-joint chain: a revolute joint about z at the base, its tip 1 m along x:

    >>> T = np.eye(4); T[0, 3] = 1.0
    >>> arm = Chain("B", "tip", ("q",), ("revolute",), frames=[np.eye(4)], twists=[[0, 0, 0, 0, 0, 1]], tip=T)
    >>> arm.n, arm.end_point, arm.revolute
    (1, array([1., 0., 0.]), array([ True]))
    """

    root: str
    tip_link: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    frames: np.ndarray
    twists: np.ndarray
    tip: np.ndarray = field(default_factory=lambda: np.eye(4))
    fixed_before: Optional[np.ndarray] = None
    tip_joint: Optional[str] = None
    tip_fixed_before: Optional[np.ndarray] = None
    #: per joint: True for a revolute joint, precomputed so no code compares type strings
    revolute: np.ndarray = field(init=False, repr=False)
    #: per joint: True for a prismatic joint (``~revolute``)
    prismatic: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        names = tuple(self.joint_names)
        types = tuple(self.joint_types)
        n = len(names)
        if len(types) != n:
            raise ValueError(f"{n} joint names but {len(types)} joint types")
        bad = [t for t in types if t not in MOVING_TYPES]
        if bad:
            raise ValueError(f"joint types must be 'revolute' or 'prismatic', got {bad}")
        fb = np.broadcast_to(_EYE4, (n, 4, 4)) if self.fixed_before is None else self.fixed_before
        tfb = _EYE4 if self.tip_fixed_before is None else self.tip_fixed_before
        set_ = object.__setattr__
        set_(self, "joint_names", names)
        set_(self, "joint_types", types)
        set_(self, "frames", _frozen_array(self.frames, (n, 4, 4), "frames"))
        set_(self, "twists", _frozen_array(self.twists, (n, 6), "twists"))
        set_(self, "tip", _frozen_array(self.tip, (4, 4), "tip"))
        set_(self, "fixed_before", _frozen_array(fb, (n, 4, 4), "fixed_before"))
        set_(self, "tip_fixed_before", _frozen_array(tfb, (4, 4), "tip_fixed_before"))
        rev = np.array([t == "revolute" for t in types], dtype=bool)
        rev.setflags(write=False)
        pri = ~rev
        pri.setflags(write=False)
        set_(self, "revolute", rev)
        set_(self, "prismatic", pri)

    @property
    def n(self) -> int:
        """Number of moving joints."""
        return len(self.joint_names)

    @property
    def end_point(self) -> np.ndarray:
        """``p'``: the tip position in the last moving joint's frame (eq. 8)."""
        return np.array(self.tip[:3, 3])


def replace_chain(chain: Chain, frames: Optional[npt.ArrayLike] = None, tip: Optional[npt.ArrayLike] = None,
                  **changes: Any) -> Chain:
    """A copy of ``chain`` with new ``frames`` and/or ``tip`` (and any other
    field given by keyword); a thin wrapper over :func:`dataclasses.replace`.

    >>> arm = Chain("B", "tip", ("q",), ("revolute",), frames=[np.eye(4)], twists=[[0, 0, 0, 0, 0, 1]])
    >>> T = np.eye(4); T[:3, 3] = (0.5, 0.0, 0.0)
    >>> replace_chain(arm, tip=T).end_point, arm.end_point
    (array([0.5, 0. , 0. ]), array([0., 0., 0.]))
    """
    if frames is not None:
        changes["frames"] = frames
    if tip is not None:
        changes["tip"] = tip
    return dataclasses.replace(chain, **changes)


# ---------------------------------------------------------------------------
# Lie-group helpers
# ---------------------------------------------------------------------------


def skew(w: npt.ArrayLike) -> np.ndarray:
    """The 3x3 skew-symmetric matrix ``w^`` with ``w^ x = w x x`` (eq. 4).

    Works on a stack of vectors too: (..., 3) -> (..., 3, 3).

    >>> skew([1, 2, 3]) @ [4, 5, 6]            # = (1, 2, 3) x (4, 5, 6)
    array([-3.,  6., -3.])
    """
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def twist_hat(s: npt.ArrayLike) -> np.ndarray:
    """The 4x4 twist matrix ``s^ = [[w^, v], [0, 0]]`` of ``s = (v, w)`` (eq. 3).

    A turn about z with a drift along x, applied to the point (0, 1, 0):

    >>> twist_hat([1, 0, 0, 0, 0, 1]) @ [0, 1, 0, 1]
    array([0., 0., 0., 0.])
    """
    s = np.asarray(s, dtype=float)
    out = np.zeros((4, 4))
    out[:3, :3] = skew(s[3:])
    out[:3, 3] = s[:3]
    return out


def inv_se3(T: npt.ArrayLike) -> np.ndarray:
    """Inverse of a homogeneous transform: ``[[R^T, -R^T p], [0, 1]]``.

    The frame T turned a quarter turn about z, its origin at (1, 0, 0): the base point (1, 1, 0)
    is (1, 0, 0) in it:

    >>> T = twist_exp([0, 0, 0, 0, 0, 1], np.pi / 2); T[:3, 3] = (1, 0, 0)
    >>> (inv_se3(T) @ [1, 1, 0, 1]).round(12)
    array([1., 0., 0., 1.])
    >>> np.allclose(inv_se3(T) @ T, np.eye(4))
    True
    """
    T = np.asarray(T, dtype=float)
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def twist_exp_batch(s: npt.ArrayLike, q: npt.ArrayLike) -> np.ndarray:
    """``exp(s^ q_k)`` for each ``q_k`` in ``q``: a twist s (6,) and q (m,) give (m,4,4);
    twists (..., 6) with readings (..., m) give (..., m, 4, 4).

    With ``||w|| = 1``, ``theta = q`` (eq. 5-6, Lynch & Park eq. 3.88):

        R = I + sin(theta) w^ + (1 - cos(theta)) w^2
        p = (I theta + (1 - cos(theta)) w^ + (theta - sin(theta)) w^2) v

    which for the local twists of the paper reduces to eq. (5): ``p = 0`` for a
    revolute ``(0, w)`` and ``R = I, p = v q`` for a prismatic ``(v, 0)`` (w = 0: the
    same formula with ``w^ = 0``).  A non-unit ``w`` is handled by rescaling
    (``theta = ||w|| q``).

    A prismatic joint along x moved 0.5 m and 2 m:

    >>> twist_exp_batch([1, 0, 0, 0, 0, 0], [0.5, 2.0])[:, :3, 3]
    array([[0.5, 0. , 0. ],
           [2. , 0. , 0. ]])
    """
    s = np.asarray(s, dtype=float)
    q = np.asarray(q, dtype=float)
    q = np.atleast_1d(q) if s.ndim == 1 else q
    v, w = s[..., :3], s[..., 3:]
    wn = np.linalg.norm(w, axis=-1)
    wn = np.where(wn < 1e-12, 1.0, wn)[..., None]         # pure translation: w^ = 0, theta = q
    W = skew(w / wn)                                       # (..., 3, 3)
    W2 = W @ W
    vn = v / wn
    th = q * wn                                            # (..., m)
    st, ct = np.sin(th), np.cos(th)
    out = np.zeros(th.shape + (4, 4))
    out[..., 3, 3] = 1.0
    out[..., :3, :3] = (np.eye(3) + st[..., None, None] * W[..., None, :, :]
                        + (1.0 - ct)[..., None, None] * W2[..., None, :, :])
    if vn.any():  # a local revolute twist (0, w) has p = 0: skip the work
        Wv, W2v = (W @ vn[..., None])[..., 0], (W2 @ vn[..., None])[..., 0]
        out[..., :3, 3] = (th[..., None] * vn[..., None, :] + (1.0 - ct)[..., None] * Wv[..., None, :]
                           + (th - st)[..., None] * W2v[..., None, :])
    return out


def twist_exp(s: npt.ArrayLike, q: float) -> np.ndarray:
    """``exp(s^ q)`` as a 4x4 homogeneous matrix (eq. 5-6); see
    :func:`twist_exp_batch` for the formula.

    A quarter turn about z takes x to y:

    >>> twist_exp([0, 0, 0, 0, 0, 1], np.pi / 2).round(12)
    array([[ 0., -1.,  0.,  0.],
           [ 1.,  0.,  0.,  0.],
           [ 0.,  0.,  1.,  0.],
           [ 0.,  0.,  0.,  1.]])
    """
    out: np.ndarray = twist_exp_batch(s, [float(q)])[0]
    return out


# ---------------------------------------------------------------------------
# forward kinematics
# ---------------------------------------------------------------------------


def _check_q(chain: Chain, q: npt.ArrayLike) -> np.ndarray:
    q = np.asarray(q, dtype=float).ravel()
    if q.shape != (chain.n,):
        raise ValueError(f"chain {chain.root}->{chain.tip_link} has {chain.n} joints, got q of shape {q.shape}")
    return q


def chain_frames(chain: Chain, q: npt.ArrayLike) -> np.ndarray:
    """``T_{B,j}(q)`` for ``j = 1..n`` (after each joint's motion), and the tip
    pose ``T_{B,tip}(q)`` last; shape (n+1,4,4).

    ``T_{B,j}(q) = prod_{k<=j} T_{k-1,k}(0) exp(s_k^ q_k)`` (eq. 7); these are
    the ``T_{B,ij}`` that multiply the error twists in eq. (15)/(19).

    A planar arm of two 1 m links, the first turned a quarter turn up, the second back:
    its second joint sits at (0, 1, 0), its tip at (1, 1, 0).

    >>> Tx = np.eye(4); Tx[0, 3] = 1.0                    # 1 m along x
    >>> arm = Chain("B", "tip", ("q1", "q2"), ("revolute", "revolute"), frames=[np.eye(4), Tx],
    ...             twists=[[0, 0, 0, 0, 0, 1]] * 2, tip=Tx)
    >>> chain_frames(arm, [np.pi / 2, -np.pi / 2])[:, :3, 3].round(12)
    array([[0., 0., 0.],
           [0., 1., 0.],
           [1., 1., 0.]])
    """
    q = _check_q(chain, q)
    out = np.empty((chain.n + 1, 4, 4))
    T = np.eye(4)
    for j in range(chain.n):
        T = T @ chain.frames[j] @ twist_exp(chain.twists[j], q[j])
        out[j] = T
    out[chain.n] = T @ chain.tip
    return out


def chain_fk(chain: Chain, q: npt.ArrayLike) -> np.ndarray:
    """``T_{B,tip}(q) = prod_j (T_{j-1,j}(0) exp(s_j^ q_j)) T_tip`` (eq. 7/8).

    >>> Tx = np.eye(4); Tx[0, 3] = 1.0                    # 1 m along x
    >>> arm = Chain("B", "tip", ("q1", "q2"), ("revolute", "revolute"), frames=[np.eye(4), Tx],
    ...             twists=[[0, 0, 0, 0, 0, 1]] * 2, tip=Tx)
    >>> chain_fk(arm, [np.pi / 2, 0.0]).round(12)            # straight up: the tip at (0, 2, 0)
    array([[ 0., -1.,  0.,  0.],
           [ 1.,  0.,  0.,  2.],
           [ 0.,  0.,  1.,  0.],
           [ 0.,  0.,  0.,  1.]])
    """
    out: np.ndarray = chain_frames(chain, q)[-1]
    return out


def chain_joint_exps(chain: Chain, Q: npt.ArrayLike) -> np.ndarray:
    """``exp(s_j^ q_j)`` (n, m, 4, 4) for every joint and pose (eq. 5-6).

    The calibration's error model leaves twists and readings alone (section
    4.1), so it computes these once per fit and passes them to
    :func:`chain_frames_batch`.

    >>> Tx = np.eye(4); Tx[0, 3] = 1.0                    # 1 m along x
    >>> arm = Chain("B", "tip", ("q1", "q2"), ("revolute", "revolute"), frames=[np.eye(4), Tx],
    ...             twists=[[0, 0, 0, 0, 0, 1]] * 2, tip=Tx)
    >>> E = chain_joint_exps(arm, [[np.pi / 2, 0.0], [0.0, np.pi]])
    >>> E.shape, float(E[0, 0, 1, 0].round(12)), float(E[1, 1, 0, 0].round(12))     # sin(pi/2), cos(pi)
    ((2, 2, 4, 4), 1.0, -1.0)
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    return twist_exp_batch(chain.twists, Q.T)


def chain_frames_batch(chain: Chain, Q: npt.ArrayLike, exps: Optional[np.ndarray] = None) -> np.ndarray:
    """``T_{B,j}(q)`` for ``j = 0..n`` (``T_{B,0} = I``) and every pose: (n+1, m, 4, 4).

    ``T_{B,j}(q) = T_{B,j-1}(q) T_{j-1,j}(0) exp(s_j^ q_j)`` (eq. 7, 12);
    the loop runs over the few joints, every pose at once.  ``exps`` from
    :func:`chain_joint_exps` saves recomputing the joint motions; without them
    each joint's motion is applied by :func:`_times_joint_exp` (no 4x4 exponentials).
    Unlike :func:`chain_frames` it starts at the base and leaves the tip out:

    >>> Tx = np.eye(4); Tx[0, 3] = 1.0                    # 1 m along x
    >>> arm = Chain("B", "tip", ("q1", "q2"), ("revolute", "revolute"), frames=[np.eye(4), Tx],
    ...             twists=[[0, 0, 0, 0, 0, 1]] * 2, tip=Tx)
    >>> Q = [[np.pi / 2, -np.pi / 2], [0.0, 0.0]]
    >>> F = chain_frames_batch(arm, Q)
    >>> F.shape, F[2, :, :3, 3].round(12)                 # the second joint's frame in both poses
    ((3, 2, 4, 4), array([[0., 1., 0.],
           [1., 0., 0.]]))
    >>> np.allclose(F, chain_frames_batch(arm, Q, chain_joint_exps(arm, Q)))
    True
    """
    readings = np.atleast_2d(np.asarray(Q, dtype=float))
    n, m = (chain.n, readings.shape[0]) if exps is None else (exps.shape[0], exps.shape[1])
    out = np.empty((n + 1, m, 4, 4))
    out[0] = np.eye(4)
    for j in range(n):
        # (m,4,4) @ (4,4) as one (4m,4) @ (4,4) product: numpy's stacked matmul is ~5x slower
        M = chain.frames[0] if j == 0 else (out[j].reshape(-1, 4) @ chain.frames[j]).reshape(m, 4, 4)
        out[j + 1] = M @ exps[j] if exps is not None else _times_joint_exp(M, chain.twists[j], readings[:, j])
    return out


def joint_exp_terms(s: npt.ArrayLike, q: npt.ArrayLike) -> list[tuple[np.ndarray, np.ndarray]]:
    """``exp(s^ q_k) = I + sum_t c_t[k] K_t``: the terms ``[(c_t (m,), K_t (4,4)), ...]``.

    With S = s^ / |w| and theta = |w| q (Lynch & Park eq. 3.88 for a unit screw axis),
    ``exp(S theta) = I + theta S + (1 - cos(theta)) S^2 + (theta - sin(theta)) S^3``, which
    for a zero-pitch revolute twist (S^3 = -S) is ``I + sin(theta) S + (1 - cos(theta)) S^2``,
    and ``exp(s^ q) = I + q s^`` for a prismatic twist (w = 0): one to three terms, the
    matrices fixed per twist, the coefficients per reading.

    A revolute joint about z at a quarter turn: sin = 1, 1 - cos = 1, and the sum is the turn:

    >>> terms = joint_exp_terms([0, 0, 0, 0, 0, 1], [np.pi / 2])
    >>> [c.round(12) for c, _ in terms]
    [array([1.]), array([1.])]
    >>> np.allclose(np.eye(4) + sum(c[0] * K for c, K in terms), twist_exp([0, 0, 0, 0, 0, 1], np.pi / 2))
    True
    """
    q = np.asarray(q, dtype=float)
    wn, S, S2, S3 = _screw_powers(tuple(float(x) for x in np.asarray(s, dtype=float)))
    if S2 is None:                                   # prismatic
        return [(q, S)]
    th = q * wn
    st, ct = np.sin(th), np.cos(th)
    return [(st, S), (1.0 - ct, S2)] if S3 is None else [(th, S), (1.0 - ct, S2), (th - st, S3)]


def _times_joint_exp(M: np.ndarray, s: np.ndarray, q: npt.ArrayLike) -> np.ndarray:
    """``M exp(s^ q_k)`` for each pose k: M (4,4) or (m,4,4), q (m,): ``M + sum_t c_t (M K_t)``
    (:func:`joint_exp_terms`), two or three (4m,4) @ (4,4) products."""
    q = np.asarray(q, dtype=float)
    flat = M.reshape(-1, 4)
    out: np.ndarray = np.broadcast_to(M, (q.shape[0], 4, 4)).copy()
    for c, K in joint_exp_terms(s, q):
        out += c[:, None, None] * (flat @ K).reshape(-1, 4, 4)
    return out


@functools.lru_cache(maxsize=4096)
def _screw_powers(s: tuple[float, ...]) -> tuple[float, np.ndarray, Optional[np.ndarray], Optional[np.ndarray]]:
    """(|w|, S, S^2, S^3) of the twist s = (v, w) with S = s^ / |w| (S^2, S^3 None for a
    prismatic twist, S^3 None for zero pitch): per twist once, not per call."""
    tw = np.array(s)
    wn = float(np.linalg.norm(tw[3:]))
    if wn < 1e-12:
        return 1.0, twist_hat(tw), None, None
    S = twist_hat(tw) / wn
    S2 = S @ S
    S3 = S2 @ S
    return wn, S, S2, (S3 if np.abs(S3 + S).max() > 1e-15 else None)


def chain_points(chain: Chain, Q: npt.ArrayLike, exps: Optional[np.ndarray] = None) -> np.ndarray:
    """Tip positions ``p`` (eq. 8) for a batch of configurations: the one leg-end function.

    ``Q`` has shape (m, n); the result (m, 3).  Vectorised over poses: the
    point ``p'`` is pushed from the tip to the base,
    ``x <- T_{j-1,j}(0) exp(s_j^ q_j) x`` for ``j = n..1`` (:func:`_move_points`).
    ``exps`` from :func:`chain_joint_exps` saves recomputing the joint motions.

    >>> Tx = np.eye(4); Tx[0, 3] = 1.0                    # 1 m along x
    >>> arm = Chain("B", "tip", ("q1", "q2"), ("revolute", "revolute"), frames=[np.eye(4), Tx],
    ...             twists=[[0, 0, 0, 0, 0, 1]] * 2, tip=Tx)
    >>> chain_points(arm, [[np.pi / 2, -np.pi / 2], [np.pi, 0.0]]).round(12)
    array([[ 1.,  1.,  0.],
           [-2.,  0.,  0.]])
    """
    Q = np.asarray(Q, dtype=float)
    if Q.ndim == 1:
        Q = Q[None, :]
    if Q.ndim != 2 or Q.shape[1] != chain.n:
        raise ValueError(f"chain {chain.root}->{chain.tip_link} has {chain.n} joints, got Q of shape {Q.shape}")
    x = np.broadcast_to(chain.tip[:3, 3], (Q.shape[0], 3))
    for j in range(chain.n - 1, -1, -1):
        if exps is None:
            x = _move_points(chain.twists[j], Q[:, j], x)
        else:
            x = np.einsum("mij,mj->mi", exps[j][:, :3, :3], x) + exps[j][:, :3, 3]
        x = x @ chain.frames[j][:3, :3].T + chain.frames[j][:3, 3]
    return x


def _move_points(s: np.ndarray, q: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``exp(s^ q_k) x_k`` for points x (m,3): Rodrigues on the points for a local revolute
    twist (0, w), |w| = 1 (eq. 5), a shift ``x + v q`` for a prismatic (v, 0); any other
    twist through :func:`twist_exp_batch`. No 4x4 matrices for the common cases."""
    v, w = s[:3], s[3:]
    if not v.any() and abs(w @ w - 1.0) < 1e-15:
        c, sn = np.cos(q)[:, None], np.sin(q)[:, None]
        wx = np.stack([w[1] * x[:, 2] - w[2] * x[:, 1], w[2] * x[:, 0] - w[0] * x[:, 2],
                       w[0] * x[:, 1] - w[1] * x[:, 0]], axis=1)
        turned: np.ndarray = c * x + sn * wx + (1.0 - c) * (x @ w)[:, None] * w
        return turned
    if not w.any():
        shifted: np.ndarray = x + q[:, None] * v
        return shifted
    E = twist_exp_batch(s, q)
    moved: np.ndarray = np.einsum("mij,mj->mi", E[:, :3, :3], x) + E[:, :3, 3]
    return moved
