# The default protocol's pushes on a randomized robot: the env's domain randomization (ground
# friction, link masses and CoM offsets, servo gains, torque limits, actuation latency; the
# ranges of the policy's env) drawn from `seed`, the same robot for every trial and controller.
# One robot per run; another seed is another robot:
#   python -m training.evaluate --policy symmetric --protocol configs/eval/randomized.yaml --seed 1
command: [0.2, 0.0, 0.0]
push_phases: [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875]
push_directions: [forward, backward, left, right]
push_duration_s: 0.1
push_tol_ns: 0.5
push_max_ns: 40.0
push_warmup_s: 4.0
push_settle_s: 3.0
terrain_amplitudes_m: []
terrain_seeds: 10
terrain_episode_s: 20.0
terrain_scale_m: 0.15
terrain_cell_m: 0.06
nominal_paths: []
nominal_commands: []
nominal_command_s: 12.0
randomize: true
seed: 0
workers: 0
