"""Closed-form inverse kinematics of an RRR leg whose two consecutive revolute axes meet:
Paden-Kahan subproblems 2 and 3 (Murray, Li & Sastry 1994, sec. 3.2), up to four
branches per leg-end point, batched over points. :mod:`.ik` picks among them.
"""
from __future__ import annotations

import weakref
from typing import Optional

import numpy as np

from modular_pkm.kinematics.legs import leg_ends_from_frames
from modular_pkm.kinematics.vec3 import cross, dot, rotate_about
from modular_pkm.model import poe

__all__ = ["Geometry", "closed_form_geometry", "closed_form_branches"]

#: How a leg's IK is solved in closed form: (``'A'`` axes 1, 2 meet / ``'B'`` axes 2, 3 meet,
#: the spatial axes' directions w (3,3) and points r (3,3) at q = 0, the leg end p0 there,
#: and the point c where the two axes meet).
Geometry = tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _pk2(w1: np.ndarray, w2: np.ndarray, r: np.ndarray, p: np.ndarray,
         q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def _pk3(w: np.ndarray, r: np.ndarray, p: np.ndarray, q: np.ndarray,
         delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def _spatial_axes(chain: poe.Chain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spatial joint axes at q = 0: directions w_j, points r_j on them, and the tip p0."""
    T = np.eye(4)
    ws: list[np.ndarray] = []
    rs: list[np.ndarray] = []
    for j in range(chain.n):
        T = T @ chain.frames[j]
        v, w = chain.twists[j, :3], chain.twists[j, 3:]
        ws.append(T[:3, :3] @ w)
        rs.append(T[:3, :3] @ np.cross(w, v) + T[:3, 3])  # w x v is on a zero-pitch axis
    p0 = leg_ends_from_frames(T, chain.tip[:3, 3])
    return np.array(ws), np.array(rs), p0


def _axes_meet(w1: np.ndarray, r1: np.ndarray, w2: np.ndarray, r2: np.ndarray,
               tol: float = 1e-9) -> Optional[np.ndarray]:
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
    meet: np.ndarray = 0.5 * (r1 + t[0] * w1 + r2 + t[1] * w2)
    return meet


_GEOMETRY: weakref.WeakKeyDictionary[poe.Chain, Optional[Geometry]] = weakref.WeakKeyDictionary()


def closed_form_geometry(chain: poe.Chain) -> Optional[Geometry]:
    """How a leg's IK is solved: ``('A', ...)`` axes 1, 2 meet (paper RRR legs),
    ``('B', ...)`` axes 2, 3 meet, or None (damped least squares).

    The paper robot's first two axes meet at its first joint's origin:

    >>> geo = closed_form_geometry(paper_robot.kin.legs[0].chain)
    >>> geo[0], geo[4].round(4)
    ('A', array([-0.205 , -0.3551,  0.09  ]))
    """
    if chain in _GEOMETRY:
        return _GEOMETRY[chain]
    geo: Optional[Geometry] = None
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


def closed_form_branches(geo: Geometry, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All (up to 4) closed-form solutions for targets X (m,3): Q (m,4,3), ok (m,4).

    Leg 1's anchor at the paper robot's home: four branches, the home joints the last
    (the elbow 2.8993 rad of two of them is outside its +-2.6 rad limit: :mod:`.ik` drops them):

    >>> P = paper_robot.kin.mode.home_T_BA @ np.r_[paper_robot.anchor_points[0], 1.0]
    >>> Q, ok = closed_form_branches(closed_form_geometry(paper_robot.kin.legs[0].chain), P[None, :3])
    >>> Q[0].round(4), ok
    (array([[-0.1541,  1.8749,  2.8993],
           [ 1.6132, -1.8749,  2.8993],
           [-0.1541, -1.2667,  0.2423],
           [ 1.6132,  1.2667,  0.2423]]), array([[ True,  True,  True,  True]]))
    """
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
