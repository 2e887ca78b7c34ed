# rl-zoo hyperparameters for RSPPO (algo name: rsppo): rl_zoo3's tuned PPO settings (rl_zoo3/hyperparams/ppo.yml)
# plus beta. beta multiplies advantages in reward units, so it is chosen per env for beta * A of order 0.1 to 1 at
# the advantages PPO sees there; it is not tuned. Reward normalisation stays off (Acrobot normalises observations
# only): it would change what beta means.

CartPole-v1:
  n_envs: 8
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  beta: -0.01
  n_steps: 32
  batch_size: 256
  gae_lambda: 0.8
  gamma: 0.98
  n_epochs: 20
  ent_coef: 0.0
  learning_rate: lin_0.001
  clip_range: lin_0.2

Acrobot-v1:
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  beta: -0.01
  n_steps: 256
  gae_lambda: 0.94
  gamma: 0.99
  n_epochs: 4
  ent_coef: 0.0

# Rewards of hundreds at landing or crashing: a smaller |beta|. At beta * A of order 0.1 the tails are light, and
# PPO's per-minibatch rescalings (minibatch_rescaling), which these settings were tuned with, are kept: without them
# RSPPO fell short of PPO here (see the RSPPO page).
LunarLander-v3:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  beta: -0.001
  n_steps: 1024
  batch_size: 64
  gae_lambda: 0.98
  gamma: 0.999
  n_epochs: 4
  ent_coef: 0.01
  minibatch_rescaling: True

Pendulum-v1:
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  beta: -0.01
  n_steps: 1024
  gae_lambda: 0.95
  gamma: 0.9
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: !!float 1e-3
  clip_range: 0.2
  use_sde: True
  sde_sample_freq: 4
