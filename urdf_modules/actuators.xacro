<?xml version="1.0"?>
<!-- Actuator modules (PowerCube style). Each is an actuated URDF joint with limits.
     Frames: the module is placed by xyz/rpy on its parent link; the joint frame is that placement,
     the joint axis is its +z. The moving link "${name}_link" has the joint frame as its origin, so
     the next module is placed relative to the joint frame (the local POE frame of the paper). -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="common.xacro"/>

  <!-- Rotary cube actuator. model: a key of catalogue.rotary_actuators (PR70, PR90, PR110).
       The housing (cube centred on the joint frame) belongs to the parent side, the output
       flange (on the +z face) turns with the joint. lower/upper override the catalogue limits. -->
  <xacro:macro name="pkm_rotary_actuator" params="name parent *origin prefix:='' model:=PR90 lower:='' upper:=''">
    <xacro:property name="c" value="${catalogue['rotary_actuators'][model]}"/>
    <joint name="${prefix}${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}_housing"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}_housing">
      <visual>
        <geometry><box size="${c['cube']} ${c['cube']} ${c['cube']}"/></geometry>
        <material name="pkm_actuator"><color rgba="0.15 0.35 0.75 1"/></material>
      </visual>
      <collision>
        <geometry><box size="${c['cube']} ${c['cube']} ${c['cube']}"/></geometry>
      </collision>
      <xacro:box_inertial m="${c['mass'] - c['output_mass']}" x="${c['cube']}" y="${c['cube']}" z="${c['cube']}"/>
    </link>
    <joint name="${prefix}${name}" type="revolute">
      <parent link="${prefix}${name}_housing"/>
      <child link="${prefix}${name}_link"/>
      <xacro:joint_origin joint="${prefix}${name}"/>
      <axis xyz="0 0 1"/>
      <limit lower="${c['lower'] if lower == '' else lower}" upper="${c['upper'] if upper == '' else upper}"
             effort="${c['effort']}" velocity="${c['velocity']}"/>
      <dynamics damping="${c['damping']}" friction="${c['friction']}"/>
    </joint>
    <link name="${prefix}${name}_link">
      <visual>
        <origin xyz="0 0 ${0.5*c['cube'] + 0.5*c['flange_thickness']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['flange_diameter']}" length="${c['flange_thickness']}"/></geometry>
        <material name="pkm_flange"><color rgba="0.75 0.75 0.78 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${0.5*c['cube'] + 0.5*c['flange_thickness']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['flange_diameter']}" length="${c['flange_thickness']}"/></geometry>
      </collision>
      <xacro:tube_inertial m="${c['output_mass']}" ro="${0.5*c['flange_diameter']}" ri="0"
                           h="${c['flange_thickness']}" cz="${0.5*c['cube'] + 0.5*c['flange_thickness']}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="rotary_actuator" params="name parent model:=PR90 xyz:='0 0 0' rpy:='0 0 0' lower:='' upper:='' prefix:=''">
    <xacro:pkm_rotary_actuator name="${name}" parent="${parent}" model="${model}" lower="${lower}" upper="${upper}" prefix="${prefix}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_rotary_actuator>
  </xacro:macro>

  <!-- Linear actuator: a rail along the joint axis (+z) with a carriage on its +x face.
       Joint value 0 puts the carriage at the start of the stroke; the stroke runs to +stroke m.
       model: a key of catalogue.linear_actuators (PL80). -->
  <xacro:macro name="pkm_linear_actuator" params="name parent *origin prefix:='' model:=PL80 stroke:=0.3">
    <xacro:property name="c" value="${catalogue['linear_actuators'][model]}"/>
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
        <material name="pkm_rail"><color rgba="0.55 0.58 0.62 1"/></material>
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
      <limit lower="0" upper="${stroke}" effort="${c['effort']}" velocity="${c['velocity']}"/>
      <dynamics damping="${c['damping']}" friction="${c['friction']}"/>
    </joint>
    <link name="${prefix}${name}_link">
      <visual>
        <origin xyz="${0.5*c['width'] + 0.5*c['carriage_height']} 0 0" rpy="0 0 0"/>
        <geometry><box size="${c['carriage_height']} ${c['width']} ${c['carriage_length']}"/></geometry>
        <material name="pkm_actuator"><color rgba="0.15 0.35 0.75 1"/></material>
      </visual>
      <collision>
        <origin xyz="${0.5*c['width'] + 0.5*c['carriage_height']} 0 0" rpy="0 0 0"/>
        <geometry><box size="${c['carriage_height']} ${c['width']} ${c['carriage_length']}"/></geometry>
      </collision>
      <xacro:box_inertial m="${c['carriage_mass']}" x="${c['carriage_height']}" y="${c['width']}"
                          z="${c['carriage_length']}" cx="${0.5*c['width'] + 0.5*c['carriage_height']}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="linear_actuator" params="name parent model:=PL80 stroke:=0.3 xyz:='0 0 0' rpy:='0 0 0' prefix:=''">
    <xacro:pkm_linear_actuator name="${name}" parent="${parent}" model="${model}" stroke="${stroke}" prefix="${prefix}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_linear_actuator>
  </xacro:macro>
</robot>
