"""Self-calibration from leg-end distance errors (seed paper, section 4).

Yang, Chen, Lim, Yeo, "Self-calibration of three-legged modular reconfigurable
parallel robots based on leg-end distance errors".  Every joint of every leg
is read (the passive ones too), so each pose gives the leg ends ``p_i`` by the
local POE forward kinematics of the legs alone (eq. 8/12) and three leg-end
distances that must equal the platform's anchor distances ``a_12, a_23, a_31``.

Error model (section 4.2-4.3):

* per leg, each initial pose ``T_{j-1,j}(0)`` is corrected on the left by a
  twist ``dt_j = (dv, dw)`` expressed in frame ``j-1``:
  ``T_new = exp(dt_j^) T_old`` (eq. 14, 30), and the leg-end point by ``dp'``
  (frame ``n``): 6n+3 parameters per leg (21 for the paper's 3-joint legs);
* the leg-end Jacobian ``dp_i = J_i dt_i`` (eq. 19);
* the distance rows ``da_ik = u_ik^T (J_k dt_k - J_i dt_i)`` (eq. 21-23);
* the "modified" model with the anchor distances unknown: ``y = [J  -I] x``
  (eq. 27), 66 parameters for three 3-joint legs, stacked over poses (eq. 28)
  and solved by SVD (eq. 29), iterated with the update of eq. (30); the fit is
  measured by the RMS leg-end distance error of eq. (31).

What this module adds to the paper:

* **Identifiability.**  The stacked matrix is rank deficient (24 exact null
  directions for the paper robot: the pose of the whole robot, and per joint a
  rotation about and a slide along its axis that the next frame absorbs).  The
  step is the minimum-norm solution in the identified subspace (truncated
  SVD, relative tolerance :data:`RANK_RTOL`), and the report gives the rank,
  the singular values, the condition number and the observability index O1.
* **Gauge.**  With every joint reading an angle, scaling every translation and
  every distance by the same factor leaves all distance errors zero: an exact
  null direction at a fitted model, weakly visible at a wrong one (rank 42 at
  the nominal paper robot, 41 at the calibrated one).  Unpinned, the iteration
  drifts along it (the paper's Table II shrinks the platform by 3.6 mm).  We pin it
  by user-given anchor distances or, by default, by holding the perimeter
  ``a_12 + a_23 + a_31`` at its nominal value: a linear equality constraint on
  every step, solved in the constraint's null space.  A robot with a linear
  axis measures length; then the scale is observable and is left free.
* **Damping.**  A step that makes the RMS worse is halved until it does not.

Units are SI: m and rad.  All per-pose work is vectorised in numpy.
"""
from __future__ import annotations

import functools
import json
import math
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pinocchio as pin
import scipy.linalg

from . import poe
from .errors import UserError, file_error

__all__ = [
    "RANK_RTOL",
    "CalibrationWarning",
    "ParameterLayout",
    "position_transition",
    "leg_end_jacobian",
    "leg_end_points",
    "distance_pairs",
    "leg_end_distances",
    "distance_jacobian",
    "identification_matrix",
    "apply_correction",
    "rms_distance_error",
    "scale_direction",
    "scale_visibility",
    "gauge_constraints",
    "qr_reduce",
    "constraint_basis",
    "constrained_tsvd",
    "identifiability",
    "structural_rank",
    "single_threaded_blas",
    "nearest_guesses",
    "fit_chains",
    "place_anchors",
    "frame_corrections",
    "check_measurements",
    "calibrate",
    "validate",
    "predict_passive",
    "CalibrationResult",
    "FitResult",
    "Gauge",
]

#: Relative rank tolerance: a singular value counts when s > RANK_RTOL * s_max.
#: The exact null directions of the stacked matrix sit at round-off,
#: ~ max(shape) * eps * s_max ~ 1e-13 s_max; the weakest identifiable direction
#: of the paper robot is ~1e-3 s_max.  1e-9 sits in that gap with four orders
#: of margin on either side, and a scale direction that is visible only
#: through a residual below ~1e-9 m of distance error counts as null.
RANK_RTOL = 1e-9

#: Scale counts as observable when scaling all translations changes the
#: distances by more than this fraction of the change a pure scaling gives
#: (exactly 0 up to round-off when every joint is revolute).
SCALE_VISIBILITY_TOL = 1e-6

DEFAULT_MAX_ITER = 30
STEP_TOL = 1e-10        # m: norm of a step (rotations weighted by the length scale)
RMS_RTOL = 1e-6         # relative change of the eq. (31) RMS between iterations
RMS_FLOOR = 1e-14       # m: below this the fit is at double-precision round-off
MAX_HALVINGS = 30
SUBSTEP = 0.05          # rad (or m): largest active-joint change per forward-displacement sub-step
MAX_SUBSTEPS = 40


def single_threaded_blas():
    """A context in which BLAS/LAPACK run single-threaded (threadpoolctl).

    The calibration's matrices are small (66 columns); waking OpenBLAS's worker
    threads for each of them costs more than the work (measured on 2 cores: a
    whole calibration in 40 ms threaded, 18 ms single-threaded).
    """
    return _blas_controller().limit(limits=1, user_api="blas")


@functools.lru_cache(maxsize=None)
def _blas_controller():
    """threadpoolctl's view of the loaded BLAS libraries, found once (finding them costs ~1.5 ms)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


class CalibrationWarning(UserWarning):
    """A doubtful input that calibration can still use (degrees, duplicates, few poses)."""


# ---------------------------------------------------------------------------
# parameter layout
# ---------------------------------------------------------------------------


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
        return self.n_legs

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
        out = []
        for i, n in enumerate(self.leg_sizes):
            for j in range(n):
                for c in ("dv_x", "dv_y", "dv_z", "dw_x", "dw_y", "dw_z"):
                    out.append({"leg": leg_names[i], "dyad": f"{j}-{j + 1}", "joint": joint_names[i][j],
                                "component": c, "unit": "rad" if c.startswith("dw") else "m"})
            for c in ("dp_x", "dp_y", "dp_z"):
                out.append({"leg": leg_names[i], "dyad": "end", "joint": None, "component": c, "unit": "m"})
        for name in pair_names(self.n_legs):
            out.append({"leg": None, "dyad": None, "joint": None, "component": name, "unit": "m"})
        return out


def pair_names(k: int) -> list[str]:
    """``['a12', 'a23', 'a31']`` for three legs (consecutive legs, as robot.anchor_distances)."""
    return [f"a{i + 1}{(i + 1) % k + 1}" for i in range(k)]


def distance_pairs(k: int) -> list[tuple[int, int]]:
    """Leg index pairs of the distances a_12, a_23, a_31 (eq. 20-23)."""
    return [(i, (i + 1) % k) for i in range(k)]


# ---------------------------------------------------------------------------
# leg-end kinematics and Jacobian (eq. 12-19)
# ---------------------------------------------------------------------------


def _skew_batch(p: np.ndarray) -> np.ndarray:
    """``p^`` for a stack of 3-vectors (..., 3) -> (..., 3, 3)."""
    out = np.zeros(p.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -p[..., 2], p[..., 1]
    out[..., 1, 0], out[..., 1, 2] = p[..., 2], -p[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -p[..., 1], p[..., 0]
    return out


def position_transition(p) -> np.ndarray:
    """The positional transition matrix ``T_p = [I  -p^]`` (eq. 16-17).

    ``dt^ [p; 1] = [T_p dt; 0]`` for ``dt = (dv, dw)``.  Works on a stack of
    points (..., 3) -> (..., 3, 6).  Example: ``p = (1, 0, 0)`` and
    ``dw = (0, 0, 1)`` move ``p`` by ``(0, 1, 0)``.
    """
    p = np.asarray(p, dtype=float)
    out = np.zeros(p.shape[:-1] + (3, 6))
    out[..., :, :3] = np.eye(3)
    out[..., :, 3:] = -_skew_batch(p)
    return out


def leg_end_points(chain: poe.Chain, Q, exps: Optional[np.ndarray] = None) -> np.ndarray:
    """Leg ends ``p_i`` (m, 3) in the base frame (eq. 8/12)."""
    T = poe.chain_frames_batch(chain, Q, exps)[-1]
    return T[:, :3, :3] @ chain.tip[:3, 3] + T[:, :3, 3]


def leg_end_jacobian(chain: poe.Chain, Q, exps: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """Leg ends ``p`` (m, 3) and ``J_i`` (m, 3, 6n+3) with ``dp = J_i dt_i`` (eq. 19).

    ``J_i = [T_{p_B}  R_{B,1} T_{p_1}  ...  R_{B,n-1} T_{p_{n-1}}  R_{B,n}]``
    where ``p_j`` is the leg end in frame j (after joint j's motion) and
    ``T_p = [I -p^]`` (eq. 16).  ``R T_{p_j} = [R  -(p - o_j)^ R]`` with
    ``o_j`` frame j's origin in B, which avoids forming ``p_j``.
    """
    T = poe.chain_frames_batch(chain, Q, exps)                 # (n+1, m, 4, 4)
    n = chain.n
    R, o = T[:, :, :3, :3], T[:, :, :3, 3]
    p = R[n] @ chain.tip[:3, 3] + o[n]                   # (m, 3)
    m = p.shape[0]
    J = np.empty((m, 3, 6 * n + 3))
    Rb = R[:n]                                           # frames j-1 = 0..n-1
    lever = p[None] - o[:n]                              # (n, m, 3)
    blocks = np.concatenate([Rb, -_skew_batch(lever) @ Rb], axis=-1)   # (n, m, 3, 6)
    J[:, :, :6 * n] = blocks.transpose(1, 2, 0, 3).reshape(m, 3, 6 * n)
    J[:, :, 6 * n:] = R[n]
    return p, J


# ---------------------------------------------------------------------------
# leg-end distances and the identification matrix (eq. 20-28)
# ---------------------------------------------------------------------------


def _exps_or_none(exps, k):
    return [None] * k if exps is None else exps


def leg_end_distances(chains: Sequence[poe.Chain], Qs: Sequence[np.ndarray], exps=None) -> np.ndarray:
    """Leg-end distances (m, k): ``a_ik = |p_k - p_i|`` per pose (eq. 20)."""
    P = [leg_end_points(c, Q, e) for c, Q, e in zip(chains, Qs, _exps_or_none(exps, len(chains)))]
    return np.stack([np.linalg.norm(P[k] - P[i], axis=1) for i, k in distance_pairs(len(chains))], axis=1)


def distance_jacobian(chains, Qs, layout: Optional[ParameterLayout] = None, exps=None):
    """Distances ``d`` (m, k) and their Jacobian (m, k, n_frame) in the leg parameters.

    ``d(a_ik) = u_ik^T (J_k dt_k - J_i dt_i)`` with ``u_ik = (p_k - p_i)/a_ik``
    (eq. 21-23, the matrix J of eq. 25).
    """
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    legs = [leg_end_jacobian(c, Q, e) for c, Q, e in zip(chains, Qs, _exps_or_none(exps, len(chains)))]
    m = legs[0][0].shape[0]
    pairs = distance_pairs(len(chains))
    d = np.empty((m, len(pairs)))
    Jd = np.zeros((m, len(pairs), layout.n_frame))
    for r, (i, k) in enumerate(pairs):
        diff = legs[k][0] - legs[i][0]
        d[:, r] = np.linalg.norm(diff, axis=1)
        u = diff / d[:, r, None]
        Jd[:, r, layout.leg_slice(k)] += np.einsum("mi,mij->mj", u, legs[k][1])
        Jd[:, r, layout.leg_slice(i)] -= np.einsum("mi,mij->mj", u, legs[i][1])
    return d, Jd


def identification_matrix(chains, Qs, a, layout: Optional[ParameterLayout] = None, exps=None):
    """The stacked ``y`` (3m,) and ``A`` (3m, n) of eq. (27)-(28).

    ``y = a - d`` (current distances a minus the computed leg-end distances)
    and ``A = [J  -I]`` pose by pose: rows a_12, a_23, a_31 of pose 1, then of
    pose 2, ...  Also returns the distances d (m, k).
    """
    layout = layout or ParameterLayout(tuple(c.n for c in chains))
    d, Jd = distance_jacobian(chains, Qs, layout, exps)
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
    d, Jd = distance_jacobian(chains, Qs, layout)
    s = scale_direction(chains, np.zeros(layout.n_pairs), layout)[:layout.n_frame]
    return float(np.linalg.norm(Jd @ s - d) / np.linalg.norm(d))


@dataclass(frozen=True)
class Gauge:
    """What pins the scale: ``'perimeter'`` (a_12 + a_23 + a_31 held at
    ``perimeter_m``), ``'known_distances'`` (``known`` {pair index: m}) or
    ``'none'`` (scale observable from a prismatic joint's readings)."""

    kind: str
    perimeter_m: float = float("nan")
    known: dict = field(default_factory=dict)
    scale_observable: bool = False
    scale_visibility: float = 0.0

    def describe(self, names: Sequence[str]) -> dict:
        out = {"kind": self.kind, "scale_observable": bool(self.scale_observable),
               "scale_visibility": float(self.scale_visibility)}
        if self.kind == "perimeter":
            out["perimeter_m"] = float(self.perimeter_m)
            out["text"] = (f"scale pinned: perimeter {'+'.join(names)} held at its nominal "
                           f"{self.perimeter_m:.9f} m")
        elif self.kind == "known_distances":
            out["known_distances_m"] = {names[k]: float(v) for k, v in self.known.items()}
            out["text"] = "scale pinned: " + ", ".join(f"{names[k]} = {v:.9f} m" for k, v in self.known.items())
        else:
            out["text"] = "scale not pinned: observable through the prismatic joints' length readings"
        return out


def gauge_constraints(gauge: Gauge, a, layout: ParameterLayout):
    """Equality constraints ``C x = r`` on a step (eq. 30 then keeps them true).

    perimeter: ``sum(da*) = P0 - sum(a)``; known distances: ``da*_k = a_k^known - a_k``.
    """
    a = np.asarray(a, dtype=float)
    ds = layout.distance_slice
    if gauge.kind == "perimeter":
        C = np.zeros((1, layout.n))
        C[0, ds] = 1.0
        return C, np.array([gauge.perimeter_m - a.sum()])
    if gauge.kind == "known_distances":
        keys = sorted(gauge.known)
        C = np.zeros((len(keys), layout.n))
        for r, k in enumerate(keys):
            C[r, layout.n_frame + k] = 1.0
        return C, np.array([gauge.known[k] - a[k] for k in keys])
    return np.zeros((0, layout.n)), np.zeros(0)


# ---------------------------------------------------------------------------
# the least-squares step (eq. 28-29) in the identified subspace
# ---------------------------------------------------------------------------


@dataclass
class Step:
    x: np.ndarray               # the step (scaled units)
    singular_values: np.ndarray  # of the gauged matrix A N
    rank: int
    directions: np.ndarray      # (n, rank) orthonormal identified directions in x


def qr_reduce(A, y):
    """``(R, Q^T y)`` with ``|A x - y| = |R x - Q^T y|`` up to a constant (Householder QR).

    A tall (3m, n) problem becomes an (n, n) one with the same singular values
    and right singular vectors, so the SVD costs the same for 50 or 1,000 poses.
    """
    n = A.shape[1]
    if A.shape[0] <= n:
        return A, y
    Rf = scipy.linalg.qr(np.column_stack([A, y]), mode="r", check_finite=False)[0]
    return Rf[:n, :n], Rf[:n, n]


def constraint_basis(C):
    """``(C^+, N)``: the pseudoinverse of ``C`` (so ``x_p = C^+ r`` is the minimum-norm
    solution of ``C x = r``) and an orthonormal basis N of its null space."""
    n = C.shape[1]
    if not C.shape[0]:
        return np.zeros((n, 0)), np.eye(n)
    Uc, sc, Vct = np.linalg.svd(C, full_matrices=True)
    rc = int(np.sum(sc > sc[0] * 1e-12))
    return Vct[:rc].T @ (Uc[:, :rc].T / sc[:rc, None]), Vct[rc:].T


def constrained_tsvd(A, y, C, r, rtol: float = RANK_RTOL, basis=None) -> Step:
    """Minimum-norm least squares ``min |A x - y|`` subject to ``C x = r``, by SVD.

    ``x = x_p + N z``: ``x_p`` the minimum-norm solution of the constraint,
    ``N`` an orthonormal basis of its null space, and ``z`` the truncated-SVD
    (eq. 29 with the pseudoinverse restricted to singular values above
    ``rtol * s_max``) solution of ``A N z = y - A x_p``.  As ``x_p`` is
    orthogonal to ``N``, ``x`` is the minimum-norm constrained solution:
    unidentifiable directions get no step.  ``basis`` = :func:`constraint_basis` (C).
    """
    Cp, N = constraint_basis(C) if basis is None else basis
    xp = Cp @ r
    R, qty = qr_reduce(A, y)
    B = R @ N
    U, s, Vt = np.linalg.svd(B, full_matrices=False)
    rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    z = Vt[:rank].T @ ((U[:, :rank].T @ (qty - R @ xp)) / s[:rank])
    return Step(x=xp + N @ z, singular_values=s, rank=rank, directions=N @ Vt[:rank].T)


def identifiability(A, m_poses: int, rtol: float = RANK_RTOL) -> dict:
    """Rank, singular values, condition number and observability index of ``A``.

    rank: singular values above ``rtol * s_max``; condition number
    ``s_1 / s_r`` of the identifiable part; O1 = ``(s_1 ... s_r)^(1/r) / sqrt(m)``
    with m the number of poses (Borm & Menq 1991).  ``A`` may be the R of
    :func:`qr_reduce` (same singular values).
    """
    s = scipy.linalg.svdvals(A, check_finite=False)
    r = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    cond = float(s[0] / s[r - 1]) if r else float("inf")
    o1 = float(np.exp(np.mean(np.log(s[:r]))) / math.sqrt(m_poses)) if r else 0.0
    return {"rank": r, "singular_values": s, "condition_number": cond, "observability_index": o1,
            "tolerance": float(rtol * s[0]) if s.size else 0.0}


# ---------------------------------------------------------------------------
# the iteration (Fig. 8)
# ---------------------------------------------------------------------------


@dataclass
class FitResult:
    """The outcome of :func:`fit_chains`."""

    chains: list
    a: np.ndarray
    rms_history: list
    step_norms: list
    converged: bool
    reason: str
    initial: dict               # identifiability of the unconstrained A at the start
    final: dict                 # ... at the final model
    gauged_singular_values: np.ndarray
    gauged_rank: int
    resolution: np.ndarray      # diag of the model resolution matrix (1 = identified alone)
    length_scale: float
    halvings: int
    d_initial: np.ndarray = None   # leg-end distances (m, k) at the nominal model
    d_final: np.ndarray = None     # ... at the calibrated model

    @property
    def iterations(self) -> int:
        return len(self.rms_history) - 1


def _column_scale(layout: ParameterLayout, length_scale: float) -> np.ndarray:
    """Rotation columns divided by L so every column is metres of distance per metre of
    parameter (a rotation dw counts as the displacement L*dw)."""
    c = np.ones(layout.n)
    c[layout.rotation_mask()] = 1.0 / length_scale
    return c


def fit_chains(chains, a_nominal, Qs, gauge: Gauge, max_iter: int = DEFAULT_MAX_ITER,
               rtol: float = RANK_RTOL, length_scale: Optional[float] = None) -> FitResult:
    """Iterative least squares of Fig. 8 / eq. (28)-(30); see :func:`_fit_chains`."""
    with single_threaded_blas():
        return _fit_chains(chains, a_nominal, Qs, gauge, max_iter, rtol, length_scale)


def _fit_chains(chains, a_nominal, Qs, gauge: Gauge, max_iter: int = DEFAULT_MAX_ITER,
                rtol: float = RANK_RTOL, length_scale: Optional[float] = None) -> FitResult:
    """Iterative least squares of Fig. 8 / eq. (28)-(30) to convergence.

    Stops when a step is shorter than :data:`STEP_TOL`, or the RMS of eq. (31)
    changes by less than :data:`RMS_RTOL` (relative), or falls below
    :data:`RMS_FLOOR`; a step that raises the RMS is halved (up to
    :data:`MAX_HALVINGS` times).  ``length_scale`` (m) weighs rotations
    against translations in the SVD (default: the mean anchor distance).
    """
    layout = ParameterLayout(tuple(c.n for c in chains))
    a = np.asarray(a_nominal, dtype=float).copy()
    L = float(length_scale or np.mean(a))
    cs = _column_scale(layout, L)
    m = Qs[0].shape[0]
    exps = [poe.chain_joint_exps(c, Q) for c, Q in zip(chains, Qs)]
    C0, _ = gauge_constraints(gauge, a, layout)
    basis = constraint_basis(C0 * cs)          # C is constant; only its right-hand side moves

    def linearise(chains, a):
        y, A, d = identification_matrix(chains, Qs, a, layout, exps)
        R, qty = qr_reduce(A * cs, y)
        return R, qty, d

    def scale_gain(R, chains, a):
        # |A s| / (|s| s_max) for the scale direction s (scaled units): ~ the relative RMS
        # residual when every joint is revolute, O(1) when a linear axis sees the scale
        sd = scale_direction(chains, a, layout) / cs
        return float(np.linalg.norm(R @ sd) / (np.linalg.norm(sd) * scipy.linalg.svdvals(R)[0]))

    R, qty, d = linearise(chains, a)
    d_initial = d
    rms = rms_distance_error(d, a)
    initial = identifiability(R, m, rtol)
    initial["scale_gain"] = scale_gain(R, chains, a)
    hist, norms, halvings = [rms], [], 0
    converged, reason = False, f"no convergence in {max_iter} iterations"
    for _ in range(max_iter):
        _, r = gauge_constraints(gauge, a, layout)
        step = constrained_tsvd(R, qty, None, r, rtol, basis)
        x = step.x * cs
        lam, accepted = 1.0, False
        for _h in range(MAX_HALVINGS):
            tc, ta = apply_correction(chains, a, lam * x, layout)
            trms = rms_distance_error(leg_end_distances(tc, Qs, exps), ta)
            # accept ties at round-off: near the floor the RMS is noise
            if np.isfinite(trms) and trms <= rms * (1.0 + 1e-9) + 1e-15:
                accepted = True
                break
            lam *= 0.5
            halvings += 1
        snorm = float(np.linalg.norm(lam * step.x))
        if not accepted:
            converged = float(np.linalg.norm(step.x)) < 1e-6
            reason = ("stalled at a minimum: no damped step lowers the RMS" if converged
                      else "stalled: no damped step lowers the RMS")
            break
        chains, a = tc, ta
        drms = abs(rms - trms)
        hist.append(trms)
        norms.append(snorm)
        prev, rms = rms, trms
        if snorm < STEP_TOL:
            converged, reason = True, f"step norm {snorm:.2e} < {STEP_TOL:g}"
        elif rms < RMS_FLOOR:
            converged, reason = True, f"RMS {rms:.2e} m < {RMS_FLOOR:g} m (round-off)"
        elif drms <= RMS_RTOL * prev:
            converged, reason = True, f"RMS change {drms:.2e} m <= {RMS_RTOL:g} x RMS"
        R, qty, d = linearise(chains, a)
        if converged:
            break

    final = identifiability(R, m, rtol)
    final["scale_gain"] = scale_gain(R, chains, a)
    _, r = gauge_constraints(gauge, a, layout)
    step = constrained_tsvd(R, qty, None, r, rtol, basis)
    # resolution of each (scaled) parameter: its squared component in the identified subspace
    resolution = np.sum(step.directions ** 2, axis=1)
    return FitResult(chains=list(chains), a=a, rms_history=hist, step_norms=norms, converged=converged,
                     reason=reason, initial=initial, final=final,
                     gauged_singular_values=step.singular_values, gauged_rank=step.rank,
                     resolution=resolution, length_scale=L, halvings=halvings, d_initial=d_initial, d_final=d)


# ---------------------------------------------------------------------------
# from the fit back to a robot
# ---------------------------------------------------------------------------


def place_anchors(nominal_anchors, a) -> np.ndarray:
    """Anchors p''_i (3, 3) whose pairwise distances are ``a`` (a_12, a_23, a_31), placed as
    close as possible to the nominal anchors: a rigid (Kabsch/Procrustes, no scaling)
    least-squares fit of the triangle with those sides onto the nominal one
    (:func:`modular_pkm.kinematics.anchors_with_distances`)."""
    from .kinematics import anchors_with_distances

    P0 = np.asarray(nominal_anchors, dtype=float)
    if P0.shape != (3, 3):
        raise UserError("calibration needs exactly three legs (three anchors)")
    return anchors_with_distances(P0, a)


def frame_corrections(nominal, calibrated) -> list[dict]:
    """The total correction of each frame, extracted by comparing calibrated with nominal
    frames (section 4.4): ``dt = log(T^c T^-1)`` (so ``T^c = exp(dt^) T``, frame j-1)
    and ``dp' = p'^c - p'``."""
    out = []
    for cn, cc in zip(nominal, calibrated):
        for j in range(cn.n):
            M = cc.frames[j] @ poe.inv_se3(cn.frames[j])
            v = pin.log6(pin.SE3(M[:3, :3], M[:3, 3])).vector
            out.append({"dyad": f"{j}-{j + 1}", "joint": cn.joint_names[j],
                        "dv_m": v[:3].tolist(), "dw_rad": v[3:].tolist()})
        out.append({"dyad": "end", "joint": None, "dp_m": (cc.tip[:3, 3] - cn.tip[:3, 3]).tolist()})
    return out


# ---------------------------------------------------------------------------
# input checks
# ---------------------------------------------------------------------------


def check_measurements(robot, M, label: str = "measurements") -> np.ndarray:
    """The (m, N) joint readings as floats, after the checks that need no model.

    UserError (one line): wrong shape, a NaN/inf.  CalibrationWarning:
    revolute readings beyond 2*pi (degrees?), duplicate poses.
    """
    try:
        M = np.array(M, dtype=float)
    except (TypeError, ValueError):
        raise file_error(label, "joint readings are not numbers") from None
    names = robot.joint_names
    if M.ndim != 2 or M.shape[1] != len(names):
        raise file_error(label, f"expected a table of {len(names)} columns ({', '.join(names)}), "
                                f"got shape {M.shape}")
    bad = np.argwhere(~np.isfinite(M))
    if bad.size:
        i, j = bad[0]
        raise file_error(label, f"pose {i + 1}, joint {names[j]} is {M[i, j]} ({len(bad)} non-finite "
                                "readings); remove or re-measure those poses")
    types = [t for leg in robot.legs for t in leg.chain.joint_types]
    big = [names[j] for j, t in enumerate(types) if t == "revolute" and np.max(np.abs(M[:, j])) > 2 * math.pi]
    if big:
        warnings.warn(f"{label}: joint readings of {', '.join(big)} exceed 2*pi: they look like degrees; "
                      "the CSV must hold radians (multiply degrees by pi/180)", CalibrationWarning, stacklevel=2)
    n_unique = np.unique(np.round(M, 12), axis=0).shape[0]
    if n_unique < M.shape[0]:
        warnings.warn(f"{label}: {M.shape[0] - n_unique} of {M.shape[0]} poses repeat another pose and add "
                      "no information; measure distinct poses", CalibrationWarning, stacklevel=2)
    return M


def structural_rank(chains, a, gauge: Gauge, Qs_data, rtol: float = RANK_RTOL, seed: int = 0) -> int:
    """The number of identifiable parameter combinations for generic poses.

    The gauged matrix at random joint values (loops need not close for the
    Jacobian's structure): angles uniform in [-pi, pi], lengths over the
    measured range.  The data's own rank is compared with it to spot poses
    that are too few or too alike.
    """
    key = _structural_key(chains, a, gauge, Qs_data, rtol, seed)
    if key not in _STRUCTURAL_RANKS:
        if len(_STRUCTURAL_RANKS) > 32:
            _STRUCTURAL_RANKS.clear()
        _STRUCTURAL_RANKS[key] = _structural_rank(chains, a, gauge, Qs_data, rtol, seed)
    return _STRUCTURAL_RANKS[key]


#: structural ranks by model content (the rank is a property of the model, not of one call)
_STRUCTURAL_RANKS: dict = {}


def _structural_key(chains, a, gauge, Qs_data, rtol, seed):
    ranges = tuple((round(float(Q[:, j].min()), 3), round(float(Q[:, j].max()), 3))
                   for c, Q in zip(chains, Qs_data) for j, t in enumerate(c.joint_types) if t == "prismatic")
    model = b"".join(c.frames.tobytes() + c.twists.tobytes() + c.tip.tobytes() for c in chains)
    return (model, np.asarray(a, dtype=float).tobytes(), gauge.kind, tuple(sorted(gauge.known)), ranges, rtol, seed)


def _structural_rank(chains, a, gauge: Gauge, Qs_data, rtol: float, seed: int) -> int:
    rng = np.random.default_rng(seed)
    layout = ParameterLayout(tuple(c.n for c in chains))
    n_poses = max(60, layout.n)
    Qs = []
    for c, Qd in zip(chains, Qs_data):
        cols = []
        for j, t in enumerate(c.joint_types):
            if t == "revolute":
                cols.append(rng.uniform(-math.pi, math.pi, n_poses))
            else:
                lo, hi = float(Qd[:, j].min()), float(Qd[:, j].max())
                span = max(hi - lo, 0.1)
                cols.append(rng.uniform(lo - span, hi + span, n_poses))
        Qs.append(np.stack(cols, axis=1))
    y, A, _ = identification_matrix(chains, Qs, a, layout)
    cs = _column_scale(layout, float(np.mean(a)))
    C, r = gauge_constraints(gauge, a, layout)
    return constrained_tsvd(A * cs, y, C * cs, r, rtol).rank


#: A measured anchor distance outside this range (m) is a typo, not a robot.
KNOWN_DISTANCE_RANGE_M = (1e-3, 100.0)


def _known_distance_dict(known, names) -> dict:
    """{pair index: metres} from {'a12': 0.71, ...} (or pair index keys)."""
    out = {}
    for key, val in (known or {}).items():
        k = names.index(key) if key in names else (int(key) if isinstance(key, int) else None)
        if k is None or not 0 <= k < len(names):
            raise UserError(f"unknown anchor distance {key!r}: use one of {', '.join(names)}")
        v = float(val)
        lo, hi = KNOWN_DISTANCE_RANGE_M
        if not (math.isfinite(v) and lo <= v <= hi):
            raise UserError(f"known distance {key} = {val!r} m: must be a length between {lo:g} m and {hi:g} m")
        out[k] = v
    return out


# ---------------------------------------------------------------------------
# the robot-level API
# ---------------------------------------------------------------------------


@dataclass
class CalibrationResult:
    """A calibrated robot: ``chains`` and ``anchor_points`` to write back, the ``report``
    (the JSON of ``modular-pkm calibrate``) and the nominal robot it came from."""

    nominal: object
    chains: list
    anchor_points: np.ndarray
    distances: np.ndarray
    report: dict
    fit: FitResult
    _robot: object = None
    _tmp: object = None

    @property
    def converged(self) -> bool:
        return bool(self.report["converged"])

    @property
    def robot(self):
        """The calibrated model as a loaded :class:`~modular_pkm.robot.Robot`
        (written once to a private temporary folder and read back)."""
        if self._robot is None:
            from .robot import load_robot, write_robot
            self._tmp = tempfile.TemporaryDirectory(prefix="modular-pkm-cal-")
            dst = Path(self._tmp.name) / self.nominal.urdf_path.name
            write_robot(self.nominal, self.chains, self.anchor_points, dst, note="calibrated")
            self._robot = load_robot(dst)
        return self._robot

    def write(self, path, force: bool = False, out=None) -> Path:
        """Write the calibrated URDF + sidecar (only the affected origins change), atomically
        or into the :class:`~modular_pkm.outputs.OutputSet` ``out``.

        Refuses (UserError) when the calibration did not converge, unless ``force``.
        """
        from .robot import write_robot
        if not self.converged and not force:
            raise UserError(f"{path}: not written: the calibration did not converge ({self.report['reason']})")
        return write_robot(self.nominal, self.chains, self.anchor_points, path,
                           note=f"calibrated from {self.report['n_poses_fit']} poses", out=out)

    def write_report(self, path, out=None) -> Path:
        """Write the JSON report, atomically or into the OutputSet ``out``."""
        from .outputs import joined
        from .sidecar import sidecar_path
        nominal = self.nominal.urdf_path
        with joined(out, inputs=[nominal, sidecar_path(nominal)]) as o:
            o.write_text(path, json.dumps(self.report, indent=2) + "\n")
        return Path(path)


def calibrate(robot, measurements, known_distances=None, holdout: int = 0,
              max_iter: int = DEFAULT_MAX_ITER, label: str = "measurements") -> CalibrationResult:
    """Calibrate ``robot`` (a loaded nominal Robot) from joint readings (m, N) in
    ``robot.joint_names`` order.

    ``known_distances``: {'a12': m, ...} pins the scale by measured anchor
    distances; otherwise the nominal perimeter pins it (all-revolute robots)
    or nothing does (scale observable through prismatic joints).
    ``holdout``: the last K poses are left out of the fit and their passive
    joints predicted through the forward displacement of the nominal and of
    the calibrated robot.  Raises UserError for input that cannot be
    calibrated; warns (CalibrationWarning) for doubtful input.
    """
    from .robot import anchor_distances

    M = check_measurements(robot, measurements, label)
    k = len(robot.legs)
    if k != 3:
        raise UserError(f"{robot.urdf_path}: calibration needs three legs, the robot has {k}")
    m_all = M.shape[0]
    holdout = int(holdout)
    if holdout < 0 or holdout >= m_all:
        raise UserError(f"holdout {holdout}: must be between 0 and the number of poses minus one ({m_all - 1})")
    fit_rows, held_rows = M[:m_all - holdout], M[m_all - holdout:]
    m = fit_rows.shape[0]
    Qs = [fit_rows[:, sl] for sl in robot.joint_slices]
    chains0 = [leg.chain for leg in robot.legs]
    names = pair_names(k)
    a0 = anchor_distances(robot)

    gauge = _choose_gauge(chains0, Qs, a0, _known_distance_dict(known_distances, names))
    r_struct = structural_rank(chains0, a0, gauge, Qs)
    n_distinct = np.unique(np.round(fit_rows, 12), axis=0).shape[0]
    if 3 * n_distinct <= r_struct:
        raise file_error(label, f"{n_distinct} distinct poses give {3 * n_distinct} distance equations for "
                                f"{r_struct} identifiable parameters; measure at least {r_struct // 3 + 1} "
                                f"distinct poses (2-3 times that is better)")
    if n_distinct < r_struct:
        warnings.warn(f"{label}: only {n_distinct} distinct poses for {r_struct} identifiable parameters; "
                      f"the fit has little redundancy: measure {r_struct} poses or more", CalibrationWarning,
                      stacklevel=2)

    fit = fit_chains(chains0, a0, Qs, gauge, max_iter=max_iter)
    if fit.gauged_rank < r_struct:
        warnings.warn(f"{label}: these poses identify only {fit.gauged_rank} of the {r_struct} parameter "
                      "combinations generic poses would; spread the poses over the workspace",
                      CalibrationWarning, stacklevel=2)
    corrections = frame_corrections(chains0, fit.chains)
    _warn_implausible(fit, corrections, a0, label)
    anchors = place_anchors(robot.anchor_points, fit.a)
    report = _report(robot, fit, gauge, names, a0, chains0, corrections, anchors, m, r_struct, holdout)
    result = CalibrationResult(nominal=robot, chains=fit.chains, anchor_points=anchors, distances=fit.a,
                               report=report, fit=fit)
    if holdout:
        report["heldout_passive_rms_rad"] = _holdout_report(robot, result, fit_rows, held_rows)
    return result


#: corrections beyond these are not assembly errors: wrong units, wrong robot or wrong columns
PLAUSIBLE_TRANSLATION = 0.05    # fraction of the mean anchor distance
PLAUSIBLE_ROTATION = 0.2        # rad


def _warn_implausible(fit: FitResult, corr, a0, label) -> None:
    """Warn when the calibrated model moved further from the nominal than assembly errors can."""
    t = max([float(np.max(np.abs(c.get("dv_m", c.get("dp_m"))))) for c in corr]
            + [float(np.max(np.abs(fit.a - a0)))])
    w = max(float(np.max(np.abs(c["dw_rad"]))) for c in corr if "dw_rad" in c)
    if t > PLAUSIBLE_TRANSLATION * float(np.mean(a0)) or w > PLAUSIBLE_ROTATION:
        warnings.warn(f"{label}: the calibration moved the model by up to {t * 1e3:.0f} mm / {w:.2f} rad, "
                      "more than assembly errors do; check the units (rad, m), the joint columns and the "
                      "robot before using the result", CalibrationWarning, stacklevel=3)


def _choose_gauge(chains, Qs, a0, known: dict) -> Gauge:
    """Known distances if given; else the perimeter if scale is unobservable; else none.

    Whether scale is visible is a property of the model and of the prismatic readings'
    spread, so a dozen poses spread over the data decide it as well as all of them.
    """
    step = max(1, len(Qs[0]) // 12)
    vis = scale_visibility(chains, [Q[::step] for Q in Qs])
    observable = vis > SCALE_VISIBILITY_TOL
    if known:
        return Gauge("known_distances", known=known, scale_observable=observable, scale_visibility=vis)
    if observable:
        return Gauge("none", scale_observable=True, scale_visibility=vis)
    return Gauge("perimeter", perimeter_m=float(np.sum(a0)), scale_observable=False, scale_visibility=vis)


def _per_pose_rms(d, a) -> list:
    return np.sqrt(np.mean((np.asarray(a)[None, :] - d) ** 2, axis=1)).tolist()


def _report(robot, fit: FitResult, gauge, names, a0, chains0, per_leg, anchors, m, r_struct, holdout):
    layout = ParameterLayout(tuple(c.n for c in chains0))
    labels = layout.labels([leg.name for leg in robot.legs], [leg.joint_names for leg in robot.legs])
    res_by_label = {(lb["leg"], lb["dyad"], lb["component"]): float(v) for lb, v in zip(labels, fit.resolution)}
    corrections = []
    n_per = [c.n + 1 for c in chains0]
    starts = np.concatenate([[0], np.cumsum(n_per)[:-1]])
    for leg, s0, n in zip(robot.legs, starts, n_per):
        for entry in per_leg[s0:s0 + n]:
            comps = ("dv_x", "dv_y", "dv_z", "dw_x", "dw_y", "dw_z") if entry["dyad"] != "end" else ("dp_x", "dp_y", "dp_z")
            entry = {"leg": leg.name, **entry,
                     "resolution": [res_by_label[(leg.name, entry["dyad"], c)] for c in comps]}
            corrections.append(entry)
    for k, nm in enumerate(names):
        corrections.append({"leg": None, "dyad": None, "distance": nm, "nominal_m": float(a0[k]),
                            "calibrated_m": float(fit.a[k]), "da_m": float(fit.a[k] - a0[k]),
                            "resolution": [float(fit.resolution[layout.n_frame + k])]})
    fi, fn = fit.initial, fit.final
    return {
        "robot": str(robot.urdf_path),
        "converged": bool(fit.converged),
        "reason": fit.reason,
        "iterations": fit.iterations,
        "step_halvings": fit.halvings,
        "rms_history_m": [float(v) for v in fit.rms_history],
        "step_norms": [float(v) for v in fit.step_norms],
        "n_poses_fit": int(m),
        "n_poses_heldout": int(holdout),
        "n_parameters": layout.n,
        "rank": int(fn["rank"]),
        "rank_initial": int(fi["rank"]),
        "rank_gauged": int(fit.gauged_rank),
        "rank_generic_poses": int(r_struct),
        "scale_direction_gain": {"initial": fi["scale_gain"], "final": fn["scale_gain"]},
        "rank_note": ("rank/rank_initial: the stacked [J -I] (eq. 28) at the final/first model, gauge-free. "
                      "With angle readings only, the scale direction is seen only through the residual "
                      "(scale_direction_gain ~ relative residual): it counts at the nominal model and, with "
                      "noisy data, at the final one too; rank_gauged is what the pinned problem identifies."),
        "rank_tolerance": {"relative": RANK_RTOL, "absolute_final": fn["tolerance"],
                           "rule": "s > 1e-9 * s_max of A with rotation columns scaled by the length scale",
                           "length_scale_m": fit.length_scale},
        "singular_values": [float(v) for v in fn["singular_values"]],
        "singular_values_initial": [float(v) for v in fi["singular_values"]],
        "singular_values_gauged": [float(v) for v in fit.gauged_singular_values],
        # of the identifiable part of the problem as solved (gauge pinned): s_1 / s_r of A N
        "condition_number": float(fit.gauged_singular_values[0] / fit.gauged_singular_values[fit.gauged_rank - 1]),
        "condition_number_ungauged": fn["condition_number"],
        "condition_number_ungauged_initial": fi["condition_number"],
        "observability_index": fn["observability_index"],
        "gauge": gauge.describe(names),
        "leg_end_distances_m": {nm: float(v) for nm, v in zip(names, fit.a)},
        "nominal_leg_end_distances_m": {nm: float(v) for nm, v in zip(names, a0)},
        "anchor_points_m": anchors.tolist(),
        "pose_rms_before_m": _per_pose_rms(fit.d_initial, a0),
        "pose_rms_after_m": _per_pose_rms(fit.d_final, fit.a),
        "corrections": corrections,
        "corrections_note": ("total corrections (calibrated vs nominal, section 4.4). Only their combined "
                             "effect on leg-end distances is identified; resolution = squared component "
                             "of each parameter in the identified subspace (1: identified on its own, "
                             "0: not at all). The minimum-norm steps pick one representative."),
    }


def _holdout_report(robot, result: CalibrationResult, fit_rows: np.ndarray, held: np.ndarray) -> dict:
    """Passive joints of held-out poses predicted from their active ones (nominal vs calibrated),
    each started from the fit pose nearest in active joints (the machine's branch)."""
    guesses = nearest_guesses(robot, fit_rows, held)
    before = predict_passive(robot, held, guesses)
    after = predict_passive(result.robot, held, guesses)
    return {"before": before["rms"], "after": after["rms"],
            "failed_before": before["failed"], "failed_after": after["failed"],
            "unit": before["unit"], "n_poses": int(held.shape[0])}


def nearest_guesses(robot, pool: np.ndarray, targets: np.ndarray, exclude_self: bool = False) -> np.ndarray:
    """For each target pose, the pool pose (full joint vector) nearest in active joints.

    A forward displacement started there stays on the machine's assembly branch
    (as a sweep starts each pose from the previous one).  With
    ``exclude_self`` (pool is targets) a pose never starts from its own reading.
    """
    act = robot.active_mask
    D = np.linalg.norm(targets[:, None, act] - pool[None, :, act], axis=2)
    if exclude_self:
        np.fill_diagonal(D, np.inf)
    return pool[np.argmin(D, axis=1)]


def predict_passive(robot, M: np.ndarray, guesses=None) -> dict:
    """Predict each pose's passive joints from its active joints through the numerical forward
    displacement (``kinematics.forward_displacement_batch``) and compare with the readings.

    Returns {'rms': RMS over the solved poses' passive joints (rad; m if every passive
    joint is prismatic), 'rms_by_type', 'unit', 'failed': count, 'ok', 'errors'}.
    """
    from .kinematics import forward_displacement_batch

    M = np.asarray(M, dtype=float)
    active = robot.active_mask
    types = np.array([t for leg in robot.legs for t in leg.chain.joint_types])
    if guesses is None:
        joints, _poses, ok = forward_displacement_batch(robot, M[:, active], None)
    else:
        # continuation: walk the active joints from the guess pose to the target in small
        # steps, each forward displacement started from the last (a sweep), so the solution
        # stays on the guess's branch instead of jumping to another assembly
        X = np.array(np.broadcast_to(guesses, M.shape), dtype=float)
        start, goal = X[:, active].copy(), M[:, active]
        n_sub = int(min(MAX_SUBSTEPS, max(1, math.ceil(np.max(np.abs(goal - start), initial=0.0) / SUBSTEP))))
        ok = np.ones(M.shape[0], dtype=bool)
        for t in np.linspace(0.0, 1.0, n_sub + 1)[1:]:
            X, _poses, ok_t = forward_displacement_batch(robot, (1 - t) * start + t * goal, X)
            ok &= ok_t
        joints = X
    err = np.asarray(joints)[:, ~active] - M[:, ~active]
    ok = np.asarray(ok, dtype=bool)
    ptypes = types[~active]
    by_type = {}
    for t, unit in (("revolute", "rad"), ("prismatic", "m")):
        cols = ptypes == t
        if cols.any():
            e = err[ok][:, cols]
            by_type[unit] = float(np.sqrt(np.mean(e ** 2))) if e.size else float("nan")
    unit = "rad" if "rad" in by_type else "m"
    return {"rms": by_type.get(unit, float("nan")), "rms_by_type": by_type, "unit": unit,
            "failed": int(np.sum(~ok)), "ok": ok, "errors": err}


def validate(robot, measurements, label: str = "measurements") -> dict:
    """How well ``robot`` predicts measured passive joints from the active ones (gauge-free).

    Each pose is started from the nearest *other* measured pose (in active
    joints), never from its own reading; a single pose starts from home.
    """
    M = check_measurements(robot, measurements, label)
    guesses = nearest_guesses(robot, M, M, exclude_self=True) if M.shape[0] > 1 else None
    out = predict_passive(robot, M, guesses)
    out["n_poses"] = int(M.shape[0])
    return out
