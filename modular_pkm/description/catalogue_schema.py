"""What a module catalogue (``catalogue.yaml``) must hold, checked when it is loaded.

Each family section maps model names to entries (``rotary_actuators: {PR90: {...}}``),
or is one entry itself (``base``, ``platform``). An entry holds the numbers its
xacro macro reads (:data:`REQUIRED`) and a ``source`` map giving each number's
provenance: ``datasheet: ...``, ``description file: ...``, ``nominal: ...`` or
``estimated: <reason>``; an optional figure may be null when its source says
``unknown: <reason>``. A mistake is one line naming the file, the entry and the
field.
"""
from __future__ import annotations

import math
import re

from modular_pkm.support.errors import UserError

#: The identifier grammar of every name in a configuration and of every model in a catalogue
#: (a model name becomes part of link names and of the generated xacro's attributes).
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
NAME_MAX = 64
#: Largest magnitude of any catalogue number (SI units: no module is 1e6 m, kg or N m).
VALUE_MAX = 1e6

#: Section -> (whether it maps model names to entries, {model or '*': required numeric fields}).
REQUIRED: dict[str, tuple[bool, dict[str, tuple[str, ...]]]] = {
    "rotary_actuators": (True, {"*": ("cube", "flange_diameter", "flange_thickness", "mass", "output_mass",
                                      "effort", "velocity", "lower", "upper", "damping", "friction")}),
    "linear_actuators": (True, {"*": ("width", "rail_extra", "carriage_length", "carriage_height",
                                      "mass_per_metre", "carriage_mass", "effort", "velocity",
                                      "damping", "friction")}),
    "passive_joints": (True, {"rotary": ("diameter", "length", "mass", "lower", "upper"),
                              "pivot": ("pin_diameter", "fork_width", "fork_depth", "mass", "lower", "upper"),
                              "spherical": ("ball_diameter", "mass"),
                              "linear_guide": ("width", "rail_extra", "carriage_length", "carriage_height",
                                               "mass_per_metre", "carriage_mass", "friction", "damping")}),
    "connectors": (True, {"tube": ("outer_diameter", "wall", "density"),
                          "elbow": ("outer_diameter", "wall", "density"),
                          "flange": ("diameter", "density")}),
    "base": (False, {"*": ("thickness", "density", "mount_size", "mount_mass")}),
    "platform": (False, {"*": ("thickness", "density", "socket_diameter", "socket_mass")}),
    # assembly tolerances (one std, m / rad): the calibration's prior (calibration.prior)
    "tolerances": (True, {"rotary_actuator": ("position", "angle"), "linear_actuator": ("position", "angle"),
                          "passive_joint": ("position", "angle"), "spherical_joint": ("position",),
                          "platform": ("distance",)}),
}

#: How a provenance may start.
SOURCE_KINDS = ("datasheet:", "description file:", "nominal:", "estimated:")
#: Fields that may be negative (joint limits).
SIGNED = {"lower", "upper", "hardware_lower", "hardware_upper"}
#: Fields that may be zero (drive losses nobody has measured).
MAY_BE_ZERO = {"damping", "friction", "rail_extra"}


def check_catalogue(cat, where) -> dict:
    """``cat`` if it is a valid catalogue, else a :class:`UserError` naming ``where`` and the field."""
    if not isinstance(cat, dict):
        raise UserError(f"{where}: expected a YAML mapping of module families")
    unknown = set(cat) - set(REQUIRED)
    if unknown:
        raise UserError(f"{where}: unknown section '{sorted(unknown)[0]}' (known: {', '.join(REQUIRED)})")
    for section, value in cat.items():
        by_model, required = REQUIRED[section]
        if not isinstance(value, dict):
            raise UserError(f"{where}: {section}: expected a mapping")
        entries = value.items() if by_model else [(None, value)]
        for model, entry in entries:
            if model is not None and not (isinstance(model, str) and len(model) <= NAME_MAX
                                          and NAME_PATTERN.fullmatch(model)):
                raise UserError(f"{where}: {section}: model name {model!r} is not a name (a letter, then "
                                f"letters, digits or _, at most {NAME_MAX} characters)")
            name = f"{section}.{model}" if model is not None else section
            fields = required.get(model if model is not None else "*", required.get("*"))
            if fields is None:
                raise UserError(f"{where}: {name}: unknown {section} entry (known: {', '.join(required)})")
            _check_entry(entry, fields, f"{where}: {name}")
    return cat


def _check_entry(entry, fields, where: str) -> None:
    if not isinstance(entry, dict):
        raise UserError(f"{where}: expected a mapping of numbers")
    source = entry.get("source")
    if not isinstance(source, dict):
        raise UserError(f"{where}: needs a 'source' map giving each number's provenance")
    for f in fields:
        if f not in entry:
            raise UserError(f"{where}: missing '{f}'")
    for key, value in entry.items():
        if key == "source":
            continue
        text = source.get(key)
        if not isinstance(text, str) or not text.strip():
            raise UserError(f"{where}.{key}: no source (add '{key}: \"estimated: why\"' under source)")
        if value is None:
            if key in fields:
                raise UserError(f"{where}.{key}: must be a number (the macros use it)")
            if not text.startswith("unknown:"):
                raise UserError(f"{where}.{key}: null needs a source 'unknown: <reason>'")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise UserError(f"{where}.{key}: expected a finite number, got {value!r}")
        if abs(value) > VALUE_MAX:
            raise UserError(f"{where}.{key}: {value!r} is beyond {VALUE_MAX:g} (SI units: m, kg, N, rad)")
        if not text.startswith(SOURCE_KINDS) or not text.split(":", 1)[1].strip():
            raise UserError(f"{where}.{key}: source {text!r} must start with one of "
                            f"{', '.join(SOURCE_KINDS)} (estimated: give the reason)")
        if key not in SIGNED and (value < 0 or (value == 0 and key not in MAY_BE_ZERO)):
            raise UserError(f"{where}.{key}: must be positive, got {value!r}")
    for lo, hi in (("lower", "upper"), ("hardware_lower", "hardware_upper")):
        if isinstance(entry.get(lo), (int, float)) and isinstance(entry.get(hi), (int, float)) \
                and entry[lo] >= entry[hi]:
            raise UserError(f"{where}: {lo} {entry[lo]!r} must be below {hi} {entry[hi]!r}")
    extra = set(source) - set(entry)
    if extra:
        raise UserError(f"{where}.source: names '{sorted(extra)[0]}', which the entry does not have")
