<!--
  ddwmr-twin: differential-drive wheeled mobile robot of Tran & Vu (JAEC 2024), Table 2 values.

  Frames: the chassis body frame sits at the midpoint of the drive axle, at wheel-centre height,
  x forward, y to the left, z up. Units: SI (m, kg, kg·m², s, N·m).

  Mass properties are explicit <inertial> elements (geoms carry no mass), so the compiled model
  holds exactly the parameters of ddwmr_twin.model.params; ddwmr_twin.plants.mujoco.model rebuilds this file
  through mujoco.MjSpec when parameters change and checks the element names it relies on.

  - chassis: m_B = 15 kg; yaw inertia J_Z = 0.35 kg·m² about the vertical axis through the axle
    midpoint. Its centre of mass is 0.05 m ahead of the axle, toward the caster, for static
    stability and so that a launch at up to g·0.05/0.0675 ≈ 7 m/s² keeps the caster on the
    floor (diaginertia z = J_Z - m_B·0.05² = 0.3125 about the centre of mass).
  - wheels: r_W = 0.0675 m, m_W = 0.5 kg, J_W = 2e-4 kg·m² about the axle, at y = ±W = ±0.2 m.
    The collision geom is a sphere of the wheel radius (a single contact point: a cylinder
    touches at two points and scrubs in turns); the cylinder is visual only.
  - caster: a passive ball caster 0.25 m ahead of the axle, frictionless (condim 1). Caster and
    wheel geoms have priority 1, so their own condim, friction and solref govern their contacts
    with the floor (MuJoCo would otherwise take the larger condim and friction of the pair).
  - actuators: each wheel hinge is driven by an instance of the actuator plugin ddwmr.dcmotor
    (ddwmr_twin/plants/mujoco/plugin/dcmotor.c): ctrl is the terminal voltage [V], clipped to
    ± supply_voltage_v; the plugin integrates the armature current (its plugin state, in A)
    exactly over each step and applies the wheel torque η_G·i_G·(K_t·i − B_m·ω_m) (gear 1:
    the gearbox is the plugin's gear_ratio). The config holds Table 2; ddwmr_twin rewrites it
    from a scenario's parameters through MjSpec. current_limit_a "none": no current limit.
    The file needs the plugin library loaded: `python -m ddwmr_twin plugin` builds it and
    prints how to open this file in MuJoCo's viewer (docs/model.md §3). Without the plugin,
    ddwmr_twin replaces both by plain torque motors for its Python and native motor layers.
-->
<mujoco model="ddwmr">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="RK4" cone="elliptic"/>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.70 0.72 0.75"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="chassis" rgba="0.16 0.42 0.78 1"/>
    <material name="tyre" rgba="0.12 0.12 0.12 1"/>
    <material name="hub" rgba="0.85 0.55 0.12 1"/>
    <material name="caster" rgba="0.65 0.65 0.65 1"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="5 5 0.05" material="grid"/>
    <body name="chassis" pos="0 0 0.0675">
      <freejoint name="chassis_free"/>
      <inertial pos="0.05 0 0" mass="15" diaginertia="0.1875 0.1875 0.3125"/>
      <site name="chassis_origin" pos="0 0 0" size="0.01"/>
      <geom name="chassis_body" type="box" pos="0.09 0 0.035" size="0.2 0.15 0.035"
            material="chassis" contype="0" conaffinity="0" mass="0"/>
      <geom name="heading_marker" type="box" pos="0.24 0 0.075" size="0.04 0.012 0.005"
            rgba="0.95 0.95 0.95 1" contype="0" conaffinity="0" mass="0"/>
      <geom name="caster" type="sphere" pos="0.25 0 -0.0425" size="0.025" material="caster"
            condim="1" priority="1" solref="0.005 1" mass="0"/>
      <body name="right_wheel" pos="0 -0.2 0">
        <joint name="right_wheel" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0001 0.0002 0.0001"/>
        <geom name="right_wheel_contact" type="sphere" size="0.0675" condim="3" priority="1"
              friction="1.5 0.005 0.0001" solref="0.005 1" group="3" mass="0"/>
        <geom name="right_wheel_tyre" type="cylinder" size="0.0675 0.015" euler="1.5707963 0 0"
              material="tyre" contype="0" conaffinity="0" mass="0"/>
        <geom name="right_wheel_spoke" type="box" size="0.055 0.0165 0.008" material="hub"
              contype="0" conaffinity="0" mass="0"/>
      </body>
      <body name="left_wheel" pos="0 0.2 0">
        <joint name="left_wheel" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0001 0.0002 0.0001"/>
        <geom name="left_wheel_contact" type="sphere" size="0.0675" condim="3" priority="1"
              friction="1.5 0.005 0.0001" solref="0.005 1" group="3" mass="0"/>
        <geom name="left_wheel_tyre" type="cylinder" size="0.0675 0.015" euler="1.5707963 0 0"
              material="tyre" contype="0" conaffinity="0" mass="0"/>
        <geom name="left_wheel_spoke" type="box" size="0.055 0.0165 0.008" material="hub"
              contype="0" conaffinity="0" mass="0"/>
      </body>
    </body>
  </worldbody>
  <extension>
    <plugin plugin="ddwmr.dcmotor"/>
  </extension>
  <actuator>
    <plugin name="right_wheel_torque" plugin="ddwmr.dcmotor" joint="right_wheel" gear="1"
            ctrlrange="-24 24">
      <config key="resistance_ohm" value="0.7424"/>
      <config key="inductance_h" value="0.0172"/>
      <config key="torque_constant_nm_per_a" value="0.6303"/>
      <config key="back_emf_constant_vs" value="0.6303"/>
      <config key="gear_ratio" value="2.0"/>
      <config key="gear_efficiency" value="0.85"/>
      <config key="viscous_friction_nms" value="0.0132"/>
      <config key="supply_voltage_v" value="24.0"/>
      <config key="current_limit_a" value="none"/>
    </plugin>
    <plugin name="left_wheel_torque" plugin="ddwmr.dcmotor" joint="left_wheel" gear="1"
            ctrlrange="-24 24">
      <config key="resistance_ohm" value="0.7424"/>
      <config key="inductance_h" value="0.0172"/>
      <config key="torque_constant_nm_per_a" value="0.6303"/>
      <config key="back_emf_constant_vs" value="0.6303"/>
      <config key="gear_ratio" value="2.0"/>
      <config key="gear_efficiency" value="0.85"/>
      <config key="viscous_friction_nms" value="0.0132"/>
      <config key="supply_voltage_v" value="24.0"/>
      <config key="current_limit_a" value="none"/>
    </plugin>
  </actuator>
  <sensor>
    <framepos name="chassis_pos" objtype="site" objname="chassis_origin"/>
    <framequat name="chassis_quat" objtype="site" objname="chassis_origin"/>
    <framelinvel name="chassis_linvel" objtype="site" objname="chassis_origin"/>
    <frameangvel name="chassis_angvel" objtype="site" objname="chassis_origin"/>
    <jointvel name="right_wheel_speed" joint="right_wheel"/>
    <jointvel name="left_wheel_speed" joint="left_wheel"/>
    <!-- each drive wheel's velocity at its centre, world frame: the wheel slip, computed in C -->
    <frameangvel name="right_wheel_angvel" objtype="body" objname="right_wheel"/>
    <framelinvel name="right_wheel_linvel" objtype="body" objname="right_wheel"/>
    <frameangvel name="left_wheel_angvel" objtype="body" objname="left_wheel"/>
    <framelinvel name="left_wheel_linvel" objtype="body" objname="left_wheel"/>
  </sensor>
</mujoco>
