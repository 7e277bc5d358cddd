"""A closed-loop robot: the URDF tree in Pinocchio, plus the sidecar's legs and loops.

Pinocchio reads the URDF tree (``buildModelFromUrdf``); the platform's
``floating`` joint becomes a free flyer whose configuration is the platform
pose T_B,A. Each loop (leg end <-> platform anchor, a spherical joint) is a
``pinocchio.PointAnchorConstraintModel``: a 3-D point coincidence.

A :class:`Robot` owns the model, its data, the constraint models and the
sidecar's names; the algorithms are free functions (here and in
``kinematics``) in the manner of Pinocchio's own API. Joint values of a leg
are the seed paper's q, in the order the sidecar lists the joints.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import poe
from .errors import file_error, one_line
from .sidecar import read_sidecar, sidecar_path
from .urdf_io import read_urdf_text


@dataclass(frozen=True)
class Leg:
    """One leg: its joints (root to end), which are active, its end and its anchor."""

    name: str
    joint_names: tuple[str, ...]
    active: tuple[bool, ...]
    end_link: str
    anchor_link: str
    joint_ids: tuple[int, ...]     # Pinocchio joint ids
    idx_q: np.ndarray              # positions of the joints in Pinocchio's q
    idx_v: np.ndarray              # ... and in its velocity vector
    end_frame_id: int
    anchor_frame_id: int
    anchor_point: np.ndarray       # p''_i: the anchor in the platform frame A
    chain: poe.Chain               # the leg in local POE form (base B -> leg end)

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def active_names(self) -> list[str]:
        return [j for j, a in zip(self.joint_names, self.active) if a]

    @property
    def passive_names(self) -> list[str]:
        return [j for j, a in zip(self.joint_names, self.active) if not a]


@dataclass
class Robot:
    """A URDF + sidecar loaded as a Pinocchio model with its loop closures."""

    urdf_path: Path
    name: str
    model: pin.Model
    data: pin.Data
    legs: tuple[Leg, ...]
    base_link: str
    platform_link: str
    platform_joint_id: int
    platform_idx_q: int            # first of the free flyer's 7 entries in q
    constraint_models: list
    sidecar: dict

    @property
    def joint_names(self) -> list[str]:
        """All leg joints, leg by leg, root to end: the measurement CSV columns."""
        return [j for leg in self.legs for j in leg.joint_names]

    @property
    def active_names(self) -> list[str]:
        return [j for leg in self.legs for j in leg.active_names]

    @property
    def passive_names(self) -> list[str]:
        return [j for leg in self.legs for j in leg.passive_names]

    @property
    def active_mask(self) -> np.ndarray:
        """Which entries of a full joint vector (``joint_names`` order) are active."""
        return np.array([a for leg in self.legs for a in leg.active], dtype=bool)

    @property
    def anchor_points(self) -> np.ndarray:
        """(k,3) anchors p''_i in the platform frame."""
        return np.array([leg.anchor_point for leg in self.legs])

    @property
    def joint_slices(self) -> list[slice]:
        """Where each leg's joints sit in a full joint vector (``joint_names`` order)."""
        out, k = [], 0
        for leg in self.legs:
            out.append(slice(k, k + leg.n))
            k += leg.n
        return out


def load_robot(urdf_path) -> Robot:
    """Read ``URDF`` and its sidecar into a :class:`Robot`.

    Raises :class:`UserError` for a missing/malformed URDF, a missing sidecar,
    or a sidecar that names links or joints the URDF does not have.
    """
    urdf_path = Path(urdf_path)
    urdf_text = read_urdf_text(urdf_path)
    side = read_sidecar(urdf_path)
    spath = sidecar_path(urdf_path)
    try:
        model = pin.buildModelFromXML(urdf_text)
    except (RuntimeError, ValueError) as exc:
        raise file_error(urdf_path, f"Pinocchio cannot read it ({one_line(exc)})") from None
    if "legs" not in side:                   # a Gepetto robot.yaml: legs and platform from the tree
        from .gepetto import infer_legs
        side = infer_legs(model, side, spath)

    plat_link = side["platform"]["link"]
    plat_frame = _frame_id(model, plat_link, spath)
    plat_jid = model.frames[plat_frame].parentJoint
    if model.joints[plat_jid].shortname() != "JointModelFreeFlyer":
        raise file_error(urdf_path, f"platform link '{plat_link}' must hang on a floating joint")

    legs = []
    for leg_s, anchor in zip(side["legs"], side["platform"]["anchors"]):
        joint_ids = []
        for j in leg_s["joints"]:
            if not model.existJointName(j):
                raise file_error(spath, f"leg '{leg_s['name']}' names joint '{j}' that {urdf_path.name} does not have")
            jid = model.getJointId(j)
            if model.joints[jid].nq != 1:
                raise file_error(spath, f"joint '{j}' is not a 1-DOF joint")
            joint_ids.append(jid)
        end_fid = _frame_id(model, leg_s["end"], spath)
        anchor_fid = _frame_id(model, anchor, spath)
        if model.frames[end_fid].parentJoint != joint_ids[-1]:
            raise file_error(spath, f"leg end '{leg_s['end']}' must hang off joint '{leg_s['joints'][-1]}' "
                             "by fixed joints only")
        if model.frames[anchor_fid].parentJoint != plat_jid:
            raise file_error(spath, f"anchor '{anchor}' must be fixed to the platform '{plat_link}'")
        chain = poe.chain_from_urdf(urdf_text, tip=leg_s["end"], source=urdf_path)
        if list(chain.joint_names) != list(leg_s["joints"]):
            raise file_error(spath, f"leg '{leg_s['name']}' joints {leg_s['joints']} are not the URDF chain "
                             f"to '{leg_s['end']}' ({list(chain.joint_names)})")
        placement_in_platform = model.frames[anchor_fid].placement
        legs.append(Leg(
            name=str(leg_s["name"]), joint_names=tuple(leg_s["joints"]),
            active=tuple(j in leg_s.get("active", []) for j in leg_s["joints"]),
            end_link=leg_s["end"], anchor_link=anchor, joint_ids=tuple(joint_ids),
            idx_q=np.array([model.joints[j].idx_q for j in joint_ids]),
            idx_v=np.array([model.joints[j].idx_v for j in joint_ids]),
            end_frame_id=end_fid, anchor_frame_id=anchor_fid,
            anchor_point=placement_in_platform.translation.copy(), chain=chain))

    constraints = [
        pin.PointAnchorConstraintModel(model, leg.joint_ids[-1], model.frames[leg.end_frame_id].placement,
                                       plat_jid, model.frames[leg.anchor_frame_id].placement)
        for leg in legs]
    return Robot(urdf_path=urdf_path, name=str(side.get("name", model.name)), model=model,
                 data=model.createData(), legs=tuple(legs), base_link=model.frames[1].name,
                 platform_link=plat_link, platform_joint_id=plat_jid,
                 platform_idx_q=model.joints[plat_jid].idx_q, constraint_models=constraints,
                 sidecar=side)


def _frame_id(model: pin.Model, name: str, where) -> int:
    if not model.existFrame(name):
        raise file_error(where, f"names link '{name}' that the URDF does not have")
    return model.getFrameId(name)


# ---------------------------------------------------------------- configurations

def configuration(robot: Robot, joints, platform=None) -> np.ndarray:
    """Pinocchio's q from leg joint values (``robot.joint_names`` order) and a platform pose.

    ``platform`` is a 4x4 T_B,A or a ``pin.SE3`` (identity if None).
    """
    q = pin.neutral(robot.model)
    joints = np.asarray(joints, dtype=float)
    for leg, sl in zip(robot.legs, robot.joint_slices):
        q[leg.idx_q] = joints[sl]
    if platform is not None:
        M = platform if isinstance(platform, pin.SE3) else pin.SE3(np.asarray(platform))
        q[robot.platform_idx_q:robot.platform_idx_q + 7] = pin.SE3ToXYZQUAT(M)
    return q


def platform_pose(robot: Robot, q: np.ndarray) -> np.ndarray:
    """T_B,A (4x4) from Pinocchio's q."""
    return pin.XYZQUATToSE3(q[robot.platform_idx_q:robot.platform_idx_q + 7]).homogeneous


def leg_end_position(robot: Robot, leg: int, q_leg) -> np.ndarray:
    """p_i of eq. (8): the leg end in the base frame, from Pinocchio's forward kinematics."""
    q = _leg_configuration(robot, leg, q_leg)
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q)
    return pin.updateFramePlacement(model, data, robot.legs[leg].end_frame_id).translation.copy()


def leg_end_jacobian(robot: Robot, leg: int, q_leg) -> np.ndarray:
    """d p_i / d q_leg (3 x n): the leg-end frame Jacobian from Pinocchio (LOCAL_WORLD_ALIGNED)."""
    q = _leg_configuration(robot, leg, q_leg)
    L = robot.legs[leg]
    J = pin.computeFrameJacobian(robot.model, robot.data, q, L.end_frame_id, pin.LOCAL_WORLD_ALIGNED)
    return J[:3, L.idx_v].copy()


def anchor_positions(robot: Robot, T_BA) -> np.ndarray:
    """(k,3) anchor points in the base frame for a platform pose T_B,A (eq. 11)."""
    T = np.asarray(T_BA)
    return robot.anchor_points @ T[:3, :3].T + T[:3, 3]


def anchor_distances(robot: Robot) -> np.ndarray:
    """Distances between consecutive anchors (a_12, a_23, a_31 for three legs)."""
    p = robot.anchor_points
    return np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)


def _leg_configuration(robot: Robot, leg: int, q_leg) -> np.ndarray:
    L = robot.legs[leg]
    q_leg = np.asarray(q_leg, dtype=float)
    if q_leg.shape != (L.n,):
        raise ValueError(f"leg {L.name} takes {L.n} joint values, got shape {q_leg.shape}")
    q = pin.neutral(robot.model)
    q[L.idx_q] = q_leg
    return q


# ---------------------------------------------------------------- write-back

def write_robot(robot: Robot, chains, anchor_points, dst_urdf, note: str = "") -> Path:
    """Write ``robot`` with new leg chains and anchors as ``dst_urdf`` + its sidecar.

    ``chains`` are local POE chains (one per leg, same joints as the robot's,
    e.g. calibrated ones); ``anchor_points`` (k,3) the anchors p''_i in the
    platform frame. Only the affected joint ``<origin>`` attributes change
    (moving joints' own origins, the last fixed joint to each leg end, the
    anchors' fixed joints); every other byte of the URDF is kept. The sidecar
    is copied beside it. The input URDF is never overwritten.
    """
    from .sidecar import dump_sidecar
    from .urdf_io import write_back, write_text_atomic

    dst_urdf = Path(dst_urdf)
    origins: dict[str, np.ndarray] = {}
    for leg, chain in zip(robot.legs, chains):
        if tuple(chain.joint_names) != leg.joint_names:
            raise ValueError(f"chain joints {chain.joint_names} do not match leg {leg.name}")
        origins.update(poe.chain_joint_origins(chain))
    for leg, p in zip(robot.legs, np.asarray(anchor_points, dtype=float)):
        joint = _parent_fixed_joint(robot, leg.anchor_link)
        T = np.eye(4)
        T[:3, :3] = robot.model.frames[leg.anchor_frame_id].placement.rotation
        T[:3, 3] = p
        origins[joint] = T
    if sidecar_path(dst_urdf).resolve() == sidecar_path(robot.urdf_path).resolve():
        raise file_error(dst_urdf, "is the input robot; choose another output path")
    write_back(robot.urdf_path, dst_urdf, origins)
    source = f"{robot.urdf_path.name}" + (f" ({note})" if note else "")
    from .gepetto import with_file_names
    write_text_atomic(sidecar_path(dst_urdf), dump_sidecar(with_file_names(robot.sidecar, dst_urdf), source))
    return dst_urdf


def _parent_fixed_joint(robot: Robot, link: str) -> str:
    """Name of the fixed URDF joint whose child is ``link`` (Pinocchio keeps it as a frame)."""
    frame = robot.model.frames[robot.model.getFrameId(link)]
    parent = robot.model.frames[frame.parentFrame]
    if parent.type != pin.FrameType.FIXED_JOINT:
        raise file_error(robot.urdf_path, f"link '{link}' does not hang on a fixed joint")
    return parent.name
