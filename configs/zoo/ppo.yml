# RL Zoo hyperparameters for the MAHRU-R envs (the PPO block of configs/train/quick.yaml; no
# curriculum, none of default.yaml's reward and push settings):
#   python -m rl_zoo3.train --algo ppo --env MahruWalkRobust-v1 --gym-packages mahru_gym \
#       --conf-file configs/zoo/ppo.yml --eval-env-kwargs episode_s:10.0 action_filter_hz:5.0
# (RL Zoo hands the evaluation env the env_kwargs below only when they come from the command
# line.) A hyperparameter search: `python -m training.zoo_train` with the same arguments and
# -optimize (RL Zoo's sampler would drop log_std_init).
MahruWalkRobust-v1: &mahru
  normalize: true
  n_envs: 2
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  learning_rate: !!float 3e-4
  env_kwargs:
    episode_s: 10.0
    action_filter_hz: 5.0
  policy_kwargs: "dict(log_std_init=-2.3, net_arch=dict(pi=[128, 128], vf=[128, 128]))"
MahruWalk-v1:
  <<: *mahru
# the -v0 ids (the shipped policies' observation, EnvConfig.obs_version 0)
MahruWalkRobust-v0:
  <<: *mahru
MahruWalk-v0:
  <<: *mahru
