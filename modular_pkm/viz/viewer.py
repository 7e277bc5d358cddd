"""A meshcat viewer of a robot in the shape of Pinocchio's visualizers: load once, then display and play.

``Viewer(robot)`` loads the robot's geometry into meshcat once (as Pinocchio's
``MeshcatVisualizer.loadViewerModel``); then ``display(q)`` places every node at a
configuration and ``play(qs, dt)`` records a sequence of poses as an animation that
the page plays (meshcat's player, so nothing here sleeps between frames). A second
model of the same robot (``compare=``, e.g. the calibrated URDF) is drawn as a
wireframe ghost with the leg-end discrepancy between the two. The viewer's window
is a :class:`~modular_pkm.viz.recorder.SceneRecorder`, so what the calls drew is
also a self-contained page (``static_html()``, ``write_html(path)``), shown inline
in a notebook, and, with ``serve=True``, sent live to meshcat's server on localhost.

Scene layout (meshcat paths under ``/meshcat``)::

    robot/links/<link>            one node per URDF link with visual geometry; its
                                  transform is the link frame in the base frame B
    robot/links/<link>/<visual>   the link's visual (box, cylinder, sphere) with the
                                  URDF colour and its <visual><origin>; the platform translucent
    robot/markers/end<i>          the spherical joint centre of leg i (its leg end), leg colour
    robot/markers/anchor<i>       platform anchor i (the loop's other side), a wire sphere
    robot/markers/closure<i>      a segment leg end -> anchor (zero length when closed)
    frames/leg<i>/j<k>            the local POE joint frames (hidden unless ``frames=True``)
    compare/...                   the ghost (``compare=``): a cyan wireframe, without the base;
                                  the node ``compare`` carries the gauge similarity
    actual/...                    a second ghost (``actual=``, e.g. the actual robot beside nominal
                                  and calibrated): a violet wireframe, its own gauge on ``actual``
    discrepancy/leg<i>            segment from leg end i towards the aligned ghost's, magnified
    discrepancy_raw/leg<i>        the same towards the ghost as placed (hidden; the panel switches)

The page carries a heads-up panel (:mod:`modular_pkm.viz.hud`) naming the files, the
colours and the magnification, with the current pose number and its discrepancy,
play/pause, speed and looping. The camera is framed on the robot at the first
``display``/``play`` (meshcat's default camera sits 3 m away, which shows a one-metre
robot as a speck) so that every visual's outline in every pose is in view, and again
whenever later poses reach beyond that box; :meth:`Viewer.frame_camera` aims it again.
"""
from __future__ import annotations

import html as _html
import os
from pathlib import Path
from typing import Any, Optional, Sequence

import meshcat
import numpy as np
from meshcat.animation import Animation

from modular_pkm.io.inputs import read_text
from modular_pkm.io.measurements import is_planned
from modular_pkm.io.outputs import joined
from modular_pkm.io.sidecar import sidecar_path
from modular_pkm.kinematics import home_pose
from modular_pkm.model.robot import configuration
from modular_pkm.support.errors import UserError
from modular_pkm.viz.alignment import scale_is_free
from modular_pkm.viz.configurations import Solved, as_robot, check_same_joints, file_name, pose_rows, solve_poses, solve_still
from modular_pkm.viz.discrepancy import auto_magnification, discrepancy_sentence, leg_end_discrepancy
from modular_pkm.viz.hud import hud_data, hud_html
from modular_pkm.viz.model_nodes import ACTUAL_RGBA, FRAMES, ModelNodes, frame_camera, leg_rgb, load_frames, load_segment, segment
from modular_pkm.viz.recorder import HUD_SLOT, KEYS_PER_SECOND, DiscreteAnimation, SceneRecorder, key_frame
from modular_pkm.viz.serving import MeshcatServer, start_server

__all__ = ["Viewer", "SPEED", "ROBOT", "COMPARE", "ACTUAL", "DISCREPANCY", "DISCREPANCY_RAW"]

#: meshcat paths of the two models and of the discrepancy segments
ROBOT, COMPARE, DISCREPANCY, DISCREPANCY_RAW = "robot", "compare", "discrepancy", "discrepancy_raw"
#: meshcat path of the second compared model (``actual=``)
ACTUAL = "actual"
#: poses per second of playback (the player's time, rounded, is the pose number; the panel's speed control and meshcat's
#: own time-scale field are one control)
SPEED = 2.0


class Viewer:
    """``robot`` (a Robot or a URDF path) in meshcat, its geometry loaded once.

    ``compare``: a second model of the same robot, drawn as a wireframe ghost; ``actual``: a third
    one (with ``compare``), drawn as a wireframe of another colour, e.g. the actual robot beside the
    nominal and the calibrated model; ``roles``: what the page calls the model and the ghosts (default
    ``("model", "ghost")``, with ``actual`` ``("nominal", "calibrated", "actual")``); ``frames``: show the
    legs' local POE joint frames; ``magnify``: the factor the discrepancy segments are
    drawn with (default: chosen per ``display``/``play``); ``window``: a
    :class:`~modular_pkm.viz.recorder.SceneRecorder` (default: a new one); ``serve``:
    also start meshcat's server on localhost (``url``; ``wait()``, ``close()``).

    After each ``display``/``play`` the viewer holds what it shows: ``frames`` (the pose
    numbers in the animation, also its key times; ``[]`` for a still picture),
    ``skipped`` (pose number, reason), ``n_poses``, ``joints`` (n,N) and ``platform_poses``
    (n,4,4), ``discrepancy`` (n,k) the raw leg-end distance (m) to the ghost,
    ``discrepancy_gauge_free`` the same after the best similarity ``gauge`` (with scale iff
    ``scale_free``), ``magnify``, ``animation`` and ``messages``; with ``actual``,
    ``actual_discrepancy`` (a :class:`~modular_pkm.viz.discrepancy.Discrepancy` to the model; the
    segments and the panel's figures are the first ghost's).
    """

    def __init__(self, robot, compare=None, *, frames: bool = False, magnify: Optional[float] = None,
                 window: Optional[SceneRecorder] = None, serve: bool = False,
                 roles: Optional[Sequence[str]] = None, actual=None):
        self.robot = as_robot(robot)
        if actual is not None and compare is None:
            raise UserError("actual: a third model needs a second one (compare=) to stand beside")
        self.compare = as_robot(compare) if compare is not None else None
        self.actual = as_robot(actual) if actual is not None else None
        for other in (self.compare, self.actual):
            if other is not None:
                check_same_joints(self.robot, other)
        if magnify is not None and not (np.isfinite(magnify) and magnify > 0):
            raise UserError(f"magnify: expected a positive factor, got {magnify}")
        if serve and window is not None:
            raise ValueError("Viewer: give a window or serve=True, not both")
        if roles is None:
            roles = ("nominal", "calibrated", "actual") if self.actual is not None else ("model", "ghost")
        roles = tuple(str(r) for r in roles)
        if len(roles) < 2 or (self.actual is not None and len(roles) == 2):
            roles = roles + ("model", "ghost", "actual")[len(roles):]
        self.roles: tuple[str, ...] = roles
        self.fixed_magnify = None if magnify is None else float(magnify)
        self.show_frames = bool(frames)
        self.compare_label, self.actual_label = self._label(self.compare), self._label(self.actual)
        self.server: Optional[MeshcatServer] = start_server() if serve else None
        self.url: Optional[str] = self.server.web_url if self.server else getattr(window, "web_url", None)
        self.html_path: Optional[Path] = None
        self.height = 480                   # px of the inline view in a notebook
        self.speed = SPEED
        self.animation: Optional[DiscreteAnimation] = None
        self._clear_record()
        self._camera_framed: Optional[tuple[np.ndarray, np.ndarray]] = None     # the box the camera is aimed at
        try:
            forward = self.server.window() if self.server else None
            self.vis = meshcat.Visualizer(window=window if window is not None else SceneRecorder(forward=forward))
            self.load_viewer_model()
        except BaseException:
            self.close()
            raise

    def _label(self, other) -> Optional[str]:
        """How the page names a compared model derived in memory from the model's file (e.g.
        ``CalibrationResult.robot``, ``Simulation.actual``); None: by its own file."""
        if other is not None and other is not self.robot and file_name(other) == file_name(self.robot) \
                and getattr(other, "urdf_path", None) == getattr(self.robot, "urdf_path", None):
            return f"{other.urdf_path} (a model derived in memory)"
        return None

    def _clear_record(self) -> None:
        self.frames: list[int] = []
        self.skipped: list[tuple[int, str]] = []
        self.messages: list[str] = []
        self.n_poses = 1
        self.poses_label: Optional[str] = None
        self.poses_planned = False
        self.joints: Optional[np.ndarray] = None
        self.platform_poses: Optional[np.ndarray] = None
        self.discrepancy: Optional[np.ndarray] = None
        self.discrepancy_gauge_free: Optional[np.ndarray] = None
        self.gauge: Any = None
        self.actual_discrepancy: Any = None
        self.scale_free: Optional[bool] = None
        self.magnify: Optional[float] = None
        self._inputs: list = []

    # ------------------------------------------------------------ loading (once)

    def load_viewer_model(self):
        """Send every object to meshcat: the model's and the ghost's geometry and markers, the
        discrepancy segments and the joint-frame triads (sized from the robot at its home pose).
        Called by ``__init__``; ``display`` and ``play`` only send transforms."""
        self.nodes = [ModelNodes(self.robot, ROBOT, ghost=False)]
        if self.compare is not None:
            self.nodes.append(ModelNodes(self.compare, COMPARE, ghost=True))
        if self.actual is not None:
            self.nodes.append(ModelNodes(self.actual, ACTUAL, ghost=True, rgba=ACTUAL_RGBA))
        for model in self.nodes:
            model.load(self.vis)
        r = self.nodes[0].marker_radius
        if self.compare is not None:
            for i, _ in enumerate(self.robot.legs, start=1):
                load_segment(self.vis[DISCREPANCY][f"leg{i}"], 0.45 * r, leg_rgb(i - 1))
                load_segment(self.vis[DISCREPANCY_RAW][f"leg{i}"], 0.45 * r, leg_rgb(i - 1))
            self.vis[DISCREPANCY_RAW].set_property("visible", False)
        T0, J0 = home_pose(self.robot)
        q0 = configuration(self.robot, J0, T0)
        self._extent = self.nodes[0].extent(q0)
        self._outline = self.nodes[0].outline(q0)
        load_frames(self.vis, self.robot, 0.06 * float(np.linalg.norm(self._extent[1] - self._extent[0])))
        self.display_frames(self.show_frames)

    def display_frames(self, visible: bool):
        """Show or hide the legs' local POE joint frames (the page can toggle them too)."""
        self.show_frames = bool(visible)
        self.vis[FRAMES].set_property("visible", self.show_frames)

    # ------------------------------------------------------------ display and play

    def display(self, q=None) -> Viewer:
        """Show one configuration (a still picture); returns the viewer.

        ``q``: None (the working mode's home pose), Pinocchio's q (nq,), or a full joint
        vector (N,) in ``robot.joint_names`` order, the platform placed by the forward
        displacement of its active joints (the vector is the guess). The ghost is placed
        by its own forward displacement of the same active joints.
        """
        self._show(solve_still(self.robot, self.ghosts, q), n_poses=1, label=None, autoplay=False, still=True)
        return self

    def play(self, qs, dt: Optional[float] = None, *, speed: Optional[float] = None,
             autoplay: bool = True) -> Viewer:
        """Record the poses ``qs`` as an animation, one frame per pose; returns the viewer.

        ``qs``: rows of joint readings (m,N), of Pinocchio configurations (m,nq), or a
        measurement CSV path. The player's time is the pose number (pose k, 1-based, shows
        from time k - 1/2 to k + 1/2, pose 1 from 0); a pose whose forward displacement fails is skipped, named in
        ``messages`` and marked in the page, the previous pose held in its slot. ``dt``:
        seconds per pose, or ``speed``: poses per second (default ``SPEED``); ``autoplay``:
        start playing when the page opens (else paused at pose 1).
        """
        per_second = _speed(dt, speed)
        M, label = pose_rows(self.robot, qs)
        solved = solve_poses(self.robot, self.ghosts, M, label)
        self.speed = per_second                 # only once the poses are good: a refused call changes nothing
        from_file = isinstance(qs, (str, os.PathLike))
        self._show(solved, n_poses=len(M), label=label, autoplay=autoplay, still=False,
                   inputs=[qs] if from_file else [], planned=from_file and is_planned(read_text(qs)))
        return self

    def _show(self, solved: Solved, n_poses: int, label: Optional[str], autoplay: bool, still: bool,
              inputs: Sequence = (), planned: bool = False):
        """Draw ``solved`` (the first pose as the nodes' transforms, all of them as an animation
        if there are several) and keep it as what the viewer shows."""
        self._clear_record()
        self.frames = [] if still else list(solved.rows)
        self._inputs = list(inputs)
        self.skipped, self.messages = list(solved.skipped), list(solved.messages)
        self.n_poses, self.poses_label, self.poses_planned = n_poses, label, planned
        self.joints, self.platform_poses = solved.joints, solved.platform_poses
        boxes = [self.nodes[0].extent(q) for q in solved.qs]
        lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
        self._extent = (lo, hi)
        self._outline = np.vstack([self.nodes[0].outline(q) for q in solved.qs])
        keyframes = [self.nodes[0].transforms(q) for q in solved.qs]
        if self.compare is not None:
            self._add_ghost(keyframes, solved, size=float(np.linalg.norm(hi - lo)))
        for path, T in keyframes[0].items():
            self.vis["/".join(path)].set_transform(T)
        if n_poses > 1:
            self._animate(keyframes, solved.rows + [n_poses], autoplay)
        elif self.animation is not None:              # a still after an animation: stop the player
            self.vis.set_animation(Animation(), play=False)
            self.animation = None
        framed = self._camera_framed
        if not framed or np.any(lo < framed[0] - 1e-9) or np.any(hi > framed[1] + 1e-9):
            self.frame_camera()          # the first picture, or poses that reach beyond the framed box
        self._refresh_served_page()

    def _add_ghost(self, keyframes: list[dict], solved: Solved, size: float):
        """The ghost's transforms and the discrepancy segments into ``keyframes``; the gauge on the ghost's node."""
        A = np.array([self.nodes[0].leg_ends(q) for q in solved.qs])
        B = np.array([self.nodes[1].leg_ends(q) for q in solved.qs_ghosts[0]])
        d = leg_end_discrepancy(A, B, scale_free=scale_is_free(self.robot))
        self.discrepancy, self.discrepancy_gauge_free = d.raw, d.gauge_free
        self.gauge, self.scale_free = d.gauge, d.scale_free
        self.magnify = (self.fixed_magnify if self.fixed_magnify is not None
                        else auto_magnification(float(d.gauge_free.max()), size, self.nodes[0].marker_radius))
        self.vis[COMPARE].set_transform(d.gauge.matrix)
        if self.actual is not None:      # its own best similarity onto the model, on its node
            C = np.array([self.nodes[2].leg_ends(q) for q in solved.qs_ghosts[1]])
            self.actual_discrepancy = leg_end_discrepancy(A, C, scale_free=d.scale_free)
            self.vis[ACTUAL].set_transform(self.actual_discrepancy.gauge.matrix)
        for k, tf in enumerate(keyframes):
            for nodes, qs in zip(self.nodes[1:], solved.qs_ghosts):
                tf.update(nodes.transforms(qs[k]))
            for i in range(len(self.robot.legs)):
                a = A[k, i]
                tf[(DISCREPANCY, f"leg{i + 1}")] = segment(a, a + self.magnify * (d.aligned[k, i] - a))
                tf[(DISCREPANCY_RAW, f"leg{i + 1}")] = segment(a, a + self.magnify * (B[k, i] - a))

    def _animate(self, keyframes: list[dict], rows: list[int], autoplay: bool):
        """One discrete key per shown pose (0-based ``rows``; the last entry is ``n_poses``, a closing
        key that gives the last pose its full slot when looping): pose p = row + 1 is shown for
        player times [p - 1/2, p + 1/2), so the player's time rounded is the pose number (pose 1
        also from 0); a skipped pose leaves a gap, the previous one held."""
        anim = DiscreteAnimation(fps=KEYS_PER_SECOND)
        for row, tf in zip(rows, keyframes + keyframes[-1:]):
            with anim.at_frame(self.vis, key_frame(row)) as frame:
                for path, T in tf.items():
                    _animate_node(frame["/".join(path)], T, _is_segment(path))
        self.vis.set_animation(anim, play=bool(autoplay), repetitions=float("inf"))
        self.animation = anim

    def frame_camera(self):
        """Aim meshcat's camera at the robot as shown now: every visual's outline over every frame in view."""
        frame_camera(self.vis, self._outline)
        self._camera_framed = (self._extent[0].copy(), self._extent[1].copy())

    # ------------------------------------------------------------ the page

    @property
    def ghosts(self) -> list:
        """The compared models, in order: ``compare`` then ``actual`` (those given)."""
        return [r for r in (self.compare, self.actual) if r is not None]

    @property
    def recorder(self) -> SceneRecorder:
        return self.vis.window

    def static_html(self) -> str:
        """The self-contained page: meshcat's viewer, the scene as drawn and the heads-up panel."""
        return self.vis.static_html().replace(HUD_SLOT, hud_html(hud_data(self)), 1)

    def write_html(self, path, out=None, inputs=()) -> Path:
        """Write the static page to ``path`` (atomically, or as part of the OutputSet ``out``);
        refused if ``path`` is one of the files the scene was built from (or ``inputs``)."""
        path = Path(path)
        robots = [self.robot] + self.ghosts
        inputs = [p for r in robots for p in (r.urdf_path, sidecar_path(r.urdf_path))] + self._inputs + list(inputs)
        with joined(out, inputs) as o:
            o.write_text(path, self.static_html())
        self.html_path = path
        return path

    def _repr_html_(self) -> str:
        doc = _html.escape(self.static_html(), quote=True)
        return (f'<div style="height: {self.height}px; width: 100%; resize: both; overflow: hidden">'
                f'<iframe srcdoc="{doc}" style="width: 100%; height: 100%; border: none"></iframe></div>')

    def _refresh_served_page(self):
        if self.server is not None:
            self.server.write_page(hud_html(hud_data(self)))

    def summary(self) -> list[str]:
        """What the page shows, in words (the CLI prints these lines)."""
        out = []
        if self.frames:
            shown = ", ".join(str(i + 1) for i in self.frames[:12]) + (", ..." if len(self.frames) > 12 else "")
            n = len(self.frames)
            out.append(f"animation: {n} frame{'s' if n != 1 else ''} of {self.n_poses} poses, looping at "
                       f"{self.speed:g} poses/s, the player's time (rounded) is the pose number (poses {shown})"
                       + (f"; {len(self.skipped)} skipped, marked in the page" if self.skipped else ""))
        if self.discrepancy is not None:
            out.append(discrepancy_sentence(self))
        if self.actual_discrepancy is not None:
            out.append(discrepancy_sentence(self, self.actual_discrepancy, self.actual))
        return out

    def __repr__(self) -> str:
        parts = [f"{len(self.frames)} frames, {len(self.skipped)} skipped" if self.frames else "still"]
        if self.compare is not None:
            parts.append(f"compare {file_name(self.compare)}")
        if self.actual is not None:
            parts.append(f"actual {file_name(self.actual)}")
        if self.html_path is not None:
            parts.append(f"html {self.html_path}")
        if self.url is not None:
            parts.append(f"served at {self.url}")
        return f"<Viewer of {self.robot.name}: {', '.join(parts)}>"

    # ------------------------------------------------------------ serving

    def wait(self, seconds: float | None = None):
        """Keep the server (``serve=True``) running for ``seconds``, or until Ctrl-C if None."""
        if self.server is not None:
            self.server.wait(seconds)

    def close(self):
        """Stop the meshcat server this viewer started (if any)."""
        if getattr(self, "server", None) is not None:
            self.server.stop()


def _speed(dt, speed) -> float:
    """Poses per second from ``dt`` (seconds per pose) or ``speed`` (default ``SPEED``)."""
    if dt is not None and speed is not None:
        raise ValueError("play: give dt (seconds per pose) or speed (poses per second), not both")
    if dt is not None:
        if not (np.isfinite(dt) and dt > 0):
            raise UserError(f"dt: expected a positive number of seconds per pose, got {dt}")
        return 1.0 / float(dt)
    speed = SPEED if speed is None else speed
    if not (np.isfinite(speed) and speed > 0):
        raise UserError(f"speed: expected a positive number of poses per second, got {speed}")
    return float(speed)


def _is_segment(path: tuple) -> bool:
    return path[0] in (DISCREPANCY, DISCREPANCY_RAW) or path[-1].startswith("closure")


def _animate_node(frame, T, scaled: bool):
    """A 4x4 ``T`` = [R diag(s), p] into an animation frame: position, quaternion, and scale if ``scaled``."""
    S = np.linalg.norm(T[:3, :3], axis=0)
    R = np.eye(4)
    R[:3, :3] = T[:3, :3] / S
    R[:3, 3] = T[:3, 3]
    frame.set_transform(R)
    if scaled:
        frame.set_property("scale", "vector3", [float(s) for s in S])
