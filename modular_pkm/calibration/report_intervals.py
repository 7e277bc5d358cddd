"""Intervals on new readings from a calibration report: what ``validate --report`` uses.

A calibrated URDF carries the calibrated geometry but not how well it is known. The report
``calibrate --report`` writes carries that: the recommended covariance of the error
parameters (``uncertainty.covariance_recommended``, layout order, SI units) and the reading
noise (``uncertainty.sigma``; per joint in ``estimator.noise.per_joint`` when it was stated
so). With them each passive error ``validate`` measures gets its standard deviation
(:func:`.uncertainty.passive_reading_std`): ``J_p^-1 (A Sigma A^T + sigma^2 J_q D^2 J_q^T) J_p^-T``.

The report is a file, so it is checked before it is used: plain JSON (no NaN or Infinity),
the parameter names of this robot, leg-end distances equal to this URDF's (a report of
another calibration, or of the nominal robot, is refused), a finite symmetric covariance
with no negative direction beyond round-off. After an end-effector calibration the URDF is
the self-calibrated mechanism times the tracker's scale: the lengths among the parameters
(and their covariance) are scaled alike, the angles not.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.calibration.uncertainty import parameter_names, passive_reading_std
from modular_pkm.io.inputs import read_text
from modular_pkm.model.kinematic_model import KinematicModel, anchor_distances, anchor_pair_names
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.errors import UserError

__all__ = ["ReportIntervals", "read_report_intervals"]

#: a report with every per-pose figure of 8,192 poses is a few MB; beyond this it is not one
REPORT_BYTES_LIMIT = 64 * 2 ** 20
#: the report's distances and the URDF's agree to this (m): the URDF keeps 17 digits, a
#: different calibration of the same robot differs by micrometres
SAME_DISTANCE_M = 1e-8


@dataclass(frozen=True, eq=False)
class ReportIntervals:
    """The covariance ``cov`` (n, n), noise ``sigma`` and per-joint ``joint_scale`` (N,) or None of a report."""

    cov: FloatArray
    sigma: float
    joint_scale: Optional[FloatArray]
    path: str

    def passive_std(self, model: KinematicModel, readings: FloatArray) -> FloatArray:
        """Per pose of ``readings`` (n, N) and passive joint: the std of its ``validate`` error."""
        return passive_reading_std(model, readings, self.cov, self.sigma, self.joint_scale)


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


def _section(report: Any, path: str, *keys: str) -> Any:
    node = report
    for key in keys:
        if not isinstance(node, dict) or key not in node:
            raise UserError.at(path, f"has no {'.'.join(keys)}: not a calibration report of modular-pkm "
                                     "(write one with calibrate --report)")
        node = node[key]
    return node


def _optional(report: Any, *keys: str) -> Any:
    """The value under ``keys`` (nested dicts), or None where a level is missing or not a dict."""
    node = report
    for key in keys:
        node = node.get(key) if isinstance(node, dict) else None
    return node


def _number(value: Any) -> float:
    """A JSON number as a float, NaN for anything else (a bool, a string, a list)."""
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else float("nan")


def _matrix(value: Any, n: int, path: str) -> FloatArray:
    try:
        cov = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise UserError.at(path, "uncertainty.covariance_recommended is not a matrix of numbers") from None
    if cov.shape != (n, n) or not np.all(np.isfinite(cov)):
        raise UserError.at(path, f"uncertainty.covariance_recommended is not a finite {n} x {n} matrix "
                                 f"(shape {cov.shape})")
    scale = max(float(np.abs(cov).max()), np.finfo(float).tiny)
    if np.abs(cov - cov.T).max() > 1e-9 * scale or np.linalg.eigvalsh(0.5 * (cov + cov.T)).min() < -1e-9 * scale:
        raise UserError.at(path, "uncertainty.covariance_recommended is not a covariance (not symmetric, "
                                 "or a negative variance)")
    out: FloatArray = 0.5 * (cov + cov.T)
    return out


def _noise(report: dict[str, Any], model: KinematicModel, path: str) -> tuple[float, Optional[FloatArray]]:
    given = _section(report, path, "uncertainty", "sigma")
    sigma = _number(given)
    if not (np.isfinite(sigma) and sigma >= 0):
        raise UserError.at(path, f"uncertainty.sigma {given!r} is not a reading noise (a number >= 0)")
    per_joint = _optional(report, "estimator", "noise", "per_joint")
    if per_joint is None:
        return sigma, None
    names = list(model.joint_names)
    if not isinstance(per_joint, dict) or sorted(per_joint) != sorted(names):
        raise UserError.at(path, "estimator.noise.per_joint does not name this robot's joints")
    values = np.array([_number(per_joint[n]) for n in names])
    if not np.all(np.isfinite(values) & (values > 0)):
        raise UserError.at(path, "estimator.noise.per_joint has a noise that is not a number > 0")
    return float(values.max()), values / values.max()


#: the parameters that are lengths (frame translations, leg-end points, anchor distances): an
#: end-effector calibration's scale multiplies them; the rotations (``dw``) it leaves
_LENGTH_COMPONENTS = ("dv_", "dp_", "a")


def _tool_scale(report: dict[str, Any], path: str) -> float:
    """The scale an end-effector calibration (``calibrate --tracker``) gave the written mechanism, else 1."""
    if not _optional(report, "end_effector", "scale", "identified"):
        return 1.0
    given = _optional(report, "end_effector", "scale", "value")
    value = _number(given)
    if not 0.5 < value < 2.0:                        # NaN included
        raise UserError.at(path, f"end_effector.scale.value {given!r} is not a scale near 1")
    return value


def read_report_intervals(path: Any, model: KinematicModel) -> ReportIntervals:
    """The intervals of the calibration report at ``path`` for the calibrated ``model``;
    :class:`UserError` (one line naming the file) when it is not such a report.

    >>> sim = mp.simulate(paper_robot, 60, seed=4, noise=1e-4)
    >>> result = mp.calibrate(paper_robot, sim.readings[:50])
    >>> _ = (tmp / "cal.json").write_text(result.to_json())
    >>> got = read_report_intervals(tmp / "cal.json", result.model)
    >>> bool(np.allclose(got.passive_std(result.model, sim.readings[50:]), result.prediction_std(sim.readings[50:])))
    True
    >>> read_report_intervals(tmp / "cal.json", paper_robot.kin)
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: ...cal.json: a report of another calibration: its leg-end distances differ ...
    """
    where = str(path)
    text = read_text(path, limit=REPORT_BYTES_LIMIT)
    try:
        report = json.loads(text, parse_constant=_no_constant)
    except (ValueError, RecursionError) as exc:
        raise UserError.at(where, f"is not JSON ({str(exc).splitlines()[0][:120]})") from None
    names = _section(report, where, "uncertainty", "parameter_names")
    layout = ParameterLayout(tuple(c.n for c in model.chains))
    mine = parameter_names(layout.labels([leg.name for leg in model.legs], [leg.joint_names for leg in model.legs]))
    if not isinstance(names, list) or tuple(names) != mine:
        raise UserError.at(where, "is a calibration report of another robot (its parameters are not this robot's)")
    distances = _section(report, where, "leg_end_distances_m")
    pairs = anchor_pair_names(len(model.legs))
    try:
        theirs = np.array([distances[p] for p in pairs], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise UserError.at(where, f"leg_end_distances_m does not give {', '.join(pairs)} as numbers") from None
    # with a tracker the URDF is the mechanism times the tool fit's scale (lengths scaled, angles not)
    scale = _tool_scale(report, where)
    gap = float(np.max(np.abs(scale * theirs - anchor_distances(model)), initial=0.0))
    if not gap <= SAME_DISTANCE_M:
        raise UserError.at(where, f"a report of another calibration: its leg-end distances differ from the "
                                  f"model's by up to {gap:.3g} m")
    cov = _section(report, where, "uncertainty").get("covariance_recommended")
    if cov is None:
        raise UserError.at(where, "has no covariance (a report written by an older modular-pkm, or streamed "
                                  "without one): re-run calibrate --report")
    sigma, joint_scale = _noise(report, model, where)
    lengths = np.array([n.rsplit("/", 1)[-1].startswith(_LENGTH_COMPONENTS) for n in mine])
    D = np.where(lengths, scale, 1.0)
    return ReportIntervals(D[:, None] * _matrix(cov, layout.n, where) * D[None, :], sigma, joint_scale, where)
