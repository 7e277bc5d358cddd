"""Benchmark: how long a user waits for a command, and its peak memory, beside `import pinocchio`.

    python benchmarks/commands.py [--repeat 5] [--large 5000]

Generates the seed paper's RRRS robot and simulated readings (Table I errors)
in a temporary folder, then runs each command as a fresh process, ``--repeat``
times, recording wall time and peak resident memory (``wait4`` rusage of that
child). Targets (issue 12):

* ``calibrate`` on 50 poses <= 2x ``python -c "import pinocchio"``, of the freshly
  generated robot and of the calibrated one (both sidecars carry the ``working_mode``,
  so neither searches the home; an older sidecar without one costs a search, ~0.1 s);
* ``modular-pkm --help`` <= 0.15 s;
* ``validate`` on 5,000 poses <= 2x the 50-pose command and <= 400 MB peak
  (likewise ``calibrate --holdout`` predicting 4,950 held-out poses).

Times are best (median, worst) over the repeats: the machine may be shared,
the best is what it gives unloaded; ratios are best over best. CPU best is the
child's user + system time, all its threads (OpenBLAS's worker threads spin at
``import numpy``, so it can exceed the wall time; no ratio is taken of it). Peak memory is GNU time's maximum resident set size. Figures only,
never asserted in a test.

The commands run with a bytecode cache (``PYTHONPYCACHEPREFIX`` in the temporary
folder, filled by the warm-up run), as an installed package has its ``.pyc``
files; an environment with ``PYTHONDONTWRITEBYTECODE`` set would otherwise
recompile modular-pkm's ~70 modules in every run (~80 ms) while numpy and
Pinocchio, compiled at install, would not. The last line times that case
(``PYTHONDONTWRITEBYTECODE=1``, no cache prefix: a source tree without
``__pycache__`` folders compiles every run).
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import describe

TIME = shutil.which("time", path="/usr/bin:/bin")


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(cmd, scratch: Path, env=None) -> tuple[float, float, float]:
    """Wall time (s), CPU time (s: user + system, all threads) and peak RSS (MB) of one
    run of ``cmd`` (output discarded).

    The peak comes from GNU time (``%M``): a child forked from this Python process
    would count this process's pages in its own maximum before its exec."""
    report = scratch / "time.txt"
    wrapped = [TIME, "-f", "%M", "-o", str(report)] + cmd if TIME else cmd
    cpu, t = _children_cpu(), time.perf_counter()
    p = subprocess.run(wrapped, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    wall, cpu = time.perf_counter() - t, _children_cpu() - cpu
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()}")
    rss = float(report.read_text().split()[-1]) / 1024.0 if TIME else float("nan")
    return wall, cpu, rss


def measure(cmd, repeat: int, scratch: Path, env=None) -> dict:
    run(cmd, scratch, env)                      # warm the file cache (and the bytecode cache)
    runs = [run(cmd, scratch, env) for _ in range(repeat)]
    walls = sorted(w for w, _, _ in runs)
    return {"best": walls[0], "median": statistics.median(walls), "worst": walls[-1],
            "cpu": min(c for _, c, _ in runs), "rss": max(r for _, _, r in runs)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--large", type=int, default=5000, help="poses of the large validate / hold-out runs")
    args = ap.parse_args(argv)
    exe = shutil.which("modular-pkm")
    cli = [exe] if exe else [sys.executable, "-m", "modular_pkm.cli"]
    with tempfile.TemporaryDirectory(prefix="modular-pkm-bench-") as tmp:
        tmp = Path(tmp)
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")
        # the inputs come from the commands themselves, so this process stays small
        urdf = tmp / "robot" / "robot.urdf"
        large, small = tmp / f"m{args.large}.csv", tmp / "m50.csv"
        run(cli + ["generate", "paper_rrrs", "-o", str(urdf.parent)], tmp)
        run(cli + ["simulate", str(urdf), "--poses", str(args.large), "--errors", "table1", "-o", str(large)], tmp)
        small.write_text("".join(large.read_text().splitlines(keepends=True)[:51]))
        out = tmp / "out"
        out.mkdir()
        cal = ["calibrate", urdf, None, "-o", out / "cal.urdf", "--report", out / "report.json"]
        cases = [
            ("python -c 'import pinocchio'", [sys.executable, "-c", "import pinocchio"]),
            ("modular-pkm --help", cli + ["--help"]),
            ("calibrate, 50 poses", cli + [a if a is not None else small for a in cal]),
            # the calibrated robot, read back (its sidecar's working mode, its own frames)
            ("calibrate, 50 poses, calibrated robot", cli + ["calibrate", out / "cal.urdf", small, "-o", out / "cal2.urdf",
                                                            "--report", out / "report2.json"]),
            ("validate, 50 poses", cli + ["validate", urdf, small]),
            (f"validate, {args.large:,} poses", cli + ["validate", urdf, large]),
            (f"calibrate, 50 + {args.large - 50:,} held out",
             cli + [a if a is not None else large for a in cal] + ["--holdout", str(args.large - 50)]),
        ]
        res = {name: measure([str(c) for c in cmd], args.repeat, tmp, env) for name, cmd in cases}
        # for comparison: as run where bytecode is never written (no PYTHONPYCACHEPREFIX)
        name = "calibrate 50, PYTHONDONTWRITEBYTECODE"
        nocache = {k: v for k, v in env.items() if k != "PYTHONPYCACHEPREFIX"}
        res[name] = measure([str(c) for c in cases[2][1]], args.repeat, tmp, {**nocache, "PYTHONDONTWRITEBYTECODE": "1"})
        cases.append((name, cases[2][1]))

    print(describe())
    names = [n for n, _ in cases]
    pin, helpt, cal50, cal50m, val50, valN, holdN = (res[n] for n in names[:7])
    print(f"\n{args.large:,} simulated poses of the paper RRRS robot (Table I errors); {args.repeat} runs each\n")
    print(f"  {'command':38s} {'best':>8s} {'median':>8s} {'worst':>8s} {'CPU best':>9s} {'peak RSS':>10s}")
    for n in names:
        r = res[n]
        print(f"  {n:38s} {r['best']:7.3f}s {r['median']:7.3f}s {r['worst']:7.3f}s {r['cpu']:8.3f}s "
              f"{r['rss']:7.0f} MB")
    print()
    print(f"  calibrate 50 / import pinocchio:        {cal50['best'] / pin['best']:5.2f}x   (target <= 2); "
          f"{cal50m['best'] / pin['best']:.2f}x of the calibrated robot")
    print(f"  --help:                                 {helpt['best']:5.3f} s  (target <= 0.15 s)")
    print(f"  validate {args.large:,} / validate 50:         {valN['best'] / val50['best']:5.2f}x   (target <= 2), "
          f"peak {valN['rss']:.0f} MB (target <= 400 MB)")
    print(f"  calibrate --holdout {args.large - 50:,} / calibrate 50: {holdN['best'] / cal50['best']:5.2f}x,  "
          f"peak {holdN['rss']:.0f} MB (target <= 400 MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
