"""Is a converged fit a calibration?  Checks that turn a degenerate fit into a failure.

Least squares on leg-end distance errors can reach a tiny residual by making
the leg ends insensitive to the joints (in the limit: leg ends that do not
move, which fit any readings, random ones included).  Such a fit "converges"
and is wrong.  Each check below compares the calibrated model with what a
real calibration of this robot can be:

* rank: the gauge-fixed identification matrix keeps the nominal model's rank
  on these readings (a collapse loses directions);
* mobility: the leg-end distances move with each leg's joints about as much
  as in the nominal model (median |dd/dq_leg| over the poses, at least half);
* noise: the residual, whitened by the noise the readings induce
  (:mod:`.noise`), is what the stated noise predicts (chi-square, both tails
  at p = 1e-6) or, with the noise estimated, a noise level an encoder can have;
* tolerances: no correction exceeds :data:`TOLERANCE_SIGMAS` of the modules'
  assembly tolerances (:mod:`.prior`);
* outliers: at most :data:`MAX_OUTLIER_FRACTION` of the poses disagree;
* model: the whitened residual has no structure the noise model lacks (a gain,
  curvature or cyclic error in a joint's readings, one following the other legs, the
  actuators deflecting with the platform's height: :mod:`.adequacy`), else the readings
  carry an error the model does not explain and the joints and shapes are named.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from modular_pkm.calibration import batch
from modular_pkm.calibration import noise as nz
from modular_pkm.calibration.adequacy import ADEQUACY_P, residual_structure
from modular_pkm.calibration.corrections import frame_corrections
from modular_pkm.calibration.error_model import distance_jacobian_wrt_parameters
from modular_pkm.calibration.fit import POLISH_SIGMA, FitResult
from modular_pkm.calibration.identification import Gauge
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.calibration.prior import Prior
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import anchor_distances  # noqa: F401  (the examples use it)
from modular_pkm.support.arrays import FloatArray

MOBILITY_RATIO = 0.5         # calibrated / nominal leg-end motion per joint motion
CHI2_P = 1e-6                # two-sided chi-square test of the stated noise
MAX_PLAUSIBLE_NOISE = 1e-2   # rad (or m): an estimated reading noise beyond this is no encoder
TOLERANCE_SIGMAS = 10.0      # a correction beyond this many tolerance std is no assembly error
MAX_OUTLIER_FRACTION = 0.25
#: with the noise estimated, the kinds' variances (active, passive) this many standard errors apart
#: are reported as noise on one kind (passive-only noise, :func:`kinds_differ`)
KIND_Z = 3.0
#: Poses the model check tests at most, evenly spaced over the readings: its regressors take
#: ~20 kB a pose, so a streamed fit of 50,000 poses would need a gigabyte for them, and a few
#: thousand poses already resolve an effect of the noise's order (the check's tests use 60).
ADEQUACY_MAX_POSES = 4096


@dataclass(frozen=True)
class TrustCheck:
    """One check of :mod:`.trust` on a finished fit: its ``name`` ('rank', 'mobility',
    'noise', 'tolerances', 'outliers'; 'anchors' when the distances form no triangle),
    whether it passed, a sentence saying what was found, and its figures (``sigma``, ...).

    >>> TrustCheck("noise", True, "estimated reading noise 1e-4 rad", {"sigma": 1e-4}).to_dict()
    {'check': 'noise', 'ok': True, 'text': 'estimated reading noise 1e-4 rad', 'sigma': 0.0001}
    """

    name: str
    ok: bool
    text: str
    figures: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The report's entry: ``{'check', 'ok', 'text', figures...}``."""
        return {"check": self.name, "ok": self.ok, "text": self.text, **self.figures}


def correction_vector(chains0: Sequence[poe.Chain], chains: Sequence[poe.Chain], a0: FloatArray, a: FloatArray,
                      layout: ParameterLayout, corrections: Optional[Sequence[Mapping[str, Any]]] = None) -> FloatArray:
    """The total correction x (eq. 27 layout) of the calibrated model: frame_corrections
    (or ``corrections``, already computed) as a vector.

    The nominal model against itself with a12 1 mm longer:

    >>> chains, a0 = paper_robot.kin.chains, anchor_distances(paper_robot)
    >>> x = correction_vector(chains, chains, a0, a0 + [1e-3, 0, 0], ParameterLayout((3, 3, 3)))
    >>> x.shape, np.flatnonzero(np.round(x, 12)).tolist(), round(float(x[63]), 12)
    ((66,), [63], 0.001)
    """
    x = np.zeros(layout.n)
    pos = 0
    for entry in corrections or frame_corrections(chains0, chains):
        vals = entry["dv_m"] + entry["dw_rad"] if "dv_m" in entry else entry["dp_m"]
        x[pos:pos + len(vals)] = vals
        pos += len(vals)
    x[layout.distance_slice] = np.asarray(a) - np.asarray(a0)
    return x


def leg_mobility(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray]) -> FloatArray:
    """Per leg: the median over poses of ``|dd/dq_leg|_F`` (m per rad): how much the leg-end
    distances move with that leg's joints (0 when its leg end stops moving).

    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (5, 3)) for i in range(3)]
    >>> np.round(leg_mobility(paper_robot.kin.chains, Qs), 3)
    array([0.43 , 0.537, 0.415])
    """
    _, _, Jq = distance_jacobian_wrt_parameters(chains, Qs, joints=True)
    return batch.leg_mobility(Jq, [c.n for c in chains])


def whitened_sigma(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray],
                   n_params: int, joint_scale: Optional[FloatArray] = None) -> tuple[float, FloatArray]:
    """(sigma, t^2 per pose) of a model's residual whitened by the reading noise (:mod:`.noise`).

    At the robot that made the readings the residual is the noise alone: 1e-4 rad comes
    back within 10 %:

    >>> sim = mp.simulate(paper_robot, 40, seed=5, noise=1e-4)
    >>> Qs = [sim.readings[:, sl] for sl in paper_robot.joint_slices]
    >>> sigma, t2 = whitened_sigma(sim.actual.kin.chains, anchor_distances(sim.actual), Qs, 0)
    >>> round(sigma, 4), t2.shape
    (0.0001, (40,))
    """
    d, _, Jq = distance_jacobian_wrt_parameters(chains, Qs, joints=True)
    t2 = nz.whitened_norms(nz.whitening(Jq, joint_scale), np.asarray(a)[None] - d)
    m, k = d.shape
    return float(np.sqrt(np.sum(t2) / max(m * k - n_params, 1))), t2


def checked_poses(m: int) -> Optional[np.ndarray]:
    """The poses of m the model check and the per-kind noise estimate test: None (all of them) up
    to :data:`ADEQUACY_MAX_POSES`, else that many evenly spaced (their memory stays bounded).

    >>> checked_poses(60), checked_poses(2 * ADEQUACY_MAX_POSES).size == ADEQUACY_MAX_POSES
    (None, True)
    """
    if m <= ADEQUACY_MAX_POSES:
        return None
    return np.unique(np.linspace(0, m - 1, ADEQUACY_MAX_POSES).round().astype(int))


def _picked(Qs: Sequence[FloatArray], weights: Optional[FloatArray],
            pick: Optional[Any]) -> tuple[list[FloatArray], Optional[FloatArray]]:
    """The readings (per leg) and robust pose weights of the poses ``pick`` (all of them: None)."""
    if pick is None:
        return list(Qs), weights
    return [np.asarray(q)[pick] for q in Qs], (None if weights is None else np.asarray(weights)[pick])


def kind_noise(fit: FitResult, Qs: Sequence[FloatArray], active: Any, n_params: int,
               pick: Optional[Any] = None) -> dict[str, Any]:
    """{'active': {'sigma', 'variance_se'}, 'passive': ..., 'difference_se': the standard error of
    the difference of their variances}: the reading noise of each kind of joint
    estimated from the fit's residual alone (:func:`.noise.noise_components`; its standard error
    says how well these poses tell the kinds apart: often poorly); ``pick``: only these poses.

    >>> sim = mp.simulate(paper_robot, 60, seed=1, noise=1e-4)
    >>> fit = mp.calibrate(paper_robot, sim.readings).fit
    >>> Qs = [sim.readings[:, sl] for sl in paper_robot.joint_slices]
    >>> sorted(kind_noise(fit, Qs, paper_robot.kin.active_mask, fit.gauged_rank))
    ['active', 'difference_se', 'passive']
    """
    act = np.asarray(active, dtype=bool)
    Qs, w = _picked(Qs, fit.pose_weights, pick)
    d, _, Jq = distance_jacobian_wrt_parameters(fit.chains, Qs, joints=True)
    sig, se, cov = nz.noise_components(Jq, np.asarray(fit.a)[None] - d, np.array([act, ~act]), n_params, w)
    out: dict[str, Any] = {kind: {"sigma": float(s_), "variance_se": float(e_)}
                           for kind, s_, e_ in zip(("active", "passive"), sig, se)}
    out["difference_se"] = float(np.sqrt(max(cov[0, 0] + cov[1, 1] - 2 * cov[0, 1], 0.0)))
    return out


def kinds_differ(kinds: Mapping[str, Any], z_limit: float = KIND_Z) -> str:
    """With the noise estimated as one sigma: a sentence when the per-kind estimate (:func:`kind_noise`)
    tells the kinds apart, the difference of their variances beyond ``z_limit`` of its standard
    error (``difference_se``, from the estimates' covariance), else ''.

    >>> kinds_differ({"active": {"sigma": 1e-5}, "passive": {"sigma": 1e-4}, "difference_se": 2e-9})[:42]
    'the reading noise is on the passive joints'
    >>> kinds_differ({"active": {"sigma": 0.0, "variance_se": 4e-10}, "passive": {"sigma": 1e-4},
    ...               "difference_se": 2e-9}).split("--noise ")[1]
    'active=2e-05,passive=0.0001)'
    >>> kinds_differ({"active": {"sigma": 1e-4}, "passive": {"sigma": 1.2e-4}, "difference_se": 5e-9})
    ''
    """
    a, p = kinds["active"], kinds["passive"]
    z = (p["sigma"] ** 2 - a["sigma"] ** 2) / max(kinds["difference_se"], 1e-300)
    if abs(z) < z_limit:
        return ""
    louder = "passive" if z > 0 else "active"
    return (f"the reading noise is on the {louder} joints (estimated per kind: active {a['sigma']:.2g}, passive "
            f"{p['sigma']:.2g} rad, {abs(z):.1f} standard errors apart): the common sigma weighs every joint "
            f"alike; state the noise per kind (--noise active={_stated(a):.2g},passive={_stated(p):.2g})")


def _stated(kind: Mapping[str, Any]) -> float:
    """A kind's estimated noise as a value ``--noise`` takes: not below the estimate's resolution
    (an estimate of 0 says the kind's noise is under it, and a stated noise must be positive)."""
    return max(float(kind["sigma"]), math.sqrt(max(float(kind.get("variance_se", 0.0)), 0.0)), 1e-12)


def joint_scale_max(joint_scale: Optional[FloatArray], active: Any, kind: str) -> float:
    """The largest relative noise of a kind's joints (1 without a per-joint noise).

    >>> joint_scale_max(np.array([0.5, 1.0, 0.2]), np.array([True, False, True]), "active")
    0.5
    """
    if joint_scale is None:
        return 1.0
    act = np.asarray(active, dtype=bool)
    return float(np.max(np.asarray(joint_scale)[act if kind == "active" else ~act], initial=0.0))


def model_check(fit: FitResult, Qs: Sequence[FloatArray], gauge: Gauge, sigma: float,
                joint_names: Sequence[str], joint_scale: Optional[FloatArray] = None,
                estimated: bool = False, active: Optional[Any] = None) -> TrustCheck:
    """The 'model' check: :func:`.adequacy.residual_structure` of the fit's whitened residual;
    it fails naming each joint with structure, its shape and size (``estimated``: sigma came
    from this residual; ``active`` (N,): the active joints, for the tests of them together).

    A cyclic error of 0.1 deg, 100 cycles per turn, on leg 1's second joint (1e-4 rad noise):

    >>> from modular_pkm.calibration.identification import Gauge
    >>> sim = mp.simulate(paper_robot, 60, seed=1, noise=1e-4)
    >>> R = sim.readings.copy(); R[:, 1] += np.deg2rad(0.1) * np.sin(100 * R[:, 1])
    >>> fit = mp.calibrate(paper_robot, R).fit
    >>> gauge = Gauge("perimeter", perimeter_m=float(anchor_distances(paper_robot).sum()))
    >>> check = model_check(fit, [R[:, sl] for sl in paper_robot.joint_slices], gauge, fit.sigma,
    ...                     paper_robot.joint_names)
    >>> top = check.figures["findings"][0]
    >>> check.ok, top["joint"], top["shape"][:9], abs(float(top["shape"][9:]) - 100) < 5
    (False, 'leg1_q2', 'periodic-', True)
    """
    m = Qs[0].shape[0]
    pick = checked_poses(m)
    Qs, weights = _picked(Qs, fit.pose_weights, pick)
    subset = "" if pick is None else f" on {pick.size} of {m} poses, evenly spaced"
    found = residual_structure(fit.chains, fit.a, Qs, gauge, sigma, joint_names, weights=weights,
                               joint_scale=joint_scale, estimated=estimated, active=active)
    findings, n_tests = found.findings, found.tests
    limits, cyclic = _json_limits(found.gain_limits), _json_limits(found.cyclic_limits)
    if not findings:
        return _check("model", True, f"no structure in the whitened residual beyond the noise{subset} ({n_tests} tests of "
                      f"gains, curvature, cyclic errors, cross-leg terms and a load, family-wise p {ADEQUACY_P:g}); "
                      f"{gain_limits_text(limits)}; {cyclic_limits_text(cyclic)}",
                      tests=n_tests, p_limit=ADEQUACY_P, findings=[], gain_limits=limits,
                      chi2_needed=found.needed, cyclic_limits=cyclic)
    what = "; ".join(f"{fd.joint}: {fd.description} (chi-square {fd.statistic:.3g} for {fd.dof} dof, "
                     f"p {fd.p_value:.1g}, size {fd.amplitude:.2g} rad or m)" for fd in findings[:4])
    more = f" and {len(findings) - 4} more joints" if len(findings) > 4 else ""
    return _check("model", False, f"the model does not explain these readings{subset}: {what}{more}; a reading error "
                  "calibration cannot absorb (gain, deflection, cyclic encoder error), or the wrong robot",
                  tests=n_tests, p_limit=ADEQUACY_P, findings=[fd.to_dict() for fd in findings], gain_limits=limits,
                  chi2_needed=found.needed, cyclic_limits=cyclic)


def _json_limits(limits: Mapping[str, float]) -> dict[str, Optional[float]]:
    """Limits for the report: JSON has no infinity, so a shape the geometry absorbs entirely has none (null)."""
    return {k: (v if math.isfinite(v) else None) for k, v in limits.items()}


def gain_limits_text(limits: Mapping[str, Optional[float]]) -> str:
    """What the check cannot see, for people: the range of the encoder gains it cannot tell
    from geometry in these poses (:class:`.adequacy.Structure`).

    >>> gain_limits_text({"leg1_q1": 0.057, "leg1_q2": 0.4, "leg2_q1": 0.061})
    'an encoder gain below 5.7 % (leg1_q1) to 40 % (leg1_q2), by joint, passes as geometry in these poses'
    >>> gain_limits_text({"leg1_q1": None})
    'an encoder gain of any size passes as geometry in these poses'
    """
    ends = _extremes(limits)
    if ends is None:
        return "an encoder gain of any size passes as geometry in these poses"
    (lo, a), (hi, b) = ends
    return f"an encoder gain below {_percent(a)} % ({lo}) to {_percent(b)} % ({hi}), by joint, passes as geometry in these poses"


def cyclic_limits_text(limits: Mapping[str, Optional[float]]) -> str:
    """The range of the cyclic errors the check cannot tell from noise (:class:`.adequacy.Structure`).

    >>> cyclic_limits_text({"leg1_q1": 3.1e-4, "leg1_q2": 1.2e-3, "leg1_q3": None})
    'a cyclic error below 0.31 mrad (leg1_q1) to 1.2 mrad (leg1_q2), by joint (mm for a prismatic one; ...), passes as noise'
    """
    ends = _extremes(limits)
    if ends is None:
        return "no cyclic error is tested (the readings do not move enough)"
    (lo, a), (hi, b) = ends
    return (f"a cyclic error below {a * 1e3:.2g} mrad ({lo}) to {b * 1e3:.2g} mrad ({hi}), by joint "
            "(mm for a prismatic one; the median over the frequencies tested), passes as noise")


def gain_limits_range(limits: Mapping[str, Optional[float]]) -> str:
    """The smallest and the largest gain limit, for a comparison in one line.

    >>> gain_limits_range({"leg1_q1": 0.053, "leg1_q2": 0.26, "leg1_q3": None}), gain_limits_range({})
    ('5.3-26 %', 'any size')
    """
    ends = _extremes(limits)
    return "any size" if ends is None else f"{_percent(ends[0][1])}-{_percent(ends[1][1])} %"


def _extremes(limits: Mapping[str, Optional[float]]) -> Optional[tuple[tuple[str, float], tuple[str, float]]]:
    """The joints with the smallest and the largest finite limit, with them (None if no limit is)."""
    seen = {k: float(v) for k, v in limits.items() if v is not None and math.isfinite(v)}
    if not seen:
        return None
    lo, hi = min(seen, key=seen.__getitem__), max(seen, key=seen.__getitem__)
    return (lo, seen[lo]), (hi, seen[hi])


def _percent(fraction: float) -> str:
    """A fraction in %, two significant digits (0.057 -> '5.7', 12.3 -> '1230'); exponent notation
    only for the round-off limits of noise-free readings, under 0.01 %."""
    x = 100.0 * fraction
    return f"{x:.2g}" if x < 100 else f"{x:.0f}"


def _check(name: str, ok: bool | np.bool_, text: str, **values: Any) -> TrustCheck:
    return TrustCheck(name, bool(ok), text, {k: _plain(v) for k, v in values.items()})


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def trust_checks(fit: FitResult, chains0: Sequence[poe.Chain], a0: FloatArray, Qs: Sequence[FloatArray],
                 prior: Optional[Prior] = None, noise: Optional[float] = None, rank_initial: Optional[int] = None,
                 leg_names: Optional[Sequence[str]] = None,
                 corrections: Optional[Sequence[Mapping[str, Any]]] = None, gauge: Optional[Gauge] = None,
                 joint_names: Optional[Sequence[str]] = None,
                 joint_scale: Optional[FloatArray] = None, active: Optional[Any] = None) -> list[TrustCheck]:
    """The checks of the module docstring on a finished fit (:class:`TrustCheck`).
    ``corrections``: :func:`.corrections.frame_corrections` of the fit, if already computed;
    ``gauge``: the fit's, for the model check (without it that check is not made), which
    names the joints by ``joint_names`` (default leg1_q1, ...); ``joint_scale``: each joint's
    noise relative to ``noise`` (a per-joint noise, :func:`.noise.joint_noise`); ``active`` (N,):
    the active joints, for the noise check's per-kind estimate when it fails.

    A calibration of noisy readings passes every check:

    >>> sim = mp.simulate(paper_robot, 50, seed=5, noise=1e-4)
    >>> result = mp.calibrate(paper_robot, sim.readings)
    >>> Qs = [sim.readings[:, sl] for sl in paper_robot.joint_slices]
    >>> checks = trust_checks(result.fit, paper_robot.kin.chains, anchor_distances(paper_robot), Qs)
    >>> [(c.name, c.ok) for c in checks]
    [('rank', True), ('mobility', True), ('noise', True), ('outliers', True)]
    """
    layout = ParameterLayout(tuple(c.n for c in chains0))
    m, k = Qs[0].shape[0], len(chains0)
    leg_names = leg_names or [f"leg{i + 1}" for i in range(k)]
    out: list[TrustCheck] = []
    r0 = fit.gauged_rank_initial if rank_initial is None else rank_initial
    out.append(_check("rank", fit.gauged_rank >= r0,
                      f"gauge-fixed rank {fit.gauged_rank} at the calibrated model, {r0} at the nominal one"
                      + ("" if fit.gauged_rank >= r0 else ": the fit collapsed onto a degenerate model"),
                      rank=fit.gauged_rank, rank_nominal=r0))
    mob0, mob1 = (fit.mobility if fit.mobility is not None
                  else (leg_mobility(chains0, Qs), leg_mobility(fit.chains, Qs)))
    ratio = mob1 / np.maximum(mob0, 1e-300)
    still = [f"{n} ({r:.2g})" for n, r in zip(leg_names, ratio) if r < MOBILITY_RATIO]
    out.append(_check("mobility", not still,
                      "leg ends move with the joints as in the nominal model" if not still else
                      "leg ends that stop moving with their joints (calibrated/nominal |dp/dq|): " + ", ".join(still),
                      ratio=ratio, limit=MOBILITY_RATIO))
    n_id = fit.gauged_rank
    if fit.estimator == "map" and fit.pose_t is not None:
        t = fit.pose_t
        sigma = fit.sigma
    else:
        sigma, t2 = whitened_sigma(fit.chains, fit.a, Qs, n_id, joint_scale)
        sigma = noise if noise is not None else sigma
        t = np.sqrt(t2) / max(sigma, 1e-300)
    good = (t <= nz.OUTLIER_SIGMAS) | (sigma < POLISH_SIGMA)    # exact readings: round-off is no outlier
    if noise is not None:
        chi2 = float(np.sum(t[good] ** 2))
        dof = max(int(k * good.sum()) - n_id, 1)
        import scipy.stats  # only with a stated noise: scipy.stats costs ~0.3 s to import
        lo, hi = float(scipy.stats.chi2.ppf(CHI2_P, dof)), float(scipy.stats.chi2.isf(CHI2_P, dof))
        kinds: dict[str, Any] = {}
        if chi2 < lo or chi2 > hi:
            kinds = kind_noise(fit, Qs, active, n_id) if active is not None else {}
        per_kind = {kd: v for kd, v in kinds.items() if kd in ("active", "passive")}
        by_kind = ", ".join(f"{kd} {v['sigma']:.2g} (resolution {math.sqrt(v['variance_se']):.1g})"
                            for kd, v in per_kind.items())
        if chi2 < lo and out[0].ok and out[1].ok:
            # rank and mobility hold: not a degenerate model, but readings quieter than stated somewhere
            text = (f"the residual is far below the stated noise {noise:g} (chi-square {chi2:.3g} < {lo:.3g} for "
                    f"{dof} dof): some joints are less noisy than stated (e.g. exact actuators and noisy passive "
                    "encoders)" + (f"; estimated per kind: {by_kind}" if by_kind else "")
                    + "; state the noise per joint or kind (--noise active=S1,passive=S2) or let it be estimated")
        elif chi2 < lo:
            text = (f"the residual is far below the stated noise {noise:g} (chi-square {chi2:.3g} < {lo:.3g} "
                    f"for {dof} dof): the fit explains noise, the model is degenerate")
        elif chi2 > hi:
            noisier = [kd for kd, v in per_kind.items()
                       if v["sigma"] ** 2 - (noise * (joint_scale_max(joint_scale, active, kd))) ** 2
                       > 2 * v["variance_se"]]
            text = (f"the residual is far above the stated noise {noise:g} (chi-square {chi2:.3g} > {hi:.3g} "
                    f"for {dof} dof): the readings do not fit this robot, or "
                    + (f"the {' and '.join(noisier)} joints are noisier than stated" if noisier else
                       "--noise is too small") + (f" (estimated per kind: {by_kind})" if by_kind else ""))
        else:
            text = f"residual consistent with the stated noise {noise:g} (chi-square {chi2:.3g}, {dof} dof)"
        out.append(_check("noise", lo <= chi2 <= hi, text, chi2=chi2, dof=dof, chi2_low=lo, chi2_high=hi,
                          **({"per_kind": kinds} if kinds else {})))
    else:
        ok = sigma <= MAX_PLAUSIBLE_NOISE
        split, kinds = "", {}
        act = None if active is None else np.asarray(active, dtype=bool)
        if ok and sigma > POLISH_SIGMA and act is not None and act.any() and not act.all() and joint_scale is None:
            kinds = kind_noise(fit, Qs, act, n_id, checked_poses(m))
            split = kinds_differ(kinds)
        out.append(_check("noise", ok, f"estimated reading noise {sigma:.3g} rad"
                          + ("" if ok else f" > {MAX_PLAUSIBLE_NOISE:g}: no encoder is this noisy; the readings "
                             "do not belong to this robot (other design, wrong columns, units?)")
                          + (f"; {split}" if split else ""),
                          sigma=sigma, limit=MAX_PLAUSIBLE_NOISE,
                          **({"per_kind": kinds, "kinds_differ": split} if split else {})))
    if prior is not None:
        x = correction_vector(chains0, fit.chains, a0, fit.a, layout, corrections)
        worst = float(np.max(np.abs(prior.whitened(x))))
        ok = worst <= TOLERANCE_SIGMAS
        out.append(_check("tolerances", ok, f"largest correction {worst:.2g} tolerance std"
                          + ("" if ok else f" > {TOLERANCE_SIGMAS:g}: not an assembly error"),
                          worst_sigmas=worst, limit=TOLERANCE_SIGMAS))
    if gauge is not None:
        names = joint_names or [f"{leg}_q{j + 1}" for leg, q in zip(leg_names, Qs) for j in range(q.shape[1])]
        out.append(model_check(fit, Qs, gauge, sigma, names, joint_scale, estimated=noise is None, active=active))
    frac = float(np.mean(~good))
    out.append(_check("outliers", frac <= MAX_OUTLIER_FRACTION,
                      f"{int((~good).sum())} of {m} poses beyond {nz.OUTLIER_SIGMAS:.2f} sigma"
                      + ("" if frac <= MAX_OUTLIER_FRACTION else ": most of the readings disagree with the model"),
                      fraction=frac, limit=MAX_OUTLIER_FRACTION))
    return out
