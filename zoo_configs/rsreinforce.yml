# rl-zoo hyperparameters for RSReinforce (algo name: rsreinforce); measured results are in the README ("RL Zoo").
# Reward normalisation stays off everywhere: it would change what beta means in exp(beta * R).

# Checked by tests/test_learning.py::test_learns_cartpole (these settings on 10 vector envs, 40k steps, one seed).
CartPole-v1:
  n_envs: 1
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  beta: -0.01
  learning_rate: 0.01
  n_episodes: 10
  gamma: 0.99
  normalize: false

# Rewards are -1 per step: beta > 0 is the paper's choice for Acrobot.
Acrobot-v1:
  n_envs: 1
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  beta: 0.01
  learning_rate: 0.01
  n_episodes: 10
  gamma: 0.99
  normalize: false

# A random policy almost never reaches the flag within 200 steps, so every return is -200 (discounted: the same
# value) and every weight is equal: there is no signal for a Monte Carlo policy gradient without exploration help.
MountainCar-v0:
  n_envs: 1
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  beta: 0.01
  learning_rate: 0.01
  n_episodes: 10
  gamma: 0.99
  ent_coef: 0.01
  normalize: "dict(norm_obs=True, norm_reward=False)"

# Returns span several hundred: beta = -0.001 already weighs the worst episodes heavily (it learned nothing in
# 5e5 steps), so this entry is risk-neutral REINFORCE with a value baseline.
LunarLander-v3:
  n_envs: 1
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  beta: 0.0
  baseline: 'value'
  learning_rate: 0.003
  n_episodes: 10
  gamma: 0.99
  normalize: false

Pendulum-v1:
  n_envs: 1
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  beta: 0.001
  baseline: 'value'
  learning_rate: 0.003
  n_episodes: 4
  gamma: 0.95
  normalize: "dict(norm_obs=True, norm_reward=False)"
