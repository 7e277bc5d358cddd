"""Benchmark: closed-loop statics against virtual work and MuJoCo, and the MJCF home hold (issue 23).

    python benchmarks/loads.py [--poses 20] [--payload 5] [--settle 0.4]

For each shipped robot, at ``--poses`` poses around home (kinematics.sample_poses, seed 3)
with a ``--payload`` kg payload at (0.02, -0.01, 0.05) m on the platform:

* the largest effort (N m or N) and the relative difference (of the largest effort) between
  kinematics.statics.holding_efforts and (a) the potential-energy gradient through the loops
  (central differences, h = 1e-6, the forward displacement closing the loops), (b) MuJoCo's
  qfrc_actuator after ``--settle`` s at each pose of the exported MJCF with the payload added
  as a body on the platform;
* the exported model's time step, and its platform sag (mm) after 2 s at the home keyframe
  under gravity, with the base at the origin and at (1, 0.5, 0.2) m tilted, and with the old
  uniform kp = 20000;
* the payload capacity (kg, platform origin) and slowest uniform platform speed over the
  workspace box's well-conditioned reachable poses (what `modular-pkm loads` prints).

Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from lxml import etree

from modular_pkm.description.modules import configs_dir
from modular_pkm.design.evaluation import WORKSPACE_BOX
from modular_pkm.design.generate import generate
from modular_pkm.export.mjcf import home_qpos, mjcf_with_payload, robot_to_mjcf
from modular_pkm.kinematics import forward_displacement_batch, load_robot, sample_poses
from modular_pkm.kinematics.statics import Payload, holding_efforts, payload_capacity, platform_speed, potential_energy
from modular_pkm.kinematics.workspace import well_conditioned_box_poses

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

CONFIGS = ["paper_rrrs", "prrs", "rrrs_roll"]


def virtual_work_error(robot, poses, joints, payload, h=1e-6):
    tau = holding_efforts(robot, joints, poses, payload)
    act = joints[:, robot.active_mask]
    n = act.shape[1]
    steps = np.concatenate([np.eye(n) * h, -np.eye(n) * h])
    X, T, ok = forward_displacement_batch(robot, (act[:, None] + steps[None]).reshape(-1, n),
                                          np.repeat(joints, 2 * n, axis=0))
    assert ok.all()
    V = np.array([potential_energy(robot, x, t, payload) for x, t in zip(X, T)]).reshape(-1, 2, n)
    return tau, np.abs((V[:, 0] - V[:, 1]) / (2 * h) - tau).max() / np.abs(tau).max()


def mujoco_error(mujoco, robot, poses, joints, payload, tau, settle):
    text = mjcf_with_payload(robot, payload.mass, payload.com)
    m = mujoco.MjModel.from_xml_string(text)
    world = etree.fromstring(text).find("worldbody")
    d = mujoco.MjData(m)
    dofs = [m.jnt_dofadr[m.joint(n).id] for n in robot.active_names]
    worst = 0.0
    for k in range(len(poses)):
        mujoco.mj_resetData(m, d)
        d.qpos[:] = home_qpos(robot, (poses[k], joints[k]), world)
        d.ctrl[:] = joints[k][robot.active_mask]
        while d.time < settle:
            mujoco.mj_step(m, d)
        worst = max(worst, np.abs(d.qfrc_actuator[dofs] - tau[k]).max() / np.abs(tau).max())
    return worst, m.opt.timestep


def home_sag(mujoco, robot, kp=None, base=None):
    text, _ = robot_to_mjcf(robot, kp=kp)
    doc = etree.fromstring(text.split("\n", 1)[1].encode())
    if base is not None:
        doc.find("worldbody/body").set("pos", base[0])
        doc.find("worldbody/body").set("quat", base[1])
    m = mujoco.MjModel.from_xml_string(etree.tostring(doc, encoding="unicode"))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    while d.time < 2.0:
        mujoco.mj_step(m, d)
    b, p = d.body(robot.base_link), d.body(robot.platform_link)
    rel = b.xmat.reshape(3, 3).T @ (p.xpos - b.xpos)
    return np.linalg.norm(rel - robot.kin.mode.home_T_BA[:3, 3]) * 1e3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=20)
    ap.add_argument("--payload", type=float, default=5.0)
    ap.add_argument("--settle", type=float, default=0.4)
    args = ap.parse_args(argv)
    import mujoco

    print(describe())
    payload = Payload(args.payload, (0.02, -0.01, 0.05))
    with tempfile.TemporaryDirectory() as tmp:
        for name in CONFIGS:
            robot = load_robot(generate(configs_dir() / f"{name}.yaml", Path(tmp) / name)["urdf"])
            poses, joints = sample_poses(robot, args.poses, seed=3, collisions=False)
            tau, vw = virtual_work_error(robot, poses, joints, payload)
            mj, dt = mujoco_error(mujoco, robot, poses, joints, payload, tau, args.settle)
            T, J = well_conditioned_box_poses(robot, 200, WORKSPACE_BOX)
            cap = payload_capacity(robot, J, T)
            speed = platform_speed(robot, J, T)
            print(f"{name}: {args.poses} poses, {args.payload:g} kg payload: largest effort {np.abs(tau).max():.4g}; "
                  f"rel. difference virtual work {vw:.2e}, MuJoCo qfrc_actuator {mj:.2e} (dt {dt:g} s, {args.settle:g} s)")
            print(f"  home keyframe, 2 s under gravity: platform sag {home_sag(mujoco, robot):.4f} mm at the origin, "
                  f"{home_sag(mujoco, robot, base=('1 0.5 0.2', '0.9 0.1 0.2 0.3')):.4f} mm at an offset tilted base, "
                  f"{home_sag(mujoco, robot, kp=20000.0):.4f} mm with the old kp 20000")
            print(f"  workspace ({len(T)} poses): capacity {cap.mass:.4g} kg ({cap.joint}), own weight "
                  f"{100 * cap.self_fraction:.1f} % of a limit, slowest speed {np.nanmin(speed.linear):.4g} m/s, "
                  f"{np.nanmin(speed.angular):.4g} rad/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
