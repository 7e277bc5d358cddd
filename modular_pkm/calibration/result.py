"""What a calibration gives: :class:`CalibrationResult`, its typed parts, and its JSON report.

The report (``modular-pkm calibrate --report``, :attr:`CalibrationResult.report`) is
the result's serialisation: the typed fields below under their report keys (SI units,
lists for arrays), with the sections a user reads less often (singular values, the
corrections, the gauge, notes) kept as they are in ``details``.
"""
from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from modular_pkm.calibration.fit import FitResult
from modular_pkm.calibration.report import HeldOut, Outliers
from modular_pkm.calibration.trust import TrustCheck
from modular_pkm.calibration.uncertainty import Uncertainty, passive_reading_std
from modular_pkm.experiment.validation import Validation
from modular_pkm.model import poe
from modular_pkm.model.kinematic_model import KinematicModel, ModelLike, as_model
from modular_pkm.model.robot import Robot, with_kinematics, write_robot
from modular_pkm.support.arrays import FloatArray
from modular_pkm.support.errors import UserError

#: the report's keys in the order the JSON lists them (typed fields and details together)
REPORT_ORDER = (
    "robot", "converged", "reason", "iterations", "step_halvings", "rms_history_m", "step_norms", "n_poses_fit",
    "n_poses_heldout", "n_parameters", "rank", "rank_initial", "rank_gauged", "rank_generic_poses",
    "scale_direction_gain", "rank_note", "rank_tolerance", "singular_values", "singular_values_initial",
    "singular_values_gauged", "condition_number", "condition_number_ungauged", "condition_number_ungauged_initial",
    "observability_index", "gauge", "leg_end_distances_m", "nominal_leg_end_distances_m", "anchor_points_m",
    "pose_rms_before_m", "pose_rms_after_m", "corrections", "corrections_note", "estimator", "trust_checks",
    "uncertainty", "outliers", "failed_checks", "heldout_passive_rms_rad",
)


@dataclass(frozen=True, eq=False, repr=False)
class CalibrationResult:
    """A calibration (:func:`~modular_pkm.calibration.procedure.calibrate`).

    ``model``: the calibrated kinematic model (in memory, in the nominal robot's
    working mode); ``nominal``: the robot it came from; ``robot``: the calibrated
    :class:`~modular_pkm.model.robot.Robot` (built on first use from a nominal Robot).
    ``converged``: the iteration converged *and* every trust check passed (else
    ``reason`` and ``failed_checks`` say why). ``distances`` (k,): the calibrated anchor
    distances ``distance_names`` (a12, a23, a31), ``nominal_distances`` before;
    ``rms_history``: the RMS leg-end distance error of eq. (31) per iteration (m);
    ``rank`` / ``rank_gauged``: of the identification matrix at the final model,
    gauge-free / with the gauge pinned (what the poses identify); ``n_parameters``;
    ``condition_number`` and ``observability_index`` of the pinned problem;
    ``n_poses`` fitted and ``n_heldout`` held out (``heldout``: their figures);
    ``uncertainty``, ``trust_checks``, ``outliers``. ``details``: the rest of the report
    (singular values, corrections, gauge, estimator, notes); ``fit``: the iteration's
    own record (:class:`~modular_pkm.calibration.fit.FitResult`).

    >>> sim = mp.simulate(paper_robot, 50, seed=6, noise=1e-4)
    >>> result = mp.calibrate(paper_robot, sim.readings)
    >>> result.converged, result.gauge, result.estimator, result.flagged_poses, result.failed_checks
    (True, 'perimeter', 'map', (), ())
    >>> round(result.noise, 4), [c.name for c in result.trust_checks]
    (0.0001, ['rank', 'mobility', 'noise', 'tolerances', 'model', 'outliers'])

    The report is the serialisation of these fields; the calibrated robot is written by its
    writer, URDF and sidecar together:

    >>> import json
    >>> json.loads(result.to_json())["rank_gauged"] == result.rank_gauged == 41
    True
    >>> path = result.write(tmp / "calibrated.urdf")
    >>> sorted(p.name for p in tmp.iterdir())
    ['calibrated.urdf', 'calibrated.yaml']
    >>> "calibrated from 50 poses by modular-pkm (nominal: robot.urdf)" in path.read_text()
    True

    The calibrated model predicts the passive joints to the noise (1e-4 rad), the nominal one
    misses them by the errors' effect:

    >>> bool(mp.validate(result.model, sim.readings).rms < 3e-4 < mp.validate(paper_robot, sim.readings).rms)
    True
    """

    nominal: ModelLike
    model: KinematicModel
    fit: FitResult
    converged: bool
    reason: str
    distance_names: tuple[str, ...]
    distances: FloatArray
    nominal_distances: FloatArray
    rms_history: tuple[float, ...]
    n_poses: int
    n_heldout: int
    n_parameters: int
    rank: int
    rank_gauged: int
    condition_number: float
    observability_index: float
    uncertainty: Uncertainty
    trust_checks: tuple[TrustCheck, ...]
    failed_checks: tuple[str, ...]
    outliers: Outliers
    heldout: Optional[HeldOut]
    details: Mapping[str, Any]

    @property
    def rms(self) -> float:
        """The final RMS leg-end distance error of eq. (31) (m)."""
        return self.rms_history[-1]

    @property
    def iterations(self) -> int:
        return len(self.rms_history) - 1

    @property
    def noise(self) -> float:
        """The joint-reading noise (rad; m for prismatic joints): given, or estimated."""
        return self.uncertainty.sigma

    @property
    def flagged_poses(self) -> tuple[int, ...]:
        """1-based numbers of the fit poses whose residual is beyond the outlier threshold."""
        return self.outliers.flagged_poses

    @property
    def estimator(self) -> str:
        """'map' (errors in variables, tolerance prior, robust loss) or 'plain' (the paper's)."""
        return str(self.details["estimator"]["kind"])

    @property
    def gauge(self) -> str:
        """What pins the scale: 'perimeter', 'known_distances' or 'none' (observable)."""
        return str(self.details["gauge"]["kind"])

    @property
    def chains(self) -> list[poe.Chain]:
        """The calibrated legs as local-POE chains."""
        return self.model.chains

    @property
    def anchor_points(self) -> FloatArray:
        """The calibrated anchors p''_i (k,3)."""
        return self.model.anchor_points

    @functools.cached_property
    def robot(self) -> Robot:
        """The calibrated :class:`~modular_pkm.model.robot.Robot`, built in memory from the
        nominal one (its URDF with the calibrated joint origins; nothing is written)."""
        if not isinstance(self.nominal, Robot):
            raise TypeError("the calibrated Robot needs a nominal Robot (with its URDF); use .model")
        return with_kinematics(self.nominal, self.model)

    @functools.cached_property
    def report(self) -> dict[str, Any]:
        """The JSON report (a dict of plain values): the typed fields under their report keys
        and ``details``, in :data:`REPORT_ORDER`."""
        typed: dict[str, Any] = {
            "converged": self.converged, "reason": self.reason, "iterations": self.iterations,
            "rms_history_m": list(self.rms_history), "n_poses_fit": self.n_poses, "n_poses_heldout": self.n_heldout,
            "n_parameters": self.n_parameters, "rank": self.rank, "rank_gauged": self.rank_gauged,
            "condition_number": self.condition_number, "observability_index": self.observability_index,
            "leg_end_distances_m": dict(zip(self.distance_names, self.distances.tolist())),
            "nominal_leg_end_distances_m": dict(zip(self.distance_names, self.nominal_distances.tolist())),
            "trust_checks": [c.to_dict() for c in self.trust_checks],
            "uncertainty": self.uncertainty.to_dict(), "outliers": self.outliers.to_dict(),
        }
        if self.failed_checks:
            typed["failed_checks"] = list(self.failed_checks)
        if self.heldout is not None:
            typed["heldout_passive_rms_rad"] = self.heldout.to_dict()
        both = {**self.details, **typed}
        return {k: both[k] for k in (*REPORT_ORDER, *both) if k in both} if both else {}

    def prediction_std(self, readings: Any) -> FloatArray:
        """Per pose of ``readings`` (n, N) and passive joint: the std of the error ``validate``
        measures (the calibrated prediction from the active readings minus the passive
        readings), from the recommended covariance and the reading noise
        (:func:`.uncertainty.passive_reading_std`)."""
        cov = self.uncertainty.covariance_recommended
        assert cov is not None, "calibrate() gives every result its recommended covariance"
        per_joint = self.details["estimator"]["noise"].get("per_joint")      # a noise stated per joint or kind
        scale = None if per_joint is None else np.array([per_joint[n] for n in self.model.joint_names]) / self.noise
        return passive_reading_std(self.model, np.asarray(readings, dtype=float), cov, self.noise, scale)

    def validate(self, readings: Any, *, label: Optional[str] = None) -> Validation:
        """:func:`~modular_pkm.experiment.validation.validate` the calibrated model on ``readings``
        (array or CSV path) with each error's 95 % interval (``within``, ``coverage``).

        Readings of the same robot the fit did not see: about 95 % of the passive errors are
        inside their intervals (here 60 of 60):

        >>> sim = mp.simulate(paper_robot, 70, seed=6, noise=1e-4)
        >>> result = mp.calibrate(paper_robot, sim.readings[:50])
        >>> v = result.validate(sim.readings[50:])
        >>> v.within.shape, bool(v.coverage >= 0.9)
        ((20, 3), True)
        """
        from modular_pkm.experiment.validation import validate
        from modular_pkm.io.measurements import read_readings

        if isinstance(readings, (str, os.PathLike)):
            label = str(readings) if label is None else label
            readings = read_readings(readings, self.model)
        v = validate(self.model, readings, label=label)
        return v.with_intervals(self.prediction_std(readings))

    def to_json(self) -> str:
        """The report as JSON text (what ``modular-pkm calibrate --report`` writes): plain
        numbers and lists, so any JSON reader takes it."""
        return report_json(self.report)

    def write(self, path: Any, force: bool = False, out: Any = None, measurements: Any = None) -> Path:
        """Write the calibrated URDF + sidecar (only the affected origins change; the
        sidecar keeps the working mode), atomically or into the
        :class:`~modular_pkm.io.outputs.OutputSet` ``out``: :func:`~modular_pkm.model.robot.write_robot`.

        ``measurements``: the file the readings came from, named in the URDF's header.
        Refuses (UserError) when the calibration did not converge, unless ``force``.
        """
        if not self.converged and not force:
            raise UserError(f"{path}: not written: the calibration did not converge ({self.reason})")
        of = f" of {Path(measurements).name}" if measurements else ""
        return write_robot(self.robot, path, note=f"calibrated from {self.n_poses} poses{of}", out=out)

    def write_report(self, path: Any, out: Any = None) -> Path:
        """Write the JSON report (:meth:`to_json`), atomically or into the OutputSet ``out``."""
        from modular_pkm.io.outputs import joined
        from modular_pkm.io.sidecar import sidecar_path
        nominal = getattr(self.nominal, "urdf_path", None)       # None: calibrated from a model
        inputs = [nominal, sidecar_path(nominal)] if nominal is not None else []
        with joined(out, inputs=inputs) as o:
            o.write_text(path, self.to_json())
        return Path(path)

    def __repr__(self) -> str:
        state = "converged" if self.converged else f"NOT converged ({_clip(self.reason, 70)})"
        return (f"CalibrationResult({as_model(self.nominal).name!r}: {state}; RMS {self.rms:.3g} m after "
                f"{self.iterations} iterations, rank {self.rank_gauged} of {self.n_parameters}, {self.n_poses} poses, "
                f"reading noise {self.noise:.3g} ({'given' if self.uncertainty.sigma_given else 'estimated'}))")


def report_json(report: Mapping[str, Any]) -> str:
    """A report as JSON text any reader takes: a number that is not finite (a figure that could
    not be computed) is written as null, since JSON has no NaN or Infinity.

    >>> report_json({"a": [1.5, float("nan")], "b": {"c": float("inf")}}).split()
    ['{', '"a":', '[', '1.5,', 'null', '],', '"b":', '{', '"c":', 'null', '}', '}']
    """
    return json.dumps(_finite(report), indent=2, allow_nan=False) + "\n"


def _finite(v: Any) -> Any:
    if isinstance(v, float):
        return v if np.isfinite(v) else None
    if isinstance(v, Mapping):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    return v


def _clip(text: str, n: int) -> str:
    return text if len(text) <= n else text[:n - 3] + "..."
