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
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import yaml

from . import modules
from .errors import UserError, file_error
from .sidecar import GENERATED_MARK, dump_sidecar

_MODULE_KEYS = {"module", "name", "model", "xyz", "rpy", "rpy_deg", "active"}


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

    @property
    def output_link(self) -> str:
        return self.mtype.output.format(name=self.name)


@dataclass(frozen=True)
class Leg:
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
    legs: tuple[Leg, ...]
    platform_link: str
    platform_radius: float
    anchors: tuple[tuple[str, tuple[float, float, float]], ...]


# ---------------------------------------------------------------- reading

def load_config(path, library: Path | None = None) -> Assembly:
    """Read and validate a configuration file; raise :class:`UserError` on bad input.

    ``library`` is the module library folder (default: the installed one); its
    ``catalogue.yaml`` says which models exist.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise file_error(path, "file not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise file_error(path, f"cannot read ({exc.__class__.__name__})") from None
    try:
        cfg = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise file_error(path, f"not valid YAML{at}") from None
    if not isinstance(cfg, dict):
        raise file_error(path, "expected a YAML mapping at the top (name, mounts, legs, platform)")
    return assembly_from_dict(cfg, path, library)


def assembly_from_dict(cfg: dict, source: Path, library: Path | None = None) -> Assembly:
    """Validate a configuration mapping (see the module docstring) into an :class:`Assembly`."""
    where = str(source)
    known = {"name", "description", "base", "mounts", "leg_template", "legs", "platform"}
    unknown = set(cfg) - known
    if unknown:
        raise UserError(f"{where}: unknown top-level key(s) {sorted(unknown)} (known: {sorted(known)})")
    name = str(cfg.get("name") or source.stem)
    base = _mapping(cfg.get("base", {}), f"{where}: base")
    base_radius = _number(base.get("radius", 0.6), f"{where}: base.radius", positive=True)

    legs_cfg = cfg.get("legs")
    template = cfg.get("leg_template")
    mounts = _mounts(cfg.get("mounts"), where)
    if legs_cfg is None:
        if template is None or mounts is None:
            raise UserError(f"{where}: give 'legs', or 'leg_template' and 'mounts'")
        legs_cfg = [{} for _ in mounts]
    if not isinstance(legs_cfg, list) or len(legs_cfg) < 2:
        raise UserError(f"{where}: 'legs' must be a list of at least two legs")
    if mounts is not None and len(mounts) != len(legs_cfg):
        raise UserError(f"{where}: {len(mounts)} mounts for {len(legs_cfg)} legs")

    legs = []
    for i, leg_cfg in enumerate(legs_cfg):
        lw = f"{where}: legs[{i}]"
        leg_cfg = _mapping(leg_cfg, lw)
        leg_name = str(leg_cfg.get("name", f"leg{i + 1}"))
        if "mount" in leg_cfg:
            mount = _placement(leg_cfg["mount"], f"{lw}.mount")
        elif mounts is not None:
            mount = mounts[i]
        else:
            raise UserError(f"{lw}: no 'mount' and no top-level 'mounts'")
        chain = leg_cfg.get("modules", template)
        if chain is None:
            raise UserError(f"{lw}: no 'modules' and no 'leg_template'")
        legs.append(_leg(leg_name, mount, chain, lw, library))
    names = [leg.name for leg in legs]
    if len(set(names)) != len(names):
        raise UserError(f"{where}: leg names must be distinct, got {names}")

    plat = _mapping(cfg.get("platform"), f"{where}: platform")
    platform_radius = _number(plat.get("radius", 0.45), f"{where}: platform.radius", positive=True)
    anchor_pts = _anchors(plat.get("anchors"), f"{where}: platform.anchors")
    if len(anchor_pts) != len(legs):
        raise UserError(f"{where}: platform has {len(anchor_pts)} anchors for {len(legs)} legs")
    anchors = tuple((f"anchor{i + 1}", p) for i, p in enumerate(anchor_pts))
    assembly = Assembly(name=name, source=source, base_link="base", base_radius=base_radius,
                        legs=tuple(legs), platform_link="platform",
                        platform_radius=platform_radius, anchors=anchors)
    _check_unique_names(assembly, where)
    return assembly


def _leg(leg_name: str, mount: Placement, chain, where: str, library: Path | None = None) -> Leg:
    if not isinstance(chain, list) or not chain:
        raise UserError(f"{where}: modules must be a non-empty list")
    parent = f"{leg_name}_mount"
    counts: dict[str, int] = {}
    n_joints = 0
    instances = []
    for k, mcfg in enumerate(chain):
        mw = f"{where}.modules[{k}]"
        mcfg = _mapping(mcfg, mw)
        if "module" not in mcfg:
            raise UserError(f"{mw}: missing 'module'")
        mtype = modules.module_type(str(mcfg["module"]), mw)
        mw = f"{mw} ({mtype.name})"
        unknown = set(mcfg) - _MODULE_KEYS - set(mtype.params)
        if unknown:
            raise UserError(f"{mw}: unknown parameter(s) {sorted(unknown)}; "
                            f"it takes {sorted(set(mtype.params) | (_MODULE_KEYS - {'module'}))}")
        params = {}
        for p in mtype.required:
            if p not in mcfg:
                raise UserError(f"{mw}: missing parameter '{p}'")
        for p in mtype.params:
            if p in mcfg:
                params[p] = _number(mcfg[p], f"{mw}: {p}", positive=p in ("length", "length1", "length2", "stroke", "thickness"))
        if "lower" in params and "upper" in params and params["lower"] >= params["upper"]:
            raise UserError(f"{mw}: lower limit must be below upper limit")
        model = modules.check_model(mtype, mcfg.get("model"), mw, library)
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
            raise UserError(f"{mw}: 'active' must be true or false")
        if active and mtype.joint not in ("revolute", "prismatic"):
            raise UserError(f"{mw}: only a 1-DOF joint module can be active")
        inst = ModuleInstance(mtype=mtype, name=str(mcfg.get("name", default_name)), parent=parent,
                              placement=_placement(mcfg, mw), model=model, params=params,
                              active=active)
        instances.append(inst)
        parent = inst.output_link
    spherical = [m for m in instances if m.mtype.joint == "spherical"]
    if instances[-1].mtype.joint != "spherical" or len(spherical) != 1:
        raise UserError(f"{where}: a leg must end in exactly one spherical_joint (its last module)")
    if n_joints == 0:
        raise UserError(f"{where}: a leg needs at least one 1-DOF joint before the spherical joint")
    if not any(m.active for m in instances):
        raise UserError(f"{where}: a leg needs at least one active joint")
    return Leg(name=leg_name, mount=mount, modules=tuple(instances))


def _check_unique_names(assembly: Assembly, where: str) -> None:
    """Every link and joint name the macros will make must be unique in the URDF."""
    seen: dict[str, str] = {}
    for leg in assembly.legs:
        for m in leg.modules:
            if m.name in seen:
                raise UserError(f"{where}: module name '{m.name}' used twice ({seen[m.name]} and {leg.name})")
            seen[m.name] = leg.name
        if leg.mount_link in seen:
            raise UserError(f"{where}: name '{leg.mount_link}' used twice")
        seen[leg.mount_link] = leg.name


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
    r = _number(spec.get("radius"), f"{where}: mounts.radius", positive=True)
    h = _number(spec.get("height", 0.0), f"{where}: mounts.height")
    angles = _numbers(spec.get("angles_deg"), None, f"{where}: mounts.angles_deg")
    yaws = spec.get("yaw_deg")
    yaws = [a + 180.0 for a in angles] if yaws is None else _numbers(yaws, len(angles), f"{where}: mounts.yaw_deg")
    return [Placement((r * _cosd(a), r * _sind(a), h), (0.0, 0.0, _wrap(math.radians(y))))
            for a, y in zip(angles, yaws)]


def _anchors(spec, where: str):
    """Platform anchor points p''_i: a list of [x, y, z] or polar {radius, angles_deg[, z]}."""
    if spec is None:
        raise UserError(f"{where}: missing")
    if isinstance(spec, list):
        return [tuple(_numbers(p, 3, f"{where}[{i}]")) for i, p in enumerate(spec)]
    spec = _mapping(spec, where)
    r = _number(spec.get("radius"), f"{where}.radius", positive=True)
    z = _number(spec.get("z", 0.0), f"{where}.z")
    angles = _numbers(spec.get("angles_deg"), None, f"{where}.angles_deg")
    return [(r * _cosd(a), r * _sind(a), z) for a in angles]


def _placement(spec, where: str) -> Placement:
    spec = _mapping(spec, where)
    xyz = _numbers(spec.get("xyz", [0, 0, 0]), 3, f"{where}: xyz")
    if "rpy" in spec and "rpy_deg" in spec:
        raise UserError(f"{where}: give 'rpy' (rad) or 'rpy_deg', not both")
    if "rpy_deg" in spec:
        rpy = [math.radians(a) for a in _numbers(spec["rpy_deg"], 3, f"{where}: rpy_deg")]
    else:
        rpy = _numbers(spec.get("rpy", [0, 0, 0]), 3, f"{where}: rpy")
    return Placement((xyz[0], xyz[1], xyz[2]), (rpy[0], rpy[1], rpy[2]))


def _mapping(value, where: str) -> dict:
    if not isinstance(value, dict):
        raise UserError(f"{where}: expected a mapping, got {type(value).__name__}")
    return value


def _number(value, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UserError(f"{where}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or (positive and value <= 0):
        raise UserError(f"{where}: expected a {'positive ' if positive else ''}finite number, got {value!r}")
    return value


def _numbers(value, n: int | None, where: str) -> list[float]:
    if not isinstance(value, list) or (n is not None and len(value) != n) or not value:
        size = f"{n} numbers" if n else "a list of numbers"
        raise UserError(f"{where}: expected {size}, got {value!r}")
    return [_number(v, where) for v in value]


def _cosd(a: float) -> float:
    """cos of an angle in degrees, exact at multiples of 90 (so 0.5*sqrt(3)-type values stay clean)."""
    return math.cos(math.radians(a)) if a % 90 else float(round(math.cos(math.radians(a))))


def _sind(a: float) -> float:
    return math.sin(math.radians(a)) if a % 90 else float(round(math.sin(math.radians(a))))


def _wrap(a: float) -> float:
    """Angle in (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


# ---------------------------------------------------------------- writing

def _f(x: float) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def to_xacro(assembly: Assembly, library: Path | None = None) -> str:
    """The assembled robot as a ``.urdf.xacro`` document calling the library's macros."""
    library = Path(library or modules.library_dir())
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- {GENERATED_MARK} from {assembly.source.name}: edit the configuration, not this file. -->",
        f'<robot name="{assembly.name}" xmlns:xacro="http://www.ros.org/wiki/xacro">',
    ]
    lines += [f'  <xacro:include filename="{library / f}"/>' for f in modules.MACRO_FILES]
    lines.append(f'  <xacro:base_plate name="{assembly.base_link}" radius="{_f(assembly.base_radius)}"/>')
    for leg in assembly.legs:
        lines.append(f"  <!-- {leg.name}: {' -> '.join(m.mtype.name for m in leg.modules)} -->")
        lines.append(f'  <xacro:leg_mount name="{leg.mount_link}" parent="{assembly.base_link}" '
                     f'xyz="{_vec(leg.mount.xyz)}" rpy="{_vec(leg.mount.rpy)}" '
                     f'height="{_f(max(leg.mount.xyz[2], 0.01))}"/>')
        for m in leg.modules:
            attrs = [f'name="{m.name}"', f'parent="{m.parent}"',
                     f'xyz="{_vec(m.placement.xyz)}"', f'rpy="{_vec(m.placement.rpy)}"']
            if m.model is not None:
                attrs.append(f'model="{m.model}"')
            attrs += [f'{k}="{_f(v)}"' for k, v in m.params.items()]
            lines.append(f"  <xacro:{m.mtype.name} {' '.join(attrs)}/>")
    lines.append(f'  <xacro:platform name="{assembly.platform_link}" parent="{assembly.base_link}" '
                 f'radius="{_f(assembly.platform_radius)}"/>')
    for name, p in assembly.anchors:
        lines.append(f'  <xacro:platform_anchor name="{name}" parent="{assembly.platform_link}" xyz="{_vec(p)}"/>')
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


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


def generate(config_path, out_dir, force: bool = False, stem: str = "robot",
             library: Path | None = None) -> dict[str, Path]:
    """Write ``OUT/robot.urdf.xacro``, ``OUT/robot.urdf`` and ``OUT/robot.yaml`` from a configuration.

    Nothing is written if the configuration is bad or xacro fails. A file that
    exists and was not written by modular-pkm is left alone unless ``force``;
    the configuration file itself is never overwritten.
    """
    from .urdf_io import write_text_atomic

    config_path = Path(config_path)
    assembly = load_config(config_path, library)
    out_dir = Path(out_dir)
    paths = {"xacro": out_dir / f"{stem}.urdf.xacro", "urdf": out_dir / f"{stem}.urdf",
             "sidecar": out_dir / f"{stem}.yaml"}
    for p in paths.values():
        if p.exists() and p.resolve() == config_path.resolve():
            raise file_error(p, "is the input configuration; choose another output folder")
        if p.exists() and not force and GENERATED_MARK not in p.read_text(errors="replace")[:600]:
            raise file_error(p, "exists and was not written by modular-pkm (use --force to overwrite)")
    if out_dir.exists() and not out_dir.is_dir():
        raise file_error(out_dir, "is not a folder")

    xacro_text = to_xacro(assembly, library)
    # Expand in a scratch file first so a xacro failure writes nothing in OUT.
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = out_dir / f".{stem}.{os.getpid()}.urdf.xacro"
    try:
        tmp.write_text(xacro_text)
        urdf_text = modules.expand_xacro_file(tmp)
    finally:
        tmp.unlink(missing_ok=True)
    urdf_text = _mark_urdf(urdf_text, config_path.name)
    write_text_atomic(paths["xacro"], xacro_text)
    write_text_atomic(paths["urdf"], urdf_text)
    write_text_atomic(paths["sidecar"], dump_sidecar(sidecar(assembly), config_path.name))
    return paths


def _mark_urdf(urdf_text: str, source: str) -> str:
    """Put our 'generated' comment right after the XML declaration (xacro adds its own block)."""
    decl_end = urdf_text.find("?>") + 2 if urdf_text.startswith("<?xml") else 0
    return (urdf_text[:decl_end] + f"\n<!-- {GENERATED_MARK} from {source} -->"
            + urdf_text[decl_end:])
