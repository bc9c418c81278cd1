# rl-zoo3 hyperparameters for dqn on the DM-ARM office envs.
# GENERATED from dmarm_gym/training/algos.json by `python -m dmarm_gym.training.zoo`;
# edit algos.json, not this file (dmarm train reads the same values).
DMARMOffice-v0:
  n_envs: 1
  n_timesteps: 200000
  policy: MultiInputPolicy
  learning_rate: 0.0005
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 64
  gamma: 0.99
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.2
  exploration_final_eps: 0.05
  policy_kwargs:
    net_arch: [64, 64]
  monitor_kwargs: dict(info_keywords=('is_success',))
DMARMOfficeB-v0:
  n_envs: 1
  n_timesteps: 200000
  policy: MultiInputPolicy
  learning_rate: 0.0005
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 64
  gamma: 0.99
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.2
  exploration_final_eps: 0.05
  policy_kwargs:
    net_arch: [64, 64]
  monitor_kwargs: dict(info_keywords=('is_success',))
DMARMNav-v0:
  n_envs: 1
  n_timesteps: 200000
  policy: MultiInputPolicy
  learning_rate: 0.0005
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 64
  gamma: 0.99
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.2
  exploration_final_eps: 0.05
  policy_kwargs:
    net_arch: [64, 64]
  monitor_kwargs: dict(info_keywords=('is_success',))
DMARMNavWings-v0:
  n_envs: 1
  n_timesteps: 200000
  policy: MultiInputPolicy
  learning_rate: 0.0005
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 64
  gamma: 0.99
  train_freq: 4
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.2
  exploration_final_eps: 0.05
  policy_kwargs:
    net_arch: [64, 64]
  monitor_kwargs: dict(info_keywords=('is_success',))
