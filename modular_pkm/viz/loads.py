"""The loads figure: what each pose of the workspace asks of the actuators, and how fast the
platform can move there (:func:`modular_pkm.kinematics.statics.loads`).

Three panels over the poses' platform positions (mm): the largest effort as a fraction of
its joint's limit seen from above (x, y) and from the side (x, z), on one colour scale whose
1.0 is the limit (a pose over it is drawn with a red edge), and the uniform platform speed
(m/s) from above. The title says the payload, the capacity and the slowest speed. Agg canvas,
never pyplot (:mod:`modular_pkm.viz.figures`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import Normalize

from modular_pkm.kinematics.statics import Loads
from modular_pkm.viz.figures import PngFigure, png_bytes

__all__ = ["loads_figure", "save_loads_plot"]


def loads_figure(result: Loads, title: str = "") -> PngFigure:
    """The figure of ``result``: effort fractions (top and side views) and speed (top view)."""
    P = result.poses[:, :3, 3] * 1e3
    frac = np.nanmax(np.where(np.isfinite(result.fractions), result.fractions, np.nan), axis=1)
    fig = PngFigure(figsize=(13.5, 4.6), layout="constrained")
    axes = fig.subplots(1, 3)
    norm = Normalize(vmin=0.0, vmax=max(1.0, float(np.nanmax(frac)) if np.isfinite(frac).any() else 1.0))
    over = frac > 1.0
    for ax, (i, j, name) in zip(axes[:2], ((0, 1, "top view"), (0, 2, "side view"))):
        sc = ax.scatter(P[:, i], P[:, j], c=frac, cmap="viridis", norm=norm, s=28,
                        edgecolors=np.where(over, "red", "none"), linewidths=1.2)
        bad = ~np.isfinite(frac)
        if bad.any():
            ax.scatter(P[bad, i], P[bad, j], marker="x", c="black", s=30, label="singular")
            ax.legend(loc="best", fontsize=7)
        ax.set_xlabel("xyz"[i] + " (mm)")
        ax.set_ylabel("xyz"[j] + " (mm)")
        ax.set_title(f"largest effort / its limit, {name}", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
    bar = fig.colorbar(sc, ax=axes[:2], shrink=0.85)
    bar.set_label("largest active effort / its limit (1 = at the limit)")
    bar.ax.axhline(1.0, color="red", linewidth=1.2)
    ax = axes[2]
    speed = result.speed.linear
    sc2 = ax.scatter(P[:, 0], P[:, 1], c=speed, cmap="plasma", s=28, edgecolors="none")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("platform speed in every direction, top view", fontsize=9)
    ax.set_aspect("equal", adjustable="datalim")
    fig.colorbar(sc2, ax=ax, shrink=0.85).set_label("m/s (actuator speed limits)")
    cap = result.capacity
    pay = result.payload
    head = (f"payload {pay.mass:g} kg at ({', '.join(f'{c:g}' for c in pay.com)}) m: "
            + ("held at every pose" if result.holds else "NOT held at every pose")
            + f"; capacity {cap.mass:.3g} kg (limited by {cap.joint}); "
            f"slowest {np.nanmin(speed) if np.isfinite(speed).any() else float('nan'):.3g} m/s")
    fig.suptitle((title + "\n" if title else "") + head, fontsize=10)
    return fig


def save_loads_plot(result: Loads, path, out=None, title: str = "") -> Path:
    """Write :func:`loads_figure` as a PNG at ``path`` (atomically, or into the
    :class:`~modular_pkm.io.outputs.OutputSet` ``out``)."""
    from modular_pkm.io.outputs import joined

    path = Path(path)
    with joined(out) as o:
        o.write_bytes(path, png_bytes(loads_figure(result, title)))
    return path
