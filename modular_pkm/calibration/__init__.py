"""Self-calibration from leg-end distance errors (seed paper, section 4).

Yang, Chen, Lim, Yeo, "Self-calibration of three-legged modular reconfigurable
parallel robots based on leg-end distance errors".  Every joint of every leg
is read (the passive ones too), so each pose gives the leg ends ``p_i`` by the
local POE forward kinematics of the legs alone (eq. 8/12) and three leg-end
distances that must equal the platform's anchor distances ``a_12, a_23, a_31``.

Error model (section 4.2-4.3, :mod:`.model`):

* per leg, each initial pose ``T_{j-1,j}(0)`` is corrected on the left by a
  twist ``dt_j = (dv, dw)`` expressed in frame ``j-1``:
  ``T_new = exp(dt_j^) T_old`` (eq. 14, 30), and the leg-end point by ``dp'``
  (frame ``n``): 6n+3 parameters per leg (21 for the paper's 3-joint legs);
* the leg-end Jacobian ``dp_i = J_i dt_i`` (eq. 19);
* the distance rows ``da_ik = u_ik^T (J_k dt_k - J_i dt_i)`` (eq. 21-23);
* the "modified" model with the anchor distances unknown: ``y = [J  -I] x``
  (eq. 27), 66 parameters for three 3-joint legs, stacked over poses (eq. 28)
  and solved by SVD (eq. 29, :mod:`.identification`), iterated with the update
  of eq. (30) (:mod:`.fit`); the fit is measured by the RMS leg-end distance
  error of eq. (31).

What this package adds to the paper:

* **Identifiability.**  The stacked matrix is rank deficient (24 exact null
  directions for the paper robot: the pose of the whole robot, and per joint a
  rotation about and a slide along its axis that the next frame absorbs).  The
  step is the minimum-norm solution in the identified subspace (truncated
  SVD, relative tolerance :data:`RANK_RTOL`), and the report (:mod:`.report`)
  gives the rank, the singular values, the condition number and the
  observability index O1.
* **Gauge.**  With every joint reading an angle, scaling every translation and
  every distance by the same factor leaves all distance errors zero: an exact
  null direction at a fitted model, weakly visible at a wrong one (rank 42 at
  the nominal paper robot, 41 at the calibrated one).  Unpinned, the iteration
  drifts along it (the paper's Table II shrinks the platform by 3.6 mm).  We pin it
  by user-given anchor distances or, by default, by holding the perimeter
  ``a_12 + a_23 + a_31`` at its nominal value: a linear equality constraint on
  every step, solved in the constraint's null space.  A robot with a linear
  axis measures length; then the scale is observable and is left free.
* **Damping.**  A step that makes the RMS worse is halved until it does not.
* **Noise** (the default estimator, :func:`.fit.fit_map`).  Readings are noisy
  (errors in variables): each pose's residual is whitened by the covariance its
  reading noise induces (:mod:`.noise`), the corrections get a Gaussian prior
  from the modules' assembly tolerances (:mod:`.prior`, MAP), a robust loss
  (Cauchy IRLS) limits gross errors, and the noise level is estimated or given.
  ``prior='none'`` is the paper's plain method.
* **Trust.**  A fit that reached a degenerate model (collapsed rank, leg ends
  that stop moving, a residual far below the noise, corrections beyond the
  tolerances) is reported as a failure, never as converged (:mod:`.trust`);
  :mod:`.uncertainty` gives the covariance, standard deviations, correlations
  and predicted leg-end accuracy.

:func:`calibrate` (:mod:`.procedure`) runs it all on a loaded robot and returns a
:class:`CalibrationResult` (:mod:`.result`), whose ``report`` is the JSON of ``modular-pkm calibrate``.
Validation of a robot against readings is :mod:`modular_pkm.experiment.validation`.
Units are SI: m and rad.  All per-pose work is vectorised in numpy.
"""
from modular_pkm.calibration.corrections import frame_corrections, place_anchors
from modular_pkm.calibration.error_model import (
                  apply_correction,
                  distance_jacobian_wrt_parameters,
                  identification_matrix,
                  leg_end_distances,
                  leg_end_jacobian_wrt_parameters,
                  position_transition,
                  rms_distance_error,
                  scale_direction,
                  scale_visibility,
)
from modular_pkm.calibration.fit import (
                  DEFAULT_MAX_ITER,
                  MAX_HALVINGS,
                  RMS_FLOOR,
                  RMS_RTOL,
                  STEP_TOL,
                  FitResult,
                  fit_chains,
                  fit_map,
)
from modular_pkm.calibration.identification import (
                  RANK_RTOL,
                  SCALE_VISIBILITY_TOL,
                  Gauge,
                  Step,
                  choose_gauge,
                  column_scale,
                  constrained_tsvd,
                  constraint_basis,
                  gauge_constraints,
                  identifiability,
                  qr_reduce,
                  structural_rank,
)
from modular_pkm.calibration.parameters import ParameterLayout
from modular_pkm.calibration.prior import Prior, catalogue_tolerances, tolerance_prior
from modular_pkm.calibration.procedure import calibrate
from modular_pkm.calibration.report import HeldOut, Outliers
from modular_pkm.calibration.result import CalibrationResult
from modular_pkm.calibration.trust import TrustCheck, trust_checks
from modular_pkm.calibration.uncertainty import Uncertainty
from modular_pkm.model.readings import CalibrationWarning, check_measurements
from modular_pkm.support.blas import single_threaded_blas

__all__ = [
    "RANK_RTOL", "SCALE_VISIBILITY_TOL", "DEFAULT_MAX_ITER", "STEP_TOL", "RMS_RTOL", "RMS_FLOOR", "MAX_HALVINGS",
    "CalibrationWarning",
    "ParameterLayout",
    "position_transition",
    "leg_end_jacobian_wrt_parameters",
    "leg_end_distances",
    "distance_jacobian_wrt_parameters",
    "identification_matrix",
    "apply_correction",
    "rms_distance_error",
    "scale_direction",
    "scale_visibility",
    "gauge_constraints",
    "choose_gauge",
    "column_scale",
    "qr_reduce",
    "constraint_basis",
    "constrained_tsvd",
    "identifiability",
    "structural_rank",
    "single_threaded_blas",
    "fit_chains",
    "fit_map",
    "Prior",
    "catalogue_tolerances",
    "tolerance_prior",
    "trust_checks",
    "place_anchors",
    "frame_corrections",
    "check_measurements",
    "calibrate",
    "CalibrationResult",
    "TrustCheck",
    "HeldOut",
    "Outliers",
    "Uncertainty",
    "FitResult",
    "Gauge",
    "Step",
]
