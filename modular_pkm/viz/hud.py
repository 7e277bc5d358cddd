"""The heads-up panel over a meshcat page: what is shown, in which colours, and the current pose.

One HTML fragment (a ``<div>``, a ``<style>`` and a ``<script>``) that goes into
the static page and the served page alike. It names the model, the ghost and the
poses files, the magnification and the colours, and shows the current pose
number with its leg-end discrepancy (after removing the gauge motion, and raw),
with play/pause, a speed control, looping, and toggles for the joint frames, the
ghost and the gauge alignment. It reads the player's time from meshcat's
``viewer.animator`` and changes nodes through ``viewer.scene_tree``.

Every string comes from files (names, paths, reasons) and is untrusted: the data
travel as JSON inside a ``<script type="application/json">`` (``<`` escaped, so
nothing can close the script early) and the panel sets them with ``textContent``
only, never as HTML.
"""
from __future__ import annotations

import json
from typing import Any

from modular_pkm.viz.model_nodes import ACTUAL_RGBA, CAMERA_ASPECT, GHOST_RGBA, MODEL_RGB, PLATFORM_OPACITY, leg_rgb

__all__ = ["hud_html", "hud_data", "css_rgb"]


def css_rgb(rgb) -> str:
    """``(r, g, b)`` in 0..1 -> ``'rgb(R, G, B)'``."""
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return f"rgb({r}, {g}, {b})"


def _json_for_script(data: dict) -> str:
    """JSON that is safe inside a <script> element: no '<', '>' or '&' characters left."""
    text = json.dumps(data, allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def hud_html(data: dict) -> str:
    """The panel for ``data`` (see :func:`hud_data` for the keys)."""
    return _TEMPLATE.replace("@DATA@", _json_for_script(data))


def _slots(view) -> list[dict]:
    """One entry per pose number: its discrepancy (mm) if shown, else why it was skipped and which pose is held."""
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
    return slots


def _note(view) -> str:
    note = ("Per leg: ball = leg end, wire sphere = its platform anchor"
            + (", bar = its discrepancy" if view.compare is not None else "")
            + ", all drawn on top of the parts. Joint frames: x red, y green, z blue, each named after its "
            "joint (the joints of one point share a name label); the long axes "
            "at the base centre are the base frame B.")
    if view.compare is not None:
        what = "rigid motion and scale" if view.scale_free else "rigid motion"
        ghost = f"The {view.roles[1]} model" if getattr(view, "actual", None) is not None else "The ghost"
        note = (f"{ghost} is moved by the best {what} of its leg ends onto the model's (the gauge "
                "leg-end distances cannot see); untick 'remove gauge motion' for the raw placement. " + note)
    if getattr(view, "actual", None) is not None:
        roles = view.roles
        note = (f"The {roles[2]} model (violet wireframe) is moved by its own best {what} onto the {roles[0]} one; "
                f"the bars and figures are the {roles[1]} model's (cyan wireframe). " + note)
    return note


def hud_data(view) -> dict:
    """The heads-up panel's data for ``view`` (a :class:`~modular_pkm.viz.viewer.Viewer`): files,
    magnification, colours and one entry per pose slot."""
    k = len(view.robot.legs)
    leg_colors = [css_rgb(leg_rgb(i)) for i in range(k)]
    legend = [{"color": css_rgb(MODEL_RGB), "label": "model (solid, URDF colours)"}]
    legend += [{"color": leg_colors[i], "label": f"leg {i + 1}"} for i in range(k)]
    legend.append({"color": css_rgb((0.2, 0.6, 0.3)), "label": f"platform ({PLATFORM_OPACITY:.0%} opaque)"})
    if view.compare is not None:
        legend.append({"color": css_rgb(GHOST_RGBA), "label": "ghost (wireframe, no base)"})
    model = getattr(view.robot, "urdf_path", None)
    roles: tuple[str, ...] = tuple(getattr(view, "roles", None) or ("model", "ghost"))
    actual = getattr(view, "actual", None)
    if view.compare is not None:
        legend[-1]["label"] = f"{roles[1]} (ghost: {'cyan ' if actual is not None else ''}wireframe, no base)"
    if actual is not None:
        legend[0]["label"] = f"{roles[0]} (solid, URDF colours)"
        legend.append({"color": css_rgb(ACTUAL_RGBA), "label": f"{roles[2]} (ghost: violet wireframe, no base)"})
    return {
        "roles": list(roles),
        "model": str(model) if model is not None else view.robot.name,
        "planned": bool(getattr(view, "poses_planned", False)),
        "ghost": (str(view.compare_label or getattr(view.compare, "urdf_path", None) or view.compare.name)
                  if view.compare is not None else None),
        "actual": (str(view.actual_label or getattr(actual, "urdf_path", None) or actual.name)
                   if actual is not None else None),
        "actual_gauge_matrix": ([float(x) for x in view.actual_discrepancy.gauge.matrix.T.ravel()]
                                if getattr(view, "actual_discrepancy", None) is not None else None),
        "poses": view.poses_label,
        "n_poses": int(view.n_poses),
        "speed": float(view.speed),
        "magnify": float(view.magnify) if view.magnify is not None else None,
        "frames": bool(view.show_frames),
        "camera_aspect": float(CAMERA_ASPECT),
        "leg_colors": leg_colors,
        "legend": legend,
        "note": _note(view),
        "slots": _slots(view),
        "gauge_matrix": ([float(x) for x in view.gauge.matrix.T.ravel()] if view.gauge is not None else None),
    }


_TEMPLATE = r"""
<div id="pkm-hud" role="region" aria-label="legend">
  <div id="pkm-title"></div>
  <div id="pkm-files"></div>
  <div id="pkm-pose"></div>
  <div id="pkm-error"></div>
  <div id="pkm-controls"></div>
  <div id="pkm-toggles"></div>
  <div id="pkm-legend"></div>
  <div id="pkm-note"></div>
</div>
<style>
  #pkm-hud { position: fixed; left: 6px; top: 6px; max-width: 290px; max-height: calc(100vh - 12px);
             overflow-y: auto; z-index: 10;
             background: rgba(20, 22, 28, 0.78); color: #f2f2f2; border-radius: 6px;
             font: 11px/1.4 system-ui, sans-serif; padding: 6px 8px; }
  #pkm-hud b { font-weight: 600; }
  #pkm-title { font-size: 12px; font-weight: 600; overflow-wrap: anywhere; }
  #pkm-files div { overflow-wrap: anywhere; }
  #pkm-hud .nb { white-space: nowrap; }
  #pkm-hint { color: #9fc3ff; font-weight: 400; font-size: 10px; }
  #pkm-hud.small { max-width: 210px; font-size: 10px; }
  #pkm-pose { font-size: 12px; font-weight: 600; margin-top: 3px; }
  #pkm-hud .sw { display: inline-block; width: 10px; height: 10px; border-radius: 2px;
                 margin: 0 3px -1px 6px; border: 1px solid #000; }
  #pkm-hud .skipped { color: #ffb3b3; }
  #pkm-hud button, #pkm-hud select { font: inherit; margin-right: 6px; }
  #pkm-hud label { margin-right: 10px; white-space: nowrap; }
  #pkm-controls, #pkm-toggles, #pkm-legend { margin-top: 4px; }
  #pkm-note { margin-top: 4px; color: #c9c9c9; }
  #pkm-title { cursor: pointer; }
  #pkm-hud.collapsed #pkm-files, #pkm-hud.collapsed #pkm-toggles, #pkm-hud.collapsed #pkm-legend,
  #pkm-hud.collapsed #pkm-note { display: none; }
</style>
<script type="application/json" id="pkm-hud-data">@DATA@</script>
<script>
(function () {
  var D = JSON.parse(document.getElementById("pkm-hud-data").textContent);
  var state = {speed: D.speed, loop: true, aligned: true, mixer: null};
  function el(tag, text, cls) {
    var e = document.createElement(tag);
    if (text !== undefined && text !== null) e.textContent = text;
    if (cls) e.className = cls;
    return e;
  }
  function swatch(color) { var s = el("span", null, "sw"); s.style.background = color; return s; }
  function node(path) {
    return (typeof viewer === "undefined") ? null : viewer.scene_tree.find(path);
  }
  function setVisible(path, on) {
    var n = node(path);
    if (n) { n.object.visible = on; viewer.set_dirty(); }
  }
  function fmt(mm) {
    if (mm === null || mm === undefined) return "-";
    return (Math.abs(mm) < 0.1) ? (1000 * mm).toFixed(2) + "\u00a0\u00b5m" : mm.toFixed(3) + "\u00a0mm";
  }

  var hud = document.getElementById("pkm-hud"), title = document.getElementById("pkm-title");
  var hint = el("span"); hint.id = "pkm-hint";
  title.appendChild(document.createTextNode(D.roles[0] + ": " + D.model + " "));
  title.appendChild(hint);
  title.title = "click to show or hide the details";
  function setCollapsed(on) {
    hud.classList.toggle("collapsed", on);
    hint.textContent = on ? "\u25b8 details (click)" : "\u25be hide details";
  }
  title.addEventListener("click", function () { setCollapsed(!hud.classList.contains("collapsed")); });
  if (window.innerWidth < 700) hud.classList.add("small");
  setCollapsed(window.innerHeight < 500);     // a small inline view (a notebook: 480 px) starts collapsed
  var files = document.getElementById("pkm-files");
  if (D.ghost) files.appendChild(el("div", D.roles[1] + (D.actual ? " (cyan ghost): " : " (ghost): ") + D.ghost));
  if (D.actual) files.appendChild(el("div", D.roles[2] + " (violet ghost): " + D.actual));
  if (D.poses) {
    var what = D.planned ? " planned poses: passive joints predicted, not measured" : " poses";
    files.appendChild(el("div", "poses: " + D.poses + " (" + D.n_poses + "\u00a0" + what.slice(1) + ")"));
  }
  if (D.ghost) files.appendChild(el("div", "discrepancy segments drawn " + D.magnify + "\u00d7 their length"));

  var controls = document.getElementById("pkm-controls");
  var toggles = document.getElementById("pkm-toggles");
  function checkbox(parent, label, on, onchange) {
    var l = el("label"); var c = el("input"); c.type = "checkbox"; c.checked = on;
    c.addEventListener("change", function () { onchange(c.checked); });
    l.appendChild(c); l.appendChild(document.createTextNode(" " + label)); parent.appendChild(l);
    return c;
  }
  if (D.n_poses > 1) {
    var play = el("button", "pause"); play.id = "pkm-play";
    play.addEventListener("click", function () {
      if (viewer.animator.playing) { viewer.animator.pause(); } else { viewer.animator.play(); }
    });
    controls.appendChild(play);
    var sel = el("select"); sel.id = "pkm-speed";
    [0.25, 0.5, 1, 2, 5, 10, 20].concat([D.speed]).filter(function (v, i, a) { return a.indexOf(v) === i; })
      .sort(function (a, b) { return a - b; }).forEach(function (v) {
        var o = el("option", v + "\u00a0poses/s"); o.value = v; if (v === D.speed) o.selected = true; sel.appendChild(o);
      });
    sel.addEventListener("change", function () { setSpeed(parseFloat(sel.value)); });
    controls.appendChild(document.createTextNode("speed "));
    controls.appendChild(sel);
    checkbox(controls, "loop", true, function (on) {
      state.loop = on;
      viewer.animator.actions.forEach(function (a) { a.setLoop(on ? 2201 : 2200, on ? Infinity : 1); });
    });
  }
  checkbox(toggles, "joint frames (local POE)", D.frames, function (on) { setVisible(["meshcat", "frames"], on); });
  if (D.ghost) {
    checkbox(toggles, D.actual ? D.roles[1] : "ghost", true, function (on) { setVisible(["meshcat", "compare"], on); });
    if (D.actual) checkbox(toggles, D.roles[2], true, function (on) { setVisible(["meshcat", "actual"], on); });
    checkbox(toggles, "remove gauge motion", true, function (on) {
      state.aligned = on;
      var n = node(["meshcat", "compare"]);
      if (n) n.set_transform(on ? D.gauge_matrix : [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]);
      var m = D.actual_gauge_matrix && node(["meshcat", "actual"]);
      if (m) m.set_transform(on ? D.actual_gauge_matrix : [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]);
      setVisible(["meshcat", "discrepancy"], on);
      setVisible(["meshcat", "discrepancy_raw"], !on);
      update(true);
    });
  }

  var legend = document.getElementById("pkm-legend");
  D.legend.forEach(function (item) {
    var chip = el("span"); chip.style.whiteSpace = "nowrap";
    chip.appendChild(swatch(item.color)); chip.appendChild(document.createTextNode(item.label));
    legend.appendChild(chip); legend.appendChild(document.createTextNode(" "));
  });
  document.getElementById("pkm-note").textContent = D.note;

  // one speed: the panel's select and meshcat's own "timeScale" field drive the same mixer.timeScale
  function timeScaleField() {
    var f = viewer.animator.folder.__folders && viewer.animator.folder.__folders["default"];
    return f ? f.__controllers.filter(function (c) { return c.property === "timeScale"; })[0] : null;
  }
  function showSpeed() {
    var sel = document.getElementById("pkm-speed");
    if (sel) {
      if (!Array.prototype.some.call(sel.options, function (o) { return parseFloat(o.value) === state.speed; })) {
        var o = el("option", state.speed + "\u00a0poses/s"); o.value = state.speed; sel.appendChild(o);
      }
      sel.value = String(Array.prototype.filter.call(sel.options,
        function (o) { return parseFloat(o.value) === state.speed; })[0].value);
    }
    var c = timeScaleField(); if (c) c.updateDisplay();
  }
  function setSpeed(v) {
    state.speed = v;
    if (typeof viewer !== "undefined" && viewer.animator) viewer.animator.mixer.timeScale = v;
    showSpeed();
  }
  function follow(a) {
    if (a.mixer !== state.mixer) {          // a new player (the page loaded its animation): our speed
      state.mixer = a.mixer; a.mixer.timeScale = state.speed; showSpeed();
    } else if (a.mixer.timeScale !== state.speed) {    // typed into meshcat's field: adopted, not undone
      state.speed = a.mixer.timeScale; showSpeed();
    }
  }
  // leg-end markers drawn after the translucent platform, so it does not tint them
  var markersDrawnLast = false;
  function markersOnTop() {
    var n = node(["meshcat", "robot", "markers"]);
    if (!n || !n.object.children.length) return;
    n.object.traverse(function (o) { o.renderOrder = 10; });
    var f = node(["meshcat", "frames"]);       // the joint frames' bars too (their labels carry their own order)
    if (f) f.object.traverse(function (o) { if (!o.isSprite) o.renderOrder = 10; });
    markersDrawnLast = true; viewer.set_dirty();
  }

  // The robot is framed (Python's camera_distance) inside a centred box D.camera_aspect x the view's
  // height. The expanded panel covers the left of the view, so the picture is shifted right, to the
  // middle of the part the panel leaves free, and zoomed out if that part is narrower than the box:
  // three.js's view offset, centre x_c = (W + left) / 2, zoom-out s; the orbit controls are untouched.
  var framedFor = "";
  function clearOfPanel() {
    if (typeof viewer === "undefined" || !viewer.camera || !viewer.camera.setViewOffset) return;
    if (hud.style.display === "none") return;             // hidden for a moment (a screenshot): keep the framing
    var canvas = viewer.renderer.domElement, c = canvas.getBoundingClientRect(), r = hud.getBoundingClientRect();
    var W = c.width, H = c.height, left = Math.max(0, r.right - c.left + 6);
    var key = [W, H, left].join(",");
    if (key === framedFor && viewer.camera.view) return;
    framedFor = key;
    var cam = viewer.camera, free = W - left;
    if (!(W > 0 && H > 0) || left <= 6 || r.width === 0 || free < 0.4 * W) {
      cam.clearViewOffset();          // no panel, or one too wide to frame beside (it is collapsed then)
    } else {
      var s = Math.max(1, D.camera_aspect * H / free), xc = (W + left) / 2;
      cam.setViewOffset(W, H, 0.5 * W - s * xc, 0.5 * H * (1 - s), s * W, s * H);
    }
    viewer.set_dirty();
  }

  var pose = document.getElementById("pkm-pose"), error = document.getElementById("pkm-error");
  var shown = -1;
  function update(force) {
    var slot = 0;
    if (!markersDrawnLast && typeof viewer !== "undefined") markersOnTop();
    clearOfPanel();
    if (D.n_poses > 1 && typeof viewer !== "undefined" && viewer.animator) {
      var a = viewer.animator;
      follow(a);
      // pose k is shown for player times [k - 1/2, k + 1/2): the time rounded is the pose number
      slot = Math.max(0, Math.min(D.n_poses - 1, Math.round(a.time) - 1));
      var btn = document.getElementById("pkm-play");
      if (btn) btn.textContent = a.playing ? "pause" : "play";
    }
    if (slot === shown && !force) return;
    shown = slot;
    var s = D.slots[slot];
    pose.textContent = (D.n_poses > 1) ? "pose " + s.pose + " of " + D.n_poses : "still picture";
    pose.className = s.skipped ? "skipped" : "";
    while (error.firstChild) error.removeChild(error.firstChild);
    if (s.skipped) {
      error.appendChild(el("div", "skipped: " + s.skipped + " (showing pose " + s.held + ")", "skipped"));
      return;
    }
    if (!D.ghost) return;
    var vals = state.aligned ? s.gauge_mm : s.raw_mm;
    error.appendChild(el("div", state.aligned ? "leg-end discrepancy, gauge motion removed:"
                                               : "leg-end discrepancy, raw placement:"));
    var row = el("div");
    vals.forEach(function (v, i) {
      var chip = el("span", null, "nb");
      chip.appendChild(swatch(D.leg_colors[i % D.leg_colors.length]));
      chip.appendChild(document.createTextNode("leg\u00a0" + (i + 1) + "\u00a0" + fmt(v) + " "));
      row.appendChild(chip); row.appendChild(document.createTextNode(" "));
    });
    error.appendChild(row);
    error.appendChild(el("div", "(" + (state.aligned ? "raw" : "gauge removed") + ": max " +
                         fmt(Math.max.apply(null, state.aligned ? s.raw_mm : s.gauge_mm)) + ")"));
  }
  update(true);
  setInterval(update, 100);
})();
</script>
"""
