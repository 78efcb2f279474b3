# The shipped `calm` (`default` until v7, which is `lean` behind the disturbance gate and has no
# recipe of its own): residual PPO on MahruWalkRobust-v0 (pushes, rough ground, domain
# randomization, sensor noise), push and terrain curriculum raised by the success rate.
# Three stages (v6, shipped as `default`, now `calm`):
#   python -m training.train --config configs/train/default.yaml --run-dir runs/default
#   python -m training.train --resume runs/default --set env_kwargs.action_deadband=0.2 \
#       --set total_timesteps=1300000
#   python -m training.train --config configs/train/default.yaml --run-dir runs/default_db3 \
#       --set init_from=runs/default --set env_kwargs.action_deadband=0.3 \
#       --set curriculum_start=3 --set total_timesteps=300000 --set seed=3
# Stage 2 fine-tunes with a soft dead band of 0.2 on the action (small outputs are exactly the
# nominal gait), which removed most of the flat-ground sway; stage 3 is a new run from stage 2's
# network and normalizer with a dead band of 0.3, which brought the flat-ground walks within
# 2 mm of the nominal gait's. (The shipped v6 ran stage 1 on the env before the servo-target ramp,
# stages 2 and 3 on the current env; its stage 3 started from the shipped v5, `init_from=default`
# at the time, which is stage 2's result.)
# Recipe history (numbers in the README): v1 (lr 3e-4, CoM kernel 3 cm, w_action 0.05) learned
# a phase-locked CoM sway that walked worse on flat ground than the zero residual, with a PPO
# clip fraction of 0.35-0.46 throughout. v2 took smaller, KL-limited updates (clip fraction
# 0.12-0.16), a 1.5 cm CoM kernel and calmer stretches between pushes, but with w_action 0.3 it
# still swayed (CoM RMS 0.65 cm on flat ground at 300k steps; zero residual 0.09 cm). v3 raised
# w_action to 3.0 (sway 0.42-1.10 cm). v4 added 30 % calm episodes (no pushes, flat ground,
# nominal model: `calm_episode_prob`), 0.43-0.74 cm. v5 = v4 + the stage-2 dead band:
# 0.03-0.26 cm (zero residual 0.02-0.03 cm). Training longer (1.8M) let the sway grow back
# (0.14-0.46 cm) and cost pushes forward and left. v6 = v5 + stage 3: 0.02-0.11 cm.
# env_id stays MahruWalkRobust-v0 in the shipped policies' recipes (default.yaml, foothold*.yaml):
# the observation they were trained on (EnvConfig.obs_version 0); a new policy trains on
# MahruWalkRobust-v1 (quick.yaml, smoke.yaml), whose observation senses what the docs say.
env_id: MahruWalkRobust-v0
env_kwargs:
  episode_s: 10.0
  native_ik: auto           # the compiled env where its core builds (once, ~2 min), else Python;
                            # the shipped calm: the Python path (--set env_kwargs.native_ik=false)
  action_filter_hz: 5.0     # smooths the exploration noise: i.i.d. CoM-offset noise alone trips the gait
  push_interval_min_s: 2.0
  push_interval_max_s: 4.0
  com_sigma_m: 0.015
  w_action: 3.0
  calm_episode_prob: 0.3
total_timesteps: 800000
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
