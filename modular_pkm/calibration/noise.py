"""Encoder noise in the distance errors: errors in variables, robust weights, the noise level.

Every joint reading is ``q = q_true + e`` with ``e ~ N(0, sigma^2 I)`` (rad, or m
for a prismatic joint).  The distance error of a pose is then, to first order,

    y(q) = y(q_true) - J_q e,     cov(y) = sigma^2 S,   S = J_q J_q^T     (3 x 3)

with ``J_q = dd/dq`` (:func:`~.error_model.distance_jacobian_wrt_parameters` with ``joints``).  Plain
least squares on y (the paper's eq. 28) ignores that ``S`` depends on the
model: ``E|y|^2 = |y(q_true)|^2 + sigma^2 tr S`` rewards models whose leg ends
move less with the joints, and with noise the iteration walks there (leg ends
that do not move at all fit any readings).  Whitening each pose by ``S^-1/2``
(the Sampson / first-order implicit maximum-likelihood error) makes every
pose's residual ``sigma^2 I`` whatever the model, so that reward is gone, and
puts the residual in the readings' own units: its RMS estimates sigma.

Robust weights (IRLS) act on a pose's whitened norm ``t^2 = y^T S^-1 y``
(sigma^2 chi-square with 3 dof for a good pose): Cauchy ``1 / (1 + t^2/(c sigma)^2)``
or Huber ``min(1, c sigma / t)``.
"""
from __future__ import annotations

import math

import numpy as np

#: median of the chi-square distribution with 3 degrees of freedom (scipy.stats.chi2(3).median())
CHI2_3_MEDIAN = 2.365973884375338
#: a pose whose whitened residual exceeds this many sigma is flagged (chi-square 3 dof, p = 1e-3)
OUTLIER_SIGMAS = math.sqrt(16.26623619623813)
ROBUST_LOSSES = ("cauchy", "huber", "none")
#: tuning constants (in sigma units of the whitened 3-vector): ~95 % efficiency at Gaussian data
ROBUST_C = {"cauchy": 3.0, "huber": 2.0}



def median(x) -> float:
    """Median of the entries of ``x`` (the mean of the two middle ones for an even count).

    Not ``np.median``: its NaN check imports numpy.ma on first use, 60-70 ms of every
    ``calibrate`` command.
    """
    return float(column_medians(np.ravel(x)[:, None])[0])


def column_medians(X) -> np.ndarray:
    """The :func:`median` of each column of X (n, c)."""
    v = np.sort(X, axis=0)
    n = v.shape[0]
    return 0.5 * (v[(n - 1) // 2] + v[n // 2])

def whitening(Jq: np.ndarray, joint_scale=None) -> np.ndarray:
    """``W`` (m, k, k) with ``W S W^T = I`` for ``S = J_q diag(joint_scale^2) J_q^T`` (per pose):
    ``W = L^-1`` for the Cholesky factor ``S = L L^T`` (lower triangular).

    ``joint_scale`` (N,): relative noise of each joint (1 = the common sigma).
    """
    Jw = Jq if joint_scale is None else Jq * np.asarray(joint_scale, dtype=float)
    S = Jw @ Jw.transpose(0, 2, 1)
    k = S.shape[-1]
    # a pose whose leg ends do not move with the joints (S -> 0) stays finite; it is caught by the
    # trust checks, not by a failed Cholesky factorisation
    S = S + 1e-18 * np.eye(k)
    if k == 3:
        return inverse_cholesky_3x3(S)
    return np.linalg.inv(np.linalg.cholesky(S))


def inverse_cholesky_3x3(S: np.ndarray) -> np.ndarray:
    """``L^-1`` (m, 3, 3) for symmetric positive definite S (m, 3, 3) = ``L L^T``, written out
    (numpy's batched Cholesky and inverse cost more in call overhead than the arithmetic):

        l11 = sqrt(s11), l21 = s21/l11, l31 = s31/l11, l22 = sqrt(s22 - l21^2),
        l32 = (s32 - l31 l21)/l22, l33 = sqrt(s33 - l31^2 - l32^2);
        L^-1 = [[1/l11, 0, 0], [-l21/(l11 l22), 1/l22, 0],
                [(l21 l32 - l22 l31)/(l11 l22 l33), -l32/(l22 l33), 1/l33]].
    """
    l11 = np.sqrt(S[:, 0, 0])
    l21, l31 = S[:, 1, 0] / l11, S[:, 2, 0] / l11
    l22 = np.sqrt(S[:, 1, 1] - l21 * l21)
    l32 = (S[:, 2, 1] - l31 * l21) / l22
    l33 = np.sqrt(S[:, 2, 2] - l31 * l31 - l32 * l32)
    W = np.zeros(S.shape)
    W[:, 0, 0], W[:, 1, 1], W[:, 2, 2] = 1.0 / l11, 1.0 / l22, 1.0 / l33
    W[:, 1, 0] = -l21 / (l11 * l22)
    W[:, 2, 1] = -l32 / (l22 * l33)
    W[:, 2, 0] = (l21 * l32 - l22 * l31) / (l11 * l22 * l33)
    return W


def whitened_norms(W: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``t_i^2 = |W_i y_i|^2`` per pose (m,) for residuals y (m, k)."""
    v = (W @ y[..., None])[..., 0]
    return (v * v).sum(axis=1)


def robust_sigma2(t2: np.ndarray, k: int, n_params: int) -> float:
    """sigma^2 from the median of ``t^2`` (robust to a minority of gross errors; three legs, so
    ``t^2 / sigma^2`` is chi-square with 3 dof), with the
    degrees-of-freedom correction ``mk / (mk - p)`` for the ``p`` fitted parameters."""
    m = t2.shape[0]
    return median(t2) / CHI2_3_MEDIAN * (m * k) / max(m * k - n_params, 1)


def robust_weights(t2: np.ndarray, sigma2: float, loss: str = "cauchy") -> np.ndarray:
    """IRLS weights (m,) in [0, 1] of poses with whitened norms ``t^2`` at noise ``sigma2``."""
    if loss in (None, "none"):
        return np.ones_like(t2)
    c2 = ROBUST_C[loss] ** 2 * max(sigma2, 1e-300)
    if loss == "cauchy":
        return 1.0 / (1.0 + t2 / c2)
    if loss == "huber":
        return np.minimum(1.0, np.sqrt(c2 / np.maximum(t2, 1e-300)))
    raise ValueError(f"unknown robust loss {loss!r} (choose from {', '.join(ROBUST_LOSSES)})")


def weighted_sigma2(t2: np.ndarray, w: np.ndarray, k: int, n_params: int) -> float:
    """sigma^2 = sum w t^2 / (k sum w - p): the IRLS residual variance per reading-equivalent."""
    return float(w @ t2) / max(k * float(w.sum()) - n_params, 1.0)
