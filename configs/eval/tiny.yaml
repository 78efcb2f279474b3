# A tiny protocol for CI: one push direction and phase, one terrain walk, one short path.
command: [0.2, 0.0, 0.0]
push_phases: [0.25]
push_directions: [left]
push_tol_ns: 4.0
push_max_ns: 16.0
push_warmup_s: 1.5
push_settle_s: 1.0
terrain_amplitudes_m: [0.01]
terrain_seeds: 1
terrain_episode_s: 3.0
nominal_paths: [turn_left]
nominal_commands: [[forward, 0.2, 0.0, 0.0]]
nominal_command_s: 3.0
workers: 1
