"""The URDF of an assembly without xacro: the library's macros written out in Python.

:func:`urdf_text` gives, byte for byte, what xacro makes of the assembly's xacro document
(:func:`modular_pkm.description.assembly.to_xacro`) with the installed macros and no
``calibration:=`` argument: the same elements in the same order, each number the value the
macro's expression computes (Python arithmetic in the macro's order, printed by ``str``), the
attributes sorted and indented as ``toprettyxml(indent="  ")`` writes them.
tests/test_design_build.py checks it against xacro for every shipped configuration and a sample
of designs. The design loop (:mod:`modular_pkm.design.build`) uses it; ``generate`` still writes
the xacro document and expands it with xacro, as a user would.

A catalogue is a mapping read once per process (:func:`modular_pkm.description.modules.load_catalogue`).
Each ``_m_*`` function is the macro of that name in ``urdf_modules/*.xacro``; a change to a
macro needs the same change here (the test says where they differ).
"""
from __future__ import annotations

import re
from math import pi
from typing import Any, Union

from modular_pkm.description.assembly import Assembly, _f, _vec, header_comment

Num = Union[int, float]
#: (tag, attributes, children)
Element = tuple[str, dict, list]


def E(tag: str, attrs: dict | None = None, *children: Element) -> Element:
    return tag, {k: v if isinstance(v, str) else str(v) for k, v in (attrs or {}).items()}, list(children)


def _num(text: str) -> Any:
    """A macro parameter as xacro reads it (int, then float, else the text)."""
    for f in (int, float):
        try:
            return f(text)
        except ValueError:
            pass
    return text


def _s(*parts: Any) -> str:
    return " ".join(str(p) for p in parts)


def _origin(xyz: str = "0 0 0", rpy: str = "0 0 0") -> Element:
    return E("origin", {"xyz": xyz, "rpy": rpy})


def _material(name: str, rgba: str) -> Element:
    return E("material", {"name": name}, E("color", {"rgba": rgba}))


def _visual(origin: Element | None, geometry: Element, material: Element) -> Element:
    return E("visual", None, *([origin] if origin else []), E("geometry", None, geometry), material)


def _collision(origin: Element | None, geometry: Element) -> Element:
    return E("collision", None, *([origin] if origin else []), E("geometry", None, geometry))


def _fixed(name: str, parent: str, child: str, origin: Element, kind: str = "fixed") -> Element:
    return E("joint", {"name": name, "type": kind}, E("parent", {"link": parent}), E("child", {"link": child}), origin)


def _box_inertial(m: Num, x: Num, y: Num, z: Num, cx: Num = 0, cy: Num = 0, cz: Num = 0) -> Element:
    return E("inertial", None, _origin(_s(cx, cy, cz)), E("mass", {"value": m}),
             E("inertia", {"ixx": m * (y * y + z * z) / 12.0, "ixy": "0", "ixz": "0",
                           "iyy": m * (x * x + z * z) / 12.0, "iyz": "0", "izz": m * (x * x + y * y) / 12.0}))


def _tube_inertial(m: Num, ro: Num, ri: Num, h: Num, cx: Num = 0, cy: Num = 0, cz: Num = 0,
                   rpy: str = "0 0 0") -> Element:
    return E("inertial", None, _origin(_s(cx, cy, cz), rpy), E("mass", {"value": m}),
             E("inertia", {"ixx": m * (3.0 * (ro * ro + ri * ri) + h * h) / 12.0, "ixy": "0", "ixz": "0",
                           "iyy": m * (3.0 * (ro * ro + ri * ri) + h * h) / 12.0, "iyz": "0",
                           "izz": m * (ro * ro + ri * ri) / 2.0}))


def _sphere_inertial(m: Num, r: Num) -> Element:
    return E("inertial", None, _origin(), E("mass", {"value": m}),
             E("inertia", {"ixx": 0.4 * m * r * r, "ixy": "0", "ixz": "0", "iyy": 0.4 * m * r * r, "iyz": "0",
                           "izz": 0.4 * m * r * r}))


def _box(x: Any, y: Any, z: Any) -> Element:
    return E("box", {"size": _s(x, y, z)})


def _cyl(radius: Num, length: Num) -> Element:
    return E("cylinder", {"radius": radius, "length": length})


def _limit(c: dict, p: dict, effort: Any, velocity: Any) -> Element:
    return E("limit", {"lower": p.get("lower", c["lower"]), "upper": p.get("upper", c["upper"]),
                       "effort": effort, "velocity": velocity})


def _moving(name: str, kind: str, parent: str, limit: Element, dynamics: Element | None) -> Element:
    return E("joint", {"name": name, "type": kind}, E("parent", {"link": parent}),
             E("child", {"link": f"{name}_link"}), _origin(), E("axis", {"xyz": "0 0 1"}), limit,
             *([dynamics] if dynamics else []))


def _link(name: str, *children: Element) -> Element:
    return E("link", {"name": name}, *children)


# ---------------------------------------------------------------- the macros

def _m_rotary_actuator(cat: dict, name: str, parent: str, origin: Element, model: str, p: dict) -> list[Element]:
    c = cat["rotary_actuators"][model]
    cube = _box(c["cube"], c["cube"], c["cube"])
    z = 0.5 * c["cube"] + 0.5 * c["flange_thickness"]
    flange = _cyl(0.5 * c["flange_diameter"], c["flange_thickness"])
    return [_fixed(f"{name}_mount", parent, f"{name}_housing", origin),
            _link(f"{name}_housing", _visual(None, cube, _material("pkm_actuator", "0.15 0.35 0.75 1")),
                  _collision(None, cube),
                  _box_inertial(c["mass"] - c["output_mass"], c["cube"], c["cube"], c["cube"])),
            _moving(name, "revolute", f"{name}_housing", _limit(c, p, c["effort"], c["velocity"]),
                    E("dynamics", {"damping": c["damping"], "friction": c["friction"]})),
            _link(f"{name}_link", _visual(_origin(_s(0, 0, z)), flange, _material("pkm_flange", "0.75 0.75 0.78 1")),
                  _collision(_origin(_s(0, 0, z)), flange),
                  _tube_inertial(c["output_mass"], 0.5 * c["flange_diameter"], 0, c["flange_thickness"], cz=z))]


def _rail(c: dict, name: str, parent: str, origin: Element, stroke: Num, kind: str, limit: Element,
          rail_colour: tuple[str, str], carriage_colour: tuple[str, str]) -> list[Element]:
    """The linear actuator and the linear guide: the same rail and carriage."""
    rail_length = stroke + c["rail_extra"]
    rail = _box(c["width"], c["width"], rail_length)
    cx = 0.5 * c["width"] + 0.5 * c["carriage_height"]
    carriage = _box(c["carriage_height"], c["width"], c["carriage_length"])
    return [_fixed(f"{name}_mount", parent, f"{name}_rail", origin),
            _link(f"{name}_rail", _visual(_origin(_s(0, 0, 0.5 * stroke)), rail, _material(*rail_colour)),
                  _collision(_origin(_s(0, 0, 0.5 * stroke)), rail),
                  _box_inertial(c["mass_per_metre"] * rail_length, c["width"], c["width"], rail_length,
                                cz=0.5 * stroke)),
            _moving(name, kind, f"{name}_rail", limit,
                    E("dynamics", {"damping": c["damping"], "friction": c["friction"]})),
            _link(f"{name}_link", _visual(_origin(_s(cx, 0, 0)), carriage, _material(*carriage_colour)),
                  _collision(_origin(_s(cx, 0, 0)), carriage),
                  _box_inertial(c["carriage_mass"], c["carriage_height"], c["width"], c["carriage_length"], cx=cx))]


_PASSIVE = ("pkm_passive", "0.85 0.55 0.15 1")


def _m_linear_actuator(cat: dict, name: str, parent: str, origin: Element, model: str, p: dict) -> list[Element]:
    c = cat["linear_actuators"][model]
    stroke = p.get("stroke", 0.3)
    return _rail(c, name, parent, origin, stroke, "prismatic",
                 E("limit", {"lower": "0", "upper": stroke, "effort": c["effort"], "velocity": c["velocity"]}),
                 ("pkm_rail", "0.55 0.58 0.62 1"), ("pkm_actuator", "0.15 0.35 0.75 1"))


def _m_linear_guide(cat: dict, name: str, parent: str, origin: Element, model: Any, p: dict) -> list[Element]:
    c = cat["passive_joints"]["linear_guide"]
    stroke = p["stroke"]
    return _rail(c, name, parent, origin, stroke, "prismatic",
                 E("limit", {"lower": "0", "upper": stroke, "effort": "0", "velocity": "10"}), _PASSIVE, _PASSIVE)


def _m_rotary_joint(cat: dict, name: str, parent: str, origin: Element, model: Any, p: dict) -> list[Element]:
    c = cat["passive_joints"]["rotary"]
    half = _cyl(0.5 * c["diameter"], 0.5 * c["length"])

    def side(link: str, z: Num) -> Element:
        return _link(link, _visual(_origin(_s(0, 0, z)), half, _material(*_PASSIVE)), _collision(_origin(_s(0, 0, z)), half),
                     _tube_inertial(0.5 * c["mass"], 0.5 * c["diameter"], 0, 0.5 * c["length"], cz=z))
    return [_fixed(f"{name}_mount", parent, f"{name}_housing", origin), side(f"{name}_housing", -0.25 * c["length"]),
            _moving(name, "revolute", f"{name}_housing", _limit(c, p, "0", "10"), None),
            side(f"{name}_link", 0.25 * c["length"])]


def _m_pivot_joint(cat: dict, name: str, parent: str, origin: Element, model: Any, p: dict) -> list[Element]:
    c = cat["passive_joints"]["pivot"]
    offset = p.get("offset", 0)
    cheek = 0.15 * c["fork_width"]
    cheek_box = _box(c["fork_depth"], c["fork_depth"], cheek)
    tongue = _box(0.8 * c["fork_depth"], 0.8 * c["fork_depth"], c["fork_width"] - 2.2 * cheek)
    at = _origin(_s(0, 0, offset))
    return [_fixed(f"{name}_mount", parent, f"{name}_fork", origin),
            _link(f"{name}_fork",
                  _visual(_origin(_s(0, 0, offset + 0.5 * (c["fork_width"] - cheek))), cheek_box, _material(*_PASSIVE)),
                  _visual(_origin(_s(0, 0, offset - 0.5 * (c["fork_width"] - cheek))), cheek_box, _material(*_PASSIVE)),
                  _collision(at, _box(c["fork_depth"], c["fork_depth"], c["fork_width"])),
                  _box_inertial(0.6 * c["mass"], c["fork_depth"], c["fork_depth"], c["fork_width"], cz=offset)),
            _moving(name, "revolute", f"{name}_fork", _limit(c, p, "0", "10"), None),
            _link(f"{name}_link",
                  _visual(at, _cyl(0.5 * c["pin_diameter"], c["fork_width"]), _material("pkm_pin", "0.3 0.3 0.3 1")),
                  _visual(at, tongue, _material(*_PASSIVE)), _collision(at, tongue),
                  _box_inertial(0.4 * c["mass"], 0.8 * c["fork_depth"], 0.8 * c["fork_depth"],
                                c["fork_width"] - 2.2 * cheek, cz=offset))]


def _m_spherical_joint(cat: dict, name: str, parent: str, origin: Element, model: Any, p: dict) -> list[Element]:
    c = cat["passive_joints"]["spherical"]
    ball = E("sphere", {"radius": 0.5 * c["ball_diameter"]})
    return [_fixed(f"{name}_mount", parent, name, origin),
            _link(name, _visual(None, ball, _material("pkm_ball", "0.8 0.1 0.1 1")), _collision(None, ball),
                  _sphere_inertial(c["mass"], 0.5 * c["ball_diameter"]))]


def _tube_link(name: str, length: Num, c: dict) -> Element:
    ro = 0.5 * c["outer_diameter"]
    ri = 0.5 * c["outer_diameter"] - c["wall"]
    tube = _cyl(0.5 * c["outer_diameter"], length)
    at = _origin(_s(0, 0, 0.5 * length))
    return _link(name, _visual(at, tube, _material("pkm_connector", "0.7 0.72 0.75 1")), _collision(at, tube),
                 _tube_inertial(c["density"] * pi * (ro * ro - ri * ri) * length, ro, ri, length, cz=0.5 * length))


def _port(name: str, parent: str, xyz: str = "0 0 0", rpy: str = "0 0 0") -> list[Element]:
    return [_fixed(f"{name}_joint", parent, name, _origin(xyz, rpy)), _link(name)]


def _m_tube(cat: dict, name: str, parent: str, origin: Element, model: Any, p: dict) -> list[Element]:
    length = p["length"]
    return [_fixed(f"{name}_mount", parent, name, origin), _tube_link(name, length, cat["connectors"]["tube"]),
            *_port(f"{name}_end", name, _s(0, 0, length))]


def _m_elbow(cat: dict, name: str, parent: str, origin: Element, model: Any, p: dict) -> list[Element]:
    c = cat["connectors"]["elbow"]
    l1, l2, angle = p["length1"], p["length2"], p["angle"]
    return [_fixed(f"{name}_mount", parent, name, origin), _tube_link(name, l1, c),
            _fixed(f"{name}_bend_joint", name, f"{name}_bend", _origin(_s(0, 0, l1), _s(angle, 0, 0))),
            _tube_link(f"{name}_bend", l2, c), *_port(f"{name}_end", f"{name}_bend", _s(0, 0, l2))]


def _m_flange(cat: dict, name: str, parent: str, origin: Element, model: Any, p: dict) -> list[Element]:
    c = cat["connectors"]["flange"]
    thickness, clock = p.get("thickness", 0.012), p.get("clock", 0)
    r = 0.5 * c["diameter"]
    plate = _cyl(r, thickness)
    at = _origin(_s(0, 0, 0.5 * thickness))
    return [_fixed(f"{name}_mount", parent, name, origin),
            _link(name, _visual(at, plate, _material("pkm_connector", "0.7 0.72 0.75 1")), _collision(at, plate),
                  _tube_inertial(c["density"] * pi * r * r * thickness, r, 0, thickness, cz=0.5 * thickness)),
            *_port(f"{name}_end", name, _s(0, 0, thickness), _s(0, 0, clock))]


_MACROS = {"rotary_actuator": _m_rotary_actuator, "linear_actuator": _m_linear_actuator,
           "linear_guide": _m_linear_guide, "rotary_joint": _m_rotary_joint, "pivot_joint": _m_pivot_joint,
           "spherical_joint": _m_spherical_joint, "tube": _m_tube, "elbow": _m_elbow, "flange": _m_flange}


def _base_plate(cat: dict, name: str, radius: Num) -> Element:
    c = cat["base"]
    m = c["density"] * pi * radius * radius * c["thickness"]
    disc = _cyl(radius, c["thickness"])
    at = _origin(_s(0, 0, -0.5 * c["thickness"]))
    return _link(name, _visual(at, disc, _material("pkm_base", "0.25 0.25 0.28 1")), _collision(at, disc),
                 _tube_inertial(m, radius, 0, c["thickness"], cz=-0.5 * c["thickness"]))


def _leg_mount(cat: dict, name: str, parent: str, xyz: str, rpy: str, height: Num) -> list[Element]:
    c = cat["base"]
    s = c["mount_size"]
    block = _box(s, s, height)
    at = _origin(_s(0, 0, -0.5 * height))
    return [_fixed(f"{name}_joint", parent, name, _origin(xyz, rpy)),
            _link(name, _visual(at, block, _material("pkm_mount", "0.35 0.35 0.4 1")), _collision(at, block),
                  _box_inertial(c["mount_mass"], s, s, height, cz=-0.5 * height))]


def _platform(cat: dict, name: str, parent: str, radius: Num) -> list[Element]:
    c = cat["platform"]
    m = c["density"] * pi * radius * radius * c["thickness"]
    z = 0.5 * c["thickness"] + 0.5 * c["socket_diameter"]
    disc = _cyl(radius, c["thickness"])
    return [_fixed(f"{name}_float", parent, name, _origin(), kind="floating"),
            _link(name, _visual(_origin(_s(0, 0, z)), disc, _material("pkm_platform", "0.2 0.6 0.3 0.9")),
                  _collision(_origin(_s(0, 0, z)), disc), _tube_inertial(m, radius, 0, c["thickness"], cz=z))]


def _platform_anchor(cat: dict, name: str, parent: str, xyz: str) -> list[Element]:
    c = cat["platform"]
    socket = _cyl(0.5 * c["socket_diameter"], 0.5 * c["socket_diameter"])
    at = _origin(_s(0, 0, 0.25 * c["socket_diameter"]))
    return [_fixed(f"{name}_joint", parent, name, _origin(xyz)),
            _link(name, _visual(at, socket, _material("pkm_socket", "0.2 0.5 0.25 1")), _collision(at, socket),
                  _tube_inertial(c["socket_mass"], 0.5 * c["socket_diameter"], 0, 0.5 * c["socket_diameter"],
                                 cz=0.25 * c["socket_diameter"]))]


# ---------------------------------------------------------------- the document

def robot_elements(assembly: Assembly, catalogue: dict) -> Element:
    """The ``<robot>`` element xacro makes of the assembly's document (no calibration)."""
    n = _num
    out = [_base_plate(catalogue, assembly.base_link, n(_f(assembly.base_radius)))]
    for leg in assembly.legs:
        out += _leg_mount(catalogue, leg.mount_link, assembly.base_link, _vec(leg.mount.xyz), _vec(leg.mount.rpy),
                          n(_f(max(leg.mount.xyz[2], 0.01))))
        for m in leg.modules:
            origin = _origin(_vec(m.placement.xyz), _vec(m.placement.rpy))
            params = {k: n(_f(v)) for k, v in m.params.items()}
            out += _MACROS[m.mtype.name](catalogue, m.name, m.parent, origin, m.model, params)
    out += _platform(catalogue, assembly.platform_link, assembly.base_link, n(_f(assembly.platform_radius)))
    for name, p in assembly.anchors:
        out += _platform_anchor(catalogue, name, assembly.platform_link, _vec(p))
    return E("robot", {"name": assembly.name}, *out)


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace('"', "&quot;").replace(">", "&gt;")


def _write(el: Element, indent: str, out: list[str]) -> None:
    tag, attrs, children = el
    head = indent + "<" + tag + "".join(f' {k}="{_escape(attrs[k])}"' for k in sorted(attrs))
    if not children:
        out.append(head + "/>\n")
        return
    out.append(head + ">\n")
    for child in children:
        _write(child, indent + "  ", out)
    out.append(f"{indent}</{tag}>\n")


def xacro_banner(name: str) -> list[str]:
    """The banner ``xacro.process_file`` puts above the URDF it expands from file ``name``
    (``process_doc``, which expands a document, adds none); runs of '-' are one, as in a comment."""
    return [" " + "=" * 83 + " ",
            " |    This document was autogenerated by xacro from %-30s | " % re.sub(r"-+", "-", name),
            " |    EDITING THIS FILE BY HAND IS NOT RECOMMENDED  %-30s | " % "",
            " " + "=" * 83 + " "]


def urdf_text(assembly: Assembly, catalogue: dict, stem: str = "robot") -> str:
    """The URDF text xacro gives for ``assembly`` expanded from ``STEM.urdf.xacro`` with the
    macros of ``catalogue``'s library and no calibration: the XML declaration, xacro's banner,
    our header comment and the robot, as minidom's ``toprettyxml(indent="  ")`` writes them."""
    out = ['<?xml version="1.0" ?>\n']
    out += [f"<!--{line}-->\n" for line in [*xacro_banner(f"{stem}.urdf.xacro"), header_comment(assembly)]]
    _write(robot_elements(assembly, catalogue), "", out)
    return "".join(out)
