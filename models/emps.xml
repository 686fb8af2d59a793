<!-- EMPS: Electro-Mechanical Positioning System (Janot, Gautier, Brunot 2019).
     A carriage on a prismatic slide driven by a DC motor through a screw, in closed
     loop. Masses, viscous friction and the motor force are written from
     twin.emps.EmpsParams in code (MjSpec); Coulomb friction, offset and direction
     asymmetry are applied as qfrc_applied by twin.emps (smooth sign). -->
<mujoco model="emps">
  <compiler angle="radian"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 0"/>
  <worldbody>
    <body name="carriage" pos="0 0 0">
      <joint name="q" type="slide" axis="1 0 0" damping="200"/>
      <geom name="carriage" type="box" size="0.05 0.05 0.02" mass="95"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="force" joint="q" gear="1" ctrllimited="false"/>
  </actuator>
</mujoco>
