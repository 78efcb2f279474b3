# The foothold-residual variant (8-D action: + landing offset) of the v2 recipe (see the history
# in default.yaml; w_action 0.3 here). The same with calm episodes and w_action 3.0, trained
# from scratch for 800k steps on the current env, was worse than the zero residual at the
# weakest phase in every direction (0.79-0.91x), so this recipe stays.
# The shipped `foothold` (v4) is this recipe twice: 775k steps on the env before the servo-target
# ramp (v2), then a new run of 1M from it on the current env (500k, then resumed):
#   python -m training.train --config configs/train/foothold.yaml --run-dir runs/foothold_ft \
#       --set init_from=foothold --set curriculum_start=3 --set total_timesteps=500000 --set seed=2
#   python -m training.train --resume runs/foothold_ft --set total_timesteps=1000000
# (init_from=foothold was v2 at the time; from scratch, start from the first run's folder).
# env_id stays MahruWalkRobust-v0 in the shipped policies' recipes (default.yaml, foothold*.yaml):
# the observation they were trained on (EnvConfig.obs_version 0); a new policy trains on
# MahruWalkRobust-v1 (quick.yaml, smoke.yaml), whose observation senses what the docs say.
env_id: MahruWalkRobust-v0
env_kwargs:
  episode_s: 10.0
  action_filter_hz: 5.0     # smooths the exploration noise: i.i.d. CoM-offset noise alone trips the gait
  push_interval_min_s: 2.0
  push_interval_max_s: 4.0
  com_sigma_m: 0.015
  w_action: 0.3
  foothold_residual: true
total_timesteps: 1000000
n_envs: 2
vec_env: dummy            # the shipped runs'; batched with n_envs 8 trains 1.4-1.6x faster here (README)
seed: 0
torch_threads: 1
checkpoint_every: 25000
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
  learning_rate: 0.0001
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  target_kl: 0.02
  ent_coef: 0.0
  log_std_init: -2.3        # std 0.1: i.i.d. std 0.22 noise alone makes the gait fall
  net_width: 128
