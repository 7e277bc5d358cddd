"""Benchmark: the self-collision test in simulate and plan-poses, broad phase against pair by pair.

    python benchmarks/collisions.py [--poses 2000] [--candidates 2000] [--repeat 3]

The seed paper's RRRS robot (496 checked pairs). For ``simulate(robot, POSES)`` and
``plan_poses(robot, candidates=CANDIDATES)``: the wall time (best of ``--repeat``) and the time
spent in :func:`~modular_pkm.model.collisions.collision_free` (its share of the whole), with the
broad phase (the code's route: coal's dynamic AABB tree, only the checked pairs whose boxes meet
tested) and with the previous route kept here, every checked pair in turn
with each pose's Pinocchio q built one at a time (:func:`previous_collision_free`, the code before
the broad phase), which the samplers are switched to for the comparison; then the test alone per
pose on the sampled (collision-free) poses. Both
routes give the same poses (the same seeds, the same answers). Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import describe


def previous_collision_free(robot, joints, poses=None, clearance=0.0):
    """The collision test before the broad phase: q's built pose by pose, every checked pair in turn."""
    import pinocchio as pin

    from modular_pkm.model import collisions as C
    from modular_pkm.model.robot import configuration

    cm = C.collision_model(robot)
    J = np.atleast_2d(np.asarray(joints, dtype=float))
    if poses is None:
        Q = J
    else:
        P = np.broadcast_to(np.asarray(poses, dtype=float).reshape(-1, 4, 4), (len(J), 4, 4))
        Q = np.array([configuration(robot, j, p) for j, p in zip(J, P)])
    for req in cm.data.collisionRequests:
        req.security_margin = clearance - C.TOUCH_TOL
    return np.array([not pin.computeCollisions(robot.model, robot.data, cm.geometry, cm.data, q, True) for q in Q],
                    dtype=bool)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=2000)
    ap.add_argument("--candidates", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print(describe())

    import modular_pkm as mp
    from modular_pkm.calibration.planning import plan_poses
    from modular_pkm.description.modules import configs_dir
    from modular_pkm.design.generate import generate
    from modular_pkm.kinematics import sample_poses
    from modular_pkm.model import collisions as C

    broad = C.collision_free
    spent = [0.0]

    def timed(route):
        def check(*a, **k):
            t = time.perf_counter()
            try:
                return route(*a, **k)
            finally:
                spent[0] += time.perf_counter() - t
        return check

    def best(fn):
        out = []
        for _ in range(args.repeat):
            spent[0] = 0.0
            t = time.perf_counter()
            result = fn()
            out.append((time.perf_counter() - t, spent[0], result))
        return min(out, key=lambda r: r[0])

    with tempfile.TemporaryDirectory() as tmp:
        robot = mp.load_robot(generate(configs_dir() / "paper_rrrs.yaml", Path(tmp))["urdf"])
        print(f"paper_rrrs: {C.collision_model(robot).n_pairs} checked pairs")
        jobs = {f"simulate, {args.poses} poses": lambda: mp.simulate(robot, args.poses, seed=0, progress=False).readings,
                f"plan-poses, {args.candidates} candidates": lambda: plan_poses(robot, n=50,
                                                                               candidates=args.candidates).joints}
        print(f"  {'':<32s} {'broad phase':>24s} {'pair by pair (before)':>24s} {'whole':>7s} {'test':>7s}")
        for name, job in jobs.items():
            rows = {}
            for label, route in (("broad", broad), ("pairs", previous_collision_free)):
                C.collision_free = timed(route)
                try:
                    rows[label] = best(job)
                finally:
                    C.collision_free = broad
            (tb, cb, rb), (tp, cp, rp) = rows["broad"], rows["pairs"]
            same = "same poses" if np.array_equal(rb, rp) else "DIFFERENT POSES"
            print(f"  {name:<32s} {tb:6.2f} s, test {cb / tb:4.0%} {tp:9.2f} s, test {cp / tp:4.0%} "
                  f"{tb / tp:6.2f}x {cb / cp:6.2f}x  {same}")
        P, J = sample_poses(robot, 500, seed=1)
        for label, route in (("broad phase", broad), ("before", previous_collision_free)):
            t = time.perf_counter()
            for _ in range(args.repeat):
                route(robot, J, P)
            print(f"  the test alone, {label:<14s} {(time.perf_counter() - t) / (args.repeat * len(J)) * 1e6:8.1f} us "
                  "per collision-free pose")
    return 0


if __name__ == "__main__":
    sys.exit(main())
