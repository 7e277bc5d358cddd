"""Designing leg configurations: leg templates for any R/P joint string, enumeration.

A *leg design* is the string of its three 1-DOF joints before the spherical
joint (``R`` revolute, ``P`` prismatic; the first two active, the third
passive, as in the seed paper) and the direction of each joint axis at q = 0
in the leg's mount frame (``x`` radial, towards the centre; ``y`` tangential;
``z`` vertical). So ``RRR/xzy`` is the paper's leg: a radial first axis, a
vertical second axis at the top of the first link, a tangential third.

Every design uses the same skeleton, so that designs differ only by their
joints: joint 1 on the mount, a vertical link of ``link1`` m to joint 2, a
radial link of ``link2`` m to joint 3, a radial link of ``link3`` m to the
spherical joint. :func:`leg_template` turns a design into the modules of a
configuration (see :mod:`modular_pkm.description.assembly`); :func:`evaluate` builds the
robot and says whether it works.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from modular_pkm.support.blas import single_threaded_blas
from modular_pkm.support.errors import UserError

if TYPE_CHECKING:
    from modular_pkm.model.kinematic_model import LegSet, LegsLike, ModelLike
    from modular_pkm.model.robot import Robot, RobotTree

#: Rotation taking a module's +z to each mount-frame direction.
_AXIS_ROTATIONS = {
    "x": pin.rpy.rpyToMatrix(0.0, math.pi / 2, 0.0),   # z -> x
    "y": pin.rpy.rpyToMatrix(-math.pi / 2, 0.0, 0.0),  # z -> y
    "z": np.eye(3),
}
_AXIS_VECTORS = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


@dataclass(frozen=True)
class LegDesign:
    """Joint types (e.g. ``"PRR"``), axis directions at q = 0 (e.g. ``"zyz"``) and the sizes:
    link lengths and prismatic stroke (m), leg mount and platform anchor circle radii (m),
    and the rotary cubes of joints 1 and 2 (default: the catalogue's biggest, then the next)."""

    joints: str
    axes: str
    link1: float = 0.30
    link2: float = 0.12
    link3: float = 0.25
    stroke: float = 0.30
    mount_radius: float = 0.5
    platform_radius: float = 0.41
    rotary_models: tuple[str, ...] = ()

    def __post_init__(self):
        if len(self.joints) != 3 or set(self.joints) - set("RP"):
            raise UserError(f"leg type '{self.joints}': give three joints, each R or P (e.g. RRR, PRR)")
        if len(self.axes) != 3 or set(self.axes) - set("xyz"):
            raise UserError(f"axes '{self.axes}': give three axis letters from x, y, z (e.g. xzy)")
        for f in ("link1", "link2", "link3", "stroke", "mount_radius", "platform_radius"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v < 100):
                raise UserError(f"{f} {v!r}: give a length in metres, above 0")
        object.__setattr__(self, "rotary_models", tuple(str(m) for m in self.rotary_models))

    def sizes(self) -> dict:
        """The sizes that differ from the defaults (empty for the standard skeleton)."""
        default = LegDesign(self.joints, self.axes)
        return {f: getattr(self, f) for f in ("link1", "link2", "link3", "stroke", "mount_radius",
                                               "platform_radius", "rotary_models")
                if getattr(self, f) != getattr(default, f)}

    @property
    def name(self) -> str:
        sizes = self.sizes()
        extra = " ".join(f"{k}={'+'.join(v) if isinstance(v, tuple) else f'{v:g}'}" for k, v in sizes.items())
        return f"{self.joints}/{self.axes}" + (f" {extra}" if extra else "")

    @property
    def slug(self) -> str:
        """A file-name-safe name (sizes other than the defaults as a short hash)."""
        import hashlib

        base = f"{self.joints.lower()}_{self.axes}"
        sizes = self.sizes()
        return base + ("_" + hashlib.sha256(repr(sorted(sizes.items())).encode()).hexdigest()[:8] if sizes else "")

    def arrangement(self) -> str:
        """The axis relations in words: 'x | z ⊥ ...' as parallel (||) / perpendicular (⊥)."""
        rel = ["||" if a == b else "⊥" for a, b in zip(self.axes, self.axes[1:])]
        return f"{self.axes[0]} {rel[0]} {self.axes[1]} {rel[1]} {self.axes[2]}"


def catalogue_joint_letters(catalogue: dict) -> str:
    """Which joint kinds a catalogue can build: R needs rotary actuators and a passive
    rotary or pivot joint, P a linear actuator (also used unpowered as a passive P)."""
    letters = ""
    passive = catalogue.get("passive_joints") or {}
    if catalogue.get("rotary_actuators") and ("rotary" in passive or "pivot" in passive):
        letters += "R"
    if catalogue.get("linear_actuators"):
        letters += "P"
    return letters


def all_designs(joint_letters: str = "RP") -> list[LegDesign]:
    """Every leg type over ``joint_letters`` times every axis arrangement (27 per type)."""
    letters = sorted(set(joint_letters.upper()))
    if not letters or set(letters) - set("RP"):
        raise UserError(f"joint letters '{joint_letters}': use the letters R and/or P")
    return [LegDesign("".join(j), "".join(a))
            for j in itertools.product(letters, repeat=3)
            for a in itertools.product("xyz", repeat=3)]


# ---------------------------------------------------------------- design space

#: Most designs one spec may ask for.
MAX_SPEC_DESIGNS = 100_000
#: Spec keys that take lengths (m): a number, a list of numbers or {min, max, n}.
SPEC_LENGTHS = ("link1", "link2", "link3", "stroke", "mount_radius", "platform_radius")


def _spec_values(value, where: str) -> list[float]:
    """A spec entry as a list of lengths: ``0.3``, ``[0.25, 0.3]`` or ``{min: 0.2, max: 0.3, n: 3}``."""
    def number(v):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v < 100):
            raise UserError(f"{where}: expected lengths in metres above 0, got {v!r}")
        return float(v)

    if isinstance(value, dict):
        if set(value) != {"min", "max", "n"}:
            raise UserError(f"{where}: a range is {{min: A, max: B, n: COUNT}}, got keys {sorted(value)}")
        lo, hi, n = number(value["min"]), number(value["max"]), value["n"]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 1000 or hi < lo:
            raise UserError(f"{where}: need min <= max and n a whole number from 1 to 1000")
        return [round(float(x), 12) for x in np.linspace(lo, hi, n)] if n > 1 else [lo]
    if isinstance(value, list):
        if not value:
            raise UserError(f"{where}: empty list")
        return [number(v) for v in value]
    return [number(value)]


def load_spec(path) -> dict:
    """Read an enumeration spec (YAML): the design space as lists and ranges.

    Keys (all optional): ``joints`` (leg types like [RRR, PRR], or letters "RP";
    default all the catalogue builds), ``axes`` (list of arrangements like xzy;
    default all 27), the lengths :data:`SPEC_LENGTHS` (a number, a list, or
    ``{min, max, n}``), ``rotary_models`` (a list of [joint-1 model, joint-2 model]
    pairs). The designs are every combination.
    """
    from pathlib import Path

    from modular_pkm.io.safe_yaml import load_yaml_file
    from modular_pkm.support.errors import ConfigError

    path = Path(path)
    spec = load_yaml_file(path, ConfigError)   # bounded aliases, at most 1 MB, regular files only
    if spec is None:
        spec = {}
    if not isinstance(spec, dict):
        raise UserError(f"{path}: expected a mapping of design-space keys")
    known = {"joints", "axes", "rotary_models", *SPEC_LENGTHS}
    unknown = set(spec) - known
    if unknown:
        raise UserError(f"{path}: unknown key '{sorted(map(str, unknown))[0]}' (known: {', '.join(sorted(known))})")
    out: dict = {}
    joints = spec.get("joints", "RP")
    if isinstance(joints, str):
        out["joints"] = None if set(joints.upper()) <= set("RP") and len(joints) <= 2 else [joints]
        out["letters"] = joints.upper()
    else:
        out["joints"] = [str(j).upper() for j in (joints if isinstance(joints, list) else [joints])]
        for j in out["joints"]:
            if len(j) != 3 or set(j) - set("RP"):
                raise UserError(f"{path}: joints: leg type '{j}': give three joints, each R or P (e.g. RRR, PRR)")
    axes = spec.get("axes")
    out["axes"] = None if axes is None else [str(a) for a in (axes if isinstance(axes, list) else [axes])]
    for a in out["axes"] or []:
        if len(a) != 3 or set(a) - set("xyz"):
            raise UserError(f"{path}: axes '{a}': give three axis letters from x, y, z (e.g. xzy)")
    for key in SPEC_LENGTHS:
        out[key] = _spec_values(spec[key], f"{path}: {key}") if key in spec else [getattr(LegDesign("RRR", "xyz"), key)]
    models = spec.get("rotary_models")
    if models is None:
        out["rotary_models"] = [()]
    elif isinstance(models, list) and all(isinstance(m, list) and 1 <= len(m) <= 2 for m in models) and models:
        out["rotary_models"] = [tuple(str(x) for x in m) for m in models]
    else:
        raise UserError(f"{path}: rotary_models: a list of [joint-1 model, joint-2 model] pairs, e.g. [[PR110, PR90]]")
    out["path"] = str(path)
    return out


def design_space(spec: dict, joint_letters: str = "RP") -> list[LegDesign]:
    """Every design a spec (:func:`load_spec`) asks for, restricted to ``joint_letters``."""
    letters = set(joint_letters.upper())
    if spec.get("joints") is None:
        allowed = set(spec.get("letters", "RP")) & letters
        types = ["".join(j) for j in itertools.product(sorted(allowed), repeat=3)]
    else:
        types = [j for j in spec["joints"] if set(j) <= letters]
    axes = spec["axes"] or ["".join(a) for a in itertools.product("xyz", repeat=3)]
    sizes = [spec[k] for k in SPEC_LENGTHS] + [spec["rotary_models"]]
    count = len(types) * len(axes) * math.prod(len(v) for v in sizes)
    if count > MAX_SPEC_DESIGNS:
        raise UserError(f"{spec.get('path', 'spec')}: {count} designs, more than {MAX_SPEC_DESIGNS}; narrow the ranges")
    out = []
    for j, a in itertools.product(types, axes):
        for combo in itertools.product(*sizes):
            out.append(LegDesign(j, a, *combo))   # LegDesign checks the types and axes
    return out


def _rpy_deg(R: np.ndarray) -> list[float]:
    """URDF rpy (degrees) of a rotation, tidied: these are multiples of 90 degrees here."""
    rpy = np.degrees(pin.rpy.matrixToRpy(np.ascontiguousarray(R)))
    out = []
    for a in rpy:
        a = round(float(a), 9)
        out.append(float(round(a)) if abs(a - round(a)) < 1e-9 else a)
    return [0.0 if a == 0 else a for a in out]


def _models(catalogue: dict | None) -> dict:
    """Which catalogue models a design uses: the biggest rotary cube for joint 1, the next for
    joint 2, the first linear axis; and which passive revolute modules exist."""
    from modular_pkm.description.modules import load_catalogue

    cat = catalogue if catalogue is not None else load_catalogue()
    rotary = sorted((cat.get("rotary_actuators") or {}).items(), key=lambda kv: -float(kv[1].get("cube", 0)))
    linear = list(cat.get("linear_actuators") or {})
    passive = set(cat.get("passive_joints") or {})
    return {"rotary": [k for k, _ in rotary], "linear": linear, "passive": passive}


def _joint_module(kind: str, index: int, axis: str, incoming: str, stroke: float, models: dict,
                  rotary_models: tuple[str, ...] = ()) -> dict:
    """The module for joint ``index`` (0-based) of a design.

    Joints 1 and 2 are actuators, joint 3 a passive module: a ``rotary_joint``
    when its axis runs along the incoming connector, a ``pivot_joint`` across it,
    and for a passive P a ``linear_guide`` (back-drivable), or an unpowered linear
    actuator when the catalogue has no guide.
    """
    active = index < 2
    if kind == "P" and not active and "linear_guide" in models["passive"]:
        return {"module": "linear_guide", "stroke": stroke}
    if kind == "P":
        if not models["linear"]:
            raise UserError("the catalogue has no linear actuator for a P joint")
        m = {"module": "linear_actuator", "model": models["linear"][0], "stroke": stroke}
        if not active:
            m["active"] = False
        return m
    if active:
        if not models["rotary"]:
            raise UserError("the catalogue has no rotary actuator for an R joint")
        if rotary_models:
            model = rotary_models[min(index, len(rotary_models) - 1)]
            if model not in models["rotary"]:
                raise UserError(f"rotary model '{model}': the catalogue has {', '.join(models['rotary'])}")
            return {"module": "rotary_actuator", "model": model}
        return {"module": "rotary_actuator", "model": models["rotary"][min(index, len(models["rotary"]) - 1)]}
    kinds = ["rotary", "pivot"] if axis == incoming else ["pivot", "rotary"]
    kind_ = next((k for k in kinds if k in models["passive"]), None)
    if kind_ is None:
        raise UserError("the catalogue has no passive rotary or pivot joint")
    return {"module": f"{kind_}_joint"}


def leg_template(design: LegDesign, catalogue: dict | None = None) -> list[dict]:
    """The configuration modules of one leg (placements relative to the previous module).

    Absolute frame rotations in the mount frame are worked out first (joint k's +z
    on its axis, each tube's +z along its link), then each placement is the
    previous frame's rotation transposed times the next one.
    """
    links = [("z", design.link1), ("x", design.link2), ("x", design.link3)]
    models = _models(catalogue)
    modules: list[dict] = []
    R_prev = np.eye(3)          # rotation of the current output frame in the mount frame
    incoming = "z"              # direction of the connector the next joint sits on
    for k, (kind, axis) in enumerate(zip(design.joints, design.axes)):
        R_joint = _AXIS_ROTATIONS[axis]
        m = _joint_module(kind, k, axis, incoming, design.stroke, models, design.rotary_models)
        if k == 0:
            m["xyz"] = [0.0, 0.0, 0.06]   # joint 1 just above the mount block
        m["rpy_deg"] = _rpy_deg(R_prev.T @ R_joint)
        modules.append(m)
        direction, length = links[k]
        R_tube = _AXIS_ROTATIONS[direction]
        modules.append({"module": "tube", "length": length, "rpy_deg": _rpy_deg(R_joint.T @ R_tube)})
        R_prev, incoming = R_tube, direction
    modules.append({"module": "spherical_joint"})
    return modules


def design_config(design: LegDesign, mount_radius: float | None = None, platform_radius: float | None = None,
                  name: str | None = None, catalogue: dict | None = None) -> dict:
    """A full configuration mapping: three identical legs at 240, 0 and 120 degrees
    (radii: the design's unless given)."""
    mount_radius = design.mount_radius if mount_radius is None else mount_radius
    platform_radius = design.platform_radius if platform_radius is None else platform_radius
    if not (platform_radius > 0 and mount_radius > 0):
        raise UserError("mount and platform radii must be positive")
    return {
        "name": name or f"pkm_{design.slug}",
        "description": f"three-legged {design.joints}S robot, axes {design.arrangement()} (modular-pkm new)",
        "base": {"radius": round(mount_radius + 0.12, 6)},
        "mounts": {"radius": mount_radius, "height": 0.09, "angles_deg": [240, 0, 120]},
        "leg_template": leg_template(design, catalogue),
        "platform": {"radius": round(platform_radius + 0.05, 6),
                     "anchors": {"radius": platform_radius, "angles_deg": [240, 0, 120]}},
    }


def config_text(cfg: dict, design: LegDesign) -> str:
    """The configuration as commented YAML, one module a line, for a user to edit."""
    def flow(d: dict) -> str:
        parts = []
        for k, v in d.items():
            if isinstance(v, list):
                v = "[" + ", ".join(_num(x) for x in v) + "]"
            elif isinstance(v, bool):
                v = "true" if v else "false"
            elif isinstance(v, (int, float)):
                v = _num(v)
            parts.append(f"{k}: {v}")
        return "{" + ", ".join(parts) + "}"

    notes = {0: "joint 1 (active)", 2: "joint 2 (active)", 4: "joint 3 (passive, measured)",
             6: "leg end: the spherical joint centre"}
    lines = [
        f"# {cfg['description']}",
        "# Written by `modular-pkm new`; edit it and run `modular-pkm generate THIS_FILE -o DIR`.",
        "# Units: m and rad (rpy_deg in degrees). Each module is placed on the previous module's",
        "# output by xyz/rpy; a joint's axis is the +z of its placement. Modules and their",
        "# parameters: see the README (`modular-pkm configs` lists the shipped examples).",
        f"# Axes at q = 0 in the mount frame (x radial inwards, y tangential, z up): {design.arrangement()}",
        f"name: {cfg['name']}",
        f"description: {cfg['description']}",
        f"base: {flow(cfg['base'])}",
        "# leg mounts T_B,i0 on a circle, facing the centre (the paper's section 5 layout)",
        f"mounts: {flow(cfg['mounts'])}",
        "leg_template:",
    ]
    for i, m in enumerate(cfg["leg_template"]):
        note = notes.get(i)
        lines.append(f"  - {flow(m)}" + (f"   # {note}" if note else ""))
    p = cfg["platform"]
    lines += ["# platform anchors p''_i (anchor i closes the loop with leg i)",
              "platform:", f"  radius: {_num(p['radius'])}", f"  anchors: {flow(p['anchors'])}", ""]
    return "\n".join(lines)


def _num(x) -> str:
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e6 else repr(x)


def axis_vector(letter: str) -> np.ndarray:
    return _AXIS_VECTORS[letter].copy()


# ---------------------------------------------------------------- evaluation

#: Sampling box around home for the workspace estimate: +-m per base axis, +-deg per rotation axis.
WORKSPACE_BOX = (0.10, 20.0)
#: Poses for the identifiability check (the paper's section 5 uses 50).
IDENT_POSES = 50
#: Home search used for the table: coarser than kinematics.home_pose's default (31 heights,
#: yaw in 10 deg steps) so that a full enumeration stays in minutes.
HOME_SEARCH = {"n_grid": 31, "yaw_deg": tuple(range(-60, 61, 10))}
#: Bump when :func:`evaluate` changes, so cached rows are recomputed.
EVALUATION_VERSION = 5


def leg_dof(robot: LegsLike, leg: int, samples: int = 20, seed: int = 0) -> int:
    """Largest rank of the leg-end Jacobian over random joint values within limits: 3 means
    the leg end can move in space, less means its axes (with the links) confine it."""
    from modular_pkm.kinematics import leg_end_jacobian_wrt_joints
    from modular_pkm.model.kinematic_model import as_legs

    L = as_legs(robot).legs[leg]
    rng = np.random.default_rng(seed)
    Q = rng.uniform(np.maximum(L.lower, -np.pi), np.minimum(L.upper, np.pi), (samples, L.n))
    _, J = leg_end_jacobian_wrt_joints(L.chain, Q)
    return int(max(np.linalg.matrix_rank(Jk, tol=1e-9) for Jk in J))


def closure_mobility(robot: Robot, joints, T_BA) -> tuple[int, int]:
    """(rank of the stacked point-closure Jacobian, mobility = nv - rank) from Pinocchio's
    PointAnchorConstraintModels at a closed configuration."""
    from modular_pkm.model.robot import configuration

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
    from modular_pkm.model.collisions import collision_free

    T0, J0 = home
    dmax, rmax = WORKSPACE_BOX
    rng = np.random.default_rng(seed)
    T = np.broadcast_to(T0, (n, 4, 4)).copy()
    T[:, :3, 3] += rng.uniform(-dmax, dmax, (n, 3))
    T[:, :3, :3] = T0[:3, :3] @ rotvec_to_matrix(rng.uniform(-1, 1, (n, 3)) * math.radians(rmax))
    J, ok = platform_ik_batch(robot, T, J0)
    free = collision_free(robot, J[ok], T[ok]) if ok.any() else np.zeros(0, dtype=bool)

    def walk(make):
        steps = np.arange(1, 21) / 20.0
        out = []
        for sign in (-1.0, 1.0):
            P = np.array([make(sign * s) for s in steps])
            _, good = platform_ik_batch(robot, P, J0)
            bad = np.flatnonzero(~good)
            out.append(sign * (steps[bad[0] - 1] if bad.size and bad[0] > 0 else (0.0 if bad.size else 1.0)))
        return out

    ranges = {}
    for k, axis in enumerate("xyz"):
        def shift(s, k=k):
            P = T0.copy()
            P[k, 3] += s * dmax
            return P

        def turn(s, k=k):
            P = T0.copy()
            v = np.zeros(3)
            v[k] = s * math.radians(rmax)
            P[:3, :3] = T0[:3, :3] @ rotvec_to_matrix(v[None])[0]
            return P

        lo, hi = walk(shift)
        ranges[f"d{axis}_m"] = [round(lo * dmax, 4), round(hi * dmax, 4)]
        lo, hi = walk(turn)
        ranges[f"r{axis}_deg"] = [round(lo * rmax, 2), round(hi * rmax, 2)]
    return {"reachable_fraction": float(ok.mean()),
            "collision_free_fraction": float(free.mean()) if free.size else 0.0, **ranges}


def identifiability_at(robot: ModelLike, home=None, seed: int = 0) -> dict:
    """Rank of the paper's identification matrix (eq. 27-28, distances unknown) over
    :data:`IDENT_POSES` generic poses of the robot itself (so the model is exact there, as
    at a calibrated model), its size, condition number, and whether scale is observable."""
    from modular_pkm.calibration import RANK_RTOL, SCALE_VISIBILITY_TOL, identifiability, identification_matrix, scale_visibility
    from modular_pkm.kinematics import sample_poses
    from modular_pkm.model.kinematic_model import anchor_distances, as_model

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
    ``collision_free_home`` and ``home_collisions`` (the colliding pairs there, 'link/link').
    A collision does not make the design fail: the table says so and a builder moves modules.
    """
    from modular_pkm.kinematics import actuation_condition, search_home
    from modular_pkm.model.collisions import colliding_pairs, collision_checker
    from modular_pkm.model.robot import robot_with_model

    dofs = [leg_dof(legs, i) for i in range(len(legs.legs))]
    if min(dofs) < 3:
        return {"assembles": False,
                "reason": f"the leg end moves in only {min(dofs)} dimension(s): its axes and links are degenerate"}, None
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
           "collision_free_home": not hits, "home_collisions": [f"{a}/{b}" for a, b, _ in hits]}
    n_active = len(robot.active_names)
    if mobility != n_active:
        out["reason"] = f"platform has {mobility} DOF at home, {n_active} active joints"
    elif not math.isfinite(out["actuation_condition"]):
        out["reason"] = "the actuation Jacobian is singular at home"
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
def evaluate(design_or_config, workdir, seed: int = 0, library=None) -> dict:
    """Build one design's robot in ``workdir`` and say whether and how well it works.

    Returns a table row: ``assembles`` (a home pose exists within the joint limits),
    ``reason`` when it does not, ``mobility`` (platform DOF at home from the closure
    Jacobian; 6 expected), ``actuation_condition``, the workspace estimate and the
    calibration identifiability.
    """
    from pathlib import Path

    from modular_pkm.design.generate import generate
    from modular_pkm.model.robot import read_tree

    workdir = Path(workdir)
    if isinstance(design_or_config, LegDesign):
        design = design_or_config
        cfg_path = workdir / f"{design.slug}.yaml"
        workdir.mkdir(parents=True, exist_ok=True)
        cfg_path.write_text(config_text(design_config(design, catalogue=_library_catalogue(library)), design))
        row: dict = {"design": design.name, "joints": design.joints, "axes": design.arrangement()}
        if design.sizes():
            row["sizes"] = {k: list(v) if isinstance(v, tuple) else v for k, v in design.sizes().items()}
    else:
        cfg_path = Path(design_or_config)
        row = {"design": cfg_path.stem, "joints": "", "axes": ""}
    # no working mode in the sidecar: assess() searches the table's (coarser) home itself
    urdf = generate(cfg_path, workdir / "robot", force=True, library=library, find_home=False)["urdf"]
    tree, legs, _ = read_tree(urdf)
    row["urdf"] = str(urdf)
    verdict, robot = assess(tree, legs)
    row.update(verdict)
    if robot is None:
        return row
    home = (np.array(row["home_T_BA"]), np.array(row["home_joints"]))
    row.update(workspace_estimate(robot, home, seed=seed))
    if row["reason"].startswith("simulate's"):   # no room to move around home: nothing to identify
        return row
    try:
        row.update(identifiability_at(robot, home, seed=seed))
    except UserError as exc:
        row["reason"] = (row["reason"] + "; " if row["reason"] else "") + "identifiability: " + str(exc).split(": ", 1)[-1]
    return row


# ---------------------------------------------------------------- enumeration

TABLE_COLUMNS = ["design", "axes", "assembles", "mobility", "actuation_condition", "reachable_fraction",
                 "collision_free_home", "collision_free_fraction", "dx_m", "dy_m", "dz_m",
                 "rx_deg", "ry_deg", "rz_deg", "rank", "n_parameters",
                 "condition_number", "scale_observable", "reason"]


def _plain(value):
    """numpy scalars and arrays to plain Python (for JSON and tables)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _cache_key(design: LegDesign, library=None) -> str:
    """Hash of what a row depends on: the configuration text, the catalogue and our version."""
    import hashlib
    from pathlib import Path

    from modular_pkm.description.modules import library_dir
    from modular_pkm.support.version import __version__

    h = hashlib.sha256()
    h.update(config_text(design_config(design, catalogue=_library_catalogue(library)), design).encode())
    lib = Path(library) if library else library_dir()
    for f in sorted(lib.glob("*.xacro")) + [lib / "catalogue.yaml"]:
        h.update(f.read_bytes())
    h.update(f"{__version__}/{EVALUATION_VERSION}".encode())
    return h.hexdigest()[:20]


def _library_catalogue(library) -> dict | None:
    from modular_pkm.description.modules import load_catalogue

    return load_catalogue(str(library) + "/catalogue.yaml") if library else None


def default_cache_dir():
    import os
    from pathlib import Path

    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "modular-pkm" / "enumerate"


def _cache_path(design: LegDesign, cache_dir, seed: int, library=None):
    from pathlib import Path

    return Path(cache_dir) / f"{design.slug}-{seed}-{_cache_key(design, library)}.json"


def cached_row(design: LegDesign, cache_dir, seed: int = 0, library=None) -> dict | None:
    """The design's cached table row, or None (also for a truncated or foreign cache file:
    the row is then computed again and the file replaced)."""
    import json

    from modular_pkm.io.inputs import read_text

    path = _cache_path(design, cache_dir, seed, library)
    if not path.exists():
        return None
    try:
        row = json.loads(read_text(path))
    except (UserError, ValueError):
        return None
    return row if isinstance(row, dict) else None


def evaluate_cached(design: LegDesign, cache_dir, seed: int = 0, library=None) -> dict:
    """:func:`evaluate` with its row stored in ``cache_dir`` under a hash of the design's
    configuration, the module library and the package version."""
    import json
    import tempfile

    from modular_pkm.io.outputs import write_atomic
    from modular_pkm.support.errors import OutputError

    row = cached_row(design, cache_dir, seed, library)
    if row is not None:
        return row
    with tempfile.TemporaryDirectory(prefix="modular-pkm-enum-") as tmp:
        row = _plain(evaluate(design, tmp, seed=seed, library=library))
    row.pop("urdf", None)
    path = _cache_path(design, cache_dir, seed, library)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path.parent}: cannot use as the cache folder ({exc.strerror or exc})") from None
    write_atomic(path, json.dumps(row))
    return row


def _evaluate_job(args):
    return evaluate_cached(*args)


#: Most worker processes `enumerate` starts on this machine.
MAX_JOBS = 256


def check_jobs(jobs: int) -> int:
    """``jobs`` if it is a usable worker count (1..MAX_JOBS), else a UserError."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= MAX_JOBS:
        raise UserError(f"--jobs must be a whole number from 1 to {MAX_JOBS}, got {jobs}")
    return jobs


def enumerate_designs(designs, cache_dir=None, seed: int = 0, jobs: int = 1, progress: bool = True,
                      library=None, scheduler: str | None = None, on_row=None) -> list[dict]:
    """Evaluate every design (cached), in order, with progress on stderr.

    The cache is read first: cached designs never reach a worker, and with every
    design cached no worker starts. The rest run here one by one (``jobs`` 1), or
    on Dask (``dask.distributed``): a ``LocalCluster`` of ``jobs`` single-threaded
    worker processes, or the existing cluster at ``scheduler`` ('tcp://host:8786').
    Rows are stored in the cache and passed to ``on_row(index, row)`` as they
    finish. ``library``: a module library folder (e.g. from
    :func:`modular_pkm.description.modules.library_with_catalogue`), default the installed one;
    on a remote cluster it must be a path the workers can read.
    """
    from modular_pkm.support.progress import progress as make_progress

    check_jobs(jobs)
    cache_dir = cache_dir or default_cache_dir()
    designs = list(designs)
    rows: list = [cached_row(d, cache_dir, seed, library) for d in designs]
    todo = [i for i, r in enumerate(rows) if r is None]

    def done(i, row):
        rows[i] = row
        if on_row is not None:
            on_row(i, row)

    with make_progress(len(designs), "designs", unit="design", enabled=progress) as bar:
        bar.skip(len(designs) - len(todo))
        args = [(designs[i], cache_dir, seed, library) for i in todo]
        if not todo:
            pass
        elif jobs == 1 and scheduler is None:
            for i, a in zip(todo, args):
                done(i, _evaluate_job(a))
                bar.update()
        else:
            for i, row in _run_on_dask(args, todo, jobs, scheduler):
                done(i, row)
                bar.update()
    return rows


def _run_on_dask(args, index, jobs: int, scheduler: str | None):
    """Yield (index, row) as each job finishes on a Dask cluster (local or at ``scheduler``)."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise UserError("enumerate on more than one worker needs Dask: pip install 'modular-pkm[dask]'") from None
    import contextlib

    with contextlib.ExitStack() as stack:
        if scheduler:
            try:
                client = stack.enter_context(Client(scheduler, timeout="10s"))
            except (OSError, TimeoutError) as exc:
                raise UserError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        else:
            cluster = stack.enter_context(LocalCluster(n_workers=min(jobs, len(args)), threads_per_worker=1,
                                                       processes=True, dashboard_address=None))
            client = stack.enter_context(Client(cluster))
        futures = [client.submit(_evaluate_job, a, key=f"design-{i}-{a[0].slug}", pure=False)
                   for i, a in zip(index, args)]
        where = {f.key: i for f, i in zip(futures, index)}
        for fut in as_completed(futures):
            yield where[fut.key], fut.result()


def design_score(row: dict) -> float:
    """How good a working design is, for picking defaults: the fraction of the workspace box
    reached without a collision over the actuation condition number at home."""
    free = float(row.get("collision_free_fraction", 1.0)) if row.get("collision_free_home", True) else 0.0
    return float(row["reachable_fraction"]) * free / float(row["actuation_condition"])


#: The default axes `modular-pkm new` uses for each leg type: the working design with the best
#: :func:`design_score` (collision-free workspace over conditioning) in the shipped table
#: (``urdf_modules/designs.json``, made by ``modular-pkm enumerate -o urdf_modules/designs.json``).
#: PPP has no working design with the default sizes (its legs cannot reach anchors on a 0.41 m
#: circle), so it has no default; with ``platform_radius: 0.1`` PPP/xzy works.
DEFAULT_AXES: dict[str, str] = {"RRR": "yzy", "RRP": "xzz", "RPR": "xzy", "PRR": "zxz",
                                "RPP": "yxy", "PRP": "zyy", "PPR": "zyy"}


def works(row: dict) -> bool:
    """A design works when it assembles with as many platform DOF as active joints (6) and a
    finite actuation condition at home."""
    return bool(row.get("assembles")) and not row.get("reason") and math.isfinite(row.get("actuation_condition", math.inf))


def table_json(rows: list[dict]) -> str:
    """The rows (with each working design's home pose) as JSON."""
    import json

    from modular_pkm.support.version import __version__

    return json.dumps({"generated_by": f"modular-pkm {__version__}: modular-pkm enumerate",
                       "columns": TABLE_COLUMNS, "rows": rows}, indent=1) + "\n"


def format_table(rows: list[dict], fmt: str = "md") -> str:
    """The enumeration as a Markdown or CSV table (one row per design)."""
    def cell(row, col):
        v = row.get(col, "")
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v + 0.0:.3g}"      # + 0.0: no '-0'
        if isinstance(v, list):
            return "[" + ", ".join(f"{x + 0.0:g}" for x in v) + "]"
        return str(v)

    if fmt == "csv":
        import csv
        import io

        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(TABLE_COLUMNS)
        for row in rows:
            w.writerow([cell(row, c) for c in TABLE_COLUMNS])
        return buf.getvalue()
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    lines += ["| " + " | ".join(cell(r, c).replace("|", "\\|") for c in TABLE_COLUMNS) + " |" for r in rows]
    return "\n".join(lines) + "\n"
