# A tiny run for CI: a few hundred steps, seconds.
env_id: MahruWalkRobust-v1
env_kwargs: {episode_s: 2.0}
total_timesteps: 256
n_envs: 2
vec_env: dummy
seed: 0
checkpoint_every: 128
eval_every: 128
eval_episodes: 1
curriculum_window: 2
curriculum_success: 0.5
curriculum:
  - {push_impulse_max_ns: 5.0, terrain_amplitude_m: 0.005}
  - {push_impulse_max_ns: 10.0, terrain_amplitude_m: 0.01}
ppo: {n_steps: 64, batch_size: 64, n_epochs: 2, net_width: 32}
