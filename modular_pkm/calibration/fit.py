"""The fits: the iteration of Fig. 8 (eq. 28-30) to convergence, and the errors-in-variables MAP fit.

Both linearise the distance rows of eq. (27) at the current model (:mod:`.linearisation`),
take a gauge-constrained step (:mod:`.identification`) and damp it by halving; the calibrated
model goes back to a robot through :mod:`.corrections`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence

import numpy as np

from modular_pkm.calibration import batch
from modular_pkm.calibration import noise as nz
from modular_pkm.calibration.error_model import rms_distance_error
from modular_pkm.calibration.identification import (
    RANK_RTOL,
    Gauge,
    column_scale,
    constrained_tsvd,
    constraint_basis,
    gauge_constraints,
    identifiability,
    memo,
    qr_reduce,
    triangular_factor,
)
from modular_pkm.calibration.linearisation import (
    Linearisation,
    linearise,
    per_leg_jacobians_wrt_parameters,
    trial_distances,
)
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.calibration.pose_rows import pose_rows
from modular_pkm.calibration.prior import Prior
from modular_pkm.model import poe
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.blas import single_threaded_blas

DEFAULT_MAX_ITER = 30
STEP_TOL = 1e-10        # m: norm of a step (rotations weighted by the length scale)
RMS_RTOL = 1e-6         # relative change of the eq. (31) RMS between iterations
RMS_FLOOR = 1e-14       # m: below this the fit is at double-precision round-off
MAX_HALVINGS = 30


# ---------------------------------------------------------------------------
# the iteration (Fig. 8)
# ---------------------------------------------------------------------------


@dataclass
class FitResult:
    """The outcome of :func:`fit_chains` or :func:`fit_map`: the calibrated chains and anchor
    distances ``a``, the RMS of eq. (31) per iteration, why it stopped, the identifiability
    at the first and the final model, and (the MAP fit) the noise, weights and covariances."""

    chains: list[poe.Chain]
    a: FloatArray
    rms_history: list[float]
    step_norms: list[float]
    converged: bool
    reason: str
    initial: dict[str, Any]     # identifiability of the unconstrained A at the start
    final: dict[str, Any]       # ... at the final model
    gauged_singular_values: FloatArray
    gauged_rank: int
    resolution: FloatArray      # diag of the model resolution matrix (1 = identified alone)
    length_scale: float
    halvings: int
    d_initial: Optional[FloatArray] = None   # leg-end distances (m, k) at the nominal model
    d_final: Optional[FloatArray] = None     # ... at the calibrated model
    # the errors-in-variables MAP fit (:func:`fit_map`) also gives:
    estimator: str = "plain"       # 'plain' (eq. 28-30 as the paper) or 'map'
    sigma: float = float("nan")    # joint-reading noise (rad / m): given, or estimated from the residual
    sigma_given: bool = False
    pose_weights: Optional[FloatArray] = None   # robust IRLS weight of each pose (1: a good pose)
    pose_t: Optional[FloatArray] = None      # each pose's whitened residual norm, in sigma
    covariance: Optional[FloatArray] = None  # posterior covariance of x (n, n), SI units, gauge fixed
    covariance_data: Optional[FloatArray] = None  # ... from the readings alone: in the identifiable subspace
    #: the MAP estimate's frequentist covariance H^-1 (B^T B / sigma^2) H^-1 (the sandwich; the plain fit: covariance_data)
    covariance_sandwich: Optional[FloatArray] = None
    correction: Optional[FloatArray] = None  # the total correction x (first order sum of the steps)
    gauged_rank_initial: int = -1  # rank of the gauge-fixed problem at the nominal model
    cost_history: Optional[list[float]] = None
    mobility: Optional[tuple[FloatArray, FloatArray]] = None   # (nominal, final) per leg: median |dd/dq_leg|
    #: at the final model: (per leg J (m, 3, 6n+3) of eq. 19, the rows A (m, k, n) of eq. 27); None when
    #: the fit streamed its rows (:mod:`.pose_rows`): then :mod:`.uncertainty` makes them block by block
    jacobians: Optional[tuple[list[FloatArray], FloatArray]] = None
    #: (chains, anchor distances) of the model the final rows A are of (the last linearisation's)
    rows_model: Optional[tuple[list[poe.Chain], FloatArray]] = None

    @property
    def iterations(self) -> int:
        return len(self.rms_history) - 1



def damped_step(arrays: batch.LegArrays, x: FloatArray, layout: ParameterLayout,
                value: Callable[[batch.LegArrays, float], float],
                limit: float) -> tuple[bool, float, batch.LegArrays, float, int]:
    """Step halving (Fig. 8's damped step): try lam = 1, 1/2, 1/4, ... (at most MAX_HALVINGS
    times) until the corrected model's ``value(model, lam)`` is finite and <= ``limit``.

    Returns (accepted, lam, model, value, halvings), halvings being the rejected tries;
    when none is accepted, the last try's model and value (the caller stops there).

    A value that only accepts steps of at most a quarter: two halvings.

    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> arrays = batch.leg_arrays(paper_robot.kin.chains, anchor_distances(paper_robot))
    >>> ok, lam, trial, v, halvings = damped_step(arrays, np.zeros(66), ParameterLayout((3, 3, 3)),
    ...                                           lambda trial, lam: lam, 0.25)
    >>> ok, lam, halvings
    (True, 0.25, 2)
    """
    lam = 1.0
    for h in range(MAX_HALVINGS):
        trial = batch.corrected(arrays, lam * x, layout)
        v = value(trial, lam)
        if np.isfinite(v) and v <= limit:
            return True, lam, trial, v, h
        lam *= 0.5
    return False, lam, trial, v, MAX_HALVINGS


def fit_chains(chains: Sequence[poe.Chain], a_nominal: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
               max_iter: int = DEFAULT_MAX_ITER, rtol: float = RANK_RTOL,
               length_scale: Optional[float] = None) -> FitResult:
    """Iterative least squares of Fig. 8 / eq. (28)-(30), single-threaded BLAS; see :func:`_fit_chains`.

    The paper's plain method on exact readings of the Table I robot: the RMS of eq. (31)
    falls from millimetres to round-off in a few iterations.

    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> R = mp.simulate(paper_robot, 45, seed=2).readings
    >>> Qs, a0 = [R[:, sl] for sl in paper_robot.joint_slices], anchor_distances(paper_robot)
    >>> fit = fit_chains(paper_robot.kin.chains, a0, Qs, Gauge("perimeter", perimeter_m=float(a0.sum())))
    >>> fit.converged, fit.gauged_rank, bool(fit.rms_history[0] > 1e-4 > 1e-12 > fit.rms_history[-1])
    (True, 41, True)
    """
    with single_threaded_blas():
        return _fit_chains(chains, a_nominal, Qs, gauge, max_iter, rtol, length_scale)


def _fit_chains(chains: Sequence[poe.Chain], a_nominal: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
                max_iter: int = DEFAULT_MAX_ITER, rtol: float = RANK_RTOL,
                length_scale: Optional[float] = None) -> FitResult:
    """Iterative least squares of Fig. 8 / eq. (28)-(30) to convergence.

    Stops when a step is shorter than :data:`STEP_TOL`, or the RMS of eq. (31)
    changes by less than :data:`RMS_RTOL` (relative), or falls below
    :data:`RMS_FLOOR`; a step that raises the RMS is halved (up to
    :data:`MAX_HALVINGS` times).  ``length_scale`` (m) weighs rotations
    against translations in the SVD (default: the mean anchor distance).
    """
    layout = ParameterLayout(tuple(c.n for c in chains))
    chains0, arrays = chains, batch.leg_arrays(chains, a_nominal)
    L = float(length_scale or np.mean(arrays.a))
    cs = column_scale(layout, L)
    m = Qs[0].shape[0]
    motion = batch.joint_motion(chains, Qs)
    C0, _ = gauge_constraints(gauge, arrays.a, layout)
    basis = constraint_basis(C0 * cs)          # C is constant; only its right-hand side moves
    final_rows: list[FloatArray] = [np.zeros(0)]

    def reduced(arrays: batch.LegArrays) -> tuple[FloatArray, FloatArray, FloatArray]:
        y, A, d = linearise(arrays, motion)
        final_rows[0] = A
        R, qty = qr_reduce((A * cs).reshape(-1, layout.n), y.reshape(-1))
        return R, qty, d

    def scale_gain(R: FloatArray, arrays: batch.LegArrays, s_max: float) -> float:
        # |A s| / (|s| s_max) for the scale direction s (scaled units): ~ the relative RMS
        # residual when every joint is revolute, O(1) when a linear axis sees the scale
        return _scale_gain(R, arrays, layout, cs, s_max)

    R, qty, d = reduced(arrays)
    d_initial = d
    rms = rms_distance_error(d, arrays.a)
    initial = identifiability(R, m, rtol)
    initial["scale_gain"] = scale_gain(R, arrays, initial["singular_values"][0])
    hist, norms, halvings = [rms], [], 0
    converged, reason = False, f"no convergence in {max_iter} iteration{'' if max_iter == 1 else 's'}"
    for _ in range(max_iter):
        _, r = gauge_constraints(gauge, arrays.a, layout)
        step = constrained_tsvd(R, qty, None, r, rtol, basis)
        x = step.x * cs
        # accept ties at round-off: near the floor the RMS is noise
        accepted, lam, trial, trms, h = damped_step(
            arrays, x, layout, lambda t, _lam: rms_distance_error(trial_distances(t, motion), t.a),
            rms * (1.0 + 1e-9) + 1e-15)
        halvings += h
        snorm = float(np.linalg.norm(lam * step.x))
        if not accepted:
            converged = float(np.linalg.norm(step.x)) < 1e-6
            reason = ("stalled at a minimum: no damped step lowers the RMS" if converged
                      else "stalled: no damped step lowers the RMS")
            break
        arrays = trial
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
        R, qty, d = reduced(arrays)
        if converged:
            break

    final = identifiability(R, m, rtol)
    final["scale_gain"] = scale_gain(R, arrays, final["singular_values"][0])
    _, r = gauge_constraints(gauge, arrays.a, layout)
    step = constrained_tsvd(R, qty, None, r, rtol, basis)
    # resolution of each (scaled) parameter: its squared component in the identified subspace
    resolution = np.sum(step.directions ** 2, axis=1)
    return FitResult(chains=batch.chains_from_arrays(chains0, arrays), a=arrays.a, rms_history=hist, step_norms=norms,
                     converged=converged, reason=reason, initial=initial, final=final,
                     gauged_singular_values=step.singular_values, gauged_rank=step.rank,
                     resolution=resolution, length_scale=L, halvings=halvings, d_initial=d_initial, d_final=d,
                     jacobians=(per_leg_jacobians_wrt_parameters(arrays, motion), final_rows[0]))


# ---------------------------------------------------------------------------
# the errors-in-variables MAP fit (the default of calibrate)
# ---------------------------------------------------------------------------

#: stop when a step is this many posterior standard deviations (|R step|): the estimate is then
#: within ~0.1^2 std of the optimum (quadratic convergence), far inside its own uncertainty
MAP_STEP_TOL = 0.1
#: rad: readings this consistent are exact (no encoder is this good: 24 bits is 4e-7 rad), so the
#: prior's pull is below round-off and the fit finishes with the plain minimum-norm steps, which
#: converge quadratically where MAP steps with a vanishing sigma crawl along weakly visible
#: (scale-like) directions
POLISH_SIGMA = 1e-7
SIGMA_FLOOR = 1e-14     # rad: a whitened residual below this is round-off


def fit_map(chains: Sequence[poe.Chain], a_nominal: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
            prior: Optional[Prior] = None, noise: Optional[float] = None, robust: str = "cauchy",
            max_iter: int = DEFAULT_MAX_ITER, rtol: float = RANK_RTOL, length_scale: Optional[float] = None,
            start: Optional[Linearisation] = None, joint_scale: Optional[FloatArray] = None) -> FitResult:
    """The errors-in-variables MAP fit (:mod:`.noise`, :mod:`.prior`), single-threaded BLAS;
    see :func:`_fit_map`. ``start``: :func:`.linearisation.nominal_linearisation` of these
    chains and readings, if already computed; ``joint_scale`` (N,): each joint's noise
    relative to sigma (:func:`.noise.whitening`; default 1 for every joint).

    Readings with 1e-4 rad of noise: the noise level is estimated to about 10 %, and the
    catalogue prior keeps the corrections within the tolerances.

    >>> from modular_pkm.calibration.prior import tolerance_prior
    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> R = mp.simulate(paper_robot, 60, seed=3, noise=1e-4).readings
    >>> Qs, a0 = [R[:, sl] for sl in paper_robot.joint_slices], anchor_distances(paper_robot)
    >>> fit = fit_map(paper_robot.kin.chains, a0, Qs, Gauge("perimeter", perimeter_m=float(a0.sum())),
    ...               prior=tolerance_prior(paper_robot))
    >>> fit.converged, fit.estimator, round(fit.sigma, 5), fit.covariance.shape
    (True, 'map', 0.0001, (66, 66))
    """
    with single_threaded_blas():
        return _fit_map(chains, a_nominal, Qs, gauge, prior, noise, robust, max_iter, rtol, length_scale, start,
                        joint_scale)


def _fit_map(chains: Sequence[poe.Chain], a_nominal: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
             prior: Optional[Prior], noise: Optional[float], robust: str, max_iter: int, rtol: float,
             length_scale: Optional[float], start: Optional[Linearisation] = None,
             joint_scale: Optional[FloatArray] = None) -> FitResult:
    """Gauss-Newton on ``sum_i w_i |W_i y_i|^2 / sigma^2 + |L x|^2`` subject to the gauge.

    Per iteration: whiten each pose by the noise its readings induce (``W_i``,
    :func:`.noise.whitening`), robust weights ``w_i`` from the whitened norms,
    the normal equations of the data rows in the gauge's null space, then sigma and
    the step together (unless ``noise`` is given): sigma^2 = the step's predicted
    weighted residual / dof (a fixed point, started at the previous iteration's),
    so a model error still in the residual does not inflate sigma and let the
    prior hold the step back.  Damped by halving as :func:`fit_chains`.  Stops
    when a step is below :data:`MAP_STEP_TOL` standard deviations (a polish step:
    below :data:`STEP_TOL`, as :func:`fit_chains`), the rows that step came from
    giving the final figures, or when the residual is at round-off.  ``prior``
    None: weighted, robust least squares with minimum-norm steps in the
    identified subspace.
    """
    layout = ParameterLayout(tuple(c.n for c in chains))
    m, k = Qs[0].shape[0], len(chains)
    if start is None:
        arrays, motion = batch.leg_arrays(chains, a_nominal), batch.joint_motion(chains, Qs)
        done = None
    else:
        arrays, motion = start.arrays, start.motion
        done = (start.y, start.A, start.d, start.Jq)
    chains0 = chains
    L = float(length_scale or np.mean(arrays.a))
    cs = column_scale(layout, L)
    C0, _ = gauge_constraints(gauge, arrays.a, layout)
    basis = constraint_basis(C0 * cs)
    Cp, N = basis
    L0 = prior.sqrt_info if prior is not None else np.zeros((0, layout.n))    # no prior: no rows
    Lp = L0 * cs
    LpN = Lp @ N
    Hp = LpN.T @ LpN
    hp_range = _eigen_range(Hp) if prior is not None else (0.0, 0.0)
    xt = np.zeros(layout.n)

    def cost(t2: FloatArray, s2: float, w: FloatArray, x: FloatArray) -> float:
        # the objective for whitened residual norms t2 (:func:`.noise.whitened_norms`)
        Lx = L0 @ x
        return float(w @ t2) / s2 + float(Lx @ Lx)

    # the rows A (scaled units: rotation columns per length scale, as every use below wants them)
    # of the last linearisation, kept whole or streamed over pose blocks (:mod:`.pose_rows`)
    rows = pose_rows(arrays, motion, cs, done, joint_scale=joint_scale)
    y, W, d = rows.y, rows.W, rows.d
    t2 = nz.whitened_norms(W, y)
    # per leg: median |dd/dq_leg|_F, how much the distances move with its joints (trust check)
    d_initial, mobility_initial = d, nz.column_medians(rows.leg_motion)
    (R0,) = rows.factors([_unweighted])
    initial = identifiability(R0, m, rtol)
    initial["scale_gain"] = _scale_gain(R0, arrays, layout, cs, initial["singular_values"][0])
    s_init = np.linalg.svd(R0 @ N, compute_uv=False)
    rank_init = int(np.sum(s_init > rtol * s_init[0]))
    n_id = min(rank_init, m * k - 1)           # parameters the readings determine: the dof correction
    rms_hist, costs, norms, halvings = [rms_distance_error(d, arrays.a)], [], [], 0
    converged, reason = False, f"no convergence in {max_iter} iteration{'' if max_iter == 1 else 's'}"
    polish = False
    s2 = noise ** 2 if noise is not None else 1.0
    s2_fixed = None              # the last iteration's sigma^2 fixed point: the next one starts there
    w: FloatArray = np.ones(m)
    for _ in range(max_iter):
        s2w = noise ** 2 if noise is not None else nz.robust_sigma2(t2, k, n_id)
        w = nz.robust_weights(t2, s2w, robust)
        _, r = gauge_constraints(gauge, arrays.a, layout)
        xp = Cp @ r
        if prior is not None and not polish:
            # normal equations of the data in the gauge's null space around xp: the prior bounds their condition
            ne = rows.normal_equations(w, xp, N)
            Hd, gd = ne.Hd, ne.gd
            pr = -L0 @ xt - Lp @ xp
            dof = max(k * float(w.sum()) - n_id, 1.0)
            gp = LpN.T @ pr
            hd_max = float(np.trace(Hd))        # >= its largest eigenvalue (Hd is PSD)
            # the fixed point moves little between iterations (the residual's model error is gone
            # after the first): starting at the last one takes 1-3 solves instead of up to 7
            sig2 = s2w if s2_fixed is None else s2_fixed
            for _fp in range(1 if noise is not None else 10):
                H = Hd / sig2 + Hp
                bound = (hd_max / sig2 + hp_range[1]) / max(hp_range[0], 1e-300)    # >= cond H
                z = _map_step(H, gd / sig2 + gp, ne.rows, LpN, pr, sig2, bound)
                # the step's predicted residual |rhs - B xp - B N z|^2 (:class:`.pose_rows.Normal`)
                new2 = ne.residual2(z) / dof
                if noise is not None or abs(new2 - sig2) <= 1e-3 * sig2:
                    break
                sig2 = max(new2, 1e-300)
            s2 = s2_fixed = sig2
            xs: FloatArray = xp + N @ z
            mnorm = float(np.sqrt(max(z @ H @ z, 0.0)))
        else:
            s2 = s2w
            Rr, qty = rows.weighted_qr(w)
            xs = constrained_tsvd(Rr, qty, None, r, rtol, basis).x
            mnorm = float(np.linalg.norm(Rr @ xs)) / math.sqrt(max(s2, 1e-300))
        x = xs * cs
        c0 = cost(t2, s2, w, xt)
        costs.append(c0)
        trial_d: list[FloatArray] = [d]        # the last trial's distances (the accepted one's, on acceptance)

        def trial_cost(t: batch.LegArrays, lam_: float) -> float:
            trial_d[0] = trial_distances(t, motion)
            return cost(nz.whitened_norms(W, t.a[None] - trial_d[0]), s2, w, xt + lam_ * x)

        accepted, lam, trial, _, h = damped_step(arrays, x, layout, trial_cost, c0 * (1 + 1e-12) + 1e-300)
        halvings += h
        if not accepted:
            converged, reason = True, "at a minimum: no damped step lowers the cost"
            break
        arrays, xt = trial, xt + lam * x
        norms.append(float(np.linalg.norm(lam * xs)))
        # a polish step is the plain fit's, and ends as there: shorter than STEP_TOL
        short = polish and norms[-1] < STEP_TOL
        last = lam * mnorm < MAP_STEP_TOL or short
        if last:
            # converged (whichever check below names it): the step moved the model by less than
            # MAP_STEP_TOL standard deviations (or STEP_TOL), so the rows it came from serve the final
            # figures (the same to first order in the step); only the distances are new, the trial's
            d = trial_d[0]
            y = arrays.a[None] - d
        else:
            rows = pose_rows(arrays, motion, cs, joint_scale=joint_scale)
            y, W, d = rows.y, rows.W, rows.d
        rms_hist.append(rms_distance_error(d, arrays.a))
        t2 = nz.whitened_norms(W, y)
        s_act = math.sqrt(nz.weighted_sigma2(t2, w, k, n_id))
        polish = polish or s_act < POLISH_SIGMA
        if s_act < SIGMA_FLOOR:
            converged, reason = True, f"residual at round-off (sigma {s_act:.1e} < {SIGMA_FLOOR:g})"
            break
        if rms_hist[-1] < RMS_FLOOR:
            converged, reason = True, f"RMS {rms_hist[-1]:.2e} m < {RMS_FLOOR:g} m (round-off)"
            break
        if last:
            converged, reason = True, (f"step norm {norms[-1]:.2e} < {STEP_TOL:g} (plain polish steps)" if short else
                                       f"step {lam * mnorm:.1e} standard deviations < {MAP_STEP_TOL:g}")
            break

    # the final model: noise level, weights, identifiability and covariance
    if noise is None:
        s2w = nz.robust_sigma2(t2, k, n_id)
        w = nz.robust_weights(t2, s2w, robust)
        s2 = nz.weighted_sigma2(t2, w, k, n_id) if robust not in (None, "none") else \
            float(np.sum(t2)) / max(m * k - n_id, 1)
    else:
        s2 = noise ** 2
        w = nz.robust_weights(t2, s2, robust)
    wf = np.sqrt(w / max(s2, 1e-300))
    Rf, Rb = rows.factors([_unweighted, lambda sl, A: ((wf[sl, None, None] * W[sl]) @ A).reshape(-1, layout.n) @ N])
    final = identifiability(Rf, m, rtol)
    final["scale_gain"] = _scale_gain(Rf, arrays, layout, cs, final["singular_values"][0])
    U, sv, Vt = np.linalg.svd(Rb)
    rank = int(np.sum(sv > rtol * sv[0])) if sv.size and sv[0] > 0 else 0
    V = Vt[:rank].T
    cov_data = (N @ ((V / sv[:rank] ** 2) @ V.T) @ N.T) * np.outer(cs, cs)
    if prior is not None:
        Rpost = triangular_factor(np.vstack([Rb, LpN]))
        Ri = np.linalg.inv(Rpost)
        Hi = Ri @ Ri.T
        cov = (N @ Hi @ N.T) * np.outer(cs, cs)
        # over repeated readings of this robot the estimate scatters as H^-1 (data information) H^-1
        HiRb = Hi @ Rb.T
        cov_sandwich = (N @ (HiRb @ HiRb.T) @ N.T) * np.outer(cs, cs)
    else:
        cov = cov_sandwich = cov_data
    directions = N @ Vt[:rank].T
    # the gauged singular values of the unweighted problem, as fit_chains reports them
    s_g: FloatArray = np.linalg.svd(Rf @ N, compute_uv=False)
    return FitResult(chains=batch.chains_from_arrays(chains0, arrays), a=arrays.a, rms_history=rms_hist,
                     step_norms=norms, converged=converged,
                     reason=reason, initial=initial, final=final, gauged_singular_values=s_g,
                     gauged_rank=int(np.sum(s_g > rtol * s_g[0])), resolution=np.sum(directions ** 2, axis=1),
                     length_scale=L, halvings=halvings, d_initial=d_initial, d_final=d, estimator="map",
                     sigma=math.sqrt(s2), sigma_given=noise is not None, pose_weights=w,
                     pose_t=np.sqrt(t2 / max(s2, 1e-300)), covariance=cov, covariance_data=cov_data,
                     covariance_sandwich=cov_sandwich, correction=xt,
                     gauged_rank_initial=rank_init, cost_history=costs,
                     mobility=(mobility_initial, nz.column_medians(rows.leg_motion)),
                     jacobians=None if rows.A_si is None else (per_leg_jacobians_wrt_parameters(arrays, motion),
                                                               rows.A_si),
                     rows_model=(batch.chains_from_arrays(chains0, rows.arrays), rows.arrays.a))


def _unweighted(sl: slice, A: FloatArray) -> FloatArray:
    """The rows A (3b, n) themselves (a :data:`.pose_rows.RowMaker`)."""
    return A.reshape(-1, A.shape[2])


#: a condition number bound below which the normal equations are solved without a Cholesky test
#: (that succeeds up to ~1 / (n eps) ~ 1e13 for n ~ 66; four orders of margin)
SAFE_CONDITION = 1e9


def _map_step(H: FloatArray, g: FloatArray, data_rows: Callable[[], tuple[FloatArray, FloatArray]], LpN: FloatArray,
              pr: FloatArray, sig2: float, condition_bound: float = math.inf) -> FloatArray:
    """``argmin |D z - e|^2 / sig2 + |LpN z - pr|^2`` for ``(D, e) = data_rows()``: the normal
    equations ``H z = g`` when H is numerically positive definite (fast; so while sigma is not at
    round-off): surely when ``condition_bound`` (>= cond H) is below :data:`SAFE_CONDITION`, else
    when its Cholesky factorisation succeeds; otherwise a QR of the stacked rows."""
    try:
        if condition_bound > SAFE_CONDITION:
            np.linalg.cholesky(H)       # raises LinAlgError unless H is numerically positive definite
        z: FloatArray = np.linalg.solve(H, g)
    except np.linalg.LinAlgError:
        D, e = data_rows()
        sg = math.sqrt(sig2)
        Rz, qz = qr_reduce(np.vstack([D / sg, LpN]), np.concatenate([e / sg, pr]))
        z = np.linalg.solve(Rz, qz)
    return z


def _eigen_range(H: FloatArray) -> tuple[float, float]:
    """(smallest eigenvalue, trace) of a symmetric positive semi-definite H (the trace bounds the
    largest eigenvalue from above), kept per H: a robot's fits share their prior's."""
    return memo(_EIGEN_RANGES, H.tobytes(), lambda: (float(np.linalg.eigvalsh(H)[0]), float(np.trace(H))))


_EIGEN_RANGES: dict[bytes, tuple[float, float]] = {}


def _scale_gain(R: FloatArray, arrays: batch.LegArrays, layout: ParameterLayout, cs: FloatArray, s_max: float) -> float:
    """``|A s| / (|s| s_max)`` for the scale direction s (scaled units): ~ the relative RMS
    residual when every joint is revolute, O(1) when a linear axis sees the scale."""
    sd = batch.scale_direction(arrays, layout) / cs
    return float(np.linalg.norm(R @ sd) / (np.linalg.norm(sd) * s_max))
