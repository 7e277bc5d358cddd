<?xml version="1.0"?>
<!-- Connector modules (paper Fig. 3): rigid links between joint modules. Each starts at its placement
     (xyz/rpy on the parent) and ends at a port link "${name}_end" where the next module is placed. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:include filename="common.xacro"/>

  <!-- One tube segment of the given length along +z of its own frame (used by tube and elbow). -->
  <xacro:macro name="_tube_link" params="name length c">
    <link name="${name}">
      <visual>
        <origin xyz="0 0 ${0.5*length}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['outer_diameter']}" length="${length}"/></geometry>
        <material name="pkm_connector"><color rgba="0.7 0.72 0.75 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${0.5*length}" rpy="0 0 0"/>
        <geometry><cylinder radius="${0.5*c['outer_diameter']}" length="${length}"/></geometry>
      </collision>
      <xacro:property name="ro" value="${0.5*c['outer_diameter']}"/>
      <xacro:property name="ri" value="${0.5*c['outer_diameter'] - c['wall']}"/>
      <xacro:tube_inertial m="${c['density']*pi*(ro*ro - ri*ri)*length}" ro="${ro}" ri="${ri}" h="${length}"
                           cz="${0.5*length}"/>
    </link>
  </xacro:macro>

  <!-- Straight tube of the given length (m) along its +z. -->
  <xacro:macro name="pkm_tube" params="name parent *origin prefix:='' length">
    <xacro:property name="c" value="${catalogue['connectors']['tube']}"/>
    <joint name="${prefix}${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <xacro:_tube_link name="${prefix}${name}" length="${length}" c="${c}"/>
    <xacro:port name="${prefix}${name}_end" parent="${prefix}${name}" xyz="0 0 ${length}"/>
  </xacro:macro>
  <xacro:macro name="tube" params="name parent length xyz:='0 0 0' rpy:='0 0 0' prefix:=''">
    <xacro:pkm_tube name="${name}" parent="${parent}" length="${length}" prefix="${prefix}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_tube>
  </xacro:macro>

  <!-- Elbow (angle connector): length1 along +z, a bend of `angle` rad about x, then length2 along
       the new +z. The end port is Tz(length1) Rx(angle) Tz(length2). -->
  <xacro:macro name="pkm_elbow" params="name parent *origin prefix:='' length1 length2 angle">
    <xacro:property name="c" value="${catalogue['connectors']['elbow']}"/>
    <joint name="${prefix}${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <xacro:_tube_link name="${prefix}${name}" length="${length1}" c="${c}"/>
    <joint name="${prefix}${name}_bend_joint" type="fixed">
      <parent link="${prefix}${name}"/>
      <child link="${prefix}${name}_bend"/>
      <origin xyz="0 0 ${length1}" rpy="${angle} 0 0"/>
    </joint>
    <xacro:_tube_link name="${prefix}${name}_bend" length="${length2}" c="${c}"/>
    <xacro:port name="${prefix}${name}_end" parent="${prefix}${name}_bend" xyz="0 0 ${length2}"/>
  </xacro:macro>
  <xacro:macro name="elbow" params="name parent length1 length2 angle xyz:='0 0 0' rpy:='0 0 0' prefix:=''">
    <xacro:pkm_elbow name="${name}" parent="${parent}" length1="${length1}" length2="${length2}" angle="${angle}" prefix="${prefix}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_elbow>
  </xacro:macro>

  <!-- Flange adapter: a plate of the given thickness; the end port is Tz(thickness) Rz(clock),
       i.e. it can also turn the next module about the connector axis. -->
  <xacro:macro name="pkm_flange" params="name parent *origin prefix:='' thickness:=0.012 clock:=0">
    <xacro:property name="c" value="${catalogue['connectors']['flange']}"/>
    <xacro:property name="r" value="${0.5*c['diameter']}"/>
    <joint name="${prefix}${name}_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}">
      <visual>
        <origin xyz="0 0 ${0.5*thickness}" rpy="0 0 0"/>
        <geometry><cylinder radius="${r}" length="${thickness}"/></geometry>
        <material name="pkm_connector"><color rgba="0.7 0.72 0.75 1"/></material>
      </visual>
      <collision>
        <origin xyz="0 0 ${0.5*thickness}" rpy="0 0 0"/>
        <geometry><cylinder radius="${r}" length="${thickness}"/></geometry>
      </collision>
      <xacro:tube_inertial m="${c['density']*pi*r*r*thickness}" ro="${r}" ri="0" h="${thickness}"
                           cz="${0.5*thickness}"/>
    </link>
    <xacro:port name="${prefix}${name}_end" parent="${prefix}${name}" xyz="0 0 ${thickness}" rpy="0 0 ${clock}"/>
  </xacro:macro>
  <xacro:macro name="flange" params="name parent thickness:=0.012 clock:=0 xyz:='0 0 0' rpy:='0 0 0' prefix:=''">
    <xacro:pkm_flange name="${name}" parent="${parent}" thickness="${thickness}" clock="${clock}" prefix="${prefix}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_flange>
  </xacro:macro>
</robot>
