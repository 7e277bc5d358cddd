"""Kinematics of modular parallel robots: IK, forward displacement, workspace.

Seed paper, section 3. Each leg i is a serial chain in local POE form (eq. 7-8)
from the base B to its leg end A_i,

    p_i(q_i) = T_B,i1(0) e^{s_i1 q_i1} ... T_i(n-1),in(0) e^{s_in q_in} p'_i        (8)

and the platform pose T_B,A puts the anchors at p_i = T_B,A p''_i (eq. 11). The
loops close when each leg end meets its anchor (a spherical joint).

* :mod:`.legs` -- leg-end points, their joint Jacobians and the leg-end distances'
  joint Jacobian (one home for each), limits, index sets.
* :mod:`.ik` -- inverse kinematics (sec. 3.3), leg by leg: Paden-Kahan
  subproblems where two consecutive revolute axes intersect (the paper's RRR
  legs, :mod:`.paden_kahan`), damped least squares on the POE leg Jacobian for
  any other leg.
* :mod:`.forward` -- forward displacement (sec. 3.2): sensor-based (all joints
  known: fit the platform frame to the leg ends) and numerical (active joints
  known: Newton on the leg-end distances, eq. 9-10, then the sensor-based fit).
* :mod:`.held` -- a leg with its active joints held: its end as a function of
  the passive joints alone (what the forward displacement iterates on).
* :mod:`.vec3` -- batched 3-vector and 3x3 algebra written out (cheaper than
  numpy's general routines on thousands of 3-vectors).
* :mod:`.actuation` -- the actuation Jacobian and its condition number (a
  singularity measure).
* :mod:`.modes` -- the working mode (home pose and leg branches), resolved
  once where a robot is loaded: from the sidecar, the readings, or the documented
  search; :func:`load_robot`.
* :mod:`.workspace` -- random reachable poses around home.
* :mod:`.statics` -- closed-loop statics (the active efforts that hold a pose and a
  payload, Pinocchio's gravity and closure Jacobians), the platform speed the actuators'
  speed limits allow, and the payload capacity over a set of poses.

Everything works on a :class:`~modular_pkm.model.kinematic_model.KinematicModel` or any
:class:`~modular_pkm.model.robot.Robot` (its ``kin``), through the legs' POE chains;
IK, forward displacement and sampling start from the working mode, so they
stay in the machine's assembly mode. The POE Jacobians
are checked against Pinocchio's frame and constraint Jacobians in the tests.
The batch functions are numpy-vectorised over poses. Units are SI (m, rad).
"""
from modular_pkm.kinematics.actuation import actuation_condition, actuation_condition_batch, actuation_jacobian
from modular_pkm.kinematics.forward import (
                                            FD_REASONS,
                                            NEWTON_TOL,
                                            SINGULAR_TOL,
                                            FDResult,
                                            anchors_with_distances,
                                            distance_jacobian_wrt_passive,
                                            fit_platform,
                                            forward_displacement,
                                            forward_displacement_batch,
                                            sensor_forward_displacement,
                                            sensor_forward_displacement_batch,
)
from modular_pkm.kinematics.ik import (
                                            IKResult,
                                            PlatformIKResult,
                                            leg_ik,
                                            leg_ik_batch,
                                            leg_ik_newton,
                                            platform_ik,
                                            platform_ik_batch,
)
from modular_pkm.kinematics.legs import (
                                            REASONS,
                                            SOLVED_TOL,
                                            Status,
                                            anchors_in_base,
                                            distance_jacobian_wrt_joints,
                                            index_sets,
                                            jacobian_wrt_joints_from_frames,
                                            leg_branch_signs,
                                            leg_end_jacobian_wrt_joints,
                                            leg_ends,
                                            leg_ends_from_frames,
                                            leg_limits,
                                            wrap_into_limits,
)
from modular_pkm.kinematics.modes import (
                                            HOME_TIE_RTOL,
                                            CollisionCheck,
                                            general_home_pose,
                                            level_pose,
                                            load_robot,
                                            mode_fits,
                                            readings_branches,
                                            resolve_working_mode,
                                            search_home,
                                            settle_mode,
                                            with_geometry,
                                            with_readings_mode,
                                            as_robot,
)
from modular_pkm.kinematics.paden_kahan import closed_form_geometry
from modular_pkm.kinematics.statics import (
                                            Capacity,
                                            Payload,
                                            PlatformSpeed,
                                            holding_efforts,
                                            payload_capacity,
                                            platform_speed,
)
from modular_pkm.kinematics.vec3 import rotvec_to_matrix
from modular_pkm.kinematics.workspace import sample_poses
from modular_pkm.model.kinematic_model import home_pose, working_mode

__all__ = [
    "IKResult", "PlatformIKResult", "FDResult", "Status", "REASONS", "FD_REASONS",
    "SOLVED_TOL", "NEWTON_TOL", "SINGULAR_TOL", "HOME_TIE_RTOL", "CollisionCheck",
    "leg_limits", "leg_end_jacobian_wrt_joints", "leg_ends", "leg_ends_from_frames", "jacobian_wrt_joints_from_frames",
    "distance_jacobian_wrt_joints", "anchors_in_base", "index_sets", "wrap_into_limits", "leg_branch_signs",
    "leg_ik", "leg_ik_batch", "leg_ik_newton", "closed_form_geometry", "platform_ik", "platform_ik_batch",
    "fit_platform", "anchors_with_distances", "sensor_forward_displacement", "sensor_forward_displacement_batch",
    "distance_jacobian_wrt_passive", "forward_displacement", "forward_displacement_batch",
    "actuation_jacobian", "actuation_condition", "actuation_condition_batch",
    "working_mode", "search_home", "general_home_pose", "settle_mode", "mode_fits", "readings_branches",
    "resolve_working_mode", "load_robot", "as_robot", "with_readings_mode", "with_geometry",
    "home_pose", "level_pose", "sample_poses", "rotvec_to_matrix",
    "Payload", "Capacity", "PlatformSpeed", "holding_efforts", "payload_capacity", "platform_speed",
]
