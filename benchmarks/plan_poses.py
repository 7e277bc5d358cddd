"""Benchmark: planned calibration poses against random ones (issue 11, pose planning).

    python benchmarks/plan_poses.py [--robot paper_rrrs] [--candidates 5000] [--criteria I,D,cond]
                                    [--seeds 4] [--noise 1e-4]

50 poses planned by ``modular_pkm.calibration.planning.plan_poses`` (each criterion)
and 50 drawn at random from the same reachable candidates; each set measured on the
Table I actual robot (``simulation.simulate_at``) with Gaussian noise, calibrated by
the default fit, and judged on 30 unseen noise-free poses of the truth (passive-joint
RMS predicted from the active joints).  Prints per criterion the planning time, the
errors per noise seed and the mean's reduction against random (issue target: >= 30 %).
Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from modular_pkm import calibration as cal
from modular_pkm.calibration.planning import plan_poses
from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.experiment.simulation import simulate, simulate_at
from modular_pkm.experiment.validation import predict_passive
from modular_pkm.kinematics import home_pose, load_robot, sample_poses


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="paper_rrrs")
    ap.add_argument("--candidates", type=int, default=5000)
    ap.add_argument("--criteria", default="I,D,cond")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--noise", type=float, default=1e-4)
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    with tempfile.TemporaryDirectory() as tmp:
        robot = load_robot(generate(configs_dir() / f"{args.robot}.yaml", Path(tmp))["urdf"])
        clean = simulate(robot, 90, seed=1).readings
        fit_clean, held = clean[:60], clean[60:]
        _, cand = sample_poses(robot, args.candidates, seed=4, home=home_pose(robot))
        sets = {}
        for crit in args.criteria.split(","):
            t = time.perf_counter()
            sets[crit] = plan_poses(robot, 50, args.candidates, crit, sigma=args.noise, seed=4).joints
            print(f"plan {crit}: {time.perf_counter() - t:.2f} s for {args.candidates} candidates")
        errs = {k: [] for k in list(sets) + ["random"]}
        for s in range(args.seeds):
            idx = np.random.default_rng(s).choice(args.candidates, 50, replace=False)
            for kind, J in list(sets.items()) + [("random", cand[idx])]:
                M, _ = simulate_at(robot, J, noise=args.noise, seed=s)
                res = cal.calibrate(robot, M)
                errs[kind].append(predict_passive(res.robot, held).rms)
    base = np.mean(errs["random"])
    print(f"\n{args.robot}, sigma {args.noise:g}, 50 poses, unseen passive-joint RMS (rad) per noise seed:")
    for kind, v in errs.items():
        red = "" if kind == "random" else f"   {100 * (1 - np.mean(v) / base):.0f} % lower than random"
        print(f"  {kind:7s} " + " ".join(f"{e:.2e}" for e in v) + f"   mean {np.mean(v):.2e}{red}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
