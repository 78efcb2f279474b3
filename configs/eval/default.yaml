# The evaluation protocol of the shipped policy (mahru_gym.evaluation): zero residual, classic
# stabilizer and policies in the same seeded env. About 7 minutes for three controllers on 2 cores
# (414 s for `training.evaluate --policy default`: pushes 273 s, terrain walks about 2 min).
command: [0.2, 0.0, 0.0]          # walk forward at 0.2 m/s
push_phases: [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875]
push_directions: [forward, backward, left, right]
push_duration_s: 0.1
push_tol_ns: 0.5                  # bisection tolerance [N s]
push_max_ns: 40.0
push_warmup_s: 4.0                # walk this long before the push phase is waited for [s]
push_settle_s: 3.0                # success: no fall within this long after the push [s]
terrain_amplitudes_m: [0.0, 0.01, 0.02, 0.03]
terrain_seeds: 10
terrain_episode_s: 20.0
terrain_scale_m: 0.15
terrain_cell_m: 0.06              # heightfield sample spacing [m]
nominal_paths: [straight, backward, side_left, side_right, turn_left, turn_right, square, zigzag]
nominal_commands:                 # used instead of the paths when the env has the foothold residual
  - [forward, 0.2, 0.0, 0.0]      # name, vx [m/s], vy [m/s], yaw rate [rad/s]
  - [backward, -0.1, 0.0, 0.0]
  - [left, 0.0, 0.075, 0.0]       # the largest lateral command the step limits allow
  - [turn_left, 0.1, 0.0, 0.2]
nominal_command_s: 12.0
seed: 0
workers: 0                        # 0: one per CPU
