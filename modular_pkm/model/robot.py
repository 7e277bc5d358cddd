"""A closed-loop robot: the URDF tree in Pinocchio, plus the sidecar's legs and loops.

Pinocchio reads the URDF tree (``buildModelFromUrdf``); the platform's
``floating`` joint becomes a free flyer whose configuration is the platform
pose T_B,A. Each loop (leg end <-> platform anchor, a spherical joint) is a
``pinocchio.PointAnchorConstraintModel``: a 3-D point coincidence.

A :class:`Robot` owns the model, its data, the constraint models, the
sidecar's names and the Pinocchio-free kinematic model ``kin``
(:mod:`modular_pkm.model.kinematic_model`) that the kinematics, calibration, simulation and
validation compute with; the algorithms are free functions (here and in
``kinematics``) in the manner of Pinocchio's own API. Joint values of a leg
are the seed paper's q, in the order the sidecar lists the joints.

Robots derived from a loaded one (calibrated, simulated-actual) are built in
memory by :func:`with_kinematics`, as Pinocchio's own examples update a model
after reading its URDF: a copy of the model with new joint placements
(``model.jointPlacements[j] = ...``) and frame placements, the loop closures
made again; no URDF text is written or parsed. :func:`write_robot` is the one
place that writes a robot's URDF (the nominal bytes with the edited joint
origins spliced in) and sidecar (with its working mode).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from lxml import etree

from modular_pkm.io.outputs import OutputSet, joined
from modular_pkm.io.sidecar import dump_sidecar, read_sidecar, sidecar_path
from modular_pkm.io.urdf import (add_header_comment, decode_urdf_bytes, parse_xml_bytes, read_urdf_bytes, splice_origins,
                                 urdf_file)
from modular_pkm.io.urdf_frames import TOOL_LINK, add_fixed_link, split_world
from modular_pkm.model.gepetto import infer_legs, with_file_names
from modular_pkm.model.kinematic_model import KinematicLeg, KinematicModel, LegSet
from modular_pkm.model.origin_edit import model_with_joint_origins
from modular_pkm.model.poe_urdf import chain_from_urdf, chain_joint_origins
from modular_pkm.model.quaternions import rotation_quaternions
from modular_pkm.model.working_mode import WorkingMode, sidecar_with_mode, working_mode_from_yaml
from modular_pkm.support.errors import URDFError, one_line
from modular_pkm.support.native_stderr import captured_native_stderr
from modular_pkm.support.paths import StrPath


@dataclass(frozen=True, eq=False)
class PinocchioLeg:
    """One leg in the Pinocchio model: the ids of its joints and frames, and its
    kinematic leg ``kin`` (chain, active joints, limits, anchor), whose fields it
    passes through (``name``, ``joint_names``, ``active``, ``chain``, ...).

    >>> leg = paper_robot.legs[0]
    >>> leg.name, leg.joint_ids, leg.idx_q, paper_robot.model.frames[leg.end_frame_id].name
    ('leg1', (1, 2, 3), array([0, 1, 2]), 'leg1_end')
    """

    kin: KinematicLeg
    joint_ids: tuple[int, ...]     # Pinocchio joint ids
    idx_q: np.ndarray              # positions of the joints in Pinocchio's q
    idx_v: np.ndarray              # ... and in its velocity vector
    end_frame_id: int
    anchor_frame_id: int

    name = property(lambda self: self.kin.name)
    joint_names = property(lambda self: self.kin.joint_names)
    active = property(lambda self: self.kin.active)
    chain = property(lambda self: self.kin.chain)
    anchor_point = property(lambda self: self.kin.anchor_point)
    end_link = property(lambda self: self.kin.end_link)
    anchor_link = property(lambda self: self.kin.anchor_link)
    n = property(lambda self: self.kin.n)
    active_names = property(lambda self: self.kin.active_names)
    passive_names = property(lambda self: self.kin.passive_names)


@dataclass(eq=False)
class RobotTree:
    """The Pinocchio side of a robot: the URDF tree as a model with its loop closures and
    the sidecar's names, before its working mode is fixed (what collision checks and
    configurations need).

    ``urdf_bytes`` is the URDF the Pinocchio model was first built from: the file as
    read (for a robot derived in memory, :func:`with_kinematics`, its nominal's).
    ``world_to_base``: T_world,B (4x4) when the URDF's root link is ``world`` above the base
    on a fixed joint (:func:`~modular_pkm.io.urdf_frames.split_world`), else None: the
    kinematics stay in B either way. ``added_links``: fixed links added in memory
    (:func:`~modular_pkm.model.end_effector.with_end_effector`), ``(link, joint, parent, child,
    origin 4x4)`` each, added to the URDF where it is written.
    ``edited_origins`` are the URDF joint origins (joint name -> 4x4) the model was
    edited to in memory, empty for a robot as read: what :func:`write_robot` splices
    into ``urdf_bytes`` (:func:`written_urdf_bytes`). ``urdf_path`` is the file it was
    read from, or derived from.

    The paper robot: 9 leg joints and the platform's free flyer (7 entries of q from the 10th):

    >>> paper_robot.base_link, paper_robot.platform_link, paper_robot.platform_joint_id, paper_robot.platform_idx_q
    ('base', 'platform', 10, 9)
    """

    urdf_path: Path
    name: str
    model: pin.Model
    data: pin.Data
    legs: tuple[PinocchioLeg, ...]
    base_link: str
    platform_link: str
    platform_joint_id: int
    platform_idx_q: int            # first of the free flyer's 7 entries in q
    constraint_models: list[Any]
    sidecar: dict[str, Any]
    urdf_bytes: bytes
    edited_origins: dict[str, np.ndarray]
    world_to_base: Optional[np.ndarray]
    added_links: tuple[tuple[str, str, str, str, np.ndarray], ...]

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.name!r} from {self.urdf_path.name}: {len(self.legs)} legs, "
                f"nq={self.model.nq})")

    @property
    def urdf_text(self) -> str:
        """``urdf_bytes`` decoded (the encoding of its XML declaration)."""
        return decode_urdf_bytes(self.urdf_bytes, self.urdf_path)

    @property
    def platform_to_tool(self) -> Optional[np.ndarray]:
        """T_A,tool (4x4): the ``tool`` link's frame in the platform frame A, if the URDF has a
        ``tool`` link fixed to the platform (:func:`with_end_effector`), else None.

        >>> paper_robot.platform_to_tool is None, paper_robot.world_to_base is None
        (True, True)
        """
        m = self.model
        if not m.existFrame(TOOL_LINK):
            return None
        tool, plat = m.frames[m.getFrameId(TOOL_LINK)], m.frames[m.getFrameId(self.platform_link)]
        if tool.parentJoint != self.platform_joint_id:
            return None
        return np.array((plat.placement.inverse() * tool.placement).homogeneous)

    @property
    def joint_names(self) -> list[str]:
        """All leg joints, leg by leg, root to end: the measurement CSV columns.

        >>> paper_robot.joint_names[:4]
        ['leg1_q1', 'leg1_q2', 'leg1_q3', 'leg2_q1']
        """
        return [j for leg in self.legs for j in leg.joint_names]

    @property
    def joint_slices(self) -> list[slice]:
        """Where each leg's joints sit in a full joint vector (``joint_names`` order).

        >>> paper_robot.joint_slices[1]
        slice(3, 6, None)
        """
        ends = np.cumsum([0] + [leg.n for leg in self.legs])
        return [slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:])]


@dataclass(eq=False, repr=False)
class Robot(RobotTree):
    """A URDF + sidecar as a Pinocchio model with its loop closures (:class:`RobotTree`),
    and its Pinocchio-free kinematic model ``kin``
    (:class:`~modular_pkm.model.kinematic_model.KinematicModel`, with the working mode).

    >>> paper_robot
    Robot('paper_rrrs' from robot.urdf: 3 legs, 9 joints (6 active), nq=16, mode from sidecar)
    >>> paper_robot.kin.mode.origin, paper_robot.active_names[:2]
    ('sidecar', ['leg1_q1', 'leg1_q2'])
    """

    kin: KinematicModel

    def __repr__(self) -> str:
        return (f"Robot({self.name!r} from {self.urdf_path.name}: {len(self.legs)} legs, {len(self.joint_names)} joints "
                f"({int(self.kin.active_mask.sum())} active), nq={self.model.nq}, mode from {self.kin.mode.origin})")

    @property
    def active_names(self) -> list[str]:
        """The active (actuated) joints, ``joint_names`` order."""
        return self.kin.active_names

    @property
    def passive_names(self) -> list[str]:
        """The passive joints, ``joint_names`` order."""
        return self.kin.passive_names

    @property
    def active_mask(self) -> np.ndarray:
        """Which entries of a full joint vector (``joint_names`` order) are active."""
        return self.kin.active_mask

    @property
    def anchor_points(self) -> np.ndarray:
        """(k,3) anchors p''_i in the platform frame."""
        return self.kin.anchor_points


#: How a robot without a working mode in its sidecar gets one: called with the robot's
#: tree (for collision checks), its legs and the sidecar's mode (None if it has none).
ModeResolver = Callable[[RobotTree, LegSet, Optional[WorkingMode]], WorkingMode]


def read_robot(urdf_path: StrPath, *, resolve_mode: Optional[ModeResolver] = None) -> Robot:
    """Read ``URDF`` and its sidecar into a :class:`Robot` (with its kinematic model ``kin``).

    The working mode is the sidecar's, or what ``resolve_mode`` makes of it
    (:func:`modular_pkm.kinematics.load_robot` passes the one that settles a
    sidecar's mode and searches one where there is none). Raises
    :class:`UserError` for a missing/malformed URDF, a missing sidecar, a sidecar
    that names links or joints the URDF does not have, or (with no
    ``resolve_mode``) a sidecar without a working mode.

    >>> read_robot(paper_robot.urdf_path)                 # a generated robot: its sidecar has the mode
    Robot('paper_rrrs' from robot.urdf: 3 legs, 9 joints (6 active), nq=16, mode from sidecar)
    >>> read_robot(tmp / "robot.urdf")
    Traceback (most recent call last):
    modular_pkm.support.errors.URDFError: ...robot.urdf: file not found
    """
    path = Path(urdf_file(urdf_path))
    return robot_from_urdf(read_urdf_bytes(path), read_sidecar(path), path, resolve_mode=resolve_mode)


def read_tree(urdf_path: StrPath) -> tuple[RobotTree, LegSet, Optional[WorkingMode]]:
    """The Pinocchio tree, the legs and the sidecar's working mode of a URDF file and its
    sidecar (:func:`tree_from_urdf`): a robot before its working mode is fixed (what the
    home search of ``generate`` and of the design evaluation starts from).

    >>> tree, legs, declared = read_tree(paper_robot.urdf_path)
    >>> tree, legs, declared.branches
    (RobotTree('paper_rrrs' from robot.urdf: 3 legs, nq=16), LegSet('paper_rrrs', 3 legs, 9 joints), (1, 1, 1))
    """
    path = Path(urdf_file(urdf_path))
    return tree_from_urdf(read_urdf_bytes(path), read_sidecar(path), path)


def robot_from_urdf(urdf_bytes: bytes, side: dict[str, Any], urdf_path: StrPath, *,
                    resolve_mode: Optional[ModeResolver] = None) -> Robot:
    """A :class:`Robot` from URDF bytes and a sidecar dict (no file is read).

    ``urdf_path`` names the source in messages (and is where the sidecar would
    be). The kinematic model is read from the URDF, with the sidecar's working
    mode as ``resolve_mode`` makes it (see :func:`read_robot`).

    >>> side = {k: v for k, v in paper_robot.sidecar.items() if k != "working_mode"}
    >>> robot_from_urdf(paper_robot.urdf_bytes, side, "x/robot.urdf")
    Traceback (most recent call last):
    modular_pkm.support.errors.URDFError: x/robot.yaml: has no working_mode (modular_pkm.load_robot finds one)
    >>> robot_from_urdf(paper_robot.urdf_bytes, side, "x/robot.urdf",
    ...                 resolve_mode=lambda tree, legs, declared: paper_robot.kin.mode).kin.mode.branches
    (1, 1, 1)
    """
    tree, legs, declared = tree_from_urdf(urdf_bytes, side, urdf_path)
    if resolve_mode is not None:
        mode = resolve_mode(tree, legs, declared)
    elif declared is None:
        raise URDFError.at(sidecar_path(tree.urdf_path), "has no working_mode (modular_pkm.load_robot finds one)")
    else:
        mode = declared
    return robot_with_model(tree, legs.with_mode(mode))


def robot_with_model(tree: RobotTree, kin: KinematicModel) -> Robot:
    """The :class:`Robot` of ``tree`` with the kinematic model ``kin`` (its legs, its working mode).

    >>> tree, legs, declared = read_tree(paper_robot.urdf_path)
    >>> robot_with_model(tree, legs.with_mode(declared)).legs[0].anchor_point.round(4)      # 0.41 m out at 240 deg
    array([-0.205 , -0.3551,  0.    ])
    """
    if len(kin.legs) != len(tree.legs):
        raise ValueError(f"{len(kin.legs)} kinematic legs for the {len(tree.legs)} of {tree.urdf_path}")
    fields = {f.name: getattr(tree, f.name) for f in dataclasses.fields(RobotTree)}
    fields["legs"] = tuple(dataclasses.replace(pl, kin=kl) for pl, kl in zip(tree.legs, kin.legs))
    return Robot(**fields, kin=kin)


def tree_from_urdf(urdf_bytes: bytes, side: dict[str, Any],
                   urdf_path: StrPath) -> tuple[RobotTree, LegSet, Optional[WorkingMode]]:
    """The Pinocchio tree, the legs and the sidecar's working mode (None if it has none) of a
    URDF's bytes and its sidecar dict.

    >>> side = dict(paper_robot.sidecar, legs=paper_robot.sidecar["legs"][:2] + [{**paper_robot.sidecar["legs"][2],
    ...                                                                           "joints": ["leg3_q1", "leg3_q3"]}])
    >>> tree_from_urdf(paper_robot.urdf_bytes, side, "x/robot.urdf")
    Traceback (most recent call last):
    modular_pkm.support.errors.URDFError: x/robot.yaml: leg 'leg3' joints ['leg3_q1', 'leg3_q3'] are not the URDF chain ...
    """
    urdf_path = Path(urdf_path)
    spath = sidecar_path(urdf_path)
    root = parse_xml_bytes(urdf_bytes, urdf_path)      # parsed once: the text and every leg's chain
    urdf_text = decode_urdf_bytes(urdf_bytes, urdf_path, root=root)
    root, world_to_base = split_world(root, urdf_path)  # the kinematics stay in the base frame
    if world_to_base is not None:
        urdf_text = etree.tostring(root, encoding="unicode")
    try:
        with captured_native_stderr() as cpp_lines:  # urdfdom's C++ lines stay off the user's terminal
            pin_model = pin.buildModelFromXML(urdf_text)
    except (RuntimeError, ValueError) as exc:
        raise URDFError.at(urdf_path, f"Pinocchio cannot read it ({one_line(exc)})") from None
    errors = [ln.strip() for ln in cpp_lines if ln.strip().startswith("Error:")]
    if errors:  # urdfdom skips what it cannot parse (an inertia, a limit) and says so only there
        raise URDFError.at(urdf_path, f"urdfdom cannot read it: {one_line(errors[0][6:])}"
                         + (f" (and {len(errors) - 1} more errors)" if len(errors) > 1 else ""))
    if "legs" not in side:                   # a Gepetto robot.yaml: legs and platform from the tree
        side = infer_legs(pin_model, side, spath)

    plat_link = side["platform"]["link"]
    plat_frame = _frame_id(pin_model, plat_link, spath)
    plat_jid = pin_model.frames[plat_frame].parentJoint
    if pin_model.joints[plat_jid].shortname() != "JointModelFreeFlyer":
        raise URDFError.at(urdf_path, f"platform link '{plat_link}' must hang on a floating joint")

    lower = np.asarray(pin_model.lowerPositionLimit, dtype=float)
    upper = np.asarray(pin_model.upperPositionLimit, dtype=float)
    ids, kin_legs = [], []
    for leg_s, anchor in zip(side["legs"], side["platform"]["anchors"]):
        joint_ids = []
        for j in leg_s["joints"]:
            if not pin_model.existJointName(j):
                raise URDFError.at(spath, f"leg '{leg_s['name']}' names joint '{j}' that {urdf_path.name} does not have")
            jid = pin_model.getJointId(j)
            if pin_model.joints[jid].nq != 1:
                raise URDFError.at(spath, f"joint '{j}' is not a 1-DOF joint")
            joint_ids.append(jid)
        end_fid = _frame_id(pin_model, leg_s["end"], spath)
        anchor_fid = _frame_id(pin_model, anchor, spath)
        if pin_model.frames[end_fid].parentJoint != joint_ids[-1]:
            raise URDFError.at(spath, f"leg end '{leg_s['end']}' must hang off joint '{leg_s['joints'][-1]}' "
                             "by fixed joints only")
        if pin_model.frames[anchor_fid].parentJoint != plat_jid:
            raise URDFError.at(spath, f"anchor '{anchor}' must be fixed to the platform '{plat_link}'")
        chain = chain_from_urdf(root, tip=leg_s["end"], source=urdf_path)
        if list(chain.joint_names) != list(leg_s["joints"]):
            raise URDFError.at(spath, f"leg '{leg_s['name']}' joints {leg_s['joints']} are not the URDF chain "
                             f"to '{leg_s['end']}' ({list(chain.joint_names)})")
        idx_q = np.array([pin_model.joints[j].idx_q for j in joint_ids])
        kin_legs.append(KinematicLeg(
            name=str(leg_s["name"]), chain=chain,
            active=tuple(j in leg_s.get("active", []) for j in leg_s["joints"]),
            lower=lower[idx_q], upper=upper[idx_q],
            anchor_point=pin_model.frames[anchor_fid].placement.translation.copy(),
            end_link=leg_s["end"], anchor_link=anchor))
        ids.append((tuple(joint_ids), idx_q, np.array([pin_model.joints[j].idx_v for j in joint_ids]),
                    end_fid, anchor_fid))
    legs = tuple(PinocchioLeg(kin=kl, joint_ids=j, idx_q=q, idx_v=v, end_frame_id=e, anchor_frame_id=a)
                 for kl, (j, q, v, e, a) in zip(kin_legs, ids))
    name = str(side.get("name", pin_model.name))
    tree = RobotTree(urdf_path=urdf_path, name=name, model=pin_model,
                     data=pin_model.createData(), legs=legs, base_link=pin_model.frames[1].name,
                     platform_link=plat_link, platform_joint_id=plat_jid,
                     platform_idx_q=pin_model.joints[plat_jid].idx_q,
                     constraint_models=loop_closures(pin_model, legs, plat_jid),
                     sidecar=side, urdf_bytes=urdf_bytes, edited_origins={}, world_to_base=world_to_base,
                     added_links=())
    leg_set = LegSet(name=name, source=str(urdf_path), legs=tuple(kin_legs))
    declared = working_mode_from_yaml(side, urdf_path, leg_set.joint_names, [leg.name for leg in kin_legs])
    return tree, leg_set, declared


def loop_closures(pin_model: pin.Model, legs: Sequence[PinocchioLeg], platform_joint_id: int) -> list[Any]:
    """One ``pinocchio.PointAnchorConstraintModel`` per leg: its end frame's origin (on the
    leg's last joint) coincides with its anchor frame's origin (on the platform joint).

    >>> [c.joint1_id for c in loop_closures(paper_robot.model, paper_robot.legs, paper_robot.platform_joint_id)]
    [3, 6, 9]
    """
    return [pin.PointAnchorConstraintModel(pin_model, leg.joint_ids[-1], pin_model.frames[leg.end_frame_id].placement,
                                           platform_joint_id, pin_model.frames[leg.anchor_frame_id].placement)
            for leg in legs]


def _frame_id(pin_model: pin.Model, name: str, where: object) -> int:
    if not pin_model.existFrame(name):
        raise URDFError.at(where, f"names link '{name}' that the URDF does not have")
    return int(pin_model.getFrameId(name))


# ---------------------------------------------------------------- configurations

def configuration(robot: RobotTree, joints: npt.ArrayLike, platform: Union[npt.ArrayLike, pin.SE3, None] = None) -> np.ndarray:
    """Pinocchio's q from leg joint values (``robot.joint_names`` order) and a platform pose.

    ``platform`` is a 4x4 T_B,A or a ``pin.SE3`` (identity if None).

    The paper robot's q: 9 leg joints and the platform's free flyer (position, quaternion):

    >>> q = configuration(paper_robot, np.arange(9) / 10)
    >>> q.shape, q[:3], q[-4:]
    ((16,), array([0. , 0.1, 0.2]), array([0., 0., 0., 1.]))
    """
    q: np.ndarray = pin.neutral(robot.model)
    joints = np.asarray(joints, dtype=float)
    for leg, sl in zip(robot.legs, robot.joint_slices):
        q[leg.idx_q] = joints[sl]
    if platform is not None:
        M = platform if isinstance(platform, pin.SE3) else pin.SE3(np.asarray(platform))
        q[robot.platform_idx_q:robot.platform_idx_q + 7] = pin.SE3ToXYZQUAT(M)
    return q


def configurations(robot: RobotTree, joints: npt.ArrayLike, platforms: Optional[npt.ArrayLike] = None) -> np.ndarray:
    """:func:`configuration` of many poses at once: q's (m, nq) from leg joints (m, N) and platform
    poses T_B,A (m, 4, 4) (identity if None), the quaternions by :func:`rotation_quaternions`.

    >>> T = np.eye(4); T[:3, :3] = pin.utils.rotate("z", 0.3); T[:3, 3] = (0.0, 0.0, 0.4)
    >>> Q = configurations(paper_robot, np.arange(18).reshape(2, 9) / 10, np.array([T, T]))
    >>> Q.shape, bool(np.allclose(Q[1], configuration(paper_robot, np.arange(9, 18) / 10, T)))
    ((2, 16), True)
    """
    J = np.atleast_2d(np.asarray(joints, dtype=float))
    Q = np.tile(pin.neutral(robot.model), (len(J), 1))
    for leg, sl in zip(robot.legs, robot.joint_slices):
        Q[:, leg.idx_q] = J[:, sl]
    if platforms is not None:
        P = np.broadcast_to(np.asarray(platforms, dtype=float).reshape(-1, 4, 4), (len(J), 4, 4))
        i = robot.platform_idx_q
        Q[:, i:i + 3] = P[:, :3, 3]
        Q[:, i + 3:i + 7] = rotation_quaternions(P[:, :3, :3])
    return Q


def platform_pose(robot: RobotTree, q: np.ndarray) -> np.ndarray:
    """T_B,A (4x4) from Pinocchio's q.

    >>> T = np.eye(4); T[:3, 3] = (0.0, 0.0, 0.4)
    >>> platform_pose(paper_robot, configuration(paper_robot, np.zeros(9), T))[:3, 3]
    array([0. , 0. , 0.4])
    """
    return np.array(pin.XYZQUATToSE3(q[robot.platform_idx_q:robot.platform_idx_q + 7]).homogeneous)


# ---------------------------------------------------------------- derived robots

def joint_origins(robot: Robot, kin: KinematicModel) -> dict[str, np.ndarray]:
    """The URDF joint ``<origin>`` transforms that realise ``kin``'s chains and anchors on
    ``robot``'s URDF: moving joints' own origins, the last fixed joint to each leg end
    (:func:`~modular_pkm.model.poe_urdf.chain_joint_origins`), and each anchor's fixed joint,
    whose origin O puts the anchor frame at ``(R, p''_i)`` on the platform joint (rotation
    R kept): ``P O = (R, p''_i)`` for the placement P of the frame it hangs on.

    >>> origins = joint_origins(paper_robot, paper_robot.kin)
    >>> len(origins), origins["anchor1_joint"][:3, 3].round(4)      # 9 joints, 3 leg ends, 3 anchors
    (15, array([-0.205 , -0.3551,  0.    ]))
    """
    pin_model = robot.model
    origins: dict[str, np.ndarray] = {}
    for leg, kl in zip(robot.legs, kin.legs):
        if tuple(kl.chain.joint_names) != leg.joint_names:
            raise ValueError(f"chain joints {kl.chain.joint_names} do not match leg {leg.name}")
        origins.update(chain_joint_origins(kl.chain))
        joint = parent_fixed_joint(robot, leg.anchor_link)
        T = np.eye(4)
        T[:3, :3] = pin_model.frames[leg.anchor_frame_id].placement.rotation
        T[:3, 3] = kl.anchor_point
        parent = pin_model.frames[pin_model.frames[pin_model.getFrameId(joint, pin.FrameType.FIXED_JOINT)].parentFrame]
        origins[joint] = parent.placement.inverse().homogeneous @ T
    return origins


def with_kinematics(robot: Robot, kin: KinematicModel) -> Robot:
    """``robot`` with the frames and anchors of ``kin`` (a calibrated or perturbed copy of
    ``robot.kin``: the same joints and axes), built in memory: a copy of the Pinocchio
    model with the joint origins of :func:`joint_origins`
    (:func:`~modular_pkm.model.origin_edit.model_with_joint_origins`),
    its loop closures made again, and ``kin`` (with its working mode). Nothing is written
    or parsed; :func:`write_robot` writes it.

    The platform's anchors 1 % farther out: the closures move with them, the nominal stays:

    >>> ghost = with_kinematics(paper_robot, paper_robot.kin.replace(anchor_points=paper_robot.anchor_points * 1.01))
    >>> ghost.constraint_models[0].joint2_placement.translation.round(4), ghost.urdf_bytes is paper_robot.urdf_bytes
    (array([-0.2071, -0.3586,  0.    ]), True)
    >>> paper_robot.constraint_models[0].joint2_placement.translation.round(4)
    array([-0.205 , -0.3551,  0.    ])
    """
    for leg, kl in zip(robot.legs, kin.legs):
        if kl.chain.twists.shape != leg.chain.twists.shape or not np.array_equal(kl.chain.twists, leg.chain.twists):
            raise ValueError(f"leg {leg.name}: a derived robot keeps the joint axes (only frames and anchors change)")
    origins = joint_origins(robot, kin)
    pin_model = model_with_joint_origins(robot.model, origins)
    tree = dataclasses.replace(robot, model=pin_model, data=pin_model.createData(),
                               constraint_models=loop_closures(pin_model, robot.legs, robot.platform_joint_id),
                               edited_origins={**robot.edited_origins, **origins})
    return robot_with_model(tree, kin)


# ---------------------------------------------------------------- writing

def written_urdf_bytes(robot: RobotTree) -> bytes:
    """The URDF of ``robot`` as :func:`write_robot` writes it (before its header note):
    ``robot.urdf_bytes`` with the joint origins of its in-memory edits spliced in
    (:func:`~modular_pkm.io.urdf.splice_origins`: only those ``<origin>`` attributes
    change, every other byte is kept), and the links added in memory (``added_links``,
    :func:`~modular_pkm.io.urdf_frames.add_fixed_link`) before ``</robot>``.

    >>> ghost = with_kinematics(paper_robot, paper_robot.kin.replace(anchor_points=paper_robot.anchor_points * 1.01))
    >>> written_urdf_bytes(paper_robot) is paper_robot.urdf_bytes
    True
    >>> len(written_urdf_bytes(ghost).splitlines()) == len(paper_robot.urdf_bytes.splitlines())
    True
    """
    data = robot.urdf_bytes
    if robot.edited_origins:
        data = splice_origins(data, robot.edited_origins, label=robot.urdf_path)
    for link, joint, parent, child, T in robot.added_links:
        data = add_fixed_link(data, link, joint, parent, child, T, label=robot.urdf_path)
    return data


def write_robot(robot: Robot, path: StrPath, *, note: str = "", out: Optional[OutputSet] = None) -> Path:
    """Write ``robot`` (loaded, or derived in memory by :func:`with_kinematics`) as the URDF
    ``path`` + its sidecar, the sidecar with the working mode: both together,
    atomically, or into the :class:`~modular_pkm.io.outputs.OutputSet` ``out``.

    The URDF is :func:`written_urdf_bytes`: for a derived robot the source file with only
    the affected joint ``<origin>`` attributes changed, every other byte kept; ``note``
    (what the robot is: calibrated, simulated) goes into its header comment.
    The input URDF (``robot.urdf_path``) and its sidecar are never overwritten.
    Returns ``path``.

    >>> ghost = with_kinematics(paper_robot, paper_robot.kin.replace(anchor_points=paper_robot.anchor_points * 1.01))
    >>> path = write_robot(ghost, tmp / "ghost.urdf", note="anchors 1 % out")
    >>> read_robot(path).anchor_points[0].round(4), sorted(p.name for p in tmp.iterdir())
    (array([-0.2071, -0.3586,  0.    ]), ['ghost.urdf', 'ghost.yaml'])
    """
    dst = Path(path)
    with joined(out, inputs=[robot.urdf_path, sidecar_path(robot.urdf_path)]) as o:
        o.declare(dst, sidecar_path(dst))
        side = sidecar_with_mode(robot.sidecar, robot.kin.mode, robot.joint_names, [leg.name for leg in robot.legs])
        source = f"{robot.urdf_path.name}" + (f" ({note})" if note else "")
        data = written_urdf_bytes(robot)
        if note:  # the header says it is not the nominal robot any more, and from what
            data = add_header_comment(data, f"{note} by modular-pkm (nominal: {robot.urdf_path.name})")
        o.write_bytes(dst, data)
        o.write_text(sidecar_path(dst), dump_sidecar(with_file_names(side, dst), source))
    return dst


def parent_fixed_joint(robot: RobotTree, link: str) -> str:
    """Name of the fixed URDF joint whose child is ``link`` (Pinocchio keeps it as a frame)."""
    frame = robot.model.frames[robot.model.getFrameId(link)]
    parent = robot.model.frames[frame.parentFrame]
    if parent.type != pin.FrameType.FIXED_JOINT:
        raise URDFError.at(robot.urdf_path, f"link '{link}' does not hang on a fixed joint")
    return str(parent.name)
