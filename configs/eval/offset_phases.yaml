# A held-out push protocol: the default protocol's pushes at the 8 phases halfway between its
# own (phase + 1/16), pushes only (no terrain or flat walks). For checking a result chosen on
# the default protocol: python -m training.evaluate --policy NAME --protocol configs/eval/offset_phases.yaml
command: [0.2, 0.0, 0.0]
push_phases: [0.0625, 0.1875, 0.3125, 0.4375, 0.5625, 0.6875, 0.8125, 0.9375]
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
seed: 0
workers: 0
