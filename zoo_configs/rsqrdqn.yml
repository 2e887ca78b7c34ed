# rl-zoo hyperparameters for RSQRDQN (algo name: rsqrdqn): rl_zoo3's tuned QR-DQN settings
# (rl_zoo3/hyperparams/qrdqn.yml) plus beta. beta multiplies returns in reward units inside the quantiles' certainty
# equivalent, so it is chosen per env for beta times the return's spread of order 0.1 to 1 (CartPole's and Acrobot's
# returns spread by tens of steps; LunarLander's by about 100); it is not tuned. Reward normalisation stays off: it
# would change what beta means.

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
  policy_kwargs: "dict(net_arch=[256, 256], n_quantiles=10)"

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
  policy_kwargs: "dict(net_arch=[256, 256], n_quantiles=25)"

LunarLander-v3:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  beta: -0.001
  learning_rate: lin_1.5e-3
  batch_size: 128
  buffer_size: 100000
  learning_starts: 10000
  gamma: 0.995
  target_update_interval: 1
  train_freq: 256
  gradient_steps: -1
  exploration_fraction: 0.24
  exploration_final_eps: 0.18
  policy_kwargs: "dict(net_arch=[256, 256], n_quantiles=170)"
