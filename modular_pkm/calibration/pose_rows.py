"""The MAP fit's data at one model, held whole or streamed over blocks of poses.

Each iteration of :func:`.fit.fit_map` needs, at the current model, per pose the residual
``y = a - d`` (m, k), the whitening ``W`` (m, k, k) of the noise the readings induce
(:func:`.noise.whitening` of the joint rows), and the legs' motion (:func:`.batch.leg_motion`,
the trust check's mobility); and, once the robust weights ``w`` are known from the whitened
norms, the normal equations of the weighted rows ``B = sqrt(w) W A`` (eq. 27, rotation columns
scaled) and triangular factors of rows built from ``A``.

Up to :data:`STREAM_POSES` poses the rows ``A`` (m, k, n) are kept (:class:`PoseRows` dense:
one BLAS product for ``B^T B``). Beyond, only the per-pose figures above are kept
(``8 (k + k^2 + k + k) = 192`` bytes a pose for three legs, beside the readings and the joint
motion's coefficients) and every use of ``A`` makes it again block by block of
:data:`.batch.POSE_BLOCK` poses: the normal equations are the Gram matrix of ``[B N | r0]``
summed block by block; a step's residual ``|r0 - B N z|^2`` comes from their expansion while
that keeps :data:`EXPANDED_RESIDUAL` of ``|r0|^2``, else (it would cancel at round-off: a
first step on exact readings) from a QR of those rows folded block by block
(:func:`.identification.fold_triangular`), ``|R z - q|^2 + rho^2``. Memory then stops growing
with the rows: the blocks' temporaries are a few MB however many poses there are.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Optional, Sequence

import numpy as np

from modular_pkm.calibration import batch
from modular_pkm.calibration import noise as nz
from modular_pkm.calibration.identification import fold_triangular, qr_reduce, triangular_factor
from modular_pkm.calibration.linearisation import linearise
from modular_pkm.model.kinematic_model import anchor_distances  # noqa: F401  (the examples use it)
from modular_pkm.support.arrays import FloatArray

#: poses beyond which a fit streams its rows (recomputed per block in each pass) instead of keeping
#: them: 8,192 poses of the paper robot hold ~95 MB at the dense route's peak (rows, weighted rows,
#: joint rows, the legs' Jacobians); a streamed fit of any size stays within its blocks' few MB plus
#: the per-pose figures
STREAM_POSES = 8192

#: a streamed residual |r0 - D z|^2 is taken from the normal equations' expansion when it keeps at
#: least this fraction of |r0|^2 (then cancellation costs < 1e-9 of it), else from a folded QR
EXPANDED_RESIDUAL = 1e-6

#: rows of a pose block as a function of (the block's slice, its scaled rows A (b, k, n))
RowMaker = Callable[[slice, FloatArray], FloatArray]


def streams(m: int) -> bool:
    """Whether a fit of ``m`` poses streams its rows (more than :data:`STREAM_POSES`).

    >>> streams(50), streams(50_000)
    (False, True)
    """
    return m > STREAM_POSES


@dataclass(frozen=True)
class Normal:
    """The gauge-reduced normal equations of a weighted pass: ``Hd = D^T D``, ``gd = D^T r0`` for
    ``D = B N`` and ``r0 = rhs - B xp``; :meth:`residual2` ``|r0 - D z|^2``; :meth:`rows` an
    equivalent least-squares problem ``(D', e')`` (``|D z - r0| = |D' z - e'|`` up to a constant)."""

    Hd: FloatArray
    gd: FloatArray
    residual2: Callable[[FloatArray], float]
    rows: Callable[[], tuple[FloatArray, FloatArray]]


@dataclass(eq=False)
class PoseRows:
    """The fit's data at the model ``arrays``: ``y``, ``d`` (m, k), the whitening ``W`` (m, k, k)
    and the legs' motion (m, k) per pose; ``A`` (m, k, n, rotation columns scaled by ``cs``) when
    dense, None when streamed (:func:`pose_rows`).

    Dense and streamed give the same normal equations and factors (to round-off):

    >>> from modular_pkm.calibration.identification import column_scale, constraint_basis
    >>> from modular_pkm.calibration.parameters import ParameterLayout
    >>> chains = paper_robot.kin.chains
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (2100, 3)) for i in range(3)]
    >>> arrays, motion = batch.leg_arrays(chains, anchor_distances(paper_robot)), batch.joint_motion(chains, Qs)
    >>> cs, N = column_scale(ParameterLayout((3, 3, 3)), 0.5), constraint_basis(np.ones((1, 66)))[1]
    >>> dense, streamed = pose_rows(arrays, motion, cs, stream=False), pose_rows(arrays, motion, cs, stream=True)
    >>> w = np.ones(2100)
    >>> a, b = dense.normal_equations(w, np.zeros(66), N), streamed.normal_equations(w, np.zeros(66), N)
    >>> z = np.random.default_rng(9).normal(size=N.shape[1])
    >>> [bool(np.allclose(u, v, rtol=1e-9, atol=1e-12 * np.abs(u).max())) for u, v in
    ...  ((a.Hd, b.Hd), (a.gd, b.gd), (a.residual2(z), b.residual2(z)))]
    [True, True, True]
    """

    arrays: batch.LegArrays
    motion: batch.JointMotion
    cs: FloatArray
    y: FloatArray
    d: FloatArray
    W: FloatArray
    leg_motion: FloatArray
    A: Optional[FloatArray] = None
    A_si: Optional[FloatArray] = None

    @property
    def streamed(self) -> bool:
        return self.A is None

    def _blocks(self) -> Iterator[tuple[slice, FloatArray]]:
        """(slice, scaled rows A) of each pose block, made one block at a time (streamed)."""
        for sl in batch.pose_blocks(self.motion.n_poses):
            yield sl, linearise(self.arrays, self.motion.poses(sl))[1] * self.cs

    def factors(self, makers: Sequence[RowMaker]) -> list[FloatArray]:
        """The triangular factors (:func:`.identification.triangular_factor`) of the rows each
        maker builds from A, one pass over the poses for all of them."""
        out: list[Optional[FloatArray]] = [None] * len(makers)
        if self.A is not None:
            return [triangular_factor(mk(slice(None), self.A)) for mk in makers]
        for sl, A in self._blocks():
            for i, mk in enumerate(makers):
                out[i] = fold_triangular(out[i], mk(sl, A))
        return [R for R in out if R is not None]

    def _weighted(self, w: FloatArray, sl: slice, A: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``B = sqrt(w) W A`` (3b, n) and ``rhs = sqrt(w) W y`` (3b,) of the poses ``sl``."""
        Ws = np.sqrt(w[sl])[:, None, None] * self.W[sl]      # the robust weight folded into the whitening
        B = (Ws @ A).reshape(-1, A.shape[2])
        return B, (Ws @ self.y[sl][..., None])[..., 0].reshape(-1)

    def weighted_qr(self, w: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(R, Q^T rhs)`` of the weighted rows (:func:`.identification.qr_reduce`)."""
        if self.A is not None:
            return qr_reduce(*self._weighted(w, slice(None), self.A))
        n = self.cs.size
        (R,) = self.factors([lambda sl, A: np.column_stack(self._weighted(w, sl, A))])
        return R[:n, :n], R[:n, n]

    def normal_equations(self, w: FloatArray, xp: FloatArray, N: FloatArray) -> Normal:
        """:class:`Normal` of the weighted rows about ``xp`` in the gauge's null space ``N``: dense
        from ``B^T B`` (one BLAS call; a QR of the 3m tall rows costs ten times more), streamed
        from the Gram matrix of ``[B N | r0]`` summed block by block (the residual from its
        expansion, or from the folded QR of those rows where the expansion would cancel)."""
        if self.A is not None:
            B, rhs = self._weighted(w, slice(None), self.A)
            BtB, Btr = B.T @ B, B.T @ rhs
            r0 = rhs - B @ xp

            def direct_residual2(z: FloatArray) -> float:
                # formed directly: expanding |r0 - B N z|^2 cancels catastrophically when the gauge moves xp
                e = r0 - B @ (N @ z)
                return float(e @ e)

            return Normal(N.T @ BtB @ N, N.T @ (Btr - BtB @ xp), direct_residual2, lambda: (B @ N, r0))

        def rows(sl: slice, A: FloatArray) -> FloatArray:
            B, rhs = self._weighted(w, sl, A)
            return np.column_stack([B @ N, rhs - B @ xp])

        c = N.shape[1]
        G = np.zeros((c + 1, c + 1))                     # [D r0]^T [D r0], block by block
        for sl, A in self._blocks():
            Dr = rows(sl, A)
            G += Dr.T @ Dr
        Hd, gd, r2 = G[:c, :c], G[:c, c], float(G[c, c])
        folded: list[tuple[FloatArray, FloatArray, float]] = []

        def qr_rows() -> tuple[FloatArray, FloatArray, float]:
            # the folded QR of [D r0] (one more pass): |r0 - D z|^2 = |R z - q|^2 + rho^2, no cancellation
            if not folded:
                (R,) = self.factors([rows])
                folded.append((R[:c, :c], R[:c, c], float(R[c:, c] @ R[c:, c])))
            return folded[0]

        def residual2(z: FloatArray) -> float:
            # |r0|^2 - 2 z.gd + z^T Hd z loses ~eps |r0|^2 to cancellation: exact enough while the
            # residual keeps EXPANDED_RESIDUAL of |r0|^2 (a first step from far, exact readings: not)
            e2 = r2 - 2.0 * float(z @ gd) + float(z @ Hd @ z)
            if e2 > EXPANDED_RESIDUAL * r2:
                return e2
            D, q, rho2 = qr_rows()
            e = D @ z - q
            return float(e @ e) + rho2

        return Normal(Hd, gd, residual2, lambda: qr_rows()[:2])


def pose_rows(arrays: batch.LegArrays, motion: batch.JointMotion, cs: FloatArray,
              done: Optional[tuple[FloatArray, ...]] = None, stream: Optional[bool] = None,
              joint_scale: Optional[FloatArray] = None) -> PoseRows:
    """The :class:`PoseRows` of the readings ``motion`` at the model ``arrays``; ``done``: the
    dense :func:`.linearisation.linearise` (with the joints) at this model, if already computed;
    ``stream`` default: :func:`streams` of the pose count; ``joint_scale`` (N,): each joint's
    noise relative to the common sigma (:func:`.noise.whitening`), None: all alike."""
    joints = motion.joints
    if not (streams(motion.n_poses) if stream is None else stream):
        y, A, d, Jq = done or linearise(arrays, motion, joints=True)
        return PoseRows(arrays, motion, cs, y, d, nz.whitening(Jq, joint_scale), batch.leg_motion(Jq, joints), A * cs, A)
    m, k = motion.n_poses, arrays.a.size
    y, d, W, mob = np.empty((m, k)), np.empty((m, k)), np.empty((m, k, k)), np.empty((m, k))
    for sl in batch.pose_blocks(m):
        part = motion.poses(sl)
        d[sl], Jq = batch.distance_joint_rows(batch.leg_frames(arrays, part), arrays, part)
        W[sl], mob[sl] = nz.whitening(Jq, joint_scale), batch.leg_motion(Jq, joints)
    y[...] = arrays.a[None] - d
    return PoseRows(arrays, motion, cs, y, d, W, mob)
