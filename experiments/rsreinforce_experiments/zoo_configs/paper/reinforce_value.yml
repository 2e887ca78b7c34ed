# The paper's protocol (Noorani & Baras, CDC 2021, Sec. V-B), arm: REINFORCE with a learned value baseline (same 16-unit net, MSE loss, subtracted).
# One hidden layer of 16 ReLU units (a separate 16-unit value net), softmax output; plain Adam (amsgrad off), lr 0.01;
# gamma 0.99; 10 episodes per update; 2000 episodes (StopAfterEpisodes ends training after the 200th update).
# CartPole capped at 200 steps is CartPole-v0. Reward normalisation off.
CartPole-v0: &paper
  n_envs: 1
  n_timesteps: !!float 4e5  # 2000 episodes of at most 200 steps
  policy: 'MlpPolicy'
  beta: 0.0
  baseline: 'value'
  learning_rate: 0.01
  n_episodes: 10
  gamma: 0.99
  normalize: false
  policy_kwargs: "dict(net_arch=dict(pi=[16], vf=[16]), activation_fn=nn.ReLU, optimizer_kwargs=dict(amsgrad=False))"
  callback:
    - sb3_rsreinforce.callbacks.StopAfterEpisodes:
        max_episodes: 2000

Acrobot-v1:
  <<: *paper
  n_timesteps: !!float 1e6  # 2000 episodes of at most 500 steps
  beta: 0.0
  baseline: 'value'
