"""Validation: how well a robot predicts measured passive joints from the active ones.

Each pose's passive joints follow from its active joints through the numerical
forward displacement (:func:`modular_pkm.kinematics.forward_displacement_batch`)
and are compared with the readings. Every pose is predicted on its own from
the robot's working mode: a continuation from the home joints to the pose's
active joints, so the answer for a pose never depends on the other poses in
the file, and stays in the machine's assembly mode.
"""
from __future__ import annotations

import numpy as np

from modular_pkm.model.kinematic_model import ModelLike, as_model
from modular_pkm.model.readings import check_measurements
from modular_pkm.support.blas import single_threaded_blas

#: A leg is three 1-DOF joints and a spherical joint (6 DOF), so the platform keeps its 6 DOF
#: and only 6 or more active joints fix it (the forward displacement's premise).
PLATFORM_DOF = 6
SUBSTEP = 0.05          # rad (or m): largest active-joint change per forward-displacement sub-step
MAX_SUBSTEPS = 40


def predict_passive(robot: ModelLike, M: np.ndarray, guesses=None) -> dict:
    """Predict each pose's passive joints from its active joints and compare with the readings.

    Continuation: the active joints walk from the guess (default: the working
    mode's home joints) to each target in steps of at most :data:`SUBSTEP`, each
    forward displacement started from the last (a sweep), so the solution stays
    on the guess's branch instead of jumping to another assembly. Each pose takes
    as many steps as its own walk needs, and memory is linear in the poses.

    Returns {'rms': RMS over the solved poses' passive joints (rad; m if every passive
    joint is prismatic), 'rms_by_type', 'unit', 'failed': count, 'ok', 'errors'}.
    """
    from modular_pkm.kinematics import forward_displacement_batch, home_pose

    model = as_model(robot)
    M = np.asarray(M, dtype=float)
    active = model.active_mask
    if guesses is None:
        guesses = home_pose(model)[1]
    X = np.array(np.broadcast_to(guesses, M.shape), dtype=float)
    start, goal = X[:, active].copy(), M[:, active]
    # each pose takes its own number of sub-steps (its largest active change / SUBSTEP),
    # so one far pose does not make every pose walk in 40 steps; a pose that fails stops
    n_sub = np.clip(np.ceil(np.max(np.abs(goal - start), axis=1, initial=0.0) / SUBSTEP), 1, MAX_SUBSTEPS)
    ok = np.ones(M.shape[0], dtype=bool)
    for k in range(1, int(n_sub.max(initial=1)) + 1):
        rows = np.flatnonzero(ok & (n_sub >= k))
        t = (k / n_sub[rows])[:, None]
        X[rows], _poses, ok[rows] = forward_displacement_batch(model, (1 - t) * start[rows] + t * goal[rows], X[rows])
    err = X[:, ~active] - M[:, ~active]
    revolute = model.revolute_mask[~active]
    by_type = {}
    for cols, unit in ((revolute, "rad"), (~revolute, "m")):
        if cols.any():
            e = err[ok][:, cols]
            by_type[unit] = float(np.sqrt(np.mean(e ** 2))) if e.size else float("nan")
    unit = "rad" if "rad" in by_type else "m"
    return {"rms": by_type.get(unit, float("nan")), "rms_by_type": by_type, "unit": unit,
            "failed": int(np.sum(~ok)), "ok": ok, "errors": err}


@single_threaded_blas()
def validate(robot: ModelLike, measurements, label: str = "measurements") -> dict:
    """How well ``robot`` predicts measured passive joints from the active ones (gauge-free).

    Each pose is predicted from the working mode (:func:`predict_passive`), never
    from its own reading or another pose's: a one-pose file validates as it does
    inside a larger one.
    """
    from modular_pkm.kinematics import with_readings_mode

    M = check_measurements(robot, measurements, label)
    model = as_model(robot)
    n_active = int(np.sum(model.active_mask))
    from modular_pkm.support.errors import UserError

    if n_active < PLATFORM_DOF:   # e.g. two legs of two actuators: any passive joints fit, none are predicted
        raise UserError(f"{model.source}: its {n_active} active joints cannot fix the platform's "
                        f"{PLATFORM_DOF} degrees of freedom, so its passive joints cannot be predicted")
    if n_active == model.active_mask.size:
        raise UserError(f"{model.source}: every joint is active: there are no passive joints to predict")
    robot = with_readings_mode(robot, M)      # a mode only guessed by the search yields to the readings'
    out = predict_passive(robot, M)
    out["n_poses"] = int(M.shape[0])
    return out
