# rl-zoo hyperparameters for RSDDPG (algo name: rsddpg): rl_zoo3's tuned DDPG settings (rl_zoo3/hyperparams/ddpg.yml)
# plus beta. For these three envs rl_zoo3's DDPG and TD3 settings are the same, and so are beta's (zoo_configs/rstd3.yml):
# beta * u of order 0.1 at the largest TD errors there; it is not tuned. Reward normalisation stays off: it would
# change what beta means.

MountainCarContinuous-v0:
  n_timesteps: 300000
  policy: 'MlpPolicy'
  beta: -0.001
  noise_type: 'ornstein-uhlenbeck'
  noise_std: 0.5
  gradient_steps: 1
  train_freq: 1
  learning_rate: !!float 1e-3
  batch_size: 256
  policy_kwargs: "dict(net_arch=[400, 300])"

Pendulum-v1:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  beta: -0.01
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 10000
  noise_type: 'normal'
  noise_std: 0.1
  gradient_steps: 1
  train_freq: 1
  learning_rate: !!float 1e-3
  policy_kwargs: "dict(net_arch=[400, 300])"

LunarLanderContinuous-v3:
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  beta: -0.001
  gamma: 0.98
  buffer_size: 200000
  learning_starts: 10000
  noise_type: 'normal'
  noise_std: 0.1
  gradient_steps: 1
  train_freq: 1
  learning_rate: !!float 1e-3
  policy_kwargs: "dict(net_arch=[400, 300])"
