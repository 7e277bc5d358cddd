"""A calibration as one self-contained HTML page (``modular-pkm calibrate --html-report OUT.html``).

The page holds the summary, before/after tables, the figures of
:mod:`modular_pkm.viz.figures` (PNGs as ``data:`` URIs), the identifiability figures,
the corrections, the per-pose table and the 3-D comparison scene (the nominal
robot with the calibrated one as a ghost, :func:`modular_pkm.viz.scene.build_scene`, its
static page in an ``<iframe srcdoc>``). It opens offline: nothing is fetched.

Every string that comes from a file or a report (paths, joint and leg names,
reasons) is untrusted and goes through :func:`html.escape`; numbers are
formatted here. The report dict is read defensively: a field that a newer or
older calibration does not write leaves its row out.
"""
from __future__ import annotations

import base64
import html

import numpy as np

__all__ = ["calibration_report_html"]


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _num(x, spec: str = ".4g", scale: float = 1.0) -> str:
    try:
        v = float(x) * scale
    except (TypeError, ValueError):
        return "&ndash;"
    return _e(f"{v:{spec}}") if np.isfinite(v) else "&ndash;"


def _table(header, rows, cls: str = "") -> str:
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _img(fig, alt: str) -> str:
    from modular_pkm.viz.figures import png_bytes

    data = base64.b64encode(png_bytes(fig, dpi=100)).decode("ascii")
    wide = ' class="wide"' if fig.get_figwidth() > 8 else ""
    return (f'<figure{wide}><img alt="{_e(alt)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{_e(alt)}</figcaption></figure>")


def _summary(rep: dict, measurements) -> str:
    h = rep.get("rms_history_m") or [float("nan")]
    rows = [
        ("robot (nominal URDF)", _e(rep.get("robot", "?"))),
        ("measurements", _e(measurements) if measurements is not None else "&ndash;"),
        ("converged", _e(f"{rep.get('converged')} ({rep.get('reason', '')})")),
        ("iterations", _num(rep.get("iterations"), ".0f")),
        ("poses fitted / held out", f"{_num(rep.get('n_poses_fit'), '.0f')} / {_num(rep.get('n_poses_heldout', 0), '.0f')}"),
        ("RMS leg-end distance error (eq. 31)", f"{_num(h[0], '.3e')} m &rarr; {_num(h[-1], '.3e')} m"),
        ("rank", f"{_num(rep.get('rank'), '.0f')} of {_num(rep.get('n_parameters'), '.0f')}"),
        ("gauge", _e((rep.get("gauge") or {}).get("text", "-"))),
    ]
    return _table(["", ""], rows, "kv")


def _before_after(rep: dict) -> str:
    h = rep.get("rms_history_m") or []
    rows = []
    if h:
        rows.append(("RMS leg-end distance error (eq. 31)", _num(h[0], ".4g", 1e6) + " &micro;m",
                     _num(h[-1], ".4g", 1e6) + " &micro;m"))
    b, a = rep.get("pose_rms_before_m"), rep.get("pose_rms_after_m")
    if b and a:
        rows.append(("largest per-pose error", _num(max(b), ".4g", 1e6) + " &micro;m", _num(max(a), ".4g", 1e6) + " &micro;m"))
    nominal, calibrated = rep.get("nominal_leg_end_distances_m") or {}, rep.get("leg_end_distances_m") or {}
    for name in calibrated:
        rows.append((f"anchor distance {_e(name)}", _num(nominal.get(name), ".9f") + " m",
                     _num(calibrated[name], ".9f") + " m"))
    held = rep.get("heldout_passive_rms_rad")
    if held:
        unit = _e(held.get("unit", "rad"))
        rows.append((f"held-out passive joints RMS ({_num(held.get('n_poses'), '.0f')} poses)",
                     f"{_num(held.get('before'), '.3e')} {unit} ({_num(held.get('failed_before'), '.0f')} failed)",
                     f"{_num(held.get('after'), '.3e')} {unit} ({_num(held.get('failed_after'), '.0f')} failed)"))
    return _table(["", "nominal", "calibrated"], rows)


def _identifiability(rep: dict) -> str:
    tol = rep.get("rank_tolerance") or {}
    gain = rep.get("scale_direction_gain") or {}
    rows = [
        ("rank at the calibrated / nominal model", f"{_num(rep.get('rank'), '.0f')} / {_num(rep.get('rank_initial'), '.0f')}"),
        ("rank with the gauge pinned", _num(rep.get("rank_gauged"), ".0f")),
        ("rank over generic poses", _num(rep.get("rank_generic_poses"), ".0f")),
        ("parameters", _num(rep.get("n_parameters"), ".0f")),
        ("rank tolerance", f"{_num(tol.get('relative'), 'g')} s_max = {_num(tol.get('absolute_final'), '.3e')}"),
        ("condition number (gauged / ungauged)",
         f"{_num(rep.get('condition_number'), '.4g')} / {_num(rep.get('condition_number_ungauged'), '.4g')}"),
        ("observability index O1", _num(rep.get("observability_index"), ".4g")),
        ("scale direction gain (nominal / calibrated)", f"{_num(gain.get('initial'), '.3g')} / {_num(gain.get('final'), '.3g')}"),
    ]
    note = f"<p class=note>{_e(rep['rank_note'])}</p>" if rep.get("rank_note") else ""
    return _table(["", ""], rows, "kv") + note


def _corrections(rep: dict) -> str:
    rows = []
    for c in rep.get("corrections") or []:
        res = c.get("resolution") or []
        res_txt = f"{_num(min(res), '.2f')}&ndash;{_num(max(res), '.2f')}" if res else "&ndash;"
        if c.get("distance") is not None:
            rows.append((_e(c["distance"]), "", f"{_num(c.get('da_m'), '+.3g', 1e3)} (distance)", "", res_txt))
            continue
        dv = c.get("dv_m", c.get("dp_m")) or []
        dw = c.get("dw_rad") or []
        rows.append((_e(c.get("leg", "")), _e(c.get("joint") or c.get("dyad") or ""),
                     ", ".join(_num(v, "+.4f", 1e3) for v in dv),
                     ", ".join(_num(v, "+.4f", 1e3) for v in dw), res_txt))
    note = f"<p class=note>{_e(rep['corrections_note'])}</p>" if rep.get("corrections_note") else ""
    return _table(["leg", "joint (frame) or end", "translation (mm)", "rotation (mrad)", "resolution"], rows) + note


def _per_pose(rep: dict) -> str:
    b, a = rep.get("pose_rms_before_m") or [], rep.get("pose_rms_after_m") or []
    rows = [(str(i + 1), _num(x, ".4g", 1e6), _num(y, ".4g", 1e6)) for i, (x, y) in enumerate(zip(b, a))]
    table = _table(["pose", "nominal (&micro;m, RMS of 3)", "calibrated (&micro;m)"], rows, "poses")
    return f"<details{' open' if len(rows) <= 20 else ''}><summary>{len(rows)} poses</summary>{table}</details>"


def _scene(robot, readings, calibrated, ghost_label, n_fit, measurements) -> str:
    from modular_pkm.viz.discrepancy import discrepancy_sentence
    from modular_pkm.viz.scene import build_scene

    # paused at pose 1 (the panel's play button starts it): a report should not keep the CPU busy
    view = build_scene(robot, poses=np.asarray(readings, dtype=float)[:n_fit], compare=calibrated, play=False)
    view.compare_label = str(ghost_label) if ghost_label is not None else None
    view.poses_label = f"{measurements if measurements is not None else 'readings'}, the {n_fit} fitted poses"

    doc = html.escape(view.static_html(), quote=True)
    return (f"<p>{_e(discrepancy_sentence(view))}.</p>"
            f'<iframe id="scene-view" title="3-D comparison" srcdoc="{doc}"></iframe>')


def calibration_report_html(result, robot, readings, measurements=None, truth=None, calibrated=None,
                            calibrated_label=None, scene: bool = True) -> str:
    """The page for a calibration ``result`` (:class:`~modular_pkm.calibration.CalibrationResult`,
    or just its report dict) of ``robot`` from ``readings`` (m, N).

    ``measurements``: the file name to show; ``truth``: the actual robot of a
    simulation (adds identified vs true parameter errors); ``calibrated``: the
    calibrated robot for the 3-D scene (default ``result.robot``), named
    ``calibrated_label`` in the page; ``scene=False`` leaves the scene out.
    """
    from modular_pkm.viz.figures import calibration_figures

    rep = result if isinstance(result, dict) else result.report
    if calibrated is None and not isinstance(result, dict) and rep.get("converged"):
        calibrated = result.robot
    figs = calibration_figures(rep, robot=robot, readings=readings, truth=truth, measurements=measurements,
                               calibrated=calibrated)
    captions = {"progress": "RMS leg-end distance error per iteration (the paper's Fig. 9)",
                "poses": "leg-end distance errors per pose, before and after",
                "spectrum": "singular values of the identification matrix and the rank cut-off",
                "error_map": "where the errors are: leg ends over the workspace, coloured by their pose's error",
                "parameters": "identified against true parameter errors (simulation)"}
    fig_html = "".join(_img(f, captions.get(k, k)) for k, f in figs.items() if k != "spectrum")
    spectrum = _img(figs["spectrum"], captions["spectrum"]) if "spectrum" in figs else ""
    scene_html = "<p>No 3-D scene: the calibration did not converge.</p>"
    if scene and rep.get("converged"):
        if calibrated is not None:
            n_fit = int(rep.get("n_poses_fit") or len(readings))
            scene_html = _scene(robot, readings, calibrated, calibrated_label, n_fit, measurements)
    title = f"Calibration of {rep.get('robot', 'robot')}" + (f" from {measurements}" if measurements else "")
    sections = [
        ("summary", "Summary", _summary(rep, measurements)),
        ("before-after", "Before and after", _before_after(rep)),
        ("figures", "Figures", fig_html),
        ("identifiability", "Identifiability", _identifiability(rep) + spectrum),
        ("corrections", "Corrections", _corrections(rep)),
        ("poses", "Per pose", _per_pose(rep)),
        ("scene", "3-D comparison: nominal with the calibrated model as a ghost", scene_html),
    ]
    body = "".join(f'<section id="{sid}"><h2>{head}</h2>{content}</section>' for sid, head, content in sections)
    return _PAGE.format(title=_e(title), body=body)


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="generator" content="modular-pkm">
<title>{title}</title>
<style>
  body {{ font: 14px/1.45 system-ui, sans-serif; margin: 1.5em auto; max-width: 1150px; padding: 0 1em; color: #222; }}
  h1 {{ font-size: 1.35em; word-break: break-all; }}
  h2 {{ font-size: 1.1em; border-bottom: 1px solid #ccc; margin-top: 1.6em; }}
  table {{ border-collapse: collapse; margin: 0.5em 0; }}
  th, td {{ border: 1px solid #ddd; padding: 2px 8px; text-align: left; vertical-align: top; }}
  th {{ background: #f3f3f3; }}
  table.kv td:first-child {{ color: #555; }}
  td {{ font-variant-numeric: tabular-nums; }}
  figure {{ display: inline-block; vertical-align: top; width: 48%; margin: 0.5em 1% 0.5em 0; }}
  figure.wide {{ width: 97%; }}
  figure img {{ width: 100%; border: 1px solid #eee; }}
  figcaption {{ font-size: 0.9em; color: #555; }}
  .note {{ color: #555; font-size: 0.9em; max-width: 60em; }}
  iframe#scene-view {{ width: 100%; height: 620px; border: 1px solid #ccc; }}
</style>
</head>
<body>
<h1>{title}</h1>
{body}
</body>
</html>
"""
