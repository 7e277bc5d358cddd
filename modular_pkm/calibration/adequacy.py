"""Does the model explain the readings?  Score tests of the whitened residual for reading errors
the noise model does not have.

After the fit, a pose's residual whitened by the noise its readings induce,
``r_i = W_i y_i / sigma`` (:mod:`.noise`), is white noise if the kinematic model
and the noise model are right.  An unmodelled reading error of joint j with a
shape f, ``q_read = q_true + theta f(q)``, adds ``theta W_i J_q[i, :, j] f(q_i)``
to it (``J_q = dd/dq``, first order).  Part of that the geometry absorbs (its
columns ``W_i A_i``, eq. 27); the rest, ``c_perp``, is the evidence.  The score
(Lagrange-multiplier) test of theta = 0 is

    T = r^T C (C^T C)^-1 C^T r,    C = the columns c_perp of the shape's g regressors,

chi-square with g degrees of freedom when the model is right.  Shapes tested for
every joint (:func:`joint_shapes`): a *trend* and a *curvature* in the joint's own
reading (a gain error, a deflection growing with the angle), a *cross-leg* trend with
the mean reading of the other legs' joints (a load shared between legs, cross-talk),
and *periodic* components scanned over the frequencies the readings' range resolves
(an encoder's or a gear's cyclic error).  Whatever of a shape the geometry absorbs
is no evidence against the model (nor does it harm a prediction in the region the
readings cover).  The p-values are Bonferroni-corrected over all tests, so a correct
model fails with probability :data:`ADEQUACY_P` whatever the robot; a finding must also explain
:data:`MIN_SHARE` of the residual (an effect the size of the noise or larger).  The noise
level used is the fit's (given or estimated); an unmodelled effect that inflates
an estimated sigma only makes the test conservative.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Sequence

import numpy as np

from modular_pkm.calibration import noise as nz
from modular_pkm.calibration.identification import Gauge, column_scale, constraint_basis, gauge_constraints
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.calibration.uncertainty import prediction_rows
from modular_pkm.model import poe
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.blas import single_threaded_blas

#: family-wise false-alarm probability of the adequacy check for a correct model (as the noise check's)
ADEQUACY_P = 1e-6
#: and a shape must explain at least this share of the residual's squared norm: at 1e-3 rad the
#: second-order residual of directions the prior holds (weakly seen, not at the truth) shows as a
#: faint trend (a quarter of the residual at most, benchmarks/intervals.py), which is no reading error
MIN_SHARE = 0.3


#: the largest cyclic frequency tested, in cycles per joint turn (rad: per 2 pi; m: per 2 pi m)
MAX_CYCLES = 400.0


def joint_shapes(q: FloatArray, others: FloatArray) -> list[tuple[str, str, FloatArray]]:
    """The shapes tested for one joint with readings q (m,) (``others``: the mean reading of
    the other legs' joints), each as (name, what it looks like, regressors (m, g)): a *trend*
    and a *curvature* in its own reading, a *cross-leg* trend, and *periodic* components
    ``sin, cos(h q)`` at frequencies h spaced by half the resolution the readings' range R
    gives (pi / R, from one cycle over the range, 2 pi / R, up to :data:`MAX_CYCLES`); slower
    cycles look like a trend and a curvature over the range and are tested as those.

    Readings over 0.5 rad: trend, curvature, cross-leg, then cycles from 12.6 per turn in steps of 6.3:

    >>> shapes = joint_shapes(np.linspace(0.0, 0.5, 20), np.zeros(20))
    >>> [name for name, _, _ in shapes[:5]], len(shapes), shapes[3][2].shape
    (['trend', 'curvature', 'cross-leg', 'periodic-12.6', 'periodic-18.8'], 65, (20, 2))
    """
    c = q - q.mean()
    span = float(np.ptp(q)) if q.size else 0.0
    out = [("trend", "an error growing with its reading (gain-like, or a deflection)", c[:, None]),
           ("curvature", "an error growing with the square of its reading (a deflection, a bent scale)",
            (c ** 2 - np.mean(c ** 2))[:, None]),
           ("cross-leg", "an error following the other legs' readings (a shared load, cross-talk)",
            (others - others.mean())[:, None])]
    if span > 0:
        step = math.pi / span
        for h in np.arange(2 * step, MAX_CYCLES + 1e-9, step):
            out.append((f"periodic-{h:.3g}", f"a cyclic error, {h:.3g} cycles per turn (per 2 pi of its reading)",
                        np.stack([np.sin(h * q), np.cos(h * q)], axis=1)))
    return out


@dataclass(frozen=True)
class Finding:
    """One joint whose readings carry structure the model does not explain: the ``shape``
    (:func:`joint_shapes`), its chi-square ``statistic`` with ``dof``, the Bonferroni-corrected
    ``p_value`` and the size of the effect in the readings' units (``amplitude``: the least-
    squares theta of the shape's regressors, rad or m per unit of the regressor)."""

    joint: str
    shape: str
    description: str
    statistic: float
    dof: int
    p_value: float
    amplitude: float

    def to_dict(self) -> dict[str, Any]:
        return {"joint": self.joint, "shape": self.shape, "description": self.description,
                "chi2": self.statistic, "dof": self.dof, "p_value": self.p_value, "amplitude": self.amplitude}


def _chi2_sf(x: float, dof: int) -> float:
    """Survival function of chi-square for 1 or 2 degrees of freedom (closed forms).

    >>> round(_chi2_sf(3.841458820694124, 1), 6), round(_chi2_sf(5.991464547107979, 2), 6)
    (0.05, 0.05)
    """
    if dof == 2:
        return math.exp(-0.5 * x)
    if dof == 1:
        return math.erfc(math.sqrt(max(x, 0.0) / 2.0))
    raise ValueError(f"chi-square survival for {dof} dof is not needed here")


@single_threaded_blas()
def residual_structure(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
                       sigma: float, joint_names: Sequence[str], weights: Optional[FloatArray] = None,
                       joint_scale: Optional[FloatArray] = None,
                       p_limit: float = ADEQUACY_P, estimated: bool = False) -> tuple[list[Finding], int]:
    """(findings with corrected p-value below ``p_limit``, most significant first; the number of
    tests made) for the fitted model (chains, distances a) on the readings Qs (per leg (m, n_i)),
    the geometry's columns taken in the null space of the fit's ``gauge`` (the gauge-free scale
    direction is the residual itself when the model does not fit: it must not absorb it).
    ``weights``: the fit's robust pose weights (an outlier is not structure); ``joint_scale``: the
    joints' relative noise (:func:`.noise.whitening`). ``estimated``: sigma was estimated from
    this residual, so an unmodelled effect inflated it; each test then uses the noise left once
    its shape is taken out, ``T' = T (d - g) / (R - T)`` (R the residual's squared norm in sigma
    units, d its degrees of freedom: the F test, near chi-square g for d ~ 100), not the
    inflated sigma.

    The robot that made the readings explains them; with a cyclic error of 1 mrad on leg 1's
    first joint, 60 cycles per turn, the cycle is found (its size within 20 %):

    >>> sim = mp.simulate(paper_robot, 50, seed=4, noise=1e-4, errors="none")
    >>> names = list(paper_robot.joint_names)
    >>> Qs = [sim.readings[:, sl] for sl in paper_robot.joint_slices]
    >>> from modular_pkm.calibration.identification import Gauge
    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> a, chains = anchor_distances(paper_robot), paper_robot.kin.chains
    >>> gauge = Gauge("perimeter", perimeter_m=float(a.sum()))
    >>> residual_structure(chains, a, Qs, gauge, 1e-4, names)[0]
    []
    >>> R = sim.readings.copy(); R[:, 0] += 1e-3 * np.sin(60 * R[:, 0])
    >>> found, n = residual_structure(chains, a, [R[:, sl] for sl in paper_robot.joint_slices], gauge, 1e-4, names)
    >>> found[0].joint, found[0].shape[:9], abs(found[0].amplitude / 1e-3 - 1) < 0.2
    ('leg1_q1', 'periodic-', True)
    """
    m, k = Qs[0].shape[0], len(chains)
    Q = np.concatenate(Qs, axis=1)                        # (m, N) in the robot's joint order
    A, Jq = prediction_rows(chains, Qs)
    d = _distances(chains, Qs)
    y = np.asarray(a, dtype=float)[None] - d
    W = nz.whitening(Jq, joint_scale)
    sw = np.ones(m) if weights is None else np.sqrt(np.clip(np.asarray(weights, dtype=float), 0.0, 1.0))
    Ws = sw[:, None, None] * W
    r = (Ws @ y[..., None])[..., 0].reshape(-1) / max(sigma, 1e-300)
    layout = ParameterLayout(tuple(c.n for c in chains))
    cs = column_scale(layout, float(np.mean(a)))
    N = constraint_basis(gauge_constraints(gauge, np.asarray(a, dtype=float), layout)[0] * cs)[1]
    B = (Ws @ A).reshape(m * k, -1) * cs @ N
    U, s, _ = np.linalg.svd(B, full_matrices=False)
    U = U[:, s > 1e-9 * s[0]] if s.size and s[0] > 0 else U[:, :0]
    r = r - U @ (U.T @ r)                                 # (already so at the optimum; round-off)
    R, d_free = float(r @ r), max(r.size - U.shape[1], 1)
    Jw = Jq if joint_scale is None else Jq * np.asarray(joint_scale, dtype=float)
    leg_of = np.concatenate([[i] * q.shape[1] for i, q in enumerate(Qs)])
    tests: list[tuple[float, int, float, int, str, str]] = []    # (chi2, dof, amplitude, joint, shape, text)
    for j in range(Q.shape[1]):
        col = (Ws @ Jw[:, :, j:j + 1])[..., 0]            # (m, k): the whitened effect of a unit error on joint j
        others = Q[:, leg_of != leg_of[j]].mean(axis=1)
        shapes = joint_shapes(Q[:, j], others)
        F = np.concatenate([f for _, _, f in shapes], axis=1)            # (m, G): every shape's regressors
        C0 = (col[:, :, None] * F[:, None, :]).reshape(m * k, -1)
        C = C0 - U @ (U.T @ C0)                           # what the geometry cannot absorb
        G, cr = C.T @ C, C.T @ r
        floor = 1e-12 * np.einsum("ij,ij->j", C0, C0)     # a column absorbed to round-off is no evidence
        start = 0
        for name, text, f in shapes:
            g = slice(start, start + f.shape[1])
            start += f.shape[1]
            ev, V = np.linalg.eigh(G[g, g])
            keep = ev > max(float(floor[g].max()), 1e-300)
            if not keep.any():
                continue                                  # the geometry absorbs this shape entirely
            z = V[:, keep].T @ cr[g]                      # T = cr^T G^-1 cr on the columns that remain
            theta = V[:, keep] @ (z / ev[keep]) * sigma
            tests.append((float(np.sum(z * z / ev[keep])), int(keep.sum()), float(np.linalg.norm(theta)), j,
                          name, text))
    n_tests = len(tests)
    findings = []
    for chi2, dof, amp, j, name, text in tests:
        share = chi2 / max(R, 1e-300)           # the part of the residual the shape explains
        if estimated:
            chi2 = chi2 * max(d_free - dof, 1) / max(R - chi2, 1e-12 * R, 1e-300)
        p = min(1.0, _chi2_sf(chi2, dof) * n_tests)
        if p < p_limit and share >= MIN_SHARE:
            findings.append(Finding(str(joint_names[j]), name, text, chi2, dof, p, amp))
    findings.sort(key=lambda fd: (fd.p_value, -fd.statistic))
    return _one_per_joint(findings), n_tests


def _one_per_joint(findings: Sequence[Finding]) -> list[Finding]:
    """The most significant finding of each joint (already sorted), in that order."""
    seen: set[str] = set()
    out = []
    for fd in findings:
        if fd.joint not in seen:
            seen.add(fd.joint)
            out.append(fd)
    return out


def _distances(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray]) -> FloatArray:
    from modular_pkm.calibration.error_model import leg_end_distances

    d: FloatArray = leg_end_distances(chains, Qs)
    return d
