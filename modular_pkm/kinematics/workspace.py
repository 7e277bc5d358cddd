"""Workspace: the actuation Jacobian's condition (a singularity measure), the home
pose found automatically, and random reachable poses around it.
"""
from __future__ import annotations

import itertools
import weakref

import numpy as np

from .. import poe
from ..errors import UserError
from .forward import sensor_forward_displacement_batch
from .ik import leg_ik, leg_ik_batch, platform_ik_batch
from .legs import anchors_in_base, index_sets, leg_limits, leg_points_jacobians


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
    act, pas, leg_pas = index_sets(robot)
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

def level_pose(robot, z, yaw=0.0):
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
    P = anchors_in_base(robot, poses)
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
    ok = _all_legs_ok(robot, level_pose(robot, np.tile(zs, Y), np.repeat(yaws, G))).reshape(Y, G)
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
        good = _all_legs_ok(robot, level_pose(robot, np.concatenate([m_lo, m_hi]),
                                               np.concatenate([yaws[ks], yaws[ks]])))
        g_lo, g_hi = good[: ks.size], good[ks.size:]
        lo_ok, lo_bad = np.where(g_lo, m_lo, lo_ok), np.where(g_lo, lo_bad, m_lo)
        hi_ok, hi_bad = np.where(g_hi, m_hi, hi_ok), np.where(g_hi, hi_bad, m_hi)
    best = None
    for k, z in zip(ks, 0.5 * (lo_ok + hi_ok)):
        T = level_pose(robot, z, yaws[k])[0]
        P = anchors_in_base(robot, T[None])[0]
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


def rotvec_to_matrix(v):
    """Rotation matrices (m,3,3) from rotation vectors (m,3) (Rodrigues, eq. 6)."""
    th = np.linalg.norm(v, axis=1)
    w = v / np.where(th > 0, th, 1.0)[:, None]
    W = np.zeros((len(v), 3, 3))
    W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    W = W - np.swapaxes(W, 1, 2)
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    return np.eye(3) + s * W + (1 - c) * W @ W


def sample_poses(robot, n: int, seed: int = 0, translation: float = 0.03, rotation_deg: float = 5.0,
                 max_condition: float | None = None, home=None):
    """``n`` random reachable platform poses around home: (poses (n,4,4), joints (n,N)).

    Translations uniform in +-``translation`` m per base axis, rotations about the
    platform origin by a rotation vector uniform in +-``rotation_deg`` per axis;
    kept when every leg's IK (seeded by home's branches) is within limits and the
    actuation condition is at most ``max_condition`` (default 3x home's), so
    away from singularities. ``home`` = (T, joints) to skip recomputing it.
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
            raise UserError(f"{robot.urdf_path}: found only {got} of {n} reachable, well-conditioned poses "
                            f"within {translation} m / {rotation_deg} deg of home")
        k = max(2 * (n - got), 16)
        dp = rng.uniform(-translation, translation, (k, 3))
        rv = rng.uniform(-1.0, 1.0, (k, 3)) * np.deg2rad(rotation_deg)
        T = np.broadcast_to(T0, (k, 4, 4)).copy()
        T[:, :3, :3] = T0[:3, :3] @ rotvec_to_matrix(rv)
        T[:, :3, 3] += dp
        J, ok = platform_ik_batch(robot, T, J0)
        if ok.any():
            cond = np.full(k, np.inf)
            cond[ok] = actuation_condition_batch(robot, J[ok], T[ok])
            ok &= cond <= cmax
        take = np.nonzero(ok)[0][: n - got]
        poses.append(T[take])
        joints.append(J[take])
        got += take.size
    return np.concatenate(poses), np.concatenate(joints)
