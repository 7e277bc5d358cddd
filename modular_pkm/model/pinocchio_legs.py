"""The leg ends by Pinocchio's own forward kinematics: the independent route beside the POE one
(:func:`modular_pkm.kinematics.leg_ends`, :func:`modular_pkm.kinematics.leg_end_jacobian_wrt_joints`),
by which the tests check the POE formulas.
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from modular_pkm.model.robot import RobotTree

__all__ = ["pinocchio_leg_end", "pinocchio_leg_end_jacobian_wrt_joints"]


def pinocchio_leg_end(robot: RobotTree, leg: int, q_leg: npt.ArrayLike) -> np.ndarray:
    """p_i of eq. (8) by Pinocchio's forward kinematics: the leg end in the base frame (3,),
    the independent route beside the POE one (:func:`modular_pkm.kinematics.leg_ends`).

    The paper robot's leg 1 at q = 0: 0.33 m above its first joint, 0.33 m in from it:

    >>> pinocchio_leg_end(paper_robot, 0, [0.0, 0.0, 0.0]).round(4), paper_robot.legs[0].chain.frames[0][:3, 3].round(4)
    (array([-0.04  , -0.0693,  0.42  ]), array([-0.205 , -0.3551,  0.09  ]))
    """
    q = _leg_configuration(robot, leg, q_leg)
    pin_model, data = robot.model, robot.data
    pin.forwardKinematics(pin_model, data, q)
    return np.array(pin.updateFramePlacement(pin_model, data, robot.legs[leg].end_frame_id).translation)


def pinocchio_leg_end_jacobian_wrt_joints(robot: RobotTree, leg: int, q_leg: npt.ArrayLike) -> np.ndarray:
    """d p_i / d q_leg (3 x n) by Pinocchio: the leg-end frame Jacobian (LOCAL_WORLD_ALIGNED),
    beside the POE one (:func:`modular_pkm.kinematics.leg_end_jacobian_wrt_joints`).

    At q = 0 the third joint of leg 1 moves its end straight down, 0.33 m per rad:

    >>> pinocchio_leg_end_jacobian_wrt_joints(paper_robot, 0, [0.0, 0.0, 0.0])[:, 2].round(4) + 0.0
    array([ 0.  ,  0.  , -0.33])
    """
    q = _leg_configuration(robot, leg, q_leg)
    L = robot.legs[leg]
    J = pin.computeFrameJacobian(robot.model, robot.data, q, L.end_frame_id, pin.LOCAL_WORLD_ALIGNED)
    return np.array(J[:3, L.idx_v])


def _leg_configuration(robot: RobotTree, leg: int, q_leg: npt.ArrayLike) -> np.ndarray:
    L = robot.legs[leg]
    values = np.asarray(q_leg, dtype=float)
    if values.shape != (L.n,):
        raise ValueError(f"leg {L.name} takes {L.n} joint values, got shape {values.shape}")
    q: np.ndarray = pin.neutral(robot.model)
    q[L.idx_q] = values
    return q
