"""Validation: how well a robot predicts measured passive joints from the active ones.

Each pose's passive joints follow from its active joints through the numerical
forward displacement (:func:`modular_pkm.kinematics.forward_displacement_batch`)
and are compared with the readings.
"""
from __future__ import annotations

import math

import numpy as np

from .calibration.readings import check_measurements

SUBSTEP = 0.05          # rad (or m): largest active-joint change per forward-displacement sub-step
MAX_SUBSTEPS = 40


def nearest_guesses(robot, pool: np.ndarray, targets: np.ndarray, exclude_self: bool = False) -> np.ndarray:
    """For each target pose, the pool pose (full joint vector) nearest in active joints.

    A forward displacement started there stays on the machine's assembly branch
    (as a sweep starts each pose from the previous one).  With
    ``exclude_self`` (pool is targets) a pose never starts from its own reading.
    """
    act = robot.active_mask
    D = np.linalg.norm(targets[:, None, act] - pool[None, :, act], axis=2)
    if exclude_self:
        np.fill_diagonal(D, np.inf)
    return pool[np.argmin(D, axis=1)]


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
        X = np.array(np.broadcast_to(guesses, M.shape), dtype=float)
        start, goal = X[:, active].copy(), M[:, active]
        n_sub = int(min(MAX_SUBSTEPS, max(1, math.ceil(np.max(np.abs(goal - start), initial=0.0) / SUBSTEP))))
        ok = np.ones(M.shape[0], dtype=bool)
        for t in np.linspace(0.0, 1.0, n_sub + 1)[1:]:
            X, _poses, ok_t = forward_displacement_batch(robot, (1 - t) * start + t * goal, X)
            ok &= ok_t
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
