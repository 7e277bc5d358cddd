"""A robot placed in the world and carrying a tool: the URDF's ``world`` and ``tool`` frames.

The end-effector calibration (:mod:`modular_pkm.calibration.end_effector`) identifies
T_world,B and T_A,tool around the self-calibrated mechanism; :func:`with_end_effector`
puts them into the robot's URDF as fixed joints (ROS names), keeping the kinematics in
the base frame B (:func:`~modular_pkm.model.robot.read_robot` reads such a URDF back with
``world_to_base`` and ``platform_to_tool`` set).
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from modular_pkm.io.urdf import parse_xml_bytes, splice_origins
from modular_pkm.io.urdf_frames import TOOL_LINK, WORLD_LINK, add_fixed_link, world_joint
from modular_pkm.model.robot import (
    Robot,
    RobotTree,
    parent_fixed_joint,
    robot_with_model,
    tree_from_urdf,
    written_urdf_bytes,
)
from modular_pkm.support.errors import URDFError


def with_end_effector(robot: Robot, world_to_base: npt.ArrayLike, platform_to_tool: npt.ArrayLike) -> Robot:
    """``robot`` (loaded or derived) standing in a ``world`` frame and carrying a ``tool`` frame:
    its URDF (:func:`written_urdf_bytes`) with the fixed joint ``world`` -> base at
    ``world_to_base`` (T_world,B) and the fixed joint platform -> ``tool`` at
    ``platform_to_tool`` (T_A,tool), added (:func:`~modular_pkm.io.urdf_frames.add_fixed_link`)
    or, when the URDF has them already, moved there. The kinematics (``robot.kin``, in B) are
    kept; the new URDF is read again for the Pinocchio tree, whose base stays the model's root.

    >>> T = np.eye(4); T[:3, 3] = (1.0, 2.0, 0.5)
    >>> placed = with_end_effector(paper_robot, T, np.eye(4))
    >>> placed.world_to_base[:3, 3], placed.platform_to_tool[:3, 3], placed.base_link
    (array([1. , 2. , 0.5]), array([0., 0., 0.]), 'base')
    >>> bool(np.array_equal(placed.kin.chains[0].frames, paper_robot.kin.chains[0].frames))
    True
    """
    data = written_urdf_bytes(robot)
    root = parse_xml_bytes(data, robot.urdf_path)
    moves: dict[str, npt.ArrayLike] = {}
    wj = world_joint(root, robot.urdf_path)
    if wj is None:
        data = add_fixed_link(data, WORLD_LINK, f"{WORLD_LINK}_joint", WORLD_LINK, robot.base_link, world_to_base,
                              label=robot.urdf_path)
    else:
        moves[str(wj.get("name"))] = world_to_base
    if robot.platform_to_tool is None:
        if robot.model.existFrame(TOOL_LINK):
            raise URDFError.at(robot.urdf_path, f"has a link '{TOOL_LINK}' that is not fixed to the platform "
                                                f"'{robot.platform_link}'")
        data = add_fixed_link(data, TOOL_LINK, f"{TOOL_LINK}_joint", robot.platform_link, TOOL_LINK,
                              platform_to_tool, label=robot.urdf_path)
    else:
        moves[parent_fixed_joint(robot, TOOL_LINK)] = _tool_origin(robot, np.asarray(platform_to_tool, dtype=float))
    if moves:
        data = splice_origins(data, moves, label=robot.urdf_path)
    tree, _, _ = tree_from_urdf(data, robot.sidecar, robot.urdf_path)
    return robot_with_model(tree, robot.kin)


def _tool_origin(robot: RobotTree, T_A_tool: np.ndarray) -> np.ndarray:
    """The ``<origin>`` O of the tool's fixed joint that puts the tool at T_A,tool in the platform
    frame: ``A^-1 P O = T_A,tool``, so O = P^-1 A T_A,tool, for the placement P of the frame the
    joint hangs on and the platform link's placement A (both on the platform joint)."""
    m = robot.model
    joint = m.frames[m.getFrameId(parent_fixed_joint(robot, TOOL_LINK), pin.FrameType.FIXED_JOINT)]
    parent = m.frames[joint.parentFrame]
    plat = m.frames[m.getFrameId(robot.platform_link)]
    return np.asarray(parent.placement.inverse().homogeneous @ plat.placement.homogeneous @ T_A_tool)
