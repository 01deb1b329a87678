<!--
  lwr: the hybrid legged-wheeled quadruped of 002_af88d1007f7aae78.txt (Sections 3.2, 4.2, 4.3).

  From the thesis: main body 0.610 x 0.405 x 0.050 m, 5 kg; links L1 0.186, L2 0.168, L3 0.130 m
  of section 0.025 x 0.030 m and 0.5 kg; driving wheel 0.100 m diameter, 0.024 m thick, 0.132 kg;
  omni wheel 0.100 m diameter, 0.019 m thick, 0.175 kg (Table 4.1). Joint 0 (hip, z axis) steers,
  limited to +-90 deg (Section 3.2.1). Joints 1 and 2 are non-rigid, built as in Section 4.2:
  actuated joint -> intermediate cylindrical link -> spring joint -> next link, the spring joint
  with ks = 11.92 N m/rad, Bv = 0.477 N m s, fC = 0.010 N m (Table 4.2; (3.4), (3.5)). Torque
  limits are k * imax of Table 4.4: hip 2.853 * 6.5 = 18.54, joints 1 and 2 2.140 * 6.5 = 13.91,
  wheel 0.446 * 6.5 = 2.899 N m (robots.actuators.use_dc_motors gives the voltage-driven model).

  The omni wheel (0.02 lateral, 1.0 longitudinal friction in SimTwo) is modelled as a passive
  roller joint about the wheel's rolling direction (x) in series with a passive spin joint (y),
  touching the ground with a sphere of friction 1: lateral motion rolls on the roller joint
  instead of sliding. MuJoCo's geom friction is isotropic, and anisotropic friction in a contact
  pair depends on a contact frame MuJoCo does not align with the wheel. The 0.02 coefficient is
  kept as Coulomb friction of the roller joint at nominal load: frictionloss =
  0.02 * (m g / 8) * r = 0.02 * 15.5 N * 0.05 m = 0.0155 N m.

  Not in the thesis, chosen here: hip positions (+-0.25, +-0.15) m under the body; a leg hangs
  straight down in the zero pose; the omni wheel 0.11 m ahead of (front legs) or behind (rear
  legs) the driving wheel on a bar at the end of L3; intermediate links of 0.05 kg; 0.005 kg
  roller bodies; leg ranges +-90 deg (joints 1, 2) and +-0.35 rad (springs); armature 0.01 kg m^2
  on the actuated joints standing for the rotor inertia J1 of (3.1), not given numerically.
  Inertias are explicit (inertiafromgeom false) so that Pinocchio and MuJoCo read the same numbers.
-->
<mujoco model="lwr">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <default>
    <joint type="hinge"/>
    <geom contype="0" conaffinity="0" group="1" rgba="0.35 0.35 0.4 1"/>
    <default class="actuated">
      <joint armature="0.01" range="-1.5707963 1.5707963"/>
    </default>
    <default class="spring">
      <joint stiffness="11.92" damping="0.477" frictionloss="0.010" range="-0.35 0.35"/>
    </default>
    <default class="wheel">
      <joint armature="0.01"/>
    </default>
    <default class="passive_wheel">
      <joint damping="0.0001"/>
    </default>
    <default class="roller">
      <joint frictionloss="0.0155" damping="0.0001"/>
    </default>
    <default class="contact">
      <geom contype="1" conaffinity="1" group="0" friction="1.0 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
    </default>
  </default>
  <worldbody>
    <body name="body">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="5" diaginertia="0.0693854167 0.156083333 0.223385417"/>
      <geom type="box" size="0.305 0.2025 0.025" rgba="0.7 0.7 0.75 1"/>
      <body name="fl_l1" pos="0.25 0.15 -0.025">
        <joint name="fl_hip" class="actuated" axis="0 0 1" range="-1.5707963 1.5707963"/>
        <inertial pos="0 0 -0.093" mass="0.5" diaginertia="0.001479 0.00146754167 6.35416667e-05"/>
        <geom type="box" size="0.0125 0.015 0.093" pos="0 0 -0.093"/>
        <body name="fl_j1_link" pos="0 0 -0.186">
          <joint name="fl_j1" class="actuated" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="0.05" diaginertia="8.75e-06 1e-05 8.75e-06"/>
          <geom type="cylinder" size="0.02 0.015" zaxis="0 1 0"/>
          <body name="fl_l2" pos="0 0 0">
            <joint name="fl_j1_spring" class="spring" axis="0 1 0"/>
            <inertial pos="0 0 -0.084" mass="0.5" diaginertia="0.0012135 0.00120204167 6.35416667e-05"/>
            <geom type="box" size="0.0125 0.015 0.084" pos="0 0 -0.084"/>
            <body name="fl_j2_link" pos="0 0 -0.168">
              <joint name="fl_j2" class="actuated" axis="0 1 0"/>
              <inertial pos="0 0 0" mass="0.05" diaginertia="8.75e-06 1e-05 8.75e-06"/>
              <geom type="cylinder" size="0.02 0.015" zaxis="0 1 0"/>
              <body name="fl_l3" pos="0 0 0">
                <joint name="fl_j2_spring" class="spring" axis="0 1 0"/>
                <inertial pos="0 0 -0.065" mass="0.5" diaginertia="0.000741666667 0.000730208333 6.35416667e-05"/>
                <geom type="box" size="0.0125 0.015 0.065" pos="0 0 -0.065"/>
                <geom type="box" size="0.055 0.01 0.008" pos="0.055 0 -0.130"/>
                <body name="fl_wheel" pos="0 0 -0.130">
                  <joint name="fl_wheel" class="wheel" axis="0 1 0"/>
                  <inertial pos="0 0 0" mass="0.132" diaginertia="8.8836e-05 0.000165 8.8836e-05"/>
                  <geom name="fl_wheel" class="contact" type="cylinder" size="0.05 0.012" zaxis="0 1 0"/>
                  <site name="fl_wheel_center"/>
                </body>
                <body name="fl_omni_roller" pos="0.11 0 -0.130">
                  <joint name="fl_omni_roll" class="roller" axis="1 0 0"/>
                  <inertial pos="0 0 0" mass="0.005" diaginertia="2e-6 2e-6 2e-6"/>
                  <body name="fl_omni">
                    <joint name="fl_omni" class="passive_wheel" axis="0 1 0"/>
                    <inertial pos="0 0 0" mass="0.175" diaginertia="0.000114639583 0.00021875 0.000114639583"/>
                    <geom name="fl_omni" class="contact" type="sphere" size="0.05"/>
                    <geom type="cylinder" size="0.05 0.0095" zaxis="0 1 0" rgba="0.6 0.6 0.6 1"/>
                    <site name="fl_omni_center"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="fr_l1" pos="0.25 -0.15 -0.025">
        <joint name="fr_hip" class="actuated" axis="0 0 1" range="-1.5707963 1.5707963"/>
        <inertial pos="0 0 -0.093" mass="0.5" diaginertia="0.001479 0.00146754167 6.35416667e-05"/>
        <geom type="box" size="0.0125 0.015 0.093" pos="0 0 -0.093"/>
        <body name="fr_j1_link" pos="0 0 -0.186">
          <joint name="fr_j1" class="actuated" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="0.05" diaginertia="8.75e-06 1e-05 8.75e-06"/>
          <geom type="cylinder" size="0.02 0.015" zaxis="0 1 0"/>
          <body name="fr_l2" pos="0 0 0">
            <joint name="fr_j1_spring" class="spring" axis="0 1 0"/>
            <inertial pos="0 0 -0.084" mass="0.5" diaginertia="0.0012135 0.00120204167 6.35416667e-05"/>
            <geom type="box" size="0.0125 0.015 0.084" pos="0 0 -0.084"/>
            <body name="fr_j2_link" pos="0 0 -0.168">
              <joint name="fr_j2" class="actuated" axis="0 1 0"/>
              <inertial pos="0 0 0" mass="0.05" diaginertia="8.75e-06 1e-05 8.75e-06"/>
              <geom type="cylinder" size="0.02 0.015" zaxis="0 1 0"/>
              <body name="fr_l3" pos="0 0 0">
                <joint name="fr_j2_spring" class="spring" axis="0 1 0"/>
                <inertial pos="0 0 -0.065" mass="0.5" diaginertia="0.000741666667 0.000730208333 6.35416667e-05"/>
                <geom type="box" size="0.0125 0.015 0.065" pos="0 0 -0.065"/>
                <geom type="box" size="0.055 0.01 0.008" pos="0.055 0 -0.130"/>
                <body name="fr_wheel" pos="0 0 -0.130">
                  <joint name="fr_wheel" class="wheel" axis="0 1 0"/>
                  <inertial pos="0 0 0" mass="0.132" diaginertia="8.8836e-05 0.000165 8.8836e-05"/>
                  <geom name="fr_wheel" class="contact" type="cylinder" size="0.05 0.012" zaxis="0 1 0"/>
                  <site name="fr_wheel_center"/>
                </body>
                <body name="fr_omni_roller" pos="0.11 0 -0.130">
                  <joint name="fr_omni_roll" class="roller" axis="1 0 0"/>
                  <inertial pos="0 0 0" mass="0.005" diaginertia="2e-6 2e-6 2e-6"/>
                  <body name="fr_omni">
                    <joint name="fr_omni" class="passive_wheel" axis="0 1 0"/>
                    <inertial pos="0 0 0" mass="0.175" diaginertia="0.000114639583 0.00021875 0.000114639583"/>
                    <geom name="fr_omni" class="contact" type="sphere" size="0.05"/>
                    <geom type="cylinder" size="0.05 0.0095" zaxis="0 1 0" rgba="0.6 0.6 0.6 1"/>
                    <site name="fr_omni_center"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="rl_l1" pos="-0.25 0.15 -0.025">
        <joint name="rl_hip" class="actuated" axis="0 0 1" range="-1.5707963 1.5707963"/>
        <inertial pos="0 0 -0.093" mass="0.5" diaginertia="0.001479 0.00146754167 6.35416667e-05"/>
        <geom type="box" size="0.0125 0.015 0.093" pos="0 0 -0.093"/>
        <body name="rl_j1_link" pos="0 0 -0.186">
          <joint name="rl_j1" class="actuated" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="0.05" diaginertia="8.75e-06 1e-05 8.75e-06"/>
          <geom type="cylinder" size="0.02 0.015" zaxis="0 1 0"/>
          <body name="rl_l2" pos="0 0 0">
            <joint name="rl_j1_spring" class="spring" axis="0 1 0"/>
            <inertial pos="0 0 -0.084" mass="0.5" diaginertia="0.0012135 0.00120204167 6.35416667e-05"/>
            <geom type="box" size="0.0125 0.015 0.084" pos="0 0 -0.084"/>
            <body name="rl_j2_link" pos="0 0 -0.168">
              <joint name="rl_j2" class="actuated" axis="0 1 0"/>
              <inertial pos="0 0 0" mass="0.05" diaginertia="8.75e-06 1e-05 8.75e-06"/>
              <geom type="cylinder" size="0.02 0.015" zaxis="0 1 0"/>
              <body name="rl_l3" pos="0 0 0">
                <joint name="rl_j2_spring" class="spring" axis="0 1 0"/>
                <inertial pos="0 0 -0.065" mass="0.5" diaginertia="0.000741666667 0.000730208333 6.35416667e-05"/>
                <geom type="box" size="0.0125 0.015 0.065" pos="0 0 -0.065"/>
                <geom type="box" size="0.055 0.01 0.008" pos="-0.055 0 -0.130"/>
                <body name="rl_wheel" pos="0 0 -0.130">
                  <joint name="rl_wheel" class="wheel" axis="0 1 0"/>
                  <inertial pos="0 0 0" mass="0.132" diaginertia="8.8836e-05 0.000165 8.8836e-05"/>
                  <geom name="rl_wheel" class="contact" type="cylinder" size="0.05 0.012" zaxis="0 1 0"/>
                  <site name="rl_wheel_center"/>
                </body>
                <body name="rl_omni_roller" pos="-0.11 0 -0.130">
                  <joint name="rl_omni_roll" class="roller" axis="1 0 0"/>
                  <inertial pos="0 0 0" mass="0.005" diaginertia="2e-6 2e-6 2e-6"/>
                  <body name="rl_omni">
                    <joint name="rl_omni" class="passive_wheel" axis="0 1 0"/>
                    <inertial pos="0 0 0" mass="0.175" diaginertia="0.000114639583 0.00021875 0.000114639583"/>
                    <geom name="rl_omni" class="contact" type="sphere" size="0.05"/>
                    <geom type="cylinder" size="0.05 0.0095" zaxis="0 1 0" rgba="0.6 0.6 0.6 1"/>
                    <site name="rl_omni_center"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="rr_l1" pos="-0.25 -0.15 -0.025">
        <joint name="rr_hip" class="actuated" axis="0 0 1" range="-1.5707963 1.5707963"/>
        <inertial pos="0 0 -0.093" mass="0.5" diaginertia="0.001479 0.00146754167 6.35416667e-05"/>
        <geom type="box" size="0.0125 0.015 0.093" pos="0 0 -0.093"/>
        <body name="rr_j1_link" pos="0 0 -0.186">
          <joint name="rr_j1" class="actuated" axis="0 1 0"/>
          <inertial pos="0 0 0" mass="0.05" diaginertia="8.75e-06 1e-05 8.75e-06"/>
          <geom type="cylinder" size="0.02 0.015" zaxis="0 1 0"/>
          <body name="rr_l2" pos="0 0 0">
            <joint name="rr_j1_spring" class="spring" axis="0 1 0"/>
            <inertial pos="0 0 -0.084" mass="0.5" diaginertia="0.0012135 0.00120204167 6.35416667e-05"/>
            <geom type="box" size="0.0125 0.015 0.084" pos="0 0 -0.084"/>
            <body name="rr_j2_link" pos="0 0 -0.168">
              <joint name="rr_j2" class="actuated" axis="0 1 0"/>
              <inertial pos="0 0 0" mass="0.05" diaginertia="8.75e-06 1e-05 8.75e-06"/>
              <geom type="cylinder" size="0.02 0.015" zaxis="0 1 0"/>
              <body name="rr_l3" pos="0 0 0">
                <joint name="rr_j2_spring" class="spring" axis="0 1 0"/>
                <inertial pos="0 0 -0.065" mass="0.5" diaginertia="0.000741666667 0.000730208333 6.35416667e-05"/>
                <geom type="box" size="0.0125 0.015 0.065" pos="0 0 -0.065"/>
                <geom type="box" size="0.055 0.01 0.008" pos="-0.055 0 -0.130"/>
                <body name="rr_wheel" pos="0 0 -0.130">
                  <joint name="rr_wheel" class="wheel" axis="0 1 0"/>
                  <inertial pos="0 0 0" mass="0.132" diaginertia="8.8836e-05 0.000165 8.8836e-05"/>
                  <geom name="rr_wheel" class="contact" type="cylinder" size="0.05 0.012" zaxis="0 1 0"/>
                  <site name="rr_wheel_center"/>
                </body>
                <body name="rr_omni_roller" pos="-0.11 0 -0.130">
                  <joint name="rr_omni_roll" class="roller" axis="1 0 0"/>
                  <inertial pos="0 0 0" mass="0.005" diaginertia="2e-6 2e-6 2e-6"/>
                  <body name="rr_omni">
                    <joint name="rr_omni" class="passive_wheel" axis="0 1 0"/>
                    <inertial pos="0 0 0" mass="0.175" diaginertia="0.000114639583 0.00021875 0.000114639583"/>
                    <geom name="rr_omni" class="contact" type="sphere" size="0.05"/>
                    <geom type="cylinder" size="0.05 0.0095" zaxis="0 1 0" rgba="0.6 0.6 0.6 1"/>
                    <site name="rr_omni_center"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="fl_hip" joint="fl_hip" ctrlrange="-18.5445 18.5445"/>
    <motor name="fl_j1" joint="fl_j1" ctrlrange="-13.91 13.91"/>
    <motor name="fl_j2" joint="fl_j2" ctrlrange="-13.91 13.91"/>
    <motor name="fl_wheel" joint="fl_wheel" ctrlrange="-2.899 2.899"/>
    <motor name="fr_hip" joint="fr_hip" ctrlrange="-18.5445 18.5445"/>
    <motor name="fr_j1" joint="fr_j1" ctrlrange="-13.91 13.91"/>
    <motor name="fr_j2" joint="fr_j2" ctrlrange="-13.91 13.91"/>
    <motor name="fr_wheel" joint="fr_wheel" ctrlrange="-2.899 2.899"/>
    <motor name="rl_hip" joint="rl_hip" ctrlrange="-18.5445 18.5445"/>
    <motor name="rl_j1" joint="rl_j1" ctrlrange="-13.91 13.91"/>
    <motor name="rl_j2" joint="rl_j2" ctrlrange="-13.91 13.91"/>
    <motor name="rl_wheel" joint="rl_wheel" ctrlrange="-2.899 2.899"/>
    <motor name="rr_hip" joint="rr_hip" ctrlrange="-18.5445 18.5445"/>
    <motor name="rr_j1" joint="rr_j1" ctrlrange="-13.91 13.91"/>
    <motor name="rr_j2" joint="rr_j2" ctrlrange="-13.91 13.91"/>
    <motor name="rr_wheel" joint="rr_wheel" ctrlrange="-2.899 2.899"/>
  </actuator>
</mujoco>
