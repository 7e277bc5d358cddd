"""Choosing calibration poses: optimal experimental design on the identification matrix.

Each candidate pose i contributes the information ``G_i^T G_i`` with
``G_i = W_i [J -I]_i N V`` (r columns): its three distance rows (eq. 27),
whitened by the covariance the reading noise induces (:mod:`.noise`), in the
gauge's null space N and restricted to the identifiable subspace V of all
candidates together (rotation columns scaled by the length scale, as the fit).
For m chosen poses ``M = sum_i G_i^T G_i`` and the parameters' covariance is
``sigma^2 V M^-1 V^T``; with ``prior`` (the default) the catalogue prior's information ``M0``
(:func:`prior_information`, the precision ``calibrate``'s MAP fit uses) adds to M, and the
criteria below are taken at ``M0 + M`` (the Bayesian design: ``sigma^2 (M0 + M)^-1`` is the
MAP estimate's posterior covariance, so poses are chosen for what the prior does not fix).

Criteria (larger is better): I, ``-tr(M^-1 Q)`` with Q the mean over the region's poses
of ``P_i^T P_i`` (:func:`information_rows`): minus the variance of the passive joints the
calibrated model predicts from the active ones -- the quantity a held-out check measures --
summed over the passive joints and averaged over the region, in units of sigma^2 (the
Bayesian I-optimal design); D, ``log det M`` (the volume of the confidence
ellipsoid); O1, ``log (det M)^(1/2r) / sqrt(m)`` (Borm & Menq's observability
index, monotone in det M at fixed m, so it selects the same poses as D); cond,
``-log(s_1 / s_r)`` (the condition number of the identification matrix).

The candidates of a box region (:meth:`Region.candidates`) are half drawn uniformly over it,
as ``simulate`` samples (those weigh Q), and half with coordinates on its faces, edges and
corners: extreme poses carry the most information, and within the box.  The search is
DETMAX-like (Mitchell 1974): a greedy forward selection by the D gain
``log det(I + G_i M^-1 G_i^T)`` (Sherman-Morrison-Woodbury, all candidates at once), then
exchanges -- add the best candidate, drop the chosen pose whose removal costs least -- while
the criterion improves (full Fedorov passes, the best swap for each chosen pose, improved the
I value of 50 poses by < 0.5 % more at 2-3 s per pass: not used).

Measured (``python benchmarks/plan_poses.py --plans 5 --seeds 20 [--region 0.06,10]``, real
``calibrate`` runs, 300 held-out poses of the region): 50 planned poses give a held-out
passive-joint error 39 % (default box) and 48 % (+-60 mm, +-10 deg) below 50 random poses of
the region; with uniform candidates only it was 30 % and 38.5 %.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Optional

import numpy as np

from modular_pkm.calibration.adequacy import expected_gain_limits
from modular_pkm.calibration.error_model import distance_jacobian_wrt_parameters
from modular_pkm.calibration.identification import (
    RANK_RTOL,
    choose_gauge,
    column_scale,
    constraint_basis,
    gauge_constraints,
    triangular_factor,
)
from modular_pkm.calibration.noise import whitening
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.calibration.prior import tolerance_prior
from modular_pkm.calibration.region import Region
from modular_pkm.model.kinematic_model import ModelLike, anchor_distances, as_model
from modular_pkm.support.arrays import FloatArray, IntArray
from modular_pkm.support.blas import single_threaded_blas
from modular_pkm.support.memory import require_memory
from modular_pkm.support.progress import progress as support_progress

CRITERIA = ("I", "D", "O1", "cond")
MAX_EXCHANGES = 200
#: bytes a candidate takes at the peak (tracemalloc, paper robot, 1,000-4,000 candidates: 17 kB; its
#: rows G, A, the whitening and the exchange's gains): a count beyond the machine is refused up front
BYTES_PER_CANDIDATE = 18000.0
#: plan_poses reports progress from this many candidates on (5,000 take 1.6 s of one core, 20,000 7 s)
PROGRESS_CANDIDATES = 20000


#: held-out poses drawn from the region to check a plan on (at most; a CSV region uses its own)
HELDOUT_POSES = 1000


@dataclass
class PosePlan:
    """Chosen poses (indices into the candidates, their joints) and what they predict."""

    joints: FloatArray           # (n, N) nominal joints: active to command, passive the model expects
    chosen: IntArray             # indices into the candidates
    criterion: str
    value: float
    rank: int
    predicted_std: FloatArray    # (n_params,) SI units at the given sigma (identifiable subspace)
    exchanges: int
    predicted_passive_rms: float = float("nan")   # rad: passive joints predicted over the region's candidates
    #: the same two figures for as many candidates drawn at random (what planning gains over that)
    random_value: float = float("nan")
    random_passive_rms: float = float("nan")
    #: (c, 4, 4) the candidates' platform poses T_BA (``chosen`` indexes them; for a figure)
    candidate_platforms: Optional[FloatArray] = None
    #: the held-out check: passive joints predicted over poses of the region the plan has not
    #: seen (a CSV region: its own poses), by the plan and by the random poses
    region: str = ""
    n_candidates: int = 0
    heldout_passive_rms: float = float("nan")
    heldout_random_passive_rms: float = float("nan")
    #: per joint, the encoder gain the model check cannot tell from geometry in the chosen poses
    #: (and in the random ones) at sigma (:func:`gain_limits_at`)
    gain_limits: dict[str, float] = field(default_factory=dict)
    random_gain_limits: dict[str, float] = field(default_factory=dict)


class DesignRows(NamedTuple):
    """What :func:`information_rows` gives: the candidates' whitened rows ``G`` (m, k, r) in the
    identifiable coordinates, their basis ``V`` (n, r) in the column-scaled parameters, the column
    scale ``cs`` (n,), the I criterion's weight ``Q`` (r, r) and the gauge's null-space basis
    ``N`` (n, g) that V lies in (the prior's marginal needs it, :func:`prior_information`)."""

    G: FloatArray
    V: FloatArray
    cs: FloatArray
    Q: FloatArray
    N: FloatArray


def information_rows(robot: ModelLike, joints: FloatArray, targets: Optional[FloatArray] = None) -> DesignRows:
    """(G (m, k, r), V (n, r), column scale (n,), Q (r, r), N (n, g)): whitened, gauge-fixed
    identification rows of each candidate pose at the nominal model, in the identifiable subspace
    V of all of them, and Q = mean of P_i^T P_i for the passive-joint prediction rows
    ``P_i = (dd/dq_passive)^-1 [J -I]_i`` (the I criterion's weight) over the poses ``targets``
    (default: the candidates themselves); N, the gauge's null space (:class:`DesignRows`).

    60 candidates of the paper robot: 41 identifiable combinations (the perimeter pinned):

    >>> from modular_pkm.kinematics import sample_poses
    >>> _, J = sample_poses(paper_robot, 60, seed=0)
    >>> G, V, cs, Q, N = information_rows(paper_robot, J)
    >>> G.shape, V.shape, Q.shape, N.shape
    ((60, 3, 41), (66, 41), (41, 41), (66, 65))
    """
    model = as_model(robot)
    chains = model.chains
    a = anchor_distances(model)
    layout = ParameterLayout(tuple(c.n for c in chains))
    Qs = [joints[:, sl] for sl in model.joint_slices]
    d, Jd, Jq = distance_jacobian_wrt_parameters(chains, Qs, joints=True)
    m, k = d.shape
    A = np.concatenate([Jd, np.broadcast_to(-np.eye(k), (m, k, k))], axis=2)
    cs = column_scale(layout, float(np.mean(a)))
    gauge = choose_gauge(chains, Qs, a, {})
    C, _ = gauge_constraints(gauge, a, layout)
    N = constraint_basis(C * cs)[1]
    G = (whitening(Jq) @ A) * cs @ N
    # identifiable subspace of all candidates: SVD of the QR-reduced stack (the Gram matrix's
    # eigenvalues could not resolve the 1e-9 relative rank tolerance)
    R = triangular_factor(G.reshape(m * k, -1))
    _, s, Vt = np.linalg.svd(R)
    V = Vt[s > RANK_RTOL * s[0]].T
    P = passive_rows(model, joints if targets is None else targets, cs) @ N @ V
    return DesignRows(G @ V, N @ V, cs, np.einsum("mki,mkj->ij", P, P) / P.shape[0], N)


def passive_rows(robot: ModelLike, joints: FloatArray, cs: FloatArray) -> FloatArray:
    """``P_i = (dd/dq_passive)^-1 [J -I]_i`` (m, p, n) at the nominal model, columns scaled by
    ``cs``: how the passive joints predicted from the active ones at pose i move with the
    parameters, ``d(q_passive) = P_i dx`` (first order).

    >>> from modular_pkm.kinematics import sample_poses
    >>> _, J = sample_poses(paper_robot, 4, seed=0)
    >>> passive_rows(paper_robot, J, np.ones(66)).shape
    (4, 3, 66)
    """
    model = as_model(robot)
    Qs = [joints[:, sl] for sl in model.joint_slices]
    d, Jd, Jq = distance_jacobian_wrt_parameters(model.chains, Qs, joints=True)
    m, k = d.shape
    A = np.concatenate([Jd, np.broadcast_to(-np.eye(k), (m, k, k))], axis=2)
    P: FloatArray = np.linalg.solve(Jq[:, :, ~model.active_mask], A) * cs
    return P


def criterion_value(M: FloatArray, criterion: str, m: int, Q: Optional[FloatArray] = None) -> float:
    """The criterion of the module docstring for the information matrix M of m poses.

    >>> M = np.diag([4.0, 1.0])
    >>> [round(criterion_value(M, c, 1, np.eye(2)), 6) for c in CRITERIA]      # -tr(M^-1), log 4, log 2 / 2, -log 2
    [-1.25, 1.386294, 0.346574, -0.693147]
    """
    if criterion == "I":
        assert Q is not None, "criterion I needs the prediction weight Q (information_rows)"
        try:
            return float(-np.trace(np.linalg.solve(M, Q)))
        except np.linalg.LinAlgError:
            return -math.inf
    ev = np.linalg.eigvalsh(M)
    if ev[0] <= 0:
        return -math.inf
    if criterion == "D":
        return float(np.sum(np.log(ev)))
    if criterion == "O1":
        return float(0.5 * np.mean(np.log(ev)) - 0.5 * math.log(m))
    if criterion == "cond":
        return float(-0.5 * (math.log(ev[-1]) - math.log(ev[0])))
    raise ValueError(f"unknown criterion {criterion!r} (choose from {', '.join(CRITERIA)})")


def greedy_exchange(G: FloatArray, n: int, criterion: str = "D", max_exchanges: int = MAX_EXCHANGES,
                    ridge: float = 1e-9, Q: Optional[FloatArray] = None, M0: Optional[FloatArray] = None,
                    on_pick: Optional[Callable[[], None]] = None) -> tuple[IntArray, float, int]:
    """(indices (n,), criterion value, exchanges made) of n rows of G chosen as the module docstring
    (``on_pick``: called after each greedy pick, for progress).
    ``M0`` (r, r): information the estimate has besides the poses (the prior's, :func:`prior_information`),
    added to every M.

    16 of 60 candidates by D: no exchange improves on the greedy choice here, and the value is
    the log det of the chosen poses' information:

    >>> from modular_pkm.kinematics import sample_poses
    >>> _, J = sample_poses(paper_robot, 60, seed=0)
    >>> G, V, cs, Q, N = information_rows(paper_robot, J)
    >>> chosen, value, exchanges = greedy_exchange(G, 16, "D")
    >>> M = np.einsum("mki,mkj->ij", G[chosen], G[chosen])
    >>> len(set(chosen.tolist())), exchanges, bool(np.isclose(value, np.linalg.slogdet(M)[1]))
    (16, 0, True)
    """
    m, k, r = G.shape
    info = np.einsum("mki,mkj->mij", G, G)
    reg = ridge * np.trace(info.sum(0)) / (m * r) * np.eye(r)
    base = np.zeros((r, r)) if M0 is None else M0
    M = reg + base
    chosen: list[int] = []
    free = np.ones(m, dtype=bool)
    eye = np.eye(k)
    for _ in range(n):
        GM = G @ np.linalg.inv(M)
        gain = np.linalg.slogdet(eye + GM @ G.transpose(0, 2, 1))[1]
        gain[~free] = -np.inf
        i = int(np.argmax(gain))
        chosen.append(i)
        free[i] = False
        M = M + info[i]
        if on_pick is not None:
            on_pick()
    M = M - reg
    best = criterion_value(M, criterion, n, Q)      # (M includes M0)
    done = 0
    for _ in range(max_exchanges):
        Minv = np.linalg.inv(M)
        GM = G @ Minv
        quad = GM @ G.transpose(0, 2, 1)
        if criterion == "I":
            assert Q is not None, "criterion I needs the prediction weight Q (information_rows)"
            # decrease of tr(M^-1 Q) on adding i / increase on dropping j (Woodbury)
            B = (GM @ Q) @ GM.transpose(0, 2, 1)
            gain = np.trace(np.linalg.solve(eye + quad, B), axis1=1, axis2=2)
            with np.errstate(invalid="ignore", divide="ignore"):
                cost = np.trace(np.linalg.solve(eye - quad[chosen], B[chosen]), axis1=1, axis2=2)
            loss = np.where(np.isfinite(cost) & (cost > 0), -cost, -np.inf)
        else:
            gain = np.linalg.slogdet(eye + quad)[1]
            loss = np.nan_to_num(np.linalg.slogdet(eye - quad[chosen])[1], nan=-np.inf)
        gain[~free] = -np.inf
        if criterion == "cond":
            adds, drops = list(np.argsort(gain)[-10:]), list(np.argsort(loss)[::-1][:6])
        else:
            adds, drops = [int(np.argmax(gain))], [int(np.argmax(loss))]
        val, i, j = max((criterion_value(M + info[i] - info[chosen[j]], criterion, n, Q), int(i), int(j))
                        for i in adds for j in drops)
        if not val > best + 1e-9 * abs(best):
            break
        free[chosen[j]], free[i] = True, False
        M = M + info[i] - info[chosen[j]]
        chosen[j] = i
        best = val
        done += 1
    return np.array(chosen), best, done


def predicted_std(G: FloatArray, V: FloatArray, cs: FloatArray, chosen: IntArray, sigma: float,
                  M0: Optional[FloatArray] = None) -> FloatArray:
    """Each parameter's std (n,) for reading noise sigma with the chosen poses:
    ``sqrt(diag(sigma^2 V M^-1 V^T))`` in SI units (identifiable subspace, gauge fixed); with the
    prior's information ``M0`` the posterior std (M0 + M in place of M).

    Linear in sigma:

    >>> from modular_pkm.kinematics import sample_poses
    >>> _, J = sample_poses(paper_robot, 60, seed=0)
    >>> G, V, cs, Q, N = information_rows(paper_robot, J)
    >>> chosen = np.arange(20)
    >>> bool(np.allclose(predicted_std(G, V, cs, chosen, 2e-4), 2 * predicted_std(G, V, cs, chosen, 1e-4)))
    True
    """
    M = np.einsum("mki,mkj->ij", G[chosen], G[chosen]) + (0.0 if M0 is None else M0)
    cov = sigma ** 2 * (V @ np.linalg.inv(M) @ V.T)
    std: FloatArray = np.sqrt(np.clip(np.diag(cov), 0.0, None)) * cs
    return std


def plan_poses(robot: ModelLike, n: int = 50, candidates: int = 5000, criterion: str = "I", sigma: float = 1e-4,
               seed: int = 0, region: Optional[Region] = None, prior: bool = True,
               progress: Optional[bool] = None) -> PosePlan:
    """n calibration poses chosen among ``candidates`` reachable ones drawn over ``region``
    (:class:`Region`, default the box ``simulate`` samples; kinematics.sample_poses: every leg's
    IK within limits, away from singularities, and collision-free when ``robot`` is a Robot
    with collision geometry; a region of given poses: those are the candidates), then checked
    on :data:`HELDOUT_POSES` other poses of the region (``heldout_*``). ``prior`` (default):
    design for the MAP fit ``calibrate`` runs by default, the catalogue prior's information added
    to the poses' (:func:`prior_information`, the Bayesian form of each criterion; the predicted
    figures are then posterior ones); False: for ``calibrate --prior none`` (plain least squares).
    ``progress``: report the steps on stderr (:mod:`modular_pkm.support.progress`; default: from
    :data:`PROGRESS_CANDIDATES` candidates on, ~10 s of work).
    In benchmarks/plan_poses.py both plan about equally well (39 % and 38 % lower held-out error than
    random, default box); the Bayesian plan's own predicted gain is the closer to that (44 % vs 50 %).

    16 planned poses predict the passive joints better than 16 drawn at random, on poses of the
    region they did not see too:

    >>> plan = plan_poses(paper_robot, n=16, candidates=120)
    >>> plan.joints.shape, plan.rank, bool(plan.predicted_passive_rms < plan.random_passive_rms)
    ((16, 9), 41, True)
    >>> plan.region, bool(plan.heldout_passive_rms < plan.heldout_random_passive_rms)
    ('box +-30 mm, +-5 deg around home', True)
    """
    from modular_pkm.kinematics import as_robot
    from modular_pkm.support.errors import UserError

    robot = as_robot(robot)              # a Robot, a model, or a URDF path
    if not (math.isfinite(sigma) and sigma > 0):      # inf would whiten every pose to nothing
        raise UserError(f"--noise {sigma}: must be a positive, finite reading noise in rad")
    if criterion not in CRITERIA:
        raise UserError(f"--criterion {criterion}: choose from {', '.join(CRITERIA)}")
    if n < 1 or candidates < n:
        raise UserError(f"-n {n} / --candidates {candidates}: need 1 <= n <= candidates")
    require_memory(f"--candidates {candidates}", candidates, BYTES_PER_CANDIDATE, "candidate",
                   advice="plan from fewer candidates (5,000 already cover the region; the gain flattens beyond)")
    model = as_model(robot)
    n_passive = int(np.sum(~np.asarray(model.active_mask)))   # information_rows solves for 3 passive joints
    if len(model.legs) != 3 or n_passive != 3:   # (a traceback before): the paper's three legs
        raise UserError(f"{getattr(robot, 'urdf_path', model.name)}: plan-poses needs three legs with one passive "
                        f"joint each; the robot has {len(model.legs)} legs and {n_passive} passive joints")
    region = region or Region()
    # steps: the candidates drawn, their rows, then each greedy pick
    with support_progress(n + 2, "plan-poses steps", unit="step",
                          enabled=candidates >= PROGRESS_CANDIDATES if progress is None else progress) as bar:
        T, J, n_uniform = region.candidates(robot, candidates, seed, uniform_at_least=n)   # n for the random baseline
        if len(J) < n:
            raise UserError(f"--region: {len(J)} poses to choose from, fewer than -n {n}")
        # the held-out check's poses: the region's own (CSV) or a fresh draw, not the candidates
        held = J if region.joints is not None else region.sample(robot, min(HELDOUT_POSES, candidates), seed + 7919)[1]
        bar.update()
        with single_threaded_blas():
            # the I criterion weighs the region's own poses (the uniform candidates), not the extreme ones
            G, V, cs, Q, N = information_rows(robot, J, targets=J[:n_uniform])
            bar.update()
            return _choose(robot, n, criterion, sigma, seed, prior, region, T, J, n_uniform, held,
                           DesignRows(G, V, cs, Q, N), bar.update)


def _choose(robot: ModelLike, n: int, criterion: str, sigma: float, seed: int, prior: bool, region: Region,
            T: FloatArray, J: FloatArray, n_uniform: int, held: FloatArray, rows: DesignRows,
            on_pick: Callable[[], None]) -> PosePlan:
    """plan_poses once the candidates and their rows are made: the choice, its figures, the baseline."""
    from modular_pkm.support.errors import UserError

    G, V, cs, Q, N = rows
    r = V.shape[1]
    if 3 * n <= r:
        raise UserError(f"-n {n}: {3 * n} distance equations cannot identify {r} parameter combinations; "
                        f"plan at least {r // 3 + 1} poses")
    M0 = prior_information(robot, V, cs, sigma, N) if prior else None
    chosen, value, done = greedy_exchange(G, n, criterion, Q=Q, M0=M0, on_pick=on_pick)
    std = predicted_std(G, V, cs, chosen, sigma, M0)
    passive = passive_rms(G, chosen, Q, sigma, M0)
    # the baseline: n of the uniform candidates drawn at random (as simulate samples; its own
    # stream, the candidates' seed untouched)
    rnd = np.random.default_rng([seed, 1]).choice(n_uniform, n, replace=False)
    random_value = criterion_value(np.einsum("mki,mkj->ij", G[rnd], G[rnd]) + (0.0 if M0 is None else M0),
                                   criterion, n, Q)
    random_passive = passive_rms(G, rnd, Q, sigma, M0)
    P = passive_rows(robot, held, cs) @ V
    Q_held = np.einsum("mki,mkj->ij", P, P) / P.shape[0]
    return PosePlan(joints=J[chosen], chosen=chosen, criterion=criterion, value=value, rank=r,
                    predicted_std=std, exchanges=done, predicted_passive_rms=passive,
                    random_value=random_value, random_passive_rms=random_passive, region=region.describe(),
                    n_candidates=len(J),
                    heldout_passive_rms=passive_rms(G, chosen, Q_held, sigma, M0),
                    heldout_random_passive_rms=passive_rms(G, rnd, Q_held, sigma, M0), candidate_platforms=T,
                    gain_limits=gain_limits_at(robot, J[chosen], sigma),
                    random_gain_limits=gain_limits_at(robot, J[rnd], sigma))


def gain_limits_at(robot: ModelLike, joints: FloatArray, sigma: float) -> dict[str, float]:
    """Per joint, the encoder gain below which a calibration on readings at these poses (n, N)
    cannot tell it from geometry at noise ``sigma`` (:func:`.adequacy.expected_gain_limits`, at
    the nominal model): what its model check will not see."""
    model = as_model(robot)
    a = anchor_distances(model)
    Qs = [joints[:, sl] for sl in model.joint_slices]
    return expected_gain_limits(model.chains, a, Qs, choose_gauge(model.chains, Qs, a, {}), sigma,
                                model.joint_names)


def prior_information(robot: ModelLike, V: FloatArray, cs: FloatArray, sigma: float, N: FloatArray) -> FloatArray:
    """``(B^T K^-1 B)^-1`` (r, r) with ``K = sigma^2 (L D N)^T (L D N)``, ``B = N^T V``: the
    catalogue prior's information (:mod:`.prior`, L its square root, D the column scale) on the
    identifiable coordinates V, in the units of the poses' whitened information (sigma^2 per
    unit): what the default (MAP) fit adds to the poses.  K is the prior's information on the
    gauge's null space N (the fit holds the gauge exactly); the identifiable coordinates get its
    marginal (the Schur complement over the directions the poses do not see), not the prior
    restricted to V, which claimed up to 1.5x the information and predicted a held-out error 11 %
    below the scatter of real calibrations (tests/test_plan_region.py).

    >>> from modular_pkm.kinematics import sample_poses
    >>> _, J = sample_poses(paper_robot, 60, seed=0)
    >>> G, V, cs, Q, N = information_rows(paper_robot, J)
    >>> M0 = prior_information(paper_robot, V, cs, 1e-4, N)
    >>> M0.shape, bool(np.all(np.linalg.eigvalsh(M0) > 0))
    ((41, 41), True)

    Never more than the prior restricted to V (a marginal knows less than a conditional):

    >>> Lv = tolerance_prior(paper_robot).sqrt_info @ (cs[:, None] * V)
    >>> bool(np.linalg.eigvalsh(1e-8 * (Lv.T @ Lv) - M0).min() > -1e-9 * np.abs(M0).max())
    True
    """
    Ln = tolerance_prior(as_model(robot)).sqrt_info @ (cs[:, None] * N)
    K = sigma ** 2 * (Ln.T @ Ln)
    B = N.T @ V
    inv = np.linalg.inv(B.T @ np.linalg.solve(K, B))
    out: FloatArray = 0.5 * (inv + inv.T)
    return out


def passive_rms(G: FloatArray, chosen: IntArray, Q: FloatArray, sigma: float,
                M0: Optional[FloatArray] = None) -> float:
    """RMS (rad) of the passive joints the model calibrated from the chosen poses predicts over
    the candidates, per joint: ``sigma sqrt(tr(M^-1 Q) / k)`` (first order; inf when the poses
    do not identify the parameters).

    All 60 candidates predict better than a third of them:

    >>> from modular_pkm.kinematics import sample_poses
    >>> _, J = sample_poses(paper_robot, 60, seed=0)
    >>> G, V, cs, Q, N = information_rows(paper_robot, J)
    >>> bool(passive_rms(G, np.arange(60), Q, 1e-4) < passive_rms(G, np.arange(20), Q, 1e-4))
    True
    """
    M = np.einsum("mki,mkj->ij", G[chosen], G[chosen]) + (0.0 if M0 is None else M0)
    try:
        return sigma * math.sqrt(max(float(np.trace(np.linalg.solve(M, Q))), 0.0) / G.shape[1])
    except np.linalg.LinAlgError:
        return math.inf


def criterion_figure(criterion: str, value: float) -> float:
    """The figure a criterion value (:func:`criterion_value`, larger is better) stands for:
    I, the passive joints' predicted variance ``tr(M^-1 Q)`` in units of sigma^2, is ``-value``;
    D, ``log det M``, is ``value``; O1, the observability index ``(s_1...s_r)^(1/r) / sqrt(m)``,
    is ``exp(value)``; cond, the condition number ``s_1 / s_r``, is ``exp(-value)``.

    >>> criterion_figure("cond", -math.log(20.0)), criterion_figure("I", -0.25)
    (20.0, 0.25)
    """
    if criterion == "I":
        return -value
    if criterion == "D":
        return value
    if criterion == "O1":
        return math.exp(value)
    if criterion == "cond":
        return math.exp(-value)
    raise ValueError(f"unknown criterion {criterion!r} (choose from {', '.join(CRITERIA)})")


def predicted_std_by_kind(plan: PosePlan, robot: ModelLike) -> dict[str, tuple[float, float]]:
    """(median, max) of the plan's predicted parameter std over the identifiable parameters
    (std > 0), by kind: ``"translation"`` in m (dv, dp, the anchor distances) and ``"rotation"``
    in rad (dw), the rotation columns of :meth:`ParameterLayout.rotation_mask` for ``robot``'s legs.

    >>> plan = plan_poses(paper_robot, n=16, candidates=120)
    >>> by_kind = predicted_std_by_kind(plan, paper_robot)
    >>> sorted(by_kind), all(0 < median <= largest for median, largest in by_kind.values())
    (['rotation', 'translation'], True)
    """
    rot = ParameterLayout(tuple(leg.n for leg in as_model(robot).legs)).rotation_mask()
    std = plan.predicted_std
    live = std > 0
    return {kind: (float(np.median(std[live & mask])), float(np.max(std[live & mask])))
            for kind, mask in (("translation", ~rot), ("rotation", rot))}
