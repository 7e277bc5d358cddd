"""Figures of a calibration: the RMS per iteration (the seed paper's Fig. 9) and the
leg-end distance errors per pose before and after.

Built on :class:`matplotlib.figure.Figure` with the Agg canvas, never pyplot, so
the CLI draws without a display and a notebook keeps its own backend: a
returned figure shows inline, :func:`save_calibration_plot` writes a PNG.
Both take the report dict of :func:`modular_pkm.calibration.calibrate`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["plot_rms_history", "plot_pose_errors", "calibration_figure", "save_calibration_plot"]


def plot_rms_history(ax, rms_history_m, label: str = "eq. (31) RMS"):
    """Average leg-end distance error (eq. 31) per iteration, log scale, as Fig. 9.

    Iteration 0 is the nominal model. The values are in m; drawn in mm.
    """
    h = np.asarray(rms_history_m, dtype=float) * 1e3
    it = np.arange(h.size)
    ax.semilogy(it, np.maximum(h, 1e-16), "o-", label=label)
    ax.axhline(1e-3, color="0.6", lw=0.8, ls="--")
    ax.text(it[-1], 1e-3, " 1 um", va="bottom", ha="right", color="0.4", fontsize=8)
    ax.set_xlabel("iteration")
    ax.set_ylabel("RMS leg-end distance error (mm)")
    ax.set_xticks(it)
    ax.set_title("calibration progress (Fig. 9)")
    ax.grid(True, which="both", alpha=0.3)
    return ax


def plot_pose_errors(ax, before_m, after_m):
    """Per-pose RMS of the three leg-end distance errors, nominal vs calibrated (bars, log)."""
    b = np.asarray(before_m, dtype=float) * 1e3
    a = np.asarray(after_m, dtype=float) * 1e3
    x = np.arange(1, b.size + 1)
    w = 0.42
    ax.bar(x - w / 2, np.maximum(b, 1e-16), w, label="nominal", color="tab:red")
    ax.bar(x + w / 2, np.maximum(a, 1e-16), w, label="calibrated", color="tab:blue")
    ax.set_yscale("log")
    ax.set_xlabel("pose")
    ax.set_ylabel("leg-end distance error (mm, RMS of 3)")
    ax.set_title("leg-end distance errors before and after calibration")
    ax.legend(loc="center right", fontsize=8, framealpha=0.9)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    return ax


def calibration_figure(report: dict) -> Figure:
    """A two-panel figure: RMS per iteration and per-pose errors before/after."""
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2, width_ratios=[1, 1.6])
    plot_rms_history(ax1, report["rms_history_m"])
    plot_pose_errors(ax2, report["pose_rms_before_m"], report["pose_rms_after_m"])
    gauge = report.get("gauge", {}).get("text", "")
    fig.suptitle(f"{Path(report.get('robot', 'robot')).name}: rank {report.get('rank')} of "
                 f"{report.get('n_parameters')}; {gauge}", fontsize=9)
    return fig


def save_calibration_plot(report: dict, path, out=None) -> Path:
    """Write :func:`calibration_figure` as a PNG (Agg) at ``path`` (atomically, or into
    the :class:`~modular_pkm.outputs.OutputSet` ``out``)."""
    import io

    from .outputs import joined

    path = Path(path)
    fig = calibration_figure(report)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    with joined(out) as o:
        o.write_bytes(path, buf.getvalue())
    return path
