# rl-zoo hyperparameters for RSDQN (algo name: rsdqn): rl_zoo3's tuned DQN settings (rl_zoo3/hyperparams/dqn.yml)
# plus beta. beta multiplies TD errors in reward units, so it is chosen per env for beta * u of order 0.1 at the
# largest TD errors there (a step's -1 or +1 and what it changes; a crash's -100 on LunarLander); it is not tuned.
# Reward normalisation stays off: it would change what beta means.

CartPole-v1:
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  beta: -0.01
  learning_rate: !!float 2.3e-3
  batch_size: 64
  buffer_size: 100000
  learning_starts: 1000
  gamma: 0.99
  target_update_interval: 10
  train_freq: 256
  gradient_steps: 128
  exploration_fraction: 0.16
  exploration_final_eps: 0.04
  policy_kwargs: "dict(net_arch=[256, 256])"

Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  beta: -0.01
  learning_rate: !!float 6.3e-4
  batch_size: 128
  buffer_size: 50000
  learning_starts: 0
  gamma: 0.99
  target_update_interval: 250
  train_freq: 4
  gradient_steps: -1
  exploration_fraction: 0.12
  exploration_final_eps: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"

LunarLander-v3:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  beta: -0.001
  learning_rate: !!float 6.3e-4
  batch_size: 128
  buffer_size: 50000
  learning_starts: 0
  gamma: 0.99
  target_update_interval: 250
  train_freq: 4
  gradient_steps: -1
  exploration_fraction: 0.12
  exploration_final_eps: 0.1
  policy_kwargs: "dict(net_arch=[256, 256])"

MountainCar-v0:
  n_timesteps: !!float 1.2e5
  policy: 'MlpPolicy'
  beta: -0.01
  learning_rate: !!float 4e-3
  batch_size: 128
  buffer_size: 10000
  learning_starts: 1000
  gamma: 0.98
  target_update_interval: 600
  train_freq: 16
  gradient_steps: 8
  exploration_fraction: 0.2
  exploration_final_eps: 0.07
  policy_kwargs: "dict(net_arch=[256, 256])"

# highway-env's own SB3 DQN settings for highway-fast-v0 (its scripts/sb3_highway_dqn.py and docs), plus beta;
# train with --gym-packages highway_env (which registers the env). Rewards are highway-env's normalised ones, in
# [0, 1] a step; a collision ends the episode, so what it costs is the rest of the episode's rewards.
highway-fast-v0:
  n_timesteps: !!float 2e4
  policy: 'MlpPolicy'
  beta: -0.025
  learning_rate: !!float 5e-4
  batch_size: 32
  buffer_size: 15000
  learning_starts: 200
  gamma: 0.8
  train_freq: 1
  gradient_steps: 1
  target_update_interval: 50
  policy_kwargs: "dict(net_arch=[256, 256])"
