"""Figures of a calibration, in the manner of FIGAROH's: the RMS per iteration (the seed
paper's Fig. 9), the leg-end distance errors per pose before and after (markers, the
flagged poses ringed, the reading noise's band and the flagging threshold), the
singular-value spectrum with the rank cut-off, the held-out passive joints, a leg-end
error map over the workspace (before and after on one colour scale), and identified
against true parameter errors when the truth is known (a simulation). Values below
:data:`ROUND_OFF_M` are drawn on a named round-off floor, legends sit below their axes.

Built on :class:`matplotlib.figure.Figure` with the Agg canvas, never pyplot, so the
CLI draws without a display and a notebook keeps its own backend. The figures are
:class:`PngFigure`, which Jupyter shows inline as a PNG whatever the backend;
:func:`save_calibration_plot` writes one. All take the report dict of
:func:`modular_pkm.calibration.calibrate` and read it defensively (a missing field
leaves its panel out).
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import Optional

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from modular_pkm.kinematics.legs import leg_ends

__all__ = ["PngFigure", "plot_rms_history", "plot_pose_errors", "plot_singular_values", "plot_heldout",
           "noise_levels", "error_norm", "plot_leg_end_error_map", "plot_parameter_errors", "calibration_figure",
           "calibration_figures", "save_calibration_plot", "png_bytes", "true_corrections", "leg_end_errors"]

#: per-pose stems up to this many poses; markers alone beyond (stems turn into a moiré)
BARS_UP_TO = 60
UM = "\u00b5m"
_TINY = 1e-16


class PngFigure(Figure):
    """A matplotlib Figure that Jupyter displays as a PNG (``_repr_png_``), with the Agg canvas."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        FigureCanvasAgg(self)

    def _repr_png_(self) -> bytes:
        return png_bytes(self)


def png_bytes(fig, dpi: int = 110) -> bytes:
    """The figure as PNG bytes (Agg)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


# =============================================================== panels

#: leg-end distance errors below this (1 pm) are floating-point round-off of a metre-sized robot, not data
ROUND_OFF_M = 1e-12
#: joint errors and reading noises below this (rad) are round-off
ROUND_OFF_ANGLE = 1e-12


def _um(values_m) -> np.ndarray:
    """Lengths in m -> µm, raised to the round-off floor (a log axis needs a positive value)."""
    return np.maximum(np.asarray(values_m, dtype=float), ROUND_OFF_M) * 1e6


def _round_off_line(ax, horizontal: bool = True) -> None:
    """The round-off floor, drawn and named: what lies on it is zero to the arithmetic."""
    floor = ROUND_OFF_M * 1e6
    (ax.axhline if horizontal else ax.axvline)(floor, color="0.45", lw=0.9, ls=":", label="round-off floor (1 pm)")


def _legend_below(ax, ncol: int = 2, **kwargs):
    """The legend under the axes, outside the data (a legend inside covers points)."""
    return ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=ncol, fontsize=7,
                     frameon=False, **kwargs)


def noise_levels(report: dict) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """Per fitted pose, the RMS leg-end distance error (m) a 1-sigma reading noise gives and the
    one at the flagging threshold, or None when the report has no whitened residuals (a
    noise-free fit, or an older report).

    The pose's whitened residual norm ``t`` (in sigma, ``outliers.residual_sigmas``) and its
    RMS ``e`` scale together along its own residual direction; k distance errors of pure noise
    have ``E t^2 = k``, so the 1-sigma level is ``e sqrt(k) / t`` and the threshold
    ``e t_max / t``.

    >>> rep = {"pose_rms_after_m": [2e-6], "leg_end_distances_m": {"a12": 1, "a23": 1, "a31": 1},
    ...        "outliers": {"residual_sigmas": [2 * 3 ** 0.5], "threshold_sigmas": 4.0}}
    >>> [float(x[0]) for x in noise_levels(rep)]
    [1e-06, 2.309401076758503e-06]
    """
    out = report.get("outliers") or {}
    t = out.get("residual_sigmas")
    e = report.get("pose_rms_after_m")
    if not t or not e or len(t) != len(e):
        return None
    t_arr, e_arr = np.asarray(t, dtype=float), np.asarray(e, dtype=float)
    k = len(report.get("leg_end_distances_m") or {}) or 3
    scale = np.where(t_arr > 0, e_arr / np.maximum(t_arr, 1e-300), np.nan)
    return scale * np.sqrt(k), scale * float(out.get("threshold_sigmas", np.nan))


def plot_rms_history(ax, rms_history_m, label: str = "eq. (31) RMS", noise_m: Optional[float] = None):
    """Average leg-end distance error (eq. 31) per iteration in µm, log scale, as Fig. 9.

    Iteration 0 is the nominal model. ``noise_m``: the RMS the estimated reading noise
    alone gives (:func:`noise_levels`), drawn as a line; the round-off floor is drawn too.
    """
    h = _um(rms_history_m)
    it = np.arange(h.size)
    ax.semilogy(it, h, "o-", label=label)
    if noise_m is not None and np.isfinite(noise_m):
        ax.axhline(noise_m * 1e6, color="tab:green", lw=0.9, ls="--",
                   label=f"estimated reading noise alone ({noise_m * 1e6:.3g} {UM})")
    if h.min() < 1e-4:
        _round_off_line(ax)
    ax.set_xlabel("iteration")
    ax.set_ylabel(f"RMS leg-end distance error ({UM})")
    ax.set_xticks(it)
    ax.set_title("calibration progress (Fig. 9)")
    ax.grid(True, which="both", alpha=0.3)
    _legend_below(ax)
    return ax


def plot_pose_errors(ax, before_m, after_m, report: Optional[dict] = None):
    """Per-pose RMS of the leg-end distance errors, nominal vs calibrated, in µm (log), as markers
    (stems up to :data:`BARS_UP_TO` poses): a marker's height does not depend on an axis floor.

    Values below :data:`ROUND_OFF_M` sit on the named round-off line. With the ``report`` of a
    noisy fit: the band each pose's 1-sigma reading noise fills, the flagging threshold
    (steps, per pose: :func:`noise_levels`) and the flagged poses (``outliers.flagged_poses``)
    ringed and labelled with their whitened residual.
    """
    b, a = _um(before_m), _um(after_m)
    x = np.arange(1, b.size + 1)
    floor = ROUND_OFF_M * 1e6
    levels = noise_levels(report) if report is not None else None
    bottom = min(float(a.min()), float(b.min())) / 3
    if levels is not None:
        one, thr = levels[0] * 1e6, levels[1] * 1e6
        bottom = min(bottom, float(np.nanmin(one)) / 3)
        ax.fill_between(x, bottom, one, step="mid", color="tab:green", alpha=0.15, lw=0,
                        label="1\u03c3 reading noise (predicted per pose)")
        t_max = (report or {}).get("outliers", {}).get("threshold_sigmas", float("nan"))
        ax.step(x, thr, where="mid", color="tab:orange", lw=1.0, ls="--",
                label=f"flagging threshold ({t_max:.1f}\u03c3)")
    if b.size <= BARS_UP_TO:
        ax.vlines(x, bottom, a, color="tab:blue", lw=0.6, alpha=0.6)
    ms = 4 if b.size <= 200 else 2
    ax.plot(x, b, "o", ms=ms, mfc="none", mec="tab:red", mew=0.9, label="nominal")
    ax.plot(x, a, "o", ms=ms, color="tab:blue", label="calibrated")
    flagged = [int(p) for p in ((report or {}).get("outliers") or {}).get("flagged_poses") or []]
    sig = ((report or {}).get("outliers") or {}).get("flagged_sigmas") or [float("nan")] * len(flagged)
    if flagged:
        idx = np.asarray(flagged) - 1
        ax.plot(x[idx], a[idx], "o", ms=ms + 6, mfc="none", mec="crimson", mew=1.6,
                label="flagged: " + ", ".join(map(str, flagged[:8])) + (", ..." if len(flagged) > 8 else ""))
        for p, s in list(zip(flagged, sig))[:12]:
            ax.annotate(f"{p}: {s:.0f}\u03c3", (p, a[p - 1]), xytext=(4, 6), textcoords="offset points",
                        fontsize=7, color="crimson", bbox={"fc": "white", "ec": "none", "alpha": 0.75, "pad": 0.5})
    if a.min() < 10 * floor:
        _round_off_line(ax)
    ax.set_yscale("log")
    ax.set_ylim(bottom=bottom)
    ax.set_xlabel("pose")
    ax.set_ylabel(f"leg-end distance error ({UM}, RMS per pose)")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.set_title(f"leg-end distance errors, {b.size} poses, before and after")
    _legend_below(ax, ncol=3)
    return ax


def plot_heldout(ax, report: dict):
    """The held-out poses' passive joints predicted by the nominal and the calibrated model (RMS,
    log), beside the estimated reading noise: how models are compared (gauge-free)."""
    h = report.get("heldout_passive_rms_rad") or {}
    unit = h.get("unit", "rad")
    vals = [h.get("before", np.nan), h.get("after", np.nan)]
    x = np.arange(2)
    ax.plot(x, vals, "o", ms=8, color="tab:purple")
    for xi, v, failed in zip(x, vals, (h.get("failed_before", 0), h.get("failed_after", 0))):
        text = f"{v:.3g} {unit}" if not v < ROUND_OFF_ANGLE else f"{v:.1g} {unit}: round-off"
        ax.annotate(text + (f"\n{failed} failed" if failed else ""), (xi, v), xytext=(8, 0),
                    textcoords="offset points", va="center", fontsize=8)
    sigma = (report.get("uncertainty") or {}).get("sigma")
    if sigma is not None and sigma > ROUND_OFF_ANGLE:        # (exact readings: no noise line at round-off)
        ax.axhline(sigma, color="tab:green", lw=0.9, ls="--", label=f"estimated reading noise ({sigma:.3g} {unit})")
    ax.set_yscale("log")
    ax.set_xticks(x, ["nominal", "calibrated"])
    ax.set_xlim(-0.5, 1.9)
    ax.set_ylabel(f"passive-joint RMS ({unit})")
    ax.set_title(f"held-out poses ({h.get('n_poses', '?')}): passive joints predicted")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        _legend_below(ax, ncol=1)
    return ax


def plot_singular_values(ax, report: dict):
    """The singular values of the identification matrix at the calibrated model, with the rank cut-off.

    Values above the cut-off (relative tolerance x s_max) are the identified
    directions; the gap below them is what the readings cannot see (the gauge and
    the per-joint null directions).
    """
    s = np.asarray(report["singular_values"], dtype=float)
    tol = (report.get("rank_tolerance") or {}).get("absolute_final")
    rank = report.get("rank")
    k = np.arange(1, s.size + 1)
    s_plot = np.maximum(s, _TINY)
    kept = s > tol if tol is not None else np.ones(s.size, bool)
    ax.semilogy(k[kept], s_plot[kept], "o", ms=4, color="tab:blue", label="identified")
    ax.semilogy(k[~kept], s_plot[~kept], "x", ms=4, color="0.5", label="below the cut-off")
    if tol is not None:
        ax.axhline(tol, color="tab:red", lw=1, ls="--")
        ax.text(s.size, tol, f" cut-off {tol:.1e}", va="bottom", ha="right", color="tab:red", fontsize=8)
    if rank is not None:
        ax.axvline(rank + 0.5, color="0.6", lw=0.8)
    ax.set_xlabel("index")
    ax.set_ylabel("singular value")
    gauged = report.get("rank_gauged")
    ax.set_title(f"identification matrix: rank {rank} of {s.size}"
                 + (f" ({gauged} with the gauge pinned)" if gauged is not None else ""))
    ax.grid(True, which="both", alpha=0.3)
    _legend_below(ax)
    return ax


def leg_end_errors(positions, distances_m: dict) -> np.ndarray:
    """Per pose and leg end (m, k): the RMS of the distance errors ``|p_i - p_j| - a_ij`` (eq. 31's
    terms) of the pairs leg end i is in. ``distances_m``: {'a12': m, 'a23': m, ...} (1-based legs)."""
    P = np.asarray(positions, dtype=float)
    sq, count = np.zeros(P.shape[:2]), np.zeros(P.shape[1])
    for name, a in distances_m.items():
        i, j = int(name[1]) - 1, int(name[2]) - 1
        e = np.linalg.norm(P[:, i] - P[:, j], axis=1) - float(a)
        sq[:, i] += e ** 2
        sq[:, j] += e ** 2
        count[[i, j]] += 1
    return np.sqrt(sq / np.maximum(count, 1))


def error_norm(*errors_m) -> LogNorm:
    """One logarithmic colour scale (µm) over all the given errors (m), from the round-off floor:
    the nominal and the calibrated map share it, so a colour means the same error in both."""
    e = np.concatenate([_um(x).ravel() for x in errors_m])
    return LogNorm(vmin=float(e.min()), vmax=float(max(e.max(), e.min() * 10)))


def plot_leg_end_error_map(ax, positions, errors_m, title: str, norm=None):
    """Where the errors are: each pose's leg ends (x, y; m) coloured by their error (µm, log).

    ``errors_m``: (m, k) per leg end (:func:`leg_end_errors`: the RMS of the two distance
    errors the leg end is in), or (m,) one per pose (each pose's RMS, for all its leg ends).
    ``norm``: the colour scale (:func:`error_norm`, shared between maps). The legend names the
    marker shapes (one per leg) in grey: the colours are the errors.
    """
    P = np.asarray(positions, dtype=float)
    e = _um(errors_m)
    if e.ndim == 1:
        e = np.repeat(e[:, None], P.shape[1], axis=1)
    norm = norm or error_norm(np.asarray(errors_m, dtype=float))
    markers = "o^s"
    sc = None
    for i in range(P.shape[1]):
        sc = ax.scatter(P[:, i, 0], P[:, i, 1], c=e[:, i], norm=norm, cmap="viridis", s=14,
                        marker=markers[i % 3], edgecolors="none")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    handles = [Line2D([], [], ls="none", marker=markers[i % 3], color="0.35", ms=5, label=f"leg {i + 1} end")
               for i in range(P.shape[1])]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=P.shape[1],
              fontsize=7, frameon=False)
    return sc


def true_corrections(nominal, truth) -> list[dict]:
    """Frame corrections of the true robot against the nominal one, in the report's layout."""
    from modular_pkm.calibration import frame_corrections

    return frame_corrections([leg.chain for leg in nominal.legs], [leg.chain for leg in truth.legs])


def _correction_vector(entries) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(values, is_rotation, resolution) of the per-leg corrections, component by component."""
    vals: list[float] = []
    rot: list[bool] = []
    res: list[float] = []
    for c in entries:
        if c.get("leg") is None and "distance" in c:
            continue
        for key, is_rot in (("dv_m", False), ("dw_rad", True), ("dp_m", False)):
            if key in c:
                vals.extend(c[key])
                rot.extend([is_rot] * len(c[key]))
        res.extend(c.get("resolution", [np.nan] * (len(vals) - len(res))))
    return np.asarray(vals, float), np.asarray(rot, bool), np.asarray(res, float)


#: a parameter whose resolution is below this is not identified on its own
RESOLVED = 0.5


def plot_parameter_errors(ax, report: dict, truth_corrections: list[dict]):
    """Identified against true parameter errors (mm for translations, mrad for rotations).

    Only the combined effect of the corrections is identified: a point lies on the
    diagonal when its parameter is identified on its own (resolution near 1, the
    colour); the others (resolution below :data:`RESOLVED`, drawn hollow and counted in
    the note) are one representative of what the readings allow, off the diagonal by design.
    """
    ident, rot, res = _correction_vector(report["corrections"])
    true, rot_t, _ = _correction_vector(truth_corrections)
    if true.shape != ident.shape:
        raise ValueError("the truth has another parameter layout than the report")
    x, y = true * 1e3, ident * 1e3          # m -> mm, rad -> mrad
    lim = float(max(np.abs(x).max(), np.abs(y).max(), 1e-12)) * 1.1
    ax.plot([-lim, lim], [-lim, lim], color="0.6", lw=0.8)
    sc = None
    for mask, marker, label in ((~rot, "o", "translation (mm)"), (rot, "^", "rotation (mrad)")):
        sc = ax.scatter(x[mask], y[mask], c=res[mask], vmin=0, vmax=1, cmap="plasma", marker=marker,
                        s=18, label=label, edgecolors="none")
    low = res < RESOLVED
    ax.scatter(x[low], y[low], s=40, facecolors="none", edgecolors="0.3", lw=0.7,
               label=f"resolution < {RESOLVED:g}: not identified on its own")
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("true error (mm or mrad)")
    ax.set_ylabel("identified (mm or mrad)")
    ax.set_title("identified vs true parameter errors")
    ax.text(0.02, 0.98, f"{int(low.sum())} of {low.size} parameters poorly identified\n"
            "(only their combined effect is seen)", transform=ax.transAxes, va="top", fontsize=7, color="0.25")
    _legend_below(ax, ncol=1)
    return sc


# =============================================================== figures

def _short(path) -> str:
    """A file as a title shows it: its folder and name (the full path is in the report)."""
    p = Path(str(path))
    return str(Path(p.parent.name) / p.name) if p.parent.name else p.name


def _title(report: dict, measurements=None, width: int = 110) -> str:
    """The robot and measurement files (folder/name), the rank (and with the gauge pinned) and the
    gauge on its own lines, each wrapped into lines of balanced length (no orphaned word)."""
    import textwrap

    src = f" from {_short(measurements)}" if measurements is not None else ""
    gauged = report.get("rank_gauged")
    head = (f"{_short(report.get('robot', 'robot'))}{src}: rank {report.get('rank')} of "
            f"{report.get('n_parameters')}" + (f" ({gauged} with the gauge pinned)" if gauged is not None else ""))
    lines = []
    for text in (head, (report.get("gauge") or {}).get("text", "")):
        n = -(-len(text) // width) or 1
        lines += textwrap.wrap(text, -(-len(text) // n) + 6, break_long_words=False) if text else []
    return "\n".join(lines)


def _error_maps(report: dict, robot, readings, calibrated=None) -> list:
    """[(positions, errors)] of the nominal and the calibrated model over the fitted poses: per leg end
    (:func:`leg_end_errors`), or, without the ``calibrated`` robot, the report's per-pose RMS after."""
    n = len(report["pose_rms_before_m"])
    M = np.asarray(readings, dtype=float)[:n]
    P0 = leg_ends(robot, M)
    before = (P0, leg_end_errors(P0, report.get("nominal_leg_end_distances_m") or {})
              if report.get("nominal_leg_end_distances_m") else np.asarray(report["pose_rms_before_m"]))
    if calibrated is not None and report.get("leg_end_distances_m"):
        P1 = leg_ends(calibrated, M)
        return [before, (P1, leg_end_errors(P1, report["leg_end_distances_m"]))]
    return [before, (P0, np.asarray(report["pose_rms_after_m"]))]


def _rms_noise(report: dict) -> Optional[float]:
    """The eq. (31) RMS the estimated reading noise alone gives (from :func:`noise_levels`)."""
    levels = noise_levels(report)
    return None if levels is None else float(np.sqrt(np.nanmean(levels[0] ** 2)))


def _map_title(label: str, per_leg_end: bool) -> str:
    return (f"{label}: per leg end, RMS of its two distance errors" if per_leg_end
            else f"{label}: each pose's RMS distance error, at its leg ends")


def calibration_figures(report: dict, robot=None, readings=None, truth=None, measurements=None,
                        calibrated=None) -> dict:
    """Each figure on its own, name -> :class:`PngFigure`: ``progress``, ``poses``, ``spectrum``,
    ``heldout`` (with held-out poses), ``error_map`` (with ``robot`` and the ``readings`` the fit
    used; per leg end after calibration too with the ``calibrated`` robot; before and after on one
    colour scale) and ``parameters`` (with the ``truth`` robot of a simulation). Titles carry the
    files' folder and name."""
    out = {}

    def fig(name, size=(6.2, 4.6)):
        f = PngFigure(figsize=size, layout="constrained")
        f.suptitle(_title(report, measurements, width=int(14 * size[0])), fontsize=7)
        out[name] = f
        return f

    plot_rms_history(fig("progress").subplots(), report["rms_history_m"], noise_m=_rms_noise(report))
    plot_pose_errors(fig("poses").subplots(), report["pose_rms_before_m"], report["pose_rms_after_m"], report)
    if report.get("singular_values"):
        plot_singular_values(fig("spectrum").subplots(), report)
    if report.get("heldout_passive_rms_rad"):
        plot_heldout(fig("heldout", size=(5.2, 4.2)).subplots(), report)
    if robot is not None and readings is not None:
        f = fig("error_map", size=(9.5, 4.8))
        ax1, ax2 = f.subplots(1, 2)
        maps = _error_maps(report, robot, readings, calibrated)
        norm = error_norm(*(e for _, e in maps))
        for ax, (P, e), label in zip((ax1, ax2), maps, ("nominal", "calibrated")):
            sc = plot_leg_end_error_map(ax, P, e, _map_title(label, np.ndim(e) == 2), norm=norm)
        f.colorbar(sc, ax=[ax1, ax2], shrink=0.85, label=f"leg-end distance error ({UM}, one scale for both)")
    if truth is not None:
        f = fig("parameters", size=(5.6, 5.6))
        ax = f.subplots()
        sc = plot_parameter_errors(ax, report, true_corrections(robot, truth) if robot is not None else truth)
        f.colorbar(sc, ax=ax, shrink=0.8, label="resolution (1: identified on its own)")
    return out


def calibration_figure(report: dict, robot=None, readings=None, truth=None, measurements=None,
                       calibrated=None) -> PngFigure:
    """One figure with the panels available: RMS per iteration, per-pose errors
    before/after (flagged poses marked), the singular values, the held-out passive joints,
    and, given ``robot`` and ``readings``, the leg-end error map after calibration (per leg end
    with the ``calibrated`` robot, else per pose); given ``truth`` too, identified vs true
    parameter errors. Shown inline in a notebook (a :class:`PngFigure`)."""
    panels = ["progress", "poses"] + (["spectrum"] if report.get("singular_values") else [])
    if report.get("heldout_passive_rms_rad"):
        panels.append("heldout")
    if robot is not None and readings is not None:
        panels.append("error_map")
    if truth is not None and robot is not None:
        panels.append("parameters")
    cols = 2 if len(panels) <= 4 else 3
    rows = -(-len(panels) // cols)
    fig = PngFigure(figsize=(5.5 * cols, 4.6 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    for ax, name in zip(axes, panels):
        if name == "progress":
            plot_rms_history(ax, report["rms_history_m"], noise_m=_rms_noise(report))
        elif name == "poses":
            plot_pose_errors(ax, report["pose_rms_before_m"], report["pose_rms_after_m"], report)
        elif name == "spectrum":
            plot_singular_values(ax, report)
        elif name == "heldout":
            plot_heldout(ax, report)
        elif name == "error_map":
            P, e = _error_maps(report, robot, readings, calibrated)[1]
            sc = plot_leg_end_error_map(ax, P, e, _map_title("after calibration", np.ndim(e) == 2))
            fig.colorbar(sc, ax=ax, shrink=0.85, label=UM)
        elif name == "parameters":
            sc = plot_parameter_errors(ax, report, true_corrections(robot, truth))
            fig.colorbar(sc, ax=ax, shrink=0.85, label="resolution")
    fig.suptitle(_title(report, measurements), fontsize=9)
    return fig


def save_calibration_plot(report: dict, path, out=None, **kwargs) -> Path:
    """Write :func:`calibration_figure` (same keyword arguments) as a PNG (Agg) at ``path``
    (atomically, or into the :class:`~modular_pkm.io.outputs.OutputSet` ``out``)."""
    from modular_pkm.io.outputs import joined

    path = Path(path)
    with joined(out) as o:
        o.write_bytes(path, png_bytes(calibration_figure(report, **kwargs)))
    return path
