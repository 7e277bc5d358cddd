"""Validation: how well a robot predicts measured passive joints from the active ones.

Each pose's passive joints follow from its active joints through the numerical
forward displacement (:func:`modular_pkm.kinematics.forward_displacement_batch`)
and are compared with the readings.
"""
from __future__ import annotations

import numpy as np

from .blas import single_threaded_blas
from .calibration.readings import check_measurements

SUBSTEP = 0.05          # rad (or m): largest active-joint change per forward-displacement sub-step
MAX_SUBSTEPS = 40


def nearest_guesses(robot, pool: np.ndarray, targets: np.ndarray, exclude_self: bool = False,
                    chunk_bytes: int = 2 ** 20) -> np.ndarray:
    """For each target pose, the pool pose (full joint vector) nearest in active joints.

    A forward displacement started there stays on the machine's assembly branch
    (as a sweep starts each pose from the previous one).  With
    ``exclude_self`` (pool is targets) a pose never starts from its own reading.
    The targets go in chunks of at most ``chunk_bytes`` of distances, so memory
    stays linear in the number of poses (5,000 poses took 2.8 GB as one matrix);
    the squared distance |t - p|^2 = |t|^2 - 2 t.p + |p|^2 is one matrix product
    per chunk. Small chunks are also the fastest (measured: 1 MB chunks 0.13-0.18 s
    for 5,000 poses, 32 MB chunks 0.37-0.46 s: fresh pages cost more than the sums).
    """
    act = robot.active_mask
    P, T = pool[:, act], targets[:, act]
    pp = np.sum(P * P, axis=1)
    step = max(1, chunk_bytes // (8 * max(1, len(P))))
    nearest = np.empty(len(T), dtype=int)
    for s in range(0, len(T), step):
        t = T[s:s + step]
        D = pp[None, :] - 2.0 * (t @ P.T)           # |t|^2 is the same along a row: left out
        if exclude_self:
            D[np.arange(len(t)), np.arange(s, s + len(t))] = np.inf
        nearest[s:s + step] = np.argmin(D, axis=1)
    return pool[nearest]


def predict_passive(robot, M: np.ndarray, guesses=None) -> dict:
    """Predict each pose's passive joints from its active joints through the numerical forward
    displacement (``kinematics.forward_displacement_batch``) and compare with the readings.

    Returns {'rms': RMS over the solved poses' passive joints (rad; m if every passive
    joint is prismatic), 'rms_by_type', 'unit', 'failed': count, 'ok', 'errors'}.
    """
    from .kinematics import forward_displacement_batch

    M = np.asarray(M, dtype=float)
    active = robot.active_mask
    types = np.array([t for leg in robot.legs for t in leg.chain.joint_types])
    if guesses is None:
        joints, _poses, ok = forward_displacement_batch(robot, M[:, active], None)
    else:
        # continuation: walk the active joints from the guess pose to the target in small
        # steps, each forward displacement started from the last (a sweep), so the solution
        # stays on the guess's branch instead of jumping to another assembly
        # each pose takes its own number of sub-steps (its largest active change / SUBSTEP),
        # so one far pose does not make every pose walk in 40 steps; a pose that fails stops
        X = np.array(np.broadcast_to(guesses, M.shape), dtype=float)
        start, goal = X[:, active].copy(), M[:, active]
        n_sub = np.clip(np.ceil(np.max(np.abs(goal - start), axis=1, initial=0.0) / SUBSTEP), 1, MAX_SUBSTEPS)
        ok = np.ones(M.shape[0], dtype=bool)
        for k in range(1, int(n_sub.max(initial=1)) + 1):
            rows = np.flatnonzero(ok & (n_sub >= k))
            t = (k / n_sub[rows])[:, None]
            X[rows], _poses, ok_t = forward_displacement_batch(robot, (1 - t) * start[rows] + t * goal[rows], X[rows])
            ok[rows] = ok_t
        joints = X
    err = np.asarray(joints)[:, ~active] - M[:, ~active]
    ok = np.asarray(ok, dtype=bool)
    ptypes = types[~active]
    by_type = {}
    for t, unit in (("revolute", "rad"), ("prismatic", "m")):
        cols = ptypes == t
        if cols.any():
            e = err[ok][:, cols]
            by_type[unit] = float(np.sqrt(np.mean(e ** 2))) if e.size else float("nan")
    unit = "rad" if "rad" in by_type else "m"
    return {"rms": by_type.get(unit, float("nan")), "rms_by_type": by_type, "unit": unit,
            "failed": int(np.sum(~ok)), "ok": ok, "errors": err}


@single_threaded_blas()
def validate(robot, measurements, label: str = "measurements") -> dict:
    """How well ``robot`` predicts measured passive joints from the active ones (gauge-free).

    Each pose is started from the nearest *other* measured pose (in active
    joints), never from its own reading; a single pose starts from home.
    """
    M = check_measurements(robot, measurements, label)
    guesses = nearest_guesses(robot, M, M, exclude_self=True) if M.shape[0] > 1 else None
    out = predict_passive(robot, M, guesses)
    out["n_poses"] = int(M.shape[0])
    return out
