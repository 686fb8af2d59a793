<!-- The single-axis bench of the paper (Fig. 3): stepper + spindle -> master piston ->
     two water-filled hose lines -> slave piston -> load cell + throttled pneumatic load.
     This file holds the fixed structure and the solver settings. The hose lines (lumped
     fluid masses joined by tendon springs), masses, stiffnesses and friction levels are
     filled in by twin/bench.py from the parameter set (models/bench.toml), so that the
     physics follows from geometry and materials. All units SI. -->
<mujoco model="hydrotwin_bench">
  <compiler autolimits="true"/>
  <!-- implicitfast: hose wall friction and seal damping are integrated implicitly. -->
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 0" cone="pyramidal"
          jacobian="dense" solver="Newton" iterations="50" tolerance="1e-12">
    <flag contact="disable" island="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0"/>
    <!-- seal friction: constraint-based frictionloss, made stiff so a stuck piston stays put;
         twin/bench.py sets solreffriction/solimpfriction from the parameters -->
    <joint type="slide" axis="1 0 0" limited="false"/>
  </default>
  <asset>
    <material name="metal" rgba="0.6 0.62 0.66 1"/>
    <material name="plastic" rgba="0.92 0.92 0.85 1"/>
    <material name="water" rgba="0.2 0.45 0.9 0.6"/>
    <material name="hose" rgba="0.1 0.3 0.8 0.35"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="3 1 0.1" pos="0 0 -0.1" material="floor"/>
    <!-- control room: master cylinder body, piston moves along x -->
    <geom name="master_barrel" type="cylinder" fromto="-0.75 0 0 -0.45 0 0" size="0.032" material="metal" rgba="0.6 0.62 0.66 0.4"/>
    <body name="master" pos="-0.6 0 0">
      <joint name="master"/>
      <geom name="master_piston" type="cylinder" fromto="-0.01 0 0 0.01 0 0" size="0.025" material="metal" mass="1"/>
      <geom name="master_rod" type="cylinder" fromto="-0.25 0 0 0 0 0" size="0.01" material="metal" mass="0.001"/>
    </body>
    <!-- scanner room: slave cylinder, mirrored so x_slave follows x_master -->
    <geom name="slave_barrel" type="cylinder" fromto="0.45 0 0 0.75 0 0" size="0.032" material="plastic" rgba="0.92 0.92 0.85 0.4"/>
    <body name="slave" pos="0.6 0 0">
      <joint name="slave"/>
      <geom name="slave_piston" type="cylinder" fromto="-0.01 0 0 0.01 0 0" size="0.025" material="plastic" mass="1"/>
      <geom name="slave_rod" type="cylinder" fromto="0 0 0 0.25 0 0" size="0.01" material="plastic" mass="0.001"/>
      <site name="load_cell" pos="0.25 0 0" size="0.012"/>
    </body>
    <!-- the hose lines are added here by twin/bench.py (bodies hoseA_i, hoseB_i) -->
  </worldbody>
  <tendon>
    <!-- throttled pneumatic load cylinder on the slave rod: spring k_L and damper c_L -->
    <fixed name="load">
      <joint joint="slave" coef="1"/>
    </fixed>
  </tendon>
  <actuator>
    <!-- stepper as PT1 (filterexact, time constant tau) driving the master piston through
         the spindle spring k_Gtr and damper c_Gtr: F = k_Gtr (x_mot - x_m) - c_Gtr v_m -->
    <position name="motor" joint="master" kp="1" kv="0" timeconst="0.01"/>
  </actuator>
</mujoco>
