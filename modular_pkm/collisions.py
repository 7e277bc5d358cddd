"""Self-collision of a robot's modules, from the URDF's collision geometry.

Pinocchio reads the ``<collision>`` elements into a ``GeometryModel`` (one
geometry object per element, fixed to the body of its link's joint) and coal
computes the distance of each pair. A pair is checked unless its two bodies
(the rigid sets of links between moving joints) are allowed to touch by
construction:

- the same body (a housing and the tube screwed onto it: their overlap is how
  the primitives join and never changes with the pose);
- directly coupled bodies: a moving joint's parent and child body (the housing
  and flange of an actuator, the fork and tongue of a pivot, a rail and its
  carriage), and each leg's last body with the platform (the spherical joint:
  the ball sits in its socket).

So a body against its grandparent (a pivot against the cube two joints up, the
base plate against a leg's second actuator), leg against leg and a leg against
the platform (except a leg's last body) are checked. Not checked, by that rule:
a body against the far pieces of the body it moves on (the base plate against
the first actuator's tube). A pose *collides* when some checked pair is closer
than ``clearance`` (default 0: the solids overlap).

The geometry is built once per robot (cached by ``id(robot)`` as
``kinematics.home_pose`` does) from the robot's URDF file.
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


def coupled_joints(robot) -> set[frozenset[int]]:
    """Pairs of Pinocchio joint ids whose bodies may touch: each moving joint with its parent
    (the body it moves on), and each leg's last joint with the platform joint (the spherical
    joint, which is not a URDF joint)."""
    model = robot.model
    out = {frozenset((j, model.parents[j])) for j in range(1, model.njoints)}
    out |= {frozenset((leg.joint_ids[-1], robot.platform_joint_id)) for leg in robot.legs}
    return out


def checked(geom_a, geom_b, coupled) -> bool:
    """Whether a pair of geometry objects is checked: on different, not directly coupled bodies."""
    ja, jb = geom_a.parentJoint, geom_b.parentJoint
    return ja != jb and frozenset((ja, jb)) not in coupled


def collision_model(robot) -> CollisionModel:
    """The robot's :class:`CollisionModel` (built once per robot object)."""
    key = id(robot)
    if key in _MODELS:
        return _MODELS[key]
    from .urdf_io import read_urdf_text

    geom = pin.buildGeomFromUrdfString(robot.model, read_urdf_text(robot.urdf_path), pin.GeometryType.COLLISION)
    coupled = coupled_joints(robot)
    pairs = []
    objs = geom.geometryObjects
    for a in range(len(objs)):
        for b in range(a + 1, len(objs)):
            if checked(objs[a], objs[b], coupled):
                geom.addCollisionPair(pin.CollisionPair(a, b))
                pairs.append((_link_name(objs[a].name), _link_name(objs[b].name)))
    data = pin.GeometryData(geom)
    cm = CollisionModel(geometry=geom, data=data, pairs=pairs)
    _MODELS[key] = cm
    weakref.finalize(robot, _MODELS.pop, key, None)
    return cm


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
