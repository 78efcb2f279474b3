# The Gymnasium env (mahru_gym.envs, `gymnasium.make("MahruWalk-v1", **keys)`): every key below is
# also a keyword argument of the env. Sections group the keys; unknown keys, wrong types and
# out-of-range values are errors (ConfigError naming the key and the allowed range).
# MahruWalkRobust-v1 is the same with pushes, terrain_amplitude_m 0.02, randomize and
# sensor_noise on.
episode:
  policy_hz: 50.0             # policy rate, a divisor of 200 Hz; one control tick per step from 50 Hz up [Hz]
  episode_s: 20.0             # time limit (truncation) [s]
  calm_episode_prob: 0.0      # chance that an episode has no pushes, flat ground, nominal model
  native_ik: false            # the IK + feed-forward, physics, measurement and observation compiled (python -m mahru_gym.native build first)
command:
  command: null               # fixed (vx, vy, yaw_rate) [m/s, m/s, rad/s]; null: drawn per episode
  path: null                  # a named walk (straight, ..., zigzag) instead of velocity commands
  command_vx_min: -0.1        # drawn forward velocity range [m/s]
  command_vx_max: 0.25
  command_vy_min: -0.07       # drawn lateral velocity range [m/s] (step limit 0.075)
  command_vy_max: 0.07
  command_yaw_rate_min: -0.2  # drawn yaw-rate range [rad/s] (step limit 0.2)
  command_yaw_rate_max: 0.2
  command_change_min_s: 0.0   # mid-episode command changes every U(min, max) s; max 0: never; min >= 0.5 where max > 0
  command_change_max_s: 0.0
action:
  foothold_residual: false    # add (foothold_x, foothold_y): landing offset of the current swing
  com_scale_m: 0.03           # CoM offset at |action| = 1 [m] (heading frame)
  ankle_pitch_scale_rad: 0.1  # ankle pitch offset at |action| = 1 [rad]
  ankle_roll_scale_rad: 0.1   # ankle roll offset at |action| = 1 [rad]
  foothold_scale_m: 0.1       # landing offset at |action| = 1 [m] (stance-sole frame)
  foothold_cutoff: 0.7        # fraction of the swing after which the landing is fixed
  timing_residual: false      # add (gait_rate): the pattern's playback rate 1 + timing_scale a
  timing_scale: 0.5           # gait-rate change at |action| = 1 (rate in [1 - s, 1 + s])
  torso_residual: false       # add (torso_pitch, torso_roll): the pelvis-orientation target
  torso_scale_rad: 0.1        # pelvis pitch/roll offset at |action| = 1 [rad]
  action_filter_hz: 0.0       # first-order low-pass of the action [Hz]; 0: off
  action_deadband: 0.0        # soft dead band: |a| <= w -> 0, else sign(a) (|a| - w); 0: off
pushes:
  pushes: false               # random pushes on the torso
  push_interval_min_s: 2.0    # time between pushes [s]
  push_interval_max_s: 4.0
  push_duration_min_s: 0.1    # push duration [s]
  push_duration_max_s: 0.1
  push_impulse_min_ns: 0.0    # impulse [N s] (force = impulse / duration), random direction
  push_impulse_max_ns: 20.0
  push_lateral_scale: 1.0     # impulse range sideways / forward (ellipse over the direction; <1 narrows it)
  push_liftoff_window: 0.5    # [stride] random pushes only within this much of a stride after a lift-off (0.5: any time)
terrain:
  terrain_amplitude_m: 0.0    # peak bump height above the floor [m]; 0: the flat scene
  terrain_scale_m: 0.15       # smoothing length [m] (>= 2 heightfield cells)
  terrain_cell_m: 0.06        # heightfield sample spacing [m]; 0.12: rough-ground mj_step 1.3-1.8x cheaper
  terrain_slope_rad: 0.0      # incline along +x [rad]; at most 0.0435 (less with bumps): the 0.5 m heightfield
  terrain_flat_radius_m: 0.5  # flat patch around the start pose [m]; >= the cells under its soles
randomization:
  randomize: false            # domain randomization at every reset
  friction_min: 0.6           # sole friction coefficient range
  friction_max: 1.2
  mass_scale: 0.1             # link masses and inertias x U(1 - s, 1 + s)
  com_shift_m: 0.01           # link CoM offsets U(-s, s) per axis [m]
  kp_scale: 0.1               # servo stiffness and damping x U(1 - s, 1 + s)
  torque_limit_scale: 0.1     # torque limits x U(1 - s, 1)
  latency_max_s: 0.02         # actuation latency U(0, max) [s]
noise:
  obs_version: 1              # 1: the observation as documented (the -v1 ids); 0: as the shipped policies were trained (the -v0 ids)
  sensor_noise: false         # Gaussian sensor noise and a per-episode IMU tilt bias
  noise_gyro: 0.02            # [rad/s]
  noise_accel: 0.2            # [m/s^2]
  noise_gravity: 0.01         # on the unit gravity direction
  bias_tilt_rad: 0.01         # IMU tilt bias std [rad]
  noise_joint_pos: 0.002      # [rad]
  noise_joint_vel: 0.05       # [rad/s]
  noise_force_n: 5.0          # ankle F/T force [N]
  noise_torque_nm: 0.5        # ankle F/T torque [N m]
reward:
  w_alive: 1.0                # alive bonus per policy step
  w_com: 1.0                  # exp(-|CoM error|^2 / com_sigma_m^2), relative to the stance sole
  w_velocity: 0.5             # exp(-|CoM velocity error|^2 / velocity_sigma^2)
  w_upright: 0.5              # cos(pelvis tilt)
  w_zmp: 0.5                  # clip(ZMP margin / zmp_margin_m, -1, 1)
  w_slip: 1.0                 # - speed of the loaded feet [per m/s]
  w_action: 0.05              # - mean squared action
  w_action_rate: 0.2          # - mean squared action change
  w_fall: 20.0                # - when the episode fails (fall, divergence)
  com_sigma_m: 0.03           # [m]
  velocity_sigma: 0.15        # [m/s]
  zmp_margin_m: 0.03          # [m]
