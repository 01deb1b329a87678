<!--
  skidsteer4wd: four-wheel independently driven skid-steer mobile robot of
  003_bb7750d12d53ccc7.txt (Section IV): w = 0.25 m (track 2w = 0.5 m), lf = lr = 0.2 m,
  M = 120 kg, J = 5 kg m^2 (yaw, about the CoM), r = 0.16 m. Rigid chassis, no suspension.

  Wheel numbering follows u_phi in (5): 1 front-left (lf, +w), 2 front-right (lf, -w),
  3 rear-left (-lr, +w), 4 rear-right (-lr, -w).

  Not in the paper, chosen here: wheel mass 2 kg and width 0.08 m (solid cylinder), chassis CoM
  0.05 m above the axles, chassis roll/pitch inertia of a 0.56 x 0.36 x 0.20 m box, wheel torque
  limit 50 N m (slips a wheel at mu = 1 under a quarter of the weight: 0.25 * 120 * 9.81 * 0.16).
  The chassis yaw inertia 4.124533333 = 5 - 4 * (Izz_wheel + m_wheel * (lf^2 + w^2)) makes the
  whole robot's yaw inertia about its CoM exactly J = 5 kg m^2.
  Inertias are explicit (inertiafromgeom false) so that Pinocchio and MuJoCo read the same numbers.
-->
<mujoco model="skidsteer4wd">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <default>
    <joint damping="0.0" armature="0.01"/>
    <geom friction="1.0 0.005 0.0001"/>
  </default>
  <worldbody>
    <body name="chassis">
      <freejoint name="root"/>
      <inertial pos="0 0 0.05" mass="112" diaginertia="1.582933333 3.300266667 4.124533333"/>
      <geom name="chassis" type="box" pos="0 0 0.05" size="0.28 0.18 0.1" rgba="0.3 0.4 0.6 1"/>
      <body name="fl_wheel" pos="0.2 0.25 0">
        <joint name="fl_wheel_joint" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.01386666667 0.0256 0.01386666667"/>
        <geom name="fl_wheel" type="cylinder" size="0.16 0.04" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
        <site name="fl_wheel_center"/>
      </body>
      <body name="fr_wheel" pos="0.2 -0.25 0">
        <joint name="fr_wheel_joint" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.01386666667 0.0256 0.01386666667"/>
        <geom name="fr_wheel" type="cylinder" size="0.16 0.04" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
        <site name="fr_wheel_center"/>
      </body>
      <body name="rl_wheel" pos="-0.2 0.25 0">
        <joint name="rl_wheel_joint" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.01386666667 0.0256 0.01386666667"/>
        <geom name="rl_wheel" type="cylinder" size="0.16 0.04" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
        <site name="rl_wheel_center"/>
      </body>
      <body name="rr_wheel" pos="-0.2 -0.25 0">
        <joint name="rr_wheel_joint" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="2" diaginertia="0.01386666667 0.0256 0.01386666667"/>
        <geom name="rr_wheel" type="cylinder" size="0.16 0.04" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
        <site name="rr_wheel_center"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="fl_wheel_joint" joint="fl_wheel_joint" ctrlrange="-50 50"/>
    <motor name="fr_wheel_joint" joint="fr_wheel_joint" ctrlrange="-50 50"/>
    <motor name="rl_wheel_joint" joint="rl_wheel_joint" ctrlrange="-50 50"/>
    <motor name="rr_wheel_joint" joint="rr_wheel_joint" ctrlrange="-50 50"/>
  </actuator>
</mujoco>
