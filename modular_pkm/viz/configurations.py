"""What a viewer is asked to show, as Pinocchio configurations of the model and of its ghost.

A pose is given as joint readings (a full joint vector in ``robot.joint_names``
order, a row of a measurement CSV) or as a Pinocchio configuration ``q`` (nq
values: the leg joints and the platform's free flyer). Readings are placed by the
forward displacement of their active joints, the full vector being the guess (the
measured passive joints pick the branch); a pose whose forward displacement fails
is skipped and its reason kept. The compare model (the "ghost") is placed by its
own forward displacement of the same active joints, so the two models differ only
by their geometry.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from modular_pkm.io.measurements import read_measurements, robot_fingerprint
from modular_pkm.kinematics import (
    forward_displacement,
    forward_displacement_batch,
    home_pose,
    load_robot,
    sensor_forward_displacement,
)
from modular_pkm.model.robot import Robot, configuration, platform_pose
from modular_pkm.support.errors import UserError

__all__ = ["Solved", "as_robot", "check_same_joints", "pose_rows", "fitted_configuration", "solve_still",
           "solve_poses", "file_name"]


@dataclass
class Solved:
    """The configurations to draw: one per shown pose, of the model and of each compared model (ghost).

    ``rows``: the pose numbers (0-based) shown; ``skipped``: (pose number, reason) of the
    ones left out; ``joints`` (n,N) and ``platform_poses`` (n,4,4) of the model;
    ``qs`` the Pinocchio configurations, ``qs_ghosts`` one such list per compared model; ``messages``: what was left out or
    drawn another way, in words.
    """

    rows: list
    joints: np.ndarray
    platform_poses: np.ndarray
    qs: list
    qs_ghosts: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    messages: list = field(default_factory=list)


def as_robot(robot) -> Robot:
    """``robot`` itself, or the robot of a URDF path (its working mode resolved once, by ``load_robot``)."""
    return robot if isinstance(robot, Robot) else load_robot(robot)


def file_name(robot) -> str:
    """The URDF's file name (or the robot's name if it has no file): how messages name a model."""
    path = getattr(robot, "urdf_path", None)
    return Path(path).name if path is not None else str(getattr(robot, "name", "robot"))


def check_same_joints(robot, other):
    """The compare model must read the same joints: names, active ones, joint types and
    assembled axes (:func:`~modular_pkm.io.measurements.robot_fingerprint`)."""
    def kinds(r):
        return [t for leg in r.legs for t in leg.chain.joint_types]

    if list(other.joint_names) != list(robot.joint_names) or list(other.active_names) != list(robot.active_names):
        raise UserError.at(other.urdf_path, f"its joints {other.joint_names} are not those of "
                                            f"{robot.urdf_path} ({robot.joint_names}); compare models of the same robot")
    if kinds(other) != kinds(robot):
        raise UserError.at(other.urdf_path, f"its joint types {kinds(other)} are not those of "
                                            f"{robot.urdf_path} ({kinds(robot)}); compare models of the same robot")
    mine, theirs = robot_fingerprint(robot), robot_fingerprint(other)
    if mine != theirs:     # another design with the same joint names and types (paper_rrrs, rrrs_roll)
        raise UserError.at(other.urdf_path, f"robot '{other.name}' (sha256:{theirs}) is another design than "
                                            f"{robot.urdf_path} ('{robot.name}', sha256:{mine}): its joint axes "
                                            "differ; compare models of the same robot")


def pose_rows(robot, poses) -> tuple[np.ndarray, str]:
    """``poses`` as an (m, N) or (m, nq) array and the label the page names them by.

    ``poses``: a measurement CSV path (read and checked against ``robot``), or rows of
    joint readings (N = ``len(robot.joint_names)``) or of Pinocchio configurations (nq).
    """
    if isinstance(poses, (str, os.PathLike)):
        return np.asarray(read_measurements(poses, robot), dtype=float), str(poses)
    M = np.atleast_2d(np.asarray(poses, dtype=float))
    if M.ndim != 2 or M.shape[1] not in (len(robot.joint_names), robot.model.nq):
        raise UserError(f"poses: expected (m, {len(robot.joint_names)}) joint readings in the order "
                        f"{robot.joint_names} or (m, {robot.model.nq}) Pinocchio configurations, got shape {M.shape}")
    return M, "an array in memory"


def leg_joints(robot, q) -> np.ndarray:
    """The leg joints (N,) of Pinocchio configuration ``q``, in ``robot.joint_names`` order."""
    return np.asarray(q, dtype=float)[np.concatenate([leg.idx_q for leg in robot.legs])]


def fitted_configuration(robot, q) -> np.ndarray:
    """Pinocchio q from q itself (nq,), or from leg joints (N,) with the platform fitted to the leg ends."""
    q = np.asarray(q, dtype=float).ravel()
    if q.size == robot.model.nq:
        return q
    if q.size == len(robot.joint_names):
        T, _ = sensor_forward_displacement(robot, q)
        return configuration(robot, q, T)
    raise UserError(f"q: expected Pinocchio's q ({robot.model.nq} values) or the leg joints "
                    f"({len(robot.joint_names)}: {robot.joint_names}), got {q.size} values")


def _fd_reason(robot, active, guess) -> str:
    return forward_displacement(robot, active, guess).reason or "no solution"


def _ghost_still(other, joints) -> tuple[np.ndarray, list[str]]:
    """The ghost's q at the model's ``joints``: its forward displacement of the same active joints, or,
    where that fails, the same joints with its platform fitted to its leg ends (said in a message)."""
    cols = np.flatnonzero(other.active_mask)
    J, T, ok = forward_displacement_batch(other, joints[None, cols], joints[None])
    if bool(ok[0]):
        return configuration(other, J[0], T[0]), []
    Tfit, _ = sensor_forward_displacement(other, joints)
    return configuration(other, joints, Tfit), [
        f"{file_name(other)}: forward displacement failed at this configuration; drawn with the same joints, "
        "platform fitted to its leg ends"]


def _others(others) -> list:
    """None, one compared model or a sequence of them, as a list."""
    if others is None:
        return []
    return [others] if isinstance(others, Robot) else [o for o in others if o is not None]


def solve_still(robot, others, q=None) -> Solved:
    """One pose (each of ``others``, the compared models, by its own forward displacement of the same active
    joints): ``q`` None (the working mode's home), Pinocchio's q (nq,) as given, or joint readings (N,)
    placed by the forward displacement of their active joints (a UserError if it fails)."""
    if q is None:
        T0, J0 = home_pose(robot)
        q0 = configuration(robot, J0, T0)
    else:
        q = np.asarray(q, dtype=float).ravel()
        if q.size == len(robot.joint_names):
            cols = np.flatnonzero(robot.active_mask)
            J, T, ok = forward_displacement_batch(robot, q[None, cols], q[None])
            if not bool(ok[0]):
                raise UserError(f"q: the forward displacement of its active joints failed "
                                f"({_fd_reason(robot, q[cols], q)}); nothing to show")
            q0 = configuration(robot, J[0], T[0])
        elif q.size == robot.model.nq:
            q0 = q
        else:
            raise UserError(f"q: expected Pinocchio's q ({robot.model.nq} values) or the leg joints "
                            f"({len(robot.joint_names)}: {robot.joint_names}), got {q.size} values")
    joints = leg_joints(robot, q0)
    out = Solved(rows=[], joints=joints[None], platform_poses=platform_pose(robot, q0)[None], qs=[q0])
    for other in _others(others):
        q_ghost, said = _ghost_still(other, joints)
        out.qs_ghosts.append([q_ghost])
        out.messages += said
    return out


def _placed_rows(robot, M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joints (m,N), platform poses (m,4,4) and ok (m,) of the model for rows ``M`` of
    readings (forward displacement) or of Pinocchio configurations (as given)."""
    if M.shape[1] == robot.model.nq:
        J = np.array([leg_joints(robot, q) for q in M])
        T = np.array([platform_pose(robot, q) for q in M])
        return J, T, np.ones(len(M), dtype=bool)
    cols = np.flatnonzero(robot.active_mask)
    J, T, ok = forward_displacement_batch(robot, M[:, cols], M)
    return J, T, np.asarray(ok, dtype=bool)


def solve_poses(robot, others, M, label: Optional[str] = None) -> Solved:
    """Every row of ``M`` (see :func:`pose_rows`) placed; rows the model or a compared model (``others``) cannot
    solve skipped.

    Raises a UserError when no row is left.
    """
    label = label or "poses"
    J, T, ok = _placed_rows(robot, M)
    cols = np.flatnonzero(robot.active_mask)
    skipped = [(int(i), f"unreachable: {_fd_reason(robot, M[i, cols], M[i])}") for i in np.flatnonzero(~ok)]
    G = J if M.shape[1] == robot.model.nq else M      # readings: the ghosts start from them too
    placed = []
    for other in _others(others):
        Jc, Tc, okc = forward_displacement_batch(other, G[:, cols], G)
        okc = np.asarray(okc, dtype=bool)
        skipped += [(int(i), f"unreachable for {file_name(other)}: {_fd_reason(other, G[i, cols], G[i])}")
                    for i in np.flatnonzero(ok & ~okc)]
        ok = ok & okc
        placed.append((other, Jc, Tc))
    skipped.sort()
    rows = [int(i) for i in np.flatnonzero(ok)]
    if not rows:
        raise UserError(f"{label}: none of its {len(M)} poses could be solved "
                        f"(forward displacement failed for every one); nothing to show")
    out = Solved(rows=rows, joints=J[ok], platform_poses=T[ok],
                 qs=[configuration(robot, j, t) for j, t in zip(J[ok], T[ok])], skipped=skipped,
                 messages=[f"{label}: skipped pose {i + 1} of {len(M)}: {why}" for i, why in skipped])
    out.qs_ghosts = [[configuration(other, j, t) for j, t in zip(Jc[ok], Tc[ok])] for other, Jc, Tc in placed]
    return out
