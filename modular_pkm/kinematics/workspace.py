"""Workspace: random reachable, well-conditioned, collision-free platform poses around home, and
the uniform box of poses the design evaluation estimates the workspace (and the loads) over."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from modular_pkm.kinematics.actuation import actuation_condition_batch
from modular_pkm.kinematics.ik import platform_ik_batch
from modular_pkm.kinematics.vec3 import rotvec_to_matrix
from modular_pkm.model.kinematic_model import ModelLike, as_model, home_pose
from modular_pkm.support.errors import UserError

#: A pose is well-conditioned when its actuation condition is at most this many times home's.
CONDITION_FACTOR = 3.0
#: the box around home :func:`sample_poses` (so ``simulate``) draws from by default: m per base axis, deg per axis
SAMPLE_TRANSLATION, SAMPLE_ROTATION_DEG = 0.03, 5.0


def sample_poses(robot: ModelLike, n: int, seed: int = 0, translation: float = SAMPLE_TRANSLATION,
                 rotation_deg: float = SAMPLE_ROTATION_DEG,
                 max_condition: float | None = None, home: Optional[tuple[np.ndarray, np.ndarray]] = None,
                 collisions: bool = True, max_tries: int = 50,
                 boundary: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random reachable platform poses around home: (poses (n,4,4), joints (n,N)).

    Translations uniform in +-``translation`` m per base axis, rotations about the
    platform origin by a rotation vector uniform in +-``rotation_deg`` per axis;
    ``boundary`` > 0: each of those six coordinates is put on its bound (+- the
    extent, either sign alike) with that probability, so the poses lie on the box's
    faces, edges and corners (the pose planner's extreme candidates);
    kept when every leg's IK (seeded by the working mode's home joints, so in that
    mode) is within limits and the actuation condition is at most
    ``max_condition`` (default 3x home's), so away from singularities, and, for a
    robot with collision geometry, no two bodies collide
    (:func:`modular_pkm.model.collisions.collision_checker`; ``collisions=False`` skips that).
    ``home`` = (T, joints) to sample around another pose. UserError if too few
    poses qualify in ``max_tries`` batches of candidates.

    Five poses of the paper robot: within 3 cm of home, each leg end on its anchor:

    >>> from modular_pkm.kinematics import anchors_in_base, leg_ends
    >>> poses, joints = sample_poses(paper_robot, 5, seed=1, collisions=False)
    >>> poses.shape, joints.shape
    ((5, 4, 4), (5, 9))
    >>> bool(np.all(np.abs(poses[:, :3, 3] - paper_robot.kin.mode.home_T_BA[:3, 3]) <= 0.03))
    True
    >>> float(np.abs(leg_ends(paper_robot, joints) - anchors_in_base(paper_robot, poses)).max()) < 1e-9
    True

    ``boundary=1``: corners of the box, every translation at +-3 cm:

    >>> poses, _ = sample_poses(paper_robot, 5, seed=1, collisions=False, boundary=1.0)
    >>> bool(np.allclose(np.abs(poses[:, :3, 3] - paper_robot.kin.mode.home_T_BA[:3, 3]), 0.03))
    True
    """
    from modular_pkm.model.collisions import collision_checker  # coal: only where poses are sampled

    kin = as_model(robot)
    free = collision_checker(robot) if collisions else None
    T0, J0 = home_pose(kin) if home is None else home
    c0 = actuation_condition_batch(kin, J0[None], T0[None])[0]
    cmax = CONDITION_FACTOR * c0 if max_condition is None else float(max_condition)
    rng = np.random.default_rng(seed)
    poses: list[np.ndarray] = []
    joints: list[np.ndarray] = []
    got, tries = 0, 0
    while got < n:
        tries += 1
        if tries > max_tries:
            raise UserError(f"{kin.source}: found only {got} of {n} reachable, well-conditioned"
                            f"{', collision-free' if free is not None else ''} poses "
                            f"within {translation} m / {rotation_deg} deg of home")
        k = max(2 * (n - got), 16)
        dp = rng.uniform(-translation, translation, (k, 3))
        rv = rng.uniform(-1.0, 1.0, (k, 3)) * np.deg2rad(rotation_deg)
        if boundary > 0:          # (an extra draw only then: the uniform stream stays as it was)
            on = rng.random((k, 6)) < boundary
            dp[on[:, :3]] = np.copysign(translation, dp[on[:, :3]])
            rv[on[:, 3:]] = np.copysign(np.deg2rad(rotation_deg), rv[on[:, 3:]])
        T = np.broadcast_to(T0, (k, 4, 4)).copy()
        T[:, :3, :3] = T0[:3, :3] @ rotvec_to_matrix(rv)
        T[:, :3, 3] += dp
        J, ok = platform_ik_batch(kin, T, J0)
        if ok.any():
            cond = np.full(k, np.inf)
            cond[ok] = actuation_condition_batch(kin, J[ok], T[ok])
            ok &= cond <= cmax
        if free is not None and ok.any():
            ok[ok] = free(J[ok], T[ok])
        take = np.nonzero(ok)[0][: n - got]
        poses.append(T[take])
        joints.append(J[take])
        got += take.size
    return np.concatenate(poses), np.concatenate(joints)


def box_poses(robot: ModelLike, n: int, box: tuple[float, float], seed: int = 0,
              home: Optional[tuple[np.ndarray, np.ndarray]] = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` platform poses uniform in a box around home and their IK: (poses (n,4,4),
    joints (n,N), reachable (n,) within the joint limits, in the working mode).

    ``box`` = (+-m per base axis, +-deg per platform axis of a rotation vector); the
    design evaluation's workspace estimate and its payload capacity use the same poses.

    >>> T, J, ok = box_poses(paper_robot, 20, (0.1, 20.0), seed=0)
    >>> T.shape, J.shape, bool(np.all(np.abs(T[:, :3, 3] - paper_robot.kin.mode.home_T_BA[:3, 3]) <= 0.1))
    ((20, 4, 4), (20, 9), True)
    """
    kin = as_model(robot)
    T0, J0 = home_pose(kin) if home is None else home
    dmax, rmax = box
    rng = np.random.default_rng(seed)
    T = np.broadcast_to(T0, (n, 4, 4)).copy()
    T[:, :3, 3] += rng.uniform(-dmax, dmax, (n, 3))
    T[:, :3, :3] = T0[:3, :3] @ rotvec_to_matrix(rng.uniform(-1, 1, (n, 3)) * math.radians(rmax))
    J, ok = platform_ik_batch(kin, T, J0)
    return T, J, ok


def well_conditioned_box_poses(robot: ModelLike, n: int, box: tuple[float, float], seed: int = 0,
                               home: Optional[tuple[np.ndarray, np.ndarray]] = None
                               ) -> tuple[np.ndarray, np.ndarray]:
    """The poses of :func:`box_poses` that every leg reaches with an actuation condition at most
    :data:`CONDITION_FACTOR` times home's (as :func:`sample_poses` keeps them): (poses (m,4,4),
    joints (m,N)), m <= n. The workspace the payload capacity and the speed are taken over:
    near a singularity any load needs unbounded efforts.

    >>> T, J = well_conditioned_box_poses(paper_robot, 20, (0.1, 20.0))
    >>> T.shape[0] <= 20, T.shape[1:], J.shape[1]
    (True, (4, 4), 9)
    """
    kin = as_model(robot)
    T0, J0 = home_pose(kin) if home is None else home
    T, J, ok = box_poses(kin, n, box, seed=seed, home=(T0, J0))
    if ok.any():
        c0 = actuation_condition_batch(kin, J0[None], T0[None])[0]
        ok[ok] = actuation_condition_batch(kin, J[ok], T[ok]) <= CONDITION_FACTOR * c0
    return T[ok], J[ok]
