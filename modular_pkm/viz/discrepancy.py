"""The leg-end discrepancy between a model and its ghost, as drawn and as said.

Leg-end distances cannot see a motion of the whole model (nor its scale when every
reading is an angle), so two models that predict the same joint readings may sit
apart. The discrepancy is reported raw (each model placing its own base) and after
the best similarity of the ghost's leg ends onto the model's over every shown pose
(:mod:`modular_pkm.viz.alignment`); the segments are drawn a 1-2-5 magnification
long so that a sub-millimetre difference shows at the robot's scale.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from modular_pkm.viz.alignment import Similarity, gauge_free_residuals
from modular_pkm.viz.configurations import file_name
from modular_pkm.viz.model_nodes import ANCHOR_MARKER

__all__ = ["Discrepancy", "leg_end_discrepancy", "auto_magnification", "nice_magnification",
           "discrepancy_sentence", "VISIBLE_DISCREPANCY", "MAX_AUTO_MAGNIFY"]

#: the automatic magnification draws the largest discrepancy this fraction of the robot's size long
DRAWN_DISCREPANCY = 0.15
#: the largest automatic magnification of discrepancy segments (beyond it, noise is drawn)
MAX_AUTO_MAGNIFY = 1000.0
#: the smallest gauge-free discrepancy worth magnifying (m)
VISIBLE_DISCREPANCY = 1e-6


@dataclass(frozen=True)
class Discrepancy:
    """Leg-end distances (n,k) over n poses: ``raw`` and ``gauge_free`` (after ``gauge``, the best
    similarity of the ghost onto the model, with scale iff ``scale_free``); ``aligned`` (n,k,3) the
    ghost's leg ends moved by ``gauge``."""

    raw: np.ndarray
    gauge_free: np.ndarray
    gauge: Similarity
    scale_free: bool
    aligned: np.ndarray


def leg_end_discrepancy(A, B, scale_free: bool) -> Discrepancy:
    """The discrepancy of the ghost's leg ends ``B`` (n,k,3) to the model's ``A`` (n,k,3).

    ``raw = |A - B|``; ``gauge_free = |A - g(B)|`` with ``g`` the similarity minimising
    ``sum |A - g(B)|^2`` over every pose and leg at once (one gauge for the whole picture).
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    res, gauge = gauge_free_residuals(A.reshape(-1, 3), B.reshape(-1, 3), scale=scale_free)
    return Discrepancy(raw=np.linalg.norm(A - B, axis=2), gauge_free=res.reshape(A.shape[:2]), gauge=gauge,
                       scale_free=scale_free, aligned=gauge.apply(B.reshape(-1, 3)).reshape(B.shape))


def nice_magnification(target: float, largest: float) -> float:
    """A 1-2-5 factor (at least 1) that draws ``largest`` about ``target`` long."""
    if largest <= 0 or largest >= target:
        return 1.0
    raw = target / largest
    decade = 10.0 ** np.floor(np.log10(raw))
    return float(max(m * decade for m in (1, 2, 5) if m * decade <= raw))


def auto_magnification(largest: float, size: float, marker_radius: float) -> float:
    """The default factor: the largest gauge-free discrepancy drawn about 15 % of the robot's ``size``
    and at least four anchor-marker radii (a bar must leave the markers), at most ``MAX_AUTO_MAGNIFY``;
    1 below a micrometre (nothing to magnify)."""
    if largest < VISIBLE_DISCREPANCY:
        return 1.0
    target = max(DRAWN_DISCREPANCY * size, 4 * ANCHOR_MARKER * marker_radius)
    return min(MAX_AUTO_MAGNIFY, nice_magnification(target, largest))


def discrepancy_sentence(view, other: Optional[Discrepancy] = None, robot=None) -> str:
    """One sentence with both figures and which is which (the CLI and the page say it): of the
    view's ghost, or of ``other``, the discrepancy of the compared model ``robot`` (not drawn as segments)."""
    if other is None:
        d, g, scale_free = view.discrepancy, view.discrepancy_gauge_free, view.scale_free
        drawn = (f"drawn {view.magnify:g}x from the leg ends" if g.max() >= VISIBLE_DISCREPANCY or view.magnify != 1
                 else "below 1 µm: nothing to magnify")
        ghost = Path(view.compare_label).name if view.compare_label else file_name(view.compare)
    else:
        d, g, scale_free = other.raw, other.gauge_free, other.scale_free
        drawn = "not drawn (the segments are the first ghost's)"
        ghost = Path(view.actual_label).name if getattr(view, "actual_label", None) else file_name(robot)
    what = "rigid motion and scale" if scale_free else "rigid motion"
    return (f"leg-end discrepancy to {ghost} after removing the best {what} (the gauge "
            f"the joint readings cannot see): max {_mm(g.max())}, RMS {_mm(np.sqrt(np.mean(g ** 2)))}; "
            f"raw, as each model places its base: max {_mm(d.max())}, RMS {_mm(np.sqrt(np.mean(d ** 2)))}, "
            f"over {d.shape[0]} pose(s); {drawn}")


def _mm(x: float) -> str:
    """A length in m as mm with 4 significant digits (8.323 mm, 2.1e-09 mm)."""
    return f"{1e3 * float(x):.4g} mm"
