<!--
  The stimuli's room: where the people of the 2D and VR clips stand, seen from the viewer's eyes.

  The viewer sits at the origin looking along +x (y to the viewer's left, z up), as the robot
  does in study/robot/assets/scene.xml; study.stimuli.scene attaches the people
  (study/robot/assets/person.xml, one identical copy per person), adds the 2D clip's box and
  the cameras a panorama needs (study.stimuli.render.add_view_cameras) at the viewer's eye
  height. There is no robot: the participant is the viewer.

  A room 12 m x 14 m with walls, ceiling and two lights, closed on every side so that the
  360-degree VR clip has a background everywhere without a skybox. Plain colours and coarse
  primitives, chosen for software rendering with OSMesa, as in the robot's scene: the
  triangles of the curved geoms and textures dominate a frame's time.
-->
<mujoco model="gaze study stimuli">
  <statistic center="2 0 1" extent="4"/>

  <visual>
    <headlight diffuse="0.45 0.45 0.45" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <quality offsamples="0" numslices="12" numstacks="6" numquads="1"/>
    <map znear="0.01" zfar="40"/>
  </visual>

  <default>
    <default class="room">
      <geom type="box" contype="0" conaffinity="0" material="wall"/>
    </default>
  </default>

  <asset>
    <material name="floor" rgba="0.74 0.71 0.66 1" specular="0" emission="0.15"/>
    <material name="wall" rgba="0.86 0.85 0.82 1" specular="0" emission="0.2"/>
    <material name="wall_far" rgba="0.78 0.8 0.84 1" specular="0" emission="0.2"/>
    <material name="ceiling" rgba="0.93 0.93 0.92 1" emission="0.6"/>
    <material name="box" rgba="0.72 0.52 0.3 1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="2 -1 5" dir="-0.3 0.2 -1" directional="true" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <light name="fill" pos="-2 2 3" dir="0.5 -0.3 -1" directional="true" diffuse="0.2 0.2 0.2" specular="0 0 0"/>
    <!-- A box, not a plane: MuJoCo shades a plane seen at the grazing angles of a seated viewer darker than a box. -->
    <geom name="floor" class="room" pos="0 0 -0.05" size="6 7 0.05" material="floor"/>
    <geom name="wall_ahead" class="room" pos="6 0 1.6" size="0.05 7 1.6" material="wall_far"/>
    <geom name="wall_behind" class="room" pos="-6 0 1.6" size="0.05 7 1.6"/>
    <geom name="wall_left" class="room" pos="0 7 1.6" size="6 0.05 1.6"/>
    <geom name="wall_right" class="room" pos="0 -7 1.6" size="6 0.05 1.6"/>
    <geom name="ceiling" class="room" pos="0 0 3.25" size="6 7 0.05" material="ceiling"/>
  </worldbody>
</mujoco>
