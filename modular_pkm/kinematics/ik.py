"""Inverse kinematics (seed paper, sec. 3.3): per leg, then the whole platform.

Paden-Kahan subproblems where two consecutive revolute axes intersect (the
paper's RRR legs), damped least squares on the POE leg Jacobian for any other
leg. The robot's solution exists iff every leg's does.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np

from modular_pkm.kinematics.legs import (
    REASONS,
    SOLVED_TOL,
    Status,
    anchors_in_base,
    leg_end_jacobian_wrt_joints,
    leg_ends_from_frames,
    wrap_into_limits,
)
from modular_pkm.kinematics.vec3 import cross, dot, rotate_about
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import LegSet, LegsLike, as_legs, working_mode


@dataclass
class IKResult:
    """One leg's inverse kinematics: ``q`` (n,) the chosen branch, ``ok``, a one-line
    ``reason`` when not ok, and ``branches``: every real solution found within limits."""

    q: np.ndarray
    ok: bool
    reason: str = ""
    branches: list = field(default_factory=list)


@dataclass
class PlatformIKResult:
    """Inverse kinematics of the whole robot for one platform pose: ``joints`` (N,) in
    ``robot.joint_names`` order, ``ok``, ``reason`` and the per-leg results ``legs``."""

    joints: np.ndarray
    ok: bool
    reason: str = ""
    legs: list = field(default_factory=list)


# ---------------------------------------------------------------- Paden-Kahan

def _pk2(w1, w2, r, p, q):
    """Paden-Kahan subproblem 2: e^{xi1 t1} e^{xi2 t2} p = q, axes w1, w2 meeting at r.

    The intermediate point c = e^{xi2 t2} p = e^{-xi1 t1} q is r + a w1 + b w2 +
    g (w1 x w2) with a + b w12 = w1.v, a w12 + b = w2.u (u = p - r, v = q - r)
    and g^2 = (|u|^2 - a^2 - b^2 - 2ab w12) / |w1 x w2|^2. Then t2 and t1 are
    subproblem 1 (Murray, Li & Sastry 1994, sec. 3.2: theta with e^{xi theta} x = y is
    atan2(w . (x x y), x . y - (x . w)(y . w)), x, y relative to r) for p -> c and
    c -> q; with c - r = a w1 + b w2 +- g w12 both signs expand into dot products of
    u and v with w1, w2, w12 and k2 = w12 x w2, k1 = w1 x w12 (one small matrix
    product each), e.g. w2 . (u x (c - r)) = a u.w12 +- g u.k2. Returns t1, t2 (m,2)
    and ok (m,) (g^2 >= 0, i.e. the two circles meet).
    """
    u, v = p - r, q - r
    c12 = float(w1 @ w2)
    den = c12 * c12 - 1.0
    w12 = cross(w1, w2)
    du = u @ np.stack([w1, w2, w12, cross(w12, w2)], axis=1)         # u.w1, u.w2, u.w12, u.k2
    dv = v @ np.stack([w1, w2, w12, cross(w1, w12)], axis=1)         # v.w1, v.w2, v.w12, v.k1
    a = (c12 * du[:, 1] - dv[:, 0]) / den
    b = (c12 * dv[:, 0] - du[:, 1]) / den
    uu = dot(u, u)
    g2 = (uu - a * a - b * b - 2.0 * a * b * c12) / float(w12 @ w12)
    ok = g2 >= -1e-10 * np.maximum(uu, 1e-300)
    g = np.sqrt(np.maximum(g2, 0.0))
    y2, gy2 = a * du[:, 2], g * du[:, 3]
    x2, gx2 = a * du[:, 0] + b * du[:, 1] - du[:, 1] * (a * c12 + b), g * du[:, 2]
    y1, gy1 = b * dv[:, 2], g * dv[:, 3]
    x1, gx1 = a * dv[:, 0] + b * dv[:, 1] - dv[:, 0] * (a + b * c12), g * dv[:, 2]
    t1 = np.stack([np.arctan2(y1 + gy1, x1 + gx1), np.arctan2(y1 - gy1, x1 - gx1)], axis=-1)
    t2 = np.stack([np.arctan2(y2 + gy2, x2 + gx2), np.arctan2(y2 - gy2, x2 - gx2)], axis=-1)
    return t1, t2, ok


def _pk3(w, r, p, q, delta):
    """Paden-Kahan subproblem 3: theta with |e^{xi theta} p - q| = delta (xi: axis w through r).

    theta = theta0 +- acos((|u'|^2 + |v'|^2 - delta'^2) / (2 |u'| |v'|)),
    delta'^2 = delta^2 - (w.(p - q))^2, theta0 as in subproblem 1. Returns theta
    (m,2) and ok (m,)."""
    u, v = p - r, q - r
    uw, vw = u @ w, v @ w
    nu2, nv2 = np.maximum(dot(u, u) - uw * uw, 0.0), np.maximum(dot(v, v) - vw * vw, 0.0)
    th0 = np.arctan2(dot(w, cross(u, v)), dot(u, v) - uw * vw)
    d2 = delta ** 2 - (uw - vw) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        c = (nu2 + nv2 - d2) / (2.0 * np.sqrt(nu2 * nv2))
    ok = np.isfinite(c) & (np.abs(c) <= 1.0 + 1e-10) & (nu2 > 1e-24) & (nv2 > 1e-24)
    phi = np.arccos(np.clip(np.nan_to_num(c), -1.0, 1.0))
    return np.stack([th0 + phi, th0 - phi], axis=-1), ok


def _spatial_axes(chain: poe.Chain):
    """Spatial joint axes at q = 0: directions w_j, points r_j on them, and the tip p0."""
    T = np.eye(4)
    ws, rs = [], []
    for j in range(chain.n):
        T = T @ chain.frames[j]
        v, w = chain.twists[j, :3], chain.twists[j, 3:]
        ws.append(T[:3, :3] @ w)
        rs.append(T[:3, :3] @ np.cross(w, v) + T[:3, 3])  # w x v is on a zero-pitch axis
    p0 = leg_ends_from_frames(T, chain.tip[:3, 3])
    return np.array(ws), np.array(rs), p0


def _axes_meet(w1, r1, w2, r2, tol=1e-9):
    """The point where two lines meet, or None (parallel or skew)."""
    n = np.cross(w1, w2)
    nn = np.linalg.norm(n)
    if nn < 1e-9:
        return None
    d = r2 - r1
    if abs(d @ n) / nn > tol:
        return None
    A = np.stack([w1, -w2], axis=1)
    t = np.linalg.lstsq(A, d, rcond=None)[0]
    return 0.5 * (r1 + t[0] * w1 + r2 + t[1] * w2)


_GEOMETRY: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def closed_form_geometry(chain: poe.Chain):
    """How a leg's IK is solved: ``('A', ...)`` axes 1, 2 meet (paper RRR legs),
    ``('B', ...)`` axes 2, 3 meet, or None (damped least squares)."""
    if chain in _GEOMETRY:
        return _GEOMETRY[chain]
    geo = None
    if chain.n == 3 and chain.revolute.all() \
            and np.allclose(np.einsum("ij,ij->i", chain.twists[:, :3], chain.twists[:, 3:]), 0.0):
        w, r, p0 = _spatial_axes(chain)
        c = _axes_meet(w[0], r[0], w[1], r[1])
        if c is not None and np.linalg.norm(np.cross(w[2], p0 - r[2])) > 1e-9 \
                and np.linalg.norm(np.cross(w[2], c - r[2])) > 1e-9:
            geo = ("A", w, r, p0, c)
        else:
            c = _axes_meet(w[1], r[1], w[2], r[2])
            if c is not None and np.linalg.norm(np.cross(w[0], c - r[0])) > 1e-9:
                geo = ("B", w, r, p0, c)
    _GEOMETRY[chain] = geo
    return geo


def _closed_form_branches(geo, X):
    """All (up to 4) closed-form solutions for targets X (m,3): Q (m,4,3), ok (m,4)."""
    kind, w, r, p0, c = geo
    m = X.shape[0]
    Q = np.zeros((m, 4, 3))
    ok = np.zeros((m, 4), dtype=bool)
    if kind == "A":
        # |p - c| is kept by joints 1, 2: |e^{xi3 q3} p0 - c| = |X - c|  (subproblem 3)
        # (p0 and c are single points: their terms are computed once, not m times)
        th3, ok3 = _pk3(w[2], r[2], p0, c, np.sqrt(dot(X - c, X - c)))
        for a in range(2):
            p3 = rotate_about(w[2], r[2], th3[:, a], p0)
            t1, t2, ok2 = _pk2(w[0], w[1], c, p3, X)        # e^{xi1 q1} e^{xi2 q2} p3 = X
            for b in range(2):
                k = 2 * a + b
                Q[:, k, 0], Q[:, k, 1], Q[:, k, 2] = t1[:, b], t2[:, b], th3[:, a]
                ok[:, k] = ok3 & ok2
    else:
        # joints 2, 3 keep |.-c|: |e^{-xi1 q1} X - c| = |p0 - c|  (subproblem 3 on -q1)
        th1, ok1 = _pk3(w[0], r[0], X, np.broadcast_to(c, X.shape),
                        np.full(m, np.linalg.norm(p0 - c)))
        for a in range(2):
            x1 = rotate_about(w[0], r[0], th1[:, a], X)   # = e^{-xi1 q1} X
            t2, t3, ok2 = _pk2(w[1], w[2], c, np.broadcast_to(p0, X.shape), x1)
            for b in range(2):
                k = 2 * a + b
                Q[:, k, 0], Q[:, k, 1], Q[:, k, 2] = -th1[:, a], t2[:, b], t3[:, b]
                ok[:, k] = ok1 & ok2
    return Q, ok


# ---------------------------------------------------------------- damped least squares

def _newton_polish(chain, Q, X, tol=1e-13):
    """One Newton step dq = J^+ (X - p) on the POE chain for the rows whose leg end is
    more than ``tol`` off (batched); returns Q, |error| (m,)."""
    Q = np.array(Q, dtype=float)
    d = X - poe.chain_points(chain, Q)
    err = np.sqrt(dot(d, d))
    idx = np.nonzero(err > tol)[0]
    if idx.size:
        p, J = leg_end_jacobian_wrt_joints(chain, Q[idx])
        Q[idx] += _lstsq_batch(J, X[idx] - p)
        d = X[idx] - poe.chain_points(chain, Q[idx])
        err[idx] = np.sqrt(dot(d, d))
    return Q, err


def _lstsq_batch(J, e, damping=None):
    """Batched damped least squares dq = J^T (J J^T + lambda^2 I)^-1 e (m,3,n), (m,3)."""
    JJt = np.einsum("mij,mkj->mik", J, J)
    lam2 = 1e-14 * np.trace(JJt, axis1=1, axis2=2) + 1e-300
    if damping is not None:
        lam2 = lam2 + damping
    A = JJt + lam2[:, None, None] * np.eye(J.shape[1])
    y = np.linalg.solve(A, e[..., None])[..., 0]
    return np.einsum("mij,mi->mj", J, y)


def _dls_batch(chain, lo, hi, X, Q0, iters=60):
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


def _starts(lo, hi, k, rng_seed=12345):
    """k deterministic, spread starts within the limits (revolute unbounded -> +-pi)."""
    lo_ = np.where(np.isfinite(lo), lo, -np.pi)
    hi_ = np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(rng_seed)
    return lo_ + rng.random((k, lo.size)) * (hi_ - lo_)


# ---------------------------------------------------------------- leg IK: one path

def _leg_ik_candidates(kin: LegSet, leg: int, X: np.ndarray, S: np.ndarray, method: str,
                       all_branches: bool):
    """Candidate solutions of leg ``leg`` for targets X (m,3) from seeds S (m,n).

    Returns candidates (m,c,n), valid (m,c) (a solution within the limits),
    error (m,c) (leg-end error, m) and status (m,) (:class:`Status`: OK if any
    candidate is valid). Closed form: the (up to) 4 Paden-Kahan branches.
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
    if geo is not None:
        B, real4 = _closed_form_branches(geo, X)                       # (m,4,3)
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
                     all_branches: bool):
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


def _seeds(kin: LegSet, leg: int, m: int, seeds) -> np.ndarray:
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
    return cands[np.arange(cands.shape[0]), pick]


def leg_ik_newton(robot: LegsLike, leg: int, point, seed, iters: int = 8) -> tuple[np.ndarray, bool]:
    """Inverse kinematics of leg ``leg`` by Newton steps from a ``seed`` close to a solution
    (a model's home joints on a slightly corrected copy of it): ``(q, ok)``, ok when the leg
    end is within SOLVED_TOL of ``point`` and q within the limits. Converges quadratically,
    to the solution next to the seed; the general :func:`leg_ik_batch` costs several times more."""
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


def leg_ik_batch(robot: LegsLike, leg: int, points, seeds=None, method: str = "auto"):
    """Inverse kinematics of leg ``leg`` for many leg-end points (sec. 3.3), vectorised.

    ``points`` (m,3) in the base frame, ``seeds`` (m,n) or (n,) or None. Returns
    ``Q`` (m,n) and ``ok`` (m,). Closed form (Paden-Kahan subproblems 3 then 2) for
    RRR legs with two consecutive intersecting axes; the branch nearest the seed
    (nearest q = 0 without a seed) among those within the joint limits. Otherwise
    (``method='dls'`` or any other leg) damped least squares from the seed (or
    from q = 0 clipped to the limits, then from spread restarts where that fails).
    Rows with ok=False hold the best iterate found.
    """
    kin = as_legs(robot)
    X = np.atleast_2d(np.asarray(points, dtype=float))
    S = _seeds(kin, leg, X.shape[0], seeds)
    cands, valid, err, status = _leg_ik_candidates(kin, leg, X, S, method, all_branches=False)
    return _nearest(cands, valid, err, S), status == Status.OK


def leg_ik(robot: LegsLike, leg: int, point, seed=None, method: str = "auto") -> IKResult:
    """Inverse kinematics of one leg: the joints that put its end at ``point`` (base frame).

    Returns an :class:`IKResult`; ``branches`` lists every real solution within the
    joint limits (closed form: up to 4, Paden-Kahan subproblem 3 gives two values
    of the joint opposite the intersecting pair, subproblem 2 two more each; DLS:
    the distinct solutions reached from the seed and 12 spread starts). ``q`` is
    the branch nearest ``seed`` (nearest 0 without one). Unreachable -> ok=False.

    Example (paper robot): leg 0's end 0.33 m straight above its first joint's
    origin O_1 (the level, yaw-0 platform at z = 0.42 m) needs the elbow
    q_13 = pi/6, since |p - O_1| = 0.33 sqrt(2 - 2 sin q_13); the other elbow,
    5 pi/6, is outside the +-2.6 rad limit.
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


def leg_branches_batch(robot: LegsLike, leg: int, points, method: str = "auto") -> list[list[np.ndarray]]:
    """Every solution within the joint limits of leg ``leg`` for each of the points (m,3):
    per point the list ``leg_ik(robot, leg, point).branches`` gives (seed q = 0), in one
    batch instead of m calls."""
    kin = as_legs(robot)
    X = np.atleast_2d(np.asarray(points, dtype=float))
    S = _seeds(kin, leg, X.shape[0], None)
    cands, valid, _, _ = _leg_ik_candidates(kin, leg, X, S, method, all_branches=True)
    return [_distinct(cands[r][valid[r]]) for r in range(X.shape[0])]


def _distinct(Q, tol=1e-7):
    out = []
    for q in Q:
        if all(np.max(np.abs(q - o)) > tol for o in out):
            out.append(q.copy())
    return out


# ---------------------------------------------------------------- platform IK

def platform_ik_batch(robot: LegsLike, poses, seeds=None) -> tuple[np.ndarray, np.ndarray]:
    """Inverse kinematics for many platform poses (m,4,4): joints (m,N), ok (m,).

    Each leg is solved on its own for its anchor T_B,A p''_i (eq. 11); the robot's
    solution exists iff every leg's does (sec. 3.3). ``seeds`` (m,N) or (N,) pick
    the branches (default: the working mode's home joints, so the solutions are
    in the machine's working mode)."""
    kin = as_legs(robot)
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    m = poses.shape[0]
    if seeds is None:
        seeds = working_mode(robot).home_joints
    seeds = np.broadcast_to(np.asarray(seeds, dtype=float), (m, len(kin.joint_names)))
    P = anchors_in_base(kin, poses)
    out = np.empty((m, len(kin.joint_names)))
    ok = np.ones(m, dtype=bool)
    for i, sl in enumerate(kin.joint_slices):
        Q, oki = leg_ik_batch(kin, i, P[:, i], seeds[:, sl])
        out[:, sl] = Q
        ok &= oki
    return out, ok


def platform_ik(robot: LegsLike, T_BA, seed_joints=None) -> PlatformIKResult:
    """Inverse kinematics for one platform pose T_B,A (4x4): all joints, per-leg results
    (seeded by the working mode's home joints by default)."""
    kin = as_legs(robot)
    T = np.asarray(T_BA, dtype=float)
    if seed_joints is None:
        seed_joints = working_mode(robot).home_joints
    seed_joints = np.asarray(seed_joints, dtype=float)
    P = anchors_in_base(kin, T[None])[0]
    legs = [leg_ik(kin, i, P[i], seed_joints[sl]) for i, sl in enumerate(kin.joint_slices)]
    joints = np.concatenate([r.q for r in legs])
    bad = [r.reason for r in legs if not r.ok]
    return PlatformIKResult(joints=joints, ok=not bad, reason="; ".join(bad), legs=legs)
