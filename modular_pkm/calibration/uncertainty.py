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

The MAP fit also gives the estimator's *sandwich* covariance
``H^-1 (B^T B / sigma^2) H^-1`` (``H`` the posterior information): how its estimate
scatters over repeated readings of this one robot.  The posterior answers "where
is this robot, given the catalogue's tolerances and these readings"; the
sandwich answers "how much would another set of readings move the estimate".
The posterior is the sandwich plus ``H^-1 H_p H^-1``, the expected square of the
prior's pull ``-H^-1 H_p x`` over robots built to the tolerances: the estimate's
mean squared error.  The sandwich alone scatters right but leaves that bias out,
so its intervals are short at large noise (the prior pulls harder); the
intervals (:data:`RECOMMENDED`) use the posterior, and both are reported.

Predictions at a pose (eq. 27 linearised): the passive joints solved from the
active ones move by ``dq_p = -J_p^-1 (J_q e + A dx)`` for reading noise e and
parameter error dx (``J_p`` the passive columns of ``J_q = dd/dq``), so the
error of a prediction against a passive reading has covariance
``J_p^-1 (sigma^2 J_q D^2 J_q^T + A Sigma A^T) J_p^-T`` (D: the joints' relative
noise); a leg-end distance's is ``sigma^2 J_q D^2 J_q^T + A Sigma A^T``.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence

import numpy as np

from modular_pkm.calibration import batch
from modular_pkm.calibration.error_model import identification_matrix, leg_end_jacobian_wrt_parameters
from modular_pkm.calibration.linearisation import linearise, per_leg_jacobians_wrt_parameters
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.model import poe

from modular_pkm.support.arrays import FloatArray, IntArray

if TYPE_CHECKING:
    from modular_pkm.calibration.fit import FitResult
    from modular_pkm.calibration.identification import Gauge

#: Fit poses up to which the report lists each pose's prediction std (``pose_*_std``); beyond,
#: the report gives their median and largest per column and the API result keeps every pose
#: (two (m, 3) lists of a million poses would cost the report a gigabyte as Python objects).
REPORT_POSE_STD_UP_TO = 8192

CORRELATION_LIMIT = 0.9
MAX_CORRELATION_PAIRS = 50
#: the covariance each estimator's intervals use: the MAP fit's sandwich, the plain fit's own
RECOMMENDED = {"map": "posterior", "plain": "identifiable subspace"}
#: two-sided 95 % normal quantile: the intervals' half-width in standard deviations
Z95 = 1.959963984540054


@dataclass(frozen=True, eq=False)
class Uncertainty:
    """How well the readings determine the calibrated model (:mod:`.uncertainty`).

    ``sigma``: the joint-reading noise (rad; m for prismatic joints), ``sigma_given``
    (the caller's) or estimated from the whitened residual; ``covariance``: which
    covariance the figures come from; per parameter (``parameter_names``, eq. 27
    layout) its ``parameter_std`` and ``parameter_std_identifiable``; the
    ``correlations`` beyond 0.9; per leg the ``leg_end_position_std`` (m, RMS over
    the poses) and per anchor pair the ``distance_std`` (m, gauge-free).
    """

    sigma: float
    sigma_given: bool
    covariance: str
    parameter_names: tuple[str, ...]
    parameter_std: FloatArray
    parameter_std_identifiable: FloatArray
    correlations: tuple[Mapping[str, Any], ...]
    leg_end_position_std: tuple[float, ...]
    leg_end_position_std_identifiable: tuple[float, ...]
    distance_std: Mapping[str, float]
    #: which covariance the intervals use (:data:`RECOMMENDED`); the parameters' std and the
    #: distances' RMS std from the sandwich covariance (the estimate's repeatability); per fit pose
    #: the std the calibrated model adds to its passive-joint predictions (m, p) and its leg-end
    #: distances (m, k), from the recommended covariance
    recommended: str = ""
    parameter_std_sandwich: FloatArray = field(default_factory=lambda: np.zeros(0))
    distance_std_sandwich: Mapping[str, float] = field(default_factory=dict)
    pose_passive_std: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    pose_distance_std: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    #: the recommended covariance itself (n, n), SI units: what :meth:`.result.CalibrationResult.predict` uses
    covariance_recommended: Optional[FloatArray] = field(default=None, repr=False)

    NOTE = ("parameter_std: from the estimator's covariance (MAP: the posterior, in which directions the "
            "distances cannot see keep the prior's tolerance); *_identifiable: sigma^2 (B^T B)^+ in the "
            "identifiable subspace (gauge fixed, those directions have no variance). "
            "leg_end_position_std_m: RMS over the fit poses of the predicted leg-end position std; "
            "distance_std_m: of the leg-end distance errors (gauge-free). "
            "recommended: the covariance the intervals use (95 % = 1.96 std). MAP: the posterior, which is the "
            "sandwich plus the prior's expected pull: the mean squared error of the estimate for a robot built to "
            "the catalogue's tolerances. *_sandwich: H^-1 (B^T B/sigma^2) H^-1, how the estimate scatters over "
            "repeated readings of this one robot (its repeatability; it leaves out the pull toward the nominal, "
            "so as an interval it is too short when the noise is large). pose_*_std: per fit pose, the std the "
            "calibrated model adds to a prediction (without the reading noise).")

    def to_dict(self) -> dict[str, Any]:
        """The report's ``uncertainty`` section (plain lists and numbers, with its notes)."""
        return {
            "sigma": self.sigma,
            "sigma_source": "given (--noise)" if self.sigma_given else "estimated from the whitened residual",
            "unit": "rad (m for prismatic joints): noise of one joint reading",
            "covariance": self.covariance,
            "parameter_names": list(self.parameter_names),
            "parameter_std": self.parameter_std.tolist(),
            "parameter_std_identifiable": self.parameter_std_identifiable.tolist(),
            "correlations_above_0.9": [dict(c) for c in self.correlations],
            "leg_end_position_std_m": list(self.leg_end_position_std),
            "leg_end_position_std_identifiable_m": list(self.leg_end_position_std_identifiable),
            "distance_std_m": dict(self.distance_std),
            "recommended": self.recommended,
            "parameter_std_sandwich": self.parameter_std_sandwich.tolist(),
            "distance_std_sandwich_m": dict(self.distance_std_sandwich),
            # what validate --report puts intervals on new readings with (layout order, SI units)
            "covariance_recommended": (None if self.covariance_recommended is None
                                       else self.covariance_recommended.tolist()),
            **_per_pose("pose_passive_std", self.pose_passive_std),
            **_per_pose("pose_distance_std_m", self.pose_distance_std),
            "note": self.NOTE,
        }


def _per_pose(key: str, std: FloatArray) -> dict[str, Any]:
    """``{key: every pose's row}``, or beyond :data:`REPORT_POSE_STD_UP_TO` poses
    ``{key: None, key_summary: median and largest per column}``.

    >>> _per_pose("s", np.ones((2, 3)))
    {'s': [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]}
    >>> _per_pose("s", np.ones((REPORT_POSE_STD_UP_TO + 1, 1)))["s_summary"]
    {'poses': 8193, 'median': [1.0], 'max': [1.0], 'note': 'per pose on the API result (result.uncertainty)'}
    """
    std = np.asarray(std, dtype=float)
    if std.shape[0] <= REPORT_POSE_STD_UP_TO:
        return {key: std.tolist()}
    return {key: None, f"{key}_summary": {"poses": int(std.shape[0]), "median": np.median(std, axis=0).tolist(),
                                           "max": std.max(axis=0).tolist(),
                                           "note": "per pose on the API result (result.uncertainty)"}}


def standard_deviations(cov: FloatArray) -> FloatArray:
    """The square roots of the diagonal of a covariance (negative round-off clipped to 0).

    >>> standard_deviations(np.diag([4.0, 9.0, -1e-30]))
    array([2., 3., 0.])
    """
    std: FloatArray = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return std


def strong_correlations(cov: FloatArray, labels: Sequence[str], limit: float = CORRELATION_LIMIT,
                        max_pairs: int = MAX_CORRELATION_PAIRS) -> list[dict[str, Any]]:
    """Pairs of parameters with |correlation| > limit (strongest first, at most max_pairs).

    >>> cov = np.array([[1.0, 0.95, 0.0], [0.95, 1.0, 0.5], [0.0, 0.5, 4.0]])
    >>> strong_correlations(cov, ["x", "y", "z"])                    # y, z: 0.5 / (1 * 2) = 0.25
    [{'a': 'x', 'b': 'y', 'correlation': 0.95}]
    """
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
def _upper_triangle(n: int) -> tuple[IntArray, IntArray]:
    """``np.triu_indices(n, 1)`` (kept: a robot's reports share it)."""
    return np.triu_indices(n, 1)


def leg_end_accuracy(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray], cov: FloatArray,
                     jacobians: Optional[Sequence[FloatArray]] = None) -> list[float]:
    """Per leg: RMS over the poses of the leg end's predicted position std (m), sqrt(tr J S J^T).
    ``jacobians``: the legs' J (eq. 19) if already computed.

    Only leg 2's leg-end point uncertain, by 1 mm per axis: its end's std is sqrt(3) mm
    at every pose (dp' turns with the leg, its length does not):

    >>> cov = np.zeros((66, 66)); cov[39:42, 39:42] = 1e-6 * np.eye(3)
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> np.round(leg_end_accuracy(paper_robot.kin.chains, Qs, cov), 9).tolist()
    [0.0, 0.001732051, 0.0]
    """
    layout = ParameterLayout(tuple(c.n for c in chains))
    Js = jacobians or [leg_end_jacobian_wrt_parameters(c, Q)[1] for c, Q in zip(chains, Qs)]
    out = []
    for i, J in enumerate(Js):
        sl = layout.leg_slice(i)
        Jf = J.reshape(-1, J.shape[-1])                 # one (3m, c) @ (c, c) product, not m small ones
        var = np.sum(((Jf @ cov[sl, sl]) * Jf).reshape(J.shape[0], -1), axis=1)
        out.append(float(np.sqrt(np.mean(np.clip(var, 0.0, None)))))
    return out


def distance_accuracy(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray], cov: FloatArray,
                      rows: Optional[FloatArray] = None) -> list[float]:
    """Per anchor pair: RMS over the poses of the predicted std of the leg-end distance error (m).
    ``rows``: the identification rows A (m, k, n) of eq. (27) if already computed.

    Only a12 uncertain (1 mm): its row is -1 there, the other pairs' 0:

    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> cov = np.zeros((66, 66)); cov[63, 63] = 1e-6
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> np.round(distance_accuracy(paper_robot.kin.chains, anchor_distances(paper_robot), Qs, cov), 9).tolist()
    [0.001, 0.0, 0.0]
    """
    if rows is None:
        _, A, _ = identification_matrix(chains, Qs, a)
        rows = A.reshape(-1, len(chains), A.shape[1])
    flat = rows.reshape(-1, rows.shape[-1])             # one (mk, n) @ (n, n) product
    var = np.sum((flat @ cov) * flat, axis=-1).reshape(rows.shape[:2])
    std: list[float] = np.sqrt(np.mean(np.clip(var, 0.0, None), axis=0)).tolist()
    return std


def final_jacobians(chains: Sequence[poe.Chain], a: FloatArray,
                    Qs: Sequence[FloatArray]) -> tuple[list[FloatArray], FloatArray]:
    """(per leg J (m, 3, 6n+3) of eq. 19, the rows A (m, k, n) of eq. 27) at a model, for a fit
    that did not keep them (``fit.jacobians``).

    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> Js, A = final_jacobians(paper_robot.kin.chains, anchor_distances(paper_robot), Qs)
    >>> [J.shape for J in Js], A.shape
    ([(4, 3, 21), (4, 3, 21), (4, 3, 21)], (4, 3, 66))
    """
    arrays, motion = batch.leg_arrays(chains, a), batch.joint_motion(chains, Qs)
    return per_leg_jacobians_wrt_parameters(arrays, motion), linearise(arrays, motion)[1]


def prediction_rows(chains: Sequence[poe.Chain], Qs: Sequence[FloatArray]) -> tuple[FloatArray, FloatArray]:
    """(A (m, k, n) of eq. 27, J_q = dd/dq (m, k, N) in the robot's joint order) at poses ``Qs``
    (per leg (m, n_i) joints): the rows every prediction std below is made of.

    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (4, 3)) for i in range(3)]
    >>> A, Jq = prediction_rows(paper_robot.kin.chains, Qs)
    >>> A.shape, Jq.shape
    ((4, 3, 66), (4, 3, 9))
    """
    from modular_pkm.calibration.error_model import distance_jacobian_wrt_parameters

    d, Jd, Jq = distance_jacobian_wrt_parameters(chains, Qs, joints=True)
    m, k = d.shape
    A = np.concatenate([Jd, np.broadcast_to(-np.eye(k), (m, k, k))], axis=2)
    return A, Jq


def _noise_block(Jq: FloatArray, sigma: float, joint_scale: Optional[FloatArray]) -> FloatArray:
    """``sigma^2 J_q D^2 J_q^T`` (m, k, k): what the reading noise puts into the distances."""
    Jw = Jq if joint_scale is None else Jq * np.asarray(joint_scale, dtype=float)
    out: FloatArray = sigma ** 2 * (Jw @ Jw.transpose(0, 2, 1))
    return out


def distance_prediction_std(A: FloatArray, Jq: FloatArray, cov: FloatArray, sigma: float,
                            joint_scale: Optional[FloatArray] = None) -> tuple[FloatArray, FloatArray]:
    """Per pose and anchor pair: (std of the calibrated model's leg-end distance error,
    sqrt(diag A Sigma A^T); std of the distance error of a reading,
    sqrt(diag(A Sigma A^T + sigma^2 J_q D^2 J_q^T))), both (m, k) in m.

    Only a12 uncertain (1 mm), no reading noise: 1 mm on the first pair, nothing on the others:

    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (2, 3)) for i in range(3)]
    >>> A, Jq = prediction_rows(paper_robot.kin.chains, Qs)
    >>> cov = np.zeros((66, 66)); cov[63, 63] = 1e-6
    >>> model, total = distance_prediction_std(A, Jq, cov, 0.0)
    >>> np.round(model, 9).tolist(), bool(np.allclose(model, total))
    ([[0.001, 0.0, 0.0], [0.001, 0.0, 0.0]], True)
    """
    var_model = np.einsum("mkn,nj,mkj->mk", A, cov, A)
    var_noise = np.einsum("mkk->mk", _noise_block(Jq, sigma, joint_scale))
    return np.sqrt(np.clip(var_model, 0.0, None)), np.sqrt(np.clip(var_model + var_noise, 0.0, None))


def passive_prediction_std(A: FloatArray, Jq: FloatArray, passive: Any, cov: FloatArray, sigma: float,
                           joint_scale: Optional[FloatArray] = None) -> tuple[FloatArray, FloatArray]:
    """Per pose and passive joint (m, p): (std of the passive joints the calibrated model predicts
    from exact active readings, from ``P Sigma P^T`` with ``P = J_p^-1 A``; std of the prediction
    from noisy active readings minus a noisy passive reading, from
    ``J_p^-1 (A Sigma A^T + sigma^2 J_q D^2 J_q^T) J_p^-T``). ``passive`` (N,): the passive joints.

    Checked against a Monte-Carlo of the linearised closure: reading noise only, 1e-3 rad on
    every joint; the passive error -J_p^-1 J_q e of 4000 draws has the predicted std to 5 %:

    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (1, 3)) for i in range(3)]
    >>> A, Jq = prediction_rows(paper_robot.kin.chains, Qs)
    >>> passive = ~paper_robot.kin.active_mask
    >>> _, total = passive_prediction_std(A, Jq, passive, np.zeros((66, 66)), 1e-3)
    >>> e = np.random.default_rng(0).normal(0.0, 1e-3, (4000, 9))
    >>> dq = -np.linalg.solve(Jq[0][:, passive], Jq[0] @ e.T).T
    >>> bool(np.all(np.abs(dq.std(axis=0) / total[0] - 1) < 0.05))
    True
    """
    passive = np.asarray(passive, dtype=bool)
    Jp = Jq[:, :, passive]
    P = np.linalg.solve(Jp, A)                                   # (m, p, n)
    var_model = np.einsum("mpn,nj,mpj->mp", P, cov, P)
    Jn = np.linalg.solve(Jp, _noise_block(Jq, sigma, joint_scale))  # J_p^-1 S
    Sp = np.linalg.solve(Jp, Jn.transpose(0, 2, 1))              # J_p^-1 S J_p^-T (S symmetric)
    var_noise = np.einsum("mpp->mp", Sp)
    return np.sqrt(np.clip(var_model, 0.0, None)), np.sqrt(np.clip(var_model + var_noise, 0.0, None))


def passive_reading_std(model: Any, M: FloatArray, cov: FloatArray, sigma: float,
                        joint_scale: Optional[FloatArray] = None) -> FloatArray:
    """Per pose of readings M (n, N) and passive joint: the std of a ``validate`` error (the
    passive joints ``model`` predicts from the pose's active readings minus its passive
    readings), from the parameters' covariance ``cov`` and the reading noise sigma
    (:func:`passive_prediction_std`, linearised at the readings).

    No parameter uncertainty: at home the elbows' std is the noise carried through the closure,
    larger than the noise itself:

    >>> std = passive_reading_std(paper_robot.kin, paper_robot.kin.mode.home_joints[None], np.zeros((66, 66)), 1e-4)
    >>> std.shape, bool(np.all(std > 1e-4))
    ((1, 3), True)
    """
    M = np.atleast_2d(np.asarray(M, dtype=float))
    A, Jq = prediction_rows(model.chains, [M[:, sl] for sl in model.joint_slices])
    return passive_prediction_std(A, Jq, ~np.asarray(model.active_mask), cov, sigma, joint_scale)[1]


def parameter_names(labels: Sequence[Mapping[str, Any]]) -> tuple[str, ...]:
    """The report's name of each parameter, ``leg/dyad/component`` (a distance: its component).

    >>> parameter_names(ParameterLayout((1,)).labels(["leg1"], [["q1"]]))[:2]
    ('leg1/0-1/dv_x', 'leg1/0-1/dv_y')
    """
    return tuple(f"{lb['leg']}/{lb['dyad']}/{lb['component']}" if lb["leg"] else str(lb["component"])
                 for lb in labels)


def fit_uncertainty(fit: FitResult, chains: Sequence[poe.Chain], Qs: Sequence[FloatArray],
                    labels: Sequence[Mapping[str, Any]], pair_names: Sequence[str],
                    passive: Optional[Any] = None) -> Uncertainty:
    """The :class:`Uncertainty` of a finished fit (SI units; the std of every parameter in the
    layout order): std, correlations and accuracies from the estimator's covariance (MAP: the
    posterior; plain: the identifiable subspace), plus the identifiable-subspace std and
    leg-end accuracy, and the :data:`RECOMMENDED` covariance's figures per fit pose
    (``passive`` (N,): the robot's passive joints, for their prediction std).
    ``labels``: the layout's (:meth:`.parameters.ParameterLayout.labels`).

    Readings with 1e-4 rad of noise: sigma estimated within 10 %, and each anchor distance
    known to tens of micrometres:

    >>> sim = mp.simulate(paper_robot, 50, seed=5, noise=1e-4)
    >>> fit = mp.calibrate(paper_robot, sim.readings).fit
    >>> labels = ParameterLayout((3, 3, 3)).labels(["leg1", "leg2", "leg3"], [["q1", "q2", "q3"]] * 3)
    >>> u = fit_uncertainty(fit, fit.chains, [sim.readings[:, sl] for sl in paper_robot.joint_slices], labels,
    ...                     ["a12", "a23", "a31"])
    >>> round(u.sigma, 4), u.parameter_names[3], all(1e-6 < v < 1e-4 for v in u.distance_std.values())
    (0.0001, 'leg1/0-1/dw_x', True)
    """
    names = parameter_names(labels)
    cov, cov_d = fit.covariance, fit.covariance_data
    assert cov is not None and cov_d is not None, "the fit has no covariance (calibrate() gives every fit one)"
    recommended = RECOMMENDED[fit.estimator]
    cov_s = fit.covariance_sandwich if fit.covariance_sandwich is not None else cov_d
    cov_r = cov if fit.estimator == "map" else cov_d
    leg_std, distance_std = _accuracies(fit, chains, Qs, (cov, cov_d, cov_s))
    pose_passive, pose_distance = _pose_predictions(fit, chains, Qs, passive, cov_r)
    return Uncertainty(
        sigma=float(fit.sigma), sigma_given=fit.sigma_given,
        covariance="posterior (MAP, tolerance prior)" if fit.estimator == "map" else "identifiable subspace",
        parameter_names=names, parameter_std=standard_deviations(cov),
        parameter_std_identifiable=standard_deviations(cov_d),
        correlations=tuple(strong_correlations(cov, names)),
        leg_end_position_std=tuple(leg_std[0]), leg_end_position_std_identifiable=tuple(leg_std[1]),
        distance_std=dict(zip(pair_names, distance_std[0])),
        recommended=recommended, parameter_std_sandwich=standard_deviations(cov_s),
        distance_std_sandwich=dict(zip(pair_names, distance_std[2])),
        pose_passive_std=pose_passive, pose_distance_std=pose_distance,
        covariance_recommended=cov_r)


def _accuracies(fit: FitResult, chains: Sequence[poe.Chain], Qs: Sequence[FloatArray],
                covs: Sequence[FloatArray]) -> tuple[list[list[float]], list[list[float]]]:
    """(per covariance :func:`leg_end_accuracy`, per covariance :func:`distance_accuracy`) of a
    finished fit: from the Jacobians it kept, else block by block of poses (a streamed fit,
    :mod:`.pose_rows`), the RMS over the poses joined from the blocks' mean variances."""
    if fit.jacobians is not None:
        Js, rows = fit.jacobians
        return ([leg_end_accuracy(chains, Qs, c, Js) for c in covs],
                [distance_accuracy(chains, fit.a, Qs, c, rows) for c in covs])
    rows_chains, rows_a = fit.rows_model or (list(chains), fit.a)
    final, at_rows = batch.leg_arrays(chains, fit.a), batch.leg_arrays(rows_chains, rows_a)
    m = Qs[0].shape[0]
    leg, dist = np.zeros((len(covs), len(chains))), np.zeros((len(covs), fit.a.size))
    for sl in batch.pose_blocks(m):
        part = [Q[sl] for Q in Qs]
        Js = per_leg_jacobians_wrt_parameters(final, batch.joint_motion(chains, part))
        A = linearise(at_rows, batch.joint_motion(rows_chains, part))[1]
        for i, c in enumerate(covs):
            leg[i] += part[0].shape[0] * np.square(leg_end_accuracy(chains, part, c, Js))
            dist[i] += part[0].shape[0] * np.square(distance_accuracy(chains, fit.a, part, c, A))
    return np.sqrt(leg / m).tolist(), np.sqrt(dist / m).tolist()


def _pose_predictions(fit: FitResult, chains: Sequence[poe.Chain], Qs: Sequence[FloatArray],
                      passive: Optional[Any], cov: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Per fit pose (the passive joints' prediction std (m, p), the distances' (m, k)) under
    ``cov`` (:func:`passive_prediction_std`, :func:`distance_prediction_std` without reading
    noise): every pose at once when the fit kept its rows, else per block of poses (a streamed
    fit, :mod:`.pose_rows`; :func:`prediction_rows` hold ~1.8 kB a pose). Each pose's figures
    are its own, so the blocks give the same numbers."""
    mask = np.zeros(0, dtype=bool) if passive is None else np.asarray(passive, dtype=bool)
    has_passive = bool(np.any(mask))
    m = Qs[0].shape[0]
    blocks = [slice(None)] if fit.jacobians is not None else list(batch.pose_blocks(m))
    pose_passive = np.zeros((m, int(np.sum(mask))))
    pose_distance = np.zeros((m, len(chains)))
    for sl in blocks:
        A, Jq = prediction_rows(chains, [Q[sl] for Q in Qs])
        if has_passive:
            pose_passive[sl] = passive_prediction_std(A, Jq, mask, cov, 0.0)[0]
        pose_distance[sl] = distance_prediction_std(A, Jq, cov, 0.0)[0]
    return pose_passive, pose_distance


def data_covariance(chains: Sequence[poe.Chain], a: FloatArray, Qs: Sequence[FloatArray], gauge: Gauge,
                    sigma: float, rtol: float) -> FloatArray:
    """``sigma^2 (B^T B)^+`` (SI units) at a model, B whitened by the reading noise (:mod:`.noise`)
    and gauge-fixed, for a fit that did not compute it (the plain method).

    Symmetric, of the identifiable rank, and proportional to sigma^2:

    >>> from modular_pkm.calibration.identification import Gauge
    >>> from modular_pkm.model.kinematic_model import anchor_distances
    >>> a = anchor_distances(paper_robot)
    >>> Qs = [np.random.default_rng(i).uniform(-1, 1, (30, 3)) for i in range(3)]
    >>> gauge = Gauge("perimeter", perimeter_m=float(a.sum()))
    >>> cov = data_covariance(paper_robot.kin.chains, a, Qs, gauge, 1e-4, 1e-9)
    >>> bool(np.allclose(cov, cov.T)), int(np.linalg.matrix_rank(cov, tol=1e-12 * np.abs(cov).max()))
    (True, 41)
    >>> bool(np.allclose(data_covariance(paper_robot.kin.chains, a, Qs, gauge, 2e-4, 1e-9), 4 * cov))
    True
    """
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
    cov: FloatArray = ((V / s[:r] ** 2) @ V.T) * np.outer(cs, cs)
    return cov


def estimate_covariance(fit: FitResult) -> Optional[FloatArray]:
    """The covariance of the fit's estimate over noise draws (SI units), what the errors of a
    quantity computed from the calibrated model scatter with: for the MAP fit its sandwich
    ``C (B^T B / sigma^2) C`` (``fit.covariance_sandwich``, C the posterior: the prior narrows
    the scatter of weakly seen directions, it does not add to it); for a plain fit
    ``covariance_data`` itself. None when the fit has no covariance. Checked against the
    scatter over noise draws by ``benchmarks/end_effector.py`` (the tool's error it predicts).
    """
    if fit.estimator == "map":
        return fit.covariance_sandwich
    return fit.covariance_data
