"""Pictures of a robot in meshcat: the assembled modules, the loops, poses and a ghost to compare.

A scene is built once, in memory, by :func:`build_scene`, and is then

* written as a self-contained static page (``vis.static_html()``: the viewer's
  JavaScript and every drawing command in one file that opens offline),
* shown inline in a notebook (a :class:`View` displays itself as that page), or
* served by meshcat's own server on localhost (``serve=True``) for a browser.

Scene layout (meshcat paths under ``/meshcat``)::

    robot/links/<link>            one node per URDF link with visual geometry; its
                                  transform is the link frame in the base frame B
    robot/links/<link>/<visual>   the link's visual (box, cylinder, sphere) with the
                                  URDF colour and its <visual><origin>; the platform translucent
    robot/markers/end<i>          the spherical joint centre of leg i (its leg end), leg colour
    robot/markers/anchor<i>       platform anchor i (the loop's other side), a wire sphere
    robot/markers/closure<i>      a segment leg end -> anchor (zero length when closed)
    frames/leg<i>/j<k>            the local POE joint frames (hidden unless ``frames=True``)
    compare/...                   a second model (``compare=``): a translucent cyan ghost without
                                  the base; the node ``compare`` carries the gauge similarity
    discrepancy/leg<i>            segment from leg end i towards the aligned ghost's, magnified
    discrepancy_raw/leg<i>        the same towards the ghost as placed (hidden; the panel switches)

Leg-end and anchor markers and the segments are drawn on top of the parts (no depth
test), so the translucent platform and the legs never hide them. The page carries a
heads-up panel (:mod:`modular_pkm.viz.hud`) naming the files, the colours and the
magnification, with the current pose number and its discrepancy, play/pause, speed
and looping; the served page too (meshcat's server pointed at a folder holding our
``index.html``, :mod:`modular_pkm.viz.meshcat_server`).

The geometry comes from Pinocchio (``pinocchio.buildGeomFromUrdf``, which keeps the
URDF ``<material>`` colours) and every placement from Pinocchio's forward kinematics
of the configuration; this module does no kinematics of its own. Poses
(``poses=``: a measurement CSV or an (m,N) array of joint readings) are shown as a
looping animation whose time is the pose number (a player and slider in the page) of
the forward displacement: the active joints as read, the measured passive joints as
the guess. A pose whose forward displacement fails is skipped, named in the
messages and marked in the page; the frames after it keep their pose numbers.

The camera starts framed on the robot (meshcat's default camera sits 3 m away
from the origin, which shows a one-metre robot as a speck).
"""
from __future__ import annotations

import base64
import html as _html
import os
import sys
import tempfile
import time
import webbrowser
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np
import pinocchio as pin

from modular_pkm.support.errors import URDFError, UserError, one_line

__all__ = ["View", "show", "build_scene", "visual_links", "link_placements", "frame_camera",
           "SceneRecorder", "DiscreteAnimation"]

#: meshcat paths of the two models, of the discrepancy markers and of the joint frames
ROBOT, COMPARE, DISCREPANCY, DISCREPANCY_RAW, FRAMES = "robot", "compare", "discrepancy", "discrepancy_raw", "frames"
#: colour of the compare model (the "ghost"): cyan, far from every module colour (blues, greys,
#: greens, the passive joints' orange, the balls' red) and from the leg colours
GHOST_RGBA = (0.05, 0.85, 0.95, 0.3)
#: the ghost's platform, fainter: it would otherwise veil the whole robot
GHOST_PLATFORM_OPACITY = 0.12
#: one colour per leg for its leg-end marker, anchor, closure and discrepancy segments
LEG_RGB = ((1.0, 0.82, 0.0), (0.92, 0.18, 0.92), (0.55, 1.0, 0.25))
#: the platform is drawn translucent so the legs, joints and markers behind it stay visible
PLATFORM_OPACITY = 0.3
#: poses per second of playback (the player's time is the pose number; the page's speed control changes it)
SPEED = 2.0
#: the anchor marker's radius, in leg-end marker radii
ANCHOR_MARKER = 1.5
#: the automatic magnification draws the largest discrepancy this fraction of the robot's size long
DRAWN_DISCREPANCY = 0.15
#: the largest automatic magnification of discrepancy segments (beyond it, noise is drawn)
MAX_AUTO_MAGNIFY = 1000.0
#: the smallest gauge-free discrepancy worth magnifying (m)
VISIBLE_DISCREPANCY = 1e-6
#: three.js THREE.InterpolateDiscrete: hold each pose, no blending between poses
_INTERPOLATE_DISCRETE = 2300
_VERTICAL_FOV_DEG = 75.0        # meshcat's default camera
_VIEW_DIRECTION = np.array([1.0, -0.8, 0.7])


# =============================================================== in-memory scene

class SceneRecorder:
    """A meshcat "window" that keeps the scene tree in memory, as meshcat's server does.

    ``meshcat.Visualizer(window=SceneRecorder())`` then works as usual, and
    ``vis.static_html()`` returns the same self-contained page the server would,
    without starting a server. With ``forward`` (a meshcat ``ViewerWindow``)
    every command is also sent on to that live server.
    """

    def __init__(self, forward=None):
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()
        self.forward = forward
        self.web_url = getattr(forward, "web_url", None)

    def send(self, command):
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        packed = umsgpack.packb(data)
        path = [p for p in data.get("path", "").split("/") if p]
        kind = data["type"]
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
        if self.forward is not None:
            self.forward.send(command)

    def get_scene(self) -> str:
        """The static page: meshcat's viewer script and the recorded commands (as meshcat's server)."""
        import meshcat
        from meshcat.servers.tree import walk

        def create_command(data: bytes) -> str:      # as meshcat.servers.zmqserver.create_command
            return ('\nfetch("data:application/octet-binary;base64,{}")\n'
                    "    .then(res => res.arrayBuffer())\n"
                    "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
                    ).format(base64.b64encode(data).decode("utf-8"))

        commands = []
        for node in walk(self.tree):
            if node.object is not None:
                commands.append(create_command(node.object))
            commands.extend(create_command(p) for p in node.properties)
            if node.transform is not None:
                commands.append(create_command(node.transform))
            if node.animation is not None:
                commands.append(create_command(node.animation))
        script = Path(meshcat.__file__).parent.joinpath("viewer", "dist", "main.min.js").read_text(encoding="utf-8")
        return _PAGE.format(mainminjs=script, commands="".join(commands))

    def nodes(self, *path) -> list[str]:
        """Names of the children of the node at ``path`` (e.g. ``nodes("meshcat", "robot", "links")``)."""
        node = self.tree
        for p in path:
            if p not in node:
                return []
            node = node[p]
        return list(node.keys())


_PAGE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <meta name="generator" content="modular-pkm"> <title>MeshCat</title> </head>
    <body>
        <div id="meshcat-pane">
        </div>
        <script>
            {mainminjs}
        </script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            {commands}
        </script>
         <style>
            body {{margin: 0; }}
            #meshcat-pane {{
                width: 100vw;
                height: 100vh;
                overflow: hidden;
            }}
        </style>
        <script id="embedded-json"></script>
        <!--modular-pkm-hud-->
    </body>
</html>
"""
#: where :meth:`View.static_html` puts the heads-up panel
HUD_SLOT = "<!--modular-pkm-hud-->"

#: the served page (meshcat's index.html with the panel): the viewer connects to the server's websocket
_SERVED_PAGE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
    <body>
        <div id="meshcat-pane"></div>
        <script type="text/javascript" src="main.min.js"></script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            try {{ viewer.connect(); }} catch (e) {{ console.info("Not connected to MeshCat websocket server: ", e); }}
        </script>
        <style>
            body {{ margin: 0; }}
            #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
        </style>
        {hud}
    </body>
</html>
"""


class DiscreteAnimation:
    """A ``meshcat.animation.Animation`` whose tracks hold each frame until the next.

    Poses are separate configurations, not a trajectory: blending two poses link
    by link would tear the loops open between frames. The tracks are marked with
    three.js' discrete interpolation; everything else is meshcat's Animation.
    """

    def __init__(self, fps: int = 1):
        from meshcat.animation import Animation

        self.inner = Animation(default_framerate=fps)

    def at_frame(self, vis, frame: int):
        return self.inner.at_frame(vis, frame)

    @property
    def clips(self):
        return self.inner.clips

    def lower(self):
        out = self.inner.lower()
        for anim in out:
            for track in anim["clip"]["tracks"]:
                track["interpolation"] = _INTERPOLATE_DISCRETE
        return out


# =============================================================== geometry and placements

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
    import meshcat.geometry as mg

    text = getattr(robot, "urdf_text", None)           # a robot derived in memory has no file of its own
    try:
        gm = (pin.buildGeomFromUrdfString(robot.model, text, pin.GeometryType.VISUAL) if text is not None
              else pin.buildGeomFromUrdf(robot.model, str(robot.urdf_path), pin.GeometryType.VISUAL))
    except (RuntimeError, ValueError) as exc:      # e.g. a <mesh> file that cannot be found
        raise URDFError(f"{robot.urdf_path}: cannot load its visuals ({one_line(exc)}); "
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
            raise UserError(f"{robot.urdf_path}: link '{frame.name}' has a {kind} visual; "
                            "the viewer draws boxes, cylinders and spheres")
        out.setdefault(frame.name, []).append(
            Visual(go.name, geom, tuple(float(c) for c in go.meshColor), offset))
    return out


def _half_extents(geometry, T) -> np.ndarray:
    """Half sizes (3,) of the base-frame axis-aligned box around meshcat ``geometry`` placed at ``T``."""
    lowered = geometry.lower(None)
    R = np.abs(np.asarray(T)[:3, :3])
    if lowered["type"] == "BoxGeometry":
        return R @ (0.5 * np.array([lowered["width"], lowered["height"], lowered["depth"]], dtype=float))
    if lowered["type"] == "CylinderGeometry":            # axis: the node's y
        a = R[:, 1]
        r = max(lowered["radiusTop"], lowered["radiusBottom"])
        return 0.5 * lowered["height"] * a + r * np.sqrt(np.clip(1.0 - a ** 2, 0.0, 1.0))
    return np.full(3, float(lowered.get("radius", 0.0)))


def link_placements(robot, q, links) -> dict[str, np.ndarray]:
    """World (base B) placement 4x4 of each link in ``links`` at Pinocchio configuration ``q``."""
    model, data = robot.model, robot.data
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return {name: data.oMf[model.getFrameId(name, pin.FrameType.BODY)].homogeneous.copy() for name in links}


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _segment(p0, p1) -> np.ndarray:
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


def _rgb_int(rgb) -> int:
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


# =============================================================== the scene of one model

class _ModelLayer:
    """The nodes of one model (its links and markers) and their transforms per configuration.

    The main model keeps its URDF colours, with the platform made translucent; the
    ghost leaves out the base (it would tint the whole scene) and is drawn in one
    translucent colour. Leg-end and anchor markers are drawn on top of everything
    (no depth test) in the leg's colour, so no part hides them.
    """

    def __init__(self, robot, root: str, ghost: bool):
        self.robot, self.root, self.ghost = robot, root, ghost
        self.visuals = visual_links(robot)
        if ghost:
            self.visuals.pop(robot.base_link, None)
        self.links = list(self.visuals)
        ball = [float(_half_extents(v.geometry, np.eye(4)).max())
                for leg in robot.legs for v in self.visuals.get(leg.end_link, [])]
        self.marker_radius = 1.25 * min(ball) if ball else 0.02

    def material(self, link: str, rgba):
        import meshcat.geometry as mg

        if self.ghost:
            opacity = GHOST_PLATFORM_OPACITY if link == self.robot.platform_link else float(GHOST_RGBA[3])
            return mg.MeshPhongMaterial(color=_rgb_int(GHOST_RGBA), opacity=opacity, depthWrite=False)
        if link == self.robot.platform_link:
            return mg.MeshPhongMaterial(color=_rgb_int(rgba), opacity=PLATFORM_OPACITY, depthWrite=False)
        return mg.MeshPhongMaterial(color=_rgb_int(rgba), opacity=float(rgba[3]))

    def load(self, vis):
        import meshcat.geometry as mg

        for link, visuals in self.visuals.items():
            for v in visuals:
                node = vis[self.root]["links"][link][v.name]
                node.set_object(v.geometry, self.material(link, v.rgba))
                node.set_transform(v.offset)
        r = self.marker_radius
        m = vis[self.root]["markers"]
        for i, _ in enumerate(self.robot.legs, start=1):
            rgb = LEG_RGB[(i - 1) % len(LEG_RGB)]
            if self.ghost:
                m[f"end{i}"].set_object(mg.Sphere(0.5 * r), mg.MeshPhongMaterial(
                    color=_rgb_int(GHOST_RGBA), opacity=0.9, depthTest=False))
                continue
            m[f"end{i}"].set_object(mg.Sphere(r), mg.MeshPhongMaterial(
                color=_rgb_int(rgb), opacity=0.95, depthTest=False))
            m[f"anchor{i}"].set_object(mg.Sphere(ANCHOR_MARKER * r), mg.MeshBasicMaterial(
                color=_rgb_int(rgb), opacity=0.9, wireframe=True, depthTest=False))
            _load_segment(m[f"closure{i}"], 0.25 * r, rgb)

    def transforms(self, q) -> dict[tuple, np.ndarray]:
        """Path (tuple) -> 4x4 for every moving node at Pinocchio configuration ``q``."""
        robot = self.robot
        out = {(self.root, "links", link): T for link, T in link_placements(robot, q, self.links).items()}
        data = robot.data
        for i, leg in enumerate(robot.legs, start=1):
            end = data.oMf[leg.end_frame_id].translation
            out[(self.root, "markers", f"end{i}")] = _translation(end)
            if not self.ghost:
                anchor = data.oMf[leg.anchor_frame_id].translation
                out[(self.root, "markers", f"anchor{i}")] = _translation(anchor)
                out[(self.root, "markers", f"closure{i}")] = _segment(end, anchor)
                for j, T in enumerate(joint_frames(leg, q), start=1):
                    out[(FRAMES, f"leg{i}", f"j{j}")] = T
        return out

    def leg_ends(self, q) -> np.ndarray:
        pin.framesForwardKinematics(self.robot.model, self.robot.data, np.asarray(q, dtype=float))
        return np.array([self.robot.data.oMf[leg.end_frame_id].translation for leg in self.robot.legs])

    def extent(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners (3,) of the base-frame box around every visual at ``q`` (for the camera)."""
        P = link_placements(self.robot, q, self.links)
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for link, visuals in self.visuals.items():
            for v in visuals:
                T = P[link] @ v.offset
                h = _half_extents(v.geometry, T)
                lo, hi = np.minimum(lo, T[:3, 3] - h), np.maximum(hi, T[:3, 3] + h)
        return lo, hi


def joint_frames(leg, q) -> np.ndarray:
    """The local POE joint frames ``T_{B,j}(q)`` (n,4,4) of ``leg`` at Pinocchio configuration ``q``.

    From :func:`modular_pkm.model.poe.chain_frames` of the leg's chain (frame j = the URDF
    joint frame, after the joint's motion), so the picture shows the frames the
    calibration corrects, computed by the POE route, not by Pinocchio.
    """
    from modular_pkm.model.poe import chain_frames

    return chain_frames(leg.chain, np.asarray(q, dtype=float)[leg.idx_q])[:-1]


def _load_frames(vis, robot, size: float):
    """One triad (x red, y green, z blue) per leg joint, hidden until switched on."""
    import meshcat.geometry as mg

    for i, leg in enumerate(robot.legs, start=1):
        for j in range(1, leg.chain.n + 1):
            vis[FRAMES][f"leg{i}"][f"j{j}"].set_object(mg.triad(size))
    vis[FRAMES].set_property("visible", False)


def _load_segment(node, radius: float, rgb):
    """A thin cylinder from (0,0,0) to (1,0,0) in ``node``: scale ``node`` along x to stretch it.

    The cylinder is the child ``bar`` (meshcat cylinders run along y: turned onto x and
    shifted by half its length), so the node's own transform is free for :func:`_segment`.
    Drawn on top (translucent, so after the opaque parts, and without depth test).
    """
    import meshcat.geometry as mg

    T = np.eye(4)
    T[:3, :3] = pin.utils.rotate("z", -np.pi / 2)
    T[0, 3] = 0.5
    node["bar"].set_object(mg.Cylinder(1.0, radius), mg.MeshPhongMaterial(color=_rgb_int(rgb), opacity=0.95,
                                                                          depthTest=False))
    node["bar"].set_transform(T)


# =============================================================== camera

def frame_camera(vis, lo, hi, direction=_VIEW_DIRECTION):
    """Aim meshcat's default camera at the box [lo, hi] (base frame) so that it fills the view.

    The orbit target is the origin of ``/Cameras/default``; the camera sits in
    ``/Cameras/default/rotated``, whose axes are three.js' (y up), so a base-frame
    offset (x, y, z) is (x, z, -y) there. Returns (target, offset) in the base frame.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    target = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.05)
    distance = 0.85 * radius / np.tan(np.deg2rad(_VERTICAL_FOV_DEG) / 2)
    d = np.asarray(direction, dtype=float)
    offset = distance * d / np.linalg.norm(d)
    vis["/Cameras/default"].set_transform(_translation(target))
    # meshcat's 20 m grid sits far outside the framed view and only shows as a sliver on the
    # horizon; the base plate is the floor
    vis["/Grid"].set_property("visible", False)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])])
    return target, offset


# =============================================================== the view

@dataclass
class View:
    """A built scene: the meshcat visualizer, what was shown and what was skipped.

    ``frames`` are the pose numbers (0-based rows of the poses) in the animation
    (also its key times), ``skipped`` (pose number, reason) the ones left out,
    ``n_poses`` the number of rows, ``platform_poses`` (n,4,4) and ``joints`` (n,N)
    the forward-displacement results shown, ``discrepancy`` (n,k) the raw leg-end
    distance (m) to the compare model per shown pose, or None,
    ``discrepancy_gauge_free`` the same after the best similarity ``gauge``
    (:class:`~modular_pkm.viz.alignment.Similarity`, with scale iff ``scale_free``),
    and ``magnify`` the factor the segments are drawn with.
    In a notebook a View displays itself inline (the static page in an iframe).
    """

    vis: Any
    robot: Any
    compare: Any = None
    frames: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    platform_poses: Optional[np.ndarray] = None
    joints: Optional[np.ndarray] = None
    discrepancy: Optional[np.ndarray] = None
    discrepancy_gauge_free: Optional[np.ndarray] = None
    gauge: Any = None
    scale_free: Optional[bool] = None
    magnify: Optional[float] = None
    animation: object = None
    messages: list = field(default_factory=list)
    html_path: Optional[Path] = None
    url: Optional[str] = None
    height: int = 480
    n_poses: int = 1
    poses_label: Optional[str] = None
    speed: float = SPEED
    show_frames: bool = False
    compare_label: Optional[str] = None
    _serve_root: Any = None

    def __repr__(self) -> str:
        parts = [f"{len(self.frames)} frames, {len(self.skipped)} skipped" if self.frames else "still"]
        if self.compare is not None:
            parts.append(f"compare {Path(self.compare.urdf_path).name}")
        if self.html_path is not None:
            parts.append(f"html {self.html_path}")
        if self.url is not None:
            parts.append(f"served at {self.url}")
        return f"<View of {self.robot.name}: {', '.join(parts)}>"

    @property
    def recorder(self) -> SceneRecorder:
        return self.vis.window

    def static_html(self) -> str:
        """The self-contained page: meshcat's viewer, the scene and the heads-up panel."""
        from modular_pkm.viz.hud import hud_html

        return self.vis.static_html().replace(HUD_SLOT, hud_html(hud_data(self)), 1)

    def summary(self) -> list[str]:
        """What the page shows, in words (the CLI prints these lines)."""
        out = []
        if self.frames:
            shown = ", ".join(str(i + 1) for i in self.frames[:12]) + (", ..." if len(self.frames) > 12 else "")
            n = len(self.frames)
            out.append(f"animation: {n} frame{'s' if n != 1 else ''} of {self.n_poses} poses, looping at "
                       f"{self.speed:g} poses/s, the player's time is the pose number (poses {shown})"
                       + (f"; {len(self.skipped)} skipped, marked in the page" if self.skipped else ""))
        if self.discrepancy is not None:
            out.append(discrepancy_sentence(self))
        return out

    def write_html(self, path, out=None, inputs=()) -> Path:
        """Write the static page to ``path`` (atomically, or as part of the OutputSet ``out``);
        refused if ``path`` is one of the files the scene was built from (or ``inputs``)."""
        from modular_pkm.io.outputs import joined
        from modular_pkm.io.sidecar import sidecar_path

        path = Path(path)
        robots = [r for r in (self.robot, self.compare) if r is not None]
        inputs = [p for r in robots for p in (r.urdf_path, sidecar_path(r.urdf_path))] + list(inputs)
        with joined(out, inputs) as o:
            o.write_text(path, self.static_html())
        self.html_path = path
        return path

    def _repr_html_(self) -> str:
        doc = _html.escape(self.static_html(), quote=True)
        return (f'<div style="height: {self.height}px; width: 100%; resize: both; overflow: hidden">'
                f'<iframe srcdoc="{doc}" style="width: 100%; height: 100%; border: none"></iframe></div>')

    def wait(self, seconds: float | None = None):
        """Keep the server (``serve=True``) running for ``seconds``, or until Ctrl-C if None."""
        import signal
        import threading

        proc = getattr(self.recorder.forward, "server_proc", None)
        end = None if seconds is None else time.monotonic() + seconds
        old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):   # a kill stops it like Ctrl-C
                if sig is not None:
                    old[sig] = signal.signal(sig, _interrupt)
        try:
            while proc is not None and proc.poll() is None and (end is None or time.monotonic() < end):
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)

    def close(self):
        """Stop the meshcat server this view started (if any)."""
        proc = getattr(self.recorder.forward, "server_proc", None)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        if self._serve_root is not None:
            self._serve_root.cleanup()
            self._serve_root = None


def discrepancy_sentence(view) -> str:
    """One sentence with both figures and which is which (the CLI and the page say it)."""
    d, g = view.discrepancy, view.discrepancy_gauge_free
    what = "rigid motion and scale" if view.scale_free else "rigid motion"
    drawn = (f"drawn {view.magnify:g}x from the leg ends" if g.max() >= VISIBLE_DISCREPANCY or view.magnify != 1
             else "below 1 µm: nothing to magnify")
    ghost = Path(view.compare_label).name if view.compare_label else _file_name(view.compare)
    return (f"leg-end discrepancy to {ghost} after removing the best {what} (the gauge "
            f"the joint readings cannot see): max {_mm(g.max())}, RMS {_mm(np.sqrt(np.mean(g ** 2)))}; "
            f"raw, as each model places its base: max {_mm(d.max())}, RMS {_mm(np.sqrt(np.mean(d ** 2)))}, "
            f"over {d.shape[0]} pose(s); {drawn}")


def _mm(x: float) -> str:
    """A length in m as mm with 4 significant digits (8.323 mm, 2.1e-09 mm)."""
    return f"{1e3 * float(x):.4g} mm"


def hud_data(view) -> dict:
    """The heads-up panel's data: files, magnification, colours and one entry per pose slot."""
    from modular_pkm.viz.hud import css_rgb

    k = len(view.robot.legs)
    leg_colors = [css_rgb(LEG_RGB[i % len(LEG_RGB)]) for i in range(k)]
    skipped = dict(view.skipped)
    row_of = {pose: j for j, pose in enumerate(view.frames)} if view.frames else {0: 0}
    slots, held = [], (view.frames[0] if view.frames else 0)
    for pose in range(view.n_poses):
        if pose in row_of:
            held = pose
            j = row_of[pose]
            slot: dict[str, Any] = {"pose": pose + 1, "skipped": None}
            if view.discrepancy is not None and view.discrepancy_gauge_free is not None:
                slot["raw_mm"] = [round(1e3 * float(x), 6) for x in view.discrepancy[j]]
                slot["gauge_mm"] = [round(1e3 * float(x), 6) for x in view.discrepancy_gauge_free[j]]
        else:
            slot = {"pose": pose + 1, "skipped": skipped.get(pose, "not solved"), "held": held + 1}
        slots.append(slot)
    legend = [{"color": leg_colors[i], "label": f"leg {i + 1}"} for i in range(k)]
    legend.append({"color": css_rgb((0.2, 0.6, 0.3)), "label": f"platform ({PLATFORM_OPACITY:.0%} opaque)"})
    if view.compare is not None:
        legend.append({"color": css_rgb(GHOST_RGBA), "label": "ghost (no base)"})
    note = ("Per leg: ball = leg end, wire sphere = its platform anchor"
            + (", bar = its discrepancy" if view.compare is not None else "")
            + ", all drawn on top of the parts. Joint frames: x red, y green, z blue; the long axes "
            "at the base centre are the base frame B.")
    if view.compare is not None:
        what = "rigid motion and scale" if view.scale_free else "rigid motion"
        note = (f"The ghost is moved by the best {what} of its leg ends onto the model's (the gauge "
                "leg-end distances cannot see); untick 'remove gauge motion' for the raw placement. " + note)
    model = getattr(view.robot, "urdf_path", None)
    return {
        "model": str(model) if model is not None else view.robot.name,
        "ghost": (str(view.compare_label or getattr(view.compare, "urdf_path", None) or view.compare.name)
                  if view.compare is not None else None),
        "poses": view.poses_label,
        "n_poses": int(view.n_poses),
        "speed": float(view.speed),
        "magnify": float(view.magnify) if view.magnify is not None else None,
        "frames": bool(view.show_frames),
        "leg_colors": leg_colors,
        "legend": legend,
        "note": note,
        "slots": slots,
        "gauge_matrix": ([float(x) for x in view.gauge.matrix.T.ravel()] if view.gauge is not None else None),
    }


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _as_robot(robot):
    from modular_pkm.kinematics import load_robot
    from modular_pkm.model.robot import Robot

    return robot if isinstance(robot, Robot) else load_robot(robot)


def _check_same_joints(robot, other):
    """The compare model must read the same joints: names, active ones, joint types and
    assembled axes (:func:`~modular_pkm.io.measurements.robot_fingerprint`)."""
    def kinds(r):
        return [t for leg in r.legs for t in leg.chain.joint_types]

    if list(other.joint_names) != list(robot.joint_names) or list(other.active_names) != list(robot.active_names):
        raise UserError(f"{other.urdf_path}: its joints {other.joint_names} are not those of "
                        f"{robot.urdf_path} ({robot.joint_names}); compare models of the same robot")
    if kinds(other) != kinds(robot):
        raise UserError(f"{other.urdf_path}: its joint types {kinds(other)} are not those of "
                        f"{robot.urdf_path} ({kinds(robot)}); compare models of the same robot")
    from modular_pkm.io.measurements import robot_fingerprint  # the CSVs' test: names, types and assembled axes

    mine, theirs = robot_fingerprint(robot), robot_fingerprint(other)
    if mine != theirs:     # another design with the same joint names and types (paper_rrrs, rrrs_roll)
        raise UserError(f"{other.urdf_path}: robot '{other.name}' (sha256:{theirs}) is another design than "
                        f"{robot.urdf_path} ('{robot.name}', sha256:{mine}): its joint axes differ; "
                        "compare models of the same robot")


def _poses_array(robot, poses) -> tuple[np.ndarray, str]:
    if isinstance(poses, (str, os.PathLike)):
        from modular_pkm.io.measurements import read_measurements

        return np.asarray(read_measurements(poses, robot), dtype=float), str(poses)
    M = np.atleast_2d(np.asarray(poses, dtype=float))
    if M.ndim != 2 or M.shape[1] != len(robot.joint_names):
        raise UserError(f"poses: expected (m, {len(robot.joint_names)}) joint readings in the order "
                        f"{robot.joint_names}, got shape {M.shape}")
    return M, "poses"


def _configuration_from(robot, q) -> np.ndarray:
    """Pinocchio q from q itself (nq,), or from leg joints (N,) with the platform fitted to the leg ends."""
    from modular_pkm.kinematics import sensor_forward_displacement
    from modular_pkm.model.robot import configuration

    q = np.asarray(q, dtype=float).ravel()
    if q.size == robot.model.nq:
        return q
    if q.size == len(robot.joint_names):
        T, _ = sensor_forward_displacement(robot, q)
        return configuration(robot, q, T)
    raise UserError(f"q: expected Pinocchio's q ({robot.model.nq} values) or the leg joints "
                    f"({len(robot.joint_names)}: {robot.joint_names}), got {q.size} values")


def _fd_reason(robot, active, guess) -> str:
    from modular_pkm.kinematics import forward_displacement

    r = forward_displacement(robot, active, guess)
    return r.reason or "no solution"


def build_scene(robot, q=None, poses=None, compare=None, window=None, magnify=None, speed: float = SPEED,
                frames: bool = False, play: bool = True) -> View:
    """Build the meshcat scene of ``robot`` (a Robot or a URDF path) into a :class:`View`.

    ``q``: Pinocchio configuration (nq,) or leg joints (N,) for a still picture
    (default: the home pose). ``poses``: a measurement CSV path or (m,N) joint
    readings: a looping animation of their forward displacement, the player's time
    being the pose number (pose k, 1-based, shows from time k-1 to k; a pose whose
    forward displacement fails is skipped, listed, and marked in the page, the
    previous pose held in its slot). ``speed``: poses per second of playback.
    ``compare``: a second model of the same robot (e.g. the calibrated URDF), drawn as
    a translucent ghost (without the base) at the forward displacement of the same
    active joints. Leg-end distances cannot see a motion of the whole model (nor its
    scale when every reading is an angle), so the ghost is drawn after the best
    similarity of its leg ends onto the robot's over all poses
    (:mod:`modular_pkm.viz.alignment`), and the discrepancy segments run from each leg
    end towards the aligned ghost's, ``magnify`` times their length (default: a 1-2-5
    factor that draws the largest about 15 % of the robot's size and well out of the markers, at most
    ``MAX_AUTO_MAGNIFY``); the page can switch to the raw placement.
    ``frames``: show the legs' local POE joint frames (the page can toggle them).
    ``play``: start playing when the page opens (else at pose 1, paused).
    ``window``: a :class:`SceneRecorder` (default: a new one, no server).
    """
    import meshcat

    from modular_pkm.kinematics import forward_displacement_batch, home_pose
    from modular_pkm.model.robot import configuration
    from modular_pkm.viz.alignment import gauge_free_residuals, scale_is_free

    robot = _as_robot(robot)
    other = _as_robot(compare) if compare is not None else None
    if other is not None:
        _check_same_joints(robot, other)
    if not (np.isfinite(speed) and speed > 0):
        raise UserError(f"speed: expected a positive number of poses per second, got {speed}")
    vis = meshcat.Visualizer(window=window if window is not None else SceneRecorder())
    view = View(vis=vis, robot=robot, compare=other, speed=float(speed), show_frames=bool(frames))
    if other is not None and other is not robot and _file_name(other) == _file_name(robot) \
            and getattr(other, "urdf_path", None) == getattr(robot, "urdf_path", None):
        view.compare_label = f"{other.urdf_path} (a model derived in memory)"   # e.g. CalibrationResult.robot
    cols = np.flatnonzero(robot.active_mask)

    # --- configurations: a list of main joints (N,) and Pinocchio qs
    if poses is not None:
        M, label = _poses_array(robot, poses)
        view.n_poses, view.poses_label = len(M), label
        J, T, ok = forward_displacement_batch(robot, M[:, cols], M)
        ok = np.asarray(ok, dtype=bool)
        for i in np.flatnonzero(~ok).tolist():
            view.skipped.append((int(i), f"unreachable: {_fd_reason(robot, M[i, cols], M[i])}"))
        if other is not None:
            Jc, Tc, okc = forward_displacement_batch(other, M[:, cols], M)
            for i in np.flatnonzero(ok & ~np.asarray(okc, dtype=bool)).tolist():
                view.skipped.append((int(i), f"unreachable for {_file_name(other)}: "
                                             f"{_fd_reason(other, M[i, cols], M[i])}"))
            ok = ok & np.asarray(okc, dtype=bool)
        view.skipped.sort()
        for i, why in view.skipped:
            view.messages.append(f"{label}: skipped pose {i + 1} of {len(M)}: {why}")
        view.frames = [int(i) for i in np.flatnonzero(ok)]
        if not view.frames:
            raise UserError(f"{label}: none of its {len(M)} poses could be solved "
                            f"(forward displacement failed for every one); nothing to show")
        view.joints, view.platform_poses = J[ok], T[ok]
        qs = [configuration(robot, j, t) for j, t in zip(view.joints, view.platform_poses)]
        qs_other: list = [configuration(other, j, t) for j, t in zip(Jc[ok], Tc[ok])] if other is not None else []
    else:
        if q is None:
            T0, J0 = home_pose(robot)
            q0 = configuration(robot, J0, T0)
        else:
            q0 = _configuration_from(robot, q)
        from modular_pkm.model.robot import platform_pose

        view.joints = np.array([q0[np.concatenate([leg.idx_q for leg in robot.legs])]])
        view.platform_poses = np.array([platform_pose(robot, q0)])
        qs = [q0]
        qs_other = []
        if other is not None:
            Jc, Tc, okc = forward_displacement_batch(other, view.joints[:, cols], view.joints)
            if bool(okc[0]):
                qs_other = [configuration(other, Jc[0], Tc[0])]
            else:
                from modular_pkm.kinematics import sensor_forward_displacement

                Tfit, _ = sensor_forward_displacement(other, view.joints[0])
                qs_other = [configuration(other, view.joints[0], Tfit)]
                view.messages.append(f"{_file_name(other)}: forward displacement failed at this "
                                     "configuration; drawn with the same joints, platform fitted to its leg ends")

    # --- nodes
    layers = [_ModelLayer(robot, ROBOT, ghost=False)]
    if other is not None:
        layers.append(_ModelLayer(other, COMPARE, ghost=True))
    for layer in layers:
        layer.load(vis)
    r = layers[0].marker_radius
    if other is not None:
        for i, _ in enumerate(robot.legs, start=1):
            rgb = LEG_RGB[(i - 1) % len(LEG_RGB)]
            _load_segment(vis[DISCREPANCY][f"leg{i}"], 0.45 * r, rgb)
            _load_segment(vis[DISCREPANCY_RAW][f"leg{i}"], 0.45 * r, rgb)
        vis[DISCREPANCY_RAW].set_property("visible", False)

    # --- the robot's extent over every frame (camera, discrepancy scale, frame size)
    boxes = [layers[0].extent(q_main) for q_main in qs]
    lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    size = float(np.linalg.norm(hi - lo))
    _load_frames(vis, robot, 0.06 * size)
    if frames:
        vis[FRAMES].set_property("visible", True)

    # --- leg-end discrepancy to the compare model: raw, and after removing the gauge motion
    if other is not None:
        ends = [(layers[0].leg_ends(a), layers[1].leg_ends(b)) for a, b in zip(qs, qs_other)]
        A = np.array([a for a, _ in ends])
        B = np.array([b for _, b in ends])
        view.discrepancy = np.linalg.norm(A - B, axis=2)
        view.scale_free = scale_is_free(robot)
        res, view.gauge = gauge_free_residuals(A.reshape(-1, 3), B.reshape(-1, 3), scale=view.scale_free)
        view.discrepancy_gauge_free = res.reshape(A.shape[:2])
        largest = float(view.discrepancy_gauge_free.max())
        if magnify is not None:
            view.magnify = float(magnify)
        elif largest < VISIBLE_DISCREPANCY:
            view.magnify = 1.0
        else:
            target = max(DRAWN_DISCREPANCY * size, 4 * ANCHOR_MARKER * r)    # bars must leave the markers
            view.magnify = min(MAX_AUTO_MAGNIFY, _nice_magnification(target, largest))
        B_aligned = view.gauge.apply(B.reshape(-1, 3)).reshape(B.shape)
        vis[COMPARE].set_transform(view.gauge.matrix)

    # --- transforms per frame
    keyframes = []
    for k, q_main in enumerate(qs):
        tf = layers[0].transforms(q_main)
        if other is not None:
            tf.update(layers[1].transforms(qs_other[k]))
            for i in range(len(robot.legs)):
                a = A[k, i]
                tf[(DISCREPANCY, f"leg{i + 1}")] = _segment(a, a + view.magnify * (B_aligned[k, i] - a))
                tf[(DISCREPANCY_RAW, f"leg{i + 1}")] = _segment(a, a + view.magnify * (B[k, i] - a))
        keyframes.append(tf)

    for path, T in keyframes[0].items():
        vis[path_str(path)].set_transform(T)
    if poses is not None and view.n_poses > 1:
        # key times are pose numbers (0-based rows): a skipped pose leaves a gap (the previous pose
        # is held), and a closing key at n_poses gives the last pose its full slot when looping
        anim = DiscreteAnimation()
        times = view.frames + [view.n_poses]
        for t, tf in zip(times, keyframes + keyframes[-1:]):
            with anim.at_frame(vis, t) as frame:
                for path, T in tf.items():
                    _animate(frame[path_str(path)], T, _is_segment(path))
        vis.set_animation(anim, play=bool(play), repetitions=float("inf"))
        view.animation = anim

    # --- camera: on every visual over every frame
    frame_camera(vis, lo, hi)
    return view


def _file_name(robot) -> str:
    path = getattr(robot, "urdf_path", None)
    return Path(path).name if path is not None else str(getattr(robot, "name", "robot"))


def _nice_magnification(target: float, largest: float) -> float:
    """A 1-2-5 factor (at least 1) that draws ``largest`` about ``target`` long."""
    if largest <= 0 or largest >= target:
        return 1.0
    raw = target / largest
    decade = 10.0 ** np.floor(np.log10(raw))
    return float(max(m * decade for m in (1, 2, 5) if m * decade <= raw))


def path_str(path: tuple) -> str:
    return "/".join(path)


def _is_segment(path: tuple) -> bool:
    return path[0] in (DISCREPANCY, DISCREPANCY_RAW) or path[-1].startswith("closure")


def _animate(frame, T, scaled: bool):
    """A 4x4 ``T`` = [R diag(s), p] into an animation frame: position, quaternion, and scale if ``scaled``."""
    S = np.linalg.norm(T[:3, :3], axis=0)
    R = np.eye(4)
    R[:3, :3] = T[:3, :3] / S
    R[:3, 3] = T[:3, 3]
    frame.set_transform(R)
    if scaled:
        frame.set_property("scale", "vector3", [float(s) for s in S])


def _has_display() -> bool:
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def default_html_path(robot=None) -> Path:
    """Where a page goes when one is needed and no path was given: ``view.html`` in a
    fresh private temp folder (never a name taken from the robot's files)."""
    return Path(tempfile.mkdtemp(prefix="modular-pkm-view-")) / "view.html"


def show(robot, q=None, poses=None, compare=None, html=None, open_browser=False, serve=False,
         echo=print, magnify=None, speed: float = SPEED, frames: bool = False) -> View:
    """Show ``robot`` (a Robot or a URDF path) in meshcat; returns the :class:`View`.

    * ``q``, ``poses``, ``compare``, ``magnify``, ``speed``, ``frames``: see :func:`build_scene`.
    * ``html``: write the self-contained static page there (opens offline).
    * ``serve``: also start meshcat's server on localhost (``view.url``; stop it
      with ``view.close()``, keep it with ``view.wait()``).
    * ``open_browser``: open the served URL, or else the page (written to
      ``html``, or to a temp file), in a web browser. Without a display the
      page is written and its path printed instead.
    * ``echo``: where messages go (skipped poses, files written); ``None`` for silence.

    In a notebook, end a cell with ``show(robot)``: the view displays inline.
    """
    say = echo or (lambda *_: None)
    window = None
    if serve:
        import contextlib
        import io

        from meshcat.visualizer import ViewerWindow

        root = tempfile.TemporaryDirectory(prefix="modular-pkm-serve-")
        proc, zmq_url, web_url = _start_server(Path(root.name))
        with contextlib.redirect_stdout(io.StringIO()):    # meshcat prints the URL itself
            live = ViewerWindow(zmq_url=zmq_url, start_server=False, server_args=[])
        live.server_proc, live.web_url = proc, web_url
        window = SceneRecorder(forward=live)
    try:
        view = build_scene(robot, q=q, poses=poses, compare=compare, window=window, magnify=magnify,
                           speed=speed, frames=frames)
    except BaseException:
        if serve:
            proc.kill()
            proc.wait()
            root.cleanup()
        raise
    if serve and window is not None:
        from modular_pkm.viz.hud import hud_html

        view.url, view._serve_root = window.web_url, root
        (Path(root.name) / "index.html").write_text(_SERVED_PAGE.format(hud=hud_html(hud_data(view))),
                                                    encoding="utf-8")
    for msg in view.messages + view.summary():
        say(msg)
    if html is not None:
        view.write_html(html, inputs=[poses] if isinstance(poses, (str, os.PathLike)) else [])
        say(f"wrote {view.html_path}")
    if open_browser:
        target = view.url
        if target is None:
            if view.html_path is None:
                view.write_html(default_html_path(view.robot))
                say(f"wrote {view.html_path}")
            assert view.html_path is not None   # write_html sets it
            target = view.html_path.resolve().as_uri()
        if not _has_display() or not _open(target):
            if view.html_path is None:
                view.write_html(default_html_path(view.robot))
            say(f"no display available to open a browser: the scene is in {view.html_path}"
                + (f" (and served at {view.url})" if view.url else "") + "; open it on a machine with one")
    return view


def _start_server(root: Path):
    """meshcat's server serving ``root`` (our index.html + meshcat's main.min.js): (process, zmq_url, web_url)."""
    import atexit
    import shutil
    import subprocess

    import meshcat

    script = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    shutil.copyfile(script, root / "main.min.js")
    (root / "index.html").write_text(_SERVED_PAGE.format(hud=""), encoding="utf-8")
    env = dict(os.environ)           # the child imports this package however this process found it
    here = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    proc = subprocess.Popen([sys.executable, "-u", "-m", "modular_pkm.viz.meshcat_server", str(root)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True)
    lines: dict[str, str] = {}
    assert proc.stdout is not None          # stdout=PIPE
    while len(lines) < 2:
        line = proc.stdout.readline().decode("utf-8").strip()
        if not line and proc.poll() is not None:
            raise UserError(f"the meshcat server did not start (exit status {proc.returncode})")
        key, sep, value = line.partition("=")
        if sep and key in ("zmq_url", "web_url"):
            lines[key] = value

    def cleanup():
        if proc.poll() is None:
            proc.kill()
            proc.wait()

    atexit.register(cleanup)
    return proc, lines["zmq_url"], lines["web_url"]


def _open(target: str) -> bool:
    try:
        return bool(webbrowser.open(target, new=2))
    except webbrowser.Error:
        return False


def decode_static_commands(page: str) -> list[dict]:
    """The meshcat commands embedded in a static page (for tests and tools): a list of dicts."""
    import re

    import umsgpack

    return [umsgpack.unpackb(base64.b64decode(b64))
            for b64 in re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', page)]
