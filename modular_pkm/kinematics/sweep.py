"""One-dimensional inverse kinematics of any three-joint R/P leg: a sweep over joint 1.

For a leg end X = e^{xi1 q1} e^{xi2 q2} e^{xi3 q3} p0 (spatial twists at q = 0, Murray, Li
& Sastry 1994, ch. 3), fixing q1 leaves Y = e^{-xi1 q1} X for joints 2 and 3, which reach
Y iff one scalar equation F(Y) = 0 holds; q3 and q2 then follow in closed form. F for
each pair (joint 2, joint 3):

* (R, R): joint 3 moves p0 on a circle p3 = c + a cos q3 + b sin q3; joint 2 keeps the
  height h = w2.(p - r2) along its axis and the distance |p - r2| to a point r2 on it, both
  linear in (cos q3, sin q3): M (cos, sin) = rhs(Y) with M (2,2) fixed per leg;
* (P, R): Y - p3 runs along joint 2's direction w2: the two components of Y - p3 normal
  to w2 vanish, again M (cos, sin) = rhs(Y);
* (R, P): p3 = p0 + t w3; the height fixes t (w2.w3 != 0) and F is the distance
  mismatch, or (w2 _|_ w3) F is the height mismatch and t solves a quadratic;
* (P, P): Y - p0 = t2 w2 + t3 w3: F = n.(Y - p0), n = w2 x w3 / |w2 x w3|.

A nearly rank-1 M (singular values in a ratio between 1e-7 and :data:`MIN_CONDITION`) has
no sweep either: its F is ill-conditioned.

For a full-rank M, (cos, sin) = M^-1 rhs and F = cos^2 + sin^2 - 1 (one q3); for rank 1,
F = u2.rhs (u2 the left null vector) and cos(q3 - phi) = u1.rhs / s1 (two q3). F is smooth
in q1, so its roots are bracketed on a grid of :data:`SWEEP_POINTS` values of q1 over the
joint's range (a full turn when the limits span one) and refined by the Illinois method;
q2 is then Paden-Kahan subproblem 1 (R) or the projection onto w2 (P). A leg whose M is 0
(joint 3 does not move the end relative to joint 2) has no sweep: :func:`sweep_geometry`
returns None and :mod:`.ik` uses damped least squares. Two roots closer than one grid
step, or a double root (the edge of the workspace), can be missed; :mod:`.ik` polishes
and checks every candidate with the leg's POE chain.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Optional

import numpy as np

from modular_pkm.kinematics.legs import leg_ends_from_frames
from modular_pkm.kinematics.vec3 import cross, dot, rotate_about
from modular_pkm.model import poe

__all__ = ["SWEEP_POINTS", "SweepGeometry", "sweep_geometry", "sweep_branches"]

#: Values of joint 1 on which F is sampled to bracket its roots.
SWEEP_POINTS = 72
#: Smallest ratio of M's singular values swept as rank 2: below it (down to 1e-7, then rank 1)
#: F = |M^-1 rhs|^2 - 1 is ill-conditioned, its roots too close for the grid, and the leg is
#: left to damped least squares (a calibrated copy of a leg whose nominal M has rank 1).
MIN_CONDITION = 0.05
#: Most roots of F kept per target (each gives one or two candidates).
MAX_ROOTS = 8
_ILLINOIS_STEPS = 40
_GOLDEN_STEPS = 16
#: Joint 1 is refined to this (rad or m); the Newton step of :mod:`.ik` makes it exact.
_Q1_TOL = 1e-10
#: A candidate farther than this from its target (m) is no solution (the Newton polish of
#: :mod:`.ik` takes the rest).
_NEAR = 1e-5


@dataclass(frozen=True)
class SweepGeometry:
    """A leg's spatial axes at q = 0 and the fixed part of its joint-2/3 equation."""

    kinds: str                 # "RRP" etc.: the joint letters
    w: np.ndarray              # (3,3) unit directions of the spatial axes
    r: np.ndarray              # (3,3) points on the revolute axes (unused for P)
    p0: np.ndarray             # (3,) leg end at q = 0
    lo1: float                 # swept range of joint 1
    hi1: float
    periodic: bool             # the range is one full turn
    rank: int                  # rank of M (1 or 2); 0 for the (R, P) and (P, P) pairs
    M: np.ndarray              # (2,2) for the circle cases
    Minv: np.ndarray           # (2,2) inverse (rank 2) or [u1, u2] left singular vectors (rank 1)
    s1: float                  # largest singular value (rank 1)
    phi: float                 # angle of the right singular vector v1 (rank 1)
    c: np.ndarray              # circle of joint 3: centre, a, b (each (3,))
    a: np.ndarray
    b: np.ndarray
    e: np.ndarray              # (2,3) normals of w2 (P, R)
    t_from_height: bool        # (R, P): w2.w3 != 0


def _spatial(chain: poe.Chain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spatial unit directions w_j and points r_j of the joint axes at q = 0, and the leg end p0."""
    T = np.eye(4)
    ws, rs = [], []
    for j in range(chain.n):
        T = T @ chain.frames[j]
        v, w = chain.twists[j, :3], chain.twists[j, 3:]
        if chain.revolute[j]:
            ws.append(T[:3, :3] @ w)
            rs.append(T[:3, :3] @ np.cross(w, v) + T[:3, 3])   # w x v lies on a zero-pitch axis
        else:
            ws.append(T[:3, :3] @ v)
            rs.append(T[:3, 3].copy())
    return np.array(ws), np.array(rs), leg_ends_from_frames(T, chain.tip[:3, 3])


_Span = tuple[float, float, bool]
_GEOMETRY: weakref.WeakKeyDictionary[poe.Chain, tuple[_Span, Optional[SweepGeometry]]] = weakref.WeakKeyDictionary()


def sweep_geometry(chain: poe.Chain, lower: np.ndarray, upper: np.ndarray) -> Optional[SweepGeometry]:
    """The sweep of a three-joint R/P leg with unit, zero-pitch twists, or None (another leg,
    or one whose joint 3 does not move its end relative to joint 2's axis).

    >>> L = paper_robot.kin.legs[0]
    >>> geo = sweep_geometry(L.chain, L.lower, L.upper)
    >>> geo.kinds, geo.rank, geo.periodic
    ('RRR', 1, False)
    """
    span = _range(chain, lower, upper)
    if chain in _GEOMETRY and _GEOMETRY[chain][0] == span:
        return _GEOMETRY[chain][1]
    geo = _build(chain, lower, upper)
    _GEOMETRY[chain] = (span, geo)
    return geo


def _range(chain: poe.Chain, lower: np.ndarray, upper: np.ndarray) -> tuple[float, float, bool]:
    lo, hi = float(lower[0]), float(upper[0])
    if chain.revolute[0] and not (np.isfinite(lo) and np.isfinite(hi) and hi - lo < 2.0 * np.pi):
        return -np.pi, np.pi, True
    return lo, hi, False


def _build(chain: poe.Chain, lower: np.ndarray, upper: np.ndarray) -> Optional[SweepGeometry]:
    if chain.n != 3:
        return None
    tw = np.asarray(chain.twists, dtype=float)
    rev = np.asarray(chain.revolute, dtype=bool)
    for j in range(3):   # unit, zero-pitch twists only (what URDF joints give)
        v, w = tw[j, :3], tw[j, 3:]
        if rev[j] and not (abs(np.linalg.norm(w) - 1) < 1e-9 and abs(v @ w) < 1e-9):
            return None
        if not rev[j] and not (abs(np.linalg.norm(v) - 1) < 1e-9 and np.linalg.norm(w) < 1e-12):
            return None
    lo1, hi1, periodic = _range(chain, lower, upper)
    if not (np.isfinite(lo1) and np.isfinite(hi1) and hi1 > lo1):
        return None
    w, r, p0 = _spatial(chain)
    kinds = "".join("R" if x else "P" for x in rev)
    z3, z2 = np.zeros(3), np.zeros((2, 3))
    M: np.ndarray = np.zeros((2, 2))
    Minv: np.ndarray = np.zeros((2, 2))
    s1, phi, rank, t_h = 0.0, 0.0, 0, False
    c = a = b = z3
    e = z2
    if kinds[2] == "R":
        u = p0 - r[2]
        c = r[2] + (u @ w[2]) * w[2]
        a = u - (u @ w[2]) * w[2]
        b = np.cross(w[2], a)
        if np.linalg.norm(a) < 1e-9:
            return None            # the end lies on joint 3's axis
        if kinds[1] == "R":
            d = c - r[1]
            M = np.array([[w[1] @ a, w[1] @ b], [2.0 * d @ a, 2.0 * d @ b]])
        else:
            e = _normals(w[1])
            M = e @ np.stack([a, b], axis=1)
        U, S, Vt = np.linalg.svd(M)
        scale = max(float(np.linalg.norm(a)), 1e-300)
        if S[0] < 1e-9 * scale:
            return None
        if S[1] > MIN_CONDITION * S[0]:
            rank, Minv = 2, np.linalg.inv(M)
        elif S[1] < 1e-7 * S[0]:
            rank, Minv, s1, phi = 1, U.T.copy(), float(S[0]), float(np.arctan2(Vt[0, 1], Vt[0, 0]))
        else:
            return None       # nearly rank 1 (a perturbed rank-1 leg): F's two roots crowd into a grid step
    else:
        if kinds[1] == "R":
            t_h = abs(w[1] @ w[2]) > 1e-9
        else:
            n = np.cross(w[1], w[2])
            if np.linalg.norm(n) < 1e-9:
                return None
    return SweepGeometry(kinds, w, r, p0, lo1, hi1, periodic, rank, M, Minv, s1, phi, c, a, b, e, t_h)


def _normals(w: np.ndarray) -> np.ndarray:
    """Two unit vectors normal to w and to each other (2,3)."""
    k = int(np.argmin(np.abs(w)))
    e1 = np.cross(w, np.eye(3)[k])
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(w, e1)])


def _orbit(geo: SweepGeometry, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Y(q1) = e^{-xi1 q1} X as A + B cos q1 + C sin q1 (R: the circle of X about axis 1,
    turned backwards) or A + B q1 (P), the coefficients (...,3) computed once per target."""
    if geo.kinds[0] == "R":
        w, r = geo.w[0], geo.r[0]
        u = X - r
        along = (u @ w)[..., None] * w
        return r + along, u - along, -cross(np.broadcast_to(w, u.shape), u)
    return X, np.broadcast_to(-geo.w[0], X.shape), X


def _back1(geo: SweepGeometry, orbit: tuple[np.ndarray, ...], q1: np.ndarray) -> np.ndarray:
    """Y = e^{-xi1 q1} X (...,3) for joint-1 values q1 (...) from :func:`_orbit`."""
    A, B, C = orbit
    q = q1[..., None]
    if geo.kinds[0] == "R":
        out: np.ndarray = A + B * np.cos(q) + C * np.sin(q)
    else:
        out = A + B * q
    return out


def _rhs(geo: SweepGeometry, Y: np.ndarray) -> np.ndarray:
    """Right-hand side (...,2) of M (cos q3, sin q3) = rhs for the circle cases."""
    w2, r2 = geo.w[1], geo.r[1]
    if geo.kinds[1] == "R":
        d = geo.c - r2
        h = (Y - r2) @ w2 - d @ w2
        dY = Y - r2
        g = dot(dY, dY) - d @ d - geo.a @ geo.a
        return np.stack([h, g], axis=-1)
    rhs: np.ndarray = (Y - geo.c) @ geo.e.T
    return rhs


def _residual(geo: SweepGeometry, Y: np.ndarray) -> np.ndarray:
    """F(Y) (...): zero where joints 2 and 3 reach Y."""
    f: np.ndarray
    if geo.kinds[2] == "R":
        rhs = _rhs(geo, Y)
        if geo.rank == 2:
            cs = rhs @ geo.Minv.T
            f = cs[..., 0] ** 2 + cs[..., 1] ** 2 - 1.0
        else:
            f = rhs @ geo.Minv[1]
        return f
    w2, w3, r2, p0 = geo.w[1], geo.w[2], geo.r[1], geo.p0
    if geo.kinds[1] == "R":
        if geo.t_from_height:
            t = ((Y - p0) @ w2) / (w2 @ w3)
            u = (p0 - r2) + t[..., None] * w3
            dY = Y - r2
            f = np.asarray(dot(u, u) - dot(dY, dY))
        else:
            f = np.asarray((Y - p0) @ w2)
        return f
    n = np.cross(w2, w3)
    f = np.asarray((Y - p0) @ (n / np.linalg.norm(n)))
    return f


def _joints23(geo: SweepGeometry, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joints 2, 3 (m,2,2) putting the end at Y (m,3) at a root of F, and ok (m,2)."""
    m = Y.shape[0]
    q3 = np.zeros((m, 2))
    ok = np.zeros((m, 2), dtype=bool)
    w2, w3, r2, p0 = geo.w[1], geo.w[2], geo.r[1], geo.p0
    if geo.kinds[2] == "R":
        rhs = _rhs(geo, Y)
        if geo.rank == 2:
            cs = rhs @ geo.Minv.T
            q3[:, 0] = q3[:, 1] = np.arctan2(cs[:, 1], cs[:, 0])
            ok[:, 0] = True
        else:
            k = (rhs @ geo.Minv[0]) / geo.s1
            good = np.abs(k) <= 1.0 + 1e-9
            ac = np.arccos(np.clip(k, -1.0, 1.0))
            q3[:, 0], q3[:, 1] = geo.phi + ac, geo.phi - ac
            ok[:, 0] = ok[:, 1] = good
        P3 = geo.c + np.cos(q3)[..., None] * geo.a + np.sin(q3)[..., None] * geo.b       # (m,2,3)
    else:
        if geo.kinds[1] == "R":
            u0 = p0 - r2
            if geo.t_from_height:
                q3[:, 0] = q3[:, 1] = ((Y - p0) @ w2) / (w2 @ w3)
                ok[:, 0] = True
            else:   # t^2 + 2 t (u0.w3) + |u0|^2 - |Y - r2|^2 = 0
                dY = Y - r2
                bq = u0 @ w3
                disc = bq * bq - (u0 @ u0 - dot(dY, dY))
                sq = np.sqrt(np.maximum(disc, 0.0))
                q3[:, 0], q3[:, 1] = -bq + sq, -bq - sq
                ok[:, 0] = ok[:, 1] = disc >= -1e-12
        else:
            A = np.stack([w2, w3], axis=1)
            t = np.linalg.lstsq(A, (Y - p0).T, rcond=None)[0].T                      # (m,2)
            q3[:, 0] = q3[:, 1] = t[:, 1]
            ok[:, 0] = True
        P3 = p0 + q3[..., None] * w3
    Y2 = np.broadcast_to(Y[:, None, :], P3.shape)
    if geo.kinds[1] == "R":         # subproblem 1: the turn about axis 2 taking P3 to Y
        u, v = P3 - r2, Y2 - r2
        uw, vw = u @ w2, v @ w2
        q2 = np.arctan2(cross(u, v) @ w2, dot(u, v) - uw * vw)
    else:
        q2 = (Y2 - P3) @ w2
    return np.stack([q2, q3], axis=-1), ok


def sweep_branches(geo: SweepGeometry, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Candidate solutions Q (m,c,3) for leg-end targets X (m,3) and ok (m,c): every root of
    F in joint 1's range (at most :data:`MAX_ROOTS`), one or two (q2, q3) each; ok marks the
    real ones (joint 1 is within its range; joints 2, 3 are not yet checked against limits).

    The paper robot's leg 1 at its home anchor: the home joints are one of the candidates.

    >>> L = paper_robot.kin.legs[0]
    >>> geo = sweep_geometry(L.chain, L.lower, L.upper)
    >>> P = paper_robot.kin.mode.home_T_BA @ np.r_[paper_robot.anchor_points[0], 1.0]
    >>> Q, ok = sweep_branches(geo, P[None, :3])
    >>> bool(np.min(np.abs(Q[0][ok[0]] - paper_robot.kin.mode.home_joints[:3]).max(axis=1)) < 1e-6)
    True
    """
    X = np.asarray(X, dtype=float).reshape(-1, 3)
    m = X.shape[0]
    K = SWEEP_POINTS
    grid = np.linspace(geo.lo1, geo.hi1, K + 1 if geo.periodic else K)
    orbit = _orbit(geo, X)
    F = _residual(geo, _back1(geo, tuple(o[:, None, :] for o in orbit), np.broadcast_to(grid, (m, grid.size))))   # (m,G)
    Q = np.zeros((m, 2 * MAX_ROOTS, 3))
    ok = np.zeros((m, 2 * MAX_ROOTS), dtype=bool)
    # brackets: cells where F changes sign
    pos = F >= 0.0
    rows, cells = np.nonzero(pos[:, :-1] != pos[:, 1:])
    a, b = grid[cells], grid[cells + 1]
    fa, fb = F[rows, cells], F[rows, cells + 1]
    # an extremum of F between grid points with no sign change around it may hide two close
    # roots (a near-singular leg pose) or touch zero (a singular one): find it (golden section)
    # and split there, or keep it as an approximate root
    dF = np.diff(F, axis=1)
    er, ek = np.nonzero((np.sign(dF[:, :-1]) != np.sign(dF[:, 1:])) & (pos[:, :-2] == pos[:, 1:-1])
                        & (pos[:, 1:-1] == pos[:, 2:]))
    ek = ek + 1
    # only where the parabola through the three samples gets near zero (or crosses it)
    f0, fm, fp = F[er, ek], F[er, ek - 1], F[er, ek + 1]
    curv = fp - 2.0 * f0 + fm
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = f0 - (fp - fm) ** 2 / (8.0 * curv)
    near = ~(np.abs(vertex) > 0.25 * np.abs(f0)) | ((vertex >= 0.0) != (f0 >= 0.0))
    er, ek = er[near], ek[near]
    touch_rows, touch_q1 = np.zeros(0, dtype=int), np.zeros(0)
    if er.size:
        sgn = np.where(pos[er, ek], 1.0, -1.0)
        lo, hi = grid[ek - 1], grid[ek + 1]
        oe = tuple(o[er] for o in orbit)
        g = 0.5 * (np.sqrt(5.0) - 1.0)
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1 = sgn * _residual(geo, _back1(geo, oe, x1))
        f2 = sgn * _residual(geo, _back1(geo, oe, x2))
        for _ in range(_GOLDEN_STEPS):                       # minimise sgn * F: towards zero
            left = f1 < f2
            hi, lo = np.where(left, x2, hi), np.where(left, lo, x1)
            x2n, x1n = np.where(left, x1, lo + g * (hi - lo)), np.where(left, hi - g * (hi - lo), x2)
            fnew = sgn * _residual(geo, _back1(geo, oe, np.where(left, x1n, x2n)))
            f2, f1 = np.where(left, f1, fnew), np.where(left, fnew, f2)
            x1, x2 = x1n, x2n
        xs = 0.5 * (x1 + x2)
        fs = _residual(geo, _back1(geo, oe, xs))
        split = (fs >= 0.0) != pos[er, ek]
        lo0, hi0 = grid[ek - 1], grid[ek + 1]
        rows = np.concatenate([rows, er[split], er[split]])
        a = np.concatenate([a, lo0[split], xs[split]])
        b = np.concatenate([b, xs[split], hi0[split]])
        fa = np.concatenate([fa, F[er, ek - 1][split], fs[split]])
        fb = np.concatenate([fb, fs[split], F[er, ek + 1][split]])
        touch_rows, touch_q1 = er[~split], xs[~split]
    if not geo.periodic:   # a root on a limit of joint 1 (a prismatic joint at 0, say): F ~ 0 there
        scale = np.max(np.abs(F), axis=1)
        for k in (0, F.shape[1] - 1):
            at = np.flatnonzero(np.abs(F[:, k]) <= 1e-9 * scale)
            touch_rows = np.concatenate([touch_rows, at])
            touch_q1 = np.concatenate([touch_q1, np.full(at.size, grid[k])])
    orr = tuple(o[rows] for o in orbit)
    step = np.full(rows.size, np.inf)
    for _ in range(_ILLINOIS_STEPS):                         # Illinois (modified regula falsi)
        if rows.size == 0 or np.all((np.abs(b - a) < _Q1_TOL) | (step < _Q1_TOL) | (fb == 0.0)):
            break
        den = fb - fa
        x = np.where(den != 0.0, b - fb * (b - a) / np.where(den != 0.0, den, 1.0), 0.5 * (a + b))
        x = np.clip(x, np.minimum(a, b), np.maximum(a, b))
        fx = _residual(geo, _back1(geo, orr, x))
        same = (fx >= 0.0) == (fb >= 0.0)
        # the root is in [a, x] where fx has fb's sign (then halve fa, Illinois), else in [b, x]
        step = np.abs(x - b)
        a, fa, b, fb = np.where(same, a, b), np.where(same, 0.5 * fa, fb), x, fx
    rows = np.concatenate([rows, touch_rows])
    q1 = np.concatenate([b, touch_q1])
    if rows.size == 0:
        return Q, ok
    order = np.argsort(rows, kind="stable")
    rows, q1 = rows[order], q1[order]
    slot = np.arange(rows.size) - np.searchsorted(rows, rows, side="left")
    keep = slot < MAX_ROOTS                                  # the first MAX_ROOTS roots of a row
    rows, q1, slot = rows[keep], q1[keep], slot[keep]
    J23, ok23 = _joints23(geo, _back1(geo, tuple(o[rows] for o in orbit), q1))     # (r,2,2), (r,2)
    for k in range(2):
        col = 2 * slot + k
        Q[rows, col, 0] = q1
        Q[rows, col, 1:] = J23[:, k]
        ok[rows, col] = ok23[:, k]
    if touch_rows.size:   # a touch point of F that is no root does not put the end near X
        d = _forward(geo, Q) - X[:, None, :]
        ok &= dot(d, d) < _NEAR ** 2
    return Q, ok


def _forward(geo: SweepGeometry, Q: np.ndarray) -> np.ndarray:
    """Leg ends (...,3) of joints Q (...,3): e^{xi1 q1} e^{xi2 q2} e^{xi3 q3} p0."""
    p: np.ndarray = np.broadcast_to(geo.p0, Q.shape).copy()
    for j in (2, 1, 0):
        if geo.kinds[j] == "R":
            p = rotate_about(geo.w[j], geo.r[j], Q[..., j], p)
        else:
            p = p + Q[..., j, None] * geo.w[j]
    return p
