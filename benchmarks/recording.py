"""Benchmark: readings from recorded bags, over noise draws (issue 20).

    python benchmarks/recording.py [--draws 20] [--noise 1e-4] [--candidates 5000]

The paper robot, 50 poses planned (`plan-poses`, criterion I), the Table I actual robot's joints
there (`simulate_at`), the tour `plan-poses --trajectory` writes (2 s dwells), and per draw a
recording at 100 Hz with Gaussian encoder noise on every sample, written as a bag (sqlite3, MCAP,
ROS 1 in turn), read back and averaged (`modular-pkm readings`' code), then calibrated with the
noise of the averaged readings (`--noise from-readings`). Printed per draw and over the draws:
- the import: max |z| and mean z^2 of (imported - simulated) / (std / sqrt n) over the 450 values
  (1 for an unbiased mean with an honest standard error);
- the calibration against the exact one (the simulated readings without noise): the largest
  |difference| / reported (posterior) std over the 66 corrections, and over the draws, per
  correction, the scatter of the imported calibrations divided by the median reported std, the
  MAP posterior's and the identifiable subspace's (1 when the report's uncertainty is what the
  noise does);
- gauge-free: the passive-joint RMS the calibrated model predicts at 30 fresh poses (noise-free
  truth), against the plan's prediction for that noise.
Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from modular_pkm.calibration import calibrate
from modular_pkm.calibration.corrections import correction_values
from modular_pkm.calibration.planning import plan_poses
from modular_pkm.description.modules import configs_dir
from modular_pkm.design.generate import generate
from modular_pkm.experiment.simulation import simulate_at
from modular_pkm.experiment.trajectory import plan_tour, simulated_recording
from modular_pkm.experiment.validation import validate
from modular_pkm.io.recording import pooled_noise, poses_from_joint_states
from modular_pkm.io.rosbag import read_joint_states, write_joint_states
from modular_pkm.kinematics import load_robot, sample_poses

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

STORAGES = ("sqlite3", "mcap", "ros1")
#: the noise the plan's predictions are made for (they scale linearly with it)
PLAN_SIGMA = 1e-4


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--noise", type=float, default=1e-4)
    ap.add_argument("--candidates", type=int, default=5000)
    args = ap.parse_args(argv)
    print(describe())
    warnings.simplefilter("ignore")
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        robot = load_robot(generate(configs_dir() / "paper_rrrs.yaml", tmp / "paper")["urdf"])
        plan = plan_poses(robot, n=50, candidates=args.candidates, sigma=PLAN_SIGMA)
        truth, ok = simulate_at(robot, plan.joints)
        assert ok.all()
        tour = plan_tour(robot, plan.joints)
        want = truth[tour.order]
        exact = calibrate(robot, want)
        x0 = correction_values(exact.report["corrections"])
        _, fresh = sample_poses(robot, 30, seed=11)
        fresh_truth, fresh_ok = simulate_at(robot, fresh)
        print(f"tour: {tour.duration:.0f} s, exact calibration converged {exact.converged}, fresh poses "
              f"{int(fresh_ok.sum())}/30")
        print("draw storage  max|z|  mean z^2  sigma_avg  max|dx|/std  fresh RMS (rad)  predicted")
        xs, stds, idents, zmax, z2, ratio = [], [], [], [], [], []
        for k in range(args.draws):
            t, X = simulated_recording(tour, truth, noise=args.noise, seed=100 + k, t0=1.7e9)
            storage = STORAGES[k % 3]
            bag = write_joint_states(tmp / f"run{k}" if storage != "ros1" else tmp / f"run{k}.bag", t,
                                     robot.joint_names, X, storage=storage)
            avg = poses_from_joint_states(read_joint_states(bag), robot.joint_names, robot.kin.revolute_mask)
            n = avg.samples.min(axis=1)
            z = (avg.mean - want) / (avg.std / np.sqrt(n[:, None]))
            sigma = pooled_noise(n[:, None], avg.std)
            res = calibrate(robot, avg.mean, noise=sigma)
            x = correction_values(res.report["corrections"])
            std = dict(zip(res.uncertainty.parameter_names, res.uncertainty.parameter_std))
            ident = dict(zip(res.uncertainty.parameter_names, res.uncertainty.parameter_std_identifiable))
            dx = max(abs(x[p] - x0[p]) / std[p] for p in x0)
            rms = validate(res.model, fresh_truth[fresh_ok]).rms
            predicted = plan.predicted_passive_rms / PLAN_SIGMA * sigma
            print(f"{k:4d} {storage:8s} {np.abs(z).max():6.2f}  {np.mean(z ** 2):8.3f}  {sigma:9.3g}  "
                  f"{dx:11.2f}  {rms:15.3g}  {predicted:9.3g}")
            xs.append([x[p] for p in x0])
            stds.append([std[p] for p in x0])
            idents.append([ident[p] for p in x0])
            zmax.append(np.abs(z).max())
            z2.append(np.mean(z ** 2))
            ratio.append(rms / predicted)
        scatter = np.std(np.array(xs), axis=0, ddof=1)
        print(f"over {args.draws} draws: import max|z| {max(zmax):.2f}, mean z^2 {np.mean(z2):.3f}; "
              f"fresh RMS / predicted: median {np.median(ratio):.2f}")
        for label, s in (("posterior", stds), ("identifiable", idents)):
            med = np.median(np.array(s), axis=0)
            live = med > 0
            r = scatter[live] / med[live]
            print(f"correction scatter over the draws / reported {label} std ({int(live.sum())} parameters): "
                  f"median {np.median(r):.2f}, 10-90 % {np.percentile(r, 10):.2f}-{np.percentile(r, 90):.2f}")


if __name__ == "__main__":
    main()
