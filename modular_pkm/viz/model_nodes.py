"""How one model is drawn in meshcat: its links' geometry, the loop markers, the joint frames, the camera.

The geometry comes from Pinocchio (``pinocchio.buildGeomFromUrdf``, which keeps the
URDF ``<material>`` colours) and every placement from Pinocchio's forward kinematics
of a configuration; nothing here does kinematics of its own. :class:`ModelNodes`
sends a model's objects once (:meth:`ModelNodes.load`) and then gives the transform
of every moving node at a configuration (:meth:`ModelNodes.transforms`), which a
viewer sends as a still picture or records as one frame of an animation.

Leg-end and anchor markers and the segments are drawn on top of the parts (no depth
test), so the translucent platform and the legs never hide them.
"""
from __future__ import annotations

from dataclasses import dataclass

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from modular_pkm.model.poe import chain_frames
from modular_pkm.viz.labels import load_label
from modular_pkm.support.errors import URDFError, one_line

__all__ = ["ModelNodes", "Visual", "visual_links", "link_placements", "joint_frames", "frame_camera",
           "frame_label_groups",
           "GHOST_RGBA", "ACTUAL_RGBA", "LEG_RGB", "PLATFORM_OPACITY", "MODEL_RGB", "camera_distance", "outline_points"]

#: meshcat paths of the joint frames
FRAMES = "frames"
#: colour of the compare model (the "ghost"): cyan, far from every module colour (blues, greys,
#: greens, the passive joints' orange, the balls' red) and from the leg colours
GHOST_RGBA = (0.05, 0.85, 0.95, 0.3)
#: colour of a second compared model (e.g. the actual robot beside nominal and calibrated): violet, a
#: wireframe like the cyan ghost (so neither passes for the solid model), far from cyan, the leg colours and
#: every module colour (orange would pass for the passive joints' orange)
ACTUAL_RGBA = (0.5, 0.0, 1.0, 0.3)
#: the legend swatch of the model itself (solid, in its URDF colours: the actuator cubes' blue)
MODEL_RGB = (0.2, 0.4, 0.8)
#: the ghost's platform, fainter: it would otherwise veil the whole robot
GHOST_PLATFORM_OPACITY = 0.12
#: one colour per leg for its leg-end marker, anchor, closure and discrepancy segments
LEG_RGB = ((1.0, 0.82, 0.0), (0.92, 0.18, 0.92), (0.55, 1.0, 0.25))
#: the platform is drawn translucent so the legs, joints and markers behind it stay visible
PLATFORM_OPACITY = 0.3
#: the anchor marker's radius, in leg-end marker radii
ANCHOR_MARKER = 1.5
_VERTICAL_FOV_DEG = 75.0        # meshcat's default camera
_VIEW_DIRECTION = np.array([1.0, -0.8, 0.7])
#: the narrowest view (width / height) the camera is framed for: pages and notebook cells are landscape
CAMERA_ASPECT = 1.3


@dataclass(frozen=True)
class Visual:
    """One ``<visual>`` of a link: its name, meshcat geometry, rgba and placement in the link frame."""

    name: str
    geometry: object
    rgba: tuple
    offset: np.ndarray


def visual_links(robot) -> dict[str, list[Visual]]:
    """Link name -> its visuals, from Pinocchio's visual GeometryModel of the URDF.

    Boxes, cylinders and spheres (the module library's primitives) map to meshcat's;
    a meshcat cylinder runs along its y axis, a URDF one along z, so a cylinder's
    offset carries the quarter turn about x. Links without a visual are left out.
    """
    text = getattr(robot, "urdf_text", None)           # a robot derived in memory has no file of its own
    try:
        gm = (pin.buildGeomFromUrdfString(robot.model, text, pin.GeometryType.VISUAL) if text is not None
              else pin.buildGeomFromUrdf(robot.model, str(robot.urdf_path), pin.GeometryType.VISUAL))
    except (RuntimeError, ValueError) as exc:      # e.g. a <mesh> file that cannot be found
        raise URDFError.at(robot.urdf_path, f"cannot load its visuals ({one_line(exc)}); "
                                            "the viewer draws boxes, cylinders and spheres") from None
    quarter = np.eye(4)
    quarter[:3, :3] = pin.utils.rotate("x", np.pi / 2)
    out: dict[str, list[Visual]] = {}
    for go in gm.geometryObjects:
        frame = robot.model.frames[go.parentFrame]
        offset = (frame.placement.inverse() * go.placement).homogeneous
        g = go.geometry
        kind = type(g).__name__
        if kind == "Box":
            geom = mg.Box([float(x) for x in 2.0 * np.asarray(g.halfSide)])
        elif kind == "Cylinder":
            geom = mg.Cylinder(float(2.0 * g.halfLength), float(g.radius))
            offset = offset @ quarter
        elif kind == "Sphere":
            geom = mg.Sphere(float(g.radius))
        else:
            raise URDFError.at(robot.urdf_path, f"link '{frame.name}' has a {kind} visual; "
                                                "the viewer draws boxes, cylinders and spheres")
        out.setdefault(frame.name, []).append(
            Visual(go.name, geom, tuple(float(c) for c in go.meshColor), offset))
    return out


def half_extents(geometry, T) -> np.ndarray:
    """Half sizes (3,) of the base-frame axis-aligned box around meshcat ``geometry`` placed at ``T``.

    A box's is ``|R| h`` (h its half sizes); a cylinder of half length l and radius r
    along the unit axis a has ``l |a| + r sqrt(1 - a^2)`` per coordinate; a sphere's is r.
    """
    lowered = geometry.lower(None)
    R = np.abs(np.asarray(T)[:3, :3])
    if lowered["type"] == "BoxGeometry":
        return R @ (0.5 * np.array([lowered["width"], lowered["height"], lowered["depth"]], dtype=float))
    if lowered["type"] == "CylinderGeometry":            # axis: the node's y
        a = R[:, 1]
        r = max(lowered["radiusTop"], lowered["radiusBottom"])
        return 0.5 * lowered["height"] * a + r * np.sqrt(np.clip(1.0 - a ** 2, 0.0, 1.0))
    return np.full(3, float(lowered.get("radius", 0.0)))


def outline_points(geometry, T) -> np.ndarray:
    """Points (n, 3) in the base frame that outline meshcat ``geometry`` placed at ``T`` (for the
    camera): a box's 8 corners, a cylinder's two rims (12 points each, axis the node's y), a
    sphere's 6 poles."""
    lowered = geometry.lower(None)
    if lowered["type"] == "BoxGeometry":
        h = 0.5 * np.array([lowered["width"], lowered["height"], lowered["depth"]], dtype=float)
        local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    elif lowered["type"] == "CylinderGeometry":
        r, half = max(lowered["radiusTop"], lowered["radiusBottom"]), 0.5 * lowered["height"]
        a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
        rim = np.c_[r * np.cos(a), np.zeros(12), r * np.sin(a)]
        local = np.vstack([rim + [0, -half, 0], rim + [0, half, 0]])
    else:
        local = float(lowered.get("radius", 0.0)) * np.vstack([np.eye(3), -np.eye(3)])
    T = np.asarray(T, dtype=float)
    return local @ T[:3, :3].T + T[:3, 3]


def link_placements(robot, q, links) -> dict[str, np.ndarray]:
    """World (base B) placement 4x4 of each link in ``links`` at Pinocchio configuration ``q``."""
    model, data = robot.model, robot.data
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return {name: data.oMf[model.getFrameId(name, pin.FrameType.BODY)].homogeneous.copy() for name in links}


def translation(p) -> np.ndarray:
    """The 4x4 translation by ``p``."""
    T = np.eye(4)
    T[:3, 3] = p
    return T


def segment(p0, p1) -> np.ndarray:
    """Transform taking the unit segment [0,1] on x onto p0 -> p1 (rotation, then x scaled by the length)."""
    d = np.asarray(p1, dtype=float) - np.asarray(p0, dtype=float)
    length = float(np.linalg.norm(d))
    x = d / length if length > 1e-12 else np.array([1.0, 0.0, 0.0])
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    R = np.column_stack([x, y, np.cross(x, y)])
    T = np.eye(4)
    T[:3, :3] = R @ np.diag([max(length, 1e-6), 1.0, 1.0])
    T[:3, 3] = p0
    return T


def rgb_int(rgb) -> int:
    """``(r, g, b)`` in 0..1 -> three.js' 0xRRGGBB."""
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def leg_rgb(i: int) -> tuple:
    """The colour of leg ``i`` (0-based)."""
    return LEG_RGB[i % len(LEG_RGB)]


class ModelNodes:
    """The nodes of one model (its links and markers) under ``root`` and their transforms per configuration.

    The main model keeps its URDF colours, with the platform made translucent; the
    ghost leaves out the base (it would tint the whole scene) and is drawn as a
    wireframe in one colour. Leg-end and anchor markers are drawn on top of everything
    (no depth test) in the leg's colour, so no part hides them.
    """

    def __init__(self, robot, root: str, ghost: bool, rgba: tuple = GHOST_RGBA):
        self.robot, self.root, self.ghost, self.rgba = robot, root, ghost, rgba
        self.visuals = visual_links(robot)
        if ghost:
            self.visuals.pop(robot.base_link, None)
        self.links = list(self.visuals)
        ball = [float(half_extents(v.geometry, np.eye(4)).max())
                for leg in robot.legs for v in self.visuals.get(leg.end_link, [])]
        self.marker_radius = 1.25 * min(ball) if ball else 0.02

    def material(self, link: str, rgba):
        if self.ghost:
            opacity = GHOST_PLATFORM_OPACITY if link == self.robot.platform_link else float(self.rgba[3])
            # a wireframe: the solid model and its ghost cannot be mistaken for each other
            return mg.MeshBasicMaterial(color=rgb_int(self.rgba), opacity=min(1.0, 1.5 * opacity), wireframe=True,
                                        depthWrite=False)
        if link == self.robot.platform_link:
            return mg.MeshPhongMaterial(color=rgb_int(rgba), opacity=PLATFORM_OPACITY, depthWrite=False)
        return mg.MeshPhongMaterial(color=rgb_int(rgba), opacity=float(rgba[3]))

    def load(self, vis):
        """Send every object of this model (its visuals and markers) to meshcat: done once per viewer."""
        for link, visuals in self.visuals.items():
            for v in visuals:
                node = vis[self.root]["links"][link][v.name]
                node.set_object(v.geometry, self.material(link, v.rgba))
                node.set_transform(v.offset)
        r = self.marker_radius
        m = vis[self.root]["markers"]
        for i, _ in enumerate(self.robot.legs, start=1):
            rgb = leg_rgb(i - 1)
            if self.ghost:
                m[f"end{i}"].set_object(mg.Sphere(0.5 * r), mg.MeshPhongMaterial(
                    color=rgb_int(self.rgba), opacity=0.9, depthTest=False))
                continue
            m[f"end{i}"].set_object(mg.Sphere(r), mg.MeshPhongMaterial(
                color=rgb_int(rgb), opacity=0.95, depthTest=False))
            m[f"anchor{i}"].set_object(mg.Sphere(ANCHOR_MARKER * r), mg.MeshBasicMaterial(
                color=rgb_int(rgb), opacity=0.9, wireframe=True, depthTest=False))
            load_segment(m[f"closure{i}"], 0.25 * r, rgb)

    def transforms(self, q) -> dict[tuple, np.ndarray]:
        """Path (tuple) -> 4x4 for every moving node at Pinocchio configuration ``q``."""
        robot = self.robot
        out = {(self.root, "links", link): T for link, T in link_placements(robot, q, self.links).items()}
        data = robot.data
        for i, leg in enumerate(robot.legs, start=1):
            end = data.oMf[leg.end_frame_id].translation
            out[(self.root, "markers", f"end{i}")] = translation(end)
            if not self.ghost:
                anchor = data.oMf[leg.anchor_frame_id].translation
                out[(self.root, "markers", f"anchor{i}")] = translation(anchor)
                out[(self.root, "markers", f"closure{i}")] = segment(end, anchor)
                for j, T in enumerate(joint_frames(leg, q), start=1):
                    out[(FRAMES, f"leg{i}", f"j{j}")] = T
        return out

    def leg_ends(self, q) -> np.ndarray:
        """The leg ends (k,3) in the base frame at Pinocchio configuration ``q``."""
        pin.framesForwardKinematics(self.robot.model, self.robot.data, np.asarray(q, dtype=float))
        return np.array([self.robot.data.oMf[leg.end_frame_id].translation for leg in self.robot.legs])

    def outline(self, q) -> np.ndarray:
        """Points (n, 3) in the base frame outlining every visual at ``q`` (:func:`outline_points`; the camera fits them)."""
        P = link_placements(self.robot, q, self.links)
        return np.vstack([outline_points(v.geometry, P[link] @ v.offset)
                          for link, visuals in self.visuals.items() for v in visuals])

    def extent(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners (3,) of the base-frame box around every visual at ``q`` (for the camera)."""
        P = link_placements(self.robot, q, self.links)
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for link, visuals in self.visuals.items():
            for v in visuals:
                T = P[link] @ v.offset
                h = half_extents(v.geometry, T)
                lo, hi = np.minimum(lo, T[:3, 3] - h), np.maximum(hi, T[:3, 3] + h)
        return lo, hi


def joint_frames(leg, q) -> np.ndarray:
    """The local POE joint frames ``T_{B,j}(q)`` (n,4,4) of ``leg`` at Pinocchio configuration ``q``.

    From :func:`modular_pkm.model.poe.chain_frames` of the leg's chain (frame j = the URDF
    joint frame, after the joint's motion), so the picture shows the frames the
    calibration corrects, computed by the POE route, not by Pinocchio.
    """
    return chain_frames(leg.chain, np.asarray(q, dtype=float)[leg.idx_q])[:-1]


#: the joint frames' axes: x red, y green, z blue
AXIS_RGB = ((0.9, 0.1, 0.1), (0.1, 0.75, 0.1), (0.15, 0.3, 1.0))


def load_frames(vis, robot, size: float):
    """One triad per leg joint, hidden until switched on: three bars of length ``size`` (x red,
    y green, z blue; a tenth as thick, drawn on top), which stay visible where 1-pixel lines
    would not, a small ball at the origin in the leg's colour (which leg the frame is on), the
    joint's URDF name beside the origin and the letters x, y, z at the bars' tips."""
    for i, leg in enumerate(robot.legs, start=1):
        for j in range(1, leg.chain.n + 1):
            node = vis[FRAMES][f"leg{i}"][f"j{j}"]
            for axis, rgb in zip("xyz", AXIS_RGB):
                bar = node[axis]
                load_segment(bar, 0.05 * size, rgb)
                tip = size * np.eye(3)["xyz".index(axis)]
                bar.set_transform(segment(np.zeros(3), tip))
                load_label(node["labels"][axis], axis, 0.22 * size, offset=1.15 * tip)
            node["origin"].set_object(mg.Sphere(0.09 * size), mg.MeshPhongMaterial(
                color=rgb_int(leg_rgb(i - 1)), opacity=0.95, depthTest=False))
        for j, names in frame_label_groups(leg.chain, 0.25 * size):
            # beside the origin, off the axes (between -x and -y), so the name does not hide a bar
            load_label(vis[FRAMES][f"leg{i}"][f"j{j}"]["labels"]["name"], ", ".join(names), 0.3 * size,
                       offset=size * np.array([-0.45, -0.45, 0.0]))
    vis[FRAMES].set_property("visible", False)


def frame_label_groups(chain, within: float) -> list[tuple[int, tuple[str, ...]]]:
    """The joint names to write beside the frames of ``chain``: ``(j, names)`` with ``j`` the
    1-based frame that carries them. A joint whose origin lies within ``within`` (m) of the
    previous revolute joint's (a pivot or a spherical joint built of revolutes: their frames
    share a point at every pose, since a turn about an axis through the origin does not move
    it) joins that joint's label, so the names of one point do not print over each other.

    >>> from modular_pkm.model.poe import Chain
    >>> Tz = np.eye(4); Tz[2, 3] = 0.5
    >>> leg = Chain("B", "t", ("q1", "q2", "q3"), ("revolute",) * 3, frames=[np.eye(4), Tz, np.eye(4)],
    ...             twists=[[0, 0, 0, 0, 0, 1]] * 3)
    >>> frame_label_groups(leg, 0.01)
    [(1, ('q1',)), (2, ('q2', 'q3'))]
    """
    groups: list[tuple[int, tuple[str, ...]]] = []
    for j, name in enumerate(chain.joint_names):
        shared = (j > 0 and bool(chain.revolute[j - 1])
                  and float(np.linalg.norm(chain.frames[j][:3, 3])) < within)
        if shared:
            first, names = groups[-1]
            groups[-1] = (first, names + (name,))
        else:
            groups.append((j + 1, (name,)))
    return groups


def load_segment(node, radius: float, rgb):
    """A thin cylinder from (0,0,0) to (1,0,0) in ``node``: scale ``node`` along x to stretch it.

    The cylinder is the child ``bar`` (meshcat cylinders run along y: turned onto x and
    shifted by half its length), so the node's own transform is free for :func:`segment`.
    Drawn on top (translucent, so after the opaque parts, and without depth test).
    """
    T = np.eye(4)
    T[:3, :3] = pin.utils.rotate("z", -np.pi / 2)
    T[0, 3] = 0.5
    node["bar"].set_object(mg.Cylinder(1.0, radius), mg.MeshPhongMaterial(color=rgb_int(rgb), opacity=0.95,
                                                                         depthTest=False))
    node["bar"].set_transform(T)


def camera_distance(points, direction=_VIEW_DIRECTION, fov_deg: float = _VERTICAL_FOV_DEG,
                    aspect: float = CAMERA_ASPECT, margin: float = 0.92) -> float:
    """The distance from the centre of the box around ``points`` (n, 3), along ``direction``, at
    which every point lies in the view: within ``margin`` of the half field of view ``fov_deg``
    vertically and of ``aspect`` (width / height of the view) times it horizontally.

    A point c (from the centre) at depth ``d - c.u`` (u the unit direction to the camera)
    is in view when ``|c.y_cam| <= t (d - c.u)`` with ``t = margin tan(fov / 2)`` (and the
    same with ``x_cam`` and ``aspect t``), so ``d = max_c (c.u + |c.y_cam| / t)``; z is up.

    >>> cube = [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    >>> round(camera_distance(cube, direction=[1, 0, 0], fov_deg=90, aspect=1, margin=1), 6)
    2.0
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    right = np.cross(-u, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -u)
    c = P - 0.5 * (P.min(axis=0) + P.max(axis=0))
    t = margin * np.tan(np.deg2rad(fov_deg) / 2)
    need = np.maximum(np.abs(c @ up) / t, np.abs(c @ right) / (aspect * t)) + c @ u
    return max(float(need.max()), 0.1)


def frame_camera(vis, points, direction=_VIEW_DIRECTION):
    """Aim meshcat's default camera at ``points`` (n, 3; base frame, e.g. :meth:`ModelNodes.outline`
    over every pose) so that every one of them is in view.

    The orbit target is the centre of their box, the origin of ``/Cameras/default``; the
    camera sits in ``/Cameras/default/rotated``, whose axes are three.js' (y up), so a
    base-frame offset (x, y, z) is (x, z, -y) there. The distance is :func:`camera_distance`.
    Returns (target, offset) in the base frame.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    target = 0.5 * (P.min(axis=0) + P.max(axis=0))
    d = np.asarray(direction, dtype=float)
    offset = camera_distance(P, d) * d / np.linalg.norm(d)
    vis["/Cameras/default"].set_transform(translation(target))
    # meshcat's 20 m grid sits far outside the framed view and only shows as a sliver on the
    # horizon; the base plate is the floor
    vis["/Grid"].set_property("visible", False)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])])
    return target, offset
