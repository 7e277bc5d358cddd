"""Inverse kinematics (seed paper, sec. 3.3): per leg, then the whole platform.

Paden-Kahan subproblems where two consecutive revolute axes intersect (the
paper's RRR legs: :mod:`.paden_kahan`), a one-dimensional sweep over joint 1 with
the other two joints in closed form for every other three-joint R/P leg
(:mod:`.sweep`), damped least squares on the POE leg Jacobian for any other leg
(and as the check: ``method='dls'``). The robot's solution exists iff every leg's does.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import numpy.typing as npt

from modular_pkm.kinematics.legs import (
    REASONS,
    SOLVED_TOL,
    Status,
    anchors_in_base,
    leg_end_jacobian_wrt_joints,
    wrap_into_limits,
)
from modular_pkm.kinematics.paden_kahan import closed_form_branches, closed_form_geometry
from modular_pkm.kinematics.sweep import sweep_branches, sweep_geometry
from modular_pkm.kinematics.vec3 import dot
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import LegSet, LegsLike, as_legs, working_mode


@dataclass
class IKResult:
    """One leg's inverse kinematics: ``q`` (n,) the chosen branch, ``ok``, a one-line
    ``reason`` when not ok, and ``branches``: every real solution found within limits;
    what :func:`leg_ik` returns:

    >>> res = leg_ik(paper_robot, 0, paper_robot.kin.legs[0].chain.frames[0][:3, 3] + [0, 0, 0.33])
    >>> res.ok, res.reason, len(res.branches)
    (True, '', 2)
    """

    q: np.ndarray
    ok: bool
    reason: str = ""
    branches: list[np.ndarray] = field(default_factory=list)


@dataclass
class PlatformIKResult:
    """Inverse kinematics of the whole robot for one platform pose: ``joints`` (N,) in
    ``robot.joint_names`` order, ``ok``, ``reason`` and the per-leg results ``legs``;
    what :func:`platform_ik` returns:

    >>> T = paper_robot.kin.mode.home_T_BA.copy(); T[2, 3] += 0.5
    >>> res = platform_ik(paper_robot, T)
    >>> res.ok, [leg.ok for leg in res.legs], res.reason.count("out of reach")
    (False, [False, False, False], 3)
    """

    joints: np.ndarray
    ok: bool
    reason: str = ""
    legs: list[IKResult] = field(default_factory=list)


# ---------------------------------------------------------------- damped least squares

def _newton_polish(chain: poe.Chain, Q: npt.ArrayLike, X: np.ndarray, tol: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    """One Newton step dq = J^+ (X - p) on the POE chain for the rows whose leg end is
    more than ``tol`` off (batched); returns Q, |error| (m,)."""
    out = np.array(Q, dtype=float)
    d = X - poe.chain_points(chain, out)
    err = np.sqrt(dot(d, d))
    idx = np.nonzero(err > tol)[0]
    if idx.size:
        p, J = leg_end_jacobian_wrt_joints(chain, out[idx])
        out[idx] += _lstsq_batch(J, X[idx] - p)
        d = X[idx] - poe.chain_points(chain, out[idx])
        err[idx] = np.sqrt(dot(d, d))
    return out, err


def _lstsq_batch(J: np.ndarray, e: np.ndarray, damping: Optional[np.ndarray] = None) -> np.ndarray:
    """Batched damped least squares dq = J^T (J J^T + lambda^2 I)^-1 e (m,3,n), (m,3)."""
    JJt = np.einsum("mij,mkj->mik", J, J)
    lam2 = 1e-14 * np.trace(JJt, axis1=1, axis2=2) + 1e-300
    if damping is not None:
        lam2 = lam2 + damping
    A = JJt + lam2[:, None, None] * np.eye(J.shape[1])
    y = np.linalg.solve(A, e[..., None])[..., 0]
    dq: np.ndarray = np.einsum("mij,mi->mj", J, y)
    return dq


def _dls_batch(chain: poe.Chain, lo: np.ndarray, hi: np.ndarray, X: np.ndarray, Q0: npt.ArrayLike,
               iters: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Damped least squares on the POE leg Jacobian from starts Q0 (m,n) to targets X (m,3).

    dq = J^T (J J^T + lambda^2 I)^-1 (X - p) with lambda^2 = 1e-3 |X - p| (m * m/rad^2 scale),
    steps capped at 0.3 rad (0.05 m), iterates clamped to the joint limits; rows still
    more than 1 mm off after 15 steps (1 um after 30) are abandoned.
    Returns Q (m,n) and the final leg-end error (m,)."""
    Q = np.clip(np.array(Q0, dtype=float), lo, hi)
    cap = np.where(chain.prismatic, 0.05, 0.3)
    active = np.ones(Q.shape[0], dtype=bool)
    err = np.full(Q.shape[0], np.inf)
    for it in range(iters):
        idx = np.nonzero(active)[0]
        if idx.size == 0:
            break
        p, J = leg_end_jacobian_wrt_joints(chain, Q[idx])
        e = X[idx] - p
        ne = np.linalg.norm(e, axis=1)
        err[idx] = ne
        done = ne < 1e-14
        if it == 15 or it == 30:          # still far off: give up (out of reach)
            done |= ne > (1e-3 if it == 15 else 1e-6)
        dq = _lstsq_batch(J, e, damping=1e-3 * ne)
        s = np.max(np.abs(dq) / cap, axis=1)
        dq = dq / np.maximum(s, 1.0)[:, None]
        Q[idx] = np.clip(Q[idx] + dq, lo, hi)
        active[idx[done]] = False
    err = np.linalg.norm(X - poe.chain_points(chain, Q), axis=1)
    return Q, err


def _starts(lo: np.ndarray, hi: np.ndarray, k: int, rng_seed: int = 12345) -> np.ndarray:
    """k deterministic, spread starts within the limits (revolute unbounded -> +-pi)."""
    lo_ = np.where(np.isfinite(lo), lo, -np.pi)
    hi_ = np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(rng_seed)
    starts: np.ndarray = lo_ + rng.random((k, lo.size)) * (hi_ - lo_)
    return starts


# ---------------------------------------------------------------- leg IK: one path

def _leg_ik_candidates(kin: LegSet, leg: int, X: np.ndarray, S: np.ndarray, method: str,
                       all_branches: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Candidate solutions of leg ``leg`` for targets X (m,3) from seeds S (m,n).

    Returns candidates (m,c,n), valid (m,c) (a solution within the limits),
    error (m,c) (leg-end error, m) and status (m,) (:class:`Status`: OK if any
    candidate is valid). Closed form: the (up to) 4 Paden-Kahan branches; one-dimensional
    (any other three-joint R/P leg, :mod:`.sweep`): the roots of the joint-1 sweep.
    Damped least squares: from the seed, then from spread starts -- 12 for every
    row when ``all_branches`` (to list the branches), else 4 only where the seed
    fails."""
    L = kin.legs[leg]
    chain = L.chain
    m, n = X.shape[0], chain.n
    lo, hi = L.lower, L.upper
    geo = closed_form_geometry(chain) if method in ("auto", "closed") else None
    if method == "closed" and geo is None:
        raise ValueError(f"leg {L.name} has no closed-form inverse kinematics")
    sweep = sweep_geometry(chain, lo, hi) if geo is None and method in ("auto", "sweep") else None
    if method == "sweep" and sweep is None:
        raise ValueError(f"leg {L.name} has no one-dimensional inverse kinematics")
    if geo is not None or sweep is not None:
        if geo is not None:
            B, real4 = closed_form_branches(geo, X)                   # (m,4,3)
        else:
            assert sweep is not None
            B, real4 = sweep_branches(sweep, X)                       # (m,2 MAX_ROOTS,3)
        real = real4.any(axis=1)
        B, inside = wrap_into_limits(B, lo, hi, chain.revolute)
        usable = real4 & inside
        B, err = _polish_branches(chain, B, usable, X, S, all_branches)
        valid = usable & (err < SOLVED_TOL)
        status = np.where(valid.any(axis=1), Status.OK, np.where(real, Status.OUTSIDE_LIMITS, Status.OUT_OF_REACH))
        return B, valid, err, status
    starts = _starts(lo, hi, 12 if all_branches else 4)
    c = 1 + len(starts)
    if all_branches:                      # every row from every start, in one batch
        S_all = np.concatenate([S[:, None, :], np.broadcast_to(starts, (m, len(starts), n))], axis=1)
        Q_all, e_all = _dls_batch(chain, lo, hi, np.repeat(X, c, axis=0), S_all.reshape(-1, n))
        cands, err = Q_all.reshape(m, c, n), e_all.reshape(m, c)
    else:                                 # the seed; spread restarts only where it fails
        cands = np.full((m, c, n), np.nan)
        err = np.full((m, c), np.inf)
        cands[:, 0], err[:, 0] = _dls_batch(chain, lo, hi, X, S)
        for k, start in enumerate(starts, start=1):
            rows = np.nonzero(~np.any(err < SOLVED_TOL, axis=1))[0]
            if rows.size == 0:
                break
            cands[rows, k], err[rows, k] = _dls_batch(chain, lo, hi, X[rows], np.broadcast_to(start, (rows.size, n)))
    run = np.isfinite(err)
    wrapped, inside = wrap_into_limits(np.where(run[..., None], cands, 0.0), lo, hi, chain.revolute)
    cands = np.where(run[..., None], wrapped, cands)
    valid = run & inside & (err < SOLVED_TOL)
    status = np.where(valid.any(axis=1), Status.OK, Status.NO_CONVERGENCE)
    return cands, valid, err, status


def _polish_branches(chain: poe.Chain, B: np.ndarray, usable: np.ndarray, X: np.ndarray, S: np.ndarray,
                     all_branches: bool) -> tuple[np.ndarray, np.ndarray]:
    """Polish (one Newton step) and check closed-form branches B (m,c,n) for targets X:
    returns B (polished in place) and the leg-end errors (m,c), inf where a branch was
    not checked.

    ``all_branches``: every branch. Otherwise, per row, only the usable branch nearest
    the seed S, then the next nearest where that one fails the check (the picked
    branch is the one checking every branch would pick); rows with no usable branch
    get the errors of all of theirs, unpolished (the smallest is returned as the best
    iterate). Checking all four branches was 58 % of the batch IK."""
    m, c, n = B.shape
    if all_branches:
        Bf, err = _newton_polish(chain, B.reshape(-1, n), np.repeat(X, c, axis=0))
        return Bf.reshape(m, c, n), err.reshape(m, c)
    err = np.full((m, c), np.inf)
    none = np.flatnonzero(~usable.any(axis=1))
    if none.size:                          # no solution here: measured, not polished
        d = np.repeat(X[none], c, axis=0) - poe.chain_points(chain, B[none].reshape(-1, n))
        err[none] = np.sqrt(dot(d, d)).reshape(-1, c)
    d = B - S[:, None, :]
    dist = np.where(usable, np.einsum("mcn,mcn->mc", d, d), np.inf)
    todo = np.flatnonzero(usable.any(axis=1))
    while todo.size:
        pick = np.argmin(dist[todo], axis=1)
        B[todo, pick], err[todo, pick] = _newton_polish(chain, B[todo, pick], X[todo])
        dist[todo, pick] = np.inf
        todo = todo[(err[todo, pick] >= SOLVED_TOL) & np.isfinite(dist[todo]).any(axis=1)]
    return B, err


def _seeds(kin: LegSet, leg: int, m: int, seeds: Optional[npt.ArrayLike]) -> np.ndarray:
    """(m,n) seeds: as given, or q = 0 clipped to the limits."""
    L = kin.legs[leg]
    if seeds is None:
        return np.broadcast_to(np.clip(np.zeros(L.n), L.lower, L.upper), (m, L.n))
    return np.broadcast_to(np.asarray(seeds, dtype=float), (m, L.n))


def _nearest(cands: np.ndarray, valid: np.ndarray, err: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Per row the valid candidate nearest the seed; rows without one: the smallest error."""
    d = cands - S[:, None, :]
    dist = np.where(valid, np.einsum("mcn,mcn->mc", d, d), np.inf)    # (NaN candidates are never valid)
    pick = np.where(valid.any(axis=1), np.argmin(dist, axis=1), np.argmin(err, axis=1))
    nearest: np.ndarray = cands[np.arange(cands.shape[0]), pick]
    return nearest


def leg_ik_newton(robot: LegsLike, leg: int, point: npt.ArrayLike, seed: npt.ArrayLike,
                  iters: int = 8) -> tuple[np.ndarray, bool]:
    """Inverse kinematics of leg ``leg`` by Newton steps from a ``seed`` close to a solution
    (a model's home joints on a slightly corrected copy of it): ``(q, ok)``, ok when the leg
    end is within SOLVED_TOL of ``point`` and q within the limits. Converges quadratically,
    to the solution next to the seed; the general :func:`leg_ik_batch` costs several times more.

    Leg 1's anchor at the paper robot's home moved 1 mm along x, from the home joints:

    >>> T, J = paper_robot.kin.mode.home_T_BA, paper_robot.kin.mode.home_joints
    >>> q, ok = leg_ik_newton(paper_robot, 0, T[:3, :3] @ paper_robot.anchor_points[0] + T[:3, 3] + [0.001, 0, 0], J[:3])
    >>> ok, (q - J[:3]).round(4)
    (True, array([ 0.0001, -0.0014, -0.0026]))
    """
    kin = as_legs(robot)
    L = kin.legs[leg]
    X = np.asarray(point, dtype=float).reshape(1, 3)
    Q = np.array(seed, dtype=float).reshape(1, L.n)
    err = np.inf
    for _ in range(iters + 1):
        p, J = leg_end_jacobian_wrt_joints(L.chain, Q)
        e = X - p
        err = float(np.sqrt(dot(e, e))[0])
        if not err > 1e-13:                # converged (or NaN: failed)
            break
        Q += _lstsq_batch(J, e)            # dq = J^+ (X - p)
    Q, inside = wrap_into_limits(Q, L.lower, L.upper, L.chain.revolute)
    return Q[0], bool(inside[0] and err < SOLVED_TOL)


def leg_ik_batch(robot: LegsLike, leg: int, points: npt.ArrayLike, seeds: Optional[npt.ArrayLike] = None,
                 method: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """Inverse kinematics of leg ``leg`` for many leg-end points (sec. 3.3), vectorised.

    ``points`` (m,3) in the base frame, ``seeds`` (m,n) or (n,) or None. Returns
    ``Q`` (m,n) and ``ok`` (m,). Closed form (Paden-Kahan subproblems 3 then 2) for
    RRR legs with two consecutive intersecting axes, the joint-1 sweep
    (:mod:`.sweep`) for any other three-joint R/P leg; the branch nearest the seed
    (nearest q = 0 without a seed) among those within the joint limits. Otherwise
    (``method='dls'`` or a leg with no sweep) damped least squares from the seed (or
    from q = 0 clipped to the limits, then from spread restarts where that fails).
    Rows with ok=False hold the best iterate found.

    0.33 m above leg 1's first joint (see :func:`leg_ik`), and 0.8 m above it (out of reach):

    >>> O1 = paper_robot.kin.legs[0].chain.frames[0][:3, 3]
    >>> Q, ok = leg_ik_batch(paper_robot, 0, [O1 + [0, 0, 0.33], O1 + [0, 0, 0.8]])
    >>> Q[0].round(4), ok
    (array([-1.0472, -1.5708,  0.5236]), array([ True, False]))
    """
    kin = as_legs(robot)
    X = np.atleast_2d(np.asarray(points, dtype=float))
    S = _seeds(kin, leg, X.shape[0], seeds)
    cands, valid, err, status = _leg_ik_candidates(kin, leg, X, S, method, all_branches=False)
    return _nearest(cands, valid, err, S), status == Status.OK


def leg_ik(robot: LegsLike, leg: int, point: npt.ArrayLike, seed: Optional[npt.ArrayLike] = None,
           method: str = "auto") -> IKResult:
    """Inverse kinematics of one leg: the joints that put its end at ``point`` (base frame).

    Returns an :class:`IKResult`; ``branches`` lists every real solution within the
    joint limits (closed form: up to 4, Paden-Kahan subproblem 3 gives two values
    of the joint opposite the intersecting pair, subproblem 2 two more each; DLS:
    the distinct solutions reached from the seed and 12 spread starts). ``q`` is
    the branch nearest ``seed`` (nearest 0 without one). Unreachable -> ok=False.

    Example (paper robot): leg 0's end 0.33 m straight above its first joint's
    origin O_1 (the level, yaw-0 platform at z = 0.42 m) needs the elbow
    q_13 = pi/6, since |p - O_1| = 0.33 sqrt(2 - 2 sin q_13); the other elbow,
    5 pi/6, is outside the +-2.6 rad limit, so two branches remain (q_11, q_12 = +-pi/3, +-pi/2):

    >>> O1 = paper_robot.kin.legs[0].chain.frames[0][:3, 3]
    >>> res = leg_ik(paper_robot, 0, O1 + [0, 0, 0.33])
    >>> res.ok, round(float(res.q[2]), 6), round(np.pi / 6, 6), [b.round(4) for b in res.branches]
    (True, 0.523599, 0.523599, [array([-1.0472, -1.5708,  0.5236]), array([1.0472, 1.5708, 0.5236])])
    >>> leg_ik(paper_robot, 0, O1 + [0, 0, 0.8]).reason
    'leg leg1: point (-0.205, -0.35507, 0.89) m: out of reach'
    """
    kin = as_legs(robot)
    X = np.asarray(point, dtype=float).reshape(1, 3)
    S = _seeds(kin, leg, 1, seed)
    cands, valid, err, status = _leg_ik_candidates(kin, leg, X, S, method, all_branches=True)
    q = _nearest(cands, valid, err, S)[0]
    if status[0] != Status.OK:
        reason = f"leg {kin.legs[leg].name}: point ({X[0, 0]:.6g}, {X[0, 1]:.6g}, {X[0, 2]:.6g}) m: " \
                 f"{REASONS[Status(int(status[0]))]}"
        return IKResult(q=q, ok=False, reason=reason, branches=[])
    return IKResult(q=q.copy(), ok=True, reason="", branches=_distinct(cands[0][valid[0]]))


def leg_branches_batch(robot: LegsLike, leg: int, points: npt.ArrayLike, method: str = "auto") -> list[list[np.ndarray]]:
    """Every solution within the joint limits of leg ``leg`` for each of the points (m,3):
    per point the list ``leg_ik(robot, leg, point).branches`` gives (seed q = 0), in one
    batch instead of m calls.

    >>> O1 = paper_robot.kin.legs[0].chain.frames[0][:3, 3]
    >>> [len(b) for b in leg_branches_batch(paper_robot, 0, [O1 + [0, 0, 0.33], O1 + [0, 0, 0.8]])]
    [2, 0]
    """
    kin = as_legs(robot)
    X = np.atleast_2d(np.asarray(points, dtype=float))
    S = _seeds(kin, leg, X.shape[0], None)
    cands, valid, _, _ = _leg_ik_candidates(kin, leg, X, S, method, all_branches=True)
    return [_distinct(cands[r][valid[r]]) for r in range(X.shape[0])]


def _distinct(Q: np.ndarray, tol: float = 1e-7) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for q in Q:
        if all(np.max(np.abs(q - o)) > tol for o in out):
            out.append(q.copy())
    return out


# ---------------------------------------------------------------- platform IK

def platform_ik_batch(robot: LegsLike, poses: npt.ArrayLike,
                      seeds: Optional[npt.ArrayLike] = None) -> tuple[np.ndarray, np.ndarray]:
    """Inverse kinematics for many platform poses (m,4,4): joints (m,N), ok (m,).

    Each leg is solved on its own for its anchor T_B,A p''_i (eq. 11); the robot's
    solution exists iff every leg's does (sec. 3.3). ``seeds`` (m,N) or (N,) pick
    the branches (default: the working mode's home joints, so the solutions are
    in the machine's working mode).

    Home, and home raised 0.5 m (out of reach):

    >>> T = np.stack([paper_robot.kin.mode.home_T_BA] * 2); T[1, 2, 3] += 0.5
    >>> J, ok = platform_ik_batch(paper_robot, T)
    >>> np.allclose(J[0], paper_robot.kin.mode.home_joints), ok
    (True, array([ True, False]))
    """
    kin = as_legs(robot)
    T = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    m = T.shape[0]
    S = np.broadcast_to(np.asarray(working_mode(robot).home_joints if seeds is None else seeds, dtype=float),
                        (m, len(kin.joint_names)))
    P = anchors_in_base(kin, T)
    out = np.empty((m, len(kin.joint_names)))
    ok = np.ones(m, dtype=bool)
    for i, sl in enumerate(kin.joint_slices):
        Q, oki = leg_ik_batch(kin, i, P[:, i], S[:, sl])
        out[:, sl] = Q
        ok &= oki
    return out, ok


def platform_ik(robot: LegsLike, T_BA: npt.ArrayLike, seed_joints: Optional[npt.ArrayLike] = None) -> PlatformIKResult:
    """Inverse kinematics for one platform pose T_B,A (4x4): all joints, per-leg results
    (seeded by the working mode's home joints by default).

    >>> res = platform_ik(paper_robot, paper_robot.kin.mode.home_T_BA)
    >>> res.ok, np.allclose(res.joints, paper_robot.kin.mode.home_joints), [len(leg.branches) for leg in res.legs]
    (True, True, [2, 2, 2])
    """
    kin = as_legs(robot)
    T = np.asarray(T_BA, dtype=float)
    seeds = np.asarray(working_mode(robot).home_joints if seed_joints is None else seed_joints, dtype=float)
    P = anchors_in_base(kin, T[None])[0]
    legs = [leg_ik(kin, i, P[i], seeds[sl]) for i, sl in enumerate(kin.joint_slices)]
    joints = np.concatenate([r.q for r in legs])
    bad = [r.reason for r in legs if not r.ok]
    return PlatformIKResult(joints=joints, ok=not bad, reason="; ".join(bad), legs=legs)
