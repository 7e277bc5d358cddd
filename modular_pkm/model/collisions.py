"""Self-collision of a robot's modules, from the URDF's collision geometry.

Pinocchio reads the ``<collision>`` elements into a ``GeometryModel`` (one
geometry object per element, fixed to the body of its link's joint) and coal
computes the distance of each pair. A pair is checked unless the two pieces are
allowed to touch by construction:

- the same body (the rigid set of links between moving joints: a housing and the
  tube screwed onto it; their overlap is how the primitives join and never
  changes with the pose);
- across a revolute joint, pieces that overlap at q = 0 *on the joint's axis*: the
  axis passes within :data:`JOINT_CLEARANCE` of a point common to both (the housing
  and flange of an actuator, the fork and tongue of a pivot, a tube leaving a
  bearing's centre, two tubes meeting end to end at a hinge): that is how the joint
  is built (:func:`joined_on_axis`). Pieces across a revolute joint that overlap at
  q = 0 away from its axis are not the joint's own (a tube passing through the
  neighbouring actuator) and are checked;
- across a prismatic joint, pieces that overlap at q = 0 (a rail, its carriage and
  the block the rail stands on): a prismatic joint has a direction but no axis line,
  so there is no "on the axis" to tell its own overlaps from others;
- a leg's last body and the platform (the spherical joint: the ball in its socket).

Everything else is checked: a body against its grandparent (a pivot against the
cube two joints up), against the far pieces of the body it moves on (the base
plate against a leg's second cube), leg against leg, the platform against the
base and against other legs. A pose *collides* when some checked pair is closer
than ``clearance`` (default 0: the solids overlap).

Pieces whose shape is not a primitive (a mesh) cannot be tested against the axis:
across any joint they follow the prismatic rule. A joint's own pieces stay unchecked
against each other at every pose (a pivot's tongue swinging into the base of its fork):
with solid primitives for a fork they always overlap, and keeping them clear is the
joint's range in the catalogue.

The geometry is built once per robot (a :class:`~modular_pkm.model.robot.Robot`, cached by
``id(robot)``) from the robot's URDF text. The Pinocchio-free kinematic model
(``robot.kin``) has no geometry; :func:`collision_checker` finds the robot a model
belongs to, so samplers handed either can check.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Union

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from modular_pkm.model.kinematic_model import HasModel, LegSet
from modular_pkm.model.robot import Robot, RobotTree, configurations

#: ``f(joints (m,N), poses (m,4,4)) -> (m,) bool``: True where no two bodies collide.
CollisionCheck = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: A range of a line's parameter t, or None (the line misses).
Interval = Optional[tuple[float, float]]

#: Distances below this (m) count as overlap; coal's signed distance of two touching solids
#: is 0 up to rounding, and a flange seated on a cube face touches exactly.
TOUCH_TOL = 1e-9

#: How far (m) from a revolute joint's axis an overlap across it still counts as the joint's own
#: (:func:`joined_on_axis`). A tube that starts on the axis has the axis on its end face, where
#: round-off decides, and a calibrated or simulated robot's joint frames are moved off their
#: pieces by its frame corrections: simulated Table I errors need up to 3 mm, and a calibration
#: is trusted with corrections up to 10 times the catalogue's 2 mm assembly tolerance. So 20 mm,
#: and a derived robot keeps its nominal robot's pairs; the modules are 50 to 110 mm across.
JOINT_CLEARANCE = 0.02


@dataclass
class CollisionModel:
    """The robot's collision geometry, the pairs that are checked and Pinocchio's scratch.

    >>> collision_model(paper_robot).n_pairs                  # built by :func:`collision_model`
    496
    """

    geometry: pin.GeometryModel
    data: pin.GeometryData
    pairs: list[tuple[str, str]]   # (link, link) of each checked pair, in geometry order
    _broad: dict[float, Any] = field(default_factory=dict, repr=False)

    @property
    def n_pairs(self) -> int:
        """How many pairs are checked."""
        return len(self.pairs)

    def broad_phase(self, pin_model: pin.Model, clearance: float) -> Any:
        """Pinocchio's broad-phase manager (coal's dynamic AABB tree) over this geometry, its
        collision requests' margin ``clearance - TOUCH_TOL`` (each object's box grown by it), kept
        per clearance: per pose only the pieces whose boxes meet reach the narrow phase, and of
        those only the checked pairs (:attr:`pairs`; the manager keeps the geometry's pair list)."""
        if clearance not in self._broad:
            data = pin.GeometryData(self.geometry)
            for req in data.collisionRequests:
                req.security_margin = clearance - TOUCH_TOL
            self._broad[clearance] = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(pin_model, self.geometry,
                                                                                            data)
        return self._broad[clearance]


_MODELS: dict[int, CollisionModel] = {}


def _link_name(geom_name: str) -> str:
    """Pinocchio names a link's k-th collision element ``link_k``."""
    head, _, tail = geom_name.rpartition("_")
    return head if tail.isdigit() else geom_name


def joint_pairs(robot: RobotTree) -> set[frozenset[int]]:
    """Pairs of Pinocchio joint ids coupled by a physical joint: each leg joint with the body it
    moves on (the platform's free flyer is not one: the platform must keep off the base).

    >>> sorted(tuple(sorted(p)) for p in joint_pairs(paper_robot))[:4]       # leg 1: joints 1-3 on 0
    [(0, 1), (0, 4), (0, 7), (1, 2)]
    """
    pin_model = robot.model
    return {frozenset((j, int(pin_model.parents[j]))) for j in range(1, pin_model.njoints)
            if j != robot.platform_joint_id}


def spherical_pairs(robot: RobotTree) -> set[frozenset[int]]:
    """Each leg's last joint with the platform joint: the spherical joint, not a URDF joint.

    >>> sorted(tuple(sorted(p)) for p in spherical_pairs(paper_robot))     # the platform is joint 10
    [(3, 10), (6, 10), (9, 10)]
    """
    return {frozenset((leg.joint_ids[-1], robot.platform_joint_id)) for leg in robot.legs}


def coupled_joints(robot: RobotTree) -> set[frozenset[int]]:
    """Pairs of Pinocchio joint ids whose bodies are coupled by one joint.

    >>> len(coupled_joints(paper_robot))           # 9 leg joints and 3 spherical joints
    12
    """
    return joint_pairs(robot) | spherical_pairs(robot)


# ---------------------------------------------------------------- a joint's own overlaps

def _slab(o: float, v: float, h: float) -> Optional[tuple[float, float]]:
    """The t with ``|o + t v| <= h`` (one pair of faces of a box, or a cylinder's ends)."""
    if abs(v) < 1e-12:
        return (-math.inf, math.inf) if abs(o) <= h else None
    t0, t1 = sorted(((-h - o) / v, (h - o) / v))
    return t0, t1


def _ball(o: np.ndarray, v: np.ndarray, r: float) -> Optional[tuple[float, float]]:
    """The t with ``|o + t v| <= r``: roots of ``|v|^2 t^2 + 2 (o.v) t + |o|^2 - r^2``."""
    a, b, c = float(v @ v), float(o @ v), float(o @ o) - r * r
    if a < 1e-24:
        return (-math.inf, math.inf) if c <= 0 else None
    disc = b * b - a * c
    if disc < 0:
        return None
    s = math.sqrt(disc)
    return (-b - s) / a, (-b + s) / a


def _common(*intervals: Interval) -> Interval:
    known = [i for i in intervals if i is not None]
    if len(known) < len(intervals):
        return None
    lo, hi = max(i[0] for i in known), min(i[1] for i in known)
    return (lo, hi) if lo <= hi else None


def line_interval(shape: Any, placement: pin.SE3, point: npt.ArrayLike, direction: npt.ArrayLike,
                  grow: float = 0.0) -> Interval:
    """The ``t`` for which ``point + t direction`` lies in the primitive ``shape`` (a coal Box,
    Cylinder, Sphere or Capsule, its axis local z) placed at ``placement``, grown by ``grow``
    m; None if the line misses it. TypeError for any other shape (a mesh).

    In the shape's frame the line is ``o + t v`` (``o = R^T (point - c)``, ``v = R^T d``):
    a box is three slabs ``|o_k + t v_k| <= h_k``; a cylinder the disc
    ``|o_xy + t v_xy| <= r`` and the slab of its ends; a sphere ``|o + t v| <= r``; a
    capsule the hull of its cylinder and end spheres. The unit cube at the origin and the
    x axis, and a sphere of radius 1 at (0, 3, 0) and the y axis:

    >>> [float(t) for t in line_interval(coal.Box(1, 1, 1), pin.SE3.Identity(), [0, 0, 0], [1, 0, 0])]
    [-0.5, 0.5]
    >>> line_interval(coal.Sphere(1.0), pin.SE3(np.eye(3), np.array([0.0, 3.0, 0.0])), [0, 0, 0], [0, 1, 0])
    (2.0, 4.0)
    """
    o = placement.rotation.T @ (np.asarray(point, dtype=float) - placement.translation)
    v = placement.rotation.T @ np.asarray(direction, dtype=float)
    if isinstance(shape, coal.Box):
        return _common(*(_slab(o[k], v[k], shape.halfSide[k] + grow) for k in range(3)))
    if isinstance(shape, coal.Sphere):
        return _ball(o, v, shape.radius + grow)
    flat = np.array([1.0, 1.0, 0.0])
    if isinstance(shape, coal.Cylinder):
        return _common(_ball(o * flat, v * flat, shape.radius + grow), _slab(o[2], v[2], shape.halfLength + grow))
    if isinstance(shape, coal.Capsule):
        h, r = shape.halfLength, shape.radius + grow
        parts = [i for i in (_common(_ball(o * flat, v * flat, r), _slab(o[2], v[2], h)),
                             _ball(o - [0, 0, h], v, r), _ball(o + [0, 0, h], v, r)) if i is not None]
        return (min(i[0] for i in parts if i is not None), max(i[1] for i in parts if i is not None)) if parts else None
    raise TypeError(f"no line test for a {type(shape).__name__}")


def revolute_axis(pin_model: pin.Model, data: pin.Data, joint_id: int) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """(point, unit direction) of a 1-DOF revolute joint's axis in the world at the placement in
    ``data`` (after forward kinematics), from its motion subspace ``S`` in the joint frame
    (``(0, w)`` for a revolute joint); None for any other joint (prismatic, free flyer, ...).

    Leg 1's first joint of the paper robot: on its mount, the axis in the base plane at 60 deg:

    >>> data = paper_robot.model.createData()
    >>> pin.computeJointJacobians(paper_robot.model, data, pin.neutral(paper_robot.model))
    array(...)
    >>> point, direction = revolute_axis(paper_robot.model, data, paper_robot.legs[0].joint_ids[0])
    >>> point.round(4), direction.round(4)
    (array([-0.205 , -0.3551,  0.09  ]), array([0.5  , 0.866, 0.   ]))
    >>> revolute_axis(paper_robot.model, data, paper_robot.platform_joint_id) is None      # a free flyer
    True
    """
    if pin_model.joints[joint_id].nv != 1:
        return None
    S = pin.getJointJacobian(pin_model, data, joint_id, pin.ReferenceFrame.LOCAL)[:, pin_model.joints[joint_id].idx_v]
    if np.linalg.norm(S[:3]) > 1e-9 or np.linalg.norm(S[3:]) < 1e-9:
        return None
    M = data.oMi[joint_id]
    return np.array(M.translation), np.asarray(M.rotation @ (S[3:] / np.linalg.norm(S[3:])))


def joined_on_axis(geom: pin.GeometryModel, gdata: pin.GeometryData, a: int, b: int,
                   axis: tuple[np.ndarray, np.ndarray], clearance: float = JOINT_CLEARANCE) -> bool:
    """Whether the line ``axis`` = (point, direction) passes through a point common to the pieces
    ``a`` and ``b``, each grown by ``clearance`` (their :func:`line_interval` overlap): the two
    are joined on the joint's axis. True for a piece without a line test (then any overlap at
    q = 0 counts as the joint's own, as across a prismatic joint).

    Two unit cubes side by side along x, and the z axis through their common face or 2 m off it:

    >>> geom = pin.GeometryModel()
    >>> for k, x in enumerate((-0.5, 0.5)):
    ...     _ = geom.addGeometryObject(pin.GeometryObject(f"cube{k}", 0, 0, pin.SE3(np.eye(3), np.array([x, 0.0, 0.0])),
    ...                                                   coal.Box(1.0, 1.0, 1.0)))
    >>> gdata = pin.GeometryData(geom)
    >>> pin.updateGeometryPlacements(pin.Model(), pin.Data(pin.Model()), geom, gdata, np.zeros(0))
    >>> z = np.array([0.0, 0.0, 1.0])
    >>> joined_on_axis(geom, gdata, 0, 1, (np.zeros(3), z)), joined_on_axis(geom, gdata, 0, 1, (np.array([0.0, 2.0, 0.0]), z))
    (True, False)
    """
    objs = geom.geometryObjects
    point, direction = axis
    try:
        ia, ib = (line_interval(objs[k].geometry, gdata.oMg[k], point, direction, grow=clearance) for k in (a, b))
    except TypeError:
        return True
    return _common(ia, ib) is not None


def collision_model(robot: RobotTree) -> CollisionModel:
    """The robot's :class:`CollisionModel` (built once per robot object).

    Candidate pairs: geometry on different bodies, not across a spherical joint. Of the
    pairs across one physical joint that overlap at q = 0, those that are how the joint is
    built are dropped: across a revolute joint, the ones joined on its axis
    (:func:`joined_on_axis`: the flange on its cube, a tube leaving a bearing's centre);
    across a prismatic joint, all of them. The rest must stay apart (a pair across a
    revolute joint overlapping off its axis already collides at q = 0).

    >>> cm = collision_model(paper_robot)
    >>> cm.n_pairs, cm.pairs[0]
    (496, ('base', 'leg1_q1_link'))
    """
    key = id(robot)
    if key in _MODELS:
        return _MODELS[key]
    pin_model = robot.model
    geom = pin.buildGeomFromUrdfString(pin_model, robot.urdf_text, pin.GeometryType.COLLISION)
    across_joint, spherical = joint_pairs(robot), spherical_pairs(robot)
    objs = geom.geometryObjects
    built: list[int] = []
    for a in range(len(objs)):
        for b in range(a + 1, len(objs)):
            bodies = frozenset((objs[a].parentJoint, objs[b].parentJoint))
            if len(bodies) == 1 or bodies in spherical:
                continue
            geom.addCollisionPair(pin.CollisionPair(a, b))
            if bodies in across_joint:
                built.append(len(geom.collisionPairs) - 1)
    if built:
        data, mdata, q0 = pin.GeometryData(geom), pin_model.createData(), pin.neutral(pin_model)
        pin.computeJointJacobians(pin_model, mdata, q0)
        pin.computeDistances(pin_model, mdata, geom, data, q0)
        for k in sorted(built, reverse=True):
            if data.distanceResults[k].min_distance >= TOUCH_TOL:
                continue
            pair = geom.collisionPairs[k]
            child = max(objs[pair.first].parentJoint, objs[pair.second].parentJoint)   # parents come first
            axis = revolute_axis(pin_model, mdata, child)
            if axis is None or joined_on_axis(geom, data, pair.first, pair.second, axis):
                geom.removeCollisionPair(pair)
    pairs = [(_link_name(objs[p.first].name), _link_name(objs[p.second].name)) for p in geom.collisionPairs]
    cm = CollisionModel(geometry=geom, data=pin.GeometryData(geom), pairs=pairs)
    _MODELS[key] = cm
    weakref.finalize(robot, _MODELS.pop, key, None)
    return cm


_ROBOT_OF: "weakref.WeakKeyDictionary[LegSet, weakref.ref[RobotTree]]" = weakref.WeakKeyDictionary()


def collision_checker(robot_or_model: Union[RobotTree, LegSet, HasModel]) -> Optional[CollisionCheck]:
    """``f(joints (m,N), poses (m,4,4)) -> (m,) bool`` (:func:`collision_free`) for a Robot, or
    for a kinematic model whose Robot has been seen here; None when no geometry is known
    (a bare :class:`~modular_pkm.model.kinematic_model.KinematicModel`): then nothing can be checked.

    >>> free = collision_checker(paper_robot)
    >>> mode = paper_robot.kin.mode
    >>> free(mode.home_joints[None], mode.home_T_BA[None]), collision_checker(paper_robot.kin) is not None
    (array([ True]), True)
    """
    robot: Optional[RobotTree]
    if isinstance(robot_or_model, RobotTree):
        robot = robot_or_model
        if isinstance(robot, Robot):
            _ROBOT_OF[robot.kin] = weakref.ref(robot)
    else:
        ref = _ROBOT_OF.get(robot_or_model if isinstance(robot_or_model, LegSet) else robot_or_model.kin)
        robot = ref() if ref is not None else None
    if robot is None:
        return None
    tree = robot
    return lambda joints, poses: collision_free(tree, joints, poses)


def _configurations(robot: RobotTree, joints: npt.ArrayLike, poses: Optional[npt.ArrayLike] = None) -> np.ndarray:
    """Pinocchio q's (m, nq) from leg joints (m, N) and platform poses (m,4,4), or q's as given."""
    J = np.atleast_2d(np.asarray(joints, dtype=float))
    if poses is None:
        if J.shape[1] != robot.model.nq:
            raise ValueError(f"give platform poses with leg joints, or q's of size {robot.model.nq}")
        return J
    return configurations(robot, J, poses)


def pair_distances(robot: RobotTree, joints: npt.ArrayLike, poses: Optional[npt.ArrayLike] = None) -> np.ndarray:
    """Signed distance (m) of every checked pair at each pose: (m, n_pairs), negative = overlap.

    ``joints`` (m, N) leg joints with ``poses`` (m,4,4) platform poses T_B,A, or (m, nq)
    Pinocchio configurations with ``poses`` None.

    At the paper robot's home the closest pair is 5 mm apart:

    >>> mode = paper_robot.kin.mode
    >>> d = pair_distances(paper_robot, mode.home_joints[None], mode.home_T_BA[None])
    >>> d.shape, round(float(d.min()), 4)
    ((1, 496), 0.005)
    """
    cm = collision_model(robot)
    Q = _configurations(robot, joints, poses)
    out = np.empty((len(Q), cm.n_pairs))
    pin_model, data = robot.model, robot.data
    for k, q in enumerate(Q):
        pin.computeDistances(pin_model, data, cm.geometry, cm.data, q)
        out[k] = [r.min_distance for r in cm.data.distanceResults]
    return out


def collision_free(robot: RobotTree, joints: npt.ArrayLike, poses: Optional[npt.ArrayLike] = None,
                   clearance: float = 0.0) -> np.ndarray:
    """(m,) bool: no checked pair of bodies is closer than ``clearance`` m at each pose.

    The one test every sampler applies (workspace estimate, pose sampling, simulate, plan-poses).
    Inputs as :func:`pair_distances`. A broad phase first (:meth:`CollisionModel.broad_phase`:
    coal's dynamic AABB tree; only the checked pairs whose boxes meet reach coal's collision
    test, which stops at the first hit): the same answer as every pair in turn
    (:func:`collision_free_by_pairs`), 4x faster on the collision-free poses a sampler keeps.

    Home is free, and 4 mm clear but not 6 mm (its closest pair: 5 mm):

    >>> mode = paper_robot.kin.mode
    >>> [bool(collision_free(paper_robot, mode.home_joints, mode.home_T_BA, clearance=c)[0]) for c in (0.0, 0.004, 0.006)]
    [True, True, False]
    """
    cm = collision_model(robot)
    Q = _configurations(robot, joints, poses)
    if cm.n_pairs == 0:
        return np.ones(len(Q), dtype=bool)
    pin_model, data = robot.model, robot.data
    manager = cm.broad_phase(pin_model, float(clearance))
    return np.array([not pin.computeCollisions(pin_model, data, manager, q, True) for q in Q], dtype=bool)


def collision_free_by_pairs(robot: RobotTree, joints: npt.ArrayLike, poses: Optional[npt.ArrayLike] = None,
                            clearance: float = 0.0) -> np.ndarray:
    """:func:`collision_free` pair by pair (coal's test of every checked pair in turn, stopping at
    the first hit), without the broad phase: the reference the broad phase is tested against.

    >>> mode = paper_robot.kin.mode
    >>> J = np.array([mode.home_joints, mode.home_joints]); J[1, 0] = -2.5     # leg 1's tube in the base
    >>> collision_free_by_pairs(paper_robot, J, mode.home_T_BA).tolist(), collision_free(paper_robot, J, mode.home_T_BA).tolist()
    ([True, False], [True, False])
    """
    cm = collision_model(robot)
    Q = _configurations(robot, joints, poses)
    for req in cm.data.collisionRequests:
        req.security_margin = clearance - TOUCH_TOL
    pin_model, data = robot.model, robot.data
    return np.array([not pin.computeCollisions(pin_model, data, cm.geometry, cm.data, q, True) for q in Q],
                    dtype=bool)


def colliding_pairs(robot: RobotTree, joints: npt.ArrayLike, poses: Optional[npt.ArrayLike] = None,
                    clearance: float = 0.0) -> list[tuple[str, str, float]]:
    """The pairs closer than ``clearance`` at one pose: (link, link, distance m), worst first.

    ``joints`` (N,) with ``poses`` (4,4), or one q (nq,). Leg 1's first joint turned to
    -2.5 rad swings its first tube into the base plate:

    >>> mode = paper_robot.kin.mode
    >>> J = mode.home_joints.copy(); J[0] = -2.5
    >>> [(a, b, round(d, 3)) for a, b, d in colliding_pairs(paper_robot, J, mode.home_T_BA)]
    [('base', 'leg1_tube1', -0.049)]
    """
    cm = collision_model(robot)
    d = pair_distances(robot, joints, None if poses is None else np.asarray(poses)[None])[0]
    bad = np.flatnonzero(d < clearance - TOUCH_TOL)
    # worst first; equal distances (mirror-image pairs) by name, so the order never depends on
    # which of two equal floats the distance computation happened to make a hair smaller
    return sorted(((*cm.pairs[k], float(d[k])) for k in bad), key=lambda t: (round(t[2], 12), t[0], t[1]))


def home_collisions(robot: Robot) -> list[tuple[str, str, float]]:
    """:func:`colliding_pairs` at the home pose of the robot's working mode.

    >>> home_collisions(paper_robot)
    []
    """
    mode = robot.kin.mode
    return colliding_pairs(robot, mode.home_joints, mode.home_T_BA)


def format_pairs(pairs: list[tuple[str, str, float]], limit: int = 12) -> str:
    """Colliding pairs as one short text: 'a / b (-12.3 mm), ...'.

    >>> format_pairs([("base", "leg1_tube1", -0.0123), ("base", "leg1_q2_housing", -0.001)], limit=1)
    'base / leg1_tube1 (-12.3 mm), and 1 more'
    """
    text = ", ".join(f"{a} / {b} ({d * 1000:.1f} mm)" for a, b, d in pairs[:limit])
    return text + (f", and {len(pairs) - limit} more" if len(pairs) > limit else "")
