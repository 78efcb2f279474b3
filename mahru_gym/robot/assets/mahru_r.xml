<!--
  MAHRU-R (KIST) humanoid, authored from Table 1 of Hong, Oh, You & Oh (2009) and plausible
  humanoid proportions. No public model of the robot exists; every number is an assumption
  documented in README.md next to this file.

  Frames: x forward, y left, z up. Units: m, kg, rad, N, N*m, s.
  Joint sign conventions (right-hand rule about the joint axis):
    *_pitch, knee, elbow: about +y; knee > 0 bends the shank backward, hip/ankle pitch < 0 and
    elbow < 0 flex forward. *_roll: about +x; left hip/shoulder roll > 0 moves the limb outward,
    right < 0 does. *_yaw: about +z. Fingers: > 0 closes on both hands.
  Tree and qpos order: root (free joint, 7), left leg (6), right leg (6), left arm (6),
  left hand (4), right arm (6), right hand (4), head (2): nq = 41, nv = 40, nu = 34.
-->
<mujoco model="mahru_r">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <default class="mahru">
      <joint limited="true"/>
      <site group="5" size="0.01" rgba="1 0.3 0.3 1"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0" material="shell"/>
      </default>
      <default class="collision">
        <geom group="3" contype="0" conaffinity="0" density="0" rgba="0.2 0.6 0.2 0.4"/>
        <default class="foot">
          <!-- Only the feet touch the world: the sole boxes (collision bit 1) touch the floor
               (plane or heightfield) and the other foot. -->
          <geom type="box" contype="1" conaffinity="1" priority="1" condim="3"
                friction="1.0 0.02 0.01" solref="0.008 1" solimp="0.95 0.99 0.001"/>
        </default>
      </default>
      <default class="leg">
        <joint armature="0.03" damping="0.3" frictionloss="0.3"/>
        <position kp="1500" kv="100" forcerange="-180 180"/>
        <default class="hip_yaw">
          <position forcerange="-120 120"/>
        </default>
        <default class="knee">
          <position forcerange="-200 200"/>
        </default>
        <default class="ankle_pitch">
          <position forcerange="-130 130"/>
        </default>
        <default class="ankle_roll">
          <position forcerange="-100 100"/>
        </default>
      </default>
      <default class="arm">
        <joint armature="0.01" damping="0.1" frictionloss="0.1"/>
        <position kp="200" kv="4" forcerange="-50 50"/>
        <default class="elbow">
          <position kp="150" kv="3" forcerange="-30 30"/>
        </default>
        <default class="wrist">
          <joint armature="0.003" damping="0.02" frictionloss="0.02"/>
          <position kp="20" kv="0.4" forcerange="-10 10"/>
        </default>
      </default>
      <default class="hand">
        <joint armature="0.0005" damping="0.002" frictionloss="0.002" range="0 1.6"/>
        <position kp="2" kv="0.02" forcerange="-1 1"/>
      </default>
      <default class="head">
        <joint armature="0.005" damping="0.05" frictionloss="0.05"/>
        <position kp="30" kv="0.6" forcerange="-5 5"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="shell" rgba="0.85 0.86 0.88 1"/>
    <material name="dark" rgba="0.18 0.19 0.21 1"/>
    <material name="accent" rgba="0.15 0.35 0.7 1"/>
    <material name="sole" rgba="0.1 0.1 0.1 1"/>
  </asset>

  <worldbody>
    <body name="pelvis" pos="0 0 0.775" childclass="mahru">
      <freejoint name="root"/>
      <inertial pos="0 0 -0.02" mass="6.5" diaginertia="0.04723 0.02448 0.05048"/>
      <geom class="visual" type="box" size="0.08 0.13 0.07" pos="0 0 -0.02"/>
      <site name="imu" pos="0 0 0"/>

      <!-- Left leg: hip yaw/roll/pitch axes meet at the hip centre, ankle pitch/roll at the ankle. -->
      <body name="left_hip_yaw_link" pos="0 0.09 -0.08">
        <joint name="left_hip_yaw" axis="0 0 1" range="-0.7 0.7" class="leg"/>
        <inertial pos="0 0 0.03" mass="0.6" diaginertia="0.00056 0.00056 0.00048"/>
        <geom class="visual" type="cylinder" size="0.04 0.04" pos="0 0 0.03" material="dark"/>
        <body name="left_hip_roll_link">
          <joint name="left_hip_roll" axis="1 0 0" range="-0.45 0.75" class="leg"/>
          <inertial pos="0 0 0" mass="0.7" diaginertia="0.0007467 0.0009567 0.0009567"/>
          <geom class="visual" type="box" size="0.05 0.04 0.04" material="dark"/>
          <body name="left_thigh">
            <joint name="left_hip_pitch" axis="0 1 0" range="-2.0 0.7" class="leg"/>
            <inertial pos="0 0 -0.14" mass="4.0" diaginertia="0.03506 0.03506 0.00605"/>
            <geom class="visual" type="capsule" size="0.055" fromto="0 0 -0.04 0 0 -0.27"/>
            <body name="left_shank" pos="0 0 -0.31">
              <joint name="left_knee" axis="0 1 0" range="0 2.4" class="knee"/>
              <inertial pos="0 0 -0.12" mass="2.8" diaginertia="0.02384 0.02384 0.002835"/>
              <geom class="visual" type="cylinder" size="0.05" fromto="0 -0.035 0 0 0.035 0" material="dark"/>
              <geom class="visual" type="capsule" size="0.045" fromto="0 0 -0.05 0 0 -0.27"/>
              <body name="left_ankle_link" pos="0 0 -0.31">
                <joint name="left_ankle_pitch" axis="0 1 0" range="-1.2 0.8" class="ankle_pitch"/>
                <inertial pos="0 0 0" mass="0.3" diaginertia="0.00018 0.00018 0.00018"/>
                <geom class="visual" type="box" size="0.03 0.03 0.03" material="dark"/>
                <body name="left_foot">
                  <joint name="left_ankle_roll" axis="1 0 0" range="-0.5 0.5" class="ankle_roll"/>
                  <inertial pos="0.02 0 -0.045" mass="1.2" diaginertia="0.0018 0.0052 0.00628"/>
                  <geom class="visual" type="box" size="0.04 0.04 0.02" pos="0 0 -0.035"/>
                  <geom class="visual" type="box" size="0.11 0.06 0.015" pos="0.02 0 -0.06"
                        material="sole"/>
                  <geom name="left_foot" class="foot" size="0.11 0.06 0.015" pos="0.02 0 -0.06"/>
                  <site name="left_ankle_ft" pos="0 0 0"/>
                  <site name="left_sole" pos="0.02 0 -0.075"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- Right leg: mirror image of the left one about the x-z plane. -->
      <body name="right_hip_yaw_link" pos="0 -0.09 -0.08">
        <joint name="right_hip_yaw" axis="0 0 1" range="-0.7 0.7" class="leg"/>
        <inertial pos="0 0 0.03" mass="0.6" diaginertia="0.00056 0.00056 0.00048"/>
        <geom class="visual" type="cylinder" size="0.04 0.04" pos="0 0 0.03" material="dark"/>
        <body name="right_hip_roll_link">
          <joint name="right_hip_roll" axis="1 0 0" range="-0.75 0.45" class="leg"/>
          <inertial pos="0 0 0" mass="0.7" diaginertia="0.0007467 0.0009567 0.0009567"/>
          <geom class="visual" type="box" size="0.05 0.04 0.04" material="dark"/>
          <body name="right_thigh">
            <joint name="right_hip_pitch" axis="0 1 0" range="-2.0 0.7" class="leg"/>
            <inertial pos="0 0 -0.14" mass="4.0" diaginertia="0.03506 0.03506 0.00605"/>
            <geom class="visual" type="capsule" size="0.055" fromto="0 0 -0.04 0 0 -0.27"/>
            <body name="right_shank" pos="0 0 -0.31">
              <joint name="right_knee" axis="0 1 0" range="0 2.4" class="knee"/>
              <inertial pos="0 0 -0.12" mass="2.8" diaginertia="0.02384 0.02384 0.002835"/>
              <geom class="visual" type="cylinder" size="0.05" fromto="0 -0.035 0 0 0.035 0" material="dark"/>
              <geom class="visual" type="capsule" size="0.045" fromto="0 0 -0.05 0 0 -0.27"/>
              <body name="right_ankle_link" pos="0 0 -0.31">
                <joint name="right_ankle_pitch" axis="0 1 0" range="-1.2 0.8" class="ankle_pitch"/>
                <inertial pos="0 0 0" mass="0.3" diaginertia="0.00018 0.00018 0.00018"/>
                <geom class="visual" type="box" size="0.03 0.03 0.03" material="dark"/>
                <body name="right_foot">
                  <joint name="right_ankle_roll" axis="1 0 0" range="-0.5 0.5" class="ankle_roll"/>
                  <inertial pos="0.02 0 -0.045" mass="1.2" diaginertia="0.0018 0.0052 0.00628"/>
                  <geom class="visual" type="box" size="0.04 0.04 0.02" pos="0 0 -0.035"/>
                  <geom class="visual" type="box" size="0.11 0.06 0.015" pos="0.02 0 -0.06"
                        material="sole"/>
                  <geom name="right_foot" class="foot" size="0.11 0.06 0.015" pos="0.02 0 -0.06"/>
                  <site name="right_ankle_ft" pos="0 0 0"/>
                  <site name="right_sole" pos="0.02 0 -0.075"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- Torso, rigidly attached (no waist DOF in Table 1); carries the backpack. -->
      <body name="torso" pos="0 0 0.08">
        <inertial pos="-0.04 0 0.16" mass="14.4" diaginertia="0.1961 0.2212 0.1976"/>
        <geom class="visual" type="box" size="0.09 0.14 0.16" pos="0.01 0 0.16"/>
        <geom class="visual" type="box" size="0.06 0.12 0.13" pos="-0.15 0 0.16" material="dark"/>
        <geom class="visual" type="box" size="0.005 0.08 0.05" pos="0.1 0 0.2" material="accent"/>

        <!-- Left arm and hand. -->
        <body name="left_shoulder_pitch_link" pos="0 0.19 0.28">
          <joint name="left_shoulder_pitch" axis="0 1 0" range="-3.1 1.0" class="arm"/>
          <inertial pos="0 0 0" mass="0.3" diaginertia="0.00021 0.00024 0.00021"/>
          <geom class="visual" type="cylinder" size="0.04" fromto="0 -0.03 0 0 0.03 0" material="dark"/>
          <body name="left_shoulder_roll_link">
            <joint name="left_shoulder_roll" axis="1 0 0" range="-0.3 2.8" class="arm"/>
            <inertial pos="0 0 -0.02" mass="0.3" diaginertia="0.000245 0.000245 0.000245"/>
            <body name="left_upper_arm">
              <joint name="left_shoulder_yaw" axis="0 0 1" range="-1.6 1.6" class="arm"/>
              <inertial pos="0 0 -0.1" mass="1.5" diaginertia="0.00665 0.00665 0.0012"/>
              <geom class="visual" type="capsule" size="0.04" fromto="0 0 -0.03 0 0 -0.2"/>
              <body name="left_forearm" pos="0 0 -0.22">
                <joint name="left_elbow" axis="0 1 0" range="-2.4 0" class="elbow"/>
                <inertial pos="0 0 -0.09" mass="1.0" diaginertia="0.00364 0.00364 0.0006125"/>
                <geom class="visual" type="cylinder" size="0.04" fromto="0 -0.03 0 0 0.03 0" material="dark"/>
                <geom class="visual" type="capsule" size="0.035" fromto="0 0 -0.03 0 0 -0.18"/>
                <body name="left_wrist_link" pos="0 0 -0.2">
                  <joint name="left_wrist_yaw" axis="0 0 1" range="-1.6 1.6" class="wrist"/>
                  <inertial pos="0 0 0" mass="0.1" diaginertia="2.667e-05 2.667e-05 2.667e-05"/>
                  <geom class="visual" type="sphere" size="0.025" material="dark"/>
                  <body name="left_hand">
                    <joint name="left_wrist_pitch" axis="0 1 0" range="-1.0 1.0" class="wrist"/>
                    <inertial pos="0 0 -0.05" mass="0.4" diaginertia="0.0002433 0.0004267 0.0002433"/>
                    <geom class="visual" type="box" size="0.04 0.015 0.04" pos="0 0 -0.05"/>
                    <site name="left_wrist_ft" pos="0 0 0"/>
                    <body name="left_thumb_link" pos="0.04 0 -0.04">
                      <joint name="left_thumb" axis="0 0 -1" range="0 1.2" class="hand"/>
                      <inertial pos="0.014 0 -0.014" mass="0.025" diaginertia="3.733e-06 3.733e-06 8e-07"/>
                      <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0.028 0 -0.028"/>
                    </body>
                    <body name="left_index_link" pos="0.025 0 -0.09">
                      <joint name="left_index" axis="-1 0 0" class="hand"/>
                      <inertial pos="0 0 -0.025" mass="0.025" diaginertia="5.608e-06 5.608e-06 8e-07"/>
                      <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.045"/>
                    </body>
                    <body name="left_middle_link" pos="0 0 -0.09">
                      <joint name="left_middle" axis="-1 0 0" class="hand"/>
                      <inertial pos="0 0 -0.025" mass="0.025" diaginertia="5.608e-06 5.608e-06 8e-07"/>
                      <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.05"/>
                    </body>
                    <body name="left_ring_link" pos="-0.025 0 -0.09">
                      <joint name="left_ring" axis="-1 0 0" class="hand"/>
                      <inertial pos="0 0 -0.025" mass="0.025" diaginertia="5.608e-06 5.608e-06 8e-07"/>
                      <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.045"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>

        <!-- Right arm and hand: mirror image of the left ones. -->
        <body name="right_shoulder_pitch_link" pos="0 -0.19 0.28">
          <joint name="right_shoulder_pitch" axis="0 1 0" range="-3.1 1.0" class="arm"/>
          <inertial pos="0 0 0" mass="0.3" diaginertia="0.00021 0.00024 0.00021"/>
          <geom class="visual" type="cylinder" size="0.04" fromto="0 -0.03 0 0 0.03 0" material="dark"/>
          <body name="right_shoulder_roll_link">
            <joint name="right_shoulder_roll" axis="1 0 0" range="-2.8 0.3" class="arm"/>
            <inertial pos="0 0 -0.02" mass="0.3" diaginertia="0.000245 0.000245 0.000245"/>
            <body name="right_upper_arm">
              <joint name="right_shoulder_yaw" axis="0 0 1" range="-1.6 1.6" class="arm"/>
              <inertial pos="0 0 -0.1" mass="1.5" diaginertia="0.00665 0.00665 0.0012"/>
              <geom class="visual" type="capsule" size="0.04" fromto="0 0 -0.03 0 0 -0.2"/>
              <body name="right_forearm" pos="0 0 -0.22">
                <joint name="right_elbow" axis="0 1 0" range="-2.4 0" class="elbow"/>
                <inertial pos="0 0 -0.09" mass="1.0" diaginertia="0.00364 0.00364 0.0006125"/>
                <geom class="visual" type="cylinder" size="0.04" fromto="0 -0.03 0 0 0.03 0" material="dark"/>
                <geom class="visual" type="capsule" size="0.035" fromto="0 0 -0.03 0 0 -0.18"/>
                <body name="right_wrist_link" pos="0 0 -0.2">
                  <joint name="right_wrist_yaw" axis="0 0 1" range="-1.6 1.6" class="wrist"/>
                  <inertial pos="0 0 0" mass="0.1" diaginertia="2.667e-05 2.667e-05 2.667e-05"/>
                  <geom class="visual" type="sphere" size="0.025" material="dark"/>
                  <body name="right_hand">
                    <joint name="right_wrist_pitch" axis="0 1 0" range="-1.0 1.0" class="wrist"/>
                    <inertial pos="0 0 -0.05" mass="0.4" diaginertia="0.0002433 0.0004267 0.0002433"/>
                    <geom class="visual" type="box" size="0.04 0.015 0.04" pos="0 0 -0.05"/>
                    <site name="right_wrist_ft" pos="0 0 0"/>
                    <body name="right_thumb_link" pos="0.04 0 -0.04">
                      <joint name="right_thumb" axis="0 0 1" range="0 1.2" class="hand"/>
                      <inertial pos="0.014 0 -0.014" mass="0.025" diaginertia="3.733e-06 3.733e-06 8e-07"/>
                      <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0.028 0 -0.028"/>
                    </body>
                    <body name="right_index_link" pos="0.025 0 -0.09">
                      <joint name="right_index" axis="1 0 0" class="hand"/>
                      <inertial pos="0 0 -0.025" mass="0.025" diaginertia="5.608e-06 5.608e-06 8e-07"/>
                      <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.045"/>
                    </body>
                    <body name="right_middle_link" pos="0 0 -0.09">
                      <joint name="right_middle" axis="1 0 0" class="hand"/>
                      <inertial pos="0 0 -0.025" mass="0.025" diaginertia="5.608e-06 5.608e-06 8e-07"/>
                      <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.05"/>
                    </body>
                    <body name="right_ring_link" pos="-0.025 0 -0.09">
                      <joint name="right_ring" axis="1 0 0" class="hand"/>
                      <inertial pos="0 0 -0.025" mass="0.025" diaginertia="5.608e-06 5.608e-06 8e-07"/>
                      <geom class="visual" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.045"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>

        <!-- Head: neck yaw then pitch; the head sphere's top is the robot's height. -->
        <body name="neck_link" pos="0 0 0.32">
          <joint name="neck_yaw" axis="0 0 1" range="-1.2 1.2" class="head"/>
          <inertial pos="0 0 0.02" mass="0.3" diaginertia="0.0001075 0.0001075 0.000135"/>
          <geom class="visual" type="cylinder" size="0.03 0.02" pos="0 0 0.02" material="dark"/>
          <body name="head" pos="0 0 0.04">
            <joint name="neck_pitch" axis="0 1 0" range="-0.5 0.8" class="head"/>
            <inertial pos="0 0 0.025" mass="2.2" diaginertia="0.01065 0.01065 0.01065"/>
            <geom name="head" class="visual" type="sphere" size="0.11" pos="0 0 0.025"/>
            <geom class="visual" type="box" size="0.02 0.07 0.03" pos="0.095 0 0.035" material="dark"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="left_hip_yaw" joint="left_hip_yaw" class="hip_yaw"/>
    <position name="left_hip_roll" joint="left_hip_roll" class="leg"/>
    <position name="left_hip_pitch" joint="left_hip_pitch" class="leg"/>
    <position name="left_knee" joint="left_knee" class="knee"/>
    <position name="left_ankle_pitch" joint="left_ankle_pitch" class="ankle_pitch"/>
    <position name="left_ankle_roll" joint="left_ankle_roll" class="ankle_roll"/>
    <position name="right_hip_yaw" joint="right_hip_yaw" class="hip_yaw"/>
    <position name="right_hip_roll" joint="right_hip_roll" class="leg"/>
    <position name="right_hip_pitch" joint="right_hip_pitch" class="leg"/>
    <position name="right_knee" joint="right_knee" class="knee"/>
    <position name="right_ankle_pitch" joint="right_ankle_pitch" class="ankle_pitch"/>
    <position name="right_ankle_roll" joint="right_ankle_roll" class="ankle_roll"/>
    <position name="left_shoulder_pitch" joint="left_shoulder_pitch" class="arm"/>
    <position name="left_shoulder_roll" joint="left_shoulder_roll" class="arm"/>
    <position name="left_shoulder_yaw" joint="left_shoulder_yaw" class="arm"/>
    <position name="left_elbow" joint="left_elbow" class="elbow"/>
    <position name="left_wrist_yaw" joint="left_wrist_yaw" class="wrist"/>
    <position name="left_wrist_pitch" joint="left_wrist_pitch" class="wrist"/>
    <position name="left_thumb" joint="left_thumb" class="hand"/>
    <position name="left_index" joint="left_index" class="hand"/>
    <position name="left_middle" joint="left_middle" class="hand"/>
    <position name="left_ring" joint="left_ring" class="hand"/>
    <position name="right_shoulder_pitch" joint="right_shoulder_pitch" class="arm"/>
    <position name="right_shoulder_roll" joint="right_shoulder_roll" class="arm"/>
    <position name="right_shoulder_yaw" joint="right_shoulder_yaw" class="arm"/>
    <position name="right_elbow" joint="right_elbow" class="elbow"/>
    <position name="right_wrist_yaw" joint="right_wrist_yaw" class="wrist"/>
    <position name="right_wrist_pitch" joint="right_wrist_pitch" class="wrist"/>
    <position name="right_thumb" joint="right_thumb" class="hand"/>
    <position name="right_index" joint="right_index" class="hand"/>
    <position name="right_middle" joint="right_middle" class="hand"/>
    <position name="right_ring" joint="right_ring" class="hand"/>
    <position name="neck_yaw" joint="neck_yaw" class="head"/>
    <position name="neck_pitch" joint="neck_pitch" class="head"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <velocimeter name="imu_linvel" site="imu"/>
    <force name="left_ankle_force" site="left_ankle_ft"/>
    <torque name="left_ankle_torque" site="left_ankle_ft"/>
    <force name="left_wrist_force" site="left_wrist_ft"/>
    <torque name="left_wrist_torque" site="left_wrist_ft"/>
    <force name="right_ankle_force" site="right_ankle_ft"/>
    <torque name="right_ankle_torque" site="right_ankle_ft"/>
    <force name="right_wrist_force" site="right_wrist_ft"/>
    <torque name="right_wrist_torque" site="right_wrist_ft"/>
    <jointpos name="left_hip_yaw_pos" joint="left_hip_yaw"/>
    <jointpos name="left_hip_roll_pos" joint="left_hip_roll"/>
    <jointpos name="left_hip_pitch_pos" joint="left_hip_pitch"/>
    <jointpos name="left_knee_pos" joint="left_knee"/>
    <jointpos name="left_ankle_pitch_pos" joint="left_ankle_pitch"/>
    <jointpos name="left_ankle_roll_pos" joint="left_ankle_roll"/>
    <jointpos name="right_hip_yaw_pos" joint="right_hip_yaw"/>
    <jointpos name="right_hip_roll_pos" joint="right_hip_roll"/>
    <jointpos name="right_hip_pitch_pos" joint="right_hip_pitch"/>
    <jointpos name="right_knee_pos" joint="right_knee"/>
    <jointpos name="right_ankle_pitch_pos" joint="right_ankle_pitch"/>
    <jointpos name="right_ankle_roll_pos" joint="right_ankle_roll"/>
    <jointvel name="left_hip_yaw_vel" joint="left_hip_yaw"/>
    <jointvel name="left_hip_roll_vel" joint="left_hip_roll"/>
    <jointvel name="left_hip_pitch_vel" joint="left_hip_pitch"/>
    <jointvel name="left_knee_vel" joint="left_knee"/>
    <jointvel name="left_ankle_pitch_vel" joint="left_ankle_pitch"/>
    <jointvel name="left_ankle_roll_vel" joint="left_ankle_roll"/>
    <jointvel name="right_hip_yaw_vel" joint="right_hip_yaw"/>
    <jointvel name="right_hip_roll_vel" joint="right_hip_roll"/>
    <jointvel name="right_hip_pitch_vel" joint="right_hip_pitch"/>
    <jointvel name="right_knee_vel" joint="right_knee"/>
    <jointvel name="right_ankle_pitch_vel" joint="right_ankle_pitch"/>
    <jointvel name="right_ankle_roll_vel" joint="right_ankle_roll"/>
  </sensor>

  <keyframe>
    <!-- Output of `python -m mahru_gym.robot.keyframe`: CoM 0.65 m over the sole centres. -->
    <key name="home"
       qpos="-0.0176644 0 0.655884 1 0 0 0 0 0 -0.6255769 1.2604798 -0.6349029 0 0 0 -0.6255769 1.2604798 -0.6349029 0 0 0.1 0 -0.3 0 0 0 0 0 0 0 -0.1 0 -0.3 0 0 0 0 0 0 0 0"
       ctrl="0 0 -0.6255769 1.2604798 -0.6349029 0 0 0 -0.6255769 1.2604798 -0.6349029 0 0 0.1 0 -0.3 0 0 0 0 0 0 0 -0.1 0 -0.3 0 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
