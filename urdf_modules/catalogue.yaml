# modular-pkm module catalogue: every dimension, mass, limit and drive figure the xacro macros use.
# SI units (m, kg, rad, N or N*m, m/s or rad/s, N*m*s/rad or N*s/m).
#
# Every number has its provenance in the entry's `source` map (checked when the catalogue is
# loaded: a number without a source is an error). A provenance starts with one of
#   "datasheet: ..."         a manufacturer's datasheet (none at hand while writing this file);
#   "description file: ..."  a public robot description file (URDF/xacro) of real modules;
#   "nominal: ..."           the size that defines the module family (cube edge, rail section);
#   "estimated: <reason>"    our engineering estimate, with the reason.
# The public Schunk LWA description (PowerCube-family modules; Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94))
# gives per joint: effort 370 N*m (joints 1-2), 176 (3-4), 41.6 (5), 20.1 (6), 9.6 (7); velocity
# 2.0 rad/s; limits +-2*pi for the rotary joints (+-1.97 / +-2.08 / +-1.8 rad for the bending ones);
# damping 10 (joints 1-2) and 5 N*m*s/rad; link masses 1.1 to 6.0 kg. Mapping those joints to our
# cube sizes (largest modules at the shoulder) is our reading: PR110 <- joints 1-2, PR90 <- 3-4,
# PR70 <- 5. Gear ratio and rotor inertia are not in that file (null, with the reason); URDF has no
# element for them. Effort and velocity go into each joint's <limit>, damping and friction into
# its <dynamics>. Replace any number with a measured one where you have it.

rotary_actuators:          # PowerCube-style rotary module: cube housing + output flange
  PR70:
    cube: 0.070
    flange_diameter: 0.060
    flange_thickness: 0.010
    mass: 2.3
    output_mass: 0.3
    effort: 41.6
    velocity: 2.0
    lower: -3.14159        # software limits (one turn): the hardware allows +-2 pi
    upper: 3.14159
    hardware_lower: -6.2831853
    hardware_upper: 6.2831853
    damping: 5.0
    friction: 0.0
    gear_ratio: null
    rotor_inertia: null
    source:
      cube: "nominal: PowerCube size series, 70 mm cube"
      flange_diameter: "estimated: output flange a little smaller than the cube face"
      flange_thickness: "estimated: flange plate"
      mass: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_5_link mass 2.31 kg (module with its connection parts)"
      output_mass: "estimated: flange and output shaft, about an eighth of the module"
      effort: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_5_joint limit effort"
      velocity: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), every arm joint"
      lower: "estimated: software limit of one turn each way keeps IK branches unique"
      upper: "estimated: as lower"
      hardware_lower: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_5_joint limit"
      hardware_upper: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_5_joint limit"
      damping: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_5_joint dynamics"
      friction: "estimated: not given in the description file; 0 as there"
      gear_ratio: "unknown: not in the public description file"
      rotor_inertia: "unknown: not in the public description file"
  PR90:
    cube: 0.090
    flange_diameter: 0.080
    flange_thickness: 0.012
    mass: 3.7
    output_mass: 0.4
    effort: 176.0
    velocity: 2.0
    lower: -3.14159
    upper: 3.14159
    hardware_lower: -6.2831853
    hardware_upper: 6.2831853
    damping: 5.0
    friction: 0.0
    gear_ratio: null
    rotor_inertia: null
    source:
      cube: "nominal: PowerCube size series, 90 mm cube"
      flange_diameter: "estimated: output flange a little smaller than the cube face"
      flange_thickness: "estimated: flange plate"
      mass: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_4_link mass 3.67 kg (commented-out figure)"
      output_mass: "estimated: flange and output shaft, about a tenth of the module"
      effort: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_3_joint / arm_4_joint limit effort"
      velocity: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), every arm joint"
      lower: "estimated: software limit of one turn each way keeps IK branches unique"
      upper: "estimated: as lower"
      hardware_lower: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_3_joint limit"
      hardware_upper: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_3_joint limit"
      damping: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_3_joint / arm_4_joint dynamics"
      friction: "estimated: not given in the description file; 0 as there"
      gear_ratio: "unknown: not in the public description file"
      rotor_inertia: "unknown: not in the public description file"
  PR110:
    cube: 0.110
    flange_diameter: 0.100
    flange_thickness: 0.014
    mass: 5.7
    output_mass: 0.6
    effort: 370.0
    velocity: 2.0
    lower: -3.14159
    upper: 3.14159
    hardware_lower: -6.2831853
    hardware_upper: 6.2831853
    damping: 10.0
    friction: 0.0
    gear_ratio: null
    rotor_inertia: null
    source:
      cube: "nominal: PowerCube size series, 110 mm cube"
      flange_diameter: "estimated: output flange a little smaller than the cube face"
      flange_thickness: "estimated: flange plate"
      mass: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_2_link mass 5.73 kg (commented-out figure)"
      output_mass: "estimated: flange and output shaft, about a tenth of the module"
      effort: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_1_joint / arm_2_joint limit effort"
      velocity: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), every arm joint"
      lower: "estimated: software limit of one turn each way keeps IK branches unique"
      upper: "estimated: as lower"
      hardware_lower: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_1_joint limit"
      hardware_upper: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_1_joint limit"
      damping: "description file: Schunk LWA arm, ipa320/schunk_modular_robotics schunk_description/urdf/lwa4d/lwa4d.urdf.xacro (commit 038ad94), arm_1_joint / arm_2_joint dynamics"
      friction: "estimated: not given in the description file; 0 as there"
      gear_ratio: "unknown: not in the public description file"
      rotor_inertia: "unknown: not in the public description file"

linear_actuators:          # PowerCube-style linear module: rail with a driven carriage (ball screw)
  PL80:
    width: 0.080
    rail_extra: 0.10
    carriage_length: 0.12
    carriage_height: 0.03
    mass_per_metre: 6.0
    carriage_mass: 0.8
    effort: 400.0
    velocity: 0.5
    damping: 0.0
    friction: 0.0
    source:
      width: "nominal: 80 mm rail section"
      rail_extra: "estimated: end blocks and motor beyond the stroke"
      carriage_length: "estimated: carriage of 1.5 rail widths"
      carriage_height: "estimated: carriage plate"
      mass_per_metre: "estimated: aluminium profile with a ball screw"
      carriage_mass: "estimated: carriage with nut"
      effort: "estimated: no public figure found; order of a ball-screw axis of this section"
      velocity: "estimated: no public figure found"
      damping: "estimated: no public figure found; 0"
      friction: "estimated: no public figure found; 0"

passive_joints:            # unpowered joints; rotary and pivot carry an angle sensor (paper section 2.1)
  rotary:
    diameter: 0.070
    length: 0.050
    mass: 0.6
    lower: -3.14159
    upper: 3.14159
    source:
      diameter: "estimated: bearing housing of a 70 mm module"
      length: "estimated: two half housings, one each side of the bearing"
      mass: "estimated: aluminium housing with a bearing and an encoder"
      lower: "estimated: one turn each way (sensor cable)"
      upper: "estimated: as lower"
  pivot:
    pin_diameter: 0.020
    fork_width: 0.070
    fork_depth: 0.050
    mass: 0.5
    lower: -2.6
    upper: 2.6
    source:
      pin_diameter: "estimated: clevis pin across the connector"
      fork_width: "estimated: fits a 50 mm tube"
      fork_depth: "estimated: as the tube diameter"
      mass: "estimated: steel pin, aluminium fork"
      lower: "estimated: the fork stops the rotation before the cheeks touch"
      upper: "estimated: as lower"
  spherical:
    ball_diameter: 0.040
    mass: 0.3
    source:
      ball_diameter: "estimated: ball joint for a 50 mm tube"
      mass: "estimated: steel ball and socket"
  linear_guide:            # passive prismatic: a carriage on a profile rail, no screw, back-drivable
    width: 0.045
    rail_extra: 0.06
    carriage_length: 0.10
    carriage_height: 0.025
    mass_per_metre: 2.5
    carriage_mass: 0.4
    friction: 5.0
    damping: 0.0
    source:
      width: "estimated: a 45 mm aluminium profile carrying a size-15 to 20 profile rail"
      rail_extra: "estimated: end stops beyond the stroke"
      carriage_length: "estimated: a carriage of a 15-20 mm profile rail with a linear encoder head"
      carriage_height: "estimated: carriage with a mounting plate"
      mass_per_metre: "estimated: profile and rail"
      carriage_mass: "estimated: carriage, plate and encoder head"
      friction: "estimated: rolling guide with seals, of the order of a few N"
      damping: "estimated: no viscous figure; 0"

connectors:
  tube:
    outer_diameter: 0.050
    wall: 0.004
    density: 2700.0
    source:
      outer_diameter: "nominal: 50 mm tube"
      wall: "nominal: 4 mm wall"
      density: "nominal: aluminium"
  elbow:
    outer_diameter: 0.050
    wall: 0.004
    density: 2700.0
    source:
      outer_diameter: "nominal: as tube"
      wall: "nominal: as tube"
      density: "nominal: aluminium"
  flange:
    diameter: 0.090
    density: 2700.0
    source:
      diameter: "nominal: adapter plate for a 90 mm cube face"
      density: "nominal: aluminium"

base:
  thickness: 0.020
  density: 2700.0
  mount_size: 0.12
  mount_mass: 0.8
  source:
    thickness: "estimated: aluminium plate"
    density: "nominal: aluminium"
    mount_size: "estimated: leg mount block edge"
    mount_mass: "estimated: aluminium block"

platform:
  thickness: 0.015
  density: 2700.0
  socket_diameter: 0.050
  socket_mass: 0.2
  source:
    thickness: "estimated: aluminium plate"
    density: "nominal: aluminium"
    socket_diameter: "estimated: socket of a 40 mm ball"
    socket_mass: "estimated: steel socket"

# Assembly tolerances: the prior of the calibration (modular-pkm calibrate, MAP estimate).
# One standard deviation of a module's mounting error at its joint frame (position in m per
# axis, orientation in rad per axis, the joint's zero offset included in the angle), of the
# leg-end point of a spherical joint, and of a platform anchor distance.
tolerances:
  rotary_actuator:
    position: 0.002
    angle: 0.02
    source:
      position: "estimated: the seed paper's Table I frame errors (2 mm per axis)"
      angle: "estimated: the seed paper's Table I frame errors (0.02 rad per axis, as its axis tilt and zero offset)"
  linear_actuator:
    position: 0.002
    angle: 0.02
    source:
      position: "estimated: as the rotary actuator (Table I)"
      angle: "estimated: as the rotary actuator (Table I)"
  passive_joint:
    position: 0.002
    angle: 0.02
    source:
      position: "estimated: as the rotary actuator (Table I)"
      angle: "estimated: as the rotary actuator (Table I)"
  spherical_joint:
    position: 0.002
    source:
      position: "estimated: the seed paper's Table I leg-end error dp' (2 mm per axis)"
  platform:
    distance: 0.002
    source:
      distance: "estimated: the seed paper's Table I anchor-distance error da (2 mm)"
