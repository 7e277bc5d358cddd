"""The iteration of Fig. 8 (eq. 28-30) to convergence, and the calibrated chains and anchors."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import pinocchio as pin

from .. import poe
from ..blas import single_threaded_blas
from ..errors import UserError
from .identification import (RANK_RTOL, Gauge, column_scale, constrained_tsvd, constraint_basis,
                             gauge_constraints, identifiability, qr_reduce)
from .model import (ParameterLayout, apply_correction, identification_matrix, leg_end_distances,
                    rms_distance_error, scale_direction)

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
    d_initial: Optional[np.ndarray] = None   # leg-end distances (m, k) at the nominal model
    d_final: Optional[np.ndarray] = None     # ... at the calibrated model

    @property
    def iterations(self) -> int:
        return len(self.rms_history) - 1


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
    cs = column_scale(layout, L)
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
        return float(np.linalg.norm(R @ sd) / (np.linalg.norm(sd) * np.linalg.svd(R, compute_uv=False)[0]))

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
    from ..kinematics import anchors_with_distances

    P0 = np.asarray(nominal_anchors, dtype=float)
    if P0.shape != (3, 3):
        raise UserError("calibration needs exactly three legs (three anchors)")
    return anchors_with_distances(P0, a)


def frame_corrections(nominal: Sequence[poe.Chain], calibrated: Sequence[poe.Chain]) -> list[dict]:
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
