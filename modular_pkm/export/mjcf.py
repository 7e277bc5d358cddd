"""URDF + sidecar -> MuJoCo MJCF with the loop closures kept.

MuJoCo reads a URDF tree but not our sidecar, so a plain import loses every
loop closure (``neq = 0``) and leaves the platform a free body that falls.
:func:`robot_to_mjcf` writes the closed-loop robot as MJCF instead:

* the URDF tree as nested ``<body>`` elements, one per link, placed by its
  joint's ``<origin>``; revolute/continuous -> ``hinge``, prismatic ->
  ``slide`` (axis in the child frame, at its origin, as in URDF; URDF
  ``<dynamics damping friction>`` -> ``damping``/``frictionloss``), fixed -> a
  body without a joint (welded to its parent);
* the platform (the link on a URDF ``floating`` joint) as a body *inside the base
  body* with three slides along the base axes and a ball joint (MuJoCo allows a
  ``<freejoint/>`` only on a child of the world, and its qpos is in world
  coordinates): its 7 qpos entries are T_B,A in the base frame, so the keyframe stays
  valid wherever a user attaches the base. It is held up *only* by the closures below;
* one ``<connect site1=leg_end site2=anchor/>`` equality per loop, i.e. a
  ball joint: the centre of the leg's spherical joint and the platform anchor
  coincide. Sites make the constraint independent of ``qpos0`` (a
  body-anchored ``connect`` would be "satisfied at the model's reference
  configuration", where our loops are open);
* a ``<position>`` actuator on every active joint (``name_mot``), its force
  limited to the URDF ``effort`` and its stiffness from that effort: the full
  effort at :data:`REVOLUTE_DEFLECTION` rad (hinges, N m/rad) or
  :data:`PRISMATIC_DEFLECTION` m (slides, N/m), so a robot holding a fraction of its
  limits deflects a fraction of those (``kp`` overrides every gain);
* a keyframe ``home``: the home of the robot's working mode (:func:`kinematics.home_pose`),
  passive joints and platform included, actuator targets at the home values;
* URDF box/cylinder/sphere visuals and collisions as geoms (visuals in group 1
  without contacts; collisions in group 3, ``contype=1 conaffinity=0`` so they
  touch a user's scene but not each other: the ball sits inside its socket by
  design), and each link's ``<inertial>`` as ``<inertial fullinertia>``;
  ``inertiafromgeom="auto"``, so a body a user adds without an inertial gets one
  from its geoms while ours keep theirs. Mesh geometry is left out (reported in
  the returned notes).

The document is built with lxml, so every name from the URDF is escaped.
Angles are radians (``<compiler angle="radian">``), lengths metres.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from modular_pkm.support.errors import UserError

#: Position-actuator stiffness where a joint has no effort limit (SI: N m/rad or N/m).
DEFAULT_KP = 20000.0
DEFAULT_DAMPRATIO = 1.0
#: Deflection of a position actuator at its full effort: kp = effort / deflection
#: (1 mrad for a hinge, 0.1 mm for a slide).
REVOLUTE_DEFLECTION = 1e-3
PRISMATIC_DEFLECTION = 1e-4
#: Closure softness. MuJoCo's default (timeconst 0.02 s, impedance 0.9-0.95) lets the
#: paper robot's loops open by 3 mm under its own weight; a time constant of
#: CLOSURE_TIMESTEPS time steps (MuJoCo asks >= 2; at most 5 ms) and impedance
#: 0.99-0.999 keep them within 6e-6 m at the time step the actuators need.
CLOSURE_TIMESTEPS = 20
CLOSURE_SOLIMP = "0.99 0.999 0.001"
#: The time step is at most MAX_TIMESTEP and small enough that the stiffest actuator on
#: its joint's own inertia (omega = sqrt(kp / M_jj), M from Pinocchio's CRBA at home)
#: turns by at most STEP_PHASE rad per step: stiffer gains than that ring and grow at 1 ms.
MAX_TIMESTEP = 1e-3
STEP_PHASE = 0.2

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

def actuator_kp(joint_type: str, effort: float) -> float:
    """A position actuator's stiffness from its joint's effort limit: the full effort at
    :data:`REVOLUTE_DEFLECTION` (rad, N m/rad) or :data:`PRISMATIC_DEFLECTION` (m, N/m);
    :data:`DEFAULT_KP` for a joint without an effort limit.

    >>> actuator_kp("revolute", 370.0), actuator_kp("prismatic", 400.0), actuator_kp("revolute", 0.0)
    (370000.0, 4000000.0, 20000.0)
    """
    if not effort > 0:
        return DEFAULT_KP
    return float(effort) / (PRISMATIC_DEFLECTION if joint_type == "prismatic" else REVOLUTE_DEFLECTION)


def _effort(urdf_joint) -> float:
    """A URDF joint's ``<limit effort>`` (0 when it has none)."""
    limit = urdf_joint.find("limit")
    return float(limit.get("effort", 0) or 0) if limit is not None else 0.0


def stable_timestep(robot, home, gains: dict[str, float]) -> float:
    """The MJCF time step for actuator stiffnesses ``gains`` (joint name -> kp):
    min(:data:`MAX_TIMESTEP`, :data:`STEP_PHASE` / max_j sqrt(kp_j / M_jj)) with M the
    joint-space inertia of the tree at ``home`` (``pinocchio.crba``), rounded down to one
    significant digit (1.17e-4 s -> 1e-4 s)."""
    from modular_pkm.model.robot import configuration

    T, joints = home
    M = pin.crba(robot.model, robot.data, configuration(robot, joints, T))
    omega = max((np.sqrt(k / M[v, v]) for name, k in gains.items()
                 for v in [robot.model.joints[robot.model.getJointId(name)].idx_v] if M[v, v] > 0), default=0.0)
    dt = MAX_TIMESTEP if omega * MAX_TIMESTEP <= STEP_PHASE else STEP_PHASE / omega
    e = np.floor(np.log10(dt))
    return float(np.floor(dt / 10 ** e) * 10 ** e)


def platform_joint_names(name: str) -> tuple[str, str, str, str]:
    """The MJCF joints that stand for the URDF floating joint ``name``: slides along the
    base's x, y, z, then a ball (qpos: position, then quaternion w x y z; T_B,A)."""
    return f"{name}_x", f"{name}_y", f"{name}_z", f"{name}_ball"


def robot_to_mjcf(robot, home=None, kp: float | None = None,
                  dampratio: float = DEFAULT_DAMPRATIO) -> tuple[str, list[str]]:
    """The closed-loop MJCF document of ``robot`` and notes on what was left out.

    ``home`` = (T_B,A (4,4), joints (N,) in ``robot.joint_names`` order); by
    default :func:`kinematics.home_pose`. ``kp``: one stiffness for every actuator
    (N m/rad or N/m) instead of :func:`actuator_kp`'s. Returns (XML text, notes).
    """
    from modular_pkm.io.urdf import parse_urdf

    if kp is not None and not (kp > 0 and np.isfinite(kp)):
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

    gains = {j.get("name"): actuator_kp(j.get("type"), _effort(j)) if kp is None else float(kp)
             for j in root.findall("joint") if j.get("name") in robot.active_names}
    dt = stable_timestep(robot, home, gains)
    mj = etree.Element("mujoco", model=robot.name)
    etree.SubElement(mj, "compiler", angle="radian", autolimits="true", inertiafromgeom="auto")
    etree.SubElement(mj, "option", timestep=repr(dt), integrator="implicitfast")
    world = etree.SubElement(mj, "worldbody")
    ends = {leg.end_link for leg in robot.legs}
    anchors = {leg.anchor_link for leg in robot.legs}

    def build(parent_body, link_name):
        _link_contents(parent_body, links[link_name], notes)
        if link_name in ends or link_name in anchors:
            etree.SubElement(parent_body, "site", name=link_name, size="0.005")
        for j in children.get(link_name, []):
            child = j.find("child").get("link")
            jtype = j.get("type")
            body = etree.SubElement(parent_body, "body", name=child)
            if jtype == "floating":     # at the parent's frame: the joints' qpos is the pose there
                for axis, jname in zip(np.eye(3), platform_joint_names(j.get("name"))[:3]):
                    etree.SubElement(body, "joint", name=jname, type="slide", axis=_fmt(axis))
                etree.SubElement(body, "joint", name=platform_joint_names(j.get("name"))[3], type="ball")
            else:
                _place(body, *origin_pos_quat(j.find("origin")))
                if jtype in _HINGE:
                    body.append(joint_element(j))
                elif jtype != "fixed":
                    raise UserError.at(robot.urdf_path, f"joint '{j.get('name')}' of type '{jtype}' "
                                     "has no MJCF equivalent here")
            build(body, child)

    base = etree.SubElement(world, "body", name=robot.base_link)   # welded to the world at the identity
    build(base, robot.base_link)

    eq = etree.SubElement(mj, "equality")
    for leg in robot.legs:
        etree.SubElement(eq, "connect", name=f"{leg.name}_closure", site1=leg.end_link, site2=leg.anchor_link,
                         solref=_fmt([min(0.005, CLOSURE_TIMESTEPS * dt), 1.0]), solimp=CLOSURE_SOLIMP)

    act = etree.SubElement(mj, "actuator")
    for j in root.findall("joint"):
        if j.get("name") in robot.active_names:
            limit = j.find("limit")
            a = etree.SubElement(act, "position", name=j.get("name"), joint=j.get("name"),
                                 kp=repr(gains[j.get("name")]), dampratio=repr(float(dampratio)))
            if limit is not None and limit.get("lower") is not None and j.get("type") != "continuous":
                a.set("ctrlrange", _fmt([float(limit.get("lower")), float(limit.get("upper"))]))
            if _effort(j) > 0:
                a.set("forcerange", _fmt([-_effort(j), _effort(j)]))

    qpos, ctrl = home_qpos(robot, home, world), home_ctrl(robot, home, act)
    key = etree.SubElement(mj, "keyframe")
    etree.SubElement(key, "key", name="home", qpos=_fmt(qpos), ctrl=_fmt(ctrl))
    # where it came from, as data (an attribute is escaped; a file name in a comment could end it)
    custom = etree.SubElement(mj, "custom")
    etree.SubElement(custom, "text", name="modular_pkm_source", data=Path(robot.urdf_path).name)
    etree.indent(mj, space="  ")
    head = "<!-- MJCF written by modular-pkm: loop closures as connect equalities, keyframe 'home' -->\n"
    return head + etree.tostring(mj, encoding="unicode") + "\n", notes


def mjcf_with_payload(robot, mass: float, com, **options) -> str:
    """:func:`robot_to_mjcf`'s document (``options`` passed on) with a payload on the platform:
    a body ``payload`` at ``com`` (m, platform frame) holding a sphere geom of ``mass`` kg that
    collides with nothing, its inertia from the geom (the document's ``inertiafromgeom="auto"``)."""
    text, _ = robot_to_mjcf(robot, **options)
    doc = etree.fromstring(text.split("\n", 1)[1].encode())          # after the header comment
    platform = next(b for b in doc.iter("body") if b.get("name") == robot.platform_link)
    load = etree.SubElement(platform, "body", name="payload", pos=" ".join(map(repr, map(float, com))))
    etree.SubElement(load, "geom", type="sphere", size="0.02", contype="0", conaffinity="0", mass=repr(float(mass)))
    return etree.tostring(doc, encoding="unicode")


def home_qpos(robot, home, world) -> np.ndarray:
    """MuJoCo's qpos for ``home``, in the MJCF's joint order (document order of the tree).

    Hinge/slide: the joint value (0 for joints in no leg); the platform's slides and
    ball (:func:`platform_joint_names`): its position and quaternion (w, x, y, z)
    in its parent link's frame (the base's), from Pinocchio's forward kinematics of
    the same configuration. Any platform pose and joints (a closed configuration)
    give its qpos; nothing in it depends on where the base is in the world.
    """
    from modular_pkm.model.robot import configuration

    T, joints = home
    values = dict(zip(robot.joint_names, np.asarray(joints, dtype=float)))
    model, data = robot.model, robot.data
    q = configuration(robot, joints, T)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    jid = robot.platform_joint_id
    names = platform_joint_names(model.names[jid])
    body = next(b for b in world.iter("body") if b.get("name") == robot.platform_link)
    parent_link = body.getparent().get("name")           # a URDF link: a Pinocchio frame
    pos, quat = se3_pos_quat(data.oMf[model.getFrameId(parent_link)].actInv(data.oMi[jid]))
    platform: dict[str, np.ndarray] = dict(zip(names, [*(np.array([x]) for x in pos), quat]))
    out: list[float] = []
    for el in world.iter("joint"):
        name = el.get("name")
        out.extend(platform[name] if name in platform else [values.get(name, 0.0)])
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
