# rl-zoo hyperparameters for RSTQC (algo name: rstqc): rl_zoo3's tuned TQC settings (rl_zoo3/hyperparams/tqc.yml)
# plus beta. beta multiplies returns in reward units inside the pooled quantiles' certainty equivalent, so it is chosen
# per env for beta times the return's spread of order 0.1 to 1 (Pendulum's returns spread by hundreds; a crash's -100 on
# LunarLanderContinuous); it is not tuned. Reward normalisation stays off: it would change what beta means.

Pendulum-v1:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  beta: -0.001
  learning_rate: !!float 1e-3

LunarLanderContinuous-v3:
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  beta: -0.001
  learning_rate: lin_7.3e-4
  buffer_size: 1000000
  batch_size: 256
  ent_coef: 'auto'
  gamma: 0.99
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  learning_starts: 10000
  policy_kwargs: "dict(net_arch=[400, 300])"
