"""A simulated tracker: what a laser tracker (or a camera) in its own world frame reads of a
target on the actual robot's platform, for :mod:`modular_pkm.calibration.end_effector`.

The actual robot of a :class:`~modular_pkm.experiment.simulation.Simulation` stands
somewhere in the tracker's world frame W (T_W,B drawn: a rotation about a random axis by up
to pi, a translation up to :data:`WORLD_RANGE_M` per axis) and carries the target at
T_A,tool (drawn: up to :data:`TOOL_RANGE_M` across the platform, a height in
:data:`TOOL_HEIGHT_M`; for a target frame also turned up to :data:`TOOL_TURN_RAD`). Per pose
the tracker reads T_W,B T_B,A T_A,tool of the actual platform pose T_B,A, plus Gaussian noise:
``noise`` (m) on each coordinate, ``rotation_noise`` (rad) on each axis of a frame target.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from modular_pkm.io.tracker import TrackerData
from modular_pkm.kinematics import rotvec_to_matrix
from modular_pkm.model.end_effector import with_end_effector
from modular_pkm.model.robot import Robot
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.errors import UserError

WORLD_RANGE_M = 2.0
TOOL_RANGE_M = 0.1
TOOL_HEIGHT_M = (0.05, 0.15)
TOOL_TURN_RAD = 0.5
#: a frame target's orientation noise when none is given: its position noise over this lever (m),
#: as when the orientation comes from points this far apart
TARGET_LEVER_M = 0.1


@dataclass(frozen=True, eq=False)
class TrackerSimulation:
    """The tracker's readings ``data`` and the truth: ``world_to_base`` T_W,B,
    ``platform_to_tool`` T_A,tool, the noise-free readings ``exact`` (n, 3|6) and ``actual``:
    the simulation's actual robot with its ``world`` and ``tool`` frames (a Robot when the
    simulation's is one, else None)."""

    data: TrackerData
    world_to_base: FloatArray
    platform_to_tool: FloatArray
    exact: FloatArray
    actual: Optional[Robot]


def random_rotation(rng: np.random.Generator, max_angle: float) -> FloatArray:
    """A rotation about a uniformly random axis by an angle uniform in [0, max_angle]."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R: FloatArray = rotvec_to_matrix((axis * rng.uniform(0.0, max_angle))[None])[0]
    return R


def draw_end_effector(kind: str, seed: int) -> tuple[FloatArray, FloatArray]:
    """(T_W,B, T_A,tool) drawn from ``seed`` (module docstring).

    >>> W, T = draw_end_effector("point", 0)
    >>> bool(np.abs(W[:3, 3]).max() <= 2.0), bool(np.allclose(T[:3, :3], np.eye(3)))
    (True, True)
    """
    rng = np.random.default_rng([int(seed), 20])       # a stream of its own: the readings' stay as they were
    W = np.eye(4)
    W[:3, :3] = random_rotation(rng, np.pi)
    W[:3, 3] = rng.uniform(-WORLD_RANGE_M, WORLD_RANGE_M, 3)
    T = np.eye(4)
    T[:3, 3] = [*rng.uniform(-TOOL_RANGE_M, TOOL_RANGE_M, 2), rng.uniform(*TOOL_HEIGHT_M)]
    if kind == "pose":
        T[:3, :3] = random_rotation(rng, TOOL_TURN_RAD)
    return W, T


def simulate_tracker(sim: Any, *, kind: str = "point", noise: float = 5e-5, rotation_noise: Optional[float] = None,
                     poses: Optional[int] = None, seed: Optional[int] = None) -> TrackerSimulation:
    """Tracker readings of the actual robot of ``sim`` (a Simulation) at its poses, or at
    ``poses`` of them (chosen at random, in order), noise ``noise`` m (and ``rotation_noise``
    rad, default ``noise`` / :data:`TARGET_LEVER_M`, for ``kind='pose'``); ``seed`` defaults to
    the simulation's.

    >>> sim = mp.simulate(paper_robot, 6, seed=2)
    >>> tr = simulate_tracker(sim, noise=0.0, poses=4)
    >>> tr.data, tr.data.poses.tolist() == sorted(tr.data.poses.tolist())
    (TrackerData(point, 4 poses, noise 0 m), True)
    >>> tr.actual.world_to_base is not None and tr.actual.platform_to_tool is not None
    True
    """
    if kind not in ("point", "pose"):
        raise UserError(f"tracker kind {kind!r}: choose point (a target point) or pose (a target frame)")
    if not (np.isfinite(noise) and noise >= 0):
        raise UserError(f"tracker noise must be a finite number >= 0 m, got {noise}")
    seed = sim.seed if seed is None else int(seed)
    rot_noise = noise / TARGET_LEVER_M if rotation_noise is None else float(rotation_noise)
    W, T = draw_end_effector(kind, seed)
    n = sim.n_poses
    rng = np.random.default_rng([seed, 21])
    if poses is None or poses >= n:
        rows = np.arange(n)
    else:
        if poses < 1:
            raise UserError(f"tracker poses must be at least 1, got {poses}")
        rows = np.sort(rng.choice(n, size=int(poses), replace=False))
    M = W @ sim.actual_poses[rows] @ T                                   # T_W,tool per pose
    exact = M[:, :3, 3]
    values = exact + rng.normal(0.0, noise, exact.shape) if noise > 0 else exact.copy()
    if kind == "pose":
        import pinocchio as pin
        turned = rotvec_to_matrix(rng.normal(0.0, rot_noise, (len(rows), 3))) @ M[:, :3, :3] if rot_noise > 0 \
            else M[:, :3, :3]
        exact = np.hstack([exact, np.array([pin.log3(R) for R in M[:, :3, :3]])])
        values = np.hstack([values, np.array([pin.log3(R) for R in turned])])
    data = TrackerData(kind, rows + 1, values, float(noise), float(rot_noise) if kind == "pose" else None)
    actual = with_end_effector(sim.actual, W, T) if isinstance(sim.actual, Robot) else None
    return TrackerSimulation(data, W, T, exact, actual)
