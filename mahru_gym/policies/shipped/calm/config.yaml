env_id: MahruWalkRobust-v0
env_kwargs:
  episode_s: 10.0
  action_filter_hz: 5.0
  push_interval_min_s: 2.0
  push_interval_max_s: 4.0
  com_sigma_m: 0.015
  w_action: 3.0
  calm_episode_prob: 0.3
  action_deadband: 0.3
total_timesteps: 300000
n_envs: 2
vec_env: dummy
seed: 3
torch_threads: 1
checkpoint_every: 25000
eval_every: 100000
eval_episodes: 4
curriculum_window: 20
curriculum_success: 0.8
curriculum:
- push_impulse_max_ns: 10.0
  terrain_amplitude_m: 0.005
- push_impulse_max_ns: 15.0
  terrain_amplitude_m: 0.01
- push_impulse_max_ns: 20.0
  terrain_amplitude_m: 0.015
- push_impulse_max_ns: 25.0
  terrain_amplitude_m: 0.02
- push_impulse_max_ns: 30.0
  terrain_amplitude_m: 0.025
- push_impulse_max_ns: 35.0
  terrain_amplitude_m: 0.03
curriculum_start: 3
init_from: default
ppo:
  learning_rate: 0.0001
  n_steps: 1024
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
