"""A robot placed in the world and carrying a tool: the URDF's ``world`` and ``tool`` frames.

The end-effector calibration (:mod:`modular_pkm.calibration.end_effector`) identifies
T_world,B and T_A,tool around the self-calibrated mechanism; :func:`with_end_effector`
puts them into the robot as fixed joints (ROS names), in memory as
:func:`~modular_pkm.model.robot.with_kinematics` edits joint origins (a ``tool`` frame added to
a copy of the Pinocchio model; the URDF gets the links where it is written), keeping the
kinematics in the base frame B (:func:`~modular_pkm.model.robot.read_robot` reads such a URDF back with
``world_to_base`` and ``platform_to_tool`` set).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from modular_pkm.io.urdf import parse_xml_bytes
from modular_pkm.io.urdf_frames import TOOL_LINK, WORLD_LINK, world_joint
from modular_pkm.model.robot import Robot, RobotTree, parent_fixed_joint
from modular_pkm.support.errors import URDFError


def with_end_effector(robot: Robot, world_to_base: npt.ArrayLike, platform_to_tool: npt.ArrayLike) -> Robot:
    """``robot`` (loaded or derived) standing in a ``world`` frame and carrying a ``tool`` frame:
    T_world,B = ``world_to_base`` (``robot.world_to_base``) and the fixed ``tool`` frame at
    T_A,tool = ``platform_to_tool`` on the platform (a frame of a copy of the Pinocchio model,
    ``robot.platform_to_tool``). Built in memory; where the robot is written
    (:func:`~modular_pkm.model.robot.write_robot`) its URDF gets the fixed joints ``world`` ->
    base and platform -> ``tool`` (or, when it has them, their new origins). The kinematics
    (``robot.kin``, in B) are kept.

    >>> T = np.eye(4); T[:3, 3] = (1.0, 2.0, 0.5)
    >>> placed = with_end_effector(paper_robot, T, np.eye(4))
    >>> placed.world_to_base[:3, 3], placed.platform_to_tool[:3, 3], placed.base_link
    (array([1. , 2. , 0.5]), array([0., 0., 0.]), 'base')
    >>> placed.kin is paper_robot.kin, paper_robot.platform_to_tool is None
    (True, True)
    """
    W = np.array(world_to_base, dtype=float)
    T = np.array(platform_to_tool, dtype=float)
    edited = dict(robot.edited_origins)
    added = [entry for entry in robot.added_links if entry[0] not in (WORLD_LINK, TOOL_LINK)]
    if robot.world_to_base is None or any(entry[0] == WORLD_LINK for entry in robot.added_links):
        added.append((WORLD_LINK, f"{WORLD_LINK}_joint", WORLD_LINK, robot.base_link, W))
    else:                           # the file has its world joint: move it
        joint = world_joint(parse_xml_bytes(robot.urdf_bytes, robot.urdf_path), robot.urdf_path)
        assert joint is not None
        edited[str(joint.get("name"))] = W
    model = pin.Model(robot.model)
    plat_id = model.getFrameId(robot.platform_link)
    plat = model.frames[plat_id]
    if robot.platform_to_tool is None:
        if model.existFrame(TOOL_LINK):
            raise URDFError.at(robot.urdf_path, f"has a link '{TOOL_LINK}' that is not fixed to the platform "
                                                f"'{robot.platform_link}'")
        placement = plat.placement * pin.SE3(T)      # as Pinocchio's URDF reader makes a fixed link's frames
        jf = model.addFrame(pin.Frame(f"{TOOL_LINK}_joint", plat.parentJoint, plat_id, placement,
                                      pin.FrameType.FIXED_JOINT))
        model.addFrame(pin.Frame(TOOL_LINK, plat.parentJoint, jf, placement, pin.FrameType.BODY))
        added.append((TOOL_LINK, f"{TOOL_LINK}_joint", robot.platform_link, TOOL_LINK, T))
    else:
        joint = parent_fixed_joint(robot, TOOL_LINK)
        origin = _tool_origin(robot, T)
        for name, kind in ((joint, pin.FrameType.FIXED_JOINT), (TOOL_LINK, pin.FrameType.BODY)):
            model.frames[model.getFrameId(name, kind)].placement = plat.placement * pin.SE3(T)
        if any(entry[1] == joint for entry in robot.added_links):
            added.append((TOOL_LINK, joint, robot.platform_link, TOOL_LINK, T))
        else:
            edited[joint] = origin
    return dataclasses.replace(robot, model=model, data=model.createData(), world_to_base=W,
                               edited_origins=edited, added_links=tuple(added))


def _tool_origin(robot: RobotTree, T_A_tool: np.ndarray) -> np.ndarray:
    """The ``<origin>`` O of the tool's fixed joint that puts the tool at T_A,tool in the platform
    frame: ``A^-1 P O = T_A,tool``, so O = P^-1 A T_A,tool, for the placement P of the frame the
    joint hangs on and the platform link's placement A (both on the platform joint)."""
    m = robot.model
    joint = m.frames[m.getFrameId(parent_fixed_joint(robot, TOOL_LINK), pin.FrameType.FIXED_JOINT)]
    parent = m.frames[joint.parentFrame]
    plat = m.frames[m.getFrameId(robot.platform_link)]
    return np.asarray(parent.placement.inverse().homogeneous @ plat.placement.homogeneous @ T_A_tool)
