"""Figures of a calibration, in the manner of FIGAROH's: the RMS per iteration (the seed
paper's Fig. 9), the leg-end distance errors per pose before and after (bars, or a
histogram beyond :data:`BARS_UP_TO` poses), the singular-value spectrum with the rank
cut-off, a leg-end error map over the workspace, and identified against true parameter
errors when the truth is known (a simulation).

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

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from modular_pkm.kinematics.legs import leg_ends

__all__ = ["PngFigure", "plot_rms_history", "plot_pose_errors", "plot_singular_values",
           "plot_leg_end_error_map", "plot_parameter_errors", "calibration_figure", "calibration_figures",
           "save_calibration_plot", "png_bytes", "true_corrections", "leg_end_errors"]

#: per-pose bars up to this many poses; a histogram beyond (bars turn into a moiré)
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

def plot_rms_history(ax, rms_history_m, label: str = "eq. (31) RMS"):
    """Average leg-end distance error (eq. 31) per iteration, log scale, as Fig. 9.

    Iteration 0 is the nominal model. The values are in m; drawn in mm.
    """
    h = np.asarray(rms_history_m, dtype=float) * 1e3
    it = np.arange(h.size)
    ax.semilogy(it, np.maximum(h, _TINY), "o-", label=label)
    ax.axhline(1e-3, color="0.6", lw=0.8, ls="--")
    ax.text(it[-1], 1e-3, f" 1 {UM}", va="bottom", ha="right", color="0.4", fontsize=8)
    ax.set_xlabel("iteration")
    ax.set_ylabel("RMS leg-end distance error (mm)")
    ax.set_xticks(it)
    ax.set_title("calibration progress (Fig. 9)")
    ax.grid(True, which="both", alpha=0.3)
    return ax


def plot_pose_errors(ax, before_m, after_m):
    """Per-pose RMS of the three leg-end distance errors, nominal vs calibrated, in µm (log).

    Bars per pose up to :data:`BARS_UP_TO` poses; beyond, a histogram of both on
    logarithmic bins (per-pose bars would be a moiré).
    """
    b = np.maximum(np.asarray(before_m, dtype=float) * 1e6, _TINY)
    a = np.maximum(np.asarray(after_m, dtype=float) * 1e6, _TINY)
    if b.size <= BARS_UP_TO:
        x = np.arange(1, b.size + 1)
        w = 0.42
        ax.bar(x - w / 2, b, w, label="nominal", color="tab:red")
        ax.bar(x + w / 2, a, w, label="calibrated", color="tab:blue")
        ax.set_yscale("log")
        ax.set_xlabel("pose")
        ax.set_ylabel(f"leg-end distance error ({UM}, RMS of 3)")
        ax.grid(True, axis="y", which="both", alpha=0.3)
    else:
        lo, hi = np.log10(min(a.min(), b.min())), np.log10(max(a.max(), b.max()))
        bins = np.logspace(lo - 0.05, hi + 0.05, 40)
        ax.hist(b, bins=bins, color="tab:red", alpha=0.7, label="nominal")
        ax.hist(a, bins=bins, color="tab:blue", alpha=0.7, label="calibrated")
        ax.set_xscale("log")
        ax.set_xlabel(f"leg-end distance error per pose ({UM}, RMS of 3)")
        ax.set_ylabel("poses")
        ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"leg-end distance errors, {b.size} poses, before and after")
    ax.legend(loc="best", fontsize=8, framealpha=0.9)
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
    ax.set_title(f"identification matrix: rank {rank} of {s.size}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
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


def plot_leg_end_error_map(ax, positions, errors_m, title: str, norm=None):
    """Where the errors are: each pose's leg ends (x, y; m) coloured by their error (µm, log).

    ``errors_m``: (m, k) per leg end (:func:`leg_end_errors`), or (m,) one per pose.
    """
    P = np.asarray(positions, dtype=float)
    e = np.maximum(np.asarray(errors_m, dtype=float) * 1e6, _TINY)
    if e.ndim == 1:
        e = np.repeat(e[:, None], P.shape[1], axis=1)
    norm = norm or LogNorm(vmin=e.min(), vmax=max(e.max(), e.min() * 1.0001))
    markers = "o^s"
    sc = None
    for i in range(P.shape[1]):
        sc = ax.scatter(P[:, i, 0], P[:, i, 1], c=e[:, i], norm=norm, cmap="viridis", s=14,
                        marker=markers[i % 3], label=f"leg {i + 1}", edgecolors="none")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=7, markerscale=0.8)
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


def plot_parameter_errors(ax, report: dict, truth_corrections: list[dict]):
    """Identified against true parameter errors (mm for translations, mrad for rotations).

    Only the combined effect of the corrections is identified: a point lies on the
    diagonal when its parameter is identified on its own (resolution near 1, the
    colour); the others are one representative of what the readings allow.
    """
    ident, rot, res = _correction_vector(report["corrections"])
    true, rot_t, _ = _correction_vector(truth_corrections)
    if true.shape != ident.shape:
        raise ValueError("the truth has another parameter layout than the report")
    x, y = true * 1e3, ident * 1e3          # m -> mm, rad -> mrad
    lim = float(max(np.abs(x).max(), np.abs(y).max(), 1e-12)) * 1.1
    ax.plot([-lim, lim], [-lim, lim], color="0.6", lw=0.8)
    for mask, marker, label in ((~rot, "o", "translation (mm)"), (rot, "^", "rotation (mrad)")):
        sc = ax.scatter(x[mask], y[mask], c=res[mask], vmin=0, vmax=1, cmap="plasma", marker=marker,
                        s=18, label=label, edgecolors="none")
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("true error (mm or mrad)")
    ax.set_ylabel("identified (mm or mrad)")
    ax.set_title("identified vs true parameter errors")
    ax.legend(loc="upper left", fontsize=7)
    return sc


# =============================================================== figures

def _title(report: dict, measurements=None, width: int = 110) -> str:
    """The full file names, the rank and the gauge, wrapped to lines of ``width`` characters."""
    import textwrap

    robot = report.get("robot", "robot")
    src = f" from {measurements}" if measurements is not None else ""
    gauge = (report.get("gauge") or {}).get("text", "")
    text = f"{robot}{src}: rank {report.get('rank')} of {report.get('n_parameters')}; {gauge}"
    return "\n".join(textwrap.wrap(text, width, break_long_words=True))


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


def calibration_figures(report: dict, robot=None, readings=None, truth=None, measurements=None,
                        calibrated=None) -> dict:
    """Each figure on its own, name -> :class:`PngFigure`: ``progress``, ``poses``, ``spectrum``,
    ``error_map`` (with ``robot`` and the ``readings`` the fit used; per leg end after calibration
    too with the ``calibrated`` robot) and ``parameters`` (with the ``truth`` robot of a
    simulation). Titles carry the full file names."""
    out = {}

    def fig(name, size=(6.2, 4.2)):
        f = PngFigure(figsize=size, layout="constrained")
        f.suptitle(_title(report, measurements, width=int(14 * size[0])), fontsize=7)
        out[name] = f
        return f

    plot_rms_history(fig("progress").subplots(), report["rms_history_m"])
    plot_pose_errors(fig("poses").subplots(), report["pose_rms_before_m"], report["pose_rms_after_m"])
    if report.get("singular_values"):
        plot_singular_values(fig("spectrum").subplots(), report)
    if robot is not None and readings is not None:
        f = fig("error_map", size=(9.5, 4.4))
        ax1, ax2 = f.subplots(1, 2)
        for ax, (P, e), label in zip((ax1, ax2), _error_maps(report, robot, readings, calibrated),
                                     ("nominal", "calibrated")):
            sc = plot_leg_end_error_map(ax, P, e, f"leg-end distance error, {label} ({UM})")
            f.colorbar(sc, ax=ax, shrink=0.85, label=UM)
    if truth is not None:
        f = fig("parameters", size=(5.6, 5.0))
        ax = f.subplots()
        sc = plot_parameter_errors(ax, report, true_corrections(robot, truth) if robot is not None else truth)
        f.colorbar(sc, ax=ax, shrink=0.8, label="resolution (1: identified on its own)")
    return out


def calibration_figure(report: dict, robot=None, readings=None, truth=None, measurements=None,
                       calibrated=None) -> PngFigure:
    """One figure with the panels available: RMS per iteration, per-pose errors
    before/after, the singular values, and, given ``robot`` and ``readings``, the
    leg-end error map after calibration (per leg end with the ``calibrated`` robot,
    else per pose); given ``truth`` too, identified vs true
    parameter errors. Shown inline in a notebook (a :class:`PngFigure`)."""
    panels = ["progress", "poses"] + (["spectrum"] if report.get("singular_values") else [])
    if robot is not None and readings is not None:
        panels.append("error_map")
    if truth is not None and robot is not None:
        panels.append("parameters")
    cols = 2 if len(panels) <= 4 else 3
    rows = -(-len(panels) // cols)
    fig = PngFigure(figsize=(5.5 * cols, 4.0 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    for ax, name in zip(axes, panels):
        if name == "progress":
            plot_rms_history(ax, report["rms_history_m"])
        elif name == "poses":
            plot_pose_errors(ax, report["pose_rms_before_m"], report["pose_rms_after_m"])
        elif name == "spectrum":
            plot_singular_values(ax, report)
        elif name == "error_map":
            P, e = _error_maps(report, robot, readings, calibrated)[1]
            sc = plot_leg_end_error_map(ax, P, e, f"leg-end distance error after calibration ({UM})")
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
