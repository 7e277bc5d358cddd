# The RRRS robot of the seed paper, section 5 (Yang, Chen, Lim, Yeo).
# Its kinematics are exactly the paper's nominal model (eq. 8):
#   T_B,i0   : leg mounts on a 500 mm circle, 90 mm above the base, facing the centre
#   T_i0,i1  : Ry(90 deg), 90 mm along x            -> first actuator
#   T_i1,i2  : Ry(-90) Rz(180), -330 mm along x     -> tube of 330 mm, second actuator
#   T_i2,i3  : rows (0 1 0; 0 0 -1; -1 0 0), no offset -> pivot joint (passive, measured)
#   p'_i     : (0, -330, 0) mm                      -> tube of 330 mm, spherical joint
#   p''_i    : anchors on a 410 mm circle, so the anchor distances are 410*sqrt(3) mm.
# Every joint axis is the local z of its frame, s = (0, 0, 0, 0, 0, 1).
# Buildable (collision-free over the sampled workspace, `modular-pkm info` lists any overlap):
#   the pivot axis passes through the PR90 cube's centre (T_i2,i3 has no offset), so its clevis
#   sits 120 mm along the pin beside the cube (offset), and the 330 mm leg link p' is a straight
#   tube from the clevis to the ball (length sqrt(330^2 + 120^2) mm, tilted back to p'): the
#   kinematics stay eq. (8). The second cubes swing down to the height of the base plate, so the
#   plate's radius is 440 mm, the inner edge of the leg mount blocks (the primitive library's base
#   is a disc; a real one would be a three-armed plate under the mounts).
name: paper_rrrs
description: three-legged RRRS modular parallel robot (seed paper, section 5)
base: {radius: 0.44}
mounts: {radius: 0.5, height: 0.09, angles_deg: [240, 0, 120]}
leg_template:
  - {module: rotary_actuator, model: PR110, xyz: [0.09, 0, 0], rpy_deg: [0, 90, 0]}   # q_i1 (active)
  - {module: tube, length: 0.33, rpy_deg: [0, -90, 0]}
  - {module: rotary_actuator, model: PR90, rpy_deg: [0, 0, 180]}                     # q_i2 (active)
  - {module: pivot_joint, rpy_deg: [90, 90, 0], offset: 0.12}                         # q_i3 (passive)
  - {module: tube, length: 0.35114099732158877, xyz: [0, 0, 0.12], rpy_deg: [109.98310652189998, 0, 0]}  # -> p'
  - {module: spherical_joint}
platform:
  radius: 0.46
  anchors: {radius: 0.41, angles_deg: [240, 0, 120]}
