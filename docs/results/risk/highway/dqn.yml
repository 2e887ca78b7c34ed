highway-fast-v0:
  batch_size: 32
  buffer_size: 15000
  gamma: 0.8
  gradient_steps: 1
  learning_rate: 0.0005
  learning_starts: 200
  n_timesteps: 20000.0
  policy: MlpPolicy
  policy_kwargs: dict(net_arch=[256, 256])
  target_update_interval: 50
  train_freq: 1
