# Experiment B (docs/training.md, "Sample efficiency"): run A's clone, then PPO with the privileged critic
# at the paper's policy learning rate 5e-5 (A: 1e-4). Nothing else differs.
name: exp_b_privileged_lr5e-5
seed: 0
device: cpu
env:
  groups:
    - {scenario: random, behavior: orca, count: 4}
    - {scenario: random, behavior: sfm, count: 4}
    - {scenario: circular, behavior: orca, count: 4}
    - {scenario: circular, behavior: sfm, count: 4}
  action: discrete
  max_episode_steps: 200          # paper, Table I
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5}   # paper, Sec. IV-A
policy:
  variant: psd
  critic: privileged              # departure: the value network reads the crowd-state vector (training only)
  critic_hidden_dims: [256, 256]
  network: {channels: [16, 32, 32], kernel_sizes: [3, 3, 3], strides: [2, 1, 1], feature_dim: 512, hidden_dims: [512, 512]}
algorithm:
  learning_rate: 5.0e-5           # paper, Table I
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 4
  num_mini_batches: 4
  entropy_coef: 0.005
runner:
  iterations: 700
  init_from: runs/clone_a.pt      # a copy of run A's pretrained.pt: the same clone, so only the PPO phase differs
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 50
  keep_checkpoints: 20
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
pretrain:
  critic_only_iterations: 10
