"""Benchmark: forward displacement and leg IK solves per second, beside the previous algorithms.

    python benchmarks/kinematics.py [--poses 20000] [--repeat 7]

Generates the seed paper's RRRS robot in a temporary folder, samples reachable
poses around home (+-3 cm, +-5 deg) and times, in the same run:

* ``forward_displacement_batch`` from the home pose (held legs: the active
  joints' motion computed once per batch) beside the previous algorithm, kept
  here as :func:`baseline_fd` (Newton on the full-chain leg Jacobians, every
  joint's exponential every step, the branch labelled per row, SVD fit);
* ``leg_ik_batch`` (closed form, only the seed-nearest branch checked) beside
  :func:`baseline_leg_ik` (all four branches polished and checked).

Both baselines run on today's helpers (poe, 3x3 algebra), so they are faster
than the code they replaced was. Targets (issue 12): >= 80,000 FD/s with 100 %
of the poses on the working-mode branch from home, >= 400,000 leg IK/s.
Rates: wall-clock best, median and worst over the repeats, and the best by CPU
(process) time, which other processes waiting for the same cores do not
inflate. Asserts only correctness, never a time.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile

os.environ.setdefault("OMP_NUM_THREADS", "1")          # single core, as the package's hot paths
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _machine import describe, rate_cells, rates, timings  # noqa: E402

from modular_pkm import kinematics as K  # noqa: E402
from modular_pkm.description.modules import configs_dir  # noqa: E402
from modular_pkm.design.generate import generate  # noqa: E402
from modular_pkm.kinematics import forward, ik, load_robot, paden_kahan  # noqa: E402


def baseline_fd(robot, active, guess, max_iter=40, step_cap=0.3):
    """The previous batched forward displacement (same equations, same checks).

    Each Newton step rebuilds every leg's frames from all joint exponentials
    (``distance_jacobian``), solves J_f dq = e with ``np.linalg.solve``; the guess's
    branch signs are computed for each of the m copies of the guess; the platform
    pose comes from the SVD fit. Returns joints (m,N) and ok (m,)."""
    act, pas, _ = K.index_sets(robot)
    m, N = active.shape[0], len(robot.joint_names)
    G = np.array(np.broadcast_to(guess, (m, N)))
    _, Jf0, jacs0, _ = K.distance_jacobian_wrt_passive(robot, G)
    sig0, _, _ = forward._branch_state(robot.kin, jacs0, Jf0)
    X = G.copy()
    X[:, act] = active
    A = robot.anchor_points
    a0 = np.array([np.linalg.norm(A[i] - A[j]) for i, j in robot.kin.anchor_pairs])
    model = robot.kin
    cap = np.where(model.revolute_mask[pas], step_cap, step_cap / 6)
    resid = np.full(m, np.inf)
    live = np.ones(m, dtype=bool)
    for it in range(max_iter + 1):
        idx = np.nonzero(live)[0]
        a, Jf, _, _ = K.distance_jacobian_wrt_passive(robot, X[idx])
        e = a0 - a
        resid[idx] = np.max(np.abs(e), axis=1)
        done = ~(resid[idx] >= K.NEWTON_TOL)
        live[idx[done]] = False
        idx, Jf, e = idx[~done], Jf[~done], e[~done]
        if idx.size == 0 or it == max_iter:
            break
        dq = np.linalg.solve(Jf, e[..., None])[..., 0]
        s = np.max(np.abs(dq) / cap, axis=1)
        X[idx[:, None], pas[None, :]] += dq / np.maximum(s, 1.0)[:, None]
    X, inside = K.wrap_into_limits(X, model.lower, model.upper, model.revolute_mask)
    _, Jf1, jacs1, pts = K.distance_jacobian_wrt_passive(robot, X)
    sig1, folded, singular = forward._branch_state(robot.kin, jacs1, Jf1)
    forward._kabsch(A - A.mean(axis=0), pts - pts.mean(axis=1)[:, None, :])
    ok = (resid < K.SOLVED_TOL) & inside & ~folded.any(axis=1) & ~singular.any(axis=1) & np.all(sig1 == sig0, axis=1)
    return X, ok


def baseline_leg_ik(robot, leg, X, S):
    """The previous batched closed-form leg IK: all four Paden-Kahan branches wrapped,
    polished and checked, then the checked branch nearest the seed."""
    chain = robot.legs[leg].chain
    lo, hi = K.leg_limits(robot, leg)
    B, okb = paden_kahan.closed_form_branches(K.closed_form_geometry(chain), X)
    B, inside = K.wrap_into_limits(B, lo, hi, chain.revolute)
    Bf, err = ik._newton_polish(chain, B.reshape(-1, chain.n), np.repeat(X, 4, axis=0))
    okb &= inside & (err < K.SOLVED_TOL).reshape(-1, 4)
    B = Bf.reshape(-1, 4, chain.n)
    dist = np.where(okb, np.sum((B - S[:, None, :]) ** 2, axis=2), np.inf)
    pick = np.argmin(dist, axis=1)
    rows = np.arange(len(X))
    return B[rows, pick], okb[rows, pick]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    print(describe())
    with tempfile.TemporaryDirectory() as tmp:
        robot = load_robot(generate(configs_dir() / "paper_rrrs.yaml", tmp)["urdf"])
    T0, J0 = K.home_pose(robot)
    # (no collision filter: it changes which poses, not how fast they solve)
    poses, joints = K.sample_poses(robot, args.poses, seed=0, home=(T0, J0), collisions=False)
    m = len(poses)
    P = K.anchors_in_base(robot, poses)
    act, _, _ = K.index_sets(robot)
    A = joints[:, act]
    print(f"robot {robot.name}: {m:,} poses within 3 cm / 5 deg of home (z = {T0[2, 3]:.4f} m), "
          f"{args.repeat} runs (baselines {max(3, args.repeat // 2)})\n")

    t_fd, (X, T, ok) = timings(lambda: K.forward_displacement_batch(robot, A, J0), args.repeat)
    assert np.max(np.abs(T - poses)) < 1e-9 and np.max(np.abs(X - joints)) < 1e-9
    t_fd0, (X0, ok0) = timings(lambda: baseline_fd(robot, A, J0), max(3, args.repeat // 2))
    assert np.max(np.abs(X0 - joints)) < 1e-9

    def leg_ik(solver):
        return [solver(robot, i, P[:, i], joints[:, sl]) for i, sl in enumerate(robot.joint_slices)]

    t_ik, res = timings(lambda: leg_ik(K.leg_ik_batch), args.repeat)
    assert all(o.all() for _, o in res) and all(np.max(np.abs(Q - joints[:, sl])) < 1e-9
                                               for (Q, _), sl in zip(res, robot.joint_slices))
    t_ik0, res0 = timings(lambda: leg_ik(baseline_leg_ik), max(3, args.repeat // 2))
    assert all(o.all() for _, o in res0)
    t_pik, (_, okp) = timings(lambda: K.platform_ik_batch(robot, poses, J0), args.repeat)
    assert okp.all()

    fd, fd0 = rates(m, t_fd), rates(m, t_fd0)
    lik, lik0 = rates(3 * m, t_ik), rates(3 * m, t_ik0)
    rows = [
        ("forward displacement (FD/s)", fd, fd0),
        ("leg IK, closed form (leg IK/s)", lik, lik0),
        ("platform IK, 3 legs (poses/s)", rates(m, t_pik), None),
    ]
    head = f"{'wall best':>10s} {'median':>10s} {'worst':>10s} {'CPU best':>10s}"
    print(f"  {'':31s} {'new':^43s} | {'baseline (previous algorithm)':^43s}".rstrip())
    print(f"  {'':31s} {head} | {head}")
    for name, new, old in rows:
        print(f"  {name:31s} {rate_cells(new)} | {rate_cells(old) if old else ''}".rstrip())
    print(f"\n  forward displacement: {fd['best'] / fd0['best']:.1f}x the baseline (wall best), "
          f"{fd['cpu'] / fd0['cpu']:.1f}x (CPU); {100 * ok.mean():.1f} % of the poses on the working-mode "
          f"branch from home (baseline {100 * ok0.mean():.1f} %); target >= 80,000 FD/s, 100 %")
    print(f"  leg IK: {lik['best'] / lik0['best']:.1f}x the baseline (wall best), {lik['cpu'] / lik0['cpu']:.1f}x (CPU); "
          "target >= 400,000 leg IK/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
