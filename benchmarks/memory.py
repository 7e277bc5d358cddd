"""Benchmark: calibration memory and time against the pose count, streamed and dense.

    python benchmarks/memory.py [--poses 5000,50000] [--rows 1000000] [--dense-up-to 50000]

The seed paper's RRRS robot with Table I errors; readings simulated once (1e-4 rad noise), a
million-row file made of the noise-free simulated joints repeated with fresh noise each time.

* ``calibrate()`` in this process: peak traced memory (tracemalloc) and wall time of the streamed
  route (the default beyond ``STREAM_POSES``, :mod:`modular_pkm.calibration.pose_rows`) and of the
  previous, dense route (every row kept: ``STREAM_POSES`` set beyond the pose count), as ratios;
* the ``calibrate`` command on a CSV of that many rows, as a fresh process: wall time and maximum
  resident set size (``resource.getrusage`` of that child, from a small launcher process), beside ``python -c "import pinocchio"``;
  the dense route's command (``STREAM_POSES`` patched in a wrapper) up to ``--dense-up-to`` rows
  (the million rows dense would need ~13 GB).

Targets (issue 24): ``calibrate()`` at 50,000 poses under 150 MB, the command under 300 MB RSS; a
1,000,000-row CSV calibrated within 1 GB. Figures only; not a timed test.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from _machine import describe

DENSE = "import sys; from modular_pkm.calibration import pose_rows; pose_rows.STREAM_POSES = 10 ** 12; " \
        "from modular_pkm.cli.app import main; sys.argv[0] = 'modular-pkm'; main()"


#: a small Python process that runs ARGS and prints its children's max RSS (KiB) and the exit code:
#: a child forked from this (large) process would count this process's pages in its own maximum
LAUNCHER = ("import resource, subprocess, sys; "
            "code = subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode; "
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, code)")


def child(args: list[str]) -> tuple[float, float, int]:
    """(wall s, max RSS MB, exit code) of ``python ARGS`` as a fresh process: its
    ``resource.getrusage(RUSAGE_CHILDREN)`` seen from a small launcher process."""
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", LAUNCHER, sys.executable, *args], capture_output=True, text=True,
                         check=True).stdout.split()
    return time.perf_counter() - t, int(out[0]) / 1024.0, int(out[1])


def traced(fn):
    """(wall s, peak traced MB, result) of ``fn()``."""
    tracemalloc.start()
    t = time.perf_counter()
    out = fn()
    wall = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    return wall, peak, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", default="5000,50000")
    ap.add_argument("--rows", type=int, default=1_000_000, help="rows of the big CSV (0: skip)")
    ap.add_argument("--dense-up-to", type=int, default=50_000)
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.poses.split(",")]
    print(describe())

    import modular_pkm as mp
    from modular_pkm.calibration import pose_rows
    from modular_pkm.description.modules import configs_dir
    from modular_pkm.design.generate import generate

    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        urdf = generate(configs_dir() / "paper_rrrs.yaml", scratch / "robot")["urdf"]
        robot = mp.load_robot(urdf)
        t = time.perf_counter()
        sim = mp.simulate(robot, max(sizes), seed=0, progress=False)
        print(f"simulated {max(sizes)} poses in {time.perf_counter() - t:.1f} s")
        rng = np.random.default_rng(1)
        readings = sim.actual_joints + rng.normal(0.0, 1e-4, sim.actual_joints.shape)
        mp.calibrate(robot, readings[:60])            # warm: imports, per-robot caches

        print("\ncalibrate() in this process (1e-4 rad noise): streamed vs dense (the previous route)")
        print(f"  {'poses':>8s} {'streamed':>22s} {'dense':>22s} {'memory':>8s} {'time':>7s}")
        stream_poses = pose_rows.STREAM_POSES
        for n in sizes:
            M = readings[:n]
            ts, ms, rs = traced(lambda: mp.calibrate(robot, M))
            pose_rows.STREAM_POSES = 10 ** 12
            try:
                td, md, rd = traced(lambda: mp.calibrate(robot, M))
            finally:
                pose_rows.STREAM_POSES = stream_poses
            same = abs(rs.rms - rd.rms) <= 1e-9 * rd.rms
            print(f"  {n:8d} {ms:9.1f} MB {ts:8.2f} s {md:9.1f} MB {td:8.2f} s {ms / md:7.2f}x {ts / td:6.2f}x"
                  f"  RMS {rs.rms:.6e} / {rd.rms:.6e} m{'' if same else ' DIFFERENT'}")
        print(f"  (streamed beyond {stream_poses} poses; below, both routes are the dense one)")

        print("\nthe calibrate command, a fresh process (wall, max RSS)")
        wall, rss, _ = child(["-c", "import pinocchio"])
        name = 'python -c "import pinocchio"'
        print(f"  {name:<58s} {wall:6.1f} s {rss:7.0f} MB")
        csvs = [(n, readings[:n]) for n in sizes]
        if args.rows:
            reps = -(-args.rows // len(sim.actual_joints))
            big = np.concatenate([sim.actual_joints + rng.normal(0.0, 1e-4, sim.actual_joints.shape)
                                  for _ in range(reps)])[:args.rows]
            csvs.append((args.rows, big))
        for n, M in csvs:
            csv = scratch / f"m{n}.csv"
            t = time.perf_counter()
            mp.write_readings(csv, robot, M)
            wrote = time.perf_counter() - t
            out = ["calibrate", str(urdf), str(csv), "-o", str(scratch / f"c{n}.urdf"), "--report",
                   str(scratch / f"c{n}.json")]
            wall, rss, code = child(["-m", "modular_pkm.cli", *out])
            line = f"  calibrate, {n:>9,d} rows ({csv.stat().st_size / 1e6:.0f} MB CSV, written in {wrote:.0f} s)"
            print(f"{line:<60s} {wall:6.1f} s {rss:7.0f} MB  exit {code}  streamed")
            if n <= args.dense_up_to:
                wall_d, rss_d, code_d = child(["-c", DENSE, *out, "--force"])
                print(f"{'':<60s} {wall_d:6.1f} s {rss_d:7.0f} MB  exit {code_d}  dense: memory {rss / rss_d:.2f}x, "
                      f"time {wall / wall_d:.2f}x")
    print("targets: calibrate() at 50,000 poses < 150 MB; the command < 300 MB; 1,000,000 rows within 1 GB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
