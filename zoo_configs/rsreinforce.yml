# rl-zoo hyperparameters for RSReinforce (algo name: rsreinforce).
# Reward normalisation stays off: it would change what beta means in exp(beta * R).

# Checked by tests/test_learning.py::test_learns_cartpole (median deterministic return >= 195 over 3 seeds).
CartPole-v1:
  n_envs: 1
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  beta: -0.01
  learning_rate: 0.01
  n_episodes: 10
  gamma: 0.99
