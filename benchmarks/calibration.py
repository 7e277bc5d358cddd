"""Benchmark: calibration of the seed paper's RRRS robot (section 5, Table I errors).

    python benchmarks/calibration.py [--repeat 7] [--sizes 50,100,200,500,1000]

Prints, for 50 poses: the median time of our SVD iteration (``fit_chains``, the
calibration proper) and of the whole ``calibrate()`` call (input checks,
generic-rank check, report; no hold-out), beside
``scipy.optimize.least_squares(method="lm")`` with a finite-difference Jacobian on
the same residuals (leg-end distance errors of eq. 31) and the same gauge (the
perimeter held at its nominal value by eliminating a_31), with the final RMS of
both; then how our time grows with the number of poses.  Targets (issue 4):
< 20 ms per calibration and >= 20x faster than the baseline at equal final RMS.
Figures only; not a timed test.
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

from modular_pkm import calibration as cal
from modular_pkm import poe
from modular_pkm.assembly import generate
from modular_pkm.modules import configs_dir
from modular_pkm.robot import anchor_distances, load_robot
from modular_pkm.simulation import simulate


def median_time(fn, repeat: int) -> tuple[float, object]:
    """Median wall time of ``fn()`` over ``repeat`` runs (after one warm-up) and its last result."""
    out = fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def baseline_lm(chains, a0, Qs):
    """scipy's MINPACK Levenberg-Marquardt, finite-difference Jacobian, same residuals and gauge.

    Parameters: the 63 leg corrections applied once to the nominal model
    (T = exp(dt) T_nom, p' = p'_nom + dp', as eq. 30) and da_12, da_23; da_31 =
    -(da_12 + da_23) keeps the perimeter nominal.  The residual evaluation reuses the
    cached joint exponentials, so the comparison is of the algorithms, not of the
    kinematics code.
    """
    layout = cal.ParameterLayout(tuple(c.n for c in chains))
    exps = [poe.chain_joint_exps(c, Q) for c, Q in zip(chains, Qs)]

    calls = [0]

    def full(z):
        calls[0] += 1
        x = np.concatenate([z, [-(z[-2] + z[-1])]])
        new, a = cal.apply_correction(chains, a0, x, layout)
        return (cal.leg_end_distances(new, Qs, exps) - a[None, :]).ravel()

    sol = scipy.optimize.least_squares(full, np.zeros(layout.n - 1), method="lm", xtol=1e-15, ftol=1e-15,
                                       gtol=1e-15, max_nfev=20000)
    return float(np.sqrt(np.mean(sol.fun ** 2))), calls[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--sizes", default="50,100,200,500,1000")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]

    with tempfile.TemporaryDirectory() as tmp:
        robot = load_robot(generate(configs_dir() / "paper_rrrs.yaml", Path(tmp))["urdf"])
        readings, _ = simulate(robot, max(sizes + [50]), seed=0, errors="table1")
    chains = [leg.chain for leg in robot.legs]
    a0 = anchor_distances(robot)

    M50 = readings[:50]
    Qs = [M50[:, sl] for sl in robot.joint_slices]
    gauge = cal.choose_gauge(chains, Qs, a0, {})
    t_fit, fit = median_time(lambda: cal.fit_chains(chains, a0, Qs, gauge), args.repeat)
    t_api, res = median_time(lambda: cal.calibrate(robot, M50), args.repeat)
    t_lm, (rms_lm, nfev) = median_time(lambda: baseline_lm(chains, a0, Qs), max(1, args.repeat // 3))

    print("paper RRRS robot, Table I errors, 50 noise-free poses (median of runs)")
    print(f"  {'method':<44s} {'time':>10s} {'final RMS (m)':>14s}  notes")
    print(f"  {'SVD iteration, fit_chains (eq. 28-30)':<44s} {t_fit * 1e3:8.2f} ms {fit.rms_history[-1]:14.3e}  "
          f"{fit.iterations} iterations, rank {fit.final['rank']}")
    print(f"  {'calibrate() (checks + fit + report)':<44s} {t_api * 1e3:8.2f} ms "
          f"{res.report['rms_history_m'][-1]:14.3e}")
    print(f"  {'scipy least_squares lm, FD Jacobian':<44s} {t_lm * 1e3:8.2f} ms {rms_lm:14.3e}  "
          f"{nfev} residual evaluations")
    print(f"  speed-up vs baseline: {t_lm / t_fit:.0f}x (fit_chains), {t_lm / t_api:.0f}x (calibrate())")
    print(f"  targets: < 20 ms per calibration -> {'met' if t_fit < 0.02 else 'NOT met'} (fit_chains), "
          f"{'met' if t_api < 0.02 else 'NOT met'} (calibrate()); >= 20x -> "
          f"{'met' if t_lm / t_fit >= 20 else 'NOT met'}")

    print("\ntime vs number of poses (fit_chains, median)")
    print(f"  {'poses':>6s} {'time':>10s} {'per pose':>10s} {'iterations':>10s} {'final RMS (m)':>14s}")
    for n in sizes:
        M = readings[:n]
        Qn = [M[:, sl] for sl in robot.joint_slices]
        t, f = median_time(lambda: cal.fit_chains(chains, a0, Qn, gauge), max(3, args.repeat // 2))
        print(f"  {n:6d} {t * 1e3:8.2f} ms {t / n * 1e6:7.1f} us {f.iterations:10d} {f.rms_history[-1]:14.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
