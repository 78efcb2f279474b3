# Stage 2 of the foothold-residual policy: fine-tune the stage-1 policy (configs/train/foothold.yaml)
# with the soft action dead band of the default recipe (small outputs are exactly the nominal
# gait), calm episodes and a larger action penalty, against the flat-ground sway, at the
# curriculum level stage 1 ended on (3: pushes up to 25 N s, 2 cm bumps).
#   python -m training.train --config configs/train/foothold.yaml --run-dir runs/foothold
#   python -m training.train --config configs/train/foothold_deadband.yaml --run-dir runs/foothold_db
# (`--set init_from=foothold` starts from the shipped stage-1 policy instead.)
# Result (from the shipped policy, 500k steps, 37 min): flat-ground sway 0.67-0.86 -> 0.09-0.38
# cm, but 5 instead of 9 of 10 rough walks at 2 cm and pushes 11.6 / 15.6 / 9.1 / 8.8 N s (the
# shipped: 11.9 / 16.2 / 8.8 / 10.0): not shipped; the terrain skill went with the sway.
# env_id stays MahruWalkRobust-v0 in the shipped policies' recipes (default.yaml, foothold*.yaml):
# the observation they were trained on (EnvConfig.obs_version 0); a new policy trains on
# MahruWalkRobust-v1 (quick.yaml, smoke.yaml), whose observation senses what the docs say.
env_id: MahruWalkRobust-v0
init_from: runs/foothold
env_kwargs:
  episode_s: 10.0
  action_filter_hz: 5.0
  push_interval_min_s: 2.0
  push_interval_max_s: 4.0
  com_sigma_m: 0.015
  w_action: 1.0
  calm_episode_prob: 0.3
  action_deadband: 0.2
  foothold_residual: true
total_timesteps: 500000
n_envs: 2
vec_env: dummy
seed: 1
torch_threads: 1
checkpoint_every: 25000
eval_every: 100000
eval_episodes: 4
curriculum_window: 20
curriculum_success: 0.8
curriculum_start: 3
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
  log_std_init: -2.3
  net_width: 128
