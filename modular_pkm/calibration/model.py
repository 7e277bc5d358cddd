"""The error model of the self-calibration (seed paper, sec. 4.2-4.3, eq. 12-30).

Per leg, each initial pose ``T_{j-1,j}(0)`` is corrected on the left by a
twist ``dt_j = (dv, dw)`` in frame ``j-1`` (eq. 14, 30) and the leg-end point
by ``dp'``: 6n+3 parameters per leg. The leg-end Jacobian ``dp_i = J_i dt_i``
(eq. 19), the distance rows ``da_ik = u_ik^T (J_k dt_k - J_i dt_i)``
(eq. 21-23) and the stacked ``y = [J  -I] x`` (eq. 27-28); the uniform-scaling
direction that distance errors cannot see when every joint is revolute.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import pinocchio as pin

from .. import poe
from ..model import anchor_pair_names, anchor_pairs


@dataclass(frozen=True)
class ParameterLayout:
    """Where each error parameter sits in x (eq. 27).

    ``x = (dt_1, dt_2, dt_3, da*)`` with ``dt_i = (dt_i1, ..., dt_in, dp'_i)``
    (eq. 19): per leg six per joint frame (dv then dw, frame j-1) and three for
    the leg end, then one per anchor distance (a_12, a_23, a_31).
    """

    leg_sizes: tuple[int, ...]

    @property
    def n_legs(self) -> int:
        return len(self.leg_sizes)

    @functools.cached_property
    def leg_counts(self) -> tuple[int, ...]:
        return tuple(6 * n + 3 for n in self.leg_sizes)

    @functools.cached_property
    def leg_offsets(self) -> tuple[int, ...]:
        return tuple(int(o) for o in np.concatenate([[0], np.cumsum(self.leg_counts)[:-1]]))

    @property
    def n_frame(self) -> int:
        """Parameters of the legs (63 for the paper robot, eq. 25)."""
        return int(sum(self.leg_counts))

    @property
    def n_pairs(self) -> int:
        return len(anchor_pairs(self.n_legs))

    @property
    def n(self) -> int:
        """All parameters (66 for the paper robot, eq. 27)."""
        return self.n_frame + self.n_pairs

    @property
    def distance_slice(self) -> slice:
        return slice(self.n_frame, self.n)

    def leg_slice(self, i: int) -> slice:
        return slice(self.leg_offsets[i], self.leg_offsets[i] + self.leg_counts[i])

    def rotation_mask(self) -> np.ndarray:
        """True where a parameter is a rotation dw (rad); the rest are metres."""
        mask = np.zeros(self.n, dtype=bool)
        for i, n in enumerate(self.leg_sizes):
            o = self.leg_offsets[i]
            for j in range(n):
                mask[o + 6 * j + 3:o + 6 * j + 6] = True
        return mask

    def labels(self, leg_names: Sequence[str], joint_names: Sequence[Sequence[str]]) -> list[dict]:
        """One dict per parameter: leg, dyad ('0-1', ... as the paper's Table II), joint, component."""
        out: list[dict] = []
        for i, n in enumerate(self.leg_sizes):
            for j in range(n):
                for c in ("dv_x", "dv_y", "dv_z", "dw_x", "dw_y", "dw_z"):
                    out.append({"leg": leg_names[i], "dyad": f"{j}-{j + 1}", "joint": joint_names[i][j],
                                "component": c, "unit": "rad" if c.startswith("dw") else "m"})
            for c in ("dp_x", "dp_y", "dp_z"):
                out.append({"leg": leg_names[i], "dyad": "end", "joint": None, "component": c, "unit": "m"})
        for name in anchor_pair_names(self.n_legs):
            out.append({"leg": None, "dyad": None, "joint": None, "component": name, "unit": "m"})
        return out


# ---------------------------------------------------------------------------
# leg-end kinematics and Jacobian (eq. 12-19)
# ---------------------------------------------------------------------------


def position_transition(p) -> np.ndarray:
    """The positional transition matrix ``T_p = [I  -p^]`` (eq. 16-17).

    ``dt^ [p; 1] = [T_p dt; 0]`` for ``dt = (dv, dw)``.  Works on a stack of
    points (..., 3) -> (..., 3, 6).  Example: ``p = (1, 0, 0)`` and
    ``dw = (0, 0, 1)`` move ``p`` by ``(0, 1, 0)``.
    """
    p = np.asarray(p, dtype=float)
    out = np.zeros(p.shape[:-1] + (3, 6))
    out[..., :, :3] = np.eye(3)
    out[..., :, 3:] = -poe.skew(p)
    return out


def leg_end_jacobian_wrt_parameters(chain: poe.Chain, Q, exps: Optional[np.ndarray] = None,
                                     joints: bool = False) -> tuple[np.ndarray, ...]:
    """Leg ends ``p`` (m, 3) and ``J_i`` (m, 3, 6n+3) with ``dp = J_i dt_i`` (eq. 19).

    ``J_i = [T_{p_B}  R_{B,1} T_{p_1}  ...  R_{B,n-1} T_{p_{n-1}}  R_{B,n}]``
    where ``p_j`` is the leg end in frame j (after joint j's motion) and
    ``T_p = [I -p^]`` (eq. 16).  ``R T_{p_j} = [R  -(p - o_j)^ R]`` with
    ``o_j`` frame j's origin in B, which avoids forming ``p_j``.

    With ``joints`` also ``J_q`` (m, 3, n) = dp/dq (how a reading error moves the
    leg end): ``dp/dq_j = R_j v_j + (R_j w_j) x (p - o_j)`` for the local twist
    ``s_j = (v_j, w_j)``, which commutes with its own exponential.
    """
    T = poe.chain_frames_batch(chain, Q, exps)                 # (n+1, m, 4, 4)
    n = chain.n
    R, o = T[:, :, :3, :3], T[:, :, :3, 3]
    p = R[n] @ chain.tip[:3, 3] + o[n]                   # (m, 3)
    m = p.shape[0]
    J = np.empty((m, 3, 6 * n + 3))
    Rb = R[:n]                                           # frames j-1 = 0..n-1
    lever = p[None] - o[:n]                              # (n, m, 3)
    Jv = J[:, :, :6 * n].reshape(m, 3, n, 6)             # a view: blocks written in place
    Jv[..., :3] = Rb.transpose(1, 2, 0, 3)
    Jv[..., 3:] = _cross_columns(Rb, lever).transpose(1, 2, 0, 3)   # -(p - o_j)^ R = columns R_c x lever
    J[:, :, 6 * n:] = R[n]
    if not joints:
        return p, J
    v = (R[1:] @ chain.twists[:, None, :3, None])[..., 0]          # R_j v_j (n, m, 3)
    w = (R[1:] @ chain.twists[:, None, 3:, None])[..., 0]
    Jq = v + _cross(w, p[None] - o[1:])                  # + (R_j w_j) x (p - o_j)
    return p, J, Jq.transpose(1, 2, 0)


def _cross(a, b):
    """Row-wise ``a x b`` of (..., 3) arrays (elementwise: cheaper than np.cross on small rows)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _cross_columns(R, b):
    """``-b^ R`` for stacks R (..., 3, 3), b (..., 3): each column c is ``R[:, c] x b``."""
    x, y, z = R[..., 0, :], R[..., 1, :], R[..., 2, :]
    bx, by, bz = b[..., 0, None], b[..., 1, None], b[..., 2, None]
    return np.stack([y * bz - z * by, z * bx - x * bz, x * by - y * bx], axis=-2)


# ---------------------------------------------------------------------------
# leg-end distances and the identification matrix (eq. 20-28)
# ---------------------------------------------------------------------------


def _exps_or_none(exps, k):
    return [None] * k if exps is None else exps


def leg_end_distances(chains: Sequence[poe.Chain], Qs: Sequence[np.ndarray], exps=None) -> np.ndarray:
    """Leg-end distances (m, k): ``a_ik = |p_k - p_i|`` per pose (eq. 20)."""
    P = [poe.chain_points(c, Q, e) for c, Q, e in zip(chains, Qs, _exps_or_none(exps, len(chains)))]
    return np.stack([np.linalg.norm(P[k] - P[i], axis=1) for i, k in anchor_pairs(len(chains))], axis=1)


def distance_jacobian_wrt_parameters(chains, Qs, layout: Optional[ParameterLayout] = None, exps=None,
                                     joints: bool = False):
    """Distances ``d`` (m, k) and their Jacobian (m, k, n_frame) in the leg parameters.

    ``d(a_ik) = u_ik^T (J_k dt_k - J_i dt_i)`` with ``u_ik = (p_k - p_i)/a_ik``
    (eq. 21-23, the matrix J of eq. 25).  With ``joints`` also their Jacobian
    (m, k, N) in the joint readings (all legs' joints, ``robot.joint_names`` order):
    ``d(a_ik) = u_ik^T (J_q,k dq_k - J_q,i dq_i)``.
    """
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    legs = [leg_end_jacobian_wrt_parameters(c, Q, e, joints)
            for c, Q, e in zip(chains, Qs, _exps_or_none(exps, len(chains)))]
    m = legs[0][0].shape[0]
    pairs = anchor_pairs(len(chains))
    d = np.empty((m, len(pairs)))
    Jd = np.zeros((m, len(pairs), layout.n_frame))
    qs = np.concatenate([[0], np.cumsum(layout.leg_sizes)])
    Jq = np.zeros((m, len(pairs), qs[-1] if joints else 0))
    for r, (i, k) in enumerate(pairs):
        diff = legs[k][0] - legs[i][0]
        d[:, r] = np.linalg.norm(diff, axis=1)
        u = diff / d[:, r, None]
        ut = u[:, None, :]                  # u^T J as a batched matmul (einsum is slower here)
        Jd[:, r, layout.leg_slice(k)] += (ut @ legs[k][1])[:, 0]
        Jd[:, r, layout.leg_slice(i)] -= (ut @ legs[i][1])[:, 0]
        if joints:
            Jq[:, r, qs[k]:qs[k + 1]] += (ut @ legs[k][2])[:, 0]
            Jq[:, r, qs[i]:qs[i + 1]] -= (ut @ legs[i][2])[:, 0]
    return (d, Jd, Jq) if joints else (d, Jd)


def identification_matrix(chains, Qs, a, layout: Optional[ParameterLayout] = None, exps=None):
    """The stacked ``y`` (3m,) and ``A`` (3m, n) of eq. (27)-(28).

    ``y = a - d`` (current distances a minus the computed leg-end distances)
    and ``A = [J  -I]`` pose by pose: rows a_12, a_23, a_31 of pose 1, then of
    pose 2, ...  Also returns the distances d (m, k).
    """
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    d, Jd = distance_jacobian_wrt_parameters(chains, Qs, layout, exps)
    m, k = d.shape
    A = np.empty((m, k, layout.n))
    A[:, :, :layout.n_frame] = Jd
    A[:, :, layout.n_frame:] = -np.eye(k)
    y = np.asarray(a, dtype=float)[None, :] - d
    return y.reshape(-1), A.reshape(m * k, layout.n), d


def rms_distance_error(d: np.ndarray, a) -> float:
    """The average leg-end distance error of eq. (31): RMS over poses and pairs of a - d."""
    return float(np.sqrt(np.mean((np.asarray(a)[None, :] - d) ** 2)))


def apply_correction(chains, a, x, layout: Optional[ParameterLayout] = None):
    """The update of eq. (30): ``T_new = exp(dt^) T_old``, ``p'_new = p'_old + dp'``, ``a_new = a_old + da*``."""
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    x = np.asarray(x, dtype=float)
    out = []
    for i, chain in enumerate(chains):
        xi = x[layout.leg_slice(i)]
        # pin.exp6 is the SE(3) exponential of (v, w) (== poe.twist_exp(dt, 1)), 50x faster
        frames = np.array([pin.exp6(xi[6 * j:6 * j + 6]).homogeneous @ chain.frames[j] for j in range(chain.n)])
        tip = chain.tip.copy()
        tip[:3, 3] += xi[6 * chain.n:]
        out.append(poe.replace_chain(chain, frames=frames, tip=tip))
    return out, np.asarray(a, dtype=float) + x[layout.distance_slice]


# ---------------------------------------------------------------------------
# the scale direction and the gauge
# ---------------------------------------------------------------------------


def scale_direction(chains, a, layout: Optional[ParameterLayout] = None) -> np.ndarray:
    """The first-order uniform scaling of the robot about B, as a parameter vector.

    Each frame's translation grows by itself (``dv = t_{j-1,j}``, in frame
    j-1: ``exp((eps t, 0)^) T`` moves T's origin by ``eps t``), ``dp' = p'``
    and ``da* = a``.  With revolute joints only, every leg end scales and
    ``J s = d`` exactly, so ``A s = d - a = -y``: null at a fitted model.
    """
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    s = np.zeros(layout.n)
    for i, chain in enumerate(chains):
        o = layout.leg_offsets[i]
        for j in range(chain.n):
            s[o + 6 * j:o + 6 * j + 3] = chain.frames[j][:3, 3]
        s[o + 6 * chain.n:o + 6 * chain.n + 3] = chain.tip[:3, 3]
    s[layout.distance_slice] = a
    return s


def scale_visibility(chains, Qs, layout: Optional[ParameterLayout] = None) -> float:
    """``|J s_t - d| / |d|``: how much a uniform scaling of the legs is *not* a pure
    rescaling of the distances.  0 (round-off) with revolute joints only: then
    the distance errors cannot see the scale.  A prismatic joint, whose
    reading is a length that does not scale, makes it positive."""
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    d, Jd = distance_jacobian_wrt_parameters(chains, Qs, layout)
    s = scale_direction(chains, np.zeros(layout.n_pairs), layout)[:layout.n_frame]
    return float(np.linalg.norm(Jd @ s - d) / np.linalg.norm(d))
