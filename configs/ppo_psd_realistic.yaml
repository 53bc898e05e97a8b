# PPO-PSD (discrete actions, sensor map + pedestrian map) among crowds whose strategies were fitted to
# real pedestrians: every scene mixes ORCA and SFM with their default parameters and with the presets
# calibrated on ETH + zara01 (orca@eth-ucy, sfm@eth-ucy; docs/realism.md), each pedestrian drawing one.
# Otherwise the settings of configs/ppo_psd_mixed_base.yaml (the paper's Table I), with its demonstration
# pretraining. Not trained for the shipped results: `pedsimkit train configs/ppo_psd_realistic.yaml`.
name: ppo_psd_realistic
seed: 0
device: cpu
env:
  groups:
    - {scenario: random, behavior: {orca: 0.25, orca@eth-ucy: 0.25, sfm: 0.25, sfm@eth-ucy: 0.25}, count: 8}
    - {scenario: circular, behavior: {orca: 0.25, orca@eth-ucy: 0.25, sfm: 0.25, sfm@eth-ucy: 0.25}, count: 8}
  action: discrete
  max_episode_steps: 200          # paper, Table I
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5}   # paper, Sec. IV-A
policy:
  variant: psd
  network: {channels: [16, 32, 32], kernel_sizes: [3, 3, 3], strides: [2, 1, 1], feature_dim: 512, hidden_dims: [512, 512]}
algorithm:
  learning_rate: 5.0e-5           # paper, Table I (fine-tuning the cloned policy)
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 4
  num_mini_batches: 4
  entropy_coef: 0.005
runner:
  iterations: 600
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1
pretrain:
  expert: orca-unicycle           # ORCA with perfect sensing, steered by the unicycle robot
  transitions: 100000
  epochs: 10
  dagger_rounds: 2
  dagger_transitions: 50000
  dagger_epochs: 4
  critic_only_iterations: 10
