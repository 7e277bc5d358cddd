"""Leg designs: leg templates for any R/P joint string, and the configuration they make.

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
configuration (see :mod:`modular_pkm.description.assembly`), :func:`design_config`
into a whole configuration and :func:`config_text` into its commented YAML;
:func:`modular_pkm.design.evaluation.evaluate` builds the robot and says whether it works.
"""
from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from modular_pkm.support.errors import UserError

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



def library_catalogue(library) -> dict | None:
    """The catalogue of the module library folder ``library`` (None: the installed one's,
    which the catalogue readers load by default)."""
    from modular_pkm.description.modules import load_catalogue

    return load_catalogue(str(library) + "/catalogue.yaml") if library else None


#: The default axes `modular-pkm new` uses for each leg type: the working design with the best
#: :func:`modular_pkm.design.table.design_score` (collision-free workspace over conditioning)
#: in the shipped table (``urdf_modules/designs.json``, made by
#: ``modular-pkm enumerate -o urdf_modules/designs.json``).
#: PPP has no working design with the default sizes (its legs cannot reach anchors on a 0.41 m
#: circle), so it has no default; with ``platform_radius: 0.1`` PPP/xzy works.
DEFAULT_AXES: dict[str, str] = {"RRR": "yzy", "RRP": "xzz", "RPR": "xzy", "PRR": "zxz",
                                "RPP": "yxy", "PRP": "zyy", "PPR": "zyy"}
