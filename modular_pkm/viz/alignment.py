"""The best rigid motion (and scale) between two point sets: what is left of a discrepancy
once the gauge the joint readings cannot see is removed.

Leg-end distances fix a calibrated model only up to a motion of the whole model
(and, when every reading is an angle, its scale): two models that predict the same
joint readings may sit a few centimetres apart. Comparing their leg ends point by
point mixes that invisible motion with the real difference, so a comparison first
removes the best similarity (Umeyama 1991; Kabsch when the scale is held) and
reports both figures.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Similarity", "similarity_fit", "gauge_free_residuals", "scale_is_free"]


@dataclass(frozen=True)
class Similarity:
    """``x -> s R x + t``: scale ``s``, rotation ``R`` (3,3), translation ``t`` (3,)."""

    s: float
    R: np.ndarray
    t: np.ndarray

    def apply(self, X) -> np.ndarray:
        """The transformed points (n,3)."""
        return self.s * np.asarray(X, dtype=float) @ self.R.T + self.t

    @property
    def matrix(self) -> np.ndarray:
        """The 4x4 ``[[s R, t], [0, 1]]``."""
        T = np.eye(4)
        T[:3, :3] = self.s * self.R
        T[:3, 3] = self.t
        return T


def similarity_fit(P, Q, scale: bool = True) -> Similarity:
    """The similarity ``(s, R, t)`` minimising ``sum_i |P_i - (s R Q_i + t)|^2`` (Umeyama 1991).

    With centroids ``mu_P``, ``mu_Q``, centred points ``P~``, ``Q~`` and the
    cross-covariance ``S = P~^T Q~ / n = U D V^T`` (SVD):

    * ``R = U E V^T`` with ``E = diag(1, 1, det(U) det(V))`` (a rotation, never a
      reflection: Kabsch's correction),
    * ``s = tr(D E) / sigma_Q^2`` with ``sigma_Q^2 = |Q~|_F^2 / n`` (``s = 1``
      when ``scale`` is False: the best rigid motion),
    * ``t = mu_P - s R mu_Q``.

    ``P``, ``Q``: (n,3) corresponding points, n >= 3 not all on a line for a
    unique rotation.
    """
    P = np.asarray(P, dtype=float).reshape(-1, 3)
    Q = np.asarray(Q, dtype=float).reshape(-1, 3)
    if P.shape != Q.shape or P.shape[0] == 0:
        raise ValueError(f"similarity_fit: need two (n,3) point sets of the same size, got {P.shape} and {Q.shape}")
    mu_p, mu_q = P.mean(axis=0), Q.mean(axis=0)
    Pc, Qc = P - mu_p, Q - mu_q
    U, D, Vt = np.linalg.svd(Pc.T @ Qc / P.shape[0])
    E = np.diag([1.0, 1.0, np.sign(np.linalg.det(U) * np.linalg.det(Vt)) or 1.0])
    R = U @ E @ Vt
    var_q = float(np.sum(Qc ** 2)) / P.shape[0]
    s = float(np.sum(D * np.diag(E)) / var_q) if scale and var_q > 0 else 1.0
    return Similarity(s=s, R=R, t=mu_p - s * R @ mu_q)


def gauge_free_residuals(P, Q, scale: bool = True) -> tuple[np.ndarray, Similarity]:
    """Distances ``|P_i - g(Q_i)|`` (n,) after the best similarity ``g`` of ``Q`` onto ``P``, and ``g``."""
    g = similarity_fit(P, Q, scale=scale)
    return np.linalg.norm(np.asarray(P, dtype=float).reshape(-1, 3) - g.apply(np.reshape(Q, (-1, 3))), axis=1), g


def scale_is_free(robot) -> bool:
    """Whether joint readings leave the scale of ``robot`` free: every joint revolute.

    Angles do not change when the whole robot is scaled; a prismatic joint's
    length reading does (the calibration then pins nothing, see its ``gauge``).
    """
    return all(t != "prismatic" for leg in robot.legs for t in leg.chain.joint_types)
