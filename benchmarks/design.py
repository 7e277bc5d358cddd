"""Benchmark: the design loop (`enumerate`), its leg IK and its URDF build, beside the previous algorithms.

    python benchmarks/design.py [--repeat 3] [--targets 200]

Prints, in one run, so each figure is a ratio on the same machine under the same load:

* ``python -c "import pinocchio"`` as a fresh process (wall and CPU time of the child);
* ``modular-pkm enumerate --spec SPEC`` on the 32-design spec of issue 24 (``joints: [RRR, PRR,
  RPR, RRP]``, ``axes: [xzy, yyz, zyz, xyx]``, ``link1: [0.25, 0.35]``), cold (an empty cache
  folder) and serial, as a fresh process; its time over ``import pinocchio``'s (target: at most
  25x);
* leg IK per leg type (a working design of each, ``--targets`` leg-end points, half of them
  reachable, no seed, as on the home search's grid):
  ``leg_ik_batch`` (Paden-Kahan for RRR legs whose axes meet, the joint-1 sweep for every
  other leg) beside ``method='dls'``, the damped least squares every non-RRR leg used before;
* a design's URDF built by :func:`modular_pkm.description.urdf_text.urdf_text` beside
  :func:`modular_pkm.design.build.expand_xacro` (xacro, the previous route), for the same text.

Wall-clock best of ``--repeat`` runs and the CPU (process) time, which other processes waiting
for the same cores do not inflate. Asserts only correctness (the same URDF bytes; IK solutions
that put the leg end on the target), never a time.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _machine import describe, timings  # noqa: E402

from modular_pkm import design as D  # noqa: E402
from modular_pkm.description.modules import load_catalogue  # noqa: E402
from modular_pkm.description.urdf_text import urdf_text  # noqa: E402
from modular_pkm.kinematics import ik  # noqa: E402
from modular_pkm.model import poe  # noqa: E402

SPEC = "joints: [RRR, PRR, RPR, RRP]\naxes: [xzy, yyz, zyz, xyx]\nlink1: [0.25, 0.35]\n"


def child(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU (user + system) seconds of a fresh process running ``cmd``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def enumerate_figures(repeat: int) -> None:
    exe = str(Path(sys.executable).with_name("modular-pkm"))
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec32.yaml"
        spec.write_text(SPEC)
        pin_runs, enum_runs = [], []
        for k in range(repeat):     # interleaved, so both see the same load
            pin_runs.append(child([sys.executable, "-c", "import pinocchio"]))
            enum_runs.append(child([exe, "enumerate", "--spec", str(spec), "--cache", f"{tmp}/cache{k}",
                                    "--no-progress", "-o", f"{tmp}/t{k}.md"]))
    pw, pc = min(w for w, _ in pin_runs), min(c for _, c in pin_runs)
    ew, ec = min(w for w, _ in enum_runs), min(c for _, c in enum_runs)
    print(f"import pinocchio (fresh process): {pw:.3f} s wall, {pc:.3f} s CPU (best of {repeat})")
    print(f"enumerate, 32-design spec, cold, serial: {ew:.2f} s wall, {ec:.2f} s CPU (best of {repeat}), "
          f"{ew / 32 * 1e3:.0f} ms a design")
    print(f"  = {ew / pw:.1f}x import pinocchio (wall), {ec / pc:.1f}x (CPU); target: at most 25x")


def ik_figures(targets: int, repeat: int) -> None:
    print(f"\nleg IK, {targets} leg-end points per leg type, half reachable, no seed (solves/s, wall best; CPU)")
    print(f"  {'leg':10s} {'solver':>12s} {'new /s':>12s} {'CPU /s':>12s} {'dls /s':>12s} {'CPU /s':>12s} {'ratio':>7s}")
    for joints, axes in sorted(D.DEFAULT_AXES.items()):
        _, legs = D.build_tree(D.design_assembly(D.LegDesign(joints, axes)))
        L = legs.legs[0]
        rng = np.random.default_rng(0)
        Q = rng.uniform(np.maximum(L.lower, -np.pi), np.minimum(L.upper, np.pi), (targets, L.n))
        X = poe.chain_points(L.chain, Q)
        X[targets // 2:] += rng.normal(0.0, 0.1, (targets - targets // 2, 3))   # half of them: likely out of reach
        # no seed (q = 0), as on the home search's grid of level poses
        new_t, (Qn, okn) = timings(lambda: ik.leg_ik_batch(legs, 0, X), repeat)
        old_t, (_, oko) = timings(lambda: ik.leg_ik_batch(legs, 0, X, method="dls"), repeat)
        err = np.linalg.norm(poe.chain_points(L.chain, Qn[okn]) - X[okn], axis=1)
        assert okn[: targets // 2].mean() > 0.95 and err.max() < 1e-9, (joints, okn.mean(), err.max())
        assert not (oko & ~okn).any(), joints        # what DLS solves, the new solver solves too
        solver = "closed form" if ik.closed_form_geometry(L.chain) is not None else "sweep"
        nw, nc = targets / min(w for w, _ in new_t), targets / min(c for _, c in new_t)
        ow, oc = targets / min(w for w, _ in old_t), targets / min(c for _, c in old_t)
        print(f"  {joints + '/' + axes:10s} {solver:>12s} {nw:12,.0f} {nc:12,.0f} {ow:12,.0f} {oc:12,.0f} {nc / oc:6.1f}x")


def urdf_figures(repeat: int) -> None:
    cat = load_catalogue()
    asm = D.design_assembly(D.LegDesign("PRR", "zxz"))
    new_t, text = timings(lambda: urdf_text(asm, cat), repeat)
    old_t, reference = timings(lambda: D.expand_xacro(asm), repeat)
    assert text == reference
    nw, ow = min(w for w, _ in new_t), min(w for w, _ in old_t)
    print(f"\nURDF of a design (PRR/zxz, {len(text):,} characters, byte-identical): in Python {nw * 1e3:.1f} ms, "
          f"by xacro {ow * 1e3:.0f} ms (wall best of {repeat}): {ow / nw:.0f}x")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--targets", type=int, default=200)
    args = ap.parse_args(argv)
    print(describe())
    enumerate_figures(args.repeat)
    ik_figures(args.targets, args.repeat)
    urdf_figures(args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
