# rl-zoo hyperparameters for RSSAC (algo name: rssac): rl_zoo3's tuned SAC settings (rl_zoo3/hyperparams/sac.yml)
# plus beta. beta multiplies TD errors in reward units, so it is chosen per env for beta * u of order 0.1 at the
# largest TD errors there (Pendulum's up to about -16 a step; the goal's +100 on MountainCarContinuous, a crash's
# -100 on LunarLanderContinuous); it is not tuned. Reward normalisation stays off: it would change what beta means.

MountainCarContinuous-v0:
  n_timesteps: !!float 50000
  policy: 'MlpPolicy'
  beta: -0.001
  learning_rate: !!float 3e-4
  buffer_size: 50000
  batch_size: 512
  ent_coef: 0.1
  train_freq: 32
  gradient_steps: 32
  gamma: 0.9999
  tau: 0.01
  learning_starts: 0
  use_sde: True
  policy_kwargs: "dict(log_std_init=-3.67, net_arch=[64, 64], use_expln=True)"

Pendulum-v1:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  beta: -0.01
  learning_rate: !!float 1e-3

LunarLanderContinuous-v3:
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  beta: -0.001
  batch_size: 256
  learning_rate: lin_7.3e-4
  buffer_size: 1000000
  ent_coef: 'auto'
  gamma: 0.99
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  learning_starts: 10000
  policy_kwargs: "dict(net_arch=[400, 300])"
