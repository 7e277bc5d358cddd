<?xml version="1.0"?>
<!-- Shared pieces of the modular-pkm module library: the catalogue and inertia helpers.
     Every family file includes this one. All numbers come from catalogue.yaml. -->
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- Include guard: every family file includes this one; the catalogue is read (and the macros
       defined) the first time only. -->
  <xacro:unless value="${'pkm_common_included' in python.vars()}">
  <xacro:property name="pkm_common_included" value="1"/>
  <!-- Loaded at include time so the relative path resolves beside this file. -->
  <xacro:property name="catalogue" value="${xacro.load_yaml('catalogue.yaml')}" lazy_eval="false"/>

  <!-- Calibration: corrected joint origins by joint name ({name: {xyz: [..], rpy: [..]}}, m and rad).
       Empty here (the nominal robot); a generated robot.urdf.xacro sets it from its argument
       calibration:="robot=NAME JOINT=x,y,z,roll,pitch,yaw ..." (numbers given on the command line,
       as the check-calibration command of modular-pkm prints them: no file is read, so
       nothing a calibration file holds is evaluated). calibration_used lists the joints
       whose origin was replaced (the generated xacro refuses a calibration of other joints). -->
  <xacro:property name="calibration" value="${dict()}"/>
  <xacro:property name="calibration_used" value="${list()}" lazy_eval="false"/>

  <!-- The <origin> of joint `joint`: its calibrated one if the calibration lists it, else xyz/rpy. -->
  <xacro:macro name="joint_origin" params="joint xyz:='0 0 0' rpy:='0 0 0'">
    <xacro:if value="${joint in calibration}">
      <xacro:property name="o" value="${calibration[joint]}"/>
      <xacro:property name="used" value="${calibration_used.append(joint)}" lazy_eval="false"/>
      <origin xyz="${o['xyz'][0]} ${o['xyz'][1]} ${o['xyz'][2]}" rpy="${o['rpy'][0]} ${o['rpy'][1]} ${o['rpy'][2]}"/>
    </xacro:if>
    <xacro:unless value="${joint in calibration}">
      <origin xyz="${xyz}" rpy="${rpy}"/>
    </xacro:unless>
  </xacro:macro>

  <!-- Solid box of mass m and edges x, y, z about its centre. -->
  <xacro:macro name="box_inertial" params="m x y z cx:=0 cy:=0 cz:=0">
    <inertial>
      <origin xyz="${cx} ${cy} ${cz}" rpy="0 0 0"/>
      <mass value="${m}"/>
      <inertia ixx="${m*(y*y + z*z)/12.0}" ixy="0" ixz="0"
               iyy="${m*(x*x + z*z)/12.0}" iyz="0" izz="${m*(x*x + y*y)/12.0}"/>
    </inertial>
  </xacro:macro>

  <!-- Hollow cylinder (tube) along z, outer radius ro, inner radius ri, length h, centre (cx, cy, cz).
       A solid cylinder is ri = 0. -->
  <xacro:macro name="tube_inertial" params="m ro ri h cx:=0 cy:=0 cz:=0 rpy:='0 0 0'">
    <inertial>
      <origin xyz="${cx} ${cy} ${cz}" rpy="${rpy}"/>
      <mass value="${m}"/>
      <inertia ixx="${m*(3.0*(ro*ro + ri*ri) + h*h)/12.0}" ixy="0" ixz="0"
               iyy="${m*(3.0*(ro*ro + ri*ri) + h*h)/12.0}" iyz="0" izz="${m*(ro*ro + ri*ri)/2.0}"/>
    </inertial>
  </xacro:macro>

  <!-- Solid sphere of mass m and radius r. -->
  <xacro:macro name="sphere_inertial" params="m r">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="${m}"/>
      <inertia ixx="${0.4*m*r*r}" ixy="0" ixz="0" iyy="${0.4*m*r*r}" iyz="0" izz="${0.4*m*r*r}"/>
    </inertial>
  </xacro:macro>

  <!-- Every module comes as two macros. pkm_X follows the ROS conventions (as ur_description
       does): the placement on `parent` is an <origin> block, and `prefix` is prepended to every
       link and joint name the macro creates (not to `parent`, which names an existing link):
         <xacro:pkm_tube prefix="left_" name="tube1" parent="base" length="0.3">
           <origin xyz="0 0 0.1" rpy="0 0 0"/>
         </xacro:pkm_tube>
       X (no pkm_) takes the placement as xyz/rpy attributes instead; `modular-pkm generate`
       writes those calls. Both make the same elements.
       A massless frame ("port") where the next module attaches, placed on its parent. -->
  <xacro:macro name="pkm_port" params="name parent *origin prefix:=''">
    <joint name="${prefix}${name}_joint" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}${name}"/>
      <xacro:insert_block name="origin"/>
    </joint>
    <link name="${prefix}${name}"/>
  </xacro:macro>
  <xacro:macro name="port" params="name parent xyz:='0 0 0' rpy:='0 0 0' prefix:=''">
    <xacro:pkm_port prefix="${prefix}" name="${name}" parent="${parent}"><origin xyz="${xyz}" rpy="${rpy}"/></xacro:pkm_port>
  </xacro:macro>
  </xacro:unless>
</robot>
