# rl-zoo3 hyperparameters for ppo_lstm on the DM-ARM office envs.
# GENERATED from dmarm_gym/training/algos.json by `python -m dmarm_gym.training.zoo`;
# edit algos.json, not this file (dmarm train reads the same values).
DMARMOffice-v0:
  n_envs: 4
  n_timesteps: 200000
  policy: MultiInputLstmPolicy
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    lstm_hidden_size: 64
    n_lstm_layers: 1
  monitor_kwargs: dict(info_keywords=('is_success',))
DMARMOfficeB-v0:
  n_envs: 4
  n_timesteps: 200000
  policy: MultiInputLstmPolicy
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    lstm_hidden_size: 64
    n_lstm_layers: 1
  monitor_kwargs: dict(info_keywords=('is_success',))
DMARMNav-v0:
  n_envs: 4
  n_timesteps: 200000
  policy: MultiInputLstmPolicy
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    lstm_hidden_size: 64
    n_lstm_layers: 1
  monitor_kwargs: dict(info_keywords=('is_success',))
DMARMNavWings-v0:
  n_envs: 4
  n_timesteps: 200000
  policy: MultiInputLstmPolicy
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    lstm_hidden_size: 64
    n_lstm_layers: 1
  monitor_kwargs: dict(info_keywords=('is_success',))
