"""Benchmark: end-effector calibration under noise, and whether its reported uncertainty is right.

    python benchmarks/end_effector.py [--draws 50] [--poses 50] [--tracker-poses 40] [--holdout 15]
                                      [--noise 1e-4] [--tracker-noise 5e-5] [--kind point|pose]
                                      [--config paper_rrrs] [--covariance data|posterior]

One actual robot (Table I errors, seed 1) and one tracker placement (simulated with
modular_pkm.experiment.tracker), exact readings at ``--poses`` poses; per draw, fresh Gaussian
encoder noise on every joint and tracker noise on every coordinate; the readings are
self-calibrated (the default MAP fit) and the first tracker poses fit the world -> base
transform, the tool and the scale (modular_pkm.calibration.tool); the last ``--holdout``
tracker poses are predicted. Printed per quantity: the scatter over the draws and the mean
reported standard deviation, and their ratio (1 is right): the tool's held-out position error
against the noise-free truth, the held-out residual against the tracker's readings, and each
identified parameter. Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from modular_pkm.calibration import calibrate
from modular_pkm.calibration.tool import calibrate_tool
from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.experiment.simulation import simulate
from modular_pkm.experiment.tracker import simulate_tracker
from modular_pkm.io.tracker import TrackerData
from modular_pkm.kinematics import load_robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=50)
    ap.add_argument("--poses", type=int, default=50)
    ap.add_argument("--tracker-poses", type=int, default=40)
    ap.add_argument("--holdout", type=int, default=15)
    ap.add_argument("--noise", type=float, default=1e-4)
    ap.add_argument("--tracker-noise", type=float, default=5e-5)
    ap.add_argument("--kind", default="point", choices=["point", "pose"])
    ap.add_argument("--config", default="paper_rrrs")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    robot = load_robot(generate(configs_dir() / f"{args.config}.yaml", tmp / "robot")["urdf"])
    sim = simulate(robot, args.poses, seed=1)
    tr = simulate_tracker(sim, kind=args.kind, noise=0.0, poses=args.tracker_poses, seed=1)
    rot_noise = args.tracker_noise / 0.1
    held = tr.data.poses[-args.holdout:] - 1
    rng = np.random.default_rng(2026)
    rows, t0 = [], time.time()
    for d in range(args.draws):
        Q = sim.readings + rng.normal(0.0, args.noise, sim.readings.shape)
        vals = tr.data.values.copy()
        vals[:, :3] += rng.normal(0.0, args.tracker_noise, (tr.data.n, 3))
        if args.kind == "pose":
            for i in range(tr.data.n):
                R = pin.exp3(rng.normal(0.0, rot_noise, 3)) @ pin.exp3(vals[i, 3:])
                vals[i, 3:] = pin.log3(R)
        data = TrackerData(args.kind, tr.data.poses, vals, args.tracker_noise,
                           rot_noise if args.kind == "pose" else None)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = calibrate(robot, Q)
            tool = calibrate_tool(res, Q, data, holdout=args.holdout)
        err = tool.predict(Q[held])[:, :3] - tr.exact[-args.holdout:, :3]
        h = tool.heldout["position_rms_m"]
        rows.append({"true_err2": float(np.mean(np.sum(err ** 2, axis=1))), "pred": h["predicted_after"],
                     "resid2": h["after"] ** 2, "expected": h["expected_residual"], "before": h["before"],
                     "R": tool.world_to_base[:3, :3], "p": tool.world_to_base[:3, 3], "t": tool.platform_to_tool[:3, 3],
                     "s": tool.scale, "std": tool.parameter_std, "names": tool.parameter_names,
                     "converged": res.converged})
        if d == 0:
            print(f"draw 1 took {time.time() - t0:.1f} s; {tool}")
    n = len(rows)
    print(f"{n} draws, {args.poses} poses ({args.tracker_poses} with the tracker, {args.holdout} of them held out), "
          f"encoder noise {args.noise:g} rad, tracker noise {args.tracker_noise:g} m, {args.kind} target, "
          f"{sum(r['converged'] for r in rows)} self-calibrations converged")
    true_rms = np.sqrt(np.mean([r["true_err2"] for r in rows]))
    pred = np.sqrt(np.mean([r["pred"] ** 2 for r in rows]))
    resid = np.sqrt(np.mean([r["resid2"] for r in rows]))
    expected = np.sqrt(np.mean([r["expected"] ** 2 for r in rows]))
    before = np.sqrt(np.mean([r["before"] ** 2 for r in rows]))
    print(f"held-out tool position error vs truth: RMS {true_rms * 1e6:.1f} um; reported {pred * 1e6:.1f} um; "
          f"ratio scatter/reported {true_rms / pred:.3f}")
    print(f"held-out residual vs tracker readings: RMS {resid * 1e6:.1f} um; expected {expected * 1e6:.1f} um; "
          f"ratio {resid / expected:.3f}; before (nominal mechanism + its own world/tool fit) {before * 1e6:.1f} um")
    from modular_pkm.model.kinematic_model import anchor_distances
    ratio = anchor_distances(sim.actual).sum() / anchor_distances(robot).sum()
    s_all = np.array([r["s"] for r in rows])
    print(f"scale: mean {s_all.mean():.6f} (scatter {s_all.std(ddof=1):.2g}); the actual robot's length ratio "
          f"{ratio:.6f} (what exact readings give): the scale fits the self-calibrated mechanism, whose own "
          "noise bias it takes up")
    names = rows[0]["names"]
    R0 = rows[0]["R"]
    est = np.array([np.concatenate([pin.log3(r["R"] @ R0.T), r["p"], r["t"], [r["s"]]]) for r in rows])
    std = np.array([r["std"] for r in rows])
    cols = [names.index(k) for k in names if not k.startswith("tool_r")]
    print(f"{'parameter':10s} {'scatter':>12s} {'reported':>12s} {'ratio':>7s}")
    for j, c in enumerate(cols):
        if names[c] == "scale" or j < est.shape[1]:
            sc = float(np.std(est[:, j if names[c] != "scale" else -1], ddof=1))
            rep = float(np.sqrt(np.mean(std[:, c] ** 2)))
            print(f"{names[c]:10s} {sc:12.4g} {rep:12.4g} {sc / rep:7.3f}")


if __name__ == "__main__":
    main()
