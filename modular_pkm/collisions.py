"""Self-collision of a robot's modules, from the URDF's collision geometry.

Pinocchio reads the ``<collision>`` elements into a ``GeometryModel`` (one
geometry object per element, fixed to the body of its link's joint) and coal
computes the distance of each pair. A pair is checked unless the two pieces are
allowed to touch by construction:

- the same body (the rigid set of links between moving joints: a housing and the
  tube screwed onto it; their overlap is how the primitives join and never
  changes with the pose);
- across one joint, pieces that already overlap at q = 0 (the housing and flange
  of an actuator, the fork and tongue of a pivot, a rail and its carriage, a tube
  leaving a bearing's centre): that is how the joint is built;
- a leg's last body and the platform (the spherical joint: the ball in its socket).

Everything else is checked: a body against its grandparent (a pivot against the
cube two joints up), against the far pieces of the body it moves on (the base
plate against a leg's second cube), leg against leg, the platform against the
base and against other legs. A pose *collides* when some checked pair is closer
than ``clearance`` (default 0: the solids overlap).

The geometry is built once per robot (a :class:`~modular_pkm.robot.Robot`, cached by
``id(robot)``) from the robot's URDF text. The Pinocchio-free kinematic model
(``robot.kin``) has no geometry; :func:`collision_checker` finds the robot a model
belongs to, so samplers handed either can check.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: Distances below this (m) count as overlap; coal's signed distance of two touching solids
#: is 0 up to rounding, and a flange seated on a cube face touches exactly.
TOUCH_TOL = 1e-9


@dataclass
class CollisionModel:
    """The robot's collision geometry, the pairs that are checked and Pinocchio's scratch."""

    geometry: pin.GeometryModel
    data: pin.GeometryData
    pairs: list[tuple[str, str]]   # (link, link) of each checked pair, in geometry order

    @property
    def n_pairs(self) -> int:
        return len(self.pairs)


_MODELS: dict = {}


def _link_name(geom_name: str) -> str:
    """Pinocchio names a link's k-th collision element ``link_k``."""
    head, _, tail = geom_name.rpartition("_")
    return head if tail.isdigit() else geom_name


def joint_pairs(robot) -> set[frozenset[int]]:
    """Pairs of Pinocchio joint ids coupled by a physical joint: each leg joint with the body it
    moves on (the platform's free flyer is not one: the platform must keep off the base)."""
    model = robot.model
    return {frozenset((j, model.parents[j])) for j in range(1, model.njoints) if j != robot.platform_joint_id}


def spherical_pairs(robot) -> set[frozenset[int]]:
    """Each leg's last joint with the platform joint: the spherical joint, not a URDF joint."""
    return {frozenset((leg.joint_ids[-1], robot.platform_joint_id)) for leg in robot.legs}


def coupled_joints(robot) -> set[frozenset[int]]:
    """Pairs of Pinocchio joint ids whose bodies are coupled by one joint."""
    return joint_pairs(robot) | spherical_pairs(robot)


def collision_model(robot) -> CollisionModel:
    """The robot's :class:`CollisionModel` (built once per robot object).

    Candidate pairs: geometry on different bodies, not across a spherical joint. Of the
    pairs across one physical joint, those overlapping at q = 0 are how the joint is built
    (the flange on its cube, a tube leaving a bearing's centre) and are dropped; the rest
    (apart at q = 0) must stay apart."""
    key = id(robot)
    if key in _MODELS:
        return _MODELS[key]
    model = robot.model
    geom = pin.buildGeomFromUrdfString(model, robot.urdf_text, pin.GeometryType.COLLISION)
    across_joint, spherical = joint_pairs(robot), spherical_pairs(robot)
    objs = geom.geometryObjects
    built = []
    for a in range(len(objs)):
        for b in range(a + 1, len(objs)):
            bodies = frozenset((objs[a].parentJoint, objs[b].parentJoint))
            if len(bodies) == 1 or bodies in spherical:
                continue
            geom.addCollisionPair(pin.CollisionPair(a, b))
            if bodies in across_joint:
                built.append(len(geom.collisionPairs) - 1)
    if built:
        data = pin.GeometryData(geom)
        pin.computeDistances(model, model.createData(), geom, data, pin.neutral(model))
        for k in sorted(built, reverse=True):
            if data.distanceResults[k].min_distance < TOUCH_TOL:
                geom.removeCollisionPair(geom.collisionPairs[k])
    pairs = [(_link_name(objs[p.first].name), _link_name(objs[p.second].name)) for p in geom.collisionPairs]
    cm = CollisionModel(geometry=geom, data=pin.GeometryData(geom), pairs=pairs)
    _MODELS[key] = cm
    weakref.finalize(robot, _MODELS.pop, key, None)
    return cm


_ROBOT_OF: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def collision_checker(robot_or_model):
    """``f(joints (m,N), poses (m,4,4)) -> (m,) bool`` (:func:`collision_free`) for a Robot, or
    for a kinematic model whose Robot has been seen here; None when no geometry is known
    (a bare :class:`~modular_pkm.model.KinematicModel`): then nothing can be checked."""
    if hasattr(robot_or_model, "model") and hasattr(robot_or_model, "urdf_text"):
        robot = robot_or_model
        if getattr(robot, "kin", None) is not None:
            _ROBOT_OF[robot.kin] = weakref.ref(robot)
    else:
        ref = _ROBOT_OF.get(robot_or_model)
        robot = ref() if ref is not None else None
        if robot is None:
            return None
    return lambda joints, poses: collision_free(robot, joints, poses)


def _configurations(robot, joints, poses=None) -> np.ndarray:
    """Pinocchio q's (m, nq) from leg joints (m, N) and platform poses (m,4,4), or q's as given."""
    from .robot import configuration

    J = np.atleast_2d(np.asarray(joints, dtype=float))
    if poses is None:
        if J.shape[1] != robot.model.nq:
            raise ValueError(f"give platform poses with leg joints, or q's of size {robot.model.nq}")
        return J
    P = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    P = np.broadcast_to(P, (len(J), 4, 4))
    return np.array([configuration(robot, j, p) for j, p in zip(J, P)])


def pair_distances(robot, joints, poses=None) -> np.ndarray:
    """Signed distance (m) of every checked pair at each pose: (m, n_pairs), negative = overlap.

    ``joints`` (m, N) leg joints with ``poses`` (m,4,4) platform poses T_B,A, or (m, nq)
    Pinocchio configurations with ``poses`` None.
    """
    cm = collision_model(robot)
    Q = _configurations(robot, joints, poses)
    out = np.empty((len(Q), cm.n_pairs))
    model, data = robot.model, robot.data
    for k, q in enumerate(Q):
        pin.computeDistances(model, data, cm.geometry, cm.data, q)
        out[k] = [r.min_distance for r in cm.data.distanceResults]
    return out


def collision_free(robot, joints, poses=None, clearance: float = 0.0) -> np.ndarray:
    """(m,) bool: no checked pair of bodies is closer than ``clearance`` m at each pose.

    The one test every sampler applies (workspace estimate, pose sampling, simulate).
    Inputs as :func:`pair_distances`. Uses coal's collision test (bounding boxes first,
    stops at the first hit), several times faster than the distances.
    """
    cm = collision_model(robot)
    Q = _configurations(robot, joints, poses)
    if cm.n_pairs == 0:
        return np.ones(len(Q), dtype=bool)
    for req in cm.data.collisionRequests:
        req.security_margin = clearance - TOUCH_TOL
    model, data = robot.model, robot.data
    return np.array([not pin.computeCollisions(model, data, cm.geometry, cm.data, q, True) for q in Q],
                    dtype=bool)


def colliding_pairs(robot, joints, poses=None, clearance: float = 0.0) -> list[tuple[str, str, float]]:
    """The pairs closer than ``clearance`` at one pose: (link, link, distance m), worst first.

    ``joints`` (N,) with ``poses`` (4,4), or one q (nq,).
    """
    cm = collision_model(robot)
    d = pair_distances(robot, joints, None if poses is None else np.asarray(poses)[None])[0]
    bad = np.flatnonzero(d < clearance - TOUCH_TOL)
    return sorted(((*cm.pairs[k], float(d[k])) for k in bad), key=lambda t: t[2])


def home_collisions(robot) -> list[tuple[str, str, float]]:
    """:func:`colliding_pairs` at the robot's home pose (``kinematics.home_pose``)."""
    from .kinematics import home_pose

    T, J = home_pose(robot)
    return colliding_pairs(robot, J, T)


def format_pairs(pairs, limit: int = 12) -> str:
    """Colliding pairs as one short text: 'a / b (-12.3 mm), ...'."""
    text = ", ".join(f"{a} / {b} ({d * 1000:.1f} mm)" for a, b, d in pairs[:limit])
    return text + (f", and {len(pairs) - limit} more" if len(pairs) > limit else "")
