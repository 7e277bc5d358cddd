<?xml version="1.0"?>
<!-- Base plate with leg mounts, and the mobile platform (paper Fig. 4) with its anchor points.
     The base link is the URDF root and the paper's base frame B (top face of the plate, z up). -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="common.xacro"/>

  <!-- Base plate: a disc of the given radius whose top face is the frame B. -->
  <xacro:macro name="pkm_base_plate" params="name prefix:='' radius">
    <xacro:property name="c" value="${catalogue['base']}"/>
    <xacro:property name="m" value="${c['density']*pi*radius*radius*c['thickness']}"/>
    <link name="${prefix}${name}">
      <visual>
        <origin xyz="0 0 ${-0.5*c['thickness']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${radius}" length="${c['thickness']}"/></geometry>
        <material name="pkm_base"><color rgba="0.25 0.25 0.28 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${-0.5*c['thickness']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${radius}" length="${c['thickness']}"/></geometry>
      </collision>
      <xacro:tube_inertial m="${m}" ro="${radius}" ri="0" h="${c['thickness']}" cz="${-0.5*c['thickness']}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="base_plate" params="name radius prefix:=''">
    <xacro:pkm_base_plate name="${name}" radius="${radius}" prefix="${prefix}"/>
  </xacro:macro>

  <!-- Leg mount: a block on the base whose frame is the paper's i0 (T_B,i0 = xyz/rpy). The block
       stands on the plate below the frame. -->
  <xacro:macro name="pkm_leg_mount" params="name parent *origin prefix:='' height:=0.09">
    <xacro:property name="c" value="${catalogue['base']}"/>
    <xacro:property name="s" value="${c['mount_size']}"/>
    <joint name="${prefix}${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}">
      <visual>
        <origin xyz="0 0 ${-0.5*height}" rpy="0 0 0"/>
        <geometry><box size="${s} ${s} ${height}"/></geometry>
        <material name="pkm_mount"><color rgba="0.35 0.35 0.4 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${-0.5*height}" rpy="0 0 0"/>
        <geometry><box size="${s} ${s} ${height}"/></geometry>
      </collision>
      <xacro:box_inertial m="${c['mount_mass']}" x="${s}" y="${s}" z="${height}" cz="${-0.5*height}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="leg_mount" params="name parent xyz rpy:='0 0 0' height:=0.09 prefix:=''">
    <xacro:pkm_leg_mount name="${name}" parent="${parent}" height="${height}" prefix="${prefix}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_leg_mount>
  </xacro:macro>

  <!-- Mobile platform: a disc whose centre is the frame A, hung on the base by a floating joint
       (Pinocchio reads it as a free flyer; its configuration is the platform pose T_B,A). -->
  <xacro:macro name="pkm_platform" params="name parent *origin prefix:='' radius">
    <xacro:property name="c" value="${catalogue['platform']}"/>
    <xacro:property name="m" value="${c['density']*pi*radius*radius*c['thickness']}"/>
    <joint name="${prefix}${name}_float" type="floating">
      <parent link="${parent}"/>
      <child link="${prefix}${name}"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}">
      <visual>
        <origin xyz="0 0 ${0.5*c['thickness'] + 0.5*c['socket_diameter']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${radius}" length="${c['thickness']}"/></geometry>
        <material name="pkm_platform"><color rgba="0.2 0.6 0.3 0.9"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${0.5*c['thickness'] + 0.5*c['socket_diameter']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${radius}" length="${c['thickness']}"/></geometry>
      </collision>
      <xacro:tube_inertial m="${m}" ro="${radius}" ri="0" h="${c['thickness']}"
                           cz="${0.5*c['thickness'] + 0.5*c['socket_diameter']}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="platform" params="name parent radius prefix:=''">
    <xacro:pkm_platform name="${name}" parent="${parent}" radius="${radius}" prefix="${prefix}"><origin xyz="0 0 0" rpy="0 0 0"/></xacro:pkm_platform>
  </xacro:macro>

  <!-- Platform anchor: the socket of a spherical joint, fixed to the platform at p''_i = xyz. -->
  <xacro:macro name="pkm_platform_anchor" params="name parent *origin prefix:=''">
    <xacro:property name="c" value="${catalogue['platform']}"/>
    <joint name="${prefix}${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}">
      <visual>
        <origin xyz="0 0 ${0.25*c['socket_diameter']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['socket_diameter']}" length="${0.5*c['socket_diameter']}"/></geometry>
        <material name="pkm_socket"><color rgba="0.2 0.5 0.25 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${0.25*c['socket_diameter']}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['socket_diameter']}" length="${0.5*c['socket_diameter']}"/></geometry>
      </collision>
      <xacro:tube_inertial m="${c['socket_mass']}" ro="${0.5*c['socket_diameter']}" ri="0"
                           h="${0.5*c['socket_diameter']}" cz="${0.25*c['socket_diameter']}"/>
    </link>
  </xacro:macro>
  <xacro:macro name="platform_anchor" params="name parent xyz prefix:=''">
    <xacro:pkm_platform_anchor name="${name}" parent="${parent}" prefix="${prefix}"><xacro:joint_origin joint="${prefix}${name}_joint" xyz="${xyz}"/></xacro:pkm_platform_anchor>
  </xacro:macro>
</robot>
