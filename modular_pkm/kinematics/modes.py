"""The working mode: found once where a model is made, then carried by the model.

A parallel robot reaches a platform pose in several assembly modes; the joint
readings of a real machine belong to one. Every model carries its mode
(:class:`~modular_pkm.model.working_mode.WorkingMode`), resolved once, here, by
:func:`resolve_working_mode` when :func:`load_robot` reads a robot:

* the sidecar's ``working_mode`` (what ``generate`` and the writers write),
  *settled* on the model (:func:`settle_mode`: exact home joints on its branches);
* else the documented search (:func:`search_home`: deterministic, ties broken
  by a stated rule), on the branches of the joint readings when they are given.

A mode found by the search alone is a guess (``origin == "search"``): the
calibration and the validation give the robot the mode of their readings instead
(:func:`with_readings_mode`), so the library and the command line agree whatever
the order of calls. A derived model (calibrated, simulated actual) keeps its
parent's mode, settled on its own geometry (:func:`with_geometry`).
"""
from __future__ import annotations

import itertools
from typing import Any, Callable, Optional, Sequence, TypeVar, cast

import numpy as np
import numpy.typing as npt

from modular_pkm.kinematics.actuation import actuation_condition_batch
from modular_pkm.kinematics.ik import leg_branches_batch, leg_ik, leg_ik_batch, leg_ik_newton, platform_ik_batch
from modular_pkm.kinematics.legs import anchors_in_base, leg_branch_signs, leg_ends
from modular_pkm.kinematics.vec3 import rotvec_to_matrix
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import KinematicModel, LegSet, LegsLike, ModelLike, as_legs, as_model
from modular_pkm.model.robot import Robot, RobotTree, read_robot, robot_with_model
from modular_pkm.model.working_mode import ModeOrigin, WorkingMode
from modular_pkm.support.errors import UserError

#: ``f(joints (m,N), poses (m,4,4)) -> (m,) bool``: True where no two bodies collide.
CollisionCheck = Callable[[np.ndarray, np.ndarray], np.ndarray]


def level_pose(robot: LegsLike, z: npt.ArrayLike, yaw: npt.ArrayLike = 0.0) -> np.ndarray:
    """Level platform poses (m,4,4): heights z (m,), yaw about the base z (m,) or scalar,
    the anchor centroid above the centroid of the legs' first joint frames.

    The paper robot's anchors and mounts are both centred on the base z axis:

    >>> level_pose(paper_robot, [0.39], np.pi / 2).round(4)
    array([[[ 0.  , -1.  ,  0.  ,  0.  ],
            [ 1.  ,  0.  ,  0.  ,  0.  ],
            [ 0.  ,  0.  ,  1.  ,  0.39],
            [ 0.  ,  0.  ,  0.  ,  1.  ]]])
    """
    kin = as_legs(robot)
    mounts = np.array([L.chain.frames[0][:3, 3] for L in kin.legs]).mean(axis=0)
    heights = np.atleast_1d(np.asarray(z, dtype=float))
    yaws = np.broadcast_to(np.asarray(yaw, dtype=float), heights.shape)
    c, s = np.cos(yaws), np.sin(yaws)
    T: np.ndarray = np.broadcast_to(np.eye(4), (heights.size, 4, 4)).copy()
    T[:, 0, 0], T[:, 0, 1], T[:, 1, 0], T[:, 1, 1] = c, -s, s, c
    ca = np.einsum("mij,j->mi", T[:, :3, :3], kin.anchor_points.mean(axis=0))
    T[:, 0, 3] = mounts[0] - ca[:, 0]
    T[:, 1, 3] = mounts[1] - ca[:, 1]
    T[:, 2, 3] = heights - ca[:, 2]
    return T


def _reach(kin: LegSet) -> float:
    """An upper bound on a leg's reach: the lengths along it plus prismatic strokes."""
    return max(_leg_reach(kin, i) for i in range(len(kin.legs)))


def _leg_reach(kin: LegSet, leg: int) -> float:
    """An upper bound on how far leg ``leg``'s end gets from its first joint's origin."""
    L = kin.legs[leg]
    c = L.chain
    length = sum(np.linalg.norm(f[:3, 3]) for f in c.frames[1:]) + np.linalg.norm(c.tip[:3, 3])
    stroke = np.nan_to_num(np.maximum(np.abs(L.lower), np.abs(L.upper)), posinf=1.0)
    return float(length + np.sum(stroke[c.prismatic]))


def _all_legs_ok(kin: LegSet, poses: np.ndarray) -> np.ndarray:
    """(m,) every leg reaches its anchor within its limits. Cheap first: an anchor beyond a
    leg's reach (:func:`_leg_reach`) fails without an IK, and each leg is solved only where
    the legs before it succeeded."""
    P = anchors_in_base(kin, poses)
    ok = np.ones(len(poses), dtype=bool)
    for i in range(len(kin.legs)):
        origin = kin.legs[i].chain.frames[0][:3, 3]
        ok &= np.linalg.norm(P[:, i] - origin, axis=1) <= _leg_reach(kin, i) * (1.0 + 1e-9)
    for i in range(len(kin.legs)):
        rows = np.flatnonzero(ok)
        if rows.size == 0:
            break
        ok[rows] = leg_ik_batch(kin, i, P[rows, i])[1]
    return ok


def _longest_run(ok: np.ndarray) -> Optional[tuple[int, int]]:
    """(first, last) index of the longest run of True in a 1-D bool array, or None."""
    best: Optional[tuple[int, int]] = None
    start: Optional[int] = None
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


def search_home(robot: LegsLike, n_grid: int = 61, yaw_deg: Any = None, branches: Any = None,
                collision_free: Optional[CollisionCheck] = None) -> WorkingMode:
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
    :func:`with_readings_mode`; the paper robot's mirror home has the opposite signs).
    ``collision_free`` (``f(joints, poses) -> ok``): a yaw whose home collides gives way to
    the next best yaw's (the colliding one stays only when every yaw's collides), and it is the
    collision test of the general search (:func:`general_home_pose`); none, no test. The mode's ``origin``
    is ``"search"``, or ``"readings"`` with ``branches``.

    The paper robot's tie, and the mirror home on the other branches:

    >>> search_home(paper_robot, yaw_deg=[-40, 40])
    WorkingMode(home z=0.3848 m, branches=(1, 1, 1), origin='search')
    >>> mirror = search_home(paper_robot, yaw_deg=[-40, 40], branches=(-1, -1, -1))
    >>> mirror, mirror.home_joints[:3].round(4)
    (WorkingMode(home z=0.3848 m, branches=(-1, -1, -1), origin='readings'), array([-1.6132, -1.2667,  0.2423]))
    """
    kin = as_legs(robot)
    origin: ModeOrigin = "search" if branches is None else "readings"
    yaws = np.deg2rad(np.arange(-60.0, 60.0 + 1e-9, 5.0) if yaw_deg is None
                      else np.atleast_1d(np.asarray(yaw_deg, dtype=float)))
    mounts_z = np.mean([L.chain.frames[0][2, 3] for L in kin.legs])
    reach = _reach(kin)
    zs = mounts_z + np.linspace(0.0, reach, n_grid)[1:]
    Y, G = yaws.size, zs.size
    ok = _all_legs_ok(kin, level_pose(kin, np.tile(zs, Y), np.repeat(yaws, G))).reshape(Y, G)
    found_runs = [(k, _longest_run(ok[k])) for k in range(Y)]
    runs = [(k, r) for k, r in found_runs if r is not None]
    if not runs:
        return _general_mode(robot, "no level platform pose is reachable by all legs", collision_free, origin)
    ks = np.array([k for k, _ in runs])
    lo_ok = np.array([zs[r[0]] for _, r in runs])
    hi_ok = np.array([zs[r[1]] for _, r in runs])
    lo_bad = np.array([zs[r[0] - 1] if r[0] > 0 else mounts_z for _, r in runs])
    hi_bad = np.array([zs[r[1] + 1] if r[1] + 1 < G else mounts_z + reach for _, r in runs])
    # the ends of each run to 1/4096 of a grid step: three rounds of 15 heights per end, in
    # one batch each (12 rounds of one height each cost 4x as much), the last good and the
    # first bad height of each end kept
    frac = np.arange(1, 16) / 16.0
    yaw2 = np.concatenate([yaws[ks], yaws[ks]])
    for _ in range(3):
        ok_end, bad_end = np.concatenate([lo_ok, hi_ok]), np.concatenate([lo_bad, hi_bad])
        Z = ok_end[:, None] + frac[None, :] * (bad_end - ok_end)[:, None]          # (2k,15): ok -> bad
        good = _all_legs_ok(kin, level_pose(kin, Z.ravel(), np.repeat(yaw2, frac.size))).reshape(Z.shape)
        n_ok = np.argmin(np.concatenate([good, np.zeros((good.shape[0], 1), dtype=bool)], axis=1), axis=1)
        each = np.arange(Z.shape[0])
        Zx = np.concatenate([ok_end[:, None], Z, bad_end[:, None]], axis=1)
        ok_end, bad_end = Zx[each, n_ok], Zx[each, n_ok + 1]
        lo_ok, hi_ok = ok_end[: ks.size], ok_end[ks.size:]
        lo_bad, hi_bad = bad_end[: ks.size], bad_end[ks.size:]
    # each yaw's candidate home: every branch combination, all yaws in one batch per leg
    # (IK) and one for the conditions (a call per yaw and leg was most of the search)
    Ts = level_pose(kin, 0.5 * (lo_ok + hi_ok), yaws[ks])
    P = anchors_in_base(kin, Ts)
    per_leg = [leg_branches_batch(kin, i, P[:, i]) for i in range(len(kin.legs))]
    combos = [list(itertools.islice(itertools.product(*(b[r] for b in per_leg)), 512)) for r in range(ks.size)]
    rows = [r for r in range(ks.size) if combos[r]]
    found = []          # (condition, |yaw|, -yaw, T, joints) of each yaw's best branch combination
    if rows:
        J_all = np.array([np.concatenate(c) for r in rows for c in combos[r]])
        T_all = np.concatenate([np.broadcast_to(Ts[r], (len(combos[r]), 4, 4)) for r in rows])
        cond_all = actuation_condition_batch(kin, J_all, T_all)
        if branches is not None:
            want = np.asarray(branches, dtype=int)
            match = np.all((leg_branch_signs(kin, J_all) == want) | (want == 0), axis=1)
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
        return _general_mode(robot, "every reachable level platform pose is singular", collision_free, origin)
    best = _preferred(found)
    if collision_free is not None:
        # a yaw whose best home collides yields to the next one (a check per yaw, at most);
        # when every yaw's collides, the best stays (the caller reports the collision)
        free: Optional[_HomeCandidate] = best
        while free is not None and not bool(collision_free(free[4][None], free[3][None])[0]):
            found = [f for f in found if f is not free]
            free = _preferred(found) if found else None
        best = best if free is None else free
    T, J = best[3], best[4]
    return WorkingMode(home_T_BA=T, home_joints=J, branches=tuple(leg_branch_signs(kin, J)[0]), origin=origin)


#: a level home candidate: (actuation condition, |yaw|, -yaw, T_B,A (4,4), joints (N,))
_HomeCandidate = tuple[float, float, float, np.ndarray, np.ndarray]


def _preferred(found: list[_HomeCandidate]) -> _HomeCandidate:
    """The home of the candidates :func:`search_home` takes: the smallest condition, ties
    (:data:`HOME_TIE_RTOL`) to the smaller |yaw|, then the positive yaw."""
    c_min = min(f[0] for f in found)
    best: _HomeCandidate = min((f for f in found if f[0] <= c_min * (1.0 + HOME_TIE_RTOL)), key=lambda f: (f[1], f[2]))
    return best


def _general_mode(robot: LegsLike, level_reason: str, collision_free: Optional[CollisionCheck],
                  origin: ModeOrigin) -> WorkingMode:
    kin = as_legs(robot)
    try:
        T, J = general_home_pose(robot, collision_free=collision_free)
    except UserError as exc:
        raise UserError(f"{kin.source}: {level_reason}, {str(exc).split(': ', 1)[-1]}") from None
    return WorkingMode(home_T_BA=T, home_joints=J, branches=tuple(leg_branch_signs(kin, J)[0]), origin=origin)


#: Candidate poses of :func:`general_home_pose` and its largest platform tilt (deg).
GENERAL_HOME_SAMPLES = (1500, 45.0)


def general_home_pose(robot: LegsLike, seed: int = 0,
                      collision_free: Optional[CollisionCheck] = None) -> tuple[np.ndarray, np.ndarray]:
    """A home pose not limited to level ones: (T_B,A, joints), or UserError.

    Random platform poses: heights over the legs' reach above the centroid of their
    first joint frames, yaw within +-60 deg, then horizontal offsets up to half the
    reach and a tilt (rotation vector) up to :data:`GENERAL_HOME_SAMPLES` deg per
    axis (a quarter of the candidates each within 2 %, 10 %, 30 % and all of those).
    Of those every leg reaches within its limits, with a finite actuation condition
    and no collision (``collision_free``, e.g.
    :func:`modular_pkm.model.collisions.collision_checker`), the one farthest from any
    joint limit (each joint's margin as a fraction of its range) wins: a home with
    room to move, e.g. mid-stroke for Cartesian PPP legs.

    >>> from modular_pkm.kinematics import anchors_in_base, leg_ends
    >>> T, J = general_home_pose(paper_robot)
    >>> float(np.abs(leg_ends(paper_robot, J) - anchors_in_base(paper_robot, T[None])).max()) < 1e-9
    True
    """
    kin = as_legs(robot)
    n, tilt = GENERAL_HOME_SAMPLES
    rng = np.random.default_rng(seed)
    mounts = np.array([L.chain.frames[0][:3, 3] for L in kin.legs]).mean(axis=0)
    reach = _reach(kin)
    spread = np.repeat([0.02, 0.1, 0.3, 1.0], -(-n // 4))[:n, None]
    T = level_pose(kin, np.zeros(n), rng.uniform(-np.pi / 3, np.pi / 3, n))   # yaw as the level search
    T[:, :3, 3] = mounts + rng.uniform(-1.0, 1.0, (n, 3)) * spread * [0.5 * reach, 0.5 * reach, 0.0]
    T[:, 2, 3] += rng.uniform(0.0, reach, n)
    T[:, :3, :3] = rotvec_to_matrix(rng.uniform(-1.0, 1.0, (n, 3)) * spread * np.deg2rad(tilt)) @ T[:, :3, :3]
    J, ok = platform_ik_batch(kin, T, np.zeros(len(kin.joint_names)))
    if ok.any():
        cond = np.full(n, np.inf)
        cond[ok] = actuation_condition_batch(kin, J[ok], T[ok])
        ok &= np.isfinite(cond)
    free = collision_free
    if free is not None and ok.any():
        ok[ok] = free(J[ok], T[ok])
    if not ok.any():
        raise UserError(f"{kin.source}: nor any of {n} tilted or off-centre poses "
                        "(reachable, non-singular, collision-free)")
    lo = np.concatenate([L.lower for L in kin.legs])
    hi = np.concatenate([L.upper for L in kin.legs])
    span = np.where(np.isfinite(hi - lo), hi - lo, 2 * np.pi)
    margin = np.min(np.minimum(J - lo, hi - J) / span, axis=1)
    k = int(np.flatnonzero(ok)[np.argmax(margin[ok])])
    return T[k].copy(), J[k].copy()


def settle_mode(robot: LegsLike, mode: WorkingMode) -> WorkingMode:
    """``mode`` (e.g. inherited from the nominal model) made exact on ``robot``'s model:
    the same home platform pose, and per leg the IK branch within the limits whose
    branch sign is the mode's, nearest the mode's home joints. A mode that is already
    exact on the model (:func:`mode_fits`: a sidecar's, read back) is returned as it is.
    UserError if the model cannot reach that home pose in that mode.

    The paper robot's anchors 0.1 % farther out: the same home pose and branches, the home
    joints moved by less than 2 mrad so its loops close:

    >>> wide = paper_robot.kin.replace(anchor_points=paper_robot.anchor_points * 1.001)
    >>> mode = settle_mode(wide, paper_robot.kin.mode)
    >>> mode, float(np.abs(mode.home_joints - paper_robot.kin.mode.home_joints).max()) < 2e-3
    (WorkingMode(home z=0.3848 m, branches=(1, 1, 1), origin='sidecar'), True)
    >>> mode_fits(wide, paper_robot.kin.mode), mode_fits(wide, mode)
    (False, True)
    """
    kin = as_legs(robot)
    with np.errstate(all="ignore"):      # a hostile sidecar's 1e300 home: refused below, not warned about
        return _settled(kin, mode)


def _settled(kin: LegSet, mode: WorkingMode) -> WorkingMode:
    if mode_fits(kin, mode):
        return mode
    P = anchors_in_base(kin, mode.home_T_BA[None])[0]
    J = np.array(mode.home_joints, dtype=float)
    near = np.zeros(len(kin.legs), dtype=bool)     # Newton from the mode's home joints: close and solved
    for i, sl in enumerate(kin.joint_slices):
        q, ok = leg_ik_newton(kin, i, P[i], mode.home_joints[sl])
        if ok and np.linalg.norm(q - mode.home_joints[sl]) < NEARBY_BRANCH:
            J[sl], near[i] = q, True
    signs = leg_branch_signs(kin, J)[0]
    for i, (L, sl) in enumerate(zip(kin.legs, kin.joint_slices)):
        if near[i] and (mode.branches[i] == 0 or signs[i] == mode.branches[i]):
            continue                                  # the branch listing every branch would pick
        ref = mode.home_joints[sl]
        cands = [b for b in leg_ik(kin, i, P[i], ref).branches
                 if mode.branches[i] == 0 or _leg_sign(kin, i, b) == mode.branches[i]]
        if not cands:
            raise UserError(f"{kin.source}: leg {L.name} cannot reach the working mode's home pose "
                            f"on its branch (sign {mode.branches[i]:+d}); remove working_mode from "
                            "its sidecar to search a home afresh")
        J[sl] = min(cands, key=lambda b: float(np.sum((b - ref) ** 2)))
    return WorkingMode(home_T_BA=mode.home_T_BA, home_joints=J, branches=tuple(leg_branch_signs(kin, J)[0]),
                       origin=mode.origin)


#: :func:`mode_fits`: how far (m) a leg end may be from its anchor at the mode's home
MODE_CLOSURE_TOL = 1e-9


#: :func:`settle_mode`: a solution Newton (:func:`~modular_pkm.kinematics.ik.leg_ik_newton`,
#: 4-5 steps) reaches from the mode's home joints this close to them (rad or m, Euclidean
#: per leg), on the mode's branch, is taken as the nearest branch: the branches of
#: one leg lie far apart (the paper robot's elbow branches 2.6 rad; Table I errors move
#: the home joints 0.08 rad), so a closer second one would mean a leg at a singularity
NEARBY_BRANCH = 0.5


def mode_fits(robot: LegsLike, mode: WorkingMode) -> bool:
    """Whether ``mode`` is exact on ``robot``'s model as it stands: at its home joints
    (within the joint limits) every leg end meets its anchor at the home pose to
    :data:`MODE_CLOSURE_TOL` and every leg is on the mode's branch. One forward
    kinematics per leg instead of the IK of :func:`settle_mode` (examples there).

    >>> mode_fits(paper_robot, paper_robot.kin.mode)
    True
    """
    kin = as_legs(robot)
    J = mode.home_joints
    if J.shape != (len(kin.joint_names),) or not np.all((J >= kin.lower) & (J <= kin.upper)):
        return False
    gap = leg_ends(kin, J)[0] - anchors_in_base(kin, mode.home_T_BA[None])[0]
    if not np.max(np.linalg.norm(gap, axis=1)) <= MODE_CLOSURE_TOL:
        return False
    return tuple(int(b) for b in leg_branch_signs(kin, J)[0]) == tuple(mode.branches)


def _leg_sign(kin: LegSet, leg: int, q: np.ndarray) -> int:
    full = np.zeros(len(kin.joint_names))
    full[kin.joint_slices[leg]] = q
    return int(leg_branch_signs(kin, full)[0, leg])


def readings_branches(robot: LegsLike, joints: Any) -> tuple[int, ...]:
    """Per leg the branch sign most of the joint readings (m,N) are on (0 where the
    leg has no sign or no reading decides).

    Two readings at home and one in the mirror mode: the home's branches win:

    >>> J = paper_robot.kin.mode.home_joints
    >>> readings_branches(paper_robot, [J, J, search_home(paper_robot, yaw_deg=[-40]).home_joints])
    (1, 1, 1)
    """
    signs = leg_branch_signs(as_legs(robot), joints)
    return tuple(int(np.sign(np.sum(signs[:, i]))) for i in range(signs.shape[1]))



# =============================================================== resolved once

def resolve_working_mode(tree: Optional[RobotTree], legs: LegSet, declared: Optional[WorkingMode],
                         readings: Any = None) -> WorkingMode:
    """The working mode a model made from ``legs`` gets: the ``declared`` one (a sidecar's)
    settled on the legs (:func:`settle_mode`), else the one :func:`search_home` finds, on
    the branches of the joint ``readings`` (m,N) when given, with the collision test of
    ``tree`` (the robot's geometry) when given.

    >>> resolve_working_mode(None, paper_robot.kin, paper_robot.kin.mode)      # exact already: kept
    WorkingMode(home z=0.3848 m, branches=(1, 1, 1), origin='sidecar')
    >>> resolve_working_mode(None, paper_robot.kin, None)
    WorkingMode(home z=0.3848 m, branches=(1, 1, 1), origin='search')
    """
    if declared is not None:
        return settle_mode(legs, declared)
    from modular_pkm.model.collisions import collision_checker  # coal: only when a mode is searched

    branches = None if readings is None else readings_branches(legs, np.atleast_2d(np.asarray(readings, dtype=float)))
    return search_home(legs, branches=branches,
                       collision_free=collision_checker(tree) if tree is not None else None)


def load_robot(urdf: Any, *, readings: Any = None) -> Robot:
    """Read a URDF and its sidecar into a :class:`~modular_pkm.model.robot.Robot` whose model
    carries its working mode (:func:`resolve_working_mode`): the sidecar's, or, for a
    sidecar without one (an older file), the one the joint ``readings`` are in, or the
    documented search's.

    >>> robot = load_robot(paper_robot.urdf_path)        # a generated robot: its sidecar has the mode
    >>> robot.kin.mode.origin, robot.kin.mode.branches
    ('sidecar', (1, 1, 1))
    """
    def resolve(tree: RobotTree, legs: LegSet, declared: Optional[WorkingMode]) -> WorkingMode:
        return resolve_working_mode(tree, legs, declared, readings)

    return read_robot(urdf, resolve_mode=resolve)      # read_robot refuses URDF text, not a path


def as_robot(robot: Any) -> Any:
    """``robot`` itself (a Robot or a kinematic model), or the Robot :func:`load_robot` reads
    when it is the path of a URDF (str or os.PathLike): the API's functions take either, as
    the command line takes a file. URDF text or another object is a one-line URDFError.

    >>> as_robot(paper_robot) is paper_robot, as_robot(paper_robot.urdf_path).name
    (True, 'paper_rrrs')
    """
    from modular_pkm.io.urdf import urdf_file

    if isinstance(robot, (LegSet, RobotTree)):
        return robot
    return load_robot(urdf_file(robot))


Derived = TypeVar("Derived", bound=ModelLike)


def with_readings_mode(robot: Derived, readings: Any) -> Derived:
    """``robot`` in the working mode its joint ``readings`` (m,N) are in, when its own mode
    was only found by the search (``origin == "search"``: a sidecar without
    ``working_mode``) and the readings' branches differ; else ``robot`` itself.

    The search prefers one of two mirror homes that tie on the paper robot (+-40 deg
    yaw) and a calibration breaks the tie either way; the readings are the machine's,
    so their branch signs decide. The calibration and the validation call this, so
    the library and the command line give the same answer in any order of calls.

    A model whose mode was only searched, and readings in the mirror mode:

    >>> searched = paper_robot.kin.replace(mode=search_home(paper_robot))
    >>> mirror = search_home(paper_robot, yaw_deg=[-40]).home_joints
    >>> with_readings_mode(searched, mirror[None]).mode
    WorkingMode(home z=0.3848 m, branches=(-1, -1, -1), origin='readings')
    >>> with_readings_mode(paper_robot, mirror[None]) is paper_robot           # a sidecar's mode stays
    True
    """
    kin = as_model(robot)
    if kin.mode.origin != "search":
        return robot
    M = np.atleast_2d(np.asarray(readings, dtype=float))
    wanted = readings_branches(kin, M)
    if all(w == 0 or w == b for w, b in zip(wanted, kin.mode.branches)):
        return robot
    tree = robot if isinstance(robot, Robot) else None
    mode = resolve_working_mode(tree, kin, None, M)
    if isinstance(robot, Robot):
        return cast(Derived, robot_with_model(robot, robot.kin.replace(mode=mode)))
    return cast(Derived, kin.replace(mode=mode))


def with_geometry(kin: KinematicModel, chains: Optional[Sequence[poe.Chain]] = None, anchor_points: Any = None,
                  source: Optional[str] = None) -> KinematicModel:
    """``kin`` with new leg ``chains`` and/or ``anchor_points`` (a calibrated or perturbed
    copy), in ``kin``'s working mode settled on the new geometry (:func:`settle_mode`:
    the same home pose and branches, home joints that close the copy's loops exactly).
    UserError if the copy cannot reach that home in that mode.

    >>> wide = with_geometry(paper_robot.kin, anchor_points=paper_robot.anchor_points * 1.001)
    >>> mode_fits(wide, wide.mode), wide.mode.branches
    (True, (1, 1, 1))
    """
    copy = kin.replace(chains=chains, anchor_points=anchor_points, source=source)
    return copy.replace(mode=settle_mode(copy, kin.mode))
