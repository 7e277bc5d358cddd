"""Benchmark: leg IK and forward-displacement solves per second (single core, batch API).

    python benchmarks/kinematics.py [--poses 20000]

Generates the seed paper's RRRS robot in a temporary folder, samples reachable
poses around home, and times ``leg_ik_batch`` (closed form, all three legs) and
``forward_displacement_batch`` (Newton from the home pose). Targets of issue 3:
>= 50,000 leg IK/s and >= 5,000 FD/s. Prints figures; asserts only correctness.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")          # single core
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from modular_pkm import kinematics as K  # noqa: E402
from modular_pkm.assembly import generate  # noqa: E402
from modular_pkm.modules import configs_dir  # noqa: E402
from modular_pkm.robot import load_robot  # noqa: E402


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=20000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        robot = load_robot(generate(configs_dir() / "paper_rrrs.yaml", tmp)["urdf"])
        T0, J0 = K.home_pose(robot)
        poses, joints = K.sample_poses(robot, args.poses, seed=0, home=(T0, J0))
        m = len(poses)
        P = K.anchors_in_base(robot, poses)
        act, _, _ = K.index_sets(robot)

        def ik():
            return [K.leg_ik_batch(robot, i, P[:, i], joints[:, sl]) for i, sl in enumerate(robot.joint_slices)]

        t_ik, res = best_of(ik)
        assert all(ok.all() for _, ok in res)
        t_fd, (J, T, ok) = best_of(lambda: K.forward_displacement_batch(robot, joints[:, act], J0))
        assert ok.all() and np.max(np.abs(T - poses)) < 1e-10
        t_pik, (Jp, okp) = best_of(lambda: K.platform_ik_batch(robot, poses, J0))
        print(f"robot {robot.name}: {m} poses around home (z = {T0[2, 3]:.4f} m)")
        print(f"leg IK (closed form, batch):        {3 * m / t_ik:12,.0f} leg IK/s   (target 50,000)")
        print(f"platform IK (3 legs, batch):        {m / t_pik:12,.0f} poses/s")
        print(f"forward displacement (Newton, batch):{m / t_fd:12,.0f} FD/s       (target 5,000)")


if __name__ == "__main__":
    main()
