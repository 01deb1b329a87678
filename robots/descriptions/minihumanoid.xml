<!--
  minihumanoid: a Bioloid-scale biped after 001_f61f3f659a58f28f.txt (Table I: m = 1.5 kg,
  zc = 0.18 m): 6-DoF legs (hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll) driven by
  AX-12 servos, flat 7 x 5 cm soles with four force sensors at the corners (Section IV.A, eq. (12)).

  Sensor numbering of eq. (12) (read from py = l2 (f1 + f2 - f3 - f4) / sum and
  px = l1 (f2 + f4 - f1 - f3) / sum; the extracted px is garbled): f1 rear-left, f2 front-left,
  f3 rear-right, f4 front-right of each sole, at x = +-l1 = +-0.035 m, y = +-l2 = +-0.025 m from
  the sole centre o (site *_sole). Each corner has a touch sensor (site *_sole_fN, normal force)
  and a sphere of radius 4 mm resting on the sole plane (the plant's only contact geoms).

  Not in the paper, chosen here: link lengths 0.075 m (thigh, shank), ankle height 0.033 m, hip
  spacing 0.074 m, masses (legs 0.4 kg each, torso with arms and electronics 0.7 kg, arms rigid),
  link inertias of boxes of the link size; the torso CoM height is set so that the standing
  (all-zero) pose has its CoM at zc = 0.18 m above the soles. Torque limit 1.5 N m (AX-12 stall
  torque); armature 5e-4 kg m^2 stands for the reflected rotor inertia of the 254:1 gear.
  Inertias are explicit (inertiafromgeom false) so that Pinocchio and MuJoCo read the same numbers.
-->
<mujoco model="minihumanoid">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <default>
    <joint type="hinge" armature="0.0005" damping="0.01"/>
    <motor ctrlrange="-1.5 1.5"/>
    <geom contype="0" conaffinity="0" group="1" rgba="0.25 0.25 0.3 1"/>
    <default class="corner">
      <geom type="sphere" size="0.004" contype="1" conaffinity="1" group="0" friction="1.0 0.005 0.0001" rgba="0.9 0.3 0.2 1"/>
    </default>
    <default class="sensor">
      <site type="sphere" size="0.006"/>
    </default>
  </default>
  <worldbody>
    <body name="torso">
      <freejoint name="root"/>
      <inertial pos="0 0 0.0455429" mass="0.7" diaginertia="1.6e-3 1.2e-3 8e-4"/>
      <geom type="box" size="0.035 0.055 0.06" pos="0 0 0.07"/>
      <geom type="capsule" fromto="0 0.075 0.12 0 0.075 0.02" size="0.012"/>
      <geom type="capsule" fromto="0 -0.075 0.12 0 -0.075 0.02" size="0.012"/>
      <geom type="sphere" size="0.025" pos="0 0 0.16"/>
      <body name="l_hip_yaw_link" pos="0 0.037 -0.02">
        <joint name="l_hip_yaw" axis="0 0 1" range="-0.8 0.8"/>
        <inertial pos="0 0 -0.005" mass="0.03" diaginertia="6e-6 6e-6 4e-6"/>
        <geom type="box" size="0.012 0.012 0.008" pos="0 0 -0.005"/>
        <body name="l_hip_roll_link" pos="0 0 -0.017">
          <joint name="l_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
          <inertial pos="0 0 0" mass="0.06" diaginertia="1.2e-5 1.2e-5 1.0e-5"/>
          <geom type="box" size="0.016 0.018 0.012"/>
          <body name="l_thigh" pos="0 0 0">
            <joint name="l_hip_pitch" axis="0 1 0" range="-1.6 1.0"/>
            <inertial pos="0 0 -0.0375" mass="0.11" diaginertia="6.5e-5 6.0e-5 1.6e-5"/>
            <geom type="box" size="0.014 0.018 0.0375" pos="0 0 -0.0375"/>
            <body name="l_shank" pos="0 0 -0.075">
              <joint name="l_knee" axis="0 1 0" range="-0.1 2.2"/>
              <inertial pos="0 0 -0.0375" mass="0.11" diaginertia="6.5e-5 6.0e-5 1.6e-5"/>
              <geom type="box" size="0.014 0.018 0.0375" pos="0 0 -0.0375"/>
              <body name="l_ankle_link" pos="0 0 -0.075">
                <joint name="l_ankle_pitch" axis="0 1 0" range="-1.2 1.2"/>
                <inertial pos="0 0 0" mass="0.03" diaginertia="4e-6 4e-6 4e-6"/>
                <geom type="box" size="0.01 0.012 0.01"/>
                <body name="l_foot" pos="0 0 0">
                  <joint name="l_ankle_roll" axis="1 0 0" range="-0.6 0.6"/>
                  <inertial pos="0 0 -0.025" mass="0.06" diaginertia="1.4e-5 2.6e-5 3.6e-5"/>
                  <geom type="box" size="0.035 0.025 0.004" pos="0 0 -0.029"/>
                  <site name="l_sole" pos="0 0 -0.033"/>
                <site name="l_sole_f1" class="sensor" pos="-0.035 0.025 -0.033"/>
                <geom name="l_sole_f1" class="corner" pos="-0.035 0.025 -0.029"/>
                <site name="l_sole_f2" class="sensor" pos="0.035 0.025 -0.033"/>
                <geom name="l_sole_f2" class="corner" pos="0.035 0.025 -0.029"/>
                <site name="l_sole_f3" class="sensor" pos="-0.035 -0.025 -0.033"/>
                <geom name="l_sole_f3" class="corner" pos="-0.035 -0.025 -0.029"/>
                <site name="l_sole_f4" class="sensor" pos="0.035 -0.025 -0.033"/>
                <geom name="l_sole_f4" class="corner" pos="0.035 -0.025 -0.029"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="r_hip_yaw_link" pos="0 -0.037 -0.02">
        <joint name="r_hip_yaw" axis="0 0 1" range="-0.8 0.8"/>
        <inertial pos="0 0 -0.005" mass="0.03" diaginertia="6e-6 6e-6 4e-6"/>
        <geom type="box" size="0.012 0.012 0.008" pos="0 0 -0.005"/>
        <body name="r_hip_roll_link" pos="0 0 -0.017">
          <joint name="r_hip_roll" axis="1 0 0" range="-0.6 0.6"/>
          <inertial pos="0 0 0" mass="0.06" diaginertia="1.2e-5 1.2e-5 1.0e-5"/>
          <geom type="box" size="0.016 0.018 0.012"/>
          <body name="r_thigh" pos="0 0 0">
            <joint name="r_hip_pitch" axis="0 1 0" range="-1.6 1.0"/>
            <inertial pos="0 0 -0.0375" mass="0.11" diaginertia="6.5e-5 6.0e-5 1.6e-5"/>
            <geom type="box" size="0.014 0.018 0.0375" pos="0 0 -0.0375"/>
            <body name="r_shank" pos="0 0 -0.075">
              <joint name="r_knee" axis="0 1 0" range="-0.1 2.2"/>
              <inertial pos="0 0 -0.0375" mass="0.11" diaginertia="6.5e-5 6.0e-5 1.6e-5"/>
              <geom type="box" size="0.014 0.018 0.0375" pos="0 0 -0.0375"/>
              <body name="r_ankle_link" pos="0 0 -0.075">
                <joint name="r_ankle_pitch" axis="0 1 0" range="-1.2 1.2"/>
                <inertial pos="0 0 0" mass="0.03" diaginertia="4e-6 4e-6 4e-6"/>
                <geom type="box" size="0.01 0.012 0.01"/>
                <body name="r_foot" pos="0 0 0">
                  <joint name="r_ankle_roll" axis="1 0 0" range="-0.6 0.6"/>
                  <inertial pos="0 0 -0.025" mass="0.06" diaginertia="1.4e-5 2.6e-5 3.6e-5"/>
                  <geom type="box" size="0.035 0.025 0.004" pos="0 0 -0.029"/>
                  <site name="r_sole" pos="0 0 -0.033"/>
                <site name="r_sole_f1" class="sensor" pos="-0.035 0.025 -0.033"/>
                <geom name="r_sole_f1" class="corner" pos="-0.035 0.025 -0.029"/>
                <site name="r_sole_f2" class="sensor" pos="0.035 0.025 -0.033"/>
                <geom name="r_sole_f2" class="corner" pos="0.035 0.025 -0.029"/>
                <site name="r_sole_f3" class="sensor" pos="-0.035 -0.025 -0.033"/>
                <geom name="r_sole_f3" class="corner" pos="-0.035 -0.025 -0.029"/>
                <site name="r_sole_f4" class="sensor" pos="0.035 -0.025 -0.033"/>
                <geom name="r_sole_f4" class="corner" pos="0.035 -0.025 -0.029"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="l_hip_yaw" joint="l_hip_yaw"/>
    <motor name="l_hip_roll" joint="l_hip_roll"/>
    <motor name="l_hip_pitch" joint="l_hip_pitch"/>
    <motor name="l_knee" joint="l_knee"/>
    <motor name="l_ankle_pitch" joint="l_ankle_pitch"/>
    <motor name="l_ankle_roll" joint="l_ankle_roll"/>
    <motor name="r_hip_yaw" joint="r_hip_yaw"/>
    <motor name="r_hip_roll" joint="r_hip_roll"/>
    <motor name="r_hip_pitch" joint="r_hip_pitch"/>
    <motor name="r_knee" joint="r_knee"/>
    <motor name="r_ankle_pitch" joint="r_ankle_pitch"/>
    <motor name="r_ankle_roll" joint="r_ankle_roll"/>
  </actuator>
  <sensor>
    <touch name="l_sole_f1" site="l_sole_f1"/>
    <touch name="l_sole_f2" site="l_sole_f2"/>
    <touch name="l_sole_f3" site="l_sole_f3"/>
    <touch name="l_sole_f4" site="l_sole_f4"/>
    <touch name="r_sole_f1" site="r_sole_f1"/>
    <touch name="r_sole_f2" site="r_sole_f2"/>
    <touch name="r_sole_f3" site="r_sole_f3"/>
    <touch name="r_sole_f4" site="r_sole_f4"/>
  </sensor>
</mujoco>
