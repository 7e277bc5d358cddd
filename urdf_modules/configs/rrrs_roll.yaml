# RRRS with a passive roll joint: every leg is an azimuth cube (vertical axis, active), a
# shoulder cube (horizontal axis, active), a tube towards the centre, an elbow connector that
# turns upwards, a passive rotary joint coaxial with the elbow's second arm (the roll axis,
# vertical at q = 0) and a tube across that axis, rising 20 deg, to the spherical joint (the rise
# keeps the roll joint's bearing below the platform plate over the sampled workspace).
name: rrrs_roll
description: three-legged RRRS robot with passive roll joints and elbow connectors
base: {radius: 0.62}
mounts: {radius: 0.5, height: 0.09, angles_deg: [240, 0, 120]}
leg_template:
  - {module: rotary_actuator, model: PR110, xyz: [0, 0, 0.06]}                       # q1 azimuth (active)
  - {module: flange, thickness: 0.07}
  - {module: rotary_actuator, model: PR90, xyz: [0, 0, 0.045], rpy_deg: [-90, 0, 0]}  # q2 shoulder (active)
  - {module: tube, length: 0.3, rpy_deg: [0, 90, 0]}
  - {module: elbow, length1: 0.03, length2: 0.1, angle: 1.5707963267948966}
  - {module: rotary_joint}                                                           # q3 roll (passive)
  - {module: tube, length: 0.15, rpy_deg: [-70, 0, 135]}
  - {module: spherical_joint}
platform:
  radius: 0.3
  anchors: {radius: 0.25, angles_deg: [240, 0, 120]}
