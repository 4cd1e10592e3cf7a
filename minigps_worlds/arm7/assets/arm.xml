<!-- A PR2-like right arm (7 revolute joints in the PR2's order), torque-driven, gravity-compensated.
     Numbers: link offsets, joint ranges, damping, masses and effort limits of the public PR2
     description; link inertias approximate. The shoulder-pan axis is the world origin; the table
     top is at z = -0.40 m. Only the held object (geoms inside body "tool") and the scene's fixture
     and table collide: the links are visual. The composing code in model.py replaces the two
     markers HELD and FIXTURE below by a scene's XML and appends the motors (model.safety_actuators:
     the PR2's safety controller). -->
<mujoco model="pr2_like_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10" gravity="0 0 -9.81"/>
  <size memory="8M"/>
  <visual>
    <global offwidth="800" offheight="600"/>
    <quality shadowsize="1024"/>
  </visual>
  <default>
    <joint armature="0.04"/>
    <geom margin="0" solref="0.004 1" solimp="0.95 0.99 0.001" condim="3"/>
    <default class="link">
      <geom type="capsule" contype="0" conaffinity="0" rgba="0.55 0.6 0.7 1"/>
    </default>
    <default class="held">
      <geom contype="2" conaffinity="1" rgba="0.85 0.45 0.15 1"/>
    </default>
    <default class="fixture">
      <geom contype="1" conaffinity="2" rgba="0.6 0.6 0.6 1"/>
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.82 0.8 0.76" rgb2="0.76 0.74 0.7"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0.6 -0.5 1.2" dir="0 0.3 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <light pos="-0.5 0.5 1.0" dir="0.5 -0.3 -1" directional="true" diffuse="0.3 0.3 0.3"/>
    <geom name="table" class="fixture" type="box" size="0.5 0.6 0.02" pos="0.6 -0.2 -0.42" material="table"/>
    <geom name="torso" class="link" type="box" size="0.12 0.12 0.45" pos="-0.22 0.19 -0.05" rgba="0.8 0.8 0.82 1"/>
    <body name="shoulder_pan_link" gravcomp="1">
      <joint name="shoulder_pan" axis="0 0 1" range="-2.285 0.715" damping="10"/>
      <inertial pos="-0.03 0 -0.17" mass="25.8" diaginertia="0.87 0.87 0.27"/>
      <geom class="link" type="cylinder" size="0.07 0.12" pos="0 0 -0.12"/>
      <body name="shoulder_lift_link" pos="0.1 0 0" gravcomp="1">
        <joint name="shoulder_lift" axis="0 1 0" range="-0.524 1.396" damping="10"/>
        <inertial pos="0.02 0 0" mass="2.75" diaginertia="0.021 0.026 0.021"/>
        <geom class="link" fromto="0 -0.06 0 0 0.06 0" size="0.06"/>
        <body name="upper_arm_roll_link" gravcomp="1">
          <joint name="upper_arm_roll" axis="1 0 0" range="-3.9 0.8" damping="0.1"/>
          <inertial pos="0.21 0 0" mass="6.02" diaginertia="0.015 0.086 0.088"/>
          <geom class="link" fromto="0.05 0 0 0.36 0 0" size="0.05"/>
          <body name="elbow_flex_link" pos="0.4 0 0" gravcomp="1">
            <joint name="elbow_flex" axis="0 1 0" range="-2.321 0" damping="1"/>
            <inertial pos="0 0 0" mass="1.90" diaginertia="0.0035 0.0044 0.0036"/>
            <geom class="link" fromto="0 -0.045 0 0 0.045 0" size="0.045" rgba="0.35 0.4 0.5 1"/>
            <body name="forearm_roll_link" gravcomp="1">
              <joint name="forearm_roll" axis="1 0 0" limited="false" damping="0.1"/>
              <inertial pos="0.18 0 0" mass="2.58" diaginertia="0.0039 0.0147 0.0153"/>
              <geom class="link" fromto="0.05 0 0 0.29 0 0" size="0.04"/>
              <body name="wrist_flex_link" pos="0.321 0 0" gravcomp="1">
                <joint name="wrist_flex" axis="0 1 0" range="-2.094 0" damping="0.1"/>
                <inertial pos="0 0 0" mass="0.61" diaginertia="0.00066 0.00066 0.00059"/>
                <geom class="link" fromto="0 -0.03 0 0 0.03 0" size="0.03" rgba="0.35 0.4 0.5 1"/>
                <body name="wrist_roll_link" gravcomp="1">
                  <joint name="wrist_roll" axis="1 0 0" limited="false" damping="0.1"/>
                  <inertial pos="0.06 0 0" mass="0.58" diaginertia="0.0010 0.0019 0.0019"/>
                  <geom class="link" type="box" size="0.05 0.04 0.02" pos="0.07 0 0"/>
                  <!-- the tool frame: z up when the gripper points down (-z), so a held object is
                       written in its upright coordinates, below the origin -->
                  <body name="tool" pos="0.18 0 0" euler="0 -1.5707963267948966 0" gravcomp="1">
                    <site name="tool" size="0.004" rgba="1 0 0 1"/>
                    <!--HELD-->
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <!--FIXTURE-->
  </worldbody>
</mujoco>
