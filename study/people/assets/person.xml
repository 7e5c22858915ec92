<!--
  One person of the evaluation scene: a simple articulated figure about 1.76 m tall.

  The root is a mocap body at floor level (x forward, y to the person's left, z up): the
  scenario moves and turns it. Arms, legs, head and jaw are jointed and posed kinematically
  by study.robot.scene from the scenario (waving, pointing, crossed arms, walking, talking).

  Arm chain, in the order MuJoCo composes the joints of one body: abduct (about x, raises the
  arm sideways), flex (about y, negative raises it forward), twist (about z, the upper arm's
  long axis, which orients the elbow's bending plane), then the elbow (about y).

  The speech bubble beside the head is the visible talking cue: the scene makes it opaque
  while the person talks and invisible otherwise (its colour is set on the geom, not through
  a material, so that the alpha can be switched per frame).

  The scene attaches one copy per person with the prefix person_<k>/ and recolours
  person_<k>/shirt. All geoms are visual only (contype 0).
-->
<mujoco model="person">
  <compiler angle="degree" autolimits="true"/>

  <default>
    <default class="person">
      <geom contype="0" conaffinity="0" group="2" density="1000" material="shirt"/>
      <joint type="hinge" damping="5" armature="0.05"/>
      <default class="skin">
        <geom material="skin"/>
      </default>
      <default class="trousers">
        <geom material="trousers"/>
      </default>
      <default class="hair">
        <geom material="hair"/>
      </default>
      <default class="shoe">
        <geom material="shoe"/>
      </default>
      <default class="abduct">
        <joint axis="1 0 0"/>
      </default>
      <default class="flex">
        <joint axis="0 1 0"/>
      </default>
      <default class="twist">
        <joint axis="0 0 1"/>
      </default>
      <default class="speech">
        <geom type="ellipsoid" rgba="1 1 1 0" density="0"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="shirt" rgba="0.8 0.25 0.2 1"/>
    <material name="trousers" rgba="0.2 0.22 0.3 1"/>
    <material name="skin" rgba="0.87 0.7 0.58 1"/>
    <material name="hair" rgba="0.22 0.15 0.1 1"/>
    <material name="shoe" rgba="0.1 0.1 0.1 1"/>
    <material name="eye" rgba="0.08 0.08 0.08 1"/>
    <material name="mouth" rgba="0.45 0.12 0.12 1"/>
  </asset>

  <worldbody>
    <body name="person" mocap="true" childclass="person">
      <geom name="pelvis" class="trousers" type="ellipsoid" pos="0 0 0.95" size="0.11 0.17 0.1"/>
      <geom name="torso" type="ellipsoid" pos="0 0 1.19" size="0.12 0.19 0.26"/>
      <geom name="neck" class="skin" type="capsule" fromto="0 0 1.4 0 0 1.52" size="0.05"/>

      <body name="head" pos="0 0 1.52">
        <joint name="neck_yaw" class="twist"/>
        <joint name="neck_pitch" class="flex"/>
        <geom name="skull" class="skin" type="sphere" pos="0 0 0.12" size="0.11"/>
        <geom name="hair" class="hair" type="ellipsoid" pos="-0.025 0 0.165" size="0.1 0.112 0.08"/>
        <geom name="nose" class="skin" type="capsule" fromto="0.1 0 0.13 0.125 0 0.115" size="0.017"/>
        <!-- Eyes are boxes: a few pixels at video size, and a sphere costs 12 times the triangles. -->
        <geom name="eye_l" type="box" material="eye" pos="0.1 0.04 0.145" size="0.01 0.013 0.012"/>
        <geom name="eye_r" type="box" material="eye" pos="0.1 -0.04 0.145" size="0.01 0.013 0.012"/>
        <body name="jaw" pos="0.094 0 0.075">
          <joint name="jaw" type="slide" axis="0 0 1"/>
          <geom name="mouth" type="box" material="mouth" size="0.014 0.035 0.007"/>
        </body>
        <geom name="speech" class="speech" pos="0.02 0.19 0.33" size="0.05 0.13 0.075"/>
        <geom name="speech_tail" class="speech" pos="0.02 0.1 0.24" size="0.025 0.03 0.025"/>
      </body>

      <body name="shoulder_l" pos="0 0.215 1.38">
        <joint name="shoulder_l_abduct" class="abduct"/>
        <joint name="shoulder_l_flex" class="flex"/>
        <joint name="shoulder_l_twist" class="twist"/>
        <geom name="upper_arm_l" type="capsule" fromto="0 0 0 0 0 -0.28" size="0.048"/>
        <body name="elbow_l" pos="0 0 -0.28">
          <joint name="elbow_l" class="flex"/>
          <geom name="forearm_l" class="skin" type="capsule" fromto="0 0 0 0 0 -0.24" size="0.04"/>
          <geom name="hand_l" class="skin" type="sphere" pos="0 0 -0.29" size="0.05"/>
        </body>
      </body>
      <body name="shoulder_r" pos="0 -0.215 1.38">
        <joint name="shoulder_r_abduct" class="abduct"/>
        <joint name="shoulder_r_flex" class="flex"/>
        <joint name="shoulder_r_twist" class="twist"/>
        <geom name="upper_arm_r" type="capsule" fromto="0 0 0 0 0 -0.28" size="0.048"/>
        <body name="elbow_r" pos="0 0 -0.28">
          <joint name="elbow_r" class="flex"/>
          <geom name="forearm_r" class="skin" type="capsule" fromto="0 0 0 0 0 -0.24" size="0.04"/>
          <geom name="hand_r" class="skin" type="sphere" pos="0 0 -0.29" size="0.05"/>
        </body>
      </body>

      <body name="hip_l" pos="0 0.095 0.92">
        <joint name="hip_l" class="flex"/>
        <geom name="thigh_l" class="trousers" type="capsule" fromto="0 0 0 0 0 -0.42" size="0.068"/>
        <body name="knee_l" pos="0 0 -0.42">
          <joint name="knee_l" class="flex"/>
          <geom name="shin_l" class="trousers" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.055"/>
          <geom name="shoe_l" class="shoe" type="box" pos="0.045 0 -0.46" size="0.12 0.05 0.04"/>
        </body>
      </body>
      <body name="hip_r" pos="0 -0.095 0.92">
        <joint name="hip_r" class="flex"/>
        <geom name="thigh_r" class="trousers" type="capsule" fromto="0 0 0 0 0 -0.42" size="0.068"/>
        <body name="knee_r" pos="0 0 -0.42">
          <joint name="knee_r" class="flex"/>
          <geom name="shin_r" class="trousers" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.055"/>
          <geom name="shoe_r" class="shoe" type="box" pos="0.045 0 -0.46" size="0.12 0.05 0.04"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
