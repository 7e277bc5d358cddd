"""Identifiability and the gauge: the rank-revealing, constrained least-squares step.

The stacked matrix of eq. (28) is rank deficient; the step is the minimum-norm
solution in the identified subspace (truncated SVD, :data:`RANK_RTOL`), subject
to the gauge that pins the scale (the perimeter, known distances, or nothing
when a linear axis measures length).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable, Mapping, Optional, Sequence, TypeVar, cast

import numpy as np
import numpy.typing as npt

from modular_pkm.calibration.error_model import identification_matrix, scale_visibility
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.model import poe
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.blas import single_threaded_blas

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")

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


@dataclass(frozen=True)
class Gauge:
    """What pins the scale: ``'perimeter'`` (a_12 + a_23 + a_31 held at
    ``perimeter_m``), ``'known_distances'`` (``known`` {pair index: m}) or
    ``'none'`` (scale observable from a prismatic joint's readings)."""

    kind: str
    perimeter_m: float = float("nan")
    known: Mapping[int, float] = field(default_factory=dict)
    scale_observable: bool = False
    scale_visibility: float = 0.0

    def describe(self, names: Sequence[str]) -> dict[str, Any]:
        """The report's ``gauge`` section: the kind, the pinned values and a sentence.

        >>> Gauge("perimeter", perimeter_m=2.13).describe(["a12", "a23", "a31"])["text"]
        'scale pinned: perimeter a12+a23+a31 held at its nominal 2.130000000 m'
        """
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


def gauge_constraints(gauge: Gauge, a: npt.ArrayLike, layout: ParameterLayout) -> tuple[FloatArray, FloatArray]:
    """Equality constraints ``C x = r`` on a step (eq. 30 then keeps them true).

    perimeter: ``sum(da*) = P0 - sum(a)``; known distances: ``da*_k = a_k^known - a_k``.

    >>> C, r = gauge_constraints(Gauge("known_distances", known={1: 0.75}), [0.7, 0.7, 0.7], ParameterLayout((1,) * 3))
    >>> np.flatnonzero(C[0]).tolist(), np.round(r, 12).tolist()      # da_23 = 0.05
    ([28], [0.05])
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
    """A least-squares step of :func:`constrained_tsvd`."""

    x: FloatArray               # the step (scaled units)
    singular_values: FloatArray  # of the gauged matrix A N
    rank: int
    directions: FloatArray      # (n, rank) orthonormal identified directions in x


def qr_reduce(A: FloatArray, y: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(R, Q^T y)`` with ``|A x - y| = |R x - Q^T y|`` up to a constant (Householder QR).

    A tall (3m, n) problem becomes an (n, n) one with the same singular values
    and right singular vectors, so the SVD costs the same for 50 or 1,000 poses.

    >>> rng = np.random.default_rng(0)
    >>> A, y = rng.normal(size=(200, 5)), rng.normal(size=200)
    >>> R, qty = qr_reduce(A, y)
    >>> R.shape, bool(np.allclose(np.linalg.solve(R, qty), np.linalg.lstsq(A, y, rcond=None)[0]))
    ((5, 5), True)
    """
    n = A.shape[1]
    if A.shape[0] <= n:
        return A, y
    Rf = tall_qr_r(np.column_stack([A, y]))
    return Rf[:n, :n], Rf[:n, n]


def triangular_factor(A: FloatArray) -> FloatArray:
    """R with ``|A x| = |R x|`` for every x: :func:`qr_reduce` without a right-hand side
    (same singular values and right singular vectors as A, n x n for a tall A).

    >>> A = np.random.default_rng(1).normal(size=(50, 4))
    >>> R = triangular_factor(A)
    >>> bool(np.allclose(R.T @ R, A.T @ A)), bool(np.allclose(np.tril(R, -1), 0))
    (True, True)
    """
    return A if A.shape[0] <= A.shape[1] else tall_qr_r(A)


#: rows per block of :func:`tall_qr_r`, per column
TSQR_ROWS_PER_COLUMN = 12


def tall_qr_r(A: FloatArray) -> FloatArray:
    """The R of a QR factorisation of a tall A (r, c); for many rows a tree (TSQR): the R's of
    blocks of ``TSQR_ROWS_PER_COLUMN * c`` rows, stacked, factorised again.  Same R up to the
    signs of its rows (and round-off): ``R^T R = A^T A``.  A block fits the cache, which a
    Householder sweep over thousands of rows does not (1.6x faster at 15,000 x 67).

    >>> A = np.random.default_rng(2).normal(size=(3000, 6))                  # 41 blocks of 72 rows
    >>> bool(np.allclose(tall_qr_r(A).T @ tall_qr_r(A), A.T @ A))
    True
    """
    r, c = A.shape
    b = TSQR_ROWS_PER_COLUMN * c
    nb = r // b
    if nb < 2:
        return _r_factor(A)
    blocks = _r_factor(A[:nb * b].reshape(nb, b, c))                     # (nb, c, c)
    return _r_factor(np.concatenate([blocks.reshape(-1, c), A[nb * b:]]))


def fold_triangular(R: Optional[FloatArray], rows: FloatArray) -> FloatArray:
    """The triangular factor of ``R`` (a factor so far, or None) stacked on ``rows``: block by
    block a streamed :func:`tall_qr_r` (``R^T R`` grows by ``rows^T rows``), so a tall matrix
    is factorised without ever being held whole.

    >>> A = np.random.default_rng(3).normal(size=(500, 4))
    >>> R = None
    >>> for i in range(0, 500, 128):
    ...     R = fold_triangular(R, A[i:i + 128])
    >>> R.shape, bool(np.allclose(R.T @ R, A.T @ A))
    ((4, 4), True)
    """
    part = triangular_factor(rows)
    if R is None:
        return part
    return _r_factor(np.concatenate([R, part]))


def _r_factor(A: FloatArray) -> FloatArray:
    """numpy's ``qr(A, mode='r')`` (an array, whatever its stubs say), stacks of matrices too."""
    return cast(FloatArray, np.linalg.qr(A, mode="r"))


def constraint_basis(C: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(C^+, N)``: the pseudoinverse of ``C`` (so ``x_p = C^+ r`` is the minimum-norm
    solution of ``C x = r``) and an orthonormal basis N of its null space (read-only arrays,
    kept per C: a robot's fits share their gauge).

    The perimeter constraint ``x_1 + x_2 + x_3 = r``:

    >>> Cp, N = constraint_basis(np.ones((1, 3)))
    >>> np.round(Cp.ravel(), 6).tolist(), N.shape, bool(np.allclose(np.ones(3) @ N, 0))
    ([0.333333, 0.333333, 0.333333], (3, 2), True)
    """
    C = np.ascontiguousarray(C, dtype=float)
    return memo(_CONSTRAINT_BASES, (C.shape, C.tobytes()), lambda: _constraint_basis(C))


_CONSTRAINT_BASES: dict[tuple[tuple[int, ...], bytes], tuple[FloatArray, FloatArray]] = {}


def _constraint_basis(C: FloatArray) -> tuple[FloatArray, FloatArray]:
    basis = _pseudoinverse_and_null_space(C)
    for v in basis:
        v.flags.writeable = False
    return basis


def _pseudoinverse_and_null_space(C: FloatArray) -> tuple[FloatArray, FloatArray]:
    n = C.shape[1]
    if not C.shape[0]:
        return np.zeros((n, 0)), np.eye(n)
    Uc, sc, Vct = np.linalg.svd(C, full_matrices=True)
    rc = int(np.sum(sc > sc[0] * 1e-12))
    return Vct[:rc].T @ (Uc[:, :rc].T / sc[:rc, None]), Vct[rc:].T


def constrained_tsvd(A: FloatArray, y: FloatArray, C: Optional[FloatArray], r: FloatArray, rtol: float = RANK_RTOL,
                     basis: Optional[tuple[FloatArray, FloatArray]] = None) -> Step:
    """Minimum-norm least squares ``min |A x - y|`` subject to ``C x = r``, by SVD.

    ``x = x_p + N z``: ``x_p`` the minimum-norm solution of the constraint,
    ``N`` an orthonormal basis of its null space, and ``z`` the truncated-SVD
    (eq. 29 with the pseudoinverse restricted to singular values above
    ``rtol * s_max``) solution of ``A N z = y - A x_p``.  As ``x_p`` is
    orthogonal to ``N``, ``x`` is the minimum-norm constrained solution:
    unidentifiable directions get no step.  ``basis`` = :func:`constraint_basis` (C).

    ``min |x_1 - 1|`` with ``x_1 + x_2 = 3`` and x_3 unseen: x = (1, 2, 0), rank 1:

    >>> A, y = np.array([[1.0, 0.0, 0.0]]), np.array([1.0])
    >>> step = constrained_tsvd(A, y, np.array([[1.0, 1.0, 0.0]]), np.array([3.0]))
    >>> np.round(step.x, 12).tolist(), step.rank
    ([1.0, 2.0, 0.0], 1)
    """
    if basis is None:
        assert C is not None, "constrained_tsvd needs the constraint C or its basis"
        basis = constraint_basis(C)
    Cp, N = basis
    xp = Cp @ r
    R, qty = qr_reduce(A, y)
    B = R @ N
    U, s, Vt = np.linalg.svd(B, full_matrices=False)
    rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    z = Vt[:rank].T @ ((U[:, :rank].T @ (qty - R @ xp)) / s[:rank])
    return Step(x=xp + N @ z, singular_values=s, rank=rank, directions=N @ Vt[:rank].T)


def identifiability(A: FloatArray, m_poses: int, rtol: float = RANK_RTOL) -> dict[str, Any]:
    """Rank, singular values, condition number and observability index of ``A``.

    rank: singular values above ``rtol * s_max``; condition number
    ``s_1 / s_r`` of the identifiable part; O1 = ``(s_1 ... s_r)^(1/r) / sqrt(m)``
    with m the number of poses (Borm & Menq 1991).  ``A`` may be the R of
    :func:`qr_reduce` (same singular values).

    >>> out = identifiability(np.diag([4.0, 1.0, 1e-15]), m_poses=4)
    >>> out["rank"], out["condition_number"], out["observability_index"]       # (4 * 1)^(1/2) / sqrt(4)
    (2, 4.0, 1.0)
    """
    s = np.linalg.svd(A, compute_uv=False)
    r = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    cond = float(s[0] / s[r - 1]) if r else float("inf")
    o1 = float(np.exp(np.mean(np.log(s[:r]))) / math.sqrt(m_poses)) if r else 0.0
    return {"rank": r, "singular_values": s, "condition_number": cond, "observability_index": o1,
            "tolerance": float(rtol * s[0]) if s.size else 0.0}


def column_scale(layout: ParameterLayout, length_scale: float) -> FloatArray:
    """Rotation columns divided by L so every column is metres of distance per metre of
    parameter (a rotation dw counts as the displacement L*dw).

    >>> column_scale(ParameterLayout((1,)), 0.5).tolist()
    [1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 1.0, 1.0, 1.0]
    """
    c = np.ones(layout.n)
    c[layout.rotation_mask()] = 1.0 / length_scale
    return c


def structural_rank(chains: Sequence[poe.Chain], a: FloatArray, gauge: Gauge, Qs_data: Sequence[FloatArray],
                    rtol: float = RANK_RTOL, seed: int = 0) -> int:
    """The number of identifiable parameter combinations for generic poses.

    The gauged matrix at random joint values (loops need not close for the
    Jacobian's structure): angles uniform in [-pi, pi], lengths over the
    measured range.  The data's own rank is compared with it to spot poses
    that are too few or too alike.

    The paper robot with the perimeter pinned: 66 parameters, 41 identifiable (24 null
    directions, and the gauge):

    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> a = anchor_distances(paper_robot)
    >>> Qs = [np.zeros((1, 3))] * 3                      # revolute joints only: no range to take
    >>> structural_rank(paper_robot.kin.chains, a, Gauge("perimeter", perimeter_m=float(a.sum())), Qs)
    41
    """
    return memo(_STRUCTURAL_RANKS, _structural_key(chains, a, gauge, Qs_data, rtol, seed),
                lambda: _structural_rank(chains, a, gauge, Qs_data, rtol, seed))


def memo(cache: dict[K, V], key: K, compute: Callable[[], V], size: int = 32) -> V:
    """``cache[key]``, computed by ``compute()`` the first time (the cache emptied beyond ``size``
    entries): for what a robot's fits share (its gauge, its prior), keyed by content.

    >>> cache: dict = {}
    >>> memo(cache, "k", lambda: 42), memo(cache, "k", lambda: 0)
    (42, 42)
    """
    if key not in cache:
        if len(cache) > size:
            cache.clear()
        cache[key] = compute()
    return cache[key]


#: structural ranks by model content (the rank is a property of the model, not of one call)
_STRUCTURAL_RANKS: dict[tuple[Any, ...], int] = {}


def _structural_key(chains: Sequence[poe.Chain], a: FloatArray, gauge: Gauge, Qs_data: Sequence[FloatArray],
                    rtol: float, seed: int) -> tuple[Any, ...]:
    ranges = tuple((round(float(Q[:, j].min()), 3), round(float(Q[:, j].max()), 3))
                   for c, Q in zip(chains, Qs_data) for j in np.flatnonzero(c.prismatic))
    model = b"".join(c.frames.tobytes() + c.twists.tobytes() + c.tip.tobytes() for c in chains)
    return (model, np.asarray(a, dtype=float).tobytes(), gauge.kind, tuple(sorted(gauge.known)), ranges, rtol, seed)


def _structural_rank(chains: Sequence[poe.Chain], a: FloatArray, gauge: Gauge, Qs_data: Sequence[FloatArray],
                     rtol: float, seed: int) -> int:
    rng = np.random.default_rng(seed)
    layout = ParameterLayout(tuple(c.n for c in chains))
    n_poses = max(60, layout.n)
    Qs = []
    for c, Qd in zip(chains, Qs_data):
        cols = []
        for j in range(c.n):
            if c.revolute[j]:
                cols.append(rng.uniform(-math.pi, math.pi, n_poses))
            else:
                lo, hi = float(Qd[:, j].min()), float(Qd[:, j].max())
                span = max(hi - lo, 0.1)
                cols.append(rng.uniform(lo - span, hi + span, n_poses))
        Qs.append(np.stack(cols, axis=1))
    return gauged_rank(chains, a, Qs, gauge, rtol)


@single_threaded_blas()
def gauged_rank(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
                rtol: float = RANK_RTOL) -> int:
    """Rank of the gauge-fixed identification matrix ``A N`` of readings ``Qs`` at a model
    (rotation columns scaled by the mean anchor distance, as the fits): its singular values
    only, through the triangular factor of A (no singular vectors: only the rank is wanted).

    Five poses give 15 distance equations, so at most rank 15:

    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> a = anchor_distances(paper_robot)
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (5, 3)) for i in range(3)]
    >>> gauged_rank(paper_robot.kin.chains, a, Qs, Gauge("perimeter", perimeter_m=float(a.sum())))
    15
    """
    layout = ParameterLayout(tuple(c.n for c in chains))
    _, A, _ = identification_matrix(chains, Qs, a)
    cs = column_scale(layout, float(np.mean(a)))
    C, _ = gauge_constraints(gauge, a, layout)
    _, N = constraint_basis(C * cs)
    s = np.linalg.svd(triangular_factor(A * cs) @ N, compute_uv=False)
    return int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0


def choose_gauge(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray], a0: FloatArray, known: Mapping[int, float],
                 rows: Optional[tuple[FloatArray, FloatArray]] = None) -> Gauge:
    """Known distances if given; else the perimeter if scale is unobservable; else none.

    Whether scale is visible is a property of the model and of the prismatic readings'
    spread, so a dozen poses spread over the data decide it as well as all of them.
    ``rows``: the distances (m, k) and their Jacobian (m, k, n_frame) at all the readings,
    if already computed (the fit's first linearisation): those of the dozen are taken from them.

    The paper robot reads angles only: its scale is invisible, the perimeter pins it.

    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (12, 3)) for i in range(3)]
    >>> gauge = choose_gauge(paper_robot.kin.chains, Qs, anchor_distances(paper_robot), {})
    >>> gauge.kind, gauge.scale_observable, bool(np.isclose(gauge.perimeter_m, 3 * 0.41 * np.sqrt(3)))
    ('perimeter', False, True)
    """
    step = max(1, len(Qs[0]) // 12)
    vis = scale_visibility(chains, [Q[::step] for Q in Qs],
                           rows=None if rows is None else (rows[0][::step], rows[1][::step]))
    observable = vis > SCALE_VISIBILITY_TOL
    if known:
        return Gauge("known_distances", known=known, scale_observable=observable, scale_visibility=vis)
    if observable:
        return Gauge("none", scale_observable=True, scale_visibility=vis)
    return Gauge("perimeter", perimeter_m=float(np.sum(a0)), scale_observable=False, scale_visibility=vis)
