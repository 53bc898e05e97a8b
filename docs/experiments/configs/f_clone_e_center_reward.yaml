# Experiment F (docs/training.md, "The proximity penalty"): experiment E's clone, then 600 PPO updates
# with d_min of the proximity penalty measured between centres instead of surfaces. The paper says
# only "the minimal distance from the robot to its closest pedestrian"; on surface gaps the
# penalty -50 (1 - d_min) reaches 1 m into the free space, costs the 0.81-success expert 2,500 per
# episode and makes it score below the 0.41-success shipped policy, so PPO's return does not reward
# success (measured, docs/training.md). Only the reward's `distance` line differs from E2.
name: exp_f_clone_e_center_reward
seed: 0
device: cpu
env:
  groups:
    - {scenario: random, behavior: orca, count: 4}
    - {scenario: random, behavior: sfm, count: 4}
    - {scenario: circular, behavior: orca, count: 4}
    - {scenario: circular, behavior: sfm, count: 4}
  action: discrete
  sensors:                        # departure: the other robots are drawn in the pedestrian map too
    sensor-map: {}
    ped-map: {robots: true}
    goal: {}
  max_episode_steps: 200          # paper, Table I
  reward: {arrival: 500, collision: -500, eps1: 50, eps2: 200, step: -5, distance: center}   # paper, Sec. IV-A; departure: d_min between centres (the default measures surfaces)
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
  init_from: runs/clone_e.pt      # a copy of experiment E's pretrained.pt: the same clone for E2 and F
  transitions_per_update: 2048    # paper, Table I: buffer size
  save_interval: 10
  learn_threads: 1                # 2-core machine shared with other work: one thread each is faster
pretrain:
  critic_only_iterations: 10     # as after cloning: the value network first adapts to the PPO rollouts
