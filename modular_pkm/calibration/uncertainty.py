"""How well the readings determine the calibrated model: covariance, standard deviations,
correlations and the predicted accuracy of the leg ends and the anchor distances.

The covariance of the corrections x is ``sigma^2 (B^T B)^+`` with B the whitened,
robustly weighted, gauge-fixed identification matrix at the final model, the
pseudo-inverse taken in the identifiable subspace (directions distance errors
cannot see have no variance there: they are fixed by convention, not by data).
The MAP fit also gives the posterior ``(B^T B / sigma^2 + L^T L)^-1``, in which
those directions keep the prior's variance.  A leg end's predicted accuracy is
``J_i Sigma_i J_i^T`` (eq. 19) at each pose; a distance's is ``a_r Sigma a_r^T``
for its row ``a_r = [J -I]`` (eq. 27), which is gauge-free.
"""
from __future__ import annotations

import functools

import numpy as np

from modular_pkm.calibration import batch
from modular_pkm.calibration.error_model import ParameterLayout, identification_matrix, leg_end_jacobian_wrt_parameters

CORRELATION_LIMIT = 0.9
MAX_CORRELATION_PAIRS = 50


def standard_deviations(cov: np.ndarray) -> np.ndarray:
    return np.sqrt(np.clip(np.diag(cov), 0.0, None))


def strong_correlations(cov: np.ndarray, labels: list[str], limit: float = CORRELATION_LIMIT,
                        max_pairs: int = MAX_CORRELATION_PAIRS) -> list[dict]:
    """Pairs of parameters with |correlation| > limit (strongest first, at most max_pairs)."""
    std = standard_deviations(cov)
    live = std > 1e-12 * max(float(std.max()), 1e-300)
    iu = _upper_triangle(len(std))
    # correlations of the pairs above the diagonal, 0 where a parameter has no variance
    s = np.where(live, std, 1.0)
    r = np.where(live[iu[0]] & live[iu[1]], cov[iu] / s[iu[0]] / s[iu[1]], 0.0)
    order = np.argsort(-np.abs(r))
    out = []
    for idx in order[:max_pairs]:
        if abs(r[idx]) <= limit:
            break
        out.append({"a": labels[iu[0][idx]], "b": labels[iu[1][idx]], "correlation": float(r[idx])})
    return out


@functools.lru_cache(maxsize=8)
def _upper_triangle(n: int) -> tuple:
    """``np.triu_indices(n, 1)`` (kept: a robot's reports share it)."""
    return np.triu_indices(n, 1)


def leg_end_accuracy(chains, Qs, cov: np.ndarray, jacobians=None) -> list[float]:
    """Per leg: RMS over the poses of the leg end's predicted position std (m), sqrt(tr J S J^T).
    ``jacobians``: the legs' J (eq. 19) if already computed."""
    layout = ParameterLayout(tuple(c.n for c in chains))
    Js = jacobians or [leg_end_jacobian_wrt_parameters(c, Q)[1] for c, Q in zip(chains, Qs)]
    out = []
    for i, J in enumerate(Js):
        sl = layout.leg_slice(i)
        Jf = J.reshape(-1, J.shape[-1])                 # one (3m, c) @ (c, c) product, not m small ones
        var = np.sum(((Jf @ cov[sl, sl]) * Jf).reshape(J.shape[0], -1), axis=1)
        out.append(float(np.sqrt(np.mean(np.clip(var, 0.0, None)))))
    return out


def distance_accuracy(chains, a, Qs, cov: np.ndarray, rows=None) -> list[float]:
    """Per anchor pair: RMS over the poses of the predicted std of the leg-end distance error (m).
    ``rows``: the identification rows A (m, k, n) of eq. (27) if already computed."""
    if rows is None:
        _, A, _ = identification_matrix(chains, Qs, a)
        rows = A.reshape(-1, len(chains), A.shape[1])
    flat = rows.reshape(-1, rows.shape[-1])             # one (mk, n) @ (n, n) product
    var = np.sum((flat @ cov) * flat, axis=-1).reshape(rows.shape[:2])
    return np.sqrt(np.mean(np.clip(var, 0.0, None), axis=0)).tolist()


def final_jacobians(chains, a, Qs):
    """(per leg J (m, 3, 6n+3) of eq. 19, the rows A (m, k, n) of eq. 27) at a model, for a fit
    that did not keep them (``fit.jacobians``)."""
    from modular_pkm.calibration.fit import linearise, per_leg_jacobians_wrt_parameters

    arrays, motion = batch.leg_arrays(chains, a), batch.joint_motion(chains, Qs)
    return per_leg_jacobians_wrt_parameters(arrays, motion), linearise(arrays, motion)[1]


def uncertainty_report(fit, chains, Qs, labels: list[dict], pair_names: list[str]) -> dict:
    """The report's ``uncertainty`` section (SI units; std of every parameter in the layout order).

    std, correlations and accuracies from the estimator's covariance (MAP: the posterior;
    plain: the identifiable subspace), plus the identifiable-subspace std and leg-end accuracy.
    """
    names = [f"{lb['leg']}/{lb['dyad']}/{lb['component']}" if lb["leg"] else lb["component"] for lb in labels]
    cov, cov_d = fit.covariance, fit.covariance_data
    Js, rows = fit.jacobians or final_jacobians(chains, fit.a, Qs)
    return {
        "sigma": float(fit.sigma),
        "sigma_source": "given (--noise)" if fit.sigma_given else "estimated from the whitened residual",
        "unit": "rad (m for prismatic joints): noise of one joint reading",
        "covariance": "posterior (MAP, tolerance prior)" if fit.estimator == "map" else "identifiable subspace",
        "parameter_names": names,
        "parameter_std": standard_deviations(cov).tolist(),
        "parameter_std_identifiable": standard_deviations(cov_d).tolist(),
        "correlations_above_0.9": strong_correlations(cov, names),
        "leg_end_position_std_m": leg_end_accuracy(chains, Qs, cov, Js),
        "leg_end_position_std_identifiable_m": leg_end_accuracy(chains, Qs, cov_d, Js),
        "distance_std_m": dict(zip(pair_names, distance_accuracy(chains, fit.a, Qs, cov, rows))),
        "note": ("parameter_std: from the estimator's covariance (MAP: the posterior, in which directions the "
                 "distances cannot see keep the prior's tolerance); *_identifiable: sigma^2 (B^T B)^+ in the "
                 "identifiable subspace (gauge fixed, those directions have no variance). "
                 "leg_end_position_std_m: RMS over the fit poses of the predicted leg-end position std; "
                 "distance_std_m: of the leg-end distance errors (gauge-free)."),
    }


def data_covariance(chains, a, Qs, gauge, sigma: float, rtol: float) -> np.ndarray:
    """``sigma^2 (B^T B)^+`` (SI units) at a model, B whitened by the reading noise (:mod:`.noise`)
    and gauge-fixed, for a fit that did not compute it (the plain method)."""
    from modular_pkm.calibration import noise as nz
    from modular_pkm.calibration.error_model import distance_jacobian_wrt_parameters
    from modular_pkm.calibration.identification import column_scale, constraint_basis, gauge_constraints

    layout = ParameterLayout(tuple(c.n for c in chains))
    d, Jd, Jq = distance_jacobian_wrt_parameters(chains, Qs, joints=True)
    m, k = d.shape
    A = np.concatenate([Jd, np.broadcast_to(-np.eye(k), (m, k, k))], axis=2)
    cs = column_scale(layout, float(np.mean(a)))
    C, _ = gauge_constraints(gauge, a, layout)
    N = constraint_basis(C * cs)[1]
    B = ((nz.whitening(Jq) @ A) / sigma).reshape(m * k, layout.n) * cs @ N
    _, s, Vt = np.linalg.svd(B, full_matrices=False)
    r = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    V = N @ Vt[:r].T
    return ((V / s[:r] ** 2) @ V.T) * np.outer(cs, cs)
