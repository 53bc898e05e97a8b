# Experiment A (docs/training.md, "Sample efficiency"): the shipped recipe with a privileged critic and
# the policy learning rate raised to 1e-4; pretraining 31.7 min, then 767 PPO updates in 47 min on 2 ranks.
name: exp_a_privileged_lr1e-4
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
  learning_rate: 1.0e-4           # departure: paper, Table I says 5e-5
  critic_learning_rate: 1.0e-3    # paper, Table I (value)
  gamma: 0.99                     # paper, Table I
  lam: 0.95
  num_learning_epochs: 4
  num_mini_batches: 4
  entropy_coef: 0.005
runner:
  iterations: 767                 # run A was stopped after iteration 766 (47 min of PPO)
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
pretrain:
  expert: orca-unicycle           # ORCA with perfect sensing, steered by the unicycle robot
  transitions: 100000
  epochs: 10
  dagger_rounds: 4                # then the student drives and the expert labels, four times
  dagger_transitions: 50000
  dagger_epochs: 3
  critic_only_iterations: 10
