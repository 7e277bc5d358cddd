"""Benchmark: planned calibration poses against random ones (issues 11 and 21, pose planning).

    python benchmarks/plan_poses.py [--robot paper_rrrs] [--candidates 5000] [--criteria I]
                                    [--plans 3] [--seeds 20] [--noise 1e-4] [--region 0.03,5]
                                    [--held 300] [--prior catalogue|none] [--uniform]

What a user gets: for each of ``--plans`` candidate draws (the plan's ``seed``), 50 poses
planned by ``modular_pkm.calibration.planning.plan_poses`` (each criterion) over the region
(``--region TRANSLATION_M,ROTATION_DEG``: a box around home; default the one ``simulate``
samples), and for each of ``--seeds`` noise seeds 50 poses drawn at random from the same
region by ``simulate``'s sampler (``kinematics.sample_poses``, a fresh draw per seed).  Each
set is measured on the Table I actual robot (``simulation.simulate_at``) with Gaussian noise
(the same noise seed for the planned and the random set), calibrated by the default
``calibrate`` (MAP, catalogue prior, noise estimated), and judged on ``--held`` unseen
noise-free poses of the truth drawn from the same region: the RMS of the passive joints the
calibrated model predicts from the active ones.

Prints per criterion the planning time, the first-order figure ``plan-poses`` prints, the
mean error per plan and the reduction of the mean error against random (issue target:
>= 30 %) with its spread: the standard deviation over the plans and a bootstrap over the
noise seeds.  Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import contextlib
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from modular_pkm import calibration as cal
from modular_pkm.calibration import region as regions
from modular_pkm.calibration.planning import plan_poses
from modular_pkm.calibration.region import parse_region
from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.experiment.simulation import simulate_at
from modular_pkm.experiment.validation import predict_passive
from modular_pkm.kinematics import load_robot

POSES = 50


def heldout_error(robot, joints, held, noise: float, seed: int) -> float:
    """Passive-joint RMS (rad) over ``held`` of the model ``calibrate`` makes from readings of the
    actual robot at ``joints`` with noise of that seed."""
    readings, _ = simulate_at(robot, joints, noise=noise, seed=seed)
    return float(predict_passive(cal.calibrate(robot, readings).robot, held).rms)


@contextlib.contextmanager
def uniform_candidates(on: bool):
    """--uniform: no candidates on the region's bounds (region.BOUNDARY_SHARE 0) while planning."""
    share = regions.BOUNDARY_SHARE
    regions.BOUNDARY_SHARE = 0.0 if on else share
    try:
        yield
    finally:
        regions.BOUNDARY_SHARE = share


def reduction(planned: np.ndarray, random: np.ndarray) -> float:
    """Percent by which the mean held-out error of the planned sets is below the random sets'."""
    return float(100 * (1 - np.mean(planned) / np.mean(random)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="paper_rrrs")
    ap.add_argument("--candidates", type=int, default=5000)
    ap.add_argument("--criteria", default="I")
    ap.add_argument("--plans", type=int, default=3, help="candidate draws (plan seeds)")
    ap.add_argument("--seeds", type=int, default=20, help="noise seeds (and random sets) per plan")
    ap.add_argument("--noise", type=float, default=1e-4)
    ap.add_argument("--region", default=None)
    ap.add_argument("--held", type=int, default=300)
    ap.add_argument("--prior", default="catalogue", choices=["catalogue", "none"],
                    help="plan with the catalogue prior's information (Bayesian, the default) or without")
    ap.add_argument("--uniform", action="store_true",
                    help="candidates uniform over the region only (none on its bounds), for comparison")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    region = parse_region(args.region)
    criteria = args.criteria.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        robot = load_robot(generate(configs_dir() / f"{args.robot}.yaml", Path(tmp))["urdf"])
        # unseen poses of the region, read on the truth without noise
        held, ok = simulate_at(robot, region.sample(robot, args.held, seed=99)[1])
        held = held[ok]
        # random sets: simulate's sampler over the region, a fresh draw per noise seed
        random_sets = [region.sample(robot, POSES, seed=1000 + s)[1] for s in range(args.seeds)]
        rnd = np.array([heldout_error(robot, J, held, args.noise, s) for s, J in enumerate(random_sets)])
        errs: dict[str, np.ndarray] = {}
        for crit in criteria:
            rows, times, firsts = [], [], []
            for p in range(args.plans):
                t = time.perf_counter()
                with uniform_candidates(args.uniform):
                    plan = plan_poses(robot, POSES, args.candidates, crit, sigma=args.noise, seed=4 + p,
                                      region=region, prior=args.prior == "catalogue")
                times.append(time.perf_counter() - t)
                firsts.append(100 * (1 - plan.heldout_passive_rms / plan.heldout_random_passive_rms))
                rows.append([heldout_error(robot, plan.joints, held, args.noise, s) for s in range(args.seeds)])
            errs[crit] = np.array(rows)
            print(f"plan {crit}: {np.mean(times):.2f} s for {args.candidates} candidates (mean of {args.plans}); "
                  f"first-order held-out figure plan-poses prints: {np.mean(firsts):.0f} % lower than random")
    print(f"\n{args.robot}, sigma {args.noise:g}, {POSES} poses, region {region.describe()}, {len(held)} unseen "
          f"poses of it, {args.seeds} noise seeds, candidates {'uniform' if args.uniform else 'half on the bounds'}, "
          f"prior {args.prior}: held-out passive-joint RMS (rad)")
    print(f"  random   mean {rnd.mean():.3e}  (sd over seeds {rnd.std(ddof=1):.1e})")
    boot = np.random.default_rng(0).integers(0, args.seeds, (1000, args.seeds))
    for crit, E in errs.items():
        per_plan = [reduction(e, rnd) for e in E]
        sd_boot = np.std([reduction(E[:, b], rnd[b]) for b in boot])
        print(f"  {crit:7s}  mean {E.mean():.3e}  per plan " + " ".join(f"{e.mean():.3e}" for e in E)
              + f"\n           {reduction(E, rnd):.1f} % lower than random (per plan "
              + ", ".join(f"{v:.1f}" for v in per_plan)
              + f" %; sd over plans {np.std(per_plan, ddof=1) if len(per_plan) > 1 else 0:.1f}, "
              f"bootstrap sd over noise seeds {sd_boot:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
