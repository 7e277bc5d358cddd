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
every joint (:func:`joint_shapes`): a *gain* and a *curvature* in the joint's own
reading (an encoder gain, a deflection growing with the angle), a *cross-leg* trend with
the mean reading of the other legs' joints (a load shared between legs, cross-talk),
and *periodic* components scanned over the frequencies the readings' range resolves
(an encoder's or a gear's cyclic error); for the active joints together, errors
growing with the platform's height (a load: one coefficient per joint); and per leg, a gain
on each of its encoders (one coefficient per joint).  A gain counted
from the joint's zero, ``q_read = (1 + g) q``, is the centred trend plus a zero error
``g mean(q)`` the geometry absorbs exactly, so the gain test is the trend's.

Whatever of a shape the geometry absorbs is no evidence against the model (nor does
it harm a prediction in the region the readings cover); :func:`unabsorbed` says how
much of a given reading error is left.  Over the small box ``simulate`` samples a
1 % gain is absorbed but for 0.05-7 % of its effect (the most on prrs's prismatic
actuators) and is found on no shipped robot with 60 poses at 1e-4 rad, with predictions
there at most 1.4x worse; over wider regions it is found (``benchmarks/intervals.py
--parts gain``, docs: concepts/identifiability).

The p-values are Bonferroni-corrected over all tests, so a correct model fails with
probability :data:`ADEQUACY_P` whatever the robot; a finding must also explain a share
:data:`SHARE_FLOOR` of the residual beyond the noise's.  The regressors are built on the
readings moved onto the model (:func:`adjusted_readings`), whose noise the residual does not
share.  The noise level used is the fit's (given or estimated); with it estimated, each test
uses the noise left once its shape is removed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Optional, Sequence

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
#: the share of the residual's squared norm beyond the noise's a finding must explain (an effect
#: of about a third of the noise per reading): with many poses a smaller one is significant, but
#: too small to fail a calibration for
SHARE_FLOOR = 0.1


#: the largest cyclic frequency tested, in cycles per joint turn (rad: per 2 pi; m: per 2 pi m)
MAX_CYCLES = 400.0


def joint_shapes(q: FloatArray, others: FloatArray) -> list[tuple[str, str, FloatArray]]:
    """The shapes tested for one joint with readings q (m,) (``others``: the mean reading of
    the other legs' joints), each as (name, what it looks like, regressors (m, g)): a *trend*
    (a *gain*) and a *curvature* in its own reading, a *cross-leg* trend, and *periodic* components
    ``sin, cos(h q)`` at frequencies h spaced by half the resolution the readings' range R
    gives (pi / R, from one cycle over the range, 2 pi / R, up to :data:`MAX_CYCLES`); slower
    cycles look like a trend and a curvature over the range and are tested as those.

    Readings over 0.5 rad: gain, curvature, cross-leg, then cycles from 12.6 per turn in steps of 6.3:

    >>> shapes = joint_shapes(np.linspace(0.0, 0.5, 20), np.zeros(20))
    >>> [name for name, _, _ in shapes[:5]], len(shapes), shapes[3][2].shape
    (['gain', 'curvature', 'cross-leg', 'periodic-12.6', 'periodic-18.8'], 65, (20, 2))
    """
    c = q - q.mean()
    span = float(np.ptp(q)) if q.size else 0.0
    out = [("gain", "an error growing with its reading (an encoder gain: the reading times 1 + g from the "
                    "joint's zero, its offset part a zero error the geometry absorbs; or a deflection)", c[:, None]),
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
    share: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"joint": self.joint, "shape": self.shape, "description": self.description,
                "chi2": self.statistic, "dof": self.dof, "p_value": self.p_value, "amplitude": self.amplitude,
                "share": self.share}


def _chi2_sf(x: float, dof: int) -> float:
    """Survival function of chi-square for ``dof`` >= 1 degrees of freedom (closed forms: the
    Poisson sum for even dof, erfc and its series for odd).

    >>> [round(_chi2_sf(x, g), 6) for x, g in ((3.841458820694124, 1), (5.991464547107979, 2),
    ...                                        (11.070497693516351, 5), (12.591587243743977, 6))]
    [0.05, 0.05, 0.05, 0.05]
    """
    if dof < 1:
        raise ValueError(f"chi-square survival needs dof >= 1, got {dof}")
    x = max(float(x), 0.0)
    h = 0.5 * x
    if dof % 2 == 0:
        term = total = math.exp(-h)
        for i in range(1, dof // 2):
            term *= h / i
            total += term
        return min(total, 1.0)
    total = math.erfc(math.sqrt(h))
    term = math.sqrt(2.0 * x / math.pi) * math.exp(-h)    # 2 sqrt(x) phi(sqrt x): the dof-3 increment
    for i in range(1, (dof + 1) // 2):
        total += term
        term *= x / (2 * i + 1)
    return min(total, 1.0)


def chi2_critical(p: float, dof: int = 1) -> float:
    """The chi-square value with ``dof`` degrees of freedom exceeded with probability ``p``
    (bisection on :func:`_chi2_sf`, to 1e-9 relative).

    >>> round(chi2_critical(0.05), 4), round(chi2_critical(0.05, 2), 4)
    (3.8415, 5.9915)
    """
    lo, hi = 0.0, max(10.0, 4.0 * dof)
    while _chi2_sf(hi, dof) > p:
        hi *= 2.0
    while hi - lo > 1e-9 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _chi2_sf(mid, dof) > p else (lo, mid)
    return 0.5 * (lo + hi)


def _group_columns(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray], cols: FloatArray,
                   active: Optional[Sequence[bool]],
                   joint_names: Sequence[str]) -> tuple[FloatArray, list[tuple[str, str, str, int]]]:
    """Columns (m k, G) and blocks of the tests of several joints at once, one coefficient per
    joint: the active joints (every joint, without ``active``) deflecting with the platform's
    height (a load: compliance under the platform's weight grows as it is lifted and tilted); and
    per leg, a gain on each of its encoders (its joints' gains can cancel in the leg-end distances,
    so that no single joint's test sees what is left, while its passive predictions are off).
    ``cols`` (m, k, N): each joint's whitened unit effect."""
    m, k, n_joints = cols.shape
    Q = np.concatenate(Qs, axis=1)
    height = np.mean([poe.chain_points(ch, q)[:, 2] for ch, q in zip(chains, Qs)], axis=0)
    height = height - height.mean()
    act = np.ones(n_joints, dtype=bool) if active is None else np.asarray(active, dtype=bool)
    blocks, out = [], []
    idx = np.flatnonzero(act)
    if idx.size >= 2:
        blocks.append(cols[:, :, idx] * height[:, None, None])
        out.append(("the active joints", "height", "errors growing with the platform's height (a load, compliance)",
                    idx.size))
    start = 0
    for q in Qs:
        leg = np.arange(start, start + q.shape[1])
        start += q.shape[1]
        if leg.size < 2:
            continue
        blocks.append(cols[:, :, leg] * (Q[:, leg] - Q[:, leg].mean(axis=0))[:, None, :])
        out.append((", ".join(str(joint_names[j]) for j in leg), "leg-gain",
                    "a gain on each of the leg's encoders (one per joint: their effects partly cancel "
                    "in the leg-end distances)", leg.size))
    if not blocks:
        return np.zeros((m * k, 0)), []
    return np.concatenate(blocks, axis=2).reshape(m * k, -1), out


class Structure(NamedTuple):
    """What :func:`residual_structure` found: the ``findings`` (most significant first), the
    number of ``tests`` made, and per joint the encoder gain below which the check cannot tell
    it from geometry in these poses at this noise (``gain_limits``, 0.01 = 1 %; ``inf`` where
    the geometry absorbs a gain entirely).  At the limit a gain is found about half the time
    where first order holds (an active joint's gain of a few %); below it, rarely.  ``needed``:
    the chi-square beyond its dof a one-regressor finding needs (threshold and share), which a
    gain at its limit gives.  ``cyclic_limits``: per joint, the amplitude (rad or m) below which
    a cyclic error passes as noise, the median over the frequencies tested (at a random phase).
    ``dof``: the residual's degrees of freedom out of the geometry's span."""

    findings: list[Finding]
    tests: int
    gain_limits: dict[str, float]
    needed: float
    dof: int
    cyclic_limits: dict[str, float]


@single_threaded_blas()
def residual_structure(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
                       sigma: float, joint_names: Sequence[str], weights: Optional[FloatArray] = None,
                       joint_scale: Optional[FloatArray] = None,
                       p_limit: float = ADEQUACY_P, estimated: bool = False,
                       active: Optional[Sequence[bool]] = None, at_expectation: bool = False) -> Structure:
    """The findings with corrected p-value below ``p_limit`` (:class:`Structure`) for the fitted
    model (chains, distances a) on the readings Qs (per leg (m, n_i)),
    the geometry's columns taken in the null space of the fit's ``gauge`` (the gauge-free scale
    direction is the residual itself when the model does not fit: it must not absorb it).
    ``weights``: the fit's robust pose weights (an outlier is not structure); ``joint_scale``: the
    joints' relative noise (:func:`.noise.whitening`). ``estimated``: sigma was estimated from
    this residual, so an unmodelled effect inflated it; each test then uses the noise left once
    its shape is taken out, ``T' = T (d - g) / (R - T)`` (R the residual's squared norm in sigma
    units, d its degrees of freedom: the F test, near chi-square g for d ~ 100), not the
    inflated sigma.

    A gain g of joint j adds ``g c_perp`` to the residual (c_perp: the part of its unit effect
    the geometry leaves), so its statistic is about ``1 + g^2 |c_perp|^2 / sigma^2``; the gain
    limit is the g at which that reaches both the test's threshold and the share a finding
    must explain (a cycle's the same with its two regressors' mean ``|c_perp|^2``).
    ``at_expectation``: the limits for the residual's expected squared norm (its degrees of
    freedom), not this one's: what readings at these poses would give.

    The robot that made the readings explains them; with a cyclic error of 1 mrad on leg 1's
    first joint, 60 cycles per turn, the cycle is found (its size within 20 %):

    >>> sim = mp.simulate(paper_robot, 50, seed=4, noise=1e-4, errors="none")
    >>> names = list(paper_robot.joint_names)
    >>> Qs = [sim.readings[:, sl] for sl in paper_robot.joint_slices]
    >>> from modular_pkm.calibration.identification import Gauge
    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> a, chains = anchor_distances(paper_robot), paper_robot.kin.chains
    >>> gauge = Gauge("perimeter", perimeter_m=float(a.sum()))
    >>> residual_structure(chains, a, Qs, gauge, 1e-4, names).findings
    []
    >>> R = sim.readings.copy(); R[:, 0] += 1e-3 * np.sin(60 * R[:, 0])
    >>> found = residual_structure(chains, a, [R[:, sl] for sl in paper_robot.joint_slices], gauge, 1e-4,
    ...                            names).findings
    >>> found[0].joint, found[0].shape[:9], abs(found[0].amplitude / 1e-3 - 1) < 0.2
    ('leg1_q1', 'periodic-', True)
    """
    m, k = Qs[0].shape[0], len(chains)
    y_read, Jq = _residual_rows(chains, a, Qs)
    W = nz.whitening(Jq, joint_scale)
    y = (_root_weights(weights, m)[:, None, None] * W @ y_read[..., None])[..., 0]
    # the regressors, each joint's effect and the geometry's span at the readings moved onto the
    # model: built on the readings as read they share their noise with the residual (errors in
    # the variables), a score mean that grows with the number of poses
    Qs = _moved(Qs, y_read, Jq, W, joint_scale)
    Q = np.concatenate(Qs, axis=1)                        # (m, N) in the robot's joint order
    _, U, cols = _whitened(chains, a, Qs, gauge, weights, joint_scale)
    r = y.reshape(-1) / max(sigma, 1e-300)
    r = r - U @ (U.T @ r)
    R, d_free = float(r @ r), max(r.size - U.shape[1], 1)
    leg_of = np.concatenate([[i] * q.shape[1] for i, q in enumerate(Qs)])
    tests: list[tuple[float, int, float, str, str, str, float]] = []   # :func:`_score_tests`' rows
    for j in range(Q.shape[1]):
        col = cols[:, :, j]                               # (m, k): the whitened effect of a unit error on joint j
        others = Q[:, leg_of != leg_of[j]].mean(axis=1)
        shapes = joint_shapes(Q[:, j], others)
        F = np.concatenate([f for _, _, f in shapes], axis=1)            # (m, G): every shape's regressors
        C0 = (col[:, :, None] * F[:, None, :]).reshape(m * k, -1)
        tests += _score_tests(C0, [(str(joint_names[j]), name, text, f.shape[1]) for name, text, f in shapes],
                              U, r, sigma)
    tests += _score_tests(*_group_columns(chains, Qs, cols, active, joint_names), U, r, sigma)
    n_tests = len(tests)
    needs = {g: max(chi2_critical(p_limit / max(n_tests, 1), g) - g, SHARE_FLOOR * (d_free if at_expectation else R))
             for g in (1, 2)}
    gains = {joint: sigma * math.sqrt(needs[1] / e) for _, _, _, joint, name, _, e in tests if name == "gain"}
    cycles: dict[str, list[float]] = {}
    for _, dof, _, joint, name, _, e in tests:
        if name.startswith("periodic-"):
            cycles.setdefault(joint, []).append(sigma * math.sqrt(needs[2] / e))
    gain_limits = {str(n): gains.get(str(n), math.inf) for n in joint_names}
    cyclic_limits = {str(n): _median(cycles[str(n)]) if str(n) in cycles else math.inf for n in joint_names}
    findings = []
    for chi2, dof, amp, joint, name, text, _ in tests:
        share = (chi2 - dof) / max(R, 1e-300)   # the part of the residual the shape explains beyond the noise's
        if estimated:
            chi2 = chi2 * max(d_free - dof, 1) / max(R - chi2, 1e-12 * R, 1e-300)
        p = min(1.0, _chi2_sf(chi2, dof) * n_tests)
        if p < p_limit and share >= SHARE_FLOOR:
            findings.append(Finding(joint, name, text, chi2, dof, p, amp, share))
    findings.sort(key=lambda fd: (fd.p_value, -fd.statistic))
    return Structure(_one_per_joint(findings), n_tests, gain_limits, needs[1], d_free, cyclic_limits)


def expected_gain_limits(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
                         sigma: float, joint_names: Sequence[str],
                         joint_scale: Optional[FloatArray] = None) -> dict[str, float]:
    """The gain limits (:class:`Structure`) a calibration on readings at poses Qs would state
    at noise ``sigma``, before they are read: :func:`residual_structure`'s at the model, the
    residual's squared norm taken at its expectation under the model (its degrees of freedom).

    The paper robot's actuators at 50 poses of ``simulate``'s box, 1e-4 rad: a gain of a few %:

    >>> from modular_pkm.calibration.identification import Gauge
    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> Q = mp.simulate(paper_robot, 50, seed=1, errors="none").readings
    >>> a = anchor_distances(paper_robot)
    >>> lim = expected_gain_limits(paper_robot.kin.chains, a, [Q[:, sl] for sl in paper_robot.joint_slices],
    ...                            Gauge("perimeter", perimeter_m=float(a.sum())), 1e-4, paper_robot.joint_names)
    >>> 0.01 < lim["leg1_q1"] < 0.2
    True
    """
    return residual_structure(chains, a, Qs, gauge, sigma, joint_names, joint_scale=joint_scale,
                              at_expectation=True).gain_limits


def _median(values: Sequence[float]) -> float:
    """The median (numpy's imports numpy.ma, which the calibrate command does not load otherwise).

    >>> _median([3.0, 1.0, 2.0]), _median([4.0, 1.0, 2.0, 3.0])
    (2.0, 2.5)
    """
    v = sorted(values)
    return 0.5 * (v[len(v) // 2] + v[(len(v) - 1) // 2])


def _score_tests(C0: FloatArray, shapes: Sequence[tuple[str, str, str, int]], U: FloatArray, r: FloatArray,
                 sigma: float) -> list[tuple[float, int, float, str, str, str, float]]:
    """Score tests of the residual r (sigma units, already out of the geometry's span U) on the
    consecutive column blocks of C0 (whitened effects of unit shapes), one per (joint, shape,
    text, number of columns) of ``shapes``: (chi2 = r^T C (C^T C)^-1 C^T r with C = C0 out of
    span U, its dof, |theta| in the readings' units, joint, shape, text, the mean ``|c_perp|^2``
    of the block's unit regressors: what a unit effect in a random direction of the block adds
    to chi2, in sigma^2); a block the geometry absorbs to round-off is no test."""
    C = C0 - U @ (U.T @ C0)                               # what the geometry cannot absorb
    G, cr = C.T @ C, C.T @ r
    floor = 1e-12 * np.einsum("ij,ij->j", C0, C0)         # a column absorbed to round-off is no evidence
    out = []
    start = 0
    for joint, name, text, g_n in shapes:
        g = slice(start, start + g_n)
        start += g_n
        ev, V = np.linalg.eigh(G[g, g])
        keep = ev > max(float(floor[g].max()), 1e-300)
        if not keep.any():
            continue                                      # the geometry absorbs this shape entirely
        z = V[:, keep].T @ cr[g]                          # T = cr^T G^-1 cr on the columns that remain
        theta = V[:, keep] @ (z / ev[keep]) * sigma
        out.append((float(np.sum(z * z / ev[keep])), int(keep.sum()), float(np.linalg.norm(theta)), joint,
                    name, text, float(np.sum(ev[keep])) / g_n))
    return out


def adjusted_readings(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray],
                      joint_scale: Optional[FloatArray] = None) -> list[FloatArray]:
    """The readings Qs (per leg (m, n_i)) moved onto the model (chains, a), each pose by the
    change its noise makes most likely (one Gauss-Newton step, metric S = diag(joint_scale^2)):

        q_hat = q + S J_q^T (J_q S J_q^T)^-1 (a - d(q)).

    Their noise is the part of the readings' noise that leaves the leg-end distances alone, so
    it is uncorrelated with the distance residual (``W J_q S (I - J_q^T W^T W J_q S) = 0``):
    regressors of q_hat carry no score mean under a correct model, those of q do, growing with
    the number of poses (on clean readings of prrs at 1e-3 rad with 240 poses, a passive joint's
    gain failed 4 of 10 calibrations; none on q_hat: ``benchmarks/intervals.py --parts clean
    --sigmas 1e-3 --fit-poses 240``).

    >>> R = mp.simulate(paper_robot, 5, seed=1, noise=1e-3, errors="none").readings
    >>> Qs = [R[:, sl] for sl in paper_robot.joint_slices]
    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> a = anchor_distances(paper_robot)
    >>> hat = adjusted_readings(paper_robot.kin.chains, a, Qs)
    >>> off = lambda Q: float(np.abs(a[None] - _distances(paper_robot.kin.chains, Q)).max())
    >>> off(Qs) > 1e-4, off(hat) < 1e-6
    (True, True)
    """
    y, Jq = _residual_rows(chains, a, Qs)
    return _moved(Qs, y, Jq, nz.whitening(Jq, joint_scale), joint_scale)


def _residual_rows(chains: Sequence[poe.Chain], a: FloatArray,
                   Qs: Sequence[FloatArray]) -> tuple[FloatArray, FloatArray]:
    """(the distance residual ``a - d(q)`` (m, k), ``J_q`` (m, k, N)) at the readings Qs."""
    _, Jq = prediction_rows(chains, Qs)
    return np.asarray(a, dtype=float)[None] - _distances(chains, Qs), Jq


def _moved(Qs: Sequence[FloatArray], y: FloatArray, Jq: FloatArray, W: FloatArray,
           joint_scale: Optional[FloatArray]) -> list[FloatArray]:
    """:func:`adjusted_readings` from the residual y, J_q and the whitening W (``W^T W = (J_q S J_q^T)^-1``)."""
    S = np.ones(Jq.shape[2]) if joint_scale is None else np.asarray(joint_scale, dtype=float) ** 2
    Q = np.concatenate(Qs, axis=1) + S[None, :] * np.einsum("mkj,mlk,mlp,mp->mj", Jq, W, W, y)
    return np.split(Q, np.cumsum([q.shape[1] for q in Qs])[:-1], axis=1)


def _root_weights(weights: Optional[FloatArray], m: int) -> FloatArray:
    """The square roots of the robust pose weights, clipped to [0, 1] (ones without)."""
    return np.ones(m) if weights is None else np.sqrt(np.clip(np.asarray(weights, dtype=float), 0.0, 1.0))


def _whitened(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
              weights: Optional[FloatArray] = None,
              joint_scale: Optional[FloatArray] = None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(the whitened distance residual (m, k) in the readings' units, an orthonormal basis U
    (m k, r) of what the gauge-fixed geometry can absorb, each joint's whitened effect of a unit
    reading error (m, k, N)) at the model (chains, a) and readings Qs."""
    m, k = Qs[0].shape[0], len(chains)
    A, Jq = prediction_rows(chains, Qs)
    y = np.asarray(a, dtype=float)[None] - _distances(chains, Qs)
    Ws = _root_weights(weights, m)[:, None, None] * nz.whitening(Jq, joint_scale)
    layout = ParameterLayout(tuple(c.n for c in chains))
    cs = column_scale(layout, float(np.mean(a)))
    N = constraint_basis(gauge_constraints(gauge, np.asarray(a, dtype=float), layout)[0] * cs)[1]
    B = (Ws @ A).reshape(m * k, -1) * cs @ N
    U, s, _ = np.linalg.svd(B, full_matrices=False)
    U = U[:, s > 1e-9 * s[0]] if s.size and s[0] > 0 else U[:, :0]
    cols = np.einsum("mkl,mlj->mkj", Ws, Jq)             # a unit (1 rad or 1 m) error, whatever its noise
    return (Ws @ y[..., None])[..., 0], U, cols


def unabsorbed(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
               error: FloatArray, joint_scale: Optional[FloatArray] = None) -> tuple[float, float]:
    """How much of a reading error ``error`` (m, N: added to the readings, rad or m) the
    geometry cannot absorb: (the fraction of its whitened effect on the leg-end distances left
    out of the geometry's span, first order; that part's squared norm in units of the noise,
    i.e. the expected chi-square its score test gains at sigma = 1). Divide the latter by
    sigma^2 for a noise sigma: the effect is found when that is well above the test's
    threshold (:func:`residual_structure`) and a share of the residual.

    A reading offset is a joint-zero error, which the geometry absorbs exactly; a 1 % gain of
    leg 1's first joint (q counted from the joint's zero) is absorbed but for a few thousandths
    over the region ``simulate`` samples:

    >>> from modular_pkm.calibration.identification import Gauge
    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> Q = mp.simulate(paper_robot, 60, seed=1, errors="none").readings
    >>> Qs, a = [Q[:, sl] for sl in paper_robot.joint_slices], anchor_distances(paper_robot)
    >>> gauge = Gauge("perimeter", perimeter_m=float(a.sum()))
    >>> E = np.zeros_like(Q); E[:, 0] = 0.01
    >>> unabsorbed(paper_robot.kin.chains, a, Qs, gauge, E)[0] < 1e-6
    True
    >>> E[:, 0] = 0.01 * Q[:, 0]
    >>> left, chi2 = unabsorbed(paper_robot.kin.chains, a, Qs, gauge, E)
    >>> 1e-4 < left < 1e-2, chi2 / 1e-4 ** 2 < 10
    (True, True)
    """
    _, U, cols = _whitened(chains, a, Qs, gauge, None, joint_scale)
    e = np.einsum("mkj,mj->mk", cols, np.asarray(error, dtype=float)).reshape(-1)
    left = e - U @ (U.T @ e)
    norm = float(np.linalg.norm(e))
    return (float(np.linalg.norm(left)) / norm if norm > 0 else 0.0), float(left @ left)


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
