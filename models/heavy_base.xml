<!--
  heavy_base: a second differential-drive robot for ddwmr-twin, written by hand (issue 19):
  a 40 kg base that is built unlike the paper's robot (models/ddwmr.xml) on purpose, so the
  twin's general MJCF front end (docs/robots.md) has to find everything by itself.

  - The chassis frame is NOT at the axle: body "base" has its frame on the floor under the
    middle of the deck, 0.2 m ahead of the drive axle. The twin reports and controls the axle
    midpoint (REP-105 base_link) all the same.
  - Wheel axes in the "outward" convention of many URDF exports: each wheel body is turned so
    that its joint axis (0 0 1 in the wheel frame) points away from the robot: the left one to
    +y, the right one to -y. Turning both wheels positively would spin the robot; the twin
    orients the right axis to the left before it defines "forward".
  - Larger wheels (radius 0.1 m, 1.6 kg), joint damping (0.05 N·m·s/rad, bearings and seals)
    and armature (0.008 kg·m², the gear motor's rotor inertia reflected through the gear).
  - Two frictionless ball casters ahead of the axle at ±0.16 m, each in its own welded body
    with a mass of its own; a battery at the rear of the deck.
  - The tyre's collision geom is a sphere of the wheel radius (one contact point; a cylinder
    touches at two and scrubs in turns); the cylinder is visual only.
  - No actuators: the twin puts its DC motors on the two wheel hinges.
  Units SI.
-->
<mujoco model="heavy_base">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.001" cone="elliptic"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <texture name="checker" type="2d" builtin="checker" rgb1="0.80 0.82 0.84"
             rgb2="0.66 0.68 0.72" width="512" height="512"/>
    <material name="ground" texture="checker" texrepeat="10 10" reflectance="0.05"/>
    <material name="deck" rgba="0.30 0.33 0.36 1"/>
    <material name="bumper" rgba="0.90 0.55 0.10 1"/>
    <material name="battery" rgba="0.15 0.45 0.25 1"/>
    <material name="tyre" rgba="0.10 0.10 0.10 1"/>
    <material name="rim" rgba="0.75 0.75 0.78 1"/>
  </asset>
  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="drive">
      <joint type="hinge" axis="0 0 1" damping="0.05" armature="0.008"/>
    </default>
    <default class="ball">
      <geom type="sphere" size="0.03" condim="1" priority="1" solref="0.005 1"
            rgba="0.6 0.6 0.6 1"/>
    </default>
  </default>
  <worldbody>
    <light name="key" pos="1 -1 4" dir="-0.2 0.2 -1" directional="true"/>
    <geom name="ground" type="plane" size="8 8 0.1" material="ground"/>
    <body name="base" pos="0 0 0">
      <freejoint name="base_free"/>
      <!-- deck 0.70 x 0.50 x 0.16 m, 34 kg; its centre 0.05 m ahead of the frame -->
      <geom name="deck" class="visual" type="box" pos="0.05 0 0.17" size="0.35 0.25 0.08"
            material="deck" mass="34"/>
      <geom name="bumper" class="visual" type="box" pos="0.41 0 0.14" size="0.01 0.24 0.03"
            material="bumper" mass="0"/>
      <!-- battery at the rear of the deck, 6 kg -->
      <geom name="battery" class="visual" type="box" pos="-0.18 0 0.28" size="0.08 0.15 0.04"
            material="battery" mass="6"/>
      <body name="caster_left" pos="0.25 0.16 0.03">
        <geom name="caster_left_ball" class="ball" mass="0.3"/>
      </body>
      <body name="caster_right" pos="0.25 -0.16 0.03">
        <geom name="caster_right_ball" class="ball" mass="0.3"/>
      </body>
      <!-- wheels: 0.2 m behind the frame, axle 0.1 m above the floor, half-track 0.27 m;
           each wheel frame's z axis (the joint axis) points outward -->
      <body name="wheel_left" pos="-0.2 0.27 0.1" euler="-90 0 0">
        <joint name="wheel_left_joint" class="drive"/>
        <inertial pos="0 0 0" mass="1.6" diaginertia="0.0045 0.0045 0.008"/>
        <geom name="wheel_left_tyre" type="sphere" size="0.1" friction="1.2 0.005 0.0001"
              priority="1" solref="0.005 1" group="3" mass="0"/>
        <geom name="wheel_left_visual" class="visual" type="cylinder" size="0.1 0.025"
              material="tyre" mass="0"/>
        <geom name="wheel_left_rim" class="visual" type="box" size="0.07 0.012 0.027"
              material="rim" mass="0"/>
      </body>
      <body name="wheel_right" pos="-0.2 -0.27 0.1" euler="90 0 0">
        <joint name="wheel_right_joint" class="drive"/>
        <inertial pos="0 0 0" mass="1.6" diaginertia="0.0045 0.0045 0.008"/>
        <geom name="wheel_right_tyre" type="sphere" size="0.1" friction="1.2 0.005 0.0001"
              priority="1" solref="0.005 1" group="3" mass="0"/>
        <geom name="wheel_right_visual" class="visual" type="cylinder" size="0.1 0.025"
              material="tyre" mass="0"/>
        <geom name="wheel_right_rim" class="visual" type="box" size="0.07 0.012 0.027"
              material="rim" mass="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
