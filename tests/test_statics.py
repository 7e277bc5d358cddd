"""Closed-loop statics, platform speed and payload capacity (kinematics/statics.py), each checked
by an independent route: virtual work through the loop closures, MuJoCo's actuator forces at
equilibrium of the exported model, Pinocchio's closure Jacobian, the limits themselves."""
import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

from modular_pkm.export.mjcf import home_qpos, mjcf_with_payload
from modular_pkm.kinematics import forward_displacement_batch, load_robot, sample_poses
from modular_pkm.kinematics.statics import (
    Payload,
    effort_fractions,
    holding_efforts,
    payload_capacity,
    platform_speed,
    potential_energy,
    speed_limits,
)
from modular_pkm.model.robot import configuration

CONFIGS = ["paper_rrrs", "prrs", "rrrs_roll"]
PAYLOAD = Payload(5.0, (0.02, -0.01, 0.05))
N_POSES = 20


@pytest.fixture(scope="module", params=CONFIGS)
def posed(request, generated):
    """(robot, poses (20,4,4), joints (20,N)) around home of a shipped robot."""
    robot = load_robot(generated(request.param))
    poses, joints = sample_poses(robot, N_POSES, seed=3, collisions=False)
    return robot, poses, joints


def test_efforts_are_the_potential_energy_gradient_through_the_loops(posed):
    """Virtual work: holding efforts tau_j = dV/dq_j, V the potential energy (Pinocchio) of the
    configuration the loops close to when active joint j alone moves (the forward
    displacement solves the passive joints and the platform): central differences, h = 1e-6."""
    robot, poses, joints = posed
    tau = holding_efforts(robot, joints, poses, PAYLOAD)
    act = joints[:, robot.active_mask]
    n_a, h = act.shape[1], 1e-6
    steps = np.concatenate([np.eye(n_a) * h, -np.eye(n_a) * h])                 # (2 n_a, n_a)
    moved = (act[:, None, :] + steps[None]).reshape(-1, n_a)
    X, T, ok = forward_displacement_batch(robot, moved, np.repeat(joints, 2 * n_a, axis=0))
    assert ok.all()
    V = np.array([potential_energy(robot, x, t, PAYLOAD) for x, t in zip(X, T)]).reshape(-1, 2, n_a)
    dV = (V[:, 0] - V[:, 1]) / (2 * h)
    err = np.abs(dV - tau).max() / np.abs(tau).max()
    assert err < 1e-3, err
    assert np.abs(tau).max() > 1.0                      # a real load, not zeros that agree


def test_a_wrench_is_the_payload_it_stands_for(posed):
    """A point mass m at c weighs as the wrench (0, 0, -m g) with moment r x f at the
    platform origin (r = R c): the wrench route (platform Jacobian) against the inertia route."""
    robot, poses, joints = posed
    by_mass = holding_efforts(robot, joints[:3], poses[:3], PAYLOAD)
    for k in range(3):
        f = np.array([0.0, 0.0, -PAYLOAD.mass * 9.81])
        r = poses[k, :3, :3] @ np.array(PAYLOAD.com)
        by_wrench = holding_efforts(robot, joints[k], poses[k], Payload(wrench=(*f, *np.cross(r, f))))
        assert np.allclose(by_wrench[0], by_mass[k], rtol=0, atol=1e-9 * np.abs(by_mass).max())


def test_speed_matches_the_closure_jacobian_route(posed):
    """The uniform platform speed (S2) against rates from Pinocchio's closure Jacobian: the
    platform twist prescribed, J_c v = 0 solved for the leg joints. Over 2000 directions the
    speed within the limits is never below s_min, and s_min's direction reaches it."""
    robot, poses, joints = posed
    s = platform_speed(robot, joints[:4], poses[:4])
    vlim = speed_limits(robot)
    model, data = robot.model, robot.data
    plat_v = slice(model.joints[robot.platform_joint_id].idx_v, model.joints[robot.platform_joint_id].idx_v + 6)
    legs_v = np.concatenate([leg.idx_v for leg in robot.legs])
    act = legs_v[np.concatenate([np.array(leg.active) for leg in robot.legs])]
    rng = np.random.default_rng(0)
    for k in range(4):
        q = configuration(robot, joints[k], poses[k])
        pin.computeJointJacobians(model, data, q)
        Jc = np.vstack([cm.jacobian(model, data, cd) for cm in robot.constraint_models
                        for cd in [cm.createData()] if cm.calc(model, data, cd) is None])
        R = poses[k, :3, :3]

        def rates(d, angular=False):
            twist = np.zeros((6, d.shape[0]))                 # free flyer velocity: body frame
            twist[3 if angular else 0:(6 if angular else 3)] = R.T @ d.T
            v_legs = np.linalg.solve(Jc[:, legs_v], -Jc[:, plat_v] @ twist)
            full = np.zeros((model.nv, d.shape[0]))
            full[legs_v] = v_legs
            return full[act].T

        for angular, s_min, worst in ((False, s.linear[k], s.linear_direction[k]),
                                      (True, s.angular[k], s.angular_direction[k])):
            d = rng.normal(size=(2000, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            speeds = 1.0 / np.max(np.abs(rates(d, angular)) / vlim, axis=1)
            assert speeds.min() >= s_min * (1 - 1e-9)
            at_worst = 1.0 / np.max(np.abs(rates(worst[None], angular)) / vlim)
            assert abs(at_worst - s_min) < 1e-9 * s_min


def test_capacity_is_where_a_limit_is_reached(posed):
    """At the capacity the limiting joint is exactly at its limit at its pose and no effort
    anywhere exceeds one; 1 % more and that joint is over."""
    robot, poses, joints = posed
    com = (0.0, 0.0, 0.05)
    cap = payload_capacity(robot, joints[:5], poses[:5], com)
    assert cap.holds_itself and cap.mass > 0
    at = effort_fractions(robot, holding_efforts(robot, joints[:5], poses[:5], Payload(cap.mass, com)))
    j = robot.active_names.index(cap.joint)
    assert abs(at[cap.pose, j] - 1.0) < 1e-9
    assert at.max() <= 1.0 + 1e-9
    over = effort_fractions(robot, holding_efforts(robot, joints[:5], poses[:5], Payload(1.01 * cap.mass, com)))
    assert over[cap.pose, j] > 1.0


@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip("mujoco")


def test_efforts_match_mujoco_actuator_forces_at_equilibrium(posed, mujoco):
    """The exported MJCF with the payload as a body on the platform: started at each pose with
    the actuators' targets there, after 0.4 s MuJoCo's actuator forces (qfrc_actuator) are our
    holding efforts within 1e-3 of the largest (what the actuators' deflection and the closures'
    softness leave), and the robot is at rest."""
    robot, poses, joints = posed
    tau = holding_efforts(robot, joints, poses, PAYLOAD)
    text = mjcf_with_payload(robot, PAYLOAD.mass, PAYLOAD.com)
    m = mujoco.MjModel.from_xml_string(text)
    world = etree.fromstring(text).find("worldbody")
    assert abs(m.body("payload").mass[0] - PAYLOAD.mass) < 1e-12      # inertia from its geom (auto)
    d = mujoco.MjData(m)
    dofs = [m.jnt_dofadr[m.joint(n).id] for n in robot.active_names]
    scale = np.abs(tau).max()
    worst = 0.0
    for k in range(len(poses)):
        mujoco.mj_resetData(m, d)
        d.qpos[:] = home_qpos(robot, (poses[k], joints[k]), world)
        d.ctrl[:] = joints[k][robot.active_mask]
        while d.time < 0.4:
            mujoco.mj_step(m, d)
        assert np.abs(d.qvel).max() < 1e-5
        worst = max(worst, np.abs(d.qfrc_actuator[dofs] - tau[k]).max() / scale)
    assert worst < 1e-3, worst
