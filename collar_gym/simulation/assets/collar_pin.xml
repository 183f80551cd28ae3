<!--
  collar-gym: a threaded pin fixed on a structure and a robot tool holding a collar.

  Units: SI (m, kg, s, N).  World z points up along the pin axis; the pin top is at z = 0.
  The robot flange has three slide joints (x, y, z) and the wrist hinge (screwing axis,
  positive = screwing direction, clockwise seen from above), each driven by a position
  servo that tracks the admittance controller's command (collar_gym/simulation/simulator.py).
  The wrist force/torque sensor sits between the wrist and the gripper ("ft" body): it reads
  everything the pin and the thread exert on the gripper/collar subtree.

  The collar's bore is a ring of capsules (lead-in cone + bore) and its bottom face a ring of
  boxes: MuJoCo contacts between these and the pin capsule give the chamfer's centring forces
  during alignment and hold the collar on the pin tip when it lands beyond the lead-in.
  The thread itself is the model in thread.py: a mocap "thread flank" plate under the collar's
  thread start (geom group 2 collisions only) carries the axial thread load through a MuJoCo
  contact, its height set each control cycle from the thread state; thread torques act on the
  collar body through xfrc_applied.
-->
<mujoco model="collar_pin">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.004" integrator="implicitfast" gravity="0 0 -9.81" cone="elliptic">
    <flag warmstart="enable"/>
  </option>
  <size memory="256K"/>

  <default>
    <geom contype="0" conaffinity="0" solref="0.004 1" solimp="0.95 0.99 0.0002" friction="0.2 0.005 0.0001" margin="0.000005"/>
    <default class="bore">
      <geom type="capsule" size="0.0003" contype="1" conaffinity="0" mass="0.0002" rgba="0.75 0.75 0.8 1"/>
    </default>
    <default class="face">
      <geom type="box" size="0.00085 0.0029 0.0003" contype="5" conaffinity="0" mass="0.0002" rgba="0.7 0.7 0.75 1"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" mass="0"/>
    </default>
  </default>

  <visual>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.3 0.35" rgb2="0.3 0.35 0.4" width="64" height="64"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <light pos="0.05 -0.05 0.15" dir="-0.3 0.3 -1" directional="false"/>
    <!-- the structure (aircraft skin) and the threaded pin (#10-32 UNF: 4.8 mm major diameter) -->
    <!-- the structure's surface: a real contact for the collar's face (placed per episode) -->
    <body name="structure" mocap="true" pos="0 0 -0.013">
      <geom name="structure" type="box" pos="0 0 -0.005" size="0.03 0.03 0.005" material="grid" contype="0" conaffinity="4" condim="3" friction="0.15 0.005 0.0001"/>
    </body>
    <geom name="pin" type="capsule" fromto="0 0 -0.0080 0 0 -0.0024" size="0.0024" contype="0" conaffinity="1" rgba="0.55 0.55 0.6 1"/>

    <!-- the pin's thread flank under the collar's thread start: height set by thread.py -->
    <body name="thread_flank" mocap="true" pos="0 0 -0.003">
      <geom name="flank" type="box" size="0.0012 0.0012 0.0002" pos="0 0 -0.0002" contype="0" conaffinity="2" group="3" condim="1" margin="0.0001"/>
    </body>

    <!-- robot flange: admittance-commanded translation and the wrist (screwing) rotation -->
    <body name="flange" pos="0 0 0.030" gravcomp="1">
      <inertial pos="0 0 0" mass="2.0" diaginertia="0.002 0.002 0.002"/>
      <joint name="x" type="slide" axis="1 0 0" damping="2"/>
      <joint name="y" type="slide" axis="0 1 0" damping="2"/>
      <joint name="z" type="slide" axis="0 0 1" damping="2"/>
      <joint name="wrist" type="hinge" axis="0 0 -1" damping="0.3"/>
      <geom class="visual" type="cylinder" size="0.02 0.004" pos="0 0 0.004" rgba="0.9 0.45 0.1 1"/>
      <!-- force/torque sensor and pneumatic gripper -->
      <body name="ft" pos="0 0 -0.010" gravcomp="1">
        <inertial pos="0 0 -0.008" mass="0.35" diaginertia="0.0002 0.0002 0.0001"/>
        <site name="ft_site" pos="0 0 0" euler="180 0 0" size="0.004"/>
        <geom class="visual" type="cylinder" size="0.012 0.006" pos="0 0 0" rgba="0.2 0.2 0.25 0.6"/>
        <geom class="visual" type="box" size="0.003 0.009 0.006" pos="0.008 0 -0.012" rgba="0.3 0.3 0.35 0.35"/>
        <geom class="visual" type="box" size="0.003 0.009 0.006" pos="-0.008 0 -0.012" rgba="0.3 0.3 0.35 0.35"/>
        <!-- the collar; its tilt in the gripper is set per episode (Conditions.tilt) -->
        <body name="collar" pos="0 0 -0.015" gravcomp="1">
          <inertial pos="0 0 0.0025" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
          <!-- the grip: the collar turns in the gripper once the torque exceeds the grip's
               friction (frictionloss = the episode's grip torque, set per episode) -->
          <joint name="grip" type="hinge" axis="0 0 -1" frictionloss="3" armature="0.001" damping="0.002" solreffriction="0.008 1" solimpfriction="0.9999 0.9999 0.001"/>
          <geom class="visual" type="cylinder" size="0.0058 0.0025" pos="0 0 0.0025" rgba="0.8 0.7 0.3 0.5"/>
          <geom name="lead_in0" class="bore" fromto="0.0042 0 0.0003 0.0028 0 0.00175"/>
          <geom name="lead_in1" class="bore" fromto="0.0021 0.00363731 0.0003 0.0014 0.00242487 0.00175"/>
          <geom name="lead_in2" class="bore" fromto="-0.0021 0.00363731 0.0003 -0.0014 0.00242487 0.00175"/>
          <geom name="lead_in3" class="bore" fromto="-0.0042 5.14352e-19 0.0003 -0.0028 3.42901e-19 0.00175"/>
          <geom name="lead_in4" class="bore" fromto="-0.0021 -0.00363731 0.0003 -0.0014 -0.00242487 0.00175"/>
          <geom name="lead_in5" class="bore" fromto="0.0021 -0.00363731 0.0003 0.0014 -0.00242487 0.00175"/>
          <geom name="bore0" class="bore" fromto="0.0019799 0.0019799 0.00175 0.0019799 0.0019799 0.0026"/>
          <geom name="bore1" class="bore" fromto="-0.0019799 0.0019799 0.00175 -0.0019799 0.0019799 0.0026"/>
          <geom name="bore2" class="bore" fromto="-0.0019799 -0.0019799 0.00175 -0.0019799 -0.0019799 0.0026"/>
          <geom name="bore3" class="bore" fromto="0.0019799 -0.0019799 0.00175 0.0019799 -0.0019799 0.0026"/>
          <geom name="face0" class="face" pos="0.00446003 0.002575 0.0003" euler="0 0 30.0"/>
          <geom name="face1" class="face" pos="3.15347e-19 0.00515 0.0003" euler="0 0 90.0"/>
          <geom name="face2" class="face" pos="-0.00446003 0.002575 0.0003" euler="0 0 150.0"/>
          <geom name="face3" class="face" pos="-0.00446003 -0.002575 0.0003" euler="0 0 210.0"/>
          <geom name="face4" class="face" pos="-9.4604e-19 -0.00515 0.0003" euler="0 0 270.0"/>
          <geom name="face5" class="face" pos="0.00446003 -0.002575 0.0003" euler="0 0 330.0"/>
          <!-- the collar's thread start, resting on the pin's thread flank -->
          <geom name="crest" type="sphere" size="0.0002" pos="0 0 0.00175" contype="2" conaffinity="0" group="3" mass="0"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- robot joint servos: stiff position tracking of the admittance command -->
    <position name="x" joint="x" kp="20000" kv="400"/>
    <position name="y" joint="y" kp="20000" kv="400"/>
    <position name="z" joint="z" kp="20000" kv="400"/>
    <!-- wrist drive; forcerange = the drive's torque limit (set per episode) -->
    <position name="wrist" joint="wrist" kp="20" kv="0.3" forcerange="-1.5 1.5"/>
  </actuator>

  <sensor>
    <force name="ft_force" site="ft_site"/>
    <torque name="ft_torque" site="ft_site"/>
  </sensor>
</mujoco>
