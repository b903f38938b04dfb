<!--
  fmg-twin workstation: the room, the table, the user's stool and the props of the paper's
  HRI demonstration. The robot (Menagerie Panda) and the human (myo-sim MyoArm) are attached
  to the frames named here by twin/scene/workstation.py with MjSpec.

  World frame: origin on the floor below the user's torso frame; X forward from the user
  towards the robot, Y to the user's left, Z up (right-handed). Lengths in metres.
-->
<mujoco model="workstation">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <visual>
    <global offwidth="1280" offheight="960" azimuth="-140" elevation="-25"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.75 0.8 0.9" rgb2="0.3 0.35 0.4" width="256" height="256"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.45 0.47 0.5" rgb2="0.38 0.4 0.43" width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="6 6" reflectance="0.05"/>
    <material name="table_top" rgba="0.72 0.6 0.45 1"/>
    <material name="metal" rgba="0.5 0.52 0.55 1"/>
    <material name="stool" rgba="0.25 0.25 0.3 1"/>
    <material name="object" rgba="0.85 0.3 0.2 1"/>
    <material name="tool" rgba="0.95 0.75 0.1 1"/>
    <material name="mug" rgba="0.2 0.45 0.8 1"/>
    <material name="tray" rgba="0.3 0.6 0.35 1"/>
  </asset>

  <default>
    <!-- Furniture collides with nothing: the human is kinematic and the Panda is bolted down. -->
    <default class="furniture">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="prop">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0.6 -1.0 2.6" dir="-0.2 0.4 -1" diffuse="0.5 0.5 0.5" castshadow="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor" class="furniture"/>

    <!-- Table: top 0.74 m high, front edge 0.22 m ahead of the torso frame. -->
    <body name="table" pos="0.72 0 0">
      <site name="table_frame" pos="0 0 0.74" size="0.01" group="5"/>
      <geom name="table_top" type="box" pos="0 0 0.725" size="0.5 0.7 0.015" material="table_top" class="furniture"/>
      <geom name="table_leg_fl" type="box" pos="-0.45 -0.65 0.355" size="0.025 0.025 0.355" material="metal" class="furniture"/>
      <geom name="table_leg_fr" type="box" pos="-0.45 0.65 0.355" size="0.025 0.025 0.355" material="metal" class="furniture"/>
      <geom name="table_leg_bl" type="box" pos="0.45 -0.65 0.355" size="0.025 0.025 0.355" material="metal" class="furniture"/>
      <geom name="table_leg_br" type="box" pos="0.45 0.65 0.355" size="0.025 0.025 0.355" material="metal" class="furniture"/>
      <!-- The robot's mounting point: 0.72 m ahead of the user's torso frame, facing the user. -->
      <site name="robot_mount" pos="0 0 0.74" euler="0 0 3.14159265" size="0.01" group="5"/>
    </body>

    <!-- The user sits: torso upright and fixed (the human's attachment frame). -->
    <body name="stool" pos="-0.05 0 0">
      <geom name="stool_seat" type="cylinder" pos="0 0 0.5" size="0.2 0.025" material="stool" class="furniture"/>
      <geom name="stool_post" type="cylinder" pos="0 0 0.25" size="0.03 0.25" material="metal" class="furniture"/>
    </body>

    <!-- Pick and place spots of the robot's path, and the props the user handles. -->
    <site name="pick_spot" pos="0.46 -0.30 0.74" size="0.04 0.04 0.002" type="box" rgba="0.9 0.2 0.2 0.4" group="1"/>
    <site name="place_spot" pos="0.46 0.30 0.74" size="0.04 0.04 0.002" type="box" rgba="0.2 0.8 0.3 0.4" group="1"/>
    <body name="object_box" pos="0.46 -0.30 0.765">
      <geom name="object_box" type="box" size="0.025 0.025 0.025" material="object" class="prop"/>
    </body>
    <body name="tray" pos="0.46 0.30 0.745">
      <geom name="tray" type="box" size="0.08 0.06 0.005" material="tray" class="prop"/>
    </body>
    <body name="screwdriver" pos="0.30 -0.52 0.755" euler="0 1.5708 0.4">
      <geom name="screwdriver_handle" type="capsule" size="0.013 0.04" material="tool" class="prop"/>
      <geom name="screwdriver_shaft" type="cylinder" pos="0 0 0.08" size="0.003 0.05" material="metal" class="prop"/>
    </body>
    <body name="mug" pos="0.32 0.12 0.785">
      <geom name="mug" type="cylinder" size="0.04 0.045" material="mug" class="prop"/>
    </body>
    <body name="wrench" pos="0.55 -0.55 0.745" euler="0 0 0.9">
      <geom name="wrench" type="box" size="0.09 0.012 0.004" material="metal" class="prop"/>
    </body>
  </worldbody>
</mujoco>
