<!-- The robotic motion phantom (issue 6): three hydraulic arms move the actuation end A
     of a rod held in a universal joint (UJ) through which it also slides (2 rotations +
     1 translation); the radiation probe sits on the rod's other end inside a water-filled
     PMMA chamber, the 9x6 chessboard marker on the actuation end.

     Geometry (SI, world frame; x = superior-inferior along the scanner bore, y = left-right,
     z = anterior-posterior, up). The numbers below are the defaults of
     twin.kinematics.PhantomGeometry, and twin/phantom.py rewrites every position from that
     object at build time, so model and kinematics cannot disagree:
       UJ centre O           (0, 0, 0)
       rod                   L_rod = 0.60 m from A to the probe; at rest A = (-0.30, 0, 0),
                             probe P0 = (0.30, 0, 0); slide range of the probe distance
                             b = |P - O| in [0.20, 0.40] m, UJ tilt <= 25 deg
       cylinders (3)         ISO 15552 50/20 mm, stroke 200 mm, joint-to-joint length
                             l0 = 0.50 m at mid-stroke; tilted beta = 50 deg off the rod axis at
                             azimuths 90, 210, 330 deg: B_i = A0 + l0 (-cos b, sin b cos phi_i,
                             sin b sin phi_i), i.e. B_1 = (-0.621, 0, 0.383),
                             B_2 = (-0.621, -0.332, -0.192), B_3 = (-0.621, 0.332, -0.192)
       marker                centre C on the rod axis 0.08 m behind A, board normal = rod axis
       workspace             10 x 10 x 10 cm cube around P0: strokes <= +-84 mm, cond(dl/dP) <= 2.2
     Each cylinder: a base body at B_i with a universal joint (yaw about its z, pitch about
     its y; the body frame's x points at A0), a piston body sliding along x (the slave joint
     armK_slave, positive extends, length = l0 + x), and a site at the rod-end joint that a
     connect equality ties to the rod's site rod_end (closed chain; the ball joint at A).
     The masters, motors and the hose lines of the three chains are added by
     twin/phantom.py with twin.bench.add_hose_lines (prefix armK_), as on the axis bench.
-->
<mujoco model="hydrotwin_phantom">
  <compiler autolimits="true" angle="radian"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81" cone="pyramidal"
          jacobian="dense" solver="Newton" iterations="50" tolerance="1e-10">
    <flag contact="disable" island="disable"/>
  </option>
  <visual>
    <global offwidth="2448" offheight="2048"/>
    <quality shadowsize="0"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0"/>
    <joint limited="false"/>
    <equality solref="0.002 1" solimp="0.99 0.9999 0.001 0.5 2"/>
  </default>
  <asset>
    <material name="metal" rgba="0.6 0.62 0.66 1"/>
    <material name="plastic" rgba="0.92 0.92 0.85 1"/>
    <material name="pmma" rgba="0.85 0.95 1.0 0.25"/>
    <material name="water" rgba="0.2 0.45 0.9 0.6"/>
    <material name="chamber_water" rgba="0.3 0.55 0.95 0.15"/>
    <material name="hose" rgba="0.1 0.3 0.8 0.35"/>
    <material name="probe" rgba="0.9 0.2 0.1 1"/>
    <material name="white" rgba="1 1 1 1"/>
    <!-- 9x6 inner corners = 10 x 7 squares: a 2x2 checker texture repeated 5 x 3.5 -->
    <texture name="chess" type="2d" builtin="checker" rgb1="0 0 0" rgb2="1 1 1" width="512" height="512"/>
    <material name="chess" texture="chess" texrepeat="5 3.5"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <light pos="-1.5 0 1" dir="1 0 -0.6" diffuse="0.5 0.5 0.5"/>
    <geom name="floor" type="plane" size="3 2 0.1" pos="0 0 -0.5" material="floor"/>
    <!-- base frame (PMMA/GRP, MR-safe) and the fixed water chamber around the probe workspace -->
    <geom name="base_plate" type="box" pos="-0.62 0 0" size="0.01 0.45 0.45" material="plastic" rgba="0.92 0.92 0.85 0.3"/>
    <geom name="uj_housing" type="box" pos="0 0 0" size="0.02 0.06 0.06" material="plastic"/>
    <geom name="chamber" type="box" pos="0.30 0 0" size="0.11 0.10 0.10" material="pmma"/>
    <geom name="chamber_water" type="box" pos="0.30 0 0" size="0.105 0.095 0.095" material="chamber_water"/>
    <site name="uj_centre" pos="0 0 0" size="0.008"/>
    <!-- the rod in the UJ: yaw about z, pitch about the rotated y, slide along the rod axis x -->
    <body name="uj" pos="0 0 0">
      <joint name="uj_yaw" type="hinge" axis="0 0 1" damping="2"/>
      <joint name="uj_pitch" type="hinge" axis="0 1 0" damping="2"/>
      <geom name="uj_cross" type="sphere" size="0.015" mass="0.05" material="plastic"/>
      <body name="rod" pos="0 0 0">
        <!-- slide s: A = O + (s - a0) n, probe P = O + (b0 + s) n -->
        <joint name="rod_slide" type="slide" axis="1 0 0" damping="50"/>
        <geom name="rod" type="cylinder" fromto="-0.38 0 0 0.28 0 0" size="0.008" mass="0.25" material="plastic"/>
        <site name="rod_end" pos="-0.30 0 0" size="0.012"/>
        <geom name="rod_end_ball" type="sphere" pos="-0.30 0 0" size="0.014" mass="0.05" material="plastic"/>
        <!-- the probe (e.g. an ionisation chamber) on the far end, in the water -->
        <geom name="probe" type="capsule" fromto="0.28 0 0 0.31 0 0" size="0.006" mass="0.02" material="probe"/>
        <site name="probe" pos="0.30 0 0" size="0.004"/>
        <!-- marker: white quiet zone plus the 10x7-square board (8 mm squares) facing -x -->
        <body name="marker" pos="-0.38 0 0" euler="0 -1.5707963 0">
          <geom name="marker_quiet" type="box" pos="0 0 0.001" size="0.056 0.044 0.001" material="white" mass="0.01"/>
          <geom name="marker_board" type="box" pos="0 0 -0.0005" size="0.040 0.028 0.0005" material="chess" mass="0.005"/>
          <site name="marker_centre" pos="0 0 -0.001" size="0.003"/>
        </body>
      </body>
    </body>
    <!-- three slave cylinders; twin/phantom.py sets each base body's pos/quat from the geometry -->
    <body name="arm1" pos="-0.621 0 0.383">
      <joint name="arm1_yaw" type="hinge" axis="0 0 1" damping="0.5"/>
      <joint name="arm1_pitch" type="hinge" axis="0 1 0" damping="0.5"/>
      <geom name="arm1_barrel" type="cylinder" fromto="0.02 0 0 0.30 0 0" size="0.032" mass="0.8" material="plastic" rgba="0.92 0.92 0.85 0.6"/>
      <body name="arm1_piston">
        <joint name="arm1_slave" type="slide" axis="1 0 0"/>
        <geom name="arm1_piston" type="cylinder" fromto="0.18 0 0 0.20 0 0" size="0.025" mass="0.4" material="plastic"/>
        <geom name="arm1_rod" type="cylinder" fromto="0.20 0 0 0.50 0 0" size="0.01" mass="0.2" material="plastic"/>
        <site name="arm1_tip" pos="0.50 0 0" size="0.01"/>
      </body>
    </body>
    <body name="arm2" pos="-0.621 -0.332 -0.192">
      <joint name="arm2_yaw" type="hinge" axis="0 0 1" damping="0.5"/>
      <joint name="arm2_pitch" type="hinge" axis="0 1 0" damping="0.5"/>
      <geom name="arm2_barrel" type="cylinder" fromto="0.02 0 0 0.30 0 0" size="0.032" mass="0.8" material="plastic" rgba="0.92 0.92 0.85 0.6"/>
      <body name="arm2_piston">
        <joint name="arm2_slave" type="slide" axis="1 0 0"/>
        <geom name="arm2_piston" type="cylinder" fromto="0.18 0 0 0.20 0 0" size="0.025" mass="0.4" material="plastic"/>
        <geom name="arm2_rod" type="cylinder" fromto="0.20 0 0 0.50 0 0" size="0.01" mass="0.2" material="plastic"/>
        <site name="arm2_tip" pos="0.50 0 0" size="0.01"/>
      </body>
    </body>
    <body name="arm3" pos="-0.621 0.332 -0.192">
      <joint name="arm3_yaw" type="hinge" axis="0 0 1" damping="0.5"/>
      <joint name="arm3_pitch" type="hinge" axis="0 1 0" damping="0.5"/>
      <geom name="arm3_barrel" type="cylinder" fromto="0.02 0 0 0.30 0 0" size="0.032" mass="0.8" material="plastic" rgba="0.92 0.92 0.85 0.6"/>
      <body name="arm3_piston">
        <joint name="arm3_slave" type="slide" axis="1 0 0"/>
        <geom name="arm3_piston" type="cylinder" fromto="0.18 0 0 0.20 0 0" size="0.025" mass="0.4" material="plastic"/>
        <geom name="arm3_rod" type="cylinder" fromto="0.20 0 0 0.50 0 0" size="0.01" mass="0.2" material="plastic"/>
        <site name="arm3_tip" pos="0.50 0 0" size="0.01"/>
      </body>
    </body>
    <!-- control room: three master cylinders (metal), each driven by its stepper -->
    <body name="arm1_master" pos="-2.4 0.3 0">
      <joint name="arm1_master" type="slide" axis="1 0 0"/>
      <geom name="arm1_master_piston" type="cylinder" fromto="-0.01 0 0 0.01 0 0" size="0.025" material="metal" mass="1"/>
    </body>
    <body name="arm2_master" pos="-2.4 0 0">
      <joint name="arm2_master" type="slide" axis="1 0 0"/>
      <geom name="arm2_master_piston" type="cylinder" fromto="-0.01 0 0 0.01 0 0" size="0.025" material="metal" mass="1"/>
    </body>
    <body name="arm3_master" pos="-2.4 -0.3 0">
      <joint name="arm3_master" type="slide" axis="1 0 0"/>
      <geom name="arm3_master_piston" type="cylinder" fromto="-0.01 0 0 0.01 0 0" size="0.025" material="metal" mass="1"/>
    </body>
    <camera name="overview" pos="-1.2 -1.3 0.8" xyaxes="0.73 -0.68 0 0.3 0.33 0.9"/>
  </worldbody>
  <equality>
    <!-- closed chains: each cylinder's rod-end joint coincides with the rod's actuation end -->
    <connect name="arm1_close" site1="arm1_tip" site2="rod_end"/>
    <connect name="arm2_close" site1="arm2_tip" site2="rod_end"/>
    <connect name="arm3_close" site1="arm3_tip" site2="rod_end"/>
  </equality>
  <actuator>
    <!-- steppers as PT1 through the spindle spring (twin.bench.set_motor writes the gains) -->
    <position name="arm1_motor" joint="arm1_master" kp="1" kv="0" timeconst="0.01"/>
    <position name="arm2_motor" joint="arm2_master" kp="1" kv="0" timeconst="0.01"/>
    <position name="arm3_motor" joint="arm3_master" kp="1" kv="0" timeconst="0.01"/>
  </actuator>
</mujoco>
