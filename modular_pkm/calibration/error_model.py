"""The error model of the self-calibration (seed paper, sec. 4.2-4.3, eq. 12-30).

Per leg, each initial pose ``T_{j-1,j}(0)`` is corrected on the left by a
twist ``dt_j = (dv, dw)`` in frame ``j-1`` (eq. 14, 30) and the leg-end point
by ``dp'``: 6n+3 parameters per leg. The leg-end Jacobian ``dp_i = J_i dt_i``
(eq. 19), the distance rows ``da_ik = u_ik^T (J_k dt_k - J_i dt_i)``
(eq. 21-23) and the stacked ``y = [J  -I] x`` (eq. 27-28); the uniform-scaling
direction that distance errors cannot see when every joint is revolute.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
import numpy.typing as npt

from modular_pkm.calibration import batch
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import anchor_distances, anchor_pair_names, anchor_pairs  # noqa: F401  (the examples use anchor_distances)
from modular_pkm.support.arrays import FloatArray

# ---------------------------------------------------------------------------
# leg-end kinematics and Jacobian (eq. 12-19)
# ---------------------------------------------------------------------------


def position_transition(p: npt.ArrayLike) -> FloatArray:
    """The positional transition matrix ``T_p = [I  -p^]`` (eq. 16-17).

    ``dt^ [p; 1] = [T_p dt; 0]`` for ``dt = (dv, dw)``.  Works on a stack of
    points (..., 3) -> (..., 3, 6).  ``p = (1, 0, 0)`` and ``dw = (0, 0, 1)`` move
    ``p`` by ``(0, 1, 0)``:

    >>> position_transition([1.0, 0.0, 0.0]) @ [0, 0, 0, 0, 0, 1]
    array([0., 1., 0.])
    """
    p = np.asarray(p, dtype=float)
    out = np.zeros(p.shape[:-1] + (3, 6))
    out[..., :, :3] = np.eye(3)
    out[..., :, 3:] = -poe.skew(p)
    return out


def leg_end_jacobian_wrt_parameters(chain: poe.Chain,
                                    Q: FloatArray | Sequence[Sequence[float]]) -> tuple[FloatArray, FloatArray]:
    """Leg ends ``p`` (m, 3) and ``J_i`` (m, 3, 6n+3) with ``dp = J_i dt_i`` (eq. 19): one leg
    of :func:`.batch.leg_end_jacobians_wrt_parameters` (the formulas are there).  The
    Jacobian in the joints is :func:`modular_pkm.kinematics.leg_end_jacobian_wrt_joints`.

    The leg end's own correction dp' (frame n, after the last joint) moves it by itself,
    rotated into the base frame by ``R_{B,n}``:

    >>> leg = paper_robot.kin.legs[0].chain
    >>> p, J = leg_end_jacobian_wrt_parameters(leg, [[0.1, 0.2, 0.3]])
    >>> R_Bn = poe.chain_frames(leg, [0.1, 0.2, 0.3])[leg.n - 1][:3, :3]
    >>> J.shape, bool(np.allclose(J[0, :, 18:], R_Bn))
    ((1, 3, 21), True)
    """
    arrays, motion = batch.leg_arrays([chain], ()), batch.joint_motion([chain], [np.asarray(Q, dtype=float)])
    P, J = batch.leg_end_jacobians_wrt_parameters(batch.leg_frames(arrays, motion), arrays)
    return P[0], J[0]


# ---------------------------------------------------------------------------
# leg-end distances and the identification matrix (eq. 20-28)
# ---------------------------------------------------------------------------


def _exps_or_none(exps: Optional[Sequence[Optional[FloatArray]]], k: int) -> Sequence[Optional[FloatArray]]:
    return [None] * k if exps is None else exps


def leg_end_distances(chains: Sequence[poe.Chain], Qs: Sequence[npt.ArrayLike],
                      exps: Optional[Sequence[Optional[FloatArray]]] = None) -> FloatArray:
    """Leg-end distances (m, k): ``a_ik = |p_k - p_i|`` per pose (eq. 20), the leg ends by
    :func:`modular_pkm.model.poe.chain_points` (``exps``: per leg :func:`~modular_pkm.model.poe.chain_joint_exps`).

    At the home joints the loops close: the leg ends are as far apart as the anchors.

    >>> home = paper_robot.kin.mode.home_joints
    >>> d = leg_end_distances(paper_robot.kin.chains, [home[None, sl] for sl in paper_robot.joint_slices])
    >>> bool(np.allclose(d, anchor_distances(paper_robot), atol=1e-9)), d.shape
    (True, (1, 3))
    """
    P = [poe.chain_points(c, Q, e) for c, Q, e in zip(chains, Qs, _exps_or_none(exps, len(chains)))]
    return np.stack([np.linalg.norm(P[k] - P[i], axis=1) for i, k in anchor_pairs(len(chains))], axis=1)


def distance_jacobian_wrt_parameters(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray],
                                     joints: bool = False) -> tuple[FloatArray, ...]:
    """Distances ``d`` (m, k) and their Jacobian (m, k, n_frame) in the leg parameters
    (eq. 21-23, the matrix J of eq. 25); with ``joints`` also their Jacobian (m, k, N) in
    the joint readings (all legs' joints, ``robot.joint_names`` order):
    :func:`.batch.distance_rows`.

    Checked against a finite difference of the distances in leg 1's first dv_x:

    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.array([[0.1, 0.2, 0.3]])] * 3
    >>> d, J = distance_jacobian_wrt_parameters(chains, Qs)
    >>> x = np.zeros(66); x[0] = 1e-7
    >>> moved, _ = apply_correction(chains, np.zeros(3), x)
    >>> bool(np.allclose((leg_end_distances(moved, Qs) - d) / 1e-7, J[..., 0], atol=1e-6))
    True
    """
    arrays, motion = batch.leg_arrays(chains, ()), batch.joint_motion(chains, Qs)
    return batch.distance_rows(batch.leg_frames(arrays, motion), arrays, motion, joints)


def stacked_rows(d: FloatArray, Jd: FloatArray, a: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Per pose the rows of eq. (27): ``y = a - d`` (m, k) and ``A = [J  -I]`` (m, k, n).

    >>> y, A = stacked_rows(np.array([[1.0, 2.0]]), np.ones((1, 2, 1)), [1.5, 1.5])
    >>> y.tolist(), A.tolist()
    ([[0.5, -0.5]], [[[1.0, -1.0, -0.0], [1.0, -0.0, -1.0]]])
    """
    m, k = d.shape
    A = np.empty((m, k, Jd.shape[2] + k))
    A[:, :, :Jd.shape[2]] = Jd
    A[:, :, Jd.shape[2]:] = -np.eye(k)
    return np.asarray(a, dtype=float)[None, :] - d, A


def identification_matrix(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray],
                          a: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The stacked ``y`` (3m,) and ``A`` (3m, n) of eq. (27)-(28).

    ``y = a - d`` (current distances a minus the computed leg-end distances)
    and ``A = [J  -I]`` pose by pose: rows a_12, a_23, a_31 of pose 1, then of
    pose 2, ...  Also returns the distances d (m, k).

    Four poses of the paper robot: 12 rows in its 66 parameters, of rank 12:

    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> y, A, d = identification_matrix(paper_robot.kin.chains, Qs, anchor_distances(paper_robot))
    >>> y.shape, A.shape, int(np.linalg.matrix_rank(A))
    ((12,), (12, 66), 12)
    """
    d, Jd = distance_jacobian_wrt_parameters(chains, Qs)
    y, A = stacked_rows(d, Jd, a)
    return y.reshape(-1), A.reshape(-1, A.shape[2]), d


def rms_distance_error(d: FloatArray, a: npt.ArrayLike) -> float:
    """The average leg-end distance error of eq. (31): RMS over poses and pairs of a - d.

    >>> rms_distance_error(np.array([[1.0, 1.0], [1.0, 3.0]]), [1.0, 1.0])
    1.0
    """
    return float(np.sqrt(np.mean((np.asarray(a)[None, :] - d) ** 2)))


def apply_correction(chains: Sequence[poe.Chain], a: npt.ArrayLike, x: npt.ArrayLike,
                     layout: Optional[ParameterLayout] = None) -> tuple[list[poe.Chain], FloatArray]:
    """The update of eq. (30): ``T_new = exp(dt^) T_old``, ``p'_new = p'_old + dp'``, ``a_new = a_old + da*``
    (:func:`.batch.corrected`).

    A pure translation of leg 1's first frame by 1 mm, and a12 longer by 2 mm:

    >>> x = np.zeros(66); x[0], x[63] = 1e-3, 2e-3
    >>> chains, a = apply_correction(paper_robot.kin.chains, anchor_distances(paper_robot), x)
    >>> dT = chains[0].frames[0] - paper_robot.kin.chains[0].frames[0]
    >>> np.round(dT[:3, 3], 9).tolist(), np.round(a - anchor_distances(paper_robot), 9).tolist()
    ([0.001, 0.0, 0.0], [0.002, 0.0, 0.0])
    """
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    new = batch.corrected(batch.leg_arrays(chains, a), x, layout)
    return batch.chains_from_arrays(chains, new), new.a


# ---------------------------------------------------------------------------
# the scale direction and the gauge
# ---------------------------------------------------------------------------


def scale_direction(chains: Sequence[poe.Chain], a: npt.ArrayLike,
                    layout: Optional[ParameterLayout] = None) -> FloatArray:
    """The first-order uniform scaling of the robot about B, as a parameter vector
    (:func:`.batch.scale_direction`).

    Each frame's translation grows by itself, ``dp' = p'`` and ``da* = a``.  With
    revolute joints only, every leg end scales and ``J s = d`` exactly, so
    ``A s = d - a = -y``: null at a fitted model.

    >>> s = scale_direction(paper_robot.kin.chains, anchor_distances(paper_robot))
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (5, 3)) for i in range(3)]
    >>> d, J = distance_jacobian_wrt_parameters(paper_robot.kin.chains, Qs)
    >>> bool(np.allclose(J @ s[:63], d, atol=1e-12)), bool(np.allclose(s[63:], anchor_distances(paper_robot)))
    (True, True)
    """
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    return batch.scale_direction(batch.leg_arrays(chains, a), layout)


def scale_visibility(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray],
                     layout: Optional[ParameterLayout] = None,
                     rows: Optional[tuple[FloatArray, FloatArray]] = None) -> float:
    """``|J s_t - d| / |d|``: how much a uniform scaling of the legs is *not* a pure
    rescaling of the distances.  0 (round-off) with revolute joints only: then
    the distance errors cannot see the scale.  A prismatic joint, whose
    reading is a length that does not scale, makes it positive.  ``rows``: the
    distances and their Jacobian ``(d, J)`` at these readings, if already computed.

    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (5, 3)) for i in range(3)]
    >>> bool(scale_visibility(paper_robot.kin.chains, Qs) < 1e-12)        # RRR legs: the scale is invisible
    True
    """
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    d, Jd = distance_jacobian_wrt_parameters(chains, Qs) if rows is None else rows
    s = scale_direction(chains, np.zeros(layout.n_pairs), layout)[:layout.n_frame]
    return float(np.linalg.norm(Jd @ s - d) / np.linalg.norm(d))
