# gated_open.yaml with the random pushes started only within 1/8 of a stride after a lift-off
# (`push_liftoff_window: 0.125`: gait phase in [0, 0.125) or [0.5, 0.625)), where every run
# behind the gate left the default protocol's weakest cells (forward at phases 0 and 0.5, left
# at 0, right at 0.5) where `lean`'s network put behind the gate has them; seed 35.
# docs/EXPERIMENTS.md, "Training behind the gate on the pushes after a lift-off".
env_id: MahruWalkRobust-v1
env_kwargs:
  episode_s: 6.0
  action_filter_hz: 5.0
  push_interval_min_s: 2.5
  push_interval_max_s: 4.0
  com_sigma_m: 0.015
  w_action: 0.3
  foothold_residual: true
  timing_residual: true
  timing_scale: 0.75
  terrain_cell_m: 0.12
  terrain_scale_m: 0.24
  push_impulse_max_ns: 30.0
  terrain_amplitude_m: 0.0
  torso_residual: true
  torso_scale_rad: 0.25
  push_liftoff_window: 0.125
total_timesteps: 400000
n_envs: 8
vec_env: batched
n_workers: 0
step_in_main: true
stabilized: false
seed: 35
torch_threads: 1
checkpoint_every: 25000
eval_every: 100000
eval_episodes: 4
curriculum_window: 20
curriculum_success: 0.8
curriculum: []
curriculum_start: 0
init_from: lean
init_log_std: null
ppo:
  learning_rate: 0.0001
  n_steps: 256
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: 0.02
  log_std_init: -2.3
  net_width: 128
  mirror_loss_weight: 4.0
  anchor_loss_weight: 1.0
  value_warmup_steps: 100000
gated: true
gate_open_only: true
latched: true
latched_sagittal: true
