"""The design space of `enumerate --spec`: leg types, axes and sizes as lists and ranges.

A spec (YAML) names, for each size of a :class:`~modular_pkm.design.legs.LegDesign`, a
number, a list of numbers or a range ``{min, max, n}``; the designs are every combination
(:func:`design_space`), at most :data:`MAX_SPEC_DESIGNS` of them.
"""
from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from modular_pkm.design.legs import LegDesign
from modular_pkm.io.safe_yaml import load_yaml_file
from modular_pkm.support.errors import ConfigError, UserError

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
