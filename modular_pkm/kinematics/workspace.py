"""Workspace: the actuation Jacobian's condition (a singularity measure), the working
mode (home pose and leg branches), and random reachable poses around home.

The working mode of a model comes from its sidecar (``model.mode``); a model
without one gets the mode :func:`search_home` finds, deterministically. An
inherited mode (a calibrated or perturbed copy of a model) is *settled* on the
copy: the same home platform pose, each leg's IK branch with the mode's branch
sign nearest the inherited home joints, so the copy's home joints close its
own loops exactly.
"""
from __future__ import annotations

import itertools
import weakref

import numpy as np

from .. import poe
from ..errors import UserError
from ..model import KinematicModel, ModelLike, WorkingMode, as_model
from .forward import sensor_forward_displacement_batch
from .ik import leg_branches_batch, leg_ik, leg_ik_batch, leg_ik_newton, platform_ik_batch
from .legs import anchors_in_base, index_sets, leg_branch_signs, leg_end_jacobian_wrt_joints, leg_ends


def actuation_jacobian(robot: ModelLike, joints, poses=None) -> np.ndarray:
    """K (m,6,n_active): active joint rates -> platform twist (v at A's origin, w; base frame).

    Each closure i asks the leg-end velocity to equal the anchor's:
    J_i,a qd_i,a + J_i,p qd_i,p = v - [r_i]x w, r_i = R p''_i. Collect the passive
    rates and the twist as unknowns, C [qd_p; t] = -B qd_a, so K = -(C^-1 B)[twist rows]
    (the passive joints eliminated through the closures). K is the inverse of the
    actuation Jacobian (twist -> active rates); both have the same condition
    number. Rows with C singular (the folded self-motion, a direct singularity)
    come back as NaN."""
    model = as_model(robot)
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    m = joints.shape[0]
    if poses is None:
        poses, _ = sensor_forward_displacement_batch(model, joints)
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    act, pas, _ = index_sets(model)
    k = len(model.legs)
    r = np.einsum("mij,kj->mki", poses[:, :3, :3], model.anchor_points)
    C = np.zeros((m, 3 * k, len(pas) + 6))
    B = np.zeros((m, 3 * k, len(act)))
    ca = cp = 0
    for i, (L, sl) in enumerate(zip(model.legs, model.joint_slices)):
        _, J = leg_end_jacobian_wrt_joints(L.chain, joints[:, sl])
        a_mask = L.active_mask
        rows = slice(3 * i, 3 * i + 3)
        B[:, rows, ca:ca + a_mask.sum()] = J[:, :, a_mask]
        C[:, rows, cp:cp + (~a_mask).sum()] = J[:, :, ~a_mask]
        ca += a_mask.sum()
        cp += (~a_mask).sum()
        C[:, rows, len(pas):len(pas) + 3] = -np.eye(3)
        C[:, rows, len(pas) + 3:] = poe.skew(r[:, i])   # -(-[r]x)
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


def _length_scale(model: KinematicModel) -> float:
    """RMS anchor radius about the platform origin (m): makes twists and rates commensurate."""
    return float(np.sqrt(np.mean(np.sum(model.anchor_points ** 2, axis=1)))) or 1.0


def actuation_condition_batch(robot: ModelLike, joints, poses=None) -> np.ndarray:
    """Condition numbers (m,) of the actuation Jacobian; inf at a singularity.

    Made dimensionless with the length L = RMS anchor radius: the twist as
    (v, L w), prismatic rates divided by L (revolute rates in rad/s)."""
    model = as_model(robot)
    K = actuation_jacobian(model, joints, poses)
    L = _length_scale(model)
    K[:, 3:, :] *= L
    K[:, :, model.prismatic_mask[model.active_mask]] *= L
    out = np.full(K.shape[0], np.inf)
    good = np.all(np.isfinite(K), axis=(1, 2))
    if good.any():
        s = np.linalg.svd(K[good], compute_uv=False)
        with np.errstate(divide="ignore"):
            out[good] = np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)
    return out


def actuation_condition(robot: ModelLike, joints) -> float:
    """Condition number sigma_max / sigma_min of the actuation Jacobian (a singularity
    measure: 1 is isotropic, inf singular), made dimensionless as in
    :func:`actuation_condition_batch` (twist at the platform origin). The pose
    comes from the sensor-based forward displacement of ``joints``."""
    return float(actuation_condition_batch(robot, np.asarray(joints, dtype=float)[None])[0])


# =============================================================== workspace

def level_pose(robot: ModelLike, z, yaw=0.0) -> np.ndarray:
    """Level platform poses (m,4,4): heights z (m,), yaw about the base z (m,) or scalar,
    the anchor centroid above the centroid of the legs' first joint frames."""
    model = as_model(robot)
    mounts = np.array([L.chain.frames[0][:3, 3] for L in model.legs]).mean(axis=0)
    z = np.atleast_1d(np.asarray(z, dtype=float))
    yaw = np.broadcast_to(np.asarray(yaw, dtype=float), z.shape)
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.broadcast_to(np.eye(4), (z.size, 4, 4)).copy()
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    ca = np.einsum("mij,j->mi", T[:, :3, :3], model.anchor_points.mean(axis=0))
    T[:, 0, 3] = mounts[0] - ca[:, 0]
    T[:, 1, 3] = mounts[1] - ca[:, 1]
    T[:, 2, 3] = z - ca[:, 2]
    return T


def _reach(model: KinematicModel) -> float:
    """An upper bound on a leg's reach: the lengths along it plus prismatic strokes."""
    best = 0.0
    for L in model.legs:
        c = L.chain
        length = sum(np.linalg.norm(f[:3, 3]) for f in c.frames[1:]) + np.linalg.norm(c.tip[:3, 3])
        stroke = np.nan_to_num(np.maximum(np.abs(L.lower), np.abs(L.upper)), posinf=1.0)
        best = max(best, float(length + np.sum(stroke[c.prismatic])))
    return best


def _all_legs_ok(model: KinematicModel, poses) -> np.ndarray:
    P = anchors_in_base(model, poses)
    ok = np.ones(len(poses), dtype=bool)
    for i in range(len(model.legs)):
        ok &= leg_ik_batch(model, i, P[:, i])[1]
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


#: actuation conditions within this relative tolerance tie in :func:`search_home`
HOME_TIE_RTOL = 1e-6


def search_home(robot: ModelLike, n_grid: int = 61, yaw_deg=None, branches=None) -> WorkingMode:
    """Find a working mode: the home pose and the IK branches there, deterministically.

    The platform level (its z along the base z) with its anchor centroid above the
    centroid of the legs' first joint frames. For each yaw about the vertical in
    ``yaw_deg`` (default -60..60 deg, 5 deg steps): the height mid-way through
    the longest run of heights above the mounts (base z up) where every leg
    reaches its anchor within its joint limits (a grid of ``n_grid`` heights over
    the legs' reach, the ends refined by bisection), and there the best IK branch
    combination. The yaw and branches with the smallest :func:`actuation_condition`
    win. **Ties** -- conditions within :data:`HOME_TIE_RTOL` (relative), as the
    paper robot's yaw +40 and -40 deg homes, mirror images with equal conditions
    1.604616 -- go to the smaller |yaw|, then the positive yaw, then the first
    branch combination in IK order. The yaw matters: the paper robot's
    yaw-0 level pose is a direct singularity for every height (each anchor lies in
    the plane of its leg normal to axis 1, so a yaw-and-heave twist moves the
    platform with the actives locked); its home is z = 0.39 m, yaw 40 deg.
    When no level pose works, :func:`general_home_pose` searches tilted and
    off-centre poses. UserError if neither finds one.

    ``branches`` (one sign per leg, 0 = any): only branch combinations with these
    signs compete, when some level home has them (the mode joint readings are in,
    :func:`mode_for_readings`; the paper robot's mirror home has the opposite signs).
    """
    model = as_model(robot)
    yaws = np.deg2rad(np.arange(-60.0, 60.0 + 1e-9, 5.0) if yaw_deg is None
                      else np.atleast_1d(np.asarray(yaw_deg, dtype=float)))
    mounts_z = np.mean([L.chain.frames[0][2, 3] for L in model.legs])
    reach = _reach(model)
    zs = mounts_z + np.linspace(0.0, reach, n_grid)[1:]
    Y, G = yaws.size, zs.size
    ok = _all_legs_ok(model, level_pose(model, np.tile(zs, Y), np.repeat(yaws, G))).reshape(Y, G)
    runs = [(k, _longest_run(ok[k])) for k in range(Y)]
    runs = [(k, r) for k, r in runs if r is not None]
    if not runs:
        return _general_mode(robot, "no level platform pose is reachable by all legs")
    ks = np.array([k for k, _ in runs])
    lo_ok = np.array([zs[r[0]] for _, r in runs])
    hi_ok = np.array([zs[r[1]] for _, r in runs])
    lo_bad = np.array([zs[r[0] - 1] if r[0] > 0 else mounts_z for _, r in runs])
    hi_bad = np.array([zs[r[1] + 1] if r[1] + 1 < G else mounts_z + reach for _, r in runs])
    for _ in range(12):
        m_lo, m_hi = 0.5 * (lo_ok + lo_bad), 0.5 * (hi_ok + hi_bad)
        good = _all_legs_ok(model, level_pose(model, np.concatenate([m_lo, m_hi]),
                                              np.concatenate([yaws[ks], yaws[ks]])))
        g_lo, g_hi = good[: ks.size], good[ks.size:]
        lo_ok, lo_bad = np.where(g_lo, m_lo, lo_ok), np.where(g_lo, lo_bad, m_lo)
        hi_ok, hi_bad = np.where(g_hi, m_hi, hi_ok), np.where(g_hi, hi_bad, m_hi)
    # each yaw's candidate home: every branch combination, all yaws in one batch per leg
    # (IK) and one for the conditions (a call per yaw and leg was most of the search)
    Ts = level_pose(model, 0.5 * (lo_ok + hi_ok), yaws[ks])
    P = anchors_in_base(model, Ts)
    per_leg = [leg_branches_batch(model, i, P[:, i]) for i in range(len(model.legs))]
    combos = [list(itertools.islice(itertools.product(*(b[r] for b in per_leg)), 512)) for r in range(ks.size)]
    rows = [r for r in range(ks.size) if combos[r]]
    found = []          # (condition, |yaw|, -yaw, T, joints) of each yaw's best branch combination
    if rows:
        J_all = np.array([np.concatenate(c) for r in rows for c in combos[r]])
        T_all = np.concatenate([np.broadcast_to(Ts[r], (len(combos[r]), 4, 4)) for r in rows])
        cond_all = actuation_condition_batch(model, J_all, T_all)
        if branches is not None:
            want = np.asarray(branches, dtype=int)
            match = np.all((leg_branch_signs(model, J_all) == want) | (want == 0), axis=1)
            if np.any(match & np.isfinite(cond_all)):
                cond_all = np.where(match, cond_all, np.inf)
        ends = np.cumsum([len(combos[r]) for r in rows])
        for r, cond, J in zip(rows, np.split(cond_all, ends[:-1]), np.split(J_all, ends[:-1])):
            if not np.isfinite(cond).any():
                continue
            j = int(np.flatnonzero(cond <= np.min(cond) * (1.0 + HOME_TIE_RTOL))[0])
            yaw = float(yaws[ks[r]])
            found.append((float(cond[j]), abs(yaw), -yaw, Ts[r], J[j].copy()))
    if not found:
        return _general_mode(robot, "every reachable level platform pose is singular")
    c_min = min(f[0] for f in found)
    best = min((f for f in found if f[0] <= c_min * (1.0 + HOME_TIE_RTOL)), key=lambda f: (f[1], f[2]))
    T, J = best[3], best[4]
    return WorkingMode(home_T_BA=T, home_joints=J, branches=tuple(leg_branch_signs(model, J)[0]))


def _general_mode(robot: ModelLike, level_reason: str) -> WorkingMode:
    model = as_model(robot)
    try:
        T, J = general_home_pose(robot)
    except UserError as exc:
        raise UserError(f"{model.source}: {level_reason}, {str(exc).split(': ', 1)[-1]}") from None
    return WorkingMode(home_T_BA=T, home_joints=J, branches=tuple(leg_branch_signs(model, J)[0]))


#: Candidate poses of :func:`general_home_pose` and its largest platform tilt (deg).
GENERAL_HOME_SAMPLES = (1500, 45.0)


def general_home_pose(robot: ModelLike, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A home pose not limited to level ones: (T_B,A, joints), or UserError.

    Random platform poses: heights over the legs' reach above the centroid of their
    first joint frames, yaw within +-60 deg, then horizontal offsets up to half the
    reach and a tilt (rotation vector) up to :data:`GENERAL_HOME_SAMPLES` deg per
    axis (a quarter of the candidates each within 2 %, 10 %, 30 % and all of those).
    Of those every leg reaches within its limits, with a finite actuation condition
    and (for a robot with geometry) no collision
    (:func:`modular_pkm.collisions.collision_checker`), the one farthest from any
    joint limit (each joint's margin as a fraction of its range) wins: a home with
    room to move, e.g. mid-stroke for Cartesian PPP legs.
    """
    from ..collisions import collision_checker

    model = as_model(robot)
    n, tilt = GENERAL_HOME_SAMPLES
    rng = np.random.default_rng(seed)
    mounts = np.array([L.chain.frames[0][:3, 3] for L in model.legs]).mean(axis=0)
    reach = _reach(model)
    spread = np.repeat([0.02, 0.1, 0.3, 1.0], -(-n // 4))[:n, None]
    T = level_pose(model, np.zeros(n), rng.uniform(-np.pi / 3, np.pi / 3, n))   # yaw as the level search
    T[:, :3, 3] = mounts + rng.uniform(-1.0, 1.0, (n, 3)) * spread * [0.5 * reach, 0.5 * reach, 0.0]
    T[:, 2, 3] += rng.uniform(0.0, reach, n)
    T[:, :3, :3] = rotvec_to_matrix(rng.uniform(-1.0, 1.0, (n, 3)) * spread * np.deg2rad(tilt)) @ T[:, :3, :3]
    J, ok = platform_ik_batch(model, T, np.zeros(len(model.joint_names)))
    if ok.any():
        cond = np.full(n, np.inf)
        cond[ok] = actuation_condition_batch(model, J[ok], T[ok])
        ok &= np.isfinite(cond)
    free = collision_checker(robot)
    if free is not None and ok.any():
        ok[ok] = free(J[ok], T[ok])
    if not ok.any():
        raise UserError(f"{model.source}: nor any of {n} tilted or off-centre poses "
                        "(reachable, non-singular, collision-free)")
    lo = np.concatenate([L.lower for L in model.legs])
    hi = np.concatenate([L.upper for L in model.legs])
    span = np.where(np.isfinite(hi - lo), hi - lo, 2 * np.pi)
    margin = np.min(np.minimum(J - lo, hi - J) / span, axis=1)
    k = int(np.flatnonzero(ok)[np.argmax(margin[ok])])
    return T[k].copy(), J[k].copy()


def settle_mode(robot: ModelLike, mode: WorkingMode) -> WorkingMode:
    """``mode`` (e.g. inherited from the nominal model) made exact on ``robot``'s model:
    the same home platform pose, and per leg the IK branch within the limits whose
    branch sign is the mode's, nearest the mode's home joints. A mode that is already
    exact on the model (:func:`mode_fits`: a sidecar's, read back) is returned as it is.
    UserError if the model cannot reach that home pose in that mode."""
    model = as_model(robot)
    with np.errstate(all="ignore"):      # a hostile sidecar's 1e300 home: refused below, not warned about
        return _settled(model, mode)


def _settled(model: KinematicModel, mode: WorkingMode) -> WorkingMode:
    if mode_fits(model, mode):
        return mode
    P = anchors_in_base(model, mode.home_T_BA[None])[0]
    J = np.array(mode.home_joints, dtype=float)
    near = np.zeros(len(model.legs), dtype=bool)     # Newton from the mode's home joints: close and solved
    for i, sl in enumerate(model.joint_slices):
        q, ok = leg_ik_newton(model, i, P[i], mode.home_joints[sl])
        if ok and np.linalg.norm(q - mode.home_joints[sl]) < NEARBY_BRANCH:
            J[sl], near[i] = q, True
    signs = leg_branch_signs(model, J)[0]
    for i, (L, sl) in enumerate(zip(model.legs, model.joint_slices)):
        if near[i] and (mode.branches[i] == 0 or signs[i] == mode.branches[i]):
            continue                                  # the branch listing every branch would pick
        ref = mode.home_joints[sl]
        cands = [b for b in leg_ik(model, i, P[i], ref).branches
                 if mode.branches[i] == 0 or _leg_sign(model, i, b) == mode.branches[i]]
        if not cands:
            raise UserError(f"{model.source}: leg {L.name} cannot reach the working mode's home pose "
                            f"on its branch (sign {mode.branches[i]:+d}); remove working_mode from "
                            "its sidecar to search a home afresh")
        J[sl] = min(cands, key=lambda b: float(np.sum((b - ref) ** 2)))
    return WorkingMode(home_T_BA=mode.home_T_BA, home_joints=J, branches=tuple(leg_branch_signs(model, J)[0]))


#: :func:`mode_fits`: how far (m) a leg end may be from its anchor at the mode's home
MODE_CLOSURE_TOL = 1e-9
#: :func:`settle_mode`: a solution Newton (:func:`~modular_pkm.kinematics.ik.leg_ik_newton`,
#: 4-5 steps) reaches from the mode's home joints this close to them (rad or m, Euclidean
#: per leg), on the mode's branch, is taken as the nearest branch: the branches of
#: one leg lie far apart (the paper robot's elbow branches 2.6 rad; Table I errors move
#: the home joints 0.08 rad), so a closer second one would mean a leg at a singularity
NEARBY_BRANCH = 0.5


def mode_fits(robot: ModelLike, mode: WorkingMode) -> bool:
    """Whether ``mode`` is exact on ``robot``'s model as it stands: at its home joints
    (within the joint limits) every leg end meets its anchor at the home pose to
    :data:`MODE_CLOSURE_TOL` and every leg is on the mode's branch. One forward
    kinematics per leg instead of the IK of :func:`settle_mode`."""
    model = as_model(robot)
    J = mode.home_joints
    if J.shape != (len(model.joint_names),) or not np.all((J >= model.lower) & (J <= model.upper)):
        return False
    gap = leg_ends(model, J)[0] - anchors_in_base(model, mode.home_T_BA[None])[0]
    if not np.max(np.linalg.norm(gap, axis=1)) <= MODE_CLOSURE_TOL:
        return False
    return tuple(int(b) for b in leg_branch_signs(model, J)[0]) == tuple(mode.branches)


def _leg_sign(model: KinematicModel, leg: int, q) -> int:
    full = np.zeros(len(model.joint_names))
    full[model.joint_slices[leg]] = q
    return int(leg_branch_signs(model, full)[0, leg])


_MODES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def readings_branches(robot: ModelLike, joints) -> tuple[int, ...]:
    """Per leg the branch sign most of the joint readings (m,N) are on (0 where the
    leg has no sign or no reading decides)."""
    signs = leg_branch_signs(as_model(robot), joints)
    return tuple(int(np.sign(np.sum(signs[:, i]))) for i in range(signs.shape[1]))


def mode_for_readings(robot: ModelLike, joints) -> WorkingMode:
    """The working mode of ``robot``, found (when its sidecar has none and it inherits
    none) among the homes on the branches the joint readings ``joints`` (m,N) are on.

    A robot written before sidecars carried ``working_mode`` (an old calibrated URDF)
    would otherwise get the mode :func:`search_home` prefers, which may be the mirror
    of the machine's (the paper robot's +-40 deg yaw homes; calibration errors break
    their tie either way); the readings are the machine's, so their branch signs say
    which. A robot with a mode keeps it; so does one whose mode was found already."""
    model = as_model(robot)
    if model.mode is None and model.inherits is None and model not in _MODES:
        _MODES[model] = search_home(model, branches=readings_branches(model, joints))
    return working_mode(model)


def working_mode(robot: ModelLike) -> WorkingMode:
    """The working mode of ``robot``'s model: its own (from the sidecar) or the one of
    the model it was derived from, settled on this model (:func:`settle_mode`), or
    else the one :func:`search_home` finds. Computed once per model object."""
    model = as_model(robot)
    mode = _MODES.get(model)
    if mode is None:
        if model.mode is not None:
            mode = settle_mode(model, model.mode)
        elif model.inherits is not None:
            mode = settle_mode(model, working_mode(model.inherits))
        else:
            mode = search_home(model)
        _MODES[model] = mode
    return mode


def home_pose(robot: ModelLike) -> tuple[np.ndarray, np.ndarray]:
    """The home pose of the working mode: (T_B,A (4,4), joints (N,)).

    See :func:`working_mode` (where it comes from) and :func:`search_home` (how a
    model without one gets it, ties included)."""
    mode = working_mode(robot)
    return np.array(mode.home_T_BA), np.array(mode.home_joints)


def rotvec_to_matrix(v) -> np.ndarray:
    """Rotation matrices (m,3,3) from rotation vectors (m,3) (Rodrigues, eq. 6)."""
    v = np.asarray(v, dtype=float)
    th = np.linalg.norm(v, axis=1)
    W = poe.skew(v / np.where(th > 0, th, 1.0)[:, None])
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    return np.eye(3) + s * W + (1 - c) * W @ W


def sample_poses(robot: ModelLike, n: int, seed: int = 0, translation: float = 0.03, rotation_deg: float = 5.0,
                 max_condition: float | None = None, home=None, collisions: bool = True,
                 max_tries: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random reachable platform poses around home: (poses (n,4,4), joints (n,N)).

    Translations uniform in +-``translation`` m per base axis, rotations about the
    platform origin by a rotation vector uniform in +-``rotation_deg`` per axis;
    kept when every leg's IK (seeded by the working mode's home joints, so in that
    mode) is within limits and the actuation condition is at most
    ``max_condition`` (default 3x home's), so away from singularities, and, for a
    robot with collision geometry, no two bodies collide
    (:func:`modular_pkm.collisions.collision_checker`; ``collisions=False`` skips that).
    ``home`` = (T, joints) to sample around another pose. UserError if too few
    poses qualify in ``max_tries`` batches of candidates.
    """
    from ..collisions import collision_checker

    model = as_model(robot)
    free = collision_checker(robot) if collisions else None
    T0, J0 = home_pose(model) if home is None else home
    c0 = actuation_condition_batch(model, J0[None], T0[None])[0]
    cmax = 3.0 * c0 if max_condition is None else float(max_condition)
    rng = np.random.default_rng(seed)
    poses, joints = [], []
    got, tries = 0, 0
    while got < n:
        tries += 1
        if tries > max_tries:
            raise UserError(f"{model.source}: found only {got} of {n} reachable, well-conditioned"
                            f"{', collision-free' if free is not None else ''} poses "
                            f"within {translation} m / {rotation_deg} deg of home")
        k = max(2 * (n - got), 16)
        dp = rng.uniform(-translation, translation, (k, 3))
        rv = rng.uniform(-1.0, 1.0, (k, 3)) * np.deg2rad(rotation_deg)
        T = np.broadcast_to(T0, (k, 4, 4)).copy()
        T[:, :3, :3] = T0[:3, :3] @ rotvec_to_matrix(rv)
        T[:, :3, 3] += dp
        J, ok = platform_ik_batch(model, T, J0)
        if ok.any():
            cond = np.full(k, np.inf)
            cond[ok] = actuation_condition_batch(model, J[ok], T[ok])
            ok &= cond <= cmax
        if free is not None and ok.any():
            ok[ok] = free(J[ok], T[ok])
        take = np.nonzero(ok)[0][: n - got]
        poses.append(T[take])
        joints.append(J[take])
        got += take.size
    return np.concatenate(poses), np.concatenate(joints)
