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
from typing import Any, Optional, Sequence

import numpy as np
import numpy.typing as npt

from modular_pkm.support.arrays import FloatArray

#: median of the chi-square distribution with 3 degrees of freedom (scipy.stats.chi2(3).median())
CHI2_3_MEDIAN = 2.365973884375338
#: a pose whose whitened residual exceeds this many sigma is flagged (chi-square 3 dof, p = 1e-3)
OUTLIER_SIGMAS = math.sqrt(16.26623619623813)
ROBUST_LOSSES = ("cauchy", "huber", "none")
#: tuning constants (in sigma units of the whitened 3-vector): ~95 % efficiency at Gaussian data
ROBUST_C = {"cauchy": 3.0, "huber": 2.0}



def median(x: npt.ArrayLike) -> float:
    """Median of the entries of ``x`` (the mean of the two middle ones for an even count).

    Not ``np.median``: its NaN check imports numpy.ma on first use, 60-70 ms of every
    ``calibrate`` command.

    >>> median([3.0, 1.0, 2.0]), median([[4.0, 1.0], [3.0, 2.0]])
    (2.0, 2.5)
    """
    return float(column_medians(np.ravel(x)[:, None])[0])


def column_medians(X: npt.ArrayLike) -> FloatArray:
    """The :func:`median` of each column of X (n, c).

    >>> column_medians(np.array([[1.0, 10.0], [3.0, 20.0], [2.0, 40.0], [9.0, 30.0]]))
    array([ 2.5, 25. ])
    """
    v = np.sort(np.asarray(X, dtype=float), axis=0)
    n = v.shape[0]
    out: FloatArray = 0.5 * (v[(n - 1) // 2] + v[n // 2])
    return out


def whitening(Jq: FloatArray, joint_scale: Optional[npt.ArrayLike] = None) -> FloatArray:
    """``W`` (m, k, k) with ``W S W^T = I`` for ``S = J_q diag(joint_scale^2) J_q^T`` (per pose):
    ``W = L^-1`` for the Cholesky factor ``S = L L^T`` (lower triangular).

    ``joint_scale`` (N,): relative noise of each joint (1 = the common sigma).

    >>> Jq = np.random.default_rng(0).normal(size=(2, 3, 9))       # two poses, 3 distances, 9 joints
    >>> W = whitening(Jq)
    >>> bool(np.allclose(W @ Jq @ Jq.transpose(0, 2, 1) @ W.transpose(0, 2, 1), np.eye(3)))
    True
    """
    Jw = Jq if joint_scale is None else Jq * np.asarray(joint_scale, dtype=float)
    S = Jw @ Jw.transpose(0, 2, 1)
    k = S.shape[-1]
    # a pose whose leg ends do not move with the joints (S -> 0) stays finite; it is caught by the
    # trust checks, not by a failed Cholesky factorisation
    S = S + 1e-18 * np.eye(k)
    if k == 3:
        return inverse_cholesky_3x3(S)
    W: FloatArray = np.linalg.inv(np.linalg.cholesky(S))
    return W


def inverse_cholesky_3x3(S: FloatArray) -> FloatArray:
    """``L^-1`` (m, 3, 3) for symmetric positive definite S (m, 3, 3) = ``L L^T``, written out
    (numpy's batched Cholesky and inverse cost more in call overhead than the arithmetic):

        l11 = sqrt(s11), l21 = s21/l11, l31 = s31/l11, l22 = sqrt(s22 - l21^2),
        l32 = (s32 - l31 l21)/l22, l33 = sqrt(s33 - l31^2 - l32^2);
        L^-1 = [[1/l11, 0, 0], [-l21/(l11 l22), 1/l22, 0],
                [(l21 l32 - l22 l31)/(l11 l22 l33), -l32/(l22 l33), 1/l33]].

    >>> S = np.array([[[4.0, 2.0, 0.0], [2.0, 5.0, 1.0], [0.0, 1.0, 3.0]]])
    >>> bool(np.allclose(inverse_cholesky_3x3(S)[0], np.linalg.inv(np.linalg.cholesky(S[0]))))
    True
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


def whitened_norms(W: FloatArray, y: FloatArray) -> FloatArray:
    """``t_i^2 = |W_i y_i|^2`` per pose (m,) for residuals y (m, k).

    >>> whitened_norms(np.array([np.eye(3), 2 * np.eye(3)]), np.array([[1.0, 2.0, 2.0], [1.0, 0.0, 0.0]]))
    array([9., 4.])
    """
    v = (W @ y[..., None])[..., 0]
    t2: FloatArray = (v * v).sum(axis=1)
    return t2


def robust_sigma2(t2: FloatArray, k: int, n_params: int) -> float:
    """sigma^2 from the median of ``t^2`` (robust to a minority of gross errors; three legs, so
    ``t^2 / sigma^2`` is chi-square with 3 dof), with the
    degrees-of-freedom correction ``mk / (mk - p)`` for the ``p`` fitted parameters.

    Chi-square(3) norms of sigma = 0.01, and a gross error that does not move the estimate:

    >>> t2 = 1e-4 * np.random.default_rng(1).chisquare(3, 2000)
    >>> t2[0] = 1.0
    >>> round(float(np.sqrt(robust_sigma2(t2, 3, 0))), 3)
    0.01
    """
    m = t2.shape[0]
    return float(median(t2) / CHI2_3_MEDIAN * (m * k) / max(m * k - n_params, 1))


def robust_weights(t2: FloatArray, sigma2: float, loss: Optional[str] = "cauchy") -> FloatArray:
    """IRLS weights (m,) in [0, 1] of poses with whitened norms ``t^2`` at noise ``sigma2``.

    A pose at 3 sigma keeps Cauchy weight 1/2 (its constant is 3), one at 30 sigma 1/101:

    >>> robust_weights(np.array([0.0, 9.0, 900.0]), 1.0, "cauchy")
    array([1.        , 0.5       , 0.00990099])
    >>> robust_weights(np.array([1.0, 16.0]), 1.0, "huber")
    array([1. , 0.5])
    """
    if loss in (None, "none"):
        return np.ones_like(t2)
    c2 = ROBUST_C[loss] ** 2 * max(sigma2, 1e-300)
    w: FloatArray
    if loss == "cauchy":
        w = 1.0 / (1.0 + t2 / c2)
        return w
    if loss == "huber":
        w = np.minimum(1.0, np.sqrt(c2 / np.maximum(t2, 1e-300)))
        return w
    raise ValueError(f"unknown robust loss {loss!r} (choose from {', '.join(ROBUST_LOSSES)})")


def weighted_sigma2(t2: FloatArray, w: FloatArray, k: int, n_params: int) -> float:
    """sigma^2 = sum w t^2 / (k sum w - p): the IRLS residual variance per reading-equivalent.

    >>> weighted_sigma2(np.array([3.0, 3.0, 300.0]), np.array([1.0, 1.0, 0.0]), 3, 0)
    1.0
    """
    return float(w @ t2) / max(k * float(w.sum()) - n_params, 1.0)


def noise_components(Jq: FloatArray, y: FloatArray, groups: npt.ArrayLike, n_params: int = 0,
                     weights: Optional[FloatArray] = None,
                     iterations: int = 30) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(sigma_g (G,), standard error of sigma_g^2 (G,), covariance of the sigma_g^2 (G, G)): the
    reading noise of each group of joints from the residuals y (m, k) alone, by maximum
    likelihood (Fisher scoring).

    With the noise of group g on its joints (``groups`` (G, N), a row's true entries), a
    pose's residual is ``y_i ~ N(0, Sigma_i)``, ``Sigma_i = sum_g sigma_g^2 S_ig``,
    ``S_ig = J_q,g J_q,g^T``.  Score and information of the variances:

        u_g = 1/2 sum_i (y_i^T Sigma_i^-1 S_ig Sigma_i^-1 y_i - tr(Sigma_i^-1 S_ig)),
        I_gh = 1/2 sum_i tr(Sigma_i^-1 S_ig Sigma_i^-1 S_ih),

    iterated ``s2 <- max(s2 + I^-1 u, 0)`` from a common sigma; then scaled by
    ``mk / (mk - p)`` for the ``p`` fitted parameters.  ``sqrt(diag I^-1)`` is the standard
    error (``I^-1`` the covariance): where the groups' S look alike over the poses it is large
    (and the groups' estimates anticorrelated), and the readings cannot tell the groups' noise
    apart.  ``weights``: robust pose weights (an outlier is not noise).

    Noise of 1e-3 on the last three joints and none on the others comes back as such:

    >>> rng = np.random.default_rng(0)
    >>> Jq = rng.normal(size=(3000, 3, 9))
    >>> e = np.zeros((3000, 9)); e[:, 6:] = rng.normal(0.0, 1e-3, (3000, 3))
    >>> y = -(Jq @ e[..., None])[..., 0]
    >>> groups = np.array([[True] * 6 + [False] * 3, [False] * 6 + [True] * 3])
    >>> sigma, se, _ = noise_components(Jq, y, groups)
    >>> np.round(sigma, 5).tolist(), bool(np.all(se < 1e-7))
    ([0.0, 0.001], True)
    """
    m, k = y.shape
    w = np.ones(m) if weights is None else np.asarray(weights, dtype=float)
    Sg = np.stack([Jq[:, :, g] @ Jq[:, :, g].transpose(0, 2, 1) for g in np.asarray(groups, dtype=bool)])  # (G, m, k, k)
    G = Sg.shape[0]
    s2 = np.full(G, float(w @ whitened_norms(whitening(Jq), y)) / max(k * float(w.sum()), 1.0))
    info = np.eye(G)
    for _ in range(iterations):
        Sigma = np.einsum("g,gmij->mij", np.maximum(s2, 1e-12 * s2.max(initial=0.0) + 1e-300), Sg)
        Si = np.linalg.inv(Sigma)
        A = Si[None] @ Sg                                                    # Sigma^-1 S_g
        z = (Si @ y[..., None])[..., 0]                                      # Sigma^-1 y
        u = 0.5 * (np.einsum("m,mi,gmij,mj->g", w, z, Sg, z) - np.einsum("m,gmii->g", w, A))
        info = 0.5 * np.einsum("m,gmij,hmji->gh", w, A, A)
        step = np.linalg.lstsq(info, u, rcond=None)[0]
        new = np.maximum(s2 + step, 0.0)
        done = np.all(np.abs(new - s2) <= 1e-6 * max(float(s2.max()), 1e-300))
        s2 = new
        if done:
            break
    dof = (m * k) / max(m * k - n_params, 1)
    cov: FloatArray = np.linalg.pinv(info) * dof ** 2
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    sigma: FloatArray = np.sqrt(s2 * dof)
    return sigma, se, cov


#: joint kinds a per-joint noise may name (besides joint names)
NOISE_KINDS = ("active", "passive", "revolute", "prismatic")


def joint_noise(spec: Any, joint_names: Sequence[str], active: npt.ArrayLike,
                revolute: npt.ArrayLike) -> tuple[Optional[float], Optional[FloatArray]]:
    """(sigma, joint_scale (N,) or None) of a noise statement: None (estimate it), a number
    (every joint), or per joint or kind -- ``'active=1e-5,passive=1e-4'``,
    ``'leg1_q3=2e-4,1e-4'`` (a bare number: the joints nothing else names) or a dict of the
    same.  Joint names win over kinds (active, passive, revolute, prismatic), kinds over the
    bare number.  sigma is the largest joint's noise, ``joint_scale`` each joint's relative to it.
    UserError (naming ``--noise``) for unknown names, non-positive numbers or a joint left without noise.

    >>> names, act, rev = ["a1", "a2", "p1"], [True, True, False], [True, True, True]
    >>> joint_noise("1e-4", names, act, rev)
    (0.0001, None)
    >>> s, scale = joint_noise("active=1e-5,passive=1e-4,a2=5e-5", names, act, rev)
    >>> s, scale.tolist()
    (0.0001, [0.1, 0.5, 1.0])
    >>> joint_noise("active=1e-5", names, act, rev)
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: --noise active=1e-5: no noise for p1; add passive=SIGMA (or a bare SIGMA for the rest)
    """
    from modular_pkm.support.errors import UserError

    if spec is None:
        return None, None
    text = spec if isinstance(spec, str) else ",".join(f"{k}={v}" for k, v in spec.items()) \
        if isinstance(spec, dict) else None
    if text is None or "=" not in text:
        try:
            value = float(spec if text is None else text)
        except (TypeError, ValueError):
            raise UserError(f"--noise {spec}: a reading noise in rad (m for prismatic joints), or NAME=SIGMA,... "
                            f"with joint names or kinds ({', '.join(NOISE_KINDS)})") from None
        if not (math.isfinite(value) and value > 0):
            raise UserError(f"--noise {spec}: must be a positive reading noise in rad (m for prismatic joints)")
        return value, None
    act, rev = np.asarray(active, dtype=bool), np.asarray(revolute, dtype=bool)
    masks = {"active": act, "passive": ~act, "revolute": rev, "prismatic": ~rev}
    sigma = np.full(len(joint_names), np.nan)
    rest, kinds, joints = None, [], []
    for item in (t.strip() for t in text.split(",") if t.strip()):
        name, _, val = item.partition("=")
        try:
            v = float(val if _ else name)
        except ValueError:
            v = float("nan")
        if not (math.isfinite(v) and v > 0):
            raise UserError(f"--noise {text}: {item!r}: the noise must be a positive number (rad, m)")
        name = name.strip()
        if not _:
            rest = v
        elif name in masks:
            kinds.append((masks[name], v))
        elif name in joint_names:
            joints.append((list(joint_names).index(name), v))
        else:
            raise UserError(f"--noise {text}: unknown joint or kind {name!r}; use a joint name "
                            f"({', '.join(joint_names[:3])}, ...) or {', '.join(NOISE_KINDS)}")
    if rest is not None:
        sigma[:] = rest
    for mask, v in kinds:
        sigma[mask] = v
    for j, v in joints:
        sigma[j] = v
    missing = [n for n, s in zip(joint_names, sigma) if not np.isfinite(s)]
    if missing:
        hint = "passive" if np.all(~act[np.isnan(sigma)]) else "active" if np.all(act[np.isnan(sigma)]) else "NAME"
        raise UserError(f"--noise {text}: no noise for {', '.join(missing)}; add {hint}=SIGMA "
                        "(or a bare SIGMA for the rest)")
    ref = float(sigma.max())
    return ref, sigma / ref
