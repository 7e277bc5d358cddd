"""Evaluating one design: does its robot work, and how well?

:func:`assess` says whether a robot works (each leg end moves in space, a home pose within
the joint limits, as many platform DOF as active joints at home, a finite actuation
condition, room for `simulate`'s poses around home); :func:`evaluate` builds a design's
robot in memory (:mod:`modular_pkm.design.build`) and adds the workspace estimate and the
calibration identifiability: one row of the enumeration table.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from modular_pkm.description.assembly import load_config
from modular_pkm.design.build import design_assembly, leg_chains, robot_description, tree_of_description
from modular_pkm.design.capacity import home_loads, workspace_loads
from modular_pkm.design.legs import LegDesign
from modular_pkm.model.kinematic_model import LegSet, LegsLike, ModelLike, anchor_distances, as_legs, as_model
from modular_pkm.model.robot import Robot, RobotTree, configuration, robot_with_model
from modular_pkm.support.blas import single_threaded_blas
from modular_pkm.support.errors import UserError

#: Sampling box around home for the workspace estimate: +-m per base axis, +-deg per rotation axis.
WORKSPACE_BOX = (0.10, 20.0)
#: Poses for the identifiability check (the paper's section 5 uses 50).
IDENT_POSES = 50
#: Home search used for the table: coarser than kinematics.home_pose's default (31 heights,
#: yaw in 10 deg steps) so that a full enumeration stays in minutes.
HOME_SEARCH = {"n_grid": 31, "yaw_deg": tuple(range(-60, 61, 10))}
#: Bump when :func:`evaluate` changes, so cached rows are recomputed.
EVALUATION_VERSION = 8


def leg_dof(robot: LegsLike, leg: int, samples: int = 20, seed: int = 0) -> int:
    """Largest rank of the leg-end Jacobian over random joint values within limits: 3 means
    the leg end can move in space, less means its axes (with the links) confine it."""
    L = as_legs(robot).legs[leg]
    return chain_dof(L.chain, L.lower, L.upper, samples, seed)


def chain_dof(chain, lower, upper, samples: int = 20, seed: int = 0) -> int:
    """:func:`leg_dof` of a POE chain and its joint limits."""
    from modular_pkm.kinematics import leg_end_jacobian_wrt_joints

    rng = np.random.default_rng(seed)
    Q = rng.uniform(np.maximum(lower, -np.pi), np.minimum(upper, np.pi), (samples, chain.n))
    _, J = leg_end_jacobian_wrt_joints(chain, Q)
    return int(np.max(np.linalg.matrix_rank(J, tol=1e-9)))


def _degenerate_leg(legs) -> str:
    """Why the robot cannot work when a leg end cannot move in space, else ''."""
    dof = min(chain_dof(c, lo, hi) for c, lo, hi in legs)
    return "" if dof >= 3 else f"the leg end moves in only {dof} dimension(s): its axes and links are degenerate"


def closure_mobility(robot: Robot, joints, T_BA) -> tuple[int, int]:
    """(rank of the stacked point-closure Jacobian, mobility = nv - rank) from Pinocchio's
    PointAnchorConstraintModels at a closed configuration."""
    model, data = robot.model, robot.data
    q = configuration(robot, joints, T_BA)
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q)
    rows = []
    for cm in robot.constraint_models:
        cd = cm.createData()
        cm.calc(model, data, cd)
        rows.append(cm.jacobian(model, data, cd))
    J = np.vstack(rows)
    rank = int(np.linalg.matrix_rank(J, tol=1e-9 * max(1.0, np.abs(J).max())))
    return rank, model.nv - rank


def workspace_estimate(robot: Robot, home, n: int = 200, seed: int = 0) -> dict:
    """Fraction of platform poses, uniform in the :data:`WORKSPACE_BOX` around home, that every
    leg reaches within its limits (``reachable_fraction``), the fraction of those reached
    without a collision (``collision_free_fraction``,
    :func:`modular_pkm.model.collisions.collision_free`); and the reachable range along each base
    axis and about each platform axis, walking out from home (5 mm / 1 deg steps, up to the box)."""
    from modular_pkm.kinematics import platform_ik_batch, rotvec_to_matrix
    from modular_pkm.kinematics.workspace import box_poses
    from modular_pkm.model.collisions import collision_free

    T0, J0 = home
    dmax, rmax = WORKSPACE_BOX
    T, J, ok = box_poses(robot, n, WORKSPACE_BOX, seed=seed, home=home)
    free = collision_free(robot, J[ok], T[ok]) if ok.any() else np.zeros(0, dtype=bool)

    # walk out from home along each base axis and about each platform axis, both ways: every
    # step of the 12 walks in one IK batch; a walk ends before its first unreachable step
    steps = np.arange(1, 21) / 20.0
    walks = []
    for k in range(3):
        for sign in (-1.0, 1.0):
            P = np.broadcast_to(T0, (steps.size, 4, 4)).copy()
            P[:, k, 3] += sign * steps * dmax
            walks.append(P)
        for sign in (-1.0, 1.0):
            v = np.zeros((steps.size, 3))
            v[:, k] = sign * steps * math.radians(rmax)
            P = np.broadcast_to(T0, (steps.size, 4, 4)).copy()
            P[:, :3, :3] = T0[:3, :3] @ rotvec_to_matrix(v)
            walks.append(P)
    _, good = platform_ik_batch(robot, np.concatenate(walks), J0)
    reach = []
    for g in good.reshape(len(walks), steps.size):
        bad = np.flatnonzero(~g)
        reach.append(steps[bad[0] - 1] if bad.size and bad[0] > 0 else (0.0 if bad.size else 1.0))
    ranges = {}
    for k, axis in enumerate("xyz"):
        d_lo, d_hi, r_lo, r_hi = reach[4 * k: 4 * k + 4]
        ranges[f"d{axis}_m"] = [round(-d_lo * dmax, 4), round(d_hi * dmax, 4)]
        ranges[f"r{axis}_deg"] = [round(-r_lo * rmax, 2), round(r_hi * rmax, 2)]
    return {"reachable_fraction": float(ok.mean()),
            "collision_free_fraction": float(free.mean()) if free.size else 0.0, **ranges}


def identifiability_at(robot: ModelLike, home=None, seed: int = 0) -> dict:
    """Rank of the paper's identification matrix (eq. 27-28, distances unknown) over
    :data:`IDENT_POSES` generic poses of the robot itself (so the model is exact there, as
    at a calibrated model), its size, condition number, and whether scale is observable."""
    from modular_pkm.calibration import RANK_RTOL, SCALE_VISIBILITY_TOL, identifiability, identification_matrix, scale_visibility
    from modular_pkm.kinematics import sample_poses

    model = as_model(robot)
    # generic poses: any reachable ones (near-singular or colliding poses are as good as any for a rank)
    _, J = sample_poses(model, IDENT_POSES, seed=seed, home=home, max_condition=math.inf, collisions=False)
    chains = model.chains
    Qs = [J[:, sl] for sl in model.joint_slices]
    _, A, _ = identification_matrix(chains, Qs, anchor_distances(model))
    ident = identifiability(A, IDENT_POSES, RANK_RTOL)
    return {"rank": ident["rank"], "n_parameters": A.shape[1],
            "condition_number": ident["condition_number"],
            "scale_observable": bool(scale_visibility(chains, Qs) > SCALE_VISIBILITY_TOL)}


def assess(tree: RobotTree, legs: LegSet, home_search: dict | None = None) -> tuple[dict, Robot | None]:
    """Does the robot of ``tree`` and ``legs`` work? Each leg end must move in space (leg
    Jacobian rank 3), a home pose must exist within the joint limits, and at home the platform
    must have as many DOF as there are active joints (closure Jacobian) with a finite
    actuation condition.

    Returns the row and the robot in the working mode found (None when there is none). The
    row has ``assembles``, ``reason`` ('' when it works) and, once home is found,
    ``home_T_BA``, ``home_joints``, ``closure_rank``, ``mobility``, ``actuation_condition``,
    ``collision_free_home``, ``home_collisions`` (the colliding pairs there, 'link/link', by name:
    a table that is the same from run to run) and the loads at home
    (:func:`~modular_pkm.design.capacity.home_loads`: a robot whose own weight needs more than an
    effort limit there does not work).
    A collision does not make the design fail: the table says so and a builder moves modules.
    """
    from modular_pkm.kinematics import actuation_condition, search_home
    from modular_pkm.model.collisions import colliding_pairs, collision_checker

    degenerate = _degenerate_leg((L.chain, L.lower, L.upper) for L in legs.legs)
    if degenerate:
        return {"assembles": False, "reason": degenerate}, None
    try:
        mode = search_home(legs, **(HOME_SEARCH if home_search is None else home_search),
                           collision_free=collision_checker(tree))
        T0, J0 = np.array(mode.home_T_BA), np.array(mode.home_joints)
    except UserError as exc:
        return {"assembles": False, "reason": str(exc).split(": ", 1)[-1]}, None
    robot = robot_with_model(tree, legs.with_mode(mode))

    rank, mobility = closure_mobility(robot, J0, T0)
    hits = colliding_pairs(robot, J0, T0)
    out = {"assembles": True, "reason": "", "home_T_BA": T0.tolist(), "home_joints": J0.tolist(),
           "closure_rank": rank, "mobility": mobility, "actuation_condition": float(actuation_condition(robot, J0)),
           "collision_free_home": not hits, "home_collisions": sorted(f"{a}/{b}" for a, b, _ in hits)}
    out.update(home_loads(robot, (T0, J0)))
    n_active = len(robot.active_names)
    if mobility != n_active:
        out["reason"] = f"platform has {mobility} DOF at home, {n_active} active joints"
    elif not math.isfinite(out["actuation_condition"]):
        out["reason"] = "the actuation Jacobian is singular at home"
    elif not out["home_effort_fraction"] <= 1.0:
        out["reason"] = (f"it cannot hold its own weight at home: {out['home_effort_joint']} needs "
                         f"{out['home_effort_fraction']:.0%} of its effort limit")
    else:
        out["reason"] = simulate_feasibility(robot, (T0, J0))
    return out, robot


#: Poses `simulate` samples by default; :func:`assess` asks for as many, in at most
#: SIMULATE_TRIES batches (simulate allows 50), so a pass here leaves simulate a wide margin.
SIMULATE_POSES, SIMULATE_TRIES = 50, 5


def simulate_feasibility(robot, home) -> str:
    """'' when ``simulate``'s pose sampling works around ``home`` (:data:`SIMULATE_POSES`
    reachable, well-conditioned, collision-free poses within the joint limits), else why not:
    the check that makes `new` and `simulate` agree (stricter than simulate, never looser)."""
    from modular_pkm.kinematics import sample_poses

    try:
        sample_poses(robot, SIMULATE_POSES, seed=0, home=home, max_tries=SIMULATE_TRIES)
    except UserError as exc:
        return "simulate's pose sampling fails: " + str(exc).split(": ", 1)[-1]
    return ""


@single_threaded_blas()
def evaluate(design_or_config, *, seed: int = 0, library=None) -> dict:
    """Build one design's robot (a :class:`~modular_pkm.design.legs.LegDesign`, or a
    configuration file) in memory and say whether and how well it works.

    Returns a table row: ``assembles`` (a home pose exists within the joint limits),
    ``reason`` when it does not, ``mobility`` (platform DOF at home from the closure
    Jacobian; 6 expected), ``actuation_condition``, the workspace estimate, the payload
    capacity and platform speed over it (:func:`~modular_pkm.design.capacity.workspace_loads`)
    and the calibration identifiability. ``library``: a module library folder (default the installed one).
    """
    if isinstance(design_or_config, LegDesign):
        design = design_or_config
        assembly = design_assembly(design, library)
        row: dict = {"design": design.name, "joints": design.joints, "axes": design.arrangement()}
        if design.sizes():
            row["sizes"] = {k: list(v) if isinstance(v, tuple) else v for k, v in design.sizes().items()}
    else:
        assembly = load_config(Path(design_or_config), library)
        row = {"design": Path(design_or_config).stem, "joints": "", "axes": ""}
    # cheapest first: a leg that cannot move its end in space fails before the robot is built
    urdf, side = robot_description(assembly, library)
    degenerate = _degenerate_leg(leg_chains(urdf, side))
    if degenerate:
        row.update(assembles=False, reason=degenerate)
        return row
    tree, legs = tree_of_description(assembly, urdf, side)
    verdict, robot = assess(tree, legs)     # the table's (coarser) home search: HOME_SEARCH
    row.update(verdict)
    if robot is None or row["reason"]:      # a failed design gets no workspace estimate
        return row
    home = (np.array(row["home_T_BA"]), np.array(row["home_joints"]))
    row.update(workspace_estimate(robot, home, seed=seed))
    row.update(workspace_loads(robot, home, WORKSPACE_BOX, seed=seed))
    try:
        row.update(identifiability_at(robot, home, seed=seed))
    except UserError as exc:
        row["reason"] = (row["reason"] + "; " if row["reason"] else "") + "identifiability: " + str(exc).split(": ", 1)[-1]
    return row

