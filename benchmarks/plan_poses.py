"""Benchmark: planned calibration poses against random ones (issue 11, pose planning).

    python benchmarks/plan_poses.py [--robot paper_rrrs] [--candidates 5000] [--criteria I,D,cond]
                                    [--seeds 4] [--noise 1e-4] [--region 0.03,5] [--held 30] [--prior]

50 poses planned by ``modular_pkm.calibration.planning.plan_poses`` (each criterion) over
the region (``--region TRANSLATION_M,ROTATION_DEG``: a box around home; default the one
``simulate`` samples) and 50 drawn at random from the same reachable candidates; each
set measured on the Table I actual robot (``simulation.simulate_at``) with Gaussian
noise, calibrated by the default fit, and judged on ``--held`` unseen noise-free poses of
the truth drawn from the same region (passive-joint RMS predicted from the active
joints).  Prints per criterion the planning time, the errors per noise seed and the
mean's reduction against random (issue target: >= 30 %).  Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from modular_pkm import calibration as cal
from modular_pkm.calibration.planning import parse_region, plan_poses
from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.experiment.simulation import simulate_at
from modular_pkm.experiment.validation import predict_passive
from modular_pkm.kinematics import load_robot


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="paper_rrrs")
    ap.add_argument("--candidates", type=int, default=5000)
    ap.add_argument("--criteria", default="I,D,cond")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--noise", type=float, default=1e-4)
    ap.add_argument("--region", default=None)
    ap.add_argument("--held", type=int, default=30)
    ap.add_argument("--prior", action="store_true", help="plan with the catalogue prior's information (Bayesian)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    region = parse_region(args.region)
    with tempfile.TemporaryDirectory() as tmp:
        robot = load_robot(generate(configs_dir() / f"{args.robot}.yaml", Path(tmp))["urdf"])
        # unseen poses of the region, read on the truth without noise
        held, ok = simulate_at(robot, region.sample(robot, args.held, seed=99))
        held = held[ok]
        cand = region.sample(robot, args.candidates, 4)
        sets = {}
        for crit in args.criteria.split(","):
            t = time.perf_counter()
            sets[crit] = plan_poses(robot, 50, args.candidates, crit, sigma=args.noise, seed=4, region=region,
                                    prior=args.prior).joints
            print(f"plan {crit}: {time.perf_counter() - t:.2f} s for {args.candidates} candidates")
        errs = {k: [] for k in list(sets) + ["random"]}
        for s in range(args.seeds):
            idx = np.random.default_rng(s).choice(args.candidates, 50, replace=False)
            for kind, J in list(sets.items()) + [("random", cand[idx])]:
                M, _ = simulate_at(robot, J, noise=args.noise, seed=s)
                res = cal.calibrate(robot, M)
                errs[kind].append(predict_passive(res.robot, held).rms)
    base = np.mean(errs["random"])
    print(f"\n{args.robot}, sigma {args.noise:g}, 50 poses, region {region.describe()}, {len(held)} unseen poses "
          "of it: passive-joint RMS (rad) per noise seed:")
    for kind, v in errs.items():
        red = "" if kind == "random" else f"   {100 * (1 - np.mean(v) / base):.0f} % lower than random"
        print(f"  {kind:7s} " + " ".join(f"{e:.2e}" for e in v) + f"   mean {np.mean(v):.2e}{red}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
