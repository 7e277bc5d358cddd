"""Kinematics of three-legged modular parallel robots: IK, forward displacement, workspace.

Seed paper, section 3. Each leg i is a serial chain in local POE form (eq. 7-8)
from the base B to its leg end A_i,

    p_i(q_i) = T_B,i1(0) e^{s_i1 q_i1} ... T_i(n-1),in(0) e^{s_in q_in} p'_i        (8)

and the platform pose T_B,A puts the anchors at p_i = T_B,A p''_i (eq. 11). The
loops close when each leg end meets its anchor (a spherical joint).

* Inverse kinematics (sec. 3.3) is solved leg by leg: Paden-Kahan subproblems
  where two consecutive revolute axes intersect (the paper's RRR legs), damped
  least squares on the POE leg Jacobian for any other leg.
* Forward displacement (sec. 3.2): sensor-based (all joints known: fit the
  platform frame to the leg ends) and numerical (active joints known: Newton on
  the leg-end distances, eq. 9-10, then the sensor-based fit).
* Workspace: a home pose found automatically, random reachable poses around
  it, and the condition number of the actuation Jacobian as a singularity
  measure.

Everything works on any :class:`~modular_pkm.robot.Robot` (any URDF + sidecar
that loads), through the legs' POE chains (``Leg.chain``); the POE Jacobians
are checked against Pinocchio's frame and constraint Jacobians in the tests.
The batch functions are numpy-vectorised over poses. Units are SI (m, rad).
"""
from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass, field

import numpy as np

from . import poe
from .errors import UserError

__all__ = [
    "IKResult", "PlatformIKResult", "FDResult",
    "leg_limits", "leg_points_jacobians", "leg_ik", "leg_ik_batch",
    "platform_ik", "platform_ik_batch",
    "fit_platform", "anchors_with_distances", "sensor_forward_displacement", "sensor_forward_displacement_batch",
    "distance_jacobian", "forward_displacement", "forward_displacement_batch",
    "actuation_jacobian", "actuation_condition", "actuation_condition_batch",
    "home_pose", "sample_poses",
]

_TWO_PI = 2.0 * np.pi
#: a leg-end position error below this (m) counts as a solution
SOLVED_TOL = 1e-9
#: Newton stops iterating a pose once its largest distance error is below this (m)
NEWTON_TOL = 1e-13
#: a leg Jacobian whose normalised determinant is below this is singular
SINGULAR_TOL = 1e-6


# =============================================================== results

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


@dataclass
class FDResult:
    """Numerical forward displacement for one set of active joints.

    ``joints`` (N,) all joints (``robot.joint_names`` order), ``T_BA`` the platform
    pose, ``ok``, ``iterations`` (Newton steps), ``residual`` (largest leg-end
    distance error, m) and ``reason`` (why not ok: no convergence, another branch,
    folded self-motion / singular leg, passive joint out of limits)."""

    joints: np.ndarray
    T_BA: np.ndarray
    ok: bool
    iterations: int
    residual: float
    reason: str = ""


# =============================================================== leg kinematics

def leg_limits(robot, leg: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper joint limits (n,) of leg ``leg`` from Pinocchio's model."""
    L = robot.legs[leg]
    return (np.asarray(robot.model.lowerPositionLimit)[L.idx_q].astype(float),
            np.asarray(robot.model.upperPositionLimit)[L.idx_q].astype(float))


def leg_points_jacobians(chain: poe.Chain, Q) -> tuple[np.ndarray, np.ndarray]:
    """Leg-end points p (m,3) of eq. (8) and their Jacobians dp/dq (m,3,n), batched.

    With T_B,j(q) = prod_{k<=j} T_k-1,k(0) e^{s_k q_k} = (R_j, o_j), the twist of
    joint j seen in the base is Ad_{T_B,j} s_j, so column j is

        dp/dq_j = (R_j w_j) x (p - o_j) + R_j v_j

    (revolute: w x r; prismatic: the axis R_j v_j). Example: one revolute joint
    about z with p' = (1, 0, 0) and q = pi/2 gives p = (0, 1, 0), dp/dq = (-1, 0, 0).
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    m, n = Q.shape
    Ts = poe.chain_frames_batch(chain, Q)[1:]       # T_B,j for j = 1..n, (n, m, 4, 4)
    T = Ts[-1]
    p = T[:, :3, :3] @ chain.tip[:3, 3] + T[:, :3, 3]
    J = np.empty((m, 3, n))
    for j, Tj in enumerate(Ts):
        R, o = Tj[:, :3, :3], Tj[:, :3, 3]
        J[:, :, j] = _cross(R @ chain.twists[j, 3:], p - o) + R @ chain.twists[j, :3]
    return p, J


def _cross(a, b):
    """Row-wise cross product of (...,3) arrays (cheaper than np.cross for small rows)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _wrap_into_limits(Q, lo, hi, revolute):
    """Shift revolute angles by multiples of 2 pi towards the middle of their limits
    (never clipped); returns (Q', inside (m,): all joints within limits)."""
    Q = np.array(Q, dtype=float)
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    k = np.where(revolute, np.round((Q - mid) / _TWO_PI), 0.0)
    Q = Q - k * _TWO_PI
    eps = 1e-12
    inside = np.all((Q >= lo - eps) & (Q <= hi + eps), axis=-1)
    return Q, inside


# ---------------------------------------------------------------- Paden-Kahan

def _rotate_points(w, r, theta, x):
    """Points x (...,3) rotated by theta (...) about the axis (w, through r): Rodrigues."""
    u = x - r
    c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
    return r + c * u + s * np.cross(w, u) + (1.0 - c) * (u @ w)[..., None] * w


def _pk1(w, r, p, q):
    """Paden-Kahan subproblem 1: theta with e^{xi theta} p = q (xi: unit axis w through r).

    theta = atan2(w . (u' x v'), u' . v') with u', v' the parts of p - r and q - r
    normal to w (Murray, Li & Sastry 1994, sec. 3.2)."""
    u, v = p - r, q - r
    up = u - (u @ w)[..., None] * w
    vp = v - (v @ w)[..., None] * w
    return np.arctan2(np.cross(up, vp) @ w, np.sum(up * vp, axis=-1))


def _pk2(w1, w2, r, p, q):
    """Paden-Kahan subproblem 2: e^{xi1 t1} e^{xi2 t2} p = q, axes w1, w2 meeting at r.

    The intermediate point c = e^{xi2 t2} p = e^{-xi1 t1} q is r + a w1 + b w2 +
    g (w1 x w2) with a + b w12 = w1.v, a w12 + b = w2.u (u = p - r, v = q - r)
    and g^2 = (|u|^2 - a^2 - b^2 - 2ab w12) / |w1 x w2|^2. Returns t1, t2 (m,2)
    and ok (m,) (g^2 >= 0, i.e. the two circles meet).
    """
    u, v = p - r, q - r
    c12 = float(w1 @ w2)
    den = c12 * c12 - 1.0
    a = (c12 * (u @ w2) - v @ w1) / den
    b = (c12 * (v @ w1) - u @ w2) / den
    w12 = np.cross(w1, w2)
    g2 = (np.sum(u * u, axis=-1) - a * a - b * b - 2.0 * a * b * c12) / float(w12 @ w12)
    scale = np.maximum(np.sum(u * u, axis=-1), 1e-300)
    ok = g2 >= -1e-10 * scale
    g = np.sqrt(np.maximum(g2, 0.0))
    t1 = np.empty(g.shape + (2,))
    t2 = np.empty(g.shape + (2,))
    for k, sgn in enumerate((1.0, -1.0)):
        c = r + a[..., None] * w1 + b[..., None] * w2 + (sgn * g)[..., None] * w12
        t2[..., k] = _pk1(w2, r, p, c)
        t1[..., k] = _pk1(w1, r, c, q)
    return t1, t2, ok


def _pk3(w, r, p, q, delta):
    """Paden-Kahan subproblem 3: theta with |e^{xi theta} p - q| = delta (xi: axis w through r).

    theta = theta0 +- acos((|u'|^2 + |v'|^2 - delta'^2) / (2 |u'| |v'|)),
    delta'^2 = delta^2 - (w.(p - q))^2. Returns theta (m,2) and ok (m,)."""
    u, v = p - r, q - r
    up = u - (u @ w)[..., None] * w
    vp = v - (v @ w)[..., None] * w
    nu, nv = np.linalg.norm(up, axis=-1), np.linalg.norm(vp, axis=-1)
    th0 = np.arctan2(np.cross(up, vp) @ w, np.sum(up * vp, axis=-1))
    d2 = delta ** 2 - ((p - q) @ w) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        c = (nu * nu + nv * nv - d2) / (2.0 * nu * nv)
    ok = np.isfinite(c) & (np.abs(c) <= 1.0 + 1e-10) & (nu > 1e-12) & (nv > 1e-12)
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
    p0 = T[:3, :3] @ chain.tip[:3, 3] + T[:3, 3]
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


_GEOMETRY = weakref.WeakKeyDictionary()


def _closed_form_geometry(chain: poe.Chain):
    """How a leg's IK is solved: ``('A', ...)`` axes 1, 2 meet (paper RRR legs),
    ``('B', ...)`` axes 2, 3 meet, or None (damped least squares)."""
    if chain in _GEOMETRY:
        return _GEOMETRY[chain]
    geo = None
    if chain.n == 3 and all(t == "revolute" for t in chain.joint_types) \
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
        th3, ok3 = _pk3(w[2], r[2], np.broadcast_to(p0, X.shape), np.broadcast_to(c, X.shape),
                        np.linalg.norm(X - c, axis=1))
        for a in range(2):
            p3 = _rotate_points(w[2], r[2], th3[:, a], np.broadcast_to(p0, X.shape))
            t1, t2, ok2 = _pk2(w[0], w[1], c, p3, X)        # e^{xi1 q1} e^{xi2 q2} p3 = X
            for b in range(2):
                k = 2 * a + b
                Q[:, k] = np.stack([t1[:, b], t2[:, b], th3[:, a]], axis=1)
                ok[:, k] = ok3 & ok2
    else:
        # joints 2, 3 keep |.-c|: |e^{-xi1 q1} X - c| = |p0 - c|  (subproblem 3 on -q1)
        th1, ok1 = _pk3(w[0], r[0], X, np.broadcast_to(c, X.shape),
                        np.full(m, np.linalg.norm(p0 - c)))
        for a in range(2):
            x1 = _rotate_points(w[0], r[0], th1[:, a], X)   # = e^{-xi1 q1} X
            t2, t3, ok2 = _pk2(w[1], w[2], c, np.broadcast_to(p0, X.shape), x1)
            for b in range(2):
                k = 2 * a + b
                Q[:, k] = np.stack([-th1[:, a], t2[:, b], t3[:, b]], axis=1)
                ok[:, k] = ok1 & ok2
    return Q, ok


# ---------------------------------------------------------------- damped least squares

def _newton_polish(chain, Q, X, tol=1e-13):
    """One Newton step dq = J^+ (X - p) on the POE chain for the rows whose leg end is
    more than ``tol`` off (batched); returns Q, |error| (m,)."""
    Q = np.array(Q, dtype=float)
    err = np.linalg.norm(X - poe.chain_points(chain, Q), axis=1)
    idx = np.nonzero(err > tol)[0]
    if idx.size:
        p, J = leg_points_jacobians(chain, Q[idx])
        Q[idx] += _lstsq_batch(J, X[idx] - p)
        err[idx] = np.linalg.norm(X[idx] - poe.chain_points(chain, Q[idx]), axis=1)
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
    cap = np.where(np.array([t == "prismatic" for t in chain.joint_types]), 0.05, 0.3)
    active = np.ones(Q.shape[0], dtype=bool)
    err = np.full(Q.shape[0], np.inf)
    for it in range(iters):
        idx = np.nonzero(active)[0]
        if idx.size == 0:
            break
        p, J = leg_points_jacobians(chain, Q[idx])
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


# ---------------------------------------------------------------- leg IK (public)

def leg_ik_batch(robot, leg: int, points, seeds=None, method: str = "auto"):
    """Inverse kinematics of leg ``leg`` for many leg-end points (sec. 3.3), vectorised.

    ``points`` (m,3) in the base frame, ``seeds`` (m,n) or (n,) or None. Returns
    ``Q`` (m,n) and ``ok`` (m,). Closed form (Paden-Kahan subproblems 3 then 2) for
    RRR legs with two consecutive intersecting axes; the branch nearest the seed
    (nearest q = 0 without a seed) among those within the joint limits. Otherwise
    (``method='dls'`` or any other leg) damped least squares from the seed (or
    from q = 0 clipped to the limits, then from spread restarts where that fails).
    Rows with ok=False hold the best iterate found.
    """
    Q, ok, _ = _leg_ik_core(robot, leg, points, seeds, method)
    return Q, ok


def _leg_ik_core(robot, leg, points, seeds, method):
    """(Q (m,n), ok (m,), code (m,)): code 0 ok, 1 out of reach, 2 outside limits, 3 no convergence."""
    L = robot.legs[leg]
    chain = L.chain
    X = np.atleast_2d(np.asarray(points, dtype=float))
    m, n = X.shape[0], chain.n
    lo, hi = leg_limits(robot, leg)
    revolute = np.array([t == "revolute" for t in chain.joint_types])
    seeds_given = seeds is not None
    if seeds_given:
        S = np.broadcast_to(np.asarray(seeds, dtype=float), (m, n))
    else:
        S = np.broadcast_to(np.clip(np.zeros(n), lo, hi), (m, n))
    code = np.zeros(m, dtype=int)
    geo = _closed_form_geometry(chain) if method in ("auto", "closed") else None
    if method == "closed" and geo is None:
        raise ValueError(f"leg {L.name} has no closed-form inverse kinematics")
    if geo is not None:
        B, okb = _closed_form_branches(geo, X)                       # (m,4,3)
        real = okb.any(axis=1)
        B, inside = _wrap_into_limits(B, lo, hi, revolute)
        okb &= inside
        Bf = B.reshape(-1, n)
        Bf, err = _newton_polish(chain, Bf, np.repeat(X, 4, axis=0))
        okb &= (err < SOLVED_TOL).reshape(m, 4)
        B = Bf.reshape(m, 4, n)
        dist = np.where(okb, np.sum((B - S[:, None, :]) ** 2, axis=2), np.inf)
        pick = np.argmin(dist, axis=1)
        Q = B[np.arange(m), pick]
        ok = okb[np.arange(m), pick]
        code[~ok] = np.where(real[~ok], 2, 1)
        return Q, ok, code
    Q, err = _dls_batch(chain, lo, hi, X, S)
    ok = err < SOLVED_TOL
    if not seeds_given or not ok.all():
        for start in _starts(lo, hi, 4):
            bad = np.nonzero(~ok)[0]
            if bad.size == 0:
                break
            Qb, eb = _dls_batch(chain, lo, hi, X[bad], np.broadcast_to(start, (bad.size, n)))
            better = eb < err[bad]
            Q[bad[better]], err[bad[better]] = Qb[better], eb[better]
            ok = err < SOLVED_TOL
    Q, inside = _wrap_into_limits(Q, lo, hi, revolute)
    ok &= inside
    code[~ok] = 3
    return Q, ok, code


def leg_ik(robot, leg: int, point, seed=None, method: str = "auto") -> IKResult:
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
    L = robot.legs[leg]
    X = np.asarray(point, dtype=float).reshape(1, 3)
    lo, hi = leg_limits(robot, leg)
    revolute = np.array([t == "revolute" for t in L.chain.joint_types])
    geo = _closed_form_geometry(L.chain) if method in ("auto", "closed") else None
    if geo is not None:
        B, okb = _closed_form_branches(geo, X)
        B, inside = _wrap_into_limits(B[0], lo, hi, revolute)
        Bp, err = _newton_polish(L.chain, B, np.repeat(X, 4, axis=0))
        good = okb[0] & inside & (err < SOLVED_TOL)
        branches = _distinct(Bp[good])
    else:
        starts = [np.clip(np.zeros(L.n), lo, hi) if seed is None else np.asarray(seed, dtype=float)]
        starts = np.vstack([starts, _starts(lo, hi, 12)])
        Qs, err = _dls_batch(L.chain, lo, hi, np.repeat(X, len(starts), axis=0), starts)
        Qs, inside = _wrap_into_limits(Qs, lo, hi, revolute)
        branches = _distinct(Qs[(err < SOLVED_TOL) & inside])
    if not branches:
        Q, _, code = _leg_ik_core(robot, leg, X, seed, method)
        why = {1: "out of reach", 2: "no solution within the joint limits",
               3: "damped least squares did not converge (out of reach?)"}.get(int(code[0]), "no solution")
        reason = f"leg {L.name}: point ({X[0, 0]:.6g}, {X[0, 1]:.6g}, {X[0, 2]:.6g}) m: {why}"
        return IKResult(q=Q[0], ok=False, reason=reason, branches=[])
    ref = np.zeros(L.n) if seed is None else np.asarray(seed, dtype=float)
    q = min(branches, key=lambda b: float(np.sum((b - ref) ** 2)))
    return IKResult(q=q.copy(), ok=True, reason="", branches=branches)


def _distinct(Q, tol=1e-7):
    out = []
    for q in Q:
        if all(np.max(np.abs(q - o)) > tol for o in out):
            out.append(q.copy())
    return out


# ---------------------------------------------------------------- platform IK

def _anchors_in_base(robot, poses):
    """(m,k,3) anchors p_i = T_B,A p''_i (eq. 11) for poses (m,4,4)."""
    poses = np.asarray(poses, dtype=float)
    return np.einsum("mij,kj->mki", poses[:, :3, :3], robot.anchor_points) + poses[:, None, :3, 3]


def platform_ik_batch(robot, poses, seeds=None):
    """Inverse kinematics for many platform poses (m,4,4): joints (m,N), ok (m,).

    Each leg is solved on its own for its anchor T_B,A p''_i (eq. 11); the robot's
    solution exists iff every leg's does (sec. 3.3). ``seeds`` (m,N) or (N,) pick
    the branches (default: the home pose's joints)."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    m = poses.shape[0]
    if seeds is None:
        seeds = home_pose(robot)[1]
    seeds = np.broadcast_to(np.asarray(seeds, dtype=float), (m, len(robot.joint_names)))
    P = _anchors_in_base(robot, poses)
    out = np.empty((m, len(robot.joint_names)))
    ok = np.ones(m, dtype=bool)
    for i, sl in enumerate(robot.joint_slices):
        Q, oki = leg_ik_batch(robot, i, P[:, i], seeds[:, sl])
        out[:, sl] = Q
        ok &= oki
    return out, ok


def platform_ik(robot, T_BA, seed_joints=None) -> PlatformIKResult:
    """Inverse kinematics for one platform pose T_B,A (4x4): all joints, per-leg results."""
    T = np.asarray(T_BA, dtype=float)
    if seed_joints is None:
        seed_joints = home_pose(robot)[1]
    seed_joints = np.asarray(seed_joints, dtype=float)
    P = _anchors_in_base(robot, T[None])[0]
    legs = [leg_ik(robot, i, P[i], seed_joints[sl]) for i, sl in enumerate(robot.joint_slices)]
    joints = np.concatenate([r.q for r in legs])
    bad = [r.reason for r in legs if not r.ok]
    return PlatformIKResult(joints=joints, ok=not bad, reason="; ".join(bad), legs=legs)


# =============================================================== forward displacement

def fit_platform(anchors, points):
    """Least-squares rigid fit (Kabsch): T_B,A minimising sum |T p''_i - p_i|^2, batched.

    ``anchors`` (k,3) p''_i in the platform frame, ``points`` (m,k,3) leg ends in the
    base. With H = sum (p''_i - c'')(p_i - c)^T = U S V^T, R = V diag(1,1,det(V U^T)) U^T
    and t = c - R c''. Returns poses (m,4,4) and the RMS fit residual (m,) in m."""
    A = np.asarray(anchors, dtype=float)
    P = np.asarray(points, dtype=float)
    ca, cp = A.mean(axis=0), P.mean(axis=1)
    H = np.einsum("ki,mkj->mij", A - ca, P - cp[:, None, :])
    U, _, Vt = np.linalg.svd(H)
    V = np.swapaxes(Vt, 1, 2)
    d = np.sign(np.linalg.det(V @ np.swapaxes(U, 1, 2)))
    d[d == 0] = 1.0
    D = np.zeros((len(d), 3, 3))
    D[:, 0, 0] = D[:, 1, 1] = 1.0
    D[:, 2, 2] = d
    R = V @ D @ np.swapaxes(U, 1, 2)
    t = cp - R @ ca
    T = np.zeros((len(d), 4, 4))
    T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R, t, 1.0
    fit = np.einsum("mij,kj->mki", R, A) + t[:, None, :]
    rms = np.sqrt(np.mean(np.sum((fit - P) ** 2, axis=2), axis=1))
    return T, rms


def anchors_with_distances(nominal, sides) -> np.ndarray:
    """Three anchors (3,3) whose distances are ``sides`` = (a_12, a_23, a_31), as close as
    possible to the ``nominal`` anchors: the triangle with those sides (law of cosines)
    placed by the least-squares rigid fit (:func:`fit_platform`, no scaling), which
    minimises sum |p_i - p_i^0|^2 over all such triangles. For an equilateral nominal and
    equal sides this is the nominal triangle scaled about its centroid.
    UserError if the sides do not form a triangle."""
    a12, a23, a31 = (float(x) for x in sides)
    x = (a12 ** 2 + a31 ** 2 - a23 ** 2) / (2.0 * a12) if a12 > 0 else 0.0
    y2 = a31 ** 2 - x ** 2
    if not (a12 > 0 and y2 > 0):
        raise UserError(f"anchor distances {a12:.6f}, {a23:.6f}, {a31:.6f} m do not form a triangle")
    tri = np.array([[0.0, 0.0, 0.0], [a12, 0.0, 0.0], [x, np.sqrt(y2), 0.0]])
    T, _ = fit_platform(tri, np.asarray(nominal, dtype=float)[None])
    return tri @ T[0, :3, :3].T + T[0, :3, 3]


def _leg_ends(robot, joints):
    """(m,k,3) leg ends p_i (eq. 8) for joint vectors (m,N)."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    return np.stack([poe.chain_points(L.chain, joints[:, sl])
                     for L, sl in zip(robot.legs, robot.joint_slices)], axis=1)


def sensor_forward_displacement_batch(robot, joints):
    """Sensor-based forward displacement (sec. 3.2.1) for joints (m,N): poses (m,4,4), RMS (m,)."""
    return fit_platform(robot.anchor_points, _leg_ends(robot, joints))


def sensor_forward_displacement(robot, joints):
    """Sensor-based forward displacement (sec. 3.2.1): all joints known.

    Each leg end p_i follows from eq. (8); the platform frame is the least-squares
    rigid fit of the anchors p''_i onto them (:func:`fit_platform`). Returns
    (T_B,A (4,4), residual_m: the RMS distance of the fitted anchors from the leg
    ends, 0 for consistent readings)."""
    T, rms = sensor_forward_displacement_batch(robot, np.asarray(joints, dtype=float)[None])
    return T[0], float(rms[0])


def _pairs(k):
    """Leg pairs whose distances close the loops: (1,2), (2,3), (3,1) for three legs."""
    if k == 3:
        return [(0, 1), (1, 2), (2, 0)]
    return list(itertools.combinations(range(k), 2))


def _index_sets(robot):
    """Positions of the active and passive joints in a full joint vector, and per leg."""
    mask = robot.active_mask
    leg_pas = [np.flatnonzero(~mask[sl]) for sl in robot.joint_slices]
    return np.flatnonzero(mask), np.flatnonzero(~mask), leg_pas


def distance_jacobian(robot, joints):
    """Leg-end distances a (m,P) and J_f = da/dq_passive (m,P,n_p) of eq. (9), batched.

    a_ab = |p_a - p_b|; with u = (p_a - p_b)/a_ab the row of pair (a,b) is
    u^T dp_a/dq (leg a's passive columns) and -u^T dp_b/dq (leg b's). Also returns
    the leg Jacobians (list of (m,3,n_i)) and leg ends (m,k,3)."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    m = joints.shape[0]
    _, pas, leg_pas = _index_sets(robot)
    pts, jacs = [], []
    for L, sl in zip(robot.legs, robot.joint_slices):
        p, J = leg_points_jacobians(L.chain, joints[:, sl])
        pts.append(p)
        jacs.append(J)
    pairs = _pairs(len(robot.legs))
    col0 = np.cumsum([0] + [len(lp) for lp in leg_pas])
    a = np.empty((m, len(pairs)))
    Jf = np.zeros((m, len(pairs), len(pas)))
    for r, (ia, ib) in enumerate(pairs):
        d = pts[ia] - pts[ib]
        a[:, r] = np.linalg.norm(d, axis=1)
        u = d / a[:, r, None]
        Jf[:, r, col0[ia]:col0[ia + 1]] += np.einsum("mi,mij->mj", u, jacs[ia][:, :, leg_pas[ia]])
        Jf[:, r, col0[ib]:col0[ib + 1]] -= np.einsum("mi,mij->mj", u, jacs[ib][:, :, leg_pas[ib]])
    return a, Jf, jacs, np.stack(pts, axis=1)


def _target_distances(robot):
    A = robot.anchor_points
    return np.array([np.linalg.norm(A[a] - A[b]) for a, b in _pairs(len(robot.legs))])


def _normalised_det(J):
    """|det J| / prod |columns| in [0, 1] (Hadamard), signed: 0 at a singularity."""
    norms = np.prod(np.linalg.norm(J, axis=-2), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norms > 0, np.linalg.det(J) / norms, 0.0)


def _branch_state(robot, jacs, Jf):
    """Signs that label the assembly branch: det of each square leg Jacobian and of
    J_f (when square), plus per-leg singularity flags (folded, singular)."""
    signs, folded, singular = [], [], []
    for L, J in zip(robot.legs, jacs):
        act = np.array(L.active, dtype=bool)
        full = np.max(np.linalg.norm(J, axis=1), axis=1)
        if act.any():
            folded.append(np.min(np.linalg.norm(J[:, :, act], axis=1), axis=1) < SINGULAR_TOL * np.maximum(full, 1e-300))
        else:
            folded.append(np.zeros(J.shape[0], dtype=bool))
        if J.shape[1] == J.shape[2]:
            nd = _normalised_det(J)
            signs.append(np.sign(nd))
            singular.append(np.abs(nd) < SINGULAR_TOL)
        else:
            s = np.linalg.svd(J, compute_uv=False)
            singular.append(s[:, -1] < SINGULAR_TOL * s[:, 0])
    if Jf.shape[1] == Jf.shape[2]:
        signs.append(np.sign(_normalised_det(Jf)))
    return (np.stack(signs, axis=1) if signs else np.zeros((Jf.shape[0], 0)),
            np.stack(folded, axis=1), np.stack(singular, axis=1))


FD_REASONS = {
    1: "Newton iteration did not converge (no assembly for these active joints, or a bad guess)",
    2: "converged to another assembly branch than the guess's",
    3: "converged to the folded self-motion (a leg end on its active joints' axes)",
    4: "converged to a singular leg configuration",
    5: "a passive joint is outside its limits at the solution",
}


def _fd_core(robot, active, guesses, max_iter=40, step_cap=0.3):
    """Batched Newton on the leg-end distances (eq. 9-10) for the passive joints.

    q_p <- q_p + J_f^-1 (a0 - a(q)), steps capped at ``step_cap`` rad (m for
    prismatic / 6), from the guesses' passive joints. Returns joints (m,N), poses,
    code (m,) (0 ok, see FD_REASONS), iterations (m,), residual (m,)."""
    act, pas, _ = _index_sets(robot)
    active = np.atleast_2d(np.asarray(active, dtype=float))
    m = active.shape[0]
    N = len(robot.joint_names)
    if active.shape[1] != len(act):
        raise ValueError(f"{len(act)} active joints expected, got {active.shape[1]}")
    if guesses is None:
        guesses = home_pose(robot)[1]
    G = np.array(np.broadcast_to(np.asarray(guesses, dtype=float), (m, N)))
    _, Jf0, jacs0, _ = distance_jacobian(robot, G)
    sig0, _, _ = _branch_state(robot, jacs0, Jf0)
    X = G.copy()
    X[:, act] = active
    a0 = _target_distances(robot)
    types = [t for L in robot.legs for t in L.chain.joint_types]
    cap = np.array([step_cap if types[i] == "revolute" else step_cap / 6 for i in pas])
    iters = np.zeros(m, dtype=int)
    resid = np.full(m, np.inf)
    live = np.ones(m, dtype=bool)
    for it in range(max_iter + 1):
        idx = np.nonzero(live)[0]
        if idx.size == 0:
            break
        a, Jf, _, _ = distance_jacobian(robot, X[idx])
        e = a0 - a
        resid[idx] = np.max(np.abs(e), axis=1)
        done = ~(resid[idx] >= NEWTON_TOL)         # also stops NaN rows
        live[idx[done]] = False
        idx, Jf, e = idx[~done], Jf[~done], e[~done]
        if idx.size == 0 or it == max_iter:
            break
        if Jf.shape[1] == Jf.shape[2]:
            JtJ = Jf + 1e-300 * np.eye(Jf.shape[1])
            try:
                dq = np.linalg.solve(JtJ, e[..., None])[..., 0]
            except np.linalg.LinAlgError:
                dq = _lstsq_normal(Jf, e)
        else:
            dq = _lstsq_normal(Jf, e)
        s = np.max(np.abs(dq) / cap, axis=1)
        dq = dq / np.maximum(np.nan_to_num(s, nan=1.0), 1.0)[:, None]
        X[idx[:, None], pas[None, :]] += dq
        iters[idx] += 1
    code = np.where(resid < SOLVED_TOL, 0, 1)
    # wrap the passive joints into their limits
    lo = np.concatenate([leg_limits(robot, i)[0] for i in range(len(robot.legs))])
    hi = np.concatenate([leg_limits(robot, i)[1] for i in range(len(robot.legs))])
    revolute = np.array([t == "revolute" for t in types])
    X, inside = _wrap_into_limits(X, lo, hi, revolute)
    _, Jf1, jacs1, pts = distance_jacobian(robot, X)
    sig1, folded, singular = _branch_state(robot, jacs1, Jf1)
    ok0 = code == 0
    code[ok0 & ~inside] = 5
    code[ok0 & singular.any(axis=1)] = 4
    code[ok0 & folded.any(axis=1)] = 3
    code[ok0 & np.any(sig1 != sig0, axis=1) & ~folded.any(axis=1) & ~singular.any(axis=1)] = 2
    poses, _ = fit_platform(robot.anchor_points, pts)
    return X, poses, code, iters, resid


def _lstsq_normal(J, e):
    JtJ = np.einsum("mij,mik->mjk", J, J)
    lam = 1e-14 * np.trace(JtJ, axis1=1, axis2=2)[:, None, None] + 1e-300
    return np.linalg.solve(JtJ + lam * np.eye(J.shape[2]), np.einsum("mij,mi->mj", J, e)[..., None])[..., 0]


def forward_displacement_batch(robot, active, guesses=None):
    """Numerical forward displacement for many active-joint sets, vectorised over poses.

    ``active`` (m, n_active) in ``robot.active_names`` order; ``guesses`` (m,N) or
    (N,) full joint vectors to start from (default: the home pose). Returns joints
    (m,N), platform poses (m,4,4) and ok (m,) (converged, on the guess's branch,
    not folded or singular, passive joints within limits). See
    :func:`forward_displacement` for the method."""
    X, poses, code, _, _ = _fd_core(robot, active, guesses)
    return X, poses, code == 0


def forward_displacement(robot, active, guess=None) -> FDResult:
    """Numerical forward displacement (sec. 3.2.2): active joints -> passive joints and T_B,A.

    The leg ends p_i(q) (eq. 8) must be as far apart as the anchors: for each
    leg pair, a_ab(q) = |p_a - p_b| = |p''_a - p''_b|. Newton's method on the
    passive joints, eq. (9)-(10):

        da = J_f dq,    q^(k+1) = q^(k) + J_f^-1 (a0 - a(q^(k)))

    with the analytic J_f of :func:`distance_jacobian` (POE leg Jacobians, equal
    to Pinocchio's frame Jacobians). Then the platform pose by the sensor-based
    fit. Starts from ``guess`` (a full joint vector: the previous pose) or the
    home pose; steps are capped so the iterate stays near its branch, and the
    result is checked: the signs of the leg Jacobians' and J_f's determinants
    must be those at the guess, no leg may be folded (its end on its active axes:
    the paper robot's q_i3 = pi/2 self-motion) or singular, and the passive
    joints must be within limits. Failure is reported in ``ok``/``reason``.
    """
    X, poses, code, iters, resid = _fd_core(robot, np.asarray(active, dtype=float)[None], guess)
    c = int(code[0])
    return FDResult(joints=X[0], T_BA=poses[0], ok=c == 0, iterations=int(iters[0]),
                    residual=float(resid[0]), reason=FD_REASONS.get(c, ""))


# =============================================================== actuation / singularity

def actuation_jacobian(robot, joints, poses=None):
    """K (m,6,n_active): active joint rates -> platform twist (v at A's origin, w; base frame).

    Each closure i asks the leg-end velocity to equal the anchor's:
    J_i,a qd_i,a + J_i,p qd_i,p = v - [r_i]x w, r_i = R p''_i. Collect the passive
    rates and the twist as unknowns, C [qd_p; t] = -B qd_a, so K = -(C^-1 B)[twist rows]
    (the passive joints eliminated through the closures). K is the inverse of the
    actuation Jacobian (twist -> active rates); both have the same condition
    number. Rows with C singular (the folded self-motion, a direct singularity)
    come back as NaN."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    m = joints.shape[0]
    if poses is None:
        poses, _ = sensor_forward_displacement_batch(robot, joints)
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    act, pas, leg_pas = _index_sets(robot)
    k = len(robot.legs)
    r = np.einsum("mij,kj->mki", poses[:, :3, :3], robot.anchor_points)
    C = np.zeros((m, 3 * k, len(pas) + 6))
    B = np.zeros((m, 3 * k, len(act)))
    ca = cp = 0
    for i, (L, sl) in enumerate(zip(robot.legs, robot.joint_slices)):
        _, J = leg_points_jacobians(L.chain, joints[:, sl])
        a_mask = np.array(L.active, dtype=bool)
        rows = slice(3 * i, 3 * i + 3)
        B[:, rows, ca:ca + a_mask.sum()] = J[:, :, a_mask]
        C[:, rows, cp:cp + (~a_mask).sum()] = J[:, :, ~a_mask]
        ca += a_mask.sum()
        cp += (~a_mask).sum()
        C[:, rows, len(pas):len(pas) + 3] = -np.eye(3)
        C[:, rows, len(pas) + 3:] = np.array([poe.skew(x) for x in r[:, i]])   # -(-[r]x)
    s = np.linalg.svd(C, compute_uv=False)
    bad = ~(s[:, -1] > 1e-12 * s[:, 0])
    C[bad] = np.eye(C.shape[1], C.shape[2])
    if C.shape[1] == C.shape[2]:
        Y = np.linalg.solve(C, B)
    else:
        Y = np.linalg.pinv(C) @ B
    K = -Y[:, len(pas):, :]
    K[bad] = np.nan
    return K


def _length_scale(robot):
    """RMS anchor radius about the platform origin (m): makes twists and rates commensurate."""
    return float(np.sqrt(np.mean(np.sum(robot.anchor_points ** 2, axis=1)))) or 1.0


def actuation_condition_batch(robot, joints, poses=None):
    """Condition numbers (m,) of the actuation Jacobian; inf at a singularity.

    Made dimensionless with the length L = RMS anchor radius: the twist as
    (v, L w), prismatic rates divided by L (revolute rates in rad/s)."""
    K = actuation_jacobian(robot, joints, poses)
    L = _length_scale(robot)
    K[:, 3:, :] *= L
    prism = np.array([t == "prismatic" for leg in robot.legs
                      for t, a in zip(leg.chain.joint_types, leg.active) if a])
    K[:, :, prism] *= L
    out = np.full(K.shape[0], np.inf)
    good = np.all(np.isfinite(K), axis=(1, 2))
    if good.any():
        s = np.linalg.svd(K[good], compute_uv=False)
        with np.errstate(divide="ignore"):
            out[good] = np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)
    return out


def actuation_condition(robot, joints) -> float:
    """Condition number sigma_max / sigma_min of the actuation Jacobian (a singularity
    measure: 1 is isotropic, inf singular), made dimensionless as in
    :func:`actuation_condition_batch` (twist at the platform origin). The pose
    comes from the sensor-based forward displacement of ``joints``."""
    return float(actuation_condition_batch(robot, np.asarray(joints, dtype=float)[None])[0])


# =============================================================== workspace

def _level_pose(robot, z, yaw=0.0):
    """Level platform poses (m,4,4): heights z (m,), yaw about the base z (m,) or scalar,
    the anchor centroid above the centroid of the legs' first joint frames."""
    mounts = np.array([L.chain.frames[0][:3, 3] for L in robot.legs]).mean(axis=0)
    z = np.atleast_1d(np.asarray(z, dtype=float))
    yaw = np.broadcast_to(np.asarray(yaw, dtype=float), z.shape)
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.broadcast_to(np.eye(4), (z.size, 4, 4)).copy()
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    ca = np.einsum("mij,j->mi", T[:, :3, :3], robot.anchor_points.mean(axis=0))
    T[:, 0, 3] = mounts[0] - ca[:, 0]
    T[:, 1, 3] = mounts[1] - ca[:, 1]
    T[:, 2, 3] = z - ca[:, 2]
    return T


def _reach(robot):
    """An upper bound on a leg's reach: the lengths along it plus prismatic strokes."""
    best = 0.0
    for i, L in enumerate(robot.legs):
        c = L.chain
        lo, hi = leg_limits(robot, i)
        length = sum(np.linalg.norm(f[:3, 3]) for f in c.frames[1:]) + np.linalg.norm(c.tip[:3, 3])
        for j, t in enumerate(c.joint_types):
            if t == "prismatic":
                length += np.nan_to_num(max(abs(lo[j]), abs(hi[j])), posinf=1.0)
        best = max(best, length)
    return best


def _all_legs_ok(robot, poses):
    P = _anchors_in_base(robot, poses)
    ok = np.ones(len(poses), dtype=bool)
    for i in range(len(robot.legs)):
        ok &= leg_ik_batch(robot, i, P[:, i])[1]
    return ok


def _longest_run(ok):
    """(first, last) index of the longest run of True in a 1-D bool array, or None."""
    best, start = None, None
    for k, good in enumerate(list(ok) + [False]):
        if good and start is None:
            start = k
        elif not good and start is not None:
            if best is None or k - start > best[1] - best[0] + 1:
                best = (start, k - 1)
            start = None
    return best


_HOMES: dict = {}


def home_pose(robot, n_grid: int = 61, yaw_deg=None):
    """The home pose: (T_B,A (4,4), joints (N,)), found automatically.

    The platform level (its z along the base z) with its anchor centroid above the
    centroid of the legs' first joint frames. For each yaw about the vertical in
    ``yaw_deg`` (default -60..60 deg, 5 deg steps): the height mid-way through
    the longest run of heights above the mounts (base z up) where every leg
    reaches its anchor within its joint limits (a grid of ``n_grid`` heights over
    the legs' reach, the ends refined by bisection), and there the best IK branch
    combination. The yaw and branches with the smallest :func:`actuation_condition`
    win (ties: smaller |yaw|, then positive). The yaw matters: the paper robot's
    yaw-0 level pose is a direct singularity for every height (each anchor lies in
    the plane of its leg normal to axis 1, so a yaw-and-heave twist moves the
    platform with the actives locked); its home is z = 0.39 m, yaw 40 deg.
    Cached per robot object. UserError if no level pose is reachable.
    """
    key = (id(robot), n_grid, None if yaw_deg is None else tuple(np.atleast_1d(yaw_deg)))
    if key in _HOMES:
        T, J = _HOMES[key]
        return T.copy(), J.copy()
    yaws = np.deg2rad(np.arange(-60.0, 60.0 + 1e-9, 5.0) if yaw_deg is None
                      else np.atleast_1d(np.asarray(yaw_deg, dtype=float)))
    mounts_z = np.mean([L.chain.frames[0][2, 3] for L in robot.legs])
    reach = _reach(robot)
    zs = mounts_z + np.linspace(0.0, reach, n_grid)[1:]
    Y, G = yaws.size, zs.size
    ok = _all_legs_ok(robot, _level_pose(robot, np.tile(zs, Y), np.repeat(yaws, G))).reshape(Y, G)
    runs = [(k, _longest_run(ok[k])) for k in range(Y)]
    runs = [(k, r) for k, r in runs if r is not None]
    if not runs:
        raise UserError(f"{robot.urdf_path}: no level platform pose is reachable by all legs")
    ks = np.array([k for k, _ in runs])
    lo_ok = np.array([zs[r[0]] for _, r in runs])
    hi_ok = np.array([zs[r[1]] for _, r in runs])
    lo_bad = np.array([zs[r[0] - 1] if r[0] > 0 else mounts_z for _, r in runs])
    hi_bad = np.array([zs[r[1] + 1] if r[1] + 1 < G else mounts_z + reach for _, r in runs])
    for _ in range(12):
        m_lo, m_hi = 0.5 * (lo_ok + lo_bad), 0.5 * (hi_ok + hi_bad)
        good = _all_legs_ok(robot, _level_pose(robot, np.concatenate([m_lo, m_hi]),
                                               np.concatenate([yaws[ks], yaws[ks]])))
        g_lo, g_hi = good[: ks.size], good[ks.size:]
        lo_ok, lo_bad = np.where(g_lo, m_lo, lo_ok), np.where(g_lo, lo_bad, m_lo)
        hi_ok, hi_bad = np.where(g_hi, m_hi, hi_ok), np.where(g_hi, hi_bad, m_hi)
    best = None
    for k, z in zip(ks, 0.5 * (lo_ok + hi_ok)):
        T = _level_pose(robot, z, yaws[k])[0]
        P = _anchors_in_base(robot, T[None])[0]
        branches = [leg_ik(robot, i, P[i]).branches for i in range(len(robot.legs))]
        combos = list(itertools.islice(itertools.product(*branches), 512))
        if not combos:
            continue
        J = np.array([np.concatenate(c) for c in combos])
        cond = actuation_condition_batch(robot, J, np.broadcast_to(T, (len(J), 4, 4)))
        j = int(np.argmin(cond))
        rank = (round(float(cond[j]), 9), abs(round(float(yaws[k]), 12)), -float(yaws[k]))
        if np.isfinite(cond[j]) and (best is None or rank < best[0]):
            best = (rank, T, J[j].copy())
    if best is None:
        raise UserError(f"{robot.urdf_path}: every reachable level platform pose is singular")
    _HOMES[key] = (best[1], best[2])
    weakref.finalize(robot, _HOMES.pop, key, None)
    return best[1].copy(), best[2].copy()


def _rotvec_to_matrix(v):
    """Rotation matrices (m,3,3) from rotation vectors (m,3) (Rodrigues, eq. 6)."""
    th = np.linalg.norm(v, axis=1)
    w = v / np.where(th > 0, th, 1.0)[:, None]
    W = np.zeros((len(v), 3, 3))
    W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    W = W - np.swapaxes(W, 1, 2)
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    return np.eye(3) + s * W + (1 - c) * W @ W


def sample_poses(robot, n: int, seed: int = 0, translation: float = 0.03, rotation_deg: float = 5.0,
                 max_condition: float | None = None, home=None, collisions: bool = True):
    """``n`` random reachable platform poses around home: (poses (n,4,4), joints (n,N)).

    Translations uniform in +-``translation`` m per base axis, rotations about the
    platform origin by a rotation vector uniform in +-``rotation_deg`` per axis;
    kept when every leg's IK (seeded by home's branches) is within limits, the
    actuation condition is at most ``max_condition`` (default 3x home's), so
    away from singularities, and no two bodies collide
    (:func:`modular_pkm.collisions.collision_free`; ``collisions=False`` skips that).
    ``home`` = (T, joints) to skip recomputing it.
    UserError if too few poses qualify.
    """
    T0, J0 = home_pose(robot) if home is None else home
    c0 = actuation_condition_batch(robot, J0[None], T0[None])[0]
    cmax = 3.0 * c0 if max_condition is None else float(max_condition)
    rng = np.random.default_rng(seed)
    poses, joints = [], []
    got, tries = 0, 0
    while got < n:
        tries += 1
        if tries > 50:
            raise UserError(f"{robot.urdf_path}: found only {got} of {n} reachable, well-conditioned, "
                            f"collision-free poses "
                            f"within {translation} m / {rotation_deg} deg of home")
        k = max(2 * (n - got), 16)
        dp = rng.uniform(-translation, translation, (k, 3))
        rv = rng.uniform(-1.0, 1.0, (k, 3)) * np.deg2rad(rotation_deg)
        T = np.broadcast_to(T0, (k, 4, 4)).copy()
        T[:, :3, :3] = T0[:3, :3] @ _rotvec_to_matrix(rv)
        T[:, :3, 3] += dp
        J, ok = platform_ik_batch(robot, T, J0)
        if ok.any():
            cond = np.full(k, np.inf)
            cond[ok] = actuation_condition_batch(robot, J[ok], T[ok])
            ok &= cond <= cmax
        if collisions and ok.any():
            from .collisions import collision_free

            ok[ok] = collision_free(robot, J[ok], T[ok])
        take = np.nonzero(ok)[0][: n - got]
        poses.append(T[take])
        joints.append(J[take])
        got += take.size
    return np.concatenate(poses), np.concatenate(joints)
