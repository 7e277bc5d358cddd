"""Pictures of a robot in one call: :func:`build_scene` and :func:`show`, built on the :class:`Viewer`.

A scene is built once, in memory, by :func:`build_scene` (a
:class:`~modular_pkm.viz.viewer.Viewer` that displayed one configuration or played
the poses), and is then

* written as a self-contained static page (``viewer.write_html(path)``: the viewer's
  JavaScript and every drawing command in one file that opens offline),
* shown inline in a notebook (a Viewer displays itself as that page), or
* served by meshcat's own server on localhost (``serve=True``) for a browser.

What is drawn and how: :mod:`modular_pkm.viz.viewer` (the scene layout),
:mod:`modular_pkm.viz.model_nodes` (a model's nodes), :mod:`modular_pkm.viz.discrepancy`
(the ghost's leg-end discrepancy) and :mod:`modular_pkm.viz.hud` (the panel).
"""
from __future__ import annotations

import os
from typing import Optional, Sequence

import numpy as np

from modular_pkm.support.errors import UserError
from modular_pkm.viz.configurations import fitted_configuration
from modular_pkm.viz.recorder import SceneRecorder
from modular_pkm.viz.serving import default_html_path, has_display, open_in_browser
from modular_pkm.viz.viewer import SPEED, Viewer

__all__ = ["build_scene", "show", "default_html_path", "Viewer", "SPEED"]


def build_scene(robot, q=None, poses=None, compare=None, window: Optional[SceneRecorder] = None, magnify=None,
                speed: float = SPEED, frames: bool = False, play: bool = True, serve: bool = False,
                roles: Optional[Sequence[str]] = None, actual=None) -> Viewer:
    """The :class:`Viewer` of ``robot`` (a Robot or a URDF path) showing ``q`` or playing ``poses``.

    ``q``: Pinocchio configuration (nq,) or leg joints (N,), kept as given with the
    platform fitted to their leg ends, for a still picture (default: the home pose).
    ``poses``: a measurement CSV path or (m,N) joint readings: a looping animation of
    their forward displacement (:meth:`Viewer.play`). ``speed``: poses per second of
    playback. ``compare``: a second model of the same robot (e.g. the calibrated URDF),
    drawn as a wireframe ghost at the forward displacement of the same active joints,
    after the best similarity of its leg ends onto the robot's over all poses
    (:mod:`modular_pkm.viz.alignment`; the page can switch to the raw placement), with
    the discrepancy segments ``magnify`` times their length (default: a 1-2-5 factor
    that draws the largest about 15 % of the robot's size). ``frames``: show the legs'
    local POE joint frames. ``play``: start playing when the page opens (else at pose 1,
    paused). ``window``: a :class:`SceneRecorder` (default: a new one, no server);
    ``serve``: also serve the scene on localhost; ``actual``: a third model of the same
    robot (with ``compare``), e.g. the actual robot beside the nominal and the calibrated
    one, drawn as a violet wireframe after its own best similarity; ``roles``: what the
    page calls the model and the ghosts (default ``("model", "ghost")``, with ``actual``
    ``("nominal", "calibrated", "actual")``).
    """
    if not (np.isfinite(speed) and speed > 0):
        raise UserError(f"speed: expected a positive number of poses per second, got {speed}")
    viewer = Viewer(robot, compare, frames=frames, magnify=magnify, window=window, serve=serve, roles=roles,
                    actual=actual)
    try:
        if poses is not None:
            viewer.play(poses, speed=speed, autoplay=play)
        else:
            viewer.speed = float(speed)
            viewer.display(fitted_configuration(viewer.robot, q) if q is not None else None)
    except BaseException:
        viewer.close()
        raise
    return viewer


def show(robot, q=None, poses=None, compare=None, html=None, open_browser=False, serve=False,
         echo=print, magnify=None, speed: float = SPEED, frames: bool = False,
         roles: Optional[Sequence[str]] = None, actual=None) -> Viewer:
    """Show ``robot`` (a Robot or a URDF path) in meshcat; returns the :class:`Viewer`.

    * ``q``, ``poses``, ``compare``, ``magnify``, ``speed``, ``frames``, ``roles``, ``actual``: see :func:`build_scene`.
    * ``html``: write the self-contained static page there (opens offline).
    * ``serve``: also start meshcat's server on localhost (``viewer.url``; stop it
      with ``viewer.close()``, keep it with ``viewer.wait()``).
    * ``open_browser``: open the served URL, or else the page (written to
      ``html``, or to a temp file), in a web browser. Without a display the
      page is written and its path printed instead.
    * ``echo``: where messages go (skipped poses, files written); ``None`` for silence.

    In a notebook, end a cell with ``show(robot)``: the view displays inline.
    """
    say = echo or (lambda *_: None)
    view = build_scene(robot, q=q, poses=poses, compare=compare, magnify=magnify, speed=speed, frames=frames,
                       serve=serve, roles=roles, actual=actual)
    for msg in view.messages + view.summary():
        say(msg)
    if html is not None:
        view.write_html(html, inputs=[poses] if isinstance(poses, (str, os.PathLike)) else [])
        say(f"wrote {view.html_path}")
    if open_browser:
        _open(view, say)
    return view


def _open(view: Viewer, say):
    """Open the served URL, or else the page (written to a temp file if need be); without a display, say where it is."""
    target = view.url
    if target is None:
        if view.html_path is None:
            view.write_html(default_html_path(view.robot))
            say(f"wrote {view.html_path}")
        assert view.html_path is not None   # write_html sets it
        target = view.html_path.resolve().as_uri()
    if not has_display() or not open_in_browser(target):
        if view.html_path is None:
            view.write_html(default_html_path(view.robot))
        say(f"no display available to open a browser: the scene is in {view.html_path}"
            + (f" (and served at {view.url})" if view.url else "") + "; open it on a machine with one")
