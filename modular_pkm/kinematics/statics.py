"""Closed-loop statics, platform speed and payload capacity: can the robot hold and move a load?

Statics (Pinocchio's constrained machinery). At rest, the equations of motion of the tree
with its loop closures reduce to

    g(q) - J_P(q)^T w = S^T tau + J_c(q)^T lambda                                  (S1)

with g the generalized gravity of every body (``pinocchio.computeGeneralizedGravity``, the
URDF's inertials, a payload added to the platform's inertia), w an external wrench on the
platform (force and moment at its origin, base frame; J_P the platform joint's
LOCAL_WORLD_ALIGNED Jacobian), S the selection of the active joints (passive joints carry
no effort; the spherical joints are the closures and carry none), J_c the stacked
point-closure Jacobians (``pinocchio.getConstraintsJacobian`` of the robot's
``PointAnchorConstraintModel`` closures) and lambda the closure forces. For a robot with as many
active joints as platform DOF, [S^T J_c^T] is square and (S1) has one solution
(tau, lambda): tau are the active efforts that hold the pose (N m or N, the sign of the
joint's motion: what a position actuator applies).

Speed. The actuation Jacobian K (:func:`~modular_pkm.kinematics.actuation.actuation_jacobian`)
maps active rates to the platform twist; A = K^-1 maps a twist to rates. A translation
of speed s in direction d (unit, no rotation) needs rates s A_v d, so it respects the speed
limits v_i when s <= 1 / max_i |a_i . d| with a_i = A_v[i] / v_i. The speed reachable in
*every* direction is

    s_min = 1 / max_i |a_i|,      worst direction d* = a_i* / |a_i*|                  (S2)

(the same with A's angular columns for the rotation speed, rad/s).

Capacity. tau is affine in the payload mass m at a fixed centre of mass:
tau(m) = tau_0 + m tau_1. The largest m for which |tau_j(m)| <= limit_j for every active
joint at every pose, with every payload between 0 and m, is the capacity; a robot whose
own weight already exceeds a limit (|tau_0| > limit) has capacity 0.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from modular_pkm.kinematics.actuation import actuation_jacobian
from modular_pkm.model.robot import Robot, configuration

__all__ = ["Payload", "Capacity", "PlatformSpeed", "Loads", "loads", "holding_efforts", "closure_forces_and_efforts",
           "active_velocity_indices", "effort_limits", "speed_limits", "effort_fractions",
           "payload_capacity", "platform_speed", "model_with_payload", "potential_energy"]


@dataclass(frozen=True)
class Payload:
    """A load on the platform: ``mass`` (kg) with its centre of mass ``com`` (m, platform frame),
    and an optional external ``wrench`` (6,: force N, moment N m about the platform origin,
    base frame) besides its weight.

    >>> Payload(5.0, (0, 0, 0.05))
    Payload(mass=5.0, com=(0.0, 0.0, 0.05), wrench=None)
    """

    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wrench: Optional[tuple[float, ...]] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "com", tuple(float(c) for c in self.com))
        if self.wrench is not None:
            object.__setattr__(self, "wrench", tuple(float(c) for c in self.wrench))
        if not (np.isfinite(self.mass) and self.mass >= 0) or len(self.com) != 3 or not np.all(np.isfinite(self.com)):
            raise ValueError(f"a payload is a mass >= 0 kg at a finite centre of mass, got {self}")
        if self.wrench is not None and (len(self.wrench) != 6 or not np.all(np.isfinite(self.wrench))):
            raise ValueError(f"a wrench is 6 finite numbers (force, moment), got {self.wrench}")


def model_with_payload(robot: Robot, payload: Payload) -> pin.Model:
    """A copy of ``robot.model`` whose platform body also carries ``payload.mass`` as a point
    mass at ``payload.com`` (platform frame): Pinocchio then weighs it with every other body.
    The robot's own model is unchanged.

    >>> m = model_with_payload(paper_robot, Payload(5.0, (0, 0, 0.05)))
    >>> round(m.inertias[paper_robot.platform_joint_id].mass - paper_robot.model.inertias[paper_robot.platform_joint_id].mass, 9)
    5.0
    """
    model = pin.Model(robot.model)
    if payload.mass > 0:
        frame = model.frames[model.getFrameId(robot.platform_link)]
        c = frame.placement.act(np.asarray(payload.com))       # platform frame -> its joint's frame
        model.inertias[robot.platform_joint_id] = (model.inertias[robot.platform_joint_id]
                                                   + pin.Inertia(payload.mass, c, np.zeros((3, 3))))
    return model


def active_velocity_indices(robot: Robot) -> np.ndarray:
    """Where the active joints (``robot.active_names`` order) sit in Pinocchio's velocity vector.

    >>> active_velocity_indices(paper_robot)
    array([0, 1, 3, 4, 6, 7])
    """
    return np.array([robot.model.joints[robot.model.getJointId(n)].idx_v for n in robot.active_names], dtype=int)


def effort_limits(robot: Robot) -> np.ndarray:
    """The active joints' effort limits (URDF ``<limit effort>``, N m or N), ``active_names`` order.

    >>> effort_limits(paper_robot)
    array([370., 176., 370., 176., 370., 176.])
    """
    out: np.ndarray = np.asarray(robot.model.effortLimit, dtype=float)[active_velocity_indices(robot)]
    return out


def speed_limits(robot: Robot) -> np.ndarray:
    """The active joints' speed limits (URDF ``<limit velocity>``, rad/s or m/s), ``active_names`` order.

    >>> speed_limits(paper_robot)
    array([2., 2., 2., 2., 2., 2.])
    """
    out: np.ndarray = np.asarray(robot.model.velocityLimit, dtype=float)[active_velocity_indices(robot)]
    return out


def _constraint_models(robot: Robot) -> tuple[Any, Any]:
    """The robot's closures as Pinocchio's generic ``ConstraintModel`` objects with their datas
    (what ``getConstraintsJacobian`` takes)."""
    models = pin.StdVec_ConstraintModel()
    for c in robot.constraint_models:
        models.append(pin.ConstraintModel(c))
    datas = pin.StdVec_ConstraintData()
    for c in models:
        datas.append(c.createData())
    return models, datas


def closure_forces_and_efforts(robot: Robot, joints: npt.ArrayLike, pose: npt.ArrayLike,
                               payload: Payload = Payload(), model: Optional[pin.Model] = None
                               ) -> tuple[np.ndarray, np.ndarray]:
    """(tau (n_active,), lambda (3k,)) solving (S1) at one closed configuration: the active
    efforts and the closure forces (on the leg ends, base frame) that hold ``pose`` (4x4
    T_B,A) at ``joints`` (``joint_names`` order). ``model``: the payload's model, if made already
    (:func:`model_with_payload`). Rows of NaN at a singular configuration.

    The paper robot at home, unloaded (96.6 kg in all): each leg's first joint holds 46.6 N m,
    its second 0.9 N m; the three closures carry the same force (the home is symmetric):

    >>> T, J = paper_robot.kin.mode.home_T_BA, paper_robot.kin.mode.home_joints
    >>> tau, lam = closure_forces_and_efforts(paper_robot, J, T)
    >>> tau.round(2)
    array([-46.63,   0.9 , -46.63,   0.9 , -46.63,   0.9 ])
    >>> bool(np.allclose(np.linalg.norm(lam.reshape(3, 3), axis=1), np.linalg.norm(lam[:3])))
    True
    """
    if model is None:
        model = model_with_payload(robot, payload)
    data = model.createData()
    q = configuration(robot, joints, np.asarray(pose, dtype=float))
    pin.computeJointJacobians(model, data, q)
    models, datas = _constraint_models(robot)
    for c, cd in zip(models, datas):
        c.calc(model, data, cd)
    Jc = pin.getConstraintsJacobian(model, data, models, datas)
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    if payload.wrench is not None:
        JP = pin.getJointJacobian(model, data, robot.platform_joint_id, pin.LOCAL_WORLD_ALIGNED)
        g -= JP.T @ np.asarray(payload.wrench)
    act = active_velocity_indices(robot)
    S_T = np.zeros((model.nv, act.size))
    S_T[act, np.arange(act.size)] = 1.0
    A = np.hstack([S_T, Jc.T])
    n = act.size
    if A.shape[0] != A.shape[1]:
        sol, *_ = np.linalg.lstsq(A, g, rcond=None)
        if np.abs(A @ sol - g).max() > 1e-9 * max(1.0, np.abs(g).max()):
            return np.full(n, np.nan), np.full(Jc.shape[0], np.nan)
        return sol[:n], sol[n:]
    s = np.linalg.svd(A, compute_uv=False)
    if not s[-1] > 1e-10 * s[0]:
        return np.full(n, np.nan), np.full(Jc.shape[0], np.nan)
    sol = np.linalg.solve(A, g)
    return sol[:n], sol[n:]


def holding_efforts(robot: Robot, joints: npt.ArrayLike, poses: npt.ArrayLike,
                    payload: Payload = Payload()) -> np.ndarray:
    """Active efforts (m, n_active) that hold each pose under gravity with ``payload``: tau of
    (S1), ``active_names`` order, N m for revolute and N for prismatic joints.

    ``joints`` (m, N) and ``poses`` (m, 4, 4) are closed configurations (``joint_names`` order).
    Checked in the tests against a finite difference of the potential energy through the loop
    closures (virtual work: tau_j = dV/dq_j with the passive joints and the platform following)
    and against MuJoCo's actuator forces at equilibrium of the exported model.

    5 kg at the paper robot's platform centre adds the same share to every leg (symmetric home):

    >>> T, J = paper_robot.kin.mode.home_T_BA, paper_robot.kin.mode.home_joints
    >>> extra = holding_efforts(paper_robot, J, T, Payload(5.0)) - holding_efforts(paper_robot, J, T)
    >>> bool(np.allclose(extra[0, ::2], extra[0, 0])), bool(np.allclose(extra[0, 1::2], extra[0, 1]))
    (True, True)
    """
    Q = np.atleast_2d(np.asarray(joints, dtype=float))
    T = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    model = model_with_payload(robot, payload)
    return np.array([closure_forces_and_efforts(robot, q, t, payload, model)[0] for q, t in zip(Q, T)])


def effort_fractions(robot: Robot, efforts: npt.ArrayLike) -> np.ndarray:
    """|tau| / limit for each active joint (same shape as ``efforts``); inf where a limit is 0.

    >>> effort_fractions(paper_robot, [[37.0, -17.6, 0, 0, 0, 0]])
    array([[0.1, 0.1, 0. , 0. , 0. , 0. ]])
    """
    lim = effort_limits(robot)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(lim > 0, np.abs(np.asarray(efforts, dtype=float)) / np.where(lim > 0, lim, 1.0), np.inf)


@dataclass(frozen=True)
class Capacity:
    """The payload capacity over a set of poses: ``mass`` (kg, 0 when the robot cannot hold
    itself), the ``pose`` (index) and ``joint`` (active joint name) that limit it, the largest
    effort fraction under the robot's own weight (``self_fraction``, > 1: it cannot hold
    itself) and at the capacity (1.0 at the limiting joint) for ``com`` (platform frame, m)."""

    mass: float
    pose: int
    joint: str
    self_fraction: float
    com: tuple[float, float, float]

    @property
    def holds_itself(self) -> bool:
        return bool(self.self_fraction <= 1.0)


def payload_capacity(robot: Robot, joints: npt.ArrayLike, poses: npt.ArrayLike,
                     com: npt.ArrayLike = (0.0, 0.0, 0.0)) -> Capacity:
    """The largest payload (kg) at ``com`` (platform frame) every pose holds with every active
    effort within its limit: tau(m) = tau_0 + m tau_1 (tau_1 from a 1 kg payload), and per
    joint the m where |tau| reaches the limit; the smallest over joints and poses.

    >>> T, J = paper_robot.kin.mode.home_T_BA, paper_robot.kin.mode.home_joints
    >>> cap = payload_capacity(paper_robot, J, T)
    >>> cap.holds_itself, cap.joint, round(cap.mass, 1), round(cap.self_fraction, 3)
    (True, 'leg1_q1', 303.9, 0.126)
    """
    Q = np.atleast_2d(np.asarray(joints, dtype=float))
    T = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    x, y, z = (float(v) for v in np.asarray(com, dtype=float).reshape(3))
    c = (x, y, z)
    tau0 = holding_efforts(robot, Q, T)
    tau1 = holding_efforts(robot, Q, T, Payload(1.0, c)) - tau0
    lim = np.broadcast_to(effort_limits(robot), tau0.shape)
    bad = ~np.all(np.isfinite(tau0) & np.isfinite(tau1), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(tau1 > 0, (lim - tau0) / tau1, np.where(tau1 < 0, (-lim - tau0) / tau1, np.inf))
    self_frac = effort_fractions(robot, tau0)
    room = np.where(self_frac > 1.0, 0.0, np.maximum(room, 0.0))
    room[bad] = 0.0                                   # a singular pose holds nothing
    self_frac[bad] = np.inf
    k = int(np.argmin(room))
    pose, j = divmod(k, room.shape[1])
    return Capacity(mass=float(room.flat[k]), pose=int(pose), joint=robot.active_names[j],
                    self_fraction=float(self_frac.max()), com=c)


@dataclass(frozen=True)
class PlatformSpeed:
    """Per pose (m,): the platform speed reachable in every direction within the actuators'
    speed limits (:math:`s_{min}` of (S2)), translation (``linear``, m/s) and rotation
    (``angular``, rad/s), with each one's worst direction (m, 3) and limiting joint index."""

    linear: np.ndarray
    linear_direction: np.ndarray
    linear_joint: np.ndarray
    angular: np.ndarray
    angular_direction: np.ndarray
    angular_joint: np.ndarray


def platform_speed(robot: Robot, joints: npt.ArrayLike, poses: npt.ArrayLike) -> PlatformSpeed:
    """The largest uniform platform speed at each pose (S2): translation at no rotation and
    rotation about the platform origin at no translation, and the worst direction of each.
    NaN at a singular pose or where the active joints are not as many as the platform's 6 DOF.

    >>> T, J = paper_robot.kin.mode.home_T_BA, paper_robot.kin.mode.home_joints
    >>> s = platform_speed(paper_robot, J, T)
    >>> round(float(s.linear[0]), 3), round(float(s.angular[0]), 3)
    (0.611, 1.593)
    """
    Q = np.atleast_2d(np.asarray(joints, dtype=float))
    T = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    m = Q.shape[0]
    K = actuation_jacobian(robot, Q, T)
    vlim = speed_limits(robot)
    out = {k: np.full(m, np.nan) for k in ("linear", "angular")}
    dirs = {k: np.full((m, 3), np.nan) for k in ("linear", "angular")}
    worst = {k: np.full(m, -1) for k in ("linear", "angular")}
    good = np.all(np.isfinite(K), axis=(1, 2)) if K.shape[1] == K.shape[2] else np.zeros(m, dtype=bool)
    if good.any():
        A = np.linalg.inv(K[good]) / vlim[None, :, None]          # twist -> rates / limits
        for key, cols in (("linear", slice(0, 3)), ("angular", slice(3, 6))):
            a = A[:, :, cols]
            norms = np.linalg.norm(a, axis=2)
            i = np.argmax(norms, axis=1)
            top = norms[np.arange(i.size), i]
            out[key][good] = 1.0 / top
            dirs[key][good] = a[np.arange(i.size), i] / top[:, None]
            worst[key][good] = i
    return PlatformSpeed(out["linear"], dirs["linear"], worst["linear"],
                         out["angular"], dirs["angular"], worst["angular"])


def potential_energy(robot: Robot, joints: npt.ArrayLike, pose: npt.ArrayLike, payload: Payload = Payload(),
                     model: Optional[pin.Model] = None) -> float:
    """Gravity's potential energy V (J) of the robot and ``payload`` at a configuration
    (``pinocchio.computePotentialEnergy``): by virtual work, the holding efforts are dV/dq_a
    along the closed loops (the tests' independent route to :func:`holding_efforts`)."""
    if model is None:
        model = model_with_payload(robot, payload)
    return float(pin.computePotentialEnergy(model, model.createData(),
                                            configuration(robot, joints, np.asarray(pose, dtype=float))))


@dataclass(frozen=True, eq=False)
class Loads:
    """What a set of poses asks of the actuators (:func:`loads`): per pose (m,) the
    ``efforts`` (m, n_active; N m or N) that hold it with ``payload`` and their ``fractions``
    of the limits, the ``capacity`` over the poses at the payload's centre of mass and the
    platform ``speed`` at each pose."""

    poses: np.ndarray
    joints: np.ndarray
    payload: Payload
    efforts: np.ndarray
    fractions: np.ndarray
    capacity: Capacity
    speed: PlatformSpeed

    @property
    def worst(self) -> tuple[int, int]:
        """(pose, active joint) of the largest effort fraction (singular poses first)."""
        f = np.where(np.isfinite(self.fractions), self.fractions, np.inf)
        pose, j = divmod(int(np.argmax(f)), f.shape[1])
        return pose, j

    @property
    def holds(self) -> bool:
        """Every pose holds the payload with every effort within its limit."""
        return bool(np.all(np.isfinite(self.fractions)) and self.fractions.max() <= 1.0)


def loads(robot: Robot, joints: npt.ArrayLike, poses: npt.ArrayLike, payload: Payload = Payload()) -> Loads:
    """The efforts, their fractions of the limits, the capacity (at ``payload.com``) and the
    platform speed over closed configurations ``joints`` (m, N) / ``poses`` (m, 4, 4).

    >>> T, J = paper_robot.kin.mode.home_T_BA, paper_robot.kin.mode.home_joints
    >>> out = loads(paper_robot, J, T, Payload(5.0, (0, 0, 0.05)))
    >>> out.holds, round(float(out.fractions.max()), 4), out.capacity.joint in paper_robot.active_names[::2]
    (True, 0.1404, True)
    """
    Q = np.atleast_2d(np.asarray(joints, dtype=float))
    T = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    tau = holding_efforts(robot, Q, T, payload)
    fractions = effort_fractions(robot, tau)
    fractions[~np.all(np.isfinite(tau), axis=1)] = np.nan
    return Loads(poses=T, joints=Q, payload=payload, efforts=tau, fractions=fractions,
                 capacity=payload_capacity(robot, Q, T, payload.com), speed=platform_speed(robot, Q, T))
