"""Forward displacement (seed paper, sec. 3.2): joints -> platform pose.

Sensor-based (all joints known: fit the platform frame to the leg ends) and
numerical (active joints known: Newton on the leg-end distances, eq. 9-10,
then the sensor-based fit).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import numpy.typing as npt

from modular_pkm.kinematics.held import hold_actives
from modular_pkm.kinematics.legs import (
    REASONS,
    SOLVED_TOL,
    Status,
    distance_jacobian_wrt_joints,
    index_sets,
    leg_end_jacobian_wrt_joints,
    leg_ends,
    wrap_into_limits,
)
from modular_pkm.kinematics.vec3 import cross, det3, dot, matvec, solve3, unit
from modular_pkm.model.kinematic_model import LegSet, LegsLike, as_legs, working_mode
from modular_pkm.support.blas import single_threaded_blas
from modular_pkm.support.errors import UserError

#: Newton stops iterating a pose once its largest distance error is below this (m)
NEWTON_TOL = 1e-13
#: a leg Jacobian whose normalised determinant is below this is singular
SINGULAR_TOL = 1e-6


@dataclass
class FDResult:
    """Numerical forward displacement for one set of active joints.

    ``joints`` (N,) all joints (``robot.joint_names`` order), ``T_BA`` the platform
    pose, ``ok``, ``iterations`` (Newton steps), ``residual`` (largest leg-end
    distance error, m) and ``reason`` (why not ok: no convergence, another branch,
    folded self-motion / singular leg, passive joints out of limits); what
    :func:`forward_displacement` returns:

    >>> fd = forward_displacement(paper_robot, paper_robot.kin.mode.home_joints[paper_robot.active_mask])
    >>> fd.ok, fd.iterations, round(float(fd.T_BA[2, 3]), 4)
    (True, 0, 0.3848)
    """

    joints: np.ndarray
    T_BA: np.ndarray
    ok: bool
    iterations: int
    residual: float
    reason: str = ""


def fit_platform(anchors: npt.ArrayLike, points: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid fit (Kabsch): T_B,A minimising sum |T p''_i - p_i|^2, batched.

    ``anchors`` (k,3) p''_i in the platform frame, ``points`` (m,k,3) leg ends in the
    base. With H = sum (p''_i - c'')(p_i - c)^T = U S V^T, R = V diag(1,1,det(V U^T)) U^T
    and t = c - R c''. Three anchors take the closed form of :func:`_fit_rotation_three`
    (the same R, without a batched SVD). Returns poses (m,4,4) and the RMS fit residual
    (m,) in m.

    Three anchors turned a quarter turn about z and raised 1 m:

    >>> A = np.array([[1.0, 0, 0], [0, 1, 0], [-1, 0, 0]])
    >>> Rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    >>> P = A @ Rz.T + [0, 0, 1]
    >>> T, rms = fit_platform(A, P[None])
    >>> T[0].round(12) + 0.0, float(rms[0]) < 1e-15
    (array([[ 0., -1.,  0.,  0.],
           [ 1.,  0.,  0.,  0.],
           [ 0.,  0.,  1.,  1.],
           [ 0.,  0.,  0.,  1.]]), True)
    """
    A = np.asarray(anchors, dtype=float)
    P = np.asarray(points, dtype=float)
    ca, cp = A.mean(axis=0), P.mean(axis=1)
    if A.shape[0] == 3:
        R, good = _fit_rotation_three(A - ca, P - cp[:, None, :])
        if not good.all():
            R[~good] = _kabsch(A - ca, P[~good] - cp[~good, None, :])
    else:
        R = _kabsch(A - ca, P - cp[:, None, :])
    t = cp - matvec(R, ca)
    T = np.zeros((len(P), 4, 4))
    T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R, t, 1.0
    fit = np.einsum("mij,kj->mki", R, A) + t[:, None, :]
    rms = np.sqrt(np.mean(np.sum((fit - P) ** 2, axis=2), axis=1))
    return T, rms


def _kabsch(a: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Rotations R (m,3,3) maximising sum p_i . R a_i for centred a (k,3), p (m,k,3) (SVD)."""
    H = np.swapaxes(p, 1, 2) @ a                                   # (m,3,3): H^T = sum p_i a_i^T
    W, _, Xt = np.linalg.svd(H)                                     # H^T = W S Xt, so U = Xt^T, V = W
    # R = V diag(1, 1, d) U^T = W diag(1, 1, d) Xt with d = sign det(V U^T) = sign det(W) det(Xt)
    d = np.sign(np.linalg.det(W) * np.linalg.det(Xt))
    d[d == 0] = 1.0
    W[:, :, 2] *= d[:, None]
    R: np.ndarray = W @ Xt
    return R


def _fit_rotation_three(a: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Kabsch's R for three centred anchors a (3,3) and points p (m,3,3), in closed form.

    Three points span a plane, so H has rank 2 and R maps the anchors' plane normal
    n_a onto +-n_p. With orthonormal frames (e1 = a_0/|a_0|, n x e1, n) in each plane,
    R = [e1_p, s e2_p, s n_p] Rot_z(theta) [e1_a, e2_a, n_a]^T, where theta is the 2-D
    Procrustes angle atan2(sum alpha_i x pi_i, sum alpha_i . pi_i) of the in-plane
    coordinates and s = +-1 the side that fits better (a bigger
    |(sum alpha . pi, sum alpha x pi)|). Returns R and good (m,): False for collinear
    points (no plane), left to the SVD."""
    na, _ = unit(np.cross(a[1] - a[0], a[2] - a[0]))
    e1a, _ = unit(a[0])
    Fa = np.stack([e1a, np.cross(na, e1a), na], axis=1)            # columns e1, e2, n
    npl, sn = unit(cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    e1p, s1 = unit(p[:, 0])
    e2p = cross(npl, e1p)
    al = a @ Fa[:, :2]                                              # (3,2) in-plane anchors
    px, py = dot(p, e1p[:, None, :]), dot(p, e2p[:, None, :])       # (m,3) in-plane points
    C, S = px @ al[:, 0] + py @ al[:, 1], py @ al[:, 0] - px @ al[:, 1]
    Cm, Sm = px @ al[:, 0] - py @ al[:, 1], -py @ al[:, 0] - px @ al[:, 1]   # the other side
    flip = Cm * Cm + Sm * Sm > C * C + S * S
    sgn = np.where(flip, -1.0, 1.0)[:, None]
    th = np.arctan2(np.where(flip, Sm, S), np.where(flip, Cm, C))
    c, s = np.cos(th)[:, None], np.sin(th)[:, None]
    f2 = sgn * e2p
    G = np.stack([c * e1p + s * f2, c * f2 - s * e1p, sgn * npl], axis=2)
    R = (G.reshape(-1, 3) @ Fa.T).reshape(G.shape)
    good = (sn > 1e-12 * s1 * s1) & np.isfinite(R).all(axis=(1, 2))
    return R, good


def anchors_with_distances(nominal: npt.ArrayLike, sides: npt.ArrayLike) -> np.ndarray:
    """Three anchors (3,3) whose distances are ``sides`` = (a_12, a_23, a_31), as close as
    possible to the ``nominal`` anchors: the triangle with those sides (law of cosines)
    placed by the least-squares rigid fit (:func:`fit_platform`, no scaling), which
    minimises sum |p_i - p_i^0|^2 over all such triangles. For an equilateral nominal and
    equal sides this is the nominal triangle scaled about its centroid.
    UserError if the sides do not form a triangle.

    The paper robot's anchors (circumradius 0.41 m) with sides of 0.72 m: the triangle
    grows about its centre to circumradius 0.72 / sqrt(3) = 0.4157 m:

    >>> anchors_with_distances(paper_robot.anchor_points, [0.72, 0.72, 0.72]).round(4) + 0.0
    array([[-0.2078, -0.36  ,  0.    ],
           [ 0.4157,  0.    ,  0.    ],
           [-0.2078,  0.36  ,  0.    ]])
    >>> anchors_with_distances(paper_robot.anchor_points, [0.1, 0.1, 0.3])
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: anchor distances 0.100000, 0.100000, 0.300000 m do not form a triangle
    """
    a12, a23, a31 = (float(x) for x in np.asarray(sides, dtype=float))
    x = (a12 ** 2 + a31 ** 2 - a23 ** 2) / (2.0 * a12) if a12 > 0 else 0.0
    y2 = a31 ** 2 - x ** 2
    if not (a12 > 0 and y2 > 0):
        raise UserError(f"anchor distances {a12:.6f}, {a23:.6f}, {a31:.6f} m do not form a triangle")
    tri = np.array([[0.0, 0.0, 0.0], [a12, 0.0, 0.0], [x, np.sqrt(y2), 0.0]])
    P0 = np.asarray(nominal, dtype=float)
    ct, c0 = tri.mean(axis=0), P0.mean(axis=0)
    # one triangle: one 3x3 SVD (fit_platform's batched closed form costs 15x more for m = 1)
    R = _kabsch(tri - ct, (P0 - c0)[None])[0]
    out: np.ndarray = (tri - ct) @ R.T + c0
    return out


def sensor_forward_displacement_batch(robot: LegsLike, joints: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Sensor-based forward displacement (sec. 3.2.1) for joints (m,N): poses (m,4,4), RMS (m,).

    At home the fit is exact; an elbow reading 10 mrad off leaves a residual of 1.2 mm:

    >>> J = paper_robot.kin.mode.home_joints
    >>> bad = J.copy(); bad[2] += 0.01
    >>> poses, rms = sensor_forward_displacement_batch(paper_robot, np.stack([J, bad]))
    >>> np.allclose(poses[0], paper_robot.kin.mode.home_T_BA), rms.round(6)
    (True, array([0.      , 0.001249]))
    """
    return fit_platform(as_legs(robot).anchor_points, leg_ends(robot, joints))


def sensor_forward_displacement(robot: LegsLike, joints: npt.ArrayLike) -> tuple[np.ndarray, float]:
    """Sensor-based forward displacement (sec. 3.2.1): all joints known.

    Each leg end p_i follows from eq. (8); the platform frame is the least-squares
    rigid fit of the anchors p''_i onto them (:func:`fit_platform`). Returns
    (T_B,A (4,4), residual_m: the RMS distance of the fitted anchors from the leg
    ends, 0 for consistent readings).

    >>> T, residual = sensor_forward_displacement(paper_robot, paper_robot.kin.mode.home_joints)
    >>> round(float(T[2, 3]), 4), residual < 1e-15
    (0.3848, True)
    """
    T, rms = sensor_forward_displacement_batch(robot, np.asarray(joints, dtype=float)[None])
    return T[0], float(rms[0])


def distance_jacobian_wrt_passive(robot: LegsLike,
                                  joints: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], np.ndarray]:
    """Leg-end distances a (m,P) and J_f = da/dq_passive (m,P,n_p) of eq. (9), batched: the
    passive columns of :func:`~modular_pkm.kinematics.legs.distance_jacobian_wrt_joints`.
    Also returns the leg Jacobians (list of (m,3,n_i)) and leg ends (m,k,3).

    At home the paper robot's leg ends are as far apart as its anchors, 0.41 sqrt(3) m; its
    three elbows, the passive joints, change the three distances:

    >>> a, Jf, jacs, ends = distance_jacobian_wrt_passive(paper_robot, paper_robot.kin.mode.home_joints)
    >>> a.round(6), Jf.shape, len(jacs), ends.shape
    (array([[0.710141, 0.710141, 0.710141]]), (1, 3, 3), 3, (1, 3, 3))
    """
    kin = as_legs(robot)
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    _, _, leg_pas = index_sets(kin)
    pts, jacs = [], []
    for L, sl in zip(kin.legs, kin.joint_slices):
        p, J = leg_end_jacobian_wrt_joints(L.chain, joints[:, sl])
        pts.append(p)
        jacs.append(J)
    a, Jf = distance_jacobian_wrt_joints(pts, [J[:, :, lp] for J, lp in zip(jacs, leg_pas)], kin.anchor_pairs)
    return a, Jf, jacs, np.stack(pts, axis=1)


def _normalised_det(J: np.ndarray) -> np.ndarray:
    """|det J| / prod |columns| in [0, 1] (Hadamard), signed: 0 at a singularity."""
    norms = np.prod(np.linalg.norm(J, axis=-2), axis=-1)
    det = det3(J) if J.shape[-2:] == (3, 3) else np.linalg.det(J)
    with np.errstate(invalid="ignore", divide="ignore"):
        out: np.ndarray = np.where(norms > 0, det / norms, 0.0)
    return out


def _branch_state(kin: LegSet, jacs: list[np.ndarray], Jf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signs that label the assembly branch: det of each square leg Jacobian and of
    J_f (when square), plus per-leg singularity flags (folded, singular)."""
    signs: list[np.ndarray] = []
    folded: list[np.ndarray] = []
    singular: list[np.ndarray] = []
    for L, J in zip(kin.legs, jacs):
        act = L.active_mask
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


#: why a forward displacement is not ok, by :class:`~modular_pkm.kinematics.legs.Status` code
FD_REASONS = {int(s): REASONS[s] for s in (Status.NEWTON_FAILED, Status.OTHER_BRANCH, Status.FOLDED,
                                           Status.SINGULAR, Status.PASSIVE_OUTSIDE_LIMITS)}


@single_threaded_blas()
def _fd_core(kin: LegSet, active: npt.ArrayLike, guesses: Optional[npt.ArrayLike], max_iter: int = 40,
             step_cap: float = 0.3) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Batched Newton on the leg-end distances (eq. 9-10) for the passive joints.

    q_p <- q_p + J_f^-1 (a0 - a(q)), steps capped at ``step_cap`` rad (m for
    prismatic / 6), from the guesses' passive joints. The legs are held at the
    active joints once (:func:`~.held.hold_actives`), so a step evaluates only the
    passive joints' motion; rows leave the batch as they converge. Returns joints
    (m,N), poses, code (m,) (:class:`Status`), iterations (m,), residual (m,)."""
    act, pas, leg_pas = index_sets(kin)
    active = np.atleast_2d(np.asarray(active, dtype=float))
    m = active.shape[0]
    N = len(kin.joint_names)
    if active.shape[1] != len(act):
        raise ValueError(f"{len(act)} active joints expected, got {active.shape[1]}")
    if guesses is None:
        guesses = working_mode(kin).home_joints
    guesses = np.asarray(guesses, dtype=float)
    # the branch to stay on: one guess for all rows is labelled once, not m times
    _, Jf0, jacs0, _ = distance_jacobian_wrt_passive(kin, guesses.reshape(-1, N))
    sig0, _, _ = _branch_state(kin, jacs0, Jf0)
    X = np.array(np.broadcast_to(guesses, (m, N)))
    X[:, act] = active
    held = [hold_actives(L.chain, lp, X[:, sl]) for L, sl, lp in zip(kin.legs, kin.joint_slices, leg_pas)]
    A = kin.anchor_points
    pairs = kin.anchor_pairs
    a0 = np.array([np.linalg.norm(A[i] - A[j]) for i, j in pairs])
    col0 = np.cumsum([0] + [len(lp) for lp in leg_pas])
    cap = np.where(kin.revolute_mask[pas], step_cap, step_cap / 6)
    Qp = X[:, pas]                       # the passive joints of every row, updated as rows finish
    iters = np.zeros(m, dtype=int)
    resid = np.full(m, np.inf)
    rows, q, legs = np.arange(m), Qp.copy(), held
    for it in range(max_iter + 1):
        ends = [L.end(q[:, col0[i]:col0[i + 1]]) for i, L in enumerate(legs)]
        a, Jf = distance_jacobian_wrt_joints([p for p, _ in ends], [J for _, J in ends], pairs)
        e = a0 - a
        resid[rows] = np.max(np.abs(e), axis=1)
        Qp[rows] = q
        done = ~(resid[rows] >= NEWTON_TOL)         # also stops NaN rows
        if done.any():
            keep = ~done
            rows, q, Jf, e = rows[keep], q[keep], Jf[keep], e[keep]
            legs = [L.take(keep) for L in legs]
        if rows.size == 0 or it == max_iter:
            break
        dq = solve3(Jf, e) if Jf.shape[1:] == (3, 3) else _lstsq_normal(Jf, e)
        bad = ~np.all(np.isfinite(dq), axis=1)
        if bad.any():
            dq[bad] = _lstsq_normal(Jf[bad], e[bad])
        s = np.max(np.abs(dq) / cap, axis=1)
        q = q + dq / np.maximum(np.nan_to_num(s, nan=1.0), 1.0)[:, None]
        iters[rows] += 1
    X[:, pas] = Qp
    code = np.where(resid < SOLVED_TOL, Status.OK, Status.NEWTON_FAILED)
    # wrap the passive joints into their limits
    X, inside = wrap_into_limits(X, kin.lower, kin.upper, kin.revolute_mask)
    # the branch reached: whole leg Jacobians from the held legs (angles mod 2 pi do not matter)
    ends = [L.jacobian(Qp[:, col0[i]:col0[i + 1]]) for i, L in enumerate(held)]
    pts, jacs1 = [p for p, _ in ends], [J for _, J in ends]
    _, Jf1 = distance_jacobian_wrt_joints(pts, [J[:, :, lp] for J, lp in zip(jacs1, leg_pas)], pairs)
    sig1, folded, singular = _branch_state(kin, jacs1, Jf1)
    ok0 = code == Status.OK
    code[ok0 & ~inside] = Status.PASSIVE_OUTSIDE_LIMITS
    code[ok0 & singular.any(axis=1)] = Status.SINGULAR
    code[ok0 & folded.any(axis=1)] = Status.FOLDED
    code[ok0 & np.any(sig1 != sig0, axis=1) & ~folded.any(axis=1) & ~singular.any(axis=1)] = Status.OTHER_BRANCH
    poses, _ = fit_platform(kin.anchor_points, np.stack(pts, axis=1))
    return X, poses, code, iters, resid


def _lstsq_normal(J: np.ndarray, e: np.ndarray) -> np.ndarray:
    JtJ = np.einsum("mij,mik->mjk", J, J)
    lam = 1e-14 * np.trace(JtJ, axis1=1, axis2=2)[:, None, None] + 1e-300
    out: np.ndarray = np.linalg.solve(JtJ + lam * np.eye(J.shape[2]), np.einsum("mij,mi->mj", J, e)[..., None])[..., 0]
    return out


def forward_displacement_batch(robot: LegsLike, active: npt.ArrayLike,
                               guesses: Optional[npt.ArrayLike] = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Numerical forward displacement for many active-joint sets, vectorised over poses.

    ``active`` (m, n_active) in ``robot.active_names`` order; ``guesses`` (m,N) or
    (N,) full joint vectors to start from (default: the working mode's home). Returns joints
    (m,N), platform poses (m,4,4) and ok (m,) (converged, on the guess's branch,
    not folded or singular, passive joints within limits). See
    :func:`forward_displacement` for the method.

    The home actives give home back; every active joint 10 mrad further lowers the platform
    3.2 mm, on the same branch:

    >>> a = paper_robot.kin.mode.home_joints[paper_robot.active_mask]
    >>> X, poses, ok = forward_displacement_batch(paper_robot, np.stack([a, a + 0.01]))
    >>> ok, np.allclose(X[0], paper_robot.kin.mode.home_joints), poses[:, 2, 3].round(4)
    (array([ True,  True]), True, array([0.3848, 0.3816]))
    """
    X, poses, code, _, _ = _fd_core(as_legs(robot), active, guesses)
    return X, poses, code == Status.OK


def forward_displacement(robot: LegsLike, active: npt.ArrayLike, guess: Optional[npt.ArrayLike] = None) -> FDResult:
    """Numerical forward displacement (sec. 3.2.2): active joints -> passive joints and T_B,A.

    The leg ends p_i(q) (eq. 8) must be as far apart as the anchors: for each
    leg pair, a_ab(q) = |p_a - p_b| = |p''_a - p''_b|. Newton's method on the
    passive joints, eq. (9)-(10):

        da = J_f dq,    q^(k+1) = q^(k) + J_f^-1 (a0 - a(q^(k)))

    with the analytic J_f of :func:`distance_jacobian_wrt_passive` (POE leg Jacobians, equal
    to Pinocchio's frame Jacobians). Then the platform pose by the sensor-based
    fit. Starts from ``guess`` (a full joint vector: the previous pose) or the
    working mode's home; steps are capped so the iterate stays near its branch, and the
    result is checked: the signs of the leg Jacobians' and J_f's determinants
    must be those at the guess, no leg may be folded (its end on its active axes:
    the paper robot's q_i3 = pi/2 self-motion) or singular, and the passive
    joints must be within limits. Failure is reported in ``ok``/``reason``.

    >>> a = paper_robot.kin.mode.home_joints[paper_robot.active_mask]
    >>> fd = forward_displacement(paper_robot, a + 0.01)
    >>> fd.ok, fd.iterations, fd.residual < 1e-13, fd.joints[2::3].round(4)      # the elbows
    (True, 3, True, array([0.2651, 0.2651, 0.2651]))
    >>> far = forward_displacement(paper_robot, a + 1.5)                  # 1.5 rad on every actuator
    >>> far.ok, far.reason
    (False, "converged to the folded self-motion (a leg end on its active joints' axes)")
    """
    X, poses, code, iters, resid = _fd_core(as_legs(robot), np.asarray(active, dtype=float)[None], guess)
    c = Status(int(code[0]))
    return FDResult(joints=X[0], T_BA=poses[0], ok=c == Status.OK, iterations=int(iters[0]),
                    residual=float(resid[0]), reason=REASONS[c])
