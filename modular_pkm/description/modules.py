"""The module library: module types, the catalogue, and xacro expansion.

The library itself is data: xacro macros under ``urdf_modules/`` (installed as
``modular_pkm/urdf_modules``) and the numbers in ``urdf_modules/catalogue.yaml``.
This module says, for each macro, what a configuration may pass to it, which
joint (if any) it makes and where the next module attaches. It also runs xacro.

Frame convention shared by every macro: a module is placed on its parent link by
``xyz``/``rpy`` (URDF origin convention, m and rad); a moving module's joint
frame is that placement and its axis is the frame's +z, so the joint frame is
the local POE frame of the seed paper (eq. 1) and its twist is (0, 0, 0, 0, 0, 1)
for a revolute joint, (0, 0, 1, 0, 0, 0) for a prismatic one.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from modular_pkm.io.safe_yaml import load_yaml_file
from modular_pkm.support.errors import ConfigError, UserError, one_line


def library_dir() -> Path:
    """Folder holding the xacro macros, ``catalogue.yaml`` and ``configs/``.

    Found through the installed package (``modular_pkm.urdf_modules``), so a
    wheel install works without the source tree.
    """
    import importlib.util

    # the data package's folder, not an import of it (importlib.resources costs ~5 ms per command)
    spec = importlib.util.find_spec("modular_pkm.urdf_modules")
    assert spec is not None and spec.submodule_search_locations is not None, "modular_pkm.urdf_modules is not installed"
    return Path(next(iter(spec.submodule_search_locations)))


def configs_dir() -> Path:
    """Folder of the example configurations shipped with the package."""
    return library_dir() / "configs"


def resolve_config(config: str | os.PathLike[str]) -> Path:
    """A configuration path as given, or the shipped example of that name (``"paper_rrrs"``:
    a name with no suffix that is no file: a folder of that name, e.g. the output of
    ``generate paper_rrrs -o paper_rrrs``, does not hide the example); UserError naming the
    shipped ones for a typo."""
    config = Path(config)
    if config.suffix or (config.exists() and not (config.is_dir() and (configs_dir() / f"{config}.yaml").is_file())):
        return config
    shipped = configs_dir() / f"{config}.yaml"
    if not shipped.exists():    # a typo of a shipped name would only say "file not found"
        names = ", ".join(sorted(p.stem for p in configs_dir().glob("*.yaml")))
        raise UserError(f"{config}: no such file, nor a shipped example ({names}; see `modular-pkm configs`)")
    return shipped


@lru_cache(maxsize=None)
def load_catalogue(path: str | None = None) -> dict:
    """The module catalogue (dimensions, masses, limits) as a dict, read with the safe
    loader (bounded aliases, size limit) and checked against
    :mod:`modular_pkm.description.catalogue_schema` (every number with its source)."""
    from modular_pkm.description.catalogue_schema import check_catalogue

    file = Path(path) if path else library_dir() / "catalogue.yaml"
    return check_catalogue(load_yaml_file(file, ConfigError), file)


@dataclass(frozen=True)
class ModuleType:
    """What a configuration may say about one kind of module.

    ``joint`` is the URDF joint the module makes ('revolute', 'prismatic'), the
    pseudo-type 'spherical' for the ball (geometry plus a closure in the
    sidecar), or None for rigid connectors. ``output`` is the link the next
    module attaches to, as a pattern on the instance name; ``makes`` every
    URDF link and joint name the macro creates (checked unique before xacro runs).
    """

    name: str
    macro_file: str
    output: str
    joint: str | None = None
    active_by_default: bool = False
    required: tuple[str, ...] = ()
    optional: tuple[str, ...] = ()
    catalogue_section: str | None = None  # where `model` is looked up
    default_model: str | None = None
    doc: str = ""
    makes: tuple[str, ...] = ()
    params: tuple[str, ...] = field(init=False, default=())

    def __post_init__(self):
        object.__setattr__(self, "params", self.required + self.optional)


MODULE_TYPES: dict[str, ModuleType] = {
    m.name: m
    for m in [
        ModuleType("rotary_actuator", "actuators.xacro", "{name}_link", joint="revolute",
                   active_by_default=True, optional=("lower", "upper"),
                   catalogue_section="rotary_actuators", default_model="PR90",
                   makes=("{name}_mount", "{name}_housing", "{name}", "{name}_link"),
                   doc="PowerCube-style rotary cube actuator (PR70, PR90, PR110)"),
        ModuleType("linear_actuator", "actuators.xacro", "{name}_link", joint="prismatic",
                   active_by_default=True, required=("stroke",),
                   catalogue_section="linear_actuators", default_model="PL80",
                   makes=("{name}_mount", "{name}_rail", "{name}", "{name}_link"),
                   doc="linear actuator: rail along +z with a carriage, joint range [0, stroke]"),
        ModuleType("linear_guide", "passive_joints.xacro", "{name}_link", joint="prismatic",
                   required=("stroke",),
                   makes=("{name}_mount", "{name}_rail", "{name}", "{name}_link"),
                   doc="passive linear guide (unpowered, back-drivable) with a linear encoder, range [0, stroke]"),
        ModuleType("rotary_joint", "passive_joints.xacro", "{name}_link", joint="revolute",
                   optional=("lower", "upper"),
                   makes=("{name}_mount", "{name}_housing", "{name}", "{name}_link"),
                   doc="passive rotary joint with angle sensor, coaxial with its connector"),
        ModuleType("pivot_joint", "passive_joints.xacro", "{name}_link", joint="revolute",
                   optional=("lower", "upper", "offset"),
                   makes=("{name}_mount", "{name}_fork", "{name}", "{name}_link"),
                   doc="passive pivot (clevis) joint, axis across the connector"),
        ModuleType("spherical_joint", "passive_joints.xacro", "{name}", joint="spherical",
                   makes=("{name}_mount", "{name}"),
                   doc="passive spherical joint; its centre frame is the leg end"),
        ModuleType("tube", "connectors.xacro", "{name}_end", required=("length",),
                   makes=("{name}_mount", "{name}", "{name}_end_joint", "{name}_end"),
                   doc="straight tube of `length` m along +z"),
        ModuleType("elbow", "connectors.xacro", "{name}_end",
                   required=("length1", "length2", "angle"),
                   makes=("{name}_mount", "{name}", "{name}_bend_joint", "{name}_bend", "{name}_end_joint", "{name}_end"),
                   doc="angle connector: Tz(length1) Rx(angle) Tz(length2)"),
        ModuleType("flange", "connectors.xacro", "{name}_end", optional=("thickness", "clock"),
                   makes=("{name}_mount", "{name}", "{name}_end_joint", "{name}_end"),
                   doc="flange adapter: Tz(thickness) Rz(clock)"),
    ]
}

MACRO_FILES = ("common.xacro", "actuators.xacro", "passive_joints.xacro",
               "connectors.xacro", "base_platform.xacro")
#: Names Pinocchio gives its own root joint and frame: no module may take them.
RESERVED_NAMES = ("universe", "root_joint")


def module_type(name: str, where: str) -> ModuleType:
    """Look up a module type by its configuration name, or fail naming ``where``."""
    try:
        return MODULE_TYPES[name]
    except KeyError:
        known = ", ".join(sorted(MODULE_TYPES))
        # quoted as a repr: a name with a newline in it stays one line, shown as it is
        raise ConfigError(f"{where}: unknown module {str(name)!r} (known: {known})") from None


def check_model(mtype: ModuleType, model: str | None, where: str, library: Path | None = None) -> str | None:
    """The catalogue model for a module instance (the default if none given).

    ``library``: the module library folder whose catalogue to use (default: the installed one).
    """
    if mtype.catalogue_section is None:
        if model is not None:
            raise ConfigError(f"{where}: module '{mtype.name}' takes no 'model'")
        return None
    model = mtype.default_model if model is None else str(model)
    catalogue = load_catalogue(str(Path(library) / "catalogue.yaml") if library else None)
    models = catalogue.get(mtype.catalogue_section) or {}
    if model not in models:
        raise ConfigError(f"{where}: unknown {mtype.name} model '{model}' "
                        f"(catalogue has: {', '.join(models)})")
    return model


def expand_xacro_file(path: Path, args: dict | None = None) -> str:
    """Expand a ``.urdf.xacro`` file into URDF text with the ``xacro`` package.

    xacro resolves ``<xacro:include>`` relative to the file it processes, so
    the assembled robot is written to disk first and expanded from there.
    ``args``: xacro arguments, as ``name:=value`` on xacro's command line
    (e.g. ``{"calibration": "robot=paper_rrrs leg1_q1=0,0,0.1,0,0,0"}``, see
    :func:`modular_pkm.io.calibration_yaml.xacro_argument`).
    """
    import xacro

    try:
        doc = xacro.process_file(str(path), mappings=dict(args or {}))
    except xacro.XacroException as exc:
        raise UserError(f"{path}: xacro failed: {one_line(exc)}") from None
    except Exception as exc:  # xacro lets NameError etc. through for bad expressions
        raise UserError(f"{path}: xacro failed: {type(exc).__name__}: {one_line(exc)}") from None
    return doc.toprettyxml(indent="  ")


def library_with_catalogue(catalogue_path, dest: Path) -> Path:
    """A copy of the module library in ``dest`` whose ``catalogue.yaml`` is ``catalogue_path``.

    The macros read ``catalogue.yaml`` beside themselves, so another catalogue
    means another library folder.
    """
    import shutil

    catalogue_path = Path(catalogue_path)
    cat = load_catalogue(str(catalogue_path))
    if not isinstance(cat, dict):
        raise ConfigError(f"{catalogue_path}: expected a YAML mapping of module families")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for f in MACRO_FILES:
        shutil.copyfile(library_dir() / f, dest / f)
    shutil.copyfile(catalogue_path, dest / "catalogue.yaml")
    return dest
