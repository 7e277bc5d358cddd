"""Configuration (YAML) -> validated assembly -> xacro -> URDF + sidecar.

A configuration says which modules make each leg and where the legs mount::

    name: paper_rrrs
    base: {radius: 0.6}
    mounts: {radius: 0.5, height: 0.09, angles_deg: [240, 0, 120]}   # or a list of {xyz, rpy}
    leg_template:                     # used by every leg that has no `modules` of its own
      - {module: rotary_actuator, model: PR110, xyz: [0.09, 0, 0], rpy_deg: [0, 90, 0]}
      - {module: tube, length: 0.33, rpy_deg: [0, -90, 0]}
      ...
      - {module: spherical_joint}
    platform: {radius: 0.45, anchors: {radius: 0.41, angles_deg: [240, 0, 120]}}

Each module is placed on the previous module's output port by ``xyz`` (m) and
``rpy`` (rad) or ``rpy_deg``. A leg's moving modules are its joints, root to
end, named ``<leg>_q1, <leg>_q2, ...`` unless the module has a ``name``; the
leg must end in a ``spherical_joint``, whose centre link is the leg end.
Platform anchor *i* closes the loop with leg *i*.

A configuration is data, never code. What it may contain:

* **names** (``name``, ``legs[i].name``, a module's ``name`` and ``model``; the
  file's stem when ``name`` is missing) match :data:`NAME_PATTERN`,
  ``[A-Za-z][A-Za-z0-9_]*``, at most :data:`NAME_MAX` characters. Every URDF
  link and joint name the macros will make from them must be unique, and none
  may be a name the robot already uses (``base``, ``platform``, ``anchorN``,
  ``<leg>_mount``) or Pinocchio's ``universe``/``root_joint``;
* **numbers** are finite and in a physical range: sizes (``length``,
  ``length1``, ``length2``, ``stroke``, ``thickness``, every ``radius``) in
  [:data:`SIZE_MIN`, :data:`SIZE_MAX`] m; positions (``xyz``, ``height``,
  anchor points, ``z``) within +-:data:`POSITION_MAX` m; angles (``rpy``,
  ``angle``, ``clock``, ``lower``, ``upper``) within +-:data:`ANGLE_MAX` rad,
  in degrees (``rpy_deg``, ``angles_deg``, ``yaw_deg``) within +-720.

Errors name the file and the key path, e.g. ``c.yaml: legs[1].modules[3].name: ...``.
The xacro document is built as XML with lxml from validated names and numbers
we format ourselves, so no configuration text reaches xacro's evaluator.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from modular_pkm.description import modules
from modular_pkm.description.catalogue_schema import NAME_MAX, NAME_PATTERN  # names here and in the catalogue
from modular_pkm.io.safe_yaml import load_yaml_file
from modular_pkm.io.sidecar import GENERATED_MARK
from modular_pkm.io.urdf import xml_comment_text  # noqa: F401  (description imports it from here)
from modular_pkm.support.errors import ConfigError

_MODULE_KEYS = {"module", "name", "model", "xyz", "rpy", "rpy_deg", "active"}

SIZE_MIN, SIZE_MAX = 1e-4, 10.0          # m
POSITION_MAX = 10.0                      # m
ANGLE_MAX = 4 * math.pi                  # rad
ANGLE_DEG_MAX = 720.0                    # deg
_SIZES = ("length", "length1", "length2", "stroke", "thickness")
_ANGLES = ("angle", "clock", "lower", "upper")


@dataclass(frozen=True)
class Placement:
    """A URDF origin: translation (m) and roll-pitch-yaw (rad)."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ModuleInstance:
    """One module in a leg: its type, instance name, parent link and parameters."""

    mtype: modules.ModuleType
    name: str
    parent: str
    placement: Placement
    model: str | None
    params: dict
    active: bool
    key: str = ""  # the key path of its name in the configuration, for messages

    @property
    def output_link(self) -> str:
        return self.mtype.output.format(name=self.name)


@dataclass(frozen=True)
class AssemblyLeg:
    """One leg of a configuration: its mount on the base and its modules, root to end
    (what the xacro document is made of; the kinematic leg is
    :class:`~modular_pkm.model.kinematic_model.KinematicLeg`)."""

    name: str
    mount: Placement
    modules: tuple[ModuleInstance, ...]

    @property
    def mount_link(self) -> str:
        return f"{self.name}_mount"

    @property
    def joints(self) -> list[ModuleInstance]:
        """The moving (1-DOF) modules, root to end."""
        return [m for m in self.modules if m.mtype.joint in ("revolute", "prismatic")]

    @property
    def end_link(self) -> str:
        return self.modules[-1].name


@dataclass(frozen=True)
class Assembly:
    """A validated robot: base, three (or more) legs, platform with anchors."""

    name: str
    source: Path
    base_link: str
    base_radius: float
    legs: tuple[AssemblyLeg, ...]
    platform_link: str
    platform_radius: float
    anchors: tuple[tuple[str, tuple[float, float, float]], ...]


# ---------------------------------------------------------------- reading

def load_config(path, library: Path | None = None) -> Assembly:
    """Read and validate a configuration file; raise :class:`ConfigError` on bad input.

    ``library`` is the module library folder (default: the installed one); its
    ``catalogue.yaml`` says which models exist. The file is read with the safe
    YAML loader (no aliases, at most :data:`~modular_pkm.io.safe_yaml.MAX_BYTES`).
    """
    path = Path(path)
    cfg = load_yaml_file(path, ConfigError)
    if not isinstance(cfg, dict):
        raise ConfigError.at(path, "expected a YAML mapping at the top (name, mounts, legs, platform)")
    return assembly_from_dict(cfg, path, library)


def robot_name_from_stem(stem: str) -> str:
    """A valid robot name made from a file stem (``my robot-2`` -> ``my_robot_2``,
    ``2nd`` -> ``r_2nd``): what ``modular-pkm new`` writes as the ``name``."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", stem)[:NAME_MAX] or "robot"
    return name if name[0].isalpha() else ("r_" + name)[:NAME_MAX]


def assembly_from_dict(cfg: dict, source: Path, library: Path | None = None) -> Assembly:
    """Validate a configuration mapping (see the module docstring) into an :class:`Assembly`."""
    where = str(source)
    known = {"name", "description", "base", "mounts", "leg_template", "legs", "platform"}
    unknown = set(map(str, cfg)) - known
    if unknown:
        raise ConfigError(f"{where}: unknown top-level key(s) {sorted(unknown)} (known: {sorted(known)})")
    if "name" in cfg:
        name = _name(cfg["name"], f"{where}: name")
    else:
        name = _name(source.stem, f"{where}: name (missing, so taken from the file name)")
    if not isinstance(cfg.get("description", ""), str):
        raise ConfigError(f"{where}: description: expected text, got {cfg['description']!r}")
    base = _mapping(cfg.get("base", {}), f"{where}: base")
    base_radius = _size(base.get("radius", 0.6), f"{where}: base.radius")

    legs_cfg = cfg.get("legs")
    template = cfg.get("leg_template")
    mounts = _mounts(cfg.get("mounts"), where)
    if legs_cfg is None:
        if template is None or mounts is None:
            raise ConfigError(f"{where}: give 'legs', or 'leg_template' and 'mounts'")
        legs_cfg = [{} for _ in mounts]
    if not isinstance(legs_cfg, list) or len(legs_cfg) < 2:
        raise ConfigError(f"{where}: legs: must be a list of at least two legs")
    if len(legs_cfg) > 12:
        raise ConfigError(f"{where}: legs: at most 12 legs, got {len(legs_cfg)}")
    if mounts is not None and len(mounts) != len(legs_cfg):
        raise ConfigError(f"{where}: {len(mounts)} mounts for {len(legs_cfg)} legs")

    legs = []
    for i, leg_cfg in enumerate(legs_cfg):
        lw = f"{where}: legs[{i}]"
        leg_cfg = _mapping(leg_cfg, lw)
        leg_name = _name(leg_cfg.get("name", f"leg{i + 1}"), f"{lw}.name")
        if "mount" in leg_cfg:
            mount = _placement(leg_cfg["mount"], f"{lw}.mount")
        elif mounts is not None:
            mount = mounts[i]
        else:
            raise ConfigError(f"{lw}: no 'mount' and no top-level 'mounts'")
        if "modules" in leg_cfg:
            chain, key = leg_cfg["modules"], f"{lw}.modules"
        elif template is not None:
            chain, key = template, f"{where}: leg_template"
        else:
            raise ConfigError(f"{lw}: no 'modules' and no 'leg_template'")
        legs.append(_leg(leg_name, mount, chain, key, library))

    plat = _mapping(cfg.get("platform"), f"{where}: platform")
    platform_radius = _size(plat.get("radius", 0.45), f"{where}: platform.radius")
    anchor_pts = _anchors(plat.get("anchors"), f"{where}: platform.anchors")
    if len(anchor_pts) != len(legs):
        raise ConfigError(f"{where}: platform has {len(anchor_pts)} anchors for {len(legs)} legs")
    anchors = tuple((f"anchor{i + 1}", p) for i, p in enumerate(anchor_pts))
    assembly = Assembly(name=name, source=source, base_link="base", base_radius=base_radius,
                        legs=tuple(legs), platform_link="platform",
                        platform_radius=platform_radius, anchors=anchors)
    urdf_names(assembly)  # every link/joint name unique, before xacro runs
    return assembly


def _leg(leg_name: str, mount: Placement, chain, where: str, library: Path | None = None) -> AssemblyLeg:
    """One leg from its module list; ``where`` is the list's key path (``FILE: legs[i].modules``)."""
    if not isinstance(chain, list) or not chain:
        raise ConfigError(f"{where}: must be a non-empty list of modules")
    if len(chain) > 100:
        raise ConfigError(f"{where}: at most 100 modules in a leg, got {len(chain)}")
    parent = f"{leg_name}_mount"
    counts: dict[str, int] = {}
    n_joints = 0
    instances = []
    for k, mcfg in enumerate(chain):
        key = f"{where}[{k}]"
        mcfg = _mapping(mcfg, key)
        if "module" not in mcfg:
            raise ConfigError(f"{key}: missing 'module'")
        if not isinstance(mcfg["module"], str):
            raise ConfigError(f"{key}.module: expected a module name, got {mcfg['module']!r}")
        mtype = modules.module_type(mcfg["module"], f"{key}.module")
        mw = f"{key} ({mtype.name})"
        unknown = set(map(str, mcfg)) - _MODULE_KEYS - set(mtype.params)
        if unknown:
            raise ConfigError(f"{mw}: unknown parameter(s) {sorted(unknown)}; "
                              f"it takes {sorted(set(mtype.params) | (_MODULE_KEYS - {'module'}))}")
        params = {}
        for p in mtype.required:
            if p not in mcfg:
                raise ConfigError(f"{mw}: missing parameter '{p}'")
        for p in mtype.params:
            if p in mcfg:
                params[p] = (_size(mcfg[p], f"{key}.{p}") if p in _SIZES
                             else _angle(mcfg[p], f"{key}.{p}"))
        if "lower" in params and "upper" in params and params["lower"] >= params["upper"]:
            raise ConfigError(f"{mw}: lower limit must be below upper limit")
        model = mcfg.get("model")
        if model is not None:
            model = _name(model, f"{key}.model")
        model = modules.check_model(mtype, model, mw, library)
        if mtype.joint in ("revolute", "prismatic"):
            n_joints += 1
            default_name = f"{leg_name}_q{n_joints}"
        elif mtype.joint == "spherical":
            default_name = f"{leg_name}_end"
        else:
            counts[mtype.name] = counts.get(mtype.name, 0) + 1
            default_name = f"{leg_name}_{mtype.name}{counts[mtype.name]}"
        active = mcfg.get("active", mtype.active_by_default)
        if not isinstance(active, bool):
            raise ConfigError(f"{key}.active: must be true or false")
        if active and mtype.joint not in ("revolute", "prismatic"):
            raise ConfigError(f"{mw}: only a 1-DOF joint module can be active")
        inst = ModuleInstance(mtype=mtype, name=_name(mcfg.get("name", default_name), f"{key}.name"),
                              parent=parent, placement=_placement(mcfg, key), model=model,
                              params=params, active=active, key=f"{key}.name")
        instances.append(inst)
        parent = inst.output_link
    spherical = [m for m in instances if m.mtype.joint == "spherical"]
    if instances[-1].mtype.joint != "spherical" or len(spherical) != 1:
        raise ConfigError(f"{where}: a leg must end in exactly one spherical_joint (its last module)")
    if n_joints == 0:
        raise ConfigError(f"{where}: a leg needs at least one 1-DOF joint before the spherical joint")
    if not any(m.active for m in instances):
        raise ConfigError(f"{where}: a leg needs at least one active joint")
    return AssemblyLeg(name=leg_name, mount=mount, modules=tuple(instances))


def urdf_names(assembly: Assembly) -> dict[str, str]:
    """Every URDF link and joint name the macros will make, with the configuration
    key it comes from (``{'leg1_q1_housing': 'FILE: leg_template[0].name (leg1)', ...}``).

    Raises ConfigError on the first name made twice: URDF links and joints, and
    Pinocchio's frames (which hold both), must all be distinct.
    """
    made: dict[str, str] = {}
    src = str(assembly.source)

    def make(name: str, key: str) -> None:
        if name in made:
            other = made[name].removeprefix(f"{src}: ")
            raise ConfigError(f"{key}: makes the URDF name '{name}'"
                              + (" twice" if made[name] == key else f", which {other} makes too")
                              + "; give the module another name")
        made[name] = key

    for name in modules.RESERVED_NAMES:
        made[name] = f"Pinocchio (its own '{name}')"
    make(assembly.base_link, f"{src}: the base")
    make(assembly.platform_link, f"{src}: the platform")
    make(f"{assembly.platform_link}_float", f"{src}: the platform")
    for i, (anchor, _) in enumerate(assembly.anchors):
        make(anchor, f"{src}: platform.anchors[{i}]")
        make(f"{anchor}_joint", f"{src}: platform.anchors[{i}]")
    for i, leg in enumerate(assembly.legs):
        make(leg.mount_link, f"{src}: legs[{i}].name (leg {leg.name})")
        make(f"{leg.mount_link}_joint", f"{src}: legs[{i}].name (leg {leg.name})")
        for m in leg.modules:
            for pattern in m.mtype.makes:
                make(pattern.format(name=m.name), f"{m.key} (leg {leg.name}, {m.mtype.name} '{m.name}')")
    return made


def _mounts(spec, where: str):
    """Leg mounts: a list of placements, or polar {radius, height, angles_deg[, yaw_deg]}.

    Polar mounts face the centre (yaw = angle + 180 deg) unless ``yaw_deg`` is given,
    which is how the paper's T_B,i0 are built (section 5).
    """
    if spec is None:
        return None
    if isinstance(spec, list):
        return [_placement(m, f"{where}: mounts[{i}]") for i, m in enumerate(spec)]
    spec = _mapping(spec, f"{where}: mounts")
    r = _size(spec.get("radius"), f"{where}: mounts.radius")
    h = _position(spec.get("height", 0.0), f"{where}: mounts.height")
    angles = _numbers(spec.get("angles_deg"), None, f"{where}: mounts.angles_deg", ANGLE_DEG_MAX)
    yaws = spec.get("yaw_deg")
    yaws = ([a + 180.0 for a in angles] if yaws is None
            else _numbers(yaws, len(angles), f"{where}: mounts.yaw_deg", ANGLE_DEG_MAX))
    return [Placement((r * _cosd(a), r * _sind(a), h), (0.0, 0.0, _wrap(math.radians(y))))
            for a, y in zip(angles, yaws)]


def _anchors(spec, where: str):
    """Platform anchor points p''_i: a list of [x, y, z] or polar {radius, angles_deg[, z]}."""
    if spec is None:
        raise ConfigError(f"{where}: missing")
    if isinstance(spec, list):
        return [tuple(_numbers(p, 3, f"{where}[{i}]", POSITION_MAX)) for i, p in enumerate(spec)]
    spec = _mapping(spec, where)
    r = _size(spec.get("radius"), f"{where}.radius")
    z = _position(spec.get("z", 0.0), f"{where}.z")
    angles = _numbers(spec.get("angles_deg"), None, f"{where}.angles_deg", ANGLE_DEG_MAX)
    return [(r * _cosd(a), r * _sind(a), z) for a in angles]


def _placement(spec, where: str) -> Placement:
    """``xyz`` (m) and ``rpy`` (rad) or ``rpy_deg`` of the mapping ``spec`` at key path ``where``."""
    spec = _mapping(spec, where)
    xyz = _numbers(spec.get("xyz", [0, 0, 0]), 3, f"{where}.xyz", POSITION_MAX)
    if "rpy" in spec and "rpy_deg" in spec:
        raise ConfigError(f"{where}: give 'rpy' (rad) or 'rpy_deg', not both")
    if "rpy_deg" in spec:
        rpy = [math.radians(a) for a in _numbers(spec["rpy_deg"], 3, f"{where}.rpy_deg", ANGLE_DEG_MAX)]
    else:
        rpy = _numbers(spec.get("rpy", [0, 0, 0]), 3, f"{where}.rpy", ANGLE_MAX)
    return Placement((xyz[0], xyz[1], xyz[2]), (rpy[0], rpy[1], rpy[2]))


def _mapping(value, where: str) -> dict:
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
    return value


def _name(value, where: str) -> str:
    """A name of the configuration: text matching :data:`NAME_PATTERN`, at most :data:`NAME_MAX` long."""
    if not isinstance(value, str):
        raise ConfigError(f"{where}: expected a name, got {value!r}")
    if not value:
        raise ConfigError(f"{where}: empty name")
    if len(value) > NAME_MAX or not NAME_PATTERN.fullmatch(value):
        shown = value if len(value) <= 40 else value[:37] + "..."
        raise ConfigError(f"{where}: {shown!r} is not a valid name (a letter, then letters, digits "
                          f"or _, at most {NAME_MAX} characters)")
    return value


def _number(value, where: str, low: float = -math.inf, high: float = math.inf, unit: str = "") -> float:
    """A finite number in [low, high] (``unit`` for the message)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    if not low <= value <= high:
        raise ConfigError(f"{where}: {value!r} is outside the accepted range [{low:g}, {high:g}]{unit}")
    return value


def _size(value, where: str) -> float:
    """A size (length, radius, stroke, thickness) in [SIZE_MIN, SIZE_MAX] m."""
    return _number(value, where, SIZE_MIN, SIZE_MAX, " m")


def _position(value, where: str) -> float:
    return _number(value, where, -POSITION_MAX, POSITION_MAX, " m")


def _angle(value, where: str) -> float:
    return _number(value, where, -ANGLE_MAX, ANGLE_MAX, " rad")


def _numbers(value, n: int | None, where: str, bound: float) -> list[float]:
    """A list of ``n`` (any number if None, at most 100) numbers each within +-``bound``."""
    if not isinstance(value, list) or (n is not None and len(value) != n) or not value or len(value) > 100:
        size = f"{n} numbers" if n else "a list of numbers"
        raise ConfigError(f"{where}: expected {size}, got {value!r}"[:300])
    return [_number(v, where, -bound, bound) for v in value]


def _cosd(a: float) -> float:
    """cos of an angle in degrees, exact at multiples of 90 (so 0.5*sqrt(3)-type values stay clean)."""
    return math.cos(math.radians(a)) if a % 90 else float(round(math.cos(math.radians(a))))


def _sind(a: float) -> float:
    return math.sin(math.radians(a)) if a % 90 else float(round(math.sin(math.radians(a))))


def _wrap(a: float) -> float:
    """Angle in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


# ---------------------------------------------------------------- writing

XACRO_NS = "http://www.ros.org/wiki/xacro"
MACROS_DIR = "urdf_modules"          # where a portable folder keeps its copy of the macros
#: The xacro properties that read ``calibration:="robot=NAME JOINT=x,y,z,roll,pitch,yaw ..."``
#: (corrected joint origins, m and rad, as ``modular-pkm check-calibration FILE --xacro-arg``
#: prints them) into ``calibration`` (``{joint: {xyz: [..], rpy: [..]}}``), in order; ``{robot}``
#: is the validated robot name. The argument is command-line text, never a file: xacro's only
#: file readers evaluate what they read (``xacro.load_yaml`` runs the text of ``!radians``
#: tags as Python, an include is xacro code), so a calibration a user got from someone else
#: must not reach them (docs/concepts/trust.md). Each check is a ``lazy_eval="false"`` property,
#: empty or ``xacro.fatal`` (xacro exits 2, no URDF); the values are split and parsed by
#: ``float()`` only after every one of them is made of digits, ``.``, ``e``, ``+`` and ``-``.
CALIBRATION_PROPERTIES = (
    ("calibration_pairs", "${[t.split('=') for t in xacro.tokenize(xacro.arg('calibration'), ' \\t\\r\\n')]}"),
    ("calibration_form", "${xacro.fatal('calibration:=' + xacro.arg('calibration')[:60], 'is not robot={robot} "
                         "JOINT=x,y,z,roll,pitch,yaw ... (what `modular-pkm check-calibration FILE --xacro-arg` "
                         "prints; xacro is not given the file itself)') "
                         "if [p for p in calibration_pairs if len(p) != 2] else ''}"),
    ("calibration_robot", "${xacro.fatal('calibration:= is a calibration of robot', "
                          "' '.join([v for k, v in calibration_pairs if k == 'robot']) or '(none: no robot=NAME)', "
                          "'not of {robot}') if calibration_pairs and "
                          "[v for k, v in calibration_pairs if k == 'robot'] != ['{robot}'] else ''}"),
    ("calibration_values", "${[(k, v.split(',')) for k, v in calibration_pairs if k != 'robot']}"),
    ("calibration_shape", "${xacro.fatal('calibration:= gives joint', ' '.join(python.sorted(python.set("
                          "[k for k, v in calibration_values if [j for j, w in calibration_values].count(k) > 1]))), "
                          "'twice') if python.len(python.set([k for k, v in calibration_values])) != "
                          "python.len(calibration_values) else "
                          "xacro.fatal('calibration:= gives joint', ' '.join([k for k, v in calibration_values "
                          "if python.len(v) != 6 or [x for x in v if not x or x.strip('0123456789.eE+-')]]), "
                          "'other than 6 plain numbers x,y,z,roll,pitch,yaw') if [k for k, v in calibration_values "
                          "if python.len(v) != 6 or [x for x in v if not x or x.strip('0123456789.eE+-')]] else ''}"),
    ("calibration", "${dict([(k, dict(xyz=[python.float(x) for x in v[:3]], rpy=[python.float(x) for x in v[3:]])) "
                    "for k, v in calibration_values])}"),
    ("calibration_finite", "${xacro.fatal('calibration:= gives joint', ' '.join([k for k, o in calibration.items() "
                           "if not python.all([x - x == 0 for x in o['xyz'] + o['rpy']])]), 'a number that is not "
                           "finite') if [k for k, o in calibration.items() if not python.all([x - x == 0 for x in "
                           "o['xyz'] + o['rpy']])] else ''}"),
)
#: After every module: a calibration of joints the robot does not have is refused (it would
#: silently give the nominal robot); ``calibration_used`` is filled by ``joint_origin``.
CALIBRATION_CHECK_USED = ("calibration_unknown",
                          "${xacro.fatal('calibration:= gives joints robot {robot} does not have:', "
                          "' '.join(python.sorted(python.set(calibration) - python.set(calibration_used)))) "
                          "if python.set(calibration) - python.set(calibration_used) else ''}")


def _f(x: float) -> str:
    return repr(float(x) + 0.0)


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _xacro(tag: str) -> str:
    return f"{{{XACRO_NS}}}{tag}"


def header_comment(assembly: Assembly) -> str:
    """The comment above the robot in the xacro document (and so in its URDF): who made it from what."""
    from modular_pkm.support.version import __version__

    return xml_comment_text(f"{GENERATED_MARK} {__version__} from {assembly.source.name}: edit the configuration, "
                            "not this file. Expand it with: xacro robot.urdf.xacro (calibrated: add the one argument that "
                            "modular-pkm check-calibration prints for C.calibration.yaml with its xacro-arg option)")


def xacro_tree(assembly: Assembly, include_dir: str = MACROS_DIR,
               calibration_default: str = "") -> etree._ElementTree:
    """The assembled robot as a xacro document (an lxml tree) calling the library's macros.

    ``include_dir`` prefixes the macro file names (``urdf_modules`` beside the file,
    or ``$(find PKG)/urdf/modules`` in a ROS package); ``calibration_default`` is the
    default of the ``calibration`` argument. Every attribute is a validated name, a
    number we format, or one of those two strings: no configuration text is evaluated.
    """
    root = etree.Element("robot", nsmap={"xacro": XACRO_NS})
    root.set("name", assembly.name)
    doc = etree.ElementTree(root)
    root.addprevious(etree.Comment(header_comment(assembly)))

    def call(macro: str, **attrs) -> None:
        el = etree.SubElement(root, _xacro(macro))
        for k, v in attrs.items():
            el.set(k, v)

    for f in modules.MACRO_FILES:
        call("include", filename=f"{include_dir}/{f}")
    # calibration:=... replaces the nominal origins of the joints it lists (after the
    # includes, so it overrides common.xacro's empty default).
    call("arg", name="calibration", default=calibration_default)
    for prop, expr in CALIBRATION_PROPERTIES:
        call("property", name=prop, value=expr.replace("{robot}", assembly.name), lazy_eval="false")
    call("base_plate", name=assembly.base_link, radius=_f(assembly.base_radius))
    for leg in assembly.legs:
        root.append(etree.Comment(xml_comment_text(f"{leg.name}: " + " -> ".join(m.mtype.name for m in leg.modules))))
        call("leg_mount", name=leg.mount_link, parent=assembly.base_link, xyz=_vec(leg.mount.xyz),
             rpy=_vec(leg.mount.rpy), height=_f(max(leg.mount.xyz[2], 0.01)))
        for m in leg.modules:
            attrs = {"name": m.name, "parent": m.parent, "xyz": _vec(m.placement.xyz),
                     "rpy": _vec(m.placement.rpy)}
            if m.model is not None:
                attrs["model"] = m.model
            attrs.update({k: _f(v) for k, v in m.params.items()})
            call(m.mtype.name, **attrs)
    call("platform", name=assembly.platform_link, parent=assembly.base_link, radius=_f(assembly.platform_radius))
    for name, p in assembly.anchors:
        call("platform_anchor", name=name, parent=assembly.platform_link, xyz=_vec(p))
    call("property", name=CALIBRATION_CHECK_USED[0], value=CALIBRATION_CHECK_USED[1].replace("{robot}", assembly.name),
         lazy_eval="false")
    return doc


def to_xacro(assembly: Assembly, include_dir: str = MACROS_DIR, calibration_default: str = "") -> str:
    """:func:`xacro_tree` as text (``robot.urdf.xacro``)."""
    return etree.tostring(xacro_tree(assembly, include_dir, calibration_default), xml_declaration=True,
                          encoding="UTF-8", pretty_print=True).decode("utf-8")


def sidecar(assembly: Assembly) -> dict:
    """The sidecar ``robot.yaml``: Gepetto's closed-loop keys plus our ``legs`` and ``platform``."""
    legs = [{"name": leg.name,
             "joints": [m.name for m in leg.joints],
             "active": [m.name for m in leg.joints if m.active],
             "end": leg.end_link} for leg in assembly.legs]
    return {
        "name": assembly.name,
        "closed_loop": [[leg.end_link, anchor] for leg, (anchor, _) in zip(assembly.legs, assembly.anchors)],
        "type": ["3D"] * len(assembly.legs),
        "name_mot": [j for leg in legs for j in leg["active"]],
        "joint_name": [], "joint_type": [],    # Gepetto's loader indexes both (no joint rewrites here)
        "legs": legs,
        "platform": {"link": assembly.platform_link, "anchors": [a for a, _ in assembly.anchors]},
    }


