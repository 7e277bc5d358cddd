"""Benchmark: calibration of the seed paper's RRRS robot (section 5, Table I errors).

    python benchmarks/calibration.py [--repeat 7] [--sizes 50,200,1000,5000]

Prints, for 50 poses, noise-free and with 1e-4 rad reading noise: the median time
of the paper's SVD iteration (``fit_chains``), of the whole ``calibrate()`` call
(input checks, generic-rank check, fit, trust checks, uncertainty, report; no
hold-out) with the default errors-in-variables MAP estimator and with
``prior='none'`` (the paper's plain method), beside
``scipy.optimize.least_squares(method="lm")`` with a finite-difference Jacobian on
the same residuals (leg-end distance errors of eq. 31) and the same gauge (the
perimeter held at its nominal value by eliminating a_31), with the final RMS of
each, and the cost of one baseline residual evaluation (so the ratio reads as
"calibrate() costs as much as K evaluations"); then how calibrate()'s time
grows with the number of poses.  Targets
(issue 12): calibrate() <= 7 ms at 50 poses, >= 100x the baseline, linear in the
poses up to 5,000 (<= 350 ms there).  Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.optimize
from _machine import describe

from modular_pkm import calibration as cal
from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.experiment.simulation import simulate
from modular_pkm.kinematics import load_robot
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import anchor_distances


def median_time(fn, repeat: int) -> tuple[float, object]:
    """Median wall time of ``fn()`` over ``repeat`` runs (after one warm-up) and its last result."""
    out = fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def empty_per_robot_caches() -> None:
    """Forget what calibrate() keeps per robot model between calls (the generic rank, the
    gauge's constraint bases, the prior and its eigenvalue range), as in a fresh process."""
    from modular_pkm.calibration import fit, identification, prior

    identification._STRUCTURAL_RANKS.clear()
    identification._CONSTRAINT_BASES.clear()
    fit._EIGEN_RANGES.clear()
    prior._CATALOGUE_PRIORS.clear()
    prior._installed_tolerances.cache_clear()


def baseline_residuals(chains, a0, Qs):
    """(residuals(z), len(z)): the baseline's leg-end distance errors as a function of the free
    parameters z (every correction but da_31, which the perimeter gauge fixes)."""
    layout = cal.ParameterLayout(tuple(c.n for c in chains))
    exps = [poe.chain_joint_exps(c, Q) for c, Q in zip(chains, Qs)]

    def residuals(z):
        x = np.concatenate([z, [-(z[-2] + z[-1])]])
        new, a = cal.apply_correction(chains, a0, x, layout)
        return (cal.leg_end_distances(new, Qs, exps) - a[None, :]).ravel()

    return residuals, layout.n - 1


def baseline_lm(chains, a0, Qs):
    """scipy's MINPACK Levenberg-Marquardt, finite-difference Jacobian, same residuals and gauge.

    Parameters: the 63 leg corrections applied once to the nominal model
    (T = exp(dt) T_nom, p' = p'_nom + dp', as eq. 30) and da_12, da_23; da_31 =
    -(da_12 + da_23) keeps the perimeter nominal.  The residual evaluation reuses the
    cached joint exponentials, so the comparison is of the algorithms, not of the
    kinematics code.
    """
    residuals, n_free = baseline_residuals(chains, a0, Qs)
    calls = [0]

    def full(z):
        calls[0] += 1
        return residuals(z)

    sol = scipy.optimize.least_squares(full, np.zeros(n_free), method="lm", xtol=1e-15, ftol=1e-15,
                                       gtol=1e-15, max_nfev=20000)
    return float(np.sqrt(np.mean(sol.fun ** 2))), calls[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--sizes", default="50,200,1000,5000")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    print(describe())

    with tempfile.TemporaryDirectory() as tmp:
        robot = load_robot(generate(configs_dir() / "paper_rrrs.yaml", Path(tmp))["urdf"])
        readings = simulate(robot, max(sizes + [50]), seed=0, errors="table1").readings
    chains = [leg.chain for leg in robot.legs]
    a0 = anchor_distances(robot)

    M50 = readings[:50]
    rng = np.random.default_rng(1)
    for label, M in (("noise-free", M50), ("1e-4 rad noise", M50 + rng.normal(0.0, 1e-4, M50.shape))):
        Qs = [M[:, sl] for sl in robot.joint_slices]
        gauge = cal.choose_gauge(chains, Qs, a0, {})
        t_fit, fit = median_time(lambda: cal.fit_chains(chains, a0, Qs, gauge), args.repeat)
        t_map, res = median_time(lambda: cal.calibrate(robot, M), args.repeat)
        t_pl, res_pl = median_time(lambda: cal.calibrate(robot, M, prior="none"), args.repeat)
        t_cold, _ = median_time(lambda: (empty_per_robot_caches(), cal.calibrate(robot, M)), args.repeat)
        t_lm, (rms_lm, nfev) = median_time(lambda: baseline_lm(chains, a0, Qs), max(1, args.repeat // 3))
        print(f"paper RRRS robot, Table I errors, 50 poses, {label} (median of runs)")
        print(f"  {'method':<46s} {'time':>10s} {'final RMS (m)':>14s}  notes")
        print(f"  {'SVD iteration, fit_chains (eq. 28-30)':<46s} {t_fit * 1e3:8.2f} ms {fit.rms_history[-1]:14.3e}  "
              f"{fit.iterations} iterations, rank {fit.final['rank']}")
        for name, t, r in (("calibrate() default (MAP, trust, uncertainty)", t_map, res),
                           ("calibrate(prior='none') (the paper's method)", t_pl, res_pl)):
            print(f"  {name:<46s} {t * 1e3:8.2f} ms {r.report['rms_history_m'][-1]:14.3e}  "
                  f"{r.report['iterations']} iterations, converged {r.converged}")
        print(f"  {'calibrate() default, first call on the robot':<46s} {t_cold * 1e3:8.2f} ms {'':14s}  "
              "per-robot caches empty (generic rank, gauge bases, prior)")
        print(f"  {'scipy least_squares lm, FD Jacobian':<46s} {t_lm * 1e3:8.2f} ms {rms_lm:14.3e}  "
              f"{nfev} residual evaluations")
        residuals, n_free = baseline_residuals(chains, a0, Qs)
        t_eval, _ = median_time(lambda: residuals(np.zeros(n_free)), 50 * args.repeat)
        print(f"  one baseline residual evaluation {t_eval * 1e3:.3f} ms: its FD Jacobian is {n_free + 1} of them "
              f"({(n_free + 1) * t_eval * 1e3:.1f} ms); calibrate() costs {t_map / t_eval:.0f} evaluations, "
              f"100x needs <= {nfev / 100:.0f}")
        print(f"  speed-up vs baseline: {t_lm / t_map:.0f}x (calibrate() default), {t_lm / t_pl:.0f}x (plain), "
              f"{t_lm / t_fit:.0f}x (fit_chains)")
        print(f"  targets: calibrate() <= 7 ms -> {'met' if t_map <= 0.007 else 'NOT met'} (default), "
              f"{'met' if t_pl <= 0.007 else 'NOT met'} (plain); >= 100x -> "
              f"{'met' if t_lm / t_map >= 100 else 'NOT met'} (default)\n")

    print("calibrate() default vs number of poses (1e-4 rad noise, median)")
    print(f"  {'poses':>6s} {'time':>10s} {'per pose':>10s} {'iterations':>10s} {'sigma est.':>11s}")
    for n in sizes:
        M = readings[:n] + rng.normal(0.0, 1e-4, readings[:n].shape)
        t, r = median_time(lambda: cal.calibrate(robot, M), max(3, args.repeat // 2))
        print(f"  {n:6d} {t * 1e3:8.2f} ms {t / n * 1e6:7.1f} us {r.report['iterations']:10d} "
              f"{r.report['uncertainty']['sigma']:11.3e}")
    print("  target: <= 350 ms at 5,000 poses, linear")
    return 0


if __name__ == "__main__":
    sys.exit(main())
