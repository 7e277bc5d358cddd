"""Benchmark: calibration under encoder noise, the sigma sweep of issue 11.

    python benchmarks/noise.py [--robots paper_rrrs,rrrs_roll,prrs,new:RRP,new:PRR]
                               [--sigmas 1e-5,3e-5,1e-4,3e-4,1e-3,3e-3] [--png noise.png]

For each robot: the Table I actual robot (modular_pkm.experiment.simulation, seed 1), 90
noise-free poses of it; the first 60 get Gaussian noise sigma on every joint and
are calibrated (a) by the default errors-in-variables MAP fit and (b) by the
paper's plain least squares (``prior='none'``); the last 30 are unseen.  Printed:
the passive-joint RMS (rad) predicted from the unseen poses' active joints
(noise-free truth) by the nominal, the plain and the MAP model, whether each fit
passed its trust checks, the truth robot's own RMS against the *noisy* unseen
readings (the floor any model meets when judged on measured data) and the MAP
model's on the same noisy readings; then per robot the growth of the MAP error
from sigma = 1e-4 to 1e-3 (issue target <= 15x) and its margin on the nominal
(target >= 3x).  `new:XYZ` is `modular-pkm new --legs XYZ` (default axes).
Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from modular_pkm import calibration as cal
from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.experiment.simulation import simulate
from modular_pkm.experiment.validation import predict_passive
from modular_pkm.kinematics import load_robot

N_FIT, N_HELD = 60, 30


def build(name: str, tmp: Path):
    """A shipped config by name, or `new:LEGS` through design.design_config (as `modular-pkm new`)."""
    if name.startswith("new:"):
        from modular_pkm.design.space import DEFAULT_AXES, LegDesign, config_text, design_config
        legs = name[4:]
        design = LegDesign(legs, DEFAULT_AXES[legs])
        cfg = tmp / f"new_{legs}.yaml"
        cfg.write_text(config_text(design_config(design, name=cfg.stem), design))
        return load_robot(generate(cfg, tmp / cfg.stem)["urdf"])
    return load_robot(generate(configs_dir() / f"{name}.yaml", tmp / name)["urdf"])


def heldout(model, robot, fit_clean, held) -> float:
    return predict_passive(model, held).rms


def sweep(robot, truth, clean, sigmas, seed=0):
    rows = []
    fit_clean, held = clean[:N_FIT], clean[N_FIT:]
    nominal = heldout(robot, robot, fit_clean, held)
    rng = np.random.default_rng(seed)
    for sigma in sigmas:
        noise = rng.normal(0.0, 1.0, clean.shape) * sigma
        M = clean + noise
        row = {"sigma": sigma, "nominal": nominal}
        for kind, prior in (("map", "catalogue"), ("plain", "none")):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    res = cal.calibrate(robot, M[:N_FIT], prior=prior)
                except Exception as err:        # noqa: BLE001 -- a benchmark row, not a crash
                    row[kind], row[kind + "_ok"], row[kind + "_why"] = float("nan"), False, str(err)[:40]
                    continue
            ok = res.converged
            row[kind + "_ok"] = ok
            row[kind + "_why"] = ",".join(res.report.get("failed_checks", [])) or ("" if ok else "no conv")
            try:
                row[kind] = heldout(res.robot, robot, fit_clean, held)
            except Exception:                   # noqa: BLE001 -- e.g. anchors that form no triangle
                row[kind] = float("nan")
            if kind == "map":
                row["map_noisy"] = heldout(res.robot, robot, fit_clean, M[N_FIT:])
                row["sigma_hat"] = res.report["uncertainty"]["sigma"]
        row["truth_floor"] = heldout(truth, robot, fit_clean, M[N_FIT:])
        rows.append(row)
    return rows


def print_table(name, rows, out=sys.stdout):
    print(f"\n{name}: passive-joint RMS (rad) on {N_HELD} unseen poses, {N_FIT} noisy poses fitted", file=out)
    print(f"{'sigma':>8} {'nominal':>9} {'plain':>9} {'plain ok':>14} {'MAP':>9} {'MAP ok':>8} {'sigma_hat':>9}"
          f" {'truth floor*':>12} {'MAP*':>9}", file=out)
    for r in rows:
        p_ok = "yes" if r["plain_ok"] else f"no:{r['plain_why'][:11]}"
        m_ok = "yes" if r["map_ok"] else "no"
        print(f"{r['sigma']:8.0e} {r['nominal']:9.2e} {r['plain']:9.2e} {p_ok:>14} {r['map']:9.2e} {m_ok:>8} "
              f"{r.get('sigma_hat', float('nan')):9.2e} {r['truth_floor']:12.2e} "
              f"{r.get('map_noisy', float('nan')):9.2e}",
              file=out)
    by = {r["sigma"]: r for r in rows}
    if 1e-4 in by and 1e-3 in by:
        g = by[1e-3]["map"] / by[1e-4]["map"]
        margin = by[1e-3]["nominal"] / by[1e-3]["map"]
        print(f"MAP error 1e-4 -> 1e-3: x{g:.1f} (target <= 15); nominal / MAP at 1e-3: {margin:.0f}x (>= 3)", file=out)
    print("* judged on the noisy unseen readings (what `validate` would show)", file=out)


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.8), squeeze=False)
    for ax, (name, rows) in zip(axes[0], results.items()):
        s = np.array([r["sigma"] for r in rows])
        ax.loglog(s, [r["map"] for r in rows], "o-", label="MAP (default)")
        plain = np.array([r["plain"] for r in rows])
        ok = np.array([r["plain_ok"] for r in rows])
        ax.loglog(s, plain, "s--", color="tab:red", label="plain (paper)")
        ax.loglog(s[~ok], plain[~ok], "x", color="black", ms=10, label="plain: check failed")
        ax.loglog(s, [r["truth_floor"] for r in rows], ":", color="gray", label="truth on noisy data")
        ax.loglog(s, [r["nominal"] for r in rows], "-", color="tab:green", lw=0.8, label="nominal")
        ax.set_title(name)
        ax.set_xlabel("reading noise sigma (rad)")
        ax.grid(True, which="both", lw=0.3)
    axes[0][0].set_ylabel("unseen passive-joint RMS (rad)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="paper_rrrs,rrrs_roll,prrs,new:RRP,new:PRR")
    ap.add_argument("--sigmas", default="1e-5,3e-5,1e-4,3e-4,1e-3,3e-3")
    ap.add_argument("--png", default="noise.png")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    sigmas = [float(s) for s in args.sigmas.split(",")]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.robots.split(","):
            robot = build(name, Path(tmp))
            sim = simulate(robot, N_FIT + N_HELD, seed=args.seed)
            readings, truth = sim.readings, sim.actual      # the actual robot in memory, in the nominal mode
            results[name] = sweep(robot, truth, readings, sigmas)
            print_table(name, results[name])
            sys.stdout.flush()
    if args.png:
        plot(results, args.png)
        print(f"\nwrote {args.png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
