# The foothold recipe (foothold.yaml) with the timing residual on: a 9-D action, the last one the
# pattern's playback rate 1 + timing_scale a (`WalkSession.step(time_rate=...)`; docs/METHOD.md
# §14: a forward push at the weakest phases is bounded by the 0.78 s to the next touchdown).
# Fine-tuned from the shipped `foothold` policy, its network grown by the new action (zero
# weights: it starts as `foothold` at the paper's timing; `training.train.grown_state_dict`):
#   python -m training.train --config configs/train/foothold_timing.yaml \
#       --run-dir runs/foothold_timing --set init_from=foothold --set curriculum_start=3
#   python -m training.train --resume runs/foothold_timing --set total_timesteps=1000000
#   python -m training.train --resume runs/foothold_timing --set total_timesteps=1500000
# is the shipped `timing` v2 (README: 500k steps, 34 min; the resumes 35 and 27 min; v1 stopped
# at 1M). The shipped `symmetric` is the last resume with the left-right symmetry loss on, run on
# a copy of the 1M folder (training/mirror_loss.py; 45 min):
#   python -m training.train --resume runs/foothold_timing_mirror --set total_timesteps=1500000 \
#       --set ppo.mirror_loss_weight=4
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
  timing_residual: true
  timing_scale: 0.75        # playback rate in [0.25, 1.75]
total_timesteps: 500000
n_envs: 2
vec_env: dummy            # the shipped runs'; batched with n_envs 8 trains 1.4-1.6x faster here (README)
seed: 7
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
