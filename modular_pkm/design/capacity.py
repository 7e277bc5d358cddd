"""Can a design hold and move a load? The loads columns of its evaluation row.

At home (:func:`home_loads`, part of :func:`~modular_pkm.design.evaluation.assess`'s
verdict): the largest fraction of an effort limit the robot's own weight needs and the
uniform platform speed; a design whose own weight exceeds a limit at home does not work.
Over the workspace (:func:`workspace_loads`): the payload capacity at the platform origin and
the slowest uniform platform speed over the evaluation's box poses that every leg reaches
away from singularities (:func:`~modular_pkm.kinematics.workspace.well_conditioned_box_poses`).
The mechanics are :mod:`modular_pkm.kinematics.statics`.
"""
from __future__ import annotations

import math

import numpy as np

from modular_pkm.model.robot import Robot


def home_loads(robot: Robot, home) -> dict:
    """``home_effort_fraction`` (largest |tau| / limit under the robot's own weight at ``home`` =
    (T, joints)), ``home_effort_joint`` (whose), ``home_speed_m_s`` (uniform platform speed there)."""
    from modular_pkm.kinematics.statics import loads

    T, J = home
    out = loads(robot, J, T)
    f = out.fractions[0]
    k = int(np.nanargmax(f)) if np.isfinite(f).any() else 0
    return {"home_effort_fraction": float(f[k]) if np.isfinite(f).all() else math.inf,
            "home_effort_joint": robot.active_names[k],
            "home_speed_m_s": float(out.speed.linear[0])}


def workspace_loads(robot: Robot, home, box: tuple[float, float], n: int = 200, seed: int = 0) -> dict:
    """``payload_kg`` (capacity at the platform origin over the well-conditioned reachable poses
    of ``n`` uniform in ``box`` around ``home``), ``payload_joint`` (the joint that limits it),
    ``speed_m_s`` / ``speed_rad_s`` (the slowest uniform platform speeds there) and
    ``load_poses`` (how many poses); zeros when no pose qualifies."""
    from modular_pkm.kinematics.statics import payload_capacity, platform_speed
    from modular_pkm.kinematics.workspace import well_conditioned_box_poses

    T, J = well_conditioned_box_poses(robot, n, box, seed=seed, home=home)
    if not len(T):
        return {"payload_kg": 0.0, "payload_joint": "", "speed_m_s": 0.0, "speed_rad_s": 0.0, "load_poses": 0}
    cap = payload_capacity(robot, J, T)
    s = platform_speed(robot, J, T)

    def slowest(v):
        return float(np.nanmin(v)) if np.isfinite(v).any() else 0.0

    return {"payload_kg": cap.mass, "payload_joint": cap.joint, "speed_m_s": slowest(s.linear),
            "speed_rad_s": slowest(s.angular), "load_poses": int(len(T))}
