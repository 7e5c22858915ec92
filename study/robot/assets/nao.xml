<!--
  A Nao-like humanoid made of primitives (no Aldebaran meshes: those are CC BY-NC-ND).

  Proportions follow Aldebaran's published link lengths for Nao V5/V6: torso origin 333 mm
  above the floor (hip 85 mm below it, thigh 100 mm, tibia 102.9 mm, foot 45.2 mm), HeadYaw
  126.5 mm above the torso origin (459.5 mm above the floor), the top camera 58.7 mm ahead of
  and 63.6 mm above HeadPitch (523 mm above the floor), shoulders 98 mm to the side and
  100 mm above the torso origin, overall height about 0.574 m.

  Only the head is articulated: HeadYaw (about +z, positive turns left, +-119.5 deg) and
  HeadPitch (about +y, positive looks down, -38.5 to 29.5 deg), with NAOqi's sign
  conventions and limits. MJCF has no joint speed limit, so the Nao's maximum joint speeds
  (8.26797 and 7.19407 rad/s) are custom numeric fields named <joint>_max_velocity, which the
  gaze controller reads from the model.

  The robot faces +x. Geoms are visual only (contype 0): the robot never touches the people.
-->
<mujoco model="nao">
  <compiler angle="degree" autolimits="true"/>

  <default>
    <default class="nao">
      <geom contype="0" conaffinity="0" group="2" density="600" material="nao_white"/>
      <joint damping="0.2" armature="0.005"/>
      <!-- inheritrange: the control range is the joint range (ctrlrange is not converted from degrees). -->
      <position kp="10" dampratio="1" inheritrange="1"/>
      <default class="nao_trim">
        <geom material="nao_gray"/>
      </default>
      <default class="nao_dark">
        <geom material="nao_dark"/>
      </default>
      <default class="nao_eye">
        <geom type="sphere" size="0.013" material="nao_eye"/>
      </default>
      <default class="head_yaw">
        <joint axis="0 0 1" range="-119.5 119.5"/>
      </default>
      <default class="head_pitch">
        <joint axis="0 1 0" range="-38.5 29.5"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="nao_white" rgba="0.93 0.93 0.91 1" specular="0.4" shininess="0.5"/>
    <material name="nao_gray" rgba="0.45 0.47 0.5 1" specular="0.3"/>
    <material name="nao_dark" rgba="0.12 0.12 0.14 1"/>
    <material name="nao_eye" rgba="0.35 0.75 1 1" emission="0.6"/>
  </asset>

  <custom>
    <numeric name="HeadYaw_max_velocity" data="8.26797"/>
    <numeric name="HeadPitch_max_velocity" data="7.19407"/>
  </custom>

  <worldbody>
    <body name="nao" pos="0 0 0.333" childclass="nao">
      <!-- torso and pelvis -->
      <geom name="chest" type="ellipsoid" pos="-0.005 0 0.04" size="0.052 0.074 0.078"/>
      <geom name="chest_plate" class="nao_trim" type="ellipsoid" pos="0.036 0 0.05" size="0.02 0.045 0.04"/>
      <geom name="pelvis" class="nao_trim" type="ellipsoid" pos="0 0 -0.055" size="0.045 0.068 0.035"/>
      <!-- arms, hanging at the sides -->
      <geom name="shoulder_l" type="sphere" pos="0 0.098 0.1" size="0.033"/>
      <geom name="shoulder_r" type="sphere" pos="0 -0.098 0.1" size="0.033"/>
      <geom name="upper_arm_l" type="capsule" fromto="0 0.105 0.09 0.01 0.112 0.0" size="0.028"/>
      <geom name="upper_arm_r" type="capsule" fromto="0 -0.105 0.09 0.01 -0.112 0.0" size="0.028"/>
      <geom name="forearm_l" type="capsule" fromto="0.01 0.112 0.0 0.055 0.105 -0.07" size="0.024"/>
      <geom name="forearm_r" type="capsule" fromto="0.01 -0.112 0.0 0.055 -0.105 -0.07" size="0.024"/>
      <geom name="hand_l" class="nao_trim" type="sphere" pos="0.065 0.102 -0.088" size="0.022"/>
      <geom name="hand_r" class="nao_trim" type="sphere" pos="0.065 -0.102 -0.088" size="0.022"/>
      <!-- legs -->
      <geom name="thigh_l" type="capsule" fromto="0 0.05 -0.085 0.005 0.05 -0.185" size="0.036"/>
      <geom name="thigh_r" type="capsule" fromto="0 -0.05 -0.085 0.005 -0.05 -0.185" size="0.036"/>
      <geom name="tibia_l" type="capsule" fromto="0.005 0.05 -0.19 0 0.05 -0.285" size="0.033"/>
      <geom name="tibia_r" type="capsule" fromto="0.005 -0.05 -0.19 0 -0.05 -0.285" size="0.033"/>
      <geom name="foot_l" type="box" pos="0.02 0.05 -0.31" size="0.08 0.044 0.023"/>
      <geom name="foot_r" type="box" pos="0.02 -0.05 -0.31" size="0.08 0.044 0.023"/>

      <body name="Neck" pos="0 0 0.1265">
        <joint name="HeadYaw" class="head_yaw"/>
        <geom name="neck" class="nao_dark" type="cylinder" pos="0 0 -0.012" size="0.022 0.014"/>

        <body name="Head">
          <joint name="HeadPitch" class="head_pitch"/>
          <geom name="skull" type="ellipsoid" pos="-0.005 0 0.056" size="0.062 0.068 0.058"/>
          <geom name="face" class="nao_dark" type="ellipsoid" pos="0.034 0 0.046" size="0.03 0.05 0.032"/>
          <geom name="eye_l" class="nao_eye" pos="0.056 0.026 0.05"/>
          <geom name="eye_r" class="nao_eye" pos="0.056 -0.026 0.05"/>
          <geom name="ear_l" class="nao_trim" type="cylinder" pos="-0.005 0.066 0.048" zaxis="0 1 0" size="0.03 0.008"/>
          <geom name="ear_r" class="nao_trim" type="cylinder" pos="-0.005 -0.066 0.048" zaxis="0 1 0" size="0.03 0.008"/>
          <!-- The top camera, at the eyes: it looks along +x of the head (MuJoCo cameras look along -z). -->
          <camera name="eyes" pos="0.0587 0 0.0636" xyaxes="0 -1 0 0 0 1" fovy="47.64"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="HeadYaw" joint="HeadYaw" class="head_yaw"/>
    <position name="HeadPitch" joint="HeadPitch" class="head_pitch"/>
  </actuator>
</mujoco>
