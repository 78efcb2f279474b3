# A first result in about 7 minutes here (2 cores; 151,552 env steps at 374 env steps/s on the
# compiled path, 2026-12-25): residual PPO on MahruWalkRobust-v1 with the push and terrain
# curriculum, not the recipe of a shipped policy (default.yaml is calm's).
env_id: MahruWalkRobust-v1
env_kwargs:
  episode_s: 10.0
  native_ik: auto           # the compiled env where its core builds (once, ~2 min), else Python
  action_filter_hz: 5.0     # smooths the exploration noise: i.i.d. CoM-offset noise alone trips the gait
  push_interval_min_s: 1.5
  push_interval_max_s: 3.0
total_timesteps: 150000
n_envs: 2
vec_env: dummy            # the shipped runs'; batched with n_envs 8 trains 1.4-1.6x faster here (README)
seed: 0
torch_threads: 1
checkpoint_every: 50000
eval_every: 100000
eval_episodes: 4
curriculum_window: 20
curriculum_success: 0.8
curriculum:
  - {push_impulse_max_ns: 10.0, terrain_amplitude_m: 0.005}
  - {push_impulse_max_ns: 15.0, terrain_amplitude_m: 0.01}
  - {push_impulse_max_ns: 20.0, terrain_amplitude_m: 0.015}
  - {push_impulse_max_ns: 25.0, terrain_amplitude_m: 0.02}
  - {push_impulse_max_ns: 30.0, terrain_amplitude_m: 0.025}
  - {push_impulse_max_ns: 35.0, terrain_amplitude_m: 0.03}
ppo:
  learning_rate: 0.0003
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  log_std_init: -2.3
  net_width: 128
