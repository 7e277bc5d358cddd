"""A calibration as one self-contained HTML page (``modular-pkm calibrate --html-report OUT.html``).

The page holds the summary, before/after tables, the estimator and reading noise, the
trust checks, the flagged poses, the figures of :mod:`modular_pkm.viz.figures` (PNGs
as ``data:`` URIs), the identifiability figures, the uncertainty, the corrections with
their standard deviations, the per-pose table, the 3-D comparison scene (the nominal
robot with the calibrated one as a ghost, :func:`modular_pkm.viz.scene.build_scene`, its
static page in an ``<iframe srcdoc>``) and, for a newer report, its other fields as they
come. It opens offline: nothing is fetched.

Every string that comes from a file or a report (paths, joint and leg names,
reasons) is untrusted and goes through :func:`html.escape`; numbers are
formatted here. The report dict is read defensively: a field that a newer or
older calibration does not write leaves its row out.
"""
from __future__ import annotations

import base64
import html
import re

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


def _um(x_m, spec: str = ".4g") -> str:
    """A length in m shown in µm; below :data:`~modular_pkm.viz.figures.ROUND_OFF_M` as round-off, not data."""
    from modular_pkm.viz.figures import ROUND_OFF_M

    try:
        v = float(x_m)
    except (TypeError, ValueError):
        return "&ndash;"
    if np.isfinite(v) and abs(v) < ROUND_OFF_M:
        return '<span class="roundoff" title="below 1 pm: floating-point round-off">0 (round-off)</span>'
    return _num(v, spec, 1e6) + " &micro;m"


def _table(header, rows, cls: str = "") -> str:
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td{_align(c)}>{c}</td>" for c in row) + "</tr>" for row in rows)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


_NUMBER = r"(?:[+\-]?[0-9][0-9.e+\-]*|&ndash;)"
_NUMERIC = re.compile(rf"{_NUMBER}(?:, {_NUMBER})*(?: [^\s,]+)?(?: \(\d+ failed\)| \(distance\)| \(round-off\))?")


def _align(cell: str) -> str:
    """Numbers right-aligned: a cell that is a number or a list of numbers, with at most a unit."""
    return ' class="num"' if _NUMERIC.fullmatch(re.sub(r"<[^>]+>", "", str(cell)).strip()) else ""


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
        rows.append(("RMS leg-end distance error (eq. 31)", _um(h[0]), _um(h[-1])))
    b, a = rep.get("pose_rms_before_m"), rep.get("pose_rms_after_m")
    if b and a:
        rows.append(("largest per-pose error", _um(max(b)), _um(max(a))))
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


def _stds(rep: dict) -> dict:
    """Each parameter's std from the report's uncertainty, by ``leg/dyad/component`` (and ``a12``...)."""
    u = rep.get("uncertainty") or {}
    return dict(zip(u.get("parameter_names") or [], u.get("parameter_std") or []))


def _corrections(rep: dict) -> str:
    std = _stds(rep)
    rows = []
    for c in rep.get("corrections") or []:
        res = c.get("resolution") or []
        res_txt = f"{_num(min(res), '.2f')}&ndash;{_num(max(res), '.2f')}" if res else "&ndash;"
        if c.get("distance") is not None:
            rows.append((_e(c["distance"]), "", f"{_num(c.get('da_m'), '+.4f', 1e3)} (distance)",
                         _num(std.get(c["distance"]), ".3g", 1e3), "", "", res_txt))
            continue
        key = "dv_m" if "dv_m" in c else "dp_m"
        dv, dw = c.get(key) or [], c.get("dw_rad") or []
        base = f"{c.get('leg')}/{c.get('dyad')}/{key[:2]}_"
        rows.append((_e(c.get("leg", "")), _e(c.get("joint") or c.get("dyad") or ""),
                     ", ".join(_num(v, "+.4f", 1e3) for v in dv),
                     ", ".join(_num(std.get(base + x), ".3g", 1e3) for x in "xyz") if std else "&ndash;",
                     ", ".join(_num(v, "+.4f", 1e3) for v in dw),
                     ", ".join(_num(std.get(f"{c.get('leg')}/{c.get('dyad')}/dw_{x}"), ".3g", 1e3) for x in "xyz")
                     if std and dw else "", res_txt))
    note = f"<p class=note>{_e(rep['corrections_note'])}</p>" if rep.get("corrections_note") else ""
    cov = (rep.get("uncertainty") or {}).get("covariance")
    if cov:
        note += f"<p class=note>&plusmn; std: one standard deviation from the {_e(cov)} covariance.</p>"
    return _table(["leg", "joint (frame) or end", "translation (mm)", "&plusmn; std (mm)", "rotation (mrad)",
                   "&plusmn; std (mrad)", "resolution"], rows) + note


def _estimator(rep: dict) -> str:
    est = rep.get("estimator") or {}
    u = rep.get("uncertainty") or {}
    noise = est.get("noise") or {}
    unit = _e(str(u.get("unit", "rad")).split(":")[0])
    rows = [("estimator", _e(est.get("text") or est.get("kind") or "&ndash;")),
            ("prior", _e((est.get("prior") or {}).get("kind", "none"))),
            ("robust loss", _e(est.get("robust_loss") or "none")),
            ("pose weighting", _e(est.get("weighting") or "&ndash;")),
            ("reading noise (given)", f"{_num(noise.get('sigma'), '.3g')} {unit}" if noise.get("given") else "not given"),
            ("reading noise (used)", f"{_num(u.get('sigma'), '.3g')} {unit} ({_e(u.get('sigma_source', ''))})"
             if u.get("sigma") is not None else "&ndash;")]
    return _table(["", ""], rows, "kv")


def _frame_rows(name: str, frame: dict) -> list[tuple[str, str]]:
    xyz, std = frame.get("xyz_m") or [], frame.get("std_xyz_m") or []
    rows = [(f"{name}: position", ", ".join(_num(v, ".6f") for v in xyz) + " m"
             + (" (std " + ", ".join(_um(v, ".3g") for v in std) + ")" if std else "")),
            (f"{name}: roll, pitch, yaw", ", ".join(_num(v, ".6f") for v in frame.get("rpy_rad") or []) + " rad")]
    if frame.get("std_rotation_rad"):
        rows.append((f"{name}: rotation std", ", ".join(_num(v, ".3g") for v in frame["std_rotation_rad"]) + " rad"))
    return rows


def _end_effector(ee: dict) -> str:
    """The end-effector calibration (``calibrate --tracker``): its frames, scale and held-out tool error."""
    if "world_to_base" not in ee:
        return f"<p>{_e(ee.get('text', 'not identified'))}</p>"
    noise = ee.get("noise") or {}
    scale = ee.get("scale") or {}
    rows = [("target", f"{_e(ee.get('kind', ''))}, {_e(ee.get('n_poses_fit', ''))} tracker poses fitted, "
                       f"{_e(ee.get('n_poses_heldout', 0))} held out"),
            ("tracker noise", _um(noise.get("position_m"), ".3g") + (" (given)" if noise.get("given") else " (estimated)"))]
    rows += _frame_rows("world &rarr; base", ee["world_to_base"])
    rows += _frame_rows("platform &rarr; tool", ee.get("platform_to_tool") or {})
    rows.append(("scale", _num(scale.get("value"), ".9f") + (f" (std {_num(scale.get('std'), '.2g')})" if scale.get("identified")
                                                          else " (not identified: the joint readings fix it)")))
    rows.append(("fit RMS", _um(ee.get("fit_rms_m"), ".4g")))
    out = _table(["", ""], rows, "kv")
    held = (ee.get("heldout") or {}).get("position_rms_m")
    if held:
        out += _table(["held-out tool position error", "before", "after", "expected with the tracker's noise",
                       "the tool itself (predicted)"],
                      [("RMS", _um(held.get("before"), ".4g"), _um(held.get("after"), ".4g"),
                        _um(held.get("expected_residual"), ".4g"), _um(held.get("predicted_after"), ".4g"))])
        out += f"<p>{_e(ee['heldout'].get('text', ''))}</p>"
    return out


def _trust(rep: dict) -> str:
    checks = rep.get("trust_checks") or []
    if not checks:
        return "<p>No trust checks in this report.</p>"
    rows = [(_e(c.get("check", "")), '<b class="ok">passed</b>' if c.get("ok") else '<b class="failed">FAILED</b>',
             _e(c.get("text", ""))) for c in checks]
    return _table(["check", "result", "what was found"], rows)


def _flagged(rep: dict) -> str:
    out = rep.get("outliers") or {}
    poses = out.get("flagged_poses") or []
    thr = _num(out.get("threshold_sigmas"), ".3g")
    if not poses:
        why = "" if out.get("residual_sigmas") else " (exact readings: a residual at round-off flags nothing)"
        return f"<p>No pose beyond {thr} &sigma;{why}.</p>" if out else "<p>No outlier test in this report.</p>"
    w = out.get("weights") or []
    rows = [(str(p), _num(sg, ".3g"), _num(w[p - 1], ".3g") if p - 1 < len(w) else "&ndash;")
            for p, sg in zip(poses, out.get("flagged_sigmas") or [float("nan")] * len(poses))]
    note = f"<p class=note>{_e(out['note'])}</p>" if out.get("note") else ""
    return (f"<p>{len(poses)} poses beyond {thr} &sigma;: {', '.join(map(str, poses))}.</p>"
            + _table(["pose", "whitened residual (&sigma;)", "robust weight"], rows) + note)


#: the report's fields this page knows (a newer report's others go into "Other report fields")
_KNOWN = {"anchor_points_m", "condition_number", "condition_number_ungauged", "condition_number_ungauged_initial",
          "converged", "corrections", "corrections_note", "estimator", "gauge", "iterations", "leg_end_distances_m",
          "n_parameters", "n_poses_fit", "n_poses_heldout", "nominal_leg_end_distances_m", "observability_index",
          "outliers", "pose_rms_after_m", "pose_rms_before_m", "rank", "rank_gauged", "rank_generic_poses",
          "rank_initial", "rank_note", "rank_tolerance", "reason", "rms_history_m", "robot", "scale_direction_gain",
          "singular_values", "singular_values_gauged", "singular_values_initial", "step_halvings", "step_norms",
          "trust_checks", "uncertainty", "heldout_passive_rms_rad"}

#: uncertainty fields the page shows in their own rows (the rest are listed as they come)
_SHOWN = {"sigma", "sigma_source", "unit", "covariance", "parameter_names", "parameter_std",
          "parameter_std_identifiable", "correlations_above_0.9", "leg_end_position_std_m",
          "leg_end_position_std_identifiable_m", "distance_std_m", "note"}


def _value(v) -> str:
    """Any JSON value, shortly: numbers formatted, lists summarised, dicts as key: value."""
    if isinstance(v, bool) or v is None:
        return _e(v)
    if isinstance(v, (int, float)):
        return _num(v, ".4g")
    if isinstance(v, dict):
        return "; ".join(f"{_e(k)}: {_value(x)}" for k, x in list(v.items())[:12])
    if isinstance(v, list):
        nums = [x for x in v if isinstance(x, (int, float)) and not isinstance(x, bool)]
        if nums and len(nums) == len(v) and len(v) > 6:
            a = np.asarray(nums, dtype=float)
            return f"{len(v)} values, min {_num(a.min())}, median {_num(np.median(a))}, max {_num(a.max())}"
        return ", ".join(_value(x) for x in v[:12]) + (", ..." if len(v) > 12 else "")
    return _e(v)


def _uncertainty(rep: dict) -> str:
    u = rep.get("uncertainty") or {}
    if not u:
        return "<p>No uncertainty in this report.</p>"
    rows = [("covariance", _e(u.get("covariance", "&ndash;")))]
    if u.get("distance_std_m"):
        rows.append(("leg-end distance std (gauge-free)", ", ".join(
            f"{_e(k)} {_um(v, '.3g')}" for k, v in u["distance_std_m"].items())))
    if u.get("leg_end_position_std_m"):
        rows.append(("leg-end position std (RMS over the poses)", ", ".join(
            _num(v, ".3g", 1e3) + " mm" for v in u["leg_end_position_std_m"])))
    corr = u.get("correlations_above_0.9") or []
    if corr:
        rows.append(("correlations above 0.9", "; ".join(
            f"{_e(c.get('a'))} / {_e(c.get('b'))} {_num(c.get('correlation'), '+.3f')}" for c in corr)))
    rows += [(_e(k.replace("_", " ")), _value(v)) for k, v in u.items() if k not in _SHOWN]
    note = f"<p class=note>{_e(u['note'])}</p>" if u.get("note") else ""
    return _table(["", ""], rows, "kv") + note


def _per_pose(rep: dict) -> str:
    b, a = rep.get("pose_rms_before_m") or [], rep.get("pose_rms_after_m") or []
    out = rep.get("outliers") or {}
    flagged = set(out.get("flagged_poses") or [])
    t = out.get("residual_sigmas") or []
    w = out.get("weights") or []
    rows = [(str(i + 1), _um(x), _um(y), _num(t[i], ".3g") if i < len(t) else "&ndash;",
             _num(w[i], ".3f") if i < len(w) else "&ndash;", "<b>flagged</b>" if i + 1 in flagged else "")
            for i, (x, y) in enumerate(zip(b, a))]
    table = _table(["pose", "nominal (RMS of the distance errors)", "calibrated", "whitened residual (&sigma;)",
                    "robust weight", ""], rows, "poses")
    return f"<details{' open' if len(rows) <= 20 else ''}><summary>{len(rows)} poses</summary>{table}</details>"


def _scene(robot, readings, calibrated, ghost_label, n_fit, measurements) -> str:
    from modular_pkm.viz.discrepancy import discrepancy_sentence
    from modular_pkm.viz.scene import build_scene

    # paused at pose 1 (the panel's play button starts it): a report should not keep the CPU busy
    view = build_scene(robot, poses=np.asarray(readings, dtype=float)[:n_fit], compare=calibrated, play=False,
                       roles=("nominal", "calibrated"))
    if ghost_label is not None:
        view.compare_label = str(ghost_label)
    view.poses_label = f"{measurements if measurements is not None else 'readings'}, the {n_fit} fitted poses"

    doc = html.escape(view.static_html(), quote=True)
    return (f"<p>{_e(discrepancy_sentence(view))}.</p>"
            "<p class=note>The view starts paused at pose 1: press <b>play</b> in its panel (top left) to step "
            "through the poses, or drag the time in meshcat's Animations menu; the time is the pose number.</p>"
            f'<iframe id="scene-view" title="3-D comparison" srcdoc="{doc}"></iframe>')


def calibration_report_html(result, robot, readings, measurements=None, truth=None, calibrated=None,
                            calibrated_label=None, scene: bool = True, end_effector=None) -> str:
    """The page for a calibration ``result`` (:class:`~modular_pkm.calibration.CalibrationResult`,
    or just its report dict) of ``robot`` from ``readings`` (m, N).

    ``measurements``: the file name to show; ``truth``: the actual robot of a
    simulation (adds identified vs true parameter errors); ``calibrated``: the
    calibrated robot for the 3-D scene (default ``result.robot``), named
    ``calibrated_label`` in the page; ``scene=False`` leaves the scene out; ``end_effector``: the
    report of an end-effector calibration (:attr:`.calibration.tool.ToolCalibration.report`), a section of its own.
    """
    from modular_pkm.viz.figures import calibration_figures

    rep = result if isinstance(result, dict) else result.report
    if calibrated is None and not isinstance(result, dict) and rep.get("converged"):
        calibrated = result.robot
    figs = calibration_figures(rep, robot=robot, readings=readings, truth=truth, measurements=measurements,
                               calibrated=calibrated)
    captions = {"progress": "RMS leg-end distance error per iteration (the paper's Fig. 9)",
                "poses": "leg-end distance errors per pose, before and after; flagged poses ringed",
                "heldout": "held-out poses: passive joints predicted by each model",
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
        ("estimator", "Estimator and reading noise", _estimator(rep)),
        ("trust", "Trust checks", _trust(rep)),
        ("flagged", "Flagged poses", _flagged(rep)),
        ("figures", "Figures", fig_html),
        ("identifiability", "Identifiability", _identifiability(rep) + spectrum),
        ("uncertainty", "Uncertainty", _uncertainty(rep)),
        ("corrections", "Corrections", _corrections(rep)),
        ("poses", "Per pose", _per_pose(rep)),
        *([("end-effector", "End effector (tracker)", _end_effector(end_effector))] if end_effector else []),
        ("scene", "3-D comparison: nominal with the calibrated model as a ghost", scene_html),
    ]
    extra = {k: v for k, v in rep.items() if k not in _KNOWN}
    if extra:                                  # fields of a newer calibration: shown as they come
        sections.append(("other", "Other report fields", _table(["", ""], [(_e(k), _value(v)) for k, v in extra.items()],
                                                                 "kv")))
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
  td.num {{ text-align: right; white-space: nowrap; }}
  .roundoff {{ color: #888; }}
  b.ok {{ color: #1a7f37; }} b.failed {{ color: #c62828; }}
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
