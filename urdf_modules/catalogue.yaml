# modular-pkm module catalogue: every dimension, mass and limit the xacro macros use.
# SI units (m, kg, rad, N or N*m, m/s or rad/s).
#
# Sources. We had no manufacturer datasheet at hand while writing this file, so each
# entry says where its numbers come from:
#   nominal   - a size that defines the module family (cube edge, rail section, tube diameter);
#               these follow the published PowerCube size series (70/90/110 mm cubes).
#   estimated - our engineering estimate (masses from an aluminium housing with drive inside,
#               efforts and speeds of the order a module of that size delivers).
# Replace an estimated number with a measured one where you have it; the macros read
# nothing else.

rotary_actuators:          # PowerCube-style rotary module: cube housing + output flange
  PR70:
    cube: 0.070            # nominal
    flange_diameter: 0.060 # nominal
    flange_thickness: 0.010
    mass: 1.2              # estimated
    output_mass: 0.2       # estimated (flange and output shaft: part of the moving link)
    effort: 22.0           # estimated, N*m
    velocity: 4.0          # estimated, rad/s
    lower: -3.14159        # software limits, rad
    upper: 3.14159
    source: "cube edge nominal; mass, effort, velocity estimated"
  PR90:
    cube: 0.090
    flange_diameter: 0.080
    flange_thickness: 0.012
    mass: 2.1
    output_mass: 0.3
    effort: 72.0
    velocity: 3.0
    lower: -3.14159
    upper: 3.14159
    source: "cube edge nominal; mass, effort, velocity estimated"
  PR110:
    cube: 0.110
    flange_diameter: 0.100
    flange_thickness: 0.014
    mass: 3.6
    output_mass: 0.5
    effort: 135.0
    velocity: 2.5
    lower: -3.14159
    upper: 3.14159
    source: "cube edge nominal; mass, effort, velocity estimated"

linear_actuators:          # PowerCube-style linear module: rail with a carriage
  PL80:
    width: 0.080           # nominal rail section (square)
    rail_extra: 0.10       # rail length beyond the stroke (end blocks), estimated
    carriage_length: 0.12  # estimated
    carriage_height: 0.03
    mass_per_metre: 6.0    # estimated, rail
    carriage_mass: 0.8     # estimated
    effort: 400.0          # estimated, N
    velocity: 0.5          # estimated, m/s
    source: "section nominal; masses, effort, velocity estimated"

passive_joints:            # bearings with an angle sensor (paper section 2.1)
  rotary:
    diameter: 0.070        # estimated
    length: 0.050
    mass: 0.6
    lower: -3.14159
    upper: 3.14159
    source: "estimated"
  pivot:
    pin_diameter: 0.020    # estimated: clevis pin across the connector
    fork_width: 0.070
    fork_depth: 0.050
    mass: 0.5
    lower: -2.6            # estimated: the fork stops the rotation before the cheeks touch
    upper: 2.6
    source: "estimated"
  spherical:
    ball_diameter: 0.040   # estimated
    mass: 0.3
    source: "estimated"

connectors:
  tube:
    outer_diameter: 0.050  # nominal
    wall: 0.004            # nominal
    density: 2700.0        # aluminium, kg/m^3
    source: "section nominal; density of aluminium"
  elbow:
    outer_diameter: 0.050
    wall: 0.004
    density: 2700.0
    source: "as tube"
  flange:
    diameter: 0.090        # nominal adapter plate
    density: 2700.0
    source: "nominal"

base:
  thickness: 0.020         # estimated steel/aluminium plate
  density: 2700.0
  mount_size: 0.12         # leg mount block edge, estimated
  mount_mass: 0.8
  source: "estimated"

platform:
  thickness: 0.015
  density: 2700.0
  socket_diameter: 0.050   # spherical socket at each anchor, estimated
  socket_mass: 0.2
  source: "estimated"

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
