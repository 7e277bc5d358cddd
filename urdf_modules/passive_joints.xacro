<?xml version="1.0"?>
<!-- Passive joint modules (paper Fig. 2): rotary, pivot and spherical. Rotary and pivot joints carry
     an angle sensor, so they are ordinary (unactuated) revolute joints whose values are measured.
     Frames as for the actuators: the placement xyz/rpy is the joint frame, the axis is its +z. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="common.xacro"/>

  <!-- Rotary joint: a bearing housing coaxial with the connector it continues. -->
  <xacro:macro name="pkm_rotary_joint" params="name parent *origin prefix:='' lower:='' upper:=''">
    <xacro:property name="c" value="${catalogue['passive_joints']['rotary']}"/>
    <joint name="${prefix}${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}_housing"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}_housing">
      <visual>
        <origin xyz="0 0 ${-0.25*c['length']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['diameter']}" length="${0.5*c['length']}"/></geometry>
        <material name="pkm_passive"><color rgba="0.85 0.55 0.15 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${-0.25*c['length']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['diameter']}" length="${0.5*c['length']}"/></geometry>
      </collision>
      <xacro:tube_inertial m="${0.5*c['mass']}" ro="${0.5*c['diameter']}" ri="0" h="${0.5*c['length']}"
                           cz="${-0.25*c['length']}"/>
    </link>
    <joint name="${prefix}${name}" type="revolute">
      <parent link="${prefix}${name}_housing"/>
      <child link="${prefix}${name}_link"/>
      <xacro:joint_origin joint="${prefix}${name}"/>
      <axis xyz="0 0 1"/>
      <limit lower="${c['lower'] if lower == '' else lower}" upper="${c['upper'] if upper == '' else upper}"
             effort="0" velocity="10"/>
    </joint>
    <link name="${prefix}${name}_link">
      <visual>
        <origin xyz="0 0 ${0.25*c['length']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['diameter']}" length="${0.5*c['length']}"/></geometry>
        <material name="pkm_passive"><color rgba="0.85 0.55 0.15 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${0.25*c['length']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['diameter']}" length="${0.5*c['length']}"/></geometry>
      </collision>
      <xacro:tube_inertial m="${0.5*c['mass']}" ro="${0.5*c['diameter']}" ri="0" h="${0.5*c['length']}"
                           cz="${0.25*c['length']}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="rotary_joint" params="name parent xyz:='0 0 0' rpy:='0 0 0' lower:='' upper:='' prefix:=''">
    <xacro:pkm_rotary_joint name="${name}" parent="${parent}" lower="${lower}" upper="${upper}" prefix="${prefix}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_rotary_joint>
  </xacro:macro>

  <!-- Pivot joint: a clevis whose pin (the joint axis, +z) runs across the connector.
       The fork (two cheeks) is on the parent side, the tongue turns with the joint.
       offset: the clevis sits this far (m) along the pin axis from the joint frame, e.g. beside the
       cube of the actuator before it when the pin axis passes through that cube's centre; the
       joint (its frame and axis) is unchanged. -->
  <xacro:macro name="pkm_pivot_joint" params="name parent *origin prefix:='' lower:='' upper:='' offset:=0">
    <xacro:property name="c" value="${catalogue['passive_joints']['pivot']}"/>
    <xacro:property name="cheek" value="${0.15*c['fork_width']}"/>
    <joint name="${prefix}${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}_fork"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}_fork">
      <visual>
        <origin xyz="0 0 ${offset + 0.5*(c['fork_width'] - cheek)}" rpy="0 0 0"/>
        <geometry><box size="${c['fork_depth']} ${c['fork_depth']} ${cheek}"/></geometry>
        <material name="pkm_passive"><color rgba="0.85 0.55 0.15 1"/></material>
      </visual>
      <visual>
        <origin xyz="0 0 ${offset - 0.5*(c['fork_width'] - cheek)}" rpy="0 0 0"/>
        <geometry><box size="${c['fork_depth']} ${c['fork_depth']} ${cheek}"/></geometry>
        <material name="pkm_passive"><color rgba="0.85 0.55 0.15 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${offset}" rpy="0 0 0"/>
        <geometry><box size="${c['fork_depth']} ${c['fork_depth']} ${c['fork_width']}"/></geometry>
      </collision>
      <xacro:box_inertial m="${0.6*c['mass']}" x="${c['fork_depth']}" y="${c['fork_depth']}" z="${c['fork_width']}" cz="${offset}"/>
    </link>
    <joint name="${prefix}${name}" type="revolute">
      <parent link="${prefix}${name}_fork"/>
      <child link="${prefix}${name}_link"/>
      <xacro:joint_origin joint="${prefix}${name}"/>
      <axis xyz="0 0 1"/>
      <limit lower="${c['lower'] if lower == '' else lower}" upper="${c['upper'] if upper == '' else upper}"
             effort="0" velocity="10"/>
    </joint>
    <link name="${prefix}${name}_link">
      <visual>
        <origin xyz="0 0 ${offset}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['pin_diameter']}" length="${c['fork_width']}"/></geometry>
        <material name="pkm_pin"><color rgba="0.3 0.3 0.3 1"/></material>
      </visual>
      <visual>
        <origin xyz="0 0 ${offset}" rpy="0 0 0"/>
        <geometry><box size="${0.8*c['fork_depth']} ${0.8*c['fork_depth']} ${c['fork_width'] - 2.2*cheek}"/></geometry>
        <material name="pkm_passive"><color rgba="0.85 0.55 0.15 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${offset}" rpy="0 0 0"/>
        <geometry><box size="${0.8*c['fork_depth']} ${0.8*c['fork_depth']} ${c['fork_width'] - 2.2*cheek}"/></geometry>
      </collision>
      <xacro:box_inertial m="${0.4*c['mass']}" x="${0.8*c['fork_depth']}" y="${0.8*c['fork_depth']}"
                          z="${c['fork_width'] - 2.2*cheek}" cz="${offset}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="pivot_joint" params="name parent xyz:='0 0 0' rpy:='0 0 0' lower:='' upper:='' offset:=0 prefix:=''">
    <xacro:pkm_pivot_joint name="${name}" parent="${parent}" lower="${lower}" upper="${upper}" offset="${offset}" prefix="${prefix}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_pivot_joint>
  </xacro:macro>

  <!-- Linear guide: a passive prismatic joint. A carriage on a profile rail along +z (no screw, so it
       is back-drivable) with a linear encoder; joint value 0 puts the carriage at the start of the
       stroke, the stroke runs to +stroke m. The rail is on the parent side, the carriage (on the rail's
       +x face) moves with the joint. -->
  <xacro:macro name="pkm_linear_guide" params="name parent *origin prefix:='' stroke">
    <xacro:property name="c" value="${catalogue['passive_joints']['linear_guide']}"/>
    <xacro:property name="rail_length" value="${stroke + c['rail_extra']}"/>
    <joint name="${prefix}${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}_rail"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}_rail">
      <visual>
        <origin xyz="0 0 ${0.5*stroke}" rpy="0 0 0"/>
        <geometry><box size="${c['width']} ${c['width']} ${rail_length}"/></geometry>
        <material name="pkm_passive"><color rgba="0.85 0.55 0.15 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${0.5*stroke}" rpy="0 0 0"/>
        <geometry><box size="${c['width']} ${c['width']} ${rail_length}"/></geometry>
      </collision>
      <xacro:box_inertial m="${c['mass_per_metre']*rail_length}" x="${c['width']}" y="${c['width']}"
                          z="${rail_length}" cz="${0.5*stroke}"/>
    </link>
    <joint name="${prefix}${name}" type="prismatic">
      <parent link="${prefix}${name}_rail"/>
      <child link="${prefix}${name}_link"/>
      <xacro:joint_origin joint="${prefix}${name}"/>
      <axis xyz="0 0 1"/>
      <limit lower="0" upper="${stroke}" effort="0" velocity="10"/>
      <dynamics damping="${c['damping']}" friction="${c['friction']}"/>
    </joint>
    <link name="${prefix}${name}_link">
      <visual>
        <origin xyz="${0.5*c['width'] + 0.5*c['carriage_height']} 0 0" rpy="0 0 0"/>
        <geometry><box size="${c['carriage_height']} ${c['width']} ${c['carriage_length']}"/></geometry>
        <material name="pkm_passive"><color rgba="0.85 0.55 0.15 1"/></material>
      </visual>
      <collision>
        <origin xyz="${0.5*c['width'] + 0.5*c['carriage_height']} 0 0" rpy="0 0 0"/>
        <geometry><box size="${c['carriage_height']} ${c['width']} ${c['carriage_length']}"/></geometry>
      </collision>
      <xacro:box_inertial m="${c['carriage_mass']}" x="${c['carriage_height']}" y="${c['width']}"
                          z="${c['carriage_length']}" cx="${0.5*c['width'] + 0.5*c['carriage_height']}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="linear_guide" params="name parent stroke xyz:='0 0 0' rpy:='0 0 0' prefix:=''">
    <xacro:pkm_linear_guide name="${name}" parent="${parent}" stroke="${stroke}" prefix="${prefix}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_linear_guide>
  </xacro:macro>

  <!-- Spherical joint: URDF has no spherical joint type, so this module is the ball and its centre
       frame "${name}" (the leg end, point A_i of the paper). The three rotations are closed by a
       3-D point constraint with a platform anchor, declared in the robot's sidecar (robot.yaml). -->
  <xacro:macro name="pkm_spherical_joint" params="name parent *origin prefix:=''">
    <xacro:property name="c" value="${catalogue['passive_joints']['spherical']}"/>
    <joint name="${prefix}${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}">
      <visual>
        <geometry><sphere radius="${0.5*c['ball_diameter']}"/></geometry>
        <material name="pkm_ball"><color rgba="0.8 0.1 0.1 1"/></material>
      </visual>
      <collision>
        <geometry><sphere radius="${0.5*c['ball_diameter']}"/></geometry>
      </collision>
      <xacro:sphere_inertial m="${c['mass']}" r="${0.5*c['ball_diameter']}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="spherical_joint" params="name parent xyz:='0 0 0' rpy:='0 0 0' prefix:=''">
    <xacro:pkm_spherical_joint name="${name}" parent="${parent}" prefix="${prefix}"><xacro:joint_origin joint="${prefix}${name}_mount" xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_spherical_joint>
  </xacro:macro>
</robot>
