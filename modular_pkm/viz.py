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
                                  URDF colour and its <visual><origin>
    robot/markers/end<i>          the spherical joint centre of leg i (its leg end)
    robot/markers/anchor<i>       platform anchor i (the loop's other side)
    robot/markers/closure<i>      a segment leg end -> anchor (zero length when closed)
    compare/...                   the same for a second model, translucent (``compare=``)
    discrepancy/leg<i>            segment from leg end i to the compare model's leg end i

The geometry comes from Pinocchio (``pinocchio.buildGeomFromUrdf``, which keeps the
URDF ``<material>`` colours) and every placement from Pinocchio's forward kinematics
of the configuration; this module does no kinematics of its own. Poses
(``poses=``: a measurement CSV or an (m,N) array of joint readings) are shown as an
animation (one frame per pose, a player and slider in the page) of the forward
displacement: the active joints as read, the measured passive joints as the guess.
A pose whose forward displacement fails is skipped and named in the messages.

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

from .errors import UserError
from .urdf_io import write_text_atomic

__all__ = ["View", "show", "build_scene", "visual_links", "link_placements", "frame_camera",
           "SceneRecorder", "DiscreteAnimation"]

#: meshcat paths of the two models and of the discrepancy markers
ROBOT, COMPARE, DISCREPANCY = "robot", "compare", "discrepancy"
#: colour and opacity of the compare model (the "ghost")
GHOST_RGBA = (1.0, 0.55, 0.1, 0.35)
END_RGB, ANCHOR_RGB, CLOSURE_RGB, DISCREPANCY_RGB = (0.9, 0.1, 0.1), (0.1, 0.75, 0.2), (0.95, 0.8, 0.1), (0.8, 0.0, 0.8)
#: poses per second of the animation: the player's time is the pose number
FPS = 1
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
    <head> <meta charset=utf-8> <title>MeshCat</title> </head>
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
    </body>
</html>
"""


class DiscreteAnimation:
    """A ``meshcat.animation.Animation`` whose tracks hold each frame until the next.

    Poses are separate configurations, not a trajectory: blending two poses link
    by link would tear the loops open between frames. The tracks are marked with
    three.js' discrete interpolation; everything else is meshcat's Animation.
    """

    def __init__(self, fps: int = FPS):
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

    gm = pin.buildGeomFromUrdf(robot.model, str(robot.urdf_path), pin.GeometryType.VISUAL)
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
    """The nodes of one model (its links and markers) and their transforms per configuration."""

    def __init__(self, robot, root: str, ghost: bool):
        self.robot, self.root, self.ghost = robot, root, ghost
        self.visuals = visual_links(robot)
        self.links = list(self.visuals)
        ball = [float(_half_extents(v.geometry, np.eye(4)).max())
                for leg in robot.legs for v in self.visuals.get(leg.end_link, [])]
        self.marker_radius = 1.25 * min(ball) if ball else 0.02

    def load(self, vis):
        import meshcat.geometry as mg

        for link, visuals in self.visuals.items():
            for v in visuals:
                rgba = GHOST_RGBA if self.ghost else v.rgba
                material = mg.MeshPhongMaterial(color=_rgb_int(rgba), opacity=float(rgba[3]),
                                                **({"depthWrite": False} if self.ghost else {}))
                node = vis[self.root]["links"][link][v.name]
                node.set_object(v.geometry, material)
                node.set_transform(v.offset)
        r = self.marker_radius
        for i, _ in enumerate(self.robot.legs, start=1):
            m = vis[self.root]["markers"]
            m[f"end{i}"].set_object(mg.Sphere(r), mg.MeshPhongMaterial(
                color=_rgb_int(GHOST_RGBA if self.ghost else END_RGB), opacity=0.6 if self.ghost else 1.0))
            if not self.ghost:
                m[f"anchor{i}"].set_object(mg.Sphere(1.6 * r), mg.MeshPhongMaterial(
                    color=_rgb_int(ANCHOR_RGB), opacity=0.35, depthWrite=False))
                _load_segment(m[f"closure{i}"], 0.25 * r, CLOSURE_RGB)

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


def _load_segment(node, radius: float, rgb):
    """A thin cylinder from (0,0,0) to (1,0,0) in ``node``: scale ``node`` along x to stretch it.

    The cylinder is the child ``bar`` (meshcat cylinders run along y: turned onto x and
    shifted by half its length), so the node's own transform is free for :func:`_segment`.
    """
    import meshcat.geometry as mg

    T = np.eye(4)
    T[:3, :3] = pin.utils.rotate("z", -np.pi / 2)
    T[0, 3] = 0.5
    node["bar"].set_object(mg.Cylinder(1.0, radius), mg.MeshPhongMaterial(color=_rgb_int(rgb)))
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

    ``frames`` are the pose numbers (0-based rows of the poses) in the animation,
    ``skipped`` (pose number, reason) the ones left out, ``platform_poses`` (n,4,4)
    and ``joints`` (n,N) the forward-displacement results shown, ``discrepancy``
    (n,k) the leg-end distance (m) to the compare model per shown pose, or None, and
    ``magnify`` the factor its segments are drawn with.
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
    magnify: Optional[float] = None
    animation: object = None
    messages: list = field(default_factory=list)
    html_path: Optional[Path] = None
    url: Optional[str] = None
    height: int = 480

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
        return self.vis.static_html()

    def write_html(self, path) -> Path:
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(path, self.static_html())
        except OSError as exc:
            raise UserError(f"{path}: cannot write the page ({exc.strerror or exc})") from None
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


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _as_robot(robot):
    from .robot import Robot, load_robot

    return robot if isinstance(robot, Robot) else load_robot(robot)


def _check_same_joints(robot, other):
    """The compare model must read the same joints: names, active ones and joint types."""
    def kinds(r):
        return [t for leg in r.legs for t in leg.chain.joint_types]

    if list(other.joint_names) != list(robot.joint_names) or list(other.active_names) != list(robot.active_names):
        raise UserError(f"{other.urdf_path}: its joints {other.joint_names} are not those of "
                        f"{robot.urdf_path} ({robot.joint_names}); compare models of the same robot")
    if kinds(other) != kinds(robot):
        raise UserError(f"{other.urdf_path}: its joint types {kinds(other)} are not those of "
                        f"{robot.urdf_path} ({kinds(robot)}); compare models of the same robot")


def _poses_array(robot, poses) -> tuple[np.ndarray, str]:
    if isinstance(poses, (str, os.PathLike)):
        from .measurements import read_measurements

        return np.asarray(read_measurements(poses, robot), dtype=float), str(poses)
    M = np.atleast_2d(np.asarray(poses, dtype=float))
    if M.ndim != 2 or M.shape[1] != len(robot.joint_names):
        raise UserError(f"poses: expected (m, {len(robot.joint_names)}) joint readings in the order "
                        f"{robot.joint_names}, got shape {M.shape}")
    return M, "poses"


def _configuration_from(robot, q) -> np.ndarray:
    """Pinocchio q from q itself (nq,), or from leg joints (N,) with the platform fitted to the leg ends."""
    from .kinematics import sensor_forward_displacement
    from .robot import configuration

    q = np.asarray(q, dtype=float).ravel()
    if q.size == robot.model.nq:
        return q
    if q.size == len(robot.joint_names):
        T, _ = sensor_forward_displacement(robot, q)
        return configuration(robot, q, T)
    raise UserError(f"q: expected Pinocchio's q ({robot.model.nq} values) or the leg joints "
                    f"({len(robot.joint_names)}: {robot.joint_names}), got {q.size} values")


def _fd_reason(robot, active, guess) -> str:
    from .kinematics import forward_displacement

    r = forward_displacement(robot, active, guess)
    return r.reason or "no solution"


def build_scene(robot, q=None, poses=None, compare=None, window=None, magnify=None) -> View:
    """Build the meshcat scene of ``robot`` (a Robot or a URDF path) into a :class:`View`.

    ``q``: Pinocchio configuration (nq,) or leg joints (N,) for a still picture
    (default: the home pose). ``poses``: a measurement CSV path or (m,N) joint
    readings: an animation of their forward displacement (pose failures are
    skipped and listed). ``compare``: a second model of the same robot (e.g. the
    calibrated URDF), drawn translucent at the forward displacement of the same
    active joints, with the leg-end discrepancy per pose: a segment from each leg
    end towards the compare model's, ``magnify`` times its length (default: a
    1-2-5 factor that draws the largest about 8 % of the robot's size; mm-sized
    differences are invisible at true size). ``window``: a
    :class:`SceneRecorder` (default: a new one, no server).
    """
    import meshcat

    from .kinematics import forward_displacement_batch, home_pose
    from .robot import configuration

    robot = _as_robot(robot)
    other = _as_robot(compare) if compare is not None else None
    if other is not None:
        _check_same_joints(robot, other)
    vis = meshcat.Visualizer(window=window if window is not None else SceneRecorder())
    view = View(vis=vis, robot=robot, compare=other)
    cols = np.flatnonzero(robot.active_mask)

    # --- configurations: a list of main joints (N,) and Pinocchio qs
    if poses is not None:
        M, label = _poses_array(robot, poses)
        J, T, ok = forward_displacement_batch(robot, M[:, cols], M)
        ok = np.asarray(ok, dtype=bool)
        for i in np.flatnonzero(~ok).tolist():
            view.skipped.append((int(i), f"unreachable: {_fd_reason(robot, M[i, cols], M[i])}"))
        if other is not None:
            Jc, Tc, okc = forward_displacement_batch(other, M[:, cols], M)
            for i in np.flatnonzero(ok & ~np.asarray(okc, dtype=bool)).tolist():
                view.skipped.append((int(i), f"unreachable for {Path(other.urdf_path).name}: "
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
        from .robot import platform_pose

        view.joints = np.array([q0[np.concatenate([leg.idx_q for leg in robot.legs])]])
        view.platform_poses = np.array([platform_pose(robot, q0)])
        qs = [q0]
        qs_other = []
        if other is not None:
            Jc, Tc, okc = forward_displacement_batch(other, view.joints[:, cols], view.joints)
            if bool(okc[0]):
                qs_other = [configuration(other, Jc[0], Tc[0])]
            else:
                from .kinematics import sensor_forward_displacement

                Tfit, _ = sensor_forward_displacement(other, view.joints[0])
                qs_other = [configuration(other, view.joints[0], Tfit)]
                view.messages.append(f"{Path(other.urdf_path).name}: forward displacement failed at this "
                                     "configuration; drawn with the same joints, platform fitted to its leg ends")

    # --- nodes
    layers = [_ModelLayer(robot, ROBOT, ghost=False)]
    if other is not None:
        layers.append(_ModelLayer(other, COMPARE, ghost=True))
    for layer in layers:
        layer.load(vis)
    if other is not None:
        for i, _ in enumerate(robot.legs, start=1):
            _load_segment(vis[DISCREPANCY][f"leg{i}"], 0.2 * layers[0].marker_radius, DISCREPANCY_RGB)

    # --- the robot's extent over every frame (camera, discrepancy scale)
    boxes = [layers[0].extent(q_main) for q_main in qs]
    lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    # --- leg-end discrepancy to the compare model: true size, or magnified to be seen
    if other is not None:
        ends = [(layers[0].leg_ends(a), layers[1].leg_ends(b)) for a, b in zip(qs, qs_other)]
        view.discrepancy = np.array([np.linalg.norm(a - b, axis=1) for a, b in ends])
        view.magnify = float(magnify) if magnify is not None else _nice_magnification(
            0.08 * float(np.linalg.norm(hi - lo)), float(view.discrepancy.max()))

    # --- transforms per frame
    frames = []
    for k, q_main in enumerate(qs):
        tf = layers[0].transforms(q_main)
        if other is not None:
            tf.update(layers[1].transforms(qs_other[k]))
            a, b = ends[k]
            for i in range(len(robot.legs)):
                tf[(DISCREPANCY, f"leg{i + 1}")] = _segment(a[i], a[i] + view.magnify * (b[i] - a[i]))
        frames.append(tf)

    for path, T in frames[0].items():
        vis[path_str(path)].set_transform(T)
    if len(frames) > 1:
        anim = DiscreteAnimation()
        for k, tf in enumerate(frames):
            with anim.at_frame(vis, k) as frame:
                for path, T in tf.items():
                    _animate(frame[path_str(path)], T, _is_segment(path))
        vis.set_animation(anim, play=True, repetitions=1)
        view.animation = anim

    # --- camera: on every visual over every frame
    frame_camera(vis, lo, hi)
    return view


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
    return path[0] == DISCREPANCY or path[-1].startswith("closure")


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


def default_html_path(robot) -> Path:
    """Where a page goes when one is needed and no path was given: the temp folder."""
    return Path(tempfile.gettempdir()) / f"modular-pkm-view-{robot.name}.html"


def show(robot, q=None, poses=None, compare=None, html=None, open_browser=False, serve=False,
         echo=print, magnify=None) -> View:
    """Show ``robot`` (a Robot or a URDF path) in meshcat; returns the :class:`View`.

    * ``q``, ``poses``, ``compare``, ``magnify``: see :func:`build_scene`.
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

        with contextlib.redirect_stdout(io.StringIO()):    # meshcat prints the URL itself
            live = ViewerWindow(zmq_url=None, start_server=True, server_args=[])
        window = SceneRecorder(forward=live)
    view = build_scene(robot, q=q, poses=poses, compare=compare, window=window, magnify=magnify)
    if window is not None:
        view.url = window.web_url
    for msg in view.messages:
        say(msg)
    if view.frames:
        shown = ", ".join(str(i + 1) for i in view.frames[:12]) + (", ..." if len(view.frames) > 12 else "")
        n = len(view.frames)
        say(f"animation: {n} frame{'s' if n != 1 else ''}, one per second of player time (poses {shown})"
            + (f"; {len(view.skipped)} skipped" if view.skipped else ""))
    if view.discrepancy is not None:
        d = view.discrepancy
        say(f"leg-end discrepancy to {Path(view.compare.urdf_path).name}: max {1e3 * d.max():.3f} mm, "
            f"RMS {1e3 * np.sqrt(np.mean(d ** 2)):.3f} mm over {d.shape[0]} pose(s); "
            f"drawn {view.magnify:g}x as purple segments from the leg ends")
    if html is not None:
        view.write_html(html)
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
