"""A Pinocchio model edited in memory: new URDF joint origins set as its joint and frame
placements, as Pinocchio's example update-model-after-urdf edits a model after reading it
(``model.jointPlacements[j] = ...`` on a copy). What a derived robot
(:func:`modular_pkm.model.robot.with_kinematics`: calibrated, simulated actual) is built
with instead of writing its URDF and parsing it again.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import numpy.typing as npt
import pinocchio as pin

__all__ = ["model_with_joint_origins"]


def model_with_joint_origins(pin_model: pin.Model, origins: Mapping[str, npt.ArrayLike]) -> pin.Model:
    """A copy of ``pin_model`` with the URDF joint origins ``origins`` (joint name -> 4x4): the
    model Pinocchio would build from the URDF with those ``<origin>`` elements, edited in
    memory as Pinocchio's example update-model-after-urdf does.

    Pinocchio folds fixed joints into frames: each frame's placement P_f is relative to
    its parent joint, ``P_f = P_parent O_f`` for a fixed joint with origin O_f (P_parent:
    the placement of the frame it hangs on), a moving joint's placement
    ``M_j = P_parent O_j``. Walking the frames from the root, a frame whose origin is
    given gets ``P_parent O``, any other frame on the same joint moves with its parent
    frame, ``P_f <- D_parent P_f`` with ``D = P_new P_old^-1``, and a moving joint below
    a moved frame ``M_j <- D_parent M_j``. The links folded into a joint's body move with
    their frames: ``I_joint += P_new(I_f) - P_old(I_f)`` (an inertia moved by a placement).

    A revolute joint 1 m above the base, a tool 1 m along its link; the joint raised to
    2 m and the tool brought onto the joint axis:

    >>> urdf = ('<robot name="r"><link name="base"/><link name="l1"/><link name="tool"/>'
    ...         '<joint name="q" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 1"/>'
    ...         '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    ...         '<joint name="t" type="fixed"><parent link="l1"/><child link="tool"/><origin xyz="1 0 0"/></joint>'
    ...         '</robot>')
    >>> model = pin.buildModelFromXML(urdf)
    >>> raised = np.eye(4); raised[2, 3] = 2.0
    >>> moved = model_with_joint_origins(model, {"q": raised, "t": np.eye(4)})
    >>> moved.jointPlacements[1].translation, moved.frames[moved.getFrameId("tool")].placement.translation
    (array([0., 0., 2.]), array([0., 0., 0.]))
    >>> model.jointPlacements[1].translation, model.frames[model.getFrameId("tool")].placement.translation
    (array([0., 0., 1.]), array([1., 0., 0.]))
    """
    new = pin.Model(pin_model)
    moved = [pin.SE3.Identity() for _ in range(len(pin_model.frames))]       # D of each frame
    known: set[str] = set()
    for fid in range(1, len(pin_model.frames)):
        old = pin_model.frames[fid]
        parent = old.parentFrame
        if parent >= fid:
            raise ValueError(f"frame {old.name!r} comes before its parent frame: not a URDF model")
        given = old.name in origins and old.type in (pin.FrameType.JOINT, pin.FrameType.FIXED_JOINT)
        if given:
            known.add(old.name)
            placement = new.frames[parent].placement * pin.SE3(np.asarray(origins[old.name], dtype=float))
        if old.type == pin.FrameType.JOINT:                 # a moving joint: its placement in the parent joint
            jid = old.parentJoint
            new.jointPlacements[jid] = placement if given else moved[parent] * pin_model.jointPlacements[jid]
            continue                                         # its frame stays at the joint
        if not given:
            placement = moved[parent] * old.placement
        moved[fid] = placement * old.placement.inverse()
        frame = new.frames[fid]
        frame.placement = placement
        new.frames[fid] = frame
        if old.inertia.mass > 0.0:
            jid = old.parentJoint
            new.inertias[jid] = new.inertias[jid] + placement.act(old.inertia) - old.placement.act(old.inertia)
    unknown = sorted(set(origins) - known)
    if unknown:
        raise ValueError(f"no joint named {', '.join(map(repr, unknown))} in the model")
    return new
