"""URDF + sidecar -> MuJoCo MJCF with the loop closures kept.

MuJoCo reads a URDF tree but not our sidecar, so a plain import loses every
loop closure (``neq = 0``) and leaves the platform a free body that falls.
:func:`robot_to_mjcf` writes the closed-loop robot as MJCF instead:

* the URDF tree as nested ``<body>`` elements, one per link, placed by its
  joint's ``<origin>``; revolute/continuous -> ``hinge``, prismatic ->
  ``slide`` (axis in the child frame, at its origin, as in URDF; URDF
  ``<dynamics damping friction>`` -> ``damping``/``frictionloss``), fixed -> a
  body without a joint (welded to its parent);
* the platform (the link on a URDF ``floating`` joint) as a top-level body
  with a ``<freejoint/>``: it is held up *only* by the closures below;
* one ``<connect site1=leg_end site2=anchor/>`` equality per loop, i.e. a
  ball joint: the centre of the leg's spherical joint and the platform anchor
  coincide. Sites make the constraint independent of ``qpos0`` (a
  body-anchored ``connect`` would be "satisfied at the model's reference
  configuration", where our loops are open);
* a ``<position>`` actuator on every active joint (``name_mot``), its force
  limited to the URDF ``effort``;
* a keyframe ``home``: the home of the robot's working mode (:func:`kinematics.home_pose`),
  passive joints and platform included, actuator targets at the home values;
* URDF box/cylinder/sphere visuals and collisions as geoms (visuals in group 1
  without contacts; collisions in group 3, ``contype=1 conaffinity=0`` so they
  touch a user's scene but not each other: the ball sits inside its socket by
  design), and each link's ``<inertial>`` as ``<inertial fullinertia>``.
  Mesh geometry is left out (reported in the returned notes).

The document is built with lxml, so every name from the URDF is escaped.
Angles are radians (``<compiler angle="radian">``), lengths metres.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from modular_pkm.support.errors import UserError

#: Position-actuator gains (SI: N m/rad or N/m, and damping ratio) used unless given.
DEFAULT_KP = 20000.0
DEFAULT_DAMPRATIO = 1.0
#: Closure softness. MuJoCo's default (timeconst 0.02 s, impedance 0.9-0.95) lets the
#: paper robot's loops open by 3 mm under its own weight; a 5 ms time constant (>= 2
#: timesteps, so stable) and impedance 0.99-0.999 keep them within 4e-5 m.
CLOSURE_SOLREF = "0.005 1"
CLOSURE_SOLIMP = "0.99 0.999 0.001"

_HINGE = {"revolute": "hinge", "continuous": "hinge", "prismatic": "slide"}


# ---------------------------------------------------------------- small conversions

def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    """A whitespace-separated URDF vector (``"0 0 1"``) as n floats."""
    if text is None:
        return np.full(n, default)
    v = np.array([float(x) for x in text.split()])
    if v.shape != (n,):
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return v


def _fmt(v) -> str:
    """Numbers as MJCF text: shortest repr that round-trips, one space apart."""
    return " ".join(repr(float(x)) for x in np.atleast_1d(v))


def origin_pos_quat(origin) -> tuple[np.ndarray, np.ndarray]:
    """URDF ``<origin xyz rpy>`` -> (position (3,), MuJoCo quaternion (w, x, y, z)).

    URDF rpy is fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
    """
    xyz = _floats(None if origin is None else origin.get("xyz"), 3)
    rpy = _floats(None if origin is None else origin.get("rpy"), 3)
    q = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy))
    return xyz, np.array([q.w, q.x, q.y, q.z])


def se3_pos_quat(M: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    """A ``pin.SE3`` as (position, quaternion (w, x, y, z))."""
    q = pin.Quaternion(M.rotation)
    return M.translation.copy(), np.array([q.w, q.x, q.y, q.z])


def _place(el, pos, quat) -> None:
    """Set ``pos``/``quat`` on an MJCF element, leaving out the identity parts."""
    if np.any(pos != 0):
        el.set("pos", _fmt(pos))
    if not np.allclose(quat, [1, 0, 0, 0], rtol=0, atol=1e-15):
        el.set("quat", _fmt(quat))


# ---------------------------------------------------------------- URDF elements -> MJCF

def geom_element(urdf_el, kind: str, name: str):
    """A URDF ``<visual>``/``<collision>`` -> an MJCF ``<geom>`` (or None for a mesh).

    box size = full edges (MJCF: half sizes); cylinder along z (MJCF: radius,
    half length); sphere radius.
    """
    geo = urdf_el.find("geometry")
    shape = None if geo is None else next((c for c in geo if isinstance(c.tag, str)), None)
    if shape is None or shape.tag not in ("box", "cylinder", "sphere"):
        return None
    g = etree.Element("geom", name=name)
    if shape.tag == "box":
        g.set("type", "box")
        g.set("size", _fmt(0.5 * _floats(shape.get("size"), 3)))
    elif shape.tag == "cylinder":
        g.set("type", "cylinder")
        g.set("size", _fmt([float(shape.get("radius")), 0.5 * float(shape.get("length"))]))
    else:
        g.set("type", "sphere")
        g.set("size", _fmt(float(shape.get("radius"))))
    _place(g, *origin_pos_quat(urdf_el.find("origin")))
    if kind == "visual":
        g.set("group", "1")
        g.set("contype", "0")
        g.set("conaffinity", "0")
        rgba = urdf_el.find("material/color")
        if rgba is not None and rgba.get("rgba"):
            g.set("rgba", _fmt(_floats(rgba.get("rgba"), 4)))
    else:
        g.set("group", "3")
        g.set("contype", "1")
        g.set("conaffinity", "0")
    return g


def inertial_element(urdf_inertial):
    """URDF ``<inertial>`` -> MJCF ``<inertial pos quat mass fullinertia>`` (None if massless).

    MJCF's fullinertia order is ixx iyy izz ixy ixz iyz, in the frame given by quat.
    """
    if urdf_inertial is None:
        return None
    mass = float(urdf_inertial.find("mass").get("value"))
    if mass <= 0:
        return None
    inertia = urdf_inertial.find("inertia")
    full = [float(inertia.get(k, 0.0)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")]
    el = etree.Element("inertial", mass=repr(mass), fullinertia=_fmt(full))
    pos, quat = origin_pos_quat(urdf_inertial.find("origin"))
    el.set("pos", _fmt(pos))
    _place(el, np.zeros(3), quat)
    return el


def _link_contents(body, link, notes: list) -> None:
    """Inertial and geoms of URDF ``link`` into MJCF ``body``."""
    inertial = inertial_element(link.find("inertial"))
    if inertial is not None:
        body.append(inertial)
    name = link.get("name")
    for kind in ("visual", "collision"):
        for k, el in enumerate(link.findall(kind)):
            g = geom_element(el, kind, f"{name}_{kind}{k}")
            if g is None:
                notes.append(f"link '{name}': {kind} {k} is not a box/cylinder/sphere; left out")
            else:
                body.append(g)


def joint_element(urdf_joint):
    """A moving URDF joint -> MJCF ``<joint>`` (hinge/slide at the body origin, URDF axis, limits)."""
    jtype = urdf_joint.get("type")
    el = etree.Element("joint", name=urdf_joint.get("name"), type=_HINGE[jtype])
    axis = urdf_joint.find("axis")
    el.set("axis", _fmt([1.0, 0.0, 0.0] if axis is None else _floats(axis.get("xyz"), 3)))  # URDF default x
    limit = urdf_joint.find("limit")
    if jtype != "continuous" and limit is not None and limit.get("lower") is not None:
        el.set("range", _fmt([float(limit.get("lower")), float(limit.get("upper", 0.0))]))
    dyn = urdf_joint.find("dynamics")
    for urdf_key, mj_key in (("damping", "damping"), ("friction", "frictionloss")):   # N m s/rad, N m
        if dyn is not None and dyn.get(urdf_key):
            el.set(mj_key, repr(float(dyn.get(urdf_key))))
    return el


# ---------------------------------------------------------------- the document

def robot_to_mjcf(robot, home=None, kp: float = DEFAULT_KP,
                  dampratio: float = DEFAULT_DAMPRATIO) -> tuple[str, list[str]]:
    """The closed-loop MJCF document of ``robot`` and notes on what was left out.

    ``home`` = (T_B,A (4,4), joints (N,) in ``robot.joint_names`` order); by
    default :func:`kinematics.home_pose`. Returns (XML text, notes).
    """
    from modular_pkm.io.urdf import parse_urdf

    if not (kp > 0 and np.isfinite(kp)):
        raise UserError(f"--kp {kp!r}: the actuators' stiffness kp must be a positive number (N m/rad or N/m)")
    if home is None:
        from modular_pkm.kinematics import home_pose
        home = home_pose(robot)
    _, root = parse_urdf(robot.urdf_path)
    links = {lk.get("name"): lk for lk in root.findall("link")}
    children: dict[str, list] = {}
    for j in root.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)
    notes: list[str] = []

    mj = etree.Element("mujoco", model=robot.name)
    etree.SubElement(mj, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    etree.SubElement(mj, "option", timestep="0.001", integrator="implicitfast")
    world = etree.SubElement(mj, "worldbody")
    ends = {leg.end_link for leg in robot.legs}
    anchors = {leg.anchor_link for leg in robot.legs}
    free_bodies = []                       # bodies on URDF floating joints, moved to the world below

    def build(parent_body, link_name):
        _link_contents(parent_body, links[link_name], notes)
        if link_name in ends or link_name in anchors:
            etree.SubElement(parent_body, "site", name=link_name, size="0.005")
        for j in children.get(link_name, []):
            child = j.find("child").get("link")
            jtype = j.get("type")
            body = etree.Element("body", name=child)
            _place(body, *origin_pos_quat(j.find("origin")))
            if jtype == "floating":
                body.append(etree.Element("freejoint", name=j.get("name")))
                free_bodies.append(body)
            else:
                if jtype in _HINGE:
                    body.append(joint_element(j))
                elif jtype != "fixed":
                    raise UserError.at(robot.urdf_path, f"joint '{j.get('name')}' of type '{jtype}' "
                                     "has no MJCF equivalent here")
                parent_body.append(body)
            build(body, child)

    base = etree.SubElement(world, "body", name=robot.base_link)
    build(base, robot.base_link)
    # MuJoCo allows a free joint only on a child of the world; the base is welded to the
    # world at the identity (the URDF root is the base frame B), so the pose is unchanged.
    for body in free_bodies:
        world.append(body)

    eq = etree.SubElement(mj, "equality")
    for leg in robot.legs:
        etree.SubElement(eq, "connect", name=f"{leg.name}_closure", site1=leg.end_link, site2=leg.anchor_link,
                         solref=CLOSURE_SOLREF, solimp=CLOSURE_SOLIMP)

    act = etree.SubElement(mj, "actuator")
    for j in root.findall("joint"):
        if j.get("name") in robot.active_names:
            a = etree.SubElement(act, "position", name=j.get("name"), joint=j.get("name"),
                                 kp=repr(float(kp)), dampratio=repr(float(dampratio)))
            limit = j.find("limit")
            if limit is not None and limit.get("lower") is not None and j.get("type") != "continuous":
                a.set("ctrlrange", _fmt([float(limit.get("lower")), float(limit.get("upper"))]))
            if limit is not None and float(limit.get("effort", 0) or 0) > 0:
                e = float(limit.get("effort"))
                a.set("forcerange", _fmt([-e, e]))

    qpos, ctrl = home_qpos(robot, home, world), home_ctrl(robot, home, act)
    key = etree.SubElement(mj, "keyframe")
    etree.SubElement(key, "key", name="home", qpos=_fmt(qpos), ctrl=_fmt(ctrl))
    # where it came from, as data (an attribute is escaped; a file name in a comment could end it)
    custom = etree.SubElement(mj, "custom")
    etree.SubElement(custom, "text", name="modular_pkm_source", data=Path(robot.urdf_path).name)
    etree.indent(mj, space="  ")
    head = "<!-- MJCF written by modular-pkm: loop closures as connect equalities, keyframe 'home' -->\n"
    return head + etree.tostring(mj, encoding="unicode") + "\n", notes


def home_qpos(robot, home, world) -> np.ndarray:
    """MuJoCo's qpos for ``home``, in the MJCF's joint order (document order of the tree).

    Hinge/slide: the joint value (0 for joints in no leg); free joint: the
    body's world position and quaternion (w, x, y, z) from Pinocchio's
    forward kinematics of the same configuration.
    """
    from modular_pkm.model.robot import configuration

    T, joints = home
    values = dict(zip(robot.joint_names, np.asarray(joints, dtype=float)))
    q = configuration(robot, joints, T)
    pin.forwardKinematics(robot.model, robot.data, q)
    out: list[float] = []
    for el in world.iter("joint", "freejoint"):
        if el.tag == "freejoint":
            jid = robot.model.getJointId(el.get("name"))
            out.extend(np.concatenate(se3_pos_quat(robot.data.oMi[jid])))
        else:
            out.append(values.get(el.get("name"), 0.0))
    return np.array(out)


def home_ctrl(robot, home, actuators) -> np.ndarray:
    """Position-actuator targets at ``home`` in the MJCF's actuator order."""
    values = dict(zip(robot.joint_names, np.asarray(home[1], dtype=float)))
    return np.array([values[a.get("joint")] for a in actuators])


def export_mjcf(urdf_path, out_path, out=None, **options) -> tuple[Path, list[str]]:
    """Load ``urdf_path`` (+ sidecar) and write its MJCF to ``out_path`` atomically
    (or into the :class:`~modular_pkm.io.outputs.OutputSet` ``out``).

    Returns (out_path, notes). The input is never overwritten.
    """
    from modular_pkm.io.outputs import joined
    from modular_pkm.io.sidecar import sidecar_path
    from modular_pkm.kinematics import load_robot

    urdf_path, out_path = Path(urdf_path), Path(out_path)
    with joined(out, inputs=[urdf_path, sidecar_path(urdf_path)]) as o:
        o.declare(out_path)
        robot = load_robot(urdf_path)
        text, notes = robot_to_mjcf(robot, **options)
        o.write_text(out_path, text)
    return out_path, notes
