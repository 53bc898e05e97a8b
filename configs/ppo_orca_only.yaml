# PPO-ORCA (paper, Fig. 5): PPO-PSD trained with ORCA pedestrians only, same scenarios and counts.
name: ppo_orca_only
seed: 0
device: cpu
env:
  groups:
    - {scenario: random, behavior: orca, count: 4}
    - {scenario: random, behavior: orca, count: 4}
    - {scenario: circular, behavior: orca, count: 4}
    - {scenario: circular, behavior: orca, count: 4}
  action: discrete
  max_episode_steps: 200          # paper, Table I
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5}   # paper, Sec. IV-A
policy:
  variant: psd
  network: {channels: [16, 32, 32], kernel_sizes: [3, 3, 3], strides: [2, 1, 1], feature_dim: 512, hidden_dims: [512, 512]}
algorithm:
  learning_rate: 2.5e-4           # paper, Table I: 5e-5; raised 5x because a 2-core CPU affords a tiny fraction of the paper's training (docs/training.md)
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 3
  num_mini_batches: 4
  entropy_coef: 0.01
runner:
  iterations: 600
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
