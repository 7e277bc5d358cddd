# PRRS: a three-legged robot with a linear actuator at the foot of every leg.
# Each leg: a vertical linear axis (active), a rotary cube on its carriage whose axis is
# tangent to the mount circle (active: swings the leg in its radial plane), a passive pivot
# across the tube (lets the leg swing sideways), a tube to the spherical joint.
name: prrs
description: three-legged PRRS robot (vertical linear actuators)
base: {radius: 0.62}
mounts: {radius: 0.5, height: 0.09, angles_deg: [240, 0, 120]}
leg_template:
  - {module: linear_actuator, model: PL80, stroke: 0.4}                               # q1 (active, m)
  - {module: rotary_actuator, model: PR90, xyz: [0.115, 0, 0.2], rpy_deg: [-90, 0, 0]}  # q2 (active)
  - {module: tube, length: 0.16, rpy_deg: [0, 90, 0]}
  - {module: pivot_joint, rpy_deg: [-90, 0, 0]}                                       # q3 (passive)
  - {module: tube, length: 0.14, rpy_deg: [90, 0, 0]}
  - {module: spherical_joint}
platform:
  radius: 0.25
  anchors: {radius: 0.2, angles_deg: [240, 0, 120]}
